//! The vservo wire contract: `#[repr(C)]`, fixed-size, pointer-free samples
//! exchanged over iceoryx2 shared memory, and the service names they travel on.
//!
//! Every sample carries the step number `step` and `t_pub_ns`, the monotonic
//! time (CLOCK_MONOTONIC, ns) at which the plant published that step, so the
//! latency of every hop can be measured. The type names carry a version
//! suffix: a peer built against another layout fails to open the service
//! instead of reading garbage. Every sample is also `bytemuck::Pod`: plain
//! data without padding, checked at compile time, so the transports can
//! treat it as bytes without `unsafe`.

use iceoryx2::prelude::ZeroCopySend;

/// Protocol version, stamped into every [`Hello`] and checked by the supervisor.
pub const PROTOCOL_VERSION: u32 = 7;

/// Most joints an arm on the wire has (a 7-axis arm): joint-space arrays
/// have this size, the first `joints` entries used.
pub const MAX_JOINTS: usize = 7;
/// Most target points: feature arrays hold two entries (u, v) per point.
pub const MAX_POINTS: usize = 8;
/// Most features, two per point.
pub const MAX_FEATURES: usize = 2 * MAX_POINTS;
/// Most entries of the target's Π: three world coordinates per point.
pub const MAX_PI: usize = 3 * MAX_POINTS;

/// The first `N` entries of `a`: the used part of a padded array.
pub fn head<const N: usize, const M: usize>(a: &[f64; M]) -> [f64; N] {
    std::array::from_fn(|i| a[i])
}

/// `v` padded with zeros to `N` entries (at most `N` are taken).
pub fn padded<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| v.get(i).copied().unwrap_or(0.0))
}

/// Widest image the wire carries (px): frames are sized per run from the
/// scenario's camera, up to 1920 × 1080, 8-bit grey.
pub const MAX_FRAME_WIDTH: usize = 1920;
/// Tallest image, see [`MAX_FRAME_WIDTH`].
pub const MAX_FRAME_HEIGHT: usize = 1080;

/// Encoder readings of the SLAVE at step k (plant → controller, supervisor).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("vservo::PlantState::v2")]
pub struct PlantState {
    /// Step number k.
    pub step: u64,
    /// Monotonic time the plant published step k (ns).
    pub t_pub_ns: u64,
    /// Simulated time k·dt (s).
    pub sim_time: f64,
    /// Scheduled tick time of step k in realtime mode (ns; 0 in lockstep).
    pub tick_ns: u64,
    /// Joint positions q (rad; m for a prismatic joint), the first `joints` used.
    pub q: [f64; MAX_JOINTS],
    /// Joint rates q̇ (rad/s).
    pub qd: [f64; MAX_JOINTS],
    /// Torque applied over the step that ended here (N·m).
    pub applied_torque: [f64; MAX_JOINTS],
    /// Monotonic time the plant received Torque k − 1 (ns; 0 if it never
    /// came): with `t_pub_ns` of step k − 1 it gives the loop latency.
    pub torque_rx_ns: u64,
    /// 1 while the safe hold (joint damping brake) is engaged,
    /// [`HOLD_SUPERVISOR_SILENT`] when the plant engaged it itself.
    pub hold: u32,
    /// 1 on the last step of the run.
    pub last: u32,
    /// Torques the plant rejected so far (non-finite; the previous one was held).
    pub rejected_torques: u64,
    /// Number of joints n (the used entries of `q`, `qd`, `applied_torque`).
    pub joints: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

/// MASTER and target ground truth at step k: for logging and `oracle` only.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("vservo::GroundTruth::v2")]
pub struct GroundTruth {
    /// Step number k.
    pub step: u64,
    /// Monotonic time the plant published step k (ns).
    pub t_pub_ns: u64,
    /// MASTER joint angles (rad), the first `master_joints` used.
    pub master_q: [f64; MAX_JOINTS],
    /// MASTER joint rates (rad/s).
    pub master_qd: [f64; MAX_JOINTS],
    /// MASTER tip p_M (m; world x, y, z, z = 0 on the planar arm).
    pub master_tip: [f64; 3],
    /// ṗ_M (m/s).
    pub master_tip_dot: [f64; 3],
    /// p̈_M (m/s²).
    pub master_tip_ddot: [f64; 3],
    /// Target points Π, the first `pi_len` used: (P+x, P+y, P−x, P−y) on
    /// the planar arm, each point's world (x, y, z) on a serial one (m).
    pub pi: [f64; MAX_PI],
    /// Π̇ (m/s).
    pub pi_dot: [f64; MAX_PI],
    /// Π̈ (m/s²).
    pub pi_ddot: [f64; MAX_PI],
    /// SLAVE tip p_S (m; x, y, z), for the tip error.
    pub slave_tip: [f64; 3],
    /// 1 when frame k was dropped at the camera → vision boundary (fault injection).
    pub frame_dropped: u64,
    /// Number of entries of Π used (4 on the planar arm, 3 per point otherwise).
    pub pi_len: u32,
    /// Number of target points.
    pub points: u32,
    /// Number of MASTER joints (0 when the target moves on a pose trajectory).
    pub master_joints: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

impl Default for PlantState {
    /// All zero, of the two-link arm (`joints` = 2).
    fn default() -> Self {
        Self {
            joints: 2,
            ..bytemuck::Zeroable::zeroed()
        }
    }
}

impl PlantState {
    /// The joint count n, at most [`MAX_JOINTS`].
    pub fn n(&self) -> usize {
        (self.joints as usize).min(MAX_JOINTS)
    }
}

impl Default for GroundTruth {
    /// All zero, of the two-link arm (Π of 4 entries, 2 points).
    fn default() -> Self {
        Self {
            pi_len: 4,
            points: 2,
            master_joints: 2,
            ..bytemuck::Zeroable::zeroed()
        }
    }
}

impl GroundTruth {
    /// The MASTER's joint count, at most [`MAX_JOINTS`].
    pub fn master_n(&self) -> usize {
        (self.master_joints as usize).min(MAX_JOINTS)
    }

    /// The used length of Π, at most [`MAX_PI`].
    pub fn pi_n(&self) -> usize {
        (self.pi_len as usize).min(MAX_PI)
    }

    /// The used length of the tip vectors: 2 on the planar arm (Π of 4), 3 otherwise.
    pub fn tip_n(&self) -> usize {
        if self.pi_len == 4 { 2 } else { 3 }
    }
}

/// The header of the camera image of step k (plant → vision). The frame
/// service's payload is a slice of `width × height` row-major 8-bit grey
/// pixels, sized once per run from the scenario's camera, with this header
/// in front (iceoryx2's user header); the plant renders both in place into
/// the loaned sample.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[repr(C)]
#[type_name("vservo::CameraFrame::v3")]
pub struct FrameHeader {
    /// Step number k at which the frame was published.
    pub step: u64,
    /// Monotonic time the plant published step k (ns).
    pub t_pub_ns: u64,
    /// Step whose image the pixels show: `step` for a fresh frame, older
    /// when the camera repeats a capture (a stuck driver). Vision treats a
    /// capture it has already seen as no measurement.
    pub capture_step: u64,
    /// Image width (px, ≤ [`MAX_FRAME_WIDTH`]).
    pub width: u32,
    /// Image height (px, ≤ [`MAX_FRAME_HEIGHT`]).
    pub height: u32,
    /// 1 when the frame was dropped at the camera → vision boundary (fault
    /// injection): the pixels are not valid and vision must not use them.
    pub dropped: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

/// A camera frame as read: its header and its `width × height` pixels.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    /// Step, stamps, size and state.
    pub header: &'a FrameHeader,
    /// Row-major 8-bit grey pixels, `width` per row.
    pub pixels: &'a [u8],
}

/// A camera frame being written.
#[derive(Debug)]
pub struct FrameMut<'a> {
    /// Step, stamps, size and state.
    pub header: &'a mut FrameHeader,
    /// Row-major 8-bit grey pixels, `width` per row.
    pub pixels: &'a mut [u8],
}

impl FrameMut<'_> {
    /// The same frame, read-only.
    pub fn as_frame(&self) -> Frame<'_> {
        Frame {
            header: self.header,
            pixels: self.pixels,
        }
    }

    /// The same frame, reborrowed for writing.
    pub fn reborrow(&mut self) -> FrameMut<'_> {
        FrameMut {
            header: self.header,
            pixels: self.pixels,
        }
    }
}

/// A camera frame in process memory (the in-process loop, a held capture).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameBuf {
    /// Step, stamps, size and state.
    pub header: FrameHeader,
    /// Row-major 8-bit grey pixels.
    pub pixels: Vec<u8>,
}

impl FrameBuf {
    /// A zeroed frame of `pixels` pixels (allocated once, here).
    pub fn new(pixels: usize) -> Self {
        Self {
            header: FrameHeader::default(),
            pixels: vec![0; pixels],
        }
    }

    /// The frame, read-only.
    pub fn frame(&self) -> Frame<'_> {
        Frame {
            header: &self.header,
            pixels: &self.pixels,
        }
    }

    /// The frame, for writing.
    pub fn frame_mut(&mut self) -> FrameMut<'_> {
        FrameMut {
            header: &mut self.header,
            pixels: &mut self.pixels,
        }
    }

    /// Makes this a copy of `f` without allocating when the sizes match.
    pub fn copy_from(&mut self, f: Frame<'_>) {
        self.header = *f.header;
        self.pixels.clear();
        self.pixels.extend_from_slice(f.pixels);
    }
}

/// Image features of step k (vision → controller, supervisor).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("vservo::Features::v3")]
pub struct Features {
    /// Step number k of the frame they were extracted from.
    pub step: u64,
    /// Monotonic time the plant published step k (ns).
    pub t_pub_ns: u64,
    /// Monotonic time vision received the frame (ns).
    pub t_frame_rx_ns: u64,
    /// Monotonic time vision published them (ns).
    pub t_vision_ns: u64,
    /// Image coordinates of the points about the principal point, two per
    /// point, the first 2 × `count` used: x = u − c_u, y = v − c_v (px),
    /// on every arm; (x+, y+, x−, y−) on the planar arm.
    pub points: [f64; MAX_FEATURES],
    /// Estimated depth |Ẑ| from the imaged segment length (m).
    pub depth: f64,
    /// 1 when every point was found fully inside the image.
    pub valid: u32,
    /// Number of blobs seen (`count` when valid).
    pub blobs: u32,
    /// Number of points the features are of.
    pub count: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

impl Default for Features {
    /// All zero, of two points.
    fn default() -> Self {
        Self {
            count: 2,
            ..bytemuck::Zeroable::zeroed()
        }
    }
}

impl Features {
    /// The used length of `points` (two per point), at most [`MAX_FEATURES`].
    pub fn n(&self) -> usize {
        (2 * self.count as usize).min(MAX_FEATURES)
    }
}

/// Joint torque command for step k (controller → plant, supervisor).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("vservo::Torque::v2")]
pub struct Torque {
    /// Step number k it answers.
    pub step: u64,
    /// Monotonic time the plant published step k (ns).
    pub t_pub_ns: u64,
    /// Monotonic time the controller received Features k (ns).
    pub t_features_rx_ns: u64,
    /// Monotonic time the controller published it (ns).
    pub t_ctrl_ns: u64,
    /// Torques τ (N·m), after saturation, the first `joints` used.
    pub tau: [f64; MAX_JOINTS],
    /// 1 when saturation clipped a component.
    pub saturated: u32,
    /// 1 when the inputs were unusable (invalid or non-finite) and the
    /// previous torque was repeated.
    pub held: u32,
    /// Number of joints n.
    pub joints: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

impl Default for Torque {
    /// All zero, of the two-link arm (`joints` = 2).
    fn default() -> Self {
        Self {
            joints: 2,
            ..bytemuck::Zeroable::zeroed()
        }
    }
}

impl Torque {
    /// The joint count n, at most [`MAX_JOINTS`].
    pub fn n(&self) -> usize {
        (self.joints as usize).min(MAX_JOINTS)
    }
}

/// Supervisor commands (supervisor → stages).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[repr(C)]
#[type_name("vservo::Command::v1")]
pub struct Command {
    /// Sequence number of the command.
    pub seq: u64,
    /// What to do: one of the `CMD_*` constants.
    pub kind: u32,
    /// Reason code for a hold (`REASON_*`).
    pub reason: u32,
}

/// [`Command::kind`]: start stepping.
pub const CMD_START: u32 = 1;
/// [`Command::kind`]: engage the safe hold.
pub const CMD_HOLD: u32 = 2;
/// [`Command::kind`]: stop and exit cleanly.
pub const CMD_STOP: u32 = 3;
/// [`Command::kind`]: release the safe hold (control resumes).
pub const CMD_RELEASE: u32 = 4;
/// [`Command::kind`]: publish the current step again (a restarted stage
/// missed it).
pub const CMD_RESYNC: u32 = 5;
/// [`Command::kind`]: the stage whose pid is [`Command::reason`] is refused
/// (another scenario, law or layout than the run's, or a second stage of a
/// role the run has): it leaves at once with exit code 1, saying so.
pub const CMD_REFUSE: u32 = 6;
/// [`Command::kind`]: the plant admitted to the run is the process whose pid
/// is [`Command::reason`]: a stage takes the plant's samples from it alone.
pub const CMD_ADMIT_PLANT: u32 = 7;
/// [`Command::kind`]: the vision stage admitted, as [`CMD_ADMIT_PLANT`].
pub const CMD_ADMIT_VISION: u32 = 8;
/// [`Command::kind`]: the controller admitted, as [`CMD_ADMIT_PLANT`]: the
/// plant applies torques from it alone.
pub const CMD_ADMIT_CONTROLLER: u32 = 9;

/// Monitor state and bounds at step k (supervisor → recorder, stages).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[repr(C)]
#[type_name("vservo::SupervisorStatus::v1")]
pub struct SupervisorStatus {
    /// Step number k.
    pub step: u64,
    /// Monotonic time the plant published step k (ns).
    pub t_pub_ns: u64,
    /// 0 ok, 1 warn, 2 fault.
    pub state: u32,
    /// Reason code of the latest warn or fault.
    pub reason: u32,
    /// ‖ψ‖ (units of the Lyapunov function's square root; NaN when not certified).
    pub psi: f64,
    /// R1 (NaN when not certified).
    pub r1: f64,
    /// R2 (NaN when not certified).
    pub r2: f64,
    /// Feature error ‖ξ_d − ξ‖ (px).
    pub feature_error: f64,
    /// Tip position error (m).
    pub tip_error: f64,
}

/// [`PlantState::hold`] when the plant engaged the hold itself because
/// the supervisor's status samples stopped coming (docs/wire.md).
pub const HOLD_SUPERVISOR_SILENT: u32 = 2;

/// Stage roles, as carried in [`Hello`].
pub const ROLE_PLANT: u32 = 1;
/// See [`ROLE_PLANT`].
pub const ROLE_VISION: u32 = 2;
/// See [`ROLE_PLANT`].
pub const ROLE_CONTROLLER: u32 = 3;
/// See [`ROLE_PLANT`].
pub const ROLE_SUPERVISOR: u32 = 4;

/// Readiness and liveness of a stage (stage → supervisor).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable,
)]
#[repr(C)]
#[type_name("vservo::Hello::v3")]
pub struct Hello {
    /// One of the `ROLE_*` constants.
    pub role: u32,
    /// OS process id.
    pub pid: u32,
    /// [`PROTOCOL_VERSION`] the stage was built with.
    pub protocol: u32,
    /// One of the `HELLO_*` states.
    pub state: u32,
    /// Last step handled.
    pub step: u64,
    /// Monotonic time of sending (ns).
    pub t_ns: u64,
    /// Deadline misses so far (plant, realtime mode).
    pub deadline_misses: u64,
    /// CPU time of the process so far (ns).
    pub cpu_ns: u64,
    /// Samples the stage published so far, per service: the plant's
    /// PlantState, GroundTruth, camera frames and recorded frames; vision's
    /// Features; the controller's Torque (unused slots 0).
    pub published: [u64; 4],
    /// The stage's layout of each sample, as [`layout_fingerprints`]
    /// computes it (in the order of [`SAMPLE_LAYOUTS`]; 0 for a sample its
    /// role does not use): the supervisor refuses a stage whose layout of a
    /// sample it uses differs from its own.
    pub layout: [u64; 8],
    /// Fingerprint of the scenario the stage runs (FNV-1a of its canonical
    /// TOML, its text as `Scenario::to_toml` writes it; 0: not told): the supervisor
    /// refuses a stage that runs another scenario than the run's.
    pub scenario: u64,
}

/// FNV-1a (64 bit) of `bytes`: the fingerprints of the wire's layouts and
/// of a run's scenario.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &x in bytes {
        h ^= x as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// One field of a sample: its name, offset and size (bytes).
pub type FieldLayout = (&'static str, usize, usize);

macro_rules! fields {
    ($t:ty: $($f:ident),+ $(,)?) => {
        &[$((
            stringify!($f),
            core::mem::offset_of!($t, $f),
            {
                // The size of one field, without a value of the type.
                const fn size_of_field<T, F>(_: fn(&T) -> &F) -> usize {
                    core::mem::size_of::<F>()
                }
                size_of_field::<$t, _>(|x| &x.$f)
            },
        )),+]
    };
}

/// Every sample's fields, in the order of [`Hello::layout`] (docs/wire.md
/// gives the same tables, checked against these).
pub const SAMPLE_LAYOUTS: [(&str, &[FieldLayout]); 8] = [
    (
        "PlantState",
        fields!(PlantState: step, t_pub_ns, sim_time, tick_ns, q, qd,
        applied_torque, torque_rx_ns, hold, last, rejected_torques, joints, reserved),
    ),
    (
        "GroundTruth",
        fields!(GroundTruth: step, t_pub_ns, master_q, master_qd, master_tip,
        master_tip_dot, master_tip_ddot, pi, pi_dot, pi_ddot, slave_tip, frame_dropped,
        pi_len, points, master_joints, reserved),
    ),
    (
        "FrameHeader",
        fields!(FrameHeader: step, t_pub_ns, capture_step, width, height,
        dropped, reserved),
    ),
    (
        "Features",
        fields!(Features: step, t_pub_ns, t_frame_rx_ns, t_vision_ns, points,
        depth, valid, blobs, count, reserved),
    ),
    (
        "Torque",
        fields!(Torque: step, t_pub_ns, t_features_rx_ns, t_ctrl_ns, tau, saturated,
        held, joints, reserved),
    ),
    ("Command", fields!(Command: seq, kind, reason)),
    (
        "SupervisorStatus",
        fields!(SupervisorStatus: step, t_pub_ns, state, reason, psi, r1,
        r2, feature_error, tip_error),
    ),
    (
        "Hello",
        fields!(Hello: role, pid, protocol, state, step, t_ns, deadline_misses,
        cpu_ns, published, layout, scenario),
    ),
];

/// The fingerprint of one sample's layout: FNV-1a (64 bit) over
/// `name:offset:size;` of each field in order. Field names count, so two
/// fields of the same size swapped give another fingerprint.
pub fn layout_fingerprint(fields: &[FieldLayout]) -> u64 {
    let text: String = fields
        .iter()
        .map(|(name, off, size)| format!("{name}:{off}:{size};"))
        .collect();
    fnv1a(text.as_bytes())
}

/// This build's fingerprint of every sample, in the order of
/// [`SAMPLE_LAYOUTS`]; computed once (every heartbeat carries it).
pub fn layout_fingerprints() -> [u64; 8] {
    static ONCE: std::sync::OnceLock<[u64; 8]> = std::sync::OnceLock::new();
    *ONCE.get_or_init(|| SAMPLE_LAYOUTS.map(|(_, f)| layout_fingerprint(f)))
}

/// The samples (indices into [`SAMPLE_LAYOUTS`]) a stage of `role` reads
/// or writes: only those are compared.
pub fn samples_of_role(role: u32) -> &'static [usize] {
    match role {
        ROLE_PLANT => &[0, 1, 2, 4, 5, 7],
        ROLE_VISION => &[2, 3, 5, 7],
        ROLE_CONTROLLER => &[0, 1, 3, 4, 5, 7],
        _ => &[0, 1, 2, 3, 4, 5, 6, 7],
    }
}

/// The samples a stage of `role` uses whose layout in `theirs` differs
/// from this build's, each with this build's fields, for a refusal that
/// says what was expected.
pub fn layout_mismatches(role: u32, theirs: &[u64; 8]) -> Vec<String> {
    let used = samples_of_role(role);
    SAMPLE_LAYOUTS
        .iter()
        .zip(theirs)
        .enumerate()
        .filter(|(i, _)| used.contains(i))
        .map(|(_, x)| x)
        .filter(|((_, f), t)| layout_fingerprint(f) != **t)
        .map(|(&(name, f), _)| {
            let fields: Vec<String> = f
                .iter()
                .map(|(n, o, s)| format!("{n} at {o} ({s} bytes)"))
                .collect();
            format!("{name} (expected {})", fields.join(", "))
        })
        .collect()
}

/// [`Hello::state`]: all ports open, waiting for [`CMD_START`].
pub const HELLO_READY: u32 = 1;
/// [`Hello::state`]: alive (sent periodically).
pub const HELLO_ALIVE: u32 = 2;
/// [`Hello::state`]: leaving cleanly.
pub const HELLO_EXIT: u32 = 3;

/// Service names of one run instance, all under `vservo/<instance>/`.
#[derive(Debug, Clone)]
pub struct ServiceNames {
    /// `vservo/<instance>/plant/state`.
    pub plant_state: String,
    /// `vservo/<instance>/plant/truth`.
    pub ground_truth: String,
    /// `vservo/<instance>/camera/frame`.
    pub camera_frame: String,
    /// `vservo/<instance>/camera/recorded`: every Nth frame, for the
    /// recording, on a service that loses none.
    pub camera_recorded: String,
    /// `vservo/<instance>/vision/features`.
    pub features: String,
    /// `vservo/<instance>/controller/torque`.
    pub torque: String,
    /// `vservo/<instance>/supervisor/command`.
    pub command: String,
    /// `vservo/<instance>/supervisor/status`.
    pub status: String,
    /// `vservo/<instance>/hello`.
    pub hello: String,
    /// `vservo/<instance>/alive`: over Zenoh, each stage's liveliness token
    /// `alive/<role index>` (0 plant, 1 vision, 2 controller).
    pub presence: String,
}

impl ServiceNames {
    /// The names for `instance`.
    pub fn new(instance: &str) -> Self {
        let n = |s: &str| format!("vservo/{instance}/{s}");
        Self {
            plant_state: n("plant/state"),
            ground_truth: n("plant/truth"),
            camera_frame: n("camera/frame"),
            camera_recorded: n("camera/recorded"),
            features: n("vision/features"),
            torque: n("controller/torque"),
            command: n("supervisor/command"),
            status: n("supervisor/status"),
            hello: n("hello"),
            presence: n("alive"),
        }
    }
}

/// A PlantState as the hex of its bytes: how the supervisor hands a
/// restarted plant the state to go on from (`vservo plant --resume`), exact
/// to the bit.
pub fn state_to_hex(st: &PlantState) -> String {
    bytemuck::bytes_of(st)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Reads [`state_to_hex`]'s form back; `None` when it is not one.
pub fn state_from_hex(s: &str) -> Option<PlantState> {
    let n = std::mem::size_of::<PlantState>();
    if s.len() != 2 * n {
        return None;
    }
    let bytes: Option<Vec<u8>> = (0..n)
        .map(|i| u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok())
        .collect();
    Some(bytemuck::pod_read_unaligned(&bytes?))
}

/// CLOCK_MONOTONIC now, in nanoseconds: comparable across processes.
pub fn monotonic_ns() -> u64 {
    // CLOCK_MONOTONIC cannot fail on Linux; 0 would read as "never".
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC).map_or(0, |ts| {
        ts.tv_sec() as u64 * 1_000_000_000 + ts.tv_nsec() as u64
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, size_of};

    #[test]
    fn sizes_and_alignments_are_the_contract() {
        assert_eq!(size_of::<PlantState>(), 32 + 3 * 7 * 8 + 32);
        assert_eq!(
            size_of::<GroundTruth>(),
            16 + 8 * (2 * 7 + 3 * 3 + 3 * 24 + 3) + 8 + 16
        );
        assert_eq!(size_of::<FrameHeader>(), 40);
        assert_eq!(size_of::<Features>(), 32 + 16 * 8 + 8 + 16);
        assert_eq!(size_of::<Torque>(), 32 + 7 * 8 + 16);
        assert_eq!(size_of::<Command>(), 16);
        assert_eq!(size_of::<SupervisorStatus>(), 64);
        assert_eq!(size_of::<Hello>(), 48 + 4 * 8 + 8 * 8 + 8);
        for a in [
            align_of::<PlantState>(),
            align_of::<GroundTruth>(),
            align_of::<FrameHeader>(),
            align_of::<Features>(),
            align_of::<Torque>(),
            align_of::<Command>(),
            align_of::<SupervisorStatus>(),
            align_of::<Hello>(),
        ] {
            assert_eq!(a, 8);
        }
    }

    #[test]
    fn type_names_carry_the_version() {
        // SAFETY: type_name only returns a static string.
        let names = unsafe {
            [
                <PlantState as ZeroCopySend>::type_name(),
                <FrameHeader as ZeroCopySend>::type_name(),
                <Torque as ZeroCopySend>::type_name(),
            ]
        };
        for n in names {
            let version = n.rsplit_once("::v").map(|(_, v)| v);
            assert!(
                n.starts_with("vservo::") && version.is_some_and(|v| v.parse::<u32>().is_ok()),
                "{n}"
            );
        }
        assert!(
            names[1].ends_with("::v3"),
            "the frame is sized per run behind its header"
        );
    }

    #[test]
    fn a_state_survives_its_hex_form_to_the_bit() {
        let st = PlantState {
            step: 1234,
            q: padded(&[0.1 + 0.2, -1.0 / 3.0]),
            qd: padded(&[f64::MIN_POSITIVE, -0.0]),
            joints: 2,
            hold: 1,
            ..Default::default()
        };
        let back = state_from_hex(&state_to_hex(&st)).unwrap();
        assert_eq!(bytemuck::bytes_of(&back), bytemuck::bytes_of(&st));
        assert!(state_from_hex("00").is_none());
        assert!(state_from_hex(&"zz".repeat(size_of::<PlantState>())).is_none());
    }

    #[test]
    fn service_names_are_instance_scoped() {
        let a = ServiceNames::new("a");
        let b = ServiceNames::new("b");
        assert_eq!(a.torque, "vservo/a/controller/torque");
        assert_ne!(a.camera_frame, b.camera_frame);
    }

    #[test]
    fn monotonic_clock_advances() {
        let t0 = monotonic_ns();
        let t1 = monotonic_ns();
        assert!(t1 >= t0 && t0 > 0);
    }
}

//! What is recorded: the records the loop hands the writer, the JSON
//! messages of the `/vservo/...` channels, the images and the compression,
//! below both the recorder ([`super`]) and its writer thread
//! ([`super::write`]), which share them.

use vservo_shm_types::{
    Command, Features, GroundTruth, Hello, PlantState, SupervisorStatus, Torque,
};

/// One thing to record.
// Records travel by value in batches that are allocated once and reused:
// boxing the larger samples would allocate on every step.
#[allow(clippy::large_enum_variant)]
pub enum Record {
    /// PlantState sample.
    State(PlantState),
    /// GroundTruth sample.
    Truth(GroundTruth),
    /// Features sample.
    Features(Features),
    /// Torque sample.
    Torque(Torque),
    /// Command sent by the supervisor.
    Command(Command, u64),
    /// Hello received from a stage.
    Hello(Hello),
    /// Monitor status.
    Status(SupervisorStatus),
    /// A downsampled frame (buffer from the pool).
    Image(Image),
    /// A supervisor event (fault, hold, stage death, …).
    Event {
        /// Monotonic time (ns).
        t_ns: u64,
        /// Short kind, e.g. `safe_hold`.
        kind: String,
        /// Free text.
        detail: String,
    },
}

impl Record {
    /// The loop step the record belongs to, when it has one.
    pub fn step(&self) -> Option<u64> {
        match self {
            Record::State(s) => Some(s.step),
            Record::Truth(g) => Some(g.step),
            Record::Features(f) => Some(f.step),
            Record::Torque(t) => Some(t.step),
            Record::Status(s) => Some(s.step),
            Record::Image(i) => Some(i.step),
            Record::Command(..) | Record::Hello(_) | Record::Event { .. } => None,
        }
    }

    /// The monotonic time the record carries (ns), when it has one.
    pub fn mono_ns(&self) -> Option<u64> {
        match self {
            Record::State(s) => Some(s.t_pub_ns),
            Record::Truth(g) => Some(g.t_pub_ns),
            Record::Features(f) => Some(f.t_pub_ns),
            Record::Torque(t) => Some(t.t_pub_ns),
            Record::Status(s) => Some(s.t_pub_ns),
            Record::Image(i) => Some(i.t_pub_ns),
            Record::Command(_, t) => Some(*t),
            Record::Hello(h) => Some(h.t_ns),
            Record::Event { t_ns, .. } => Some(*t_ns),
        }
    }

    /// Writes its JSON message into `buf` and returns its channel key
    /// (images are written by the writer). Serialised from borrowed
    /// structs, with no intermediate value, so that a step's records cost
    /// the writer a few microseconds; non-finite numbers become null.
    pub(super) fn write_json(&self, buf: &mut Vec<u8>) -> serde_json::Result<&'static str> {
        use json::*;
        let (key, r) = match self {
            Record::State(s) => (
                "state",
                serde_json::to_writer(
                    &mut *buf,
                    &State {
                        step: s.step,
                        t_pub_ns: s.t_pub_ns,
                        sim_time: s.sim_time,
                        tick_ns: s.tick_ns,
                        q: &s.q[..s.n()],
                        qd: &s.qd[..s.n()],
                        applied_torque: &s.applied_torque[..s.n()],
                        torque_rx_ns: s.torque_rx_ns,
                        hold: s.hold,
                        last: s.last,
                        rejected_torques: s.rejected_torques,
                    },
                ),
            ),
            Record::Truth(g) => (
                "truth",
                serde_json::to_writer(
                    &mut *buf,
                    &Truth {
                        step: g.step,
                        t_pub_ns: g.t_pub_ns,
                        master_q: &g.master_q[..g.master_n()],
                        master_qd: &g.master_qd[..g.master_n()],
                        master_tip: &g.master_tip[..g.tip_n()],
                        master_tip_dot: &g.master_tip_dot[..g.tip_n()],
                        master_tip_ddot: &g.master_tip_ddot[..g.tip_n()],
                        pi: &g.pi[..g.pi_n()],
                        pi_dot: &g.pi_dot[..g.pi_n()],
                        pi_ddot: &g.pi_ddot[..g.pi_n()],
                        slave_tip: &g.slave_tip[..g.tip_n()],
                        frame_dropped: g.frame_dropped,
                        tip_error_m: (0..g.tip_n())
                            .map(|i| (g.slave_tip[i] - g.master_tip[i]).powi(2))
                            .fold(0.0, |a, b| a + b)
                            .sqrt(),
                    },
                ),
            ),
            Record::Features(f) => (
                "features",
                serde_json::to_writer(
                    &mut *buf,
                    &Feat {
                        step: f.step,
                        t_pub_ns: f.t_pub_ns,
                        t_frame_rx_ns: f.t_frame_rx_ns,
                        t_vision_ns: f.t_vision_ns,
                        points: &f.points[..f.n()],
                        depth: f.depth,
                        valid: f.valid,
                        blobs: f.blobs,
                    },
                ),
            ),
            Record::Torque(t) => (
                "torque",
                serde_json::to_writer(
                    &mut *buf,
                    &Tau {
                        step: t.step,
                        t_pub_ns: t.t_pub_ns,
                        t_features_rx_ns: t.t_features_rx_ns,
                        t_ctrl_ns: t.t_ctrl_ns,
                        tau: &t.tau[..t.n()],
                        saturated: t.saturated,
                        held: t.held,
                    },
                ),
            ),
            Record::Command(c, _) => (
                "command",
                serde_json::to_writer(
                    &mut *buf,
                    &Cmd {
                        seq: c.seq,
                        kind: match c.kind {
                            vservo_shm_types::CMD_START => "start",
                            vservo_shm_types::CMD_HOLD => "hold",
                            vservo_shm_types::CMD_STOP => "stop",
                            vservo_shm_types::CMD_RELEASE => "release",
                            vservo_shm_types::CMD_RESYNC => "resync",
                            _ => "unknown",
                        },
                        reason: c.reason,
                    },
                ),
            ),
            Record::Hello(h) => (
                "hello",
                serde_json::to_writer(
                    &mut *buf,
                    &HelloJson {
                        role: role_name(h.role),
                        pid: h.pid,
                        protocol: h.protocol,
                        state: h.state,
                        step: h.step,
                        t_ns: h.t_ns,
                        deadline_misses: h.deadline_misses,
                        cpu_ns: h.cpu_ns,
                        published: h.published,
                    },
                ),
            ),
            Record::Status(s) => (
                "status",
                serde_json::to_writer(
                    &mut *buf,
                    &Status {
                        step: s.step,
                        t_pub_ns: s.t_pub_ns,
                        state: state_name(s.state),
                        reason: s.reason,
                        psi: s.psi,
                        r1: s.r1,
                        r2: s.r2,
                        feature_error: s.feature_error,
                        tip_error: s.tip_error,
                    },
                ),
            ),
            Record::Event { t_ns, kind, detail } => (
                "event",
                serde_json::to_writer(
                    &mut *buf,
                    &Ev {
                        t_ns: *t_ns,
                        kind,
                        detail,
                    },
                ),
            ),
            Record::Image(_) => ("image", Ok(())),
        };
        r.map(|()| key)
    }
}

/// The monitor's state as the recording names it.
pub(crate) fn state_name(s: u32) -> &'static str {
    match s {
        0 => "ok",
        1 => "warn",
        _ => "fault",
    }
}

/// The JSON messages of the `/vservo/...` channels, field for field.
pub(super) mod json {
    use serde::Serialize;

    #[derive(Serialize)]
    pub struct State<'a> {
        pub step: u64,
        pub t_pub_ns: u64,
        pub sim_time: f64,
        pub tick_ns: u64,
        pub q: &'a [f64],
        pub qd: &'a [f64],
        pub applied_torque: &'a [f64],
        pub torque_rx_ns: u64,
        pub hold: u32,
        pub last: u32,
        pub rejected_torques: u64,
    }

    #[derive(Serialize)]
    pub struct Truth<'a> {
        pub step: u64,
        pub t_pub_ns: u64,
        pub master_q: &'a [f64],
        pub master_qd: &'a [f64],
        pub master_tip: &'a [f64],
        pub master_tip_dot: &'a [f64],
        pub master_tip_ddot: &'a [f64],
        pub pi: &'a [f64],
        pub pi_dot: &'a [f64],
        pub pi_ddot: &'a [f64],
        pub slave_tip: &'a [f64],
        pub frame_dropped: u64,
        pub tip_error_m: f64,
    }

    #[derive(Serialize)]
    pub struct Feat<'a> {
        pub step: u64,
        pub t_pub_ns: u64,
        pub t_frame_rx_ns: u64,
        pub t_vision_ns: u64,
        pub points: &'a [f64],
        pub depth: f64,
        pub valid: u32,
        pub blobs: u32,
    }

    #[derive(Serialize)]
    pub struct Tau<'a> {
        pub step: u64,
        pub t_pub_ns: u64,
        pub t_features_rx_ns: u64,
        pub t_ctrl_ns: u64,
        pub tau: &'a [f64],
        pub saturated: u32,
        pub held: u32,
    }

    #[derive(Serialize)]
    pub struct Cmd {
        pub seq: u64,
        pub kind: &'static str,
        pub reason: u32,
    }

    #[derive(Serialize)]
    pub struct HelloJson {
        pub role: &'static str,
        pub pid: u32,
        pub protocol: u32,
        pub state: u32,
        pub step: u64,
        pub t_ns: u64,
        pub deadline_misses: u64,
        pub cpu_ns: u64,
        pub published: [u64; 4],
    }

    #[derive(Serialize)]
    pub struct Status {
        pub step: u64,
        pub t_pub_ns: u64,
        pub state: &'static str,
        pub reason: u32,
        pub psi: f64,
        pub r1: f64,
        pub r2: f64,
        pub feature_error: f64,
        pub tip_error: f64,
    }

    #[derive(Serialize)]
    pub struct Ev<'a> {
        pub t_ns: u64,
        pub kind: &'a str,
        pub detail: &'a str,
    }

    #[derive(Serialize)]
    pub struct Plot<'a> {
        pub step: u64,
        pub t: f64,
        pub psi: f64,
        pub r1: f64,
        pub r2: f64,
        pub log10_psi: f64,
        pub log10_r1: f64,
        pub log10_r2: f64,
        pub tip_error_mm: f64,
        pub feature_error_px: f64,
        pub tau: &'a [f64],
        pub deadline_missed: u32,
        pub deadline_misses: u64,
        pub state: &'static str,
    }
}

/// A downsampled grey image.
pub struct Image {
    /// Step of the frame.
    pub step: u64,
    /// Plant publish time (ns).
    pub t_pub_ns: u64,
    /// Width of the recorded image (px): the camera's, downsampled.
    pub width: u32,
    /// Height of the recorded image (px).
    pub height: u32,
    /// Pixels of the recorded image, row-major; returned to the pool after
    /// writing.
    pub data: Vec<u8>,
}

/// How images are recorded.
#[derive(Debug, Clone, Copy)]
pub struct ImageOptions {
    /// Record every Nth frame (0: none).
    pub every: u64,
    /// Downsampling factor per side (1: full size).
    pub scale: u32,
}

/// How the recording's chunks are compressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// LZ4: the default; every MCAP reader opens it.
    #[default]
    Lz4,
    /// Zstandard: about 0.6 of LZ4's size, and slower to write.
    Zstd,
    /// None: the cheapest to write, about eight times the size of LZ4.
    None,
}

impl Compression {
    /// The names `--record-compression` takes.
    pub const NAMES: &'static str = "lz4, zstd or none";

    /// Parses `lz4`, `zstd` or `none`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "lz4" => Some(Self::Lz4),
            "zstd" => Some(Self::Zstd),
            "none" => Some(Self::None),
            _ => None,
        }
    }

    /// Its name, as parsed.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lz4 => "lz4",
            Self::Zstd => "zstd",
            Self::None => "none",
        }
    }

    pub(super) fn mcap(self) -> Option<mcap::Compression> {
        match self {
            Self::Lz4 => Some(mcap::Compression::Lz4),
            Self::Zstd => Some(mcap::Compression::Zstd),
            Self::None => None,
        }
    }
}

/// The recorded services: a record's key and its channel's topic.
pub(crate) const TOPICS: &[(&str, &str)] = &[
    ("state", "/vservo/plant/state"),
    ("truth", "/vservo/plant/truth"),
    ("features", "/vservo/vision/features"),
    ("torque", "/vservo/controller/torque"),
    ("command", "/vservo/supervisor/command"),
    ("status", "/vservo/supervisor/status"),
    ("hello", "/vservo/hello"),
    ("image", "/vservo/camera/image"),
    ("event", "/vservo/supervisor/events"),
    ("plot", "/vservo/plot"),
];

/// A stage role's name, as the recording writes it.
pub(super) fn role_name(r: u32) -> &'static str {
    match r {
        vservo_shm_types::ROLE_PLANT => "plant",
        vservo_shm_types::ROLE_VISION => "vision",
        vservo_shm_types::ROLE_CONTROLLER => "controller",
        vservo_shm_types::ROLE_SUPERVISOR => "supervisor",
        _ => "unknown",
    }
}

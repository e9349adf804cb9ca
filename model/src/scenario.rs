//! Scenarios: every parameter of a run, loaded from TOML (`scenarios/*.toml`).
//!
//! Loading rejects unknown keys, wrong types and out-of-range values with a
//! [`ScenarioError`] that names the file, the line where known, the key and
//! what was expected.

use std::path::Path;

use nalgebra::Vector2;
use serde::Deserialize;

use crate::link_config::LinkConfig;
use crate::{ArmParams, Camera, FeatureSet, MasterTrajectory, Target};

/// The URDF files the built-in scenarios name, as `arm.urdf` names them.
pub const BUILTIN_ROBOTS: &[(&str, &str)] = &[
    (
        "robots/panda.urdf",
        include_str!("../../scenarios/robots/panda.urdf"),
    ),
    (
        "robots/ur5_robot.urdf",
        include_str!("../../scenarios/robots/ur5_robot.urdf"),
    ),
    (
        "robots/so101.urdf",
        include_str!("../../scenarios/robots/so101.urdf"),
    ),
];

/// The built-in scenarios: name and TOML text.
pub const BUILTIN: &[(&str, &str)] = &[
    ("paper", include_str!("../../scenarios/paper.toml")),
    ("certified", include_str!("../../scenarios/certified.toml")),
    (
        "puma560-3pt",
        include_str!("../../scenarios/puma560-3pt.toml"),
    ),
    (
        "puma560-4pt",
        include_str!("../../scenarios/puma560-4pt.toml"),
    ),
    ("ur5-3pt", include_str!("../../scenarios/ur5-3pt.toml")),
    ("panda-3pt", include_str!("../../scenarios/panda-3pt.toml")),
    ("so101-3pt", include_str!("../../scenarios/so101-3pt.toml")),
];

/// A scenario that could not be loaded.
#[derive(Debug, thiserror::Error)]
#[error("{file}{}: {key}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct ScenarioError {
    /// The file, or `builtin:<name>`.
    pub file: String,
    /// 1-based line of the offending key, where known.
    pub line: Option<usize>,
    /// Dotted key path, e.g. `arm.m1`.
    pub key: String,
    /// What was expected.
    pub message: String,
}

pub use crate::names::did_you_mean;

/// Declares [`Law`] and the lists that must name every law, its report
/// order ([`Law::ALL`]), its names ([`Law::name`]) and the paper's theorem
/// that covers it ([`Law::theorem`]), from one list, so that a law added
/// here is in all of them.
macro_rules! laws {
    (@theorem) => { None };
    (@theorem $t:literal) => { Some($t) };
    (@join $first:literal $(, $rest:literal)*) => { concat!($first $(, ", ", $rest)*) };
    ($($(#[$doc:meta])* $variant:ident => $name:literal $(, theorem $th:literal)?;)*) => {
        /// Control laws.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, serde::Serialize)]
        #[serde(rename_all = "kebab-case")]
        pub enum Law {
            $($(#[$doc])* $variant,)*
        }

        impl Law {
            /// All laws, in report order.
            pub const ALL: [Law; [$(stringify!($variant)),*].len()] = [$(Law::$variant),*];

            /// Their names, in report order, comma-separated (for help texts).
            pub const NAMES: &'static str = laws!(@join $($name),*);

            /// Command-line and report name.
            pub fn name(self) -> &'static str {
                match self {
                    $(Law::$variant => $name,)*
                }
            }

            /// The paper's theorem that bounds the law: 1 (law (4), a region
            /// of attraction), 2 (law (5), the balls R1 < R2), or none.
            pub fn theorem(self) -> Option<u8> {
                match self {
                    $(Law::$variant => laws!(@theorem $($th)?),)*
                }
            }
        }
    };
}

laws! {
    /// Law (2): feature-space computed torque.
    Full => "full";
    /// Law (4): damped least squares, J̇ neglected.
    Accel => "accel", theorem 1;
    /// Law (5): damped least squares, target acceleration neglected.
    Simplified => "simplified", theorem 2;
    /// Task-space computed torque with 10 % link-length error (baseline).
    TaskCt => "task-ct";
    /// Transpose-Jacobian visual PD, Kelly et al. 2000 (baseline).
    KellyPd => "kelly-pd";
    /// Classic kinematic IBVS through a joint-velocity loop (baseline).
    Ibvs => "ibvs";
    /// IBVS with ViSP's adaptive gain λ(‖ξ̃‖) (baseline).
    IbvsAdaptive => "ibvs-adaptive";
}

impl Law {
    /// ", did you mean `NAME`?" for the law whose name is nearest `s`, or
    /// nothing when none is near.
    pub fn did_you_mean(s: &str) -> String {
        did_you_mean(s, Law::ALL.iter().map(|l| l.name()))
    }

    /// Parses a command-line name.
    pub fn parse(s: &str) -> Option<Law> {
        Law::ALL.into_iter().find(|l| l.name() == s)
    }
}

/// The depth a serial arm's controller puts into J_R.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DepthSource {
    /// Each point's depth at the desired view (ViSP's DESIRED interaction matrix).
    #[default]
    Desired,
    /// The true depth from the ground truth (analysis only; reports say so).
    Oracle,
    /// The depth of the camera pose fitted to the measured points and the
    /// known target geometry (Gauss–Newton, seeded by the last fit).
    Pose,
}

impl DepthSource {
    /// Report name.
    pub fn name(self) -> &'static str {
        match self {
            DepthSource::Desired => "desired",
            DepthSource::Oracle => "oracle",
            DepthSource::Pose => "pose",
        }
    }

    fn is_default(&self) -> bool {
        *self == DepthSource::Desired
    }
}

/// Where Π̇ and Π̈ come from for the laws that need them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetMotionSource {
    /// Estimated from features and encoders (what a real controller has).
    Estimator,
    /// The plant's ground truth (analysis only; reports say so).
    Oracle,
}

impl TargetMotionSource {
    /// Report name.
    pub fn name(self) -> &'static str {
        match self {
            TargetMotionSource::Estimator => "estimator",
            TargetMotionSource::Oracle => "oracle",
        }
    }
}

/// How ξ̃̇ is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FeatureRate {
    /// First-order filtered derivative of the measured features.
    Filtered,
    /// The model ξ̇ = J_R q̇ + J_T Π̇̂.
    Model,
}

/// How the vision stage obtains features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum VisionMode {
    /// From the rendered pixels (the default loop).
    Pixels,
    /// Exact features from geometry, for analysis.
    Ideal,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
/// Feature set name in the TOML.
pub enum FeatureSetName {
    /// f = 4.
    Points,
    /// f = 2.
    Centroid,
}

/// What the supervisor does on a fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SafetyPolicy {
    /// Command the plant's safe hold (joint damping brake).
    Hold,
    /// Record and report only.
    AlarmOnly,
}

/// `[arm]`: both arms (SLAVE and MASTER are identical).
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmConfig {
    /// Link lengths (m).
    #[serde(deserialize_with = "crate::exact::exact")]
    pub lengths: [f64; 2],
    /// Link masses (kg).
    #[serde(deserialize_with = "crate::exact::exact")]
    pub masses: [f64; 2],
    /// Viscous friction (N·m·s/rad).
    #[serde(deserialize_with = "crate::exact::exact")]
    pub friction: [f64; 2],
    /// Gravity along −y of the plane (m/s²).
    pub gravity: f64,
    /// Torque limit (N·m); 0 disables it.
    pub torque_limit: f64,
    /// Pose of a serial arm's base in the world, `[x, y, z, roll, pitch,
    /// yaw]` (m, deg); identity when not given.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "crate::exact::opt_exact")]
    pub base: Option<[f64; 6]>,
    /// A serial arm as a standard DH table, one entry per joint
    /// (`[[arm.links]]`): when given, the arm is this one and `lengths`,
    /// `masses` and `friction` are not used.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    #[serde(deserialize_with = "non_empty")]
    pub links: Vec<LinkConfig>,
    /// A serial arm from a URDF file (relative to the scenario file; for a
    /// built-in, one of [`BUILTIN_ROBOTS`]): the chain from `base_link` to
    /// `tip_link`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub urdf: Option<String>,
    /// The URDF link the arm stands on (default: the file's root link).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base_link: Option<String>,
    /// The URDF link that carries the camera.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip_link: Option<String>,
    /// Motor inertia reflected through the gears, J_m G² (kg m²), one per
    /// joint of a URDF arm (URDF has none); absent: zero.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub armature: Vec<f64>,
    /// The URDF file's text, as read when the scenario was loaded: the
    /// run's scenario carries it so that every stage reads the same arm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub urdf_xml: Option<String>,
    /// The chain read from `urdf_xml`.
    #[serde(skip)]
    pub chain: Option<std::sync::Arc<crate::urdf::UrdfChain>>,
}

impl Default for ArmConfig {
    fn default() -> Self {
        Self {
            lengths: [0.4, 0.4],
            masses: [2.0, 2.0],
            friction: [0.0, 0.0],
            gravity: 0.0,
            torque_limit: 50.0,
            base: None,
            links: Vec::new(),
            urdf: None,
            base_link: None,
            tip_link: None,
            armature: Vec::new(),
            urdf_xml: None,
            chain: None,
        }
    }
}

/// `[camera]`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// λ (m).
    pub focal_length: f64,
    /// α (px/m).
    pub scale: f64,
    /// Distance between the planes, h (m).
    pub plane_distance: f64,
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// Disc radius of each target point (px).
    pub dot_radius: f64,
    /// Background grey level.
    pub background: u8,
    /// Grey level of a fully covered dot pixel.
    pub dot_level: u8,
    /// Gaussian pixel noise σ (grey levels); 0 disables it.
    pub noise_sigma: f64,
    /// Gaussian blur σ (px); 0 disables it.
    pub blur_sigma: f64,
    /// Seed of the pixel noise.
    pub noise_seed: u64,
    /// A serial arm's camera pose in its flange frame, `[x, y, z, roll,
    /// pitch, yaw]` (m, deg); identity (looking along the flange's z) when
    /// not given.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "crate::exact::opt_exact")]
    pub hand_eye: Option<[f64; 6]>,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            focal_length: 0.008,
            scale: 1e5,
            plane_distance: 0.8,
            width: 640,
            height: 480,
            dot_radius: 3.0,
            background: 16,
            dot_level: 240,
            noise_sigma: 0.0,
            blur_sigma: 0.0,
            noise_seed: 1,
            hand_eye: None,
        }
    }
}

/// `[target]`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetConfig {
    /// Segment length L between the two points (m).
    pub segment_length: f64,
    /// A serial arm's target: its points `[x, y, z]` in the target frame (m).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    #[serde(deserialize_with = "points")]
    pub points: Vec<[f64; 3]>,
    /// Pose of the target frame in the world at the start, `[x, y, z,
    /// roll, pitch, yaw]` (m, deg); identity when not given.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "crate::exact::opt_exact")]
    pub pose: Option<[f64; 6]>,
    /// Where the target frame ends, `[x, y, z, roll, pitch, yaw]` (m, deg):
    /// it moves there from `pose` along a quintic blend over
    /// `master.maneuver_time` (straight line, rotation about one axis); it
    /// stays at `pose` when not given.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "crate::exact::opt_exact")]
    pub pose_final: Option<[f64; 6]>,
    /// The camera's desired pose in the target frame, `[x, y, z, roll,
    /// pitch, yaw]` (m, deg): ξ_d is the image of the points from there,
    /// and the nominal SLAVE motion holds it; when not given, the camera's
    /// pose relative to the target at the start.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "crate::exact::opt_exact")]
    pub desired_camera: Option<[f64; 6]>,
}

impl Default for TargetConfig {
    fn default() -> Self {
        Self {
            segment_length: 0.12,
            points: Vec::new(),
            pose: None,
            pose_final: None,
            desired_camera: None,
        }
    }
}

/// `[master]`: the MASTER's quintic trajectory.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MasterConfig {
    /// q_start (deg).
    #[serde(deserialize_with = "crate::exact::exact")]
    pub q_start_deg: [f64; 2],
    /// q_o (deg).
    #[serde(deserialize_with = "crate::exact::exact")]
    pub q_o_deg: [f64; 2],
    /// q_f (deg).
    #[serde(deserialize_with = "crate::exact::exact")]
    pub q_f_deg: [f64; 2],
    /// Maneuver time T (s).
    pub maneuver_time: f64,
}

impl Default for MasterConfig {
    fn default() -> Self {
        Self {
            q_start_deg: [0.0, 0.0],
            q_o_deg: [-60.0, -30.0],
            q_f_deg: [60.0, 30.0],
            maneuver_time: 20.0,
        }
    }
}

/// `[slave]`: the SLAVE's initial state relative to the MASTER's.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlaveConfig {
    /// Offset of q(0) from q_M(0) (deg).
    #[serde(deserialize_with = "crate::exact::exact")]
    pub initial_offset_deg: [f64; 2],
    /// q̇(0) (rad/s).
    #[serde(deserialize_with = "crate::exact::exact")]
    pub initial_velocity: [f64; 2],
    /// A serial arm's q(0), one value per joint (deg; m for a prismatic joint).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub q0_deg: Vec<f64>,
}

impl Default for SlaveConfig {
    fn default() -> Self {
        Self {
            initial_offset_deg: [0.0, 0.0],
            initial_velocity: [0.0, 0.0],
            q0_deg: Vec::new(),
        }
    }
}

/// `[controller]`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Control law.
    pub law: Law,
    /// Feature set.
    pub feature_set: FeatureSetName,
    /// β (rad/s): ω_n² = β² κ01, 2 ζ ω_n = β κ02.
    pub beta: f64,
    /// κ01.
    pub kappa01: f64,
    /// κ02.
    pub kappa02: f64,
    /// ς, damping of J_R# (px/rad).
    pub damping: f64,
    /// σ_0: below it law (2) damps its inverse (px/rad).
    pub sigma0: f64,
    /// How ξ̃̇ is obtained.
    pub feature_rate: FeatureRate,
    /// Time constant of the filtered feature derivative (s).
    pub rate_filter_tau: f64,
    /// Source of Π̇, Π̈.
    pub target_motion: TargetMotionSource,
    /// Controller model mass scale (1 = exact).
    pub model_mass_scale: f64,
    /// Controller model length scale (1 = exact).
    pub model_length_scale: f64,
    /// `task-ct`: relative link-length error of its kinematics.
    pub task_ct_length_error: f64,
    /// `task-ct`: damping of its inverse (m/rad).
    pub task_ct_damping: f64,
    /// A redundant arm's self-motion, the joint motion the image does not
    /// see (f < n): its damping K_n (1/s) in the null-space term q̈ += N
    /// (−K_n q̇ − K_p,n (q − q_0)) of every computed-torque law.
    pub null_space_damping: f64,
    /// The null-space term's stiffness toward the start posture, K_p,n
    /// (1/s²); 0 leaves the posture free.
    pub null_space_stiffness: f64,
    /// A serial arm's joint closer than this to a position limit (deg, or
    /// mm for a prismatic joint) is pushed back in the null-space term, q̈
    /// += N K_l d, d how deep it is inside that band; only a redundant arm
    /// has the room to do so without moving the features.
    pub limit_margin: f64,
    /// That push's stiffness K_l (1/s²); 0 turns it off.
    pub limit_stiffness: f64,
    /// The fraction of a joint's velocity limit above which the controller
    /// brakes the joint (any serial arm).
    pub velocity_margin: f64,
    /// That brake's rate K_v (1/s): τ_i −= M_ii K_v (|q̇_i| − v_b,i) sign
    /// q̇_i, v_b,i = velocity_margin × the limit; 0 turns it off.
    pub velocity_brake: f64,
    /// `kelly-pd`: K_p (N·m/px²).
    pub kelly_kp: f64,
    /// `kelly-pd`: K_v (N·m·s/rad).
    pub kelly_kv: f64,
    /// `ibvs`: gain λ of the outer image loop (1/s).
    pub ibvs_lambda: f64,
    /// `ibvs`: gain K_v of the inner joint-velocity loop (1/s).
    pub ibvs_kv: f64,
    /// `ibvs`: feed the target's estimated motion forward (−J_T Π̇̂).
    pub ibvs_feedforward: bool,
    /// Target-motion estimator: white-jerk spectral density (m²/s⁵).
    pub estimator_jerk_psd: f64,
    /// Target-motion estimator: measurement noise σ (m).
    pub estimator_meas_sigma: f64,
    /// What to do over a gap in the features.
    pub gap_policy: GapPolicy,
    /// A serial arm's depth for J_R: `desired`, `pose` or `oracle`.
    #[serde(skip_serializing_if = "DepthSource::is_default")]
    pub depth: DepthSource,
    /// `[controller.ibvs]`: `ibvs`'s gains in their own table; read into
    /// `ibvs_lambda`, `ibvs_kv`, `ibvs_feedforward` at load.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ibvs: Option<IbvsTable>,
    /// `[controller.kelly-pd]`: read into `kelly_kp`, `kelly_kv` at load.
    #[serde(rename = "kelly-pd", skip_serializing_if = "Option::is_none")]
    pub kelly_pd: Option<KellyPdTable>,
    /// `[controller.task-ct]`: read into `task_ct_length_error`,
    /// `task_ct_damping` at load.
    #[serde(rename = "task-ct", skip_serializing_if = "Option::is_none")]
    pub task_ct: Option<TaskCtTable>,
    /// `[controller.ibvs-adaptive]`: `ibvs-adaptive`'s gains.
    #[serde(rename = "ibvs-adaptive")]
    pub ibvs_adaptive: IbvsAdaptiveTable,
}

/// `[controller.ibvs-adaptive]`: λ(‖ξ̃‖) = (λ₀ − λ∞)·exp(−λ'₀‖ξ̃‖/(λ₀ − λ∞)) + λ∞.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct IbvsAdaptiveTable {
    /// λ₀, the gain at zero error (1/s).
    pub lambda_0: f64,
    /// λ∞, the gain at large error (1/s).
    pub lambda_inf: f64,
    /// λ'₀, the gain's slope −dλ/d‖ξ̃‖ at zero error (1/(s·px)).
    pub slope_0: f64,
    /// K_v of the joint-velocity loop (1/s).
    pub kv: f64,
    /// Feed the target's estimated motion forward (−J_T Π̇̂).
    pub feedforward: bool,
}

impl Default for IbvsAdaptiveTable {
    fn default() -> Self {
        // Three times `ibvs`'s λ near the goal, its λ beyond a few pixels:
        // λ falls to λ∞ + (λ₀ − λ∞)/e at ‖ξ̃‖ = (λ₀ − λ∞)/λ'₀ = 4 px.
        Self {
            lambda_0: 30.0,
            lambda_inf: 10.0,
            slope_0: 5.0,
            kv: 100.0,
            feedforward: true,
        }
    }
}

/// `[controller.ibvs]`: each key given stands for the `[controller]` key
/// of the same meaning (`lambda` for `ibvs_lambda`, …), which earlier
/// scenarios use and which stays accepted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct IbvsTable {
    /// λ (1/s).
    pub lambda: Option<f64>,
    /// K_v (1/s).
    pub kv: Option<f64>,
    /// The −J_T Π̇̂ feed-forward.
    pub feedforward: Option<bool>,
}

/// `[controller.kelly-pd]`: `kp`, `kv` for `kelly_kp`, `kelly_kv`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct KellyPdTable {
    /// K_p (N·m/px²).
    pub kp: Option<f64>,
    /// K_v (N·m·s/rad).
    pub kv: Option<f64>,
}

/// `[controller.task-ct]`: `length_error`, `damping` for
/// `task_ct_length_error`, `task_ct_damping`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TaskCtTable {
    /// Relative link-length error of its kinematics.
    pub length_error: Option<f64>,
    /// Damping of its inverse (m/rad).
    pub damping: Option<f64>,
}

impl ControllerConfig {
    /// Moves the laws' own tables into the `[controller]` keys they stand
    /// for, so that one value is read whichever way it was written; a key
    /// given both ways is refused (table key, what was expected). Returns
    /// the (flat key, table key) pairs moved, so that a range error names
    /// the key as the file wrote it.
    fn resolve_law_tables(&mut self) -> Result<Vec<(String, String)>, (String, String)> {
        struct Mover {
            moved: Vec<(String, String)>,
        }
        impl Mover {
            fn take<T: Copy + PartialEq>(
                &mut self,
                table_key: &str,
                table: Option<T>,
                (flat, default, flat_name): (&mut T, T, &str),
            ) -> Result<(), (String, String)> {
                let Some(v) = table else {
                    return Ok(());
                };
                if *flat != default {
                    return Err((
                        table_key.to_string(),
                        format!("also set as controller.{flat_name}; expected one of the two"),
                    ));
                }
                *flat = v;
                self.moved
                    .push((format!("controller.{flat_name}"), table_key.to_string()));
                Ok(())
            }
        }
        let d = ControllerConfig::default();
        let mut m = Mover { moved: Vec::new() };
        if let Some(t) = self.ibvs.take() {
            m.take(
                "controller.ibvs.lambda",
                t.lambda,
                (&mut self.ibvs_lambda, d.ibvs_lambda, "ibvs_lambda"),
            )?;
            m.take(
                "controller.ibvs.kv",
                t.kv,
                (&mut self.ibvs_kv, d.ibvs_kv, "ibvs_kv"),
            )?;
            m.take(
                "controller.ibvs.feedforward",
                t.feedforward,
                (
                    &mut self.ibvs_feedforward,
                    d.ibvs_feedforward,
                    "ibvs_feedforward",
                ),
            )?;
        }
        if let Some(t) = self.kelly_pd.take() {
            m.take(
                "controller.kelly-pd.kp",
                t.kp,
                (&mut self.kelly_kp, d.kelly_kp, "kelly_kp"),
            )?;
            m.take(
                "controller.kelly-pd.kv",
                t.kv,
                (&mut self.kelly_kv, d.kelly_kv, "kelly_kv"),
            )?;
        }
        if let Some(t) = self.task_ct.take() {
            m.take(
                "controller.task-ct.length_error",
                t.length_error,
                (
                    &mut self.task_ct_length_error,
                    d.task_ct_length_error,
                    "task_ct_length_error",
                ),
            )?;
            m.take(
                "controller.task-ct.damping",
                t.damping,
                (
                    &mut self.task_ct_damping,
                    d.task_ct_damping,
                    "task_ct_damping",
                ),
            )?;
        }
        Ok(m.moved)
    }
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            law: Law::Simplified,
            feature_set: FeatureSetName::Points,
            beta: 10.0,
            kappa01: 4.0,
            kappa02: 3.0,
            damping: 50.0,
            sigma0: 10.0,
            feature_rate: FeatureRate::Filtered,
            rate_filter_tau: 0.002,
            target_motion: TargetMotionSource::Estimator,
            model_mass_scale: 1.0,
            model_length_scale: 1.0,
            task_ct_length_error: 0.10,
            task_ct_damping: 0.01,
            null_space_damping: 10.0,
            null_space_stiffness: 0.0,
            limit_margin: 10.0,
            limit_stiffness: 50.0,
            velocity_margin: 0.8,
            velocity_brake: 200.0,
            kelly_kp: 2e-4,
            kelly_kv: 10.0,
            ibvs_lambda: 10.0,
            ibvs_kv: 100.0,
            ibvs_feedforward: true,
            estimator_jerk_psd: 1.0,
            estimator_meas_sigma: 2e-5,
            gap_policy: GapPolicy::Hold,
            depth: DepthSource::Desired,
            ibvs: None,
            kelly_pd: None,
            task_ct: None,
            ibvs_adaptive: IbvsAdaptiveTable::default(),
        }
    }
}

/// `[vision]`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct VisionConfig {
    /// Pixels or ideal.
    pub mode: VisionMode,
    /// Detection threshold above the background (grey levels).
    pub threshold: u8,
    /// Half-size of the tracking window around each dot (px).
    pub track_window: usize,
}

impl Default for VisionConfig {
    fn default() -> Self {
        Self {
            mode: VisionMode::Pixels,
            threshold: 60,
            track_window: 12,
        }
    }
}

/// `[run]`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Loop rate (Hz).
    pub rate_hz: f64,
    /// Time after the maneuver (s).
    pub settle_time: f64,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            settle_time: 2.0,
        }
    }
}

/// `[supervisor]`.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorConfig {
    /// Reaction to a fault.
    pub policy: SafetyPolicy,
    /// Joint damping of the safe hold (N·m·s/rad).
    pub hold_damping: f64,
    /// Features older than this are a fault (ms).
    pub feature_age_limit_ms: f64,
    /// A serial arm's joint this close to a position limit is a warning
    /// (deg; mm for a prismatic joint).
    pub joint_limit_warn: f64,
    /// This close, a fault: the safe hold before the stop is reached
    /// (deg; mm for a prismatic joint).
    pub joint_limit_hold: f64,
    /// A serial arm's joint faster than this fraction of its velocity
    /// limit is a warning; faster than the limit, a fault.
    pub joint_velocity_warn: f64,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            policy: SafetyPolicy::Hold,
            hold_damping: 20.0,
            feature_age_limit_ms: 50.0,
            joint_limit_warn: 5.0,
            joint_limit_hold: 1.0,
            joint_velocity_warn: 0.9,
        }
    }
}

/// What the controller does over a gap in the features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GapPolicy {
    /// Keep the last valid features.
    Hold,
    /// Propagate them with ξ̇ = J_R q̇ + J_T Π̇̂ over the gap.
    Predict,
}

impl GapPolicy {
    /// Report name.
    pub fn name(self) -> &'static str {
        match self {
            GapPolicy::Hold => "hold",
            GapPolicy::Predict => "predict",
        }
    }
}

/// `[faults]`: injected faults.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Probability that a frame is dropped at the camera → vision boundary.
    pub drop_frames: f64,
    /// Frames per burst of drops (0: no bursts).
    pub drop_burst: u64,
    /// A burst every this many frames (the first after this many).
    pub drop_every: u64,
    /// Seed of the random drops.
    pub seed: u64,
    /// Extra latency added at one hop (µs; `vservo run` only).
    pub delay_us: u64,
    /// The hop that gets it: camera, features or torque.
    pub delay_hop: Hop,
    /// Write NaN into one sample: `HOP@STEP` with HOP state, features or
    /// torque (empty: none).
    pub inject_nan: String,
    /// Freeze the camera: `N@STEP` repeats the capture of step STEP − 1 for
    /// N steps from STEP on, as a stuck driver does (empty: none).
    pub freeze_camera: String,
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self {
            drop_frames: 0.0,
            drop_burst: 0,
            drop_every: 0,
            seed: 1,
            delay_us: 0,
            delay_hop: Hop::Features,
            inject_nan: String::new(),
            freeze_camera: String::new(),
        }
    }
}

/// A hop of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Hop {
    /// Plant → vision (frames).
    Camera,
    /// Vision → controller.
    Features,
    /// Controller → plant.
    Torque,
    /// Plant → controller (encoders).
    State,
}

impl Hop {
    /// Parses a name.
    pub fn parse(s: &str) -> Option<Hop> {
        match s {
            "camera" => Some(Hop::Camera),
            "features" => Some(Hop::Features),
            "torque" => Some(Hop::Torque),
            "state" => Some(Hop::State),
            _ => None,
        }
    }
}

impl FaultConfig {
    /// The NaN injection, parsed: (hop, step).
    pub fn nan_injection(&self) -> Option<(Hop, u64)> {
        let (h, k) = self.inject_nan.split_once('@')?;
        Some((Hop::parse(h)?, k.parse().ok()?))
    }

    /// The camera freeze, parsed: (steps, first frozen step).
    pub fn camera_freeze(&self) -> Option<(u64, u64)> {
        let (n, k) = self.freeze_camera.split_once('@')?;
        Some((n.parse().ok()?, k.parse().ok()?))
    }
}

/// A list that, when given, holds at least one entry (`links = []` is a
/// mistake, not the planar arm).
fn non_empty<'de, D: serde::Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Vec<T>, D::Error> {
    let v = Vec::<T>::deserialize(d)?;
    if v.is_empty() {
        return Err(serde::de::Error::invalid_length(0, &"at least one entry"));
    }
    Ok(v)
}

/// The target's points: at least one, each of exactly 3 numbers.
fn points<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<[f64; 3]>, D::Error> {
    let v = crate::exact::vec_exact::<D, 3>(d)?;
    if v.is_empty() {
        return Err(serde::de::Error::invalid_length(
            0,
            &"at least one point [x, y, z]",
        ));
    }
    Ok(v)
}

/// The largest gain β of the laws (1/s).
pub const MAX_BETA: f64 = 1e4;

/// The largest scenario file read: far above any real one, so a huge file
/// is refused before it is parsed.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// The longest maneuver or settle time (s): an hour at the loop rate keeps
/// the certificate's sampling of the trajectory to seconds.
pub const MAX_DURATION_S: f64 = 3600.0;

/// A failed range check: the key and what was expected.
fn err(key: &str, message: String) -> Result<(), (String, String)> {
    Err((key.to_string(), message))
}

fn finite_pos(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// A whole scenario.
#[derive(Debug, Clone, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// One line on what it is for.
    pub description: String,
    /// `[arm]`.
    pub arm: ArmConfig,
    /// `[camera]`.
    pub camera: CameraConfig,
    /// `[target]`.
    pub target: TargetConfig,
    /// `[master]`.
    pub master: MasterConfig,
    /// `[slave]`.
    pub slave: SlaveConfig,
    /// `[controller]`.
    pub controller: ControllerConfig,
    /// `[vision]`.
    pub vision: VisionConfig,
    /// `[run]`.
    pub run: RunConfig,
    /// `[supervisor]`.
    pub supervisor: SupervisorConfig,
    /// `[faults]`.
    pub faults: FaultConfig,
}

fn deg(v: [f64; 2]) -> Vector2<f64> {
    Vector2::new(v[0].to_radians(), v[1].to_radians())
}

impl Scenario {
    /// Loads a built-in by name, or a TOML file by path.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        if let Some((_, src)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return Self::parse(src, &format!("builtin:{name_or_path}"));
        }
        let path = Path::new(name_or_path);
        if path.exists() {
            let src = crate::bounded::read_text_bounded(path, MAX_SCENARIO_BYTES).map_err(|e| {
                ScenarioError {
                    file: name_or_path.to_string(),
                    line: None,
                    key: "(file)".into(),
                    message: match e {
                        crate::bounded::BoundedReadError::TooLong(n) => {
                            format!("a scenario file is at most {n} bytes")
                        }
                        e => e.to_string(),
                    },
                }
            })?;
            return Self::parse(&src, name_or_path);
        }
        let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        Err(ScenarioError {
            file: name_or_path.to_string(),
            line: None,
            key: "(scenario)".into(),
            message: format!(
                "no such file and no built-in scenario of that name{}; built-ins: {}",
                did_you_mean(name_or_path, names.iter().copied()),
                names.join(", ")
            ),
        })
    }

    /// The scenario as TOML text that [`Scenario::parse`] reads back to the
    /// same values, bit for bit: how the supervisor hands the run's validated
    /// scenario to its stages.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a validated scenario serialises")
    }

    /// Parses and validates TOML text; `file` names it in errors.
    pub fn parse(src: &str, file: &str) -> Result<Self, ScenarioError> {
        let mut sc: Scenario = toml::from_str(src).map_err(|e| {
            let line = e
                .span()
                .map(|s| src[..s.start.min(src.len())].lines().count().max(1));
            let line = line.map(|l| {
                // A span that starts right after a newline belongs to the next line.
                if e.span()
                    .is_some_and(|s| src[..s.start.min(src.len())].ends_with('\n'))
                {
                    l + 1
                } else {
                    l
                }
            });
            ScenarioError {
                file: file.to_string(),
                line,
                key: key_of_toml_error(src, &e),
                message: e.message().trim().to_string(),
            }
        })?;
        sc.arm.read_urdf(file).map_err(|mut e| {
            if e.file == file {
                e.line = locate_key(src, &e.key);
            }
            e
        })?;
        let checked = sc.controller.resolve_law_tables().and_then(|moved| {
            sc.validate().map_err(|(key, message)| {
                let key = moved
                    .into_iter()
                    .find(|(flat, _)| *flat == key)
                    .map_or(key, |(_, table)| table);
                (key, message)
            })
        });
        checked.map_err(|(key, message)| ScenarioError {
            file: file.to_string(),
            line: locate_key(src, &key),
            key,
            message,
        })?;
        Ok(sc)
    }

    /// Range checks; returns the offending key and what was expected.
    /// Every value is checked before anything is computed from it: finite,
    /// in a range the loop can run, and consistent with the image.
    pub fn validate(&self) -> Result<(), (String, String)> {
        self.validate_arm()?;
        self.validate_serial()?;
        self.validate_camera()?;
        self.validate_controller()?;
        self.validate_null_space()?;
        self.validate_faults()?;
        self.validate_bounds()
    }

    /// The bounds that keep the loop and the certificate finite: angles,
    /// velocities, durations, the image and the target inside it.
    fn validate_bounds(&self) -> Result<(), (String, String)> {
        let m = &self.master;
        for (k, v) in [
            ("master.q_start_deg", m.q_start_deg),
            ("master.q_o_deg", m.q_o_deg),
            ("master.q_f_deg", m.q_f_deg),
            ("slave.initial_offset_deg", self.slave.initial_offset_deg),
        ] {
            if !v.iter().all(|x| x.is_finite() && x.abs() <= 720.0) {
                return err(k, format!("expected finite angles within ±720°, got {v:?}"));
            }
        }
        let w = self.slave.initial_velocity;
        if !w.iter().all(|x| x.is_finite() && x.abs() <= 100.0) {
            return err(
                "slave.initial_velocity",
                format!("expected finite rates within ±100 rad/s, got {w:?}"),
            );
        }
        if m.maneuver_time > MAX_DURATION_S {
            return err(
                "master.maneuver_time",
                format!(
                    "expected at most {MAX_DURATION_S} s, got {}",
                    m.maneuver_time
                ),
            );
        }
        if self.run.settle_time > MAX_DURATION_S {
            return err(
                "run.settle_time",
                format!(
                    "expected at most {MAX_DURATION_S} s, got {}",
                    self.run.settle_time
                ),
            );
        }
        let a = &self.arm;
        for (k, v) in [("arm.lengths", a.lengths), ("arm.masses", a.masses)] {
            if !v.iter().all(|x| (1e-3..=1e3).contains(x)) {
                return err(
                    k,
                    format!("expected values between 0.001 and 1000 (m or kg), got {v:?}"),
                );
            }
        }
        let c = &self.camera;
        if c.width > crate::MAX_FRAME_WIDTH {
            return err(
                "camera.width",
                format!(
                    "expected at most {} px (the wire frame), got {}",
                    crate::MAX_FRAME_WIDTH,
                    c.width
                ),
            );
        }
        if c.height > crate::MAX_FRAME_HEIGHT {
            return err(
                "camera.height",
                format!(
                    "expected at most {} px (the wire frame), got {}",
                    crate::MAX_FRAME_HEIGHT,
                    c.height
                ),
            );
        }
        let side = c.width.min(c.height) as f64;
        if c.dot_radius > side / 8.0 {
            return err(
                "camera.dot_radius",
                format!(
                    "expected at most {} px (an eighth of the image side), got {}",
                    side / 8.0,
                    c.dot_radius
                ),
            );
        }
        let cam = self.camera();
        let imaged = cam.k() * self.target.segment_length + 2.0 * c.dot_radius;
        if imaged >= side {
            return err(
                "target.segment_length",
                format!(
                    "the target must fit in the view: {} m images to {imaged:.0} px with its dots, the image side is {side} px",
                    self.target.segment_length
                ),
            );
        }
        let steps = self.steps();
        let f = &self.faults;
        if let Some((_, k)) = f.nan_injection()
            && k > steps
        {
            return err(
                "faults.inject_nan",
                format!("step {k} is past the run's last step {steps}"),
            );
        }
        if let Some((_, k)) = f.camera_freeze()
            && k > steps
        {
            return err(
                "faults.freeze_camera",
                format!("step {k} is past the run's last step {steps}"),
            );
        }
        Ok(())
    }

    /// `[arm]`, `[master]`, `[slave]` and `[run]`.
    fn validate_arm(&self) -> Result<(), (String, String)> {
        for i in 0..2 {
            if !finite_pos(self.arm.lengths[i]) {
                return err(
                    "arm.lengths",
                    format!("expected positive lengths in m, got {:?}", self.arm.lengths),
                );
            }
            if !finite_pos(self.arm.masses[i]) {
                return err(
                    "arm.masses",
                    format!("expected positive masses in kg, got {:?}", self.arm.masses),
                );
            }
            if !(self.arm.friction[i].is_finite() && self.arm.friction[i] >= 0.0) {
                return err(
                    "arm.friction",
                    format!(
                        "expected non-negative friction in N·m·s/rad, got {:?}",
                        self.arm.friction
                    ),
                );
            }
        }
        if !self.arm.gravity.is_finite() || self.arm.gravity < 0.0 {
            return err(
                "arm.gravity",
                format!(
                    "expected a non-negative acceleration in m/s², got {}",
                    self.arm.gravity
                ),
            );
        }
        if !self.arm.torque_limit.is_finite() || self.arm.torque_limit < 0.0 {
            return err(
                "arm.torque_limit",
                format!(
                    "expected a torque limit ≥ 0 N·m (0 = none), got {}",
                    self.arm.torque_limit
                ),
            );
        }
        Ok(())
    }

    /// `[camera]` and `[target]`.
    fn validate_camera(&self) -> Result<(), (String, String)> {
        let c = &self.camera;
        for (k, v) in [
            ("camera.focal_length", c.focal_length),
            ("camera.scale", c.scale),
            ("camera.plane_distance", c.plane_distance),
            ("camera.dot_radius", c.dot_radius),
        ] {
            if !finite_pos(v) {
                return err(k, format!("expected a positive value, got {v}"));
            }
        }
        for (k, v, max) in [
            ("camera.width", c.width, crate::MAX_FRAME_WIDTH),
            ("camera.height", c.height, crate::MAX_FRAME_HEIGHT),
        ] {
            if !(16..=max).contains(&v) {
                return err(
                    k,
                    format!("expected 16 to {max} px (the wire frame's limit), got {v}"),
                );
            }
        }
        if c.dot_level <= c.background {
            return err(
                "camera.dot_level",
                format!(
                    "expected a dot level above the background {}, got {}",
                    c.background, c.dot_level
                ),
            );
        }
        if !(c.noise_sigma.is_finite() && (0.0..=255.0).contains(&c.noise_sigma)) {
            return err(
                "camera.noise_sigma",
                format!(
                    "expected 0 ≤ σ ≤ 255 grey levels (an 8-bit image), got {}",
                    c.noise_sigma
                ),
            );
        }
        if !(c.blur_sigma.is_finite() && (0.0..=5.0).contains(&c.blur_sigma)) {
            return err(
                "camera.blur_sigma",
                format!("expected 0 ≤ σ ≤ 5 px, got {}", c.blur_sigma),
            );
        }
        if !finite_pos(self.target.segment_length) {
            return err(
                "target.segment_length",
                format!(
                    "expected a positive length in m, got {}",
                    self.target.segment_length
                ),
            );
        }
        if !finite_pos(self.master.maneuver_time) {
            return err(
                "master.maneuver_time",
                format!(
                    "expected a positive time in s, got {}",
                    self.master.maneuver_time
                ),
            );
        }
        Ok(())
    }

    /// The null-space term's and the limit guard's gains: finite and not
    /// negative.
    fn validate_null_space(&self) -> Result<(), (String, String)> {
        let k = &self.controller;
        for (key, v) in [
            ("controller.null_space_damping", k.null_space_damping),
            ("controller.null_space_stiffness", k.null_space_stiffness),
            ("controller.limit_margin", k.limit_margin),
            ("controller.limit_stiffness", k.limit_stiffness),
            ("controller.velocity_brake", k.velocity_brake),
        ] {
            if !(v.is_finite() && (0.0..=1e6).contains(&v)) {
                return err(key, format!("expected a value in [0, 1e6], got {v}"));
            }
        }
        if !(k.velocity_margin > 0.0 && k.velocity_margin <= 1.0) {
            return err(
                "controller.velocity_margin",
                format!(
                    "expected a fraction of the velocity limit in (0, 1], got {}",
                    k.velocity_margin
                ),
            );
        }
        Ok(())
    }

    /// `[controller]` and `[supervisor]`.
    fn validate_controller(&self) -> Result<(), (String, String)> {
        let k = &self.controller;
        // Far above any gain a 1 kHz loop can follow (β dt = 10 at the
        // limit); larger ones only overflow the certificate's arithmetic.
        if !(finite_pos(k.beta) && k.beta <= MAX_BETA) {
            return err(
                "controller.beta",
                format!("expected 0 < β ≤ {MAX_BETA} 1/s, got {}", k.beta),
            );
        }
        if k.kappa02.is_nan() || k.kappa02 <= 2.0 {
            return err(
                "controller.kappa02",
                format!("condition (8) needs κ02 > 2, got {}", k.kappa02),
            );
        }
        if k.kappa01.is_nan() || k.kappa01 <= k.kappa02 - 1.0 {
            return err(
                "controller.kappa01",
                format!(
                    "condition (8) needs κ01 > κ02 − 1 = {}, got {}",
                    k.kappa02 - 1.0,
                    k.kappa01
                ),
            );
        }
        if !finite_pos(k.damping) {
            return err(
                "controller.damping",
                format!("expected ς > 0 px/rad, got {}", k.damping),
            );
        }
        for (key, v) in [
            ("controller.sigma0", k.sigma0),
            ("controller.rate_filter_tau", k.rate_filter_tau),
            ("controller.model_mass_scale", k.model_mass_scale),
            ("controller.model_length_scale", k.model_length_scale),
            ("controller.task_ct_damping", k.task_ct_damping),
            ("controller.kelly_kp", k.kelly_kp),
            ("controller.kelly_kv", k.kelly_kv),
            ("controller.ibvs_lambda", k.ibvs_lambda),
            ("controller.ibvs_kv", k.ibvs_kv),
            ("controller.estimator_jerk_psd", k.estimator_jerk_psd),
            ("controller.estimator_meas_sigma", k.estimator_meas_sigma),
        ] {
            if !finite_pos(v) {
                return err(key, format!("expected a positive value, got {v}"));
            }
        }
        let a = &k.ibvs_adaptive;
        for (key, v) in [
            ("controller.ibvs-adaptive.lambda_inf", a.lambda_inf),
            ("controller.ibvs-adaptive.kv", a.kv),
        ] {
            if !finite_pos(v) {
                return err(key, format!("expected a positive value, got {v}"));
            }
        }
        if !(a.lambda_0.is_finite() && a.lambda_0 >= a.lambda_inf) {
            return err(
                "controller.ibvs-adaptive.lambda_0",
                format!(
                    "expected λ₀ ≥ λ∞ = {} 1/s, got {}",
                    a.lambda_inf, a.lambda_0
                ),
            );
        }
        if !(a.slope_0.is_finite() && a.slope_0 >= 0.0) {
            return err(
                "controller.ibvs-adaptive.slope_0",
                format!("expected a slope ≥ 0 1/(s·px), got {}", a.slope_0),
            );
        }
        if !(k.task_ct_length_error.is_finite() && k.task_ct_length_error > -0.5) {
            return err(
                "controller.task_ct_length_error",
                format!(
                    "expected a relative error > −0.5, got {}",
                    k.task_ct_length_error
                ),
            );
        }
        if !(self.run.rate_hz.is_finite() && (1.0..=100_000.0).contains(&self.run.rate_hz)) {
            return err(
                "run.rate_hz",
                format!(
                    "expected a positive rate up to 100 kHz, got {}",
                    self.run.rate_hz
                ),
            );
        }
        if !(self.run.settle_time.is_finite() && self.run.settle_time >= 0.0) {
            return err(
                "run.settle_time",
                format!("expected a settle time ≥ 0 s, got {}", self.run.settle_time),
            );
        }
        if !finite_pos(self.supervisor.hold_damping) {
            return err(
                "supervisor.hold_damping",
                format!(
                    "expected a positive damping, got {}",
                    self.supervisor.hold_damping
                ),
            );
        }
        let s = &self.supervisor;
        if !(s.joint_limit_hold.is_finite() && s.joint_limit_hold >= 0.0) {
            return err(
                "supervisor.joint_limit_hold",
                format!(
                    "expected a margin ≥ 0 (deg, or mm), got {}",
                    s.joint_limit_hold
                ),
            );
        }
        if !(s.joint_limit_warn.is_finite() && s.joint_limit_warn >= s.joint_limit_hold) {
            return err(
                "supervisor.joint_limit_warn",
                format!(
                    "expected a margin ≥ supervisor.joint_limit_hold = {}, got {}",
                    s.joint_limit_hold, s.joint_limit_warn
                ),
            );
        }
        if !(s.joint_velocity_warn > 0.0 && s.joint_velocity_warn <= 1.0) {
            return err(
                "supervisor.joint_velocity_warn",
                format!(
                    "expected a fraction of the velocity limit in (0, 1], got {}",
                    s.joint_velocity_warn
                ),
            );
        }
        if !finite_pos(self.supervisor.feature_age_limit_ms) {
            return err(
                "supervisor.feature_age_limit_ms",
                format!(
                    "expected a positive age in ms, got {}",
                    self.supervisor.feature_age_limit_ms
                ),
            );
        }
        Ok(())
    }

    /// `[faults]` and `[vision]`.
    fn validate_faults(&self) -> Result<(), (String, String)> {
        let f = &self.faults;
        if !(f.drop_frames.is_finite() && (0.0..=1.0).contains(&f.drop_frames)) {
            return err(
                "faults.drop_frames",
                format!("expected a probability in [0, 1], got {}", f.drop_frames),
            );
        }
        if f.drop_burst > 0 && f.drop_every <= f.drop_burst {
            return err(
                "faults.drop_every",
                format!(
                    "expected more frames between bursts than the burst ({}), got {}",
                    f.drop_burst, f.drop_every
                ),
            );
        }
        if !f.inject_nan.is_empty() && f.nan_injection().is_none_or(|(h, _)| h == Hop::Camera) {
            return err(
                "faults.inject_nan",
                format!(
                    "expected HOP@STEP with HOP state, features or torque, got `{}`",
                    f.inject_nan
                ),
            );
        }
        if !f.freeze_camera.is_empty() {
            match f.camera_freeze() {
                Some((n, k)) if n > 0 && k > 0 => {}
                _ => {
                    return err(
                        "faults.freeze_camera",
                        format!(
                            "expected N@STEP with N ≥ 1 frozen steps from step STEP ≥ 1 (the capture of STEP − 1 is repeated), got `{}`",
                            f.freeze_camera
                        ),
                    );
                }
            }
        }
        if f.delay_us > 1_000_000 {
            return err(
                "faults.delay_us",
                format!(
                    "expected at most 1 s of added latency, got {} µs",
                    f.delay_us
                ),
            );
        }
        if self.vision.track_window < 4 {
            return err(
                "vision.track_window",
                format!("expected at least 4 px, got {}", self.vision.track_window),
            );
        }
        Ok(())
    }

    /// Pixels of one camera frame (width × height): the frame services are
    /// sized from it once per run.
    pub fn frame_pixels(&self) -> usize {
        self.camera.width * self.camera.height
    }

    /// The loop period (s).
    pub fn dt(&self) -> f64 {
        1.0 / self.run.rate_hz
    }

    /// Number of integration steps: the maneuver plus the settle time.
    pub fn steps(&self) -> u64 {
        ((self.master.maneuver_time + self.run.settle_time) * self.run.rate_hz).round() as u64
    }

    /// The plant's arm.
    pub fn arm(&self) -> ArmParams {
        ArmParams::uniform_rods(
            self.arm.lengths,
            self.arm.masses,
            self.arm.friction,
            self.arm.gravity,
        )
    }

    /// The camera.
    pub fn camera(&self) -> Camera {
        Camera {
            focal_length: self.camera.focal_length,
            scale: self.camera.scale,
            plane_distance: self.camera.plane_distance,
            width: self.camera.width,
            height: self.camera.height,
        }
    }

    /// The feature set.
    pub fn feature_set(&self) -> FeatureSet {
        match self.controller.feature_set {
            FeatureSetName::Points => FeatureSet::Points,
            FeatureSetName::Centroid => FeatureSet::Centroid,
        }
    }

    /// The MASTER trajectory.
    pub fn master_trajectory(&self) -> MasterTrajectory {
        MasterTrajectory {
            q_start: deg(self.master.q_start_deg),
            displacement: deg(self.master.q_f_deg) - deg(self.master.q_o_deg),
            maneuver_time: self.master.maneuver_time,
        }
    }

    /// The target the MASTER carries.
    pub fn target(&self) -> Target {
        Target {
            arm: self.arm(),
            half_length: 0.5 * self.target.segment_length,
        }
    }

    /// SLAVE initial joint angles: q_M(0) plus the offset.
    pub fn slave_q0(&self) -> Vector2<f64> {
        self.master_trajectory().at(0.0).q + deg(self.slave.initial_offset_deg)
    }
}

/// Best-effort dotted key of a TOML error, from its span.
fn key_of_toml_error(src: &str, e: &toml::de::Error) -> String {
    let msg = e.message();
    // serde's unknown-field message: "unknown field `x`, expected one of ...".
    if let Some(rest) = msg.strip_prefix("unknown field `")
        && let Some(end) = rest.find('`')
    {
        {
            let field = &rest[..end];
            let section = e
                .span()
                .map(|s| section_at(src, s.start))
                .unwrap_or_default();
            return join_key(&section, field);
        }
    }
    let Some(span) = e.span() else {
        return "(document)".into();
    };
    let section = section_at(src, span.start);
    let line_start = src[..span.start.min(src.len())]
        .rfind('\n')
        .map_or(0, |i| i + 1);
    let line = src[line_start..].lines().next().unwrap_or("");
    match line.split_once('=') {
        Some((k, _)) if !line.trim_start().starts_with('[') => join_key(&section, k.trim()),
        _ => {
            if section.is_empty() {
                "(document)".into()
            } else {
                section
            }
        }
    }
}

fn join_key(section: &str, key: &str) -> String {
    if section.is_empty() {
        key.to_string()
    } else {
        format!("{section}.{key}")
    }
}

/// The `[section]` header in force at byte offset `at`.
fn section_at(src: &str, at: usize) -> String {
    let mut section = String::new();
    let mut pos = 0;
    for line in src.split_inclusive('\n') {
        if pos > at {
            break;
        }
        let t = line.trim();
        if t.starts_with('[')
            && !t.starts_with("[[")
            && let Some(end) = t.find(']')
        {
            section = t[1..end].trim().to_string();
        }
        pos += line.len();
    }
    section
}

/// 1-based line of `section.key` in the source, if written there.
fn locate_key(src: &str, dotted: &str) -> Option<usize> {
    let (section, key) = dotted.rsplit_once('.').unwrap_or(("", dotted));
    let mut current = String::new();
    for (i, line) in src.lines().enumerate() {
        let t = line.trim();
        if t.starts_with('[') {
            current = t.trim_matches(|c| c == '[' || c == ']').trim().to_string();
            continue;
        }
        if current == section
            && let Some((k, _)) = t.split_once('=')
            && k.trim() == key
        {
            return Some(i + 1);
        }
    }
    None
}

#[cfg(test)]
mod round_trip {
    use super::*;

    #[test]
    fn a_scenario_written_as_toml_reads_back_to_the_same_bits() {
        for name in ["paper", "certified", "puma560-3pt"] {
            let mut sc = Scenario::load(name).unwrap();
            // Values that print long: every bit must survive the text.
            sc.master.maneuver_time = 7.123_456_789_012_345;
            sc.controller.damping = 1.0 / 3.0;
            sc.faults.freeze_camera = "3@40".into();
            let back = Scenario::parse(&sc.to_toml(), "round-trip").unwrap();
            assert_eq!(format!("{sc:?}"), format!("{back:?}"));
            assert_eq!(
                sc.master.maneuver_time.to_bits(),
                back.master.maneuver_time.to_bits()
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_load() {
        for (name, _) in BUILTIN {
            let sc = Scenario::load(name).unwrap();
            assert_eq!(&sc.name, name);
        }
    }

    #[test]
    fn unknown_key_is_named_with_its_line() {
        let e = Scenario::parse(
            "[arm]\nlengths = [0.4, 0.4]\nmasss = [1.0, 1.0]\n",
            "x.toml",
        )
        .unwrap_err();
        assert_eq!(e.key, "arm.masss");
        assert_eq!(e.line, Some(3));
        assert!(e.to_string().starts_with("x.toml:3: arm.masss"), "{e}");
    }

    /// A law's table and the flat keys of earlier scenarios are one value;
    /// both at once, or a bad value in the table, is named as written.
    #[test]
    fn law_tables_stand_for_the_flat_keys() {
        let table = Scenario::parse(
            "[controller.ibvs]\nlambda = 5\nfeedforward = false\n[controller.task-ct]\ndamping = 0.02\n",
            "t.toml",
        )
        .unwrap();
        let flat = Scenario::parse(
            "[controller]\nibvs_lambda = 5\nibvs_feedforward = false\ntask_ct_damping = 0.02\n",
            "f.toml",
        )
        .unwrap();
        assert_eq!(table.to_toml(), flat.to_toml());
        assert_eq!(table.controller.ibvs_lambda, 5.0);
        assert!(!table.controller.ibvs_feedforward);
        let both = Scenario::parse(
            "[controller]\nkelly_kv = 3\n[controller.kelly-pd]\nkv = 4\n",
            "b.toml",
        )
        .unwrap_err();
        assert_eq!(
            (both.key.as_str(), both.line),
            ("controller.kelly-pd.kv", Some(4))
        );
        let bad = Scenario::parse("[controller.ibvs]\nkv = -1\n", "n.toml").unwrap_err();
        assert_eq!(
            (bad.key.as_str(), bad.line),
            ("controller.ibvs.kv", Some(2))
        );
        let unknown = Scenario::parse("[controller.ibvs]\nlamda = 1\n", "u.toml").unwrap_err();
        assert_eq!(unknown.key, "controller.ibvs.lamda");
    }

    /// A serial arm's start outside a joint's limits, or limits the wrong
    /// way round, is refused naming the key.
    #[test]
    fn joint_limits_are_checked_with_the_start() {
        let src = BUILTIN.iter().find(|(n, _)| *n == "puma560-3pt").unwrap().1;
        let outside = src.replace(
            "q0_deg = [0.0, 45.0, -180.0,",
            "q0_deg = [0.0, 45.0, 180.0,",
        );
        assert_ne!(outside, src);
        let e = Scenario::parse(&outside, "o.toml").unwrap_err();
        assert_eq!(e.key, "slave.q0_deg");
        assert!(
            e.message
                .contains("joint 3 starts at 180 outside its limits [-225, 45]"),
            "{e}"
        );
        let reversed = src.replace("limits = [-45.0, 225.0]", "limits = [225.0, -45.0]");
        let e = Scenario::parse(&reversed, "r.toml").unwrap_err();
        assert_eq!(e.key, "arm.links[1].limits");
        let l = Scenario::parse(src, "p.toml").unwrap().serial_limits();
        assert_eq!(l.upper[2], 45f64.to_radians());
        assert!(l.velocity[2].is_infinite() && l.effort[2].is_infinite());
    }

    /// Every key of every built-in scenario's validated TOML (what a run
    /// hands its stages) is in docs/scenarios.md's key list, so that a key
    /// added to the types cannot go undocumented.
    #[test]
    fn every_scenario_key_is_documented() {
        fn keys(v: &toml::Value, prefix: &str, out: &mut Vec<String>) {
            match v {
                toml::Value::Table(t) => {
                    for (k, v) in t {
                        let p = if prefix.is_empty() {
                            k.clone()
                        } else {
                            format!("{prefix}.{k}")
                        };
                        keys(v, &p, out);
                    }
                }
                toml::Value::Array(a) if a.iter().all(|x| x.is_table()) && !a.is_empty() => {
                    for x in a {
                        keys(x, &format!("{prefix}[]"), out);
                    }
                }
                _ => out.push(prefix.to_string()),
            }
        }
        let doc = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/scenarios.md"),
        )
        .unwrap();
        let list = &doc[doc.find("## Every key").expect("the key list")..];
        let mut missing = std::collections::BTreeSet::new();
        for (name, _) in BUILTIN {
            let text = Scenario::load(name).unwrap().to_toml();
            let mut all = Vec::new();
            let table: toml::Table = toml::from_str(&text).unwrap();
            keys(&toml::Value::Table(table), "", &mut all);
            for k in all {
                if k != "name" && k != "description" && !list.contains(&format!("`{k}`")) {
                    missing.insert(k);
                }
            }
        }
        assert!(
            missing.is_empty(),
            "keys missing from docs/scenarios.md's \"Every key\": {missing:?}"
        );
    }

    /// The limit guard's gains and margins are refused out of range, naming
    /// the key.
    #[test]
    fn the_limit_guard_s_keys_are_checked() {
        for (line, key) in [
            ("limit_stiffness = -1.0", "controller.limit_stiffness"),
            ("limit_margin = nan", "controller.limit_margin"),
            ("velocity_brake = 1e9", "controller.velocity_brake"),
            ("velocity_margin = 0.0", "controller.velocity_margin"),
            ("velocity_margin = 1.5", "controller.velocity_margin"),
        ] {
            let e = Scenario::parse(&format!("[controller]\n{line}\n"), "g.toml").unwrap_err();
            assert_eq!(e.key, key, "{line}: {e}");
        }
    }

    #[test]
    fn wrong_type_is_named() {
        let e = Scenario::parse("[controller]\nbeta = \"ten\"\n", "y.toml").unwrap_err();
        assert_eq!(e.key, "controller.beta");
        assert_eq!(e.line, Some(2));
    }

    #[test]
    fn out_of_range_values_are_rejected() {
        for (src, key) in [
            ("[arm]\nmasses = [-2.0, 2.0]\n", "arm.masses"),
            ("[controller]\nkappa02 = 1.5\n", "controller.kappa02"),
            (
                "[controller]\nkappa01 = 1.0\nkappa02 = 3.0\n",
                "controller.kappa01",
            ),
            ("[controller]\ndamping = 0.0\n", "controller.damping"),
            ("[run]\nrate_hz = -1000.0\n", "run.rate_hz"),
        ] {
            let e = Scenario::parse(src, "z.toml").unwrap_err();
            assert_eq!(e.key, key, "{e}");
            assert!(e.line.is_some(), "{e}");
        }
    }

    /// Issue 24, item 12: each of these used to be accepted (an array's
    /// extra numbers dropped, an empty list taken for "none", a finite but
    /// absurd value run until the loop failed).
    #[test]
    fn extra_elements_empty_lists_and_absurd_values_name_their_key() {
        for (src, key, says) in [
            (
                "[camera]\nhand_eye = [0, 0, 0.1, 0, 0, 0, 1]\n",
                "camera.hand_eye",
                "exactly 6",
            ),
            (
                "[target]\npose = [0, 0, 1, 0, 0, 0, 0, 0]\n",
                "target.pose",
                "exactly 6",
            ),
            (
                "[target]\npoints = [[0, 0, 0, 0, 0, 0]]\n",
                "target.points",
                "exactly 3",
            ),
            (
                "[target]\npoints = []\n",
                "target.points",
                "at least one point",
            ),
            ("[arm]\nlinks = []\n", "arm.links", "at least one entry"),
            ("[[arm.links]]\ncom = [0, 0, 0, 1]\n", "com", "exactly 3"),
            ("[arm]\nlengths = [1, 1, 1]\n", "arm.lengths", "exactly 2"),
            (
                "[controller]\nbeta = 1e300\n",
                "controller.beta",
                "β ≤ 10000",
            ),
            (
                "[camera]\nnoise_sigma = 1e9\n",
                "camera.noise_sigma",
                "≤ 255",
            ),
        ] {
            let e = Scenario::parse(src, "gap.toml").unwrap_err();
            assert!(e.key.starts_with(key), "{src}: {e}");
            assert!(e.to_string().contains(says), "{src}: {e}");
        }
    }

    #[test]
    fn unknown_name_lists_builtins() {
        let e = Scenario::load("no-such-scenario").unwrap_err();
        assert!(
            e.message.contains("paper") && e.message.contains("certified"),
            "{e}"
        );
    }
}

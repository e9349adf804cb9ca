//! The controller stage: the visual servo laws of Bascetta & Rocco (2005) —
//! `full` (2), `accel` (4), `simplified` (5) — and the baselines `task-ct`,
//! `kelly-pd`, `ibvs` and `ibvs-adaptive`, one file each under `laws/` behind the
//! [`ControlLaw`] trait, each written once for every arm.
//!
//! [`Controller`] is plain data with no IPC, one core per kind of arm: it
//! pairs Features k with PlantState k, keeps the target-motion estimate
//! ([`target`]) and the feature rate, bridges feature gaps, shows the law
//! the arm through [`ArmStep`] and saturates its torque by the one rule
//! both arms share. The `controller` process of `vservo-runtime` wraps it.
//! The two-link arm's core is [`PlanarController`], a serial arm's is in
//! [`serial`].

#![forbid(unsafe_code)]

pub mod info;

pub mod law;

pub mod target;

pub mod laws;

pub mod planar;

pub mod serial;

mod limits;

mod torque;

pub use info::ControllerInfo;
pub use law::{ArmStep, ControlLaw, Feats, Gains, Image, Joints, TaskTerms};
pub use laws::AnyLaw;
pub use planar::{PlanarController, desired_features};
pub use target::{TargetEstimate, TargetEstimator};

use vservo_model::{Law, Scenario};
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque};

/// The controller core of a scenario's arm.
// Built once per process and never moved on the hot path: the larger
// variant costs nothing that a box would save.
#[allow(clippy::large_enum_variant)]
pub enum Controller {
    /// The two-link planar arm of the paper.
    Planar(PlanarController),
    /// A serial arm (a DH table or a URDF chain).
    Serial {
        /// Its laws.
        core: serial::SerialController,
        /// What it uses, for reports.
        info: ControllerInfo,
    },
}

impl Controller {
    /// A controller for the scenario's arm, with its law overridden by `law`
    /// if given.
    pub fn new(sc: &Scenario, law: Option<Law>) -> Self {
        let law_or = law.unwrap_or(sc.controller.law);
        match serial::SerialController::new(sc, law_or) {
            Some(core) => {
                let mut info = ControllerInfo::of(sc, law_or);
                info.target_motion = core.target_motion();
                info.needs_truth = core.reads_truth();
                info.depth = Some(core.depth_name());
                Controller::Serial { core, info }
            }
            None => Controller::Planar(PlanarController::new(sc, law)),
        }
    }

    /// What this controller uses, for reports.
    pub fn info(&self) -> ControllerInfo {
        match self {
            Controller::Planar(c) => c.info(),
            Controller::Serial { info, .. } => *info,
        }
    }

    /// Computes Torque k from Features k and PlantState k. `truth` is read
    /// only by `oracle` target motion, `oracle` depth and the laws that read
    /// ground truth (`task-ct`: its reference is the MASTER's, known exactly).
    pub fn step(
        &mut self,
        state: &PlantState,
        features: &Features,
        truth: Option<&GroundTruth>,
        t_ctrl_ns: u64,
        out: &mut Torque,
    ) {
        match self {
            Controller::Planar(c) => c.step(state, features, truth, t_ctrl_ns, out),
            Controller::Serial { core, .. } => core.step(state, features, truth, t_ctrl_ns, out),
        }
    }
}

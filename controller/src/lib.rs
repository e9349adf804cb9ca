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

mod arms;

pub mod info;

pub mod law;

pub mod target;

pub mod laws;

pub mod planar;

pub mod serial;

mod limits;

mod torque;

pub use arms::ArmCore;
pub use info::ControllerInfo;
pub use law::{ArmStep, ControlLaw, Feats, Gains, Image, Joints, TaskTerms};
pub use laws::AnyLaw;
pub use planar::{PlanarController, desired_features};
pub use target::{TargetEstimate, TargetEstimator};

use vservo_model::{Law, Scenario};
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque};

/// The controller of a scenario's arm: the core of its kind of arm,
/// behind one interface.
pub struct Controller {
    core: Box<dyn ArmCore + Send>,
}

/// The core of the scenario's arm, its law overridden by `law` if given.
fn core_of(sc: &Scenario, law: Option<Law>) -> Box<dyn ArmCore + Send> {
    match serial::SerialController::new(sc, law.unwrap_or(sc.controller.law)) {
        Some(core) => Box::new(core),
        None => Box::new(PlanarController::new(sc, law)),
    }
}

impl Controller {
    /// A controller for the scenario's arm, with its law overridden by `law`
    /// if given.
    pub fn new(sc: &Scenario, law: Option<Law>) -> Self {
        Self {
            core: core_of(sc, law),
        }
    }

    /// What this controller uses, for reports.
    pub fn info(&self) -> ControllerInfo {
        self.core.info()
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
        self.core.step(state, features, truth, t_ctrl_ns, out);
    }
}

//! The controller core of each kind of arm behind one interface
//! ([`ArmCore`]): the two-link arm's ([`PlanarController`]) and a serial
//! chain's ([`SerialController`]). [`of`] is the one place that tells them
//! apart.

use vservo_model::{Law, Scenario};
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque};

use crate::info::ControllerInfo;
use crate::planar::PlanarController;
use crate::serial::SerialController;

/// What the controller stage needs of an arm's core.
pub(crate) trait ArmCore {
    /// What it uses, for reports.
    fn info(&self) -> ControllerInfo;
    /// Torque k from Features k and PlantState k (see [`crate::Controller::step`]).
    fn step(
        &mut self,
        state: &PlantState,
        features: &Features,
        truth: Option<&GroundTruth>,
        t_ctrl_ns: u64,
        out: &mut Torque,
    );
}

/// The core of the scenario's arm, its law overridden by `law` if given.
pub(crate) fn of(sc: &Scenario, law: Option<Law>) -> Box<dyn ArmCore + Send> {
    match SerialController::new(sc, law.unwrap_or(sc.controller.law)) {
        Some(core) => Box::new(core),
        None => Box::new(PlanarController::new(sc, law)),
    }
}

impl ArmCore for PlanarController {
    fn info(&self) -> ControllerInfo {
        PlanarController::info(self)
    }

    fn step(
        &mut self,
        state: &PlantState,
        features: &Features,
        truth: Option<&GroundTruth>,
        t_ctrl_ns: u64,
        out: &mut Torque,
    ) {
        PlanarController::step(self, state, features, truth, t_ctrl_ns, out);
    }
}

impl ArmCore for SerialController {
    fn info(&self) -> ControllerInfo {
        SerialController::info(self)
    }

    fn step(
        &mut self,
        state: &PlantState,
        features: &Features,
        truth: Option<&GroundTruth>,
        t_ctrl_ns: u64,
        out: &mut Torque,
    ) {
        SerialController::step(self, state, features, truth, t_ctrl_ns, out);
    }
}

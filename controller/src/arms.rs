//! The controller core of each kind of arm behind one interface
//! ([`ArmCore`]): the two-link arm's ([`crate::PlanarController`]) and a
//! serial chain's ([`crate::serial::SerialController`]). The crate's
//! `core_of` is the one place that tells them apart.

use vservo_shm_types::{Features, GroundTruth, PlantState, Torque};

use crate::info::ControllerInfo;

/// What the controller stage needs of an arm's core.
pub trait ArmCore {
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

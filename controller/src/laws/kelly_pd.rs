//! Baseline `kelly-pd`: the transpose-Jacobian visual PD of Kelly et al.
//! (2000), u = J_Rᵀ K_p ξ̃ − K_v q̇ + ĝ(q). No computed torque, no target motion.

use nalgebra::Vector2;
use vservo_model::{ArmParams, Law, Scenario};

use crate::law::{ControlLaw, LawInput};

/// Kelly's visual PD.
#[derive(Debug, Clone, Copy)]
pub struct KellyPd {
    kp: f64,
    kv: f64,
}

impl ControlLaw for KellyPd {
    const LAW: Law = Law::KellyPd;

    fn new(sc: &Scenario, _model: &ArmParams) -> Self {
        Self {
            kp: sc.controller.kelly_kp,
            kv: sc.controller.kelly_kv,
        }
    }

    fn torque<const F: usize>(&self, x: &LawInput<'_, F>) -> Option<Vector2<f64>> {
        let v = x.visual?;
        Some(v.j.jr.transpose() * v.err * self.kp - self.kv * x.qd + x.model.gravity_torque(&x.q))
    }
}

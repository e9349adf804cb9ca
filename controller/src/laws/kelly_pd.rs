//! Baseline `kelly-pd`: the transpose-Jacobian visual PD of Kelly et al.
//! (2000), u = J_Rᵀ K_p ξ̃ − K_v q̇ + ĝ(q). No computed torque, no target motion.

use vservo_model::{Law, Scenario};

use crate::law::{ArmStep, ControlLaw, Joints};

/// Kelly's visual PD.
#[derive(Debug, Clone, Copy)]
pub struct KellyPd {
    kp: f64,
    kv: f64,
}

impl ControlLaw for KellyPd {
    const LAW: Law = Law::KellyPd;

    fn new(sc: &Scenario) -> Self {
        Self {
            kp: sc.controller.kelly_kp,
            kv: sc.controller.kelly_kv,
        }
    }

    fn torque<A: ArmStep>(&self, x: &A) -> Option<Joints> {
        let img = x.image()?;
        Some(x.jr_transpose_times(&img.err) * self.kp - x.qd() * self.kv + x.gravity())
    }
}

//! Law (5), the paper's simplified stabilizing controller:
//! v = J_R# [K_D ξ̃̇ + K_P ξ̃], the target's acceleration neglected.
//! Theorem 2 bounds it: ‖ψ‖ enters the ball R1 from anywhere inside R2.

use vservo_model::{Law, Scenario};

use crate::law::{ArmStep, ControlLaw, Joints};

/// Law (5).
#[derive(Debug, Clone, Copy)]
pub struct Simplified {
    damping: f64,
}

impl ControlLaw for Simplified {
    const LAW: Law = Law::Simplified;

    fn new(sc: &Scenario) -> Self {
        Self {
            damping: sc.controller.damping,
        }
    }

    fn torque<A: ArmStep>(&self, x: &A) -> Option<Joints> {
        let img = x.image()?;
        let acc = x.solve(&img.pd(x.gains()), self.damping)?;
        Some(x.computed_torque(&acc))
    }
}

//! Law (5), the paper's simplified stabilizing controller:
//! v = J_R# [K_D ξ̃̇ + K_P ξ̃], the target's acceleration neglected.
//! Theorem 2 bounds it: ‖ψ‖ enters the ball R1 from anywhere inside R2.

use nalgebra::Vector2;
use vservo_model::linalg::damped_pinv;
use vservo_model::{ArmParams, Law, Scenario};

use crate::law::{ControlLaw, LawInput};

/// Law (5).
#[derive(Debug, Clone, Copy)]
pub struct Simplified {
    damping: f64,
}

impl ControlLaw for Simplified {
    const LAW: Law = Law::Simplified;

    fn new(sc: &Scenario, _model: &ArmParams) -> Self {
        Self {
            damping: sc.controller.damping,
        }
    }

    fn torque<const F: usize>(&self, x: &LawInput<'_, F>) -> Option<Vector2<f64>> {
        let v = x.visual?;
        let acc = damped_pinv(&v.j.jr, self.damping * self.damping)? * v.pd(x.gains);
        Some(x.computed_torque(acc))
    }
}

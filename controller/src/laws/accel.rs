//! Law (4): v = J_R# [K_D ξ̃̇ + K_P ξ̃ − J_T Π̈], the J̇ terms neglected; J_R#
//! the damped least-squares inverse (Assumption 1). Theorem 1 gives its
//! region of attraction.

use nalgebra::Vector2;
use vservo_model::linalg::damped_pinv;
use vservo_model::{ArmParams, Law, Scenario};

use crate::law::{ControlLaw, LawInput};

/// Law (4).
#[derive(Debug, Clone, Copy)]
pub struct Accel {
    damping: f64,
}

impl ControlLaw for Accel {
    const LAW: Law = Law::Accel;

    fn new(sc: &Scenario, _model: &ArmParams) -> Self {
        Self {
            damping: sc.controller.damping,
        }
    }

    fn uses_target_motion(&self) -> bool {
        true
    }

    fn torque<const F: usize>(&self, x: &LawInput<'_, F>) -> Option<Vector2<f64>> {
        let v = x.visual?;
        let rhs = v.pd(x.gains) - v.j.jt * v.pi_ddot;
        let acc = damped_pinv(&v.j.jr, self.damping * self.damping)? * rhs;
        Some(x.computed_torque(acc))
    }
}

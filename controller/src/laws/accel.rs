//! Law (4): v = J_R# [K_D ξ̃̇ + K_P ξ̃ − J_T Π̈], the J̇ terms neglected; J_R#
//! the damped least-squares inverse (Assumption 1). Theorem 1 gives its
//! region of attraction.

use vservo_model::{Law, Scenario};

use crate::law::{ArmStep, ControlLaw, Joints};

/// Law (4).
#[derive(Debug, Clone, Copy)]
pub struct Accel {
    damping: f64,
}

impl ControlLaw for Accel {
    const LAW: Law = Law::Accel;

    fn new(sc: &Scenario) -> Self {
        Self {
            damping: sc.controller.damping,
        }
    }

    fn uses_target_motion(&self) -> bool {
        true
    }

    fn torque<A: ArmStep>(&self, x: &A) -> Option<Joints> {
        let img = x.image()?;
        let rhs = img.pd(x.gains()) - x.jt_pi_ddot();
        let acc = x.solve(&rhs, self.damping)?;
        Some(x.computed_torque(&acc))
    }
}

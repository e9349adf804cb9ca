//! Law (2): computed torque in feature space,
//! v = J_R⁺ [K_D ξ̃̇ + K_P ξ̃ − J_T Π̈ − J̇_R q̇ − J̇_T Π̇], with J_R⁺ damped only
//! where σ_min(J_R) falls below σ_0.

use vservo_model::{Law, Scenario};

use crate::law::{ArmStep, ControlLaw, Joints};

/// Law (2).
#[derive(Debug, Clone, Copy)]
pub struct Full {
    damping: f64,
    sigma0: f64,
}

impl ControlLaw for Full {
    const LAW: Law = Law::Full;

    fn new(sc: &Scenario) -> Self {
        Self {
            damping: sc.controller.damping,
            sigma0: sc.controller.sigma0,
        }
    }

    fn uses_target_motion(&self) -> bool {
        true
    }

    fn torque<A: ArmStep>(&self, x: &A) -> Option<Joints> {
        let img = x.image()?;
        let [jr_dot_qd, jt_dot_pi_dot] = x.jdot_terms();
        let rhs = img.pd(x.gains()) - x.jt_pi_ddot() - jr_dot_qd - jt_dot_pi_dot;
        let acc = x.solve_variable(&rhs, self.damping, self.sigma0)?;
        Some(x.computed_torque(&acc))
    }
}

//! Law (2): computed torque in feature space,
//! v = J_R⁺ [K_D ξ̃̇ + K_P ξ̃ − J_T Π̈ − J̇_R q̇ − J̇_T Π̇], with J_R⁺ damped only
//! where σ_min(J_R) falls below σ_0.

use nalgebra::Vector2;
use vservo_model::linalg::variable_damped_pinv;
use vservo_model::{ArmParams, ImageJacobian, Law, Scenario};

use crate::law::{ControlLaw, LawInput};

/// Law (2).
#[derive(Debug, Clone, Copy)]
pub struct Full {
    damping: f64,
    sigma0: f64,
}

impl ControlLaw for Full {
    const LAW: Law = Law::Full;

    fn new(sc: &Scenario, _model: &ArmParams) -> Self {
        Self {
            damping: sc.controller.damping,
            sigma0: sc.controller.sigma0,
        }
    }

    fn uses_target_motion(&self) -> bool {
        true
    }

    fn torque<const F: usize>(&self, x: &LawInput<'_, F>) -> Option<Vector2<f64>> {
        let v = x.visual?;
        let pd = v.pd(x.gains);
        // J̇ comes from the rate of the four image points, whatever F is.
        let j4 = ImageJacobian::<4>::from_points(&v.points, v.k_hat, v.phi, &v.jp);
        let pts_dot = j4.jr * x.qd + j4.jt * v.pi_dot;
        let jd = ImageJacobian::<F>::derivative(
            &pts_dot,
            v.k_hat,
            v.phi,
            x.qd[0] + x.qd[1],
            &v.jp,
            &x.model.jacobian_dot(&x.q, &x.qd),
        );
        let rhs = pd - v.j.jt * v.pi_ddot - jd.jr * x.qd - jd.jt * v.pi_dot;
        let acc = variable_damped_pinv(&v.j.jr, self.damping, self.sigma0)? * rhs;
        Some(x.computed_torque(acc))
    }
}

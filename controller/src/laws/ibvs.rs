//! Baseline `ibvs`: the classic kinematic image-based visual servo (ViSP's
//! `vpServo` eye-in-hand with joint velocities, Corke's `IBVS`), run on the
//! dynamic arm through a joint-velocity loop:
//! q̇_r = J_R# (λ ξ̃ − J_T Π̇̂), u = f̂1(q, q̇) + M̂(q) K_v (q̇_r − q̇).
//!
//! λ (`controller.ibvs_lambda`, default 10 1/s) sets the image loop, K_v
//! (`controller.ibvs_kv`, default 100 1/s) the joint-velocity loop, ten
//! times faster so the outer loop sees the velocity it asks for. The
//! feed-forward −J_T Π̇̂ (`controller.ibvs_feedforward`, default on) uses the
//! scenario's target-motion source; without it the law is the textbook one
//! for a target at rest and lags a moving target by about ‖ξ̇‖/λ. No stability
//! certificate is claimed for it here.

use nalgebra::Vector2;
use vservo_model::linalg::damped_pinv;
use vservo_model::{ArmParams, Law, Scenario};

use crate::law::{ControlLaw, LawInput};

/// Kinematic IBVS with a joint-velocity inner loop.
#[derive(Debug, Clone, Copy)]
pub struct Ibvs {
    damping: f64,
    lambda: f64,
    kv: f64,
    feedforward: bool,
}

impl ControlLaw for Ibvs {
    const LAW: Law = Law::Ibvs;

    fn new(sc: &Scenario, _model: &ArmParams) -> Self {
        let c = &sc.controller;
        Self {
            damping: c.damping,
            lambda: c.ibvs_lambda,
            kv: c.ibvs_kv,
            feedforward: c.ibvs_feedforward,
        }
    }

    fn uses_target_motion(&self) -> bool {
        self.feedforward
    }

    fn torque<const F: usize>(&self, x: &LawInput<'_, F>) -> Option<Vector2<f64>> {
        let v = x.visual?;
        let mut task = v.err * self.lambda;
        if self.feedforward {
            task -= v.j.jt * v.pi_dot;
        }
        let qd_ref = damped_pinv(&v.j.jr, self.damping * self.damping)? * task;
        Some(x.computed_torque((qd_ref - x.qd) * self.kv))
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{SVector, Vector2};
    use vservo_model::{ImageJacobian, Scenario, TargetPoints};

    use super::*;
    use crate::law::{Gains, Visual};

    fn visual(sc: &Scenario, q: Vector2<f64>, err: SVector<f64, 2>) -> Visual<2> {
        let arm = sc.arm();
        let jp = arm.jacobian(&q);
        let pts = SVector::<f64, 4>::new(10.0, 5.0, -8.0, 3.0);
        let k = 1000.0;
        Visual {
            points: pts,
            k_hat: k,
            phi: q[0] + q[1],
            jp,
            j: ImageJacobian::<2>::from_points(&pts, k, q[0] + q[1], &jp),
            err,
            xi_dot: SVector::zeros(),
            pi_dot: TargetPoints::zeros(),
            pi_ddot: TargetPoints::zeros(),
        }
    }

    #[test]
    fn the_joint_velocity_loop_tracks_the_image_loop_reference() {
        let sc = Scenario::load("certified").unwrap();
        let model = sc.arm();
        let law = Ibvs::new(&sc, &model);
        let q = Vector2::new(0.3, 2.0);
        let err = SVector::<f64, 2>::new(4.0, -2.0);
        let v = visual(&sc, q, err);
        let g = Gains::from_kappa(10.0, 4.0, 3.0);
        let input = |qd: Vector2<f64>| LawInput {
            q,
            qd,
            model: &model,
            gains: g,
            visual: Some(&v),
            truth: None,
        };
        // q̇_r = J_R# λ ξ̃ (the target at rest); at q̇ = q̇_r the inner loop
        // asks for no acceleration, so u is the bias torque alone.
        let pinv = damped_pinv(&v.j.jr, sc.controller.damping.powi(2)).unwrap();
        let qd_ref = pinv * err * sc.controller.ibvs_lambda;
        let u = law.torque(&input(qd_ref)).unwrap();
        let bias = model.bias_torque(&q, &qd_ref);
        assert!((u - bias).norm() < 1e-9 * bias.norm().max(1.0), "{u} vs {bias}");
        // At rest it accelerates towards q̇_r: u − f̂1 = M̂ K_v q̇_r.
        let u0 = law.torque(&input(Vector2::zeros())).unwrap();
        let want = model.mass_matrix(&q) * qd_ref * sc.controller.ibvs_kv;
        assert!((u0 - want).norm() < 1e-9 * want.norm(), "{u0} vs {want}");
        // Without features it gives nothing (the controller holds).
        let none = LawInput {
            visual: None,
            ..input(Vector2::zeros())
        };
        assert!(law.torque(&none).is_none());
    }
}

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

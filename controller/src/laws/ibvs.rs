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

use vservo_model::{Law, Scenario};

use crate::law::{ArmStep, ControlLaw, Joints};

/// Kinematic IBVS with a joint-velocity inner loop.
#[derive(Debug, Clone, Copy)]
pub struct Ibvs {
    lambda: f64,
    servo: VelocityLoop,
}

impl ControlLaw for Ibvs {
    const LAW: Law = Law::Ibvs;

    fn new(sc: &Scenario) -> Self {
        let c = &sc.controller;
        Self {
            lambda: c.ibvs_lambda,
            servo: VelocityLoop {
                damping: c.damping,
                kv: c.ibvs_kv,
                feedforward: c.ibvs_feedforward,
            },
        }
    }

    fn uses_target_motion(&self) -> bool {
        self.servo.feedforward
    }

    fn torque<A: ArmStep>(&self, x: &A) -> Option<Joints> {
        let img = x.image()?;
        self.servo.torque(x, &(img.err * self.lambda))
    }
}

/// The joint-velocity loop under an image-based servo, shared by the IBVS
/// laws: q̇_r = J_R# (λ ξ̃ − J_T Π̇̂), u = f̂1 + M̂ K_v (q̇_r − q̇).
#[derive(Debug, Clone, Copy)]
pub(crate) struct VelocityLoop {
    /// ς of J_R#.
    pub damping: f64,
    /// K_v (1/s).
    pub kv: f64,
    /// Whether −J_T Π̇̂ is fed forward.
    pub feedforward: bool,
}

impl VelocityLoop {
    /// The torque for the image loop's demand λ ξ̃ (px/s).
    pub fn torque<A: ArmStep>(&self, x: &A, demand: &crate::law::Feats) -> Option<Joints> {
        let mut task = *demand;
        if self.feedforward {
            task -= x.jt_pi_dot();
        }
        let qd_ref = x.solve(&task, self.damping)?;
        Some(x.computed_torque(&((qd_ref - x.qd()) * self.kv)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::Feats;
    use crate::laws::test_arm::TestArm;

    #[test]
    fn the_joint_velocity_loop_tracks_the_image_loop_reference() {
        let sc = Scenario::load("certified").unwrap();
        let law = Ibvs::new(&sc);
        let mut err = Feats::zeros();
        err[0] = 4.0;
        err[1] = -2.0;
        let arm = TestArm::new(err);
        // q̇_r = J_R# (λ ξ̃ − J_T Π̇̂); at q̇ = q̇_r the inner loop asks for no
        // acceleration, so u is the bias torque alone.
        let qd_ref = arm
            .solve(&(err * sc.controller.ibvs_lambda - arm.jt_pi_dot()), sc.controller.damping)
            .unwrap();
        let at_ref = arm.moving(qd_ref);
        let u = law.torque(&at_ref).unwrap();
        let bias = at_ref.computed_torque(&Joints::zeros());
        assert!((u - bias).norm() < 1e-9 * bias.norm().max(1.0), "{u} vs {bias}");
        // At rest it accelerates towards q̇_r: u − f̂1 = M̂ K_v q̇_r.
        let u0 = law.torque(&arm).unwrap();
        let want = arm.computed_torque(&(qd_ref * sc.controller.ibvs_kv));
        assert!((u0 - want).norm() < 1e-9 * want.norm(), "{u0} vs {want}");
        // Without features it gives nothing (the controller holds).
        assert!(law.torque(&arm.blind()).is_none());
    }
}

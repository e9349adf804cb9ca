//! `ibvs-adaptive`: the kinematic IBVS of [`super::ibvs`] with ViSP's
//! adaptive gain (`vpAdaptiveGain`), λ(‖ξ̃‖) = (λ₀ − λ∞)·exp(−λ'₀‖ξ̃‖/(λ₀ −
//! λ∞)) + λ∞: λ₀ where the error is small, so the servo settles fast and
//! follows a moving target closely, falling to λ∞ where the error is large,
//! so a large start-up error does not ask for joint rates the arm cannot
//! give. λ'₀ is the slope −dλ/d‖ξ̃‖ at zero. Then
//! q̇_r = J_R# (λ(‖ξ̃‖) ξ̃ − J_T Π̇̂), u = f̂1(q, q̇) + M̂(q) K_v (q̇_r − q̇).
//!
//! Gains in `[controller.ibvs-adaptive]`: `lambda_0` (1/s), `lambda_inf`
//! (1/s), `slope_0` (1/(s·px)), `kv` (1/s), `feedforward`. ViSP writes
//! them for errors in metres on the normalised image plane; here ξ̃ is in
//! pixels, so its λ'₀ is ViSP's divided by the focal length in px. No
//! stability certificate is claimed for it here.

use vservo_model::{Law, Scenario};

use super::ibvs::VelocityLoop;
use crate::law::{ArmStep, ControlLaw, Joints};

/// IBVS with an error-dependent gain, through a joint-velocity loop.
#[derive(Debug, Clone, Copy)]
pub struct IbvsAdaptive {
    lambda_0: f64,
    lambda_inf: f64,
    slope_0: f64,
    servo: VelocityLoop,
}

impl IbvsAdaptive {
    /// λ(‖ξ̃‖) (1/s); a constant λ∞ when λ₀ = λ∞.
    pub fn gain(&self, err_norm: f64) -> f64 {
        let a = self.lambda_0 - self.lambda_inf;
        if a <= 0.0 {
            return self.lambda_inf;
        }
        a * (-self.slope_0 * err_norm / a).exp() + self.lambda_inf
    }
}

impl ControlLaw for IbvsAdaptive {
    const LAW: Law = Law::IbvsAdaptive;

    fn new(sc: &Scenario) -> Self {
        let g = &sc.controller.ibvs_adaptive;
        Self {
            lambda_0: g.lambda_0,
            lambda_inf: g.lambda_inf,
            slope_0: g.slope_0,
            servo: VelocityLoop {
                damping: sc.controller.damping,
                kv: g.kv,
                feedforward: g.feedforward,
            },
        }
    }

    fn uses_target_motion(&self) -> bool {
        self.servo.feedforward
    }

    fn torque<A: ArmStep>(&self, x: &A) -> Option<Joints> {
        let img = x.image()?;
        self.servo
            .torque(x, &(img.err * self.gain(img.err.norm())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::Feats;
    use crate::laws::test_arm::TestArm;

    /// λ₀ at zero error, slope −λ'₀ there, λ∞ far away; the law is `ibvs`
    /// with that gain.
    #[test]
    fn the_gain_falls_from_lambda_0_to_lambda_inf() {
        let sc = Scenario::load("paper").unwrap();
        let law = IbvsAdaptive::new(&sc);
        let g = &sc.controller.ibvs_adaptive;
        assert_eq!(law.gain(0.0), g.lambda_0);
        let h = 1e-6;
        let slope = (law.gain(h) - law.gain(0.0)) / h;
        assert!((slope + g.slope_0).abs() < 1e-4 * g.slope_0, "{slope}");
        assert!((law.gain(1e6) - g.lambda_inf).abs() < 1e-12);
        let mid = law.gain(3.0);
        assert!(g.lambda_inf < mid && mid < g.lambda_0, "{mid}");

        let mut err = Feats::zeros();
        err[0] = 4.0;
        err[1] = -2.0;
        let arm = TestArm::new(err);
        let lambda = law.gain(err.norm());
        let qd_ref = arm
            .solve(&(err * lambda - arm.jt_pi_dot()), sc.controller.damping)
            .unwrap();
        let u = law.torque(&arm).unwrap();
        let want = arm.computed_torque(&(qd_ref * g.kv));
        assert!((u - want).norm() < 1e-9 * want.norm(), "{u} vs {want}");
        assert!(law.torque(&arm.blind()).is_none());
    }
}

//! The laws on a serial arm (SPEC §9): n joints, f = 2 N_p point features,
//! J_R (f × n) evaluated from the measured features, a depth per point and
//! the encoders, with the controller's model of the arm (M, c, g by
//! Newton–Euler). Laws `simplified` (5), `ibvs` and `kelly-pd`; the others
//! are refused when the scenario is loaded.
//!
//! Depth (`controller.depth`): `desired`, each point's depth at the desired
//! view (ViSP's DESIRED interaction matrix), or `oracle`, the true depth
//! from the ground truth (analysis only).

use nalgebra::{SVector, Vector3};
use vservo_model::Law;
use vservo_model::Scenario;
use vservo_model::eye_in_hand::{ImageJacobianR, MAX_FEATURES, MAX_POINTS, PinholeCamera};
use vservo_model::scenario::DepthSource;
use vservo_model::serial::{JointMatrix, JointVector, SerialArm};
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque, padded};

use crate::law::Gains;

pub use vservo_model::serial_scenario::SERIAL_LAWS;

/// A feature vector of a serial arm (u, v per point, zero past f).
type Xi = SVector<f64, MAX_FEATURES>;

/// The controller of a serial arm.
pub struct SerialController {
    law: Law,
    arm: SerialArm,
    camera: PinholeCamera,
    n: usize,
    f: usize,
    gains: Gains,
    damping: f64,
    ibvs_lambda: f64,
    ibvs_kv: f64,
    kelly_kp: f64,
    kelly_kv: f64,
    depth: DepthSource,
    xi_d: Xi,
    depth_d: [f64; MAX_POINTS],
    limits: JointVector,
    /// Filtered feature rate: time constant and step.
    alpha: f64,
    dt: f64,
    prev: Option<Xi>,
    rate: Xi,
    last_valid: Option<Xi>,
    last_tau: JointVector,
}

impl SerialController {
    /// The controller of the scenario's serial arm running `law`; None for a
    /// planar scenario.
    pub fn new(sc: &Scenario, law: Law) -> Option<Self> {
        let arm = sc.serial_arm()?;
        let c = &sc.controller;
        let camera = sc.eye_camera();
        let (want, _) = sc.desired_view();
        let desired = sc.desired_camera_in_target().inverse();
        let mut depth_d = [0.0; MAX_POINTS];
        for (d, p) in depth_d.iter_mut().zip(&sc.target.points) {
            *d = (desired * nalgebra::Point3::from(*p)).z;
        }
        let dt = sc.dt();
        Some(Self {
            law,
            n: arm.n(),
            f: want.len(),
            arm,
            camera,
            gains: Gains::from_kappa(c.beta, c.kappa01, c.kappa02),
            damping: c.damping,
            ibvs_lambda: c.ibvs_lambda,
            ibvs_kv: c.ibvs_kv,
            kelly_kp: c.kelly_kp,
            kelly_kv: c.kelly_kv,
            depth: c.depth,
            xi_d: Xi::from_iterator(padded::<MAX_FEATURES>(&want)),
            depth_d,
            limits: sc.serial_torque_limits(),
            alpha: c.rate_filter_tau / (c.rate_filter_tau + dt),
            dt,
            prev: None,
            rate: Xi::zeros(),
            last_valid: None,
            last_tau: JointVector::zeros(),
        })
    }

    /// Whether it reads the ground truth (the `oracle` depth).
    pub fn reads_truth(&self) -> bool {
        self.depth == DepthSource::Oracle
    }

    /// ξ_d (u, v per point).
    pub fn desired(&self) -> &[f64] {
        &self.xi_d.as_slice()[..self.f]
    }

    /// Each point's depth for J_R: at the desired view, or the true one.
    fn depths(&self, q: &JointVector, truth: Option<&GroundTruth>) -> [f64; MAX_POINTS] {
        match (self.depth, truth) {
            (DepthSource::Oracle, Some(t)) => {
                let cam = (self.arm.flange(q) * self.camera.hand_eye).inverse();
                let mut d = [0.0; MAX_POINTS];
                for (i, z) in d.iter_mut().enumerate().take(self.f / 2) {
                    let p = Vector3::new(t.pi[3 * i], t.pi[3 * i + 1], t.pi[3 * i + 2]);
                    *z = (cam * nalgebra::Point3::from(p)).z;
                }
                d
            }
            _ => self.depth_d,
        }
    }

    /// J_R# b = (J_Rᵀ J_R + ς² I)⁻¹ J_Rᵀ b over the arm's n joints.
    fn solve(&self, jr: &ImageJacobianR, b: &Xi) -> Option<JointVector> {
        let mut a: JointMatrix = jr.transpose() * jr;
        for i in 0..self.n {
            a[(i, i)] += self.damping * self.damping;
        }
        // The padding past n is the identity, so the factorisation stays regular.
        for i in self.n..a.nrows() {
            a[(i, i)] = 1.0;
        }
        let rhs: JointVector = jr.transpose() * b;
        a.cholesky().map(|c| c.solve(&rhs))
    }

    /// Computes Torque k from Features k and PlantState k (`truth` for the
    /// `oracle` depth only).
    pub fn step(
        &mut self,
        state: &PlantState,
        features: &Features,
        truth: Option<&GroundTruth>,
        t_ctrl_ns: u64,
        out: &mut Torque,
    ) {
        let n = self.n;
        let mut q = JointVector::zeros();
        let mut qd = JointVector::zeros();
        q.as_mut_slice()[..n].copy_from_slice(&state.q[..n]);
        qd.as_mut_slice()[..n].copy_from_slice(&state.qd[..n]);
        let pts = &features.points[..self.f];
        let usable = features.valid != 0
            && features.count as usize * 2 == self.f
            && pts.iter().all(|v| v.is_finite())
            && q.iter().chain(qd.iter()).all(|v| v.is_finite());
        if usable {
            let xi = Xi::from_iterator(padded::<MAX_FEATURES>(pts));
            if let Some(prev) = self.prev {
                let raw = (xi - prev) / self.dt;
                self.rate = self.alpha * self.rate + (1.0 - self.alpha) * raw;
            }
            self.prev = Some(xi);
            self.last_valid = Some(xi);
        }
        let raw = match (usable, self.last_valid) {
            (true, Some(xi)) => self.law_torque(&q, &qd, &xi, truth),
            _ => None,
        };
        let (tau, saturated, held) = match raw {
            Some(u) if u.iter().all(|v| v.is_finite()) => {
                let mut t = u;
                let mut sat = 0;
                for i in 0..n {
                    let lim = if self.limits[i] > 0.0 {
                        self.limits[i]
                    } else {
                        f64::INFINITY
                    };
                    t[i] = u[i].clamp(-lim, lim);
                    sat |= (t[i] != u[i]) as u32;
                }
                (t, sat, 0)
            }
            // Unusable inputs never become torque: repeat the last command.
            _ => (self.last_tau, 0, 1),
        };
        self.last_tau = tau;
        *out = Torque {
            step: state.step,
            t_pub_ns: state.t_pub_ns,
            t_ctrl_ns,
            tau: padded(&tau.as_slice()[..n]),
            saturated,
            held,
            joints: n as u32,
            ..Torque::default()
        };
    }

    fn law_torque(
        &self,
        q: &JointVector,
        qd: &JointVector,
        xi: &Xi,
        truth: Option<&GroundTruth>,
    ) -> Option<JointVector> {
        let depths = self.depths(q, truth);
        let np = self.f / 2;
        let jr = self
            .camera
            .jacobian_at(&self.arm, q, &xi.as_slice()[..self.f], &depths[..np]);
        let err = self.xi_d - xi;
        let g = self.gains;
        let computed = |acc: JointVector| {
            let mut u = self.arm.mass_matrix(q) * acc + self.arm.bias_torque(q, qd);
            for i in self.n..u.nrows() {
                u[i] = 0.0;
            }
            u
        };
        match self.law {
            // Law (5): v = J_R# [K_P ξ̃ + K_D ξ̃̇], ξ̃̇ = −ξ̇ for a constant ξ_d.
            Law::Simplified => {
                let acc = self.solve(&jr, &(err * g.kp - self.rate * g.kd))?;
                Some(computed(acc))
            }
            // q̇_r = J_R# λ ξ̃, then the joint-velocity loop.
            Law::Ibvs => {
                let qd_ref = self.solve(&jr, &(err * self.ibvs_lambda))?;
                Some(computed((qd_ref - qd) * self.ibvs_kv))
            }
            // u = J_Rᵀ K_p ξ̃ − K_v q̇ + g(q).
            Law::KellyPd => {
                let mut u: JointVector = jr.transpose() * err * self.kelly_kp - qd * self.kelly_kv
                    + self.arm.gravity_torque(q);
                for i in self.n..u.nrows() {
                    u[i] = 0.0;
                }
                Some(u)
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At the desired view and at rest the simplified law only holds the
    /// arm against gravity.
    #[test]
    fn at_the_goal_the_torque_is_gravity() {
        let sc = Scenario::load("puma560-3pt").unwrap();
        let mut c = SerialController::new(&sc, Law::Simplified).unwrap();
        let q = sc.nominal_q(0.0, &sc.serial_q0()).unwrap();
        let mut st = PlantState {
            joints: 6,
            ..Default::default()
        };
        st.q = padded(&q.as_slice()[..6]);
        let f = Features {
            points: padded(c.desired()),
            valid: 1,
            count: 3,
            ..Default::default()
        };
        let mut out = Torque::default();
        c.step(&st, &f, None, 0, &mut out);
        let g = sc.serial_arm().unwrap().gravity_torque(&q);
        for i in 0..6 {
            assert!(
                (out.tau[i] - g[i]).abs() < 1e-9,
                "{i}: {} vs {}",
                out.tau[i],
                g[i]
            );
        }
        assert_eq!((out.joints, out.held), (6, 0));
        // Invalid features repeat the last torque.
        let mut again = Torque::default();
        c.step(&st, &Features::default(), None, 0, &mut again);
        assert_eq!((again.tau, again.held), (out.tau, 1));
    }
}

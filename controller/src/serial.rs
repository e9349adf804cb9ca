//! The laws on a serial arm (SPEC §9): n joints, f = 2 N_p point features,
//! J_R (f × n) and J_T (f × 3 N_p) evaluated from the measured features, a
//! depth per point and the encoders, with the controller's model of the arm
//! (M, c, g by Newton–Euler). Laws `full` (2), `accel` (4), `simplified`
//! (5), `ibvs`, `kelly-pd`, and `task-ct`: computed torque in the camera's
//! full 6-D pose task space, its reference (the desired camera pose on the
//! moving target, with its velocity and acceleration) known exactly from
//! the target's trajectory, through kinematics whose link lengths are off
//! by `controller.task_ct_length_error` — the calibration a visual servo
//! does without.
//!
//! Depth (`controller.depth`): `desired`, each point's depth at the desired
//! view (ViSP's DESIRED interaction matrix); `pose`, the depth of the
//! camera pose fitted to the measured points and the target's known
//! geometry (Gauss–Newton seeded by the last fit, the desired pose at
//! first; a failed fit keeps the last); or `oracle`, the true depth from
//! the ground truth (analysis only).
//!
//! Target motion (`controller.target_motion`) for laws (2) and (4): the
//! `estimator` back-projects each measured point into the world at its
//! depth through the encoders' forward kinematics and filters the 3 N_p
//! coordinates ([`CaKalman`]); `oracle` reads Π, Π̇, Π̈ from the ground
//! truth. Law (2)'s J̇_R q̇ + J̇_T Π̇ is the central difference of the
//! analytic J along (q̇, Π̇) at the estimated points (SPEC §9).

use nalgebra::{SVector, Vector3};
use vservo_model::Law;
use vservo_model::Scenario;
use vservo_model::eye_in_hand::{ImageJacobianR, MAX_FEATURES, MAX_POINTS, PinholeCamera};
use vservo_model::scenario::{DepthSource, FeatureRate, TargetMotionSource};
use vservo_model::serial::{JointMatrix, JointVector, SerialArm};
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque, padded};

use crate::law::Gains;
use crate::target::CaKalman;

pub use vservo_model::serial_scenario::serial_laws;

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
    /// The target's points in its own frame, for the pose fit.
    target_points: [Vector3<f64>; MAX_POINTS],
    /// The last fitted camera pose in the target frame, and its depths.
    fit: nalgebra::Isometry3<f64>,
    depth_fit: [f64; MAX_POINTS],
    limits: JointVector,
    /// Filtered feature rate: time constant and step.
    alpha: f64,
    dt: f64,
    prev: Option<Xi>,
    rate: Xi,
    last_valid: Option<Xi>,
    last_tau: JointVector,
    source: TargetMotionSource,
    feature_rate: FeatureRate,
    estimator: CaKalman,
    task: Option<TaskSpace>,
}

/// What `task-ct` works with.
struct TaskSpace {
    /// The kinematics it believes (lengths off by the calibration error).
    kin: SerialArm,
    /// The scenario: the target's pose trajectory, known exactly.
    scenario: Scenario,
    /// The camera's desired pose in the target frame.
    desired: nalgebra::Isometry3<f64>,
    damping: f64,
}

/// Π, Π̇, Π̈ of a serial arm's target points as the controller has them.
#[derive(Debug, Clone, Copy)]
struct PointsEstimate {
    p: [Vector3<f64>; MAX_POINTS],
    pd: [Vector3<f64>; MAX_POINTS],
    pdd: [Vector3<f64>; MAX_POINTS],
}

/// The time step of the central difference for J̇ (s): the motion over it
/// is a few µm, far inside J's curvature, far above rounding.
const JDOT_H: f64 = 1e-4;

impl SerialController {
    /// The controller of the scenario's serial arm running `law`; None for a
    /// planar scenario.
    pub fn new(sc: &Scenario, law: Law) -> Option<Self> {
        let arm = sc.serial_arm()?;
        let arm_for_task = arm.clone();
        let c = &sc.controller;
        let camera = sc.eye_camera();
        let (want, _) = sc.desired_view();
        let desired = sc.desired_camera_in_target().inverse();
        let mut depth_d = [0.0; MAX_POINTS];
        for (d, p) in depth_d.iter_mut().zip(&sc.target.points) {
            *d = (desired * nalgebra::Point3::from(*p)).z;
        }
        let dt = sc.dt();
        let mut target_points = [Vector3::zeros(); MAX_POINTS];
        for (t, p) in target_points.iter_mut().zip(&sc.target.points) {
            *t = Vector3::from(*p);
        }
        Some(Self {
            target_points,
            fit: desired.inverse(),
            depth_fit: depth_d,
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
            source: c.target_motion,
            feature_rate: c.feature_rate,
            estimator: CaKalman::new(
                3 * sc.target.points.len(),
                dt,
                c.estimator_jerk_psd,
                c.estimator_meas_sigma,
            ),
            task: (law == Law::TaskCt).then(|| TaskSpace {
                kin: arm_for_task.with_lengths_scaled(1.0 + c.task_ct_length_error),
                scenario: sc.clone(),
                desired: sc.desired_camera_in_target(),
                damping: c.task_ct_damping,
            }),
        })
    }

    /// Whether the law feeds the target's motion forward (laws (2), (4), or
    /// any law on the model feature rate).
    pub fn uses_target_motion(&self) -> bool {
        matches!(self.law, Law::Full | Law::Accel) || self.feature_rate == FeatureRate::Model
    }

    /// Where Π̇, Π̈ come from, for the report.
    pub fn target_motion(&self) -> &'static str {
        if self.task.is_some() {
            // Its reference is the target's trajectory itself.
            "oracle"
        } else if self.uses_target_motion() {
            self.source.name()
        } else {
            "none"
        }
    }

    /// Whether it reads the ground truth (the `oracle` depth or target
    /// motion).
    pub fn reads_truth(&self) -> bool {
        self.depth == DepthSource::Oracle
            || (self.uses_target_motion() && self.source == TargetMotionSource::Oracle)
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
            (DepthSource::Pose, _) => self.depth_fit,
            _ => self.depth_d,
        }
    }

    /// Refits the camera pose to fresh features (`depth = "pose"`).
    fn refit(&mut self, xi: &Xi) {
        let np = self.f / 2;
        let pts = &self.target_points[..np];
        if let Some(t) = self
            .camera
            .fit_pose(pts, &xi.as_slice()[..self.f], &self.fit)
        {
            let to_cam = t.inverse();
            let mut d = [0.0; MAX_POINTS];
            for (z, p) in d.iter_mut().zip(pts) {
                *z = (to_cam * nalgebra::Point3::from(*p)).z;
            }
            self.fit = t;
            self.depth_fit = d;
        }
    }

    /// Which depth it uses, for the report.
    pub fn depth_name(&self) -> &'static str {
        self.depth.name()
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
            if self.depth == DepthSource::Pose {
                self.refit(&xi);
            }
        }
        let estimating = self.uses_target_motion() && self.source == TargetMotionSource::Estimator;
        // Each point's depth, evaluated once a step for the estimator and J_R.
        let depths =
            (usable && (estimating || self.task.is_none())).then(|| self.depths(&q, truth));
        if estimating {
            // The estimator sees only fresh measurements; over a gap it predicts.
            match (self.last_valid, &depths) {
                (Some(xi), Some(depths)) => {
                    let np = self.f / 2;
                    let pts = self.camera.back_project(
                        &self.arm,
                        &q,
                        &xi.as_slice()[..self.f],
                        &depths[..np],
                    );
                    let mut flat = [0.0; 3 * MAX_POINTS];
                    for (i, p) in pts.iter().enumerate().take(np) {
                        flat[3 * i..3 * i + 3].copy_from_slice(p.as_slice());
                    }
                    self.estimator.update(&flat[..3 * np]);
                }
                _ => self.estimator.predict(),
            }
        }
        let raw = match (usable, self.last_valid, &self.task) {
            // Task space does not look at the image.
            (_, _, Some(task)) if q.iter().chain(qd.iter()).all(|v| v.is_finite()) => {
                self.task_torque(task, &q, &qd, state.step as f64 * self.dt)
            }
            (true, Some(xi), None) => depths
                .as_ref()
                .and_then(|d| self.law_torque(&q, &qd, &xi, d, truth)),
            _ => None,
        };
        *out = crate::torque::command(
            raw.as_ref().map(|u| u.as_slice()),
            &self.limits.as_slice()[..n],
            &mut self.last_tau.as_mut_slice()[..n],
            state,
            t_ctrl_ns,
        );
    }

    fn law_torque(
        &self,
        q: &JointVector,
        qd: &JointVector,
        xi: &Xi,
        depths: &[f64; MAX_POINTS],
        truth: Option<&GroundTruth>,
    ) -> Option<JointVector> {
        let np = self.f / 2;
        let jr = self
            .camera
            .jacobian_at(&self.arm, q, &xi.as_slice()[..self.f], &depths[..np]);
        let err = self.xi_d - xi;
        let g = self.gains;
        let motion = self
            .uses_target_motion()
            .then(|| self.points_estimate(truth));
        let jt = motion.map(|_| {
            self.camera
                .jacobian_t_at(&self.arm, q, &xi.as_slice()[..self.f], &depths[..np])
        });
        // J_T times a stack of point vectors.
        let jt_times = |v: &[Vector3<f64>; MAX_POINTS]| {
            let mut out = Xi::zeros();
            if let Some(jt) = &jt {
                for i in 0..np {
                    let r = jt[i] * v[i];
                    out[2 * i] = r[0];
                    out[2 * i + 1] = r[1];
                }
            }
            out
        };
        let xi_rate = match (self.feature_rate, &motion) {
            (FeatureRate::Model, Some(m)) => jr * qd + jt_times(&m.pd),
            _ => self.rate,
        };
        let computed = |acc: JointVector| {
            let mut u = self.arm.computed_torque(q, qd, &acc);
            for i in self.n..u.nrows() {
                u[i] = 0.0;
            }
            u
        };
        match self.law {
            // Law (5): v = J_R# [K_P ξ̃ + K_D ξ̃̇], ξ̃̇ = −ξ̇ for a constant ξ_d.
            Law::Simplified => {
                let acc = self.solve(&jr, &(err * g.kp - xi_rate * g.kd))?;
                Some(computed(acc))
            }
            // Law (4): v = J_R# [K_P ξ̃ + K_D ξ̃̇ − J_T Π̈].
            Law::Accel => {
                let m = motion?;
                let rhs = err * g.kp - xi_rate * g.kd - jt_times(&m.pdd);
                Some(computed(self.solve(&jr, &rhs)?))
            }
            // Law (2): v = J_R# [K_P ξ̃ + K_D ξ̃̇ − J_T Π̈ − J̇_R q̇ − J̇_T Π̇].
            Law::Full => {
                let m = motion?;
                let rhs =
                    err * g.kp - xi_rate * g.kd - jt_times(&m.pdd) - self.jdot_times(q, qd, &m);
                Some(computed(self.solve(&jr, &rhs)?))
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
            // Task space does not look at the image: `task_torque`.
            Law::TaskCt => None,
        }
    }

    /// `task-ct`: u = M J# (a_d + K_D ė + K_P e − J̇ q̇) + c + g on the
    /// camera's pose (position, and the axis-angle of R_d Rᵀ), J the
    /// geometric Jacobian of the camera frame in the world.
    fn task_torque(
        &self,
        task: &TaskSpace,
        q: &JointVector,
        qd: &JointVector,
        t: f64,
    ) -> Option<JointVector> {
        let m = task.scenario.target_motion_at(t);
        let he = &self.camera.hand_eye;
        let goal = m.frame * task.desired;
        // The desired camera rides on the target frame.
        let r = goal.translation.vector - m.frame.translation.vector;
        let v_d = m.velocity + m.omega.cross(&r);
        let a_d = m.acceleration + m.alpha.cross(&r) + m.omega.cross(&m.omega.cross(&r));
        let pose = task.kin.flange(q) * he;
        let e_p = goal.translation.vector - pose.translation.vector;
        let e_o = (goal.rotation * pose.rotation.inverse()).scaled_axis();
        let j = task.kin.jacobian(q, he);
        let twist = j * qd;
        let (v, w) = (twist.fixed_rows::<3>(0), twist.fixed_rows::<3>(3));
        // J̇ q̇ by a central difference of J along q̇.
        let jd_qd = (task.kin.jacobian(&(q + qd * JDOT_H), he)
            - task.kin.jacobian(&(q - qd * JDOT_H), he))
            * qd
            / (2.0 * JDOT_H);
        let g = self.gains;
        let mut a = nalgebra::Vector6::zeros();
        a.fixed_rows_mut::<3>(0)
            .copy_from(&(a_d + (v_d - v) * g.kd + e_p * g.kp));
        a.fixed_rows_mut::<3>(3)
            .copy_from(&(m.alpha + (m.omega - w) * g.kd + e_o * g.kp));
        a -= jd_qd;
        // J# a = Jᵀ (J Jᵀ + ς² I)⁻¹ a over the arm's n columns.
        let mut jjt = j * j.transpose();
        for i in 0..6 {
            jjt[(i, i)] += task.damping * task.damping;
        }
        let acc: JointVector = j.transpose() * jjt.cholesky()?.solve(&a);
        let mut u = self.arm.computed_torque(q, qd, &acc);
        for i in self.n..u.nrows() {
            u[i] = 0.0;
        }
        Some(u)
    }

    /// Π, Π̇, Π̈ from the estimator or the ground truth.
    fn points_estimate(&self, truth: Option<&GroundTruth>) -> PointsEstimate {
        let mut e = PointsEstimate {
            p: [Vector3::zeros(); MAX_POINTS],
            pd: [Vector3::zeros(); MAX_POINTS],
            pdd: [Vector3::zeros(); MAX_POINTS],
        };
        for i in 0..self.f / 2 {
            for c in 0..3 {
                let k = 3 * i + c;
                let (p, pd, pdd) = match (self.source, truth) {
                    (TargetMotionSource::Oracle, Some(t)) => (t.pi[k], t.pi_dot[k], t.pi_ddot[k]),
                    _ => {
                        let x = self.estimator.coordinate(k);
                        (x[0], x[1], x[2])
                    }
                };
                e.p[i][c] = p;
                e.pd[i][c] = pd;
                e.pdd[i][c] = pdd;
            }
        }
        e
    }

    /// J̇_R q̇ + J̇_T Π̇ = d/dt (J) · (q̇, Π̇): the central difference of the
    /// model's J along the motion, applied to it.
    fn jdot_times(&self, q: &JointVector, qd: &JointVector, m: &PointsEstimate) -> Xi {
        let np = self.f / 2;
        self.camera
            .jacobian_dot_times(&self.arm, q, qd, &m.p[..np], &m.pd[..np], JDOT_H)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At the desired view and at rest laws (2), (4) and (5) only hold the
    /// arm against gravity.
    #[test]
    fn at_the_goal_the_torque_is_gravity() {
        for law in [Law::Simplified, Law::Full, Law::Accel] {
            at_the_goal(law);
        }
    }

    fn at_the_goal(law: Law) {
        let sc = Scenario::load("puma560-3pt").unwrap();
        let mut c = SerialController::new(&sc, law).unwrap();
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
                "{}, joint {i}: {} vs {}",
                law.name(),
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

    /// J̇ (q̇, Π̇) is the second derivative of the features along a motion
    /// of constant rates: a second difference of the projection agrees.
    #[test]
    fn j_dot_times_the_motion_is_the_features_second_derivative() {
        let sc = Scenario::load("puma560-3pt").unwrap();
        let c = SerialController::new(&sc, Law::Full).unwrap();
        let q = sc.nominal_q(0.0, &sc.serial_q0()).unwrap();
        let mut qd = JointVector::zeros();
        qd.as_mut_slice()[..6].copy_from_slice(&[0.3, -0.2, 0.25, 0.4, -0.35, 0.5]);
        let m = sc.target_motion_at(4.0);
        let est = PointsEstimate {
            p: m.p,
            pd: m.pd.map(|v| v * 5.0),
            pdd: m.pdd,
        };
        let got = c.jdot_times(&q, &qd, &est);
        let h = 1e-4;
        let at = |s: f64| {
            let pts: Vec<_> = (0..3).map(|i| est.p[i] + est.pd[i] * s).collect();
            c.camera.view(&c.arm, &(q + qd * s), &pts).features
        };
        let want = (at(h) - 2.0 * at(0.0) + at(-h)) / (h * h);
        for r in 0..6 {
            assert!(
                (got[r] - want[r]).abs() < 1e-3 * (1.0 + want[r].abs()),
                "row {r}: {} against {}",
                got[r],
                want[r]
            );
        }
        assert!(
            got.norm() > 1.0,
            "a motion that bends the image: {}",
            got.norm()
        );
    }

    /// `depth = "pose"`: one image away from the desired view gives each
    /// point's true depth.
    #[test]
    fn the_pose_depth_is_the_true_depth() {
        let mut sc = Scenario::load("puma560-3pt").unwrap();
        sc.controller.depth = DepthSource::Pose;
        let mut c = SerialController::new(&sc, Law::Simplified).unwrap();
        let mut q = sc.nominal_q(0.0, &sc.serial_q0()).unwrap();
        q[0] += 0.02;
        q[3] -= 0.03;
        q[4] += 0.015;
        let m = sc.target_motion_at(0.0);
        let v = c.camera.view(&c.arm, &q, &m.p[..3]);
        let st = PlantState {
            joints: 6,
            q: padded(&q.as_slice()[..6]),
            ..Default::default()
        };
        let f = Features {
            points: padded(&v.features.as_slice()[..6]),
            valid: 1,
            count: 3,
            ..Default::default()
        };
        let before = c.depths(&q, None);
        c.step(&st, &f, None, 0, &mut Torque::default());
        let after = c.depths(&q, None);
        for i in 0..3 {
            assert!(
                (after[i] - v.depth[i]).abs() < 1e-9,
                "point {i}: {} vs {}",
                after[i],
                v.depth[i]
            );
            assert!(
                (before[i] - v.depth[i]).abs() > 1e-4,
                "the desired depth differs"
            );
        }
        assert_eq!(c.depth_name(), "pose");
    }
}

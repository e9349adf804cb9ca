//! A serial arm's controller core (SPEC §9), behind [`ArmStep`] for every
//! law of `laws/`: n joints, f = 2 N_p point features, J_R (f × n) and J_T
//! (f × 3 N_p) evaluated from the measured features, a depth per point and
//! the encoders, with the controller's model of the arm (M, c, g by
//! Newton–Euler). Its task for `task-ct` is computed torque in the camera's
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

use nalgebra::{SVector, Vector3, Vector6};
use vservo_model::Law;
use vservo_model::Scenario;
use vservo_model::eye_in_hand::{ImageJacobianR, MAX_FEATURES, MAX_POINTS, PinholeCamera};
use vservo_model::scenario::{DepthSource, FeatureRate, TargetMotionSource};
use vservo_model::serial::{JointMatrix, JointVector, SerialArm};
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque, padded};

use crate::arms::ArmCore;
use crate::info::ControllerInfo;
use crate::law::{ArmStep, Feats, Gains, Image, Joints, TaskTerms};
use crate::laws::AnyLaw;
use crate::limits::LimitGuard;
use crate::target::CaKalman;

/// A feature vector of a serial arm (u, v per point, zero past f).
type Xi = SVector<f64, MAX_FEATURES>;

/// The controller of a serial arm.
pub struct SerialController {
    info: ControllerInfo,
    law: AnyLaw,
    arm: SerialArm,
    camera: PinholeCamera,
    n: usize,
    f: usize,
    gains: Gains,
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
    null_space: NullSpace,
    guard: LimitGuard,
}

/// The term that keeps a redundant arm's self-motion bounded and its
/// joints off their position limits: q̈ += N (−K_n q̇ − K_p,n (q − q_0) +
/// K_l d), d the depth inside a limit's band ([`LimitGuard::push`]), N the
/// projector onto the null space of the Jacobian the law servoes (J_R, or
/// the camera's pose Jacobian for `task-ct`). J N = 0, so the features
/// (or the task) move as without it; it acts only where that Jacobian has
/// fewer rows than the arm has joints.
#[derive(Debug, Clone, Copy)]
struct NullSpace {
    damping: f64,
    stiffness: f64,
    q0: JointVector,
}

/// v − Aᵀ (A Aᵀ)⁻¹ A v, the part of `v` that A (its first `rows` rows)
/// does not see; zero where A Aᵀ is singular (a Jacobian short of rank).
fn null_space_part<const R: usize>(
    a: &nalgebra::SMatrix<f64, R, { vservo_model::serial::MAX_JOINTS }>,
    rows: usize,
    v: &JointVector,
) -> JointVector {
    let mut g = a * a.transpose();
    for i in rows..R {
        g[(i, i)] = 1.0;
    }
    g.cholesky().map_or(JointVector::zeros(), |c| {
        v - a.transpose() * c.solve(&(a * v))
    })
}

/// What `task-ct` works with.
struct TaskSpace {
    /// The kinematics it believes (lengths off by the calibration error).
    kin: SerialArm,
    /// The scenario: the target's pose trajectory, known exactly.
    scenario: Scenario,
    /// The camera's desired pose in the target frame.
    desired: nalgebra::Isometry3<f64>,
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
        let c = &sc.controller;
        let any = AnyLaw::new(law, sc);
        let task = any.task_length_error().map(|e| TaskSpace {
            kin: arm.with_lengths_scaled(1.0 + e),
            scenario: sc.clone(),
            desired: sc.desired_camera_in_target(),
        });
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
        let mut c = Self {
            info: ControllerInfo::of(sc, law),
            target_points,
            fit: desired.inverse(),
            depth_fit: depth_d,
            law: any,
            n: arm.n(),
            f: want.len(),
            arm,
            camera,
            gains: Gains::from_kappa(c.beta, c.kappa01, c.kappa02),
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
            task,
            null_space: NullSpace {
                damping: c.null_space_damping,
                stiffness: c.null_space_stiffness,
                q0: sc.serial_q0(),
            },
            guard: LimitGuard::new(sc),
        };
        c.info.target_motion = c.target_motion();
        c.info.needs_truth = c.reads_truth();
        c.info.depth = Some(c.depth_name());
        Some(c)
    }

    /// Whether the law feeds the target's motion forward (laws (2), (4),
    /// `ibvs` with its feed-forward, or any law on the model feature rate).
    pub fn uses_target_motion(&self) -> bool {
        self.law.uses_target_motion() || self.feature_rate == FeatureRate::Model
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

    /// What the law sees at this step: with `image` (the held features and
    /// their depths), J_R, J_T and the target's motion as the law needs
    /// them; without, the task-space terms only.
    fn step_view<'a>(
        &'a self,
        q: &JointVector,
        qd: &JointVector,
        image: Option<(&Xi, &[f64; MAX_POINTS])>,
        t: f64,
        truth: Option<&GroundTruth>,
    ) -> SerialStep<'a> {
        let mut view = SerialStep {
            core: self,
            q: *q,
            qd: *qd,
            posed: self.arm.posed(q),
            t,
            image: None,
            jr: ImageJacobianR::zeros(),
            jt: None,
            motion: None,
        };
        let Some((xi, depths)) = image else {
            return view;
        };
        let np = self.f / 2;
        let feats = &xi.as_slice()[..self.f];
        view.jr =
            self.camera
                .jacobian_at_frames(&self.arm, &view.posed.frames, feats, &depths[..np]);
        view.motion = self
            .uses_target_motion()
            .then(|| self.points_estimate(truth));
        view.jt = view.motion.map(|_| {
            self.camera
                .jacobian_t_at(&self.arm, q, feats, &depths[..np])
        });
        let xi_dot = match (self.feature_rate, &view.motion) {
            (FeatureRate::Model, Some(m)) => view.jr * qd + view.jt_times(&m.pd),
            _ => self.rate,
        };
        view.image = Some(Image {
            err: self.xi_d - xi,
            xi_dot,
        });
        view
    }

    /// `task-ct`'s terms on the camera's pose (position, and the axis-angle
    /// of R_d Rᵀ), J the geometric Jacobian of the camera frame in the
    /// world, through the kinematics the law believes.
    fn task_terms(&self, task: &TaskSpace, q: &JointVector, qd: &JointVector, t: f64) -> TaskTerms {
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
        let six = |a: Vector3<f64>, b: Vector3<f64>| {
            let mut x = Vector6::zeros();
            x.fixed_rows_mut::<3>(0).copy_from(&a);
            x.fixed_rows_mut::<3>(3).copy_from(&b);
            x
        };
        TaskTerms {
            e: six(e_p, e_o),
            e_dot: six(v_d - v, m.omega - w),
            a_d: six(a_d, m.alpha),
            jdot_qd: jd_qd,
            jac: j,
        }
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

impl ArmCore for SerialController {
    /// What this controller uses, for reports.
    fn info(&self) -> ControllerInfo {
        self.info
    }

    /// Computes Torque k from Features k and PlantState k (`truth` for the
    /// `oracle` depth only).
    fn step(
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
        let t = state.step as f64 * self.dt;
        let raw = match (usable, self.last_valid, &self.task) {
            // Task space does not look at the image.
            (_, _, Some(_)) if q.iter().chain(qd.iter()).all(|v| v.is_finite()) => {
                self.law.torque(&self.step_view(&q, &qd, None, t, truth))
            }
            (true, Some(xi), None) => depths.as_ref().and_then(|d| {
                self.law
                    .torque(&self.step_view(&q, &qd, Some((&xi, d)), t, truth))
            }),
            _ => None,
        };
        // Joints past n carry no torque, whatever the law's algebra left there.
        let raw = raw.map(|mut u| {
            for i in n..u.nrows() {
                u[i] = 0.0;
            }
            self.guard.brake(&self.arm, &q, &qd, u)
        });
        *out = crate::torque::command(
            raw.as_ref().map(|u| u.as_slice()),
            &self.limits.as_slice()[..n],
            &mut self.last_tau.as_mut_slice()[..n],
            state,
            t_ctrl_ns,
        );
    }
}

/// What a law sees of a serial arm at a step.
struct SerialStep<'a> {
    core: &'a SerialController,
    q: JointVector,
    qd: JointVector,
    /// What depends on q alone, computed once for J_R and the dynamics.
    posed: vservo_model::serial::Posed,
    /// Time of the step (s), for the task-space reference.
    t: f64,
    image: Option<Image>,
    jr: ImageJacobianR,
    /// J_T's 2 × 3 block per point, when the law uses the target's motion.
    jt: Option<[nalgebra::Matrix2x3<f64>; MAX_POINTS]>,
    motion: Option<PointsEstimate>,
}

impl SerialStep<'_> {
    /// J_T times a stack of point vectors.
    fn jt_times(&self, v: &[Vector3<f64>; MAX_POINTS]) -> Xi {
        let mut out = Xi::zeros();
        if let Some(jt) = &self.jt {
            for i in 0..self.core.f / 2 {
                let r = jt[i] * v[i];
                out[2 * i] = r[0];
                out[2 * i + 1] = r[1];
            }
        }
        out
    }

    /// The null-space term's acceleration at this step; None unless the
    /// arm is redundant to what the law servoes (so that elsewhere not even
    /// the sign of a zero changes).
    fn null_space_acceleration(&self) -> Option<JointVector> {
        let (c, ns) = (self.core, &self.core.null_space);
        let mut demand = -(self.qd * ns.damping) - (self.q - ns.q0) * ns.stiffness;
        if let Some(push) = c.guard.push(&self.q) {
            demand += push;
        }
        match (&self.image, &c.task) {
            (Some(_), _) if c.f < c.n => Some(null_space_part(&self.jr, c.f, &demand)),
            (None, Some(task)) if c.n > 6 => Some(null_space_part(
                &task.kin.jacobian(&self.q, &c.camera.hand_eye),
                6,
                &demand,
            )),
            _ => None,
        }
    }

    /// Zero past n, so that the padding never carries torque.
    fn joints(&self, mut u: JointVector) -> JointVector {
        for i in self.core.n..u.nrows() {
            u[i] = 0.0;
        }
        u
    }
}

impl ArmStep for SerialStep<'_> {
    fn q(&self) -> &Joints {
        &self.q
    }

    fn qd(&self) -> &Joints {
        &self.qd
    }

    fn gains(&self) -> Gains {
        self.core.gains
    }

    fn image(&self) -> Option<&Image> {
        self.image.as_ref()
    }

    /// (J_Rᵀ J_R + ς² I)⁻¹ J_Rᵀ b over the arm's n joints, by Cholesky.
    fn solve(&self, b: &Feats, damping: f64) -> Option<Joints> {
        let jr = &self.jr;
        let mut a: JointMatrix = jr.transpose() * jr;
        for i in 0..self.core.n {
            a[(i, i)] += damping * damping;
        }
        // The padding past n is the identity, so the factorisation stays regular.
        for i in self.core.n..a.nrows() {
            a[(i, i)] = 1.0;
        }
        let rhs: JointVector = jr.transpose() * b;
        a.cholesky().map(|c| c.solve(&rhs))
    }

    /// A serial arm damps J_R# by ς throughout (SPEC §9): σ_0 is not used.
    fn solve_variable(&self, b: &Feats, damping: f64, _sigma0: f64) -> Option<Joints> {
        self.solve(b, damping)
    }

    fn jt_pi_dot(&self) -> Feats {
        self.motion.map_or(Xi::zeros(), |m| self.jt_times(&m.pd))
    }

    fn jt_pi_ddot(&self) -> Feats {
        self.motion.map_or(Xi::zeros(), |m| self.jt_times(&m.pdd))
    }

    /// d/dt (J) · (q̇, Π̇) at once, as the first term.
    fn jdot_terms(&self) -> [Feats; 2] {
        match &self.motion {
            Some(m) => [self.core.jdot_times(&self.q, &self.qd, m), Xi::zeros()],
            None => [Xi::zeros(); 2],
        }
    }

    fn jr_transpose_times(&self, b: &Feats) -> Joints {
        self.jr.transpose() * b
    }

    fn computed_torque(&self, acc: &Joints) -> Joints {
        let acc = self.null_space_acceleration().map_or(*acc, |n| acc + n);
        self.joints(
            self.core
                .arm
                .computed_torque_posed(&self.posed, &self.qd, &acc),
        )
    }

    fn gravity(&self) -> Joints {
        self.core.arm.gravity_torque(&self.q)
    }

    fn task(&self) -> Option<TaskTerms> {
        let task = self.core.task.as_ref()?;
        Some(self.core.task_terms(task, &self.q, &self.qd, self.t))
    }

    /// Jᵀ (J Jᵀ + ς² I)⁻¹ a over the arm's n columns.
    fn task_solve(&self, t: &TaskTerms, a: &Vector6<f64>, damping: f64) -> Option<Joints> {
        let j = &t.jac;
        let mut jjt = j * j.transpose();
        for i in 0..6 {
            jjt[(i, i)] += damping * damping;
        }
        Some(j.transpose() * jjt.cholesky()?.solve(a))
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

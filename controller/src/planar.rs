//! The two-link planar arm's controller core: the image Jacobian in closed
//! form from the two points' image and the segment's depth, J_R# as the
//! damped 2-column pseudo-inverse, and the model's dynamics in closed form,
//! behind [`ArmStep`] for the laws.

use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector6};
use vservo_model::linalg::{RateFilter, damped_pinv, variable_damped_pinv};
use vservo_model::scenario::{FeatureRate, GapPolicy, TargetMotionSource};
use vservo_model::{ArmParams, FeatureSet, ImageJacobian, Law, Scenario, TargetPoints};
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque, head};

use crate::arms::ArmCore;
use crate::info::ControllerInfo;
use crate::law::{ArmStep, Feats, Gains, Image, Joints, TaskTerms};
use crate::laws::AnyLaw;
use crate::target::TargetEstimator;
use crate::torque;

/// The two-link planar arm's controller core.
pub struct PlanarController {
    law: AnyLaw,
    /// The kinematics a task-space law believes.
    task_arm: Option<ArmParams>,
    set: FeatureSet,
    gains: Gains,
    model: ArmParams,
    alpha_lambda: f64,
    xi_d: SVector<f64, 4>,
    rate: FeatureRate,
    dt: f64,
    source: TargetMotionSource,
    torque_limit: f64,
    estimator: TargetEstimator,
    xi_rate: RateFilter,
    last_valid: Option<([f64; 4], f64)>,
    last_tau: [f64; 2],
    gap: GapPolicy,
}

/// The desired features ξ_d of a scenario (zero-padded to four).
pub fn desired_features(sc: &Scenario) -> SVector<f64, 4> {
    let cam = sc.camera();
    sc.feature_set().desired(
        cam.alpha_lambda() / cam.plane_distance,
        0.5 * sc.target.segment_length,
    )
}

impl PlanarController {
    /// A controller for the scenario, with its law overridden by `law` if given.
    pub fn new(sc: &Scenario, law: Option<Law>) -> Self {
        let c = &sc.controller;
        let model = sc.arm().scaled(c.model_mass_scale, c.model_length_scale);
        let cam = sc.camera();
        let dt = sc.dt();
        let law = AnyLaw::new(law.unwrap_or(c.law), sc);
        Self {
            task_arm: law.task_length_error().map(|e| model.scaled(1.0, 1.0 + e)),
            law,
            set: sc.feature_set(),
            gains: Gains::from_kappa(c.beta, c.kappa01, c.kappa02),
            model,
            alpha_lambda: cam.alpha_lambda(),
            xi_d: desired_features(sc),
            rate: c.feature_rate,
            dt,
            source: c.target_motion,
            torque_limit: if sc.arm.torque_limit > 0.0 {
                sc.arm.torque_limit
            } else {
                f64::INFINITY
            },
            estimator: TargetEstimator::new(
                model,
                dt,
                c.estimator_jerk_psd,
                c.estimator_meas_sigma,
            ),
            xi_rate: RateFilter::new(c.rate_filter_tau, dt),
            last_valid: None,
            last_tau: [0.0; 2],
            gap: c.gap_policy,
        }
    }

    /// The desired features ξ_d (zero-padded to four).
    pub fn desired(&self) -> SVector<f64, 4> {
        self.xi_d
    }

    /// Propagates the held features over a gap with the model
    /// ξ̇ = J_R q̇ + J_T Π̇̂ (the estimator predicts Π̇ meanwhile).
    fn predict_over_gap(&mut self, q: &Vector2<f64>, qd: &Vector2<f64>) {
        let Some((pts, depth)) = self.last_valid else {
            return;
        };
        let k_hat = self.alpha_lambda / depth;
        let j4 = ImageJacobian::<4>::from_points(
            &SVector::from(pts),
            k_hat,
            q[0] + q[1],
            &self.model.jacobian(q),
        );
        let pi_dot = self.estimator.estimate().pi_dot;
        let rate = j4.jr * qd + j4.jt * pi_dot;
        let next: [f64; 4] = (SVector::from(pts) + rate * self.dt).into();
        if next.iter().all(|v| v.is_finite()) {
            self.last_valid = Some((next, depth));
        }
    }

    /// The law's torque for F features, with the image-side inputs built
    /// from the held points (none before the first valid features).
    fn law_torque<const F: usize>(
        &mut self,
        q: &Vector2<f64>,
        qd: &Vector2<f64>,
        points: [f64; 4],
        k_hat: f64,
        fresh: bool,
        truth: Option<&GroundTruth>,
    ) -> Option<Joints> {
        let visual = (self.last_valid.is_some() && self.task_arm.is_none())
            .then(|| self.visual::<F>(q, qd, points, k_hat, fresh, truth));
        let step = PlanarStep {
            q: pad(*q),
            qd: pad(*qd),
            q2: *q,
            qd2: *qd,
            model: &self.model,
            gains: self.gains,
            image: visual.as_ref().map(|v| Image {
                err: pad_features(&v.err),
                xi_dot: pad_features(&v.xi_dot),
            }),
            visual: visual.as_ref(),
            truth,
            task_arm: self.task_arm.as_ref(),
        };
        self.law.torque(&step)
    }

    fn visual<const F: usize>(
        &mut self,
        q: &Vector2<f64>,
        qd: &Vector2<f64>,
        points: [f64; 4],
        k_hat: f64,
        fresh: bool,
        truth: Option<&GroundTruth>,
    ) -> Visual<F> {
        let pts = SVector::<f64, 4>::from(points);
        let (pi_dot, pi_ddot) = match (self.source, truth) {
            (TargetMotionSource::Oracle, Some(t)) => (
                TargetPoints::from(head::<4, 24>(&t.pi_dot)),
                TargetPoints::from(head::<4, 24>(&t.pi_ddot)),
            ),
            _ => {
                let e = self.estimator.estimate();
                (e.pi_dot, e.pi_ddot)
            }
        };
        let xi4 = self.set.from_points(&pts);
        // First-order filtered derivative of ξ, updated on fresh features only.
        let xi_rate4 = if fresh {
            self.xi_rate.update(&xi4)
        } else {
            self.xi_rate.rate()
        };
        let phi = q[0] + q[1];
        let jp = self.model.jacobian(q);
        let j = ImageJacobian::<F>::from_points(&pts, k_hat, phi, &jp);
        let xi = xi4.fixed_rows::<F>(0).into_owned();
        let xi_dot: SVector<f64, F> = match self.rate {
            FeatureRate::Filtered => xi_rate4.fixed_rows::<F>(0).into_owned(),
            FeatureRate::Model => j.jr * qd + j.jt * pi_dot,
        };
        Visual {
            points: pts,
            k_hat,
            phi,
            jp,
            j,
            err: self.xi_d.fixed_rows::<F>(0) - xi,
            xi_dot,
            pi_dot,
            pi_ddot,
        }
    }
}

impl ArmCore for PlanarController {
    /// What this controller uses, for reports.
    fn info(&self) -> ControllerInfo {
        ControllerInfo::new(&self.law, self.set, self.rate, self.source)
    }

    /// Computes Torque k from Features k and PlantState k. `truth` is read
    /// only by `oracle` target motion and by the laws that read ground truth
    /// (`task-ct`: its reference is the MASTER tip, known exactly).
    fn step(
        &mut self,
        state: &PlantState,
        features: &Features,
        truth: Option<&GroundTruth>,
        t_ctrl_ns: u64,
        out: &mut Torque,
    ) {
        let q = Vector2::from(head::<2, 7>(&state.q));
        let qd = Vector2::from(head::<2, 7>(&state.qd));
        let points = head::<4, 16>(&features.points);
        let usable = features.valid != 0
            && points.iter().all(|v| v.is_finite())
            && features.depth.is_finite()
            && features.depth > 0.0;
        if usable {
            self.last_valid = Some((points, features.depth));
        }
        if !usable && self.gap == GapPolicy::Predict {
            self.predict_over_gap(&q, &qd);
        }
        let (points, depth) = self.last_valid.unwrap_or(([0.0; 4], f64::NAN));
        let k_hat = self.alpha_lambda / depth;
        // The estimator sees only fresh measurements; over a gap it predicts.
        if usable {
            let meas = self.estimator.back_project(&q, &points, k_hat);
            self.estimator.update(&meas);
        } else {
            self.estimator.predict();
        }
        let raw = match self.set {
            FeatureSet::Points => self.law_torque::<4>(&q, &qd, points, k_hat, usable, truth),
            FeatureSet::Centroid => self.law_torque::<2>(&q, &qd, points, k_hat, usable, truth),
        };
        let lim = [self.torque_limit; 2];
        *out = torque::command(
            raw.as_ref().map(|u| u.as_slice()),
            &lim,
            &mut self.last_tau,
            state,
            t_ctrl_ns,
        );
    }
}

/// The image-side terms of a step for F features, in the two-link arm's
/// closed form.
#[derive(Debug, Clone, Copy)]
struct Visual<const F: usize> {
    /// The measured (or held) image points, zero-padded to four (px).
    points: SVector<f64, 4>,
    /// k̂ = α λ / Ẑ (px/m).
    k_hat: f64,
    /// φ = q1 + q2 (rad).
    phi: f64,
    /// The controller model's position Jacobian J_p(q) (m/rad).
    jp: Matrix2<f64>,
    /// J = [J_R J_T] at the measured features (px/rad, px/m).
    j: ImageJacobian<F>,
    /// ξ̃ = ξ_d − ξ (px).
    err: SVector<f64, F>,
    /// ξ̇ (px/s).
    xi_dot: SVector<f64, F>,
    /// Π̇ from the estimator or the oracle (m/s).
    pi_dot: TargetPoints,
    /// Π̈ from the estimator or the oracle (m/s²).
    pi_ddot: TargetPoints,
}

/// What a law sees of the two-link arm at a step.
struct PlanarStep<'a, const F: usize> {
    q: Joints,
    qd: Joints,
    q2: Vector2<f64>,
    qd2: Vector2<f64>,
    model: &'a ArmParams,
    gains: Gains,
    image: Option<Image>,
    visual: Option<&'a Visual<F>>,
    truth: Option<&'a GroundTruth>,
    task_arm: Option<&'a ArmParams>,
}

/// Joints 0 and 1, zero past them.
fn pad(v: Vector2<f64>) -> Joints {
    let mut j = Joints::zeros();
    j[0] = v[0];
    j[1] = v[1];
    j
}

/// F features, zero past them.
fn pad_features<const F: usize>(v: &SVector<f64, F>) -> Feats {
    let mut f = Feats::zeros();
    f.fixed_rows_mut::<F>(0).copy_from(v);
    f
}

/// The first two entries of a task vector.
fn head2(v: &Vector6<f64>) -> Vector2<f64> {
    Vector2::new(v[0], v[1])
}

/// A 2-vector as the head of a task vector.
fn task_pad(v: Vector2<f64>) -> Vector6<f64> {
    Vector6::new(v[0], v[1], 0.0, 0.0, 0.0, 0.0)
}

impl<const F: usize> PlanarStep<'_, F> {
    fn features(b: &Feats) -> SVector<f64, F> {
        b.fixed_rows::<F>(0).into_owned()
    }
}

impl<const F: usize> ArmStep for PlanarStep<'_, F> {
    fn q(&self) -> &Joints {
        &self.q
    }

    fn qd(&self) -> &Joints {
        &self.qd
    }

    fn gains(&self) -> Gains {
        self.gains
    }

    fn image(&self) -> Option<&Image> {
        self.image.as_ref()
    }

    fn solve(&self, b: &Feats, damping: f64) -> Option<Joints> {
        let v = self.visual?;
        Some(pad(
            damped_pinv(&v.j.jr, damping * damping)? * Self::features(b)
        ))
    }

    fn solve_variable(&self, b: &Feats, damping: f64, sigma0: f64) -> Option<Joints> {
        let v = self.visual?;
        Some(pad(
            variable_damped_pinv(&v.j.jr, damping, sigma0)? * Self::features(b)
        ))
    }

    fn jt_pi_dot(&self) -> Feats {
        self.visual
            .map_or(Feats::zeros(), |v| pad_features(&(v.j.jt * v.pi_dot)))
    }

    fn jt_pi_ddot(&self) -> Feats {
        self.visual
            .map_or(Feats::zeros(), |v| pad_features(&(v.j.jt * v.pi_ddot)))
    }

    fn jdot_terms(&self) -> [Feats; 2] {
        let Some(v) = self.visual else {
            return [Feats::zeros(); 2];
        };
        let (q, qd) = (&self.q2, &self.qd2);
        // J̇ comes from the rate of the four image points, whatever F is.
        let j4 = ImageJacobian::<4>::from_points(&v.points, v.k_hat, v.phi, &v.jp);
        let pts_dot = j4.jr * qd + j4.jt * v.pi_dot;
        let jd = ImageJacobian::<F>::derivative(
            &pts_dot,
            v.k_hat,
            v.phi,
            qd[0] + qd[1],
            &v.jp,
            &self.model.jacobian_dot(q, qd),
        );
        [
            pad_features(&(jd.jr * qd)),
            pad_features(&(jd.jt * v.pi_dot)),
        ]
    }

    fn jr_transpose_times(&self, b: &Feats) -> Joints {
        self.visual.map_or(Joints::zeros(), |v| {
            pad(v.j.jr.transpose() * Self::features(b))
        })
    }

    fn computed_torque(&self, acc: &Joints) -> Joints {
        let v = Vector2::new(acc[0], acc[1]);
        pad(self.model.bias_torque(&self.q2, &self.qd2) + self.model.mass_matrix(&self.q2) * v)
    }

    fn gravity(&self) -> Joints {
        pad(self.model.gravity_torque(&self.q2))
    }

    /// On the MASTER tip, known exactly from the ground truth.
    fn task(&self) -> Option<TaskTerms> {
        let (t, a) = (self.truth?, self.task_arm?);
        let (q, qd) = (&self.q2, &self.qd2);
        let jp: Matrix2<f64> = a.jacobian(q);
        let pd = Vector2::from(head::<2, 3>(&t.master_tip));
        let pd_dot = Vector2::from(head::<2, 3>(&t.master_tip_dot));
        let pd_ddot = Vector2::from(head::<2, 3>(&t.master_tip_ddot));
        let mut jac = vservo_model::serial::Jacobian6::zeros();
        jac.fixed_view_mut::<2, 2>(0, 0).copy_from(&jp);
        Some(TaskTerms {
            e: task_pad(pd - a.tip(q)),
            e_dot: task_pad(pd_dot - jp * qd),
            a_d: task_pad(pd_ddot),
            jdot_qd: task_pad(a.jacobian_dot(q, qd) * qd),
            jac,
        })
    }

    fn task_solve(&self, t: &TaskTerms, a: &Vector6<f64>, damping: f64) -> Option<Joints> {
        let jp: Matrix2<f64> = t.jac.fixed_view::<2, 2>(0, 0).into_owned();
        let inv: SMatrix<f64, 2, 2> =
            damped_pinv(&jp, damping * damping).unwrap_or_else(Matrix2::zeros);
        Some(pad(inv * head2(a)))
    }
}

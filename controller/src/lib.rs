//! The controller stage: the visual servo laws of Bascetta & Rocco (2005) —
//! `full` (2), `accel` (4), `simplified` (5) — and the baselines `task-ct`
//! and `kelly-pd`, all as u = f̂1(q, q̇) + M̂(q) v with the controller's own
//! arm model, saturated at the torque limit.
//!
//! [`Controller`] is a plain struct with no IPC; the `controller` process
//! wraps it ([`node`]).

pub mod node;

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use vservo_model::linalg::{RateFilter, damped_pinv, variable_damped_pinv};
use vservo_model::scenario::{FeatureRate, GapPolicy, TargetMotionSource};
use vservo_model::{ArmParams, FeatureSet, ImageJacobian, Law, Scenario, TargetPoints};
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque};
use vservo_vision::TargetEstimator;

/// Gains of Assumption 2: K_P = ω_n² I, K_D = 2 ζ ω_n I.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// ω_n² = β² κ01 (1/s²).
    pub kp: f64,
    /// 2 ζ ω_n = β κ02 (1/s).
    pub kd: f64,
}

impl Gains {
    /// From β, κ01, κ02.
    pub fn from_kappa(beta: f64, kappa01: f64, kappa02: f64) -> Self {
        Self {
            kp: beta * beta * kappa01,
            kd: beta * kappa02,
        }
    }
}

/// The controller core.
pub struct Controller {
    law: Law,
    set: FeatureSet,
    gains: Gains,
    damping: f64,
    sigma0: f64,
    model: ArmParams,
    task_arm: ArmParams,
    task_damping: f64,
    kelly: (f64, f64),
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

/// What the controller used, for the run report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerInfo {
    /// The law.
    pub law: Law,
    /// The feature set.
    pub feature_set: FeatureSet,
    /// Where Π̇, Π̈ came from: "estimator", "oracle", or "none" for laws that
    /// use neither.
    pub target_motion: &'static str,
    /// Whether the controller reads ground truth at all.
    pub needs_truth: bool,
}

impl Controller {
    /// A controller for the scenario, with its law overridden by `law` if given.
    pub fn new(sc: &Scenario, law: Option<Law>) -> Self {
        let c = &sc.controller;
        let plant = sc.arm();
        let model = plant.scaled(c.model_mass_scale, c.model_length_scale);
        let task_arm = model.scaled(1.0, 1.0 + c.task_ct_length_error);
        let cam = sc.camera();
        let set = sc.feature_set();
        let dt = sc.dt();
        Self {
            law: law.unwrap_or(c.law),
            set,
            gains: Gains::from_kappa(c.beta, c.kappa01, c.kappa02),
            damping: c.damping,
            sigma0: c.sigma0,
            model,
            task_arm,
            task_damping: c.task_ct_damping,
            kelly: (c.kelly_kp, c.kelly_kv),
            alpha_lambda: cam.alpha_lambda(),
            xi_d: set.desired(
                cam.alpha_lambda() / cam.plane_distance,
                0.5 * sc.target.segment_length,
            ),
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

    /// What this controller uses, for reports.
    pub fn info(&self) -> ControllerInfo {
        let uses_motion =
            matches!(self.law, Law::Full | Law::Accel) || self.rate == FeatureRate::Model;
        let target_motion = match self.law {
            Law::TaskCt => "oracle",
            _ if uses_motion => self.source.name(),
            _ => "none",
        };
        ControllerInfo {
            law: self.law,
            feature_set: self.set,
            target_motion,
            needs_truth: target_motion == "oracle",
        }
    }

    /// Computes Torque k from Features k and PlantState k. `truth` is read
    /// only by `oracle` target motion and by `task-ct` (its reference is the
    /// MASTER tip, known exactly).
    pub fn step(
        &mut self,
        state: &PlantState,
        features: &Features,
        truth: Option<&GroundTruth>,
        t_ctrl_ns: u64,
        out: &mut Torque,
    ) {
        let q = Vector2::from(state.q);
        let qd = Vector2::from(state.qd);
        let usable = features.valid != 0
            && features.points.iter().all(|v| v.is_finite())
            && features.depth.is_finite()
            && features.depth > 0.0;
        if usable {
            self.last_valid = Some((features.points, features.depth));
        }
        if !usable
            && self.gap == GapPolicy::Predict
            && let Some((pts, depth)) = self.last_valid
        {
            // Propagate the held features over the gap with the model
            // ξ̇ = J_R q̇ + J_T Π̇̂ (the estimator predicts Π̇ meanwhile).
            let k_hat = self.alpha_lambda / depth;
            let j4 = ImageJacobian::<4>::from_points(
                &SVector::from(pts),
                k_hat,
                q[0] + q[1],
                &self.model.jacobian(&q),
            );
            let pi_dot = self.estimator.estimate().pi_dot;
            let rate = j4.jr * qd + j4.jt * pi_dot;
            let next: [f64; 4] = (SVector::from(pts) + rate * self.dt).into();
            if next.iter().all(|v| v.is_finite()) {
                self.last_valid = Some((next, depth));
            }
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
        let raw = match (self.law, self.last_valid.is_some()) {
            (Law::TaskCt, _) => truth.map(|t| self.task_ct(&q, &qd, t)),
            (_, false) => None,
            _ => {
                let pts = SVector::<f64, 4>::from(points);
                let (pi_dot, pi_ddot) = match (self.source, truth) {
                    (TargetMotionSource::Oracle, Some(t)) => {
                        (TargetPoints::from(t.pi_dot), TargetPoints::from(t.pi_ddot))
                    }
                    _ => {
                        let e = self.estimator.estimate();
                        (e.pi_dot, e.pi_ddot)
                    }
                };
                let xi = self.set.from_points(&pts);
                let xi_rate = self.filtered_rate(&xi, usable);
                match self.set {
                    FeatureSet::Points => {
                        self.visual::<4>(&q, &qd, &pts, k_hat, &xi, &xi_rate, &pi_dot, &pi_ddot)
                    }
                    FeatureSet::Centroid => {
                        self.visual::<2>(&q, &qd, &pts, k_hat, &xi, &xi_rate, &pi_dot, &pi_ddot)
                    }
                }
            }
        };
        let (tau, saturated, held) = match raw {
            Some(u) if u.iter().all(|v| v.is_finite()) => {
                let lim = self.torque_limit;
                let t = [u[0].clamp(-lim, lim), u[1].clamp(-lim, lim)];
                let sat = (t[0] != u[0] || t[1] != u[1]) as u32;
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
            tau,
            saturated,
            held,
            ..Torque::default()
        };
    }

    /// First-order filtered derivative of ξ (zero-padded to four).
    fn filtered_rate(&mut self, xi: &SVector<f64, 4>, fresh: bool) -> SVector<f64, 4> {
        if fresh {
            self.xi_rate.update(xi)
        } else {
            self.xi_rate.rate()
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn visual<const F: usize>(
        &self,
        q: &Vector2<f64>,
        qd: &Vector2<f64>,
        pts: &SVector<f64, 4>,
        k_hat: f64,
        xi4: &SVector<f64, 4>,
        xi_rate4: &SVector<f64, 4>,
        pi_dot: &TargetPoints,
        pi_ddot: &TargetPoints,
    ) -> Option<Vector2<f64>> {
        let phi = q[0] + q[1];
        let jp = self.model.jacobian(q);
        let j = ImageJacobian::<F>::from_points(pts, k_hat, phi, &jp);
        let xi = xi4.fixed_rows::<F>(0).into_owned();
        let err = self.xi_d.fixed_rows::<F>(0) - xi;
        let xi_dot: SVector<f64, F> = match self.rate {
            FeatureRate::Filtered => xi_rate4.fixed_rows::<F>(0).into_owned(),
            FeatureRate::Model => j.jr * qd + j.jt * pi_dot,
        };
        let g = self.gains;
        let pd: SVector<f64, F> = err * g.kp - xi_dot * g.kd;
        let v = match self.law {
            Law::Full => {
                let j4 = ImageJacobian::<4>::from_points(pts, k_hat, phi, &jp);
                let pts_dot = j4.jr * qd + j4.jt * pi_dot;
                let jd = ImageJacobian::<F>::derivative(
                    &pts_dot,
                    k_hat,
                    phi,
                    qd[0] + qd[1],
                    &jp,
                    &self.model.jacobian_dot(q, qd),
                );
                let rhs = pd - j.jt * pi_ddot - jd.jr * qd - jd.jt * pi_dot;
                variable_damped_pinv(&j.jr, self.damping, self.sigma0)? * rhs
            }
            Law::Accel => damped_pinv(&j.jr, self.damping * self.damping)? * (pd - j.jt * pi_ddot),
            Law::Simplified => damped_pinv(&j.jr, self.damping * self.damping)? * pd,
            Law::KellyPd => {
                let (kp, kv) = self.kelly;
                return Some(j.jr.transpose() * err * kp - kv * qd + self.model.gravity_torque(q));
            }
            Law::TaskCt => unreachable!("task-ct is not a visual law"),
        };
        Some(self.model.bias_torque(q, qd) + self.model.mass_matrix(q) * v)
    }

    /// Task-space computed torque on the MASTER tip with the (wrong) task
    /// kinematics: v = Ĵ⁻¹ (p̈_d + K_D (ṗ_d − Ĵ q̇) + K_P (p_d − p̂) − J̇̂ q̇).
    fn task_ct(&self, q: &Vector2<f64>, qd: &Vector2<f64>, t: &GroundTruth) -> Vector2<f64> {
        let a = &self.task_arm;
        let jp: Matrix2<f64> = a.jacobian(q);
        let pd = Vector2::from(t.master_tip);
        let pd_dot = Vector2::from(t.master_tip_dot);
        let pd_ddot = Vector2::from(t.master_tip_ddot);
        let g = self.gains;
        let acc = pd_ddot + g.kd * (pd_dot - jp * qd) + g.kp * (pd - a.tip(q))
            - a.jacobian_dot(q, qd) * qd;
        let inv: SMatrix<f64, 2, 2> =
            damped_pinv(&jp, self.task_damping * self.task_damping).unwrap_or_else(Matrix2::zeros);
        self.model.bias_torque(q, qd) + self.model.mass_matrix(q) * (inv * acc)
    }
}

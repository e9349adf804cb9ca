//! The controller stage: the visual servo laws of Bascetta & Rocco (2005) —
//! `full` (2), `accel` (4), `simplified` (5) — and the baselines `task-ct`,
//! `kelly-pd` and `ibvs`, one file each under `laws/` behind the
//! [`ControlLaw`] trait.
//!
//! [`Controller`] is plain data with no IPC, one core per kind of arm: it
//! pairs Features k with PlantState k, keeps the target-motion estimate
//! ([`target`]) and the feature rate, bridges feature gaps, calls the law
//! and saturates its torque by the one rule both arms share. The
//! `controller` process of `vservo-runtime` wraps it. The two-link arm's
//! core is [`PlanarController`], a serial arm's is in [`serial`].

#![forbid(unsafe_code)]

pub mod law;

pub mod target;

pub mod laws;

pub mod serial;

mod torque;

pub use law::{ControlLaw, Gains, LawInput, Visual};
pub use laws::AnyLaw;
pub use target::{TargetEstimate, TargetEstimator};

use nalgebra::{SVector, Vector2};
use vservo_model::linalg::RateFilter;
use vservo_model::scenario::{FeatureRate, GapPolicy, TargetMotionSource};
use vservo_model::{ArmParams, FeatureSet, ImageJacobian, Law, Scenario, TargetPoints};
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque, head};

/// The controller core of a scenario's arm.
// Built once per process and never moved on the hot path: the larger
// variant costs nothing that a box would save.
#[allow(clippy::large_enum_variant)]
pub enum Controller {
    /// The two-link planar arm of the paper.
    Planar(PlanarController),
    /// A serial arm from a DH table.
    Serial {
        /// Its laws.
        core: serial::SerialController,
        /// What it uses, for reports.
        info: ControllerInfo,
    },
}

impl Controller {
    /// A controller for the scenario's arm, with its law overridden by `law`
    /// if given.
    pub fn new(sc: &Scenario, law: Option<Law>) -> Self {
        let law_or = law.unwrap_or(sc.controller.law);
        match serial::SerialController::new(sc, law_or) {
            Some(core) => {
                let mut info = ControllerInfo::of(sc, law_or);
                info.target_motion = core.target_motion();
                info.needs_truth = core.reads_truth();
                info.depth = Some(core.depth_name());
                Controller::Serial { core, info }
            }
            None => Controller::Planar(PlanarController::new(sc, law)),
        }
    }

    /// What this controller uses, for reports.
    pub fn info(&self) -> ControllerInfo {
        match self {
            Controller::Planar(c) => c.info(),
            Controller::Serial { info, .. } => *info,
        }
    }

    /// Computes Torque k from Features k and PlantState k. `truth` is read
    /// only by `oracle` target motion, `oracle` depth and the laws that read
    /// ground truth (`task-ct`: its reference is the MASTER's, known exactly).
    pub fn step(
        &mut self,
        state: &PlantState,
        features: &Features,
        truth: Option<&GroundTruth>,
        t_ctrl_ns: u64,
        out: &mut Torque,
    ) {
        match self {
            Controller::Planar(c) => c.step(state, features, truth, t_ctrl_ns, out),
            Controller::Serial { core, .. } => core.step(state, features, truth, t_ctrl_ns, out),
        }
    }
}

/// The two-link planar arm's controller core.
pub struct PlanarController {
    law: AnyLaw,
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
    /// A serial arm's depth source (`desired`, `pose`, `oracle`); None for
    /// the planar arm, whose depth comes from the segment's image length.
    pub depth: Option<&'static str>,
}

impl ControllerInfo {
    /// What a controller running `law` on the scenario uses, without
    /// building one.
    pub fn of(sc: &Scenario, law: Law) -> Self {
        let model = sc.arm().scaled(
            sc.controller.model_mass_scale,
            sc.controller.model_length_scale,
        );
        Self::new(
            &AnyLaw::new(law, sc, &model),
            sc.feature_set(),
            sc.controller.feature_rate,
            sc.controller.target_motion,
        )
    }

    fn new(law: &AnyLaw, set: FeatureSet, rate: FeatureRate, source: TargetMotionSource) -> Self {
        let uses_motion = law.uses_target_motion() || rate == FeatureRate::Model;
        let target_motion = if law.reads_truth() {
            "oracle"
        } else if uses_motion {
            source.name()
        } else {
            "none"
        };
        ControllerInfo {
            law: law.law(),
            feature_set: set,
            target_motion,
            needs_truth: target_motion == "oracle",
            depth: None,
        }
    }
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
        Self {
            law: AnyLaw::new(law.unwrap_or(c.law), sc, &model),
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

    /// What this controller uses, for reports.
    pub fn info(&self) -> ControllerInfo {
        ControllerInfo::new(&self.law, self.set, self.rate, self.source)
    }

    /// Computes Torque k from Features k and PlantState k. `truth` is read
    /// only by `oracle` target motion and by the laws that read ground truth
    /// (`task-ct`: its reference is the MASTER tip, known exactly).
    pub fn step(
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
    ) -> Option<Vector2<f64>> {
        let visual = (self.last_valid.is_some() && !self.law.reads_truth())
            .then(|| self.visual::<F>(q, qd, points, k_hat, fresh, truth));
        let input = LawInput {
            q: *q,
            qd: *qd,
            model: &self.model,
            gains: self.gains,
            visual: visual.as_ref(),
            truth,
        };
        self.law.torque(&input)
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

//! The [`ControlLaw`] trait every law implements, what a law sees at a step
//! ([`LawInput`]), and the table of laws
//! ([`AnyLaw`](crate::laws::AnyLaw)).
//!
//! A law maps the step's inputs to a joint torque u, usually as
//! u = f̂1(q, q̇) + M̂(q) v with the controller's own arm model; the
//! [`crate::Controller`] around it handles feature gaps, the target-motion
//! estimate, the feature rate and the torque limit. Adding a law is one file
//! under `laws/` and one line in the table of `laws/mod.rs` (plus its name in
//! [`vservo_model::Law`]).

use nalgebra::{Matrix2, SVector, Vector2};
use vservo_model::{ArmParams, ImageJacobian, Law, Scenario, TargetPoints};
use vservo_shm_types::GroundTruth;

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

/// The image-side inputs of a step, for F features, computed from what a
/// real controller has: the measured points, the estimated depth and the
/// encoders.
#[derive(Debug, Clone, Copy)]
pub struct Visual<const F: usize> {
    /// The measured (or held) image points, zero-padded to four (px).
    pub points: SVector<f64, 4>,
    /// k̂ = α λ / Ẑ (px/m).
    pub k_hat: f64,
    /// φ = q1 + q2 (rad).
    pub phi: f64,
    /// The controller model's position Jacobian J_p(q) (m/rad).
    pub jp: Matrix2<f64>,
    /// J = [J_R J_T] at the measured features (px/rad, px/m).
    pub j: ImageJacobian<F>,
    /// ξ̃ = ξ_d − ξ (px).
    pub err: SVector<f64, F>,
    /// ξ̇, filtered or from the model as the scenario says (px/s).
    pub xi_dot: SVector<f64, F>,
    /// Π̇ from the estimator or the oracle (m/s).
    pub pi_dot: TargetPoints,
    /// Π̈ from the estimator or the oracle (m/s²).
    pub pi_ddot: TargetPoints,
}

impl<const F: usize> Visual<F> {
    /// K_P ξ̃ + K_D ξ̃̇ with ξ̃̇ = −ξ̇, the PD term the paper's laws share.
    pub fn pd(&self, g: Gains) -> SVector<f64, F> {
        self.err * g.kp - self.xi_dot * g.kd
    }
}

/// What a law sees at step k.
#[derive(Debug, Clone, Copy)]
pub struct LawInput<'a, const F: usize> {
    /// Encoder angles q (rad).
    pub q: Vector2<f64>,
    /// Encoder rates q̇ (rad/s).
    pub qd: Vector2<f64>,
    /// The controller's model of the arm (M̂, f̂1, ĝ).
    pub model: &'a ArmParams,
    /// K_P, K_D.
    pub gains: Gains,
    /// Image-side inputs; `None` until valid features were seen once (and
    /// for laws that do not look at the image).
    pub visual: Option<&'a Visual<F>>,
    /// Ground truth, for the laws that [`ControlLaw::reads_truth`].
    pub truth: Option<&'a GroundTruth>,
}

impl<const F: usize> LawInput<'_, F> {
    /// u = f̂1(q, q̇) + M̂(q) v: computed torque with the controller's model.
    pub fn computed_torque(&self, v: Vector2<f64>) -> Vector2<f64> {
        self.model.bias_torque(&self.q, &self.qd) + self.model.mass_matrix(&self.q) * v
    }
}

/// A control law: the step's inputs to a joint torque u (N·m), or `None`
/// when it cannot give one (then the controller holds its last torque).
pub trait ControlLaw {
    /// Which law this is.
    const LAW: Law;

    /// The law for a scenario; `model` is the controller's own arm model.
    fn new(sc: &Scenario, model: &ArmParams) -> Self
    where
        Self: Sized;

    /// Whether the law feeds the target's motion (Π̇ or Π̈) forward, so the
    /// report must say where that came from.
    fn uses_target_motion(&self) -> bool {
        false
    }

    /// Whether the law reads ground truth (a baseline whose reference is
    /// known exactly); such a law is given no [`Visual`].
    fn reads_truth(&self) -> bool {
        false
    }

    /// The torque u of this step.
    fn torque<const F: usize>(&self, x: &LawInput<'_, F>) -> Option<Vector2<f64>>;
}

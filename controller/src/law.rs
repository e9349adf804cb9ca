//! The [`ControlLaw`] trait every law implements, what a law sees of the
//! arm at a step ([`ArmStep`]), and the table of laws
//! ([`AnyLaw`](crate::laws::AnyLaw)).
//!
//! A law is written once for every arm, on fixed-capacity n-vectors
//! ([`Joints`], [`Feats`], zero past n and f): it maps the step's inputs to
//! a joint torque u, usually as u = f̂1(q, q̇) + M̂(q) v with the controller's
//! own arm model. The arm's controller core ([`crate::PlanarController`],
//! [`crate::serial::SerialController`]) implements [`ArmStep`]: it
//! evaluates the Jacobians, J_R#, the target-motion terms and the model's
//! dynamics in its own closed form, and handles feature gaps, the
//! target-motion estimate, the feature rate and the torque limit. Adding a
//! law is one file under `laws/` and one line in the table of `laws/mod.rs`
//! (plus its name in [`vservo_model::Law`]).

use nalgebra::{SVector, Vector6};
use vservo_model::eye_in_hand::MAX_FEATURES;
use vservo_model::serial::{Jacobian6, JointVector};
use vservo_model::{Law, Scenario};

/// A joint vector of any arm: q̇, u, … for joints 0..n, zero past n.
pub type Joints = JointVector;

/// A feature vector of any arm: ξ for features 0..f, zero past f (px).
pub type Feats = SVector<f64, MAX_FEATURES>;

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

/// The image-side inputs of a step, computed from what a real controller
/// has: the measured features, the estimated depth and the encoders.
#[derive(Debug, Clone, Copy)]
pub struct Image {
    /// ξ̃ = ξ_d − ξ (px).
    pub err: Feats,
    /// ξ̇, filtered or from the model as the scenario says (px/s).
    pub xi_dot: Feats,
}

impl Image {
    /// K_P ξ̃ + K_D ξ̃̇ with ξ̃̇ = −ξ̇, the PD term the paper's laws share.
    pub fn pd(&self, g: Gains) -> Feats {
        self.err * g.kp - self.xi_dot * g.kd
    }
}

/// The terms of a task-space law on the arm's task (the two-link arm's tip
/// position, zero past 2; a serial arm's camera pose, position then the
/// axis-angle of R_d Rᵀ), with the kinematics the law believes.
#[derive(Debug, Clone, Copy)]
pub struct TaskTerms {
    /// e = x_d − x̂.
    pub e: Vector6<f64>,
    /// ė = ẋ_d − Ĵ q̇.
    pub e_dot: Vector6<f64>,
    /// ẍ_d.
    pub a_d: Vector6<f64>,
    /// J̇̂ q̇.
    pub jdot_qd: Vector6<f64>,
    /// Ĵ (zero past the task's rows and the arm's joints).
    pub jac: Jacobian6,
}

/// What a law sees of the arm at step k: the encoders, the image terms and
/// the controller model's dynamics, evaluated by the arm's own core.
pub trait ArmStep {
    /// Encoder angles q (rad).
    fn q(&self) -> &Joints;
    /// Encoder rates q̇ (rad/s).
    fn qd(&self) -> &Joints;
    /// K_P, K_D.
    fn gains(&self) -> Gains;
    /// Image-side inputs; `None` until valid features were seen once (and
    /// for task-space laws, which do not look at the image).
    fn image(&self) -> Option<&Image>;
    /// J_R# b = (J_Rᵀ J_R + ς² I)⁻¹ J_Rᵀ b, damped by ς (Assumption 1).
    fn solve(&self, b: &Feats, damping: f64) -> Option<Joints>;
    /// J_R⁺ b, damped by ς only where σ_min(J_R) falls below σ_0 (law (2)).
    fn solve_variable(&self, b: &Feats, damping: f64, sigma0: f64) -> Option<Joints>;
    /// J_T Π̇ (px/s).
    fn jt_pi_dot(&self) -> Feats;
    /// J_T Π̈ (px/s²).
    fn jt_pi_ddot(&self) -> Feats;
    /// J̇_R q̇ and J̇_T Π̇, in the order the arm evaluates them (an arm that
    /// differentiates J along (q̇, Π̇) at once gives the sum first, zero
    /// second).
    fn jdot_terms(&self) -> [Feats; 2];
    /// J_Rᵀ b.
    fn jr_transpose_times(&self, b: &Feats) -> Joints;
    /// u = f̂1(q, q̇) + M̂(q) v with the controller's model; on an arm
    /// redundant to what the law servoes, v plus the arm's null-space term.
    fn computed_torque(&self, acc: &Joints) -> Joints;
    /// ĝ(q).
    fn gravity(&self) -> Joints;
    /// The task-space terms, for a law that declared
    /// [`ControlLaw::task_length_error`]; `None` when they cannot be had.
    fn task(&self) -> Option<TaskTerms>;
    /// Ĵ# a, damped by ς, on the arm's task.
    fn task_solve(&self, t: &TaskTerms, a: &Vector6<f64>, damping: f64) -> Option<Joints>;
}

/// A control law: the step's inputs to a joint torque u (N·m), or `None`
/// when it cannot give one (then the controller holds its last torque).
pub trait ControlLaw {
    /// Which law this is.
    const LAW: Law;

    /// The law for a scenario, its gains from the scenario's
    /// `[controller]` and `[controller.<law>]` tables.
    fn new(sc: &Scenario) -> Self
    where
        Self: Sized;

    /// Whether the law feeds the target's motion (Π̇ or Π̈) forward, so the
    /// report must say where that came from.
    fn uses_target_motion(&self) -> bool {
        false
    }

    /// For a task-space law, the relative link-length error of the
    /// kinematics it believes (the calibration a visual servo does
    /// without); such a law is given no [`Image`], and the arm's core
    /// builds [`TaskTerms`] with those kinematics.
    fn task_length_error(&self) -> Option<f64> {
        None
    }

    /// The torque u of this step (zero past n).
    fn torque<A: ArmStep>(&self, x: &A) -> Option<Joints>;
}

//! Which stability guarantee a control law has, and so what the monitor
//! holds the run against. The paper proves Theorem 1 for law (4) (`accel`:
//! a region of attraction ‖ψ‖ < ρ) and Theorem 2 for law (5) (`simplified`:
//! ultimately inside R1 from anywhere inside R2); its other laws and the
//! baselines have no Lyapunov-ball guarantee here, so their runs are watched
//! on the raw feature error.

use vservo_model::Law;

/// The guarantee a law runs under.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Guarantee {
    /// Theorem 1, law (4): ‖ψ‖ < ρ is a region of attraction.
    Theorem1,
    /// Theorem 2, law (5): the balls R1 < R2.
    Theorem2,
    /// No Lyapunov guarantee: the feature error is watched.
    None,
}

impl Guarantee {
    /// The guarantee of a law.
    pub fn of(law: Law) -> Self {
        // The law's line in `vservo_model::Law`'s list names its theorem.
        match law.theorem() {
            Some(1) => Guarantee::Theorem1,
            Some(2) => Guarantee::Theorem2,
            _ => Guarantee::None,
        }
    }

    /// Report name (`monitor.guarantee`, `certify --json`'s `guarantee`).
    pub fn name(self) -> &'static str {
        match self {
            Guarantee::Theorem1 => "theorem-1",
            Guarantee::Theorem2 => "theorem-2",
            Guarantee::None => "none",
        }
    }

    /// One sentence on what the guarantee is.
    pub fn describe(self, law: Law) -> String {
        self.describe_named(law.name())
    }

    /// The same for a law by name (`external`: a controller's own).
    pub fn describe_named(self, law: &str) -> String {
        match self {
            Guarantee::Theorem1 => {
                format!("law {law} is law (4): Theorem 1 makes ‖ψ‖ < ρ a region of attraction")
            }
            Guarantee::Theorem2 => format!(
                "law {law} is law (5): Theorem 2 brings ‖ψ‖ inside R1 from anywhere inside R2"
            ),
            Guarantee::None => format!(
                "law {law} has no Lyapunov-ball guarantee (Theorems 1 and 2 cover laws (4) and (5))"
            ),
        }
    }
}

//! The vservo loop, written once. [`inprocess`] calls the stage cores in
//! order each step (`vservo sim`); [`stage`] puts each core behind a thin
//! process shell (`vservo run`). Both inject faults through [`fault`] and
//! hand every completed step to the same [`observer::Observer`] (metrics,
//! trajectory digest, monitor, series), so one process and four compute and
//! judge the same trajectory.

// One call writes into loaned shared memory (the plant's camera frames);
// it is allowed where it stands, with its reasons.
#![deny(unsafe_code)]

pub mod allocs;
pub mod exit;
pub mod fault;
pub mod inprocess;
pub mod metrics;
pub mod observer;
pub mod report;
pub mod stage;
pub mod trace;

pub use fault::{Fault, FaultPlan};
pub use inprocess::{InProcess, SimResult};
pub use observer::Observer;

/// How the loop is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The plant waits for Torque k before step k + 1: deterministic.
    Lockstep,
    /// The plant ticks every period on an absolute schedule.
    Realtime,
}

impl Mode {
    /// Command-line and report name.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }

    /// Parses a command-line name.
    pub fn parse(s: &str) -> Option<Mode> {
        match s {
            "lockstep" => Some(Mode::Lockstep),
            "realtime" => Some(Mode::Realtime),
            _ => None,
        }
    }
}

//! The vservo supervisor and command line: the in-process runner (`sim`),
//! the Fig. 2 sweep, the launcher of the four-process loop, the stability
//! certificate and its online monitor, and the MCAP recorder.
//!
//! Exit codes of `vservo`: 0 the run completed, 2 bad input (scenario file or
//! arguments), 3 the run ended in a safe hold (fault), 1 anything else.

pub mod bench;
pub mod cli;
pub mod launch;
pub mod plot;
pub mod record;
pub mod sweep;

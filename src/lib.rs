//! The `vservo` command: every role (launcher, stages, tools) in one
//! executable. [`run`] parses the arguments, runs one command and maps the
//! outcome to the documented exit codes: 0 the run completed, 2 bad input
//! (scenario file or arguments; the message names the file, line and key),
//! 3 the run ended in a safe hold (fault), 1 anything else.

pub mod bench;
pub mod cli;
pub mod doctor;
pub mod plot;
mod summary;
pub mod sweep;

pub use cli::run;

//! The vservo supervisor: the launcher of the four-process loop (`vservo
//! run`) — it spawns the stages, waits until they are ready, follows every
//! step, judges liveness and safety with `vservo-safety`, commands the safe
//! hold and shuts everything down — and the MCAP recorder it writes to.

#![forbid(unsafe_code)]

pub mod launch;
pub mod record;
pub mod replay;

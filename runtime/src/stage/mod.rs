//! The process shells of the three stages: each opens its ports, tells the
//! supervisor it is ready, then moves samples between the transport and its
//! plain core until told to stop. Nothing here computes the loop's physics.

pub mod controller;
pub mod plant;
pub mod vision;

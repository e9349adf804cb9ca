//! Shared math of vservo: the two-link arm, any serial arm from a DH table
//! (`serial`) with an eye-in-hand camera (`eye_in_hand`), the planar camera
//! and its image Jacobians, the MASTER trajectory
//! and target, and the scenario format.
//!
//! Everything here is plain nalgebra code with no I/O, used by every stage
//! and by the in-process runner, so one process and four compute the same.

#![forbid(unsafe_code)]

mod arm;
pub mod bounded;
mod camera;
mod exact;
pub mod eye_in_hand;
pub mod linalg;
pub mod link_config;
mod names;
pub mod nominal;
pub mod scenario;
pub mod serial;
pub mod serial_scenario;
mod trajectory;
pub mod urdf;

pub use arm::{ArmParams, ArmState, rk4_step};
pub use camera::{
    Camera, FeatureSet, ImageJacobian, ImageModel, TargetPoints, point_jr, point_jr_dot, point_jt,
    point_jt_dot,
};
pub use scenario::{Law, Scenario, ScenarioError};
/// The largest image the wire frame carries (px), `vservo_shm_types::MAX_FRAME_WIDTH`.
pub const MAX_FRAME_WIDTH: usize = 1920;
/// See [`MAX_FRAME_WIDTH`].
pub const MAX_FRAME_HEIGHT: usize = 1080;

pub use trajectory::{JointMotion, MasterTrajectory, Target, TargetMotion, quintic};

//! What every arm's drawing shares: the interface the recorder draws an arm
//! through ([`ArmDrawing`]), the recorded arrays' lengths and the small
//! builders of Foxglove's messages.

use foxglove::messages::{
    Color, FrameTransform, FrameTransforms, LinePrimitive, Point3, Quaternion, SceneEntity,
    SceneUpdate, Timestamp, Vector3, line_primitive,
};
use vservo_shm_types::{GroundTruth, MAX_FEATURES, PlantState};

/// The camera's frame in /tf, which the image and its calibration name.
pub const CAMERA_FRAME: &str = "slave_camera";

/// The used lengths of the recorded arrays: the JSON schemas give each
/// exactly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    /// Joints of the SLAVE (q, q̇, torques).
    pub joints: usize,
    /// Joints of the MASTER (0: the target moves along a pose trajectory).
    pub master_joints: usize,
    /// Entries of a tip vector (2 planar, 3 in space).
    pub tip: usize,
    /// Entries of Π.
    pub pi: usize,
    /// Features (two per point).
    pub features: usize,
}

impl Default for Dims {
    /// The planar two-link arm's.
    fn default() -> Self {
        Self {
            joints: 2,
            master_joints: 2,
            tip: 2,
            pi: 4,
            features: 4,
        }
    }
}

/// One arm as the recorder draws it, chosen once per run
/// (`RecordContext::new`): what its image's overlay and calibration need
/// of it, its frame tree and its 3-D scene. Everything else the recorder
/// writes is the same for every arm.
pub trait ArmDrawing: std::fmt::Debug + Send + Sync {
    /// The recorded arrays' lengths.
    fn dims(&self) -> Dims;
    /// The principal point (c_u, c_v) in pixel indices.
    fn principal(&self) -> (f64, f64);
    /// The desired features about the principal point, padded.
    fn desired(&self) -> [f64; MAX_FEATURES];
    /// The camera's focal lengths (f_x, f_y) in pixels, in [`CAMERA_FRAME`].
    fn focal(&self) -> (f64, f64);
    /// How the overlay names the image's point `i`.
    fn point_label(&self, i: usize) -> String;
    /// The frame tree of one step.
    fn transforms(&self, ts: Timestamp, st: &PlantState, gt: &GroundTruth) -> FrameTransforms;
    /// The 3-D scene of one step, in the world frame.
    fn scene(&self, ts: Timestamp, st: &PlantState, gt: &GroundTruth) -> SceneUpdate;
}

/// An RGBA colour.
pub fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

/// A rotation by `theta` about z.
pub fn about_z(theta: f64) -> Quaternion {
    let (s, c) = (theta / 2.0).sin_cos();
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: s,
        w: c,
    }
}

/// A translation.
pub fn v3(x: f64, y: f64, z: f64) -> Option<Vector3> {
    Some(Vector3 { x, y, z })
}

/// A point.
pub fn p3(x: f64, y: f64, z: f64) -> Point3 {
    Point3 { x, y, z }
}

/// The transform of `child` in `parent`.
pub fn tf(
    ts: Timestamp,
    parent: &str,
    child: &str,
    t: Option<Vector3>,
    r: Quaternion,
) -> FrameTransform {
    FrameTransform {
        timestamp: Some(ts),
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: t,
        rotation: Some(r),
    }
}

/// The camera's frustum: lines from its centre to the image's corners
/// where they are drawn, and around them.
pub fn frustum_entity(ts: Timestamp, origin: Point3, corners: &[Point3; 4]) -> SceneEntity {
    let mut seg = Vec::new();
    for i in 0..4 {
        seg.extend([origin, corners[i]]);
        seg.extend([corners[i], corners[(i + 1) % 4]]);
    }
    SceneEntity {
        timestamp: Some(ts),
        frame_id: "world".into(),
        id: "camera_frustum".into(),
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineList as i32,
            thickness: 0.004,
            points: seg,
            color: color(0.6, 0.9, 1.0, 0.8),
            ..Default::default()
        }],
        ..Default::default()
    }
}

/// A scene of these entities, nothing deleted.
pub fn update(entities: Vec<SceneEntity>) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

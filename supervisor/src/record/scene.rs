//! The channels Foxglove draws, derived from the recorded samples: the
//! features over the camera image (`foxglove.ImageAnnotations`), both arms,
//! the camera frustum and the target in 3-D (`foxglove.FrameTransforms`,
//! `foxglove.SceneUpdate`), and one plot-ready row per step. Built on the
//! writer's thread, never on the loop's. A serial arm (SPEC §9) is drawn
//! from its DH model: every link frame, the camera, its frustum, the
//! target's frame and points and the camera's desired pose.

use foxglove::messages::{
    CameraCalibration, CircleAnnotation, Color, FrameTransform, FrameTransforms, ImageAnnotations,
    KeyValuePair, LinePrimitive, Point2, Point3, PointsAnnotation, Pose, Quaternion, SceneEntity,
    SceneUpdate, SpherePrimitive, TextAnnotation, Timestamp, Vector3, line_primitive,
    points_annotation,
};
use vservo_model::FeatureSet;
use vservo_model::Scenario;
use vservo_model::eye_in_hand::PinholeCamera;
use vservo_model::serial::{JointVector, SerialArm};
use vservo_shm_types::{Features, GroundTruth, MAX_FEATURES, PlantState, head};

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

/// What the 3-D scene of a serial arm is drawn from.
#[derive(Debug, Clone)]
pub struct SerialGeometry {
    /// The SLAVE's model.
    pub arm: SerialArm,
    /// Its camera.
    pub camera: PinholeCamera,
    /// The scenario (the target's pose trajectory, the desired view).
    pub scenario: Scenario,
    /// How far the drawn frustum reaches (m): the mean desired depth.
    pub frustum_depth: f64,
}

/// What the derived channels need of the scenario and the run.
#[derive(Debug, Clone)]
pub struct RecordContext {
    /// Step (s).
    pub dt: f64,
    /// Log time is simulated time (lockstep, `sim`): start + k·dt, so
    /// playback runs at the experiment's speed; otherwise the wall clock.
    pub sim_clock: bool,
    /// Link lengths (m), both arms.
    pub lengths: [f64; 2],
    /// Height of the MASTER's plane above the SLAVE's (m).
    pub plane_distance: f64,
    /// Image scale k = αλ/h (px per m in the MASTER's plane).
    pub k: f64,
    /// Principal point (c_u, c_v) in pixel indices.
    pub principal: (f64, f64),
    /// Full image size (px).
    pub width: u32,
    /// Full image size (px).
    pub height: u32,
    /// Desired image points about the principal point (the paper's
    /// (x+, y+, x−, y−), or a serial arm's x, y per point); for the
    /// centroid feature set both are the desired centroid.
    pub desired: [f64; MAX_FEATURES],
    /// The recorded arrays' lengths.
    pub dims: Dims,
    /// A serial arm's geometry, for the 3-D scene.
    pub serial: Option<SerialGeometry>,
    /// Half-size of vision's tracking windows (px).
    pub track_window: f64,
    /// Record the 3-D scene every this many steps.
    pub pose_every: u64,
    /// The CPU the writer thread runs on (None: wherever the recorder was
    /// started). In `run` it is the plant's, not the CPU vision, the
    /// controller and the supervisor share; in realtime the plant's
    /// SCHED_FIFO keeps the writer from delaying a tick.
    pub writer_cpu: Option<usize>,
    /// Serve the channels live over the Foxglove WebSocket protocol here
    /// (port 0: any free port; the address taken is printed).
    pub live: Option<std::net::SocketAddr>,
    /// How the chunks are compressed.
    pub compression: super::data::Compression,
}

impl RecordContext {
    /// The context of a run of `sc`; `sim_clock` as in [`RecordContext::sim_clock`].
    pub fn new(sc: &Scenario, sim_clock: bool, image_every: u64) -> Self {
        let cam = sc.camera();
        let k = cam.k();
        let set = sc.feature_set();
        let half = sc.target.segment_length / 2.0;
        let d = set.desired(k, half);
        let mut desired = vservo_shm_types::padded(&match set {
            FeatureSet::Points => [d[0], d[1], d[2], d[3]],
            FeatureSet::Centroid => [d[0], d[1], d[0], d[1]],
        });
        let mut principal = cam.principal_point();
        let mut dims = Dims::default();
        let serial = sc.serial_arm().map(|arm| {
            let camera = sc.eye_camera();
            let (want, _) = sc.desired_view();
            desired = vservo_shm_types::padded(&want);
            principal = (camera.cu, camera.cv);
            let np = sc.target.points.len();
            dims = Dims {
                joints: arm.n(),
                master_joints: 0,
                tip: 3,
                pi: 3 * np,
                features: 2 * np,
            };
            let to_cam = sc.desired_camera_in_target().inverse();
            let frustum_depth = sc
                .target
                .points
                .iter()
                .map(|p| (to_cam * nalgebra::Point3::from(*p)).z)
                .sum::<f64>()
                / np.max(1) as f64;
            SerialGeometry {
                arm,
                camera,
                scenario: sc.clone(),
                frustum_depth,
            }
        });
        Self {
            dt: sc.dt(),
            sim_clock,
            lengths: sc.arm.lengths,
            plane_distance: sc.camera.plane_distance,
            k,
            principal,
            dims,
            serial,
            width: sc.camera.width as u32,
            height: sc.camera.height as u32,
            desired,
            track_window: sc.vision.track_window as f64,
            pose_every: if image_every > 0 { image_every } else { 20 },
            writer_cpu: None,
            live: None,
            compression: super::data::Compression::default(),
        }
    }

    /// A point of the paper's image frame (x = u − c_u, y = v − c_v) in the
    /// pixel coordinates of an image downsampled by `scale`, whose origin is
    /// the top-left corner of the top-left pixel (Foxglove's convention):
    /// pixel index u has its centre at u + 0.5.
    pub fn to_image(&self, x: f64, y: f64, scale: u32) -> Point2 {
        let s = scale.max(1) as f64;
        Point2 {
            x: (self.principal.0 + x + 0.5) / s,
            y: (self.principal.1 + y + 0.5) / s,
        }
    }

    /// [`RecordContext::to_image`] of a feature (x, y): every arm's
    /// features are measured from the principal point.
    fn feature(&self, x: f64, y: f64, scale: u32) -> Point2 {
        self.to_image(x, y, scale)
    }

    /// Points the features stand for.
    fn points(&self) -> usize {
        self.dims.features / 2
    }
}

/// The camera's frame in /tf, which the image and its calibration name.
pub const CAMERA_FRAME: &str = "slave_camera";

/// The camera's calibration for its image downsampled by `scale`, in
/// [`CAMERA_FRAME`] (z forward from the lens): a point given in that frame
/// projected through K lands where the overlay draws it (pixel coordinates
/// whose origin is the top-left corner of the top-left pixel, as the
/// annotations'). A serial arm's camera is a plain pinhole, x right and y
/// down. The paper's image is the mirror of what a lens looking at the
/// target gives (SPEC §1); its frame keeps z toward the target and x
/// along the last link, so y points up the image and fy is negative.
pub fn calibration(ctx: &RecordContext, ts: Timestamp, scale: u32) -> CameraCalibration {
    let s = scale.max(1) as f64;
    let (fx, fy) = match &ctx.serial {
        Some(g) => (g.camera.fx, g.camera.fy),
        None => {
            let alpha_lambda = ctx.k * ctx.plane_distance;
            (alpha_lambda, -alpha_lambda)
        }
    };
    let (cx, cy) = ((ctx.principal.0 + 0.5) / s, (ctx.principal.1 + 0.5) / s);
    let (fx, fy) = (fx / s, fy / s);
    CameraCalibration {
        timestamp: Some(ts),
        frame_id: CAMERA_FRAME.into(),
        width: ctx.width / scale.max(1),
        height: ctx.height / scale.max(1),
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: vec![fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }
}

/// Foxglove's timestamp of `ns` since the epoch.
pub fn stamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

const MEASURED: (f64, f64, f64) = (0.1, 0.9, 0.2);
const DESIRED: (f64, f64, f64) = (1.0, 0.3, 0.2);
const WINDOW: (f64, f64, f64) = (0.3, 0.6, 1.0);

fn rgb(c: (f64, f64, f64)) -> Option<Color> {
    color(c.0, c.1, c.2, 1.0)
}

/// The overlay of one recorded image: the measured points (circles), the
/// desired ones (crosses), vision's tracking windows (squares around where
/// it searched: the last measurement moved on by the last displacement),
/// each point's trail over the recent recorded images (line strips), and
/// the feature-error norm as text.
pub fn annotations(
    ctx: &RecordContext,
    ts: Timestamp,
    scale: u32,
    f: &Features,
    prev: &[Features; 2],
    trail: &[[f64; MAX_FEATURES]],
) -> ImageAnnotations {
    let np = ctx.points();
    let s = scale.max(1) as f64;
    let valid = f.valid != 0;
    let mut circles = Vec::new();
    let mut points = Vec::new();
    let mut texts = Vec::new();
    if valid {
        for i in 0..np {
            circles.push(CircleAnnotation {
                timestamp: Some(ts),
                position: Some(ctx.feature(f.points[2 * i], f.points[2 * i + 1], scale)),
                diameter: 12.0 / s,
                thickness: 2.0,
                fill_color: color(0.0, 0.0, 0.0, 0.0),
                outline_color: rgb(MEASURED),
                metadata: vec![KeyValuePair {
                    key: "point".into(),
                    value: match (ctx.serial.is_some(), i) {
                        (true, _) => (i + 1).to_string(),
                        (false, 0) => "+".into(),
                        (false, _) => "-".into(),
                    },
                }],
            });
        }
    }
    let arm = 6.0 / s;
    let mut cross = Vec::new();
    for i in 0..np {
        let c = ctx.feature(ctx.desired[2 * i], ctx.desired[2 * i + 1], scale);
        cross.extend([
            Point2 {
                x: c.x - arm,
                y: c.y - arm,
            },
            Point2 {
                x: c.x + arm,
                y: c.y + arm,
            },
            Point2 {
                x: c.x - arm,
                y: c.y + arm,
            },
            Point2 {
                x: c.x + arm,
                y: c.y - arm,
            },
        ]);
    }
    points.push(PointsAnnotation {
        timestamp: Some(ts),
        r#type: points_annotation::Type::LineList as i32,
        points: cross,
        outline_color: rgb(DESIRED),
        thickness: 2.0,
        ..Default::default()
    });
    if prev.iter().all(|p| p.valid != 0) {
        let w = ctx.track_window;
        for i in 0..np {
            let (x, y) = (2 * i, 2 * i + 1);
            let cx = 2.0 * prev[0].points[x] - prev[1].points[x];
            let cy = 2.0 * prev[0].points[y] - prev[1].points[y];
            let corners = [(-w, -w), (w, -w), (w, w), (-w, w)]
                .map(|(dx, dy)| ctx.feature(cx + dx, cy + dy, scale));
            points.push(PointsAnnotation {
                timestamp: Some(ts),
                r#type: points_annotation::Type::LineLoop as i32,
                points: corners.to_vec(),
                outline_color: rgb(WINDOW),
                thickness: 1.0,
                ..Default::default()
            });
        }
    }
    for i in 0..np {
        let line: Vec<Point2> = trail
            .iter()
            .filter(|p| p[0].is_finite())
            .map(|p| ctx.feature(p[2 * i], p[2 * i + 1], scale))
            .collect();
        if line.len() >= 2 {
            points.push(PointsAnnotation {
                timestamp: Some(ts),
                r#type: points_annotation::Type::LineStrip as i32,
                points: line,
                outline_color: color(MEASURED.0, MEASURED.1, MEASURED.2, 0.5),
                thickness: 1.0,
                ..Default::default()
            });
        }
    }
    let err = if valid {
        let e: f64 = (0..2 * np)
            .map(|j| (f.points[j] - ctx.desired[j]).powi(2))
            .sum();
        format!("‖ξ − ξd‖ = {:.2} px  (step {})", e.sqrt(), f.step)
    } else {
        format!("no measurement  (step {})", f.step)
    };
    texts.push(TextAnnotation {
        timestamp: Some(ts),
        position: Some(Point2 { x: 4.0, y: 14.0 }),
        text: err,
        font_size: 12.0,
        text_color: color(1.0, 1.0, 1.0, 1.0),
        background_color: color(0.0, 0.0, 0.0, 0.6),
        metadata: Vec::new(),
    });
    ImageAnnotations {
        timestamp: Some(ts),
        circles,
        points,
        texts,
        metadata: Vec::new(),
    }
}

fn about_z(theta: f64) -> Quaternion {
    let (s, c) = (theta / 2.0).sin_cos();
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: s,
        w: c,
    }
}

fn v3(x: f64, y: f64, z: f64) -> Option<Vector3> {
    Some(Vector3 { x, y, z })
}

fn tf(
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

/// The frame tree of one step: world → slave_link1 → slave_link2 →
/// slave_camera (at the tip, z forward from the lens toward the MASTER's
/// plane and x along the last link: the link's own axes; the paper's
/// mirrored image is in the calibration, see [`calibration`]), and world →
/// master_link1 (at z = h) → master_link2 → master_target.
pub fn transforms(
    ctx: &RecordContext,
    ts: Timestamp,
    st: &PlantState,
    gt: &GroundTruth,
) -> FrameTransforms {
    if let Some(g) = &ctx.serial {
        return serial_transforms(g, ctx.dt, ts, st);
    }
    let [l1, l2] = ctx.lengths;
    let h = ctx.plane_distance;
    let none = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
    FrameTransforms {
        transforms: vec![
            tf(
                ts,
                "world",
                "slave_link1",
                v3(0.0, 0.0, 0.0),
                about_z(st.q[0]),
            ),
            tf(
                ts,
                "slave_link1",
                "slave_link2",
                v3(l1, 0.0, 0.0),
                about_z(st.q[1]),
            ),
            tf(ts, "slave_link2", CAMERA_FRAME, v3(l2, 0.0, 0.0), none),
            tf(
                ts,
                "world",
                "master_link1",
                v3(0.0, 0.0, h),
                about_z(gt.master_q[0]),
            ),
            tf(
                ts,
                "master_link1",
                "master_link2",
                v3(l1, 0.0, 0.0),
                about_z(gt.master_q[1]),
            ),
            tf(ts, "master_link2", "master_target", v3(l2, 0.0, 0.0), none),
        ],
    }
}

fn p3(x: f64, y: f64, z: f64) -> Point3 {
    Point3 { x, y, z }
}

fn arm_entity(
    ts: Timestamp,
    id: &str,
    q: [f64; 2],
    l: [f64; 2],
    z: f64,
    c: Option<Color>,
) -> SceneEntity {
    let elbow = (l[0] * q[0].cos(), l[0] * q[0].sin());
    let phi = q[0] + q[1];
    let tip = (elbow.0 + l[1] * phi.cos(), elbow.1 + l[1] * phi.sin());
    let joints = [(0.0, 0.0), elbow, tip];
    SceneEntity {
        timestamp: Some(ts),
        frame_id: "world".into(),
        id: id.into(),
        frame_locked: false,
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            thickness: 0.02,
            points: joints.iter().map(|&(x, y)| p3(x, y, z)).collect(),
            color: c,
            ..Default::default()
        }],
        spheres: joints
            .iter()
            .map(|&(x, y)| SpherePrimitive {
                pose: Some(Pose {
                    position: v3(x, y, z),
                    orientation: Some(about_z(0.0)),
                }),
                size: v3(0.04, 0.04, 0.04),
                color: c,
            })
            .collect(),
        ..Default::default()
    }
}

/// Both arms, the target's points and the camera's view of the MASTER's
/// plane, in the world frame.
pub fn scene(ctx: &RecordContext, ts: Timestamp, st: &PlantState, gt: &GroundTruth) -> SceneUpdate {
    if let Some(g) = &ctx.serial {
        return serial_scene(g, ts, st, gt);
    }
    let h = ctx.plane_distance;
    let slave = arm_entity(
        ts,
        "slave",
        head::<2, 7>(&st.q),
        ctx.lengths,
        0.0,
        color(0.2, 0.5, 1.0, 1.0),
    );
    let master = arm_entity(
        ts,
        "master",
        head::<2, 7>(&gt.master_q),
        ctx.lengths,
        h,
        color(1.0, 0.6, 0.1, 1.0),
    );
    let target = SceneEntity {
        timestamp: Some(ts),
        frame_id: "world".into(),
        id: "target".into(),
        spheres: (0..2)
            .map(|i| SpherePrimitive {
                pose: Some(Pose {
                    position: v3(gt.pi[2 * i], gt.pi[2 * i + 1], h),
                    orientation: Some(about_z(0.0)),
                }),
                size: v3(0.03, 0.03, 0.03),
                color: color(1.0, 0.1, 0.1, 1.0),
            })
            .collect(),
        ..Default::default()
    };
    // The image's corners seen in the MASTER's plane: camera coordinates
    // (x/k, y/k, −h), i.e. tip + X x_c + Y y_c + h z_world.
    let phi = st.q[0] + st.q[1];
    let (s, c) = phi.sin_cos();
    let [l1, l2] = ctx.lengths;
    let tip = (l1 * st.q[0].cos() + l2 * c, l1 * st.q[0].sin() + l2 * s);
    let (w, hh) = (ctx.width as f64, ctx.height as f64);
    let corner = |u: f64, v: f64| {
        let (x, y) = ((u - ctx.principal.0) / ctx.k, (v - ctx.principal.1) / ctx.k);
        p3(tip.0 + x * c + y * s, tip.1 + x * s - y * c, h)
    };
    let corners = [
        corner(-0.5, -0.5),
        corner(w - 0.5, -0.5),
        corner(w - 0.5, hh - 0.5),
        corner(-0.5, hh - 0.5),
    ];
    let origin = p3(tip.0, tip.1, 0.0);
    let frustum = frustum_entity(ts, origin, &corners);
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![slave, master, target, frustum],
    }
}

/// The camera's frustum: lines from its centre to the image's corners
/// where they are drawn, and around them.
fn frustum_entity(ts: Timestamp, origin: Point3, corners: &[Point3; 4]) -> SceneEntity {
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

fn pose_of(i: &nalgebra::Isometry3<f64>) -> (Option<Vector3>, Quaternion) {
    let t = i.translation.vector;
    let q = i.rotation;
    (
        v3(t.x, t.y, t.z),
        Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    )
}

fn joints_of(st: &PlantState) -> JointVector {
    let mut q = JointVector::zeros();
    let n = st.n();
    q.as_mut_slice()[..n].copy_from_slice(&st.q[..n]);
    q
}

/// A serial arm's frame tree, each frame given in the world: slave_base,
/// slave_link1 … slave_link{n} (the arm's link frames), slave_camera, the
/// target's frame and the camera's desired pose relative to it; for an
/// arm from a URDF file also every link of the file below `base_link`,
/// named as in the file, each from its parent link as robot_state_publisher
/// gives them (so that a viewer's URDF layer can draw the robot).
fn serial_transforms(
    g: &SerialGeometry,
    dt: f64,
    ts: Timestamp,
    st: &PlantState,
) -> FrameTransforms {
    let q = joints_of(st);
    let frames = g.arm.frames(&q);
    let n = g.arm.n();
    let mut out = Vec::with_capacity(n + 4);
    for (i, f) in frames.iter().enumerate().take(n + 1) {
        let (t, r) = pose_of(f);
        let name = if i == 0 {
            "slave_base".to_string()
        } else {
            format!("slave_link{i}")
        };
        out.push(tf(ts, "world", &name, t, r));
    }
    let (t, r) = pose_of(&(frames[n] * g.camera.hand_eye));
    out.push(tf(ts, "world", "slave_camera", t, r));
    let target = g.scenario.target_motion_at(st.step as f64 * dt).frame;
    let (t, r) = pose_of(&target);
    out.push(tf(ts, "world", "target", t, r));
    let (t, r) = pose_of(&g.scenario.desired_camera_in_target());
    out.push(tf(ts, "target", "desired_camera", t, r));
    if let Some(chain) = g.scenario.arm.chain.as_deref() {
        let (t, r) = pose_of(&frames[0]);
        out.push(tf(ts, "world", &chain.base_link, t, r));
        for j in &chain.tree {
            let (t, r) = pose_of(&j.transform(q.as_slice()));
            out.push(tf(ts, &j.parent, &j.child, t, r));
        }
    }
    FrameTransforms { transforms: out }
}

/// A serial arm, its camera's frustum, the target's points and where the
/// camera should be, in the world frame.
fn serial_scene(
    g: &SerialGeometry,
    ts: Timestamp,
    st: &PlantState,
    gt: &GroundTruth,
) -> SceneUpdate {
    let q = joints_of(st);
    let frames = g.arm.frames(&q);
    let n = g.arm.n();
    let cam = frames[n] * g.camera.hand_eye;
    let mut joints: Vec<Point3> = frames
        .iter()
        .take(n + 1)
        .map(|f| p3(f.translation.x, f.translation.y, f.translation.z))
        .collect();
    joints.push(p3(cam.translation.x, cam.translation.y, cam.translation.z));
    let blue = color(0.2, 0.5, 1.0, 1.0);
    let ball = |p: &Point3, size: f64, c: Option<Color>| SpherePrimitive {
        pose: Some(Pose {
            position: v3(p.x, p.y, p.z),
            orientation: Some(about_z(0.0)),
        }),
        size: v3(size, size, size),
        color: c,
    };
    let slave = SceneEntity {
        timestamp: Some(ts),
        frame_id: "world".into(),
        id: "slave".into(),
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            thickness: 0.02,
            points: joints.clone(),
            color: blue,
            ..Default::default()
        }],
        spheres: joints.iter().map(|p| ball(p, 0.04, blue)).collect(),
        ..Default::default()
    };
    let np = gt.pi_n() / 3;
    let red = color(1.0, 0.1, 0.1, 1.0);
    let target = SceneEntity {
        timestamp: Some(ts),
        frame_id: "world".into(),
        id: "target".into(),
        spheres: (0..np)
            .map(|i| {
                ball(
                    &p3(gt.pi[3 * i], gt.pi[3 * i + 1], gt.pi[3 * i + 2]),
                    0.02,
                    red,
                )
            })
            .collect(),
        ..Default::default()
    };
    let desired = SceneEntity {
        timestamp: Some(ts),
        frame_id: "world".into(),
        id: "desired_camera".into(),
        spheres: vec![ball(
            &p3(gt.master_tip[0], gt.master_tip[1], gt.master_tip[2]),
            0.03,
            color(1.0, 0.6, 0.1, 1.0),
        )],
        ..Default::default()
    };
    // The image's corners at the desired depth, seen from the camera.
    let (c, d) = (&g.camera, g.frustum_depth);
    let corner = |u: f64, v: f64| {
        let p = cam * nalgebra::Point3::new((u - c.cu) / c.fx * d, (v - c.cv) / c.fy * d, d);
        p3(p.x, p.y, p.z)
    };
    let corners = [
        corner(-0.5, -0.5),
        corner(c.width - 0.5, -0.5),
        corner(c.width - 0.5, c.height - 0.5),
        corner(-0.5, c.height - 0.5),
    ];
    let origin = p3(cam.translation.x, cam.translation.y, cam.translation.z);
    let frustum = frustum_entity(ts, origin, &corners);
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![slave, target, desired, frustum],
    }
}

//! The channels Foxglove draws, derived from the recorded samples: the
//! features over the camera image (`foxglove.ImageAnnotations`), both arms,
//! the camera frustum and the target in 3-D (`foxglove.FrameTransforms`,
//! `foxglove.SceneUpdate`), and one plot-ready row per step. Built on the
//! writer's thread, never on the loop's. What differs between arms is an
//! [`ArmDrawing`] chosen once per run: the paper's two-link arms
//! (`planar_scene`) or a serial arm (SPEC §9) drawn from its DH model
//! (`serial_scene`).

use std::sync::Arc;

use foxglove::messages::{
    CameraCalibration, CircleAnnotation, FrameTransforms, ImageAnnotations, KeyValuePair, Point2,
    PointsAnnotation, SceneUpdate, TextAnnotation, Timestamp, points_annotation,
};
use vservo_model::Scenario;
use vservo_shm_types::{Features, GroundTruth, MAX_FEATURES, PlantState};

use super::draw::color;
pub use super::draw::{ArmDrawing, CAMERA_FRAME, Dims};
use super::planar_scene::PlanarDrawing;
use super::serial_scene::SerialDrawing;

/// What the derived channels need of the scenario and the run.
#[derive(Debug, Clone)]
pub struct RecordContext {
    /// Step (s).
    pub dt: f64,
    /// Log time is simulated time (lockstep, `sim`): start + k·dt, so
    /// playback runs at the experiment's speed; otherwise the wall clock.
    pub sim_clock: bool,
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
    /// The arm as it is drawn: the one place the recorder tells arms
    /// apart is where this is chosen ([`RecordContext::new`]).
    pub arm: Arc<dyn ArmDrawing>,
    /// The URDF file the arm was read from, attached to the recording for a
    /// viewer's URDF layer.
    pub urdf: Option<String>,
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
        let arm: Arc<dyn ArmDrawing> = match sc.serial_arm() {
            Some(chain) => Arc::new(SerialDrawing::new(sc, chain)),
            None => Arc::new(PlanarDrawing::new(sc)),
        };
        Self {
            dt: sc.dt(),
            sim_clock,
            principal: arm.principal(),
            dims: arm.dims(),
            desired: arm.desired(),
            arm,
            urdf: sc.arm.urdf_xml.clone(),
            width: sc.camera.width as u32,
            height: sc.camera.height as u32,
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

/// The camera's calibration for its image downsampled by `scale`, in
/// [`CAMERA_FRAME`] (z forward from the lens): a point given in that frame
/// projected through K lands where the overlay draws it (pixel coordinates
/// whose origin is the top-left corner of the top-left pixel, as the
/// annotations'); the focal lengths are the arm's ([`ArmDrawing::focal`]).
pub fn calibration(ctx: &RecordContext, ts: Timestamp, scale: u32) -> CameraCalibration {
    let s = scale.max(1) as f64;
    let (fx, fy) = ctx.arm.focal();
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

const MEASURED: (f64, f64, f64) = (0.1, 0.9, 0.2);
const DESIRED: (f64, f64, f64) = (1.0, 0.3, 0.2);
const WINDOW: (f64, f64, f64) = (0.3, 0.6, 1.0);

fn rgb(c: (f64, f64, f64)) -> Option<foxglove::messages::Color> {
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
                    value: ctx.arm.point_label(i),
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

/// The frame tree of one step (the arm's, [`ArmDrawing::transforms`]).
pub fn transforms(
    ctx: &RecordContext,
    ts: Timestamp,
    st: &PlantState,
    gt: &GroundTruth,
) -> FrameTransforms {
    ctx.arm.transforms(ts, st, gt)
}

/// The 3-D scene of one step (the arm's, [`ArmDrawing::scene`]).
pub fn scene(ctx: &RecordContext, ts: Timestamp, st: &PlantState, gt: &GroundTruth) -> SceneUpdate {
    ctx.arm.scene(ts, st, gt)
}

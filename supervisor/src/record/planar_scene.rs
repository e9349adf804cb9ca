//! The paper's two-link arms as the recorder draws them: both arms, the
//! target's two points and the camera's view of the MASTER's plane.

use foxglove::messages::{
    Color, FrameTransforms, LinePrimitive, Pose, Quaternion, SceneEntity, SceneUpdate,
    SpherePrimitive, Timestamp, line_primitive,
};
use vservo_model::{FeatureSet, Scenario};
use vservo_shm_types::{GroundTruth, MAX_FEATURES, PlantState, head};

use super::draw::{
    ArmDrawing, CAMERA_FRAME, Dims, about_z, color, frustum_entity, p3, tf, update, v3,
};

/// The two-link arms' drawing.
#[derive(Debug, Clone)]
pub struct PlanarDrawing {
    /// Link lengths (m), both arms.
    lengths: [f64; 2],
    /// Height of the MASTER's plane above the SLAVE's (m).
    plane_distance: f64,
    /// Image scale k = αλ/h (px per m in the MASTER's plane).
    k: f64,
    principal: (f64, f64),
    /// Full image size (px).
    size: (f64, f64),
    desired: [f64; MAX_FEATURES],
}

impl PlanarDrawing {
    /// The drawing of `sc`'s arms.
    pub fn new(sc: &Scenario) -> Self {
        let cam = sc.camera();
        let k = cam.k();
        let set = sc.feature_set();
        let d = set.desired(k, sc.target.segment_length / 2.0);
        Self {
            lengths: sc.arm.lengths,
            plane_distance: sc.camera.plane_distance,
            k,
            principal: cam.principal_point(),
            size: (sc.camera.width as f64, sc.camera.height as f64),
            desired: vservo_shm_types::padded(&match set {
                FeatureSet::Points => [d[0], d[1], d[2], d[3]],
                FeatureSet::Centroid => [d[0], d[1], d[0], d[1]],
            }),
        }
    }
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

impl ArmDrawing for PlanarDrawing {
    fn dims(&self) -> Dims {
        Dims::default()
    }

    fn principal(&self) -> (f64, f64) {
        self.principal
    }

    fn desired(&self) -> [f64; MAX_FEATURES] {
        self.desired
    }

    /// The paper's image is the mirror of what a lens looking at the
    /// target gives (SPEC §1); its frame keeps z toward the target and x
    /// along the last link, so y points up the image and f_y is negative.
    fn focal(&self) -> (f64, f64) {
        let alpha_lambda = self.k * self.plane_distance;
        (alpha_lambda, -alpha_lambda)
    }

    fn point_label(&self, i: usize) -> String {
        if i == 0 { "+" } else { "-" }.into()
    }

    /// world → slave_link1 → slave_link2 → slave_camera (at the tip, z
    /// forward from the lens toward the MASTER's plane and x along the last
    /// link: the link's own axes; the mirrored image is in the
    /// calibration), and world → master_link1 (at z = h) → master_link2 →
    /// master_target.
    fn transforms(&self, ts: Timestamp, st: &PlantState, gt: &GroundTruth) -> FrameTransforms {
        let [l1, l2] = self.lengths;
        let h = self.plane_distance;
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

    /// Both arms, the target's points and the camera's view of the
    /// MASTER's plane.
    fn scene(&self, ts: Timestamp, st: &PlantState, gt: &GroundTruth) -> SceneUpdate {
        let h = self.plane_distance;
        let slave = arm_entity(
            ts,
            "slave",
            head::<2, 7>(&st.q),
            self.lengths,
            0.0,
            color(0.2, 0.5, 1.0, 1.0),
        );
        let master = arm_entity(
            ts,
            "master",
            head::<2, 7>(&gt.master_q),
            self.lengths,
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
        // The image's corners seen in the MASTER's plane: camera
        // coordinates (x/k, y/k, −h), i.e. tip + X x_c + Y y_c + h z_world.
        let phi = st.q[0] + st.q[1];
        let (s, c) = phi.sin_cos();
        let [l1, l2] = self.lengths;
        let tip = (l1 * st.q[0].cos() + l2 * c, l1 * st.q[0].sin() + l2 * s);
        let (w, hh) = self.size;
        let corner = |u: f64, v: f64| {
            let (x, y) = (
                (u - self.principal.0) / self.k,
                (v - self.principal.1) / self.k,
            );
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
        update(vec![slave, master, target, frustum])
    }
}

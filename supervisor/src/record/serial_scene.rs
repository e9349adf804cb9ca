//! A serial arm (SPEC §9) as the recorder draws it, from its DH model:
//! every link frame, the camera, its frustum, the target's frame and
//! points and the camera's desired pose.

use foxglove::messages::{
    Color, FrameTransforms, LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneUpdate,
    SpherePrimitive, Timestamp, Vector3, line_primitive,
};
use vservo_model::Scenario;
use vservo_model::eye_in_hand::PinholeCamera;
use vservo_model::serial::{JointVector, SerialArm, quaternion_iso};
use vservo_shm_types::{GroundTruth, MAX_FEATURES, PlantState};

use super::draw::{ArmDrawing, Dims, about_z, color, frustum_entity, p3, tf, update, v3};

/// A serial arm's drawing.
#[derive(Debug, Clone)]
pub struct SerialDrawing {
    /// The SLAVE's model.
    arm: SerialArm,
    /// Its camera.
    camera: PinholeCamera,
    /// The scenario (the target's pose trajectory, the desired view, the
    /// URDF's link tree).
    scenario: Scenario,
    /// How far the drawn frustum reaches (m): the mean desired depth.
    frustum_depth: f64,
    desired: [f64; MAX_FEATURES],
}

impl SerialDrawing {
    /// The drawing of `arm`, the SLAVE of `sc`.
    pub fn new(sc: &Scenario, arm: SerialArm) -> Self {
        let (want, _) = sc.desired_view();
        let np = sc.target.points.len();
        let to_cam = sc.desired_camera_in_target().inverse();
        let frustum_depth = sc
            .target
            .points
            .iter()
            .map(|p| (to_cam * nalgebra::Point3::from(*p)).z)
            .sum::<f64>()
            / np.max(1) as f64;
        Self {
            arm,
            camera: sc.eye_camera(),
            scenario: sc.clone(),
            frustum_depth,
            desired: vservo_shm_types::padded(&want),
        }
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

impl ArmDrawing for SerialDrawing {
    fn dims(&self) -> Dims {
        let np = self.scenario.target.points.len();
        Dims {
            joints: self.arm.n(),
            master_joints: 0,
            tip: 3,
            pi: 3 * np,
            features: 2 * np,
        }
    }

    fn principal(&self) -> (f64, f64) {
        (self.camera.cu, self.camera.cv)
    }

    fn desired(&self) -> [f64; MAX_FEATURES] {
        self.desired
    }

    /// A plain pinhole, x right and y down.
    fn focal(&self) -> (f64, f64) {
        (self.camera.fx, self.camera.fy)
    }

    fn point_label(&self, i: usize) -> String {
        (i + 1).to_string()
    }

    /// Each frame given in the world: slave_base, slave_link1 …
    /// slave_link{n} (the arm's link frames), slave_camera, the target's
    /// frame and the camera's desired pose relative to it; for an arm from
    /// a URDF file also every link of the file below `base_link`, named as
    /// in the file, each from its parent link as robot_state_publisher
    /// gives them (so that a viewer's URDF layer can draw the robot).
    fn transforms(&self, ts: Timestamp, st: &PlantState, _: &GroundTruth) -> FrameTransforms {
        let q = joints_of(st);
        let frames = self.arm.frames(&q).map(|f| quaternion_iso(&f));
        let n = self.arm.n();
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
        let (t, r) = pose_of(&(frames[n] * self.camera.hand_eye));
        out.push(tf(ts, "world", "slave_camera", t, r));
        let sc = &self.scenario;
        let target = sc.target_motion_at(st.step as f64 * sc.dt()).frame;
        let (t, r) = pose_of(&target);
        out.push(tf(ts, "world", "target", t, r));
        let (t, r) = pose_of(&sc.desired_camera_in_target());
        out.push(tf(ts, "target", "desired_camera", t, r));
        if let Some(chain) = sc.arm.chain.as_deref() {
            let (t, r) = pose_of(&frames[0]);
            out.push(tf(ts, "world", &chain.base_link, t, r));
            for j in &chain.tree {
                let (t, r) = pose_of(&j.transform(q.as_slice()));
                out.push(tf(ts, &j.parent, &j.child, t, r));
            }
        }
        FrameTransforms { transforms: out }
    }

    /// The arm, its camera's frustum, the target's points and where the
    /// camera should be.
    fn scene(&self, ts: Timestamp, st: &PlantState, gt: &GroundTruth) -> SceneUpdate {
        let q = joints_of(st);
        let frames = self.arm.frames(&q).map(|f| quaternion_iso(&f));
        let n = self.arm.n();
        let cam = frames[n] * self.camera.hand_eye;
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
        let (c, d) = (&self.camera, self.frustum_depth);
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
        update(vec![slave, target, desired, frustum])
    }
}

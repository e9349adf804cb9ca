//! The scenario keys of a serial arm (SPEC §9): `[[arm.links]]`, a DH
//! table with each link's inertial parameters, or `arm.urdf` with
//! `arm.base_link` and `arm.tip_link`, a chain of a URDF file; `arm.base`, the hand–eye
//! transform `camera.hand_eye`, the target's points `target.points` and
//! pose `target.pose`, and the SLAVE's start `slave.q0_deg`.
//!
//! A scenario without `[[arm.links]]` is the paper's planar two-link
//! experiment and none of these keys may be set in it. Poses are written
//! `[x, y, z, roll, pitch, yaw]`: metres, then degrees about the fixed x, y
//! and z axes, R = Rz(yaw) Ry(pitch) Rx(roll).

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

use crate::Scenario;
use crate::eye_in_hand::{MAX_POINTS, PinholeCamera};
use crate::link_config::{JointName, LinkConfig};
use crate::scenario::{ArmConfig, BUILTIN_ROBOTS, ScenarioError};
use crate::serial::{Geometry, JointKind, JointVector, Link, MAX_JOINTS, SerialArm};

/// A serial arm's joint limits, joint by joint (infinite where none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest position (rad; m for a prismatic joint).
    pub lower: [f64; MAX_JOINTS],
    /// Highest position.
    pub upper: [f64; MAX_JOINTS],
    /// Largest |q̇| (rad/s; m/s).
    pub velocity: [f64; MAX_JOINTS],
    /// Largest |τ| (N m; N).
    pub effort: [f64; MAX_JOINTS],
}

impl JointLimits {
    /// Joint i's distance to its nearer position limit at q (negative
    /// outside them; infinite without limits).
    pub fn margin(&self, i: usize, q: f64) -> f64 {
        (q - self.lower[i]).min(self.upper[i] - q)
    }
}

/// Largest URDF file read (bytes).
pub const MAX_URDF_BYTES: u64 = 4 << 20;

/// One joint of a serial arm as the scenario gives it, in SI units
/// (infinite where no limit is given).
struct JointSpec {
    prismatic: bool,
    lower: f64,
    upper: f64,
    velocity: f64,
    effort: f64,
}

impl ArmConfig {
    /// Reads the URDF arm, `arm.urdf` (relative to `file`, the scenario's
    /// path or `builtin:<name>`) or the text already in `arm.urdf_xml`,
    /// into `urdf_xml` and `chain`. A file the chain cannot be read from is
    /// an error naming the file, the element and what was expected.
    pub(crate) fn read_urdf(&mut self, file: &str) -> Result<(), ScenarioError> {
        if self.urdf.is_none() && self.urdf_xml.is_none() {
            return Ok(());
        }
        let key_error = |key: &str, message: String| ScenarioError {
            file: file.to_string(),
            line: None,
            key: key.to_string(),
            message,
        };
        if !self.links.is_empty() {
            return Err(key_error(
                "arm.urdf",
                "give the arm as a DH table, [[arm.links]], or as a URDF file, not both".into(),
            ));
        }
        let Some(tip) = self.tip_link.clone() else {
            return Err(key_error(
                "arm.tip_link",
                "a URDF arm names the link that carries the camera, e.g. tip_link = \"tool0\""
                    .into(),
            ));
        };
        let name = self.urdf.clone().unwrap_or_else(|| "arm.urdf_xml".into());
        let (shown, xml) = match (&self.urdf_xml, file.strip_prefix("builtin:")) {
            (Some(x), _) => (name, x.clone()),
            (None, Some(_)) => {
                let Some((_, x)) = BUILTIN_ROBOTS.iter().find(|(n, _)| *n == name) else {
                    let names: Vec<&str> = BUILTIN_ROBOTS.iter().map(|(n, _)| *n).collect();
                    return Err(key_error(
                        "arm.urdf",
                        format!("a built-in scenario's robot is one of {}", names.join(", ")),
                    ));
                };
                (format!("builtin:{name}"), x.to_string())
            }
            (None, None) => {
                let dir = std::path::Path::new(file)
                    .parent()
                    .unwrap_or(std::path::Path::new("."));
                let path = dir.join(&name);
                let text =
                    crate::bounded::read_text_bounded(&path, MAX_URDF_BYTES).map_err(|e| {
                        key_error(
                            "arm.urdf",
                            format!(
                                "cannot read {} (relative to the scenario file): {e}",
                                path.display()
                            ),
                        )
                    })?;
                (path.display().to_string(), text)
            }
        };
        let chain = crate::urdf::chain(&xml, self.base_link.as_deref(), &tip).map_err(|e| {
            if e.element.starts_with("arm.") {
                key_error(&e.element, format!("{shown}: {}", e.message))
            } else {
                ScenarioError {
                    file: shown.clone(),
                    line: e.line,
                    key: e.element,
                    message: e.message,
                }
            }
        })?;
        self.urdf_xml = Some(xml);
        self.chain = Some(std::sync::Arc::new(chain));
        Ok(())
    }
}

/// Fewest points a serial-arm scenario's target has.
pub const MIN_POINTS: usize = 2;

/// `[x, y, z, roll, pitch, yaw]` (m, deg) as an isometry.
pub fn pose(p: &[f64; 6]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_euler_angles(p[3].to_radians(), p[4].to_radians(), p[5].to_radians()),
    )
}

impl LinkConfig {
    fn dh(&self) -> Link {
        let [ixx, iyy, izz, ixy, iyz, ixz] = self.inertia;
        let (kind, offset) = match self.joint {
            JointName::Revolute => (JointKind::Revolute, self.offset.to_radians()),
            JointName::Prismatic => (JointKind::Prismatic, self.offset),
        };
        Link {
            kind,
            geometry: Geometry::Dh {
                a: self.a,
                alpha: self.alpha_deg.to_radians(),
                d: self.d,
                offset,
            },
            mass: self.mass,
            com: Vector3::from(self.com),
            inertia: Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz),
            friction: self.friction,
            armature: self.armature,
        }
    }
}

fn err(key: String, message: String) -> Result<(), (String, String)> {
    Err((key, message))
}

fn finite_within(v: &[f64], limit: f64) -> bool {
    v.iter().all(|x| x.is_finite() && x.abs() <= limit)
}

impl Scenario {
    /// Whether the scenario's arm is a serial arm from a DH table
    /// (`[[arm.links]]`) rather than the paper's planar two-link arm.
    pub fn is_serial(&self) -> bool {
        !self.arm.links.is_empty() || self.arm.chain.is_some()
    }

    /// The serial arm's number of joints (0 for the planar arm).
    pub fn serial_n(&self) -> usize {
        match &self.arm.chain {
            Some(c) => c.joints.len(),
            None => self.arm.links.len(),
        }
    }

    /// Each joint's kind and limits, in SI units.
    fn joint_specs(&self) -> Vec<JointSpec> {
        let fallback = |e: f64| {
            if e > 0.0 && e.is_finite() {
                e
            } else if self.arm.torque_limit > 0.0 {
                self.arm.torque_limit
            } else {
                f64::INFINITY
            }
        };
        if let Some(c) = &self.arm.chain {
            return c
                .joints
                .iter()
                .map(|j| JointSpec {
                    prismatic: j.kind == JointKind::Prismatic,
                    lower: j.lower,
                    upper: j.upper,
                    velocity: j.velocity,
                    effort: fallback(j.effort),
                })
                .collect();
        }
        self.arm
            .links
            .iter()
            .map(|c| {
                let unit = |v: f64| match c.joint {
                    JointName::Revolute => v.to_radians(),
                    JointName::Prismatic => v,
                };
                let [lower, upper] = c
                    .limits
                    .map_or([f64::NEG_INFINITY, f64::INFINITY], |l| l.map(unit));
                JointSpec {
                    prismatic: c.joint == JointName::Prismatic,
                    lower,
                    upper,
                    velocity: if c.velocity_limit > 0.0 {
                        unit(c.velocity_limit)
                    } else {
                        f64::INFINITY
                    },
                    effort: fallback(c.torque_limit),
                }
            })
            .collect()
    }

    /// The serial arm of `[[arm.links]]`, gravity `arm.gravity` along the
    /// world's −z; None for a planar scenario.
    pub fn serial_arm(&self) -> Option<SerialArm> {
        let links = match &self.arm.chain {
            Some(c) => {
                let mut links = c.links.clone();
                for (l, a) in links.iter_mut().zip(&self.arm.armature) {
                    l.armature = *a;
                }
                links
            }
            None => self.arm.links.iter().map(LinkConfig::dh).collect(),
        };
        SerialArm::new(
            links,
            pose(&self.arm.base.unwrap_or_default()),
            Vector3::new(0.0, 0.0, -self.arm.gravity),
        )
    }

    /// Each joint's torque limit (N m; 0: none), link by link.
    pub fn serial_torque_limits(&self) -> JointVector {
        let mut u = JointVector::zeros();
        for (i, j) in self.joint_specs().iter().enumerate() {
            u[i] = if j.effort.is_finite() { j.effort } else { 0.0 };
        }
        u
    }

    /// `controller.limit_margin` in each joint's unit (rad; m for a
    /// prismatic joint).
    pub fn controller_limit_margins(&self) -> [f64; MAX_JOINTS] {
        let mut m = [0.0; MAX_JOINTS];
        let band = self.controller.limit_margin;
        for (m, j) in m.iter_mut().zip(self.joint_specs().iter()) {
            *m = if j.prismatic {
                band * 1e-3
            } else {
                band.to_radians()
            };
        }
        m
    }

    /// `supervisor.joint_limit_warn` and `joint_limit_hold` in each
    /// joint's unit (rad; m for a prismatic joint).
    pub fn joint_limit_margins(&self) -> ([f64; MAX_JOINTS], [f64; MAX_JOINTS]) {
        let (mut warn, mut hold) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        let s = &self.supervisor;
        for (i, j) in self.joint_specs().iter().enumerate() {
            (warn[i], hold[i]) = if j.prismatic {
                (s.joint_limit_warn * 1e-3, s.joint_limit_hold * 1e-3)
            } else {
                (
                    s.joint_limit_warn.to_radians(),
                    s.joint_limit_hold.to_radians(),
                )
            };
        }
        (warn, hold)
    }

    /// Each joint's limits, link by link (rad, rad/s, N m; m and m/s for a
    /// prismatic joint); a limit not given is infinite.
    pub fn serial_limits(&self) -> JointLimits {
        let mut l = JointLimits {
            lower: [f64::NEG_INFINITY; MAX_JOINTS],
            upper: [f64::INFINITY; MAX_JOINTS],
            velocity: [f64::INFINITY; MAX_JOINTS],
            effort: [f64::INFINITY; MAX_JOINTS],
        };
        for (i, j) in self.joint_specs().iter().enumerate() {
            (l.lower[i], l.upper[i]) = (j.lower, j.upper);
            (l.velocity[i], l.effort[i]) = (j.velocity, j.effort);
        }
        l
    }

    /// The eye-in-hand camera of a serial arm: focal length λα px, the
    /// principal point at the image centre ((W − 1)/2, (H − 1)/2 with pixel
    /// centres at integers, as on the planar arm), `camera.hand_eye` from
    /// the flange.
    pub fn eye_camera(&self) -> PinholeCamera {
        let c = &self.camera;
        let f = c.focal_length * c.scale;
        PinholeCamera {
            fx: f,
            fy: f,
            cu: 0.5 * (c.width as f64 - 1.0),
            cv: 0.5 * (c.height as f64 - 1.0),
            width: c.width as f64,
            height: c.height as f64,
            hand_eye: pose(&c.hand_eye.unwrap_or_default()),
        }
    }

    /// The target's points in the world at the start: `target.points`
    /// placed by `target.pose`.
    pub fn target_points_world(&self) -> Vec<Vector3<f64>> {
        let t = pose(&self.target.pose.unwrap_or_default());
        self.target
            .points
            .iter()
            .map(|p| t * nalgebra::Point3::from(*p))
            .map(|p| p.coords)
            .collect()
    }

    /// The SLAVE's start of a serial arm, `slave.q0_deg` (rad; m for a
    /// prismatic joint).
    pub fn serial_q0(&self) -> JointVector {
        let mut q = JointVector::zeros();
        for (i, (v, j)) in self.slave.q0_deg.iter().zip(self.joint_specs()).enumerate() {
            q[i] = if j.prismatic { *v } else { v.to_radians() };
        }
        q
    }

    /// The keys of a serial arm: set together or not at all, each in range,
    /// M positive definite at the start and every point in view there.
    pub(crate) fn validate_serial(&self) -> Result<(), (String, String)> {
        if !self.is_serial() {
            let set = [
                ("arm.base", self.arm.base.is_some()),
                ("camera.hand_eye", self.camera.hand_eye.is_some()),
                ("target.points", !self.target.points.is_empty()),
                ("target.pose", self.target.pose.is_some()),
                ("target.pose_final", self.target.pose_final.is_some()),
                (
                    "target.desired_camera",
                    self.target.desired_camera.is_some(),
                ),
                ("slave.q0_deg", !self.slave.q0_deg.is_empty()),
                ("arm.base_link", self.arm.base_link.is_some()),
                ("arm.tip_link", self.arm.tip_link.is_some()),
                ("arm.armature", !self.arm.armature.is_empty()),
                (
                    "controller.depth",
                    self.controller.depth != crate::scenario::DepthSource::Desired,
                ),
            ];
            if let Some((k, _)) = set.iter().find(|(_, s)| *s) {
                return err(
                    k.to_string(),
                    "applies to a serial arm only: give the arm as a DH table, [[arm.links]], or a URDF file, arm.urdf"
                        .into(),
                );
            }
            return Ok(());
        }
        let n = self.serial_n();
        if n > MAX_JOINTS {
            return err(
                "arm.links".into(),
                format!("expected 1 to {MAX_JOINTS} links, got {n}"),
            );
        }
        for (i, l) in self.arm.links.iter().enumerate() {
            validate_link(i, l)?;
        }
        if self.arm.chain.is_some() {
            self.validate_urdf_keys()?;
        }
        for (k, p) in [
            ("arm.base", self.arm.base),
            ("camera.hand_eye", self.camera.hand_eye),
            ("target.pose", self.target.pose),
            ("target.pose_final", self.target.pose_final),
            ("target.desired_camera", self.target.desired_camera),
        ] {
            if let Some(p) = p
                && !(finite_within(&p[..3], 100.0) && finite_within(&p[3..], 720.0))
            {
                return err(
                    k.into(),
                    format!(
                        "expected [x, y, z] within ±100 m and [roll, pitch, yaw] within ±720°, got {p:?}"
                    ),
                );
            }
        }
        let np = self.target.points.len();
        if !(MIN_POINTS..=MAX_POINTS).contains(&np) {
            return err(
                "target.points".into(),
                format!(
                    "a serial arm's target has {MIN_POINTS} to {MAX_POINTS} points [x, y, z] (m, target frame), got {np}"
                ),
            );
        }
        if let Some(p) = self
            .target
            .points
            .iter()
            .find(|p| !finite_within(*p, 100.0))
        {
            return err(
                "target.points".into(),
                format!("expected finite coordinates within ±100 m, got {p:?}"),
            );
        }
        if self.slave.q0_deg.len() != n || !finite_within(&self.slave.q0_deg, 720.0) {
            return err(
                "slave.q0_deg".into(),
                format!(
                    "expected {n} finite joint values within ±720 (deg; m for a prismatic joint), one per link, got {:?}",
                    self.slave.q0_deg
                ),
            );
        }
        self.validate_limits()?;
        let arm = self.serial_arm().expect("1 to 7 links");
        let q0 = self.serial_q0();
        if arm.mass_matrix(&q0).cholesky().is_none() {
            return err(
                "arm.links".into(),
                "the mass matrix at slave.q0_deg is not positive definite: every joint needs mass, inertia or armature beyond it".into(),
            );
        }
        let view = self
            .eye_camera()
            .view(&arm, &q0, &self.target_points_world());
        if let Some(i) = (0..np).find(|i| !view.visible[*i]) {
            return err(
                "target.points".into(),
                format!(
                    "point {i} is not in the camera's view at slave.q0_deg (depth {:.3} m, image ({:.1}, {:.1}) px in {} × {})",
                    view.depth[i],
                    view.features[2 * i],
                    view.features[2 * i + 1],
                    self.camera.width,
                    self.camera.height
                ),
            );
        }
        let (want, seen) = self.desired_view();
        if let Some(i) = (0..np).find(|i| !seen[*i]) {
            return err(
                "target.desired_camera".into(),
                format!(
                    "point {i} is not in the camera's view from the desired pose (image ({:.1}, {:.1}) px in {} × {})",
                    want[2 * i],
                    want[2 * i + 1],
                    self.camera.width,
                    self.camera.height
                ),
            );
        }
        Ok(())
    }

    /// Each joint's limits in range, and the start inside them.
    fn validate_limits(&self) -> Result<(), (String, String)> {
        for (i, c) in self.arm.links.iter().enumerate() {
            if let Some([lo, hi]) = c.limits
                && !(finite_within(&[lo, hi], 720.0) && lo < hi)
            {
                return err(
                    format!("arm.links[{i}].limits"),
                    format!(
                        "expected [lower, upper] with lower < upper, finite within ±720, got [{lo}, {hi}]"
                    ),
                );
            }
            if !(c.velocity_limit.is_finite() && c.velocity_limit >= 0.0) {
                return err(
                    format!("arm.links[{i}].velocity_limit"),
                    format!("expected a limit ≥ 0 (0: none), got {}", c.velocity_limit),
                );
            }
        }
        let (l, q0) = (self.serial_limits(), self.serial_q0());
        if let Some(i) = (0..self.serial_n()).find(|&i| l.margin(i, q0[i]) < 0.0) {
            let (lo, hi, from) = match (&self.arm.chain, self.arm.links.get(i)) {
                (Some(c), _) => {
                    let (lo, hi) = (l.lower[i], l.upper[i]);
                    let deg = |v: f64| {
                        if c.joints[i].kind == JointKind::Prismatic {
                            v
                        } else {
                            v.to_degrees()
                        }
                    };
                    (
                        deg(lo),
                        deg(hi),
                        format!("joint \"{}\" <limit> of the URDF", c.joints[i].name),
                    )
                }
                (None, Some(c)) => {
                    let [lo, hi] = c.limits.unwrap_or_default();
                    (lo, hi, format!("arm.links[{i}].limits"))
                }
                (None, None) => unreachable!("a joint past the arm"),
            };
            return err(
                "slave.q0_deg".into(),
                format!(
                    "joint {} starts at {} outside its limits [{lo}, {hi}] ({from})",
                    i + 1,
                    self.slave.q0_deg[i]
                ),
            );
        }
        Ok(())
    }

    /// A URDF arm's own keys: no DH-only key, and one armature per joint.
    fn validate_urdf_keys(&self) -> Result<(), (String, String)> {
        let n = self.serial_n();
        if !(self.arm.armature.is_empty() || self.arm.armature.len() == n) {
            return err(
                "arm.armature".into(),
                format!(
                    "expected {n} values (kg m², one per joint of the chain), got {}",
                    self.arm.armature.len()
                ),
            );
        }
        if let Some(a) = self
            .arm
            .armature
            .iter()
            .find(|a| !(a.is_finite() && (0.0..=1e3).contains(*a)))
        {
            return err(
                "arm.armature".into(),
                format!("expected values in [0, 1000] kg m², got {a}"),
            );
        }
        Ok(())
    }

    /// The target frame's pose in the world at time `t` and its points'
    /// world positions, velocities and accelerations (exact derivatives of
    /// the quintic blend).
    pub fn target_motion_at(&self, t: f64) -> PointsMotion {
        let p0 = pose(&self.target.pose.unwrap_or_default());
        let p1 = self.target.pose_final.map_or(p0, |p| pose(&p));
        let tm = self.master.maneuver_time;
        let (s, sd, sdd) = crate::quintic(t / tm);
        let (sd, sdd) = (sd / tm, sdd / (tm * tm));
        let shift = p1.translation.vector - p0.translation.vector;
        // The rotation from start to end about one axis, in the start frame.
        let w = (p0.rotation.inverse() * p1.rotation).scaled_axis();
        let rot = p0.rotation * UnitQuaternion::from_scaled_axis(w * s);
        let frame =
            Isometry3::from_parts(Translation3::from(p0.translation.vector + shift * s), rot);
        let mut m = PointsMotion {
            frame,
            count: self.target.points.len().min(MAX_POINTS),
            p: [Vector3::zeros(); MAX_POINTS],
            pd: [Vector3::zeros(); MAX_POINTS],
            pdd: [Vector3::zeros(); MAX_POINTS],
            velocity: shift * sd,
            acceleration: shift * sdd,
            // R = R0 exp(s ŵ): ω = R w ṡ, and α = R w s̈ (ŵ w = 0).
            omega: rot * w * sd,
            alpha: rot * w * sdd,
        };
        for (i, local) in self.target.points.iter().take(MAX_POINTS).enumerate() {
            let l = Vector3::from(*local);
            // p = c(s) + R0 exp(s ŵ) l: dp/ds = Δc + R (w × l), d²p/ds² = R (w × (w × l)).
            let dp = shift + rot * w.cross(&l);
            let ddp = rot * w.cross(&w.cross(&l));
            m.p[i] = frame.translation.vector + rot * l;
            m.pd[i] = dp * sd;
            m.pdd[i] = dp * sdd + ddp * (sd * sd);
        }
        m
    }

    /// The camera's desired pose in the target frame: `target.desired_camera`,
    /// or where it is at the start.
    pub fn desired_camera_in_target(&self) -> Isometry3<f64> {
        match self.target.desired_camera {
            Some(p) => pose(&p),
            None => {
                let arm = self.serial_arm().expect("a serial scenario");
                let cam = arm.flange(&self.serial_q0()) * self.eye_camera().hand_eye;
                self.target_motion_at(0.0).frame.inverse() * cam
            }
        }
    }

    /// Where the camera images each point at the start (pixel
    /// coordinates): the SLAVE at `slave.q0_deg`, the target at
    /// `target.pose`. What vision orders its dots by when it first finds
    /// them.
    pub fn start_view(&self) -> Vec<(f64, f64)> {
        let Some(arm) = self.serial_arm() else {
            return Vec::new();
        };
        let m = self.target_motion_at(0.0);
        let cam = self.eye_camera();
        let v = cam.view(&arm, &self.serial_q0(), &m.p[..m.count]);
        (0..m.count)
            .map(|i| cam.pixel(v.features[2 * i], v.features[2 * i + 1]))
            .collect()
    }

    /// ξ_d, the image of the points from the desired pose (x, y per point,
    /// px from the principal point), and whether each point is seen there.
    pub fn desired_view(&self) -> (Vec<f64>, Vec<bool>) {
        let cam = self.eye_camera();
        let d = self.desired_camera_in_target().inverse();
        let mut f = Vec::new();
        let mut seen = Vec::new();
        for p in &self.target.points {
            let c = d * nalgebra::Point3::from(*p);
            let (x, y) = (cam.fx * c.x / c.z, cam.fy * c.y / c.z);
            f.extend([x, y]);
            seen.push(c.z > 0.0 && cam.inside(x, y));
        }
        (f, seen)
    }

    /// The nominal SLAVE joints at time `t`: the camera at its desired pose
    /// relative to the moving target, by inverse kinematics from `seed`
    /// (the previous sample's); None where the arm cannot reach it.
    pub fn nominal_q(&self, t: f64, seed: &JointVector) -> Option<JointVector> {
        let arm = self.serial_arm()?;
        let goal = self.target_motion_at(t).frame * self.desired_camera_in_target();
        arm.inverse_kinematics(&goal, &self.eye_camera().hand_eye, seed)
    }
}

/// The target's points at one instant (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointsMotion {
    /// The target frame's pose.
    pub frame: Isometry3<f64>,
    /// Number of points.
    pub count: usize,
    /// Positions (m).
    pub p: [Vector3<f64>; MAX_POINTS],
    /// Velocities (m/s).
    pub pd: [Vector3<f64>; MAX_POINTS],
    /// Accelerations (m/s²).
    pub pdd: [Vector3<f64>; MAX_POINTS],
    /// The target frame's origin velocity (m/s, world).
    pub velocity: Vector3<f64>,
    /// Its origin acceleration (m/s², world).
    pub acceleration: Vector3<f64>,
    /// Its angular velocity (rad/s, world).
    pub omega: Vector3<f64>,
    /// Its angular acceleration (rad/s², world).
    pub alpha: Vector3<f64>,
}

/// One DH link's keys, each in range, its inertia positive semi-definite.
fn validate_link(i: usize, l: &LinkConfig) -> Result<(), (String, String)> {
    let k = |f: &str| format!("arm.links[{i}].{f}");
    for (f, v, limit) in [
        ("a", l.a, 100.0),
        ("d", l.d, 100.0),
        ("alpha_deg", l.alpha_deg, 720.0),
        ("offset", l.offset, 720.0),
    ] {
        if !finite_within(&[v], limit) {
            return err(
                k(f),
                format!("expected a finite value within ±{limit}, got {v}"),
            );
        }
    }
    for (f, v) in [
        ("mass", l.mass),
        ("armature", l.armature),
        ("friction", l.friction),
        ("torque_limit", l.torque_limit),
    ] {
        if !(v.is_finite() && (0.0..=1e4).contains(&v)) {
            return err(k(f), format!("expected a value from 0 to 10000, got {v}"));
        }
    }
    if !finite_within(&l.com, 100.0) {
        return err(
            k("com"),
            format!("expected finite coordinates within ±100 m, got {:?}", l.com),
        );
    }
    let inertia = l.dh().inertia;
    let eig = inertia.symmetric_eigenvalues();
    if !finite_within(&l.inertia, 1e4) || eig.iter().any(|e| *e < -1e-12) {
        return err(
            k("inertia"),
            format!(
                "expected a positive semi-definite tensor [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] in kg m², got {:?} (principal moments {:?})",
                l.inertia,
                eig.as_slice()
            ),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_puma_scenarios_carry_corkes_puma() {
        let want = SerialArm::puma560();
        for name in ["puma560-3pt", "puma560-4pt"] {
            let sc = Scenario::load(name).unwrap();
            let arm = sc.serial_arm().unwrap();
            assert_eq!(arm.n(), 6);
            for (a, b) in arm.links().iter().zip(want.links()) {
                // α is written in degrees: ±90° is π/2 to within an ulp.
                let (mut a, mut b) = (*a, *b);
                for l in [&mut a, &mut b] {
                    if let Geometry::Dh { alpha, .. } = &mut l.geometry {
                        *alpha = (*alpha * 1e12).round() / 1e12;
                    }
                }
                assert_eq!(a, b, "{name}");
            }
            assert_eq!(arm.base, want.base);
            assert_eq!(arm.gravity, want.gravity);
        }
    }

    #[test]
    fn the_target_moves_with_its_exact_derivatives() {
        let mut sc = Scenario::load("puma560-3pt").unwrap();
        sc.target.pose_final = Some([1.05, 0.1, 0.5, 10.0, -20.0, 30.0]);
        let h = 1e-5;
        for t in [0.7, 2.5, 5.0, 8.9] {
            let (a, m, b) = (
                sc.target_motion_at(t - h),
                sc.target_motion_at(t),
                sc.target_motion_at(t + h),
            );
            for i in 0..m.count {
                let v = (b.p[i] - a.p[i]) / (2.0 * h);
                let acc = (b.pd[i] - a.pd[i]) / (2.0 * h);
                assert!((v - m.pd[i]).norm() < 1e-8, "{t}: {v} vs {}", m.pd[i]);
                assert!((acc - m.pdd[i]).norm() < 1e-7, "{t}: {acc} vs {}", m.pdd[i]);
            }
            // The frame's own rates.
            let v = (b.frame.translation.vector - a.frame.translation.vector) / (2.0 * h);
            assert!((v - m.velocity).norm() < 1e-8);
            let acc = (b.velocity - a.velocity) / (2.0 * h);
            assert!((acc - m.acceleration).norm() < 1e-7);
            let w = (b.frame.rotation * a.frame.rotation.inverse()).scaled_axis() / (2.0 * h);
            assert!((w - m.omega).norm() < 1e-8, "{t}: ω {w} vs {}", m.omega);
            let al = (b.omega - a.omega) / (2.0 * h);
            assert!((al - m.alpha).norm() < 1e-7, "{t}: α {al} vs {}", m.alpha);
        }
        let end = sc.target_motion_at(sc.master.maneuver_time);
        let want = pose(&sc.target.pose_final.unwrap());
        assert!((end.frame.translation.vector - want.translation.vector).norm() < 1e-12);
        assert!((end.frame.rotation.inverse() * want.rotation).angle() < 1e-12);
    }

    #[test]
    fn the_nominal_path_holds_the_desired_view() {
        let sc = Scenario::load("puma560-3pt").unwrap();
        let arm = sc.serial_arm().unwrap();
        let (want, _) = sc.desired_view();
        let mut q = sc.serial_q0();
        for k in 0..=10 {
            let t = k as f64 * sc.master.maneuver_time / 10.0;
            q = sc.nominal_q(t, &q).unwrap();
            let pts = sc.target_motion_at(t);
            let v = sc.eye_camera().view(&arm, &q, &pts.p[..pts.count]);
            for (a, b) in v.features.iter().zip(&want) {
                assert!((a - b).abs() < 1e-6, "t = {t}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn serial_keys_are_refused_on_the_planar_arm() {
        let e = Scenario::parse("[camera]\nhand_eye = [0, 0, 0, 0, 0, 0]\n", "x.toml").unwrap_err();
        assert_eq!(e.key, "camera.hand_eye");
        assert!(e.message.contains("[[arm.links]]"), "{e}");
    }

    #[test]
    fn a_bad_link_is_named() {
        let base = Scenario::load("puma560-3pt").unwrap().to_toml();
        for (from, to, key) in [
            ("mass = 17.4", "mass = -1.0", "arm.links[1].mass"),
            ("q0_deg = [", "q0_deg = [1.0, ", "slave.q0_deg"),
        ] {
            assert!(base.contains(from), "{from}");
            let src = base.replacen(from, to, 1);
            let e = Scenario::parse(&src, "y.toml").unwrap_err();
            assert_eq!(e.key, key, "{e}");
        }
    }

    #[test]
    fn a_point_out_of_view_is_refused() {
        let mut sc = Scenario::load("puma560-3pt").unwrap();
        sc.target.points[2] = [0.0, 0.0, -50.0];
        let (key, msg) = sc.validate().unwrap_err();
        assert_eq!(key, "target.points");
        assert!(msg.contains("point 2"), "{msg}");
    }
}

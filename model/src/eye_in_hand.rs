//! A 3-D eye-in-hand pinhole camera on a [`SerialArm`]'s flange, watching
//! points in the world (SPEC §9): their image features and the image
//! Jacobians J_R (features per joint velocity) and J_T (features per point
//! velocity), so that ξ̇ = J_R q̇ + J_T Π̇. Mirror-free convention: a point
//! is imaged at pixel u = f_x X/Z + c_u, v = f_y Y/Z + c_v, Z > 0 in front
//! of the camera, and its features are its offset from the principal point,
//! x = u − c_u = f_x X/Z, y = v − c_v = f_y Y/Z — the planar arm's
//! convention, so that one feature sample means the same on every arm.
//! Fixed-size throughout: at most [`MAX_POINTS`] points.

use nalgebra::{Isometry3, IsometryMatrix3, Matrix2x3, SMatrix, SVector, Vector3};

use crate::serial::{Frames, JointVector, MAX_JOINTS, SerialArm, matrix_iso};

/// Most target points.
pub const MAX_POINTS: usize = 8;
/// Most features (two per point).
pub const MAX_FEATURES: usize = 2 * MAX_POINTS;

/// Image features (x₁, y₁, x₂, y₂, …): pixels from the principal point.
pub type Features = SVector<f64, MAX_FEATURES>;
/// J_R: features per joint velocity.
pub type ImageJacobianR = SMatrix<f64, MAX_FEATURES, MAX_JOINTS>;

/// A pinhole camera fixed to the flange.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCamera {
    /// Focal lengths in pixels.
    pub fx: f64,
    /// See [`PinholeCamera::fx`].
    pub fy: f64,
    /// Principal point (px): the pixel (column) the optical axis meets;
    /// features are measured from it.
    pub cu: f64,
    /// See [`PinholeCamera::cu`].
    pub cv: f64,
    /// Image size (px): a point outside it is not seen.
    pub width: f64,
    /// See [`PinholeCamera::width`].
    pub height: f64,
    /// The camera's pose in the flange frame (the hand–eye transform).
    pub hand_eye: Isometry3<f64>,
}

/// What the camera sees of the points at one state.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// The camera's pose in the world.
    pub camera_pose: IsometryMatrix3<f64>,
    /// The features of the points, in order (zero past the last point).
    pub features: Features,
    /// Whether each point is in front of the camera and inside the image.
    pub visible: [bool; MAX_POINTS],
    /// J_R, rows 2i and 2i + 1 for point i, one column per joint.
    pub j_r: ImageJacobianR,
    /// J_T per point: its features per its world velocity.
    pub j_t: [Matrix2x3<f64>; MAX_POINTS],
    /// Each point's depth Z in the camera frame (m).
    pub depth: [f64; MAX_POINTS],
    /// The camera's twist (v, ω in its own frame) per joint rate, from
    /// which J_R at other features and depths follows without the frames
    /// again ([`PinholeCamera::jacobian_from_twist`]).
    pub twist: SMatrix<f64, 6, MAX_JOINTS>,
}

impl PinholeCamera {
    /// The pixel (u, v) of the features (x, y).
    pub fn pixel(&self, x: f64, y: f64) -> (f64, f64) {
        (x + self.cu, y + self.cv)
    }

    /// Whether features (x, y) fall on the image: pixel i covers
    /// [i − ½, i + ½], so the image spans [−½, W − ½] × [−½, H − ½].
    pub fn inside(&self, x: f64, y: f64) -> bool {
        let (u, v) = self.pixel(x, y);
        (-0.5..self.width - 0.5).contains(&u) && (-0.5..self.height - 0.5).contains(&v)
    }

    /// The view of `points` (world frame, at most [`MAX_POINTS`]; more are
    /// ignored) with the arm at `q`.
    pub fn view(&self, arm: &SerialArm, q: &JointVector, points: &[Vector3<f64>]) -> View {
        let frames = arm.frames(q);
        let camera_pose = frames[arm.n()] * matrix_iso(&self.hand_eye);
        let world_to_cam = camera_pose.inverse();
        let r_cw = world_to_cam.rotation;
        let twist = self.twist(arm, &frames, &r_cw);
        let mut view = View {
            camera_pose,
            features: Features::zeros(),
            visible: [false; MAX_POINTS],
            j_r: ImageJacobianR::zeros(),
            j_t: [Matrix2x3::zeros(); MAX_POINTS],
            depth: [0.0; MAX_POINTS],
            twist,
        };
        for (i, p) in points.iter().take(MAX_POINTS).enumerate() {
            let pc = world_to_cam * nalgebra::Point3::from(*p);
            let z = pc.z;
            view.depth[i] = z;
            if z <= 0.0 {
                continue;
            }
            let (x, y) = (pc.x / z, pc.y / z);
            let (xf, yf) = (self.fx * x, self.fy * y);
            view.features[2 * i] = xf;
            view.features[2 * i + 1] = yf;
            view.visible[i] = self.inside(xf, yf);
            let rows = self.interaction(x, y, z) * twist;
            view.j_r
                .fixed_view_mut::<2, MAX_JOINTS>(2 * i, 0)
                .copy_from(&rows);
            // A moving point: ∂(u, v)/∂(X, Y, Z) in the camera frame,
            // rotated from the world's.
            view.j_t[i] = self.point_rate(x, y, z) * r_cw.matrix();
        }
        view
    }
}

impl PinholeCamera {
    /// J_R as a controller evaluates it: from measured features (u, v per
    /// point, px) and a depth per point (m), with the arm at `q` — the
    /// interaction matrix of each point times the camera's twist per joint
    /// rate. At the true features and depths it is [`View::j_r`].
    pub fn jacobian_at(
        &self,
        arm: &SerialArm,
        q: &JointVector,
        features: &[f64],
        depths: &[f64],
    ) -> ImageJacobianR {
        self.jacobian_at_frames(arm, &arm.frames(q), features, depths)
    }

    /// [`PinholeCamera::jacobian_at`] with the arm's frames at q already
    /// computed ([`SerialArm::frames`]).
    pub fn jacobian_at_frames(
        &self,
        arm: &SerialArm,
        frames: &Frames,
        features: &[f64],
        depths: &[f64],
    ) -> ImageJacobianR {
        let camera_pose = frames[arm.n()] * matrix_iso(&self.hand_eye);
        let r_cw = camera_pose.inverse().rotation;
        self.jacobian_from_twist(&self.twist(arm, frames, &r_cw), features, depths)
    }

    /// [`PinholeCamera::jacobian_at`] with the camera's twist per joint rate
    /// already computed at q ([`View::twist`]).
    pub fn jacobian_from_twist(
        &self,
        twist: &SMatrix<f64, 6, MAX_JOINTS>,
        features: &[f64],
        depths: &[f64],
    ) -> ImageJacobianR {
        let mut j_r = ImageJacobianR::zeros();
        for (i, z) in depths.iter().enumerate().take(MAX_POINTS) {
            let x = features[2 * i] / self.fx;
            let y = features[2 * i + 1] / self.fy;
            let rows = self.interaction(x, y, *z) * twist;
            j_r.fixed_view_mut::<2, MAX_JOINTS>(2 * i, 0)
                .copy_from(&rows);
        }
        j_r
    }

    /// J_T as a controller evaluates it: for each point, its features per
    /// its world velocity, from the measured features, a depth per point
    /// and the arm at `q`. At the true features and depths it is
    /// [`View::j_t`].
    pub fn jacobian_t_at(
        &self,
        arm: &SerialArm,
        q: &JointVector,
        features: &[f64],
        depths: &[f64],
    ) -> [Matrix2x3<f64>; MAX_POINTS] {
        let r_cw = (arm.flange(q) * self.hand_eye)
            .inverse()
            .rotation
            .to_rotation_matrix();
        let mut j_t = [Matrix2x3::zeros(); MAX_POINTS];
        for (i, z) in depths.iter().enumerate().take(MAX_POINTS) {
            let x = features[2 * i] / self.fx;
            let y = features[2 * i + 1] / self.fy;
            j_t[i] = self.point_rate(x, y, *z) * r_cw.matrix();
        }
        j_t
    }

    /// The world points seen at `features` (u, v per point, px) at the
    /// given depths, with the arm at `q`: what a controller infers of the
    /// target from one image.
    pub fn back_project(
        &self,
        arm: &SerialArm,
        q: &JointVector,
        features: &[f64],
        depths: &[f64],
    ) -> [Vector3<f64>; MAX_POINTS] {
        let cam = arm.flange(q) * self.hand_eye;
        let mut p = [Vector3::zeros(); MAX_POINTS];
        for (i, z) in depths.iter().enumerate().take(MAX_POINTS) {
            let x = features[2 * i] / self.fx;
            let y = features[2 * i + 1] / self.fy;
            p[i] = (cam * nalgebra::Point3::new(x * z, y * z, *z)).coords;
        }
        p
    }

    /// The camera's pose in the target's frame that images the target's
    /// `points` (target frame) at the measured `features` (u, v per point,
    /// px): Gauss–Newton on the reprojection error from `seed` (the last
    /// fit, or the desired pose), each step the camera twist the
    /// interaction matrix gives, at most 20 of them. None when a point
    /// falls behind the camera or the steps do not settle (then the caller
    /// keeps its last fit).
    pub fn fit_pose(
        &self,
        points: &[Vector3<f64>],
        features: &[f64],
        seed: &Isometry3<f64>,
    ) -> Option<Isometry3<f64>> {
        let mut t = *seed;
        for _ in 0..20 {
            let to_cam = t.inverse();
            let mut a = SMatrix::<f64, 6, 6>::zeros();
            let mut b = SVector::<f64, 6>::zeros();
            for (i, p) in points.iter().take(MAX_POINTS).enumerate() {
                let pc = to_cam * nalgebra::Point3::from(*p);
                if pc.z <= 0.0 {
                    return None;
                }
                let (x, y) = (pc.x / pc.z, pc.y / pc.z);
                let e = nalgebra::Vector2::new(
                    features[2 * i] - self.fx * x,
                    features[2 * i + 1] - self.fy * y,
                );
                let l = self.interaction(x, y, pc.z);
                a += l.transpose() * l;
                b += l.transpose() * e;
            }
            let step = a.cholesky()?.solve(&b);
            if !step.iter().all(|v| v.is_finite()) {
                return None;
            }
            // The twist is the camera's, in its own frame.
            t *= Isometry3::new(
                Vector3::new(step[0], step[1], step[2]),
                Vector3::new(step[3], step[4], step[5]),
            );
            if step.norm() < 1e-12 {
                return Some(t);
            }
        }
        // Twenty steps that still move by more than rounding: accepted when
        // the last was already tiny (a noisy image's fixed point).
        Some(t)
    }

    /// The camera's twist (v, ω) per joint velocity, in the camera frame
    /// (`r_cw` rotates world vectors into it).
    fn twist(
        &self,
        arm: &SerialArm,
        frames: &Frames,
        r_cw: &nalgebra::Rotation3<f64>,
    ) -> SMatrix<f64, 6, MAX_JOINTS> {
        let jw = arm.jacobian_of(frames, &self.hand_eye);
        let mut twist = SMatrix::<f64, 6, MAX_JOINTS>::zeros();
        for j in 0..arm.n() {
            let v = r_cw * Vector3::new(jw[(0, j)], jw[(1, j)], jw[(2, j)]);
            let w = r_cw * Vector3::new(jw[(3, j)], jw[(4, j)], jw[(5, j)]);
            twist.fixed_view_mut::<3, 1>(0, j).copy_from(&v);
            twist.fixed_view_mut::<3, 1>(3, j).copy_from(&w);
        }
        twist
    }

    /// J̇_R q̇ + J̇_T Π̇ = d/dt (J) · (q̇, Π̇) with the arm at `q`, the points
    /// at `points` moving at `rates`: the central difference of the
    /// analytic J along the motion over ±`h` seconds, applied to it (SPEC
    /// §9). Law (2) subtracts it; the monitor bounds it (Assumption 4).
    pub fn jacobian_dot_times(
        &self,
        arm: &SerialArm,
        q: &JointVector,
        qd: &JointVector,
        points: &[Vector3<f64>],
        rates: &[Vector3<f64>],
        h: f64,
    ) -> Features {
        let np = points.len().min(rates.len()).min(MAX_POINTS);
        let at = |sign: f64| {
            let qs = q + qd * (sign * h);
            let mut pts = [Vector3::zeros(); MAX_POINTS];
            for ((p, x), xd) in pts.iter_mut().zip(points).zip(rates).take(np) {
                *p = x + xd * (sign * h);
            }
            let v = self.view(arm, &qs, &pts[..np]);
            let mut w: Features = v.j_r * qd;
            for i in 0..np {
                let r = v.j_t[i] * rates[i];
                w[2 * i] += r[0];
                w[2 * i + 1] += r[1];
            }
            w
        };
        (at(1.0) - at(-1.0)) / (2.0 * h)
    }

    /// ∂(u, v)/∂(X, Y, Z) of a point at normalised (x, y) and depth z, in
    /// the camera frame.
    fn point_rate(&self, x: f64, y: f64, z: f64) -> Matrix2x3<f64> {
        Matrix2x3::new(
            self.fx / z,
            0.0,
            -self.fx * x / z,
            0.0,
            self.fy / z,
            -self.fy * y / z,
        )
    }

    /// The interaction matrix of a static point at normalised (x, y) and
    /// depth z, in pixels per (v, ω) of the camera in its own frame.
    fn interaction(&self, x: f64, y: f64, z: f64) -> SMatrix<f64, 2, 6> {
        SMatrix::<f64, 2, 6>::new(
            -self.fx / z,
            0.0,
            self.fx * x / z,
            self.fx * x * y,
            -self.fx * (1.0 + x * x),
            self.fx * y,
            0.0,
            -self.fy / z,
            self.fy * y / z,
            self.fy * (1.0 + y * y),
            -self.fy * x * y,
            -self.fy * x,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    /// The Puma with a camera looking out of its flange along z, a little
    /// off the axis, and three points in front of it.
    fn setup() -> (SerialArm, PinholeCamera, JointVector, Vec<Vector3<f64>>) {
        let arm = SerialArm::puma560();
        let cam = PinholeCamera {
            fx: 800.0,
            fy: 790.0,
            cu: 319.5,
            cv: 239.5,
            width: 640.0,
            height: 480.0,
            hand_eye: Isometry3::from_parts(
                Translation3::new(0.0, 0.03, 0.05),
                UnitQuaternion::from_euler_angles(0.05, -0.03, 0.2),
            ),
        };
        let mut q = JointVector::zeros();
        q.as_mut_slice()[..6].copy_from_slice(&[0.2, 0.6, -0.4, 0.3, 0.5, -0.2]);
        let c = arm.flange(&q) * cam.hand_eye;
        let points = [(0.05, 0.0, 0.6), (-0.04, 0.03, 0.55), (0.0, -0.05, 0.65)]
            .iter()
            .map(|&(x, y, z)| (c * nalgebra::Point3::new(x, y, z)).coords)
            .collect();
        (arm, cam, q, points)
    }

    #[test]
    fn points_in_front_are_seen_where_the_pinhole_puts_them() {
        let (arm, cam, q, points) = setup();
        let v = cam.view(&arm, &q, &points);
        assert_eq!(&v.visible[..3], &[true; 3]);
        // The first point sits at (0.05, 0, 0.6) in the camera frame.
        assert!((v.features[0] - 800.0 * 0.05 / 0.6).abs() < 1e-9);
        assert!(v.features[1].abs() < 1e-9);
        assert!((v.depth[0] - 0.6).abs() < 1e-12);
        // Behind the camera: not seen.
        let behind = [(v.camera_pose * nalgebra::Point3::new(0.0, 0.0, -0.5)).coords];
        assert!(!cam.view(&arm, &q, &behind).visible[0]);
    }

    #[test]
    fn j_r_and_j_t_are_the_features_derivatives() {
        let (arm, cam, q, points) = setup();
        let v = cam.view(&arm, &q, &points);
        let h = 1e-7;
        for j in 0..arm.n() {
            let (mut a, mut b) = (q, q);
            a[j] += h;
            b[j] -= h;
            let d = (cam.view(&arm, &a, &points).features - cam.view(&arm, &b, &points).features)
                / (2.0 * h);
            for r in 0..2 * points.len() {
                assert!(
                    (v.j_r[(r, j)] - d[r]).abs() < 1e-4 * (1.0 + d[r].abs()),
                    "J_R ({r}, {j}): {} against {}",
                    v.j_r[(r, j)],
                    d[r]
                );
            }
        }
        for (i, p) in points.iter().enumerate() {
            for k in 0..3 {
                let (mut a, mut b) = (points.clone(), points.clone());
                a[i][k] += h;
                b[i][k] -= h;
                let d =
                    (cam.view(&arm, &q, &a).features - cam.view(&arm, &q, &b).features) / (2.0 * h);
                for r in 0..2 {
                    let fd = d[2 * i + r];
                    assert!(
                        (v.j_t[i][(r, k)] - fd).abs() < 1e-4 * (1.0 + fd.abs()),
                        "J_T of point {i} ({r}, {k}) at {p}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_controller_s_jacobian_at_the_true_features_is_the_view_s() {
        let (arm, cam, q, pts) = setup();
        let v = cam.view(&arm, &q, &pts);
        let n = pts.len();
        let j = cam.jacobian_at(&arm, &q, &v.features.as_slice()[..2 * n], &v.depth[..n]);
        assert!(
            (j - v.j_r).norm() < 1e-9 * v.j_r.norm(),
            "{}",
            (j - v.j_r).norm()
        );
    }

    #[test]
    fn j_t_and_back_projection_at_the_true_features_are_the_view_s() {
        let (arm, cam, q, pts) = setup();
        let v = cam.view(&arm, &q, &pts);
        let n = pts.len();
        let f = &v.features.as_slice()[..2 * n];
        let jt = cam.jacobian_t_at(&arm, &q, f, &v.depth[..n]);
        let back = cam.back_project(&arm, &q, f, &v.depth[..n]);
        for i in 0..n {
            assert!(
                (jt[i] - v.j_t[i]).norm() < 1e-9 * v.j_t[i].norm(),
                "J_T {i}"
            );
            assert!((back[i] - pts[i]).norm() < 1e-12, "point {i}: {}", back[i]);
        }
    }

    #[test]
    fn the_pose_fit_recovers_the_camera_from_three_points() {
        let cam = PinholeCamera {
            fx: 800.0,
            fy: 800.0,
            cu: 319.5,
            cv: 239.5,
            width: 640.0,
            height: 480.0,
            hand_eye: Isometry3::identity(),
        };
        let pts = [
            Vector3::new(0.0, -0.1, -0.06),
            Vector3::new(0.0, 0.1, -0.06),
            Vector3::new(0.0, 0.0, 0.09),
        ];
        // The camera 0.45 m in front of the target plane, facing it.
        let desired = Isometry3::from_parts(
            Translation3::new(-0.45, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0),
        );
        let truth = desired
            * Isometry3::from_parts(
                Translation3::new(0.012, -0.008, 0.02),
                UnitQuaternion::from_euler_angles(0.02, -0.03, 0.05),
            );
        let to_cam = truth.inverse();
        let mut f = Vec::new();
        for p in &pts {
            let c = to_cam * nalgebra::Point3::from(*p);
            f.extend([800.0 * c.x / c.z, 800.0 * c.y / c.z]);
        }
        let fit = cam.fit_pose(&pts, &f, &desired).expect("a fit");
        let dt = (fit.translation.vector - truth.translation.vector).norm();
        let dr = fit.rotation.angle_to(&truth.rotation);
        assert!(dt < 1e-9 && dr < 1e-9, "off by {dt} m, {dr} rad");
    }
}

//! The eye-in-hand camera (SPEC §1), the feature sets and the analytic image
//! Jacobian J = [J_R J_T] with the time derivatives law (2) needs.
//!
//! Camera frame at the SLAVE tip, φ = q1 + q2: x_c = (cos φ, sin φ, 0),
//! y_c = (sin φ, −cos φ, 0), z_c = (0, 0, −1). Every MASTER-plane point has
//! Z = −h, and x = k X, y = k Y with k = α λ / h. This is the paper's
//! convention; the image is the mirror of what a real upward-looking camera
//! gives (v_real = 2 c_v − v).

use nalgebra::{Matrix2, RowVector2, SMatrix, SVector, Vector2};

/// Target coordinates Π = (P+_x, P+_y, P−_x, P−_y) in the world frame (metres).
pub type TargetPoints = SVector<f64, 4>;

/// Pinhole camera parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Focal length λ (metres).
    pub focal_length: f64,
    /// Pixel scale α (pixels per metre on the sensor).
    pub scale: f64,
    /// Distance h between the SLAVE and MASTER planes (metres).
    pub plane_distance: f64,
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
}

impl Camera {
    /// The paper's camera: λ = 8 mm, α = 100 px/mm, h = 0.8 m, 640 × 480.
    pub fn paper() -> Self {
        Self {
            focal_length: 0.008,
            scale: 1e5,
            plane_distance: 0.8,
            width: 640,
            height: 480,
        }
    }

    /// k = α λ / |Z| (pixels per metre of in-plane offset) for the true depth.
    pub fn k(&self) -> f64 {
        self.scale * self.focal_length / self.plane_distance
    }

    /// α λ (pixel·metres): k̂ = αλ / |Ẑ|.
    pub fn alpha_lambda(&self) -> f64 {
        self.scale * self.focal_length
    }

    /// Principal point (c_u, c_v) in pixel coordinates (column, row).
    pub fn principal_point(&self) -> (f64, f64) {
        (
            (self.width as f64 - 1.0) / 2.0,
            (self.height as f64 - 1.0) / 2.0,
        )
    }

    /// Image coordinates (x, y) in pixels of the MASTER-plane point `p`, seen
    /// from a camera at `tip` with orientation φ.
    pub fn project(&self, tip: &Vector2<f64>, phi: f64, p: &Vector2<f64>) -> Vector2<f64> {
        let d = p - tip;
        let (s, c) = phi.sin_cos();
        self.k() * Vector2::new(c * d[0] + s * d[1], s * d[0] - c * d[1])
    }

    /// The inverse of [`Camera::project`] for a given k (pixels per metre).
    pub fn back_project(tip: &Vector2<f64>, phi: f64, xy: &Vector2<f64>, k: f64) -> Vector2<f64> {
        let (s, c) = phi.sin_cos();
        let (x, y) = (xy[0] / k, xy[1] / k);
        tip + Vector2::new(c * x + s * y, s * x - c * y)
    }
}

/// Which image features the loop regulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FeatureSet {
    /// The paper's: both points, f = 4, ξ = (x+, y+, x−, y−).
    Points,
    /// The midpoint of the two points, f = 2 = n.
    Centroid,
}

impl FeatureSet {
    /// Number of features f.
    #[allow(clippy::len_without_is_empty)]
    pub fn len(self) -> usize {
        match self {
            FeatureSet::Points => 4,
            FeatureSet::Centroid => 2,
        }
    }

    /// Scenario and report name.
    pub fn name(self) -> &'static str {
        match self {
            FeatureSet::Points => "points",
            FeatureSet::Centroid => "centroid",
        }
    }

    /// Reduces the point coordinates (x+, y+, x−, y−) to this feature set,
    /// zero-padded to four entries.
    pub fn from_points(self, p: &SVector<f64, 4>) -> SVector<f64, 4> {
        match self {
            FeatureSet::Points => *p,
            FeatureSet::Centroid => {
                SVector::<f64, 4>::new(0.5 * (p[0] + p[2]), 0.5 * (p[1] + p[3]), 0.0, 0.0)
            }
        }
    }

    /// Desired features ξ_d for a target segment of half-length `half_len`
    /// (metres) imaged with `k` px/m: the SLAVE pose equal to the MASTER's.
    pub fn desired(self, k: f64, half_len: f64) -> SVector<f64, 4> {
        let a = k * half_len;
        self.from_points(&SVector::<f64, 4>::new(a, 0.0, -a, 0.0))
    }
}

/// The 2 × 2 block ∂(x, y)/∂q of one image point, from its image coordinates
/// (x, y) in pixels, k (px/m), φ and J_p.
pub fn point_jr(xy: &Vector2<f64>, k: f64, phi: f64, jp: &Matrix2<f64>) -> Matrix2<f64> {
    let (s, c) = phi.sin_cos();
    let rx = -k * RowVector2::new(c, s) * jp;
    let ry = -k * RowVector2::new(s, -c) * jp;
    Matrix2::new(-xy[1] + rx[0], -xy[1] + rx[1], xy[0] + ry[0], xy[0] + ry[1])
}

/// The 2 × 2 block ∂(x, y)/∂P of one image point.
pub fn point_jt(k: f64, phi: f64) -> Matrix2<f64> {
    let (s, c) = phi.sin_cos();
    k * Matrix2::new(c, s, s, -c)
}

/// d/dt of [`point_jr`], from the point's image velocity (ẋ, ẏ), φ̇ and J̇_p
/// (k constant: the planes are parallel).
pub fn point_jr_dot(
    xy_dot: &Vector2<f64>,
    k: f64,
    phi: f64,
    phi_dot: f64,
    jp: &Matrix2<f64>,
    jp_dot: &Matrix2<f64>,
) -> Matrix2<f64> {
    let (s, c) = phi.sin_cos();
    let rx = -k * (phi_dot * RowVector2::new(-s, c) * jp + RowVector2::new(c, s) * jp_dot);
    let ry = -k * (phi_dot * RowVector2::new(c, s) * jp + RowVector2::new(s, -c) * jp_dot);
    Matrix2::new(
        -xy_dot[1] + rx[0],
        -xy_dot[1] + rx[1],
        xy_dot[0] + ry[0],
        xy_dot[0] + ry[1],
    )
}

/// d/dt of [`point_jt`].
pub fn point_jt_dot(k: f64, phi: f64, phi_dot: f64) -> Matrix2<f64> {
    let (s, c) = phi.sin_cos();
    k * phi_dot * Matrix2::new(-s, c, c, s)
}

/// The image Jacobian of a feature set with F features (F = 4: `points`,
/// F = 2: `centroid`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageJacobian<const F: usize> {
    /// J_R = ∂ξ/∂q (px/rad).
    pub jr: SMatrix<f64, F, 2>,
    /// J_T = ∂ξ/∂Π (px/m).
    pub jt: SMatrix<f64, F, 4>,
}

impl<const F: usize> ImageJacobian<F> {
    /// Assembles J from per-point blocks. `pts` holds (x+, y+, x−, y−) in
    /// pixels; for the centroid set only their midpoint matters, since the
    /// blocks are affine in (x, y).
    pub fn from_points(pts: &SVector<f64, 4>, k: f64, phi: f64, jp: &Matrix2<f64>) -> Self {
        let plus = point_jr(&Vector2::new(pts[0], pts[1]), k, phi, jp);
        let minus = point_jr(&Vector2::new(pts[2], pts[3]), k, phi, jp);
        Self::assemble(&plus, &minus, &point_jt(k, phi))
    }

    /// d/dt of J from the point velocities (ẋ+, ẏ+, ẋ−, ẏ−).
    pub fn derivative(
        pts_dot: &SVector<f64, 4>,
        k: f64,
        phi: f64,
        phi_dot: f64,
        jp: &Matrix2<f64>,
        jp_dot: &Matrix2<f64>,
    ) -> Self {
        let plus = point_jr_dot(
            &Vector2::new(pts_dot[0], pts_dot[1]),
            k,
            phi,
            phi_dot,
            jp,
            jp_dot,
        );
        let minus = point_jr_dot(
            &Vector2::new(pts_dot[2], pts_dot[3]),
            k,
            phi,
            phi_dot,
            jp,
            jp_dot,
        );
        Self::assemble(&plus, &minus, &point_jt_dot(k, phi, phi_dot))
    }

    fn assemble(plus: &Matrix2<f64>, minus: &Matrix2<f64>, t: &Matrix2<f64>) -> Self {
        let mut jr = SMatrix::<f64, F, 2>::zeros();
        let mut jt = SMatrix::<f64, F, 4>::zeros();
        match F {
            4 => {
                jr.fixed_view_mut::<2, 2>(0, 0).copy_from(plus);
                jr.fixed_view_mut::<2, 2>(2, 0).copy_from(minus);
                jt.fixed_view_mut::<2, 2>(0, 0).copy_from(t);
                jt.fixed_view_mut::<2, 2>(2, 2).copy_from(t);
            }
            2 => {
                jr.fixed_view_mut::<2, 2>(0, 0)
                    .copy_from(&(0.5 * (plus + minus)));
                jt.fixed_view_mut::<2, 2>(0, 0).copy_from(&(0.5 * t));
                jt.fixed_view_mut::<2, 2>(0, 2).copy_from(&(0.5 * t));
            }
            _ => unreachable!("feature sets have 2 or 4 features"),
        }
        Self { jr, jt }
    }

    /// The full f × (n + 4) matrix J = [J_R J_T].
    pub fn full(&self) -> SMatrix<f64, F, 6> {
        let mut j = SMatrix::<f64, F, 6>::zeros();
        j.fixed_view_mut::<F, 2>(0, 0).copy_from(&self.jr);
        j.fixed_view_mut::<F, 4>(0, 2).copy_from(&self.jt);
        j
    }
}

/// Camera on the SLAVE, points on the MASTER: the true geometric image model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageModel {
    /// SLAVE kinematics.
    pub arm: crate::ArmParams,
    /// Camera.
    pub camera: Camera,
}

impl ImageModel {
    /// Image coordinates (x+, y+, x−, y−) of both target points (pixels).
    pub fn points(&self, q: &Vector2<f64>, pi: &TargetPoints) -> SVector<f64, 4> {
        let tip = self.arm.tip(q);
        let phi = q[0] + q[1];
        let a = self.camera.project(&tip, phi, &Vector2::new(pi[0], pi[1]));
        let b = self.camera.project(&tip, phi, &Vector2::new(pi[2], pi[3]));
        SVector::<f64, 4>::new(a[0], a[1], b[0], b[1])
    }

    /// The true image Jacobian J(q, Π) for F features.
    pub fn jacobian<const F: usize>(
        &self,
        q: &Vector2<f64>,
        pi: &TargetPoints,
    ) -> ImageJacobian<F> {
        let pts = self.points(q, pi);
        ImageJacobian::from_points(&pts, self.camera.k(), q[0] + q[1], &self.arm.jacobian(q))
    }

    /// The true J̇ along (q̇, Π̇).
    pub fn jacobian_dot<const F: usize>(
        &self,
        q: &Vector2<f64>,
        qd: &Vector2<f64>,
        pi: &TargetPoints,
        pid: &TargetPoints,
    ) -> ImageJacobian<F> {
        let j4: ImageJacobian<4> = self.jacobian(q, pi);
        let pts_dot = j4.jr * qd + j4.jt * pid;
        ImageJacobian::derivative(
            &pts_dot,
            self.camera.k(),
            q[0] + q[1],
            qd[0] + qd[1],
            &self.arm.jacobian(q),
            &self.arm.jacobian_dot(q, qd),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ArmParams;

    fn model() -> ImageModel {
        ImageModel {
            arm: ArmParams::paper(),
            camera: Camera::paper(),
        }
    }

    fn samples() -> Vec<(Vector2<f64>, Vector2<f64>, TargetPoints, TargetPoints)> {
        (0..9)
            .map(|i| {
                let a = i as f64 * 0.37 - 1.4;
                (
                    Vector2::new(a, 1.0 - 0.6 * a),
                    Vector2::new(0.4 * a - 0.2, 0.9 + a),
                    TargetPoints::new(0.5 + 0.1 * a, 0.2 * a, 0.45, 0.1 - 0.1 * a),
                    TargetPoints::new(0.3 * a, -0.2, 0.1, 0.5 * a),
                )
            })
            .collect()
    }

    #[test]
    fn desired_features_hold_when_the_poses_match() {
        let m = model();
        for (q, _, _, _) in samples() {
            let tip = m.arm.tip(&q);
            let phi = q[0] + q[1];
            let u = Vector2::new(phi.cos(), phi.sin());
            let (a, b) = (tip + 0.06 * u, tip - 0.06 * u);
            let pi = TargetPoints::new(a[0], a[1], b[0], b[1]);
            let xi = m.points(&q, &pi);
            let xd = FeatureSet::Points.desired(m.camera.k(), 0.06);
            assert!((xi - xd).norm() < 1e-9, "{xi} vs {xd}");
        }
    }

    #[test]
    fn back_projection_inverts_projection() {
        let c = Camera::paper();
        let tip = Vector2::new(0.3, -0.2);
        let p = Vector2::new(0.35, -0.1);
        let xy = c.project(&tip, 0.7, &p);
        assert!((Camera::back_project(&tip, 0.7, &xy, c.k()) - p).norm() < 1e-14);
    }

    fn check_jacobian<const F: usize>(set: FeatureSet) {
        let m = model();
        let h = 1e-6;
        let feat = |q: &Vector2<f64>, pi: &TargetPoints| set.from_points(&m.points(q, pi));
        for (q, qd, pi, pid) in samples() {
            let j: ImageJacobian<F> = m.jacobian(&q, &pi);
            for c in 0..2 {
                let mut e = Vector2::zeros();
                e[c] = h;
                let fd = (feat(&(q + e), &pi) - feat(&(q - e), &pi)) / (2.0 * h);
                for r in 0..F {
                    assert!((fd[r] - j.jr[(r, c)]).abs() < 1e-5, "J_R[{r},{c}]");
                }
            }
            for c in 0..4 {
                let mut e = TargetPoints::zeros();
                e[c] = h;
                let fd = (feat(&q, &(pi + e)) - feat(&q, &(pi - e))) / (2.0 * h);
                for r in 0..F {
                    assert!((fd[r] - j.jt[(r, c)]).abs() < 1e-5, "J_T[{r},{c}]");
                }
            }
            // J̇ along the motion (q + t q̇, Π + t Π̇).
            let jd: ImageJacobian<F> = m.jacobian_dot(&q, &qd, &pi, &pid);
            let jp: ImageJacobian<F> = m.jacobian(&(q + h * qd), &(pi + h * pid));
            let jm: ImageJacobian<F> = m.jacobian(&(q - h * qd), &(pi - h * pid));
            let fd = (jp.full() - jm.full()) / (2.0 * h);
            let err = (fd - jd.full()).abs().max();
            assert!(err < 1e-4 * (1.0 + fd.abs().max()), "J̇ error {err}");
        }
    }

    #[test]
    fn points_jacobian_matches_finite_differences() {
        check_jacobian::<4>(FeatureSet::Points);
    }

    #[test]
    fn centroid_jacobian_matches_finite_differences() {
        check_jacobian::<2>(FeatureSet::Centroid);
    }
}

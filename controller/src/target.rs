//! The target's world motion (Π, Π̇, Π̈) estimated from features plus encoder
//! kinematics: each target point is back-projected (into the MASTER plane
//! for the planar arm, into the world for a serial arm's camera) with the
//! SLAVE's forward kinematics and the estimated depth, then smoothed by a
//! constant-acceleration Kalman filter (white jerk) per coordinate
//! ([`CaKalman`]).

use nalgebra::{Matrix3, Vector2, Vector3};
use vservo_model::{ArmParams, Camera, TargetPoints};

/// Estimates of Π, Π̇, Π̈ (m, m/s, m/s²).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TargetEstimate {
    /// Π̂.
    pub pi: TargetPoints,
    /// Π̇̂.
    pub pi_dot: TargetPoints,
    /// Π̈̂.
    pub pi_ddot: TargetPoints,
}

/// Most coordinates a [`CaKalman`] filters: three per point of a serial
/// arm's target.
pub const MAX_COORDS: usize = 3 * vservo_model::eye_in_hand::MAX_POINTS;

/// Constant-acceleration Kalman filter (white jerk) over `n` coordinates
/// that share one covariance: same model, same measurement times, same
/// noise.
#[derive(Debug, Clone)]
pub struct CaKalman {
    f: Matrix3<f64>,
    q: Matrix3<f64>,
    r: f64,
    p: Matrix3<f64>,
    x: [Vector3<f64>; MAX_COORDS],
    n: usize,
    started: bool,
}

impl CaKalman {
    /// `n` coordinates (at most [`MAX_COORDS`]); `jerk_psd` (m²/s⁵) is the
    /// white-jerk spectral density, `meas_sigma` (m) the measurement noise,
    /// `dt` (s) the frame period.
    pub fn new(n: usize, dt: f64, jerk_psd: f64, meas_sigma: f64) -> Self {
        let f = Matrix3::new(1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0);
        let (d2, d3, d4, d5) = (dt * dt, dt.powi(3), dt.powi(4), dt.powi(5));
        let q = jerk_psd
            * Matrix3::new(
                d5 / 20.0,
                d4 / 8.0,
                d3 / 6.0,
                d4 / 8.0,
                d3 / 3.0,
                d2 / 2.0,
                d3 / 6.0,
                d2 / 2.0,
                dt,
            );
        Self {
            f,
            q,
            r: meas_sigma * meas_sigma,
            p: Matrix3::zeros(),
            x: [Vector3::zeros(); MAX_COORDS],
            n: n.min(MAX_COORDS),
            started: false,
        }
    }

    /// Propagates one frame period without a measurement.
    pub fn predict(&mut self) {
        if !self.started {
            return;
        }
        for x in &mut self.x[..self.n] {
            *x = self.f * *x;
        }
        self.p = self.f * self.p * self.f.transpose() + self.q;
    }

    /// Predicts one frame period, then corrects with the measured
    /// coordinates (the first `n` of `measured`).
    pub fn update(&mut self, measured: &[f64]) {
        if !self.started {
            for (x, m) in self.x[..self.n].iter_mut().zip(measured) {
                *x = Vector3::new(*m, 0.0, 0.0);
            }
            // Unknown rate and acceleration: a wide prior that the first
            // few frames overwrite.
            self.p = Matrix3::from_diagonal(&Vector3::new(self.r, 1.0, 100.0));
            self.started = true;
            return;
        }
        self.predict();
        let s = self.p[(0, 0)] + self.r;
        let k = self.p.column(0) / s;
        for (x, m) in self.x[..self.n].iter_mut().zip(measured) {
            let innov = m - x[0];
            *x += k * innov;
        }
        self.p -= k * self.p.row(0);
        self.p = 0.5 * (self.p + self.p.transpose());
    }

    /// Coordinate i's (value, rate, acceleration).
    pub fn coordinate(&self, i: usize) -> Vector3<f64> {
        self.x[i]
    }
}

/// The target estimator of the planar arm: Π's four coordinates.
#[derive(Debug, Clone)]
pub struct TargetEstimator {
    arm: ArmParams,
    filter: CaKalman,
}

impl TargetEstimator {
    /// `jerk_psd` (m²/s⁵) is the white-jerk spectral density, `meas_sigma`
    /// (m) the back-projection noise, `dt` (s) the frame period.
    pub fn new(arm: ArmParams, dt: f64, jerk_psd: f64, meas_sigma: f64) -> Self {
        Self {
            arm,
            filter: CaKalman::new(4, dt, jerk_psd, meas_sigma),
        }
    }

    /// Back-projects image points (x+, y+, x−, y−) seen from joint angles `q`
    /// with k̂ = αλ/|Ẑ| into world coordinates Π.
    pub fn back_project(&self, q: &Vector2<f64>, pts: &[f64; 4], k_hat: f64) -> TargetPoints {
        let tip = self.arm.tip(q);
        let phi = q[0] + q[1];
        let a = Camera::back_project(&tip, phi, &Vector2::new(pts[0], pts[1]), k_hat);
        let b = Camera::back_project(&tip, phi, &Vector2::new(pts[2], pts[3]), k_hat);
        TargetPoints::new(a[0], a[1], b[0], b[1])
    }

    /// Propagates one frame period without a measurement (a dropped or invalid frame).
    pub fn predict(&mut self) {
        self.filter.predict();
    }

    /// Predicts one frame period, then corrects with the measured Π.
    pub fn update(&mut self, measured: &TargetPoints) {
        self.filter.update(measured.as_slice());
    }

    /// The current estimate.
    pub fn estimate(&self) -> TargetEstimate {
        let mut e = TargetEstimate::default();
        for i in 0..4 {
            let x = self.filter.coordinate(i);
            e.pi[i] = x[0];
            e.pi_dot[i] = x[1];
            e.pi_ddot[i] = x[2];
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vservo_model::{MasterTrajectory, Target};

    #[test]
    fn tracks_a_quintic_target_from_exact_measurements() {
        let arm = ArmParams::paper();
        let traj = MasterTrajectory {
            q_start: Vector2::zeros(),
            displacement: Vector2::new(
                2.0 * std::f64::consts::FRAC_PI_3,
                std::f64::consts::FRAC_PI_3,
            ),
            maneuver_time: 10.0,
        };
        let target = Target {
            arm,
            half_length: 0.06,
        };
        let dt = 1e-3;
        let mut est = TargetEstimator::new(arm, dt, 1.0, 2e-5);
        let mut worst = (0.0f64, 0.0f64);
        for k in 0..10_000 {
            let m = target.motion(&traj.at(k as f64 * dt));
            est.update(&m.pi);
            if k > 1000 {
                let e = est.estimate();
                worst.0 = worst.0.max((e.pi_dot - m.pi_dot).amax());
                worst.1 = worst.1.max((e.pi_ddot - m.pi_ddot).amax());
            }
        }
        // Π̇ peaks near 0.16 m/s and Π̈ near 0.1 m/s² on this path.
        assert!(worst.0 < 2e-3, "Π̇ error {}", worst.0);
        assert!(worst.1 < 2e-2, "Π̈ error {}", worst.1);
    }

    #[test]
    fn back_projection_recovers_the_points() {
        let arm = ArmParams::paper();
        let cam = Camera::paper();
        let q = Vector2::new(0.3, 0.9);
        let pi = TargetPoints::new(0.4, 0.3, 0.35, 0.42);
        let model = vservo_model::ImageModel { arm, camera: cam };
        let pts: [f64; 4] = model.points(&q, &pi).into();
        let est = TargetEstimator::new(arm, 1e-3, 1.0, 1e-5);
        assert!((est.back_project(&q, &pts, cam.k()) - pi).norm() < 1e-12);
    }
}

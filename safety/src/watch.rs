//! What the online monitor watches of each kind of arm ([`ArmWatch`]):
//! its features' error against ξ_d, ‖ψ‖, Assumptions 3–5 on the real
//! state, and the pose terms the certified extremes are widened to. The
//! two-link arm's watch works in its closed form with fixed sizes, a
//! serial chain's in n dimensions, padded; [`of`] is the one place that
//! tells them apart. No allocation per step.

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use vservo_model::eye_in_hand::{MAX_POINTS, PinholeCamera};
use vservo_model::linalg::{RateFilter, damped_pinv};
use vservo_model::serial::{JointVector, MAX_JOINTS, SerialArm};
use vservo_model::{FeatureSet, ImageJacobian, ImageModel, Scenario, TargetPoints};
use vservo_shm_types::{Features, GroundTruth, MAX_FEATURES, PlantState, head};

use crate::certificate::{AtPose, Balls, Extremes, Region, at_pose, psi_norm};
use crate::noise::NoiseFloor;

/// What one step's features gave.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Observed {
    /// The features were measured (all finite).
    pub(crate) valid: bool,
    /// ‖ψ‖ (NaN without bounds or features).
    pub(crate) psi: f64,
    /// ‖ξ_d − ξ‖ (px; NaN without features).
    pub(crate) ferr: f64,
}

/// The monitor's view of an arm.
pub(crate) trait ArmWatch {
    /// This step's feature error and ‖ψ‖ against `bounds`, with
    /// Assumptions 3–5 counted into `v`; the feature noise estimate fed.
    #[allow(clippy::too_many_arguments)]
    fn observe(
        &mut self,
        st: &PlantState,
        truth: &GroundTruth,
        feat: &Features,
        bounds: Option<&Bounds>,
        beta: f64,
        noise: &mut NoiseFloor,
        v: &mut Violations,
    ) -> Observed;
    /// The certificate's pose terms at the run's pose, for widening its
    /// extremes; `None` where the run is held against them as they are.
    fn terms_at(&self, st: &PlantState, truth: &GroundTruth) -> Option<AtPose>;
    /// What the report says of the envelope.
    fn envelope_note(&self) -> &'static str;
}

/// The scenario's arm, as the monitor watches it.
pub(crate) fn of(sc: &Scenario) -> Box<dyn ArmWatch + Send> {
    let dt = sc.dt();
    let tau = sc.controller.rate_filter_tau;
    match sc.serial_arm() {
        Some(arm) => {
            let (want, _) = sc.desired_view();
            let to_cam = sc.desired_camera_in_target().inverse();
            let mut depth_d = [0.0; MAX_POINTS];
            for (d, p) in depth_d.iter_mut().zip(&sc.target.points) {
                *d = (to_cam * nalgebra::Point3::from(*p)).z;
            }
            Box::new(SerialWatch {
                f: want.len().min(MAX_FEATURES),
                varsigma: sc.controller.damping,
                xi_d: SerialXi::from_iterator(vservo_shm_types::padded::<MAX_FEATURES>(&want)),
                rate: RateFilter::new(tau, dt),
                arm,
                camera: sc.eye_camera(),
                depth_d,
            })
        }
        None => {
            let cam = sc.camera();
            let set = sc.feature_set();
            Box::new(PlanarWatch {
                set,
                xi_d: set.desired(cam.k(), 0.5 * sc.target.segment_length),
                model: ImageModel {
                    arm: sc.arm(),
                    camera: cam,
                },
                alpha_lambda: cam.alpha_lambda(),
                varsigma: sc.controller.damping,
                rate: RateFilter::new(tau, dt),
            })
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct Bounds {
    pub(crate) p_o: Matrix2<f64>,
    /// R1 (Theorem 2; NaN under Theorem 1).
    pub(crate) r1: f64,
    /// R2 (Theorem 2), or ρ (Theorem 1): leaving it is a fault.
    pub(crate) r2: f64,
    pub(crate) gamma: f64,
    pub(crate) nu: f64,
    pub(crate) sigma_m: f64,
    pub(crate) sigma_tm: f64,
    pub(crate) chi_m: f64,
}

impl Bounds {
    pub(crate) fn from_region(r: &Region, e: &Extremes) -> Self {
        Bounds {
            p_o: r.p_o,
            r1: f64::NAN,
            r2: r.rho,
            gamma: r.gamma,
            nu: e.nu,
            sigma_m: e.sigma_m,
            sigma_tm: e.sigma_tm,
            chi_m: e.chi_m,
        }
    }

    pub(crate) fn from_balls(b: &Balls, e: &Extremes) -> Self {
        Bounds {
            p_o: b.p_o,
            r1: b.r1,
            r2: b.r2,
            gamma: b.gamma,
            nu: e.nu,
            sigma_m: e.sigma_m,
            sigma_tm: e.sigma_tm,
            chi_m: e.chi_m,
        }
    }
}

/// Counts of online assumption violations.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Violations {
    /// ‖Δ‖ > γ (Assumption 3).
    pub a3: u64,
    /// ‖d1‖ > ν ‖ξ̃̇‖² / σ_m² (Assumption 4 as written).
    pub a4_as_written: u64,
    /// ‖d1‖ > ν ‖(q̇, Π̇)‖² (the bound Assumption 4 stands for).
    pub a4_state: u64,
    /// ‖d2‖ > σ_TM χ_M (Assumption 5).
    pub a5: u64,
    /// Steps checked.
    pub checked: u64,
}

impl Violations {
    pub(crate) fn add(&mut self, o: Violations) {
        self.a3 += o.a3;
        self.a4_as_written += o.a4_as_written;
        self.a4_state += o.a4_state;
        self.a5 += o.a5;
        self.checked += o.checked;
    }
}

/// Assumptions 3–5 at one step of a serial arm, as the two-link arm's are
/// checked: Δ = I − J_R J_R# on the Jacobian the controller evaluates
/// (measured ξ, the desired depths), d1 = −(J̇_R q̇ + J̇_T Π̇) and d2 = −J_T Π̈
/// on the true motion. No allocation: fixed-size, padded, the padding cut
/// out of Δ.
fn check_serial_assumptions(
    w: &SerialWatch,
    st: &PlantState,
    truth: &GroundTruth,
    xi: &SerialXi,
    err_dot: &SerialXi,
    b: &Bounds,
    varsigma: f64,
) -> Violations {
    let mut v = Violations::default();
    let n = w.arm.n();
    let np = w.f / 2;
    let mut q = JointVector::zeros();
    let mut qd = JointVector::zeros();
    q.as_mut_slice()[..n].copy_from_slice(&st.q[..n]);
    qd.as_mut_slice()[..n].copy_from_slice(&st.qd[..n]);
    if !q.iter().chain(qd.iter()).all(|x| x.is_finite()) {
        return v;
    }
    let mut p = [nalgebra::Vector3::zeros(); MAX_POINTS];
    let mut pd = p;
    let mut pdd = p;
    for i in 0..np {
        for k in 0..3 {
            p[i][k] = truth.pi[3 * i + k];
            pd[i][k] = truth.pi_dot[3 * i + k];
            pdd[i][k] = truth.pi_ddot[3 * i + k];
        }
    }
    let view = w.camera.view(&w.arm, &q, &p[..np]);
    let jm = w
        .camera
        .jacobian_from_twist(&view.twist, &xi.as_slice()[..w.f], &w.depth_d[..np]);
    if delta_exceeds(&jm, (w.f, n), varsigma, b.gamma * (1.0 + 1e-9)) {
        v.a3 += 1;
    }
    let d1 = -w
        .camera
        .jacobian_dot_times(&w.arm, &q, &qd, &p[..np], &pd[..np], JDOT_H);
    let mut d2 = SerialXi::zeros();
    for i in 0..np {
        let r = view.j_t[i] * pdd[i];
        d2[2 * i] = -r[0];
        d2[2 * i + 1] = -r[1];
    }
    let rate_sq = err_dot.norm_squared();
    if d1.norm() > b.nu * rate_sq / (b.sigma_m * b.sigma_m) {
        v.a4_as_written += 1;
    }
    let motion_sq = qd.norm_squared() + pd[..np].iter().map(|x| x.norm_squared()).sum::<f64>();
    if d1.norm() > b.nu * motion_sq * (1.0 + 1e-9) {
        v.a4_state += 1;
    }
    if d2.norm() > b.sigma_tm * b.chi_m * (1.0 + 1e-9) {
        v.a5 += 1;
    }
    v.checked += 1;
    v
}

/// Whether ‖Δ‖ > `limit` for Δ = I − J_R (J_Rᵀ J_R + ς² I)⁻¹ J_Rᵀ, J_R the
/// first `f` rows and `n` columns of `jr` (the rest zero). By the push-through identity
/// Δ = ς² (J_R J_Rᵀ + ς² I)⁻¹, so ‖Δ‖ = ς² / (λ_min(J_R J_Rᵀ) + ς²), and
/// ‖Δ‖ > limit exactly when J_R J_Rᵀ − ς² (1/limit − 1) I is not positive
/// definite: one Cholesky factorisation, where a spectral norm iterates.
/// ‖Δ‖ never exceeds 1, so a limit of 1 or more (or NaN) is never exceeded.
pub(crate) fn delta_exceeds(
    jr: &SMatrix<f64, MAX_FEATURES, MAX_JOINTS>,
    (f, n): (usize, usize),
    varsigma: f64,
    limit: f64,
) -> bool {
    if limit.is_nan() || limit >= 1.0 {
        return false;
    }
    // More features than joints: J_R J_Rᵀ is singular and ‖Δ‖ is 1, which
    // rounding would hide from the factorisation.
    if f > n || (limit <= 0.0 && varsigma != 0.0) {
        return true;
    }
    // Without damping ‖Δ‖ is 0 at full row rank and 1 below it.
    let shift = if limit > 0.0 {
        varsigma * varsigma * (1.0 / limit - 1.0)
    } else {
        0.0
    };
    // Only J_R's f × f block of J_R J_Rᵀ decides, so the factorisation
    // runs on that block alone (two features per point: f is even).
    match f {
        2 => !block_definite::<2>(jr, shift),
        4 => !block_definite::<4>(jr, shift),
        6 => !block_definite::<6>(jr, shift),
        8 => !block_definite::<8>(jr, shift),
        10 => !block_definite::<10>(jr, shift),
        12 => !block_definite::<12>(jr, shift),
        14 => !block_definite::<14>(jr, shift),
        _ => {
            let mut a = jr * jr.transpose();
            for i in 0..MAX_FEATURES {
                // The padding past f is the identity, so only the block decides.
                a[(i, i)] = if i < f { a[(i, i)] - shift } else { 1.0 };
            }
            a.cholesky().is_none()
        }
    }
}

/// Whether A Aᵀ − `shift` I is positive definite, A the first `F` rows of
/// `jr`.
fn block_definite<const F: usize>(jr: &SMatrix<f64, MAX_FEATURES, MAX_JOINTS>, shift: f64) -> bool {
    let a = jr.fixed_rows::<F>(0);
    let mut g = a * a.transpose();
    for i in 0..F {
        g[(i, i)] -= shift;
    }
    g.cholesky().is_some()
}

/// Features of a serial arm, zero-padded.
type SerialXi = SVector<f64, MAX_FEATURES>;

/// What the monitor keeps of a serial arm's run: its f features and their
/// filtered rate, and the arm and camera for the assumption checks. Its
/// bounds are the certificate's along the nominal path, not widened.
#[derive(Debug, Clone)]
pub(crate) struct SerialWatch {
    f: usize,
    varsigma: f64,
    xi_d: SerialXi,
    rate: RateFilter<MAX_FEATURES>,
    arm: SerialArm,
    camera: PinholeCamera,
    /// Each point's depth at the desired view: J_R as the controller
    /// evaluates it with `controller.depth = "desired"`.
    depth_d: [f64; MAX_POINTS],
}

/// The time step of the central difference for J̇ (s), as the controller's.
const JDOT_H: f64 = 1e-4;

impl ArmWatch for SerialWatch {
    fn observe(
        &mut self,
        st: &PlantState,
        truth: &GroundTruth,
        feat: &Features,
        bounds: Option<&Bounds>,
        beta: f64,
        _noise: &mut NoiseFloor,
        v: &mut Violations,
    ) -> Observed {
        let pts = &feat.points[..self.f];
        let valid = feat.valid != 0 && pts.iter().all(|v| v.is_finite());
        let (mut psi, mut ferr) = (f64::NAN, f64::NAN);
        if valid {
            let xi = SerialXi::from_iterator(vservo_shm_types::padded::<MAX_FEATURES>(pts));
            let err_dot = -self.rate.update(&xi);
            let err = self.xi_d - xi;
            ferr = err.norm();
            if let Some(b) = bounds {
                psi = psi_norm::<MAX_FEATURES>(&b.p_o, beta, &err, &err_dot);
                v.add(check_serial_assumptions(
                    self,
                    st,
                    truth,
                    &xi,
                    &err_dot,
                    b,
                    self.varsigma,
                ));
            }
        }
        Observed { valid, psi, ferr }
    }

    fn terms_at(&self, _st: &PlantState, _truth: &GroundTruth) -> Option<AtPose> {
        None
    }

    fn envelope_note(&self) -> &'static str {
        "the certificate's extremes are taken along the nominal trajectory; a serial arm's run is held against them as they are (they are not widened to the run's pose in this version)"
    }
}

/// What the monitor keeps of the two-link arm's run: its feature set and
/// ξ_d, the true image model, and the filtered feature rate.
struct PlanarWatch {
    set: FeatureSet,
    xi_d: SVector<f64, 4>,
    model: ImageModel,
    alpha_lambda: f64,
    varsigma: f64,
    rate: RateFilter,
}

impl PlanarWatch {
    fn check_assumptions<const F: usize>(
        &self,
        st: &PlantState,
        truth: &GroundTruth,
        feat: &Features,
        err_dot: &SVector<f64, 4>,
        b: &Bounds,
        v: &mut Violations,
    ) {
        let q = Vector2::from(head::<2, 7>(&st.q));
        let qd = Vector2::from(head::<2, 7>(&st.qd));
        let pi = TargetPoints::from(head::<4, 24>(&truth.pi));
        let pid = TargetPoints::from(head::<4, 24>(&truth.pi_dot));
        let pidd = TargetPoints::from(head::<4, 24>(&truth.pi_ddot));
        // Assumption 3 on the Jacobian the controller uses (measured ξ, Ẑ).
        let k_hat = self.alpha_lambda / feat.depth;
        let jm = ImageJacobian::<F>::from_points(
            &SVector::from(head::<4, 16>(&feat.points)),
            k_hat,
            q[0] + q[1],
            &self.model.arm.jacobian(&q),
        );
        if let Some(pinv) = damped_pinv(&jm.jr, self.varsigma * self.varsigma) {
            let delta = SMatrix::<f64, F, F>::identity() - jm.jr * pinv;
            if spectral_norm(&delta) > b.gamma * (1.0 + 1e-9) {
                v.a3 += 1;
            }
        }
        // Assumptions 4 and 5 on the true motion.
        let j: ImageJacobian<F> = self.model.jacobian(&q, &pi);
        let jd: ImageJacobian<F> = self.model.jacobian_dot(&q, &qd, &pi, &pid);
        let d1 = -(jd.jr * qd + jd.jt * pid);
        let d2 = -(j.jt * pidd);
        let rate_sq = err_dot.rows(0, F).norm_squared();
        if d1.norm() > b.nu * rate_sq / (b.sigma_m * b.sigma_m) {
            v.a4_as_written += 1;
        }
        let motion_sq = qd.norm_squared() + pid.norm_squared();
        if d1.norm() > b.nu * motion_sq * (1.0 + 1e-9) {
            v.a4_state += 1;
        }
        if d2.norm() > b.sigma_tm * b.chi_m * (1.0 + 1e-9) {
            v.a5 += 1;
        }
        v.checked += 1;
    }
}

impl ArmWatch for PlanarWatch {
    fn observe(
        &mut self,
        st: &PlantState,
        truth: &GroundTruth,
        feat: &Features,
        bounds: Option<&Bounds>,
        beta: f64,
        noise: &mut NoiseFloor,
        v: &mut Violations,
    ) -> Observed {
        let points = head::<4, 16>(&feat.points);
        let valid = feat.valid != 0 && points.iter().all(|v| v.is_finite());
        let mut psi = f64::NAN;
        let mut ferr = f64::NAN;
        if valid {
            let xi = self.set.from_points(&SVector::from(points));
            let err_dot = -self.rate.update(&xi);
            noise.update(st.step, &xi);
            let f = self.set.len();
            let err = self.xi_d - xi;
            ferr = err.rows(0, f).norm();
            if let Some(b) = bounds {
                psi = match self.set {
                    FeatureSet::Points => psi_norm::<4>(&b.p_o, beta, &err, &err_dot),
                    FeatureSet::Centroid => psi_norm::<2>(
                        &b.p_o,
                        beta,
                        &err.fixed_rows::<2>(0).into_owned(),
                        &err_dot.fixed_rows::<2>(0).into_owned(),
                    ),
                };
                match self.set {
                    FeatureSet::Points => {
                        self.check_assumptions::<4>(st, truth, feat, &err_dot, b, v)
                    }
                    FeatureSet::Centroid => {
                        self.check_assumptions::<2>(st, truth, feat, &err_dot, b, v)
                    }
                }
            }
        }
        Observed { valid, psi, ferr }
    }

    fn terms_at(&self, st: &PlantState, truth: &GroundTruth) -> Option<AtPose> {
        let q = Vector2::from(head::<2, 7>(&st.q));
        if !q.iter().all(|v| v.is_finite()) {
            return None;
        }
        let pi = TargetPoints::from(head::<4, 24>(&truth.pi));
        let pi_ddot = TargetPoints::from(head::<4, 24>(&truth.pi_ddot));
        Some(match self.set {
            FeatureSet::Points => at_pose::<4>(&self.model, &q, &pi, &pi_ddot),
            FeatureSet::Centroid => at_pose::<2>(&self.model, &q, &pi, &pi_ddot),
        })
    }

    fn envelope_note(&self) -> &'static str {
        "the certificate's extremes are taken along the nominal trajectory; when the run's own pose lies beyond them they are widened to it (plus 1 %) and R1, R2 and P_o recomputed"
    }
}

/// Largest singular value by power iteration on AᵀA (allocation-free).
pub(crate) fn spectral_norm<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>) -> f64 {
    let ata = a.transpose() * a;
    // An uneven start vector, so it is not orthogonal to the top singular vector of a structured Δ.
    let mut v = SVector::<f64, C>::from_fn(|i, _| 1.0 + 0.37 * i as f64);
    let mut lambda = 0.0;
    for _ in 0..50 {
        let w = ata * v;
        let n = w.norm();
        if n == 0.0 {
            return 0.0;
        }
        v = w / n;
        lambda = n;
    }
    lambda.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The one-factorisation test of ‖Δ‖ > limit agrees with the spectral
    /// norm of Δ formed explicitly, on square, wide and tall J_R and at
    /// limits just below and above the norm.
    #[test]
    fn the_delta_test_agrees_with_the_spectral_norm() {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for (f, n) in [(6, 6), (4, 6), (8, 6), (6, 7), (2, 2)] {
            for &varsigma in &[0.5, 5.0, 20.0] {
                let mut jr = SMatrix::<f64, MAX_FEATURES, MAX_JOINTS>::zeros();
                for r in 0..f {
                    for c in 0..n {
                        jr[(r, c)] = 20.0 * next();
                    }
                }
                let mut a = jr.transpose() * jr;
                for i in 0..MAX_JOINTS {
                    a[(i, i)] += if i < n { varsigma * varsigma } else { 1.0 };
                }
                let mut delta = SMatrix::<f64, MAX_FEATURES, MAX_FEATURES>::identity()
                    - jr * a.cholesky().unwrap().solve(&jr.transpose());
                for i in f..MAX_FEATURES {
                    delta[(i, i)] = 0.0;
                }
                let norm = spectral_norm(&delta);
                for limit in [norm * 0.99, norm * 1.01, 0.0, 1.0] {
                    let want = norm > limit && limit < 1.0;
                    assert_eq!(
                        delta_exceeds(&jr, (f, n), varsigma, limit),
                        want,
                        "f {f}, n {n}, ς {varsigma}: ‖Δ‖ {norm} against {limit}"
                    );
                }
                // Undamped, Δ is 0 at full row rank (f ≤ n) and 1 below it.
                for limit in [0.0, 0.3] {
                    assert_eq!(
                        delta_exceeds(&jr, (f, n), 0.0, limit),
                        f > n,
                        "f {f}, n {n}"
                    );
                }
            }
        }
    }
}

//! The stability certificate of Theorems 1 and 2 (SPEC §4): the trajectory
//! extremes σ_Rm, γ, σ_m, σ_TM, χ_M and ν, the H∞ norm of t(s), the
//! stabilizing solution P_o of Riccati (9), β̃, ρ, condition (11) and the
//! Lyapunov balls R1 < R2, for any arm: the arm and its target are seen
//! through [`NominalView`] (the two-link arm is the case n = 2, Π of
//! dimension 4). Plain nalgebra code, no I/O.

use nalgebra::{DMatrix, Matrix2, Matrix4, SMatrix, SVector, Vector2};
use serde::Serialize;
pub use vservo_model::nominal::{AtPose, at_pose};
use vservo_model::nominal::{NominalPose, NominalView};
use vservo_model::{FeatureSet, Scenario};

/// Inputs of the certificate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    /// β (rad/s).
    pub beta: f64,
    /// κ01.
    pub kappa01: f64,
    /// κ02.
    pub kappa02: f64,
    /// ς (px/rad).
    pub varsigma: f64,
}

/// Extremes of the Jacobians and of the target acceleration along a trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extremes {
    /// min σ_min(J_R) (px/rad).
    pub sigma_rm: f64,
    /// min σ_min(J) (J = [J_R J_T], its smallest of min(f, n + 4) values).
    pub sigma_m: f64,
    /// max σ_max(J_T) (px/m).
    pub sigma_tm: f64,
    /// max ‖Π̈‖ (m/s²).
    pub chi_m: f64,
    /// max sqrt(Σ_i ‖N_i‖²), N_i = ∂j_i/∂(q, Π).
    pub nu: f64,
    /// max ‖Δ‖ = ‖I − J_R J_R#‖.
    pub delta_max: f64,
    /// Samples taken.
    pub samples: usize,
}

impl Extremes {
    /// Nothing sampled yet: the identity of every min and max taken.
    pub fn empty() -> Self {
        Extremes {
            sigma_rm: f64::INFINITY,
            sigma_m: f64::INFINITY,
            sigma_tm: 0.0,
            chi_m: 0.0,
            nu: 0.0,
            delta_max: 0.0,
            samples: 0,
        }
    }
}

/// The certificate and every intermediate quantity.
#[derive(Debug, Clone, PartialEq)]
pub struct Certificate {
    /// Inputs.
    pub inputs: Inputs,
    /// Feature set (f).
    pub feature_set: FeatureSet,
    /// Trajectory extremes.
    pub extremes: Extremes,
    /// γ = ς² / (ς² + σ_Rm²).
    pub gamma: f64,
    /// Condition (8): A_o + I Hurwitz.
    pub cond8: bool,
    /// ‖t‖∞.
    pub hinf_norm: f64,
    /// Frequency of the peak of |t(jω)| (rad/s).
    pub hinf_peak_rad_s: f64,
    /// P_o (stabilizing solution of (9)), when it exists.
    pub p_o: Option<Matrix2<f64>>,
    /// Frobenius norm of the residual of (9) at P_o.
    pub riccati_residual: Option<f64>,
    /// Eigenvalues of P_o (ascending).
    pub p_o_eigenvalues: Option<(f64, f64)>,
    /// β̃ = β / sqrt(P_o[2,2]).
    pub beta_tilde: Option<f64>,
    /// ρ = σ_m² β̃ / ν (Theorem 1, law 4).
    pub rho: Option<f64>,
    /// Right-hand side of (11): (2/σ_m) sqrt(ν σ_TM χ_M).
    pub cond11_threshold: f64,
    /// R1 (Theorem 2), only when certified.
    pub r1: Option<f64>,
    /// R2 (Theorem 2), only when certified.
    pub r2: Option<f64>,
    /// Whether Theorem 1 gives ρ (every check but condition (11) passes).
    pub theorem1: bool,
    /// Failed assumptions and checks, as sentences.
    pub failed: Vec<String>,
    /// Number of features f.
    pub f: usize,
    /// Number of joints n.
    pub n: usize,
    /// ‖ψ(0)‖ at the scenario's start, where computed (serial arms).
    pub psi0: Option<f64>,
}

impl Certificate {
    /// Whether Theorem 2 gives R1 and R2 for this scenario.
    pub fn certified(&self) -> bool {
        self.failed.is_empty() && self.r1.is_some()
    }

    /// ρ, when Theorem 1 gives it.
    pub fn theorem1_rho(&self) -> Option<f64> {
        self.rho.filter(|_| self.theorem1)
    }

    /// The report's `certificate` section.
    pub fn report(&self) -> CertificateReport {
        let e = &self.extremes;
        CertificateReport {
            inputs: InputsReport {
                beta: self.inputs.beta,
                kappa01: self.inputs.kappa01,
                kappa02: self.inputs.kappa02,
                varsigma: self.inputs.varsigma,
            },
            feature_set: self.feature_set.name(),
            samples: e.samples,
            sigma_rm: e.sigma_rm,
            gamma: self.gamma,
            sigma_m: e.sigma_m,
            sigma_tm: e.sigma_tm,
            chi_m: e.chi_m,
            nu: e.nu,
            delta_max: e.delta_max,
            cond8: self.cond8,
            hinf_norm: self.hinf_norm,
            hinf_peak_rad_s: self.hinf_peak_rad_s,
            p_o: self
                .p_o
                .map(|p| vec![p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]]),
            riccati_residual: self.riccati_residual,
            p_o_eigenvalues: self.p_o_eigenvalues.map(|(a, b)| vec![a, b]),
            beta_tilde: self.beta_tilde,
            rho: self.rho,
            cond11_threshold: self.cond11_threshold,
            r1: self.r1,
            r2: self.r2,
            certified: self.certified(),
            theorem1: self.theorem1,
            failed: self.failed.clone(),
            f: self.f,
            n: self.n,
            psi0: self.psi0,
        }
    }
}

/// The certificate's gains (`certificate.inputs`).
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct InputsReport {
    /// β.
    pub beta: f64,
    /// κ01.
    pub kappa01: f64,
    /// κ02.
    pub kappa02: f64,
    /// ς (px/rad).
    pub varsigma: f64,
}

/// The certificate of Theorems 1–2 as a report writes it (`certificate`).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct CertificateReport {
    /// The gains it was computed for.
    pub inputs: InputsReport,
    /// `points` or `centroid`.
    pub feature_set: &'static str,
    /// Samples of the nominal trajectory.
    pub samples: usize,
    /// σ_Rm.
    pub sigma_rm: f64,
    /// γ.
    pub gamma: f64,
    /// σ_m.
    pub sigma_m: f64,
    /// σ_TM.
    pub sigma_tm: f64,
    /// χ_M.
    pub chi_m: f64,
    /// ν.
    pub nu: f64,
    /// max ‖Δ‖ along the trajectory.
    pub delta_max: f64,
    /// Condition (8): A_o + I Hurwitz.
    pub cond8: bool,
    /// ‖t‖∞.
    pub hinf_norm: f64,
    /// Where ‖t(jω)‖ peaks (rad/s).
    pub hinf_peak_rad_s: f64,
    /// P_o row by row.
    pub p_o: Option<Vec<f64>>,
    /// The residual of Riccati (9).
    pub riccati_residual: Option<f64>,
    /// P_o's eigenvalues.
    pub p_o_eigenvalues: Option<Vec<f64>>,
    /// β̃.
    pub beta_tilde: Option<f64>,
    /// ρ of Theorem 1.
    pub rho: Option<f64>,
    /// The threshold of condition (11).
    pub cond11_threshold: f64,
    /// R1.
    pub r1: Option<f64>,
    /// R2.
    pub r2: Option<f64>,
    /// Whether Theorem 2's balls exist.
    pub certified: bool,
    /// Whether Theorem 1's region does.
    pub theorem1: bool,
    /// What failed.
    pub failed: Vec<String>,
    /// Features.
    pub f: usize,
    /// Joints.
    pub n: usize,
    /// ‖ψ(0)‖.
    pub psi0: Option<f64>,
}

/// A_o = [[0, 1], [−κ01, −κ02]].
pub fn a_o(kappa01: f64, kappa02: f64) -> Matrix2<f64> {
    Matrix2::new(0.0, 1.0, -kappa01, -kappa02)
}

/// |t(jω)| for t(s) = Bᵀ A_o [s I − (A_o + I)]⁻¹ B, from the closed form
/// t(s) = −(κ02 s + κ01 − κ02) / (s² + (κ02 − 2) s + κ01 − κ02 + 1).
pub fn t_magnitude(kappa01: f64, kappa02: f64, w: f64) -> f64 {
    let num = ((kappa01 - kappa02).powi(2) + (kappa02 * w).powi(2)).sqrt();
    let re = kappa01 - kappa02 + 1.0 - w * w;
    let im = (kappa02 - 2.0) * w;
    num / (re * re + im * im).sqrt()
}

/// |t(jω)| evaluated from the state-space form, independently of the closed form.
pub fn t_magnitude_state_space(kappa01: f64, kappa02: f64, w: f64) -> f64 {
    let a = a_o(kappa01, kappa02) + Matrix2::identity();
    // (jω I − A)⁻¹ B for a 2×2 real A, written out in complex arithmetic.
    let (a11, a12, a21, a22) = (a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]);
    // M = jωI − A; det = (jω − a11)(jω − a22) − a12 a21.
    let det_re = -w * w + a11 * a22 - a12 * a21;
    let det_im = -w * (a11 + a22);
    // adj(M) B = [a12; jω − a11]; C = Bᵀ A_o = [−κ01, −κ02].
    let num_re = -kappa01 * a12 + -kappa02 * (-a11);
    let num_im = -kappa02 * w;
    (num_re * num_re + num_im * num_im).sqrt() / (det_re * det_re + det_im * det_im).sqrt()
}

/// ‖t‖∞ and the frequency of its peak: a log-spaced sweep over
/// 10⁻⁴…10⁴ rad/s refined by golden-section search.
pub fn hinf_norm(kappa01: f64, kappa02: f64) -> (f64, f64) {
    let f = |w: f64| t_magnitude(kappa01, kappa02, w);
    let mut best = (f(0.0), 0.0);
    let n = 8000;
    let mut best_i = 0usize;
    let wi = |i: usize| 10f64.powf(-4.0 + 8.0 * i as f64 / n as f64);
    for i in 0..=n {
        let v = f(wi(i));
        if v > best.0 {
            best = (v, wi(i));
            best_i = i;
        }
    }
    if best.1 > 0.0 {
        let (mut lo, mut hi) = (wi(best_i.saturating_sub(1)), wi((best_i + 1).min(n)));
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..200 {
            let a = hi - g * (hi - lo);
            let b = lo + g * (hi - lo);
            if f(a) > f(b) {
                hi = b;
            } else {
                lo = a;
            }
        }
        let w = 0.5 * (lo + hi);
        if f(w) > best.0 {
            best = (f(w), w);
        }
    }
    best
}

/// The residual (A_o + I)ᵀ P + P (A_o + I) + γ² P B Bᵀ P + A_oᵀ B Bᵀ A_o of (9).
pub fn riccati_residual(p: &Matrix2<f64>, kappa01: f64, kappa02: f64, gamma: f64) -> Matrix2<f64> {
    let ao = a_o(kappa01, kappa02);
    let a = ao + Matrix2::identity();
    let b = Vector2::new(0.0, 1.0);
    let c = b.transpose() * ao;
    a.transpose() * p + p * a + gamma * gamma * p * b * b.transpose() * p + c.transpose() * c
}

/// The stabilizing solution of Riccati (9) from the stable invariant subspace
/// of its Hamiltonian H = [[A, γ² B Bᵀ], [−Cᵀ C, −Aᵀ]] (A = A_o + I,
/// C = Bᵀ A_o), found with the matrix sign function: (sign H + I)[I; P] = 0.
/// `None` when H has eigenvalues on the imaginary axis (no stabilizing
/// solution) or the iteration fails.
pub fn solve_riccati(kappa01: f64, kappa02: f64, gamma: f64) -> Option<Matrix2<f64>> {
    let ao = a_o(kappa01, kappa02);
    let a = ao + Matrix2::identity();
    let b = Vector2::new(0.0, 1.0);
    let c = b.transpose() * ao;
    let r = gamma * gamma * b * b.transpose();
    let q = c.transpose() * c;
    let mut h = Matrix4::zeros();
    h.fixed_view_mut::<2, 2>(0, 0).copy_from(&a);
    h.fixed_view_mut::<2, 2>(0, 2).copy_from(&r);
    h.fixed_view_mut::<2, 2>(2, 0).copy_from(&(-q));
    h.fixed_view_mut::<2, 2>(2, 2).copy_from(&(-a.transpose()));
    let mut z = h;
    for _ in 0..100 {
        let zi = z.try_inverse()?;
        // Determinant scaling speeds the first iterations up.
        let mu = (z.determinant().abs()).powf(-0.25);
        let scale = if mu.is_finite() && mu > 0.0 { mu } else { 1.0 };
        let next = 0.5 * (z * scale + zi / scale);
        let done = (next - z).norm() <= 1e-14 * next.norm();
        z = next;
        if done {
            break;
        }
    }
    // Sign(H)² = I, or H had imaginary-axis eigenvalues.
    if ((z * z) - Matrix4::identity()).norm() > 1e-8 {
        return None;
    }
    let w11 = z.fixed_view::<2, 2>(0, 0).into_owned();
    let w12 = z.fixed_view::<2, 2>(0, 2).into_owned();
    let w21 = z.fixed_view::<2, 2>(2, 0).into_owned();
    let w22 = z.fixed_view::<2, 2>(2, 2).into_owned();
    let mut lhs = SMatrix::<f64, 4, 2>::zeros();
    lhs.fixed_view_mut::<2, 2>(0, 0).copy_from(&w12);
    lhs.fixed_view_mut::<2, 2>(2, 0)
        .copy_from(&(w22 + Matrix2::identity()));
    let mut rhs = SMatrix::<f64, 4, 2>::zeros();
    rhs.fixed_view_mut::<2, 2>(0, 0)
        .copy_from(&(-(w11 + Matrix2::identity())));
    rhs.fixed_view_mut::<2, 2>(2, 0).copy_from(&(-w21));
    let p = (lhs.transpose() * lhs).try_inverse()? * lhs.transpose() * rhs;
    let p = 0.5 * (p + p.transpose());
    // Newton refinement on the residual, for round-off-level accuracy.
    let mut p = p;
    for _ in 0..3 {
        let ak = a + r * p;
        let res = riccati_residual(&p, kappa01, kappa02, gamma);
        // Solve akᵀ X + X ak = −res (a Lyapunov equation) for the correction.
        let x = solve_lyapunov(&ak, &(-res))?;
        p += x;
    }
    Some(0.5 * (p + p.transpose()))
}

/// Solves Aᵀ X + X A = Q for symmetric X (2 × 2), as a 3 × 3 linear system
/// in (x11, x12, x22). `None` when singular.
pub fn solve_lyapunov(a: &Matrix2<f64>, q: &Matrix2<f64>) -> Option<Matrix2<f64>> {
    let (a11, a12, a21, a22) = (a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]);
    let m = nalgebra::Matrix3::new(
        2.0 * a11,
        2.0 * a21,
        0.0,
        a12,
        a11 + a22,
        a21,
        0.0,
        2.0 * a12,
        2.0 * a22,
    );
    let rhs = nalgebra::Vector3::new(q[(0, 0)], 0.5 * (q[(0, 1)] + q[(1, 0)]), q[(1, 1)]);
    let x = m.try_inverse()? * rhs;
    Some(Matrix2::new(x[0], x[1], x[1], x[2]))
}

/// [`AtPose`] and ‖Δ‖ = ‖I − J_R J_R#‖ (damped with ς) of any arm at one
/// nominal pose: the terms the arm gives ([`NominalView::terms`]), Δ from
/// its J_R.
pub fn at_nominal_pose(view: &dyn NominalView, p: &NominalPose, varsigma: f64) -> (AtPose, f64) {
    let n = p.q.len();
    let j = view.jacobian(p.q.as_slice(), p.pi.as_slice());
    let f = j.nrows();
    let jr = j.columns(0, n).into_owned();
    let pinv = (jr.transpose() * &jr + DMatrix::identity(n, n) * (varsigma * varsigma))
        .cholesky()
        .map(|c| c.solve(&jr.transpose()));
    let delta = pinv.map_or(f64::NAN, |p| {
        (DMatrix::identity(f, f) - &jr * p).singular_values().max()
    });
    (view.terms(p), delta)
}

/// The extremes along the nominal trajectory, sampled at the loop rate
/// over the whole run (`steps` + 1 samples), or the time at which the arm
/// cannot hold the desired view.
pub fn extremes_along(
    view: &mut dyn NominalView,
    steps: u64,
    varsigma: f64,
) -> Result<Extremes, f64> {
    let mut e = Extremes::empty();
    for k in 0..=steps {
        let p = view.pose(k)?;
        let (a, delta) = at_nominal_pose(view, &p, varsigma);
        e.sigma_rm = e.sigma_rm.min(a.sigma_r);
        e.sigma_m = e.sigma_m.min(a.sigma);
        e.sigma_tm = e.sigma_tm.max(a.sigma_t);
        e.chi_m = e.chi_m.max(a.accel);
        e.nu = e.nu.max(a.nu);
        e.delta_max = e.delta_max.max(delta);
        e.samples += 1;
    }
    Ok(e)
}

/// Theorem 1's region of attraction and what it rests on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// γ = ς² / (ς² + σ_Rm²).
    pub gamma: f64,
    /// P_o, the stabilizing solution of Riccati (9).
    pub p_o: Matrix2<f64>,
    /// β̃ = β / sqrt(P_o[2,2]).
    pub beta_tilde: f64,
    /// ρ = σ_m² β̃ / ν.
    pub rho: f64,
}

/// The Lyapunov balls of Theorem 2 and what they rest on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Balls {
    /// γ = ς² / (ς² + σ_Rm²).
    pub gamma: f64,
    /// P_o, the stabilizing solution of Riccati (9).
    pub p_o: Matrix2<f64>,
    /// R1.
    pub r1: f64,
    /// R2.
    pub r2: f64,
}

/// Which step of Theorem 1 or 2 fails for a set of extremes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unbounded {
    /// ‖t‖∞ ≥ 1/γ.
    Hinf,
    /// Riccati (9) has no stabilizing solution.
    Riccati,
    /// An eigenvalue of P_o is not above 1 (Lemma 5).
    Lemma5,
    /// Condition (11) fails (Theorem 2 only).
    Cond11,
}

impl Unbounded {
    /// Report text.
    pub fn text(self) -> &'static str {
        match self {
            Unbounded::Hinf => "‖t‖∞ ≥ 1/γ",
            Unbounded::Riccati => "Riccati (9) has no stabilizing solution",
            Unbounded::Lemma5 => "P_o has an eigenvalue ≤ 1 (Lemma 5)",
            Unbounded::Cond11 => "condition (11) fails",
        }
    }
}

/// ρ of Theorem 1 from the inputs, ‖t‖∞ and the extremes, or the step that
/// fails. Allocation-free: the monitor calls it again when it widens the
/// extremes.
pub fn region(inputs: &Inputs, hinf: f64, e: &Extremes) -> Result<Region, Unbounded> {
    let vs2 = inputs.varsigma * inputs.varsigma;
    let gamma = vs2 / (vs2 + e.sigma_rm * e.sigma_rm);
    if hinf * gamma >= 1.0 {
        return Err(Unbounded::Hinf);
    }
    let p = solve_riccati(inputs.kappa01, inputs.kappa02, gamma).ok_or(Unbounded::Riccati)?;
    if vservo_model::linalg::sym2_eigenvalues(&p).0 <= 1.0 {
        return Err(Unbounded::Lemma5);
    }
    let bt = inputs.beta / p[(1, 1)].sqrt();
    Ok(Region {
        gamma,
        p_o: p,
        beta_tilde: bt,
        rho: e.sigma_m * e.sigma_m * bt / e.nu,
    })
}

/// R1 and R2 from the inputs, ‖t‖∞ and the extremes, or the step that fails.
/// The numbers of [`certify_with`], without its messages and without
/// allocating: the monitor calls it again when it widens the extremes.
pub fn balls(inputs: &Inputs, hinf: f64, e: &Extremes) -> Result<Balls, Unbounded> {
    let Region {
        gamma,
        p_o,
        beta_tilde: bt,
        ..
    } = region(inputs, hinf, e)?;
    let sm = e.sigma_m;
    let threshold = 2.0 / sm * (e.nu * e.sigma_tm * e.chi_m).sqrt();
    if bt <= threshold {
        return Err(Unbounded::Cond11);
    }
    let disc = (sm * bt).powi(2) - 4.0 * e.nu * e.sigma_tm * e.chi_m;
    let r2 = (sm * sm * bt + sm * disc.max(0.0).sqrt()) / (2.0 * e.nu);
    Ok(Balls {
        gamma,
        p_o,
        r2,
        // Same root as the minus sign, without the cancellation.
        r1: sm * sm * e.sigma_tm * e.chi_m / (e.nu * r2),
    })
}

/// Computes the certificate of the two-link arm from inputs and extremes.
pub fn certify_with(inputs: Inputs, set: FeatureSet, e: Extremes) -> Certificate {
    certify_sized(inputs, set, set.len(), 2, e)
}

/// Computes the certificate for f features and n joints from inputs and extremes.
pub fn certify_sized(
    inputs: Inputs,
    set: FeatureSet,
    f: usize,
    n: usize,
    e: Extremes,
) -> Certificate {
    let Inputs {
        beta,
        kappa01,
        kappa02,
        varsigma,
    } = inputs;
    let mut failed = Vec::new();
    let gamma = varsigma * varsigma / (varsigma * varsigma + e.sigma_rm * e.sigma_rm);
    let cond8 = kappa02 > 2.0 && kappa01 > kappa02 - 1.0;
    if !cond8 {
        failed.push(format!(
            "condition (8) fails: A_o + I is not Hurwitz (needs κ02 > 2 and κ01 > κ02 − 1; κ01 = {kappa01}, κ02 = {kappa02})"
        ));
    }
    if f > n {
        // The extremes are NaN when the nominal path could not be followed.
        let measured = if e.delta_max.is_finite() {
            format!(" (measured max {:.6}) > γ = {gamma:.6}", e.delta_max)
        } else {
            String::new()
        };
        failed.push(format!(
            "Assumption 3 fails: with f = {f} features and n = {n} joints, Δ = I − J_R J_R# has a null direction of J_Rᵀ, so ‖Δ‖ = 1{measured}; no certificate exists for the `{}` set",
            set.name()
        ));
    }
    if e.sigma_rm < 1e-9 * e.sigma_tm.max(1.0) {
        failed.push(format!(
            "Assumption 3 degenerates: σ_Rm = {:.3e} px/rad (J_R singular on the trajectory, e.g. the outstretched arm), so γ = {gamma:.6} → 1",
            e.sigma_rm
        ));
    }
    let (hinf, peak) = hinf_norm(kappa01, kappa02);
    let hinf_ok = cond8 && hinf * gamma < 1.0;
    if cond8 && !hinf_ok && gamma.is_finite() {
        failed.push(format!(
            "the H∞ condition fails: ‖t‖∞ = {hinf:.6} (peak at {peak:.4} rad/s) ≥ 1/γ = {:.6}",
            1.0 / gamma
        ));
    }
    let mut p_o = None;
    let mut residual = None;
    let mut eig = None;
    let mut beta_tilde = None;
    let mut rho = None;
    if hinf_ok {
        match solve_riccati(kappa01, kappa02, gamma) {
            Some(p) => {
                let res = riccati_residual(&p, kappa01, kappa02, gamma).norm();
                let (l1, l2) = vservo_model::linalg::sym2_eigenvalues(&p);
                if l1 <= 1.0 {
                    failed.push(format!("Lemma 5 fails: P_o has an eigenvalue {l1:.6} ≤ 1"));
                }
                let bt = beta / p[(1, 1)].sqrt();
                p_o = Some(p);
                residual = Some(res);
                eig = Some((l1, l2));
                beta_tilde = Some(bt);
                rho = Some(e.sigma_m * e.sigma_m * bt / e.nu);
            }
            None => failed.push("Riccati (9) has no stabilizing solution (its Hamiltonian has imaginary-axis eigenvalues)".into()),
        }
    }
    // Theorem 1 needs everything checked so far; condition (11) is Theorem 2's alone.
    let theorem1 = failed.is_empty() && rho.is_some();
    let disc_term = 4.0 * e.nu * e.sigma_tm * e.chi_m;
    let cond11_threshold = 2.0 / e.sigma_m * (e.nu * e.sigma_tm * e.chi_m).sqrt();
    let (mut r1, mut r2) = (None, None);
    if let Some(bt) = beta_tilde {
        if bt > cond11_threshold {
            let sm = e.sigma_m;
            let disc = (sm * bt).powi(2) - disc_term;
            let big = (sm * sm * bt + sm * disc.max(0.0).sqrt()) / (2.0 * e.nu);
            if failed.is_empty() {
                r2 = Some(big);
                // Same root as the minus sign, without the cancellation.
                r1 = Some(sm * sm * e.sigma_tm * e.chi_m / (e.nu * big));
            }
        } else {
            failed.push(format!(
                "condition (11) fails: β̃ = {bt:.6} ≤ (2/σ_m) sqrt(ν σ_TM χ_M) = {cond11_threshold:.6}"
            ));
        }
    }
    Certificate {
        inputs,
        feature_set: set,
        extremes: e,
        gamma,
        cond8,
        hinf_norm: hinf,
        hinf_peak_rad_s: peak,
        p_o,
        riccati_residual: residual,
        p_o_eigenvalues: eig,
        beta_tilde,
        rho,
        cond11_threshold,
        r1,
        r2,
        theorem1,
        failed,
        f,
        n,
        psi0: None,
    }
}

/// The certificate of any arm along its nominal trajectory: f features,
/// n joints, and ‖ψ(0)‖ where the arm gives its start's feature error.
pub fn certify(sc: &Scenario) -> Certificate {
    let inputs = inputs_of(sc);
    let mut view = sc.nominal_view();
    let (set, f, n) = (view.feature_set(), view.features(), view.joints());
    match extremes_along(&mut *view, sc.steps(), inputs.varsigma) {
        Ok(e) => {
            let mut c = certify_sized(inputs, set, f, n, e);
            if let (Some(p), Some(err)) = (c.p_o, view.initial_error()) {
                // At rest: ξ̃̇(0) = −(J_R q̇ + J_T Π̇) = 0.
                let b = Matrix2::new(inputs.beta, 0.0, 0.0, 1.0);
                let m = b * p * b;
                c.psi0 = Some((m[(0, 0)] * err.norm_squared()).max(0.0).sqrt());
            }
            c
        }
        Err(t) => {
            let nan = f64::NAN;
            let e = Extremes {
                sigma_rm: nan,
                sigma_m: nan,
                sigma_tm: nan,
                chi_m: nan,
                nu: nan,
                delta_max: nan,
                ..Extremes::empty()
            };
            let mut c = certify_sized(inputs, set, f, n, e);
            c.failed.push(format!(
                "the nominal path leaves the arm's reach: no joint positions hold the desired view at t = {t:.3} s"
            ));
            c.r1 = None;
            c.r2 = None;
            c.theorem1 = false;
            c
        }
    }
}

/// The certificate's inputs from the scenario's controller.
pub fn inputs_of(sc: &Scenario) -> Inputs {
    let c = &sc.controller;
    Inputs {
        beta: c.beta,
        kappa01: c.kappa01,
        kappa02: c.kappa02,
        varsigma: c.damping,
    }
}

/// ‖ψ‖² = Σ_i E_iᵀ 𝐁 P_o 𝐁 E_i with E_i = (ξ̃_i, ξ̃̇_i), 𝐁 = diag(β, 1).
pub fn psi_norm<const F: usize>(
    p_o: &Matrix2<f64>,
    beta: f64,
    err: &SVector<f64, F>,
    err_dot: &SVector<f64, F>,
) -> f64 {
    let bb = Matrix2::new(beta, 0.0, 0.0, 1.0);
    let m = bb * p_o * bb;
    let mut s = 0.0;
    for i in 0..F {
        let e = Vector2::new(err[i], err_dot[i]);
        s += e.dot(&(m * e));
    }
    s.max(0.0).sqrt()
}

/// Human-readable certificate, a check a line.
pub fn render(c: &Certificate, scenario: &str) -> String {
    let e = &c.extremes;
    let pf = |ok: bool| if ok { "pass" } else { "FAIL" };
    let mut s = format!(
        "certificate for scenario {scenario} ({} features, f = {}, n = {}, {} samples of the nominal trajectory)\n",
        c.feature_set.name(),
        c.f,
        c.n,
        e.samples
    );
    let i = &c.inputs;
    s += &format!(
        "  inputs: β = {}, κ01 = {}, κ02 = {}, ς = {} px/rad\n",
        i.beta, i.kappa01, i.kappa02, i.varsigma
    );
    // The extremes are NaN where the nominal path could not be followed.
    let v = |x: f64| {
        if x.is_finite() {
            format!("{x:.6}")
        } else {
            "n/a".to_string()
        }
    };
    s += &format!(
        "  σ_Rm = {} px/rad   γ = {}   max ‖Δ‖ = {}\n",
        v(e.sigma_rm),
        v(c.gamma),
        v(e.delta_max)
    );
    s += &format!(
        "  σ_m = {}   σ_TM = {} px/m   χ_M = {} m/s²   ν = {}\n",
        v(e.sigma_m),
        v(e.sigma_tm),
        v(e.chi_m),
        v(e.nu)
    );
    s += &format!("  [{}] condition (8): A_o + I Hurwitz\n", pf(c.cond8));
    s += &format!(
        "  [{}] Assumption 3: ‖Δ‖ ≤ γ ({} vs {})\n",
        pf(e.delta_max <= c.gamma + 1e-12),
        v(e.delta_max),
        v(c.gamma)
    );
    s += &format!(
        "  [{}] ‖t‖∞ = {:.6} (peak at {:.4} rad/s) < 1/γ = {}\n",
        pf(c.hinf_norm * c.gamma < 1.0),
        c.hinf_norm,
        c.hinf_peak_rad_s,
        v(1.0 / c.gamma)
    );
    if let (Some(p), Some(r), Some((l1, l2))) = (c.p_o, c.riccati_residual, c.p_o_eigenvalues) {
        s += &format!(
            "  P_o = [[{:.6}, {:.6}], [{:.6}, {:.6}]]   residual {:.2e}   eigenvalues {:.6}, {:.6}\n",
            p[(0, 0)],
            p[(0, 1)],
            p[(1, 0)],
            p[(1, 1)],
            r,
            l1,
            l2
        );
        s += &format!("  [{}] Lemma 5: eigenvalues of P_o > 1\n", pf(l1 > 1.0));
    }
    if let (Some(bt), Some(rho)) = (c.beta_tilde, c.rho) {
        s += &format!("  β̃ = {bt:.6}   ρ (Theorem 1) = {rho:.6}\n");
        s += &format!(
            "  [{}] condition (11): β̃ > {:.6}\n",
            pf(bt > c.cond11_threshold),
            c.cond11_threshold
        );
    }
    match (c.r1, c.r2) {
        (Some(r1), Some(r2)) if c.certified() => {
            s += &format!("  CERTIFIED (Theorem 2): R1 = {r1:.6}   R2 = {r2:.6}\n");
            if let Some(p) = c.psi0 {
                let place = if p < r1 {
                    "inside R1"
                } else if p < r2 {
                    "between R1 and R2"
                } else {
                    "outside R2: no guarantee from this start"
                };
                s += &format!("  ‖ψ(0)‖ = {p:.6} at the start: {place}\n");
            }
        }
        _ => {
            s += "  NOT CERTIFIED: no R1/R2\n";
            for f in &c.failed {
                s += &format!("    - {f}\n");
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use vservo_model::{ImageJacobian, ImageModel};

    /// Singular values of a column-major `rows` × `cols` matrix.
    fn svals(col_major: &[f64], rows: usize, cols: usize) -> nalgebra::DVector<f64> {
        nalgebra::DMatrix::from_column_slice(rows, cols, col_major)
            .svd(false, false)
            .singular_values
    }

    #[test]
    fn hinf_norm_matches_the_closed_form_and_the_state_space() {
        for (k1, k2) in [(4.0, 3.0), (6.0, 2.5), (10.0, 4.0)] {
            for w in [0.0, 0.3, 1.0, 1.7, 5.0, 40.0] {
                let a = t_magnitude(k1, k2, w);
                let b = t_magnitude_state_space(k1, k2, w);
                assert!(
                    (a - b).abs() < 1e-12 * a.max(1.0),
                    "{k1} {k2} {w}: {a} vs {b}"
                );
            }
            let (n, peak) = hinf_norm(k1, k2);
            // No frequency on a fine grid beats the reported peak.
            for i in 0..200_000 {
                let w = i as f64 * 1e-4;
                assert!(t_magnitude(k1, k2, w) <= n * (1.0 + 1e-9));
            }
            assert!((t_magnitude(k1, k2, peak) - n).abs() < 1e-12);
        }
    }

    #[test]
    fn riccati_residual_is_at_round_off_level() {
        for gamma in [0.01, 0.1, 0.2, 0.3] {
            let p = solve_riccati(4.0, 3.0, gamma).expect("a stabilizing solution");
            let r = riccati_residual(&p, 4.0, 3.0, gamma).norm();
            assert!(r < 1e-10 * p.norm(), "γ = {gamma}: residual {r}");
            // Stabilizing: A + γ² B Bᵀ P is Hurwitz.
            let a = a_o(4.0, 3.0)
                + Matrix2::identity()
                + gamma * gamma * Matrix2::new(0.0, 0.0, 0.0, 1.0) * p;
            assert!(a.trace() < 0.0 && a.determinant() > 0.0);
            let (l1, _) = vservo_model::linalg::sym2_eigenvalues(&p);
            assert!(l1 > 1.0, "Lemma 5: {l1}");
        }
    }

    #[test]
    fn gamma_to_zero_is_the_lyapunov_solution() {
        let a = a_o(4.0, 3.0) + Matrix2::identity();
        let c = Vector2::new(0.0, 1.0).transpose() * a_o(4.0, 3.0);
        let lyap = solve_lyapunov(&a, &(-(c.transpose() * c))).unwrap();
        let p = solve_riccati(4.0, 3.0, 1e-7).unwrap();
        assert!((p - lyap).norm() < 1e-9 * lyap.norm(), "{p} vs {lyap}");
    }

    #[test]
    fn hinf_beyond_one_over_gamma_is_refused() {
        let (n, _) = hinf_norm(4.0, 3.0);
        let e = Extremes {
            sigma_rm: 10.0,
            sigma_m: 10.0,
            sigma_tm: 500.0,
            chi_m: 0.1,
            nu: 1e4,
            delta_max: 0.9,
            samples: 1,
        };
        // ς chosen so that 1/γ < ‖t‖∞.
        let gamma_target = 1.0 / n * 1.2;
        let varsigma = (gamma_target * 100.0 / (1.0 - gamma_target)).sqrt();
        let c = certify_with(
            Inputs {
                beta: 10.0,
                kappa01: 4.0,
                kappa02: 3.0,
                varsigma,
            },
            FeatureSet::Centroid,
            e,
        );
        assert!(!c.certified() && c.r1.is_none() && c.r2.is_none());
        assert!(
            c.failed.iter().any(|f| f.contains("‖t‖∞")),
            "{:?}",
            c.failed
        );
    }

    #[test]
    fn r1_times_r2_is_the_closed_form_product() {
        let sc = Scenario::load("certified").unwrap();
        let c = certify(&sc);
        assert!(c.certified(), "{:?}", c.failed);
        let e = c.extremes;
        let (r1, r2) = (c.r1.unwrap(), c.r2.unwrap());
        let prod = e.sigma_m * e.sigma_m * e.sigma_tm * e.chi_m / e.nu;
        assert!((r1 * r2 - prod).abs() < 1e-9 * prod);
        // The minus-sign root agrees with the cancellation-free form.
        let bt = c.beta_tilde.unwrap();
        let sm = e.sigma_m;
        let r1_direct = (sm * sm * bt
            - sm * ((sm * bt).powi(2) - 4.0 * e.nu * e.sigma_tm * e.chi_m).sqrt())
            / (2.0 * e.nu);
        assert!((r1 - r1_direct).abs() < 1e-6 * r1);
        assert!(r1 < r2);
    }

    #[test]
    fn balls_give_the_certificate_numbers_and_fail_where_it_does() {
        let sc = Scenario::load("certified").unwrap();
        let c = certify(&sc);
        let b = balls(&c.inputs, c.hinf_norm, &c.extremes).unwrap();
        assert_eq!(Some(b.r1), c.r1);
        assert_eq!(Some(b.r2), c.r2);
        assert_eq!(b.gamma, c.gamma);
        assert_eq!(Some(b.p_o), c.p_o);
        // A worse σ_Rm raises γ until the H∞ condition goes.
        let mut e = c.extremes;
        e.sigma_rm = 0.5 * c.inputs.varsigma;
        assert_eq!(balls(&c.inputs, c.hinf_norm, &e), Err(Unbounded::Hinf));
        // A larger ν shrinks R2 and grows R1 until (11) fails.
        let mut e = c.extremes;
        e.nu *= 1.5;
        let w = balls(&c.inputs, c.hinf_norm, &e).unwrap();
        assert!(w.r1 > b.r1 && w.r2 < b.r2);
        e.nu = c.extremes.nu * 1e6;
        assert_eq!(balls(&c.inputs, c.hinf_norm, &e), Err(Unbounded::Cond11));
    }

    #[test]
    fn at_pose_matches_the_svd_for_both_feature_sets() {
        let sc = Scenario::load("certified").unwrap();
        let model = ImageModel {
            arm: sc.arm(),
            camera: sc.camera(),
        };
        let m = sc.master_trajectory().at(0.7);
        let tm = sc.target().motion(&m);
        for set in [2usize, 4] {
            let (a, full, jt) = if set == 2 {
                let j: ImageJacobian<2> = model.jacobian(&m.q, &tm.pi);
                (
                    at_pose::<2>(&model, &m.q, &tm.pi, &tm.pi_ddot),
                    svals(j.full().as_slice(), 2, 6),
                    svals(j.jt.as_slice(), 2, 4),
                )
            } else {
                let j: ImageJacobian<4> = model.jacobian(&m.q, &tm.pi);
                (
                    at_pose::<4>(&model, &m.q, &tm.pi, &tm.pi_ddot),
                    svals(j.full().as_slice(), 4, 6),
                    svals(j.jt.as_slice(), 4, 4),
                )
            };
            let smin = full.iter().copied().fold(f64::INFINITY, f64::min);
            assert!((a.sigma - smin).abs() < 1e-9 * smin, "f = {set}");
            assert!((a.sigma_t - jt.max()).abs() < 1e-9 * jt.max(), "f = {set}");
        }
    }

    #[test]
    fn paper_scenario_is_refused_for_the_right_reasons() {
        let sc = Scenario::load("paper").unwrap();
        let c = certify(&sc);
        assert!(!c.certified() && c.r1.is_none());
        assert!(
            c.failed.iter().any(|f| f.contains("‖Δ‖ = 1")),
            "{:?}",
            c.failed
        );
        let mut centroid = sc.clone();
        centroid.controller.feature_set = vservo_model::scenario::FeatureSetName::Centroid;
        let c = certify(&centroid);
        assert!(!c.certified());
        assert!(
            c.extremes.sigma_rm < 1e-6,
            "outstretched start: σ_Rm = {}",
            c.extremes.sigma_rm
        );
        assert!(
            c.failed.iter().any(|f| f.contains("σ_Rm")),
            "{:?}",
            c.failed
        );
    }

    #[test]
    fn at_the_desired_pose_the_square_case_has_delta_gamma() {
        let s = |sc: &Scenario| sc.controller.damping;
        let sc = Scenario::load("puma560-3pt").unwrap();
        let mut view = sc.nominal_view();
        let p = view.pose(0).unwrap();
        let (a, delta) = at_nominal_pose(&*view, &p, s(&sc));
        // f = n: ‖Δ‖ = ς² / (ς² + σ_min²) exactly.
        let gamma = s(&sc).powi(2) / (s(&sc).powi(2) + a.sigma_r * a.sigma_r);
        assert!((delta - gamma).abs() < 1e-9, "{delta} vs {gamma}");
        assert!(a.sigma >= a.sigma_r && a.nu > 0.0 && a.sigma_t > 0.0);
        // Four points: J_Rᵀ has a null direction, ‖Δ‖ = 1.
        let sc4 = Scenario::load("puma560-4pt").unwrap();
        let mut view = sc4.nominal_view();
        let p = view.pose(0).unwrap();
        let (_, delta) = at_nominal_pose(&*view, &p, s(&sc4));
        assert!((delta - 1.0).abs() < 1e-9, "{delta}");
    }

    /// The two-link arm's closed form ([`at_pose`], which its monitor
    /// evaluates every step and its certificate folds) is the n-joint
    /// formula from J, along the nominal trajectory.
    #[test]
    fn the_planar_fixed_size_pose_terms_are_the_n_joint_ones() {
        for (name, f) in [("certified", 2usize), ("paper", 4)] {
            let sc = Scenario::load(name).unwrap();
            let model = ImageModel {
                arm: sc.arm(),
                camera: sc.camera(),
            };
            let (traj, target) = (sc.master_trajectory(), sc.target());
            let mut view = sc.nominal_view();
            assert_eq!((view.features(), view.joints()), (f, 2));
            for k in (0..=sc.steps()).step_by(997) {
                let m = traj.at(k as f64 * sc.dt());
                let tm = target.motion(&m);
                let fixed = if f == 2 {
                    at_pose::<2>(&model, &m.q, &tm.pi, &tm.pi_ddot)
                } else {
                    at_pose::<4>(&model, &m.q, &tm.pi, &tm.pi_ddot)
                };
                let p = view.pose(k).unwrap();
                let any = vservo_model::nominal::terms_from_jacobian(&*view, &p);
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-6);
                assert!(
                    close(fixed.sigma_r, any.sigma_r),
                    "{name} k={k}: {fixed:?} vs {any:?}"
                );
                assert!(
                    close(fixed.sigma, any.sigma),
                    "{name} k={k}: {fixed:?} vs {any:?}"
                );
                assert!(
                    close(fixed.sigma_t, any.sigma_t),
                    "{name} k={k}: {fixed:?} vs {any:?}"
                );
                assert!(
                    close(fixed.nu, any.nu),
                    "{name} k={k}: {fixed:?} vs {any:?}"
                );
                assert!(close(fixed.accel, any.accel), "{name} k={k}");
            }
        }
    }
}

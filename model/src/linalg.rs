//! Small dense linear algebra the control laws and the certificate share.

use nalgebra::{Matrix2, SMatrix, SVector};

/// First-order filtered difference of the features (zero-padded to four,
/// or to `N`): ξ̇ ← α ξ̇ + (1 − α)(ξ_k − ξ_{k−1})/dt with α = τ/(τ + dt).
/// The controller and the monitor both estimate ξ̃̇ with it.
#[derive(Debug, Clone, Copy)]
pub struct RateFilter<const N: usize = 4> {
    alpha: f64,
    dt: f64,
    prev: Option<SVector<f64, N>>,
    rate: SVector<f64, N>,
}

impl<const N: usize> RateFilter<N> {
    /// A filter with time constant `tau` (s) at step `dt` (s), at rest.
    pub fn new(tau: f64, dt: f64) -> Self {
        Self {
            alpha: tau / (tau + dt),
            dt,
            prev: None,
            rate: SVector::zeros(),
        }
    }

    /// Takes the features of a new step and returns the filtered rate.
    pub fn update(&mut self, xi: &SVector<f64, N>) -> SVector<f64, N> {
        if let Some(prev) = self.prev {
            let raw = (xi - prev) / self.dt;
            self.rate = self.alpha * self.rate + (1.0 - self.alpha) * raw;
        }
        self.prev = Some(*xi);
        self.rate
    }

    /// The rate as of the last update.
    pub fn rate(&self) -> SVector<f64, N> {
        self.rate
    }
}

/// Eigenvalues (ascending) of a symmetric 2 × 2 matrix, in closed form.
pub fn sym2_eigenvalues(a: &Matrix2<f64>) -> (f64, f64) {
    let m = 0.5 * (a[(0, 0)] + a[(1, 1)]);
    let d = 0.5 * (a[(0, 0)] - a[(1, 1)]);
    let r = (d * d + a[(0, 1)] * a[(1, 0)]).max(0.0).sqrt();
    (m - r, m + r)
}

/// Smallest and largest singular values of an F × 2 matrix.
pub fn singular_values_2<const F: usize>(j: &SMatrix<f64, F, 2>) -> (f64, f64) {
    let (lo, hi) = sym2_eigenvalues(&(j.transpose() * j));
    (lo.max(0.0).sqrt(), hi.max(0.0).sqrt())
}

/// The damped least-squares inverse J# = (Jᵀ J + ς² I)⁻¹ Jᵀ (Assumption 1)
/// with `damping_sq` = ς². With ς = 0 and J of full column rank it is the
/// Moore–Penrose pseudo-inverse (the inverse when J is square). Returns
/// `None` when Jᵀ J + ς² I is singular.
pub fn damped_pinv<const F: usize>(
    j: &SMatrix<f64, F, 2>,
    damping_sq: f64,
) -> Option<SMatrix<f64, 2, F>> {
    let jt = j.transpose();
    let a = jt * j + Matrix2::identity() * damping_sq;
    let det = a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)];
    // Relative test: a determinant that is round-off next to the matrix's scale.
    let scale = a.norm_squared().max(f64::MIN_POSITIVE);
    if det.abs() <= 1e-24 * scale || !det.is_finite() {
        return None;
    }
    let inv = Matrix2::new(a[(1, 1)], -a[(0, 1)], -a[(1, 0)], a[(0, 0)]) / det;
    Some(inv * jt)
}

/// The pseudo-inverse law (2) uses: plain where σ_min(J) ≥ σ_0, damped with
/// the variable factor ς_v² = ς² (1 − (σ_min/σ_0)²) below it, so the inverse
/// stays finite at a singularity and is exact away from it.
pub fn variable_damped_pinv<const F: usize>(
    j: &SMatrix<f64, F, 2>,
    damping: f64,
    sigma0: f64,
) -> Option<SMatrix<f64, 2, F>> {
    let (smin, _) = singular_values_2(j);
    let ratio = (smin / sigma0).min(1.0);
    damped_pinv(j, damping * damping * (1.0 - ratio * ratio))
}

/// Solves A x = b for a symmetric positive definite A of which only the
/// leading `n` × `n` block is read (past it A is taken as the identity, so
/// x = b there), by Cholesky factorisation row by row with the diagonal's
/// reciprocals kept: n square roots and n divisions where a general solver
/// divides at every entry. `None` when the block is not positive definite.
pub fn spd_solve<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
    n: usize,
) -> Option<SVector<f64, N>> {
    let n = n.min(N);
    let mut l = [[0.0f64; N]; N];
    let mut inv = [0.0f64; N];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[(i, j)];
            for (x, y) in l[i][..j].iter().zip(&l[j][..j]) {
                s -= x * y;
            }
            if i == j {
                if s.is_nan() || s <= 0.0 {
                    return None;
                }
                l[i][i] = s.sqrt();
                inv[i] = 1.0 / l[i][i];
            } else {
                l[i][j] = s * inv[j];
            }
        }
    }
    let mut x = *b;
    for i in 0..n {
        let mut s = x[i];
        for (lk, xk) in l[i][..i].iter().zip(x.iter()) {
            s -= lk * xk;
        }
        x[i] = s * inv[i];
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..n {
            s -= l[k][i] * x[k];
        }
        x[i] = s * inv[i];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4x2;

    proptest::proptest! {
        /// Against nalgebra's Cholesky on random SPD blocks A = B Bᵀ + I/10
        /// padded with the identity, and a block that is not definite.
        #[test]
        fn spd_solve_is_nalgebras_cholesky(
            entries in proptest::collection::vec(-2.0f64..2.0, 49),
            rhs in proptest::collection::vec(-5.0f64..5.0, 7),
            n in 1usize..=7,
        ) {
            let b = nalgebra::SMatrix::<f64, 7, 7>::from_fn(|i, j| {
                if i < n && j < n { entries[7 * i + j] } else { 0.0 }
            });
            let mut a = b * b.transpose() + nalgebra::SMatrix::<f64, 7, 7>::identity() * 0.1;
            for i in n..7 {
                a[(i, i)] = 1.0;
            }
            let r = SVector::<f64, 7>::from_column_slice(&rhs);
            let ours = spd_solve(&a, &r, n).unwrap();
            let theirs = a.cholesky().unwrap().solve(&r);
            proptest::prop_assert!((ours - theirs).norm() <= 1e-9 * (1.0 + theirs.norm()));
            a[(0, 0)] = -1.0;
            proptest::prop_assert!(spd_solve(&a, &r, n).is_none());
        }
    }

    #[test]
    fn sym2_eigenvalues_match_nalgebra() {
        let a = Matrix2::new(3.0, 1.2, 1.2, -0.5);
        let (lo, hi) = sym2_eigenvalues(&a);
        let e = a.symmetric_eigen().eigenvalues;
        let (elo, ehi) = (e.min(), e.max());
        assert!((lo - elo).abs() < 1e-12 && (hi - ehi).abs() < 1e-12);
    }

    #[test]
    fn undamped_pinv_is_moore_penrose() {
        let j = Matrix4x2::new(1.0, 2.0, 0.5, -1.0, 3.0, 0.1, -2.0, 0.7);
        let p = damped_pinv(&j, 0.0).unwrap();
        let mp = j.pseudo_inverse(1e-14).unwrap();
        assert!((p - mp).norm() < 1e-12);
        let sq = Matrix2::new(1.0, 2.0, 3.0, 4.0);
        let inv = damped_pinv(&sq, 0.0).unwrap();
        assert!((inv * sq - Matrix2::identity()).norm() < 1e-12);
    }

    #[test]
    fn variable_damping_keeps_a_singular_inverse_finite() {
        let singular = Matrix2::new(0.0, 0.0, 800.0, 400.0);
        assert!(damped_pinv(&singular, 0.0).is_none());
        let p = variable_damped_pinv(&singular, 50.0, 10.0).unwrap();
        assert!(p.iter().all(|v| v.is_finite()));
        // Far from the singularity the damping vanishes.
        let regular = Matrix2::new(300.0, 10.0, -20.0, 250.0);
        let p = variable_damped_pinv(&regular, 50.0, 10.0).unwrap();
        assert!((p * regular - Matrix2::identity()).norm() < 1e-12);
    }
}

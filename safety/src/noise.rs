//! The measurement-noise floor of ‖ψ‖: what pixel noise alone puts into the
//! monitored state, estimated online from the features, so the monitor can
//! tell a converged noisy run from a departure.
//!
//! **Noise estimate.** For features sampled every dt, the second difference
//! Δ²ξ_k = ξ_k − 2ξ_{k−1} + ξ_{k−2} is ξ̈ dt² (≈ 10⁻⁴ px for this loop's
//! motions at dt = 1 ms) plus, for white extraction noise n of variance σ²
//! per coordinate, n_k − 2n_{k−1} + n_{k−2}, of variance 6σ². So
//! σ̂² = mean(‖Δ²ξ‖²) / (6 f), averaged over the last ~1000 steps.
//!
//! **Noise in ψ.** ξ̃̇ comes from the first-order filter
//! y_k = α y_{k−1} + (1 − α)(ξ_k − ξ_{k−1})/dt, α = τ/(τ + dt). Its response to
//! white n is y_k = c n_k + Σ_{j≥1} c (α^j − α^{j−1}) n_{k−j} with c = (1 − α)/dt,
//! so E[y²] = c² σ² (1 + (1 − α)²/(1 − α²)) = c² σ² · 2/(1 + α), and
//! E[n y] = c σ². With E_i = (ξ̃_i, ξ̃̇_i), M = 𝐁 P_o 𝐁, 𝐁 = diag(β, 1), the noise
//! part of ‖ψ‖² = Σ_i E_iᵀ M E_i has mean
//! ψ_n² = f σ² (β² P11 + 2 β P12 c + P22 c² · 2/(1 + α)).
//!
//! **Widened R1.** ‖ψ‖ is the norm induced by M, so ‖ψ_measured‖ ≤ ‖ψ_true‖ +
//! ‖ψ_noise‖ (triangle inequality). Theorem 2 bounds the true state by R1;
//! ‖ψ_noise‖ has RMS ψ_n, and the monitor takes R1 + 3 ψ_n as the bound a
//! converged run is held to (a Gaussian noise vector's norm exceeds three
//! times its RMS rarely). The theorem itself assumes exact features: this is
//! the bound that survives measuring them, not a new theorem. R2 is not
//! widened, so leaving the guarantee still faults at the theorem's R2.

use nalgebra::{Matrix2, SVector};

/// How many multiples of the noise RMS the widened R1 allows.
pub const NOISE_SIGMAS: f64 = 3.0;

/// Steps the noise estimate averages over.
const WINDOW: f64 = 1000.0;

/// The running estimate of the feature noise.
#[derive(Debug, Clone, Copy)]
pub struct NoiseFloor {
    f: usize,
    alpha: f64,
    dt: f64,
    /// ξ of steps k − 1 and k − 2, when consecutive.
    prev: Option<(u64, SVector<f64, 4>, Option<SVector<f64, 4>>)>,
    var: f64,
    n: f64,
}

impl NoiseFloor {
    /// For `f` features and the rate filter's α at step `dt`.
    pub fn new(f: usize, alpha: f64, dt: f64) -> Self {
        Self {
            f,
            alpha,
            dt,
            prev: None,
            var: 0.0,
            n: 0.0,
        }
    }

    /// Takes the valid features ξ of step `k`.
    pub fn update(&mut self, k: u64, xi: &SVector<f64, 4>) {
        let prev = match self.prev {
            Some((j, p1, p2)) if j + 1 == k => Some((p1, p2)),
            _ => None,
        };
        if let Some((p1, Some(p2))) = prev {
            let d2 = (xi - 2.0 * p1 + p2).rows(0, self.f).norm_squared() / (6.0 * self.f as f64);
            self.n = (self.n + 1.0).min(WINDOW);
            self.var += (d2 - self.var) / self.n;
        }
        self.prev = Some((k, *xi, prev.map(|(p1, _)| p1)));
    }

    /// σ̂, the noise of one feature coordinate (px).
    pub fn sigma(&self) -> f64 {
        self.var.max(0.0).sqrt()
    }

    /// ψ_n, the RMS that noise alone puts into ‖ψ‖, for P_o and β.
    pub fn psi_floor(&self, p_o: &Matrix2<f64>, beta: f64) -> f64 {
        let c = (1.0 - self.alpha) / self.dt;
        let k = beta * beta * p_o[(0, 0)]
            + 2.0 * beta * p_o[(0, 1)] * c
            + p_o[(1, 1)] * c * c * 2.0 / (1.0 + self.alpha);
        (self.f as f64 * self.var.max(0.0) * k.max(0.0)).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vservo_model::linalg::RateFilter;

    /// A smooth ramp plus seeded white noise of known σ.
    fn run(sigma: f64, steps: u64) -> (NoiseFloor, f64) {
        let (tau, dt) = (0.002, 0.001);
        let alpha = tau / (tau + dt);
        let mut nf = NoiseFloor::new(2, alpha, dt);
        let mut rate = RateFilter::new(tau, dt);
        let p_o = Matrix2::new(12.03, 5.01, 5.01, 4.76);
        let beta = 10.0;
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut gauss = || {
            // Box–Muller from two xorshift uniforms.
            let mut u = || {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 11) as f64 / (1u64 << 53) as f64
            };
            let (a, b) = (u().max(1e-300), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let mut psi2 = 0.0;
        for k in 0..steps {
            let t = k as f64 * dt;
            let n = SVector::<f64, 4>::new(sigma * gauss(), sigma * gauss(), 0.0, 0.0);
            let xi = SVector::<f64, 4>::new(3.0 * t, -t, 0.0, 0.0) + n;
            nf.update(k, &xi);
            let y = rate.update(&xi) - SVector::<f64, 4>::new(3.0, -1.0, 0.0, 0.0);
            if k > 100 {
                let m = Matrix2::new(
                    beta * beta * p_o[(0, 0)],
                    beta * p_o[(0, 1)],
                    beta * p_o[(1, 0)],
                    p_o[(1, 1)],
                );
                for i in 0..2 {
                    let e = nalgebra::Vector2::new(n[i], y[i]);
                    psi2 += e.dot(&(m * e));
                }
            }
        }
        let rms = (psi2 / (steps - 101) as f64).sqrt();
        let floor = nf.psi_floor(&p_o, beta);
        (nf, rms / floor)
    }

    #[test]
    fn the_estimated_sigma_and_floor_match_the_injected_noise() {
        let (nf, ratio) = run(0.04, 20_000);
        assert!((nf.sigma() / 0.04 - 1.0).abs() < 0.05, "σ̂ = {}", nf.sigma());
        // The derived floor is the RMS of the noise part of ‖ψ‖.
        assert!((ratio - 1.0).abs() < 0.05, "measured / derived = {ratio}");
        // A smooth signal has (almost) no floor.
        let (nf, _) = run(0.0, 2_000);
        assert!(nf.sigma() < 1e-9, "σ̂ = {}", nf.sigma());
    }
}

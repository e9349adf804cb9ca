//! The two-link planar arm: dynamics M q̈ + f(q, q̇) + g(q) = u (SPEC §2),
//! forward kinematics and the position Jacobian.

use nalgebra::{Matrix2, Vector2};

/// Physical parameters of one two-link arm (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmParams {
    /// Link lengths l1, l2 (metres).
    pub l: [f64; 2],
    /// Link masses m1, m2 (kilograms).
    pub m: [f64; 2],
    /// Distance of each link's centre of mass from its joint (metres).
    pub lc: [f64; 2],
    /// Link inertia about its centre of mass (kg·m²).
    pub inertia: [f64; 2],
    /// Viscous joint friction b_i (N·m·s/rad).
    pub friction: [f64; 2],
    /// Gravity along −y of the arm's plane (m/s²); 0 for a horizontal plane.
    pub gravity: f64,
}

impl ArmParams {
    /// Uniform rods: centre of mass at l/2, inertia m l²/12.
    pub fn uniform_rods(l: [f64; 2], m: [f64; 2], friction: [f64; 2], gravity: f64) -> Self {
        Self {
            l,
            m,
            lc: [l[0] / 2.0, l[1] / 2.0],
            inertia: [m[0] * l[0] * l[0] / 12.0, m[1] * l[1] * l[1] / 12.0],
            friction,
            gravity,
        }
    }

    /// The paper's arm: 0.4 m links, 2 kg uniform rods, no friction, no gravity.
    pub fn paper() -> Self {
        Self::uniform_rods([0.4, 0.4], [2.0, 2.0], [0.0, 0.0], 0.0)
    }

    /// The same arm with masses and lengths scaled (a controller's model that
    /// differs from the plant).
    pub fn scaled(&self, mass_scale: f64, length_scale: f64) -> Self {
        let l = [self.l[0] * length_scale, self.l[1] * length_scale];
        let m = [self.m[0] * mass_scale, self.m[1] * mass_scale];
        let s = mass_scale * length_scale * length_scale;
        Self {
            l,
            m,
            lc: [self.lc[0] * length_scale, self.lc[1] * length_scale],
            inertia: [self.inertia[0] * s, self.inertia[1] * s],
            friction: self.friction,
            gravity: self.gravity,
        }
    }

    /// Inertia matrix M(q).
    pub fn mass_matrix(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        let [l1, _] = self.l;
        let [m1, m2] = self.m;
        let [lc1, lc2] = self.lc;
        let [i1, i2] = self.inertia;
        let c2 = q[1].cos();
        let m11 = m1 * lc1 * lc1 + i1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + i2;
        let m12 = m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2;
        let m22 = m2 * lc2 * lc2 + i2;
        Matrix2::new(m11, m12, m12, m22)
    }

    /// Time derivative of M along (q, q̇).
    pub fn mass_matrix_dot(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Matrix2<f64> {
        let h = -self.m[1] * self.l[0] * self.lc[1] * q[1].sin() * qd[1];
        Matrix2::new(2.0 * h, h, h, 0.0)
    }

    /// Coriolis and centrifugal torques f(q, q̇), without friction.
    pub fn coriolis(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Vector2<f64> {
        let h = self.m[1] * self.l[0] * self.lc[1] * q[1].sin();
        Vector2::new(
            -h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
            h * qd[0] * qd[0],
        )
    }

    /// The Christoffel-form Coriolis matrix C(q, q̇), with C q̇ = coriolis(q, q̇)
    /// and Ṁ − 2C skew-symmetric.
    pub fn coriolis_matrix(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Matrix2<f64> {
        let h = self.m[1] * self.l[0] * self.lc[1] * q[1].sin();
        Matrix2::new(-h * qd[1], -h * (qd[0] + qd[1]), h * qd[0], 0.0)
    }

    /// Viscous friction torques b_i q̇_i.
    pub fn friction_torque(&self, qd: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(self.friction[0] * qd[0], self.friction[1] * qd[1])
    }

    /// Gravity torques g(q), gravity acting along −y of the plane.
    pub fn gravity_torque(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let g = self.gravity;
        let c1 = q[0].cos();
        let c12 = (q[0] + q[1]).cos();
        let [m1, m2] = self.m;
        let [lc1, lc2] = self.lc;
        let g2 = m2 * lc2 * g * c12;
        Vector2::new((m1 * lc1 + m2 * self.l[0]) * g * c1 + g2, g2)
    }

    /// Everything but the inertial term: f(q, q̇) + friction + g(q) (the f̂1 of
    /// the control laws).
    pub fn bias_torque(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Vector2<f64> {
        self.coriolis(q, qd) + self.friction_torque(qd) + self.gravity_torque(q)
    }

    /// Joint accelerations q̈ = M⁻¹ (u − f − g).
    pub fn forward_dynamics(
        &self,
        q: &Vector2<f64>,
        qd: &Vector2<f64>,
        u: &Vector2<f64>,
    ) -> Vector2<f64> {
        let m = self.mass_matrix(q);
        let rhs = u - self.bias_torque(q, qd);
        // M is 2×2 SPD: Cramer's rule is exact enough and allocation-free.
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        Vector2::new(
            (m[(1, 1)] * rhs[0] - m[(0, 1)] * rhs[1]) / det,
            (m[(0, 0)] * rhs[1] - m[(1, 0)] * rhs[0]) / det,
        )
    }

    /// Kinetic plus potential energy (joules); the potential is zero without gravity.
    pub fn energy(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> f64 {
        let kinetic = 0.5 * qd.dot(&(self.mass_matrix(q) * qd));
        let [m1, m2] = self.m;
        let [lc1, lc2] = self.lc;
        let y1 = lc1 * q[0].sin();
        let y2 = self.l[0] * q[0].sin() + lc2 * (q[0] + q[1]).sin();
        kinetic + self.gravity * (m1 * y1 + m2 * y2)
    }

    /// Tip position p(q) in the arm's plane (metres).
    pub fn tip(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let [l1, l2] = self.l;
        let q12 = q[0] + q[1];
        Vector2::new(
            l1 * q[0].cos() + l2 * q12.cos(),
            l1 * q[0].sin() + l2 * q12.sin(),
        )
    }

    /// Position Jacobian J_p(q) = ∂p/∂q.
    pub fn jacobian(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        let [l1, l2] = self.l;
        let q12 = q[0] + q[1];
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = q12.sin_cos();
        Matrix2::new(-l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12)
    }

    /// Time derivative J̇_p(q, q̇).
    pub fn jacobian_dot(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Matrix2<f64> {
        let [l1, l2] = self.l;
        let q12 = q[0] + q[1];
        let w12 = qd[0] + qd[1];
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = q12.sin_cos();
        Matrix2::new(
            -l1 * c1 * qd[0] - l2 * c12 * w12,
            -l2 * c12 * w12,
            -l1 * s1 * qd[0] - l2 * s12 * w12,
            -l2 * s12 * w12,
        )
    }
}

/// State of a two-link arm: joint angles (rad) and rates (rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmState {
    /// Joint angles q (rad).
    pub q: Vector2<f64>,
    /// Joint rates q̇ (rad/s).
    pub qd: Vector2<f64>,
}

/// One classical RK4 step of the arm over `dt` with the torque `u` held
/// constant over the step.
pub fn rk4_step(arm: &ArmParams, s: &ArmState, u: &Vector2<f64>, dt: f64) -> ArmState {
    let f = |q: &Vector2<f64>, qd: &Vector2<f64>| (*qd, arm.forward_dynamics(q, qd, u));
    let (k1q, k1v) = f(&s.q, &s.qd);
    let (k2q, k2v) = f(&(s.q + 0.5 * dt * k1q), &(s.qd + 0.5 * dt * k1v));
    let (k3q, k3v) = f(&(s.q + 0.5 * dt * k2q), &(s.qd + 0.5 * dt * k2v));
    let (k4q, k4v) = f(&(s.q + dt * k3q), &(s.qd + dt * k3v));
    ArmState {
        q: s.q + dt / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q),
        qd: s.qd + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn qs() -> Vec<(Vector2<f64>, Vector2<f64>)> {
        let mut out = Vec::new();
        for i in 0..7 {
            let a = i as f64 * 0.9 - 2.5;
            out.push((
                Vector2::new(a, 0.7 * a + 0.3),
                Vector2::new(0.5 - 0.3 * a, 1.1 * a),
            ));
        }
        out
    }

    #[test]
    fn mass_matrix_is_spd() {
        let arm = ArmParams::paper();
        for (q, _) in qs() {
            let m = arm.mass_matrix(&q);
            assert_eq!(m[(0, 1)], m[(1, 0)]);
            assert!(
                m[(0, 0)] > 0.0 && m.determinant() > 0.0,
                "M not SPD at {q:?}"
            );
        }
    }

    #[test]
    fn mdot_minus_2c_is_skew() {
        let arm = ArmParams::paper();
        for (q, qd) in qs() {
            let n = arm.mass_matrix_dot(&q, &qd) - 2.0 * arm.coriolis_matrix(&q, &qd);
            assert!((n + n.transpose()).norm() < 1e-12, "not skew: {n}");
            let cq = arm.coriolis_matrix(&q, &qd) * qd;
            assert!((cq - arm.coriolis(&q, &qd)).norm() < 1e-12);
        }
    }

    #[test]
    fn mass_matrix_dot_matches_finite_differences() {
        let arm = ArmParams::paper();
        let h = 1e-6;
        for (q, qd) in qs() {
            let fd = (arm.mass_matrix(&(q + h * qd)) - arm.mass_matrix(&(q - h * qd))) / (2.0 * h);
            assert!((fd - arm.mass_matrix_dot(&q, &qd)).norm() < 1e-8);
        }
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let arm = ArmParams::paper();
        let h = 1e-6;
        for (q, qd) in qs() {
            let j = arm.jacobian(&q);
            for c in 0..2 {
                let mut e = Vector2::zeros();
                e[c] = h;
                let fd = (arm.tip(&(q + e)) - arm.tip(&(q - e))) / (2.0 * h);
                assert!((fd - j.column(c)).norm() < 1e-9);
            }
            let fd = (arm.jacobian(&(q + h * qd)) - arm.jacobian(&(q - h * qd))) / (2.0 * h);
            assert!((fd - arm.jacobian_dot(&q, &qd)).norm() < 1e-8);
        }
    }

    #[test]
    fn energy_is_conserved_without_torque_or_friction() {
        // With gravity the arm swings much faster, so RK4's truncation error
        // over the same 2 s is larger; the 1e-9 applies to the default
        // horizontal planes.
        for (gravity, tol) in [(0.0, 1e-9), (9.81, 1e-6)] {
            let arm = ArmParams::uniform_rods([0.4, 0.4], [2.0, 2.0], [0.0, 0.0], gravity);
            let mut s = ArmState {
                q: Vector2::new(0.3, -1.2),
                qd: Vector2::new(2.0, -3.0),
            };
            let e0 = arm.energy(&s.q, &s.qd);
            let u = Vector2::zeros();
            for _ in 0..2000 {
                s = rk4_step(&arm, &s, &u, 1e-3);
            }
            let drift = ((arm.energy(&s.q, &s.qd) - e0) / e0).abs();
            assert!(
                drift < tol,
                "relative energy drift {drift:e} with g = {gravity}"
            );
        }
    }

    #[test]
    fn gravity_is_the_gradient_of_potential_energy() {
        let arm = ArmParams::uniform_rods([0.4, 0.4], [2.0, 2.0], [0.0, 0.0], 9.81);
        let h = 1e-6;
        let z = Vector2::zeros();
        for (q, _) in qs() {
            for c in 0..2 {
                let mut e = Vector2::zeros();
                e[c] = h;
                let fd = (arm.energy(&(q + e), &z) - arm.energy(&(q - e), &z)) / (2.0 * h);
                assert!((fd - arm.gravity_torque(&q)[c]).abs() < 1e-7);
            }
        }
    }
}

//! A small linear arm for the laws' unit tests: two joints, two features,
//! J_R, M̂ and f̂1 fixed, so a law's algebra can be checked by hand.

use nalgebra::{Matrix2, Vector2, Vector6};

use crate::law::{ArmStep, Feats, Gains, Image, Joints, TaskTerms};

/// J_R, J_T Π̇, M̂ and f̂1 constant; q = 0, q̇ as given.
#[derive(Debug, Clone, Copy)]
pub struct TestArm {
    q: Joints,
    qd: Joints,
    image: Option<Image>,
}

const JR: [[f64; 2]; 2] = [[2.0, 1.0], [0.5, 3.0]];

impl TestArm {
    /// At rest, seeing the feature error `err`.
    pub fn new(err: Feats) -> Self {
        Self {
            q: Joints::zeros(),
            qd: Joints::zeros(),
            image: Some(Image {
                err,
                xi_dot: Feats::zeros(),
            }),
        }
    }

    /// The same arm moving at q̇.
    pub fn moving(&self, qd: Joints) -> Self {
        Self { qd, ..*self }
    }

    /// The same arm before any feature was seen.
    pub fn blind(&self) -> Self {
        Self {
            image: None,
            ..*self
        }
    }

    fn jr() -> Matrix2<f64> {
        Matrix2::new(JR[0][0], JR[0][1], JR[1][0], JR[1][1])
    }

    fn head(b: &Feats) -> Vector2<f64> {
        Vector2::new(b[0], b[1])
    }

    fn pad(v: Vector2<f64>) -> Joints {
        let mut j = Joints::zeros();
        j[0] = v[0];
        j[1] = v[1];
        j
    }
}

impl ArmStep for TestArm {
    fn q(&self) -> &Joints {
        &self.q
    }
    fn qd(&self) -> &Joints {
        &self.qd
    }
    fn gains(&self) -> Gains {
        Gains::from_kappa(10.0, 4.0, 3.0)
    }
    fn image(&self) -> Option<&Image> {
        self.image.as_ref()
    }
    fn solve(&self, b: &Feats, damping: f64) -> Option<Joints> {
        let j = Self::jr();
        let a = j.transpose() * j + Matrix2::identity() * damping * damping;
        Some(Self::pad(a.try_inverse()? * j.transpose() * Self::head(b)))
    }
    fn solve_variable(&self, b: &Feats, damping: f64, _sigma0: f64) -> Option<Joints> {
        self.solve(b, damping)
    }
    fn jt_pi_dot(&self) -> Feats {
        let mut f = Feats::zeros();
        f[0] = 1.5;
        f[1] = -0.5;
        f
    }
    fn jt_pi_ddot(&self) -> Feats {
        Feats::zeros()
    }
    fn jdot_terms(&self) -> [Feats; 2] {
        [Feats::zeros(); 2]
    }
    fn jr_transpose_times(&self, b: &Feats) -> Joints {
        Self::pad(Self::jr().transpose() * Self::head(b))
    }
    fn computed_torque(&self, acc: &Joints) -> Joints {
        let m = Matrix2::new(2.0, 0.3, 0.3, 3.0);
        let bias = Vector2::new(0.7, -0.2) + Vector2::new(self.qd[0], self.qd[1]) * 0.1;
        Self::pad(bias + m * Vector2::new(acc[0], acc[1]))
    }
    fn gravity(&self) -> Joints {
        Self::pad(Vector2::new(0.7, -0.2))
    }
    fn task(&self) -> Option<TaskTerms> {
        None
    }
    fn task_solve(&self, _t: &TaskTerms, _a: &Vector6<f64>, _damping: f64) -> Option<Joints> {
        None
    }
}

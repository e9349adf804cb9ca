//! What the stability certificate needs of an arm and its target, for
//! every arm (SPEC §4, §9): the nominal trajectory — the SLAVE holding the
//! desired view of the moving target — and the image Jacobian
//! J = [J_R J_T] at any joints q and target coordinates Π. The two-link
//! arm's Π is the segment's two endpoints in the plane (4 coordinates), a
//! serial arm's the N_p points in space (3 N_p). [`Scenario::nominal_view`]
//! is the one place that tells the arms apart; the certificate sees only
//! [`NominalView`].

use nalgebra::{DMatrix, DVector, Matrix4, SMatrix, SVector, Vector2, Vector3};

use crate::eye_in_hand::PinholeCamera;
use crate::linalg::singular_values_2;
use crate::serial::{JointVector, SerialArm};
use crate::{
    FeatureSet, ImageJacobian, ImageModel, MasterTrajectory, Scenario, Target, TargetPoints,
};

/// The nominal motion at one sample: q, Π and Π̈.
#[derive(Debug, Clone, PartialEq)]
pub struct NominalPose {
    /// The SLAVE's joints (rad, m for a prismatic joint).
    pub q: DVector<f64>,
    /// The target's coordinates Π (m).
    pub pi: DVector<f64>,
    /// Π̈ (m/s²).
    pub pi_ddot: DVector<f64>,
    /// ‖Π̈‖ (m/s²), as the arm's online monitor computes it.
    pub accel: f64,
}

/// An arm and its target along the nominal trajectory, as the certificate
/// sees them.
pub trait NominalView {
    /// The arm's joints n.
    fn joints(&self) -> usize;
    /// The features f.
    fn features(&self) -> usize;
    /// The feature set, for the report.
    fn feature_set(&self) -> FeatureSet;
    /// The nominal pose at sample `k` (t = k dt, k = 0 ..= steps), or the
    /// time at which the arm cannot hold the desired view. Samples are
    /// asked for in order (a serial arm's inverse kinematics is seeded by
    /// the last).
    fn pose(&mut self, k: u64) -> Result<NominalPose, f64>;
    /// J = [J_R J_T] at (q, Π): f × (n + dim Π).
    fn jacobian(&self, q: &[f64], pi: &[f64]) -> DMatrix<f64>;
    /// The quantities whose extremes the certificate takes, at `p`: by
    /// default from J ([`terms_from_jacobian`]). An arm whose online
    /// monitor evaluates them in a closed form of its own gives that one,
    /// so that a run at a nominal pose meets the certified extremes to the
    /// bit (the monitor widens them only past what it observes).
    fn terms(&self, p: &NominalPose) -> AtPose {
        terms_from_jacobian(self, p)
    }
    /// ξ̃(0) = ξ_d − ξ(0) at the start, the arm and the target at rest,
    /// where the certificate reports ‖ψ(0)‖ from it.
    fn initial_error(&self) -> Option<DVector<f64>> {
        None
    }
}

/// The quantities whose extremes the certificate takes, at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtPose {
    /// σ_min(J_R) (px/rad).
    pub sigma_r: f64,
    /// σ_min(J), its smallest of min(f, n + 4) values.
    pub sigma: f64,
    /// σ_max(J_T) (px/m).
    pub sigma_t: f64,
    /// ‖Π̈‖ (m/s²).
    pub accel: f64,
    /// sqrt(Σ_i ‖N_i‖²), N_i = ∂j_i/∂(q, Π).
    pub nu: f64,
}

/// [`AtPose`] at the SLAVE joints `q` and target points `pi` with target
/// acceleration `pi_ddot`. Fixed-size linear algebra only, so the online
/// monitor evaluates it every step without allocating; the certificate
/// folds it along the nominal trajectory.
pub fn at_pose<const F: usize>(
    model: &ImageModel,
    q: &Vector2<f64>,
    pi: &TargetPoints,
    pi_ddot: &TargetPoints,
) -> AtPose {
    const H: f64 = 1e-6;
    let j: ImageJacobian<F> = model.jacobian(q, pi);
    let (sigma_r, _) = singular_values_2(&j.jr);
    let full = j.full();
    // The f ≤ 4 eigenvalues of J Jᵀ, padded into a 4 × 4 with a value above
    // them all, so one fixed-size symmetric eigensolver serves both sets.
    let jjt = full * full.transpose();
    let pad = jjt.trace() + 1.0;
    let mut m4 = Matrix4::<f64>::identity() * pad;
    m4.fixed_view_mut::<F, F>(0, 0).copy_from(&jjt);
    let sigma = m4.symmetric_eigenvalues().min().max(0.0).sqrt();
    let jtj = j.jt.transpose() * j.jt;
    let sigma_t = jtj.symmetric_eigenvalues().max().max(0.0).sqrt();
    // ν: N_i = ∂j_i/∂(q, Π) by central differences of the analytic J.
    let mut n_cols: [SMatrix<f64, F, 6>; 6] = [SMatrix::zeros(); 6];
    for (c, col) in n_cols.iter_mut().enumerate() {
        let mut dq = Vector2::zeros();
        let mut dp = TargetPoints::zeros();
        if c < 2 {
            dq[c] = H;
        } else {
            dp[c - 2] = H;
        }
        let jp: ImageJacobian<F> = model.jacobian(&(q + dq), &(pi + dp));
        let jm: ImageJacobian<F> = model.jacobian(&(q - dq), &(pi - dp));
        *col = (jp.full() - jm.full()) / (2.0 * H);
    }
    let mut sum = 0.0;
    for i in 0..F {
        // N_i[r][c] = ∂J[i][r]/∂x_c.
        let mut ni = nalgebra::Matrix6::<f64>::zeros();
        for (c, col) in n_cols.iter().enumerate() {
            for r in 0..6 {
                ni[(r, c)] = col[(i, r)];
            }
        }
        // ‖N_i‖² is the largest eigenvalue of N_iᵀ N_i: a symmetric
        // eigensolve costs about half the SVD it replaces.
        let norm_sq = (ni.transpose() * ni).symmetric_eigenvalues().max().max(0.0);
        sum += norm_sq;
    }
    AtPose {
        sigma_r,
        sigma,
        sigma_t,
        accel: pi_ddot.norm(),
        nu: sum.sqrt(),
    }
}

fn smallest(m: &DMatrix<f64>) -> f64 {
    m.singular_values().min()
}

fn largest(m: &DMatrix<f64>) -> f64 {
    m.singular_values().max()
}

/// [`AtPose`] of any arm at one nominal pose, from its J = [J_R J_T] by
/// singular values (off the hot path).
pub fn terms_from_jacobian(view: &(impl NominalView + ?Sized), p: &NominalPose) -> AtPose {
    const H: f64 = 1e-6;
    let (n, m) = (p.q.len(), p.pi.len());
    let j = view.jacobian(p.q.as_slice(), p.pi.as_slice());
    let f = j.nrows();
    let jr = j.columns(0, n).into_owned();
    let jt = j.columns(n, m).into_owned();
    // N_i = ∂j_i/∂(q, Π) by central differences of the analytic J: the
    // column c of every N_i comes from one pair of evaluations.
    let dim = n + m;
    let mut d = Vec::with_capacity(dim);
    for c in 0..dim {
        let (mut qp, mut qm) = (p.q.clone(), p.q.clone());
        let (mut pp, mut pm) = (p.pi.clone(), p.pi.clone());
        if c < n {
            qp[c] += H;
            qm[c] -= H;
        } else {
            pp[c - n] += H;
            pm[c - n] -= H;
        }
        let plus = view.jacobian(qp.as_slice(), pp.as_slice());
        let minus = view.jacobian(qm.as_slice(), pm.as_slice());
        d.push((plus - minus) / (2.0 * H));
    }
    let mut sum = 0.0;
    for i in 0..f {
        let ni = DMatrix::from_fn(dim, dim, |r, c| d[c][(i, r)]);
        sum += largest(&ni).powi(2);
    }
    AtPose {
        sigma_r: smallest(&jr),
        sigma: smallest(&j),
        sigma_t: largest(&jt),
        accel: p.accel,
        nu: sum.sqrt(),
    }
}

/// The two-link arm under the MASTER's segment: the nominal SLAVE pose is
/// the MASTER's.
struct PlanarNominal {
    model: ImageModel,
    trajectory: MasterTrajectory,
    target: Target,
    set: FeatureSet,
    dt: f64,
}

impl NominalView for PlanarNominal {
    fn joints(&self) -> usize {
        2
    }

    fn features(&self) -> usize {
        self.set.len()
    }

    fn feature_set(&self) -> FeatureSet {
        self.set
    }

    fn pose(&mut self, k: u64) -> Result<NominalPose, f64> {
        let m = self.trajectory.at(k as f64 * self.dt);
        let tm = self.target.motion(&m);
        Ok(NominalPose {
            q: DVector::from_column_slice(m.q.as_slice()),
            pi: DVector::from_column_slice(tm.pi.as_slice()),
            pi_ddot: DVector::from_column_slice(tm.pi_ddot.as_slice()),
            accel: tm.pi_ddot.norm(),
        })
    }

    fn jacobian(&self, q: &[f64], pi: &[f64]) -> DMatrix<f64> {
        let (q, pi) = (
            Vector2::from_column_slice(q),
            SVector::from_column_slice(pi),
        );
        match self.set {
            FeatureSet::Points => {
                let j: ImageJacobian<4> = self.model.jacobian(&q, &pi);
                DMatrix::from_column_slice(4, 6, j.full().as_slice())
            }
            FeatureSet::Centroid => {
                let j: ImageJacobian<2> = self.model.jacobian(&q, &pi);
                DMatrix::from_column_slice(2, 6, j.full().as_slice())
            }
        }
    }

    fn terms(&self, p: &NominalPose) -> AtPose {
        let q = Vector2::from_column_slice(p.q.as_slice());
        let (pi, pdd) = (
            TargetPoints::from_column_slice(p.pi.as_slice()),
            TargetPoints::from_column_slice(p.pi_ddot.as_slice()),
        );
        match self.set {
            FeatureSet::Points => at_pose::<4>(&self.model, &q, &pi, &pdd),
            FeatureSet::Centroid => at_pose::<2>(&self.model, &q, &pi, &pdd),
        }
    }
}

/// A serial arm with its camera on the flange, servoing on N_p points:
/// the nominal joints hold the camera at its desired pose relative to the
/// moving target, by inverse kinematics at every sample.
struct SerialNominal<'a> {
    sc: &'a Scenario,
    arm: SerialArm,
    camera: PinholeCamera,
    /// The last sample's joints, the next inverse kinematics' seed.
    q: JointVector,
}

fn points(pi: &[f64]) -> Vec<Vector3<f64>> {
    pi.chunks_exact(3).map(Vector3::from_column_slice).collect()
}

fn stacked(p: &[Vector3<f64>]) -> DVector<f64> {
    DVector::from_iterator(3 * p.len(), p.iter().flat_map(|v| v.iter().copied()))
}

impl NominalView for SerialNominal<'_> {
    fn joints(&self) -> usize {
        self.arm.n()
    }

    fn features(&self) -> usize {
        2 * self.sc.target.points.len()
    }

    fn feature_set(&self) -> FeatureSet {
        FeatureSet::Points
    }

    fn pose(&mut self, k: u64) -> Result<NominalPose, f64> {
        let t = k as f64 * self.sc.dt();
        self.q = self.sc.nominal_q(t, &self.q).ok_or(t)?;
        let m = self.sc.target_motion_at(t);
        Ok(NominalPose {
            q: DVector::from_column_slice(&self.q.as_slice()[..self.arm.n()]),
            pi: stacked(&m.p[..m.count]),
            pi_ddot: stacked(&m.pdd[..m.count]),
            accel: m.pdd[..m.count]
                .iter()
                .map(|a| a.norm_squared())
                .sum::<f64>()
                .sqrt(),
        })
    }

    fn jacobian(&self, q: &[f64], pi: &[f64]) -> DMatrix<f64> {
        let n = self.arm.n();
        let mut qv = JointVector::zeros();
        qv.as_mut_slice()[..n].copy_from_slice(q);
        let pts = points(pi);
        let np = pts.len();
        let v = self.camera.view(&self.arm, &qv, &pts);
        let mut j = DMatrix::zeros(2 * np, n + 3 * np);
        for r in 0..2 * np {
            for c in 0..n {
                j[(r, c)] = v.j_r[(r, c)];
            }
            let p = r / 2;
            for c in 0..3 {
                j[(r, n + 3 * p + c)] = v.j_t[p][(r % 2, c)];
            }
        }
        j
    }

    fn initial_error(&self) -> Option<DVector<f64>> {
        let m = self.sc.target_motion_at(0.0);
        let v = self
            .camera
            .view(&self.arm, &self.sc.serial_q0(), &m.p[..m.count]);
        let (want, _) = self.sc.desired_view();
        Some(DVector::from_fn(want.len(), |i, _| want[i] - v.features[i]))
    }
}

impl Scenario {
    /// The scenario's arm and target along the nominal trajectory.
    pub fn nominal_view(&self) -> Box<dyn NominalView + '_> {
        match self.serial_arm() {
            Some(arm) => Box::new(SerialNominal {
                sc: self,
                camera: self.eye_camera(),
                q: self.serial_q0(),
                arm,
            }),
            None => Box::new(PlanarNominal {
                model: ImageModel {
                    arm: self.arm(),
                    camera: self.camera(),
                },
                trajectory: self.master_trajectory(),
                target: self.target(),
                set: self.feature_set(),
                dt: self.dt(),
            }),
        }
    }
}

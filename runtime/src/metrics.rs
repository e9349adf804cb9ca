//! Run metrics shared by the in-process and the four-process loop: tip and
//! feature errors at every step, saturations, held torques.

use nalgebra::{SVector, Vector2};
use vservo_model::serial::MAX_JOINTS;
use vservo_model::serial_scenario::JointLimits;
use vservo_shm_types::{Features, GroundTruth, Torque, head};

/// Running statistics of one error signal.
#[derive(Debug, Clone, Copy, Default)]
pub struct ErrorStats {
    /// Largest value.
    pub max: f64,
    sum_sq: f64,
    n: u64,
    /// Last value.
    pub last: f64,
}

impl ErrorStats {
    /// Adds one sample.
    pub fn add(&mut self, v: f64) {
        self.max = self.max.max(v);
        self.sum_sq += v * v;
        self.n += 1;
        self.last = v;
    }

    /// Root mean square.
    pub fn rms(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            (self.sum_sq / self.n as f64).sqrt()
        }
    }
}

/// Everything measured along a run.
#[derive(Debug, Clone)]
pub struct Metrics {
    /// Time after which the tip error counts as steady (s).
    pub steady_from: f64,
    /// Tip error over the whole run (m).
    pub tip: ErrorStats,
    /// Tip error for t ≥ `steady_from` (m).
    pub tip_steady: ErrorStats,
    /// Tip error for t < `steady_from` (m).
    pub tip_transient: ErrorStats,
    /// Feature error ‖ξ_d − ξ‖ over valid features (px).
    pub feature: ErrorStats,
    /// Steps whose torque was clipped.
    pub saturations: u64,
    /// Steps whose torque was the previous one repeated (unusable inputs).
    pub held_torques: u64,
    /// Steps with invalid features.
    pub invalid_features: u64,
    /// Samples recorded.
    pub samples: u64,
    /// Frames dropped at the camera → vision boundary.
    pub frames_dropped: u64,
    /// Non-finite torques the plant rejected (it held the previous one).
    pub rejected_torques: u64,
    /// Longest run of consecutive steps without valid features.
    pub longest_gap_steps: u64,
    gap: u64,
    dt: f64,
    xi_d: SVector<f64, 4>,
    f: usize,
    set_centroid: bool,
    /// A serial arm's ξ_d (u, v per point), when the run is of one.
    serial_xi_d: Option<[f64; vservo_shm_types::MAX_FEATURES]>,
    /// A serial arm's joint limits and each joint's smallest margin to them
    /// so far.
    pub limits: Option<(JointLimits, JointMargins)>,
    /// Per joint: steps on a position stop, steps at the torque limit.
    pub joint_counts: Option<JointCounts>,
    /// A redundant arm's self-motion so far.
    pub self_motion: Option<SelfMotion>,
}

/// The self-motion of an arm with more joints than its camera's pose has
/// degrees of freedom: the part N q̇ of the joint rates that leaves the
/// camera still (N the projector onto the null space of the camera's
/// geometric Jacobian), and its integral, the posture drift.
#[derive(Debug, Clone)]
pub struct SelfMotion {
    arm: vservo_model::serial::SerialArm,
    hand_eye: nalgebra::Isometry3<f64>,
    drift: vservo_model::serial::JointVector,
    /// Largest ‖N q̇‖ (rad/s).
    pub largest_rate: f64,
    /// Largest ‖∫ N q̇ dt‖ (rad).
    pub largest_drift: f64,
}

impl SelfMotion {
    /// Watches `arm`'s self-motion with the camera at `hand_eye`.
    pub fn new(arm: vservo_model::serial::SerialArm, hand_eye: nalgebra::Isometry3<f64>) -> Self {
        Self {
            arm,
            hand_eye,
            drift: Default::default(),
            largest_rate: 0.0,
            largest_drift: 0.0,
        }
    }

    /// Takes one step's joint positions and rates.
    fn record(&mut self, q: &[f64], qd: &[f64], dt: f64) {
        use vservo_model::serial::JointVector;
        let n = self.arm.n();
        let (mut qv, mut qdv) = (JointVector::zeros(), JointVector::zeros());
        qv.as_mut_slice()[..n].copy_from_slice(&q[..n]);
        qdv.as_mut_slice()[..n].copy_from_slice(&qd[..n]);
        let j = self.arm.jacobian(&qv, &self.hand_eye);
        let Some(c) = (j * j.transpose()).cholesky() else {
            return;
        };
        let null = qdv - j.transpose() * c.solve(&(j * qdv));
        self.drift += null * dt;
        self.largest_rate = self.largest_rate.max(null.norm());
        self.largest_drift = self.largest_drift.max(self.drift.norm());
    }

    /// ‖∫ N q̇ dt‖ at the last step (rad).
    pub fn final_drift(&self) -> f64 {
        self.drift.norm()
    }
}

/// A count per joint, written as a list of n.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerJoint {
    /// Joints.
    pub n: usize,
    /// The counts.
    pub counts: [u64; MAX_JOINTS],
}

impl serde::Serialize for PerJoint {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(&self.counts[..self.n])
    }
}

/// Per-joint step counts of a serial arm's run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointCounts {
    /// Joints.
    pub n: usize,
    /// Steps a joint spent on a position stop (margin ≤ 0).
    pub stop_contacts: [u64; MAX_JOINTS],
    /// Steps its torque was at its effort limit.
    pub saturations: [u64; MAX_JOINTS],
}

/// Each joint's smallest distance to its nearer position limit over a run
/// (rad; m for a prismatic joint): infinite for a joint without limits,
/// negative beyond one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointMargins {
    /// Joints.
    pub n: usize,
    /// Smallest margin per joint.
    pub smallest: [f64; MAX_JOINTS],
}

impl serde::Serialize for JointMargins {
    /// A list of n, null for a joint without limits.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(
            self.smallest[..self.n]
                .iter()
                .map(|v| v.is_finite().then_some(*v)),
        )
    }
}

impl Metrics {
    /// Empty metrics; `xi_d` and `f` describe the feature set.
    pub fn new(xi_d: SVector<f64, 4>, f: usize, steady_from: f64, dt: f64) -> Self {
        Self {
            steady_from,
            tip: ErrorStats::default(),
            tip_steady: ErrorStats::default(),
            tip_transient: ErrorStats::default(),
            feature: ErrorStats::default(),
            saturations: 0,
            held_torques: 0,
            invalid_features: 0,
            samples: 0,
            frames_dropped: 0,
            rejected_torques: 0,
            longest_gap_steps: 0,
            gap: 0,
            dt,
            xi_d,
            f,
            set_centroid: f == 2,
            serial_xi_d: None,
            limits: None,
            joint_counts: None,
            self_motion: None,
        }
    }

    /// Empty metrics of a serial arm's run: ξ_d of `xi_d.len()` features
    /// (u, v per point), the tip error the camera's position error.
    pub fn serial(xi_d: &[f64], steady_from: f64, dt: f64) -> Self {
        let mut m = Self::new(SVector::zeros(), xi_d.len(), steady_from, dt);
        m.set_centroid = false;
        m.serial_xi_d = Some(vservo_shm_types::padded(xi_d));
        m
    }

    /// Watches the margins of `n` joints to these limits.
    pub fn with_limits(mut self, limits: JointLimits, n: usize) -> Self {
        let margins = JointMargins {
            n,
            smallest: [f64::INFINITY; MAX_JOINTS],
        };
        self.limits = Some((limits, margins));
        self.joint_counts = Some(JointCounts {
            n,
            stop_contacts: [0; MAX_JOINTS],
            saturations: [0; MAX_JOINTS],
        });
        self
    }

    /// Watches the self-motion of a redundant arm.
    pub fn with_self_motion(mut self, watch: SelfMotion) -> Self {
        self.self_motion = Some(watch);
        self
    }

    /// Takes a step's joint positions and rates into the self-motion.
    pub fn record_self_motion(&mut self, q: &[f64], qd: &[f64]) {
        let dt = self.dt;
        if let Some(s) = self.self_motion.as_mut() {
            s.record(q, qd, dt);
        }
    }

    /// Takes the encoders and the torque of a step into the joints'
    /// margins and counts.
    pub fn record_joints(&mut self, q: &[f64], tau: &[f64]) {
        let (Some((l, m)), Some(c)) = (self.limits.as_mut(), self.joint_counts.as_mut()) else {
            return;
        };
        for i in 0..m.n {
            let margin = l.margin(i, q[i]);
            m.smallest[i] = m.smallest[i].min(margin);
            c.stop_contacts[i] += (margin <= 0.0) as u64;
            c.saturations[i] += (tau[i].abs() >= l.effort[i]) as u64;
        }
    }

    /// Tip error of one step (m).
    pub fn tip_error(truth: &GroundTruth) -> f64 {
        if truth.tip_n() == 3 {
            let d: f64 = (0..3)
                .map(|i| (truth.slave_tip[i] - truth.master_tip[i]).powi(2))
                .sum();
            return d.sqrt();
        }
        (Vector2::from(head::<2, 3>(&truth.slave_tip))
            - Vector2::from(head::<2, 3>(&truth.master_tip)))
        .norm()
    }

    /// Feature error of one step (px), or `None` for invalid features.
    pub fn feature_error(&self, feat: &Features) -> Option<f64> {
        if let Some(xi_d) = &self.serial_xi_d {
            let p = &feat.points[..self.f];
            if feat.valid == 0 || !p.iter().all(|v| v.is_finite()) {
                return None;
            }
            let e: f64 = p.iter().zip(xi_d).map(|(a, b)| (b - a).powi(2)).sum();
            return Some(e.sqrt());
        }
        // Invalid or non-finite features are rejected, and counted as invalid.
        let p = head::<4, 16>(&feat.points);
        if feat.valid == 0 || !p.iter().all(|v| v.is_finite()) {
            return None;
        }
        let xi = if self.set_centroid {
            SVector::<f64, 4>::new(0.5 * (p[0] + p[2]), 0.5 * (p[1] + p[3]), 0.0, 0.0)
        } else {
            SVector::from(p)
        };
        Some((self.xi_d - xi).rows(0, self.f).norm())
    }

    /// Records step k at simulated time `t` (s).
    pub fn record(&mut self, t: f64, truth: &GroundTruth, feat: &Features, torque: &Torque) {
        let e = Self::tip_error(truth);
        self.tip.add(e);
        if t >= self.steady_from {
            self.tip_steady.add(e);
        } else {
            self.tip_transient.add(e);
        }
        match self.feature_error(feat) {
            Some(fe) => {
                self.feature.add(fe);
                self.gap = 0;
            }
            None => {
                self.invalid_features += 1;
                self.gap += 1;
                self.longest_gap_steps = self.longest_gap_steps.max(self.gap);
            }
        }
        self.frames_dropped += truth.frame_dropped;
        self.saturations += torque.saturated as u64;
        self.held_torques += torque.held as u64;
        self.samples += 1;
    }

    /// The step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
}

//! Per-step time series (for plots) and the trajectory digest that shows two
//! runs agree to the bit.

use vservo_shm_types::{
    Features, GroundTruth, MAX_FEATURES, MAX_JOINTS, MAX_PI, PlantState, Torque,
};

use crate::metrics::Metrics;

/// FNV-1a over the bits of every step's state and torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Digest(pub u64);

impl Default for Digest {
    fn default() -> Self {
        Digest(0xcbf2_9ce4_8422_2325)
    }
}

impl Digest {
    /// Folds in one step.
    pub fn add(&mut self, s: &PlantState, t: &Torque) {
        // step, q, q̇, τ of the arm's n joints (for the two-link arm the
        // same seven words as before the wire carried any arm).
        let n = s.n();
        let words = std::iter::once(s.step)
            .chain(s.q[..n].iter().map(|v| v.to_bits()))
            .chain(s.qd[..n].iter().map(|v| v.to_bits()))
            .chain(t.tau[..n].iter().map(|v| v.to_bits()));
        for w in words {
            for b in w.to_le_bytes() {
                self.0 ^= b as u64;
                self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
    }

    /// Hex form for reports.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// Time series of one run, preallocated so recording does not allocate.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Simulated time (s).
    pub t: Vec<f64>,
    /// Tip error (m).
    pub tip_error: Vec<f64>,
    /// Feature error (px; NaN when invalid).
    pub feature_error: Vec<f64>,
    /// ‖ψ‖ (NaN when not monitored).
    pub psi: Vec<f64>,
    /// R1 and R2 in force at each step (they move when the monitor widens
    /// the extremes; NaN without a certificate).
    pub balls: Vec<[f64; 2]>,
    /// Joint angles (rad; the first [`Trace::joints`] are used).
    pub q: Vec<[f64; MAX_JOINTS]>,
    /// Torques (N·m; the first [`Trace::joints`] are used).
    pub tau: Vec<[f64; MAX_JOINTS]>,
    /// Joint rates (rad/s; the first [`Trace::joints`] are used).
    pub qd: Vec<[f64; MAX_JOINTS]>,
    /// Measured image points about the principal point (the planar
    /// (x+, y+, x−, y−), or a serial arm's x, y per point, px; the first
    /// [`Trace::features`] are used; NaN when invalid).
    pub points: Vec<[f64; MAX_FEATURES]>,
    /// The target's true points Π (the planar arm's 4 entries, or x, y, z
    /// per point in the world; the first [`Trace::pi_len`] are used).
    pub pi: Vec<[f64; MAX_PI]>,
    /// Entries of Π used.
    pub pi_len: usize,
    /// The plant's hold flag (0 free, else why it holds).
    pub hold: Vec<u32>,
    /// The torque of the step before did not reach the plant by its tick
    /// (a realtime deadline miss; the plant held the previous torque).
    pub missed: Vec<bool>,
    /// The monitor's state (`SupervisorStatus::state`; u32::MAX when not
    /// monitored).
    pub state: Vec<u32>,
    /// Joints of the arm.
    pub joints: usize,
    /// Features per step.
    pub features: usize,
    /// Estimated depth |Ẑ| (m).
    pub depth: Vec<f64>,
}

impl Trace {
    /// Room for `n` steps.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            t: Vec::with_capacity(n),
            tip_error: Vec::with_capacity(n),
            feature_error: Vec::with_capacity(n),
            psi: Vec::with_capacity(n),
            balls: Vec::with_capacity(n),
            q: Vec::with_capacity(n),
            tau: Vec::with_capacity(n),
            qd: Vec::with_capacity(n),
            points: Vec::with_capacity(n),
            pi: Vec::with_capacity(n),
            pi_len: 0,
            hold: Vec::with_capacity(n),
            missed: Vec::with_capacity(n),
            state: Vec::with_capacity(n),
            depth: Vec::with_capacity(n),
            joints: 0,
            features: 0,
        }
    }

    /// Sets the monitor's state of the step pushed last.
    pub fn set_state(&mut self, state: u32) {
        if let Some(s) = self.state.last_mut() {
            *s = state;
        }
    }

    /// Sets ‖ψ‖, R1 and R2 of the step pushed last.
    pub fn set_psi(&mut self, psi: f64, r1: f64, r2: f64) {
        if let Some(p) = self.psi.last_mut() {
            *p = psi;
        }
        if let Some(b) = self.balls.last_mut() {
            *b = [r1, r2];
        }
    }

    /// Appends one step.
    pub fn push(
        &mut self,
        t: f64,
        s: &PlantState,
        truth: &GroundTruth,
        feat: &Features,
        torque: &Torque,
        metrics: &Metrics,
    ) {
        self.t.push(t);
        self.tip_error.push(Metrics::tip_error(truth));
        self.feature_error
            .push(metrics.feature_error(feat).unwrap_or(f64::NAN));
        self.psi.push(f64::NAN);
        self.balls.push([f64::NAN; 2]);
        self.joints = s.n();
        self.features = feat.n();
        self.q.push(s.q);
        self.qd.push(s.qd);
        self.tau.push(torque.tau);
        self.pi_len = (truth.pi_len as usize).min(MAX_PI);
        self.pi.push(truth.pi);
        self.hold.push(s.hold);
        // A plant that never received torque k − 1 says so with a zero
        // receive time; held steps integrate the brake without one.
        self.missed
            .push(s.step > 0 && s.torque_rx_ns == 0 && s.hold == 0);
        self.state.push(u32::MAX);
        let valid = feat.valid != 0;
        self.points.push(if valid {
            feat.points
        } else {
            [f64::NAN; MAX_FEATURES]
        });
        self.depth.push(if valid { feat.depth } else { f64::NAN });
    }
}

//! The online Lyapunov-ball monitor (SPEC §4, §6): ‖ψ‖ every step against
//! what the law's guarantee gives — R1 and R2 of Theorem 2 for law (5), ρ of
//! Theorem 1 for law (4) — the bounds of Assumptions 3–5 checked on the real
//! state, and the ok / warn / fault state machine that commands the safe
//! hold. Without a certificate, or for a law no theorem covers, it watches
//! the raw feature error and says so. No allocation per step.

use serde::Serialize;
use vservo_model::scenario::SafetyPolicy;
use vservo_model::serial::MAX_JOINTS;
use vservo_model::serial_scenario::JointLimits;
use vservo_model::{Law, Scenario};
use vservo_shm_types::{Features, GroundTruth, PlantState, SupervisorStatus};

use crate::certificate::{AtPose, Certificate, Extremes, Inputs, Unbounded, balls, region};
use crate::guarantee::Guarantee;
use crate::noise::{NOISE_SIGMAS, NoiseFloor};
pub use crate::watch::Violations;
use crate::watch::{self, ArmWatch, Bounds};

/// Steps a condition must hold before the monitor moves between ok and warn
/// (20 ms at 1 kHz): measurement noise around a bound does not make it
/// chatter. A fault is never delayed.
pub const DWELL_STEPS: u32 = 20;

/// A state change waiting out its dwell.
#[derive(Debug, Clone, Copy)]
struct Pending {
    state: State,
    reason: Reason,
    steps: u32,
    since: f64,
}

/// Monitor states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// Inside R1 (or feature error small).
    Ok,
    /// Between R1 and R2, or features stale.
    Warn,
    /// Outside R2, features lost past the limit, or a stage dead.
    Fault,
}

impl State {
    /// Report name.
    pub fn name(self) -> &'static str {
        match self {
            State::Ok => "ok",
            State::Warn => "warn",
            State::Fault => "fault",
        }
    }
    fn code(self) -> u32 {
        match self {
            State::Ok => 0,
            State::Warn => 1,
            State::Fault => 2,
        }
    }
}

/// Why the state changed (also [`SupervisorStatus::reason`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reason {
    /// Back to normal.
    Nominal = 0,
    /// ‖ψ‖ ≥ R1.
    PsiAboveR1 = 1,
    /// ‖ψ‖ ≥ R2: no guarantee left.
    PsiAboveR2 = 2,
    /// Features invalid or missing this step.
    FeaturesStale = 3,
    /// Features invalid for longer than the limit.
    FeaturesLost = 4,
    /// Feature error above the warn threshold (uncertified scenarios).
    FeatureErrorHigh = 5,
    /// Feature error above the fault threshold (uncertified scenarios).
    FeatureErrorFault = 6,
    /// A stage process died.
    StageDead = 7,
    /// The run went so far beyond the certified extremes that, widened,
    /// they no longer give a bound.
    EnvelopeLost = 8,
    /// ‖ψ‖ ≥ ρ: outside Theorem 1's region of attraction.
    PsiAboveRho = 9,
    /// A stage process lives but stopped answering.
    StageHung = 10,
    /// A real-time stage kept the supervisor off its CPU.
    SupervisorStarved = 11,
    /// The network link to a stage on another host was lost.
    LinkLost = 12,
    /// The plant held the arm itself: the supervisor's status samples
    /// stopped coming (a stopped, dead or starved supervisor).
    SupervisorSilent = 13,
    /// A joint came within `supervisor.joint_limit_warn` of a position limit.
    JointLimitNear = 14,
    /// A joint came within `supervisor.joint_limit_hold` of a position
    /// limit: held before the stop.
    JointLimit = 15,
    /// A joint moved faster than `supervisor.joint_velocity_warn` of its
    /// velocity limit.
    JointVelocityNear = 16,
    /// A joint moved faster than its velocity limit: held.
    JointVelocity = 17,
}

impl Reason {
    /// Report text.
    pub fn text(self) -> &'static str {
        match self {
            Reason::Nominal => "nominal",
            Reason::PsiAboveR1 => "‖ψ‖ ≥ R1",
            Reason::PsiAboveR2 => "‖ψ‖ ≥ R2: the guarantee of Theorem 2 is gone",
            Reason::FeaturesStale => "features invalid or stale",
            Reason::FeaturesLost => "features lost past the age limit",
            Reason::FeatureErrorHigh => "feature error above the warn threshold",
            Reason::FeatureErrorFault => "feature error above the fault threshold",
            Reason::StageDead => "a stage died",
            Reason::EnvelopeLost => {
                "the run left the certified envelope: with its extremes widened, the theorem gives no bound"
            }
            Reason::PsiAboveRho => "‖ψ‖ ≥ ρ: outside the region of attraction of Theorem 1",
            Reason::StageHung => "a stage stopped answering (hung)",
            Reason::SupervisorStarved => {
                "a real-time stage kept the supervisor off its CPU (it does not yield)"
            }
            Reason::LinkLost => "the network link to a stage was lost",
            Reason::SupervisorSilent => {
                "the plant held the arm itself: the supervisor was silent past its limit"
            }
            Reason::JointLimitNear => "a joint is near a position limit",
            Reason::JointLimit => "a joint reached the hold margin of a position limit",
            Reason::JointVelocityNear => "a joint is near its velocity limit",
            Reason::JointVelocity => "a joint exceeded its velocity limit",
        }
    }
}

/// Feature-error thresholds used when no certificate exists (px).
pub const RAW_WARN_PX: f64 = 20.0;
/// See [`RAW_WARN_PX`].
pub const RAW_FAULT_PX: f64 = 200.0;

const MAX_TRANSITIONS: usize = 256;

/// How far beyond an observed value an extreme is widened (relative), so a
/// run that creeps past it does not re-solve the certificate every step.
const WIDEN_MARGIN: f64 = 0.01;

/// Widenings kept for the report (they are counted beyond).
pub const MAX_WIDENINGS: usize = 64;

/// The certificate's inputs and extremes as the run has widened them.
#[derive(Debug, Clone, Copy)]
struct Envelope {
    inputs: Inputs,
    hinf: f64,
    nominal: Extremes,
    extremes: Extremes,
    nominal_r: (f64, f64),
}

/// One widening of the extremes: when, which, and the balls after it.
#[derive(Debug, Clone, Copy)]
pub struct Widening {
    /// Simulated time (s).
    pub t: f64,
    /// Bit i set: quantity i of [`EXTREME_NAMES`] was widened.
    pub which: u8,
    /// R1 after it (NaN under Theorem 1).
    pub r1: f64,
    /// R2 after it, or ρ under Theorem 1.
    pub r2: f64,
}

impl Widening {
    /// The names of the quantities widened, comma-separated.
    pub fn quantities(&self) -> String {
        EXTREME_NAMES
            .iter()
            .enumerate()
            .filter(|(i, _)| self.which & (1 << i) != 0)
            .map(|(_, n)| *n)
            .collect::<Vec<_>>()
            .join(",")
    }
}

const EXTREME_NAMES: [&str; 5] = ["sigma_rm", "sigma_m", "sigma_tm", "chi_m", "nu"];

/// What the loop must do after a monitor step.
#[derive(Debug, Clone, Copy)]
pub struct Verdict {
    /// The status sample of this step.
    pub status: SupervisorStatus,
    /// Engage the safe hold now (first fault under the `hold` policy).
    pub hold_now: bool,
}

/// The monitor.
pub struct Monitor {
    /// The arm: the only part that differs between arms.
    arm: Box<dyn ArmWatch + Send>,
    joints: Option<JointWatch>,
    law: Law,
    /// The controller runs a law of its own, not `law`.
    external: bool,
    guarantee: Guarantee,
    bounds: Option<Bounds>,
    envelope: Option<Envelope>,
    widenings: Vec<Widening>,
    widened: u64,
    /// When and why the widened extremes stopped giving a bound.
    lost: Option<(f64, Unbounded)>,
    beta: f64,
    policy: SafetyPolicy,
    age_limit_steps: u64,
    noise: NoiseFloor,
    pending: Option<Pending>,
    last_valid_step: Option<u64>,
    state: State,
    transitions: Vec<(f64, State, Reason)>,
    dropped_transitions: u64,
    /// Largest ‖ψ‖ seen.
    pub psi_max: f64,
    /// Last ‖ψ‖.
    pub psi_last: f64,
    /// ‖ψ‖ at step 0.
    pub psi_first: Option<f64>,
    /// Time from which ‖ψ‖ stayed below R1, widened by the noise floor
    /// (None while outside).
    pub inside_r1_since: Option<f64>,
    /// The noise floor ψ_n of the last step.
    pub psi_noise_floor: f64,
    /// Whether ‖ψ‖ ever reached R2.
    pub left_r2: bool,
    /// Assumption checks.
    pub violations: Violations,
    /// The first fault: time and reason.
    pub fault: Option<(f64, Reason)>,
    /// When the hold was commanded.
    pub hold_at: Option<f64>,
}

/// A serial arm's joints against their position limits.
#[derive(Debug, Clone)]
struct JointWatch {
    limits: JointLimits,
    n: usize,
    warn: [f64; MAX_JOINTS],
    hold: [f64; MAX_JOINTS],
    /// First time inside the warn margin: time, joint, margin.
    first_warn: Option<JointEvent>,
    /// The hold: time, joint, margin.
    at_hold: Option<JointEvent>,
    /// Fraction of each velocity limit that is a warning.
    velocity_warn: f64,
    /// First time above it.
    first_fast: Option<JointRate>,
    /// First time above the limit itself.
    too_fast: Option<JointRate>,
}

/// A joint's rate at a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct JointRate {
    /// Time (s).
    pub t_s: f64,
    /// The joint, from 1.
    pub joint: usize,
    /// |q̇| (rad/s; m/s for a prismatic joint).
    pub rate: f64,
    /// Its velocity limit.
    pub limit: f64,
}

/// A joint's distance to its nearer position limit at a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct JointEvent {
    /// Time (s).
    pub t_s: f64,
    /// The joint, from 1.
    pub joint: usize,
    /// Its margin (rad; m for a prismatic joint).
    pub margin: f64,
}

impl JointWatch {
    fn new(sc: &Scenario) -> Option<Self> {
        let limits = sc.serial_limits();
        let n = sc.serial_n();
        let any = (0..n).any(|i| {
            limits.lower[i].is_finite()
                || limits.upper[i].is_finite()
                || limits.velocity[i].is_finite()
        });
        let (warn, hold) = sc.joint_limit_margins();
        any.then_some(Self {
            limits,
            n,
            warn,
            hold,
            first_warn: None,
            at_hold: None,
            velocity_warn: sc.supervisor.joint_velocity_warn,
            first_fast: None,
            too_fast: None,
        })
    }

    /// (near, over) the velocity limits at q̇, recorded at the first of each.
    fn check_rates(&mut self, t: f64, qd: &[f64]) -> (bool, bool) {
        let (mut near, mut over) = (None, None);
        for (i, &v) in qd.iter().enumerate().take(self.n) {
            let limit = self.limits.velocity[i];
            let e = JointRate {
                t_s: t,
                joint: i + 1,
                rate: v.abs(),
                limit,
            };
            if v.abs() > limit && over.is_none() {
                over = Some(e);
            }
            if v.abs() > self.velocity_warn * limit && near.is_none() {
                near = Some(e);
            }
        }
        if let Some(e) = near {
            self.first_fast.get_or_insert(e);
        }
        if let Some(e) = over {
            self.too_fast.get_or_insert(e);
        }
        (near.is_some(), over.is_some())
    }

    /// (near, hold) at q, with the joint nearest its limit relative to its
    /// margin recorded at the first warning and at the hold.
    fn check(&mut self, t: f64, q: &[f64]) -> (bool, bool) {
        let (mut near, mut hold) = (None, None);
        for (i, &qi) in q.iter().enumerate().take(self.n) {
            let m = self.limits.margin(i, qi);
            let e = JointEvent {
                t_s: t,
                joint: i + 1,
                margin: m,
            };
            if m < self.hold[i] && hold.is_none() {
                hold = Some(e);
            }
            if m < self.warn[i] && near.is_none() {
                near = Some(e);
            }
        }
        if let Some(e) = near {
            self.first_warn.get_or_insert(e);
        }
        if let Some(e) = hold {
            self.at_hold.get_or_insert(e);
        }
        (near.is_some(), hold.is_some())
    }
}

impl Monitor {
    /// A monitor for a run of `law` on the scenario with its certificate:
    /// the law's [`Guarantee`] decides what ‖ψ‖ is held against.
    pub fn new(sc: &Scenario, cert: &Certificate, law: Law) -> Self {
        let guarantee = Guarantee::of(law);
        let e = &cert.extremes;
        let bounds = match (guarantee, cert.p_o) {
            (Guarantee::Theorem2, Some(p_o)) if cert.certified() => Some(Bounds {
                p_o,
                r1: cert.r1.unwrap_or(f64::NAN),
                r2: cert.r2.unwrap_or(f64::NAN),
                gamma: cert.gamma,
                nu: e.nu,
                sigma_m: e.sigma_m,
                sigma_tm: e.sigma_tm,
                chi_m: e.chi_m,
            }),
            (Guarantee::Theorem1, Some(p_o)) => cert.theorem1_rho().map(|rho| Bounds {
                p_o,
                r1: f64::NAN,
                r2: rho,
                gamma: cert.gamma,
                nu: e.nu,
                sigma_m: e.sigma_m,
                sigma_tm: e.sigma_tm,
                chi_m: e.chi_m,
            }),
            _ => None,
        };
        let envelope = bounds.map(|b| Envelope {
            inputs: cert.inputs,
            hinf: cert.hinf_norm,
            nominal: cert.extremes,
            extremes: cert.extremes,
            nominal_r: (b.r1, b.r2),
        });
        let set = sc.feature_set();
        let dt = sc.dt();
        let tau = sc.controller.rate_filter_tau;
        Self {
            arm: watch::of(sc),
            joints: JointWatch::new(sc),
            law,
            external: false,
            guarantee,
            bounds,
            envelope,
            widenings: Vec::with_capacity(MAX_WIDENINGS),
            widened: 0,
            lost: None,
            beta: sc.controller.beta,
            policy: sc.supervisor.policy,
            age_limit_steps: ((sc.supervisor.feature_age_limit_ms * 1e-3) / dt)
                .round()
                .max(1.0) as u64,
            noise: NoiseFloor::new(set.len(), tau / (tau + dt), dt),
            pending: None,
            last_valid_step: None,
            state: State::Ok,
            transitions: Vec::with_capacity(MAX_TRANSITIONS),
            dropped_transitions: 0,
            psi_max: 0.0,
            psi_last: f64::NAN,
            psi_first: None,
            inside_r1_since: None,
            psi_noise_floor: 0.0,
            left_r2: false,
            violations: Violations::default(),
            fault: None,
            hold_at: None,
        }
    }

    /// Watches a controller that runs a law of its own instead of the
    /// run's: no theorem covers it, so no bound, only the raw feature
    /// error. Called before the first step.
    pub fn watch_external_law(&mut self) {
        self.external = true;
        self.guarantee = Guarantee::None;
        self.bounds = None;
        self.envelope = None;
    }

    /// The name of the law the monitor holds the run to: the run's, or
    /// `external`.
    pub fn law_name(&self) -> &'static str {
        if self.external {
            "external"
        } else {
            self.law.name()
        }
    }

    /// Whether the monitor has Lyapunov bounds (a certificate).
    pub fn certified(&self) -> bool {
        self.bounds.is_some()
    }

    /// Current state.
    pub fn state(&self) -> State {
        self.state
    }

    fn set_state(&mut self, t: f64, s: State, r: Reason) {
        if s == self.state {
            return;
        }
        // A fault is latched: only a new run clears it.
        if self.state == State::Fault {
            return;
        }
        self.state = s;
        if self.transitions.len() < MAX_TRANSITIONS {
            self.transitions.push((t, s, r));
        } else {
            self.dropped_transitions += 1;
        }
        if s == State::Fault && self.fault.is_none() {
            self.fault = Some((t, r));
        }
    }

    /// Proposes a state: a fault is taken at once, a change between ok and
    /// warn only once it has held for [`DWELL_STEPS`] steps, and it is then
    /// recorded at the time its condition began.
    fn propose(&mut self, t: f64, s: State, r: Reason) {
        if s == State::Fault {
            self.pending = None;
            self.set_state(t, s, r);
            return;
        }
        if s == self.state {
            self.pending = None;
            return;
        }
        let p = match self.pending {
            Some(p) if p.state == s => Pending {
                steps: p.steps + 1,
                ..p
            },
            _ => Pending {
                state: s,
                reason: r,
                steps: 1,
                since: t,
            },
        };
        if p.steps >= DWELL_STEPS {
            self.pending = None;
            self.set_state(p.since, p.state, p.reason);
            match p.state {
                State::Ok => {
                    self.inside_r1_since.get_or_insert(p.since);
                }
                _ => self.inside_r1_since = None,
            }
        } else {
            self.pending = Some(p);
        }
    }

    /// How many times the certified extremes were widened so far, and the
    /// first [`MAX_WIDENINGS`] of them.
    pub fn widenings(&self) -> (u64, &[Widening]) {
        (self.widened, &self.widenings)
    }

    /// When and why the widened extremes stopped giving a bound.
    pub fn envelope_lost(&self) -> Option<(f64, &'static str)> {
        self.lost.map(|(t, u)| (t, u.text()))
    }

    /// Records an external fault (a stage died); returns whether to hold.
    pub fn external_fault(&mut self, t: f64, r: Reason) -> bool {
        self.set_state(t, State::Fault, r);
        self.hold_decision(t)
    }

    fn hold_decision(&mut self, t: f64) -> bool {
        if self.state == State::Fault && self.hold_at.is_none() && self.policy == SafetyPolicy::Hold
        {
            self.hold_at = Some(t);
            return true;
        }
        false
    }

    /// One step: ‖ψ‖ (or the raw error), the assumption checks and the state.
    pub fn step(
        &mut self,
        t: f64,
        st: &PlantState,
        truth: &GroundTruth,
        feat: &Features,
    ) -> Verdict {
        if self.envelope.is_some()
            && self.lost.is_none()
            && let Some(a) = self.arm.terms_at(st, truth)
        {
            self.widen(t, &a);
        }
        let o = self.arm.observe(
            st,
            truth,
            feat,
            self.bounds.as_ref(),
            self.beta,
            &mut self.noise,
            &mut self.violations,
        );
        if o.valid {
            self.last_valid_step = Some(st.step);
        }
        self.judge(t, st, truth, o.valid, o.psi, o.ferr)
    }

    /// The state machine on this step's ‖ψ‖ (NaN without bounds) and raw
    /// feature error, and the status sample.
    fn judge(
        &mut self,
        t: f64,
        st: &PlantState,
        truth: &GroundTruth,
        valid: bool,
        psi: f64,
        ferr: f64,
    ) -> Verdict {
        let stale_for = self.last_valid_step.map_or(st.step + 1, |s| st.step - s);
        // Near a joint's limit, `ok` is a warning; at its hold margin, a fault.
        let ((near, at_hold), (fast, too_fast)) = match self.joints.as_mut() {
            Some(j) => (j.check(t, &st.q), j.check_rates(t, &st.qd)),
            None => ((false, false), (false, false)),
        };
        let ok = if near {
            (State::Warn, Reason::JointLimitNear)
        } else if fast {
            (State::Warn, Reason::JointVelocityNear)
        } else {
            (State::Ok, Reason::Nominal)
        };
        let mut r1_in_force = f64::NAN;
        if let Some(b) = self.bounds {
            if psi.is_finite() {
                self.psi_first.get_or_insert(psi);
                self.psi_max = self.psi_max.max(psi);
                self.psi_last = psi;
                self.psi_noise_floor = self.noise.psi_floor(&b.p_o, self.beta);
                if self.guarantee == Guarantee::Theorem1 {
                    if psi >= b.r2 {
                        self.left_r2 = true;
                        self.propose(t, State::Fault, Reason::PsiAboveRho);
                    } else {
                        self.propose(t, ok.0, ok.1);
                    }
                } else {
                    let r1 = b.r1 + NOISE_SIGMAS * self.psi_noise_floor;
                    r1_in_force = r1;
                    if psi >= b.r2 {
                        self.left_r2 = true;
                        self.propose(t, State::Fault, Reason::PsiAboveR2);
                    } else if psi >= r1 {
                        self.propose(t, State::Warn, Reason::PsiAboveR1);
                    } else {
                        if self.state == State::Ok {
                            self.inside_r1_since.get_or_insert(t);
                        }
                        self.propose(t, ok.0, ok.1);
                    }
                }
            }
        } else if ferr.is_finite() {
            if ferr >= RAW_FAULT_PX {
                self.propose(t, State::Fault, Reason::FeatureErrorFault);
            } else if ferr >= RAW_WARN_PX {
                self.propose(t, State::Warn, Reason::FeatureErrorHigh);
            } else {
                self.propose(t, ok.0, ok.1);
            }
        }
        if at_hold {
            self.set_state(t, State::Fault, Reason::JointLimit);
        } else if too_fast {
            self.set_state(t, State::Fault, Reason::JointVelocity);
        }
        if !valid {
            if stale_for > self.age_limit_steps {
                self.set_state(t, State::Fault, Reason::FeaturesLost);
            } else {
                self.set_state(t, State::Warn, Reason::FeaturesStale);
            }
        }
        let hold_now = self.hold_decision(t);
        let reason = self.transitions.last().map_or(0, |(_, _, r)| *r as u32);
        let (r1, r2) = self.bounds.map_or((f64::NAN, f64::NAN), |b| {
            (
                if r1_in_force.is_finite() {
                    r1_in_force
                } else {
                    b.r1
                },
                b.r2,
            )
        });
        // In three dimensions: a serial arm's tip error is the camera's; the
        // two-link arm's third coordinate is zero.
        let tip = ((truth.slave_tip[0] - truth.master_tip[0]).powi(2)
            + (truth.slave_tip[1] - truth.master_tip[1]).powi(2)
            + (truth.slave_tip[2] - truth.master_tip[2]).powi(2))
        .sqrt();
        Verdict {
            status: SupervisorStatus {
                step: st.step,
                t_pub_ns: st.t_pub_ns,
                state: self.state.code(),
                reason,
                psi,
                r1,
                r2,
                feature_error: ferr,
                tip_error: tip,
            },
            hold_now,
        }
    }

    /// Widens the extremes to the pose the run is at when it lies beyond
    /// them (SPEC §4) and recomputes R1, R2 and P_o; a fault when, widened,
    /// they give no bound.
    fn widen(&mut self, t: f64, a: &AtPose) {
        let Some(env) = self.envelope.as_mut() else {
            return;
        };
        let e = &mut env.extremes;
        let (lo, hi) = (1.0 - WIDEN_MARGIN, 1.0 + WIDEN_MARGIN);
        let mut which = 0u8;
        if a.sigma_r < e.sigma_rm {
            e.sigma_rm = a.sigma_r * lo;
            which |= 1;
        }
        if a.sigma < e.sigma_m {
            e.sigma_m = a.sigma * lo;
            which |= 2;
        }
        if a.sigma_t > e.sigma_tm {
            e.sigma_tm = a.sigma_t * hi;
            which |= 4;
        }
        if a.accel > e.chi_m {
            e.chi_m = a.accel * hi;
            which |= 8;
        }
        if a.nu > e.nu {
            e.nu = a.nu * hi;
            which |= 16;
        }
        if which == 0 {
            return;
        }
        self.widened += 1;
        let bounds = match self.guarantee {
            Guarantee::Theorem1 => region(&env.inputs, env.hinf, &env.extremes)
                .map(|r| (Bounds::from_region(&r, &env.extremes), f64::NAN, r.rho)),
            _ => balls(&env.inputs, env.hinf, &env.extremes)
                .map(|b| (Bounds::from_balls(&b, &env.extremes), b.r1, b.r2)),
        };
        match bounds {
            Ok((b, r1, r2)) => {
                self.bounds = Some(b);
                if self.widenings.len() < MAX_WIDENINGS {
                    self.widenings.push(Widening { t, which, r1, r2 });
                }
            }
            Err(u) => {
                self.lost = Some((t, u));
                self.set_state(t, State::Fault, Reason::EnvelopeLost);
            }
        }
    }

    /// Report sections `psi` and `monitor`.
    pub fn report(&self) -> (PsiReport, MonitorReport) {
        let theorem1 = self.guarantee == Guarantee::Theorem1;
        let (r1, r2) = match self.bounds {
            Some(b) if !theorem1 => (Some(b.r1), Some(b.r2)),
            _ => (None, None),
        };
        let psi = if let Some(env) = &self.envelope {
            let nominal = |r: f64| (!theorem1).then_some(r);
            PsiReport::Bounded(PsiBounded {
                max: self.psi_max,
                initial: self.psi_first,
                last: self.psi_last.is_finite().then_some(self.psi_last),
                entered_r1_s: self.inside_r1_since,
                r1,
                r2,
                rho: self.bounds.filter(|_| theorem1).map(|b| b.r2),
                r1_nominal: nominal(env.nominal_r.0),
                r2_nominal: nominal(env.nominal_r.1),
                rho_nominal: theorem1.then_some(env.nominal_r.1),
                noise_sigma_px: self.noise.sigma(),
                noise_floor: self.psi_noise_floor,
                r1_widened: r1.map(|r| r + NOISE_SIGMAS * self.psi_noise_floor),
                noise_note: "R1 widened by 3 ψ_n, the RMS that the estimated feature noise puts into ‖ψ‖ (docs/noise-floor.md); entered_r1_s is against it",
                left_r2: self.left_r2,
            })
        } else {
            let note = match self.guarantee {
                Guarantee::None => format!(
                    "{}: ‖ψ‖ has no bound to be held against",
                    self.guarantee.describe_named(self.law_name())
                ),
                _ => "no certificate for this scenario: ‖ψ‖ has no bound to be held against"
                    .to_string(),
            };
            PsiReport::Unbounded(PsiUnbounded {
                max: None,
                last: None,
                entered_r1_s: None,
                r1: None,
                r2: None,
                note,
            })
        };
        let v = &self.violations;
        let envelope = self.envelope.as_ref().map(|env| EnvelopeReport {
            note: self.arm.envelope_note(),
            nominal: (&env.nominal).into(),
            widened_to: (&env.extremes).into(),
            widenings: self.widened,
            first_widenings: self
                .widenings
                .iter()
                .map(|w| WideningReport {
                    t_s: w.t,
                    quantities: EXTREME_NAMES
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| w.which & (1 << i) != 0)
                        .map(|(_, n)| *n)
                        .collect(),
                    r1: w.r1,
                    r2: w.r2,
                })
                .collect(),
            lost: self.lost.map(|(t, u)| Timed {
                t_s: t,
                reason: u.text(),
            }),
        });
        let bounded = self.bounds.is_some();
        let monitor = MonitorReport {
            envelope,
            watches: match (bounded, theorem1) {
                (true, false) => "lyapunov-ball",
                (true, true) => "region-of-attraction",
                (false, _) => "feature-error",
            },
            law: self.law_name(),
            guarantee: self.guarantee.name(),
            guarantee_note: self.guarantee.describe_named(self.law_name()),
            note: match (bounded, theorem1) {
                (true, false) => "‖ψ‖ against R1 and R2 of Theorem 2".to_string(),
                (true, true) => "‖ψ‖ against ρ of Theorem 1".to_string(),
                (false, _) if self.guarantee == Guarantee::None => format!(
                    "{}: watching the raw feature error only (warn ≥ {RAW_WARN_PX} px, fault ≥ {RAW_FAULT_PX} px)",
                    self.guarantee.describe_named(self.law_name())
                ),
                (false, _) => format!(
                    "not certified: watching the raw feature error only (warn ≥ {RAW_WARN_PX} px, fault ≥ {RAW_FAULT_PX} px)"
                ),
            },
            violations: ViolationsReport {
                assumption3_delta: v.a3,
                assumption4_as_written: v.a4_as_written,
                assumption4_state_bound: v.a4_state,
                assumption5: v.a5,
                checked_steps: v.checked,
            },
            state_changes: self
                .transitions
                .iter()
                .map(|(t, s, r)| StateChange {
                    t_s: *t,
                    state: s.name(),
                    reason: r.text(),
                })
                .collect(),
            state_changes_dropped: self.dropped_transitions,
            final_state: self.state.name(),
            fault: self.fault.map(|(t, r)| Timed {
                t_s: t,
                reason: r.text(),
            }),
            hold: self.hold_at.map(|t| HoldReport {
                t_s: t,
                reason: self.fault.map(|(_, r)| r.text()),
            }),
            policy: match self.policy {
                SafetyPolicy::Hold => "hold",
                SafetyPolicy::AlarmOnly => "alarm-only",
            },
            joint_limits: self.joints.as_ref().map(|j| JointLimitsReport {
                first_warn: j.first_warn,
                at_hold: j.at_hold,
                first_fast: j.first_fast,
                too_fast: j.too_fast,
            }),
        };
        (psi, monitor)
    }
}

/// ‖ψ‖ over the run (the report's `psi`): against the balls in force, or
/// without a bound to hold it against.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum PsiReport {
    /// A certificate gave balls (Theorem 2) or a region (Theorem 1).
    Bounded(PsiBounded),
    /// No certificate, or a law without a guarantee.
    Unbounded(PsiUnbounded),
}

/// ‖ψ‖ against the certificate's bounds.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct PsiBounded {
    /// Largest ‖ψ‖.
    pub max: f64,
    /// At the first valid step.
    pub initial: Option<f64>,
    /// At the last valid step.
    #[serde(rename = "final")]
    pub last: Option<f64>,
    /// When ‖ψ‖ entered R1 (widened by the noise floor) for good (s).
    pub entered_r1_s: Option<f64>,
    /// R1 in force at the end (Theorem 2).
    pub r1: Option<f64>,
    /// R2 in force at the end (Theorem 2).
    pub r2: Option<f64>,
    /// ρ in force at the end (Theorem 1).
    pub rho: Option<f64>,
    /// R1 as certified, before any widening.
    pub r1_nominal: Option<f64>,
    /// R2 as certified.
    pub r2_nominal: Option<f64>,
    /// ρ as certified.
    pub rho_nominal: Option<f64>,
    /// The estimated feature noise σ (px).
    pub noise_sigma_px: f64,
    /// ψ_n, the RMS that noise puts into ‖ψ‖.
    pub noise_floor: f64,
    /// R1 + 3 ψ_n, what `entered_r1_s` is against.
    pub r1_widened: Option<f64>,
    /// What the widening means.
    pub noise_note: &'static str,
    /// Whether ‖ψ‖ ever reached R2 (or ρ).
    pub left_r2: bool,
}

/// ‖ψ‖ without bounds: every value null, and why.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct PsiUnbounded {
    /// Always null.
    pub max: Option<f64>,
    /// Always null.
    #[serde(rename = "final")]
    pub last: Option<f64>,
    /// Always null.
    pub entered_r1_s: Option<f64>,
    /// Always null.
    pub r1: Option<f64>,
    /// Always null.
    pub r2: Option<f64>,
    /// Why there is no bound.
    pub note: String,
}

/// A time and a reason (`fault`, `lost`, a state change's cause).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Timed {
    /// Simulated time (s).
    pub t_s: f64,
    /// Why.
    pub reason: &'static str,
}

/// The safe hold: when, and the fault behind it.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct HoldReport {
    /// Simulated time (s).
    pub t_s: f64,
    /// The fault's reason, if a fault caused it.
    pub reason: Option<&'static str>,
}

/// One change of the monitor's state.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct StateChange {
    /// Simulated time (s).
    pub t_s: f64,
    /// `ok`, `warn` or `fault`.
    pub state: &'static str,
    /// Why.
    pub reason: &'static str,
}

/// The certificate's trajectory extremes.
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct ExtremesReport {
    /// σ_Rm.
    pub sigma_rm: f64,
    /// σ_m.
    pub sigma_m: f64,
    /// σ_TM.
    pub sigma_tm: f64,
    /// χ_M.
    pub chi_m: f64,
    /// ν.
    pub nu: f64,
}

impl From<&Extremes> for ExtremesReport {
    fn from(e: &Extremes) -> Self {
        Self {
            sigma_rm: e.sigma_rm,
            sigma_m: e.sigma_m,
            sigma_tm: e.sigma_tm,
            chi_m: e.chi_m,
            nu: e.nu,
        }
    }
}

/// One widening of the extremes.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct WideningReport {
    /// Simulated time (s).
    pub t_s: f64,
    /// The quantities widened.
    pub quantities: Vec<&'static str>,
    /// R1 after it.
    pub r1: f64,
    /// R2 (or ρ) after it.
    pub r2: f64,
}

/// The certificate's extremes as the run widened them.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct EnvelopeReport {
    /// What widening means for this arm.
    pub note: &'static str,
    /// As certified.
    pub nominal: ExtremesReport,
    /// As widened to the run's pose.
    pub widened_to: ExtremesReport,
    /// How many widenings.
    pub widenings: u64,
    /// The first of them.
    pub first_widenings: Vec<WideningReport>,
    /// When the widened extremes left the certificate without bounds.
    pub lost: Option<Timed>,
}

/// Counts of online assumption violations.
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct ViolationsReport {
    /// ‖Δ‖ > γ.
    pub assumption3_delta: u64,
    /// ‖d1‖ > ν ‖ξ̃̇‖² / σ_m².
    pub assumption4_as_written: u64,
    /// ‖d1‖ > ν ‖(q̇, Π̇)‖².
    pub assumption4_state_bound: u64,
    /// ‖d2‖ > σ_TM χ_M.
    pub assumption5: u64,
    /// Steps checked.
    pub checked_steps: u64,
}

/// The monitor's section of a report (`monitor`).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct MonitorReport {
    /// The extremes and their widenings (when certified).
    pub envelope: Option<EnvelopeReport>,
    /// `lyapunov-ball`, `region-of-attraction` or `feature-error`.
    pub watches: &'static str,
    /// The law watched.
    pub law: &'static str,
    /// The guarantee it was watched under.
    pub guarantee: &'static str,
    /// What that guarantee says for this law.
    pub guarantee_note: String,
    /// What was watched, in words.
    pub note: String,
    /// Online assumption checks.
    pub violations: ViolationsReport,
    /// Every state change (up to the first 256).
    pub state_changes: Vec<StateChange>,
    /// State changes past those.
    pub state_changes_dropped: u64,
    /// `ok`, `warn` or `fault` at the end.
    pub final_state: &'static str,
    /// The first fault.
    pub fault: Option<Timed>,
    /// The safe hold.
    pub hold: Option<HoldReport>,
    /// `hold` or `alarm-only`.
    pub policy: &'static str,
    /// A serial arm with position limits: when a joint first came within
    /// the warn margin, and within the hold margin (null: never).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint_limits: Option<JointLimitsReport>,
}

/// The monitor's watch of the joints' position limits.
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct JointLimitsReport {
    /// The first step inside `supervisor.joint_limit_warn`.
    pub first_warn: Option<JointEvent>,
    /// The step inside `supervisor.joint_limit_hold`: the fault.
    pub at_hold: Option<JointEvent>,
    /// The first step above `supervisor.joint_velocity_warn` of a velocity
    /// limit.
    pub first_fast: Option<JointRate>,
    /// The first step above a velocity limit: the fault.
    pub too_fast: Option<JointRate>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::certificate::certify;
    use nalgebra::Vector2;

    /// The samples of a step with the SLAVE at `q` over a MASTER at rest in
    /// the same pose (features invalid: only the pose matters to the
    /// envelope).
    fn at(sc: &Scenario, q: Vector2<f64>) -> (PlantState, GroundTruth, Features) {
        let mut m = sc.master_trajectory().at(0.0);
        m.q = q;
        let tm = sc.target().motion(&m);
        let st = PlantState {
            q: vservo_shm_types::padded(&[q[0], q[1]]),
            ..Default::default()
        };
        let mut truth = GroundTruth::default();
        truth.pi[..4].copy_from_slice(tm.pi.as_slice());
        truth.pi_ddot[..4].copy_from_slice(tm.pi_ddot.as_slice());
        (st, truth, Features::default())
    }

    #[test]
    fn a_pose_beyond_the_extremes_widens_them_and_moves_the_balls() {
        let sc = Scenario::load("certified").unwrap();
        let cert = certify(&sc);
        let (r1, r2) = (cert.r1.unwrap(), cert.r2.unwrap());
        let q0 = sc.master_trajectory().at(0.0).q;
        let mut m = Monitor::new(&sc, &cert, Law::Simplified);
        let (st, truth, f) = at(&sc, q0);
        m.step(0.0, &st, &truth, &f);
        assert_eq!(m.widened, 0, "the nominal pose is inside its own extremes");
        // The nominal path keeps the elbow at 120°; 10° straighter, J_R is
        // closer to singular than anywhere on it.
        let (st, truth, f) = at(&sc, q0 + Vector2::new(0.0, -10f64.to_radians()));
        m.step(0.001, &st, &truth, &f);
        assert_eq!(m.widened, 1);
        let b = m.bounds.unwrap();
        assert!(b.gamma > cert.gamma, "γ {} → {}", cert.gamma, b.gamma);
        assert!(
            b.r1 > r1 && b.r2 < r2,
            "R1 {r1} → {}, R2 {r2} → {}",
            b.r1,
            b.r2
        );
        assert!(m.lost.is_none());
        // The same pose again is covered now.
        m.step(0.002, &st, &truth, &f);
        assert_eq!(m.widened, 1);
    }

    #[test]
    fn a_pose_that_leaves_no_bound_is_a_fault_and_a_hold() {
        let sc = Scenario::load("certified").unwrap();
        let cert = certify(&sc);
        let mut m = Monitor::new(&sc, &cert, Law::Simplified);
        // Nearly outstretched: σ_min(J_R) → 0, γ → 1 and ‖t‖∞ γ ≥ 1.
        let q = Vector2::new(0.0, 2f64.to_radians());
        let (st, truth, f) = at(&sc, q);
        let v = m.step(0.0, &st, &truth, &f);
        assert_eq!(m.lost.map(|(_, u)| u), Some(Unbounded::Hinf));
        assert_eq!(m.state(), State::Fault);
        assert_eq!(m.fault.map(|(_, r)| r), Some(Reason::EnvelopeLost));
        assert!(v.hold_now);
    }
}

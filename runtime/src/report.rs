//! The JSON reports as typed structs, built once by the runner that ran
//! and shared by `sim`, `run`, `sweep` and `bench`. The keys are a contract
//! scripts depend on: fields are added, never renamed or dropped. The
//! certificate's and the monitor's sections are written by their owners in
//! `vservo-safety`.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::metrics::Metrics;

/// What ran: the keys every report starts with.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Header {
    /// Scenario name.
    pub scenario: String,
    /// Control law.
    pub law: String,
    /// Feature set.
    pub feature_set: String,
    /// Where Π̇, Π̈ came from.
    pub target_motion: String,
    /// `pixels` or `ideal`.
    pub vision: String,
    /// A serial arm's depth source for J_R (`desired`, `pose`, `oracle`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub depth: Option<String>,
    /// `inprocess`, `lockstep` or `realtime`.
    pub mode: String,
    /// Maneuver time T (s).
    pub maneuver_time_s: f64,
    /// Feature-gap policy.
    pub gap_policy: String,
    /// Steps integrated.
    pub steps: u64,
    /// Wall-clock loop rate.
    pub steps_per_s: f64,
    /// Hash of every step's state and torque bits.
    pub trajectory_digest: String,
}

/// Tip error statistics (mm).
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct TipError {
    /// Largest.
    pub max: f64,
    /// Root mean square.
    pub rms: f64,
    /// At the last step.
    #[serde(rename = "final")]
    pub last: f64,
    /// Largest from `steady_from_s` on.
    pub steady_max: f64,
    /// Largest before `steady_from_s`.
    pub transient_max: f64,
    /// Where the steady part starts (s).
    pub steady_from_s: f64,
}

/// Feature error statistics (px).
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct FeatureError {
    /// Largest.
    pub max: f64,
    /// Root mean square.
    pub rms: f64,
    /// At the last valid step.
    #[serde(rename = "final")]
    pub last: f64,
}

/// The error metrics and counts of SPEC §7 that both loops share.
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct MetricsReport {
    /// Tip error (mm).
    pub tip_error_mm: TipError,
    /// Feature error (px).
    pub feature_error_px: FeatureError,
    /// Steps whose torque saturated.
    pub saturations: u64,
    /// Steps whose torque was the previous one held.
    pub held_torques: u64,
    /// Steps without valid features.
    pub invalid_features: u64,
    /// Steps observed.
    pub samples: u64,
    /// Frames dropped at the camera boundary.
    pub frames_dropped: u64,
    /// Non-finite torques the plant rejected.
    pub rejected_torques: u64,
    /// Longest run of steps without valid features (ms).
    pub longest_gap_ms: f64,
    /// A serial arm's smallest distance per joint to its nearer position
    /// limit over the run (rad; m for a prismatic joint; null for a joint
    /// without limits, negative beyond one).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Option<Vec<Option<f64>>>")]
    pub joint_limit_margin: Option<crate::metrics::JointMargins>,
    /// A serial arm's steps on a position stop, per joint.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Option<Vec<u64>>")]
    pub joint_stop_contacts: Option<crate::metrics::PerJoint>,
    /// A serial arm's steps at the torque limit, per joint.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Option<Vec<u64>>")]
    pub joint_saturations: Option<crate::metrics::PerJoint>,
    /// A redundant arm's self-motion (more joints than the camera's six
    /// degrees of freedom).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub self_motion: Option<SelfMotionReport>,
}

/// The joint motion of a redundant arm that leaves its camera still.
#[derive(
    Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
pub struct SelfMotionReport {
    /// Largest ‖N q̇‖ over the run (rad/s).
    pub largest_rate_rad_s: f64,
    /// Largest ‖∫ N q̇ dt‖, the posture's drift (rad).
    pub largest_drift_rad: f64,
    /// ‖∫ N q̇ dt‖ at the end (rad).
    pub final_drift_rad: f64,
}

impl From<&Metrics> for MetricsReport {
    fn from(m: &Metrics) -> Self {
        let mm = 1e3;
        Self {
            tip_error_mm: TipError {
                max: m.tip.max * mm,
                rms: m.tip.rms() * mm,
                last: m.tip.last * mm,
                steady_max: m.tip_steady.max * mm,
                transient_max: m.tip_transient.max * mm,
                steady_from_s: m.steady_from,
            },
            feature_error_px: FeatureError {
                max: m.feature.max,
                rms: m.feature.rms(),
                last: m.feature.last,
            },
            saturations: m.saturations,
            held_torques: m.held_torques,
            invalid_features: m.invalid_features,
            samples: m.samples,
            frames_dropped: m.frames_dropped,
            rejected_torques: m.rejected_torques,
            longest_gap_ms: m.longest_gap_steps as f64 * m.dt() * 1e3,
            joint_limit_margin: m.limits.map(|(_, margins)| margins),
            joint_stop_contacts: m.joint_counts.map(|c| crate::metrics::PerJoint {
                n: c.n,
                counts: c.stop_contacts,
            }),
            joint_saturations: m.joint_counts.map(|c| crate::metrics::PerJoint {
                n: c.n,
                counts: c.saturations,
            }),
            self_motion: m.self_motion.as_ref().map(|s| SelfMotionReport {
                largest_rate_rad_s: s.largest_rate,
                largest_drift_rad: s.largest_drift,
                final_drift_rad: s.final_drift(),
            }),
        }
    }
}

/// The safety sections: the certificate, ‖ψ‖ and the monitor.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SafetyReport {
    /// The certificate of Theorems 1–2 (or the failed assumption).
    pub certificate: vservo_safety::CertificateReport,
    /// ‖ψ‖ against the balls in force.
    pub psi: vservo_safety::PsiReport,
    /// The monitor: what it watched, its states, faults and the hold.
    pub monitor: vservo_safety::MonitorReport,
}

/// The report of `vservo sim`.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SimReport {
    /// What ran.
    #[serde(flatten)]
    pub header: Header,
    /// Errors and counts.
    #[serde(flatten)]
    pub metrics: MetricsReport,
    /// Certificate, ‖ψ‖, monitor (when monitored).
    #[serde(flatten)]
    pub safety: Option<SafetyReport>,
}

/// Latency percentiles (µs); all `null` with `count` 0 when nothing was
/// measured.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Serialize, serde::Deserialize, schemars::JsonSchema,
)]
pub struct Percentiles {
    /// Median.
    pub p50: Option<f64>,
    /// 99th percentile.
    pub p99: Option<f64>,
    /// 99.9th percentile.
    pub p999: Option<f64>,
    /// Largest.
    pub max: Option<f64>,
    /// Samples.
    pub count: u64,
}

/// A supervisor event of a run (`events[]`), tagged by `kind`.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// The safe hold was commanded.
    SafeHold {
        /// The stage that brakes.
        stage: String,
        /// Simulated time (s).
        t_s: f64,
        /// Why.
        reason: String,
    },
    /// A stage left with exit code 0 before the run ended.
    StageExit(StageGone),
    /// A stage died (non-zero exit or a signal).
    StageDied(StageGone),
    /// A stage stopped answering.
    StageHung {
        /// Which.
        stage: String,
        /// Simulated time (s).
        t_s: f64,
        /// How long its own output had not advanced (ms).
        detection_ms: f64,
        /// Not resumed: a hung stage ends the run.
        resumed_ms: Option<f64>,
    },
    /// A real-time stage kept the supervisor off its CPU; the watchdog put
    /// the stages back to time sharing.
    SupervisorStarved {
        /// Simulated time (s).
        t_s: f64,
        /// How long the supervisor's loop had not run (ms).
        starved_ms: f64,
        /// Stage threads moved off SCHED_FIFO.
        demoted_threads: u32,
    },
    /// The plant held the arm itself: no status from the supervisor came
    /// within the plant's limit (the supervisor was stopped, or kept off
    /// its CPU).
    SupervisorSilent {
        /// Simulated time of the first held step the supervisor read (s).
        t_s: f64,
        /// That step (the plant held at it or before: the supervisor's
        /// queues keep the newest 1024 steps).
        step: u64,
    },
    /// The network link to a stage on another host (Zenoh) was lost: its
    /// session closed, or it was silent past the lease.
    LinkLost {
        /// Which.
        stage: String,
        /// Simulated time (s).
        t_s: f64,
        /// Zenoh's lease: the longest a silent link is still trusted (ms).
        lease_ms: u64,
    },
    /// A stop signal: SIGINT, SIGTERM, SIGHUP, SIGUSR1 or SIGUSR2.
    Interrupted {
        /// The signal number.
        signal: i32,
        /// Simulated time (s).
        t_s: f64,
    },
}

/// A stage that left: [`Event::StageExit`] or [`Event::StageDied`].
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct StageGone {
    /// Which.
    pub stage: String,
    /// Simulated time (s).
    pub t_s: f64,
    /// Its exit code (128 + signal when killed).
    pub exit_code: i32,
    /// Upper bound of the time from its death to its detection (ms).
    pub detection_ms: f64,
    /// Time from detection until the loop moved again (restarts; ms).
    pub resumed_ms: Option<f64>,
    /// Set when the stage was restarted and the run resumed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub restarted: Option<bool>,
}

/// One stage process of a run (`processes[]`).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ProcessReport {
    /// plant, vision or controller.
    pub role: String,
    /// OS pid.
    pub pid: u32,
    /// Started by someone else (`run --external`): supervised, not spawned;
    /// its exit code is 0 when it said goodbye before it went, else 1.
    pub external: bool,
    /// An external stage over Zenoh, possibly on another host: watched by
    /// its liveliness token, not its pid (`pid` is the one it reported).
    pub remote: bool,
    /// Exit code, when it exited.
    pub exit_code: Option<i32>,
    /// CPU time of the process (s), from its last hello.
    pub cpu_s: Option<f64>,
    /// Scheduling policy as the kernel reported it once ready.
    pub sched: Option<String>,
    /// Its real-time priority.
    pub rt_priority: Option<i32>,
    /// Its resident memory over the run.
    pub rss_kb: RssReport,
    /// Page faults from step 200 of the loop to its end (None when the run
    /// ended before).
    pub page_faults: Option<PageFaults>,
}

/// Page faults of a process over the loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, schemars::JsonSchema)]
pub struct PageFaults {
    /// Minor: a page mapped without I/O.
    pub minor: u64,
    /// Major: a page read from disk.
    pub major: u64,
}

/// Resident memory of a process over a run (kB), sampled once a second:
/// growth after the first minute is a leak or an unbounded buffer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, schemars::JsonSchema)]
pub struct RssReport {
    /// The first sample.
    pub first: Option<u64>,
    /// The sample one minute into the run (None for shorter runs).
    pub at_1min: Option<u64>,
    /// The last sample.
    pub last: Option<u64>,
    /// The largest.
    pub max: Option<u64>,
    /// Samples taken.
    pub samples: u64,
}

impl RssReport {
    /// Takes a sample `secs` seconds into the run.
    pub fn add(&mut self, kb: u64, secs: f64) {
        self.first.get_or_insert(kb);
        if secs >= 60.0 {
            self.at_1min.get_or_insert(kb);
        }
        self.last = Some(kb);
        self.max = Some(self.max.map_or(kb, |m| m.max(kb)));
        self.samples += 1;
    }
}

/// The scheduling of the run (`sched`).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SchedReport {
    /// `--rt-priority`.
    pub requested_priority: i32,
    /// The supervisor loop's policy.
    pub supervisor: String,
    /// Its real-time priority (0 time-shared).
    pub supervisor_rt_priority: i32,
}

/// Per-hop latencies (`hops_us`).
#[derive(Debug, Clone, Copy, Default, Serialize, schemars::JsonSchema)]
pub struct HopsReport {
    /// Plant publish → vision receives the frame.
    pub camera: Percentiles,
    /// Vision receives → publishes features.
    pub vision: Percentiles,
    /// Vision publishes → controller receives.
    pub features: Percentiles,
    /// Controller receives → publishes torque.
    pub controller: Percentiles,
    /// Controller publishes → plant receives the torque.
    pub torque: Percentiles,
}

/// A run's Zenoh links.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ZenohReport {
    /// Every link was mutual TLS (`--zenoh-tls-*`), the router's access
    /// control on.
    pub tls: bool,
    /// Messages the router's access control refused, by kind (`put`,
    /// `declare_subscriber`, ...); empty on plain links, which have none.
    pub refused: BTreeMap<String, u64>,
}

/// The report of `vservo run`: the `sim` keys and what the processes add.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct RunReport {
    /// What ran.
    #[serde(flatten)]
    pub header: Header,
    /// Errors and counts.
    #[serde(flatten)]
    pub metrics: MetricsReport,
    /// Certificate, ‖ψ‖, monitor.
    #[serde(flatten)]
    pub safety: SafetyReport,
    /// The run instance.
    pub instance: String,
    /// iceoryx2, uds or zenoh.
    pub transport: String,
    /// Over Zenoh: whether the links were mutual TLS, and what the
    /// router's access control refused; null on the other transports.
    pub zenoh: Option<ZenohReport>,
    /// Whether the stages were pinned to CPUs.
    pub pinned: bool,
    /// Scheduling as it was.
    pub sched: SchedReport,
    /// The polling window (µs).
    pub spin_us: u64,
    /// Every step was handled.
    pub completed: bool,
    /// Ended by SIGINT or SIGTERM.
    pub interrupted: bool,
    /// The stage processes.
    pub processes: Vec<ProcessReport>,
    /// Samples each service published (the stages count their own and
    /// send the counts with every hello).
    pub messages: BTreeMap<String, u64>,
    /// Samples the supervisor read, per service.
    pub messages_read: BTreeMap<String, u64>,
    /// Samples from processes the run did not admit, per service: ignored
    /// by the supervisor (and by the stages, which take only the admitted
    /// stages' samples and the supervisor's commands).
    pub foreign_samples: BTreeMap<String, u64>,
    /// Plant publishes step k → Torque k in (the torques in time).
    pub latency_us: Percentiles,
    /// Plant publishes step k → controller publishes Torque k (every torque).
    pub torque_out_us: Percentiles,
    /// Per hop.
    pub hops_us: HopsReport,
    /// Realtime: how late the plant's ticks were.
    pub tick_lateness_us: Percentiles,
    /// Realtime: torques not in by the next tick.
    pub deadline_misses: u64,
    /// Realtime: the plant itself woke a period or more late.
    pub overruns: u64,
    /// Realtime: ticks it slept through.
    pub skipped_ticks: u64,
    /// Steps closed without a torque (realtime).
    pub incomplete_steps: u64,
    /// Resources of dead iceoryx2 nodes removed at start.
    pub cleaned_dead_nodes: u64,
    /// The supervisor's resident memory over the run.
    pub supervisor_rss_kb: RssReport,
    /// Supervisor events.
    pub events: Vec<Event>,
    /// Stages restarted.
    pub restarts: u32,
    /// The recording, when recorded.
    pub recording: Option<Recording>,
    /// What ended the run early.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The recording section of a run report.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Recording {
    /// The MCAP file.
    pub path: Option<String>,
    /// Messages written per channel.
    pub messages: BTreeMap<String, u64>,
    /// Messages the recorder's queue dropped.
    pub dropped: u64,
    /// Why the recording ended before the run did (a full disk, say): the
    /// file holds what was written until then, readable by `inspect` and
    /// `replay` as a recording cut short; `messages` is then empty.
    pub error: Option<String>,
}

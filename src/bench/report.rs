//! The bench report's types (`vservo bench --json`): what each row
//! measured, in the keys scripts read, with its JSON Schema derived from
//! them (`vservo report-schema --json bench`, docs/report.md).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use vservo_runtime::report::{Event, HopsReport, Percentiles};
use vservo_supervisor::launch::RunOutcome;

/// The whole benchmark of one `vservo bench` run.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct BenchReport {
    /// When it ran (UTC, ISO 8601).
    pub date: Option<String>,
    /// Where it ran.
    pub machine: Machine,
    /// Short durations (a smoke run).
    pub quick: bool,
    /// The compute floor: the loop in one process.
    pub inprocess: InprocessRow,
    /// The four-process lockstep loop over iceoryx2.
    pub iceoryx2: Iceoryx2Row,
    /// The same loop recorded to MCAP (every 20th frame, half size, lz4).
    pub recording: RecordedRow,
    /// The same, with uncompressed chunks.
    pub recording_uncompressed: RecordedRow,
    /// The four processes over Unix sockets, frames written whole.
    pub uds: TransportRow,
    /// iceoryx2 request–response round trips, waking on events.
    pub pingpong: PingPongs,
    /// The 64-byte round trip with both sides busy-polling.
    pub pingpong_polled: SmallPingPong,
    /// A cache-line ping-pong between two pinned processes: the hardware's
    /// own floor for a round trip through shared memory.
    pub hardware_floor: HardwareFloor,
    /// The same round trips over a Unix stream socket.
    pub uds_pingpong: PingPongs,
    /// The loop over Zenoh (null in a build without it).
    pub zenoh: Option<TransportRow>,
    /// Zenoh's round trips (null without Zenoh).
    pub zenoh_pingpong: Option<PingPongs>,
    /// The loop over Zenoh with mutual TLS and access control (null
    /// without Zenoh).
    pub zenoh_tls: Option<ZenohTlsRow>,
    /// Its small round trip (null without Zenoh).
    pub zenoh_tls_pingpong: Option<SmallPingPong>,
    /// The realtime 1 kHz loop.
    pub realtime: RealtimeRow,
    /// The same loop time-shared (null unless the realtime run had a
    /// real-time priority).
    pub realtime_time_shared: Option<SharedRow>,
    /// A timer loop without IPC for as long, where and as the plant runs.
    pub timer_floor: TimerFloor,
    /// Each process's CPU share in the realtime run (% of one CPU).
    pub cpu_percent: BTreeMap<String, f64>,
}

/// The machine the bench ran on.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Machine {
    /// CPUs this process may run on.
    pub cpus: usize,
    /// `/proc/sys/kernel/osrelease`.
    pub kernel: String,
    /// The first `model name` of `/proc/cpuinfo`.
    pub cpu_model: String,
}

/// How a loop row's run ended: a digest is comparable only when every step
/// was handled.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct RunEnd {
    /// Every step was handled.
    pub completed: bool,
    /// Steps the run had.
    pub steps: u64,
    /// The first supervisor event when it did not complete.
    pub first_event: Option<Event>,
    /// What ended it early.
    pub error: Option<String>,
}

impl RunEnd {
    /// How `r` ended.
    pub fn of(r: &vservo_runtime::report::RunReport) -> Self {
        Self {
            completed: r.completed,
            steps: r.header.steps,
            first_event: if r.completed {
                None
            } else {
                r.events.first().cloned()
            },
            error: r.error.clone(),
        }
    }
}

/// The in-process loop.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct InprocessRow {
    /// Steps per second of wall time.
    pub steps_per_s: f64,
    /// Steps run.
    pub steps: u64,
}

/// The four-process loop over iceoryx2.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Iceoryx2Row {
    /// Steps per second of wall time.
    pub steps_per_s: f64,
    /// Its speed over the in-process loop's.
    pub ratio_to_inprocess: f64,
    /// Plant publishes step k → Torque k in (µs).
    pub latency_us: Percentiles,
    /// Each hop's latency (µs).
    pub hops_us: HopsReport,
    /// CPU time of each stage process (s).
    pub cpu_s: BTreeMap<String, f64>,
    /// The polling window (µs).
    pub spin_us: u64,
    /// Its trajectory equals the in-process loop's, bit for bit.
    pub trajectory_digest_matches_inprocess: bool,
    /// How it ended.
    pub run_end: RunEnd,
    /// The p50s of the camera, features and torque hops, summed (µs).
    pub hop_p50_sum_us: f64,
}

impl Iceoryx2Row {
    /// The row of the lockstep run `r`, against the in-process loop's
    /// digest and speed.
    pub fn of(r: &RunOutcome, digest: &str, inprocess_sps: f64) -> Self {
        let sps = r.report.header.steps_per_s;
        let h = &r.report.hops_us;
        Self {
            steps_per_s: sps,
            ratio_to_inprocess: sps / inprocess_sps,
            latency_us: r.report.latency_us,
            hops_us: r.report.hops_us,
            cpu_s: r
                .report
                .processes
                .iter()
                .filter_map(|p| Some((p.role.clone(), p.cpu_s?)))
                .collect(),
            spin_us: r.report.spin_us,
            trajectory_digest_matches_inprocess: r.report.header.trajectory_digest == digest,
            run_end: RunEnd::of(&r.report),
            hop_p50_sum_us: [h.camera.p50, h.features.p50, h.torque.p50]
                .into_iter()
                .flatten()
                .sum(),
        }
    }
}

/// A loop over another transport (Unix sockets, Zenoh).
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct TransportRow {
    /// Steps per second of wall time.
    pub steps_per_s: f64,
    /// Plant publishes step k → Torque k in (µs).
    pub latency_us: Percentiles,
    /// Each hop's latency (µs).
    pub hops_us: HopsReport,
    /// Its trajectory equals the in-process loop's, bit for bit.
    pub trajectory_digest_matches_inprocess: bool,
    /// How it ended.
    pub run_end: RunEnd,
    /// iceoryx2's speed over this transport's.
    pub iceoryx2_speedup: f64,
}

impl TransportRow {
    /// The row of `r`, against the in-process digest and iceoryx2's speed.
    pub fn of(r: &RunOutcome, digest: &str, iceoryx2_sps: f64) -> Self {
        Self {
            steps_per_s: r.report.header.steps_per_s,
            latency_us: r.report.latency_us,
            hops_us: r.report.hops_us,
            trajectory_digest_matches_inprocess: r.report.header.trajectory_digest == digest,
            run_end: RunEnd::of(&r.report),
            iceoryx2_speedup: iceoryx2_sps / r.report.header.steps_per_s,
        }
    }
}

/// The loop over Zenoh with mutual TLS.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ZenohTlsRow {
    /// Steps per second of wall time.
    pub steps_per_s: f64,
    /// Plant publishes step k → Torque k in (µs).
    pub latency_us: Percentiles,
    /// Its trajectory equals the in-process loop's, bit for bit.
    pub trajectory_digest_matches_inprocess: bool,
    /// How it ended.
    pub run_end: RunEnd,
    /// The links were mutual TLS.
    pub tls: bool,
    /// Plain TCP's speed over TLS's (null without the plain row).
    pub tcp_over_tls_speed: Option<f64>,
}

impl ZenohTlsRow {
    /// The row of the TLS run `z`, beside the plain Zenoh run when there is one.
    pub fn of(z: &RunOutcome, plain: Option<&RunOutcome>, digest: &str) -> Self {
        let sps = z.report.header.steps_per_s;
        Self {
            steps_per_s: sps,
            latency_us: z.report.latency_us,
            trajectory_digest_matches_inprocess: z.report.header.trajectory_digest == digest,
            run_end: RunEnd::of(&z.report),
            tls: z.report.zenoh.as_ref().is_some_and(|s| s.tls),
            tcp_over_tls_speed: plain.map(|t| t.report.header.steps_per_s / sps),
        }
    }
}

/// A recorded loop.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct RecordedRow {
    /// Steps per second of wall time.
    pub steps_per_s: f64,
    /// Its speed over the unrecorded loop's.
    pub ratio_to_unrecorded: f64,
    /// Size of the recording.
    pub bytes: u64,
    /// Records the writer dropped.
    pub dropped: u64,
    /// lz4, zstd or none.
    pub compression: String,
    /// How it ended.
    pub run_end: RunEnd,
}

/// A round trip's figures.
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PingPong {
    /// Bytes each way.
    pub bytes: usize,
    /// Round-trip time (µs).
    pub rtt_us: Percentiles,
    /// The CPUs of the two sides, when pinned.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpus: Option<[usize; 2]>,
    /// How the sides wait, when not on events.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wake: Option<String>,
    /// The transport, when not iceoryx2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transport: Option<String>,
    /// Zenoh: tries it took (a failed one is tried again, up to three).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attempts: Option<u32>,
    /// Zenoh: why the failed tries failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failed_attempts: Option<Vec<String>>,
}

impl PingPong {
    /// `bytes` each way, with nothing else to say.
    pub fn new(bytes: usize, rtt_us: Percentiles) -> Self {
        Self {
            bytes,
            rtt_us,
            cpus: None,
            wake: None,
            transport: None,
            attempts: None,
            failed_attempts: None,
        }
    }
}

/// A small (64 B) and a frame-sized round trip.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct PingPongs {
    /// 64 bytes.
    pub small: PingPong,
    /// A camera frame: its header and 640 × 480 pixels.
    pub frame: PingPong,
}

/// The small round trip alone.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SmallPingPong {
    /// 64 bytes.
    pub small: PingPong,
}

/// Nanosecond percentiles.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct NsPercentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

/// The cache-line ping-pong.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct HardwareFloor {
    /// Round-trip time (ns).
    pub rtt_ns: NsPercentiles,
    /// Rounds measured.
    pub rounds: u64,
    /// Every round came back.
    pub complete: bool,
    /// The CPUs of the two sides.
    pub cpus: [usize; 2],
}

/// The timer loop without IPC.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct TimerFloor {
    /// Ticks.
    pub ticks: u64,
    /// Their period (ns).
    pub period_ns: u64,
    /// Ticks woken more than 1 ms late.
    pub late_over_1ms: u64,
    /// Ticks woken more than a period late.
    pub late_over_period: u64,
    /// Wake-up lateness (µs).
    pub lateness_us: Percentiles,
    /// The timer slack it ran with (ns).
    pub timer_slack_ns: u64,
    /// fifo or other.
    pub sched: String,
}

/// The realtime loop.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct RealtimeRow {
    /// Ticks (steps).
    pub ticks: u64,
    /// Torques that missed their tick.
    pub deadline_misses: u64,
    /// The plant's tick lateness (µs).
    pub lateness_us: Percentiles,
    /// Plant publishes step k → Torque k in (µs).
    pub latency_us: Percentiles,
    /// Wall time of the run (s).
    pub seconds: f64,
    /// Each process's scheduling (`fifo:P` or `other`).
    pub sched: BTreeMap<String, Option<String>>,
    /// Busy processes beside it.
    pub load_processes: u32,
}

/// The realtime loop time-shared.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SharedRow {
    /// Ticks (steps).
    pub ticks: u64,
    /// Torques that missed their tick.
    pub deadline_misses: u64,
    /// The plant's tick lateness (µs).
    pub lateness_us: Percentiles,
    /// Plant publishes step k → Torque k in (µs).
    pub latency_us: Percentiles,
}

/// `vservo bench --rates --json FILE`: the realtime loop at each rate.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct RatesReport {
    /// When it ran (UTC, ISO 8601).
    pub date: Option<String>,
    /// Where it ran.
    pub machine: Machine,
    /// One row per rate, in the order asked.
    pub rates: Vec<RateRow>,
}

/// The realtime loop at one rate, beside the timer alone at its period.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct RateRow {
    /// The loop's rate (Hz).
    pub rate_hz: f64,
    /// Ticks (steps).
    pub ticks: u64,
    /// The run reached its last step.
    pub completed: bool,
    /// Plant publishes step k → Torque k in (µs).
    pub latency_us: Percentiles,
    /// The plant's tick lateness (µs).
    pub tick_lateness_us: Percentiles,
    /// Torques that missed their tick.
    pub deadline_misses: u64,
    /// Ticks the plant itself woke for too late.
    pub overruns: u64,
    /// Ticks the timer alone woke more than a period late.
    pub floor_late_ticks: u64,
    /// Ticks of the timer alone.
    pub floor_ticks: u64,
    /// The timer's own wake-up lateness (µs).
    pub floor_lateness_us: Percentiles,
    /// The loop missed no more ticks than the timer alone was late for,
    /// plus one in 10 000.
    pub within_floor: bool,
    /// Each process's CPU share (% of one CPU).
    pub cpu_percent: BTreeMap<String, f64>,
    /// Each process's scheduling (`fifo:P` or `other`).
    pub sched: BTreeMap<String, Option<String>>,
}

/// `vservo bench --resolution --json FILE`: the loop at each camera size.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ResolutionsReport {
    /// When it ran (UTC, ISO 8601).
    pub date: Option<String>,
    /// Where it ran.
    pub machine: Machine,
    /// Two rows per size (without and with pixel noise), in the order asked.
    pub resolutions: Vec<ResolutionRow>,
}

/// The loop at one camera size, lockstep then realtime.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ResolutionRow {
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// Whether the pixels were noisy.
    pub noise: bool,
    /// The pixel noise σ (grey levels).
    pub noise_sigma: f64,
    /// The four-process lockstep loop's rate (steps/s).
    pub lockstep_steps_per_s: f64,
    /// Its latency, plant publishes step k → Torque k in (µs).
    pub lockstep_latency_us: Percentiles,
    /// Its trajectory digest is the in-process loop's.
    pub lockstep_digest_matches_inprocess: bool,
    /// The realtime loop's latency (µs).
    pub latency_us: Percentiles,
    /// The realtime loop's ticks.
    pub ticks: u64,
    /// Its torques that missed their tick.
    pub deadline_misses: u64,
    /// Each process's CPU share in the realtime run (% of one CPU).
    pub cpu_percent: BTreeMap<String, f64>,
}

/// `vservo bench --soak --json FILE`: the realtime loop for a long time.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SoakReport {
    /// When it ran (UTC, ISO 8601).
    pub date: Option<String>,
    /// Where it ran.
    pub machine: Machine,
    /// What the run showed.
    pub soak: SoakRow,
}

/// The soak run.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct SoakRow {
    /// Wall time of the run (s).
    pub seconds: f64,
    /// Ticks (steps).
    pub ticks: u64,
    /// The run reached its last step.
    pub completed: bool,
    /// Torques that missed their tick.
    pub deadline_misses: u64,
    /// Plant publishes step k → Torque k in (µs).
    pub latency_us: Percentiles,
    /// The recording's path (null: not recorded).
    pub recording: Option<String>,
    /// Its size (bytes).
    pub recording_bytes: Option<u64>,
    /// Each process's resident memory, the supervisor's too (kB).
    pub rss_kb: BTreeMap<String, vservo_runtime::report::RssReport>,
    /// Each one's growth from the first minute on (kB; null in a run shorter
    /// than a minute).
    pub growth_after_1min_kb: BTreeMap<String, Option<i64>>,
}

//! `vservo run`: the supervisor as launcher. It spawns plant, vision and
//! controller as processes of this same executable ([`stages`]), waits until
//! each is ready, starts the run, follows every step over the transport
//! ([`follow`]), records it, and stops everything at the end, on a fault or
//! on a signal.

mod follow;
mod gather;
mod latency;
mod stages;

pub use latency::percentiles_us;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow};
use vservo_ipc::{Depth, Inbox, Outbox};
use vservo_model::Scenario;
use vservo_runtime::Mode;
use vservo_runtime::exit::{EXIT_FAILURE, EXIT_OK, EXIT_SAFE_HOLD};
use vservo_runtime::metrics::Metrics;
use vservo_runtime::report::{
    Header, MetricsReport, ProcessReport, Recording, RunReport, SafetyReport, SchedReport,
};
use vservo_runtime::trace::Trace;
use vservo_runtime::{Observer, report};
use vservo_shm_types::{
    CMD_START, CameraFrame, Command as Cmd, Features, GroundTruth, Hello, PlantState, ROLE_PLANT,
    ServiceNames, SupervisorStatus, Torque, monotonic_ns,
};

use crate::record::{ImageOptions, Record, Recorder};
use follow::Follower;
use stages::{RunDir, Stage};

/// Everything `vservo run` was asked for.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// `--scenario` as given (passed on to the stages).
    pub scenario: String,
    /// `--law` as given.
    pub law: Option<String>,
    /// `--maneuver-time` as given.
    pub maneuver_time: Option<f64>,
    /// Further scenario overrides, passed on to every stage as given.
    pub forwarded: Vec<String>,
    /// Pacing.
    pub mode: Mode,
    /// Instance name: services live under `vservo/<instance>/`.
    pub instance: String,
    /// MCAP output.
    pub record: Option<PathBuf>,
    /// Image recording.
    pub images: ImageOptions,
    /// How long a stage may take to report ready.
    pub ready_timeout: Duration,
    /// Timer slack the stages request in realtime mode (ns).
    pub timer_slack_ns: u64,
    /// Keep the per-step series (for plots).
    pub keep_trace: bool,
    /// Pin the plant to one CPU and the other processes to another.
    pub pin: bool,
    /// Lockstep: µs the plant spins for a torque before blocking.
    pub spin_us: u64,
    /// Print a progress line to stderr every this many simulated seconds.
    pub progress_every: Option<f64>,
    /// A loop that does not advance for this long is a hung stage (fault).
    pub stall_timeout: Duration,
    /// The transport between the processes.
    pub transport: vservo_ipc::Transport,
    /// Restart a vision or controller stage that dies, and resume the run.
    pub restart: bool,
    /// Realtime SCHED_FIFO priority of the supervisor's loop; the stages get
    /// one (vision, controller) or two (plant) above it. 0: time sharing.
    pub rt_priority: i32,
    /// Extra arguments for the plant, vision and controller processes (a
    /// test build passes its stage misbehaviours here).
    pub stage_args: [Vec<String>; 3],
}

/// The default `--spin-us`: 200 µs of polling in lockstep, 100 µs before
/// the input is due in realtime (a timer wake-up on a VM is late by more than
/// 60 µs often enough to set the p99), and none in realtime on one CPU, where
/// a real-time stage that polls only keeps the stage it waits for off the CPU.
pub fn default_spin_us(mode: Mode) -> u64 {
    match mode {
        Mode::Lockstep => 200,
        Mode::Realtime if vservo_ipc::cpus() < 2 => 0,
        Mode::Realtime => 100,
    }
}

/// Puts the calling thread under `SCHED_FIFO` at `priority`, or says on
/// stderr that the system refused and the run goes on time-shared.
pub fn take_fifo(priority: i32) {
    if let Err(e) = vservo_ipc::set_fifo(priority) {
        eprintln!(
            "vservo: warning: SCHED_FIFO priority {priority} refused ({e}); running time-shared"
        );
    }
}

/// CPU of each role when pinning: the plant alone on the last CPU (it spins
/// for torques in lockstep), the chain vision → controller and the
/// supervisor on the one before, where their hand-offs are same-CPU
/// wake-ups.
pub fn cpu_of(role: u32) -> usize {
    // The machine's CPUs, not this process's affinity (the supervisor pins itself).
    let n = std::fs::read_to_string("/sys/devices/system/cpu/online")
        .ok()
        .and_then(|s| {
            s.trim()
                .rsplit(['-', ','])
                .next()
                .and_then(|v| v.parse::<usize>().ok())
        })
        .map_or(2, |last| last + 1)
        .max(2);
    if role == ROLE_PLANT { n - 1 } else { n - 2 }
}

/// The outcome of a run.
pub struct RunOutcome {
    /// The report (SPEC §7).
    pub report: RunReport,
    /// Process exit code.
    pub code: i32,
    /// Metrics.
    pub metrics: Metrics,
    /// Series, when kept.
    pub trace: Option<Trace>,
}

/// The supervisor's ports on the run's services.
pub struct Ports {
    state_in: Inbox<PlantState>,
    truth_in: Inbox<GroundTruth>,
    features_in: Inbox<Features>,
    torque_in: Inbox<Torque>,
    hello_in: Inbox<Hello>,
    /// Frames are read only to record them.
    frame_in: Option<Inbox<CameraFrame>>,
    command_out: Outbox<Cmd>,
    status_out: Outbox<SupervisorStatus>,
}

impl Ports {
    fn open(node: &vservo_ipc::IpcNode, names: &ServiceNames, frames: bool) -> Result<Self> {
        let d = Depth::Supervisor;
        Ok(Self {
            state_in: Inbox::open_polled(node, &names.plant_state, d)?,
            truth_in: Inbox::open_polled(node, &names.ground_truth, d)?,
            features_in: Inbox::open_polled(node, &names.features, d)?,
            torque_in: Inbox::open_polled(node, &names.torque, d)?,
            hello_in: Inbox::open(node, &names.hello, d)?,
            frame_in: match frames {
                true => Some(Inbox::open_polled(node, &names.camera_frame, d)?),
                false => None,
            },
            command_out: Outbox::open(node, &names.command)?,
            status_out: Outbox::open(node, &names.status)?,
        })
    }

    fn drain_events(&self) -> Result<()> {
        self.torque_in.drain_events()?;
        self.state_in.drain_events()?;
        self.truth_in.drain_events()?;
        self.features_in.drain_events()?;
        self.hello_in.drain_events()
    }
}

/// Sends the supervisor's commands, numbered, and records each.
pub struct Commander<'a> {
    out: &'a Outbox<Cmd>,
    seq: u64,
}

impl Commander<'_> {
    /// Sends command `kind` (a `CMD_*`) with its reason code.
    pub fn send(&mut self, kind: u32, reason: u32, rec: &mut Option<Recorder>) -> Result<()> {
        self.seq += 1;
        let c = Cmd {
            seq: self.seq,
            kind,
            reason,
        };
        self.out.send(&c)?;
        if let Some(r) = rec.as_mut() {
            r.push(Record::Command(c, monotonic_ns()));
        }
        Ok(())
    }
}

/// Runs the scenario in four processes.
pub fn run(sc: &Scenario, opts: &RunOptions) -> Result<RunOutcome> {
    // The supervisor pins itself for the run only.
    let affinity = vservo_ipc::Affinity::current();
    let sched = vservo_ipc::sched_of(0);
    let transport = vservo_ipc::transport();
    vservo_ipc::set_transport(opts.transport);
    let out = run_pinned(sc, opts);
    vservo_ipc::set_transport(transport);
    affinity.restore();
    // `bench` goes on in this thread under the policy it had.
    match sched {
        Some(p) if p.fifo => {
            let _ = vservo_ipc::set_fifo(p.priority);
        }
        _ => vservo_ipc::set_time_sharing(),
    }
    out
}

fn run_pinned(sc: &Scenario, opts: &RunOptions) -> Result<RunOutcome> {
    vservo_ipc::install_signal_handlers();
    if opts.pin {
        vservo_ipc::pin_to_cpu(cpu_of(vservo_shm_types::ROLE_VISION));
    }
    let law = match opts.law.as_deref() {
        Some(l) => vservo_model::Law::parse(l).ok_or_else(|| anyhow!("unknown law `{l}`"))?,
        None => sc.controller.law,
    };
    let observer = Observer::new(sc, law, opts.keep_trace, true);
    let node = vservo_ipc::node("vservo-supervisor")?;
    let cleaned = vservo_ipc::cleanup_dead_nodes(&node);
    let ports = Ports::open(
        &node,
        &ServiceNames::new(&opts.instance),
        opts.record.is_some(),
    )?;
    let dir = RunDir::create(&opts.instance)?;
    let mut recorder = start_recorder(sc, opts)?;
    let mut cmd = Commander {
        out: &ports.command_out,
        seq: 0,
    };
    let mut stages: Vec<Stage> = Vec::new();
    let started = start_stages(opts, &dir, &ports, &mut stages, &mut recorder);
    if let Err(e) = started {
        stages::shutdown(&mut stages, &mut cmd, &mut recorder);
        if let Some(r) = recorder {
            let _ = r.finish();
        }
        return Err(e);
    }
    // The supervisor's own loop goes real-time last: the stages and the
    // recorder thread were started time-shared.
    let supervisor_sched = if opts.rt_priority > 0 {
        take_fifo(opts.rt_priority);
        vservo_ipc::sched_of(0)
    } else {
        None
    };
    cmd.send(CMD_START, 0, &mut recorder)?;
    announce(opts, sc.steps(), &stages);
    let t_start = Instant::now();
    let mut f = Follower::new(sc, opts, &dir.0, observer);
    let ending = f.follow(&ports, &mut stages, &mut cmd, &mut recorder)?;
    let wall = t_start.elapsed().as_secs_f64();
    stages::shutdown(&mut stages, &mut cmd, &mut recorder);
    follow::take_late_hellos(&ports, &mut stages, &mut recorder)?;
    let recording = match recorder {
        Some(r) => {
            let dropped = r.dropped;
            Some(Recording {
                path: opts.record.as_ref().map(|p| p.display().to_string()),
                messages: r.finish()?,
                dropped,
            })
        }
        None => None,
    };
    if opts.transport == vservo_ipc::Transport::Uds {
        vservo_ipc::remove_uds_folders(&opts.instance);
    }
    let held = f
        .observer
        .monitor
        .as_ref()
        .is_some_and(|(_, m)| m.hold_at.is_some());
    // A run that engaged the safe hold ended in a fault (3), whatever caused it.
    let code = if held {
        EXIT_SAFE_HOLD
    } else if ending.error.is_some()
        || ending.interrupted
        || !follow::all_clean(&stages)
        || !f.completed()
    {
        EXIT_FAILURE
    } else {
        EXIT_OK
    };
    let context = ReportContext {
        sc,
        opts,
        law,
        stages: &stages,
        supervisor_sched,
        wall,
        cleaned,
        recording,
        ending,
    };
    let report = build_report(&f, context);
    Ok(RunOutcome {
        report,
        code,
        metrics: f.observer.metrics,
        trace: f.observer.trace,
    })
}

/// Spawns the three stages and waits until each is ready.
fn start_stages(
    opts: &RunOptions,
    dir: &RunDir,
    ports: &Ports,
    stages: &mut Vec<Stage>,
    recorder: &mut Option<Recorder>,
) -> Result<()> {
    for (role, name) in stages::ROLES {
        stages.push(stages::spawn(opts, &dir.0, role, name)?);
    }
    stages::wait_ready(stages, &ports.hello_in, recorder, opts.ready_timeout)
}

fn start_recorder(sc: &Scenario, opts: &RunOptions) -> Result<Option<Recorder>> {
    let Some(p) = &opts.record else {
        return Ok(None);
    };
    let mut meta = BTreeMap::new();
    meta.insert("scenario".into(), sc.name.clone());
    meta.insert("mode".into(), opts.mode.name().into());
    meta.insert("instance".into(), opts.instance.clone());
    Ok(Some(Recorder::start(p, opts.images, meta)?))
}

fn announce(opts: &RunOptions, steps: u64, stages: &[Stage]) {
    eprintln!(
        "vservo: run started: instance {}, mode {}, {} steps, stages {}",
        opts.instance,
        opts.mode.name(),
        steps,
        stages
            .iter()
            .map(|s| format!("{}={}", s.name, s.child.id()))
            .collect::<Vec<_>>()
            .join(" ")
    );
}

/// What the report needs beyond the follower's own state.
struct ReportContext<'a> {
    sc: &'a Scenario,
    opts: &'a RunOptions,
    law: vservo_model::Law,
    stages: &'a [Stage],
    supervisor_sched: Option<vservo_ipc::Sched>,
    wall: f64,
    cleaned: u64,
    recording: Option<Recording>,
    ending: follow::Ending,
}

fn build_report(f: &Follower, c: ReportContext) -> RunReport {
    let (sc, opts) = (c.sc, c.opts);
    let info = vservo_controller::ControllerInfo::of(sc, c.law);
    let next = f.gather.next;
    let (certificate, monitor) = f.observer.monitor.as_ref().expect("monitored");
    let (psi, mon) = monitor.to_json();
    let misses = c
        .stages
        .iter()
        .find(|s| s.role == ROLE_PLANT)
        .and_then(|s| s.last_hello)
        .map_or(0, |h| h.deadline_misses);
    RunReport {
        header: Header {
            scenario: sc.name.clone(),
            law: info.law.name().into(),
            feature_set: info.feature_set.name().into(),
            target_motion: info.target_motion.into(),
            vision: "pixels".into(),
            mode: opts.mode.name().into(),
            maneuver_time_s: sc.master.maneuver_time,
            gap_policy: sc.controller.gap_policy.name().into(),
            steps: next.saturating_sub(1),
            steps_per_s: next as f64 / c.wall,
            trajectory_digest: f.observer.digest.hex(),
        },
        metrics: MetricsReport::from(&f.observer.metrics),
        safety: SafetyReport {
            certificate: certificate.to_json(),
            psi,
            monitor: mon,
        },
        instance: opts.instance.clone(),
        transport: opts.transport.name().into(),
        pinned: opts.pin,
        sched: SchedReport {
            requested_priority: opts.rt_priority,
            supervisor: c.supervisor_sched.map_or("other", |p| p.name()).into(),
            supervisor_rt_priority: c.supervisor_sched.map_or(0, |p| p.priority),
        },
        spin_us: opts.spin_us,
        completed: f.completed(),
        interrupted: c.ending.interrupted,
        processes: c.stages.iter().map(process_report).collect(),
        messages: f.gather.counts.clone(),
        latency_us: f.latency.loop_us(),
        torque_out_us: f.latency.torque_out_us(),
        hops_us: f.latency.hops_us(),
        tick_lateness_us: f.latency.lateness_us(),
        deadline_misses: misses,
        overruns: f.latency.overruns,
        skipped_ticks: f.latency.skipped_ticks,
        incomplete_steps: f.incomplete_steps,
        cleaned_dead_nodes: c.cleaned,
        events: f.events.clone(),
        restarts: f.restarts,
        recording: c.recording,
        error: c.ending.error,
    }
}

fn process_report(s: &Stage) -> ProcessReport {
    ProcessReport {
        role: s.name.into(),
        pid: s.child.id(),
        exit_code: s.exit,
        cpu_s: s.last_hello.map(|h| h.cpu_ns as f64 * 1e-9),
        sched: s.sched.map(|p| p.name().into()),
        rt_priority: s.sched.map(|p| p.priority),
    }
}

/// The report as JSON.
pub fn report_json(r: &RunReport) -> serde_json::Value {
    report::to_json(r)
}

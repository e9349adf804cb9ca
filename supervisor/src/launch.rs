//! `vservo run`: the supervisor as launcher. It spawns plant, vision and
//! controller as processes of this same executable, waits until each is
//! ready, starts the run, follows every step over iceoryx2, records it, and
//! shuts everything down in order at the end, on a fault or on a signal.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use hdrhistogram::Histogram;
use serde_json::{Value, json};
use vservo_ipc::{Depth, Inbox, Outbox};
use vservo_model::Scenario;
use vservo_runtime::Mode;
use vservo_shm_types::{
    CMD_HOLD, CMD_RELEASE, CMD_RESYNC, CMD_START, CMD_STOP, CameraFrame, Command as Cmd, Features,
    GroundTruth, HELLO_READY, Hello, PROTOCOL_VERSION, PlantState, ROLE_CONTROLLER, ROLE_PLANT,
    ROLE_VISION, ServiceNames, Torque, monotonic_ns,
};

use crate::record::{ImageOptions, Record, Recorder};
use vservo_runtime::Observer;
use vservo_runtime::metrics::Metrics;
use vservo_runtime::trace::Trace;
use vservo_shm_types::SupervisorStatus;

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

/// Index of a role in [`ROLES`] and [`RunOptions::stage_args`].
fn role_index(role: u32) -> usize {
    ROLES
        .iter()
        .position(|(r, _)| *r == role)
        .expect("a stage role")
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

/// Restarts of dead stages allowed in one run.
const MAX_RESTARTS: u32 = 3;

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
    pub report: Value,
    /// Process exit code.
    pub code: i32,
    /// Metrics.
    pub metrics: Metrics,
    /// Series, when kept.
    pub trace: Option<Trace>,
}

const ROLES: [(u32, &str); 3] = [
    (ROLE_PLANT, "plant"),
    (ROLE_VISION, "vision"),
    (ROLE_CONTROLLER, "controller"),
];

struct Stage {
    role: u32,
    name: &'static str,
    child: Child,
    stderr_path: PathBuf,
    exit: Option<i32>,
    ready: bool,
    last_hello: Option<Hello>,
    /// The scheduling policy it runs under, read once it is ready.
    sched: Option<vservo_ipc::Sched>,
}

impl Stage {
    fn poll_exit(&mut self) -> Option<i32> {
        if self.exit.is_none()
            && let Ok(Some(st)) = self.child.try_wait()
        {
            use std::os::unix::process::ExitStatusExt;
            self.exit = Some(st.code().unwrap_or_else(|| 128 + st.signal().unwrap_or(0)));
        }
        self.exit
    }
}

/// A stage's stderr log: its last `n` bytes, preceded by its first lines
/// when it is longer (a panic message comes before its backtrace).
fn tail(path: &Path, n: u64) -> String {
    let Ok(mut f) = File::open(path) else {
        return String::new();
    };
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    let mut head = String::new();
    if len > n {
        let mut buf = vec![0u8; 600];
        let k = f.read(&mut buf).unwrap_or(0);
        head = String::from_utf8_lossy(&buf[..k])
            .lines()
            .take(4)
            .collect::<Vec<_>>()
            .join("\n");
        head.push_str("\n[…]\n");
    }
    let _ = f.seek(SeekFrom::Start(len.saturating_sub(n)));
    let mut s = String::new();
    let _ = f.read_to_string(&mut s);
    format!("{head}{}", s.trim())
}

fn spawn(opts: &RunOptions, run_dir: &Path, role: u32, name: &'static str) -> Result<Stage> {
    let exe = std::env::current_exe().context("locating the vservo executable")?;
    let stderr_path = run_dir.join(format!("{name}.stderr"));
    let err = File::create(&stderr_path)?;
    let mut cmd = Command::new(exe);
    cmd.arg(name)
        .args([
            "--instance",
            &opts.instance,
            "--scenario",
            &opts.scenario,
            "--mode",
            opts.mode.name(),
        ])
        .args(["--parent", &std::process::id().to_string()])
        .args(["--timer-slack-ns", &opts.timer_slack_ns.to_string()])
        .env("VSERVO_TRANSPORT", opts.transport.name())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        // Own process group: a terminal's Ctrl-C reaches the supervisor
        // alone, which then stops the stages in order.
        .process_group(0);
    if let Some(l) = &opts.law {
        cmd.args(["--law", l]);
    }
    if opts.pin {
        cmd.args(["--cpu", &cpu_of(role).to_string()]);
    }
    if opts.rt_priority > 0 {
        let above = if role == ROLE_PLANT { 2 } else { 1 };
        cmd.args(["--rt-priority", &(opts.rt_priority + above).to_string()]);
    }
    cmd.args(&opts.forwarded);
    cmd.args(["--spin-us", &opts.spin_us.to_string()]);
    if let Some(t) = opts.maneuver_time {
        cmd.args(["--maneuver-time", &t.to_string()]);
    }
    cmd.args(&opts.stage_args[role_index(role)]);
    let child = cmd
        .spawn()
        .with_context(|| format!("spawning the {name} stage"))?;
    Ok(Stage {
        role,
        name,
        child,
        stderr_path,
        exit: None,
        ready: false,
        last_hello: None,
        sched: None,
    })
}

/// The folder of the stages' stderr files, removed however the run ends
/// (their tails are copied into any error first).
struct RunDir(PathBuf);

impl RunDir {
    fn create(instance: &str) -> Result<RunDir> {
        let d = std::env::temp_dir().join(format!("vservo-{instance}-{}", std::process::id()));
        std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
        Ok(RunDir(d))
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Per-hop latency histograms (ns).
struct Latency {
    loop_: Histogram<u64>,
    /// Plant publish → controller publish, for every torque, late ones too
    /// (`loop_` only sees the torques the plant took in time).
    torque_out: Histogram<u64>,
    camera: Histogram<u64>,
    vision: Histogram<u64>,
    features: Histogram<u64>,
    controller: Histogram<u64>,
    torque: Histogram<u64>,
    lateness: Histogram<u64>,
}

fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid bounds")
}

/// Percentiles in µs.
pub fn percentiles_us(h: &Histogram<u64>) -> Value {
    if h.is_empty() {
        return json!({"p50": null, "p99": null, "p999": null, "max": null, "count": 0});
    }
    let us = |v: u64| v as f64 / 1e3;
    json!({
        "p50": us(h.value_at_quantile(0.5)),
        "p99": us(h.value_at_quantile(0.99)),
        "p999": us(h.value_at_quantile(0.999)),
        "max": us(h.max()),
        "count": h.len(),
    })
}

fn rec(h: &mut Histogram<u64>, from: u64, to: u64) {
    if from != 0 && to >= from {
        let _ = h.record((to - from).max(1));
    }
}

/// Samples of one step, gathered as they arrive.
#[derive(Clone, Copy, Default)]
struct Slot {
    step: u64,
    state: Option<PlantState>,
    truth: Option<GroundTruth>,
    features: Option<Features>,
    torque: Option<Torque>,
}

const RING: usize = 8192;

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
        vservo_ipc::pin_to_cpu(cpu_of(ROLE_VISION));
    }
    let node = vservo_ipc::node("vservo-supervisor")?;
    let cleaned = vservo_ipc::cleanup_dead_nodes(&node);
    let names = ServiceNames::new(&opts.instance);
    let state_in = Inbox::<PlantState>::open_polled(&node, &names.plant_state, Depth::Supervisor)?;
    let truth_in =
        Inbox::<GroundTruth>::open_polled(&node, &names.ground_truth, Depth::Supervisor)?;
    let features_in = Inbox::<Features>::open_polled(&node, &names.features, Depth::Supervisor)?;
    let torque_in = Inbox::<Torque>::open_polled(&node, &names.torque, Depth::Supervisor)?;
    let hello_in = Inbox::<Hello>::open(&node, &names.hello, Depth::Supervisor)?;
    // Frames are read only to record them.
    let frame_in = match &opts.record {
        Some(_) => Some(Inbox::<CameraFrame>::open_polled(
            &node,
            &names.camera_frame,
            Depth::Supervisor,
        )?),
        None => None,
    };
    let command_out = Outbox::<Cmd>::open(&node, &names.command)?;
    let status_out = Outbox::<SupervisorStatus>::open(&node, &names.status)?;
    let law = match opts.law.as_deref() {
        Some(l) => vservo_model::Law::parse(l).ok_or_else(|| anyhow!("unknown law `{l}`"))?,
        None => sc.controller.law,
    };
    let mut observer = Observer::new(sc, law, opts.keep_trace, true);

    let dir = RunDir::create(&opts.instance)?;
    let run_dir = dir.0.as_path();
    let mut recorder = match &opts.record {
        Some(p) => {
            let mut meta = BTreeMap::new();
            meta.insert("scenario".into(), sc.name.clone());
            meta.insert("mode".into(), opts.mode.name().into());
            meta.insert("instance".into(), opts.instance.clone());
            Some(Recorder::start(p, opts.images, meta)?)
        }
        None => None,
    };
    let mut cmd_seq = 0u64;
    let mut send_cmd = |kind: u32, reason: u32, rec: &mut Option<Recorder>| -> Result<()> {
        cmd_seq += 1;
        let c = Cmd {
            seq: cmd_seq,
            kind,
            reason,
        };
        command_out.send(&c)?;
        if let Some(r) = rec.as_mut() {
            r.push(Record::Command(c, monotonic_ns()));
        }
        Ok(())
    };

    let mut stages = Vec::new();
    for (role, name) in ROLES {
        match spawn(opts, run_dir, role, name) {
            Ok(s) => stages.push(s),
            Err(e) => {
                shutdown(&mut stages, &mut send_cmd, &mut recorder);
                return Err(e);
            }
        }
    }

    // Wait until each stage reports ready.
    let started = Instant::now();
    let mut failure: Option<anyhow::Error> = None;
    while failure.is_none() && !stages.iter().all(|s| s.ready) {
        hello_in.wait(Duration::from_millis(10))?;
        while let Some(h) = hello_in.take()? {
            if let Some(r) = recorder.as_mut() {
                r.push(Record::Hello(h));
            }
            if let Some(s) = stages.iter_mut().find(|s| s.role == h.role) {
                if h.protocol != PROTOCOL_VERSION {
                    failure = Some(anyhow!(
                        "stage {} speaks protocol {}, expected {PROTOCOL_VERSION}",
                        s.name,
                        h.protocol
                    ));
                }
                if h.state == HELLO_READY {
                    s.ready = true;
                    s.sched = vservo_ipc::sched_of(s.child.id());
                }
            }
        }
        for s in stages.iter_mut() {
            if !s.ready
                && let Some(code) = s.poll_exit()
            {
                failure = Some(anyhow!(
                    "stage {} exited with code {code} before it was ready; its stderr ends:\n{}",
                    s.name,
                    tail(&s.stderr_path, 2000)
                ));
            }
        }
        if vservo_ipc::stop_requested() {
            failure = Some(anyhow!("interrupted while starting the stages"));
        }
        if failure.is_none() && started.elapsed() > opts.ready_timeout {
            let s = stages.iter().find(|s| !s.ready).expect("one is not ready");
            failure = Some(anyhow!(
                "stage {} did not report ready within {:?}; its stderr ends:\n{}",
                s.name,
                opts.ready_timeout,
                tail(&s.stderr_path, 2000)
            ));
        }
    }
    if let Some(e) = failure {
        shutdown(&mut stages, &mut send_cmd, &mut recorder);
        if let Some(r) = recorder {
            let _ = r.finish();
        }
        return Err(e);
    }

    // The run.
    let info = vservo_controller::ControllerInfo::of(sc, law);
    let steps = sc.steps();
    let dt = sc.dt();
    let mut lat = Latency {
        loop_: hist(),
        torque_out: hist(),
        camera: hist(),
        vision: hist(),
        features: hist(),
        controller: hist(),
        torque: hist(),
        lateness: hist(),
    };
    let progress_steps = opts
        .progress_every
        .map(|s| ((s / dt).round() as u64).max(1));
    let mut ring = vec![Slot::default(); RING];
    let mut counts: BTreeMap<&str, u64> = BTreeMap::new();
    let mut next = 0u64;
    let mut incomplete_steps = 0u64;
    let (mut overruns, mut skipped_ticks) = (0u64, 0u64);
    let period_ns = (dt * 1e9).round() as u64;
    let mut prev_state: Option<PlantState> = None;
    let mut prev_torque: Option<Torque> = None;
    let mut events: Vec<Value> = Vec::new();
    let mut outcome_error: Option<String> = None;
    let mut interrupted = false;
    let mut plant_done = false;
    let mut restarts = 0u32;
    // (event index, detection time, step): filled in when the loop moves again.
    let mut resume_pending: Option<(usize, Instant, u64)> = None;
    // Newest step seen of PlantState, Features and Torque, and when it last moved.
    let mut newest: [(Option<u64>, Instant); 3] = [(None, Instant::now()); 3];
    let (mut seen_state, mut seen_features, mut seen_torque): (
        Option<u64>,
        Option<u64>,
        Option<u64>,
    ) = (None, None, None);
    // The supervisor's own loop goes real-time last: the stages and the
    // recorder thread were started time-shared.
    let supervisor_sched = if opts.rt_priority > 0 {
        take_fifo(opts.rt_priority);
        vservo_ipc::sched_of(0)
    } else {
        None
    };
    send_cmd(CMD_START, 0, &mut recorder)?;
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
    let t_start = Instant::now();
    let mut last_liveness = Instant::now();
    'run: loop {
        // The supervisor follows the loop in batches: it wakes at most once
        // a millisecond (or on a stage's hello) instead of on every step, so
        // it does not take CPU time from the stages on a two-core machine.
        // Its queues hold a thousand samples per service.
        hello_in.wait(Duration::from_millis(1))?;
        torque_in.drain_events()?;
        state_in.drain_events()?;
        truth_in.drain_events()?;
        features_in.drain_events()?;
        hello_in.drain_events()?;
        macro_rules! gather {
            ($inbox:expr, $field:ident, $key:expr, $variant:ident, $seen:ident) => {
                while let Some(v) = $inbox.take()? {
                    *counts.entry($key).or_insert(0) += 1;
                    $seen = Some($seen.map_or(v.step, |s: u64| s.max(v.step)));
                    if v.step >= next {
                        let slot = &mut ring[(v.step % RING as u64) as usize];
                        if slot.step != v.step {
                            *slot = Slot {
                                step: v.step,
                                ..Slot::default()
                            };
                        }
                        slot.$field = Some(v);
                    }
                    if let Some(r) = recorder.as_mut() {
                        r.push(Record::$variant(v));
                    }
                }
            };
        }
        let mut seen_truth: Option<u64> = None;
        gather!(state_in, state, "plant/state", State, seen_state);
        gather!(truth_in, truth, "plant/truth", Truth, seen_truth);
        gather!(
            features_in,
            features,
            "vision/features",
            Features,
            seen_features
        );
        gather!(torque_in, torque, "controller/torque", Torque, seen_torque);
        let _ = seen_truth;
        if let Some(frames) = &frame_in {
            while let Some(f) = frames.receive()? {
                *counts.entry("camera/frame").or_insert(0) += 1;
                if let Some(r) = recorder.as_mut() {
                    r.push_frame(f.payload());
                }
            }
        }
        while let Some(h) = hello_in.take()? {
            *counts.entry("hello").or_insert(0) += 1;
            if let Some(s) = stages.iter_mut().find(|s| s.role == h.role) {
                s.last_hello = Some(h);
            }
            if let Some(r) = recorder.as_mut() {
                r.push(Record::Hello(h));
            }
        }
        // Handle complete steps in order. In realtime a step may stay
        // incomplete (its torque missed the deadline and the controller
        // moved on); it is closed once the plant is far past it.
        loop {
            let slot = ring[(next % RING as u64) as usize];
            let complete = slot.step == next
                && slot.state.is_some()
                && slot.truth.is_some()
                && slot.features.is_some()
                && slot.torque.is_some();
            let newest = ring[((next + 256) % RING as u64) as usize];
            let stale = plant_done || (newest.step == next + 256 && newest.state.is_some());
            if !(complete
                || (stale && slot.step == next && slot.state.is_some() && slot.truth.is_some()))
            {
                break;
            }
            let state = slot.state.expect("checked");
            let truth = slot.truth.expect("checked");
            let features = slot.features.unwrap_or_default();
            let torque = match slot.torque {
                Some(t) => t,
                None => {
                    incomplete_steps += 1;
                    Torque {
                        step: next,
                        held: 1,
                        ..Torque::default()
                    }
                }
            };
            let t = next as f64 * dt;
            let verdict = observer
                .observe(&state, &truth, &features, &torque)
                .expect("the supervisor always monitors");
            let monitor = observer.monitor().expect("monitored");
            status_out.send_quiet(&verdict.status)?;
            if let Some(r) = recorder.as_mut() {
                r.push(Record::Status(verdict.status));
            }
            if verdict.hold_now {
                let why = monitor.fault.map_or("fault", |(_, r)| r.text());
                events
                    .push(json!({"kind": "safe_hold", "stage": "plant", "t_s": t, "reason": why}));
                if let Some(r) = recorder.as_mut() {
                    r.push(Record::Event {
                        t_ns: monotonic_ns(),
                        kind: "safe_hold".into(),
                        detail: format!("{why} at t = {t:.3} s (step {next})"),
                    });
                }
                send_cmd(CMD_HOLD, verdict.status.reason, &mut recorder)?;
            }
            if let Some(p) = prev_state
                && state.torque_rx_ns != 0
            {
                rec(&mut lat.loop_, p.t_pub_ns, state.torque_rx_ns);
                if let Some(pt) = prev_torque.filter(|pt| pt.step == p.step) {
                    rec(&mut lat.torque, pt.t_ctrl_ns, state.torque_rx_ns);
                }
            }
            // The torque of the last sample is never applied.
            if state.step < steps {
                rec(&mut lat.torque_out, state.t_pub_ns, torque.t_ctrl_ns);
            }
            rec(&mut lat.camera, state.t_pub_ns, features.t_frame_rx_ns);
            rec(
                &mut lat.vision,
                features.t_frame_rx_ns,
                features.t_vision_ns,
            );
            rec(
                &mut lat.features,
                features.t_vision_ns,
                torque.t_features_rx_ns,
            );
            rec(
                &mut lat.controller,
                torque.t_features_rx_ns,
                torque.t_ctrl_ns,
            );
            if state.tick_ns != 0 {
                rec(&mut lat.lateness, state.tick_ns, state.t_pub_ns);
                // The plant woke a period or more late: the machine stalled
                // it, and it moved its schedule on by the ticks it slept
                // through.
                let late = state.t_pub_ns.saturating_sub(state.tick_ns);
                if late >= period_ns {
                    overruns += 1;
                    skipped_ticks += late / period_ns;
                }
            }
            prev_state = Some(state);
            prev_torque = slot.torque;
            if let Some((i, t, k)) = resume_pending
                && next > k
                && slot.torque.is_some()
            {
                events[i]["resumed_ms"] = json!(t.elapsed().as_secs_f64() * 1e3);
                events[i]["restarted"] = json!(true);
                resume_pending = None;
            }
            if let Some(every) = progress_steps
                && next > 0
                && next.is_multiple_of(every)
            {
                eprintln!(
                    "vservo: t = {:.3} s, step {next} of {steps}",
                    next as f64 * dt
                );
            }
            next += 1;
            if state.last != 0 || next > steps {
                break 'run;
            }
        }
        if last_liveness.elapsed() >= Duration::from_millis(1) {
            // The stage was seen alive at the previous check: the detection
            // time is at most the time since then.
            let since_check_ms = last_liveness.elapsed().as_secs_f64() * 1e3;
            last_liveness = Instant::now();
            for s in stages.iter_mut() {
                if s.role == ROLE_PLANT
                    && s.poll_exit() == Some(0)
                    && s.last_hello
                        .is_some_and(|h| h.state == vservo_shm_types::HELLO_EXIT && h.step >= steps)
                {
                    // A plant that finished the run leaves on its own; the
                    // supervisor drains what is still queued.
                    plant_done = true;
                    continue;
                }
                if let Some(code) = s.poll_exit() {
                    let t_ns = monotonic_ns();
                    let t_detect = Instant::now();
                    let detail = format!("stage {} exited with code {code} at step {next}", s.name);
                    events.push(json!({
                        "kind": if code == 0 { "stage_exit" } else { "stage_died" },
                        "stage": s.name,
                        "t_s": next as f64 * dt,
                        "exit_code": code,
                        "detection_ms": since_check_ms,
                        "resumed_ms": null,
                    }));
                    if let Some(r) = recorder.as_mut() {
                        r.push(Record::Event {
                            t_ns,
                            kind: "stage_exit".into(),
                            detail: detail.clone(),
                        });
                    }
                    if opts.restart && s.role != ROLE_PLANT && restarts < MAX_RESTARTS {
                        // Hold the arm, start the stage again, have the plant
                        // publish the step the dead stage missed, release.
                        restarts += 1;
                        send_cmd(CMD_HOLD, 1, &mut recorder)?;
                        let fresh = spawn(opts, run_dir, s.role, s.name)?;
                        *s = fresh;
                        let t0 = Instant::now();
                        while !s.ready {
                            hello_in.wait(Duration::from_millis(5))?;
                            while let Some(h) = hello_in.take()? {
                                if h.role == s.role && h.state == HELLO_READY {
                                    s.ready = true;
                                    s.sched = vservo_ipc::sched_of(s.child.id());
                                }
                            }
                            if let Some(c) = s.poll_exit() {
                                return Err(anyhow!(
                                    "the restarted {} exited with code {c}:\n{}",
                                    s.name,
                                    tail(&s.stderr_path, 2000)
                                ));
                            }
                            if t0.elapsed() > opts.ready_timeout {
                                return Err(anyhow!(
                                    "the restarted {} did not report ready",
                                    s.name
                                ));
                            }
                        }
                        send_cmd(CMD_START, 0, &mut recorder)?;
                        send_cmd(CMD_RESYNC, 0, &mut recorder)?;
                        send_cmd(CMD_RELEASE, 0, &mut recorder)?;
                        resume_pending = Some((events.len() - 1, t_detect, next));
                        // The stall clock restarts with the stage.
                        let now = Instant::now();
                        for n in newest.iter_mut() {
                            n.1 = now;
                        }
                        continue;
                    }
                    outcome_error = Some(format!(
                        "{detail}; its stderr ends:\n{}",
                        tail(&s.stderr_path, 2000)
                    ));
                    if s.role != ROLE_PLANT
                        && observer
                            .monitor()
                            .expect("monitored")
                            .external_fault(next as f64 * dt, vservo_safety::Reason::StageDead)
                    {
                        send_cmd(CMD_HOLD, 1, &mut recorder)?;
                    }
                    break 'run;
                }
            }
        }
        // A hung stage (stopped, deadlocked) shows as an output that stops
        // advancing while its input moves on (realtime), or as the whole loop
        // stopping (lockstep): then the culprit is the first stage whose
        // output lags its input.
        let now = Instant::now();
        for (i, step) in [newest[0].0, newest[1].0, newest[2].0]
            .into_iter()
            .enumerate()
        {
            let seen = [seen_state, seen_features, seen_torque][i];
            if seen.is_some_and(|s| Some(s) != step) {
                newest[i] = (seen, now);
            }
        }
        let stale = |i: usize| now.duration_since(newest[i].1) >= opts.stall_timeout;
        let lags = |i: usize| newest[i].0.unwrap_or(0) < newest[i - 1].0.unwrap_or(0);
        let hung = if newest[0].0.is_none() || plant_done {
            None
        } else if stale(0) && stale(1) && stale(2) {
            Some(if lags(1) {
                "vision"
            } else if lags(2) {
                "controller"
            } else {
                "plant"
            })
        } else if stale(1) && lags(1) {
            Some("vision")
        } else if stale(2) && lags(2) {
            Some("controller")
        } else {
            None
        };
        if let Some(stage) = hung {
            let stall_since = [newest[0].1, newest[1].1, newest[2].1]
                .into_iter()
                .max()
                .unwrap_or(now);
            let ms = stall_since.elapsed().as_secs_f64() * 1e3;
            let detail = format!(
                "no progress for {ms:.1} ms at step {next}: stage {stage} is not answering"
            );
            events.push(json!({"kind": "stage_hung", "stage": stage, "t_s": next as f64 * dt, "detection_ms": ms, "resumed_ms": null}));
            if let Some(r) = recorder.as_mut() {
                r.push(Record::Event {
                    t_ns: monotonic_ns(),
                    kind: "stage_hung".into(),
                    detail: detail.clone(),
                });
            }
            if observer
                .monitor()
                .expect("monitored")
                .external_fault(next as f64 * dt, vservo_safety::Reason::StageDead)
            {
                send_cmd(CMD_HOLD, 1, &mut recorder)?;
            }
            outcome_error = Some(detail);
            break 'run;
        }
        if vservo_ipc::stop_requested() {
            interrupted = true;
            let sig = vservo_ipc::stop_signal().unwrap_or(0);
            events.push(json!({"kind": "interrupted", "signal": sig, "t_s": next as f64 * dt}));
            if let Some(r) = recorder.as_mut() {
                r.push(Record::Event {
                    t_ns: monotonic_ns(),
                    kind: "interrupted".into(),
                    detail: format!("signal {sig} at step {next}"),
                });
            }
            send_cmd(CMD_HOLD, 2, &mut recorder)?;
            break 'run;
        }
    }
    let wall = t_start.elapsed().as_secs_f64();
    shutdown(&mut stages, &mut send_cmd, &mut recorder);
    // Late hellos carry the final counts (deadline misses, CPU time).
    while let Some(h) = hello_in.take()? {
        if let Some(s) = stages.iter_mut().find(|s| s.role == h.role) {
            s.last_hello = Some(h);
        }
        if let Some(r) = recorder.as_mut() {
            r.push(Record::Hello(h));
        }
    }
    let mut recording = Value::Null;
    if let Some(r) = recorder {
        let dropped = r.dropped;
        let counts = r.finish()?;
        recording = json!({"path": opts.record.as_ref().map(|p| p.display().to_string()), "messages": counts, "dropped": dropped});
    }
    let misses = stages
        .iter()
        .find(|s| s.role == ROLE_PLANT)
        .and_then(|s| s.last_hello)
        .map(|h| h.deadline_misses)
        .unwrap_or(0);
    let all_clean = stages.iter().all(|s| s.exit == Some(0));
    let completed = next > steps;
    let processes: Vec<Value> = stages
        .iter()
        .map(|s| {
            json!({
                "role": s.name,
                "pid": s.child.id(),
                "exit_code": s.exit,
                "cpu_s": s.last_hello.map(|h| h.cpu_ns as f64 * 1e-9),
                "sched": s.sched.map(|p| p.name()),
                "rt_priority": s.sched.map(|p| p.priority),
            })
        })
        .collect();
    let mut report = json!({
        "scenario": sc.name,
        "law": info.law.name(),
        "feature_set": info.feature_set.name(),
        "target_motion": info.target_motion,
        "vision": "pixels",
        "mode": opts.mode.name(),
        "instance": opts.instance,
        "transport": opts.transport.name(),
        "pinned": opts.pin,
        "sched": {
            "requested_priority": opts.rt_priority,
            "supervisor": supervisor_sched.map(|p| p.name()).unwrap_or("other"),
            "supervisor_rt_priority": supervisor_sched.map_or(0, |p| p.priority),
        },
        "spin_us": opts.spin_us,
        "maneuver_time_s": sc.master.maneuver_time,
        "gap_policy": sc.controller.gap_policy.name(),
        "steps": next.saturating_sub(1),
        "steps_per_s": next as f64 / wall,
        "completed": completed,
        "interrupted": interrupted,
        "trajectory_digest": observer.digest.hex(),
        "processes": processes,
        "messages": counts,
        "latency_us": percentiles_us(&lat.loop_),
        "torque_out_us": percentiles_us(&lat.torque_out),
        "hops_us": {
            "camera": percentiles_us(&lat.camera),
            "vision": percentiles_us(&lat.vision),
            "features": percentiles_us(&lat.features),
            "controller": percentiles_us(&lat.controller),
            "torque": percentiles_us(&lat.torque),
        },
        "tick_lateness_us": percentiles_us(&lat.lateness),
        "deadline_misses": misses,
        "overruns": overruns,
        "skipped_ticks": skipped_ticks,
        "incomplete_steps": incomplete_steps,
        "cleaned_dead_nodes": cleaned,
        "events": events,
        "restarts": restarts,
        "recording": recording,
    });
    vservo_runtime::report::merge(&mut report, observer.metrics.to_json());
    let (certificate, monitor) = observer.monitor.as_ref().expect("monitored");
    let (psi, mon) = monitor.to_json();
    report["certificate"] = certificate.to_json();
    report["psi"] = psi;
    report["monitor"] = mon;
    if opts.transport == vservo_ipc::Transport::Uds {
        vservo_ipc::remove_uds_folders(&opts.instance);
    }
    if let Some(e) = &outcome_error {
        report["error"] = json!(e);
    }
    // A run that engaged the safe hold ended in a fault (3), whatever caused it.
    let code = if monitor.hold_at.is_some() {
        vservo_runtime::exit::EXIT_SAFE_HOLD
    } else if outcome_error.is_some() || interrupted || !all_clean || !completed {
        vservo_runtime::exit::EXIT_FAILURE
    } else {
        vservo_runtime::exit::EXIT_OK
    };
    Ok(RunOutcome {
        report,
        code,
        metrics: observer.metrics,
        trace: observer.trace,
    })
}

/// Stops the stages in order — controller and vision first, then the plant
/// (which brakes) — and reaps them; a stage that does not leave within 2 s
/// is killed.
fn shutdown(
    stages: &mut [Stage],
    send_cmd: &mut impl FnMut(u32, u32, &mut Option<Recorder>) -> Result<()>,
    rec: &mut Option<Recorder>,
) {
    let _ = send_cmd(CMD_STOP, 0, rec);
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        let mut running = false;
        for s in stages.iter_mut() {
            running |= s.poll_exit().is_none();
        }
        if !running {
            break;
        }
        if Instant::now() > deadline {
            for s in stages.iter_mut() {
                if s.poll_exit().is_none() {
                    let _ = s.child.kill();
                    let _ = s.child.wait();
                    s.exit = Some(137);
                }
            }
            break;
        }
        // Reaping has no event to wait on; poll at a coarse period.
        std::thread::sleep(Duration::from_millis(2));
    }
}

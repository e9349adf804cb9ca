//! `vservo run`: the supervisor as launcher. It spawns plant, vision and
//! controller as processes of this same executable ([`stages`]), waits until
//! each is ready, starts the run, follows every step over the transport
//! ([`follow`]), records it, and stops everything at the end, on a fault or
//! on a signal.

mod follow;
mod gather;
mod instance;
mod latency;
mod options;
mod ports;
mod stages;
mod watchdog;

pub use follow::progress_bar;
pub use instance::InstanceInUse;

/// Removes what killed runs of this account left outside shared memory:
/// their run folders and the instance locks nobody holds. Returns (run
/// folders, locks) removed.
pub fn remove_leftovers() -> (usize, usize) {
    let dirs = vservo_ipc::access::private_dir()
        .map(stages::remove_stale_run_dirs)
        .unwrap_or(0);
    (dirs, instance::remove_stale_locks())
}
pub use latency::percentiles_us;
pub use options::{RunOptions, cpu_of, default_spin_us, default_spin_us_over, take_fifo};
pub use ports::{Commander, Ports};

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::{Result, anyhow};
use vservo_model::Scenario;
use vservo_runtime::Observer;
use vservo_runtime::exit::{EXIT_FAILURE, EXIT_OK, EXIT_SAFE_HOLD};
use vservo_runtime::metrics::Metrics;
use vservo_runtime::report::{
    Header, MetricsReport, ProcessReport, Recording, RunReport, SafetyReport, SchedReport,
};
use vservo_runtime::trace::Trace;
use vservo_shm_types::{CMD_START, ROLE_PLANT, ServiceNames};

use crate::record::Recorder;
use follow::Follower;
use stages::{RunDir, Stage};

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

/// Runs the scenario in four processes.
pub fn run(sc: &Scenario, opts: &RunOptions) -> Result<RunOutcome> {
    // The supervisor pins itself for the run only.
    let affinity = vservo_ipc::Affinity::current();
    let sched = vservo_ipc::sched_of(0);
    let out = if opts.transport == vservo_ipc::Transport::Zenoh {
        with_zenoh(sc, opts)
    } else {
        run_pinned(sc, opts)
    };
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

/// A run over Zenoh: the supervisor's session is the router, listening
/// before any stage starts (on a free loopback port unless told where), and
/// closed with the supervisor's node when the run ends.
fn with_zenoh(sc: &Scenario, opts: &RunOptions) -> Result<RunOutcome> {
    let mut opts = opts.clone();
    if opts.zenoh_listen.is_empty() {
        opts.zenoh_listen = vec![if opts.zenoh_tls.is_some() {
            vservo_ipc::free_loopback_quic_endpoint()?
        } else {
            vservo_ipc::free_loopback_endpoint()?
        }];
    }
    vservo_ipc::check_zenoh(&router_links(&opts))?;
    run_pinned(sc, &opts)
}

/// The links of the supervisor's Zenoh router.
fn router_links(opts: &RunOptions) -> vservo_ipc::ZenohLinks {
    vservo_ipc::ZenohLinks {
        listen: opts.zenoh_listen.clone(),
        connect: opts.zenoh_connect.clone(),
        router: true,
        tls: opts.zenoh_tls.clone(),
        instance: Some(opts.instance.clone()),
    }
}

/// The supervisor's node, on the run's transport.
fn supervisor_node(opts: &RunOptions) -> Result<vservo_ipc::IpcNode> {
    const NAME: &str = "vservo-supervisor";
    match opts.transport {
        vservo_ipc::Transport::Zenoh => vservo_ipc::zenoh_node(NAME, &router_links(opts)),
        t => vservo_ipc::node(NAME, t),
    }
}

fn run_pinned(sc: &Scenario, opts: &RunOptions) -> Result<RunOutcome> {
    if opts.pin {
        vservo_ipc::pin_to_cpu(cpu_of(vservo_shm_types::ROLE_VISION));
    }
    let law = match opts.law.as_deref() {
        Some(l) => vservo_model::Law::parse(l).ok_or_else(|| anyhow!("unknown law `{l}`"))?,
        None => sc.controller.law,
    };
    // Before any service is opened: a second run must not disturb the first.
    let _instance = instance::claim(&opts.instance)?;
    // The certificate is computed before the handlers go in: until then a
    // signal ends the process at once, with nothing yet to clean up.
    let mut observer = Observer::new(sc, law, opts.keep_trace, true);
    vservo_ipc::install_signal_handlers();
    let node = supervisor_node(opts)?;
    let cleaned = vservo_ipc::cleanup_dead_nodes(&node);
    let names = ServiceNames::new(&opts.instance);
    let ports = Ports::open(
        &node,
        &names,
        (opts.records() && opts.images.every > 0).then(|| sc.frame_pixels()),
    )?;
    // Over Zenoh the stages' liveliness tokens tell a lost link.
    let presence = vservo_ipc::remote::watch(&node, &names.presence)?;
    let dir = RunDir::create(&opts.instance, sc)?;
    let mut recorder = start_recorder(sc, opts)?;
    let mut cmd = Commander::new(&ports.command_out);
    let mut stages: Vec<Stage> = Vec::new();
    let at = (&dir, &presence);
    let own_law = match start_stages(sc, law, opts, at, &ports, &mut stages, &mut recorder) {
        Ok(own) => own,
        Err(e) => {
            if let Some(r) = e.downcast_ref::<stages::Refused>() {
                let _ = cmd.send(vservo_shm_types::CMD_REFUSE, r.pid, &mut recorder);
            }
            stages::shutdown(&mut stages, &mut cmd, &mut recorder);
            if let Some(r) = recorder {
                let _ = r.finish();
            }
            return Err(e);
        }
    };
    if own_law {
        // No theorem covers a law vservo does not know.
        observer.watch_external_law();
        follow::event(
            &mut recorder,
            "controller_law",
            "the controller runs a law of its own (`external`): watched on the raw feature error, without a Lyapunov guarantee".into(),
        );
    }
    // The supervisor's own loop goes real-time last: the stages and the
    // recorder thread were started time-shared.
    let supervisor_sched = if opts.rt_priority > 0 {
        take_fifo(opts.rt_priority);
        vservo_ipc::sched_of(0)
    } else {
        None
    };
    // Above every stage (the plant's P + 2 is the ceiling at P = 97): a
    // stage that never yields cannot keep it off the CPU.
    let watchdog = supervisor_sched.filter(|s| s.fifo).map(|s| {
        let w = watchdog::Watchdog::start((s.priority + 3).min(99), watchdog::LIMIT);
        for st in &stages {
            w.watch(stages::role_index(st.role), st.pid);
        }
        w
    });
    let admitted = stages::pids(&stages);
    stages::admit(&mut cmd, admitted, &mut recorder)?;
    cmd.send(CMD_START, 0, &mut recorder)?;
    announce(opts, sc.steps(), &stages);
    let t_start = Instant::now();
    let mut f = Follower::new(sc, opts, &dir.0, observer);
    f.watchdog = watchdog;
    f.admitted = admitted;
    let ending = f.follow(&ports, &mut stages, &mut cmd, &mut recorder)?;
    let wall = t_start.elapsed().as_secs_f64();
    f.finish_bar();
    for s in stages.iter_mut().filter(|s| s.faults[0].is_some()) {
        s.faults[1] = vservo_ipc::page_faults(s.pid).or(s.faults[1]);
    }
    // Stopped before the stages are: a slow exit is not a starvation.
    f.watchdog = None;
    stages::shutdown(&mut stages, &mut cmd, &mut recorder);
    follow::take_late_hellos(&ports, &mut stages, &mut recorder)?;
    let recording = match recorder {
        Some(r) => {
            let dropped = r.dropped;
            // A recording that failed (its disk full) loses the run
            // nothing more: the report is still written, and says so.
            let (messages, error) = match r.finish() {
                Ok(m) => (m, None),
                Err(e) => (BTreeMap::new(), Some(format!("{e:#}"))),
            };
            Some(Recording {
                path: opts.record.as_ref().map(|p| p.display().to_string()),
                messages,
                dropped,
                error,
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
        || recording.as_ref().is_some_and(|r| r.error.is_some())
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
        node: &node,
        law,
        own_law,
        stages: &stages,
        supervisor_sched,
        wall,
        cleaned,
        recording,
        ending,
        supervisor_sent: (ports.status_out.sent(), cmd.sent()),
    };
    let report = build_report(&f, context);
    Ok(RunOutcome {
        report,
        code,
        metrics: f.observer.metrics,
        trace: f.observer.trace,
    })
}

/// Spawns the three stages and waits until each is ready; whether the
/// controller runs a law of its own.
fn start_stages(
    sc: &Scenario,
    law: vservo_model::Law,
    opts: &RunOptions,
    (dir, presence): (&RunDir, &vservo_ipc::remote::Presence),
    ports: &Ports,
    stages: &mut Vec<Stage>,
    recorder: &mut Option<Recorder>,
) -> Result<bool> {
    for (role, name) in stages::ROLES {
        stages.push(if opts.external[stages::role_index(role)] {
            let remote = opts.transport == vservo_ipc::Transport::Zenoh;
            stages::external(role, name, remote.then(|| presence.clone()))
        } else {
            stages::spawn(opts, &dir.0, role, name)?
        });
    }
    stages::wait_ready(
        stages,
        &ports.hello_in,
        recorder,
        opts.ready_timeout,
        [
            vservo_runtime::stage::scenario_fingerprint(sc),
            vservo_runtime::stage::scenario_fingerprint(sc),
            vservo_runtime::stage::controller_fingerprint(sc, law),
        ],
        vservo_runtime::stage::controller_fingerprint_named(
            sc,
            vservo_runtime::stage::EXTERNAL_LAW,
        ),
    )
}

fn start_recorder(sc: &Scenario, opts: &RunOptions) -> Result<Option<Recorder>> {
    if !opts.records() {
        return Ok(None);
    }
    let p = opts.record.clone().unwrap_or_default();
    let mut meta = BTreeMap::new();
    meta.insert("scenario".into(), sc.name.clone());
    meta.insert("mode".into(), opts.mode.name().into());
    meta.insert("instance".into(), opts.instance.clone());
    // What `vservo replay` needs to run the same controller and monitor.
    meta.insert("scenario_toml".into(), sc.to_toml());
    if let Some(l) = &opts.law {
        meta.insert("law".into(), l.clone());
    }
    let lockstep = opts.mode == vservo_runtime::Mode::Lockstep;
    let mut ctx = crate::record::RecordContext::new(sc, lockstep, opts.images.every);
    if opts.pin {
        ctx.writer_cpu = Some(cpu_of(ROLE_PLANT));
    }
    ctx.live = opts.live;
    ctx.compression = opts.compression;
    Ok(Some(Recorder::start_with(
        &p,
        opts.images,
        meta,
        Some(ctx),
        lockstep,
    )?))
}

fn announce(opts: &RunOptions, steps: u64, stages: &[Stage]) {
    eprintln!(
        "vservo: run started: instance {}, mode {}, {} steps, stages {}",
        opts.instance,
        opts.mode.name(),
        steps,
        stages
            .iter()
            .map(|s| format!("{}={}", s.name, s.pid))
            .collect::<Vec<_>>()
            .join(" ")
    );
}

/// What the report needs beyond the follower's own state.
struct ReportContext<'a> {
    sc: &'a Scenario,
    opts: &'a RunOptions,
    node: &'a vservo_ipc::IpcNode,
    law: vservo_model::Law,
    /// The controller runs a law of its own, not `law`.
    own_law: bool,
    stages: &'a [Stage],
    supervisor_sched: Option<vservo_ipc::Sched>,
    wall: f64,
    cleaned: u64,
    recording: Option<Recording>,
    ending: follow::Ending,
    /// The supervisor's own publishes: (status, commands).
    supervisor_sent: (u64, u64),
}

/// What each service published: the stages' own counts from their last
/// hello (plus what restarted stages' predecessors had published by their
/// last heartbeat) and the supervisor's.
fn published(
    stages: &[Stage],
    gone: &[[u64; 4]; 3],
    supervisor_sent: (u64, u64),
) -> BTreeMap<String, u64> {
    let mut m = BTreeMap::new();
    for s in stages {
        let i = stages::role_index(s.role);
        let now = s.last_hello.map_or([0; 4], |h| h.published);
        let n = |j: usize| now[j] + gone[i][j];
        let names: &[&str] = match s.role {
            ROLE_PLANT => &[
                "plant/state",
                "plant/truth",
                "camera/frame",
                "camera/recorded",
            ],
            vservo_shm_types::ROLE_VISION => &["vision/features"],
            _ => &["controller/torque"],
        };
        for (j, name) in names.iter().enumerate() {
            if *name != "camera/recorded" || n(j) > 0 {
                m.insert(name.to_string(), n(j));
            }
        }
    }
    m.insert("supervisor/status".into(), supervisor_sent.0);
    m.insert("supervisor/command".into(), supervisor_sent.1);
    m
}

fn build_report(f: &Follower, c: ReportContext) -> RunReport {
    let (sc, opts) = (c.sc, c.opts);
    let info = vservo_controller::ControllerInfo::of(sc, c.law);
    let next = f.gather.next;
    let (certificate, monitor) = f.observer.monitor.as_ref().expect("monitored");
    let (psi, mon) = monitor.report();
    let misses = c
        .stages
        .iter()
        .find(|s| s.role == ROLE_PLANT)
        .and_then(|s| s.last_hello)
        .map_or(0, |h| h.deadline_misses);
    RunReport {
        header: Header {
            scenario: sc.name.clone(),
            law: if c.own_law {
                vservo_runtime::stage::EXTERNAL_LAW.into()
            } else {
                info.law.name().into()
            },
            feature_set: info.feature_set.name().into(),
            // What a foreign law feeds forward is its own business.
            target_motion: if c.own_law {
                "unknown".into()
            } else {
                info.target_motion.into()
            },
            vision: "pixels".into(),
            depth: info.depth.filter(|_| !c.own_law).map(Into::into),
            mode: opts.mode.name().into(),
            maneuver_time_s: sc.master.maneuver_time,
            gap_policy: sc.controller.gap_policy.name().into(),
            steps: next.saturating_sub(1),
            steps_per_s: next as f64 / c.wall,
            trajectory_digest: f.observer.digest.hex(),
        },
        metrics: MetricsReport::from(&f.observer.metrics),
        safety: SafetyReport {
            certificate: certificate.report(),
            psi,
            monitor: mon,
        },
        instance: opts.instance.clone(),
        transport: opts.transport.name().into(),
        zenoh: (opts.transport == vservo_ipc::Transport::Zenoh).then(|| {
            let (tls, refused) = vservo_ipc::zenoh_security(c.node);
            vservo_runtime::report::ZenohReport {
                tls,
                refused: refused
                    .into_iter()
                    .filter(|(_, n)| *n > 0)
                    .map(|(k, n)| (k.to_string(), n))
                    .collect(),
            }
        }),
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
        messages: published(c.stages, &f.published_gone, c.supervisor_sent),
        messages_read: f.gather.counts.clone(),
        foreign_samples: f.gather.foreign.clone(),
        latency_us: f.latency.loop_us(),
        torque_out_us: f.latency.torque_out_us(),
        hops_us: f.latency.hops_us(),
        tick_lateness_us: f.latency.lateness_us(),
        deadline_misses: misses,
        overruns: f.latency.overruns,
        skipped_ticks: f.latency.skipped_ticks,
        incomplete_steps: f.incomplete_steps,
        cleaned_dead_nodes: c.cleaned,
        supervisor_rss_kb: f.supervisor_rss,
        events: f.events.clone(),
        restarts: f.restarts,
        recording: c.recording,
        error: c.ending.error,
    }
}

fn process_report(s: &Stage) -> ProcessReport {
    ProcessReport {
        role: s.name.into(),
        pid: s.reported_pid(),
        external: s.external(),
        remote: s.remote,
        exit_code: s.exit,
        cpu_s: s.last_hello.map(|h| h.cpu_ns as f64 * 1e-9),
        sched: s.sched.map(|p| p.name().into()),
        rt_priority: s.sched.map(|p| p.priority),
        rss_kb: s.rss,
        page_faults: match s.faults {
            [Some(a), Some(b)] => Some(vservo_runtime::report::PageFaults {
                minor: b.0.saturating_sub(a.0),
                major: b.1.saturating_sub(a.1),
            }),
            _ => None,
        },
    }
}

//! The `vservo` command line. `main` is a thin shell around [`main`] here,
//! which maps every error to one of the documented exit codes.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use serde_json::{Value, json};
use vservo_model::scenario::Hop;
use vservo_model::{Law, Scenario, ScenarioError};

use crate::{plot, sweep};
pub use vservo_runtime::exit::{EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_OK, EXIT_SAFE_HOLD};
use vservo_runtime::inprocess as sim;
use vservo_supervisor::{launch, record};

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct Failure {
    /// Process exit code.
    pub code: i32,
    /// What went wrong.
    pub error: anyhow::Error,
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        let error = e.into();
        let code = if error.downcast_ref::<ScenarioError>().is_some()
            || error.downcast_ref::<BadInput>().is_some()
        {
            EXIT_BAD_INPUT
        } else {
            EXIT_FAILURE
        };
        Failure { code, error }
    }
}

/// A bad argument value (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

#[derive(Parser)]
#[command(name = "vservo", version, about = "Image-based visual servoing of a two-link arm (Bascetta & Rocco 2005), as four processes over iceoryx2", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Clone)]
struct ScenarioArgs {
    /// Built-in scenario name (paper, certified) or path to a TOML file.
    #[arg(long, default_value = "paper")]
    scenario: String,
    /// Control law: full, accel, simplified, task-ct, kelly-pd (default: the scenario's).
    #[arg(long)]
    law: Option<String>,
    /// Maneuver time T in seconds (default: the scenario's).
    #[arg(long)]
    maneuver_time: Option<f64>,
    /// Probability that a frame is dropped at the camera → vision boundary.
    #[arg(long, value_name = "P")]
    drop_frames: Option<f64>,
    /// Drop bursts of N consecutive frames (with --drop-every).
    #[arg(long, value_name = "N")]
    drop_burst: Option<u64>,
    /// A burst every M frames.
    #[arg(long, value_name = "M")]
    drop_every: Option<u64>,
    /// Seed of the random drops.
    #[arg(long)]
    seed: Option<u64>,
    /// Controller policy over a gap in the features: hold or predict.
    #[arg(long)]
    gap_policy: Option<String>,
    /// Add this many µs of latency at one hop (`vservo run`).
    #[arg(long, value_name = "D")]
    delay_us: Option<u64>,
    /// The hop for --delay-us: camera, features or torque.
    #[arg(long, value_name = "HOP")]
    delay_hop: Option<String>,
    /// Write NaN into one sample: HOP@STEP, HOP = state, features or torque.
    #[arg(long, value_name = "HOP@STEP")]
    inject_nan: Option<String>,
    /// Freeze the camera for N steps from STEP on: it repeats the capture
    /// of step STEP − 1 (same pixels, same capture step), as a stuck driver does.
    #[arg(long, value_name = "N@STEP")]
    freeze_camera: Option<String>,
}

impl ScenarioArgs {
    /// The overrides as command-line arguments, for the stage processes.
    fn forwarded(&self) -> Vec<String> {
        let mut a = Vec::new();
        let mut push = |k: &str, v: Option<String>| {
            if let Some(v) = v {
                a.push(k.to_string());
                a.push(v);
            }
        };
        push("--drop-frames", self.drop_frames.map(|v| v.to_string()));
        push("--drop-burst", self.drop_burst.map(|v| v.to_string()));
        push("--drop-every", self.drop_every.map(|v| v.to_string()));
        push("--seed", self.seed.map(|v| v.to_string()));
        push("--gap-policy", self.gap_policy.clone());
        push("--delay-us", self.delay_us.map(|v| v.to_string()));
        push("--delay-hop", self.delay_hop.clone());
        push("--inject-nan", self.inject_nan.clone());
        push("--freeze-camera", self.freeze_camera.clone());
        a
    }

    /// Loads the scenario with every override applied.
    fn load(&self) -> Result<Scenario> {
        let mut sc = load_scenario(&self.scenario, self.maneuver_time)?;
        if let Some(p) = self.drop_frames {
            sc.faults.drop_frames = p;
        }
        if let Some(n) = self.drop_burst {
            sc.faults.drop_burst = n;
        }
        if let Some(m) = self.drop_every {
            sc.faults.drop_every = m;
        }
        if let Some(s) = self.seed {
            sc.faults.seed = s;
        }
        if let Some(g) = &self.gap_policy {
            sc.controller.gap_policy = match g.as_str() {
                "hold" => vservo_model::scenario::GapPolicy::Hold,
                "predict" => vservo_model::scenario::GapPolicy::Predict,
                _ => {
                    return Err(BadInput(format!(
                        "--gap-policy: expected hold or predict, got `{g}`"
                    ))
                    .into());
                }
            };
        }
        if let Some(d) = self.delay_us {
            sc.faults.delay_us = d;
        }
        if let Some(h) = &self.delay_hop {
            sc.faults.delay_hop = Hop::parse(h).filter(|h| *h != Hop::State).ok_or_else(|| {
                BadInput(format!(
                    "--delay-hop: expected camera, features or torque, got `{h}`"
                ))
            })?;
        }
        if let Some(n) = &self.inject_nan {
            sc.faults.inject_nan = n.clone();
        }
        if let Some(f) = &self.freeze_camera {
            sc.faults.freeze_camera = f.clone();
        }
        sc.validate().map_err(|(key, message)| {
            BadInput(format!("{key} (from the command line): {message}"))
        })?;
        Ok(sc)
    }
}

#[derive(clap::Args, Clone)]
struct StageArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Run instance: services live under vservo/<instance>/.
    #[arg(long)]
    instance: String,
    /// lockstep or realtime.
    #[arg(long, default_value = "lockstep")]
    mode: String,
    /// Supervisor pid: the stage stops when it is gone.
    #[arg(long)]
    parent: Option<u32>,
    /// Timer slack requested in realtime mode (ns).
    #[arg(long, default_value_t = 1)]
    timer_slack_ns: u64,
    /// Pin the process to this CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// Lockstep: µs to poll for the next input before blocking.
    #[arg(long, default_value_t = 0)]
    spin_us: u64,
    /// Realtime: SCHED_FIFO priority of this stage (0: time sharing).
    #[arg(long, default_value_t = 0)]
    rt_priority: i32,
    /// Test build only: exit with an error before reporting ready.
    #[cfg(feature = "test-stages")]
    #[arg(long, hide = true)]
    fail_at_start: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Run the loop in four processes over iceoryx2 (the supervisor launches plant, vision and controller).
    Run {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// lockstep (deterministic, as fast as the loop allows) or realtime (1 kHz absolute ticks).
        #[arg(long, default_value = "lockstep")]
        mode: String,
        /// Record every service to this MCAP file.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Write the JSON report here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Draw tip and feature errors against time (SVG).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Run instance name (default: unique per process).
        #[arg(long)]
        instance: Option<String>,
        /// Record every Nth camera frame (0: none).
        #[arg(long, default_value_t = 20)]
        record_image_every: u64,
        /// Downsample recorded frames by this factor per side.
        #[arg(long, default_value_t = 2)]
        record_image_scale: u32,
        /// How long each stage may take to report ready (s).
        #[arg(long, default_value_t = 30.0)]
        ready_timeout: f64,
        /// Timer slack the stages request in realtime mode (ns; Linux default 50000).
        #[arg(long, default_value_t = 1)]
        timer_slack_ns: u64,
        /// Do not pin the stages to CPUs (by default, with two or more CPUs,
        /// the plant gets one and vision, controller and supervisor share another).
        #[arg(long)]
        no_pin: bool,
        /// Lockstep: µs each stage polls for its next input (yielding the CPU)
        /// before blocking (0: always block). Realtime: default 100 (0 on one
        /// CPU); µs before an input is due (or a tick) at which a stage stops
        /// sleeping and polls.
        #[arg(long)]
        spin_us: Option<u64>,
        /// Print a progress line to stderr every S simulated seconds.
        #[arg(long, value_name = "S")]
        progress_every: Option<f64>,
        /// What to do when vision or the controller dies: no (stop in a safe
        /// hold) or on-failure (hold, restart it, resume the run).
        #[arg(long, default_value = "no")]
        restart: String,
        /// Transport between the processes: iceoryx2 (zero-copy shared memory)
        /// or uds (Unix stream sockets, every sample copied whole; the baseline).
        #[arg(long, default_value = "iceoryx2")]
        transport: String,
        /// A loop that does not advance for this many ms is a hung stage: fault
        /// and safe hold (default: 20 in realtime, 500 in lockstep, whose pace
        /// depends on the CPU share it gets).
        #[arg(long)]
        stall_ms: Option<f64>,
        /// Realtime: run the loop under SCHED_FIFO — the supervisor's loop at
        /// P, vision and the controller at P + 1, the plant at P + 2 — so no
        /// time-sharing task delays a wake-up (0: time sharing; needs root or
        /// CAP_SYS_NICE, else the run warns and goes on time-shared).
        #[arg(long, value_name = "P", default_value_t = 50,
              value_parser = clap::value_parser!(i32).range(0..=97))]
        rt_priority: i32,
        /// Test build only: extra arguments for one stage, ROLE=ARGS.
        #[cfg(feature = "test-stages")]
        #[arg(long, hide = true, value_name = "ROLE=ARGS")]
        stage_args: Vec<String>,
    },
    /// The plant stage (started by `vservo run`).
    Plant(StageArgs),
    /// The vision stage (started by `vservo run`).
    Vision(StageArgs),
    /// The controller stage (started by `vservo run`).
    Controller(StageArgs),
    /// Compute the stability certificate of Theorems 1–2 along the scenario's nominal trajectory.
    Certify {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Write the certificate as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Measure loop throughput and latency against the in-process floor, raw IPC and a timer loop.
    Bench {
        /// Short runs: a smoke test of the benchmark itself.
        #[arg(long)]
        quick: bool,
        /// Length of the realtime run (s; default 20, with --quick 5).
        #[arg(long)]
        duration: Option<f64>,
        /// Write the results as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// SCHED_FIFO base priority of the realtime run, as `run
        /// --rt-priority`; the same run is then repeated time-shared for
        /// comparison (0: time-shared only).
        #[arg(long, value_name = "P", default_value_t = 50,
              value_parser = clap::value_parser!(i32).range(0..=97))]
        rt_priority: i32,
        /// Start N busy time-shared processes for the realtime runs and the
        /// timer loop: the loop's latency under load.
        #[arg(long, value_name = "N", default_value_t = 0)]
        load: u32,
    },
    /// Burns a CPU until its parent is gone (the load of `vservo bench --load`).
    #[command(hide = true)]
    BenchLoad {
        /// Parent pid: stop when it is gone.
        #[arg(long)]
        parent: Option<u32>,
    },
    /// The echo side of the benchmark's ping-pong (started by `vservo bench`).
    #[command(hide = true)]
    BenchEcho {
        /// iceoryx2 instance.
        #[arg(long)]
        instance: Option<String>,
        /// Echo 307 KB frames.
        #[arg(long)]
        frame: bool,
        /// Echo 64 B samples.
        #[arg(long)]
        small: bool,
        /// Unix socket path (instead of iceoryx2).
        #[arg(long)]
        uds: Option<String>,
        /// Message size for the Unix socket.
        #[arg(long, default_value_t = 64)]
        size: usize,
        /// Parent pid.
        #[arg(long)]
        parent: Option<u32>,
    },
    /// Count the iceoryx2 nodes on this machine (alive and dead); `--clean` removes the dead ones' resources.
    Nodes {
        /// Remove the resources of dead nodes.
        #[arg(long)]
        clean: bool,
    },
    /// List the channels, schemas and message counts of an MCAP recording.
    Inspect {
        /// The recording.
        file: PathBuf,
    },
    /// Run the whole loop in one process, the stage cores called in order each step.
    Sim {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Write the JSON report here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Draw tip and feature errors against time (SVG).
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// Run a grid of laws × maneuver times on all cores (the paper's Fig. 2).
    Sweep {
        /// Built-in scenario name or TOML path.
        #[arg(long, default_value = "paper")]
        scenario: String,
        /// Comma-separated laws.
        #[arg(long, default_value = "full,simplified,task-ct", value_delimiter = ',')]
        laws: Vec<String>,
        /// Comma-separated maneuver times (s).
        #[arg(long, default_value = "40,30,20,15,10,7.5,5", value_delimiter = ',')]
        times: Vec<f64>,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Draw max tip error against T, one line per law (SVG).
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
}

/// Loads the scenario and applies the command-line overrides.
pub fn load_scenario(name: &str, maneuver_time: Option<f64>) -> Result<Scenario> {
    let mut sc = Scenario::load(name)?;
    if let Some(t) = maneuver_time {
        if !(t.is_finite() && t > 0.0) {
            return Err(BadInput(format!(
                "--maneuver-time: expected a positive time in s, got {t}"
            ))
            .into());
        }
        sc.master.maneuver_time = t;
    }
    Ok(sc)
}

/// Parses a law name, or explains the choices.
pub fn parse_law(s: &str) -> Result<Law> {
    Law::parse(s).ok_or_else(|| {
        let names: Vec<&str> = Law::ALL.iter().map(|l| l.name()).collect();
        BadInput(format!(
            "--law: unknown law `{s}`; expected one of {}",
            names.join(", ")
        ))
        .into()
    })
}

/// Writes pretty JSON to a file.
pub fn write_json(path: &Path, v: &Value) -> Result<()> {
    let text = serde_json::to_string_pretty(v)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}

/// Runs the command line `args` (the program name first) and returns the
/// exit code.
pub fn run<I, T>(args: I) -> std::process::ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    std::process::ExitCode::from(code(args).clamp(0, 255) as u8)
}

fn code<I, T>(args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    init_tracing();
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() {
                EXIT_BAD_INPUT
            } else {
                EXIT_OK
            };
            let _ = e.print();
            return code;
        }
    };
    match dispatch(cli) {
        Ok(code) => code,
        Err(f) => {
            eprintln!("vservo: error: {:#}", f.error);
            f.code
        }
    }
}

fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_env("VSERVO_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

fn dispatch(cli: Cli) -> Result<i32, Failure> {
    match cli.command {
        Command::Run {
            scenario,
            mode,
            record,
            report,
            plot,
            instance,
            record_image_every,
            record_image_scale,
            ready_timeout,
            timer_slack_ns,
            no_pin,
            spin_us,
            progress_every,
            stall_ms,
            transport,
            restart,
            rt_priority,
            #[cfg(feature = "test-stages")]
            stage_args,
        } => {
            let sc = scenario.load()?;
            if let Some(l) = &scenario.law {
                parse_law(l)?;
            }
            if sc.vision.mode == vservo_model::scenario::VisionMode::Ideal {
                return Err(BadInput("vision.mode = \"ideal\" is an analysis option of `vservo sim`; `vservo run` always extracts features from the pixels".into()).into());
            }
            #[allow(unused_mut)]
            let mut extra: [Vec<String>; 3] = Default::default();
            #[cfg(feature = "test-stages")]
            for a in &stage_args {
                let (role, args) = a.split_once('=').unwrap_or((a, ""));
                let i = ["plant", "vision", "controller"]
                    .iter()
                    .position(|r| *r == role)
                    .ok_or_else(|| BadInput(format!("--stage-args: unknown role `{role}`")))?;
                extra[i].extend(args.split_whitespace().map(String::from));
            }
            let opts = launch::RunOptions {
                stage_args: extra,
                scenario: scenario.scenario.clone(),
                law: scenario.law.clone(),
                maneuver_time: scenario.maneuver_time,
                forwarded: scenario.forwarded(),
                mode: parse_mode(&mode)?,
                instance: instance.unwrap_or_else(|| format!("run{}", std::process::id())),
                record,
                images: record::ImageOptions {
                    every: record_image_every,
                    scale: record_image_scale.max(1),
                },
                ready_timeout: std::time::Duration::from_secs_f64(ready_timeout.max(0.1)),
                timer_slack_ns,
                keep_trace: plot.is_some(),
                pin: !no_pin && vservo_ipc::cpus() >= 2,
                spin_us: spin_us.unwrap_or(launch::default_spin_us(parse_mode(&mode)?)),
                progress_every,
                rt_priority: if mode == "realtime" { rt_priority } else { 0 },
                restart: match restart.as_str() {
                    "no" => false,
                    "on-failure" => true,
                    _ => {
                        return Err(BadInput(format!(
                            "--restart: expected no or on-failure, got `{restart}`"
                        ))
                        .into());
                    }
                },
                transport: match transport.as_str() {
                    "iceoryx2" => vservo_ipc::Transport::Iceoryx2,
                    "uds" => vservo_ipc::Transport::Uds,
                    _ => {
                        return Err(BadInput(format!(
                            "--transport: expected iceoryx2 or uds, got `{transport}`"
                        ))
                        .into());
                    }
                },
                stall_timeout: std::time::Duration::from_secs_f64(
                    stall_ms
                        .unwrap_or(if mode == "realtime" { 20.0 } else { 500.0 })
                        .max(1.0)
                        * 1e-3,
                ),
            };
            cmd_run(&sc, &opts, report.as_deref(), plot.as_deref())
        }
        Command::Plant(a) => {
            let sc = stage_start(&a)?;
            let opts = vservo_runtime::stage::plant::PlantOptions {
                names: vservo_shm_types::ServiceNames::new(&a.instance),
                mode: parse_mode(&a.mode)?,
                parent: a.parent,
                timer_slack_ns: a.timer_slack_ns,
                spin: std::time::Duration::from_micros(a.spin_us),
            };
            let exit = vservo_runtime::stage::plant::run(&sc, &opts)?;
            tracing::info!(
                last_step = exit.last_step,
                misses = exit.deadline_misses,
                "plant done"
            );
            Ok(EXIT_OK)
        }
        Command::Vision(a) => {
            let sc = stage_start(&a)?;
            vservo_runtime::stage::vision::run(
                &sc,
                &vservo_shm_types::ServiceNames::new(&a.instance),
                a.parent,
                std::time::Duration::from_micros(a.spin_us),
                parse_mode(&a.mode)?,
            )?;
            Ok(EXIT_OK)
        }
        Command::Controller(a) => {
            let sc = stage_start(&a)?;
            let law = a.scenario.law.as_deref().map(parse_law).transpose()?;
            vservo_runtime::stage::controller::run(
                &sc,
                law,
                &vservo_shm_types::ServiceNames::new(&a.instance),
                a.parent,
                std::time::Duration::from_micros(a.spin_us),
                parse_mode(&a.mode)?,
            )?;
            Ok(EXIT_OK)
        }
        Command::Certify { scenario, json } => {
            let sc = scenario.load()?;
            let law = match scenario.law.as_deref() {
                Some(l) => parse_law(l)?,
                None => sc.controller.law,
            };
            let c = vservo_safety::certify(&sc);
            let g = vservo_safety::Guarantee::of(law);
            print!("{}", vservo_safety::certificate::render(&c, &sc.name));
            println!("  law {}: {}", law.name(), certify_verdict(&c, g, law));
            if let Some(p) = json {
                let mut v = c.to_json();
                v["law"] = json!(law.name());
                v["guarantee"] = json!(g.name());
                v["guarantee_note"] = json!(g.describe(law));
                v["applies"] = json!(match g {
                    vservo_safety::Guarantee::Theorem2 => c.certified(),
                    vservo_safety::Guarantee::Theorem1 => c.theorem1_rho().is_some(),
                    vservo_safety::Guarantee::None => false,
                });
                write_json(&p, &v)?;
            }
            Ok(EXIT_OK)
        }
        Command::Bench {
            quick,
            duration,
            json,
            rt_priority,
            load,
        } => {
            let opts = crate::bench::BenchOptions {
                quick,
                duration: duration.unwrap_or(if quick { 5.0 } else { 20.0 }),
                rt_priority,
                load,
            };
            let (v, table) = crate::bench::run(&opts)?;
            print!("{table}");
            if let Some(p) = json {
                write_json(&p, &v)?;
            }
            Ok(EXIT_OK)
        }
        Command::BenchLoad { parent } => {
            crate::bench::burn(parent);
            Ok(EXIT_OK)
        }
        Command::BenchEcho {
            instance,
            frame,
            small: _,
            uds,
            size,
            parent,
        } => {
            match uds {
                Some(path) => crate::bench::echo_uds(&path, size)?,
                None => crate::bench::echo_iceoryx2(
                    instance.as_deref().unwrap_or("bench"),
                    frame,
                    parent,
                )?,
            }
            Ok(EXIT_OK)
        }
        Command::Nodes { clean } => {
            let cleaned = if clean {
                vservo_ipc::cleanup_dead_nodes(&vservo_ipc::node("vservo-nodes")?)
            } else {
                0
            };
            let (alive, dead) = vservo_ipc::count_nodes()?;
            println!(
                "{}",
                json!({"alive": alive, "dead": dead, "cleaned": cleaned})
            );
            Ok(EXIT_OK)
        }
        Command::Inspect { file } => {
            print!("{}", record::inspect(&file)?);
            Ok(EXIT_OK)
        }
        Command::Sim {
            scenario,
            report,
            plot,
        } => cmd_sim(&scenario, report.as_deref(), plot.as_deref()),
        Command::Sweep {
            scenario,
            laws,
            times,
            json,
            plot,
            jobs,
        } => {
            let sc = load_scenario(&scenario, None)?;
            let laws = laws
                .iter()
                .map(|l| parse_law(l))
                .collect::<Result<Vec<_>>>()?;
            for &t in &times {
                if !(t.is_finite() && t > 0.0) {
                    return Err(BadInput(format!(
                        "--times: expected positive times in s, got {t}"
                    ))
                    .into());
                }
            }
            let rows = sweep::run(&sc, &laws, &times, jobs)?;
            print!("{}", sweep::table(&rows));
            if let Some(p) = json {
                write_json(&p, &sweep::to_json(&sc, &rows))?;
            }
            if let Some(p) = plot {
                sweep::plot(&p, &sc, &rows)?;
            }
            Ok(EXIT_OK)
        }
    }
}

/// What the certificate means for the law of the run.
fn certify_verdict(
    c: &vservo_safety::Certificate,
    g: vservo_safety::Guarantee,
    law: Law,
) -> String {
    use vservo_safety::Guarantee;
    match g {
        Guarantee::Theorem2 if c.certified() => format!(
            "{}; the monitor holds ‖ψ‖ against R1 and R2",
            g.describe(law)
        ),
        Guarantee::Theorem1 => match c.theorem1_rho() {
            Some(rho) => format!(
                "{}; ρ = {rho:.6}, and the monitor holds ‖ψ‖ against it",
                g.describe(law)
            ),
            None => format!(
                "{}, but its assumptions fail here: the monitor watches the raw feature error",
                g.describe(law)
            ),
        },
        Guarantee::Theorem2 => format!(
            "{}, but the certificate fails here: the monitor watches the raw feature error",
            g.describe(law)
        ),
        Guarantee::None => format!(
            "{}: the certificate above does not apply to it, and the monitor watches the raw feature error",
            g.describe(law)
        ),
    }
}

fn parse_mode(s: &str) -> Result<vservo_runtime::Mode> {
    vservo_runtime::Mode::parse(s)
        .ok_or_else(|| BadInput(format!("--mode: expected lockstep or realtime, got `{s}`")).into())
}

fn stage_start(a: &StageArgs) -> Result<Scenario> {
    if let Some(c) = a.cpu
        && !vservo_ipc::pin_to_cpu(c)
    {
        tracing::warn!(cpu = c, "could not pin to the CPU");
    }
    if a.mode == "realtime" {
        // Vision and the controller sleep to shortly before their input is
        // due; with the default 50 µs slack they would wake after it.
        vservo_ipc::set_timer_slack(a.timer_slack_ns);
    }
    if a.rt_priority > 0 && a.mode == "realtime" {
        launch::take_fifo(a.rt_priority);
    }
    #[cfg(feature = "test-stages")]
    if a.fail_at_start {
        anyhow::bail!("failing at start as asked (--fail-at-start)");
    }
    a.scenario.load()
}

fn print_summary(v: &Value) {
    let f = |p: &str| v.pointer(p).and_then(Value::as_f64).unwrap_or(f64::NAN);
    println!(
        "vservo {}: scenario {} law {} ({} features, target motion {}), T = {} s, {} steps, {}",
        v["mode"].as_str().unwrap_or("?"),
        v["scenario"].as_str().unwrap_or("?"),
        v["law"].as_str().unwrap_or("?"),
        v["feature_set"].as_str().unwrap_or("?"),
        v["target_motion"].as_str().unwrap_or("?"),
        f("/maneuver_time_s"),
        v["steps"],
        if v["completed"].as_bool().unwrap_or(true) {
            "completed"
        } else {
            "NOT completed"
        },
    );
    println!(
        "  tip error   max {:.4} mm  rms {:.4} mm  final {:.4} mm  steady max (t ≥ 1 s) {:.4} mm",
        f("/tip_error_mm/max"),
        f("/tip_error_mm/rms"),
        f("/tip_error_mm/final"),
        f("/tip_error_mm/steady_max")
    );
    println!(
        "  feature error max {:.4} px  rms {:.4} px",
        f("/feature_error_px/max"),
        f("/feature_error_px/rms")
    );
    if v.get("latency_us").is_some() {
        println!(
            "  loop latency (plant publish k → torque k in) p50 {:.1} µs  p99 {:.1} µs  p99.9 {:.1} µs  max {:.1} µs",
            f("/latency_us/p50"),
            f("/latency_us/p99"),
            f("/latency_us/p999"),
            f("/latency_us/max")
        );
    }
    println!(
        "  {:.0} steps/s, saturations {}{}",
        f("/steps_per_s"),
        v["saturations"],
        v.get("deadline_misses")
            .map(|m| format!(", deadline misses {m}"))
            .unwrap_or_default()
            + &match (v.get("overruns"), v["mode"] == "realtime") {
                (Some(o), true) => format!(
                    ", plant overruns {o} ({} ticks skipped)",
                    v["skipped_ticks"]
                ),
                _ => String::new(),
            }
    );
    if v["mode"] == "realtime"
        && let Some(procs) = v["processes"].as_array()
    {
        let each: Vec<String> = procs
            .iter()
            .map(|p| {
                let (name, prio) = (p["sched"].as_str().unwrap_or("?"), &p["rt_priority"]);
                match name {
                    "fifo" => format!("{} fifo {prio}", p["role"].as_str().unwrap_or("?")),
                    _ => format!("{} {name}", p["role"].as_str().unwrap_or("?")),
                }
            })
            .collect();
        let sup = match v["sched"]["supervisor"].as_str() {
            Some("fifo") => format!("fifo {}", v["sched"]["supervisor_rt_priority"]),
            s => s.unwrap_or("?").to_string(),
        };
        println!("  scheduling: {}, supervisor {sup}", each.join(", "));
    }
}

fn cmd_run(
    sc: &Scenario,
    opts: &launch::RunOptions,
    report: Option<&Path>,
    plot_path: Option<&Path>,
) -> Result<i32, Failure> {
    let out = launch::run(sc, opts)?;
    print_summary(&out.report);
    if let Some(e) = out.report.get("error").and_then(Value::as_str) {
        eprintln!("vservo: {e}");
    }
    if let Some(p) = report {
        write_json(p, &out.report)?;
    }
    if let (Some(p), Some(tr)) = (plot_path, out.trace.as_ref()) {
        plot_trace(p, sc, out.report["law"].as_str().unwrap_or("?"), tr)?;
    }
    Ok(out.code)
}

fn plot_trace(p: &Path, sc: &Scenario, law: &str, tr: &vservo_runtime::trace::Trace) -> Result<()> {
    let series = |v: &[f64], scale: f64| -> Vec<(f64, f64)> {
        tr.t.iter().zip(v).map(|(&t, &e)| (t, e * scale)).collect()
    };
    let (tip, fe, psi) = (
        series(&tr.tip_error, 1e3),
        series(&tr.feature_error, 1.0),
        series(&tr.psi, 1.0),
    );
    // R1 and R2 as they were in force at each step: widening moves them.
    let line = |i: usize| {
        let pts: Vec<(f64, f64)> =
            tr.t.iter()
                .zip(&tr.balls)
                .filter(|(_, b)| b[i].is_finite())
                .map(|(&t, b)| (t, b[i]))
                .collect();
        (!pts.is_empty()).then_some(pts)
    };
    let (r1, r2) = (line(0), line(1));
    let mut psi_series = vec![plot::Series {
        label: "‖ψ‖".into(),
        points: &psi,
        color: 2,
        reference: false,
    }];
    if let Some(r) = &r1 {
        psi_series.push(plot::Series {
            label: "R1".into(),
            points: r,
            color: 0,
            reference: true,
        });
    }
    if let Some(r) = &r2 {
        psi_series.push(plot::Series {
            label: "R2".into(),
            points: r,
            color: 1,
            reference: true,
        });
    }
    let mut panels = Vec::new();
    if psi.iter().any(|p| p.1.is_finite()) {
        panels.push(("‖ψ‖", psi_series));
    }
    panels.push((
        "tip error (mm)",
        vec![plot::Series {
            label: "tip error".into(),
            points: &tip,
            color: 0,
            reference: false,
        }],
    ));
    panels.push((
        "feature error (px)",
        vec![plot::Series {
            label: "‖ξd − ξ‖".into(),
            points: &fe,
            color: 1,
            reference: false,
        }],
    ));
    plot::log_panels(
        p,
        &format!("{} / {} (T = {} s)", sc.name, law, sc.master.maneuver_time),
        "t (s)",
        &panels,
    )
}

fn cmd_sim(
    args: &ScenarioArgs,
    report: Option<&Path>,
    plot_path: Option<&Path>,
) -> Result<i32, Failure> {
    let sc = args.load()?;
    let law = args.law.as_deref().map(parse_law).transpose()?;
    let res = sim::run(&sc, law, plot_path.is_some(), true);
    let info = res.controller;
    let mut v = json!({
        "scenario": sc.name,
        "law": info.law.name(),
        "feature_set": info.feature_set.name(),
        "target_motion": info.target_motion,
        "vision": match sc.vision.mode { vservo_model::scenario::VisionMode::Pixels => "pixels", vservo_model::scenario::VisionMode::Ideal => "ideal" },
        "mode": "inprocess",
        "maneuver_time_s": sc.master.maneuver_time,
        "gap_policy": sc.controller.gap_policy.name(),
        "gap_policy": sc.controller.gap_policy.name(),
        "steps": res.steps,
        "steps_per_s": res.steps_per_s,
        "trajectory_digest": res.digest.hex(),
    });
    vservo_runtime::report::merge(&mut v, res.metrics.to_json());
    let mut code = EXIT_OK;
    if let Some((cert, m)) = &res.monitor {
        let (psi, mon) = m.to_json();
        v["certificate"] = cert.to_json();
        v["psi"] = psi;
        v["monitor"] = mon;
        if m.hold_at.is_some() {
            code = EXIT_SAFE_HOLD;
        }
    }
    print_summary(&v);
    if let Some(p) = report {
        write_json(p, &v)?;
    }
    if let (Some(p), Some(tr)) = (plot_path, res.trace.as_ref()) {
        plot_trace(p, &sc, info.law.name(), tr)?;
    }
    Ok(code)
}

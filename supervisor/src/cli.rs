//! The `vservo` command line. `main` is a thin shell around [`main`] here,
//! which maps every error to one of the documented exit codes.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use serde_json::{Value, json};
use vservo_model::{Law, Scenario, ScenarioError};

use crate::{plot, sim, sweep};

/// Exit code: the run completed.
pub const EXIT_OK: i32 = 0;
/// Exit code: anything else went wrong.
pub const EXIT_FAILURE: i32 = 1;
/// Exit code: bad input (scenario file, arguments).
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code: the run ended in a safe hold (fault).
pub const EXIT_SAFE_HOLD: i32 = 3;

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
}

#[derive(Subcommand)]
enum Command {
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

/// Runs the command line and returns the exit code.
pub fn main() -> i32 {
    init_tracing();
    let cli = match Cli::try_parse() {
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

fn cmd_sim(
    args: &ScenarioArgs,
    report: Option<&Path>,
    plot_path: Option<&Path>,
) -> Result<i32, Failure> {
    let sc = load_scenario(&args.scenario, args.maneuver_time)?;
    let law = args.law.as_deref().map(parse_law).transpose()?;
    let res = sim::run(&sc, law, plot_path.is_some());
    let info = res.controller;
    let mut v = json!({
        "scenario": sc.name,
        "law": info.law.name(),
        "feature_set": info.feature_set.name(),
        "target_motion": info.target_motion,
        "vision": match sc.vision.mode { vservo_model::scenario::VisionMode::Pixels => "pixels", vservo_model::scenario::VisionMode::Ideal => "ideal" },
        "mode": "inprocess",
        "maneuver_time_s": sc.master.maneuver_time,
        "steps": res.steps,
        "steps_per_s": res.steps_per_s,
        "trajectory_digest": res.digest.hex(),
    });
    merge(&mut v, res.metrics.to_json());
    let m = &res.metrics;
    println!(
        "vservo sim: scenario {} law {} ({} features, target motion {}), T = {} s, {} steps",
        sc.name,
        info.law.name(),
        info.feature_set.name(),
        info.target_motion,
        sc.master.maneuver_time,
        res.steps
    );
    println!(
        "  tip error   max {:.4} mm  rms {:.4} mm  final {:.4} mm  steady max (t ≥ 1 s) {:.4} mm",
        m.tip.max * 1e3,
        m.tip.rms() * 1e3,
        m.tip.last * 1e3,
        m.tip_steady.max * 1e3
    );
    println!(
        "  feature error max {:.4} px  rms {:.4} px",
        m.feature.max,
        m.feature.rms()
    );
    println!(
        "  saturations {}  held torques {}  loop {:.0} steps/s",
        m.saturations, m.held_torques, res.steps_per_s
    );
    if let Some(p) = report {
        write_json(p, &v)?;
    }
    if let (Some(p), Some(tr)) = (plot_path, res.trace.as_ref()) {
        let tip: Vec<(f64, f64)> =
            tr.t.iter()
                .zip(&tr.tip_error)
                .map(|(&t, &e)| (t, e * 1e3))
                .collect();
        let fe: Vec<(f64, f64)> =
            tr.t.iter()
                .zip(&tr.feature_error)
                .map(|(&t, &e)| (t, e))
                .collect();
        plot::log_panels(
            p,
            &format!(
                "{} / {} (T = {} s)",
                sc.name,
                info.law.name(),
                sc.master.maneuver_time
            ),
            "t (s)",
            &[
                (
                    "tip error (mm)",
                    vec![plot::Series {
                        label: "tip error".into(),
                        points: &tip,
                        color: 0,
                        reference: false,
                    }],
                ),
                (
                    "feature error (px)",
                    vec![plot::Series {
                        label: "‖ξd − ξ‖".into(),
                        points: &fe,
                        color: 1,
                        reference: false,
                    }],
                ),
            ],
        )?;
    }
    Ok(EXIT_OK)
}

/// Adds the keys of `extra` (an object) to `v` (an object).
pub fn merge(v: &mut Value, extra: Value) {
    if let (Some(a), Value::Object(b)) = (v.as_object_mut(), extra) {
        a.extend(b);
    }
}

//! The `vservo` command line: one module per command, each parsing its own
//! arguments into the libraries' types before anything is computed. [`run`]
//! maps every outcome to one of the documented exit codes.

mod args;
mod certify;
mod error;
mod layout;
mod mjcf;
mod model;
mod report_schema;
mod run_cmd;
mod sim;
mod stage;
mod tools;

pub use args::{ScenarioArgs, load_scenario, parse_law, write_json};
pub use run_cmd::{RunArgs, run_options};
pub use vservo_runtime::exit::{EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_OK, EXIT_SAFE_HOLD};

use clap::{Parser, Subcommand};

pub use error::{BadInput, Failure};

use args::StageArgs;
use certify::CertifyArgs;

use sim::SimArgs;
use tools::{
    BenchArgs, BenchEchoArgs, BenchLoadArgs, DoctorArgs, InspectArgs, NodesArgs, ReplayArgs,
    SweepArgs,
};

#[derive(Parser)]
#[command(name = "vservo", version, about = "Image-based visual servoing of a robot arm (Bascetta & Rocco 2005): the paper's two-link arm or a serial arm from a DH table or a URDF file, as four processes over iceoryx2", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the loop in four processes over iceoryx2 (the supervisor launches plant, vision and controller).
    Run(RunArgs),
    /// The plant stage (started by `vservo run`).
    Plant(StageArgs),
    /// The vision stage (started by `vservo run`).
    Vision(StageArgs),
    /// The controller stage (started by `vservo run`).
    Controller(StageArgs),
    /// Compute the stability certificate of Theorems 1–2 along the scenario's nominal trajectory.
    Certify(CertifyArgs),
    /// Measure loop throughput and latency against the in-process floor, raw IPC and a timer loop.
    Bench(BenchArgs),
    /// Burns a CPU until its parent is gone (the load of `vservo bench --load`).
    #[command(hide = true)]
    BenchLoad(BenchLoadArgs),
    /// The echo side of the benchmark's ping-pong (started by `vservo bench`).
    #[command(hide = true)]
    BenchEcho(BenchEchoArgs),
    /// Count the iceoryx2 nodes on this machine (alive and dead); `--clean` removes the dead ones' resources.
    Nodes(NodesArgs),
    /// List the channels, schemas and message counts of an MCAP recording.
    Inspect(InspectArgs),
    /// Run the whole loop in one process, the stage cores called in order each step.
    Sim(SimArgs),
    /// What this host gives a 1 kHz loop: kernel, clocks, limits, CPUs, and the FIFO timer's lateness.
    Doctor(DoctorArgs),
    /// Feed a recording's states and features to a fresh controller and monitor; `--verify` checks every torque and status bit for bit.
    Replay(ReplayArgs),
    /// Run a grid of laws × maneuver times on all cores (the paper's Fig. 2).
    Sweep(SweepArgs),
    /// An arm's M(q), c(q, q̇), g(q), flange pose and Jacobian at one state (a built-in serial arm).
    Model(model::ModelArgs),
    /// Write a Foxglove layout for a scenario's recordings, built for its arm (all its torques, ‖ψ‖ on a log scale where certified).
    Layout(layout::LayoutArgs),
    /// Print the command-line reference as Markdown (docs/cli.md is its output).
    #[command(hide = true)]
    CliReference,
    /// Print the reports' JSON Schemas as Markdown (docs/report.md), or one
    /// schema as JSON.
    #[command(hide = true)]
    ReportSchema {
        /// Print only the schema of this report (run, sim, certify, bench,
        /// bench-rates, bench-resolution, bench-soak, model, nodes or doctor),
        /// as JSON.
        #[arg(long)]
        json: Option<String>,
    },
}

/// The command-line reference as Markdown, from the same definitions
/// `--help` prints (`docs/cli.md`; a test keeps the file current).
pub fn reference_markdown() -> String {
    clap_markdown::help_markdown::<Cli>()
}

/// Runs the command line `args` (the program name first) and returns the
/// exit code.
pub fn run<I, T>(args: I) -> std::process::ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let code = code(args);
    vservo_ipc::remote::release_shared_memory();
    std::process::ExitCode::from(code.clamp(0, 255) as u8)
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
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    use tracing_subscriber::{Layer, filter};
    let env = tracing_subscriber::EnvFilter::try_from_env("VSERVO_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_filter(env);
    // Zenoh's access-control verdicts, at its trace level, for the count
    // of refusals in the report (and nothing else at that level).
    #[cfg(feature = "zenoh")]
    let acl = Some(
        vservo_ipc::zenoh_acl::RefusalCounter.with_filter(
            filter::Targets::new()
                .with_target(vservo_ipc::zenoh_acl::ACL_TARGET, tracing::Level::TRACE),
        ),
    );
    #[cfg(not(feature = "zenoh"))]
    let acl: Option<filter::Filtered<filter::LevelFilter, filter::LevelFilter, _>> = None;
    let _ = tracing_subscriber::registry()
        .with(fmt)
        .with(acl)
        .try_init();
}

fn dispatch(cli: Cli) -> Result<i32, Failure> {
    match cli.command {
        Command::Run(a) => run_cmd::run(a),
        Command::Plant(a) => stage::plant(&a),
        Command::Vision(a) => stage::vision(&a),
        Command::Controller(a) => stage::controller(&a),
        Command::Certify(a) => certify::run(a),
        Command::Bench(a) => tools::bench(a),
        Command::Replay(a) => tools::replay(a),
        Command::Doctor(a) => tools::doctor(a),
        Command::BenchLoad(a) => tools::bench_load(a),
        Command::BenchEcho(a) => tools::bench_echo(a),
        Command::Nodes(a) => tools::nodes(a),
        Command::Inspect(a) => tools::inspect(a),
        Command::Sim(a) => sim::run(a),
        Command::Sweep(a) => tools::sweep(a),
        Command::Model(a) => model::run(a),
        Command::Layout(a) => layout::run(a),
        Command::CliReference => {
            print!("{}", reference_markdown());
            Ok(EXIT_OK)
        }
        Command::ReportSchema { json } => {
            match json {
                None => print!("{}", report_schema::markdown()),
                Some(kind) => {
                    let all = report_schema::schemas();
                    let Some((_, _, s)) = all.iter().find(|(n, _, _)| *n == kind) else {
                        let names: Vec<&str> = all.iter().map(|(n, _, _)| *n).collect();
                        return Err(error::BadInput(format!(
                            "--json: expected one of {}, got `{kind}`",
                            names.join(", ")
                        ))
                        .into());
                    };
                    println!("{s}");
                }
            }
            Ok(EXIT_OK)
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    /// The help of `--scenario` and `--law` names every built-in scenario
    /// and every law, so it cannot fall behind the lists.
    #[test]
    fn the_help_names_every_scenario_and_law() {
        let cmd = super::Cli::command();
        let sim = cmd.find_subcommand("sim").expect("sim");
        let help = |id: &str| {
            sim.get_arguments()
                .find(|a| a.get_id() == id)
                .and_then(|a| a.get_help())
                .map(|h| h.to_string())
                .unwrap_or_default()
        };
        for (name, _) in vservo_model::scenario::BUILTIN {
            assert!(
                help("scenario").contains(name),
                "--scenario help lacks {name}"
            );
        }
        for law in vservo_model::Law::ALL {
            assert!(
                help("law").contains(law.name()),
                "--law help lacks {}",
                law.name()
            );
        }
    }

    /// A mistyped name gets the nearest one; a name far from all gets none.
    #[test]
    fn a_mistyped_name_is_answered_with_the_nearest() {
        assert_eq!(
            vservo_model::Law::did_you_mean("simplifed"),
            ", did you mean `simplified`?"
        );
        let e = vservo_model::Scenario::load("papr")
            .unwrap_err()
            .to_string();
        assert!(e.contains("did you mean `paper`?"), "{e}");
        assert_eq!(vservo_model::Law::did_you_mean("zzzz"), "");
    }
}

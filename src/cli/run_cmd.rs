//! `vservo run`: the loop in four processes, the supervisor launching the
//! stages.

use std::path::PathBuf;
use std::time::Duration;

use vservo_model::Scenario;
use vservo_supervisor::{launch, record};

use super::args::{ScenarioArgs, check_instance, parse_law, parse_mode, write_json};
use super::error::{BadInput, Failure};
use crate::summary;

/// Run the loop in four processes over iceoryx2 (the supervisor launches plant, vision and controller).
#[derive(clap::Args)]
pub struct RunArgs {
    /// The scenario and its overrides, as every command takes them.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// lockstep (deterministic, as fast as the loop allows) or realtime (1 kHz absolute ticks).
    #[arg(long, default_value = "lockstep")]
    pub mode: String,
    /// Record every service to this MCAP file.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Write the JSON report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Draw the run against time (events, ‖ψ‖ with R1 and R2, errors, cond(J_R), depth) over its image plane, and a page per joint as NAME-joints.EXT beside it: SVG, or PNG when the name ends in `.png`.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Run instance name (default: unique per process).
    #[arg(long)]
    pub instance: Option<String>,
    /// Serve the recording's channels live to Foxglove over its WebSocket
    /// protocol at HOST:PORT (port 0: any free one; the address taken is
    /// printed). Decimated for display, and never waited for.
    #[arg(long, value_name = "HOST:PORT")]
    pub foxglove: Option<String>,
    /// Record every Nth camera frame (0: none).
    #[arg(long, default_value_t = 20)]
    pub record_image_every: u64,
    /// Downsample recorded frames by this factor per side.
    #[arg(long, default_value_t = 2)]
    pub record_image_scale: u32,
    /// How the recording's chunks are compressed: lz4, zstd (smaller,
    /// slower to write) or none (fastest to write, largest).
    #[arg(long, default_value = "lz4", value_name = "KIND")]
    pub record_compression: String,
    /// How long each stage may take to report ready (s).
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub ready_timeout: f64,
    /// Timer slack the stages request in realtime mode (ns; Linux default 50000).
    #[arg(long, default_value_t = 1)]
    pub timer_slack_ns: u64,
    /// Do not pin the stages to CPUs (by default, with two or more CPUs,
    /// the plant gets one and vision, controller and supervisor share another).
    #[arg(long)]
    pub no_pin: bool,
    /// Lockstep: µs each stage polls for its next input (yielding the CPU)
    /// before blocking (0: always block). Realtime: default 100 (0 on one
    /// CPU); µs before an input is due (or a tick) at which a stage stops
    /// sleeping and polls.
    #[arg(long)]
    pub spin_us: Option<u64>,
    /// Print a progress line to stderr every S simulated seconds.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub progress_every: Option<f64>,
    /// What to do when vision or the controller dies: no (stop in a safe
    /// hold) or on-failure (restart it and resume the run; in realtime the
    /// arm keeps the last torque meanwhile and is held if the new stage is
    /// not serving within the features' age limit).
    #[arg(long, default_value = "no")]
    pub restart: String,
    /// A stage started by someone else (repeatable: plant, vision or
    /// controller): the supervisor does not spawn it, waits --ready-timeout
    /// for its ready hello on the instance's services, and supervises it
    /// like its own (docs/wire.md). Start it with the same --instance,
    /// --mode and scenario, e.g. `vservo vision --instance I`.
    #[arg(long, value_name = "ROLE")]
    pub external: Vec<String>,
    /// Open the run's shared memory, files and sockets to this group (a
    /// name or a gid) as well as to their owner, never to others, so that a
    /// stage under an account of its own in that group can join (give the
    /// stage the same flag). iceoryx2's folder is then /tmp/iceoryx2.gid<G>/.
    #[arg(long, value_name = "GROUP")]
    pub ipc_group: Option<String>,
    /// Transport between the processes: iceoryx2 (zero-copy shared memory),
    /// uds (Unix stream sockets, every sample copied whole; the baseline) or
    /// zenoh (stages on other hosts; needs a build with `--features zenoh`).
    #[arg(long, default_value = "iceoryx2")]
    pub transport: String,
    /// With --transport zenoh: where the supervisor's Zenoh router listens
    /// (repeatable; default a free loopback port, QUIC with the TLS flags),
    /// e.g. quic/0.0.0.0:7447 for external stages on other hosts.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_listen: Vec<String>,
    /// With --transport zenoh: endpoints the router connects to, for an
    /// external stage that listens (`--zenoh-listen` on the stage).
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_connect: Vec<String>,
    /// Mutual TLS on the Zenoh links (the stages the run starts show the
    /// run's certificate), and when they may be plain.
    #[command(flatten)]
    pub zenoh_security: super::args::ZenohSecurity,
    /// A vision or controller whose output does not advance for this many
    /// ms is a hung stage: fault and safe hold (default: 20 in realtime, 500
    /// in lockstep, whose pace depends on the CPU share it gets).
    #[arg(long, allow_negative_numbers = true)]
    pub stall_ms: Option<f64>,
    /// The same limit for the plant (default: the larger of --stall-ms and
    /// 250): a host that stalls the plant for tens of ms is survivable, the
    /// plant moves its schedule on and counts an overrun.
    #[arg(long, allow_negative_numbers = true)]
    pub plant_stall_ms: Option<f64>,
    /// Realtime: run the loop under SCHED_FIFO — the supervisor's loop at
    /// P, vision and the controller at P + 1, the plant at P + 2 — so no
    /// time-sharing task delays a wake-up (0: time sharing; needs root or
    /// CAP_SYS_NICE, else the run warns and goes on time-shared).
    #[arg(long, value_name = "P", default_value_t = 50,
          value_parser = clap::value_parser!(i32).range(0..=97))]
    pub rt_priority: i32,
    /// Test build only: extra arguments for one stage, ROLE=ARGS.
    #[cfg(feature = "test-stages")]
    #[arg(long, hide = true, value_name = "ROLE=ARGS")]
    pub stage_args: Vec<String>,
}

/// Runs `vservo run`.
pub fn run(a: RunArgs) -> Result<i32, Failure> {
    let sc = a.scenario.load()?;
    super::args::check_run_outputs(&a.scenario, &a.record, &a.report, &a.plot)?;
    // A mistyped law is refused before anything starts.
    a.scenario.law.as_deref().map(parse_law).transpose()?;
    if sc.vision.mode == vservo_model::scenario::VisionMode::Ideal {
        return Err(BadInput("vision.mode = \"ideal\" is an analysis option of `vservo sim`; `vservo run` always extracts features from the pixels".into()).into());
    }
    let opts = run_options(&a, &sc)?;
    super::args::share_with_ipc_group(opts.transport, a.ipc_group.as_deref())?;
    let out = launch::run(&sc, &opts)?;
    summary::print_run(&out.report);
    if let Some(e) = &out.report.error {
        eprintln!("vservo: {e}");
    }
    if let Some(e) = out.report.recording.as_ref().and_then(|r| r.error.as_ref()) {
        eprintln!(
            "vservo: the recording ended before the run: {e} (the file holds what was written until then)"
        );
    }
    if let Some(p) = &a.report {
        write_json(p, &out.report)?;
    }
    if let (Some(p), Some(tr)) = (a.plot.as_deref(), out.trace.as_ref()) {
        let marks = crate::plot::marks_of(&out.report.events);
        crate::plot::trace(p, &sc, &out.report.header.law, tr, &marks)?;
    }
    Ok(out.code)
}

/// The launcher's options from `run`'s flags and the loaded scenario, each
/// checked: a value outside what the loop can take is bad input (exit 2).
pub fn run_options(a: &RunArgs, sc: &Scenario) -> Result<launch::RunOptions, Failure> {
    let mode = parse_mode(&a.mode)?;
    let realtime = mode == vservo_runtime::Mode::Realtime;
    if let Some(i) = &a.instance {
        check_instance(i)?;
    }
    // A timeout below a millisecond would round to none at all.
    if !(a.ready_timeout.is_finite() && (1e-3..=3600.0).contains(&a.ready_timeout)) {
        return Err(BadInput(format!(
            "--ready-timeout: expected 0.001 ≤ S ≤ 3600 s, got {}",
            a.ready_timeout
        ))
        .into());
    }
    // A stage polls for its input from this long before it is due: at half
    // the period or more it would never sleep, and under SCHED_FIFO it
    // would starve the supervisor on its CPU.
    let period_us = sc.dt() * 1e6;
    if let Some(s) = a.spin_us
        && s as f64 > 0.5 * period_us
    {
        return Err(BadInput(format!(
            "--spin-us: expected at most half the loop period ({} µs), got {s}",
            0.5 * period_us
        ))
        .into());
    }
    if let Some(p) = a.progress_every
        && !(p.is_finite() && p > 0.0)
    {
        return Err(BadInput(format!(
            "--progress-every: expected a positive time in s, got {p}"
        ))
        .into());
    }
    // More slack than a period makes every wake-up late by up to a period.
    if a.timer_slack_ns as f64 > period_us * 1e3 {
        return Err(BadInput(format!(
            "--timer-slack-ns: expected at most the loop period ({} ns), got {}",
            period_us * 1e3,
            a.timer_slack_ns
        ))
        .into());
    }
    if a.record_image_scale > 64 {
        return Err(BadInput(format!(
            "--record-image-scale: expected at most 64, got {}",
            a.record_image_scale
        ))
        .into());
    }
    let stall_ms = a.stall_ms.unwrap_or(if realtime { 20.0 } else { 500.0 });
    if !(stall_ms.is_finite() && (1.0..=600_000.0).contains(&stall_ms)) {
        return Err(BadInput(format!(
            "--stall-ms: expected 1 to 600 000 ms, got {stall_ms}"
        ))
        .into());
    }
    let plant_stall_ms = a.plant_stall_ms.unwrap_or(stall_ms.max(250.0));
    if !(plant_stall_ms.is_finite() && (1.0..=600_000.0).contains(&plant_stall_ms)) {
        return Err(BadInput(format!(
            "--plant-stall-ms: expected 1 to 600 000 ms, got {plant_stall_ms}"
        ))
        .into());
    }
    if sc.faults.delay_us as f64 * 1e-3 >= stall_ms {
        return Err(BadInput(format!(
            "--delay-us: {} µs of added latency is no shorter than the stall limit ({stall_ms} ms, --stall-ms): every step would be judged a hung stage",
            sc.faults.delay_us
        ))
        .into());
    }
    let transport = super::args::parse_transport(&a.transport)?;
    let zenoh_tls = super::args::check_zenoh_endpoints(
        transport,
        &a.zenoh_connect,
        &a.zenoh_listen,
        &a.zenoh_security,
    )?;
    Ok(launch::RunOptions {
        stage_args: stage_args(a)?,
        law: a.scenario.law.clone(),
        mode,
        instance: a
            .instance
            .clone()
            .unwrap_or_else(|| format!("run{}", std::process::id())),
        record: a.record.clone(),
        live: a.foxglove.as_deref().map(foxglove_address).transpose()?,
        images: record::ImageOptions {
            every: a.record_image_every,
            scale: a.record_image_scale.max(1),
        },
        compression: compression(&a.record_compression)?,
        ready_timeout: Duration::from_secs_f64(a.ready_timeout),
        timer_slack_ns: a.timer_slack_ns,
        keep_trace: a.plot.is_some(),
        pin: !a.no_pin && vservo_ipc::cpus() >= 2,
        // The default never polls past half the period, whatever the rate.
        spin_us: a.spin_us.unwrap_or_else(|| {
            launch::default_spin_us_over(mode, transport).min((sc.dt() * 0.5e6) as u64)
        }),
        progress_every: a.progress_every,
        rt_priority: if realtime { a.rt_priority } else { 0 },
        restart: match a.restart.as_str() {
            "no" => false,
            "on-failure" => true,
            r => {
                return Err(
                    BadInput(format!("--restart: expected no or on-failure, got `{r}`")).into(),
                );
            }
        },
        transport,
        zenoh_listen: a.zenoh_listen.clone(),
        zenoh_connect: a.zenoh_connect.clone(),
        zenoh_tls,
        zenoh_insecure: a.zenoh_security.zenoh_insecure,
        external: {
            let mut e = [false; 3];
            for r in &a.external {
                let i = ["plant", "vision", "controller"]
                    .iter()
                    .position(|n| n == r)
                    .ok_or_else(|| {
                        BadInput(format!(
                            "--external: expected plant, vision or controller, got `{r}`"
                        ))
                    })?;
                e[i] = true;
            }
            e
        },
        stall_timeout: Duration::from_secs_f64(stall_ms * 1e-3),
        plant_stall_timeout: Duration::from_secs_f64(plant_stall_ms * 1e-3),
    })
}

/// The test build's `--stage-args ROLE=ARGS`, per role.
fn stage_args(_a: &RunArgs) -> Result<[Vec<String>; 3], Failure> {
    #[allow(unused_mut)]
    let mut extra: [Vec<String>; 3] = Default::default();
    #[cfg(feature = "test-stages")]
    for a in &_a.stage_args {
        let (role, args) = a.split_once('=').unwrap_or((a, ""));
        let i = ["plant", "vision", "controller"]
            .iter()
            .position(|r| *r == role)
            .ok_or_else(|| BadInput(format!("--stage-args: unknown role `{role}`")))?;
        extra[i].extend(args.split_whitespace().map(String::from));
    }
    Ok(extra)
}

/// `--record-compression`, or a message naming the flag and what it takes.
pub(super) fn compression(s: &str) -> Result<record::Compression, BadInput> {
    record::Compression::parse(s).ok_or_else(|| {
        BadInput(format!(
            "--record-compression: expected {}, got `{s}`",
            record::Compression::NAMES
        ))
    })
}

/// `--foxglove HOST:PORT`: an address, or a host name resolved here (the
/// first address it has; `localhost:8765` is 127.0.0.1:8765 or [::1]:8765).
pub(super) fn foxglove_address(s: &str) -> Result<std::net::SocketAddr, BadInput> {
    use std::net::ToSocketAddrs;
    let bad = |why: String| {
        BadInput(format!(
            "--foxglove: expected HOST:PORT (e.g. 127.0.0.1:8765 or localhost:8765), got `{s}`: {why}"
        ))
    };
    if let Ok(a) = s.parse() {
        return Ok(a);
    }
    let mut addrs = s.to_socket_addrs().map_err(|e| bad(e.to_string()))?;
    // IPv4 first where the name has both: the viewer most often asks for it.
    let all: Vec<_> = addrs.by_ref().collect();
    all.iter()
        .find(|a| a.is_ipv4())
        .or(all.first())
        .copied()
        .ok_or_else(|| bad("the name has no address".into()))
}

#[cfg(test)]
mod tests {
    use super::foxglove_address;

    #[test]
    fn the_live_view_takes_an_address_or_a_host_name() {
        assert_eq!(
            foxglove_address("127.0.0.1:8765").unwrap(),
            "127.0.0.1:8765".parse().unwrap()
        );
        let a = foxglove_address("localhost:8765").unwrap();
        assert!(a.ip().is_loopback() && a.port() == 8765, "{a}");
        // No port: refused, naming the flag.
        let e = foxglove_address("localhost").unwrap_err().to_string();
        assert!(e.starts_with("--foxglove: expected HOST:PORT"), "{e}");
    }
}

//! The tool commands: `bench` (and its helper roles), `nodes`, `inspect`
//! and `sweep`.

use std::path::PathBuf;

use anyhow::Result;
use serde_json::json;

use super::args::{parse_law, write_json};
use super::error::{BadInput, Failure};
use crate::{bench, sweep as grid};
use vservo_runtime::exit::{EXIT_FAILURE, EXIT_OK};

/// Measure loop throughput and latency against the in-process floor, raw IPC and a timer loop.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// Short runs: a smoke test of the benchmark itself.
    #[arg(long)]
    pub quick: bool,
    /// Length of the realtime run (s; default 20, with --quick 5).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Write the results as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// SCHED_FIFO base priority of the realtime run, as `run
    /// --rt-priority`; the same run is then repeated time-shared for
    /// comparison (0: time-shared only).
    #[arg(long, value_name = "P", default_value_t = 50,
          value_parser = clap::value_parser!(i32).range(0..=97))]
    pub rt_priority: i32,
    /// Start N busy time-shared processes for the realtime runs and the
    /// timer loop: the loop's latency under load.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub load: u32,
    /// Soak instead: only the realtime loop, for S seconds, with every
    /// process's resident memory sampled once a second; the table gives its
    /// growth after the first minute.
    #[arg(long, value_name = "S")]
    pub soak: Option<f64>,
    /// With --soak: record the run to this MCAP file as `run --record` does.
    #[arg(long, value_name = "FILE", requires = "soak")]
    pub soak_record: Option<PathBuf>,
    /// Rates instead: only the realtime loop, at each of these loop rates
    /// (Hz, comma-separated, e.g. 1000,2000,4000) for --duration seconds
    /// each, beside the timer floor at the same period.
    #[arg(
        long,
        value_name = "HZ,..",
        value_delimiter = ',',
        conflicts_with = "soak"
    )]
    pub rates: Option<Vec<f64>>,
    /// Camera sizes instead: for each WxH (comma-separated, e.g.
    /// 640x480,1280x1024,1920x1080), without and with pixel noise, the
    /// four-process lockstep loop and the realtime loop for --duration
    /// seconds.
    #[arg(long, value_name = "WxH,..", value_delimiter = ',', conflicts_with_all = ["soak", "rates"])]
    pub resolution: Option<Vec<String>>,
}

/// Burns a CPU until its parent is gone (the load of `vservo bench --load`).
#[derive(clap::Args)]
pub struct BenchLoadArgs {
    /// Parent pid: stop when it is gone.
    #[arg(long)]
    pub parent: Option<u32>,
}

/// The echo side of the benchmark's ping-pong (started by `vservo bench`).
#[derive(clap::Args)]
pub struct BenchEchoArgs {
    /// iceoryx2 instance.
    #[arg(long)]
    pub instance: Option<String>,
    /// Echo 307 KB frames.
    #[arg(long)]
    pub frame: bool,
    /// Echo 64 B samples.
    #[arg(long)]
    pub small: bool,
    /// Unix socket path (instead of iceoryx2).
    #[arg(long)]
    pub uds: Option<String>,
    /// Echo over Zenoh instead, connecting to this endpoint.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_connect: Option<String>,
    /// Message size for the Unix socket.
    #[arg(long, default_value_t = 64)]
    pub size: usize,
    /// Parent pid.
    #[arg(long)]
    pub parent: Option<u32>,
    /// The cache-line ping-pong over this shared file, pinned to --cpu.
    #[arg(long)]
    pub floor: Option<PathBuf>,
    /// CPU to pin to (with --floor).
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Busy-poll for pings instead of waiting on events (iceoryx2, with
    /// --small and --cpu).
    #[arg(long)]
    pub poll: bool,
    /// Be the ping side of a Zenoh ping-pong in a process of its own, and
    /// print its JSON (with --frame or --small, --rounds, --tag).
    #[arg(long)]
    pub zenoh_ping: bool,
    /// Rounds of the Zenoh ping side.
    #[arg(long, default_value_t = 1000)]
    pub rounds: u64,
    /// Tag of the Zenoh ping side's instance.
    #[arg(long, default_value = "z")]
    pub tag: String,
    /// Zenoh over mutual TLS with the bench's ca.pem, cert.pem and key.pem
    /// in this folder.
    #[arg(long, value_name = "DIR")]
    pub zenoh_tls: Option<PathBuf>,
}

/// Count the iceoryx2 nodes on this machine (alive and dead); `--clean` removes the dead ones' resources.
#[derive(clap::Args)]
pub struct NodesArgs {
    /// Remove the resources of dead nodes.
    #[arg(long)]
    pub clean: bool,
}

/// List the channels, schemas and message counts of an MCAP recording.
#[derive(clap::Args)]
pub struct InspectArgs {
    /// The recording.
    pub file: PathBuf,
}

/// What this host gives a 1 kHz loop.
#[derive(clap::Args)]
pub struct DoctorArgs {
    /// Write the findings as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Seconds of FIFO timer measurement on each CPU.
    #[arg(long, default_value_t = 2.0)]
    pub seconds: f64,
}

/// `vservo doctor`: exit 0 when nothing blocks a 1 kHz loop, 1 otherwise.
pub fn doctor(a: DoctorArgs) -> Result<i32, Failure> {
    if !(a.seconds.is_finite() && (0.01..=600.0).contains(&a.seconds)) {
        return Err(BadInput(format!(
            "--seconds: expected 0.01 to 600 s, got {}",
            a.seconds
        ))
        .into());
    }
    let (v, table) = crate::doctor::run(a.seconds);
    print!("{table}");
    if let Some(p) = &a.json {
        write_json(p, &v)?;
    }
    Ok(if v.fit { EXIT_OK } else { EXIT_FAILURE })
}

/// Replay a recording through a fresh controller and monitor.
#[derive(clap::Args)]
pub struct ReplayArgs {
    /// The recording (`run --record` or `sim --record`).
    pub file: PathBuf,
    /// Check that every torque and supervisor status equals the recorded
    /// one bit for bit; exit 1 naming the first step that differs.
    #[arg(long)]
    pub verify: bool,
    /// What-if: another law than the recording's (open loop).
    #[arg(long)]
    pub law: Option<String>,
    /// What-if: another scenario than the recording's (open loop).
    #[arg(long)]
    pub scenario: Option<String>,
    /// Write the JSON report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Run a grid of laws × maneuver times on all cores (the paper's Fig. 2).
#[derive(clap::Args)]
pub struct SweepArgs {
    /// Built-in scenario name or TOML path.
    #[arg(long, default_value = "paper")]
    pub scenario: String,
    /// Comma-separated laws.
    #[arg(long, default_value = "full,simplified,task-ct", value_delimiter = ',')]
    pub laws: Vec<String>,
    /// Comma-separated maneuver times (s).
    #[arg(long, default_value = "40,30,20,15,10,7.5,5", value_delimiter = ',')]
    pub times: Vec<f64>,
    /// Write the rows as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw max tip error against T, one line per law: SVG, or PNG when the name ends in `.png`.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Also vary a scenario key: KEY=V1,V2,… (repeatable; the grid is the
    /// product, and each row carries the keys varied).
    #[arg(long, value_name = "KEY=V1,V2,…")]
    pub vary: Vec<String>,
    /// Run only shard K of N (0 ≤ K < N): the rows whose grid index is K
    /// modulo N, for a batch engine's array job; `--merge` joins the shards.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Join the JSON of shards (`--shard … --json`) instead of running;
    /// writes the whole grid's JSON to --json and prints its table.
    #[arg(long, value_name = "FILE", num_args = 1..)]
    pub merge: Vec<PathBuf>,
}

/// `--shard K/N`.
fn parse_shard(s: &str) -> Result<(usize, usize), Failure> {
    let bad = || BadInput(format!("--shard: expected K/N with 0 ≤ K < N, got `{s}`"));
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (usize, usize) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || k >= n {
        return Err(bad().into());
    }
    Ok((k, n))
}

/// `vservo sweep --merge`.
fn sweep_merge(a: &SweepArgs) -> Result<i32, Failure> {
    let mut parts = Vec::new();
    for f in &a.merge {
        // A shard's JSON is some kilobytes a row.
        let text = vservo_model::bounded::read_text_bounded(f, 256 << 20)
            .map_err(|e| BadInput(format!("--merge: {}: {e}", f.display())))?;
        let v: grid::SweepOutput = serde_json::from_str(&text).map_err(|e| {
            BadInput(format!(
                "--merge: {}: not the JSON of `sweep --shard K/N --json`: {e}",
                f.display()
            ))
        })?;
        parts.push((f.display().to_string(), v));
    }
    let v = grid::merge(&parts).map_err(BadInput)?;
    let keys = &v.vary;
    let w = crate::sweep::law_column();
    println!(
        "{:<w$} {:>7} {:>14} {}",
        "law",
        "T (s)",
        "tip max (mm)",
        keys.join(" ")
    );
    for r in &v.rows {
        let vals: Vec<String> = keys
            .iter()
            .map(|k| r.vary.get(k).map_or(String::new(), |x| x.to_string()))
            .collect();
        println!(
            "{:<w$} {:>7} {:>14.5} {}",
            r.law,
            r.maneuver_time_s,
            r.tip_error_max_mm,
            vals.join(" ")
        );
    }
    if let Some(p) = &a.json {
        write_json(p, &v)?;
    }
    Ok(EXIT_OK)
}

/// `vservo bench`.
pub fn bench(a: BenchArgs) -> Result<i32, Failure> {
    if let Some(secs) = a.soak {
        if !(secs.is_finite() && (1.0..=86_400.0).contains(&secs)) {
            return Err(BadInput(format!("--soak: expected 1 to 86 400 s, got {secs}")).into());
        }
        let (v, table) = bench::soak(secs, a.rt_priority, a.soak_record.as_deref())?;
        print!("{table}");
        if let Some(p) = &a.json {
            write_json(p, &v)?;
        }
        return Ok(EXIT_OK);
    }
    if let Some(sizes) = &a.resolution {
        let mut parsed = Vec::new();
        for t in sizes {
            let bad = || {
                BadInput(format!(
                    "--resolution: expected WIDTHxHEIGHT such as 1280x1024, got {t:?}"
                ))
            };
            let (w, h) = t.split_once(['x', 'X']).ok_or_else(bad)?;
            let (w, h): (usize, usize) = (
                w.trim().parse().map_err(|_| bad())?,
                h.trim().parse().map_err(|_| bad())?,
            );
            // The scenario's own checks name the camera key at fault.
            let sc = bench::sized_scenario(w, h, 0.0)?;
            if let Err((key, why)) = sc.validate() {
                return Err(BadInput(format!("--resolution {t}: {key}: {why}")).into());
            }
            parsed.push((w, h));
        }
        let secs = a.duration.unwrap_or(if a.quick { 3.0 } else { 10.0 });
        if !(secs.is_finite() && (1.0..=3_600.0).contains(&secs)) {
            return Err(BadInput(format!("--duration: expected 1 to 3 600 s, got {secs}")).into());
        }
        let (v, table) = bench::resolutions(&parsed, secs, a.rt_priority)?;
        print!("{table}");
        if let Some(p) = &a.json {
            write_json(p, &v)?;
        }
        return Ok(EXIT_OK);
    }
    if let Some(rates) = &a.rates {
        if let Some(bad) = rates
            .iter()
            .find(|r| !(r.is_finite() && (100.0..=20_000.0).contains(*r)))
        {
            return Err(BadInput(format!(
                "--rates: expected rates from 100 to 20 000 Hz, got {bad}"
            ))
            .into());
        }
        let secs = a.duration.unwrap_or(if a.quick { 5.0 } else { 20.0 });
        if !(secs.is_finite() && (1.0..=3_600.0).contains(&secs)) {
            return Err(BadInput(format!("--duration: expected 1 to 3 600 s, got {secs}")).into());
        }
        let (v, table) = bench::rates(rates, secs, a.rt_priority)?;
        print!("{table}");
        if let Some(p) = &a.json {
            write_json(p, &v)?;
        }
        return Ok(EXIT_OK);
    }
    let opts = bench::BenchOptions {
        quick: a.quick,
        duration: a.duration.unwrap_or(if a.quick { 5.0 } else { 20.0 }),
        rt_priority: a.rt_priority,
        load: a.load,
    };
    let (v, table) = bench::run(&opts)?;
    print!("{table}");
    if let Some(p) = &a.json {
        write_json(p, &v)?;
    }
    Ok(EXIT_OK)
}

/// The load of `vservo bench --load`.
pub fn bench_load(a: BenchLoadArgs) -> Result<i32, Failure> {
    bench::burn(a.parent);
    Ok(EXIT_OK)
}

/// The echo side of the benchmark's ping-pong.
pub fn bench_echo(a: BenchEchoArgs) -> Result<i32, Failure> {
    if let Some(p) = &a.floor {
        bench::echo_floor(p, a.cpu, a.parent)?;
        return Ok(EXIT_OK);
    }
    if a.zenoh_ping {
        // The ping side's error goes to its parent as JSON, with its exit.
        return Ok(
            match bench::zenoh_ping_once(a.frame, a.rounds, &a.tag, a.zenoh_tls.as_deref()) {
                Ok(v) => {
                    println!("{}", json!(v));
                    EXIT_OK
                }
                Err(e) => {
                    println!("{}", json!({"error": format!("{e:#}")}));
                    1
                }
            },
        );
    }
    if a.poll {
        bench::echo_iceoryx2_polled(a.instance.as_deref().unwrap_or("bench"), a.cpu, a.parent)?;
        return Ok(EXIT_OK);
    }
    match &a.uds {
        Some(path) => bench::echo_uds(path, a.size)?,
        None => {
            const NAME: &str = "vservo-bench-echo";
            let node = match &a.zenoh_connect {
                Some(ep) => vservo_ipc::zenoh_node(
                    NAME,
                    &vservo_ipc::ZenohLinks {
                        connect: vec![ep.clone()],
                        tls: bench::tls_files(a.zenoh_tls.as_deref()),
                        ..Default::default()
                    },
                )?,
                None => vservo_ipc::node(NAME, vservo_ipc::Transport::Iceoryx2)?,
            };
            bench::echo_iceoryx2(
                &node,
                a.instance.as_deref().unwrap_or("bench"),
                a.frame,
                a.parent,
            )?
        }
    }
    Ok(EXIT_OK)
}

/// `vservo nodes`.
pub fn nodes(a: NodesArgs) -> Result<i32, Failure> {
    let (mut cleaned, mut failed, mut leftovers) = (0, 0, (0, 0));
    if a.clean {
        // Counted before this command's own node exists: making it
        // already cleans the dead nodes, which a count after would miss.
        let before = vservo_ipc::count_nodes()?.1;
        let node = vservo_ipc::node("vservo-nodes", vservo_ipc::Transport::Iceoryx2)?;
        (cleaned, failed) = vservo_ipc::cleanup_dead_nodes_counted(&node);
        let after = vservo_ipc::count_nodes()?.1;
        cleaned = cleaned.max(before.saturating_sub(after));
        leftovers = vservo_supervisor::launch::remove_leftovers();
    }
    let (alive, dead) = vservo_ipc::count_nodes()?;
    let r = NodesReport {
        alive,
        dead,
        cleaned,
        failed_cleanups: failed,
        removed_run_folders: leftovers.0,
        removed_locks: leftovers.1,
    };
    println!("{}", serde_json::to_string(&r).expect("JSON"));
    Ok(EXIT_OK)
}

/// What `vservo nodes` prints (one JSON line).
#[derive(Debug, Clone, Copy, serde::Serialize, schemars::JsonSchema)]
pub struct NodesReport {
    /// iceoryx2 nodes alive on this machine.
    pub alive: u64,
    /// Nodes of processes that died without removing them.
    pub dead: u64,
    /// Dead nodes removed (`--clean`).
    pub cleaned: u64,
    /// Dead nodes that could not be removed.
    pub failed_cleanups: u64,
    /// Run folders of dead runs removed.
    pub removed_run_folders: usize,
    /// Instance locks of dead runs removed.
    pub removed_locks: usize,
}

/// `vservo replay`.
pub fn replay(a: ReplayArgs) -> Result<i32, Failure> {
    let law = a.law.as_deref().map(parse_law).transpose()?;
    let scenario = a
        .scenario
        .as_deref()
        .map(|s| super::args::load_scenario_any(s, None))
        .transpose()?;
    let out = vservo_supervisor::replay::replay(
        &a.file,
        &vservo_supervisor::replay::ReplayOptions {
            law,
            scenario,
            verify: a.verify,
        },
    )?;
    let r = &out.report;
    println!(
        "vservo replay ({}): scenario {} law {}, {} steps, {} torques and {} statuses compared",
        r["mode"].as_str().unwrap_or("?"),
        r["scenario"].as_str().unwrap_or("?"),
        r["law"].as_str().unwrap_or("?"),
        r["steps"],
        r["torques_compared"],
        r["statuses_compared"]
    );
    if !out.same_inputs {
        println!(
            "  open loop: the torques this law would have sent on the recorded states; max |Δτ| {:.6} N·m, rms {:.6} N·m",
            r["torque_max_abs_diff"].as_f64().unwrap_or(f64::NAN),
            r["torque_rms_diff"].as_f64().unwrap_or(f64::NAN)
        );
    }
    match &out.first_difference {
        None => println!("  every torque and status equals the recorded one, bit for bit"),
        Some(d) => println!(
            "  first difference at step {}: {} recorded {} replayed {}",
            d.step, d.what, d.recorded, d.replayed
        ),
    }
    if let Some(p) = &a.report {
        write_json(p, r)?;
    }
    // A difference is a failure unless it is what a what-if asked for.
    Ok(match &out.first_difference {
        Some(_) if a.verify || out.same_inputs => EXIT_FAILURE,
        _ => EXIT_OK,
    })
}

/// `vservo inspect`.
pub fn inspect(a: InspectArgs) -> Result<i32, Failure> {
    print!("{}", vservo_supervisor::record::inspect(&a.file)?);
    Ok(EXIT_OK)
}

/// `vservo sweep`.
pub fn sweep(a: SweepArgs) -> Result<i32, Failure> {
    if !a.merge.is_empty() {
        return sweep_merge(&a);
    }
    let sc = super::args::load_scenario_any(&a.scenario, None)?;
    let laws = a
        .laws
        .iter()
        .map(|l| parse_law(l))
        .collect::<Result<Vec<_>>>()?;
    for &t in &a.times {
        let max = vservo_model::scenario::MAX_DURATION_S;
        if !(t.is_finite() && t > 0.0 && t <= max) {
            return Err(BadInput(format!(
                "--times: expected times in s above 0 and at most {max} (as run and sim take), got {t}"
            ))
            .into());
        }
    }
    let vary = a
        .vary
        .iter()
        .map(|v| grid::Vary::parse(v).map_err(BadInput))
        .collect::<Result<Vec<_>, _>>()?;
    let shard = a.shard.as_deref().map(parse_shard).transpose()?;
    let points = grid::grid(&sc, &laws, &a.times, &vary)?;
    let size = points.len();
    let mine: Vec<grid::Point> = match shard {
        Some((k, n)) => points.into_iter().filter(|p| p.index % n == k).collect(),
        None => points,
    };
    let rows = grid::run_points(&mine, a.jobs)?;
    print!("{}", grid::table(&rows));
    if let Some(p) = &a.json {
        let grid_info = grid::GridInfo {
            vary: vary.iter().map(|v| v.key.clone()).collect(),
            size,
            shard: shard.map(|(k, n)| format!("{k}/{n}")),
            laws: laws.clone(),
            times: a.times.clone(),
        };
        write_json(p, &grid::SweepOutput::new(&sc, &rows, grid_info))?;
    }
    if let Some(p) = &a.plot {
        grid::plot(p, &sc, &rows)?;
    }
    Ok(EXIT_OK)
}

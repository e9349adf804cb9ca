//! The arguments every command shares: the scenario with its overrides
//! (`--law`, `--maneuver-time`, the fault flags), and what a stage process
//! is started with; and the parsing of names into types, with exit-code-2
//! messages that name the flag.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use vservo_model::scenario::Hop;
use vservo_model::{Law, Scenario};

use super::error::BadInput;

/// The scenario and its overrides, shared by `sim`, `run`, `certify` and the stages.
#[derive(clap::Args, Clone)]
pub struct ScenarioArgs {
    /// Built-in scenario name (paper, certified, puma560-3pt, puma560-4pt, ur5-3pt, panda-3pt, so101-3pt) or path to a TOML file.
    #[arg(long, default_value = "paper")]
    pub scenario: String,
    /// Control law (default: the scenario's); the help names every law.
    #[arg(long, help = format!("Control law: {} (default: the scenario's)", Law::NAMES))]
    pub law: Option<String>,
    /// Maneuver time T in seconds (default: the scenario's).
    #[arg(long, allow_negative_numbers = true)]
    pub maneuver_time: Option<f64>,
    /// Probability that a frame is dropped at the camera → vision boundary.
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    pub drop_frames: Option<f64>,
    /// Drop bursts of N consecutive frames (with --drop-every).
    #[arg(long, value_name = "N")]
    pub drop_burst: Option<u64>,
    /// A burst every M frames.
    #[arg(long, value_name = "M")]
    pub drop_every: Option<u64>,
    /// Seed of the random drops.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Controller policy over a gap in the features: hold or predict.
    #[arg(long)]
    pub gap_policy: Option<String>,
    /// Add this many µs of latency at one hop (`vservo run`).
    #[arg(long, value_name = "D")]
    pub delay_us: Option<u64>,
    /// The hop for --delay-us: camera, features or torque.
    #[arg(long, value_name = "HOP")]
    pub delay_hop: Option<String>,
    /// Write NaN into one sample: HOP@STEP, HOP = state, features or torque.
    #[arg(long, value_name = "HOP@STEP")]
    pub inject_nan: Option<String>,
    /// Freeze the camera for N steps from STEP on: it repeats the capture
    /// of step STEP − 1 (same pixels, same capture step), as a stuck driver does.
    #[arg(long, value_name = "N@STEP")]
    pub freeze_camera: Option<String>,
}

impl ScenarioArgs {
    /// Loads the scenario with every override applied, a serial arm
    /// included.
    pub fn load(&self) -> Result<Scenario> {
        self.load_any()
    }

    /// [`ScenarioArgs::load`].
    pub fn load_any(&self) -> Result<Scenario> {
        let mut sc = load_scenario_any(&self.scenario, self.maneuver_time)?;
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

/// What the launcher passes a stage process.
#[derive(clap::Args, Clone)]
pub struct StageArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Run instance: services live under vservo/<instance>/.
    #[arg(long)]
    pub instance: String,
    /// lockstep or realtime.
    #[arg(long, default_value = "lockstep")]
    pub mode: String,
    /// Supervisor pid: the stage stops when it is gone.
    #[arg(long)]
    pub parent: Option<u32>,
    /// Timer slack requested in realtime mode (ns).
    #[arg(long, default_value_t = 1)]
    pub timer_slack_ns: u64,
    /// Pin the process to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Lockstep: µs to poll for the next input before blocking.
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// Plant: go on from this PlantState (hex of its bytes; the supervisor
    /// passes the last one it saw when it restarts a dead plant).
    #[arg(long, value_name = "HEX")]
    pub resume: Option<String>,
    /// The run's `--ipc-group`: what this stage creates is open to that
    /// group too (a name or a gid).
    #[arg(long, value_name = "GROUP")]
    pub ipc_group: Option<String>,
    /// Transport of the run: iceoryx2, uds or zenoh.
    #[arg(long, default_value = "iceoryx2")]
    pub transport: String,
    /// With --transport zenoh: the supervisor's endpoint to connect to,
    /// e.g. tcp/192.168.1.10:7447 (repeatable; the launcher passes its own).
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_connect: Vec<String>,
    /// With --transport zenoh: listen here instead (the supervisor connects
    /// to it with `run --zenoh-connect`), e.g. quic/0.0.0.0:7448.
    #[arg(long, value_name = "ENDPOINT")]
    pub zenoh_listen: Vec<String>,
    /// Mutual TLS on the Zenoh links, and when they may be plain.
    #[command(flatten)]
    pub zenoh_security: ZenohSecurity,
    /// Realtime: SCHED_FIFO priority of this stage (0: time sharing).
    #[arg(long, default_value_t = 0)]
    pub rt_priority: i32,
    /// Plant: also publish every Nth frame on `camera/recorded`, a service
    /// that loses none, for the recording (0: none).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub record_every: u64,
    /// Test build only: exit with an error before reporting ready.
    #[cfg(feature = "test-stages")]
    #[arg(long, hide = true)]
    pub fail_at_start: bool,
    /// Test build only: a thread of the stage that, this many ms after the
    /// start, runs under SCHED_FIFO at the stage's priority without ever
    /// yielding, for at most 5 s (so a failed watchdog cannot wedge the host).
    #[cfg(feature = "test-stages")]
    #[arg(long, hide = true, value_name = "MS")]
    pub hog_after_ms: Option<u64>,
    /// Test build only: write the allocations of the stage's steady loop
    /// here as JSON (`{"steps": N, "allocs": M}`, null if it never got warm).
    #[cfg(feature = "test-stages")]
    #[arg(long, hide = true, value_name = "FILE")]
    pub alloc_report: Option<std::path::PathBuf>,
}

/// Loads the scenario and applies the command-line overrides; a serial arm
/// is refused, as the loop runs the two-link arm.
pub fn load_scenario(name: &str, maneuver_time: Option<f64>) -> Result<Scenario> {
    let sc = load_scenario_any(name, maneuver_time)?;
    refuse_serial(&sc, name)?;
    Ok(sc)
}

fn refuse_serial(sc: &Scenario, name: &str) -> Result<()> {
    if sc.is_serial() {
        return Err(BadInput(format!(
            "scenario {name}: a serial arm ({} joints, from a DH table or a URDF file) runs in \
             `vservo sim`, `vservo run`, `vservo sweep`, `vservo model` and `vservo certify`",
            sc.serial_n()
        ))
        .into());
    }
    Ok(())
}

/// [`load_scenario`], a serial arm included.
pub fn load_scenario_any(name: &str, maneuver_time: Option<f64>) -> Result<Scenario> {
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
            "--law: unknown law `{s}`{}; expected one of {}",
            Law::did_you_mean(s),
            names.join(", ")
        ))
        .into()
    })
}

/// Writes pretty JSON to a file.
pub fn write_json<T: serde::Serialize + ?Sized>(path: &Path, v: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(v)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}

/// Parses `--mode`.
pub fn parse_mode(s: &str) -> Result<vservo_runtime::Mode> {
    vservo_runtime::Mode::parse(s)
        .ok_or_else(|| BadInput(format!("--mode: expected lockstep or realtime, got `{s}`")).into())
}

/// Checks an instance name: 1 to 40 of `A–Z a–z 0–9 _ -`, not starting
/// with `-`, so it is a valid iceoryx2 service and node name, a plain file
/// name (never a path), and never read as a flag on a stage's command line.
pub fn check_instance(name: &str) -> Result<(), BadInput> {
    let ok = (1..=40).contains(&name.len())
        && !name.starts_with('-')
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(BadInput(format!(
            "--instance: expected 1 to 40 characters of A–Z, a–z, 0–9, _ and -, not starting with -, got `{name}`"
        )))
    }
}

/// Parses `--resume`: a PlantState as the hex of its bytes.
pub fn state_from_hex(s: &str) -> Result<vservo_shm_types::PlantState, BadInput> {
    vservo_shm_types::state_from_hex(s).ok_or_else(|| {
        BadInput(format!(
            "--resume: expected {} hex digits (a PlantState), got {} characters",
            2 * std::mem::size_of::<vservo_shm_types::PlantState>(),
            s.len()
        ))
    })
}

/// Parses `--transport`; a transport this build lacks is bad input that
/// names the build command which has it.
pub fn parse_transport(s: &str) -> Result<vservo_ipc::Transport, BadInput> {
    let t = vservo_ipc::Transport::parse(s).ok_or_else(|| {
        BadInput(format!(
            "--transport: expected iceoryx2, uds or zenoh, got `{s}`"
        ))
    })?;
    if !t.available() {
        return Err(BadInput(format!(
            "--transport {s}: this vservo was built without it; build it with `{}`",
            vservo_ipc::ZENOH_BUILD
        )));
    }
    Ok(t)
}

/// `--ipc-group`: from now on, what this process creates over iceoryx2 is
/// open to `group` too (run and stages alike). The Unix-socket transport's
/// sockets are not iceoryx2's, so the two do not go together.
pub fn share_with_ipc_group(
    transport: vservo_ipc::Transport,
    group: Option<&str>,
) -> Result<(), BadInput> {
    let Some(g) = group else {
        return Ok(());
    };
    if transport == vservo_ipc::Transport::Uds {
        return Err(BadInput(
            "--ipc-group: expected --transport iceoryx2 or zenoh (the uds transport's sockets stay owner-only)".into(),
        ));
    }
    vservo_ipc::access::share_with_group(g).map_err(BadInput)?;
    Ok(())
}

/// Mutual TLS on the Zenoh links (`run` and every stage role), and the
/// one way to allow plain links off the host.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ZenohSecurity {
    /// With --transport zenoh: the CA certificate (PEM) that signs every
    /// certificate of the run; with --zenoh-tls-cert and --zenoh-tls-key the
    /// links are mutual TLS over QUIC (quic/HOST:PORT endpoints,
    /// docs/zenoh.md).
    #[arg(long, value_name = "FILE")]
    pub zenoh_tls_ca: Option<PathBuf>,
    /// This process's certificate (PEM), signed by --zenoh-tls-ca. A
    /// stage's common name is its role (plant, vision, controller): the
    /// router lets it put only that role's services.
    #[arg(long, value_name = "FILE")]
    pub zenoh_tls_cert: Option<PathBuf>,
    /// The private key (PEM) of --zenoh-tls-cert.
    #[arg(long, value_name = "FILE")]
    pub zenoh_tls_key: Option<PathBuf>,
    /// Allow tcp/ and udp/ endpoints on addresses that are not loopback:
    /// plain links, unauthenticated and readable by anyone on the network.
    #[arg(long)]
    pub zenoh_insecure: bool,
}

/// Whether `host` (of an endpoint's `HOST:PORT`) is this machine's loopback.
fn is_loopback(host: &str) -> bool {
    let h = host.trim_start_matches('[').trim_end_matches(']');
    h == "localhost" || h.parse::<std::net::IpAddr>().is_ok_and(|a| a.is_loopback())
}

/// Checks `--zenoh-connect` / `--zenoh-listen` endpoints and the TLS flags:
/// `tcp/`, `udp/` or `quic/` `HOST:PORT`, only with `--transport zenoh`;
/// the three TLS files together, each a regular file, and then every
/// endpoint `quic/`; a plain endpoint off loopback only with
/// `--zenoh-insecure`; Zenoh's `tls/` link never. Returns the TLS files,
/// if any.
pub fn check_zenoh_endpoints(
    transport: vservo_ipc::Transport,
    connect: &[String],
    listen: &[String],
    sec: &ZenohSecurity,
) -> Result<Option<vservo_ipc::TlsFiles>, BadInput> {
    let zenoh = transport == vservo_ipc::Transport::Zenoh;
    let files = [
        ("--zenoh-tls-ca", &sec.zenoh_tls_ca),
        ("--zenoh-tls-cert", &sec.zenoh_tls_cert),
        ("--zenoh-tls-key", &sec.zenoh_tls_key),
    ];
    for (flag, given) in [
        ("--zenoh-connect", !connect.is_empty()),
        ("--zenoh-listen", !listen.is_empty()),
        ("--zenoh-insecure", sec.zenoh_insecure),
    ]
    .into_iter()
    .chain(files.iter().map(|(f, v)| (*f, v.is_some())))
    {
        if given && !zenoh {
            return Err(BadInput(format!("{flag}: only with --transport zenoh")));
        }
    }
    let tls = match files.map(|(_, v)| v.clone()) {
        [None, None, None] => None,
        [Some(ca), Some(cert), Some(key)] => Some(vservo_ipc::TlsFiles { ca, cert, key }),
        _ => {
            let missing: Vec<&str> = files
                .iter()
                .filter(|(_, v)| v.is_none())
                .map(|(f, _)| *f)
                .collect();
            return Err(BadInput(format!(
                "{}: expected with the other TLS files (--zenoh-tls-ca, --zenoh-tls-cert and --zenoh-tls-key go together)",
                missing.join(", ")
            )));
        }
    };
    for (flag, v) in files {
        if let Some(path) = v
            && !std::fs::metadata(path).is_ok_and(|m| m.is_file())
        {
            return Err(BadInput(format!(
                "{flag}: expected a PEM file, got `{}` (not a regular file)",
                path.display()
            )));
        }
    }
    for (flag, eps) in [("--zenoh-connect", connect), ("--zenoh-listen", listen)] {
        for e in eps {
            let parsed = e.split_once('/').and_then(|(p, a)| {
                let (h, port) = a.rsplit_once(':')?;
                (matches!(p, "tcp" | "udp" | "quic" | "tls")
                    && !h.is_empty()
                    && port.parse::<u16>().is_ok())
                .then_some((p, h))
            });
            let Some((proto, host)) = parsed else {
                return Err(BadInput(format!(
                    "{flag}: expected quic/HOST:PORT, tcp/HOST:PORT or udp/HOST:PORT, got `{e}`"
                )));
            };
            match (proto, tls.is_some()) {
                ("tls", _) => {
                    return Err(BadInput(format!(
                        "{flag} {e}: Zenoh 1.10's tls/ link reads and writes one TLS stream from two tasks at once (eclipse-zenoh/zenoh#2557), and it stalled this loop within seconds; use quic/HOST:PORT, mutual TLS 1.3 over QUIC with the same --zenoh-tls-* files (docs/zenoh.md)"
                    )));
                }
                ("quic", false) => {
                    return Err(BadInput(format!(
                        "{flag} {e}: a QUIC endpoint is mutual TLS and needs --zenoh-tls-ca, --zenoh-tls-cert and --zenoh-tls-key"
                    )));
                }
                ("quic", true) => {}
                (_, true) => {
                    return Err(BadInput(format!(
                        "{flag} {e}: with --zenoh-tls-ca/--zenoh-tls-cert/--zenoh-tls-key every endpoint is quic/HOST:PORT"
                    )));
                }
                (_, false) if !is_loopback(host) && !sec.zenoh_insecure => {
                    return Err(BadInput(format!(
                        "{flag} {e}: a plain {proto} link off this host, unauthenticated and readable on the network; use quic/ with --zenoh-tls-ca, --zenoh-tls-cert and --zenoh-tls-key, or say --zenoh-insecure"
                    )));
                }
                _ => {}
            }
        }
    }
    Ok(tls)
}

/// [`check_outputs`] for the outputs of `run` and `sim`.
pub fn check_run_outputs(
    sc: &ScenarioArgs,
    record: &Option<PathBuf>,
    report: &Option<PathBuf>,
    plot: &Option<PathBuf>,
) -> Result<(), BadInput> {
    check_outputs(
        &sc.scenario,
        &[
            ("--record", record.as_deref()),
            ("--report", report.as_deref()),
            ("--plot", plot.as_deref()),
        ],
    )
}

/// Checks the output paths before any computation: each one's folder
/// exists and this process may write there, no two outputs are the same
/// file, and no output is the scenario file it reads (which `--record
/// scenario.toml` would otherwise overwrite).
pub fn check_outputs(scenario: &str, outputs: &[(&str, Option<&Path>)]) -> Result<(), BadInput> {
    // The file a path names, folders resolved, whether or not it exists.
    fn resolved(p: &Path) -> Option<PathBuf> {
        let parent = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        Some(parent.canonicalize().ok()?.join(p.file_name()?))
    }
    let mut seen: Vec<(&str, PathBuf)> = Vec::new();
    let input = Path::new(scenario);
    if input.is_file()
        && let Some(r) = resolved(input)
    {
        seen.push(("--scenario", r));
    }
    for (flag, p) in outputs {
        let Some(p) = p else { continue };
        let parent = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if !parent.is_dir() {
            return Err(BadInput(format!(
                "{flag} {}: the folder {} does not exist (expected an existing folder)",
                p.display(),
                parent.display()
            )));
        }
        if nix::unistd::access(parent, nix::unistd::AccessFlags::W_OK).is_err() {
            return Err(BadInput(format!(
                "{flag} {}: the folder {} is not writable by this process",
                p.display(),
                parent.display()
            )));
        }
        if p.is_dir() {
            return Err(BadInput(format!(
                "{flag} {}: is a folder (expected a file name)",
                p.display()
            )));
        }
        let Some(r) = resolved(p) else {
            return Err(BadInput(format!(
                "{flag} {}: expected a file name",
                p.display()
            )));
        };
        if let Some((other, _)) = seen.iter().find(|(_, s)| *s == r) {
            return Err(BadInput(format!(
                "{flag} {}: the same file as {other} (expected a file of its own)",
                p.display()
            )));
        }
        seen.push((flag, r));
    }
    Ok(())
}

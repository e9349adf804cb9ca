//! `vservo bench`: loop throughput and latency against the in-process floor,
//! raw iceoryx2 and Unix-socket ping-pong between two processes, and a
//! realtime run next to a timer loop with no IPC, all measured in one run so
//! the ratios are meaningful on a shared, noisy machine.

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use hdrhistogram::Histogram;
use iceoryx2::prelude::ZeroCopySend;
use serde_json::Value;
use vservo_ipc::{Depth, FrameInbox, FrameOutbox, Inbox, Outbox};
use vservo_model::Scenario;
use vservo_runtime::Mode;
use vservo_shm_types::{FrameHeader, monotonic_ns};

/// Pixels of the ping-pong's frame: the paper's 640 × 480 camera.
const FRAME_BYTES: usize = 640 * 480;

use vservo_supervisor::launch::{self, RunOptions, percentiles_us};

mod report;

use report::*;
pub use report::{BenchReport, RatesReport, ResolutionsReport, SoakReport};
use vservo_supervisor::record::ImageOptions;

/// A 64-byte ping-pong payload.
#[derive(Debug, Clone, Copy, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[type_name("vservo::bench::Ping64::v1")]
pub struct Ping64 {
    /// Sequence number.
    pub seq: u64,
    /// Filler up to 64 bytes.
    pub pad: [u64; 7],
}

/// What `bench` measures.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Short durations (a smoke run).
    pub quick: bool,
    /// Realtime run length (s).
    pub duration: f64,
    /// SCHED_FIFO base priority of the realtime run (0: time sharing only).
    pub rt_priority: i32,
    /// Busy processes competing for the CPUs during the realtime runs.
    pub load: u32,
}

fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid bounds")
}

fn machine() -> Machine {
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_default();
    Machine {
        cpus: vservo_ipc::cpus(),
        kernel: kernel.trim().to_string(),
        cpu_model: model,
    }
}

fn run_opts(mode: Mode, instance: String) -> RunOptions {
    run_opts_over(mode, instance, vservo_ipc::Transport::Iceoryx2)
}

/// The stall limit of the bench's runs. A lockstep run has no deadline,
/// and its pace is the CPU share it gets: beside other work (the test suite
/// runs the bench beside four Zenoh tests) a Zenoh step of about a
/// millisecond can stretch past 500 ms, and a stall verdict then ends the
/// run early, so its digest cannot match. Lockstep gets 5 s here, as the
/// tests give it; a hung stage still ends it.
fn bench_stall(mode: Mode) -> Duration {
    match mode {
        Mode::Lockstep => Duration::from_secs(5),
        _ => Duration::from_millis(500),
    }
}

fn run_opts_over(mode: Mode, instance: String, transport: vservo_ipc::Transport) -> RunOptions {
    RunOptions {
        stage_args: Default::default(),
        law: Some("full".into()),
        mode,
        instance,
        record: None,
        live: None,
        images: ImageOptions { every: 0, scale: 1 },
        compression: Default::default(),
        ready_timeout: Duration::from_secs(30),
        timer_slack_ns: 1,
        keep_trace: false,
        pin: vservo_ipc::cpus() >= 2,
        progress_every: None,
        stall_timeout: bench_stall(mode),
        plant_stall_timeout: bench_stall(mode),
        transport,
        spin_us: launch::default_spin_us_over(mode, transport),
        zenoh_listen: Vec::new(),
        zenoh_connect: Vec::new(),
        zenoh_tls: None,
        zenoh_insecure: false,
        restart: false,
        external: [false; 3],
        rt_priority: 0,
    }
}

/// The Zenoh rows over mutual TLS: the four-process lockstep loop and the
/// small ping-pong, with a throwaway CA; none in a build without Zenoh.
#[cfg(feature = "zenoh")]
fn zenoh_tls_rows(
    sc: &Scenario,
    pid: u32,
    rounds: u64,
) -> Result<Option<(launch::RunOutcome, PingPong)>> {
    let dir = make_certs("rows")?;
    let rows = (|| {
        let mut o = run_opts_over(
            Mode::Lockstep,
            format!("bench{pid}zt"),
            vservo_ipc::Transport::Zenoh,
        );
        o.zenoh_tls = tls_files(Some(&dir));
        let z = launch::run(sc, &o)?;
        let small = pingpong_zenoh(false, rounds / 4, Some(&dir))?;
        Ok(Some((z, small)))
    })();
    let _ = std::fs::remove_dir_all(&dir);
    rows
}

#[cfg(not(feature = "zenoh"))]
fn zenoh_tls_rows(
    _sc: &Scenario,
    _pid: u32,
    _rounds: u64,
) -> Result<Option<(launch::RunOutcome, PingPong)>> {
    Ok(None)
}

/// The ping's sequence number that only asks whether the echo is there.
const HELLO_SEQ: u64 = u64::MAX - 1;

/// The echo side of the ping-pong through the ports (`vservo bench-echo`),
/// in its own process, on `node`.
pub fn echo_iceoryx2(
    node: &vservo_ipc::IpcNode,
    instance: &str,
    frame: bool,
    parent: Option<u32>,
) -> Result<()> {
    vservo_ipc::install_signal_handlers();
    vservo_ipc::die_with_parent(parent);
    let (ping, pong) = (
        format!("vservo/{instance}/bench/ping"),
        format!("vservo/{instance}/bench/pong"),
    );
    if frame {
        let rx = FrameInbox::open_frames(node, &ping, Depth::Stage, FRAME_BYTES, true)?;
        let tx = FrameOutbox::open(node, &pong, FRAME_BYTES)?;
        tx.notify()?;
        loop {
            rx.wait(Duration::from_millis(50))?;
            while let Some(s) = rx.receive_frame()? {
                let seq = s.frame().header.step;
                if seq == u64::MAX {
                    return Ok(());
                }
                drop(s);
                tx.send_ready(tx.loan()?.init(|h, px| fill_frame(h, px, seq)))?;
            }
            if vservo_ipc::stop_requested() {
                return Ok(());
            }
        }
    } else {
        let rx = Inbox::<Ping64>::open(node, &ping, Depth::Stage)?;
        let tx = Outbox::<Ping64>::open(node, &pong)?;
        tx.notify()?;
        loop {
            rx.wait(Duration::from_millis(50))?;
            while let Some(p) = rx.take()? {
                if p.seq == u64::MAX {
                    return Ok(());
                }
                tx.send(&p)?;
            }
            if vservo_ipc::stop_requested() {
                return Ok(());
            }
        }
    }
}

/// The echo side of the Unix-socket ping-pong.
pub fn echo_uds(path: &str, size: usize) -> Result<()> {
    let mut s = UnixStream::connect(path).with_context(|| format!("connecting to {path}"))?;
    let mut buf = vec![0u8; size];
    loop {
        if s.read_exact(&mut buf).is_err() {
            return Ok(());
        }
        s.write_all(&buf)?;
    }
}

/// How long either side of the cache-line ping-pong spins for the other
/// before it gives up.
const FLOOR_WAIT: Duration = Duration::from_secs(2);

/// Spins until `line` holds `want`, looking at the clock every 4096 polls;
/// false after [`FLOOR_WAIT`].
fn spin_for(line: &std::sync::atomic::AtomicU64, want: u64) -> bool {
    let t0 = Instant::now();
    loop {
        for _ in 0..4096 {
            if line.load(std::sync::atomic::Ordering::Acquire) == want {
                return true;
            }
            std::hint::spin_loop();
        }
        if t0.elapsed() > FLOOR_WAIT {
            return false;
        }
    }
}

/// The echo side of the cache-line ping-pong (`vservo bench-echo --floor`):
/// answers every sequence number on line 0 on line 1, until u64::MAX.
pub fn echo_floor(path: &Path, cpu: Option<usize>, parent: Option<u32>) -> Result<()> {
    vservo_ipc::die_with_parent(parent);
    if let Some(c) = cpu {
        vservo_ipc::pin_to_cpu(c);
    }
    // SAFETY: `bench-echo --floor` is started by `hardware_floor` with the
    // page it created, whose other side touches it only through atomics.
    let page = unsafe { vservo_ipc::SharedPage::open(path) }?;
    let (ping, pong) = (page.line(0), page.line(1));
    pong.store(u64::MAX - 1, std::sync::atomic::Ordering::Release);
    let mut next = 1u64;
    loop {
        if !spin_for(ping, next) {
            return Ok(());
        }
        pong.store(next, std::sync::atomic::Ordering::Release);
        next += 1;
    }
}

/// The machine's floor for a hop: a busy-polling ping-pong of one cache
/// line between two processes pinned to different CPUs, over a shared page.
fn hardware_floor(rounds: u64) -> Result<HardwareFloor> {
    let (page, path) = vservo_ipc::SharedPage::create("floor")?;
    let (ping, pong) = (page.line(0), page.line(1));
    let n = vservo_ipc::cpus();
    let (mine, theirs) = (n.saturating_sub(1), 0);
    let affinity = vservo_ipc::Affinity::current();
    vservo_ipc::pin_to_cpu(mine);
    let p = path.to_string_lossy().to_string();
    let mut child = spawn_echo(&["--floor", &p, "--cpu", &theirs.to_string()])?;
    let ready = spin_for(pong, u64::MAX - 1);
    let mut h = hist();
    let warm = rounds / 10;
    let mut complete = ready;
    for i in 1..=(rounds + warm) {
        if !complete {
            break;
        }
        let t = monotonic_ns();
        ping.store(i, std::sync::atomic::Ordering::Release);
        complete = spin_for(pong, i);
        if i > warm {
            let _ = h.record((monotonic_ns() - t).max(1));
        }
    }
    ping.store(u64::MAX, std::sync::atomic::Ordering::Release);
    reap(&mut child, Duration::from_secs(3));
    affinity.restore();
    let _ = std::fs::remove_file(&path);
    let ns = |q: f64| h.value_at_quantile(q) as f64;
    Ok(HardwareFloor {
        rtt_ns: NsPercentiles {
            p50: ns(0.5),
            p99: ns(0.99),
            max: h.max() as f64,
        },
        rounds: h.len(),
        complete,
        cpus: [mine, theirs],
    })
}

/// Takes from `rx` in a busy loop, looking at the clock every 4096 polls,
/// until a sample comes (its sequence number) or [`FLOOR_WAIT`] passes.
fn poll_take(rx: &Inbox<Ping64>) -> Result<Option<u64>> {
    let t0 = Instant::now();
    loop {
        for _ in 0..4096 {
            if let Some(p) = rx.take()? {
                return Ok(Some(p.seq));
            }
            std::hint::spin_loop();
        }
        if t0.elapsed() > FLOOR_WAIT {
            return Ok(None);
        }
    }
}

/// The echo side of the busy-polling iceoryx2 ping-pong (`vservo
/// bench-echo --small --poll`): pinned to `cpu`, it polls for pings
/// without waiting on an event, as the loop's stages poll, and answers
/// each; it leaves on u64::MAX or after [`FLOOR_WAIT`] without one.
pub fn echo_iceoryx2_polled(instance: &str, cpu: Option<usize>, parent: Option<u32>) -> Result<()> {
    vservo_ipc::install_signal_handlers();
    vservo_ipc::die_with_parent(parent);
    if let Some(c) = cpu {
        vservo_ipc::pin_to_cpu(c);
    }
    let node = vservo_ipc::node("vservo-bench-echo", vservo_ipc::Transport::Iceoryx2)?;
    let rx = Inbox::<Ping64>::open(
        &node,
        &format!("vservo/{instance}/bench/ping"),
        Depth::Stage,
    )?;
    let tx = Outbox::<Ping64>::open(&node, &format!("vservo/{instance}/bench/pong"))?;
    tx.notify()?;
    while let Some(seq) = poll_take(&rx)? {
        if seq == u64::MAX || vservo_ipc::stop_requested() {
            break;
        }
        tx.send_quiet(&Ping64 { seq, pad: [0; 7] })?;
    }
    Ok(())
}

/// The 64 B iceoryx2 ping-pong with both sides busy-polling, pinned to two
/// CPUs as the hardware floor's are: what one hop of the loop costs when
/// nobody sleeps, beside the event-driven rows (which measure wake-ups).
fn pingpong_iceoryx2_polled(rounds: u64) -> Result<PingPong> {
    let instance = bench_instance(false, "p");
    let node = vservo_ipc::node("vservo-bench", vservo_ipc::Transport::Iceoryx2)?;
    let tx = Outbox::<Ping64>::open(&node, &format!("vservo/{instance}/bench/ping"))?;
    let rx = Inbox::<Ping64>::open(
        &node,
        &format!("vservo/{instance}/bench/pong"),
        Depth::Stage,
    )?;
    let n = vservo_ipc::cpus();
    let (mine, theirs) = (n.saturating_sub(1), 0);
    let affinity = vservo_ipc::Affinity::current();
    vservo_ipc::pin_to_cpu(mine);
    let cpu = theirs.to_string();
    let mut child = spawn_echo(&["--instance", &instance, "--small", "--poll", "--cpu", &cpu])?;
    let mut h = hist();
    let result = (|| -> Result<()> {
        let t0 = Instant::now();
        while !rx.wait(Duration::from_millis(100))? {
            if t0.elapsed() > Duration::from_secs(20) {
                return Err(anyhow!("the polling echo did not come up"));
            }
        }
        rx.drain_events()?;
        let warm = rounds / 10;
        for i in 0..rounds + warm {
            let t = monotonic_ns();
            tx.send_quiet(&Ping64 {
                seq: i,
                pad: [0; 7],
            })?;
            match poll_take(&rx)? {
                Some(seq) if seq == i => {}
                other => return Err(anyhow!("the polling echo answered {other:?} to round {i}")),
            }
            if i >= warm {
                let _ = h.record((monotonic_ns() - t).max(1));
            }
        }
        Ok(())
    })();
    let stop = Ping64 {
        seq: u64::MAX,
        pad: [0; 7],
    };
    let _ = tx.send_quiet(&stop);
    reap(&mut child, Duration::from_secs(3));
    affinity.restore();
    result?;
    Ok(PingPong {
        cpus: Some([mine, theirs]),
        wake: Some("busy polling".into()),
        ..PingPong::new(64, percentiles_us(&h))
    })
}

/// Writes a whole test frame (header and every pixel) in one pass over its
/// bytes, for the ping-pong.
fn fill_frame<'a>(
    h: &mut FrameHeader,
    px: &'a mut [std::mem::MaybeUninit<u8>],
    seq: u64,
) -> &'a mut [u8] {
    *h = FrameHeader {
        step: seq,
        capture_step: seq,
        width: 640,
        height: 480,
        ..FrameHeader::default()
    };
    px.fill(std::mem::MaybeUninit::new(seq as u8));
    // SAFETY: every byte was written just above.
    unsafe { &mut *(std::ptr::from_mut(px) as *mut [u8]) }
}

/// Waits for an echo process to leave after its stop message, at most
/// `limit`: the stop can be lost when the sender's port closes first, and
/// then the echo is killed instead of waited for forever.
fn reap(child: &mut std::process::Child, limit: Duration) {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        // Reaping has no event to wait on; poll at a coarse period.
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = child.kill();
    let _ = child.wait();
}

fn spawn_echo(args: &[&str]) -> Result<std::process::Child> {
    Command::new(std::env::current_exe()?)
        .arg("bench-echo")
        .args(args)
        .args(["--parent", &std::process::id().to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .context("spawning the echo process")
}

/// The files of the bench's TLS rows in `dir` (made by [`make_certs`]).
pub fn tls_files(dir: Option<&std::path::Path>) -> Option<vservo_ipc::TlsFiles> {
    dir.map(|d| vservo_ipc::TlsFiles {
        ca: d.join("ca.pem"),
        cert: d.join("cert.pem"),
        key: d.join("key.pem"),
    })
}

/// A throwaway CA and one certificate for 127.0.0.1 signed by it, in a
/// folder of this account's own, for the bench's TLS rows: the router and
/// its clients all show the one certificate, as a run's own stages do.
#[cfg(feature = "zenoh")]
fn make_certs(tag: &str) -> Result<std::path::PathBuf> {
    use rcgen::{BasicConstraints, CertificateParams, DnType, IsCa, Issuer, KeyPair};
    let dir =
        vservo_ipc::access::private_dir()?.join(format!("bench-tls-{}-{tag}", std::process::id()));
    vservo_ipc::access::make_own_dir(&dir)?;
    let ca_key = KeyPair::generate()?;
    let mut ca = CertificateParams::new(Vec::<String>::new())?;
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.distinguished_name
        .push(DnType::CommonName, "vservo bench CA");
    let ca_cert = ca.self_signed(&ca_key)?;
    let issuer = Issuer::new(ca, ca_key);
    let key = KeyPair::generate()?;
    let mut leaf = CertificateParams::new(vec!["127.0.0.1".to_string()])?;
    leaf.distinguished_name.push(DnType::CommonName, "bench");
    let cert = leaf.signed_by(&key, &issuer)?;
    std::fs::write(dir.join("ca.pem"), ca_cert.pem())?;
    std::fs::write(dir.join("cert.pem"), cert.pem())?;
    std::fs::write(dir.join("key.pem"), key.serialize_pem())?;
    Ok(dir)
}

/// The ping side of one Zenoh ping-pong, in this process: a router on a
/// free loopback port, its echo a client; over mutual TLS with the files
/// in `tls`.
pub fn zenoh_ping_once(
    frame: bool,
    rounds: u64,
    tag: &str,
    tls: Option<&std::path::Path>,
) -> Result<PingPong> {
    let ep = if tls.is_some() {
        vservo_ipc::free_loopback_quic_endpoint()?
    } else {
        vservo_ipc::free_loopback_endpoint()?
    };
    let node = vservo_ipc::zenoh_node(
        "vservo-bench",
        &vservo_ipc::ZenohLinks {
            listen: vec![ep.clone()],
            router: true,
            tls: tls_files(tls),
            instance: Some(bench_instance(frame, tag)),
            ..Default::default()
        },
    )?;
    let dir = tls.map(|d| d.display().to_string());
    let mut echo = vec!["--zenoh-connect", &ep];
    if let Some(d) = &dir {
        echo.extend(["--zenoh-tls", d]);
    }
    // The router's session closes with its node, here.
    pingpong_ports(&node, frame, rounds, &echo, tag)
}

/// The instance of a ping-pong: one per process, size and tag.
fn bench_instance(frame: bool, tag: &str) -> String {
    format!(
        "bench{}{}{tag}",
        std::process::id(),
        if frame { "f" } else { "s" }
    )
}

/// [`zenoh_ping_once`] in a child process, bounded: the child's own rounds
/// give up after 10 silent seconds, and the child is killed after 120 s.
fn zenoh_ping_child(
    frame: bool,
    rounds: u64,
    tag: &str,
    tls: Option<&std::path::Path>,
) -> Result<PingPong> {
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.arg("bench-echo");
    if let Some(d) = tls {
        cmd.arg("--zenoh-tls").arg(d);
    }
    let mut child = cmd
        .args(["--zenoh-ping", if frame { "--frame" } else { "--small" }])
        .args(["--rounds", &rounds.to_string(), "--tag", tag])
        .args(["--parent", &std::process::id().to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .context("spawning the Zenoh ping process")?;
    let mut out = String::new();
    if let Some(mut s) = child.stdout.take() {
        // The child prints one line and leaves; its rounds are bounded.
        let reader = std::thread::spawn(move || {
            let mut t = String::new();
            let _ = std::io::Read::read_to_string(&mut s, &mut t);
            t
        });
        reap(&mut child, Duration::from_secs(120));
        out = reader.join().unwrap_or_default();
    } else {
        reap(&mut child, Duration::from_secs(120));
    }
    let v: Value = serde_json::from_str(out.trim())
        .map_err(|_| anyhow!("the Zenoh ping process gave no result"))?;
    match v.get("error").and_then(Value::as_str) {
        Some(e) => Err(anyhow!("{e}")),
        None => {
            serde_json::from_value(v).map_err(|e| anyhow!("the Zenoh ping process's result: {e}"))
        }
    }
}

fn pingpong_iceoryx2(frame: bool, rounds: u64) -> Result<PingPong> {
    let node = vservo_ipc::node("vservo-bench", vservo_ipc::Transport::Iceoryx2)?;
    pingpong_ports(&node, frame, rounds, &[], "")
}

/// The same ping-pong over Zenoh: a ping process of its own is the router
/// on a free loopback port, the echo a client connected to it. The ping
/// side runs outside this process because its echo stopped answering, for
/// good, in one bench run in eight on this host, when this process had
/// opened and closed Zenoh sessions before (the lockstep loop, the small
/// ping-pong); a fresh session in the same process did not recover. A
/// ping-pong that still fails is tried again, up to three times; the JSON
/// says how many it took and why the others failed.
fn pingpong_zenoh(frame: bool, rounds: u64, tls: Option<&std::path::Path>) -> Result<PingPong> {
    let mut failed = Vec::new();
    for attempt in 0..3 {
        let tag = format!("z{}{attempt}", if tls.is_some() { "t" } else { "" });
        let r = zenoh_ping_child(frame, rounds, &tag, tls);
        match r {
            Ok(v) => {
                return Ok(PingPong {
                    transport: Some(
                        if tls.is_some() {
                            "zenoh quic (mutual tls) loopback, router and client"
                        } else {
                            "zenoh tcp loopback, router and client"
                        }
                        .into(),
                    ),
                    attempts: Some(attempt + 1),
                    failed_attempts: Some(failed),
                    ..v
                });
            }
            Err(e) => failed.push(e.to_string()),
        }
    }
    Err(anyhow!(
        "the Zenoh ping-pong failed three times: {}",
        failed.join("; ")
    ))
}

/// The ping-pong through the ports (`Outbox` / `Inbox`) on `node`, the
/// echo started with `echo_args`.
fn pingpong_ports(
    node: &vservo_ipc::IpcNode,
    frame: bool,
    rounds: u64,
    echo_args: &[&str],
    tag: &str,
) -> Result<PingPong> {
    let instance = bench_instance(frame, tag);
    let transport = node.transport();
    let (ping, pong) = (
        format!("vservo/{instance}/bench/ping"),
        format!("vservo/{instance}/bench/pong"),
    );
    let mut args = vec![
        "--instance",
        &instance,
        if frame { "--frame" } else { "--small" },
    ];
    args.extend_from_slice(echo_args);
    // Started only once this side's ports are open: the echo announces
    // itself with one notification, which a listener that does not exist
    // yet would never see.
    let mut child: Option<std::process::Child> = None;
    // A copying transport's echo cannot wake this side without a sample:
    // it answers pings of this sequence number until one comes back.
    let handshake = transport.wakes_by_data_only();
    let mut h = hist();
    let result = (|| -> Result<()> {
        macro_rules! run {
            ($tx:expr, $rx:expr, $send:expr, $next:expr) => {{
                let tx = $tx;
                let rx = $rx;
                let child = child.insert(spawn_echo(&args)?);
                // The echo announces itself with a notification once its
                // ports are open, or, over a copying transport, by
                // answering a ping.
                let t0 = Instant::now();
                let up = |t0: Instant| -> Result<()> {
                    if t0.elapsed() > Duration::from_secs(20) {
                        return Err(anyhow!("the echo process did not come up"));
                    }
                    Ok(())
                };
                if handshake {
                    // One hello per 100 ms: every one sent after the echo
                    // subscribed comes back, and a backlog of camera-sized
                    // hellos would congest both links.
                    'up: loop {
                        $send(&tx, HELLO_SEQ)?;
                        rx.wait(Duration::from_millis(100))?;
                        while let Some(seq) = $next(&rx)? {
                            if seq == HELLO_SEQ {
                                break 'up;
                            }
                        }
                        up(t0)?;
                    }
                    // The hellos still on their way are drained before the
                    // first timed round: until 200 ms pass without one, at
                    // most 2 s.
                    let t_drain = Instant::now();
                    while t_drain.elapsed() < Duration::from_secs(2)
                        && rx.wait(Duration::from_millis(200))?
                    {
                        while $next(&rx)?.is_some() {}
                    }
                } else {
                    while !rx.wait(Duration::from_millis(100))? {
                        up(t0)?;
                    }
                }
                let warm = rounds / 10;
                for i in 0..rounds + warm {
                    let t = monotonic_ns();
                    $send(&tx, i)?;
                    // Bounded: a round whose pong has not come within a
                    // second sends its ping again (the echo answers any), and
                    // an echo that is gone, or ten silent seconds, end the
                    // ping-pong with an error instead of a wait for ever.
                    let (mut sent_at, t_round) = (Instant::now(), Instant::now());
                    loop {
                        match $next(&rx)? {
                            Some(seq) if seq == i => break,
                            Some(_) => continue,
                            None => {
                                rx.wait(Duration::from_millis(100))?;
                            }
                        }
                        if sent_at.elapsed() > Duration::from_secs(1) {
                            if child.try_wait().ok().flatten().is_some() {
                                return Err(anyhow!("the echo process left at round {i}"));
                            }
                            if t_round.elapsed() > Duration::from_secs(10) {
                                return Err(anyhow!(
                                    "no answer from the echo at round {i} for 10 s ({} ping-pong over {})",
                                    if frame { "frame" } else { "small" },
                                    transport.name()
                                ));
                            }
                            $send(&tx, i)?;
                            sent_at = Instant::now();
                        }
                    }
                    if i >= warm {
                        let _ = h.record((monotonic_ns() - t).max(1));
                    }
                }
                $send(&tx, u64::MAX)?;
                Ok(())
            }};
        }
        if frame {
            run!(
                FrameOutbox::open(node, &ping, FRAME_BYTES)?,
                FrameInbox::open_frames(node, &pong, Depth::Stage, FRAME_BYTES, true)?,
                |tx: &FrameOutbox, i: u64| tx
                    .send_ready(tx.loan()?.init(|h, px| fill_frame(h, px, i))),
                |rx: &FrameInbox| -> Result<Option<u64>> {
                    Ok(rx.receive_frame()?.map(|s| s.frame().header.step))
                }
            )
        } else {
            run!(
                Outbox::<Ping64>::open(node, &ping)?,
                Inbox::<Ping64>::open(node, &pong, Depth::Stage)?,
                |tx: &Outbox<Ping64>, i: u64| tx.send(&Ping64 {
                    seq: i,
                    pad: [0; 7]
                }),
                |rx: &Inbox<Ping64>| -> Result<Option<u64>> { Ok(rx.take()?.map(|v| v.seq)) }
            )
        }
    })();
    if let Some(c) = child.as_mut() {
        reap(c, Duration::from_secs(2));
    }
    result?;
    let bytes = if frame {
        std::mem::size_of::<FrameHeader>() + FRAME_BYTES
    } else {
        64
    };
    Ok(PingPong::new(bytes, percentiles_us(&h)))
}

fn pingpong_uds(size: usize, rounds: u64) -> Result<PingPong> {
    let path =
        std::env::temp_dir().join(format!("vservo-bench-{}-{size}.sock", std::process::id()));
    let _ = std::fs::remove_file(&path);
    let listener = UnixListener::bind(&path)?;
    let p = path.to_string_lossy().to_string();
    let mut child = spawn_echo(&["--uds", &p, "--size", &size.to_string()])?;
    let (mut s, _) = listener.accept()?;
    let mut buf = vec![7u8; size];
    let mut h = hist();
    let warm = rounds / 10;
    for i in 0..rounds + warm {
        let t = monotonic_ns();
        buf[0] = i as u8;
        s.write_all(&buf)?;
        s.read_exact(&mut buf)?;
        if i >= warm {
            let _ = h.record((monotonic_ns() - t).max(1));
        }
    }
    drop(s);
    reap(&mut child, Duration::from_secs(2));
    let _ = std::fs::remove_file(&path);
    Ok(PingPong {
        transport: Some("unix stream socket".into()),
        ..PingPong::new(size, percentiles_us(&h))
    })
}

/// A timer loop with no IPC: absolute 1 ms ticks for `secs`, the machine's
/// own floor. It runs where and as the plant does: on the plant's CPU, at the
/// plant's priority (`priority` 0: time sharing).
fn timer_floor(secs: f64, priority: i32) -> TimerFloor {
    timer_floor_at(secs, priority, 1_000_000)
}

/// The timer floor with a tick every `period_ns`.
fn timer_floor_at(secs: f64, priority: i32, period_ns: u64) -> TimerFloor {
    let affinity = vservo_ipc::Affinity::current();
    if vservo_ipc::cpus() >= 2 {
        vservo_ipc::pin_to_cpu(launch::cpu_of(vservo_shm_types::ROLE_PLANT));
    }
    let fifo = priority > 0 && vservo_ipc::set_fifo(priority).is_ok();
    let mut v = timer_loop(secs, period_ns);
    if fifo {
        vservo_ipc::set_time_sharing();
    }
    affinity.restore();
    v.sched = if fifo { "fifo" } else { "other" }.into();
    v
}

/// Busy processes (`vservo bench-load`), one per CPU asked for, that stop
/// when dropped or when this process dies.
struct Load(Vec<std::process::Child>);

impl Load {
    fn start(n: u32) -> Result<Load> {
        let exe = std::env::current_exe()?;
        let mut v = Vec::new();
        for _ in 0..n {
            v.push(
                Command::new(&exe)
                    .args(["bench-load", "--parent", &std::process::id().to_string()])
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .spawn()
                    .context("spawning a load process")?,
            );
        }
        Ok(Load(v))
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The body of `vservo bench-load`: burns a CPU, time-shared, until its parent is gone.
pub fn burn(parent: Option<u32>) {
    vservo_ipc::install_signal_handlers();
    if !vservo_ipc::die_with_parent(parent) {
        return;
    }
    let mut x = 0u64;
    while !vservo_ipc::stop_requested() {
        for i in 0..1_000_000u64 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(i));
        }
    }
}

fn timer_loop(secs: f64, period: u64) -> TimerFloor {
    vservo_ipc::set_timer_slack(1);
    let ticks = (secs * 1e9 / period as f64) as u64;
    let t0 = monotonic_ns() + period;
    let mut h = hist();
    let (mut late_1ms, mut late_period) = (0u64, 0u64);
    for k in 0..ticks {
        let tick = t0 + k * period;
        vservo_ipc::sleep_until(tick);
        let late = monotonic_ns().saturating_sub(tick);
        if late > 1_000_000 {
            late_1ms += 1;
        }
        if late > period {
            late_period += 1;
        }
        let _ = h.record(late.max(1));
    }
    TimerFloor {
        ticks,
        period_ns: period,
        late_over_1ms: late_1ms,
        late_over_period: late_period,
        lateness_us: percentiles_us(&h),
        timer_slack_ns: 1,
        sched: "other".into(),
    }
}

/// `bench --rates`: the realtime loop at each rate for `secs`, each beside
/// the timer floor at the same period, one after the other.
pub fn rates(rates: &[f64], secs: f64, rt_priority: i32) -> Result<(RatesReport, String)> {
    let pid = std::process::id();
    let mut rows = Vec::new();
    for (i, &rate) in rates.iter().enumerate() {
        let mut sc = Scenario::load("paper")?;
        sc.run.rate_hz = rate;
        sc.master.maneuver_time = (secs - sc.run.settle_time).max(0.5);
        let mut o = run_opts(Mode::Realtime, format!("rates{pid}n{i}"));
        o.rt_priority = rt_priority;
        let cpu0 = vservo_ipc::cpu_time_ns();
        let t0 = Instant::now();
        let out = launch::run(&sc, &o)?;
        let wall = t0.elapsed().as_secs_f64();
        let sup_cpu = (vservo_ipc::cpu_time_ns() - cpu0) as f64 * 1e-9;
        let r = &out.report;
        let plant_priority = r
            .processes
            .iter()
            .find(|p| p.role == "plant")
            .and_then(|p| p.rt_priority)
            .unwrap_or(0);
        let period_ns = (1e9 / rate).round() as u64;
        let floor = timer_floor_at(secs, plant_priority, period_ns);
        let mut cpu = cpu_shares(&r.processes, wall);
        cpu.insert("supervisor".into(), 100.0 * sup_cpu / wall);
        let ticks = r.header.steps;
        let floor_late = floor.late_over_period;
        rows.push(RateRow {
            rate_hz: rate,
            ticks,
            completed: r.completed,
            latency_us: r.latency_us,
            tick_lateness_us: r.tick_lateness_us,
            deadline_misses: r.deadline_misses,
            overruns: r.overruns,
            floor_late_ticks: floor_late,
            floor_ticks: floor.ticks,
            floor_lateness_us: floor.lateness_us,
            within_floor: r.deadline_misses <= floor_late + ticks / 10_000,
            cpu_percent: cpu,
            sched: r
                .processes
                .iter()
                .map(|p| (p.role.clone(), p.sched.clone()))
                .collect(),
        });
    }
    let v = RatesReport {
        date: utc_date(),
        machine: machine(),
        rates: rows,
    };
    let pct = |r: &RateRow, role: &str| r.cpu_percent.get(role).copied().unwrap_or(f64::NAN);
    let mut t = format!(
        "vservo bench --rates ({} CPUs, {:.0} s each)\n{:>8} {:>8} {:>8} {:>8} {:>9} {:>9} {:>7} {:>8} {:>10} {:>9}  CPU % plant/vision/controller/supervisor\n",
        v.machine.cpus,
        secs,
        "rate Hz",
        "ticks",
        "p50 µs",
        "p99 µs",
        "p99.9 µs",
        "max µs",
        "misses",
        "overruns",
        "floor late",
        "within"
    );
    for r in &v.rates {
        let l = &r.latency_us;
        t += &format!(
            "{:>8.0} {:>8} {:>8.1} {:>8.1} {:>9.1} {:>9.1} {:>7} {:>8} {:>10} {:>9}  {:.1}/{:.1}/{:.1}/{:.1}\n",
            r.rate_hz,
            r.ticks,
            l.p50.unwrap_or(f64::NAN),
            l.p99.unwrap_or(f64::NAN),
            l.p999.unwrap_or(f64::NAN),
            l.max.unwrap_or(f64::NAN),
            r.deadline_misses,
            r.overruns,
            r.floor_late_ticks,
            if r.within_floor { "yes" } else { "no" },
            pct(r, "plant"),
            pct(r, "vision"),
            pct(r, "controller"),
            pct(r, "supervisor"),
        );
    }
    Ok((v, t))
}

/// Each process's CPU share over `wall` seconds (% of one CPU), for those
/// that reported their CPU time.
fn cpu_shares(
    processes: &[vservo_runtime::report::ProcessReport],
    wall: f64,
) -> BTreeMap<String, f64> {
    processes
        .iter()
        .filter_map(|p| Some((p.role.clone(), 100.0 * p.cpu_s? / wall)))
        .collect()
}

/// Today's date and time (UTC, ISO 8601), as `date -u` gives it.
fn utc_date() -> Option<String> {
    std::process::Command::new("date")
        .arg("-u")
        .arg("+%Y-%m-%dT%H:%M:%SZ")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

/// The paper scenario with a `w` × `h` camera, pixel noise σ `noise`.
pub fn sized_scenario(w: usize, h: usize, noise: f64) -> Result<Scenario> {
    let mut sc = Scenario::load("paper")?;
    sc.camera.width = w;
    sc.camera.height = h;
    sc.camera.noise_sigma = noise;
    Ok(sc)
}

/// `bench --resolution`: for each camera size, without and with pixel
/// noise, the four-process lockstep loop (steps/s) and the realtime loop for
/// `secs` (latency), one after the other.
pub fn resolutions(
    sizes: &[(usize, usize)],
    secs: f64,
    rt_priority: i32,
) -> Result<(ResolutionsReport, String)> {
    let pid = std::process::id();
    let mut rows = Vec::new();
    for (i, &(w, h)) in sizes.iter().enumerate() {
        for (j, noise) in [0.0, 2.0].into_iter().enumerate() {
            let mut sc = sized_scenario(w, h, noise)?;
            sc.master.maneuver_time = 2.0;
            let lock = launch::run(&sc, &run_opts(Mode::Lockstep, format!("res{pid}l{i}n{j}")))?;
            // The bench's runs use the full law (see `run_opts`).
            let digest =
                vservo_runtime::inprocess::run(&sc, Some(vservo_model::Law::Full), false, false)
                    .digest
                    .hex();
            sc.master.maneuver_time = (secs - sc.run.settle_time).max(0.5);
            let mut o = run_opts(Mode::Realtime, format!("res{pid}r{i}n{j}"));
            o.rt_priority = rt_priority;
            let t0 = Instant::now();
            let rt = launch::run(&sc, &o)?;
            let wall = t0.elapsed().as_secs_f64();
            let r = &rt.report;
            rows.push(ResolutionRow {
                width: w,
                height: h,
                noise: noise > 0.0,
                noise_sigma: noise,
                lockstep_steps_per_s: lock.report.header.steps_per_s,
                lockstep_latency_us: lock.report.latency_us,
                lockstep_digest_matches_inprocess: lock.report.header.trajectory_digest == digest,
                latency_us: r.latency_us,
                ticks: r.header.steps,
                deadline_misses: r.deadline_misses,
                cpu_percent: cpu_shares(&r.processes, wall),
            });
        }
    }
    let v = ResolutionsReport {
        date: utc_date(),
        machine: machine(),
        resolutions: rows,
    };
    let mut t = format!(
        "vservo bench --resolution ({} CPUs, realtime {:.0} s each)\n{:>11} {:>6} {:>14} {:>12} {:>12} {:>8} {:>8}  CPU % plant/vision\n",
        v.machine.cpus,
        secs,
        "size",
        "noise",
        "lockstep st/s",
        "rt p50 µs",
        "rt p99 µs",
        "ticks",
        "misses"
    );
    for r in &v.resolutions {
        let pct = |role: &str| r.cpu_percent.get(role).copied().unwrap_or(f64::NAN);
        t += &format!(
            "{:>11} {:>6} {:>14.0} {:>12.1} {:>12.1} {:>8} {:>8}  {:.1}/{:.1}\n",
            format!("{}x{}", r.width, r.height),
            if r.noise { "on" } else { "off" },
            r.lockstep_steps_per_s,
            r.latency_us.p50.unwrap_or(f64::NAN),
            r.latency_us.p99.unwrap_or(f64::NAN),
            r.ticks,
            r.deadline_misses,
            pct("plant"),
            pct("vision"),
        );
    }
    Ok((v, t))
}

/// `bench --soak`: the realtime loop alone for `secs`, under SCHED_FIFO at
/// `rt_priority`, recorded when asked; every process's resident memory is
/// sampled once a second by the supervisor. Growth after the first minute is
/// what a leak or an unbounded buffer shows as.
pub fn soak(
    secs: f64,
    rt_priority: i32,
    record: Option<&std::path::Path>,
) -> Result<(SoakReport, String)> {
    let mut sc = Scenario::load("paper")?;
    sc.master.maneuver_time = (secs - sc.run.settle_time).max(0.5);
    let mut o = run_opts(Mode::Realtime, format!("soak{}", std::process::id()));
    o.rt_priority = rt_priority;
    o.stall_timeout = Duration::from_millis(20);
    o.plant_stall_timeout = Duration::from_millis(250);
    if let Some(p) = record {
        o.record = Some(p.to_path_buf());
        o.images = ImageOptions {
            every: 20,
            scale: 2,
        };
    }
    let t0 = Instant::now();
    let out = launch::run(&sc, &o)?;
    let wall = t0.elapsed().as_secs_f64();
    let r = &out.report;
    let growth = |m: &vservo_runtime::report::RssReport| match (m.at_1min, m.last) {
        (Some(a), Some(b)) => Some(b as i64 - a as i64),
        _ => None,
    };
    let mut rows: Vec<(String, vservo_runtime::report::RssReport)> = r
        .processes
        .iter()
        .map(|p| (p.role.clone(), p.rss_kb))
        .collect();
    rows.push(("supervisor".into(), r.supervisor_rss_kb));
    let recording_bytes = record
        .and_then(|p| std::fs::metadata(p).ok())
        .map(|m| m.len());
    let v = SoakReport {
        date: utc_date(),
        machine: machine(),
        soak: SoakRow {
            seconds: wall,
            ticks: r.header.steps,
            completed: r.completed,
            deadline_misses: r.deadline_misses,
            latency_us: r.latency_us,
            recording: record.map(|p| p.display().to_string()),
            recording_bytes,
            rss_kb: rows.iter().cloned().collect(),
            growth_after_1min_kb: rows.iter().map(|(n, m)| (n.clone(), growth(m))).collect(),
        },
    };
    let kb = |x: Option<u64>| x.map_or("-".to_string(), |v| v.to_string());
    let mut t = format!(
        "vservo bench --soak: realtime {:.0} s, {} ticks, {} deadline misses, loop p99 {:.1} µs{}\n",
        wall,
        r.header.steps,
        r.deadline_misses,
        r.latency_us.p99.unwrap_or(f64::NAN),
        recording_bytes.map_or(String::new(), |b| format!(
            ", recorded {:.1} MB",
            b as f64 / 1e6
        )),
    );
    t += &format!(
        "{:<12} {:>10} {:>10} {:>10} {:>10} {:>16}\n",
        "RSS kB", "first", "at 1 min", "last", "max", "after 1 min"
    );
    for (n, m) in &rows {
        t += &format!(
            "{:<12} {:>10} {:>10} {:>10} {:>10} {:>16}\n",
            n,
            kb(m.first),
            kb(m.at_1min),
            kb(m.last),
            kb(m.max),
            growth(m).map_or("-".to_string(), |g| format!("{g:+}")),
        );
    }
    Ok((v, t))
}

/// One recorded lockstep run of `sc` as `opts` asks (its file measured and
/// removed): its row of the bench JSON, against `unrecorded` steps/s.
fn recorded_row(sc: &Scenario, opts: &RunOptions, unrecorded: f64) -> Result<RecordedRow> {
    let run = launch::run(sc, opts)?;
    let path = opts.record.as_deref().expect("a recorded run");
    let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let _ = std::fs::remove_file(path);
    let sps = run.report.header.steps_per_s;
    Ok(RecordedRow {
        steps_per_s: sps,
        ratio_to_unrecorded: sps / unrecorded,
        bytes,
        dropped: run.report.recording.as_ref().map_or(0, |r| r.dropped),
        compression: opts.compression.name().into(),
        run_end: RunEnd::of(&run.report),
    })
}

/// The realtime rows: the 1 kHz loop (beside `opts.load` busy processes),
/// the same loop time-shared when it ran under a real-time policy, the
/// timer floor for as long, and each process's CPU share.
struct RealtimeRows {
    realtime: RealtimeRow,
    shared: Option<SharedRow>,
    floor: TimerFloor,
    cpu: BTreeMap<String, f64>,
}

/// Runs the realtime part of the bench on `sc`.
fn realtime_rows(sc: &Scenario, opts: &BenchOptions, pid: u32) -> Result<RealtimeRows> {
    let rt_secs = opts.duration.max(3.0);
    let mut rt_sc = sc.clone();
    rt_sc.master.maneuver_time = (rt_secs - rt_sc.run.settle_time).max(0.5);
    let load = Load::start(opts.load)?;
    let cpu0 = vservo_ipc::cpu_time_ns();
    let t0 = Instant::now();
    let mut rt_opts = run_opts(Mode::Realtime, format!("bench{pid}r"));
    rt_opts.rt_priority = opts.rt_priority;
    let rt = launch::run(&rt_sc, &rt_opts)?;
    let wall = t0.elapsed().as_secs_f64();
    let sup_cpu = (vservo_ipc::cpu_time_ns() - cpu0) as f64 * 1e-9;
    // The same run time-shared: what the real-time policy buys, measured now.
    let shared = if opts.rt_priority > 0 {
        rt_opts.rt_priority = 0;
        rt_opts.instance = format!("bench{pid}s");
        Some(launch::run(&rt_sc, &rt_opts)?)
    } else {
        None
    };
    let plant_priority = rt
        .report
        .processes
        .iter()
        .find(|p| p.role == "plant")
        .and_then(|p| p.rt_priority)
        .unwrap_or(0);
    let floor = timer_floor(rt_secs, plant_priority);
    drop(load);
    let sched: BTreeMap<String, Option<String>> = rt
        .report
        .processes
        .iter()
        .map(|p| (p.role.clone(), p.sched.clone()))
        .chain(std::iter::once((
            "supervisor".to_string(),
            Some(rt.report.sched.supervisor.clone()),
        )))
        .collect();

    let r = &rt.report;
    let mut cpu = BTreeMap::new();
    for p in &r.processes {
        if let Some(c) = p.cpu_s {
            cpu.insert(p.role.clone(), 100.0 * c / wall);
        }
    }
    cpu.insert("supervisor".into(), 100.0 * sup_cpu / wall);
    Ok(RealtimeRows {
        realtime: RealtimeRow {
            ticks: r.header.steps,
            deadline_misses: r.deadline_misses,
            lateness_us: r.tick_lateness_us,
            latency_us: r.latency_us,
            seconds: wall,
            sched,
            load_processes: opts.load,
        },
        shared: shared.as_ref().map(|s| SharedRow {
            ticks: s.report.header.steps,
            deadline_misses: s.report.deadline_misses,
            lateness_us: s.report.tick_lateness_us,
            latency_us: s.report.latency_us,
        }),
        floor,
        cpu,
    })
}

/// A warning for each loop of the bench that ended before its last step:
/// its figures and digest are not comparable.
fn early_ends(v: &Value) -> String {
    let mut t = String::new();
    for k in [
        "iceoryx2",
        "recording",
        "recording_uncompressed",
        "uds",
        "zenoh",
    ] {
        let end = &v[k]["run_end"];
        if end["completed"] == false {
            t += &format!(
                "warning: the {k} loop ended early, at step {} ({}): its figures and digest are not comparable\n",
                end["steps"],
                end["first_event"]["kind"]
                    .as_str()
                    .or(end["error"].as_str())
                    .unwrap_or("no event")
            );
        }
    }
    t
}

/// Runs the whole benchmark; returns the JSON and the printed table.
pub fn run(opts: &BenchOptions) -> Result<(Value, String)> {
    let t_loop = if opts.quick { 2.0 } else { 8.0 };
    let rounds = if opts.quick { 2_000 } else { 20_000 };
    // 1. The compute floor.
    let mut sc = Scenario::load("paper")?;
    sc.master.maneuver_time = t_loop;
    let inproc = vservo_runtime::inprocess::run(&sc, Some(vservo_model::Law::Full), false, false);
    // 2. The four-process iceoryx2 loop, lockstep.
    let pid = std::process::id();
    let lock = launch::run(&sc, &run_opts(Mode::Lockstep, format!("bench{pid}l")))?;
    // The same loop recorded (every 20th frame, half size), as `run --record`.
    let rec_path = std::env::temp_dir().join(format!("vservo-bench-{pid}.mcap"));
    let mut rec_opts = run_opts(Mode::Lockstep, format!("bench{pid}m"));
    rec_opts.record = Some(rec_path);
    rec_opts.images = ImageOptions {
        every: 20,
        scale: 2,
    };
    let unrecorded_sps = lock.report.header.steps_per_s;
    let recorded = recorded_row(&sc, &rec_opts, unrecorded_sps)?;
    // Once more with uncompressed chunks: the writer's cheapest setting.
    rec_opts.instance = format!("bench{pid}n");
    rec_opts.compression = vservo_supervisor::record::Compression::None;
    let uncompressed = recorded_row(&sc, &rec_opts, unrecorded_sps)?;
    // The same four processes over Unix sockets, frames written whole.
    let uds = launch::run(
        &sc,
        &run_opts_over(
            Mode::Lockstep,
            format!("bench{pid}u"),
            vservo_ipc::Transport::Uds,
        ),
    )?;
    // 3. Raw ping-pong.
    let small = pingpong_iceoryx2(false, rounds)?;
    let polled = pingpong_iceoryx2_polled(rounds)?;
    let frame = pingpong_iceoryx2(true, rounds / 4)?;
    let uds_small = pingpong_uds(64, rounds)?;
    let uds_frame = pingpong_uds(FRAME_BYTES, rounds / 4)?;
    // Zenoh, when this build has it: the same loop and ping-pongs.
    let zenoh = if vservo_ipc::Transport::Zenoh.available() {
        let z = launch::run(
            &sc,
            &run_opts_over(
                Mode::Lockstep,
                format!("bench{pid}z"),
                vservo_ipc::Transport::Zenoh,
            ),
        )?;
        let small = pingpong_zenoh(false, rounds / 4, None)?;
        let frame = pingpong_zenoh(true, rounds / 16, None)?;
        Some((z, small, frame))
    } else {
        None
    };
    // And over mutual TLS, the router's access control on: the same loop
    // and the small ping-pong, in the same run as the plain rows.
    let zenoh_tls = zenoh_tls_rows(&sc, pid, rounds)?;
    let floor_hop = hardware_floor(if opts.quick { 20_000 } else { 200_000 })?;
    // 4. Realtime, then the timer floor for as long.
    let rt = realtime_rows(&sc, opts, pid)?;
    let digest = inproc.digest.hex();
    let ice_sps = lock.report.header.steps_per_s;
    let over = |r: &launch::RunOutcome| TransportRow::of(r, &digest, ice_sps);
    let report = BenchReport {
        date: utc_date(),
        machine: machine(),
        quick: opts.quick,
        inprocess: InprocessRow {
            steps_per_s: inproc.steps_per_s,
            steps: inproc.steps,
        },
        iceoryx2: Iceoryx2Row::of(&lock, &digest, inproc.steps_per_s),
        recording: recorded,
        recording_uncompressed: uncompressed,
        uds: over(&uds),
        pingpong: PingPongs { small, frame },
        pingpong_polled: SmallPingPong { small: polled },
        hardware_floor: floor_hop,
        uds_pingpong: PingPongs {
            small: uds_small,
            frame: uds_frame,
        },
        zenoh: zenoh.as_ref().map(|(z, _, _)| over(z)),
        zenoh_pingpong: zenoh.as_ref().map(|(_, s, f)| PingPongs {
            small: s.clone(),
            frame: f.clone(),
        }),
        zenoh_tls: zenoh_tls
            .as_ref()
            .map(|(z, _)| ZenohTlsRow::of(z, zenoh.as_ref().map(|(t, _, _)| t), &digest)),
        zenoh_tls_pingpong: zenoh_tls
            .as_ref()
            .map(|(_, s)| SmallPingPong { small: s.clone() }),
        realtime: rt.realtime,
        realtime_time_shared: rt.shared,
        timer_floor: rt.floor,
        cpu_percent: rt.cpu,
    };
    let v = serde_json::to_value(&report)?;
    let mut t = table(&v, report.realtime_time_shared.is_some(), opts.load);
    if zenoh.is_none() {
        t += &format!("Zenoh: not in this build ({})\n", vservo_ipc::ZENOH_BUILD);
    }
    t += &early_ends(&v);
    let f = |p: &str| v.pointer(p).and_then(Value::as_f64).unwrap_or(f64::NAN);
    t += &format!(
        "hardware floor: cache-line ping-pong between two pinned processes, rtt p50 {:.0} ns, p99 {:.0} ns; iceoryx2 64 B round trip p50 = {:.0} × that waking on events, {:.1} × busy-polling\n",
        f("/hardware_floor/rtt_ns/p50"),
        f("/hardware_floor/rtt_ns/p99"),
        f("/pingpong/small/rtt_us/p50") * 1e3 / f("/hardware_floor/rtt_ns/p50"),
        f("/pingpong_polled/small/rtt_us/p50") * 1e3 / f("/hardware_floor/rtt_ns/p50")
    );
    Ok((v, t))
}

/// One row of the table: a label, the steps/s at `sps` (a JSON pointer;
/// blank for ""), and the p50, p99, p99.9 and max of the percentiles at
/// `pct` (blank for "").
fn row(v: &Value, label: &str, sps: &str, pct: &str) -> String {
    let f = |p: &str| v.pointer(p).and_then(Value::as_f64).unwrap_or(f64::NAN);
    let rate = if sps.is_empty() {
        String::new()
    } else {
        format!("{:.0}", f(sps))
    };
    let mut line = format!("{label:<44} {rate:>12}");
    if !pct.is_empty() {
        for q in ["p50", "p99", "p999", "max"] {
            line += &format!(" {:>9.1}", f(&format!("{pct}/{q}")));
        }
    }
    line + "\n"
}

/// The printed table of a bench result.
fn table(v: &Value, shared: bool, load: u32) -> String {
    let f = |p: &str| v.pointer(p).and_then(Value::as_f64).unwrap_or(f64::NAN);
    let present = |p: &str| v.pointer(p).is_some_and(|x| !x.is_null());
    let mut t = format!(
        "vservo bench ({} CPUs, kernel {})\n{:<44} {:>12} {:>9} {:>9} {:>9} {:>9}\n",
        v["machine"]["cpus"],
        v["machine"]["kernel"].as_str().unwrap_or("?"),
        "measurement",
        "steps/s",
        "p50 µs",
        "p99 µs",
        "p99.9 µs",
        "max µs"
    );
    t += &row(
        v,
        "in-process loop (compute floor)",
        "/inprocess/steps_per_s",
        "",
    );
    t += &row(
        v,
        "iceoryx2 four-process lockstep (loop)",
        "/iceoryx2/steps_per_s",
        "/iceoryx2/latency_us",
    );
    for h in ["camera", "vision", "features", "controller", "torque"] {
        t += &row(
            v,
            &format!("  hop {h}"),
            "",
            &format!("/iceoryx2/hops_us/{h}"),
        );
    }
    for (label, key) in [
        ("  the same, recorded (run --record)", "recording"),
        ("  recorded, uncompressed chunks", "recording_uncompressed"),
    ] {
        t += &format!(
            "{label:<44} {:>12.0}   ({:.2} of unrecorded)\n",
            f(&format!("/{key}/steps_per_s")),
            f(&format!("/{key}/ratio_to_unrecorded"))
        );
    }
    for (label, key) in [
        ("Unix-socket four-process lockstep (loop)", "uds"),
        ("Zenoh four-process lockstep (loop)", "zenoh"),
        ("Zenoh mutual-TLS lockstep (loop)", "zenoh_tls"),
    ] {
        if present(&format!("/{key}")) {
            let (sps, pct) = (format!("/{key}/steps_per_s"), format!("/{key}/latency_us"));
            t += &row(v, label, &sps, &pct);
        }
    }
    for (label, key) in [
        ("iceoryx2 ping-pong 64 B (round trip)", "/pingpong/small"),
        (
            "  the same, both sides busy-polling",
            "/pingpong_polled/small",
        ),
        (
            "iceoryx2 ping-pong 307 KB frame (round trip)",
            "/pingpong/frame",
        ),
        (
            "Unix stream socket 64 B (round trip)",
            "/uds_pingpong/small",
        ),
        (
            "Unix stream socket 307 KB (round trip)",
            "/uds_pingpong/frame",
        ),
        ("Zenoh ping-pong 64 B (round trip)", "/zenoh_pingpong/small"),
        (
            "Zenoh mutual-TLS ping-pong 64 B (round trip)",
            "/zenoh_tls_pingpong/small",
        ),
        (
            "Zenoh ping-pong 307 KB frame (round trip)",
            "/zenoh_pingpong/frame",
        ),
    ] {
        if present(key) {
            t += &row(v, label, "", &format!("{key}/rtt_us"));
        }
    }
    let rt_label = format!(
        "realtime 1 kHz loop latency ({:.0} s, {})",
        f("/realtime/seconds"),
        v["realtime"]["sched"]["plant"].as_str().unwrap_or("?")
    );
    t += &row(v, &rt_label, "", "/realtime/latency_us");
    if shared {
        let label = "  the same, time-shared (SCHED_OTHER)";
        t += &row(v, label, "", "/realtime_time_shared/latency_us");
    }
    t += &row(v, "realtime tick lateness", "", "/realtime/lateness_us");
    t += &row(
        v,
        "timer loop without IPC, lateness",
        "",
        "/timer_floor/lateness_us",
    );
    t += &format!(
        "ratio iceoryx2 / in-process: {:.2}   iceoryx2 / Unix sockets: {:.2}{}   realtime deadline misses: {} of {} ticks   timer floor ticks late > 1 ms: {} of {}\n",
        f("/iceoryx2/ratio_to_inprocess"),
        f("/uds/iceoryx2_speedup"),
        if v["zenoh"].is_null() {
            String::new()
        } else {
            format!("   iceoryx2 / Zenoh: {:.2}", f("/zenoh/iceoryx2_speedup"))
        },
        v["realtime"]["deadline_misses"],
        v["realtime"]["ticks"],
        v["timer_floor"]["late_over_1ms"],
        v["timer_floor"]["ticks"]
    );
    if shared {
        t += &format!(
            "time-shared realtime deadline misses: {} of {} ticks\n",
            v["realtime_time_shared"]["deadline_misses"], v["realtime_time_shared"]["ticks"]
        );
    }
    if load > 0 {
        t += &format!(
            "{load} busy time-shared processes ran during the realtime runs and the timer loop\n"
        );
    }
    t += &format!(
        "CPU % during the realtime run: plant {:.1}  vision {:.1}  controller {:.1}  supervisor {:.1}\n",
        f("/cpu_percent/plant"),
        f("/cpu_percent/vision"),
        f("/cpu_percent/controller"),
        f("/cpu_percent/supervisor")
    );
    t
}

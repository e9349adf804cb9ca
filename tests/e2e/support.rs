//! Helpers of the end-to-end tests: the executable, scratch folders,
//! unique instances, and waits that are all bounded.

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::Duration;

/// The `vservo` executable of this build.
pub fn vservo_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_vservo"))
}

/// How long any one child process of a test may take before the test
/// kills it and fails: far above what a run here needs, so only a wedged
/// run reaches it.
pub const CHILD_LIMIT: Duration = Duration::from_secs(240);

/// Bounded waits on a child process, so one hung run fails its test
/// instead of hanging the suite.
pub trait Bounded {
    /// `Command::output` that kills the child (and fails) past [`CHILD_LIMIT`].
    fn bounded_output(&mut self) -> std::io::Result<Output>;
}

impl Bounded for Command {
    fn bounded_output(&mut self) -> std::io::Result<Output> {
        use std::io::Read;
        let mut child = self
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?;
        let mut out = child.stdout.take().expect("piped");
        let mut err = child.stderr.take().expect("piped");
        let o = std::thread::spawn(move || {
            let mut v = Vec::new();
            let _ = out.read_to_end(&mut v);
            v
        });
        let e = std::thread::spawn(move || {
            let mut v = Vec::new();
            let _ = err.read_to_end(&mut v);
            v
        });
        let status = wait_bounded(&mut child);
        Ok(Output {
            status,
            stdout: o.join().expect("stdout reader"),
            stderr: e.join().expect("stderr reader"),
        })
    }
}

/// Waits for `child` at most [`CHILD_LIMIT`]; past it, kills it and panics.
pub fn wait_bounded(child: &mut Child) -> ExitStatus {
    use wait_timeout::ChildExt;
    match child
        .wait_timeout(CHILD_LIMIT)
        .expect("waiting for a child")
    {
        Some(st) => st,
        None => {
            let _ = child.kill();
            let _ = child.wait();
            panic!("pid {} did not finish within {CHILD_LIMIT:?}", child.id());
        }
    }
}

/// A `vservo` command.
pub fn vservo() -> Command {
    Command::new(vservo_bin())
}

/// Runs `vservo ARGS` to its end (bounded) and asserts it succeeded,
/// showing its stderr otherwise.
pub fn vservo_succeeds<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> std::process::Output {
    let out = vservo().args(args).bounded_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A fresh scratch folder for one test.
pub fn scratch(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vservo-e2e-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// A service-name instance unique to this test process and test.
pub fn instance(test: &str) -> String {
    format!("t{}{}", std::process::id(), test)
}

/// Runs `vservo sim ARGS --report` in `dir`: (exit code, report, stderr).
pub fn sim_report(
    dir: &std::path::Path,
    name: &str,
    args: &[&str],
) -> (Option<i32>, serde_json::Value, String) {
    let r = dir.join(format!("{name}-sim.json"));
    let out = vservo()
        .arg("sim")
        .args(args)
        .arg("--report")
        .arg(&r)
        .bounded_output()
        .expect("running vservo sim");
    let v = if r.exists() {
        report(&r)
    } else {
        serde_json::Value::Null
    };
    (
        out.status.code(),
        v,
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// The `trajectory_digest` of `vservo sim ARGS`: what a lockstep run must
/// equal.
pub fn sim_digest(dir: &std::path::Path, name: &str, args: &[&str]) -> serde_json::Value {
    let (code, v, err) = sim_report(dir, name, args);
    assert_eq!(code, Some(0), "sim {args:?}: {err}");
    v["trajectory_digest"].clone()
}

/// Reads a JSON report.
pub fn report(path: &std::path::Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).expect("valid JSON report")
}

/// Whether a process with this pid still exists (and is not a zombie).
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => !s
            .rsplit(')')
            .next()
            .is_some_and(|rest| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

/// A realtime run started in the background, past its first 200 steps.
pub struct LiveRun {
    /// The supervisor process.
    pub child: std::process::Child,
    /// Stage pids by role.
    pub pids: std::collections::BTreeMap<String, u32>,
    /// The supervisor's stderr lines from here on.
    pub lines: std::sync::mpsc::Receiver<String>,
}

impl LiveRun {
    /// Waits until the supervisor prints `n` more progress lines (one per
    /// 0.2 s of the run): the run has moved on by that many steps' worth.
    pub fn progress(&self, n: usize) {
        let mut seen = 0;
        while seen < n {
            let l = self
                .lines
                .recv_timeout(CHILD_LIMIT)
                .expect("the run ended (or stalled) before its progress");
            if l.contains("step ") && l.contains(" of ") {
                seen += 1;
            }
        }
    }
}

/// Starts `vservo run --mode realtime` for 30 s with `extra` arguments and
/// returns once the supervisor reports step 200 (it prints its stages' pids
/// when the run starts and a progress line every 0.2 s): a synchronisation
/// on what the run says, not on time.
pub fn start_realtime(instance: &str, extra: &[&std::ffi::OsStr]) -> LiveRun {
    start_run("realtime", instance, extra)
}

/// [`start_realtime`] in either mode.
pub fn start_run(mode: &str, instance: &str, extra: &[&std::ffi::OsStr]) -> LiveRun {
    start_run_for(mode, "30", instance, extra)
}

/// [`start_run`] with a maneuver of `maneuver` seconds.
pub fn start_run_for(
    mode: &str,
    maneuver: &str,
    instance: &str,
    extra: &[&std::ffi::OsStr],
) -> LiveRun {
    use std::io::{BufRead, BufReader};
    // Tests run side by side on two CPUs: no stall verdicts unless asked for.
    let stall: &[&str] = if extra.iter().any(|a| *a == "--stall-ms") {
        &[]
    } else {
        &["--stall-ms", "2000"]
    };
    let mut child = vservo()
        .args([
            "run",
            "--mode",
            mode,
            "--maneuver-time",
            maneuver,
            "--progress-every",
            "0.2",
        ])
        .args(stall)
        .args(["--instance", instance])
        .args(extra)
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("spawning vservo run");
    let mut lines = BufReader::new(child.stderr.take().expect("piped stderr"))
        .lines()
        .map_while(Result::ok);
    let started = lines
        .by_ref()
        .find(|l| l.contains("run started"))
        .expect("the run started");
    let pids = started
        .split_whitespace()
        .filter_map(|w| {
            w.split_once('=')
                .and_then(|(r, p)| Some((r.to_string(), p.parse().ok()?)))
        })
        .collect();
    assert!(
        lines.by_ref().any(|l| l.contains("step 200 of")),
        "the run got going"
    );
    // Keep draining stderr so the supervisor never blocks on a full pipe.
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in lines {
            let _ = tx.send(l);
        }
    });
    LiveRun {
        child,
        pids,
        lines: rx,
    }
}

/// Waits for a process (not necessarily our child) to exit, with pidfd and
/// poll; true when it is gone within `timeout`.
pub fn wait_gone(pid: u32, timeout: std::time::Duration) -> bool {
    // SAFETY: pidfd_open takes a pid and flags; the fd is closed below.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid as libc::pid_t, 0) } as i32;
    if fd < 0 {
        return !alive(pid);
    }
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd.
    let r = unsafe { libc::poll(&mut pfd, 1, timeout.as_millis() as i32) };
    // SAFETY: closing our own descriptor.
    unsafe { libc::close(fd) };
    r == 1 || !alive(pid)
}

/// Runs `vservo run ARGS --instance <unique> --report DIR/NAME.json` to the
/// end: (exit code, report or null, stderr).
pub fn run_vservo(
    dir: &std::path::Path,
    name: &str,
    args: &[&str],
) -> (i32, serde_json::Value, String) {
    let r = dir.join(format!("{name}.json"));
    let out = vservo()
        .arg("run")
        .args(args)
        .args(["--instance", &instance(name), "--report"])
        .arg(&r)
        .bounded_output()
        .expect("running vservo");
    let v = if r.exists() {
        report(&r)
    } else {
        serde_json::Value::Null
    };
    (
        out.status.code().unwrap_or(-1),
        v,
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// The first event of `kind` in a run report; panics naming it when absent.
pub fn event<'a>(report: &'a serde_json::Value, kind: &str) -> &'a serde_json::Value {
    report["events"]
        .as_array()
        .expect("events in the report")
        .iter()
        .find(|e| e["kind"] == kind)
        .unwrap_or_else(|| panic!("no {kind} event in {}", report["events"]))
}

/// Asserts that every stage process of a run report is gone within 5 s.
pub fn assert_stages_gone(report: &serde_json::Value) {
    for p in report["processes"].as_array().expect("processes") {
        let pid = p["pid"].as_u64().expect("pid") as u32;
        assert!(
            wait_gone(pid, std::time::Duration::from_secs(5)),
            "{} left behind",
            p["role"]
        );
    }
}

/// Whether this machine lets a process take SCHED_FIFO, tried on a thread of
/// our own that ends right after.
pub fn fifo_permitted() -> bool {
    std::thread::spawn(|| {
        let p = libc::sched_param { sched_priority: 1 };
        // SAFETY: pid 0 is this short-lived thread; the param is ours.
        unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) == 0 }
    })
    .join()
    .unwrap()
}

/// Asserts that a finished `vservo` command exited 0, showing its stderr
/// when it did not.
pub fn assert_success(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Every message of a recording: (topic, log time, bytes).
pub fn messages(path: &std::path::Path) -> Vec<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.into_owned())
        })
        .collect()
}

/// A Python venv named `name` under the build's scratch folder with the
/// PyPI packages `packages` (pip's arguments: specs or `-r FILE`), made once
/// and reused by later runs; returns its interpreter.
pub fn python_venv(name: &str, packages: &[&str]) -> PathBuf {
    let venv = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let py = venv.join("bin/python");
    // The marker holds the packages it was made with: a changed list
    // installs again into the same venv.
    let ready = venv.join(".ready-2");
    let wanted = packages.join("\n");
    // One test (or test process) builds it; the others wait for it.
    std::fs::create_dir_all(env!("CARGO_TARGET_TMPDIR")).unwrap();
    let lock = std::fs::File::create(venv.with_extension("lock")).unwrap();
    lock.lock().unwrap();
    if std::fs::read_to_string(&ready).ok().as_deref() != Some(wanted.as_str()) {
        if !py.exists() {
            let out = Command::new("python3")
                .args(["-m", "venv"])
                .arg(&venv)
                .bounded_output()
                .expect("python3 -m venv");
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let out = Command::new(&py)
            .args(["-m", "pip", "install", "-q"])
            .args(packages)
            .bounded_output()
            .expect("pip install");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::write(&ready, &wanted).unwrap();
    }
    py
}

/// A Python with the independent checkers, from PyPI, in a venv under the
/// build's scratch folder (made once, reused by later runs): the MCAP
/// project's reader, Foxglove's published protobuf schemas, a WebSocket
/// client and `jsonschema`.
pub fn python_with_checkers() -> std::path::PathBuf {
    crate::support::python_venv(
        "py-check-recording",
        &[
            "mcap==1.6.0",
            "foxglove-schemas-protobuf==0.4.0",
            "protobuf==7.37.0",
            "websockets==15.0.1",
            "jsonschema==4.25.1",
        ],
    )
}

/// Runs the Python `script ARGS` with `py` to its end (bounded), asserts it
/// succeeded and returns the JSON line it printed.
pub fn python_json<S: AsRef<std::ffi::OsStr>>(
    py: &std::path::Path,
    script: &str,
    args: &[S],
) -> serde_json::Value {
    let out = Command::new(py)
        .arg(script)
        .args(args)
        .bounded_output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{script}: {e}: {text}"))
}

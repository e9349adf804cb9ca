//! The stage processes of a run: spawning them (the same executable in
//! another role), waiting until each reports ready, and reaping them.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use vservo_ipc::Inbox;
use vservo_shm_types::{CMD_STOP, HELLO_EXIT, HELLO_READY, Hello, PROTOCOL_VERSION, ROLE_PLANT};

use super::options::{RunOptions, cpu_of};
use super::ports::Commander;
use crate::record::{Record, Recorder};

/// The three stages: role code and name.
pub const ROLES: [(u32, &str); 3] = [
    (vservo_shm_types::ROLE_PLANT, "plant"),
    (vservo_shm_types::ROLE_VISION, "vision"),
    (vservo_shm_types::ROLE_CONTROLLER, "controller"),
];

/// Index of a role in [`ROLES`] and [`RunOptions::stage_args`].
pub fn role_index(role: u32) -> usize {
    ROLES
        .iter()
        .position(|(r, _)| *r == role)
        .expect("a stage role")
}

/// One stage process.
pub struct Stage {
    /// Its `ROLE_*`.
    pub role: u32,
    /// Its name.
    pub name: &'static str,
    /// The process, when the supervisor started it (`None`: an external
    /// stage).
    pub child: Option<Child>,
    /// Its pid (an external stage's from its ready hello; 0 until then).
    pub pid: u32,
    stderr_path: PathBuf,
    /// Exit code, once it exited (128 + signal when killed).
    pub exit: Option<i32>,
    /// Whether it reported ready.
    pub ready: bool,
    /// Its newest hello.
    pub last_hello: Option<Hello>,
    /// The scheduling policy it runs under, read once it is ready.
    pub sched: Option<vservo_ipc::Sched>,
    /// Its resident memory over the run.
    pub rss: vservo_runtime::report::RssReport,
    /// Page faults (minor, major) when the loop was under way, and at its
    /// end.
    pub faults: [Option<(u64, u64)>; 2],
    /// An external stage over Zenoh, perhaps on another host: its pid means
    /// nothing here (`pid` stays 0), its liveliness token is watched.
    pub remote: bool,
    /// Its token went away without an exit hello first.
    pub link_lost: bool,
    /// The watch of a remote stage's liveliness token.
    presence: Option<vservo_ipc::remote::Presence>,
}

impl Stage {
    /// Its exit code, once it exited.
    /// An external stage's exit is seen as its process going away: 0 when
    /// it said goodbye (an exit hello) first, 1 otherwise (its own exit
    /// code is its parent's to read).
    pub fn poll_exit(&mut self) -> Option<i32> {
        if self.exit.is_some() {
            return self.exit;
        }
        match self.child.as_mut() {
            Some(c) => {
                if let Ok(Some(st)) = c.try_wait() {
                    use std::os::unix::process::ExitStatusExt;
                    self.exit = Some(st.code().unwrap_or_else(|| 128 + st.signal().unwrap_or(0)));
                }
            }
            None => {
                // A remote stage is gone when its liveliness token is; a
                // stage on this host when its pid is.
                let gone = if let Some(p) = &self.presence {
                    self.ready && p.gone(role_index(self.role))
                } else {
                    self.pid != 0 && !vservo_ipc::process_running(self.pid)
                };
                if gone {
                    let said_goodbye = self.last_hello.is_some_and(|h| h.state == HELLO_EXIT);
                    self.link_lost = self.remote && !said_goodbye;
                    self.exit = Some(if said_goodbye { 0 } else { 1 });
                }
            }
        }
        self.exit
    }

    /// Whether someone else started it.
    pub fn external(&self) -> bool {
        self.child.is_none()
    }

    /// The end of its stderr, for an error message.
    pub fn stderr_tail(&self) -> String {
        if self.external() {
            return format!(
                "(an external stage, pid {}: its output is its own)",
                self.reported_pid()
            );
        }
        tail(&self.stderr_path, 2000)
    }

    /// Its pid as the report gives it: for a remote stage the one it
    /// reported (on its own host).
    pub fn reported_pid(&self) -> u32 {
        if self.remote {
            self.last_hello.map_or(0, |h| h.pid)
        } else {
            self.pid
        }
    }

    /// Marks it ready from a ready hello.
    fn set_ready(&mut self, h: &Hello) {
        if self.external() && !self.remote {
            self.pid = h.pid;
        }
        self.ready = true;
        // `sched_of(0)` would be the supervisor's own.
        self.sched = (self.pid != 0)
            .then(|| vservo_ipc::sched_of(self.pid))
            .flatten();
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

/// The stage `role` of the run, started by someone else: it is waited for,
/// not spawned; a remote one (over Zenoh, `presence` given) is watched by
/// its liveliness token rather than its pid.
pub fn external(
    role: u32,
    name: &'static str,
    presence: Option<vservo_ipc::remote::Presence>,
) -> Stage {
    let mut s = Stage::new(role, name, None, PathBuf::new());
    s.remote = presence.is_some();
    s.presence = presence;
    s
}

impl Stage {
    /// A stage not yet ready, its process `child` (`None`: external).
    fn new(role: u32, name: &'static str, child: Option<Child>, stderr_path: PathBuf) -> Self {
        Stage {
            role,
            name,
            pid: child.as_ref().map_or(0, Child::id),
            child,
            stderr_path,
            exit: None,
            ready: false,
            last_hello: None,
            sched: None,
            rss: Default::default(),
            faults: [None; 2],
            remote: false,
            link_lost: false,
            presence: None,
        }
    }
}

/// Starts the stage `role` of the run.
pub fn spawn(opts: &RunOptions, run_dir: &Path, role: u32, name: &'static str) -> Result<Stage> {
    spawn_with(opts, run_dir, role, name, &[])
}

/// [`spawn`] with `extra` arguments for the stage (a plant's `--resume`).
pub fn spawn_with(
    opts: &RunOptions,
    run_dir: &Path,
    role: u32,
    name: &'static str,
    extra: &[String],
) -> Result<Stage> {
    let exe = std::env::current_exe().context("locating the vservo executable")?;
    let stderr_path = run_dir.join(format!("{name}.stderr"));
    let err = File::create(&stderr_path)?;
    let mut cmd = Command::new(exe);
    cmd.arg(name)
        .args(["--instance", &opts.instance, "--mode", opts.mode.name()])
        // The run's scenario as the supervisor validated it, overrides
        // applied: a stage (a restarted one too) never re-reads the user's
        // file, which may have changed or gone since.
        .arg("--scenario")
        .arg(run_dir.join(SCENARIO_FILE))
        .args(["--parent", &std::process::id().to_string()])
        .args(["--timer-slack-ns", &opts.timer_slack_ns.to_string()])
        .args(["--transport", opts.transport.name()])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        // Own process group: a terminal's Ctrl-C reaches the supervisor
        // alone, which then stops the stages.
        .process_group(0);
    if opts.transport == vservo_ipc::Transport::Zenoh {
        for e in &opts.zenoh_listen {
            cmd.args(["--zenoh-connect", &vservo_ipc::connect_endpoint_for(e)]);
        }
        if opts.zenoh_insecure {
            cmd.arg("--zenoh-insecure");
        }
        if let Some(t) = &opts.zenoh_tls {
            cmd.arg("--zenoh-tls-ca").arg(&t.ca);
            cmd.arg("--zenoh-tls-cert").arg(&t.cert);
            cmd.arg("--zenoh-tls-key").arg(&t.key);
        }
    }
    if let Some(l) = &opts.law {
        cmd.args(["--law", l]);
    }
    if let Some(g) = vservo_ipc::access::shared_group() {
        cmd.args(["--ipc-group", &g.to_string()]);
    }
    if opts.pin {
        cmd.args(["--cpu", &cpu_of(role).to_string()]);
    }
    if opts.rt_priority > 0 {
        let above = if role == ROLE_PLANT { 2 } else { 1 };
        cmd.args(["--rt-priority", &(opts.rt_priority + above).to_string()]);
    }
    cmd.args(["--spin-us", &opts.spin_us.to_string()]);
    if role == ROLE_PLANT && opts.records() && opts.images.every > 0 {
        cmd.args(["--record-every", &opts.images.every.to_string()]);
    }
    cmd.args(&opts.stage_args[role_index(role)]);
    cmd.args(extra);
    let child = cmd
        .spawn()
        .with_context(|| format!("spawning the {name} stage"))?;
    Ok(Stage::new(role, name, Some(child), stderr_path))
}

/// The run's scenario in the run folder.
const SCENARIO_FILE: &str = "scenario.toml";

/// The run's private folder, `run-<instance>-<pid>` in this account's own
/// folder ([`vservo_ipc::access::private_dir`]): the validated scenario the
/// stages load and their stderr files; removed however the run ends (the
/// stderr tails are copied into any error first).
pub struct RunDir(pub PathBuf);

impl RunDir {
    /// Creates it for the instance and writes the scenario into it. The
    /// folders of runs whose supervisor is gone are removed first.
    pub fn create(instance: &str, sc: &vservo_model::Scenario) -> Result<RunDir> {
        use std::io::Write;
        use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
        let root = vservo_ipc::access::private_dir()?;
        remove_stale_run_dirs(root);
        let d = root.join(format!("run-{instance}-{}", std::process::id()));
        // Only a run of this pid that died could have left it, and only
        // this account can write here.
        let _ = std::fs::remove_dir_all(&d);
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(&d)
            .with_context(|| format!("creating {}", d.display()))?;
        let dir = RunDir(d);
        let f = dir.0.join(SCENARIO_FILE);
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(&f)
            .and_then(|mut file| file.write_all(sc.to_toml().as_bytes()))
            .with_context(|| format!("writing {}", f.display()))?;
        Ok(dir)
    }
}

/// Removes the run folders in `root` whose supervisor (the pid in the
/// name) is no longer alive: what a killed run leaves. Returns how many.
pub fn remove_stale_run_dirs(root: &std::path::Path) -> usize {
    let Ok(rd) = std::fs::read_dir(root) else {
        return 0;
    };
    let mut removed = 0;
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name
            .strip_prefix("run-")
            .and_then(|r| r.rsplit_once('-'))
            .and_then(|(_, p)| p.parse::<i32>().ok())
        else {
            continue;
        };
        let alive = matches!(
            nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), None),
            Ok(()) | Err(nix::errno::Errno::EPERM)
        );
        if !alive && std::fs::remove_dir_all(e.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

impl Drop for RunDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The command that admits the stage of `role`.
pub fn admit_kind(role: u32) -> u32 {
    match role {
        ROLE_PLANT => vservo_shm_types::CMD_ADMIT_PLANT,
        vservo_shm_types::ROLE_VISION => vservo_shm_types::CMD_ADMIT_VISION,
        _ => vservo_shm_types::CMD_ADMIT_CONTROLLER,
    }
}

/// The pids of the run's plant, vision and controller (0 for a stage on
/// another host, whose samples come over Zenoh with no pid).
pub fn pids(stages: &[Stage]) -> [u32; 3] {
    let mut p = [0; 3];
    for s in stages.iter().filter(|s| !s.remote) {
        p[role_index(s.role)] = s.pid;
    }
    p
}

/// Tells every stage which processes are the run's plant, vision and
/// controller (`CMD_ADMIT_*`): a stage takes their samples and no others'.
pub fn admit(cmd: &mut Commander<'_>, pids: [u32; 3], rec: &mut Option<Recorder>) -> Result<()> {
    for (role, _) in ROLES {
        let pid = pids[role_index(role)];
        if pid != 0 {
            cmd.send(admit_kind(role), pid, rec)?;
        }
    }
    Ok(())
}

/// A stage the supervisor will not run with: the message says why, and the
/// stage (its pid) is told with `CMD_REFUSE`.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct Refused {
    /// The refused stage's pid.
    pub pid: u32,
    /// Why.
    pub message: String,
}

/// Waits until every stage reports ready, or says which did not and why
/// (an early exit with its stderr, the ready timeout, a signal, a protocol
/// mismatch). `scenarios` are the fingerprints each role must send (or 0);
/// a controller may instead send `external`, the fingerprint of a law of
/// its own, or 0. Returns whether the controller runs a law of its own.
pub fn wait_ready(
    stages: &mut [Stage],
    hello_in: &Inbox<Hello>,
    recorder: &mut Option<Recorder>,
    timeout: Duration,
    scenarios: [u64; 3],
    external: u64,
) -> Result<bool> {
    let started = Instant::now();
    let mut own_law = false;
    while !stages.iter().all(|s| s.ready) {
        hello_in.wait(Duration::from_millis(10))?;
        while let Some(h) = hello_in.take()? {
            if let Some(r) = recorder.as_mut() {
                r.push(Record::Hello(h));
            }
            if let Some(s) = stages.iter_mut().find(|s| s.role == h.role) {
                let refuse = |message: String| Refused {
                    pid: h.pid,
                    message,
                };
                if h.protocol != PROTOCOL_VERSION {
                    return Err(refuse(format!(
                        "stage {} speaks protocol {}, expected {PROTOCOL_VERSION}",
                        s.name, h.protocol
                    ))
                    .into());
                }
                let wrong = vservo_shm_types::layout_mismatches(h.role, &h.layout);
                if !wrong.is_empty() {
                    return Err(refuse(format!(
                        "stage {} (pid {}) lays out {} otherwise than this build: refused (docs/wire.md)",
                        s.name,
                        h.pid,
                        wrong.join("; ")
                    ))
                    .into());
                }
                // A controller that says nothing of its law runs its own.
                let declares_own = s.role == vservo_shm_types::ROLE_CONTROLLER
                    && (h.scenario == 0 || h.scenario == external);
                if !declares_own && h.scenario != 0 && h.scenario != scenarios[role_index(s.role)] {
                    return Err(refuse(format!(
                        "stage {} (pid {}) runs another scenario than the run's: refused (start it with the run's --scenario and the same overrides, e.g. --maneuver-time, and a controller with the run's --law)",
                        s.name, h.pid
                    ))
                    .into());
                }
                if h.state == HELLO_READY {
                    s.set_ready(&h);
                    if s.role == vservo_shm_types::ROLE_CONTROLLER {
                        own_law = declares_own;
                    }
                }
            }
        }
        for s in stages.iter_mut() {
            if !s.ready
                && let Some(code) = s.poll_exit()
            {
                return Err(anyhow!(
                    "stage {} exited with code {code} before it was ready; its stderr ends:\n{}",
                    s.name,
                    s.stderr_tail()
                ));
            }
        }
        if vservo_ipc::stop_requested() {
            return Err(anyhow!("interrupted while starting the stages"));
        }
        if started.elapsed() > timeout {
            let s = stages.iter().find(|s| !s.ready).expect("one is not ready");
            return Err(anyhow!(
                "stage {} did not report ready within {timeout:?}; its stderr ends:\n{}",
                s.name,
                s.stderr_tail()
            ));
        }
    }
    Ok(own_law)
}

/// Waits until one restarted stage reports ready.
pub fn wait_restarted(
    stage: &mut Stage,
    hello_in: &Inbox<Hello>,
    timeout: Duration,
    keep_alive: &mut dyn FnMut() -> Result<()>,
) -> Result<()> {
    let t0 = Instant::now();
    while !stage.ready {
        hello_in.wait(Duration::from_millis(5))?;
        keep_alive()?;
        while let Some(h) = hello_in.take()? {
            if h.role == stage.role && h.state == HELLO_READY {
                stage.set_ready(&h);
            }
        }
        if let Some(c) = stage.poll_exit() {
            return Err(anyhow!(
                "the restarted {} exited with code {c}:\n{}",
                stage.name,
                stage.stderr_tail()
            ));
        }
        if t0.elapsed() > timeout {
            return Err(anyhow!("the restarted {} did not report ready", stage.name));
        }
    }
    Ok(())
}

/// Stops the stages with one `CMD_STOP` broadcast to all of them — the
/// plant brakes as it leaves — and reaps them; a stage that has not left
/// within 2 s is killed.
pub fn shutdown(stages: &mut [Stage], cmd: &mut Commander<'_>, rec: &mut Option<Recorder>) {
    let _ = cmd.send(CMD_STOP, 0, rec);
    // A stage that never reported ready is not reading commands yet: it
    // gets SIGTERM, which its handler turns into a clean exit (its iceoryx2
    // node removed), instead of a command it cannot see.
    // An external stage is never signalled: it is not ours.
    for s in stages.iter_mut().filter(|s| !s.ready && !s.external()) {
        if s.poll_exit().is_none() {
            let pid = nix::unistd::Pid::from_raw(s.pid as i32);
            let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
        }
    }
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        let mut running = false;
        // An external stage that never reported ready is not waited for; a
        // remote one until its token goes.
        for s in stages
            .iter_mut()
            .filter(|s| s.pid != 0 || (s.remote && s.ready))
        {
            running |= s.poll_exit().is_none();
        }
        if !running {
            break;
        }
        if Instant::now() > deadline {
            for s in stages.iter_mut() {
                if s.poll_exit().is_none()
                    && let Some(c) = s.child.as_mut()
                {
                    let _ = c.kill();
                    let _ = c.wait();
                    s.exit = Some(137);
                }
            }
            break;
        }
        // Reaping has no event to wait on; poll at a coarse period.
        std::thread::sleep(Duration::from_millis(2));
    }
}

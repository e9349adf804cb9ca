//! What a real-time-style process asks of the OS: termination signals,
//! parent-death detection, absolute-time sleeps, CPU pinning, scheduling
//! policy and CPU time. Through `nix` and `signal-hook`'s safe wrappers;
//! `sched_setscheduler` and `sched_getscheduler` stay raw `libc` calls
//! because no wrapper offers `SCHED_RESET_ON_FORK`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use nix::errno::Errno;
use nix::sched::{CpuSet, sched_getaffinity, sched_setaffinity};
use nix::sys::resource::{UsageWho, getrusage};
use nix::sys::signal::{Signal, kill};
use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_nanosleep};
use nix::unistd::Pid;

/// The signals that stop a run the way SIGTERM does: besides SIGINT and
/// SIGTERM, SIGHUP (the terminal closed) and SIGUSR1/SIGUSR2, whose default
/// action would end the process at once, with no report and no hold.
const STOP_SIGNALS: [i32; 5] = [
    signal_hook::consts::SIGTERM,
    signal_hook::consts::SIGINT,
    signal_hook::consts::SIGHUP,
    signal_hook::consts::SIGUSR1,
    signal_hook::consts::SIGUSR2,
];

/// Set by the handlers, one flag per signal of [`STOP_SIGNALS`].
static INTERRUPT: std::sync::OnceLock<[Arc<AtomicBool>; 5]> = std::sync::OnceLock::new();

fn flags() -> &'static [Arc<AtomicBool>; 5] {
    INTERRUPT.get_or_init(Default::default)
}

/// Installs handlers for the stop signals (SIGINT, SIGTERM, SIGHUP,
/// SIGUSR1, SIGUSR2) that only set a flag ([`stop_requested`]); every wait
/// of the loop is bounded, so it sees the flag within one wait.
pub fn install_signal_handlers() {
    for (sig, flag) in STOP_SIGNALS.into_iter().zip(flags()) {
        if let Err(e) = signal_hook::flag::register(sig, flag.clone()) {
            eprintln!("vservo: warning: cannot handle signal {sig}: {e}");
        }
    }
}

/// True once a stop signal arrived.
pub fn stop_requested() -> bool {
    flags().iter().any(|f| f.load(Ordering::SeqCst))
}

/// The signal that requested the stop, if any (SIGTERM first when several
/// came).
pub fn stop_signal() -> Option<i32> {
    STOP_SIGNALS
        .into_iter()
        .zip(flags())
        .find(|(_, f)| f.load(Ordering::SeqCst))
        .map(|(s, _)| s)
}

/// Asks the kernel to send SIGTERM to this process when its parent dies, and
/// checks that the parent is still `expected_parent` (it may have died before
/// the request took effect). Returns false when the parent is already gone.
pub fn die_with_parent(expected_parent: Option<u32>) -> bool {
    let _ = nix::sys::prctl::set_pdeathsig(Signal::SIGTERM);
    match expected_parent {
        Some(p) => std::os::unix::process::parent_id() == p,
        None => true,
    }
}

/// Whether the process `pid` still exists.
pub fn process_alive(pid: u32) -> bool {
    // Signal 0 only checks for existence (EPERM: it exists, not ours).
    matches!(
        kill(Pid::from_raw(pid as i32), None),
        Ok(()) | Err(Errno::EPERM)
    )
}

/// Whether process `pid` exists and has not exited: a zombie (exited, not
/// yet reaped by its parent) counts as gone.
pub fn process_running(pid: u32) -> bool {
    if !process_alive(pid) {
        return false;
    }
    // /proc/PID/stat: "pid (comm) S ...", the state after the last ')'.
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().next())
            .is_some_and(|state| state != "Z" && state != "X"),
        Err(_) => false,
    }
}

/// Lowers the timer slack of this thread to `ns` (Linux defaults to 50 µs,
/// which makes every sleep wake that late); returns whether it took.
pub fn set_timer_slack(ns: u64) -> bool {
    nix::sys::prctl::set_timerslack(ns).is_ok()
}

/// Sleeps until the absolute CLOCK_MONOTONIC time `deadline_ns`
/// (`clock_nanosleep` with `TIMER_ABSTIME`, so no drift accumulates).
/// Returns early only on a signal that asks the process to stop.
pub fn sleep_until(deadline_ns: u64) {
    let ts = TimeSpec::new(
        (deadline_ns / 1_000_000_000) as _,
        (deadline_ns % 1_000_000_000) as _,
    );
    loop {
        match clock_nanosleep(
            ClockId::CLOCK_MONOTONIC,
            ClockNanosleepFlags::TIMER_ABSTIME,
            &ts,
        ) {
            Err(Errno::EINTR) if !stop_requested() => continue,
            _ => return,
        }
    }
}

/// Sleeps until `guard` before the absolute time `deadline_ns`, then polls
/// the clock up to it: a wake-up exactly on the tick, not one timer latency
/// (tens of µs on a virtual machine) after it.
pub fn sleep_until_precise(deadline_ns: u64, guard: Duration) {
    let g = guard.as_nanos() as u64;
    if deadline_ns > g {
        sleep_until(deadline_ns - g);
    }
    while vservo_shm_types::monotonic_ns() < deadline_ns && !stop_requested() {
        std::hint::spin_loop();
    }
}

/// Pins this process to one CPU; false when the kernel refused.
pub fn pin_to_cpu(cpu: usize) -> bool {
    let mut set = CpuSet::new();
    set.set(cpu).is_ok() && sched_setaffinity(Pid::from_raw(0), &set).is_ok()
}

/// The CPU affinity of this process, to restore after pinning.
pub struct Affinity(Option<CpuSet>);

impl Affinity {
    /// The current affinity.
    pub fn current() -> Self {
        Affinity(sched_getaffinity(Pid::from_raw(0)).ok())
    }

    /// Restores it.
    pub fn restore(&self) {
        if let Some(set) = &self.0 {
            let _ = sched_setaffinity(Pid::from_raw(0), set);
        }
    }
}

/// Number of CPUs this process may run on.
pub fn cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// A thread's CPU scheduling policy, as the kernel reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sched {
    /// `SCHED_FIFO` (true) or one of the time-sharing policies (false).
    pub fifo: bool,
    /// The real-time priority (1–99; 0 for time sharing).
    pub priority: i32,
}

impl Sched {
    /// The policy's name as the report writes it: `fifo` or `other`.
    pub fn name(&self) -> &'static str {
        if self.fifo { "fifo" } else { "other" }
    }
}

/// Puts the calling thread under `SCHED_FIFO` at `priority` (1–99), so a
/// wake-up preempts every time-sharing task on its CPU at once instead of
/// waiting out their slice. Needs root, `CAP_SYS_NICE` or an `RLIMIT_RTPRIO`
/// of at least `priority`; the error says which was missing.
pub fn set_fifo(priority: i32) -> std::io::Result<()> {
    let p = libc::sched_param {
        sched_priority: priority,
    };
    // Nothing this thread spawns afterwards (a restarted stage, a thread)
    // inherits the real-time policy.
    let policy = libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK;
    // SAFETY: pid 0 is the calling thread; the param is a plain struct we own.
    if unsafe { libc::sched_setscheduler(0, policy, &p) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Puts the calling thread back under the default time-sharing policy.
pub fn set_time_sharing() {
    let p = libc::sched_param { sched_priority: 0 };
    // SAFETY: as in `set_fifo`; dropping to SCHED_OTHER is always allowed.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &p) };
}

/// The scheduling policy of process `pid` (its main thread; 0: the calling
/// thread), or None when it is gone.
pub fn sched_of(pid: u32) -> Option<Sched> {
    let pid = pid as libc::pid_t;
    // SAFETY: sched_getscheduler and sched_getparam only read kernel state
    // into the param we own.
    unsafe {
        let policy = libc::sched_getscheduler(pid);
        let mut p = libc::sched_param { sched_priority: 0 };
        if policy < 0 || libc::sched_getparam(pid, &mut p) != 0 {
            return None;
        }
        Some(Sched {
            fifo: policy & !libc::SCHED_RESET_ON_FORK == libc::SCHED_FIFO,
            priority: p.sched_priority,
        })
    }
}

/// CPU time (user + system) of this process so far, in nanoseconds.
pub fn cpu_time_ns() -> u64 {
    let Ok(u) = getrusage(UsageWho::RUSAGE_SELF) else {
        return 0;
    };
    let ns =
        |t: nix::sys::time::TimeVal| t.tv_sec() as u64 * 1_000_000_000 + t.tv_usec() as u64 * 1000;
    ns(u.user_time()) + ns(u.system_time())
}

/// Resident memory of process `pid` (kB), the `VmRSS` of
/// `/proc/<pid>/status`; None when it is gone.
pub fn rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Puts every thread of process `pid` that runs under a real-time policy
/// back under time sharing; returns how many it moved. The supervisor's
/// watchdog does this to a stage that starves it: a thread under
/// `SCHED_FIFO` that never blocks keeps every lower-priority thread of its
/// CPU off it, whatever signals are pending.
pub fn demote_to_time_sharing(pid: u32) -> usize {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return 0;
    };
    let mut moved = 0;
    for tid in tasks
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
    {
        if sched_of(tid).is_some_and(|s| s.fifo) {
            let p = libc::sched_param { sched_priority: 0 };
            // SAFETY: a thread id read from /proc; the param is ours. A
            // thread gone meanwhile makes the call fail with ESRCH, harmlessly.
            if unsafe { libc::sched_setscheduler(tid as libc::pid_t, libc::SCHED_OTHER, &p) } == 0 {
                moved += 1;
            }
        }
    }
    moved
}

/// Page faults of process `pid` so far: (minor, major), from
/// `/proc/<pid>/stat`; None when it is gone.
pub fn page_faults(pid: u32) -> Option<(u64, u64)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The fields after the command name, which may hold spaces: field 3
    // (state) first, so minflt (10) is the 8th and majflt (12) the 10th.
    let rest: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    Some((rest.get(7)?.parse().ok()?, rest.get(9)?.parse().ok()?))
}

/// Locks this process's memory, present and future, so that the loop never
/// waits on a page fault, and touches 256 KiB of stack so that it is mapped
/// before the loop needs it. Needs CAP_IPC_LOCK or an RLIMIT_MEMLOCK as
/// large as the process; the error says why it was refused.
pub fn lock_memory() -> std::io::Result<()> {
    // Locking future mappings under a finite limit would make the stage's
    // shared-memory mappings fail once they outgrow it: lock only where
    // nothing limits it.
    let unlimited = nix::sys::resource::getrlimit(nix::sys::resource::Resource::RLIMIT_MEMLOCK)
        .is_ok_and(|(soft, _)| soft == nix::sys::resource::RLIM_INFINITY);
    if !unlimited && !nix::unistd::geteuid().is_root() {
        return Err(std::io::Error::other(
            "RLIMIT_MEMLOCK is finite and the process is not root",
        ));
    }
    let mut stack = [0u8; 256 * 1024];
    std::hint::black_box(&mut stack);
    use nix::sys::mman::{MlockAllFlags, mlockall};
    mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE).map_err(std::io::Error::from)
}

/// One page of memory shared between processes through a file (in
/// `/dev/shm`), seen as 64-byte-apart atomics: the two sides of a
/// cache-line ping-pong, the machine's floor for one hop between CPUs.
pub struct SharedPage {
    ptr: std::ptr::NonNull<u8>,
}

// SAFETY: the page is only reached through atomics.
unsafe impl Send for SharedPage {}

impl SharedPage {
    /// A new page in a file of its own under the temporary directory,
    /// created exclusively (mode 0600), and the file's path for the other
    /// side to [`SharedPage::open`]; the caller removes the file.
    pub fn create(tag: &str) -> std::io::Result<(Self, std::path::PathBuf)> {
        use std::os::unix::fs::OpenOptionsExt;
        let path = std::env::temp_dir().join(format!("vservo-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(&path)?;
        f.set_len(4096)?;
        // SAFETY: a file this process has just created, exclusively and
        // readable by its owner alone, of the length mapped.
        let page = unsafe { Self::map(&f) }?;
        Ok((page, path))
    }

    /// Maps the first 4 KiB of `path` (sized if shorter).
    ///
    /// # Safety
    ///
    /// Every process that maps the file must reach it only through
    /// [`SharedPage`] (that is, through atomics), and none may truncate it
    /// while it is mapped: a page made by [`SharedPage::create`] for this
    /// program's other side.
    pub unsafe fn open(path: &std::path::Path) -> std::io::Result<Self> {
        let f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)?;
        if f.metadata()?.len() < 4096 {
            f.set_len(4096)?;
        }
        // SAFETY: the caller's contract.
        unsafe { Self::map(&f) }
    }

    /// A shared read-write mapping of the first 4 KiB of `f`.
    ///
    /// # Safety
    ///
    /// As [`SharedPage::open`].
    unsafe fn map(f: &std::fs::File) -> std::io::Result<Self> {
        use nix::sys::mman::{MapFlags, ProtFlags, mmap};
        let len = std::num::NonZeroUsize::new(4096).expect("non-zero");
        // SAFETY: a fresh shared mapping of a file held open, at most its
        // length; the kernel keeps it after the file is closed, and the
        // caller vouches for the other processes that map it.
        let p = unsafe {
            mmap(
                None,
                len,
                ProtFlags::PROT_READ | ProtFlags::PROT_WRITE,
                MapFlags::MAP_SHARED,
                f,
                0,
            )
        }?;
        Ok(Self { ptr: p.cast() })
    }

    /// The atomic at cache line `i` (0–63).
    pub fn line(&self, i: usize) -> &std::sync::atomic::AtomicU64 {
        assert!(i < 64, "a page holds 64 cache lines");
        // SAFETY: inside the 4 KiB mapping, 64-byte aligned (the mapping is
        // page aligned), alive as long as `self`; other processes touch it
        // only through atomics too.
        unsafe {
            &*self
                .ptr
                .as_ptr()
                .add(64 * i)
                .cast::<std::sync::atomic::AtomicU64>()
        }
    }
}

impl Drop for SharedPage {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `map`, unmapped once; no reference
        // from `line` outlives `self`.
        let _ = unsafe { nix::sys::mman::munmap(self.ptr.cast(), 4096) };
    }
}

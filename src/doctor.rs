//! `vservo doctor`: what this host gives a 1 kHz loop — the kernel's
//! preemption model, clock source, CPU frequency governor, transparent huge
//! pages, real-time throttling, the RTPRIO and MEMLOCK limits, isolated and
//! SMT-sibling CPUs, whether SCHED_FIFO is permitted — and a short FIFO
//! timer-lateness measurement on each CPU. Each finding says what to change
//! and whether it matters here.

use hdrhistogram::Histogram;
use serde::Serialize;
use vservo_shm_types::monotonic_ns;

/// What `vservo doctor --json FILE` writes.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct DoctorReport {
    /// Other threads on the host under a real-time policy.
    pub rt_tasks: Vec<RtTask>,
    /// Nothing found keeps a 1 kHz loop from running.
    pub fit: bool,
    /// Every finding, in the order printed.
    pub checks: Vec<Check>,
    /// Timer lateness over every CPU's ticks (µs).
    pub timer_lateness_us: Lateness,
    /// Timer lateness on each CPU.
    pub per_cpu: Vec<CpuLateness>,
    /// How long each CPU's timer was measured (s).
    pub seconds_per_cpu: f64,
}

/// Timer lateness (µs).
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct Lateness {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

/// Timer lateness on one CPU (µs).
#[derive(Debug, Clone, Copy, Serialize, schemars::JsonSchema)]
pub struct CpuLateness {
    /// The CPU.
    pub cpu: usize,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
    /// Ticks measured.
    pub ticks: u64,
}

/// One finding.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Check {
    /// What was checked.
    pub name: &'static str,
    /// What was found.
    pub value: String,
    /// Whether it is as a 1 kHz loop wants it.
    pub ok: bool,
    /// Whether a failure keeps a 1 kHz loop from running at all (as
    /// opposed to costing its tail).
    pub blocks: bool,
    /// What to change, or why it is fine.
    pub advice: String,
}

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
}

/// The kernel's preemption model: debugfs when mounted, the boot log's
/// "Dynamic Preempt:" line, or the build string of `uname -v`.
fn preemption() -> (String, &'static str) {
    if let Some(s) = read("/sys/kernel/debug/sched/preempt") {
        // "none (voluntary) full": the active one is in parentheses.
        if let Some(m) = s.split_whitespace().find(|w| w.starts_with('(')) {
            return (
                m.trim_matches(['(', ')']).to_string(),
                "debugfs sched/preempt",
            );
        }
    }
    if let Ok(out) = std::process::Command::new("dmesg").output() {
        let log = String::from_utf8_lossy(&out.stdout);
        if let Some(l) = log.lines().find(|l| l.contains("Dynamic Preempt:")) {
            let m = l.rsplit("Dynamic Preempt:").next().unwrap_or("").trim();
            return (m.to_string(), "boot log");
        }
    }
    let v = read("/proc/sys/kernel/version").unwrap_or_default();
    let m = if v.contains("PREEMPT_RT") {
        "rt"
    } else if v.contains("PREEMPT_DYNAMIC") {
        "dynamic (mode unknown)"
    } else if v.contains("PREEMPT") {
        "full"
    } else {
        "none or voluntary"
    };
    (m.to_string(), "kernel version string")
}

fn limit(resource: nix::sys::resource::Resource) -> String {
    match nix::sys::resource::getrlimit(resource) {
        Ok((soft, _)) if soft == nix::sys::resource::RLIM_INFINITY => "unlimited".into(),
        Ok((soft, _)) => soft.to_string(),
        Err(e) => format!("unknown ({e})"),
    }
}

fn fifo_permitted() -> bool {
    std::thread::spawn(|| vservo_ipc::set_fifo(1).is_ok())
        .join()
        .unwrap_or(false)
}

/// Lateness of 1 ms absolute sleeps on `cpu` under SCHED_FIFO (time-shared
/// when FIFO is refused), for `secs`.
fn lateness(cpu: usize, secs: f64, fifo: bool) -> Histogram<u64> {
    std::thread::spawn(move || {
        vservo_ipc::pin_to_cpu(cpu);
        if fifo {
            let _ = vservo_ipc::set_fifo(50);
        }
        vservo_ipc::set_timer_slack(1);
        let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).expect("bounds");
        let period = 1_000_000u64;
        let ticks = (secs * 1e3).max(1.0) as u64;
        let t0 = monotonic_ns() + period;
        for k in 0..ticks {
            let tick = t0 + k * period;
            vservo_ipc::sleep_until(tick);
            let _ = h.record(monotonic_ns().saturating_sub(tick).max(1));
        }
        h
    })
    .join()
    .expect("the timer thread does not panic")
}

fn us(h: &Histogram<u64>, q: f64) -> f64 {
    h.value_at_quantile(q) as f64 / 1e3
}

/// CAP_IPC_LOCK's bit in the capability sets.
const CAP_IPC_LOCK: u32 = 14;

/// Whether this process's effective capabilities include `cap` (the
/// `CapEff` mask of /proc/self/status).
fn has_capability(cap: u32) -> bool {
    read("/proc/self/status")
        .and_then(|s| {
            let hex = s
                .lines()
                .find_map(|l| l.strip_prefix("CapEff:"))?
                .trim()
                .to_owned();
            u64::from_str_radix(&hex, 16).ok()
        })
        .is_some_and(|mask| mask & (1 << cap) != 0)
}

/// The kernel's settings that decide how late a wake-up can be.
fn kernel_checks(checks: &mut Vec<Check>) {
    let (model, source) = preemption();
    let preempt_ok = matches!(model.as_str(), "full" | "rt");
    checks.push(Check {
        name: "preemption",
        value: format!("{model} (from the {source})"),
        ok: preempt_ok,
        blocks: false,
        advice: if preempt_ok {
            "a kernel that preempts anywhere: nothing to change".into()
        } else {
            "a task in a long kernel path delays a wake-up by up to milliseconds: boot with `preempt=full` (PREEMPT_DYNAMIC kernels), or use a PREEMPT_RT kernel".into()
        },
    });
    let cs = read("/sys/devices/system/clocksource/clocksource0/current_clocksource")
        .unwrap_or_else(|| "unknown".into());
    checks.push(Check {
        name: "clocksource",
        ok: cs == "tsc",
        value: cs.clone(),
        blocks: false,
        advice: if cs == "tsc" {
            "the TSC: clock reads cost nanoseconds".into()
        } else {
            format!("`{cs}` makes every clock read slow: boot with `clocksource=tsc tsc=reliable` if the TSC is stable")
        },
    });
    let governors: Vec<String> = (0..vservo_ipc::cpus())
        .filter_map(|c| {
            read(&format!(
                "/sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor"
            ))
        })
        .collect();
    let gov_ok = governors.iter().all(|g| g == "performance");
    checks.push(Check {
        name: "cpu_governor",
        value: if governors.is_empty() {
            "not exposed (a VM, or no cpufreq driver)".into()
        } else {
            governors.join(",")
        },
        ok: gov_ok,
        blocks: false,
        advice: if governors.is_empty() {
            "the host sets the frequency: nothing to change here".into()
        } else if gov_ok {
            "performance: no frequency ramp on a wake-up".into()
        } else {
            "frequency ramps lengthen the first microseconds after a wake-up: `cpupower frequency-set -g performance`".into()
        },
    });
    let thp = read("/sys/kernel/mm/transparent_hugepage/enabled").unwrap_or_default();
    let thp_mode = thp
        .split_whitespace()
        .find(|w| w.starts_with('['))
        .map_or("unknown".to_string(), |w| {
            w.trim_matches(['[', ']']).to_string()
        });
    checks.push(Check {
        name: "transparent_hugepages",
        ok: thp_mode != "always",
        value: thp_mode.clone(),
        blocks: false,
        advice: if thp_mode == "always" {
            "khugepaged compaction can stall a stage: `echo madvise > /sys/kernel/mm/transparent_hugepage/enabled`".into()
        } else {
            "not `always`: no compaction stalls from it".into()
        },
    });
    let rt = read("/proc/sys/kernel/sched_rt_runtime_us").unwrap_or_default();
    checks.push(Check {
        name: "rt_throttling",
        value: format!("sched_rt_runtime_us = {rt}"),
        ok: true,
        blocks: false,
        advice: if rt == "-1" {
            "off: a real-time task that never yields can take a CPU for good (vservo's watchdog guards against its own)".into()
        } else {
            "on (the default 950000 keeps 5 % for time-shared tasks): a loop that uses less than that is not throttled; nothing to change".into()
        },
    });
}

/// What this process may do (SCHED_FIFO, locked memory) and where it may
/// run (isolated CPUs, SMT siblings); returns whether SCHED_FIFO is
/// permitted.
fn process_checks(checks: &mut Vec<Check>) -> bool {
    let fifo = fifo_permitted();
    let rtprio = limit(nix::sys::resource::Resource::RLIMIT_RTPRIO);
    checks.push(Check {
        name: "sched_fifo",
        value: format!(
            "{} (RLIMIT_RTPRIO {rtprio}{})",
            if fifo { "permitted" } else { "refused" },
            if nix::unistd::geteuid().is_root() { ", running as root" } else { "" }
        ),
        ok: fifo,
        blocks: !fifo,
        advice: if fifo {
            "the stages can run under SCHED_FIFO".into()
        } else {
            "without SCHED_FIFO every time-shared task can delay a tick: run as root, give CAP_SYS_NICE, or add `@vservo - rtprio 99` to /etc/security/limits.conf (systemd: LimitRTPRIO=99)".into()
        },
    });
    let memlock = limit(nix::sys::resource::Resource::RLIMIT_MEMLOCK);
    // CAP_IPC_LOCK (root has it) locks memory whatever the limit says.
    let ipc_lock = has_capability(CAP_IPC_LOCK);
    let memlock_ok =
        ipc_lock || memlock == "unlimited" || memlock.parse::<u64>().is_ok_and(|b| b >= 64 << 20);
    checks.push(Check {
        name: "memlock",
        value: format!(
            "RLIMIT_MEMLOCK {memlock}{}",
            if ipc_lock { ", CAP_IPC_LOCK held" } else { "" }
        ),
        ok: memlock_ok,
        blocks: false,
        advice: if memlock_ok {
            "enough to lock the stages' memory".into()
        } else {
            "too small to lock a stage's memory against page faults: `@vservo - memlock unlimited` in limits.conf (systemd: LimitMEMLOCK=infinity)".into()
        },
    });
    let isolated = read("/sys/devices/system/cpu/isolated").unwrap_or_default();
    checks.push(Check {
        name: "isolated_cpus",
        value: if isolated.is_empty() { "none".into() } else { isolated.clone() },
        ok: true,
        blocks: false,
        advice: if isolated.is_empty() {
            "none: the loop shares its CPUs with everything else; `isolcpus=` (or a cpuset) for the plant's CPU removes that noise".into()
        } else {
            "pin the plant there (`run` pins it to the last CPU)".into()
        },
    });
    let smt: Vec<String> = (0..vservo_ipc::cpus())
        .filter_map(|c| {
            read(&format!(
                "/sys/devices/system/cpu/cpu{c}/topology/thread_siblings_list"
            ))
        })
        .filter(|s| s.contains(',') || s.contains('-'))
        .collect();
    checks.push(Check {
        name: "smt_siblings",
        value: if smt.is_empty() {
            "none".into()
        } else {
            smt.join(" ")
        },
        ok: smt.is_empty(),
        blocks: false,
        advice: if smt.is_empty() {
            "no CPU shares its core: nothing to change".into()
        } else {
            "a sibling's load slows the plant's core: keep its sibling idle, or `nosmt`".into()
        },
    });
    fifo
}

/// Runs every check; returns the JSON (`fit`, `checks`, `timer_lateness_us`,
/// `per_cpu`, `rt_tasks`) and the printed table.
pub fn run(secs: f64) -> (DoctorReport, String) {
    let mut checks = Vec::new();
    kernel_checks(&mut checks);
    let fifo = process_checks(&mut checks);
    let mut all = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).expect("bounds");
    let mut per_cpu = Vec::new();
    for cpu in 0..vservo_ipc::cpus() {
        let h = lateness(cpu, secs, fifo);
        let _ = all.add(&h);
        per_cpu.push(CpuLateness {
            cpu,
            p50: us(&h, 0.5),
            p99: us(&h, 0.99),
            max: h.max() as f64 / 1e3,
            ticks: h.len(),
        });
    }
    let p99 = us(&all, 0.99);
    checks.push(Check {
        name: "timer_lateness",
        value: format!("p99 {p99:.1} µs over {} ticks", all.len()),
        ok: p99 < 100.0,
        blocks: p99 >= 1000.0,
        advice: if p99 < 100.0 {
            "a 1 kHz tick is on time".into()
        } else if p99 < 1000.0 {
            "late ticks eat the 1 ms budget: see the checks above (preemption, isolation); a VM's host adds its own".into()
        } else {
            "ticks a whole period late: a 1 kHz loop cannot keep its deadlines here".into()
        },
    });
    let rt = rt_tasks();
    checks.push(Check {
        name: "other_rt_tasks",
        value: if rt.is_empty() {
            "none".into()
        } else {
            rt.iter()
                .map(|t| format!("{} (pid {}, {} {}, CPU {})", t.comm, t.pid, t.policy, t.priority, t.cpu))
                .collect::<Vec<_>>()
                .join(", ")
        },
        ok: rt.iter().all(|t| t.priority < 50),
        blocks: false,
        advice: if rt.is_empty() {
            "no other task runs under SCHED_FIFO or SCHED_RR: none can take a CPU from the stages".into()
        } else {
            "these run under a real-time policy: one at the stages' priority (50 by default) or above, on their CPU, delays the loop's wake-ups as long as it runs; a `supervisor_starved` run names such a task here".into()
        },
    });
    let fit = !checks.iter().any(|c| !c.ok && c.blocks);
    let v = DoctorReport {
        timer_lateness_us: Lateness {
            p50: us(&all, 0.5),
            p99,
            max: all.max() as f64 / 1e3,
        },
        rt_tasks: rt,
        fit,
        checks,
        per_cpu,
        seconds_per_cpu: secs,
    };
    let mut t = format!(
        "vservo doctor: {}\n",
        if fit {
            "nothing blocks a 1 kHz loop"
        } else {
            "something blocks a 1 kHz loop"
        }
    );
    for c in &v.checks {
        t += &format!(
            "  {} {:<22} {}\n      {}\n",
            if c.ok {
                "ok  "
            } else if c.blocks {
                "FAIL"
            } else {
                "warn"
            },
            c.name,
            c.value,
            c.advice
        );
    }
    t += "  timer lateness per CPU (a SCHED_FIFO thread pinned to each):\n";
    for c in &v.per_cpu {
        t += &format!(
            "      CPU {}: p50 {:.1} µs  p99 {:.1} µs  max {:.1} µs over {} ticks\n",
            c.cpu, c.p50, c.p99, c.max, c.ticks
        );
    }
    (v, t)
}

/// A task of another process under SCHED_FIFO or SCHED_RR.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct RtTask {
    /// Its thread id.
    pub pid: u32,
    /// Its name.
    pub comm: String,
    /// fifo or rr.
    pub policy: &'static str,
    /// Its real-time priority.
    pub priority: u32,
    /// The CPU it last ran on.
    pub cpu: u32,
}

/// Every thread of a user process on the host, this one's aside, running
/// under a real-time policy: from /proc/<pid>/task/<tid>/stat (field 41
/// the policy, 40 the real-time priority, 39 the CPU it last ran on).
/// Kernel threads (children of kthreadd, pid 2) are left out: the few
/// under SCHED_FIFO (migration, watchdogs) run for microseconds.
fn rt_tasks() -> Vec<RtTask> {
    let me = std::process::id();
    let mut out = Vec::new();
    let Ok(procs) = std::fs::read_dir("/proc") else {
        return out;
    };
    for pid in procs
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
    {
        if pid == me {
            continue;
        }
        let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
            continue;
        };
        for tid in tasks
            .flatten()
            .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        {
            let Some(stat) = read(&format!("/proc/{pid}/task/{tid}/stat")) else {
                continue;
            };
            let Some((head, rest)) = stat.rsplit_once(')') else {
                continue;
            };
            let comm = head.split_once('(').map_or("?", |(_, c)| c).to_string();
            // Fields from 3 (state) on: field n is rest[n - 3].
            let f: Vec<&str> = rest.split_whitespace().collect();
            let num = |n: usize| f.get(n - 3).and_then(|v| v.parse::<i64>().ok());
            let (Some(ppid), Some(prio), Some(cpu), Some(policy)) =
                (num(4), num(40), num(39), num(41))
            else {
                continue;
            };
            if pid == 2 || ppid == 2 {
                continue;
            }
            let policy = match policy {
                1 => "fifo",
                2 => "rr",
                _ => continue,
            };
            out.push(RtTask {
                pid,
                comm,
                policy,
                priority: prio.max(0) as u32,
                cpu: cpu as u32,
            });
        }
    }
    out
}

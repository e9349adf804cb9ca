//! What `vservo run` was asked for, and the defaults and placement the
//! launcher derives from it.

use std::path::PathBuf;
use std::time::Duration;

use vservo_runtime::Mode;
use vservo_shm_types::ROLE_PLANT;

use crate::record::{Compression, ImageOptions};

/// Everything `vservo run` was asked for.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// `--law` as given.
    pub law: Option<String>,
    /// Pacing.
    pub mode: Mode,
    /// Instance name: services live under `vservo/<instance>/`.
    pub instance: String,
    /// MCAP output.
    pub record: Option<PathBuf>,
    /// Serve the recording's channels live (Foxglove WebSocket) here.
    pub live: Option<std::net::SocketAddr>,
    /// Image recording.
    pub images: ImageOptions,
    /// How the recording's chunks are compressed.
    pub compression: Compression,
    /// How long a stage may take to report ready.
    pub ready_timeout: Duration,
    /// Timer slack the stages request in realtime mode (ns).
    pub timer_slack_ns: u64,
    /// Keep the per-step series (for plots).
    pub keep_trace: bool,
    /// Pin the plant to one CPU and the other processes to another.
    pub pin: bool,
    /// Lockstep: µs the plant spins for a torque before blocking.
    pub spin_us: u64,
    /// Print a progress line to stderr every this many simulated seconds.
    pub progress_every: Option<f64>,
    /// A vision or controller output that does not advance for this long
    /// is a hung stage (fault).
    pub stall_timeout: Duration,
    /// The same for the plant: longer, since a host that stalls the plant
    /// for tens of ms is survivable (it moves its schedule on).
    pub plant_stall_timeout: Duration,
    /// The transport between the processes.
    pub transport: vservo_ipc::Transport,
    /// Zenoh: where the supervisor's router listens (none: a free loopback
    /// port); the stages it starts connect to the first.
    pub zenoh_listen: Vec<String>,
    /// Zenoh: endpoints the router connects to (stages that listen).
    pub zenoh_connect: Vec<String>,
    /// Zenoh: mutual TLS with these files (the stages it starts show the
    /// same certificate), and the router's access control; plain without.
    pub zenoh_tls: Option<vservo_ipc::TlsFiles>,
    /// Zenoh: plain links off the host were asked for by name
    /// (`--zenoh-insecure`); the stages it starts are told the same.
    pub zenoh_insecure: bool,
    /// Restart a vision or controller stage that dies, and resume the run.
    pub restart: bool,
    /// Realtime SCHED_FIFO priority of the supervisor's loop; the stages get
    /// one (vision, controller) or two (plant) above it. 0: time sharing.
    pub rt_priority: i32,
    /// Extra arguments for the plant, vision and controller processes (a
    /// test build passes its stage misbehaviours here).
    pub stage_args: [Vec<String>; 3],
    /// The roles (plant, vision, controller, in that order) whose stage is
    /// started by someone else: the supervisor waits for its ready hello
    /// instead of spawning it, and supervises it by its pid and outputs.
    pub external: [bool; 3],
}

/// The default `--spin-us`: 200 µs of polling in lockstep, 100 µs before
/// the input is due in realtime (a timer wake-up on a VM is late by more than
/// 60 µs often enough to set the p99), and none in realtime on one CPU, where
/// a real-time stage that polls only keeps the stage it waits for off the CPU.
pub fn default_spin_us(mode: Mode) -> u64 {
    default_spin_us_over(mode, vservo_ipc::Transport::Iceoryx2)
}

/// [`default_spin_us`] for `transport`: none over Zenoh, whose samples are
/// delivered by a thread of the reader's own process that a polling
/// real-time thread would keep off the CPU.
pub fn default_spin_us_over(mode: Mode, transport: vservo_ipc::Transport) -> u64 {
    if transport == vservo_ipc::Transport::Zenoh {
        return 0;
    }
    match mode {
        Mode::Lockstep => 200,
        Mode::Realtime if vservo_ipc::cpus() < 2 => 0,
        Mode::Realtime => 100,
    }
}

/// Puts the calling thread under `SCHED_FIFO` at `priority`, or says on
/// stderr that the system refused and the run goes on time-shared.
pub fn take_fifo(priority: i32) {
    if let Err(e) = vservo_ipc::set_fifo(priority) {
        eprintln!(
            "vservo: warning: SCHED_FIFO priority {priority} refused ({e}); running time-shared"
        );
    }
}

/// CPU of each role when pinning: the plant alone on the last CPU (it spins
/// for torques in lockstep), the chain vision → controller and the
/// supervisor on the one before, where their hand-offs are same-CPU
/// wake-ups.
pub fn cpu_of(role: u32) -> usize {
    // The machine's CPUs, not this process's affinity (the supervisor pins itself).
    let n = std::fs::read_to_string("/sys/devices/system/cpu/online")
        .ok()
        .and_then(|s| {
            s.trim()
                .rsplit(['-', ','])
                .next()
                .and_then(|v| v.parse::<usize>().ok())
        })
        .map_or(2, |last| last + 1)
        .max(2);
    if role == ROLE_PLANT { n - 1 } else { n - 2 }
}

impl RunOptions {
    /// Whether the supervisor runs a recorder: a file, a live view or both.
    pub fn records(&self) -> bool {
        self.record.is_some() || self.live.is_some()
    }
}

//! The supervisor's watchdog: a small thread above every stage's real-time
//! priority that mostly sleeps. The supervisor's loop beats it every
//! iteration (at least once a millisecond). A stage under `SCHED_FIFO` that
//! never blocks keeps the supervisor off their shared CPU, and with it every
//! fault check and the safe hold; when the beat is older than the limit, the
//! watchdog puts every thread of every stage back to time sharing, so the
//! supervisor runs again, sees what happened and holds the arm.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use vservo_shm_types::monotonic_ns;

/// The beat's value while the supervisor is knowingly away from its loop
/// (restarting a stage): not a starvation.
const PAUSED: u64 = u64::MAX;

/// How long the supervisor's loop may go without running (it wakes every
/// millisecond; draining a burst of samples takes a few): far beyond what
/// the stages' own work under FIFO can take, short enough that the arm is
/// held within a tenth of a second of a stage that stopped yielding.
pub const LIMIT: Duration = Duration::from_millis(100);

#[derive(Default)]
struct Shared {
    beat_ns: AtomicU64,
    pids: [AtomicU32; 3],
    stop: AtomicBool,
    /// Monotonic time of the demotion (0: none yet).
    fired_ns: AtomicU64,
    starved_ns: AtomicU64,
    demoted: AtomicU32,
}

/// What the watchdog did when it fired.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Starved {
    /// How long the supervisor's loop had not run (ms).
    pub starved_ms: f64,
    /// Stage threads put back to time sharing.
    pub demoted_threads: u32,
}

/// The watchdog thread and what it shares with the supervisor's loop.
pub struct Watchdog {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    reported: bool,
}

impl Watchdog {
    /// Starts the watchdog at real-time `priority` with the starvation
    /// `limit`. It looks every quarter of the limit (1–50 ms), so it fires
    /// within 1.25 limits of the supervisor's last beat.
    pub fn start(priority: i32, limit: Duration) -> Self {
        let shared = Arc::new(Shared::default());
        shared.beat_ns.store(monotonic_ns(), Ordering::Relaxed);
        let s = Arc::clone(&shared);
        let limit_ns = limit.as_nanos() as u64;
        let nap = (limit / 4).clamp(Duration::from_millis(1), Duration::from_millis(50));
        let thread = std::thread::Builder::new()
            .name("vservo-watchdog".into())
            .spawn(move || {
                if let Err(e) = vservo_ipc::set_fifo(priority) {
                    tracing::warn!(priority, error = %e, "the watchdog runs time-shared");
                }
                let mut woke = monotonic_ns();
                while !s.stop.load(Ordering::Relaxed) {
                    std::thread::sleep(nap);
                    let beat = s.beat_ns.load(Ordering::Relaxed);
                    let now = monotonic_ns();
                    // Above every stage, the watchdog itself wakes late only
                    // when the whole process was stopped (SIGSTOP) or the
                    // machine stalled: no stage starved the loop then, and
                    // the loop gets one more nap to beat again.
                    let stopped = now.saturating_sub(woke) > nap.as_nanos() as u64 + limit_ns;
                    woke = now;
                    if stopped || beat == PAUSED || now.saturating_sub(beat) <= limit_ns {
                        continue;
                    }
                    if s.fired_ns.load(Ordering::Relaxed) == 0 {
                        let mut n = 0;
                        for p in &s.pids {
                            let pid = p.load(Ordering::Relaxed);
                            if pid != 0 {
                                n += vservo_ipc::demote_to_time_sharing(pid);
                            }
                        }
                        s.demoted.store(n as u32, Ordering::Relaxed);
                        s.starved_ns.store(now - beat, Ordering::Relaxed);
                        s.fired_ns.store(now, Ordering::Release);
                    }
                }
            })
            .ok();
        Self {
            shared,
            thread,
            reported: false,
        }
    }

    /// The supervisor's loop ran: one relaxed store.
    pub fn beat(&self) {
        self.shared.beat_ns.store(monotonic_ns(), Ordering::Relaxed);
    }

    /// The supervisor leaves its loop on purpose (a restart) until the next
    /// [`Watchdog::beat`].
    pub fn pause(&self) {
        self.shared.beat_ns.store(PAUSED, Ordering::Relaxed);
    }

    /// The process of stage `index` (plant 0, vision 1, controller 2).
    pub fn watch(&self, index: usize, pid: u32) {
        self.shared.pids[index].store(pid, Ordering::Relaxed);
    }

    /// The starvation the watchdog ended, once (None before it fired and
    /// after it was taken).
    pub fn take_starved(&mut self) -> Option<Starved> {
        if self.reported || self.shared.fired_ns.load(Ordering::Acquire) == 0 {
            return None;
        }
        self.reported = true;
        Some(Starved {
            starved_ms: self.shared.starved_ns.load(Ordering::Relaxed) as f64 / 1e6,
            demoted_threads: self.shared.demoted.load(Ordering::Relaxed),
        })
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

//! A stage's link to the supervisor: the hello / heartbeat / exit
//! messages it sends, the commands it reads, and the parent it must not
//! outlive.

use std::time::Duration;

use anyhow::{Result, anyhow};

use crate::os::{
    cpu_time_ns, die_with_parent, install_signal_handlers, process_alive, stop_requested,
};
use crate::{Depth, Inbox, IpcNode, Outbox};

/// A stage's link to the supervisor: its hello/heartbeat outbox and the
/// command inbox, plus the parent it must not outlive.
pub struct StageLink {
    hello: Outbox<vservo_shm_types::Hello>,
    commands: Inbox<vservo_shm_types::Command>,
    role: u32,
    parent: Option<u32>,
    last_parent_check: std::cell::Cell<u64>,
    last_beat: std::cell::Cell<u64>,
    published: std::cell::Cell<[u64; 4]>,
    scenario: std::cell::Cell<u64>,
    _presence: crate::remote::PresenceToken,
    /// Who may command this stage and feed it: see [`Admission`].
    admission: std::cell::Cell<Admission>,
    /// Directives read ahead of their turn (while looking for an
    /// admission), handed out by [`StageLink::poll`] in order.
    ahead: std::cell::Cell<([u32; AHEAD], usize)>,
}

/// Most directives read ahead of their turn; a run sends a handful at a time.
const AHEAD: usize = 16;

/// The processes a stage takes samples from: the supervisor (its parent,
/// or, for a stage started by hand, the first process that commands it)
/// and the plant, vision and controller the supervisor admitted
/// (`CMD_ADMIT_*`). A sample from any other process is foreign: ignored
/// and counted. Over a copying transport no sender is known and every
/// sample is taken.
#[derive(Debug, Clone, Copy, Default)]
pub struct Admission {
    /// The supervisor's pid, once known.
    pub supervisor: Option<u32>,
    /// The admitted plant, vision and controller (0: none yet).
    pub stages: [u32; 3],
    /// Foreign samples ignored.
    pub foreign: u64,
}

/// Index of a `ROLE_*` among the stages: plant 0, vision 1, controller 2.
fn role_index(role: u32) -> usize {
    match role {
        vservo_shm_types::ROLE_PLANT => 0,
        vservo_shm_types::ROLE_VISION => 1,
        _ => 2,
    }
}

/// What a stage should do after looking at its commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Directive {
    /// Carry on.
    Continue,
    /// Engage the safe hold (plant) and carry on.
    Hold,
    /// Release the safe hold (plant).
    Release,
    /// Publish the current step again (plant).
    Resync,
    /// Leave cleanly.
    Stop,
}

impl StageLink {
    /// Opens the stage's supervisor ports and arranges to die with the parent.
    pub fn open(
        node: &IpcNode,
        names: &vservo_shm_types::ServiceNames,
        role: u32,
        parent: Option<u32>,
    ) -> Result<Self> {
        install_signal_handlers();
        if !die_with_parent(parent) {
            return Err(anyhow!("the supervisor (pid {parent:?}) is already gone"));
        }
        Ok(Self {
            hello: Outbox::open(node, &names.hello)?,
            commands: Inbox::open(node, &names.command, Depth::Stage)?,
            role,
            parent,
            last_parent_check: std::cell::Cell::new(0),
            last_beat: std::cell::Cell::new(0),
            published: std::cell::Cell::new([0; 4]),
            scenario: std::cell::Cell::new(0),
            _presence: crate::remote::announce(node, &names.presence, role_index(role))?,
            admission: std::cell::Cell::new(Admission {
                supervisor: parent,
                ..Admission::default()
            }),
            ahead: std::cell::Cell::new(([0; AHEAD], 0)),
        })
    }

    /// Whether a sample from `pid` may be taken as `role`'s (`ROLE_*`);
    /// a foreign one is counted. An admission still unread among the
    /// commands is looked for first.
    pub fn admits(&self, role: u32, pid: Option<u32>) -> Result<bool> {
        let Some(pid) = pid else {
            return Ok(true);
        };
        if self.admission.get().stages[role_index(role)] != pid {
            self.read_ahead()?;
        }
        let mut a = self.admission.get();
        let ok = a.stages[role_index(role)] == pid;
        if !ok {
            a.foreign += 1;
            self.admission.set(a);
        }
        Ok(ok)
    }

    /// Whether a sample from `pid` comes from the supervisor; a foreign
    /// one is counted.
    pub fn from_supervisor(&self, pid: Option<u32>) -> bool {
        let mut a = self.admission.get();
        let ok = match (pid, a.supervisor) {
            (Some(p), Some(s)) => p == s,
            _ => true,
        };
        if !ok {
            a.foreign += 1;
            self.admission.set(a);
        }
        ok
    }

    /// The admission table and the foreign samples counted so far.
    pub fn admission(&self) -> Admission {
        self.admission.get()
    }

    /// Reads the pending commands now: admissions take effect, the rest
    /// wait for [`StageLink::poll`] in their order.
    fn read_ahead(&self) -> Result<()> {
        let (mut queue, mut n) = self.ahead.get();
        while n < AHEAD {
            let Some(d) = self.next_command()? else {
                break;
            };
            queue[n] = d;
            n += 1;
        }
        self.ahead.set((queue, n));
        Ok(())
    }

    /// The kind of the next command from the supervisor; an admission is
    /// applied and not returned, a command from another process is foreign.
    fn next_command(&self) -> Result<Option<u32>> {
        while let Some((c, from)) = self.commands.take_from()? {
            let mut a = self.admission.get();
            if let Some(p) = from {
                match a.supervisor {
                    Some(s) if s != p => {
                        a.foreign += 1;
                        self.admission.set(a);
                        continue;
                    }
                    Some(_) => {}
                    None => a.supervisor = Some(p),
                }
            }
            refused(&c)?;
            let admitted = match c.kind {
                vservo_shm_types::CMD_ADMIT_PLANT => Some(0),
                vservo_shm_types::CMD_ADMIT_VISION => Some(1),
                vservo_shm_types::CMD_ADMIT_CONTROLLER => Some(2),
                _ => None,
            };
            if let Some(i) = admitted {
                a.stages[i] = c.reason;
            }
            self.admission.set(a);
            if admitted.is_some() {
                continue;
            }
            return Ok(Some(c.kind));
        }
        Ok(None)
    }

    /// Sends a hello in `state` (one of `HELLO_*`).
    pub fn hello(&self, state: u32, step: u64, deadline_misses: u64) -> Result<()> {
        self.hello.send(&vservo_shm_types::Hello {
            role: self.role,
            pid: std::process::id(),
            protocol: vservo_shm_types::PROTOCOL_VERSION,
            state,
            step,
            t_ns: vservo_shm_types::monotonic_ns(),
            deadline_misses,
            cpu_ns: cpu_time_ns(),
            published: self.published.get(),
            layout: vservo_shm_types::layout_fingerprints(),
            scenario: self.scenario.get(),
        })
    }

    /// The fingerprint of the scenario the stage runs, sent with every
    /// later hello (the supervisor refuses another scenario than the run's).
    pub fn set_scenario(&self, fingerprint: u64) {
        self.scenario.set(fingerprint);
    }

    /// The stage's published counts, sent with every later hello.
    pub fn set_published(&self, counts: [u64; 4]) {
        self.published.set(counts);
    }

    /// Sends an alive hello for `step` if the last one is older than 50 ms:
    /// the liveness signal every stage gives, at a rate that costs nothing.
    pub fn beat(&self, step: u64, deadline_misses: u64) -> Result<()> {
        let now = vservo_shm_types::monotonic_ns();
        if now.saturating_sub(self.last_beat.get()) < 50_000_000 {
            return Ok(());
        }
        self.last_beat.set(now);
        self.hello(vservo_shm_types::HELLO_ALIVE, step, deadline_misses)
    }

    /// True when a termination signal arrived or the supervisor is gone.
    /// The parent's liveness (a system call) is checked at most every 5 ms:
    /// the kernel's parent-death signal is the fast path.
    pub fn orphaned(&self) -> bool {
        if stop_requested() {
            return true;
        }
        let now = vservo_shm_types::monotonic_ns();
        if now.saturating_sub(self.last_parent_check.get()) < 5_000_000 {
            return false;
        }
        self.last_parent_check.set(now);
        self.parent.is_some_and(|p| !process_alive(p))
    }

    /// Reads the next pending command (in order: a hold, a resync and a
    /// release sent together are each seen). Reads shared memory only — no
    /// system call — so it can run every step. A refusal of this stage is
    /// an error that says so.
    pub fn poll(&self) -> Result<Directive> {
        loop {
            let (mut queue, n) = self.ahead.get();
            let kind = if n > 0 {
                let k = queue[0];
                queue.copy_within(1..n, 0);
                self.ahead.set((queue, n - 1));
                Some(k)
            } else {
                self.next_command()?
            };
            let Some(kind) = kind else {
                return Ok(Directive::Continue);
            };
            // A start after the start (a restarted stage's) is no news.
            let d = match kind {
                vservo_shm_types::CMD_STOP => Directive::Stop,
                vservo_shm_types::CMD_HOLD => Directive::Hold,
                vservo_shm_types::CMD_RELEASE => Directive::Release,
                vservo_shm_types::CMD_RESYNC => Directive::Resync,
                _ => continue,
            };
            return Ok(d);
        }
    }

    /// Announces readiness and blocks until the supervisor says start; false
    /// when told to stop (or orphaned) instead.
    pub fn ready_and_wait_start(&self) -> Result<bool> {
        let mut last_ready = 0;
        loop {
            // Repeated every 100 ms until the start: a stage started by
            // hand before the supervisor would otherwise announce itself
            // to nobody (the hello service keeps no history).
            let now = vservo_shm_types::monotonic_ns();
            if now.saturating_sub(last_ready) >= 100_000_000 {
                self.hello(vservo_shm_types::HELLO_READY, 0, 0)?;
                last_ready = now;
            }
            if self.orphaned() {
                return Ok(false);
            }
            self.commands.wait(Duration::from_millis(20))?;
            while let Some(kind) = self.next_command()? {
                match kind {
                    vservo_shm_types::CMD_START => return Ok(true),
                    vservo_shm_types::CMD_STOP => return Ok(false),
                    _ => {}
                }
            }
        }
    }
}

/// `CMD_REFUSE` naming this process: the supervisor will not run with it.
fn refused(c: &vservo_shm_types::Command) -> Result<()> {
    if c.kind == vservo_shm_types::CMD_REFUSE && c.reason == std::process::id() {
        return Err(anyhow!(
            "refused by the supervisor: this stage runs another scenario, law or sample layout than the run's, or the run has a stage of this role already (the supervisor's message says which)"
        ));
    }
    Ok(())
}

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
            _presence: crate::remote::announce(&names.presence, role_index(role))?,
        })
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
    /// system call — so it can run every step.
    pub fn poll(&self) -> Result<Directive> {
        while let Some(c) = self.commands.take()? {
            let d = match c.kind {
                vservo_shm_types::CMD_STOP => Directive::Stop,
                vservo_shm_types::CMD_HOLD => Directive::Hold,
                vservo_shm_types::CMD_RELEASE => Directive::Release,
                vservo_shm_types::CMD_RESYNC => Directive::Resync,
                _ => continue,
            };
            return Ok(d);
        }
        Ok(Directive::Continue)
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
            while let Some(c) = self.commands.take()? {
                match c.kind {
                    vservo_shm_types::CMD_START => return Ok(true),
                    vservo_shm_types::CMD_STOP => return Ok(false),
                    _ => {}
                }
            }
        }
    }
}

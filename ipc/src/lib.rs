//! The thin transport layer under every vservo process: iceoryx2
//! publish-subscribe services each paired with an event service of the same
//! name (a subscriber has no file descriptor to wait on), or the Unix-socket
//! baseline ([`transport`]); the ports ([`port`]); a stage's link to the
//! supervisor ([`link`]); and the OS calls of a real-time-style process
//! ([`os`]).
//!
//! Every process opens its services through [`Outbox`] and [`Inbox`], so the
//! service settings — which iceoryx2 checks on open — are the same everywhere.

pub mod access;
pub mod copied;
pub mod frame;
pub mod link;
pub mod links;
pub mod loans;
pub mod os;
pub mod port;
pub mod remote;
pub mod transport;
mod uds;
#[cfg(feature = "zenoh")]
pub mod zenoh;
#[cfg(feature = "zenoh")]
pub mod zenoh_acl;

use anyhow::{Result, anyhow};
use iceoryx2::prelude::*;

pub use frame::{FrameInbox, FrameLoan, FrameOutbox, FrameReady};
pub use iceoryx2::prelude::ZeroCopySend;
pub use link::{Directive, StageLink};
pub use links::{TlsFiles, ZenohLinks};
pub use os::*;
pub use port::{Inbox, Loaned, Outbox, Ready, Received};
pub use remote::{close_zenoh, configure_zenoh, open_zenoh, zenoh_refusals, zenoh_security};
pub use transport::{
    Transport, ZENOH_BUILD, ZENOH_LEASE_MS, connect_endpoint_for, free_loopback_endpoint,
    free_loopback_quic_endpoint,
};

/// The iceoryx2 service flavour every vservo port uses.
pub type Svc = ipc::Service;

/// What a process's ports are opened on: its iceoryx2 node and the
/// transport its ports use, chosen together when the process starts (the
/// launcher passes its choice to each stage as `--transport`), so that no
/// process-wide setting decides what a port opens.
pub struct IpcNode {
    node: Node<Svc>,
    transport: Transport,
}

impl IpcNode {
    /// The iceoryx2 node.
    pub fn iceoryx2(&self) -> &Node<Svc> {
        &self.node
    }

    /// The transport of the ports opened on it.
    pub fn transport(&self) -> Transport {
        self.transport
    }
}

impl std::fmt::Debug for IpcNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IpcNode")
            .field("name", &self.node.name().as_str())
            .field("transport", &self.transport.name())
            .finish()
    }
}

/// Most subscribers a service of fixed-size samples accepts, and most
/// listeners of every event service: the stages and the supervisor take at
/// most 6 of them (a restarted stage's included), so at least 6 are left
/// for readers beside the loop (docs/wire.md has the count per service).
/// A slot costs a service's publisher room for `max_buffer` samples, which
/// is little for these samples.
pub(crate) const MAX_SUBSCRIBERS: usize = 12;
/// Most subscribers of a frame service: vision and a restarted vision, or
/// the supervisor, and 4 readers. A slot costs its publisher room for
/// `FRAME_DEPTH + 2` frames (1.8 MB at 640 × 480; 10.4 MB when lossless).
pub(crate) const FRAME_MAX_SUBSCRIBERS: usize = 6;
/// Most publishers of the service `name`: only those the loop needs, so
/// that no other process finds a free one while the loop runs. The
/// supervisor's `command` and `status` one (the supervisor is never
/// restarted, and a new run cleans a dead one's ports before it opens its
/// own); `hello` six (three stages, a restarted one, and two refused stages
/// saying so); every other service two (its stage, and a restarted one,
/// which opens its publisher before the dead one's is cleaned).
pub(crate) fn max_publishers(name: &str) -> usize {
    if name.ends_with("/supervisor/command") || name.ends_with("/supervisor/status") {
        1
    } else if name.ends_with("/hello") {
        6
    } else {
        2
    }
}
/// Most nodes per service: the loop's at most 7 (four processes and three
/// restarted ones) and the readers'.
pub(crate) const MAX_NODES: usize = 16;

/// Queue depth a subscriber asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Depth {
    /// A stage's input: a handful of samples in flight.
    Stage,
    /// The supervisor: deep enough to ride out a scheduling hiccup at full
    /// lockstep speed without losing a step.
    Supervisor,
    /// A service that loses nothing (the frames kept for the recording):
    /// no overflow, and its publisher waits for room (see
    /// [`Outbox::open_lossless`]).
    Lossless,
}

/// Queue depth of the camera frame services (frames are large; a stage
/// has at most one in flight).
pub(crate) const FRAME_DEPTH: usize = 4;

/// Queue depth of a [`Depth::Lossless`] service.
pub(crate) const LOSSLESS_DEPTH: usize = 32;

/// Per-service queue limits: small samples queue deep, frames shallow.
pub(crate) fn max_buffer<T>() -> usize {
    if std::mem::size_of::<T>() > 64 * 1024 {
        4
    } else {
        1024
    }
}

pub(crate) fn depth<T>(d: Depth) -> usize {
    match d {
        Depth::Lossless => LOSSLESS_DEPTH,
        Depth::Stage => max_buffer::<T>().min(16),
        Depth::Supervisor => max_buffer::<T>(),
    }
}

/// Creates a node named `name` whose ports use `transport`, with
/// iceoryx2's own signal handling off: vservo installs its own handlers
/// ([`install_signal_handlers`]).
pub fn node(name: &str, transport: Transport) -> Result<IpcNode> {
    // iceoryx2 warns on stderr that no config file exists; its defaults are what we want.
    set_log_level(LogLevel::Error);
    let name: NodeName = name
        .try_into()
        .map_err(|e| anyhow!("node name {name}: {e:?}"))?;
    let config = access::config()?;
    if access::shared_group().is_none() {
        for seg in access::check_segments()? {
            eprintln!(
                "vservo: warning: removed {seg}: another account's segment under this account's prefix"
            );
        }
    }
    let node = NodeBuilder::new()
        .config(config)
        .name(&name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| anyhow!("creating iceoryx2 node: {e:?}"))?;
    Ok(IpcNode { node, transport })
}

/// Removes the resources of dead nodes (crashed runs); returns how many.
pub fn cleanup_dead_nodes(node: &IpcNode) -> u64 {
    cleanup_dead_nodes_counted(node).0
}

/// Removes the resources of dead nodes: (removed, that could not be
/// removed). Removed is counted as the dead nodes that are gone afterwards:
/// creating `node` may already have cleaned some, which the cleanup's own
/// count misses.
pub fn cleanup_dead_nodes_counted(node: &IpcNode) -> (u64, u64) {
    let before = count_nodes().map_or(0, |(_, dead)| dead);
    let state = node.node.try_cleanup_dead_nodes();
    let after = count_nodes().map_or(before, |(_, dead)| dead);
    (
        state.cleanups.max(before.saturating_sub(after)),
        state.failed_cleanups,
    )
}

/// Removes the (now empty) socket folders of an instance's services.
pub fn remove_uds_folders(instance: &str) {
    uds::remove_folders(&format!("vservo/{instance}/"));
}

/// Counts the iceoryx2 nodes on this machine: (alive, dead).
pub fn count_nodes() -> Result<(u64, u64)> {
    set_log_level(LogLevel::Error);
    let (mut alive, mut dead) = (0, 0);
    Node::<Svc>::list(access::config()?, |state| {
        match state {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(_) => dead += 1,
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow!("listing iceoryx2 nodes: {e:?}"))?;
    Ok((alive, dead))
}

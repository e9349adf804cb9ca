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
mod node;
pub mod os;
pub mod port;
pub mod remote;
pub mod transport;
mod uds;
#[cfg(feature = "zenoh")]
pub mod zenoh;
#[cfg(feature = "zenoh")]
pub mod zenoh_acl;

use iceoryx2::prelude::*;

pub use frame::{FrameInbox, FrameLoan, FrameOutbox, FrameReady};
pub use iceoryx2::prelude::ZeroCopySend;
pub use link::{Directive, StageLink};
pub use links::{TlsFiles, ZenohLinks};
pub use node::{
    IpcNode, check_zenoh, cleanup_dead_nodes, cleanup_dead_nodes_counted, count_nodes, node,
    zenoh_node,
};
pub use os::*;
pub use port::{Inbox, Loaned, Outbox, Ready, Received};
pub use remote::{zenoh_refusals, zenoh_security};
pub use transport::{
    Transport, ZENOH_BUILD, ZENOH_LEASE_MS, connect_endpoint_for, free_loopback_endpoint,
    free_loopback_quic_endpoint,
};

/// The iceoryx2 service flavour every vservo port uses.
pub type Svc = ipc::Service;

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

/// Removes the (now empty) socket folders of an instance's services.
pub fn remove_uds_folders(instance: &str) {
    uds::remove_folders(&format!("vservo/{instance}/"));
}

//! A process's node ([`IpcNode`]): the iceoryx2 node its ports open on,
//! the transport they use and, over Zenoh, the session, all chosen when the
//! process starts.

use anyhow::{Result, anyhow};
use iceoryx2::prelude::*;

use crate::links::ZenohLinks;
use crate::transport::Transport;
use crate::{Svc, access};

#[cfg(not(feature = "zenoh"))]
use crate::transport::ZENOH_BUILD;

/// What a process's ports are opened on: its iceoryx2 node and the
/// transport its ports use, chosen together when the process starts (the
/// launcher passes its choice to each stage as `--transport`), so that no
/// process-wide setting decides what a port opens.
pub struct IpcNode {
    node: Node<Svc>,
    transport: Transport,
    /// The Zenoh session, on the Zenoh transport.
    #[cfg(feature = "zenoh")]
    zenoh: Option<crate::zenoh::Context>,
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

    /// Its Zenoh session; an error on another transport.
    #[cfg(feature = "zenoh")]
    pub(crate) fn zenoh(&self) -> Result<&crate::zenoh::Context> {
        self.zenoh
            .as_ref()
            .ok_or_else(|| anyhow!("the node {:?} has no Zenoh session", self.node.name()))
    }

    /// Whether its Zenoh links are TLS (false on another transport).
    pub fn zenoh_tls(&self) -> bool {
        #[cfg(feature = "zenoh")]
        return self.zenoh.as_ref().is_some_and(crate::zenoh::Context::tls);
        #[cfg(not(feature = "zenoh"))]
        false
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

/// Creates a node named `name` whose ports use `transport` (iceoryx2 or
/// the Unix sockets; a Zenoh node is made by [`zenoh_node`], which needs its
/// links), with iceoryx2's own signal handling off: vservo installs its own
/// handlers ([`install_signal_handlers`]).
pub fn node(name: &str, transport: Transport) -> Result<IpcNode> {
    if transport == Transport::Zenoh {
        return Err(anyhow!(
            "a Zenoh node needs its endpoints: --zenoh-connect or --zenoh-listen"
        ));
    }
    iceoryx2_node(name, transport)
}

/// Creates a node named `name` whose ports use Zenoh over `links`, its
/// session opened now (a router listens from here on); an error in a build
/// without the cargo feature `zenoh`.
pub fn zenoh_node(name: &str, links: &ZenohLinks) -> Result<IpcNode> {
    check_zenoh(links)?;
    #[allow(unused_mut)]
    let mut node = iceoryx2_node(name, Transport::Zenoh)?;
    #[cfg(feature = "zenoh")]
    {
        node.zenoh = Some(crate::zenoh::Context::open(links)?);
    }
    Ok(node)
}

fn iceoryx2_node(name: &str, transport: Transport) -> Result<IpcNode> {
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
    Ok(IpcNode {
        node,
        transport,
        #[cfg(feature = "zenoh")]
        zenoh: None,
    })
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

/// Checks the endpoints and the TLS files of a Zenoh session (a `router`
/// listens and forwards between the stages; otherwise a client, or a peer
/// when it listens) by building its configuration, so that a bad
/// certificate is named before anything starts. An error in a build
/// without the cargo feature `zenoh`.
pub fn check_zenoh(links: &crate::links::ZenohLinks) -> anyhow::Result<()> {
    if links.listen.is_empty() && links.connect.is_empty() {
        anyhow::bail!("the Zenoh transport needs an endpoint: --zenoh-connect or --zenoh-listen");
    }
    #[cfg(feature = "zenoh")]
    {
        crate::zenoh::config(links).map(|_| ())
    }
    #[cfg(not(feature = "zenoh"))]
    {
        anyhow::bail!("this vservo was built without Zenoh: {ZENOH_BUILD}")
    }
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

//! Which transport a node's ports use: iceoryx2 shared memory, the
//! Unix-socket baseline, or Zenoh (cargo feature `zenoh`). Each
//! [`crate::IpcNode`] carries its own (the launcher passes its choice to
//! each stage as `--transport`).

/// Which transport the ports of this process use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 shared memory, zero-copy (the default).
    Iceoryx2,
    /// Unix-domain stream sockets, every sample copied whole (the baseline).
    Uds,
    /// Zenoh: every sample copied whole over TCP (or Zenoh's shared memory
    /// on one host), so stages can run on other hosts. Needs the cargo
    /// feature `zenoh`.
    Zenoh,
}

impl Transport {
    /// Parses a command-line name.
    pub fn parse(s: &str) -> Option<Transport> {
        match s {
            "iceoryx2" => Some(Transport::Iceoryx2),
            "uds" => Some(Transport::Uds),
            "zenoh" => Some(Transport::Zenoh),
            _ => None,
        }
    }

    /// Command-line and report name.
    pub fn name(self) -> &'static str {
        match self {
            Transport::Iceoryx2 => "iceoryx2",
            Transport::Uds => "uds",
            Transport::Zenoh => "zenoh",
        }
    }

    /// Whether this build has the transport (Zenoh needs the cargo feature
    /// `zenoh`).
    pub fn available(self) -> bool {
        self != Transport::Zenoh || cfg!(feature = "zenoh")
    }

    /// Whether every sample is copied whole through [`crate::copied`]
    /// (all but iceoryx2).
    pub(crate) fn copies(self) -> bool {
        self != Transport::Iceoryx2
    }

    /// Whether samples are copied and notifications carry nothing of their
    /// own (Zenoh: a reader is woken by data only).
    pub fn wakes_by_data_only(self) -> bool {
        self == Transport::Zenoh
    }
}

/// How long a Zenoh link may stay silent before it is declared lost (ms):
/// its keep-alives go out four times as often, and Zenoh's threads share
/// two CPUs with four processes here, so a shorter lease could close a
/// healthy link on a loaded host.
pub const ZENOH_LEASE_MS: u64 = 1000;

/// The build command that gives a binary with the Zenoh transport.
pub const ZENOH_BUILD: &str = "cargo build --release --features zenoh";

/// A free TCP port on loopback as a Zenoh endpoint (`tcp/127.0.0.1:P`):
/// the kernel picks it, and it is free again when this returns.
pub fn free_loopback_endpoint() -> anyhow::Result<String> {
    let l = std::net::TcpListener::bind("127.0.0.1:0")?;
    Ok(format!("tcp/127.0.0.1:{}", l.local_addr()?.port()))
}

/// A free UDP port on loopback as a Zenoh QUIC endpoint
/// (`quic/127.0.0.1:P`), the links of a run with mutual TLS.
pub fn free_loopback_quic_endpoint() -> anyhow::Result<String> {
    let s = std::net::UdpSocket::bind("127.0.0.1:0")?;
    Ok(format!("quic/127.0.0.1:{}", s.local_addr()?.port()))
}

/// The endpoint a stage on this host connects to for a router listening
/// on `listen`: an unspecified address (`0.0.0.0`, `[::]`) becomes
/// loopback.
pub fn connect_endpoint_for(listen: &str) -> String {
    listen
        .replace("/0.0.0.0:", "/127.0.0.1:")
        .replace("/[::]:", "/[::1]:")
}

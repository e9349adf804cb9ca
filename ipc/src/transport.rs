//! Which transport this process's ports use: iceoryx2 shared memory or the
//! Unix-socket baseline. Chosen once per process, before its ports open
//! (the launcher passes its choice to each stage as `--transport`).

use std::sync::atomic::{AtomicU8, Ordering};

/// Which transport the ports of this process use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 shared memory, zero-copy (the default).
    Iceoryx2,
    /// Unix-domain stream sockets, every sample copied whole (the baseline).
    Uds,
}

impl Transport {
    /// Parses a command-line name.
    pub fn parse(s: &str) -> Option<Transport> {
        match s {
            "iceoryx2" => Some(Transport::Iceoryx2),
            "uds" => Some(Transport::Uds),
            _ => None,
        }
    }

    /// Command-line and report name.
    pub fn name(self) -> &'static str {
        match self {
            Transport::Iceoryx2 => "iceoryx2",
            Transport::Uds => "uds",
        }
    }
}

/// The transport of this process (iceoryx2 unless [`set_transport`] chose
/// another).
pub fn transport() -> Transport {
    match TRANSPORT.load(Ordering::Relaxed) {
        2 => Transport::Uds,
        _ => Transport::Iceoryx2,
    }
}

static TRANSPORT: AtomicU8 = AtomicU8::new(1);

/// Selects the transport for ports opened from now on in this process.
pub fn set_transport(t: Transport) {
    TRANSPORT.store(
        match t {
            Transport::Iceoryx2 => 1,
            Transport::Uds => 2,
        },
        Ordering::Relaxed,
    );
}

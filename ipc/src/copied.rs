//! The transports that copy every sample whole — the Unix-socket baseline
//! ([`crate::uds`]) and Zenoh (`crate::zenoh`, cargo feature `zenoh`) —
//! behind one pair of traits, so [`crate::Outbox`], [`crate::Inbox`] and
//! the frame ports treat them alike. iceoryx2, the zero-copy transport, is
//! the other side of those ports.

use std::time::Duration;

use anyhow::Result;

/// The publishing side of a copying transport.
pub trait CopyOut {
    /// Sends one sample made of `parts` (a frame's header, then its pixels)
    /// to every subscriber.
    fn send_parts(&mut self, parts: &[&[u8]]) -> Result<()>;
}

/// The subscribing side of a copying transport: samples of one fixed size,
/// the last one taken kept 8-byte aligned for borrowing.
pub trait CopyIn {
    /// True when a whole sample is waiting.
    fn has_sample(&mut self) -> bool;
    /// Moves the oldest waiting sample into the current buffer.
    fn take_into_current(&mut self) -> bool;
    /// The bytes of the sample last taken, 8-byte aligned.
    fn current_bytes(&self) -> &[u8];
    /// Blocks until a sample may be waiting, or `timeout`.
    fn wait(&mut self, timeout: Duration) -> Result<bool>;
}

/// The last sample taken, as the plain-data type the inbox was opened for
/// (a size or alignment that does not fit panics).
pub(crate) fn current<T: bytemuck::Pod>(c: &dyn CopyIn) -> &T {
    bytemuck::from_bytes(c.current_bytes())
}

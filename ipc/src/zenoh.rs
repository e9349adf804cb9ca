//! The Zenoh transport (cargo feature `zenoh`): the same services and the
//! same fixed-size samples as iceoryx2, each sample's bytes put whole on the
//! service's key expression. One Zenoh session per node
//! ([`crate::IpcNode`]), closed with it: the supervisor's is a router that listens on explicit endpoints, a stage's a client that
//! connects to them. Scouting (multicast and gossip) is off, so nothing is
//! found but what was named. Between processes of one host, Zenoh moves
//! messages of 3 KiB and more (the camera frames) through its shared memory.
//!
//! A subscriber's callback copies each sample into a slot of a ring
//! allocated when the inbox opens and wakes the reader through an eventfd,
//! so the stage waits as it does on the other transports (`ppoll` on a
//! descriptor, with a timeout), and takes a sample without allocating. A
//! put does allocate: the sample's bytes are copied into a buffer Zenoh
//! owns, and Zenoh's send path allocates too. That is the price of this
//! transport, not of iceoryx2's, whose 1 kHz path stays allocation-free. The
//! ring's lock is held for a slot swap; the callback and the reader meet on
//! it only when a sample arrives as the previous one is taken.

use std::os::fd::AsFd;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use anyhow::{Result, anyhow};
use nix::errno::Errno;
use nix::poll::{PollFd, PollFlags, ppoll};
use nix::sys::eventfd::{EfdFlags, EventFd};
use nix::sys::time::TimeSpec;
use zenoh::Wait;

use crate::copied::{CopyIn, CopyOut};

use crate::links::ZenohLinks;

/// A node's Zenoh session and what its ports need to know of its links.
/// The session closes when the node is dropped: its links end then rather
/// than at its peers' lease.
pub(crate) struct Context {
    session: zenoh::Session,
    router: bool,
    tls: bool,
}

impl Context {
    /// Opens the session of `links` (the supervisor's router listens from
    /// now on, before its stages start).
    pub(crate) fn open(links: &ZenohLinks) -> Result<Self> {
        let session = zenoh::open(config(links)?)
            .wait()
            .map_err(|e| anyhow!("opening the Zenoh session ({links:?}): {e}"))?;
        Ok(Self {
            session,
            router: links.router,
            tls: links.tls.is_some(),
        })
    }

    /// The session.
    pub(crate) fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// Whether its links are TLS.
    pub(crate) fn tls(&self) -> bool {
        self.tls
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        let _ = self.session.close().wait();
    }
}

fn json_list(v: &[String]) -> String {
    let items: Vec<String> = v.iter().map(|e| format!("{e:?}")).collect();
    format!("[{}]", items.join(","))
}

/// The Zenoh configuration of `s`: no scouting, explicit endpoints only.
pub fn config(s: &ZenohLinks) -> Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let mode = match (s.router, s.listen.is_empty()) {
        (true, _) => "\"router\"",
        // A stage that listens (a router connects to it) is a peer.
        (false, false) => "\"peer\"",
        (false, true) => "\"client\"",
    };
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| anyhow!("zenoh configuration {k} = {v}: {e}"))
    };
    set(&mut c, "mode", mode)?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    set(&mut c, "listen/endpoints", &json_list(&s.listen))?;
    set(&mut c, "connect/endpoints", &json_list(&s.connect))?;
    // A client started before its router keeps trying for a while.
    set(
        &mut c,
        "connect/timeout_ms",
        "{ router: -1, peer: 30000, client: 30000 }",
    )?;
    set(
        &mut c,
        "connect/retry",
        "{ period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2 }",
    )?;
    set(
        &mut c,
        "transport/link/tx/lease",
        &crate::ZENOH_LEASE_MS.to_string(),
    )?;
    set(&mut c, "transport/link/tx/keep_alive", "4")?;
    if let Some(t) = &s.tls {
        for (k, v) in crate::zenoh_acl::tls_json(t) {
            set(&mut c, k, &v)?;
        }
        if s.router {
            let inst = s
                .instance
                .as_deref()
                .ok_or_else(|| anyhow!("a TLS router needs its run's instance"))?;
            let cn = crate::zenoh_acl::common_name(&t.cert)?;
            set(
                &mut c,
                "access_control",
                &crate::zenoh_acl::acl_json(inst, &cn),
            )?;
        }
    }
    // Shared memory set up when the session opens, not on the first
    // frame: that first use took most of a second on a loaded host, inside
    // the loop.
    set(&mut c, "transport/shared_memory/mode", "\"init\"")?;

    Ok(c)
}

/// The publishing side of a service.
pub(crate) struct ZenohOut {
    publisher: zenoh::pubsub::Publisher<'static>,
    /// Whether it still has to make sure its session knows a subscriber
    /// before its first put (a stage's client session; the router knows
    /// them all itself).
    unmatched: bool,
}

/// How long a stage's first put on a service waits for its session to
/// learn of a subscriber.
const MATCH_WAIT: Duration = Duration::from_secs(2);

impl ZenohOut {
    /// Declares the publisher of service `name`. Its messages block rather
    /// than drop when a link's queue is full: Zenoh drops a large message
    /// whose fragments do not all find room at once (a camera frame on a
    /// fresh link), and in lockstep one lost sample stops the loop. A slow
    /// reader loses its oldest samples in its own ring instead, as on
    /// iceoryx2; a link blocked for 5 s is closed, and so lost. `lossless`
    /// is the reader's business ([`ZenohIn`]).
    pub(crate) fn open(zenoh: &Context, name: &str, lossless: bool) -> Result<Self> {
        let _ = lossless;
        let publisher = zenoh
            .session()
            .declare_publisher(name.to_string())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(|e| anyhow!("Zenoh publisher on {name}: {e}"))?;
        Ok(Self {
            publisher,
            unmatched: !zenoh.router,
        })
    }

    /// Before a stage's first put: a client session learns of the
    /// subscribers through its router, and a put made before that is routed
    /// nowhere — in lockstep the loop would wait for it forever. So the
    /// first put waits, at most [`MATCH_WAIT`], until one is known.
    fn await_match(&mut self) {
        self.unmatched = false;
        let matched = || {
            self.publisher
                .matching_status()
                .wait()
                .is_ok_and(|m| m.matching())
        };
        if matched() {
            return;
        }
        let Ok(l) = self.publisher.matching_listener().wait() else {
            return;
        };
        let deadline = std::time::Instant::now() + MATCH_WAIT;
        while !matched() {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() || !matches!(l.recv_timeout(left), Ok(Some(_))) {
                return;
            }
        }
    }
}

impl CopyOut for ZenohOut {
    fn send_parts(&mut self, parts: &[&[u8]]) -> Result<()> {
        if self.unmatched {
            self.await_match();
        }
        let bytes = if let [one] = parts {
            zenoh::bytes::ZBytes::from(*one)
        } else {
            let mut v = Vec::with_capacity(parts.iter().map(|p| p.len()).sum());
            for p in parts {
                v.extend_from_slice(p);
            }
            zenoh::bytes::ZBytes::from(v)
        };
        self.publisher
            .put(bytes)
            .wait()
            .map_err(|e| anyhow!("Zenoh put on {}: {e}", self.publisher.key_expr()))
    }
}

/// The ring a subscriber's callback fills: fixed slots, allocated once.
struct Ring {
    slots: Vec<Vec<u64>>,
    head: usize,
    len: usize,
}

struct Shared {
    ring: Mutex<Ring>,
    room: Condvar,
    waiting: AtomicUsize,
    wake: EventFd,
    size: usize,
    /// A lossless inbox's callback waits this long for room.
    lossless_wait: Option<Duration>,
    /// Samples dropped: a full lossy ring's oldest, or of the wrong size.
    dropped: AtomicU64,
}

impl Shared {
    fn push(&self, sample: &zenoh::sample::Sample) {
        let payload = sample.payload();
        if payload.len() != self.size {
            // Not this service's sample (a peer of another layout).
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let mut r = self.ring.lock().unwrap_or_else(|e| e.into_inner());
        let cap = r.slots.len();
        if r.len == cap {
            if let Some(wait) = self.lossless_wait {
                r = self
                    .room
                    .wait_timeout_while(r, wait, |r| r.len == r.slots.len())
                    .unwrap_or_else(|e| e.into_inner())
                    .0;
            }
            if r.len == cap {
                r.head = (r.head + 1) % cap;
                r.len -= 1;
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
        let at = (r.head + r.len) % cap;
        let dst = bytemuck::cast_slice_mut::<u64, u8>(&mut r.slots[at]);
        let mut off = 0;
        for s in payload.slices() {
            dst[off..off + s.len()].copy_from_slice(s);
            off += s.len();
        }
        r.len += 1;
        self.waiting.store(r.len, Ordering::Release);
        drop(r);
        let _ = self.wake.write(1);
    }
}

/// The subscribing side of a service.
pub(crate) struct ZenohIn {
    shared: Arc<Shared>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    current: Vec<u64>,
    name: String,
}

impl ZenohIn {
    /// Declares a subscriber on service `name` for samples of `size` bytes,
    /// `depth` of them queued; a `lossless` inbox holds Zenoh's delivery
    /// for up to 250 ms when full (its publisher blocks in turn) instead of
    /// dropping the oldest.
    pub(crate) fn open(
        zenoh: &Context,
        name: &str,
        size: usize,
        depth: usize,
        lossless: bool,
    ) -> Result<Self> {
        let words = size.div_ceil(8);
        let shared = Arc::new(Shared {
            ring: Mutex::new(Ring {
                slots: (0..depth.max(1)).map(|_| vec![0; words]).collect(),
                head: 0,
                len: 0,
            }),
            room: Condvar::new(),
            waiting: AtomicUsize::new(0),
            wake: EventFd::from_value_and_flags(0, EfdFlags::EFD_NONBLOCK | EfdFlags::EFD_CLOEXEC)
                .map_err(|e| anyhow!("eventfd for {name}: {e}"))?,
            size,
            lossless_wait: lossless.then_some(Duration::from_millis(250)),
            dropped: AtomicU64::new(0),
        });
        let s = Arc::clone(&shared);
        let subscriber = zenoh
            .session()
            .declare_subscriber(name.to_string())
            .callback(move |sample| s.push(&sample))
            .wait()
            .map_err(|e| anyhow!("Zenoh subscriber on {name}: {e}"))?;
        Ok(Self {
            shared,
            _subscriber: subscriber,
            current: vec![0; words],
            name: name.to_string(),
        })
    }
}

impl CopyIn for ZenohIn {
    fn has_sample(&mut self) -> bool {
        self.shared.waiting.load(Ordering::Acquire) > 0
    }

    fn take_into_current(&mut self) -> bool {
        let mut r = self.shared.ring.lock().unwrap_or_else(|e| e.into_inner());
        if r.len == 0 {
            return false;
        }
        let at = r.head;
        // The slot and the current buffer trade places: no copy.
        std::mem::swap(&mut r.slots[at], &mut self.current);
        r.head = (at + 1) % r.slots.len();
        r.len -= 1;
        self.shared.waiting.store(r.len, Ordering::Release);
        drop(r);
        self.shared.room.notify_one();
        true
    }

    fn current_bytes(&self) -> &[u8] {
        &bytemuck::cast_slice::<u64, u8>(&self.current)[..self.shared.size]
    }

    fn wait(&mut self, timeout: Duration) -> Result<bool> {
        if self.has_sample() {
            return Ok(true);
        }
        let mut pfd = [PollFd::new(self.shared.wake.as_fd(), PollFlags::POLLIN)];
        match ppoll(&mut pfd, Some(TimeSpec::from_duration(timeout)), None) {
            Ok(_) | Err(Errno::EINTR) => {}
            Err(e) => return Err(anyhow!("waiting on {}: {e}", self.name)),
        }
        // Reset the counter; the ring's length is what counts.
        let _ = self.shared.wake.read();
        Ok(self.has_sample())
    }
}

//! The ports every process opens its services through: [`Outbox`] (a
//! publisher and the notifier that wakes its subscribers) and [`Inbox`] (a
//! subscriber and the listener it waits on), over iceoryx2 shared memory or
//! a transport that copies each sample ([`crate::copied`]: Unix sockets,
//! Zenoh), with the same service settings everywhere (iceoryx2 checks them
//! on open).

use std::cell::{Ref, RefCell};
use std::fmt::Debug;
use std::mem::MaybeUninit;
use std::time::Duration;

use anyhow::{Result, anyhow};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::IceoryxSend;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use nix::errno::Errno;
use nix::poll::{PollFd, PollFlags, ppoll};
use nix::sys::time::TimeSpec;

use crate::IpcNode;
use crate::copied::{self, CopyIn, CopyOut};
use crate::os::sleep_until;
use crate::{
    Depth, LOSSLESS_DEPTH, MAX_NODES, MAX_SUBSCRIBERS, Svc, depth, max_buffer, max_publishers,
};

pub(crate) fn service_name(name: &str) -> Result<ServiceName> {
    name.try_into()
        .map_err(|e| anyhow!("service name {name}: {e:?}"))
}

pub(crate) fn event_service(
    node: &Node<Svc>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(max_publishers(name) + 2)
        .max_listeners(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| anyhow!("opening event service {name}: {e:?}"))
}

fn pubsub_service<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Svc>,
    name: &str,
    lossless: bool,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_publishers(max_publishers(name))
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(if lossless {
            LOSSLESS_DEPTH
        } else {
            max_buffer::<T>()
        })
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(!lossless)
        .open_or_create()
        .map_err(|e| anyhow!("opening service {name}: {e:?}"))
}

/// Why a subscriber on `name` could not be made; when the service is full,
/// says that readers beside the loop hold its slots.
pub(crate) fn subscriber_error(
    name: &str,
    e: iceoryx2::port::subscriber::SubscriberCreateError,
) -> anyhow::Error {
    use iceoryx2::port::subscriber::SubscriberCreateError as E;
    match e {
        E::ExceedsMaxSupportedSubscribers => anyhow!(
            "subscriber on {name}: every subscriber slot of the service is taken \
             (ExceedsMaxSupportedSubscribers); readers beside the loop hold more than \
             the slots left to them (docs/wire.md, service settings)"
        ),
        e => anyhow!("subscriber on {name}: {e:?}"),
    }
}

/// Why a publisher on `name` could not be made; when the service is full,
/// says that another process holds its slots.
pub(crate) fn publisher_error(
    name: &str,
    e: iceoryx2::port::publisher::PublisherCreateError,
) -> anyhow::Error {
    use iceoryx2::port::publisher::PublisherCreateError as E;
    match e {
        E::ExceedsMaxSupportedPublishers => anyhow!(
            "publisher on {name}: the service takes at most {} publishers and another process holds them (docs/wire.md, service settings)",
            max_publishers(name)
        ),
        e => anyhow!("publisher on {name}: {e:?}"),
    }
}

/// The notifier that wakes the subscribers of service `name`.
pub(crate) fn notifier(node: &Node<Svc>, name: &str) -> Result<Notifier<Svc>> {
    event_service(node, name)?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow!("notifier on {name}: {e:?}"))
}

/// The backpressure handler of a lossless service: a send to a full queue
/// retries every 50 µs for at most `wait`, then that subscriber misses the
/// sample.
pub(crate) fn retry_for(
    wait: Duration,
) -> impl Fn(&BackpressureInfo) -> BackpressureAction + Send + 'static {
    let nap = Duration::from_micros(50);
    let tries = (wait.as_micros() / nap.as_micros()).max(1) as u64;
    move |info: &BackpressureInfo| {
        if info.retries < tries {
            std::thread::sleep(nap);
            BackpressureAction::Retry
        } else {
            BackpressureAction::DiscardData
        }
    }
}

/// Opens the publishing side of service `name` on the node's copying transport;
/// `lossless` waits for room rather than dropping.
pub(crate) fn open_copied_out(
    node: &IpcNode,
    name: &str,
    lossless: bool,
) -> Result<Box<dyn CopyOut>> {
    let _ = lossless;
    match node.transport() {
        #[cfg(feature = "zenoh")]
        crate::transport::Transport::Zenoh => Ok(Box::new(crate::zenoh::ZenohOut::open(
            node.zenoh()?,
            name,
            lossless,
        )?)),
        _ => Ok(Box::new(crate::uds::UdsOut::open(name)?)),
    }
}

/// Opens the subscribing side of service `name` on the node's copying
/// transport for samples of `size` bytes, queueing up to `depth` of them.
pub(crate) fn open_copied_in(
    node: &IpcNode,
    name: &str,
    size: usize,
    depth: usize,
    lossless: bool,
) -> Result<Box<dyn CopyIn>> {
    let _ = (depth, lossless);
    match node.transport() {
        #[cfg(feature = "zenoh")]
        crate::transport::Transport::Zenoh => Ok(Box::new(crate::zenoh::ZenohIn::open(
            node.zenoh()?,
            name,
            size,
            depth,
            lossless,
        )?)),
        _ => Ok(Box::new(crate::uds::UdsIn::open(name, size)?)),
    }
}

/// A publisher plus the notifier that wakes its subscribers (or, with a
/// copying transport, its publishing side).
pub struct Outbox<T: Debug + ZeroCopySend + 'static> {
    inner: OutImpl<T>,
    name: String,
    sent: std::cell::Cell<u64>,
}

// The iceoryx2 ports are large; an outbox exists a handful of times per process.
#[allow(clippy::large_enum_variant)]
enum OutImpl<T: Debug + ZeroCopySend + 'static> {
    Shm {
        publisher: Publisher<Svc, T, ()>,
        notifier: Notifier<Svc>,
    },
    Copied {
        out: RefCell<Box<dyn CopyOut>>,
        spare: RefCell<Option<Box<MaybeUninit<T>>>>,
    },
}

impl<T: Debug + ZeroCopySend + bytemuck::Pod + 'static> Outbox<T> {
    /// Opens (or creates) the service `name` and its event.
    pub fn open(node: &IpcNode, name: &str) -> Result<Self> {
        Self::open_with(node, name, None)
    }

    /// Opens a [`Depth::Lossless`] service: when a subscriber's queue is
    /// full, a send waits for room, sleeping 50 µs at a time, for at most
    /// `wait` (then that subscriber misses the sample). Over Unix sockets a
    /// send blocks until the reader has room.
    pub fn open_lossless(node: &IpcNode, name: &str, wait: Duration) -> Result<Self> {
        Self::open_with(node, name, Some(wait))
    }

    fn open_with(ipc: &IpcNode, name: &str, lossless: Option<Duration>) -> Result<Self> {
        let node = ipc.iceoryx2();
        let inner = match ipc.transport() {
            t if t.copies() => OutImpl::Copied {
                out: RefCell::new(open_copied_out(ipc, name, lossless.is_some())?),
                spare: RefCell::new(Some(Box::new_uninit())),
            },
            _ => OutImpl::Shm {
                publisher: {
                    let service = pubsub_service::<T>(node, name, lossless.is_some())?;
                    let b = service.publisher_builder().max_loaned_samples(2);
                    match lossless {
                        Some(wait) => b
                            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                            .set_backpressure_handler(retry_for(wait)),
                        None => b,
                    }
                    .create()
                    .map_err(|e| publisher_error(name, e))?
                },
                notifier: notifier(node, name)?,
            },
        };
        Ok(Self {
            inner,
            name: name.to_string(),
            sent: std::cell::Cell::new(0),
        })
    }

    /// Samples sent so far.
    pub fn sent(&self) -> u64 {
        self.sent.get()
    }

    /// Sends a copy of `value` and wakes the subscribers.
    pub fn send(&self, value: &T) -> Result<()> {
        self.send_quiet(value)?;
        self.notify()
    }

    /// Sends a copy of `value` without a wake-up: for samples that readers
    /// pick up when another sample of the same step wakes them (PlantState k
    /// is read when Features k arrive), which saves a system call per reader.
    pub fn send_quiet(&self, value: &T) -> Result<()> {
        match &self.inner {
            OutImpl::Shm { publisher, .. } => {
                crate::loans::loaned();
                let sample = publisher
                    .loan_uninit()
                    .map_err(|e| anyhow!("loan on {}: {e:?}", self.name))?;
                sample
                    .write_payload(*value)
                    .send()
                    .map_err(|e| anyhow!("send on {}: {e:?}", self.name))?;
            }
            OutImpl::Copied { out, .. } => {
                out.borrow_mut().send_parts(&[bytemuck::bytes_of(value)])?
            }
        }
        self.sent.set(self.sent.get() + 1);
        Ok(())
    }

    /// Builds the sample in place (in shared memory, no copy), then sends
    /// it. `init` initialises the payload and returns it (see
    /// [`Loaned::init`]).
    pub fn send_in_place(
        &self,
        init: impl for<'a> FnOnce(&'a mut MaybeUninit<T>) -> &'a mut T,
    ) -> Result<()> {
        self.send_ready(self.loan()?.init(init))
    }

    /// Loans a sample to fill in place now and send later with
    /// [`Outbox::send_ready`] (the plant renders a frame before its tick).
    pub fn loan(&self) -> Result<Loaned<T>> {
        match &self.inner {
            OutImpl::Shm { publisher, .. } => {
                crate::loans::loaned();
                let sample = publisher
                    .loan_uninit()
                    .map_err(|e| anyhow!("loan on {}: {e:?}", self.name))?;
                Ok(Loaned::Shm(sample))
            }
            OutImpl::Copied { spare, .. } => Ok(Loaned::Heap(
                spare.borrow_mut().take().unwrap_or_else(Box::new_uninit),
            )),
        }
    }

    /// Sends an initialised loan and wakes the subscribers.
    pub fn send_ready(&self, r: Ready<T>) -> Result<()> {
        match (r.0, &self.inner) {
            (Loaned::Shm(sample), _) => {
                // SAFETY: a `Ready` was initialised (see `Loaned::init`).
                let sample = unsafe { sample.assume_init() };
                sample
                    .send()
                    .map_err(|e| anyhow!("send on {}: {e:?}", self.name))?;
                self.sent.set(self.sent.get() + 1);
                self.notify()
            }
            (Loaned::Heap(b), OutImpl::Copied { out, spare }) => {
                // SAFETY: as above.
                let r = out
                    .borrow_mut()
                    .send_parts(&[bytemuck::bytes_of(unsafe { b.assume_init_ref() })]);
                *spare.borrow_mut() = Some(b);
                if r.is_ok() {
                    self.sent.set(self.sent.get() + 1);
                }
                r
            }
            (Loaned::Heap(_), OutImpl::Shm { .. }) => {
                Err(anyhow!("a heap loan on an iceoryx2 outbox"))
            }
        }
    }

    /// Wakes the subscribers without sending (a copying transport's data
    /// wakes its readers by itself).
    pub fn notify(&self) -> Result<()> {
        match &self.inner {
            OutImpl::Shm { notifier, .. } => notifier
                .notify()
                .map(|_| ())
                .map_err(|e| anyhow!("notify on {}: {e:?}", self.name)),
            OutImpl::Copied { .. } => Ok(()),
        }
    }
}

/// A sample loaned from an [`Outbox`], not yet initialised; [`Loaned::init`]
/// makes it [`Ready`].
pub enum Loaned<T: Debug + ZeroCopySend + 'static> {
    /// In iceoryx2 shared memory.
    Shm(iceoryx2::sample_mut_uninit::SampleMutUninit<Svc, MaybeUninit<T>, ()>),
    /// A reused buffer of a copying transport.
    Heap(Box<MaybeUninit<T>>),
}

impl<T: Debug + ZeroCopySend + 'static> Loaned<T> {
    fn slot(&mut self) -> &mut MaybeUninit<T> {
        match self {
            Loaned::Shm(s) => s.payload_mut(),
            Loaned::Heap(b) => b,
        }
    }

    /// Initialises the payload in place: `init` gets the uninitialised
    /// payload and must return that same payload as a `&mut T`. Safe code
    /// can only obtain that reference by writing the whole value
    /// (`MaybeUninit::write`) or through an `unsafe` initialiser that
    /// vouches for every byte, so the returned [`Ready`] is initialised.
    /// Returning any other reference panics.
    pub fn init(
        mut self,
        init: impl for<'a> FnOnce(&'a mut MaybeUninit<T>) -> &'a mut T,
    ) -> Ready<T> {
        let slot = self.slot();
        let at = slot.as_ptr();
        let done: *const T = init(slot);
        assert!(
            std::ptr::eq(done, at),
            "Loaned::init: the initialiser returned another value than the payload"
        );
        Ready(self)
    }
}

/// A loaned sample whose payload is initialised, ready to send with
/// [`Outbox::send_ready`].
pub struct Ready<T: Debug + ZeroCopySend + 'static>(Loaned<T>);

impl<T: Debug + ZeroCopySend + 'static> Ready<T> {
    /// The payload.
    pub fn payload_mut(&mut self) -> &mut T {
        let slot = self.0.slot();
        // SAFETY: a `Ready` is only built by `Loaned::init`, which checked
        // that the payload was initialised.
        unsafe { slot.assume_init_mut() }
    }
}

/// A received sample: borrowed from shared memory, or a copying inbox's
/// buffer.
pub enum Received<'a, T: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend = ()> {
    /// iceoryx2.
    Shm(Sample<Svc, T, H>),
    /// A copying transport (Unix sockets, Zenoh).
    Copied(Ref<'a, Box<dyn CopyIn>>),
}

impl<T: Debug + ZeroCopySend + bytemuck::Pod + 'static> Received<'_, T> {
    /// The sample.
    pub fn payload(&self) -> &T {
        match self {
            Received::Shm(s) => s.payload(),
            Received::Copied(r) => copied::current::<T>(&***r),
        }
    }
}

impl<T: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend> Received<'_, T, H> {
    /// The pid of the process whose publisher sent the sample: iceoryx2
    /// names each publisher by an id that holds its creator's pid, and the
    /// subscriber learns it from the connection the sample came on, not
    /// from the sample. None on a copying transport, which knows no sender.
    pub fn sender_pid(&self) -> Option<u32> {
        match self {
            Received::Shm(s) => Some(pid_of_port(s.origin().value())),
            Received::Copied(_) => None,
        }
    }
}

/// The pid in an iceoryx2 port id.
pub(crate) fn pid_of_port(id: u128) -> u32 {
    iceoryx2_bb_posix::unique_system_id::UniqueSystemId::from(id)
        .pid()
        .value() as u32
}

/// An iceoryx2 subscriber and, unless polled, the listener its publisher notifies.
type ShmIn<T, H> = (Subscriber<Svc, T, H>, Option<Listener<Svc>>);

/// A subscriber plus the listener its publisher notifies (or a copying
/// transport's subscribing side). `T` is a fixed-size sample,
/// or `[u8]` with a header `H` for the camera frames (see
/// [`crate::frame`]).
pub struct Inbox<T: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend + 'static = ()>
{
    shm: Option<ShmIn<T, H>>,
    copied: Option<RefCell<Box<dyn CopyIn>>>,
    spins: std::cell::Cell<u64>,
    name: String,
}

impl<T: Debug + ZeroCopySend + bytemuck::Pod + 'static> Inbox<T> {
    /// Opens (or creates) the service `name` and a listener on its event.
    pub fn open(node: &IpcNode, name: &str, d: Depth) -> Result<Self> {
        Self::open_with(node, name, d, true)
    }

    /// Opens the service for polling only: no listener, so publishers spend
    /// no wake-up on this reader.
    pub fn open_polled(node: &IpcNode, name: &str, d: Depth) -> Result<Self> {
        Self::open_with(node, name, d, false)
    }

    fn open_with(ipc: &IpcNode, name: &str, d: Depth, listen: bool) -> Result<Self> {
        let node = ipc.iceoryx2();
        if ipc.transport().copies() {
            return Self::over_copied(
                ipc,
                name,
                std::mem::size_of::<T>(),
                depth::<T>(d),
                d == Depth::Lossless,
            );
        }
        let subscriber = pubsub_service::<T>(node, name, d == Depth::Lossless)?
            .subscriber_builder()
            .buffer_size(depth::<T>(d))
            .create()
            .map_err(|e| subscriber_error(name, e))?;
        Self::over_shm(node, name, subscriber, listen)
    }

    /// A copy of the oldest unread sample.
    pub fn take(&self) -> Result<Option<T>> {
        Ok(self.receive()?.map(|s| *s.payload()))
    }

    /// A copy of the oldest unread sample and the pid of its sender
    /// ([`Received::sender_pid`]).
    pub fn take_from(&self) -> Result<Option<(T, Option<u32>)>> {
        Ok(self.receive()?.map(|s| (*s.payload(), s.sender_pid())))
    }
}

impl<T: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend + 'static> Inbox<T, H> {
    /// An inbox on the copying `transport`, for samples of `size` bytes,
    /// `depth` of them queued.
    pub(crate) fn over_copied(
        node: &IpcNode,
        name: &str,
        size: usize,
        depth: usize,
        lossless: bool,
    ) -> Result<Self> {
        Ok(Self {
            shm: None,
            copied: Some(RefCell::new(open_copied_in(
                node, name, size, depth, lossless,
            )?)),
            spins: std::cell::Cell::new(0),
            name: name.to_string(),
        })
    }

    /// An inbox on `subscriber`, with a listener on the service's event
    /// unless `listen` is false.
    pub(crate) fn over_shm(
        node: &Node<Svc>,
        name: &str,
        subscriber: Subscriber<Svc, T, H>,
        listen: bool,
    ) -> Result<Self> {
        let listener = if listen {
            Some(
                event_service(node, name)?
                    .listener_builder()
                    .create()
                    .map_err(|e| anyhow!("listener on {name}: {e:?}"))?,
            )
        } else {
            // The event service must still exist for the publisher's notifier.
            event_service(node, name)?;
            None
        };
        Ok(Self {
            shm: Some((subscriber, listener)),
            copied: None,
            spins: std::cell::Cell::new(0),
            name: name.to_string(),
        })
    }

    fn has_samples(&self) -> bool {
        match (&self.shm, &self.copied) {
            (Some((sub, _)), _) => sub.has_samples().unwrap_or(false),
            (_, Some(u)) => u.borrow_mut().has_sample(),
            _ => false,
        }
    }

    /// Waits up to `timeout` for a notification and consumes every pending
    /// one; true when woken by a notification (samples may be waiting).
    pub fn wait(&self, timeout: Duration) -> Result<bool> {
        if let Some(u) = &self.copied {
            return u.borrow_mut().wait(timeout);
        }
        let Some((_, Some(listener))) = &self.shm else {
            return Err(anyhow!("{} is polled, not waited on", self.name));
        };
        // ppoll on the listener's socket, then a non-blocking drain: one
        // system call to sleep instead of the several that the listener's
        // own timed wait spends re-configuring its socket each time.
        // SAFETY: the descriptor stays owned by the listener, which
        // outlives this borrow of it.
        let fd = unsafe {
            std::os::fd::BorrowedFd::borrow_raw(listener.file_descriptor().native_handle())
        };
        let mut pfd = [PollFd::new(fd, PollFlags::POLLIN)];
        match ppoll(&mut pfd, Some(TimeSpec::from_duration(timeout)), None) {
            Ok(0) | Err(Errno::EINTR) => return Ok(false),
            Ok(_) => {}
            Err(e) => return Err(anyhow!("waiting on {}: {e}", self.name)),
        }
        let n = listener
            .try_wait(|_| {})
            .map_err(|e| anyhow!("draining {}: {e:?}", self.name))?;
        Ok(n > 0)
    }

    /// Polls for a sample for up to `budget` — yielding the CPU between
    /// polls, so a process woken on the same CPU runs at once — then falls
    /// back to blocking in [`Inbox::wait`] for `timeout`. True when a sample
    /// is (likely) there.
    ///
    /// In lockstep the next sample is due within microseconds, and this
    /// replaces a blocking wake-up (10–20 µs on a virtual machine) with a
    /// shared-memory read. Its CPU cost is reported per stage.
    pub fn spin_then_wait(&self, budget: Duration, timeout: Duration) -> Result<bool> {
        if !budget.is_zero() {
            let t0 = std::time::Instant::now();
            loop {
                if self.has_samples() {
                    // The notifications that arrived meanwhile are drained
                    // now and then, not on every sample: each drain costs
                    // system calls.
                    let n = self.spins.get().wrapping_add(1);
                    self.spins.set(n);
                    if n.is_multiple_of(32) {
                        self.drain_events()?;
                    }
                    return Ok(true);
                }
                if t0.elapsed() >= budget {
                    break;
                }
                std::thread::yield_now();
            }
        }
        if timeout.is_zero() {
            return Ok(false);
        }
        self.wait(timeout)
    }

    /// Realtime: the next sample is due near `expected_ns` (the previous
    /// one's time plus a period). Sleeps on the clock until `guard` before
    /// it, then polls as [`Inbox::spin_then_wait`] does for up to
    /// `2 × guard`, then blocks for `timeout`. A sample already queued is
    /// taken at once. This keeps the per-hop wake-up off the critical path
    /// for a few percent of a CPU.
    pub fn await_near(
        &self,
        expected_ns: Option<u64>,
        guard: Duration,
        timeout: Duration,
    ) -> Result<bool> {
        if self.has_samples() {
            return Ok(true);
        }
        if let Some(e) = expected_ns {
            let g = guard.as_nanos() as u64;
            let now = vservo_shm_types::monotonic_ns();
            // Only when the expected time is near: a stale estimate must not
            // put the stage to sleep for long.
            if e > now + g && e < now + 20 * g.max(50_000) {
                sleep_until(e - g);
            }
            return self.spin_then_wait(2 * guard, timeout);
        }
        self.wait(timeout)
    }

    /// Consumes pending notifications without blocking.
    pub fn drain_events(&self) -> Result<()> {
        let Some((_, Some(listener))) = &self.shm else {
            return Ok(());
        };
        listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| anyhow!("draining {}: {e:?}", self.name))
    }

    /// A copying inbox's next sample, moved into its buffer (None on
    /// iceoryx2).
    pub(crate) fn receive_copied(&self) -> Option<Option<Received<'_, T, H>>> {
        let u = self.copied.as_ref()?;
        if !u.borrow_mut().take_into_current() {
            return Some(None);
        }
        Some(Some(Received::Copied(u.borrow())))
    }

    /// The iceoryx2 subscriber (when that is the transport).
    pub(crate) fn subscriber(&self) -> &Subscriber<Svc, T, H> {
        &self.shm.as_ref().expect("one transport is open").0
    }

    /// The service's name.
    pub(crate) fn name(&self) -> &str {
        &self.name
    }
}

impl<T: Debug + ZeroCopySend + 'static, H: Debug + ZeroCopySend + 'static> Inbox<T, H> {
    /// The oldest unread sample, borrowed from shared memory (or from a
    /// copying inbox's buffer).
    pub fn receive(&self) -> Result<Option<Received<'_, T, H>>> {
        if let Some(r) = self.receive_copied() {
            return Ok(r);
        }
        self.subscriber()
            .receive()
            .map(|o| o.map(Received::Shm))
            .map_err(|e| anyhow!("receive on {}: {e:?}", self.name))
    }
}

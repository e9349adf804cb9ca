//! The thin transport layer under every vservo process: iceoryx2
//! publish-subscribe services each paired with an event service of the same
//! name (a subscriber has no file descriptor to wait on), termination
//! signals, parent-death detection and absolute-time pacing.
//!
//! Every process opens its services through [`Outbox`] and [`Inbox`], so the
//! service settings — which iceoryx2 checks on open — are the same everywhere.

mod uds;

use std::cell::{Ref, RefCell};
use std::fmt::Debug;
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::time::Duration;

use anyhow::{Result, anyhow};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;

/// The iceoryx2 service flavour every vservo port uses.
pub type Svc = ipc::Service;

/// An iceoryx2 node of that flavour: what every port is opened on.
pub type IpcNode = Node<Svc>;

pub use iceoryx2::prelude::ZeroCopySend;

/// Which transport the ports of this process use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 shared memory, zero-copy (the default).
    Iceoryx2,
    /// Unix-domain stream sockets, every sample copied whole (the baseline).
    Uds,
}

impl Transport {
    /// Command-line and report name.
    pub fn name(self) -> &'static str {
        match self {
            Transport::Iceoryx2 => "iceoryx2",
            Transport::Uds => "uds",
        }
    }
}

/// The transport of this process: `VSERVO_TRANSPORT=uds` selects the
/// Unix-socket one (the launcher sets it for its stages with `--transport`).
pub fn transport() -> Transport {
    match TRANSPORT.load(Ordering::Relaxed) {
        1 => Transport::Iceoryx2,
        2 => Transport::Uds,
        _ => {
            let t = match std::env::var("VSERVO_TRANSPORT").as_deref() {
                Ok("uds") => Transport::Uds,
                _ => Transport::Iceoryx2,
            };
            set_transport(t);
            t
        }
    }
}

static TRANSPORT: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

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

/// Most subscribers a service accepts (stages, supervisor, restarts).
const MAX_SUBSCRIBERS: usize = 6;
/// Most publishers (a restarted stage opens a new one before the dead one is cleaned).
const MAX_PUBLISHERS: usize = 4;
/// Most nodes per service.
const MAX_NODES: usize = 12;

/// Queue depth a subscriber asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Depth {
    /// A stage's input: a handful of samples in flight.
    Stage,
    /// The supervisor: deep enough to ride out a scheduling hiccup at full
    /// lockstep speed without losing a step.
    Supervisor,
}

/// Per-service queue limits: small samples queue deep, frames shallow.
fn max_buffer<T>() -> usize {
    if std::mem::size_of::<T>() > 64 * 1024 {
        4
    } else {
        1024
    }
}

fn depth<T>(d: Depth) -> usize {
    match d {
        Depth::Stage => max_buffer::<T>().min(16),
        Depth::Supervisor => max_buffer::<T>(),
    }
}

/// Creates a node named `name` with iceoryx2's own signal handling off:
/// vservo installs its own handlers ([`install_signal_handlers`]).
pub fn node(name: &str) -> Result<Node<Svc>> {
    // iceoryx2 warns on stderr that no config file exists; its defaults are what we want.
    set_log_level(LogLevel::Error);
    let name: NodeName = name
        .try_into()
        .map_err(|e| anyhow!("node name {name}: {e:?}"))?;
    NodeBuilder::new()
        .name(&name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| anyhow!("creating iceoryx2 node: {e:?}"))
}

/// Removes the resources of dead nodes (crashed runs); returns how many.
pub fn cleanup_dead_nodes(node: &Node<Svc>) -> u64 {
    node.try_cleanup_dead_nodes().cleanups
}

/// Removes the (now empty) socket folders of an instance's services.
pub fn remove_uds_folders(instance: &str) {
    uds::remove_folders(&format!("vservo/{instance}/"));
}

/// Counts the iceoryx2 nodes on this machine: (alive, dead).
pub fn count_nodes() -> Result<(u64, u64)> {
    set_log_level(LogLevel::Error);
    let (mut alive, mut dead) = (0, 0);
    Node::<Svc>::list(Config::global_config(), |state| {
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

fn service_name(name: &str) -> Result<ServiceName> {
    name.try_into()
        .map_err(|e| anyhow!("service name {name}: {e:?}"))
}

fn event_service(
    node: &Node<Svc>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(MAX_PUBLISHERS + 2)
        .max_listeners(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| anyhow!("opening event service {name}: {e:?}"))
}

fn pubsub_service<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Svc>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(max_buffer::<T>())
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| anyhow!("opening service {name}: {e:?}"))
}

/// A publisher plus the notifier that wakes its subscribers (or, with the
/// Unix-socket transport, the connections to them).
pub struct Outbox<T: Debug + ZeroCopySend + 'static> {
    inner: OutImpl<T>,
    name: String,
}

// The iceoryx2 ports are large; an outbox exists a handful of times per process.
#[allow(clippy::large_enum_variant)]
enum OutImpl<T: Debug + ZeroCopySend + 'static> {
    Shm {
        publisher: Publisher<Svc, T, ()>,
        notifier: Notifier<Svc>,
    },
    Uds {
        out: RefCell<uds::UdsOut>,
        spare: RefCell<Option<Box<MaybeUninit<T>>>>,
    },
}

impl<T: Debug + ZeroCopySend + bytemuck::Pod + 'static> Outbox<T> {
    /// Opens (or creates) the service `name` and its event.
    pub fn open(node: &Node<Svc>, name: &str) -> Result<Self> {
        let inner = match transport() {
            Transport::Uds => OutImpl::Uds {
                out: RefCell::new(uds::UdsOut::open(name)?),
                spare: RefCell::new(Some(Box::new_uninit())),
            },
            Transport::Iceoryx2 => OutImpl::Shm {
                publisher: pubsub_service::<T>(node, name)?
                    .publisher_builder()
                    .max_loaned_samples(2)
                    .create()
                    .map_err(|e| anyhow!("publisher on {name}: {e:?}"))?,
                notifier: event_service(node, name)?
                    .notifier_builder()
                    .create()
                    .map_err(|e| anyhow!("notifier on {name}: {e:?}"))?,
            },
        };
        Ok(Self {
            inner,
            name: name.to_string(),
        })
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
                let sample = publisher
                    .loan_uninit()
                    .map_err(|e| anyhow!("loan on {}: {e:?}", self.name))?;
                sample
                    .write_payload(*value)
                    .send()
                    .map_err(|e| anyhow!("send on {}: {e:?}", self.name))?;
                Ok(())
            }
            OutImpl::Uds { out, .. } => out.borrow_mut().send(value),
        }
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
                let sample = publisher
                    .loan_uninit()
                    .map_err(|e| anyhow!("loan on {}: {e:?}", self.name))?;
                Ok(Loaned::Shm(sample))
            }
            OutImpl::Uds { spare, .. } => Ok(Loaned::Heap(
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
                self.notify()
            }
            (Loaned::Heap(b), OutImpl::Uds { out, spare }) => {
                // SAFETY: as above.
                let r = out.borrow_mut().send(unsafe { b.assume_init_ref() });
                *spare.borrow_mut() = Some(b);
                r
            }
            (Loaned::Heap(_), OutImpl::Shm { .. }) => {
                Err(anyhow!("a heap loan on an iceoryx2 outbox"))
            }
        }
    }

    /// Wakes the subscribers without sending (the Unix-socket transport's
    /// data wakes its readers by itself).
    pub fn notify(&self) -> Result<()> {
        match &self.inner {
            OutImpl::Shm { notifier, .. } => notifier
                .notify()
                .map(|_| ())
                .map_err(|e| anyhow!("notify on {}: {e:?}", self.name)),
            OutImpl::Uds { .. } => Ok(()),
        }
    }
}

/// A sample loaned from an [`Outbox`], not yet initialised; [`Loaned::init`]
/// makes it [`Ready`].
pub enum Loaned<T: Debug + ZeroCopySend + 'static> {
    /// In iceoryx2 shared memory.
    Shm(iceoryx2::sample_mut_uninit::SampleMutUninit<Svc, MaybeUninit<T>, ()>),
    /// A reused buffer of the Unix-socket transport.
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

/// A received sample: borrowed from shared memory, or the Unix-socket
/// inbox's buffer.
pub enum Received<'a, T: Debug + ZeroCopySend + 'static> {
    /// iceoryx2.
    Shm(Sample<Svc, T, ()>),
    /// Unix socket.
    Uds(Ref<'a, uds::UdsIn>),
}

impl<T: Debug + ZeroCopySend + bytemuck::Pod + 'static> Received<'_, T> {
    /// The sample.
    pub fn payload(&self) -> &T {
        match self {
            Received::Shm(s) => s.payload(),
            // SAFETY: the inbox was opened for `T`.
            Received::Uds(r) => r.current::<T>(),
        }
    }
}

/// An iceoryx2 subscriber and, unless polled, the listener its publisher notifies.
type ShmIn<T> = (Subscriber<Svc, T, ()>, Option<Listener<Svc>>);

/// A subscriber plus the listener its publisher notifies (or, with the
/// Unix-socket transport, a listening socket).
pub struct Inbox<T: Debug + ZeroCopySend + 'static> {
    shm: Option<ShmIn<T>>,
    uds: Option<RefCell<uds::UdsIn>>,
    spins: std::cell::Cell<u64>,
    name: String,
}

impl<T: Debug + ZeroCopySend + bytemuck::Pod + 'static> Inbox<T> {
    /// Opens (or creates) the service `name` and a listener on its event.
    pub fn open(node: &Node<Svc>, name: &str, d: Depth) -> Result<Self> {
        Self::open_with(node, name, d, true)
    }

    /// Opens the service for polling only: no listener, so publishers spend
    /// no wake-up on this reader.
    pub fn open_polled(node: &Node<Svc>, name: &str, d: Depth) -> Result<Self> {
        Self::open_with(node, name, d, false)
    }

    fn open_with(node: &Node<Svc>, name: &str, d: Depth, listen: bool) -> Result<Self> {
        if transport() == Transport::Uds {
            return Ok(Self {
                shm: None,
                uds: Some(RefCell::new(uds::UdsIn::open(
                    name,
                    std::mem::size_of::<T>(),
                )?)),
                spins: std::cell::Cell::new(0),
                name: name.to_string(),
            });
        }
        let subscriber = pubsub_service::<T>(node, name)?
            .subscriber_builder()
            .buffer_size(depth::<T>(d))
            .create()
            .map_err(|e| anyhow!("subscriber on {name}: {e:?}"))?;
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
            uds: None,
            spins: std::cell::Cell::new(0),
            name: name.to_string(),
        })
    }

    fn has_samples(&self) -> bool {
        match (&self.shm, &self.uds) {
            (Some((sub, _)), _) => sub.has_samples().unwrap_or(false),
            (_, Some(u)) => u.borrow_mut().has_sample(),
            _ => false,
        }
    }

    /// Waits up to `timeout` for a notification and consumes every pending
    /// one; true when woken by a notification (samples may be waiting).
    pub fn wait(&self, timeout: Duration) -> Result<bool> {
        if let Some(u) = &self.uds {
            return u.borrow_mut().wait(timeout);
        }
        let Some((_, Some(listener))) = &self.shm else {
            return Err(anyhow!("{} is polled, not waited on", self.name));
        };
        // ppoll on the listener's socket, then a non-blocking drain: one
        // system call to sleep instead of the several that the listener's
        // own timed wait spends re-configuring its socket each time.
        // SAFETY: the descriptor stays owned by the listener, which outlives the call.
        let fd = unsafe { listener.file_descriptor().native_handle() };
        let mut pfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        // SAFETY: one valid pollfd and a timespec we own; no signal mask change.
        let r = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        if r < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(anyhow!("waiting on {}: {e}", self.name));
        }
        if r == 0 {
            return Ok(false);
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
                // SAFETY: sched_yield has no preconditions.
                unsafe { libc::sched_yield() };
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

    /// The oldest unread sample, borrowed from shared memory (or from the
    /// socket inbox's buffer).
    pub fn receive(&self) -> Result<Option<Received<'_, T>>> {
        if let Some(u) = &self.uds {
            if !u.borrow_mut().take_into_current() {
                return Ok(None);
            }
            return Ok(Some(Received::Uds(u.borrow())));
        }
        let (sub, _) = self.shm.as_ref().expect("one transport is open");
        sub.receive()
            .map(|o| o.map(Received::Shm))
            .map_err(|e| anyhow!("receive on {}: {e:?}", self.name))
    }

    /// A copy of the oldest unread sample.
    pub fn take(&self) -> Result<Option<T>> {
        Ok(self.receive()?.map(|s| *s.payload()))
    }
}

static STOP: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    SIGNAL.store(sig, Ordering::SeqCst);
    STOP.store(true, Ordering::SeqCst);
}

/// Installs SIGINT and SIGTERM handlers that only set a flag ([`stop_requested`]);
/// without SA_RESTART, so blocking waits return early.
pub fn install_signal_handlers() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction with a handler that only stores atomics
        // is async-signal-safe.
        unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as *const () as usize;
            libc::sigemptyset(&mut sa.sa_mask);
            sa.sa_flags = 0;
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

/// True once SIGINT or SIGTERM arrived.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// The signal that requested the stop, if any.
pub fn stop_signal() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// Asks the kernel to send SIGTERM to this process when its parent dies, and
/// checks that the parent is still `expected_parent` (it may have died before
/// the request took effect). Returns false when the parent is already gone.
pub fn die_with_parent(expected_parent: Option<u32>) -> bool {
    // SAFETY: prctl with PR_SET_PDEATHSIG and a signal number has no memory effects.
    unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong) };
    match expected_parent {
        // SAFETY: getppid has no preconditions.
        Some(p) => (unsafe { libc::getppid() }) as u32 == p,
        None => true,
    }
}

/// Whether the process `pid` still exists.
pub fn process_alive(pid: u32) -> bool {
    // SAFETY: kill with signal 0 only checks for existence.
    unsafe { libc::kill(pid as libc::pid_t, 0) == 0 }
}

/// Lowers the timer slack of this thread to `ns` (Linux defaults to 50 µs,
/// which makes every sleep wake that late); returns whether it took.
pub fn set_timer_slack(ns: u64) -> bool {
    // SAFETY: PR_SET_TIMERSLACK takes a plain integer.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong) == 0 }
}

/// Sleeps until the absolute CLOCK_MONOTONIC time `deadline_ns`
/// (`clock_nanosleep` with `TIMER_ABSTIME`, so no drift accumulates).
/// Returns early only on a signal.
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: clock_nanosleep reads the timespec we own.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR || stop_requested() {
            return;
        }
    }
}

/// Pins this process to one CPU; false when the kernel refused.
pub fn pin_to_cpu(cpu: usize) -> bool {
    if cpu >= libc::CPU_SETSIZE as usize {
        return false;
    }
    // SAFETY: a zeroed cpu_set_t with one bit set, passed by pointer with its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    }
}

/// The CPU affinity of this process, to restore after pinning.
pub struct Affinity(libc::cpu_set_t);

impl Affinity {
    /// The current affinity.
    pub fn current() -> Self {
        // SAFETY: sched_getaffinity fills the zeroed set we own.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set);
            Affinity(set)
        }
    }

    /// Restores it.
    pub fn restore(&self) {
        // SAFETY: the set came from sched_getaffinity.
        unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &self.0) };
    }
}

/// A thread's CPU scheduling policy, as the kernel reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sched {
    /// `SCHED_FIFO` (true) or one of the time-sharing policies (false).
    pub fifo: bool,
    /// The real-time priority (1–99; 0 for time sharing).
    pub priority: i32,
}

impl Sched {
    /// The policy's name as the report writes it: `fifo` or `other`.
    pub fn name(&self) -> &'static str {
        if self.fifo { "fifo" } else { "other" }
    }
}

/// Puts the calling thread under `SCHED_FIFO` at `priority` (1–99), so a
/// wake-up preempts every time-sharing task on its CPU at once instead of
/// waiting out their slice. Needs root, `CAP_SYS_NICE` or an `RLIMIT_RTPRIO`
/// of at least `priority`; the error says which was missing.
pub fn set_fifo(priority: i32) -> std::io::Result<()> {
    let p = libc::sched_param {
        sched_priority: priority,
    };
    // Nothing this thread spawns afterwards (a restarted stage, a thread)
    // inherits the real-time policy.
    let policy = libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK;
    // SAFETY: pid 0 is the calling thread; the param is a plain struct we own.
    if unsafe { libc::sched_setscheduler(0, policy, &p) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Puts the calling thread back under the default time-sharing policy.
pub fn set_time_sharing() {
    let p = libc::sched_param { sched_priority: 0 };
    // SAFETY: as in `set_fifo`; dropping to SCHED_OTHER is always allowed.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &p) };
}

/// The scheduling policy of process `pid` (its main thread; 0: the calling
/// thread), or None when it is gone.
pub fn sched_of(pid: u32) -> Option<Sched> {
    let pid = pid as libc::pid_t;
    // SAFETY: sched_getscheduler and sched_getparam only read kernel state
    // into the param we own.
    unsafe {
        let policy = libc::sched_getscheduler(pid);
        let mut p = libc::sched_param { sched_priority: 0 };
        if policy < 0 || libc::sched_getparam(pid, &mut p) != 0 {
            return None;
        }
        Some(Sched {
            fifo: policy & !libc::SCHED_RESET_ON_FORK == libc::SCHED_FIFO,
            priority: p.sched_priority,
        })
    }
}

/// Number of CPUs this process may run on.
pub fn cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Sleeps until `guard` before the absolute time `deadline_ns`, then polls
/// the clock up to it: a wake-up exactly on the tick, not one timer latency
/// (tens of µs on a virtual machine) after it.
pub fn sleep_until_precise(deadline_ns: u64, guard: Duration) {
    let g = guard.as_nanos() as u64;
    if deadline_ns > g {
        sleep_until(deadline_ns - g);
    }
    while vservo_shm_types::monotonic_ns() < deadline_ns && !stop_requested() {
        std::hint::spin_loop();
    }
}

/// CPU time (user + system) of this process so far, in nanoseconds.
pub fn cpu_time_ns() -> u64 {
    // SAFETY: getrusage writes into the struct we own.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) };
    let tv = |t: libc::timeval| t.tv_sec as u64 * 1_000_000_000 + t.tv_usec as u64 * 1000;
    tv(ru.ru_utime) + tv(ru.ru_stime)
}

/// A stage's link to the supervisor: its hello/heartbeat outbox and the
/// command inbox, plus the parent it must not outlive.
pub struct StageLink {
    hello: Outbox<vservo_shm_types::Hello>,
    commands: Inbox<vservo_shm_types::Command>,
    role: u32,
    parent: Option<u32>,
    last_parent_check: std::cell::Cell<u64>,
    last_beat: std::cell::Cell<u64>,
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
        node: &Node<Svc>,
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
        })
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
        self.hello(vservo_shm_types::HELLO_READY, 0, 0)?;
        loop {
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

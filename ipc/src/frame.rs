//! The camera frame services: a slice of `width × height` pixels behind a
//! [`FrameHeader`] (iceoryx2's user header), sized once per run from the
//! scenario's camera, so a 1920 × 1080 camera and a 640 × 480 one each use
//! the shared memory they need. Over a copying transport (Unix sockets,
//! Zenoh) a frame is its header's bytes followed by its pixels.

use std::cell::RefCell;
use std::mem::MaybeUninit;
use std::time::Duration;

use anyhow::{Result, anyhow};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use vservo_shm_types::{Frame, FrameBuf, FrameHeader, FrameMut};

use crate::IpcNode;
use crate::copied::CopyOut;
use crate::port::{Inbox, Received, notifier, open_copied_out, retry_for, service_name};
use crate::{
    Depth, FRAME_DEPTH, FRAME_MAX_SUBSCRIBERS, LOSSLESS_DEPTH, MAX_NODES, Svc, max_publishers,
};

const HEADER: usize = std::mem::size_of::<FrameHeader>();

fn frame_service(
    node: &Node<Svc>,
    name: &str,
    lossless: bool,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [u8], FrameHeader>>
{
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<[u8]>()
        .user_header::<FrameHeader>()
        .max_publishers(max_publishers(name))
        .max_subscribers(FRAME_MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(if lossless {
            LOSSLESS_DEPTH
        } else {
            FRAME_DEPTH
        })
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(!lossless)
        .open_or_create()
        .map_err(|e| anyhow!("opening service {name}: {e:?}"))
}

/// A subscriber on a frame service.
pub type FrameInbox = Inbox<[u8], FrameHeader>;

impl Inbox<[u8], FrameHeader> {
    /// Opens (or creates) the frame service `name`, whose frames have
    /// `pixels` pixels, with a listener on its event unless `listen` is
    /// false (polled only).
    pub fn open_frames(
        ipc: &IpcNode,
        name: &str,
        d: Depth,
        pixels: usize,
        listen: bool,
    ) -> Result<Self> {
        let node = ipc.iceoryx2();
        let lossless = d == Depth::Lossless;
        if ipc.transport().copies() {
            let depth = if lossless {
                LOSSLESS_DEPTH
            } else {
                FRAME_DEPTH
            };
            return Self::over_copied(ipc, name, HEADER + pixels, depth, lossless);
        }
        let subscriber = frame_service(node, name, lossless)?
            .subscriber_builder()
            .buffer_size(if lossless {
                LOSSLESS_DEPTH
            } else {
                FRAME_DEPTH
            })
            .create()
            .map_err(|e| crate::port::subscriber_error(name, e))?;
        Self::over_shm(node, name, subscriber, listen)
    }
}

impl Inbox<[u8], FrameHeader> {
    /// The oldest unread frame, where it lies in shared memory (or in the
    /// socket inbox's buffer).
    pub fn receive_frame(&self) -> Result<Option<Received<'_, [u8], FrameHeader>>> {
        if let Some(r) = self.receive_copied() {
            return Ok(r);
        }
        self.subscriber()
            .receive()
            .map(|o| o.map(Received::Shm))
            .map_err(|e| anyhow!("receive on {}: {e:?}", self.name()))
    }
}

impl Received<'_, [u8], FrameHeader> {
    /// The frame: header and pixels, where they lie.
    pub fn frame(&self) -> Frame<'_> {
        match self {
            Received::Shm(s) => Frame {
                header: s.user_header(),
                pixels: s.payload(),
            },
            Received::Copied(r) => {
                let b = r.current_bytes();
                Frame {
                    header: bytemuck::from_bytes(&b[..HEADER]),
                    pixels: &b[HEADER..],
                }
            }
        }
    }
}

/// A publisher on a frame service, and the notifier that wakes its
/// subscribers.
pub struct FrameOutbox {
    inner: FrameOut,
    name: String,
    pixels: usize,
    sent: std::cell::Cell<u64>,
}

// The iceoryx2 ports are large; a frame outbox exists once or twice per process.
#[allow(clippy::large_enum_variant)]
enum FrameOut {
    Shm {
        publisher: Publisher<Svc, [u8], FrameHeader>,
        notifier: Notifier<Svc>,
    },
    Copied {
        out: RefCell<Box<dyn CopyOut>>,
        spare: RefCell<Option<FrameBuf>>,
    },
}

impl FrameOutbox {
    /// Opens (or creates) the frame service `name` for frames of `pixels`
    /// pixels.
    pub fn open(node: &IpcNode, name: &str, pixels: usize) -> Result<Self> {
        Self::open_with(node, name, pixels, None)
    }

    /// Opens a [`Depth::Lossless`] frame service: a send to a full queue
    /// waits for room, 50 µs at a time, for at most `wait`.
    pub fn open_lossless(
        node: &IpcNode,
        name: &str,
        pixels: usize,
        wait: Duration,
    ) -> Result<Self> {
        Self::open_with(node, name, pixels, Some(wait))
    }

    fn open_with(
        ipc: &IpcNode,
        name: &str,
        pixels: usize,
        lossless: Option<Duration>,
    ) -> Result<Self> {
        let node = ipc.iceoryx2();
        let inner = match ipc.transport() {
            t if t.copies() => FrameOut::Copied {
                out: RefCell::new(open_copied_out(ipc, name, lossless.is_some())?),
                spare: RefCell::new(Some(FrameBuf::new(pixels))),
            },
            _ => {
                let service = frame_service(node, name, lossless.is_some())?;
                let b = service
                    .publisher_builder()
                    .max_loaned_samples(2)
                    .initial_max_slice_len(pixels);
                let b = match lossless {
                    Some(wait) => b
                        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                        .set_backpressure_handler(retry_for(wait)),
                    None => b,
                };
                FrameOut::Shm {
                    publisher: b
                        .create()
                        .map_err(|e| crate::port::publisher_error(name, e))?,
                    notifier: notifier(node, name)?,
                }
            }
        };
        Ok(Self {
            inner,
            name: name.to_string(),
            pixels,
            sent: std::cell::Cell::new(0),
        })
    }

    /// Frames sent so far.
    pub fn sent(&self) -> u64 {
        self.sent.get()
    }

    /// Pixels per frame.
    pub fn pixels(&self) -> usize {
        self.pixels
    }

    /// Loans a frame to fill in place now and send later with
    /// [`FrameOutbox::send_ready`].
    pub fn loan(&self) -> Result<FrameLoan> {
        match &self.inner {
            FrameOut::Shm { publisher, .. } => Ok(FrameLoan::Shm({
                crate::loans::loaned();
                publisher
                    .loan_slice_uninit(self.pixels)
                    .map_err(|e| anyhow!("loan on {}: {e:?}", self.name))?
            })),
            FrameOut::Copied { spare, .. } => Ok(FrameLoan::Heap(
                spare
                    .borrow_mut()
                    .take()
                    .unwrap_or_else(|| FrameBuf::new(self.pixels)),
            )),
        }
    }

    /// Wakes the subscribers without sending (the Unix-socket transport's
    /// data wakes its readers by itself).
    pub fn notify(&self) -> Result<()> {
        match &self.inner {
            FrameOut::Shm { notifier, .. } => notifier
                .notify()
                .map(|_| ())
                .map_err(|e| anyhow!("notify on {}: {e:?}", self.name)),
            FrameOut::Copied { .. } => Ok(()),
        }
    }

    /// Sends an initialised frame and wakes the subscribers.
    pub fn send_ready(&self, r: FrameReady) -> Result<()> {
        match (r.0, &self.inner) {
            (FrameLoan::Shm(sample), FrameOut::Shm { .. }) => {
                // SAFETY: a `FrameReady` was initialised (see `FrameLoan::init`).
                let sample = unsafe { sample.assume_init() };
                sample
                    .send()
                    .map_err(|e| anyhow!("send on {}: {e:?}", self.name))?;
                self.sent.set(self.sent.get() + 1);
                self.notify()
            }
            (FrameLoan::Heap(b), FrameOut::Copied { out, spare }) => {
                let r = out
                    .borrow_mut()
                    .send_parts(&[bytemuck::bytes_of(&b.header), &b.pixels]);
                *spare.borrow_mut() = Some(b);
                if r.is_ok() {
                    self.sent.set(self.sent.get() + 1);
                }
                r
            }
            _ => Err(anyhow!("a loan of another transport on {}", self.name)),
        }
    }
}

/// A frame loaned from a [`FrameOutbox`], its pixels not yet initialised;
/// [`FrameLoan::init`] makes it [`FrameReady`].
pub enum FrameLoan {
    /// In iceoryx2 shared memory.
    Shm(SampleMutUninit<Svc, [MaybeUninit<u8>], FrameHeader>),
    /// A reused buffer of the Unix-socket transport.
    Heap(FrameBuf),
}

impl FrameLoan {
    fn parts(&mut self) -> (&mut FrameHeader, &mut [MaybeUninit<u8>]) {
        match self {
            FrameLoan::Shm(s) => {
                let h: *mut FrameHeader = s.user_header_mut();
                // SAFETY: the header and the payload are disjoint parts of
                // the sample; both references live as long as the borrow
                // of `self`.
                (unsafe { &mut *h }, s.payload_mut())
            }
            FrameLoan::Heap(b) => {
                let px: &mut [u8] = &mut b.pixels;
                // SAFETY: viewing initialised bytes as possibly
                // uninitialised ones; the initialisers only write bytes.
                let px = unsafe { &mut *(std::ptr::from_mut(px) as *mut [MaybeUninit<u8>]) };
                (&mut b.header, px)
            }
        }
    }

    /// Initialises the frame in place: `init` writes the header and every
    /// pixel and returns the pixels as initialised bytes (that same slice;
    /// any other panics).
    pub fn init(
        mut self,
        init: impl for<'a> FnOnce(&'a mut FrameHeader, &'a mut [MaybeUninit<u8>]) -> &'a mut [u8],
    ) -> FrameReady {
        let (h, px) = self.parts();
        let (at, len) = (px.as_ptr().cast::<u8>(), px.len());
        let done = init(h, px);
        assert!(
            std::ptr::eq(done.as_ptr(), at) && done.len() == len,
            "FrameLoan::init: the initialiser returned other pixels than the frame's"
        );
        FrameReady(self)
    }
}

/// A loaned frame whose pixels are initialised, ready to send with
/// [`FrameOutbox::send_ready`].
pub struct FrameReady(FrameLoan);

impl FrameReady {
    /// The frame, for writing.
    pub fn frame_mut(&mut self) -> FrameMut<'_> {
        let (header, px) = self.0.parts();
        // SAFETY: a `FrameReady` is only built by `FrameLoan::init`, which
        // checked that every pixel was initialised.
        let pixels = unsafe { &mut *(std::ptr::from_mut(px) as *mut [u8]) };
        FrameMut { header, pixels }
    }
}

/// Copies `src` into the uninitialised `dst` (the same length) and returns
/// it initialised.
pub fn copy_pixels<'a>(dst: &'a mut [MaybeUninit<u8>], src: &[u8]) -> &'a mut [u8] {
    assert_eq!(dst.len(), src.len(), "frames of different sizes");
    // SAFETY: `dst` and `src` do not overlap (one is a fresh loan) and have
    // the same length; afterwards every byte of `dst` is initialised.
    unsafe {
        std::ptr::copy_nonoverlapping(src.as_ptr(), dst.as_mut_ptr().cast::<u8>(), src.len());
        &mut *(std::ptr::from_mut(dst) as *mut [u8])
    }
}

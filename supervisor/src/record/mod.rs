//! MCAP recording: one channel per service, JSON-schema encoded so Foxglove
//! opens it, camera frames downsampled as `foxglove.RawImage`, and the
//! channels Foxglove draws the experiment from ([`scene`]): overlays on the
//! image, both arms in 3-D, one plot row per step. The writer runs on its
//! own thread; the loop only hands it copies of the samples.

mod data;
mod draw;
mod inspect;
mod planar_scene;
pub mod scene;
mod serial_scene;
mod write;

pub use data::{Compression, Image, ImageOptions, Record};

pub use inspect::{NotMcap, inspect, stream};

/// The largest recording `replay` reads (it holds the whole file in
/// memory): 4 GiB, some hours of a recorded run at 1 kHz.
pub const MAX_RECORDING_BYTES: u64 = 4 << 30;
pub use scene::RecordContext;

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;

use anyhow::{Context, Result, anyhow};
use vservo_shm_types::Frame;

/// Records per batch handed to the writer.
const BATCH: usize = 4096;
/// Batches in flight. A batch goes to the writer at each flush (once a
/// millisecond) when one is free, and grows up to [`BATCH`] records while
/// none is: in realtime the writer may fall about four seconds behind
/// before anything is lost.
const BATCHES: usize = 8;

/// The recorder's handle, held by the supervisor loop.
pub struct Recorder {
    tx: Option<SyncSender<Vec<Record>>>,
    /// Records gathered since the last [`Recorder::flush`]; the writer is
    /// woken once per batch, not once per record.
    batch: Vec<Record>,
    /// Emptied batches coming back from the writer.
    batches_rx: Receiver<Vec<Record>>,
    pool_rx: Receiver<Vec<u8>>,
    thread: Option<JoinHandle<Result<BTreeMap<String, u64>>>>,
    /// Records dropped because the writer fell behind.
    pub dropped: u64,
    /// Image options.
    pub images: ImageOptions,
    last_image_step: Option<u64>,
    path: PathBuf,
    /// Lockstep and `sim`: a full queue waits for the writer instead of
    /// losing the record.
    lossless: bool,
}

impl Recorder {
    /// Opens `path` and starts the writer thread: the `/vservo/...` channels
    /// only, stamped with the samples' wall-clock time, records dropped when
    /// the writer falls behind.
    pub fn start(
        path: &Path,
        images: ImageOptions,
        metadata: BTreeMap<String, String>,
    ) -> Result<Self> {
        Self::start_with(path, images, metadata, None, false)
    }

    /// [`Recorder::start`] with the Foxglove channels of `ctx` (and its
    /// clock, and its live view); `lossless`: a full queue waits for the
    /// writer (lockstep and `sim`, whose pace the writer may set) instead
    /// of losing the record. An empty `path` writes no file (a live view
    /// alone).
    pub fn start_with(
        path: &Path,
        images: ImageOptions,
        metadata: BTreeMap<String, String>,
        ctx: Option<RecordContext>,
        lossless: bool,
    ) -> Result<Self> {
        let file = if path.as_os_str().is_empty() {
            None
        } else {
            Some(
                File::create(path)
                    .with_context(|| format!("creating recording {}", path.display()))?,
            )
        };
        let (tx, rx) = sync_channel::<Vec<Record>>(BATCHES);
        let (batches_tx, batches_rx) = sync_channel::<Vec<Record>>(BATCHES + 2);
        for _ in 0..BATCHES {
            let _ = batches_tx.try_send(Vec::with_capacity(BATCH));
        }
        let (pool_tx, pool_rx) = sync_channel::<Vec<u8>>(32);
        for _ in 0..16 {
            let _ = pool_tx.try_send(Vec::with_capacity(640 * 480));
        }
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || {
                write::write_loop(file, rx, batches_tx, pool_tx, metadata, ctx, images.scale)
            })?;
        Ok(Self {
            tx: Some(tx),
            batch: Vec::with_capacity(BATCH),
            batches_rx,
            pool_rx,
            thread: Some(thread),
            dropped: 0,
            images,
            last_image_step: None,
            path: path.to_path_buf(),
            lossless,
        })
    }

    /// Adds a record to the current batch (handed to the writer by
    /// [`Recorder::flush`], or when it is full).
    pub fn push(&mut self, r: Record) {
        self.batch.push(r);
        if self.batch.len() >= BATCH {
            self.flush();
        }
    }

    /// Hands the batch to the writer: lossless, waiting for room; otherwise
    /// without blocking, counting its records as dropped when the writer is
    /// behind.
    pub fn flush(&mut self) {
        if self.batch.is_empty() {
            return;
        }
        let Some(tx) = &self.tx else {
            return;
        };
        let next = if self.lossless {
            self.batches_rx.recv().ok()
        } else {
            self.batches_rx.try_recv().ok()
        };
        let Some(next) = next else {
            // The writer is behind (a loaded machine holds its thread off
            // the CPU for a while): the batch keeps growing, within the
            // room it was given, and is only lost once that is full.
            if self.batch.len() >= BATCH {
                self.dropped += self.batch.len() as u64;
                self.batch.clear();
            }
            return;
        };
        let full = std::mem::replace(&mut self.batch, next);
        let n = full.len() as u64;
        let sent = if self.lossless {
            tx.send(full).is_ok()
        } else {
            match tx.try_send(full) {
                Ok(()) => true,
                Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => false,
            }
        };
        if !sent {
            self.dropped += n;
        }
    }

    /// Downsamples `frame` into a pooled buffer and records it when its
    /// step is a multiple of `every` and not recorded yet (a plant
    /// publishes a step again after a restart). Lossless, it waits for a
    /// buffer the writer has done with (at most 2 s).
    pub fn push_frame(&mut self, frame: Frame<'_>) {
        let (pixels, frame) = (frame.pixels, frame.header);
        let every = self.images.every;
        if every == 0
            || frame.dropped != 0
            || !frame.step.is_multiple_of(every)
            || self.last_image_step.is_some_and(|l| frame.step <= l)
        {
            return;
        }
        // A frame shorter than its header says is not an image.
        if pixels.len() < frame.width as usize * frame.height as usize {
            self.dropped += 1;
            return;
        }
        self.last_image_step = Some(frame.step);
        let buf = if self.lossless {
            // The buffers may be waiting in the unsent batch: send it first.
            self.pool_rx.try_recv().ok().or_else(|| {
                self.flush();
                self.pool_rx
                    .recv_timeout(std::time::Duration::from_secs(2))
                    .ok()
            })
        } else {
            self.pool_rx.try_recv().ok()
        };
        let Some(mut buf) = buf else {
            self.dropped += 1;
            return;
        };
        // Downsampled straight out of shared memory: the frame is read once,
        // and only the small image is written and handed on.
        let (width, height) = write::downsample(
            pixels,
            frame.width,
            frame.height,
            self.images.scale,
            &mut buf,
        );
        self.push(Record::Image(Image {
            step: frame.step,
            t_pub_ns: frame.t_pub_ns,
            width,
            height,
            data: buf,
        }));
    }

    /// Flushes everything, writes the summary and index, and returns the
    /// message count per topic.
    pub fn finish(mut self) -> Result<BTreeMap<String, u64>> {
        self.flush();
        drop(self.tx.take());
        let t = self.thread.take().expect("finished once");
        t.join()
            .map_err(|_| anyhow!("the MCAP writer thread panicked"))?
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

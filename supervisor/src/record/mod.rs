//! MCAP recording: one channel per service, JSON-schema encoded so Foxglove
//! opens it, camera frames downsampled as `foxglove.RawImage`, and the
//! channels Foxglove draws the experiment from ([`scene`]): overlays on the
//! image, both arms in 3-D, one plot row per step. The writer runs on its
//! own thread; the loop only hands it copies of the samples.

mod inspect;
pub mod scene;
mod write;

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
use vservo_shm_types::{
    Command, Features, Frame, GroundTruth, Hello, PlantState, SupervisorStatus, Torque,
};

/// One thing to record.
// Records travel by value in batches that are allocated once and reused:
// boxing the larger samples would allocate on every step.
#[allow(clippy::large_enum_variant)]
pub enum Record {
    /// PlantState sample.
    State(PlantState),
    /// GroundTruth sample.
    Truth(GroundTruth),
    /// Features sample.
    Features(Features),
    /// Torque sample.
    Torque(Torque),
    /// Command sent by the supervisor.
    Command(Command, u64),
    /// Hello received from a stage.
    Hello(Hello),
    /// Monitor status.
    Status(SupervisorStatus),
    /// A downsampled frame (buffer from the pool).
    Image(Image),
    /// A supervisor event (fault, hold, stage death, …).
    Event {
        /// Monotonic time (ns).
        t_ns: u64,
        /// Short kind, e.g. `safe_hold`.
        kind: String,
        /// Free text.
        detail: String,
    },
}

impl Record {
    /// The loop step the record belongs to, when it has one.
    pub fn step(&self) -> Option<u64> {
        match self {
            Record::State(s) => Some(s.step),
            Record::Truth(g) => Some(g.step),
            Record::Features(f) => Some(f.step),
            Record::Torque(t) => Some(t.step),
            Record::Status(s) => Some(s.step),
            Record::Image(i) => Some(i.step),
            Record::Command(..) | Record::Hello(_) | Record::Event { .. } => None,
        }
    }

    /// The monotonic time the record carries (ns), when it has one.
    pub fn mono_ns(&self) -> Option<u64> {
        match self {
            Record::State(s) => Some(s.t_pub_ns),
            Record::Truth(g) => Some(g.t_pub_ns),
            Record::Features(f) => Some(f.t_pub_ns),
            Record::Torque(t) => Some(t.t_pub_ns),
            Record::Status(s) => Some(s.t_pub_ns),
            Record::Image(i) => Some(i.t_pub_ns),
            Record::Command(_, t) => Some(*t),
            Record::Hello(h) => Some(h.t_ns),
            Record::Event { t_ns, .. } => Some(*t_ns),
        }
    }

    /// Writes its JSON message into `buf` and returns its channel key
    /// (images are written by the writer). Serialised from borrowed
    /// structs, with no intermediate value, so that a step's records cost
    /// the writer a few microseconds; non-finite numbers become null.
    fn write_json(&self, buf: &mut Vec<u8>) -> serde_json::Result<&'static str> {
        use json::*;
        let (key, r) = match self {
            Record::State(s) => (
                "state",
                serde_json::to_writer(
                    &mut *buf,
                    &State {
                        step: s.step,
                        t_pub_ns: s.t_pub_ns,
                        sim_time: s.sim_time,
                        tick_ns: s.tick_ns,
                        q: &s.q[..s.n()],
                        qd: &s.qd[..s.n()],
                        applied_torque: &s.applied_torque[..s.n()],
                        torque_rx_ns: s.torque_rx_ns,
                        hold: s.hold,
                        last: s.last,
                        rejected_torques: s.rejected_torques,
                    },
                ),
            ),
            Record::Truth(g) => (
                "truth",
                serde_json::to_writer(
                    &mut *buf,
                    &Truth {
                        step: g.step,
                        t_pub_ns: g.t_pub_ns,
                        master_q: &g.master_q[..g.master_n()],
                        master_qd: &g.master_qd[..g.master_n()],
                        master_tip: &g.master_tip[..g.tip_n()],
                        master_tip_dot: &g.master_tip_dot[..g.tip_n()],
                        master_tip_ddot: &g.master_tip_ddot[..g.tip_n()],
                        pi: &g.pi[..g.pi_n()],
                        pi_dot: &g.pi_dot[..g.pi_n()],
                        pi_ddot: &g.pi_ddot[..g.pi_n()],
                        slave_tip: &g.slave_tip[..g.tip_n()],
                        frame_dropped: g.frame_dropped,
                        tip_error_m: (0..g.tip_n())
                            .map(|i| (g.slave_tip[i] - g.master_tip[i]).powi(2))
                            .fold(0.0, |a, b| a + b)
                            .sqrt(),
                    },
                ),
            ),
            Record::Features(f) => (
                "features",
                serde_json::to_writer(
                    &mut *buf,
                    &Feat {
                        step: f.step,
                        t_pub_ns: f.t_pub_ns,
                        t_frame_rx_ns: f.t_frame_rx_ns,
                        t_vision_ns: f.t_vision_ns,
                        points: &f.points[..f.n()],
                        depth: f.depth,
                        valid: f.valid,
                        blobs: f.blobs,
                    },
                ),
            ),
            Record::Torque(t) => (
                "torque",
                serde_json::to_writer(
                    &mut *buf,
                    &Tau {
                        step: t.step,
                        t_pub_ns: t.t_pub_ns,
                        t_features_rx_ns: t.t_features_rx_ns,
                        t_ctrl_ns: t.t_ctrl_ns,
                        tau: &t.tau[..t.n()],
                        saturated: t.saturated,
                        held: t.held,
                    },
                ),
            ),
            Record::Command(c, _) => (
                "command",
                serde_json::to_writer(
                    &mut *buf,
                    &Cmd {
                        seq: c.seq,
                        kind: match c.kind {
                            vservo_shm_types::CMD_START => "start",
                            vservo_shm_types::CMD_HOLD => "hold",
                            vservo_shm_types::CMD_STOP => "stop",
                            vservo_shm_types::CMD_RELEASE => "release",
                            vservo_shm_types::CMD_RESYNC => "resync",
                            _ => "unknown",
                        },
                        reason: c.reason,
                    },
                ),
            ),
            Record::Hello(h) => (
                "hello",
                serde_json::to_writer(
                    &mut *buf,
                    &HelloJson {
                        role: write::role_name(h.role),
                        pid: h.pid,
                        protocol: h.protocol,
                        state: h.state,
                        step: h.step,
                        t_ns: h.t_ns,
                        deadline_misses: h.deadline_misses,
                        cpu_ns: h.cpu_ns,
                        published: h.published,
                    },
                ),
            ),
            Record::Status(s) => (
                "status",
                serde_json::to_writer(
                    &mut *buf,
                    &Status {
                        step: s.step,
                        t_pub_ns: s.t_pub_ns,
                        state: state_name(s.state),
                        reason: s.reason,
                        psi: s.psi,
                        r1: s.r1,
                        r2: s.r2,
                        feature_error: s.feature_error,
                        tip_error: s.tip_error,
                    },
                ),
            ),
            Record::Event { t_ns, kind, detail } => (
                "event",
                serde_json::to_writer(
                    &mut *buf,
                    &Ev {
                        t_ns: *t_ns,
                        kind,
                        detail,
                    },
                ),
            ),
            Record::Image(_) => ("image", Ok(())),
        };
        r.map(|()| key)
    }
}

/// The monitor's state as the recording names it.
pub(crate) fn state_name(s: u32) -> &'static str {
    match s {
        0 => "ok",
        1 => "warn",
        _ => "fault",
    }
}

/// The JSON messages of the `/vservo/...` channels, field for field.
mod json {
    use serde::Serialize;

    #[derive(Serialize)]
    pub struct State<'a> {
        pub step: u64,
        pub t_pub_ns: u64,
        pub sim_time: f64,
        pub tick_ns: u64,
        pub q: &'a [f64],
        pub qd: &'a [f64],
        pub applied_torque: &'a [f64],
        pub torque_rx_ns: u64,
        pub hold: u32,
        pub last: u32,
        pub rejected_torques: u64,
    }

    #[derive(Serialize)]
    pub struct Truth<'a> {
        pub step: u64,
        pub t_pub_ns: u64,
        pub master_q: &'a [f64],
        pub master_qd: &'a [f64],
        pub master_tip: &'a [f64],
        pub master_tip_dot: &'a [f64],
        pub master_tip_ddot: &'a [f64],
        pub pi: &'a [f64],
        pub pi_dot: &'a [f64],
        pub pi_ddot: &'a [f64],
        pub slave_tip: &'a [f64],
        pub frame_dropped: u64,
        pub tip_error_m: f64,
    }

    #[derive(Serialize)]
    pub struct Feat<'a> {
        pub step: u64,
        pub t_pub_ns: u64,
        pub t_frame_rx_ns: u64,
        pub t_vision_ns: u64,
        pub points: &'a [f64],
        pub depth: f64,
        pub valid: u32,
        pub blobs: u32,
    }

    #[derive(Serialize)]
    pub struct Tau<'a> {
        pub step: u64,
        pub t_pub_ns: u64,
        pub t_features_rx_ns: u64,
        pub t_ctrl_ns: u64,
        pub tau: &'a [f64],
        pub saturated: u32,
        pub held: u32,
    }

    #[derive(Serialize)]
    pub struct Cmd {
        pub seq: u64,
        pub kind: &'static str,
        pub reason: u32,
    }

    #[derive(Serialize)]
    pub struct HelloJson {
        pub role: &'static str,
        pub pid: u32,
        pub protocol: u32,
        pub state: u32,
        pub step: u64,
        pub t_ns: u64,
        pub deadline_misses: u64,
        pub cpu_ns: u64,
        pub published: [u64; 4],
    }

    #[derive(Serialize)]
    pub struct Status {
        pub step: u64,
        pub t_pub_ns: u64,
        pub state: &'static str,
        pub reason: u32,
        pub psi: f64,
        pub r1: f64,
        pub r2: f64,
        pub feature_error: f64,
        pub tip_error: f64,
    }

    #[derive(Serialize)]
    pub struct Ev<'a> {
        pub t_ns: u64,
        pub kind: &'a str,
        pub detail: &'a str,
    }

    #[derive(Serialize)]
    pub struct Plot<'a> {
        pub step: u64,
        pub t: f64,
        pub psi: f64,
        pub r1: f64,
        pub r2: f64,
        pub tip_error_mm: f64,
        pub feature_error_px: f64,
        pub tau: &'a [f64],
        pub deadline_missed: u32,
        pub deadline_misses: u64,
        pub state: &'static str,
    }
}

/// A downsampled grey image.
pub struct Image {
    /// Step of the frame.
    pub step: u64,
    /// Plant publish time (ns).
    pub t_pub_ns: u64,
    /// Width of the recorded image (px): the camera's, downsampled.
    pub width: u32,
    /// Height of the recorded image (px).
    pub height: u32,
    /// Pixels of the recorded image, row-major; returned to the pool after
    /// writing.
    pub data: Vec<u8>,
}

/// How images are recorded.
#[derive(Debug, Clone, Copy)]
pub struct ImageOptions {
    /// Record every Nth frame (0: none).
    pub every: u64,
    /// Downsampling factor per side (1: full size).
    pub scale: u32,
}

/// How the recording's chunks are compressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// LZ4: the default; every MCAP reader opens it.
    #[default]
    Lz4,
    /// Zstandard: about 0.6 of LZ4's size, and slower to write.
    Zstd,
    /// None: the cheapest to write, about eight times the size of LZ4.
    None,
}

impl Compression {
    /// The names `--record-compression` takes.
    pub const NAMES: &'static str = "lz4, zstd or none";

    /// Parses `lz4`, `zstd` or `none`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "lz4" => Some(Self::Lz4),
            "zstd" => Some(Self::Zstd),
            "none" => Some(Self::None),
            _ => None,
        }
    }

    /// Its name, as parsed.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lz4 => "lz4",
            Self::Zstd => "zstd",
            Self::None => "none",
        }
    }

    fn mcap(self) -> Option<mcap::Compression> {
        match self {
            Self::Lz4 => Some(mcap::Compression::Lz4),
            Self::Zstd => Some(mcap::Compression::Zstd),
            Self::None => None,
        }
    }
}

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

const TOPICS: &[(&str, &str)] = &[
    ("state", "/vservo/plant/state"),
    ("truth", "/vservo/plant/truth"),
    ("features", "/vservo/vision/features"),
    ("torque", "/vservo/controller/torque"),
    ("command", "/vservo/supervisor/command"),
    ("status", "/vservo/supervisor/status"),
    ("hello", "/vservo/hello"),
    ("image", "/vservo/camera/image"),
    ("event", "/vservo/supervisor/events"),
    ("plot", "/vservo/plot"),
];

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

//! MCAP recording: one channel per service, JSON-schema encoded so Foxglove
//! opens it, camera frames downsampled as `foxglove.RawImage`. The writer
//! runs on its own thread; the loop only hands it copies of the samples.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;

use anyhow::{Context, Result, anyhow};
use base64::Engine;
use serde_json::{Value, json};
use vservo_shm_types::{
    CameraFrame, Command, Features, GroundTruth, Hello, PlantState, SupervisorStatus, Torque,
};

/// One thing to record.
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

/// A downsampled grey image.
pub struct Image {
    /// Step of the frame.
    pub step: u64,
    /// Plant publish time (ns).
    pub t_pub_ns: u64,
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// Pixels, row-major; returned to the pool after writing.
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

/// The recorder's handle, held by the supervisor loop.
pub struct Recorder {
    tx: Option<SyncSender<Record>>,
    pool_rx: Receiver<Vec<u8>>,
    thread: Option<JoinHandle<Result<BTreeMap<String, u64>>>>,
    /// Records dropped because the writer fell behind.
    pub dropped: u64,
    /// Image options.
    pub images: ImageOptions,
    last_image_step: Option<u64>,
    path: PathBuf,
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
];

impl Recorder {
    /// Opens `path` and starts the writer thread.
    pub fn start(
        path: &Path,
        images: ImageOptions,
        metadata: BTreeMap<String, String>,
    ) -> Result<Self> {
        let file =
            File::create(path).with_context(|| format!("creating recording {}", path.display()))?;
        let (tx, rx) = sync_channel::<Record>(1 << 14);
        let (pool_tx, pool_rx) = sync_channel::<Vec<u8>>(16);
        for _ in 0..8 {
            let _ = pool_tx.try_send(Vec::with_capacity(640 * 480));
        }
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || write_loop(file, rx, pool_tx, metadata))?;
        Ok(Self {
            tx: Some(tx),
            pool_rx,
            thread: Some(thread),
            dropped: 0,
            images,
            last_image_step: None,
            path: path.to_path_buf(),
        })
    }

    /// Hands a record to the writer without blocking; counts it as dropped
    /// when the writer is behind.
    pub fn push(&mut self, r: Record) {
        if let Some(tx) = &self.tx {
            match tx.try_send(r) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                    self.dropped += 1
                }
            }
        }
    }

    /// Downsamples `frame` into a pooled buffer and records it, if at least
    /// `every` steps passed since the last recorded frame and a buffer is
    /// free. (The supervisor sees only the newest few frames of a batch, so
    /// a fixed step pattern would miss most.)
    pub fn push_frame(&mut self, frame: &CameraFrame) {
        let every = self.images.every;
        if every == 0
            || frame.dropped != 0
            || self.last_image_step.is_some_and(|l| frame.step < l + every)
        {
            return;
        }
        self.last_image_step = Some(frame.step);
        let Ok(mut buf) = self.pool_rx.try_recv() else {
            self.dropped += 1;
            return;
        };
        let s = self.images.scale.max(1) as usize;
        let (w, h) = (frame.width as usize, frame.height as usize);
        let (ow, oh) = (w / s, h / s);
        buf.clear();
        for oy in 0..oh {
            for ox in 0..ow {
                let mut acc = 0u32;
                for dy in 0..s {
                    let row = (oy * s + dy) * w + ox * s;
                    acc += frame.pixels[row..row + s]
                        .iter()
                        .map(|&p| p as u32)
                        .sum::<u32>();
                }
                buf.push((acc / (s * s) as u32) as u8);
            }
        }
        self.push(Record::Image(Image {
            step: frame.step,
            t_pub_ns: frame.t_pub_ns,
            width: ow as u32,
            height: oh as u32,
            data: buf,
        }));
    }

    /// Flushes everything, writes the summary and index, and returns the
    /// message count per topic.
    pub fn finish(mut self) -> Result<BTreeMap<String, u64>> {
        drop(self.tx.take());
        let t = self.thread.take().expect("finished once");
        t.join()
            .map_err(|_| anyhow!("the MCAP writer thread panicked"))?
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

fn time_offset_ns() -> i128 {
    let wall = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i128)
        .unwrap_or(0);
    wall - vservo_shm_types::monotonic_ns() as i128
}

fn schema(title: &str, props: Value) -> Vec<u8> {
    serde_json::to_vec(&json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": props,
    }))
    .expect("schemas serialise")
}

fn num() -> Value {
    json!({"type": "number"})
}
fn int() -> Value {
    json!({"type": "integer"})
}
fn arr(n: usize) -> Value {
    json!({"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n})
}

fn schemas() -> Vec<(&'static str, &'static str, Vec<u8>)> {
    let stamp = json!({"type": "object", "properties": {"sec": int(), "nsec": int()}});
    vec![
        (
            "state",
            "vservo.PlantState",
            schema(
                "vservo.PlantState",
                json!({
            "step": int(), "t_pub_ns": int(), "sim_time": num(), "tick_ns": int(), "q": arr(2), "qd": arr(2),
            "applied_torque": arr(2), "torque_rx_ns": int(), "hold": int(), "last": int()}),
            ),
        ),
        (
            "truth",
            "vservo.GroundTruth",
            schema(
                "vservo.GroundTruth",
                json!({
            "step": int(), "t_pub_ns": int(), "master_q": arr(2), "master_qd": arr(2), "master_tip": arr(2),
            "master_tip_dot": arr(2), "master_tip_ddot": arr(2), "pi": arr(4), "pi_dot": arr(4),
            "pi_ddot": arr(4), "slave_tip": arr(2), "tip_error_m": num()}),
            ),
        ),
        (
            "features",
            "vservo.Features",
            schema(
                "vservo.Features",
                json!({
            "step": int(), "t_pub_ns": int(), "t_frame_rx_ns": int(), "t_vision_ns": int(), "points": arr(4),
            "depth": num(), "valid": int(), "blobs": int()}),
            ),
        ),
        (
            "torque",
            "vservo.Torque",
            schema(
                "vservo.Torque",
                json!({
            "step": int(), "t_pub_ns": int(), "t_features_rx_ns": int(), "t_ctrl_ns": int(), "tau": arr(2),
            "saturated": int(), "held": int()}),
            ),
        ),
        (
            "command",
            "vservo.Command",
            schema(
                "vservo.Command",
                json!({
            "seq": int(), "kind": {"type": "string"}, "reason": int()}),
            ),
        ),
        (
            "status",
            "vservo.SupervisorStatus",
            schema(
                "vservo.SupervisorStatus",
                json!({
            "step": int(), "t_pub_ns": int(), "state": {"type": "string"}, "reason": int(), "psi": num(),
            "r1": num(), "r2": num(), "feature_error": num(), "tip_error": num()}),
            ),
        ),
        (
            "hello",
            "vservo.Hello",
            schema(
                "vservo.Hello",
                json!({
            "role": {"type": "string"}, "pid": int(), "protocol": int(), "state": int(), "step": int(),
            "t_ns": int(), "deadline_misses": int(), "cpu_ns": int()}),
            ),
        ),
        (
            "image",
            "foxglove.RawImage",
            schema(
                "foxglove.RawImage",
                json!({
            "timestamp": stamp, "frame_id": {"type": "string"}, "width": int(), "height": int(),
            "encoding": {"type": "string"}, "step": int(),
            "data": {"type": "string", "contentEncoding": "base64"}}),
            ),
        ),
        (
            "event",
            "vservo.Event",
            schema(
                "vservo.Event",
                json!({
            "t_ns": int(), "kind": {"type": "string"}, "detail": {"type": "string"}}),
            ),
        ),
    ]
}

fn nan_to_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

fn role_name(r: u32) -> &'static str {
    match r {
        vservo_shm_types::ROLE_PLANT => "plant",
        vservo_shm_types::ROLE_VISION => "vision",
        vservo_shm_types::ROLE_CONTROLLER => "controller",
        vservo_shm_types::ROLE_SUPERVISOR => "supervisor",
        _ => "unknown",
    }
}

fn write_loop(
    file: File,
    rx: Receiver<Record>,
    pool: SyncSender<Vec<u8>>,
    metadata: BTreeMap<String, String>,
) -> Result<BTreeMap<String, u64>> {
    let opts = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Lz4))
        .profile("vservo");
    let mut w = opts.create(BufWriter::new(file))?;
    let mut ids = BTreeMap::new();
    for (key, name, data) in schemas() {
        let sid = w.add_schema(name, "jsonschema", &data)?;
        let topic = TOPICS
            .iter()
            .find(|(k, _)| *k == key)
            .expect("every schema has a topic")
            .1;
        let cid = w.add_channel(sid, topic, "json", &BTreeMap::new())?;
        ids.insert(key, cid);
    }
    w.write_metadata(&mcap::records::Metadata {
        name: "vservo.run".into(),
        metadata,
    })?;
    let off = time_offset_ns();
    let wall = |mono: u64| (mono as i128 + off).max(0) as u64;
    let mut seq = 0u32;
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let b64 = base64::engine::general_purpose::STANDARD;
    let mut last_flush = std::time::Instant::now();
    for r in rx {
        // Close the chunk and flush every 200 ms, so that a supervisor killed
        // outright loses at most that much of the recording.
        if last_flush.elapsed() >= std::time::Duration::from_millis(200) {
            w.flush()?;
            last_flush = std::time::Instant::now();
        }
        let (key, t, v) = match r {
            Record::State(s) => (
                "state",
                s.t_pub_ns,
                json!({
                "step": s.step, "t_pub_ns": s.t_pub_ns, "sim_time": s.sim_time, "tick_ns": s.tick_ns,
                "q": s.q, "qd": s.qd, "applied_torque": s.applied_torque, "torque_rx_ns": s.torque_rx_ns,
                "hold": s.hold, "last": s.last}),
            ),
            Record::Truth(g) => {
                let e = ((g.slave_tip[0] - g.master_tip[0]).powi(2)
                    + (g.slave_tip[1] - g.master_tip[1]).powi(2))
                .sqrt();
                (
                    "truth",
                    g.t_pub_ns,
                    json!({
                    "step": g.step, "t_pub_ns": g.t_pub_ns, "master_q": g.master_q, "master_qd": g.master_qd,
                    "master_tip": g.master_tip, "master_tip_dot": g.master_tip_dot,
                    "master_tip_ddot": g.master_tip_ddot, "pi": g.pi, "pi_dot": g.pi_dot, "pi_ddot": g.pi_ddot,
                    "slave_tip": g.slave_tip, "tip_error_m": e}),
                )
            }
            Record::Features(f) => (
                "features",
                f.t_pub_ns,
                json!({
                "step": f.step, "t_pub_ns": f.t_pub_ns, "t_frame_rx_ns": f.t_frame_rx_ns,
                "t_vision_ns": f.t_vision_ns, "points": f.points.map(nan_to_null), "depth": nan_to_null(f.depth),
                "valid": f.valid, "blobs": f.blobs}),
            ),
            Record::Torque(t) => (
                "torque",
                t.t_pub_ns,
                json!({
                "step": t.step, "t_pub_ns": t.t_pub_ns, "t_features_rx_ns": t.t_features_rx_ns,
                "t_ctrl_ns": t.t_ctrl_ns, "tau": t.tau.map(nan_to_null), "saturated": t.saturated, "held": t.held}),
            ),
            Record::Command(c, t) => (
                "command",
                t,
                json!({
                "seq": c.seq,
                "kind": match c.kind {
                    vservo_shm_types::CMD_START => "start",
                    vservo_shm_types::CMD_HOLD => "hold",
                    vservo_shm_types::CMD_STOP => "stop",
                    vservo_shm_types::CMD_RELEASE => "release",
                    vservo_shm_types::CMD_RESYNC => "resync",
                    _ => "unknown",
                },
                "reason": c.reason}),
            ),
            Record::Hello(h) => (
                "hello",
                h.t_ns,
                json!({
                "role": role_name(h.role), "pid": h.pid, "protocol": h.protocol, "state": h.state,
                "step": h.step, "t_ns": h.t_ns, "deadline_misses": h.deadline_misses, "cpu_ns": h.cpu_ns}),
            ),
            Record::Status(s) => (
                "status",
                s.t_pub_ns,
                json!({
                "step": s.step, "t_pub_ns": s.t_pub_ns,
                "state": match s.state { 0 => "ok", 1 => "warn", _ => "fault" }, "reason": s.reason,
                "psi": nan_to_null(s.psi), "r1": nan_to_null(s.r1), "r2": nan_to_null(s.r2),
                "feature_error": nan_to_null(s.feature_error), "tip_error": nan_to_null(s.tip_error)}),
            ),
            Record::Image(img) => {
                let t = wall(img.t_pub_ns);
                let v = json!({
                    "timestamp": {"sec": t / 1_000_000_000, "nsec": t % 1_000_000_000},
                    "frame_id": "camera", "width": img.width, "height": img.height, "encoding": "mono8",
                    "step": img.width, "data": b64.encode(&img.data)});
                let _ = pool.try_send(img.data);
                ("image", img.t_pub_ns, v)
            }
            Record::Event { t_ns, kind, detail } => (
                "event",
                t_ns,
                json!({"t_ns": t_ns, "kind": kind, "detail": detail}),
            ),
        };
        let data = serde_json::to_vec(&v)?;
        seq = seq.wrapping_add(1);
        let ts = wall(t);
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ids[key],
                sequence: seq,
                log_time: ts,
                publish_time: ts,
            },
            &data,
        )?;
        *counts.entry(key.to_string()).or_insert(0) += 1;
    }
    w.finish()?;
    Ok(counts)
}

/// Not an MCAP file (exit code 2: the input is wrong, not the tool).
#[derive(Debug, thiserror::Error)]
#[error("{path}: not an MCAP file ({why})")]
pub struct NotMcap {
    /// The file.
    pub path: String,
    /// What is wrong with it.
    pub why: String,
}

/// Channels, schemas and message counts of a recording, read in one pass
/// with bounded memory (a streaming reader fed 64 KiB at a time, every
/// record's length checked against the file's size, so a corrupt length can
/// neither abort nor allocate beyond the file). A recording cut short (its
/// writer was killed) is read up to where it ends.
pub fn inspect(path: &Path) -> Result<String> {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    use std::io::Read;
    let not_mcap = |why: String| NotMcap {
        path: path.display().to_string(),
        why,
    };
    let mut file =
        std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let size = file.metadata().map(|m| m.len()).unwrap_or(0);
    let mut magic = [0u8; 8];
    if file.read_exact(&mut magic).is_err() || magic != mcap::MAGIC {
        return Err(not_mcap(format!("{size} bytes without the MCAP magic")).into());
    }
    let limit = usize::try_from(size).unwrap_or(usize::MAX);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_record_length_limit(limit),
    );
    let mut channels: BTreeMap<u16, (String, u16, String)> = BTreeMap::new();
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let (mut total, mut first, mut last) = (0u64, u64::MAX, 0u64);
    let mut ended = None;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let buf = reader.insert(need.min(1 << 16));
                let n = file.read(buf)?;
                reader.notify_read(n);
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                match mcap::parse_record(opcode, data) {
                    Ok(mcap::records::Record::Schema { header, .. }) => {
                        schemas.insert(header.id, format!("{} ({})", header.name, header.encoding));
                    }
                    Ok(mcap::records::Record::Channel(c)) => {
                        channels.insert(c.id, (c.topic, c.schema_id, c.message_encoding));
                    }
                    Ok(mcap::records::Record::Message { header, .. }) => {
                        *counts.entry(header.channel_id).or_insert(0) += 1;
                        total += 1;
                        first = first.min(header.log_time);
                        last = last.max(header.log_time);
                    }
                    Ok(_) => {}
                    Err(e) => {
                        ended = Some(e.to_string());
                        break;
                    }
                }
            }
            Err(e) => {
                ended = Some(e.to_string());
                break;
            }
        }
    }
    let mut out = format!("{}\n", path.display());
    let span = if total > 0 {
        (last - first) as f64 * 1e-9
    } else {
        0.0
    };
    out += &format!(
        "  {total} messages, {} channels, {span:.3} s\n",
        channels.len()
    );
    if let Some(e) = ended {
        out += &format!("  cut short ({e}): {total} messages recovered up to there\n");
    }
    out += &format!(
        "  {:<28} {:<26} {:<10} {:>10}\n",
        "topic", "schema", "encoding", "messages"
    );
    for (id, (topic, schema_id, encoding)) in &channels {
        let schema = schemas.get(schema_id).map_or("", |s| s.as_str());
        let n = counts.get(id).copied().unwrap_or(0);
        out += &format!("  {topic:<28} {schema:<26} {encoding:<10} {n:>10}\n");
    }
    Ok(out)
}

//! The writer thread: every record as a JSON message on its `/vservo/...`
//! channel, and the Foxglove channels derived from them ([`super::scene`]).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::sync::mpsc::{Receiver, SyncSender};

use anyhow::Result;
use foxglove::Encode;
use serde_json::{Value, json};
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque};

use super::data::{Record, TOPICS};
use super::scene::{self, RecordContext};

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

/// A float: null where it is not finite, as JSON has no NaN (‖ψ‖ and the
/// balls without a certificate, the feature error without valid features,
/// any sample a fault was injected into).
fn num() -> Value {
    json!({"type": ["number", "null"]})
}
fn int() -> Value {
    json!({"type": "integer"})
}
/// `n` floats, each null where it is not finite.
fn arr(n: usize) -> Value {
    json!({"type": "array", "items": {"type": ["number", "null"]}, "minItems": n, "maxItems": n})
}

fn schemas(d: &super::scene::Dims) -> Vec<(&'static str, &'static str, Vec<u8>)> {
    let stamp = json!({"type": "object", "properties": {"sec": int(), "nsec": int()}});
    vec![
        (
            "state",
            "vservo.PlantState",
            schema(
                "vservo.PlantState",
                json!({
            "step": int(), "t_pub_ns": int(), "sim_time": num(), "tick_ns": int(), "q": arr(d.joints), "qd": arr(d.joints),
            "applied_torque": arr(d.joints), "torque_rx_ns": int(), "hold": int(), "last": int(),
            "rejected_torques": int()}),
            ),
        ),
        (
            "truth",
            "vservo.GroundTruth",
            schema(
                "vservo.GroundTruth",
                json!({
            "step": int(), "t_pub_ns": int(), "master_q": arr(d.master_joints), "master_qd": arr(d.master_joints), "master_tip": arr(d.tip),
            "master_tip_dot": arr(d.tip), "master_tip_ddot": arr(d.tip), "pi": arr(d.pi), "pi_dot": arr(d.pi),
            "pi_ddot": arr(d.pi), "slave_tip": arr(d.tip), "frame_dropped": int(), "tip_error_m": num()}),
            ),
        ),
        (
            "features",
            "vservo.Features",
            schema(
                "vservo.Features",
                json!({
            "step": int(), "t_pub_ns": int(), "t_frame_rx_ns": int(), "t_vision_ns": int(), "points": arr(d.features),
            "depth": num(), "valid": int(), "blobs": int()}),
            ),
        ),
        (
            "torque",
            "vservo.Torque",
            schema(
                "vservo.Torque",
                json!({
            "step": int(), "t_pub_ns": int(), "t_features_rx_ns": int(), "t_ctrl_ns": int(), "tau": arr(d.joints),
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
            "t_ns": int(), "deadline_misses": int(), "cpu_ns": int(),
            "published": {"type": "array", "items": {"type": "integer"}}}),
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
            "plot",
            "vservo.Plot",
            schema(
                "vservo.Plot",
                json!({
            "step": int(), "t": num(), "psi": num(), "r1": num(), "r2": num(),
            "log10_psi": num(), "log10_r1": num(), "log10_r2": num(), "tip_error_mm": num(),
            "feature_error_px": num(), "tau": arr(d.joints), "deadline_missed": int(), "deadline_misses": int(),
            "state": {"type": "string"}}),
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

/// A small store of the newest samples of each kind, by step, so the writer
/// can join a step's samples that arrive on different channels.
struct Ring<T: Copy> {
    slots: Vec<Option<(u64, T)>>,
}

impl<T: Copy> Ring<T> {
    fn new() -> Self {
        Self {
            slots: vec![None; 256],
        }
    }
    fn put(&mut self, step: u64, v: T) {
        let n = self.slots.len() as u64;
        self.slots[(step % n) as usize] = Some((step, v));
    }
    fn get(&self, step: u64) -> Option<T> {
        let n = self.slots.len() as u64;
        match self.slots[(step % n) as usize] {
            Some((s, v)) if s == step => Some(v),
            _ => None,
        }
    }
}

/// How many recorded images a feature's trail spans.
const TRAIL: usize = 50;

/// The writer's per-run state for the derived channels.
struct Derived {
    ctx: RecordContext,
    scale: u32,
    states: Ring<PlantState>,
    truths: Ring<GroundTruth>,
    features: Ring<Features>,
    torques: Ring<Torque>,
    /// Recorded images whose features have not arrived: (step, stamp).
    pending: Vec<(u64, u64)>,
    trail: std::collections::VecDeque<[f64; vservo_shm_types::MAX_FEATURES]>,
    misses: u64,
}

/// Where the MCAP writer writes: the file, or nothing (a live view
/// without a recording).
pub(super) trait Sink: std::io::Write + std::io::Seek + Send {}
impl<T: std::io::Write + std::io::Seek + Send> Sink for T {}

/// A sink that keeps nothing but its position.
pub(super) struct Discard(u64);

impl Discard {
    pub(super) fn new() -> Self {
        Discard(0)
    }
}

impl std::io::Write for Discard {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0 += b.len() as u64;
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl std::io::Seek for Discard {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        self.0 = match to {
            std::io::SeekFrom::Start(n) => n,
            std::io::SeekFrom::Current(d) => self.0.saturating_add_signed(d),
            std::io::SeekFrom::End(d) => self.0.saturating_add_signed(d),
        };
        Ok(self.0)
    }
}

/// Steps between the per-step samples shown live (a display does not need
/// a thousand a second).
const LIVE_EVERY: u64 = 10;

/// The live view: a Foxglove WebSocket server with the recording's
/// channels. Logging to it never blocks: the server keeps a bounded queue
/// per client and drops what a slow client cannot take.
struct Live {
    server: foxglove::WebSocketServerHandle,
    channels: BTreeMap<String, std::sync::Arc<foxglove::RawChannel>>,
    /// Holds the channels open.
    _ctx: std::sync::Arc<foxglove::Context>,
}

impl Live {
    fn start(addr: std::net::SocketAddr, dims: &super::scene::Dims) -> Result<Self> {
        let ctx = foxglove::Context::new();
        let server = foxglove::WebSocketServer::new()
            .name("vservo")
            .context(&ctx)
            .bind(addr.ip().to_string(), addr.port())
            .start_blocking()
            .map_err(|e| anyhow::anyhow!("the Foxglove live view on {addr}: {e}"))?;
        eprintln!(
            "vservo: Foxglove live view on ws://{}:{}",
            addr.ip(),
            server.port()
        );
        let mut channels = BTreeMap::new();
        for (key, name, data) in schemas(dims) {
            let topic = TOPICS.iter().find(|(k, _)| *k == key).expect("topic").1;
            let ch = foxglove::ChannelBuilder::new(topic)
                .context(&ctx)
                .message_encoding("json")
                .schema(foxglove::Schema::new(name, "jsonschema", data))
                .build_raw()
                .map_err(|e| anyhow::anyhow!("live channel {topic}: {e}"))?;
            channels.insert(key.to_string(), ch);
        }
        let proto = [
            (
                FOXGLOVE_TOPICS[0],
                foxglove::messages::ImageAnnotations::get_schema(),
            ),
            (
                FOXGLOVE_TOPICS[1],
                foxglove::messages::FrameTransforms::get_schema(),
            ),
            (
                FOXGLOVE_TOPICS[2],
                foxglove::messages::SceneUpdate::get_schema(),
            ),
            (
                FOXGLOVE_TOPICS[3],
                foxglove::messages::CameraCalibration::get_schema(),
            ),
        ];
        for ((key, topic), schema) in proto {
            let ch = foxglove::ChannelBuilder::new(topic)
                .context(&ctx)
                .message_encoding("protobuf")
                .schema(schema)
                .build_raw()
                .map_err(|e| anyhow::anyhow!("live channel {topic}: {e}"))?;
            channels.insert(key.to_string(), ch);
        }
        Ok(Self {
            server,
            channels,
            _ctx: ctx,
        })
    }
}

/// Where the writer puts a message.
struct Out<'a> {
    w: mcap::Writer<Box<dyn Sink>>,
    ids: BTreeMap<&'a str, u16>,
    seq: u32,
    counts: BTreeMap<String, u64>,
    buf: Vec<u8>,
    live: Option<Live>,
    /// The record being written is one the live view shows.
    show: bool,
}

impl Out<'_> {
    fn put(&mut self, key: &str, log_time: u64, publish_time: u64, data: &[u8]) -> Result<()> {
        if let Some(l) = &self.live
            && (self.show || FOXGLOVE_TOPICS.iter().any(|(k, _)| *k == key) || key == "image")
            && let Some(ch) = l.channels.get(key)
        {
            ch.log_with_meta(
                data,
                foxglove::PartialMetadata {
                    log_time: Some(log_time),
                },
            );
        }
        self.seq = self.seq.wrapping_add(1);
        self.w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: self.ids[key],
                sequence: self.seq,
                log_time,
                publish_time,
            },
            data,
        )?;
        *self.counts.entry(key.to_string()).or_insert(0) += 1;
        Ok(())
    }

    fn put_proto<M: Encode>(
        &mut self,
        key: &str,
        log_time: u64,
        publish_time: u64,
        m: &M,
    ) -> Result<()> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        m.encode(&mut buf)
            .map_err(|e| anyhow::anyhow!("encoding {key}: {e}"))?;
        let r = self.put(key, log_time, publish_time, &buf);
        self.buf = buf;
        r
    }
}

fn add_proto<M: Encode>(w: &mut mcap::Writer<Box<dyn Sink>>, topic: &str) -> Result<u16> {
    let s = M::get_schema().expect("foxglove messages have schemas");
    let sid = w.add_schema(&s.name, &s.encoding, &s.data)?;
    Ok(w.add_channel(sid, topic, &M::get_message_encoding(), &BTreeMap::new())?)
}

/// The attachment that carries an arm's URDF file.
pub const ROBOT_DESCRIPTION_FILE: &str = "robot_description.urdf";
/// The channel that carries it once, as ROS's `robot_description` does.
pub const ROBOT_DESCRIPTION_TOPIC: &str = "/robot_description";

/// The foxglove channels: (key, topic).
pub(super) const FOXGLOVE_TOPICS: &[(&str, &str)] = &[
    ("annotations", "/vservo/camera/annotations"),
    ("tf", "/tf"),
    ("scene", "/vservo/scene"),
    ("calibration", "/vservo/camera/calibration"),
];

pub(super) fn write_loop(
    file: Option<File>,
    rx: Receiver<Vec<Record>>,
    batches: SyncSender<Vec<Record>>,
    pool: SyncSender<Vec<u8>>,
    metadata: BTreeMap<String, String>,
    ctx: Option<RecordContext>,
    scale: u32,
) -> Result<BTreeMap<String, u64>> {
    if let Some(cpu) = ctx.as_ref().and_then(|c| c.writer_cpu) {
        vservo_ipc::pin_to_cpu(cpu);
    }
    let compression = ctx
        .as_ref()
        .map_or_else(Default::default, |c| c.compression);
    let opts = mcap::WriteOptions::new()
        .compression(compression.mcap())
        .profile("vservo");
    let sink: Box<dyn Sink> = match file {
        Some(f) => Box::new(BufWriter::new(f)),
        None => Box::new(Discard::new()),
    };
    let mut w = opts.create(sink)?;
    let mut ids = BTreeMap::new();
    let dims = ctx.as_ref().map(|c| c.dims).unwrap_or_default();
    for (key, name, data) in schemas(&dims) {
        let sid = w.add_schema(name, "jsonschema", &data)?;
        let topic = TOPICS
            .iter()
            .find(|(k, _)| *k == key)
            .expect("every schema has a topic")
            .1;
        let cid = w.add_channel(sid, topic, "json", &BTreeMap::new())?;
        ids.insert(key, cid);
    }
    if ctx.is_some() {
        ids.insert(
            "annotations",
            add_proto::<foxglove::messages::ImageAnnotations>(&mut w, FOXGLOVE_TOPICS[0].1)?,
        );
        ids.insert(
            "tf",
            add_proto::<foxglove::messages::FrameTransforms>(&mut w, FOXGLOVE_TOPICS[1].1)?,
        );
        ids.insert(
            "scene",
            add_proto::<foxglove::messages::SceneUpdate>(&mut w, FOXGLOVE_TOPICS[2].1)?,
        );
        ids.insert(
            "calibration",
            add_proto::<foxglove::messages::CameraCalibration>(&mut w, FOXGLOVE_TOPICS[3].1)?,
        );
    }
    w.write_metadata(&mcap::records::Metadata {
        name: "vservo.run".into(),
        metadata,
    })?;
    // An arm from a URDF file: the file itself, for a viewer's URDF layer.
    let urdf = ctx.as_ref().and_then(|c| c.urdf.clone());
    if let Some(xml) = &urdf {
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: ROBOT_DESCRIPTION_FILE.into(),
            media_type: "application/xml".into(),
            data: std::borrow::Cow::Borrowed(xml.as_bytes()),
        })?;
        let sid = w.add_schema(
            "std_msgs/String",
            "jsonschema",
            br#"{"type":"object","properties":{"data":{"type":"string"}},"required":["data"]}"#,
        )?;
        let cid = w.add_channel(sid, ROBOT_DESCRIPTION_TOPIC, "json", &BTreeMap::new())?;
        ids.insert("robot_description", cid);
    }
    let derived = ctx.map(|ctx| Derived {
        ctx,
        scale,
        states: Ring::new(),
        truths: Ring::new(),
        features: Ring::new(),
        torques: Ring::new(),
        pending: Vec::new(),
        trail: std::collections::VecDeque::with_capacity(TRAIL + 1),
        misses: 0,
    });
    let off = time_offset_ns();
    let live = match derived.as_ref().and_then(|d| d.ctx.live) {
        Some(addr) => Some(Live::start(addr, &dims)?),
        None => None,
    };
    let mut wr = Writer {
        sim_clock: derived.as_ref().is_some_and(|d| d.ctx.sim_clock),
        dt_ns: derived.as_ref().map_or(1e6, |d| d.ctx.dt * 1e9),
        derived,
        out: Out {
            w,
            ids,
            seq: 0,
            counts: BTreeMap::new(),
            buf: Vec::with_capacity(4096),
            live,
            show: false,
        },
        pool,
        off,
        base: wall_of(vservo_shm_types::monotonic_ns(), off),
        newest_step: 0,
        last_flush: std::time::Instant::now(),
    };
    if let Some(xml) = &urdf {
        // Once, at the run's first instant.
        let msg = serde_json::to_vec(&serde_json::json!({ "data": xml }))?;
        let at = wr.base;
        wr.out.put("robot_description", at, at, &msg)?;
    }
    for mut batch in rx {
        for r in batch.drain(..) {
            wr.write(r)?;
        }
        let _ = batches.try_send(batch);
    }
    wr.out.w.finish()?;
    if let Some(l) = wr.out.live.take() {
        stop_live(l);
    }
    Ok(wr.out.counts)
}

/// Stops the live view, so that every viewer gets a close frame (the
/// server's tasks send them): waited for at most a second, so that a
/// viewer that stopped reading cannot hold the end of the run.
fn stop_live(l: Live) {
    let handle = l.server.stop();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        handle.wait_blocking();
        let _ = tx.send(());
    });
    let _ = rx.recv_timeout(std::time::Duration::from_secs(1));
}

/// log10 of a plotted magnitude, no lower than −6, so that ‖ψ‖ decaying
/// to 1e-116 stays on a readable axis (NaN, written null, where there is
/// no value).
fn log10_floored(v: f64) -> f64 {
    if v.is_nan() {
        f64::NAN
    } else {
        v.max(1e-6).log10()
    }
}

fn wall_of(mono: u64, off: i128) -> u64 {
    (mono as i128 + off).max(0) as u64
}

/// The writer thread's state.
struct Writer<'a> {
    derived: Option<Derived>,
    out: Out<'a>,
    /// Frame buffers go back to the recorder here.
    pool: SyncSender<Vec<u8>>,
    sim_clock: bool,
    dt_ns: f64,
    /// Wall clock − monotonic clock (ns).
    off: i128,
    /// Wall-clock time of step 0 on the simulated clock.
    base: u64,
    newest_step: u64,
    last_flush: std::time::Instant,
}

impl Writer<'_> {
    fn write(&mut self, r: Record) -> Result<()> {
        // Close the chunk and flush every 200 ms, so that a supervisor killed
        // outright loses at most that much of the recording.
        if self.last_flush.elapsed() >= std::time::Duration::from_millis(200) {
            self.out.w.flush()?;
            self.last_flush = std::time::Instant::now();
        }
        let step = r.step();
        if let Some(k) = step {
            self.newest_step = self.newest_step.max(k);
        }
        self.out.show = step.is_none_or(|k| k.is_multiple_of(LIVE_EVERY));
        // In lockstep the log time is the experiment's: every record of step
        // k at start + k·dt (those without a step at the newest step seen),
        // the wall clock in the publish time. In realtime both are the wall
        // clock of the sample's own stamp.
        let now = || wall_of(vservo_shm_types::monotonic_ns(), self.off);
        let (log_time, publish_time) = match (self.sim_clock, r.mono_ns()) {
            (true, _) => {
                let k = step.unwrap_or(self.newest_step);
                (self.base + (k as f64 * self.dt_ns).round() as u64, now())
            }
            (false, Some(t)) => (wall_of(t, self.off), wall_of(t, self.off)),
            (false, None) => (now(), now()),
        };
        if let Some(d) = self.derived.as_mut() {
            d.observe(&r, log_time, publish_time, &mut self.out)?;
        }
        let mut buf = std::mem::take(&mut self.out.buf);
        buf.clear();
        let key = match r {
            Record::Image(img) => {
                let (ow, oh) = (img.width, img.height);
                // Written by hand: the base64 text goes straight into the
                // message, with no intermediate string or value.
                use std::io::Write;
                write!(
                    buf,
                    "{{\"timestamp\":{{\"sec\":{},\"nsec\":{}}},\"frame_id\":\"{}\",\"width\":{ow},\"height\":{oh},\"encoding\":\"mono8\",\"step\":{ow},\"data\":\"",
                    log_time / 1_000_000_000,
                    log_time % 1_000_000_000,
                    scene::CAMERA_FRAME,
                )?;
                let at = buf.len();
                let b64 = base64_simd::STANDARD;
                buf.resize(at + b64.encoded_length(img.data.len()), 0);
                let n = b64
                    .encode(&img.data, base64_simd::Out::from_slice(&mut buf[at..]))
                    .len();
                buf.truncate(at + n);
                let _ = self.pool.try_send(img.data);
                buf.extend_from_slice(b"\"}");
                "image"
            }
            other => other.write_json(&mut buf)?,
        };
        let r = self.out.put(key, log_time, publish_time, &buf);
        self.out.buf = buf;
        r
    }
}

impl Derived {
    /// Takes one record in and writes what it completes.
    fn observe(
        &mut self,
        r: &Record,
        log_time: u64,
        publish_time: u64,
        out: &mut Out<'_>,
    ) -> Result<()> {
        match r {
            Record::State(s) => self.states.put(s.step, *s),
            Record::Truth(g) => self.truths.put(g.step, *g),
            Record::Torque(t) => self.torques.put(t.step, *t),
            Record::Features(f) => {
                self.features.put(f.step, *f);
                if let Some(i) = self.pending.iter().position(|(k, _)| *k == f.step) {
                    let (k, ts) = self.pending.swap_remove(i);
                    self.annotate(k, ts, out)?;
                }
            }
            Record::Image(img) => {
                if self.features.get(img.step).is_some() {
                    self.annotate(img.step, log_time, out)?;
                } else {
                    self.pending.push((img.step, log_time));
                    // A frame whose features never come (a dead vision) is
                    // not kept waiting for ever.
                    if self.pending.len() > 64 {
                        let (k, ts) = self.pending.remove(0);
                        self.annotate(k, ts, out)?;
                    }
                }
            }
            Record::Status(s) => {
                let k = s.step;
                let torque = self.torques.get(k);
                let missed = torque.is_none();
                self.misses += missed as u64;
                let tau = torque.map_or([f64::NAN; vservo_shm_types::MAX_JOINTS], |t| t.tau);
                let row = super::data::json::Plot {
                    step: k,
                    t: k as f64 * self.ctx.dt,
                    psi: s.psi,
                    r1: s.r1,
                    r2: s.r2,
                    log10_psi: log10_floored(s.psi),
                    log10_r1: log10_floored(s.r1),
                    log10_r2: log10_floored(s.r2),
                    tip_error_mm: s.tip_error * 1e3,
                    feature_error_px: s.feature_error,
                    tau: &tau[..self.ctx.dims.joints],
                    deadline_missed: missed as u32,
                    deadline_misses: self.misses,
                    state: super::data::state_name(s.state),
                };
                let mut buf = std::mem::take(&mut out.buf);
                buf.clear();
                serde_json::to_writer(&mut buf, &row)?;
                let r = out.put("plot", log_time, publish_time, &buf);
                out.buf = buf;
                r?;
                if k.is_multiple_of(self.ctx.pose_every)
                    && let (Some(st), Some(gt)) = (self.states.get(k), self.truths.get(k))
                {
                    let ts = scene::stamp(log_time);
                    out.put_proto(
                        "tf",
                        log_time,
                        publish_time,
                        &scene::transforms(&self.ctx, ts, &st, &gt),
                    )?;
                    out.put_proto(
                        "scene",
                        log_time,
                        publish_time,
                        &scene::scene(&self.ctx, ts, &st, &gt),
                    )?;
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// The overlay of the image of step `k`, stamped `ts` as the image is.
    fn annotate(&mut self, k: u64, ts: u64, out: &mut Out<'_>) -> Result<()> {
        let f = self.features.get(k).unwrap_or(Features {
            step: k,
            ..Features::default()
        });
        let prev = [
            self.features.get(k.wrapping_sub(1)).unwrap_or_default(),
            self.features.get(k.wrapping_sub(2)).unwrap_or_default(),
        ];
        if f.valid != 0 {
            self.trail.push_back(f.points);
            if self.trail.len() > TRAIL {
                self.trail.pop_front();
            }
        }
        let trail: Vec<[f64; vservo_shm_types::MAX_FEATURES]> =
            self.trail.iter().copied().collect();
        let a = scene::annotations(&self.ctx, scene::stamp(ts), self.scale, &f, &prev, &trail);
        out.put_proto("annotations", ts, ts, &a)?;
        let c = scene::calibration(&self.ctx, scene::stamp(ts), self.scale);
        out.put_proto("calibration", ts, ts, &c)
    }
}

/// Averages `scale` × `scale` blocks of a `w` × `h` grey image into `out`;
/// returns the new size.
pub(super) fn downsample(px: &[u8], w: u32, h: u32, scale: u32, out: &mut Vec<u8>) -> (u32, u32) {
    let s = scale.max(1) as usize;
    let (w, h) = (w as usize, h as usize);
    let (ow, oh) = (w / s, h / s);
    out.clear();
    if s == 1 {
        out.extend_from_slice(&px[..w * h]);
        return (w as u32, h as u32);
    }
    out.resize(ow * oh, 0);
    let d = (s * s) as u32;
    for (oy, dst) in out.chunks_exact_mut(ow).enumerate() {
        let rows = &px[oy * s * w..(oy * s + s) * w];
        if s == 2 {
            half_row(&rows[..w], &rows[w..], dst);
            continue;
        }
        for (ox, o) in dst.iter_mut().enumerate() {
            let sum: u32 = rows
                .chunks_exact(w)
                .map(|r| r[ox * s..ox * s + s].iter().map(|&p| p as u32).sum::<u32>())
                .sum();
            *o = (sum / d) as u8;
        }
    }
    (ow as u32, oh as u32)
}

/// One output row at the default scale: each pixel the floor of the mean
/// of a 2 × 2 block of rows `r0` and `r1`. Written in blocks of 16 outputs
/// of fixed size so that it vectorises (five times the speed of the
/// pixel-by-pixel loop, to the same bytes).
fn half_row(r0: &[u8], r1: &[u8], dst: &mut [u8]) {
    let n = dst.len();
    let (r0, r1) = (&r0[..2 * n], &r1[..2 * n]);
    let mut d = dst.chunks_exact_mut(16);
    let mut a = r0.chunks_exact(32);
    let mut b = r1.chunks_exact(32);
    for ((o, a), b) in (&mut d).zip(&mut a).zip(&mut b) {
        let (Ok(o), Ok(a), Ok(b)) = (
            <&mut [u8; 16]>::try_from(o),
            <&[u8; 32]>::try_from(a),
            <&[u8; 32]>::try_from(b),
        ) else {
            unreachable!("chunks_exact gives whole blocks");
        };
        let mut v = [0u16; 32];
        for j in 0..32 {
            v[j] = a[j] as u16 + b[j] as u16;
        }
        for i in 0..16 {
            o[i] = ((v[2 * i] + v[2 * i + 1]) >> 2) as u8;
        }
    }
    let (ra, rb) = (a.remainder(), b.remainder());
    for (i, o) in d.into_remainder().iter_mut().enumerate() {
        let sum = ra[2 * i] as u16 + ra[2 * i + 1] as u16 + rb[2 * i] as u16 + rb[2 * i + 1] as u16;
        *o = (sum >> 2) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blocked default scale gives the bytes of the plain 2 × 2 mean,
    /// for widths that are and are not whole blocks.
    #[test]
    fn half_size_equals_the_plain_block_mean() {
        for (w, h) in [(640u32, 480u32), (646, 482), (33, 5), (2, 2), (3, 3)] {
            let px: Vec<u8> = (0..w * h).map(|i| (i * 7919 % 251) as u8).collect();
            let mut out = Vec::new();
            assert_eq!(downsample(&px, w, h, 2, &mut out), (w / 2, h / 2));
            let (w, ow) = (w as usize, w as usize / 2);
            for (k, &o) in out.iter().enumerate() {
                let (x, y) = (2 * (k % ow), 2 * (k / ow));
                let at = |x: usize, y: usize| px[y * w + x] as u32;
                let mean = (at(x, y) + at(x + 1, y) + at(x, y + 1) + at(x + 1, y + 1)) / 4;
                assert_eq!(o as u32, mean, "pixel {k} of {w} × {h}");
            }
        }
    }
}

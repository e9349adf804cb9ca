//! Recordings Foxglove shows as the experiment, and replays checked bit for
//! bit (issue 12): every Nth frame and its overlay, simulated log time in
//! lockstep, the 3-D frames equal to the forward kinematics, published
//! counts, and `replay --verify` passing, then failing on an altered torque.

use std::collections::BTreeMap;
use std::path::Path;

use prost::Message;
use serde_json::Value;

use crate::support::{
    Bounded, instance, messages, python_with_checkers, report, run_vservo, scratch, vservo,
};

fn json_of(data: &[u8]) -> Value {
    serde_json::from_slice(data).unwrap()
}

#[test]
fn a_lockstep_recording_keeps_every_nth_frame_its_overlay_and_simulated_time() {
    let dir = scratch("rec-lockstep");
    let rec = dir.join("c.mcap");
    let (code, v, err) = run_vservo(
        &dir,
        "rec-lockstep",
        &[
            "--scenario",
            "certified",
            "--maneuver-time",
            "2",
            "--record",
            rec.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{err}");
    let steps = v["steps"].as_u64().unwrap();
    let every = 20;
    let msgs = messages(&rec);
    let count = |t: &str| msgs.iter().filter(|m| m.0 == t).count() as u64;
    // Exactly every 20th frame, none lost, each with its overlay.
    assert_eq!(count("/vservo/camera/image"), steps / every + 1);
    assert_eq!(count("/vservo/camera/annotations"), steps / every + 1);
    assert_eq!(count("/vservo/plot"), steps + 1);
    assert_eq!(v["messages"]["camera/recorded"], steps / every + 1);
    assert_eq!(v["messages"]["plant/state"], steps + 1);
    assert!(v["messages_read"]["plant/state"].as_u64().unwrap() > steps);
    // Log time is simulated time: the span is the experiment's duration.
    let (lo, hi) = msgs
        .iter()
        .fold((u64::MAX, 0), |(lo, hi), m| (lo.min(m.1), hi.max(m.1)));
    let dt_ns = 1_000_000u64;
    assert_eq!(hi - lo, steps * dt_ns, "log-time span");
    // The overlay's circles sit on the measured features of the same step,
    // in the pixels of the recorded (halved) image.
    let features: BTreeMap<u64, Value> = msgs
        .iter()
        .filter(|m| m.0 == "/vservo/vision/features")
        .map(|m| {
            let f = json_of(&m.2);
            (f["step"].as_u64().unwrap(), f)
        })
        .collect();
    let images: Vec<(u64, Value)> = msgs
        .iter()
        .filter(|m| m.0 == "/vservo/camera/image")
        .map(|m| (m.1, json_of(&m.2)))
        .collect();
    let mut checked = 0;
    for (t, a) in msgs
        .iter()
        .filter(|m| m.0 == "/vservo/camera/annotations")
        .map(|m| (m.1, &m.2))
    {
        let a = foxglove::messages::ImageAnnotations::decode(a.as_slice()).unwrap();
        let step = (t - lo) / dt_ns;
        let f = &features[&step];
        // Stamped as its image is.
        let img = images
            .iter()
            .find(|(ti, _)| *ti == t)
            .map(|x| &x.1)
            .unwrap();
        let ts = a.timestamp.unwrap();
        assert_eq!(img["timestamp"]["sec"], ts.sec());
        assert_eq!(img["timestamp"]["nsec"], ts.nsec());
        if f["valid"] == 1 {
            assert_eq!(a.circles.len(), 2);
            for (i, c) in a.circles.iter().enumerate() {
                let p = c.position.as_ref().unwrap();
                let x = f["points"][2 * i].as_f64().unwrap();
                let y = f["points"][2 * i + 1].as_f64().unwrap();
                assert!((p.x - (319.5 + x + 0.5) / 2.0).abs() < 1e-9, "step {step}");
                assert!((p.y - (239.5 + y + 0.5) / 2.0).abs() < 1e-9, "step {step}");
                checked += 1;
            }
        }
    }
    assert!(checked > 300, "{checked} circles checked");
    // The camera's frame is the forward kinematics of the recorded q.
    let states: BTreeMap<u64, Value> = msgs
        .iter()
        .filter(|m| m.0 == "/vservo/plant/state")
        .map(|m| {
            let s = json_of(&m.2);
            (s["step"].as_u64().unwrap(), s)
        })
        .collect();
    let mut frames = 0;
    for (t, d) in msgs.iter().filter(|m| m.0 == "/tf").map(|m| (m.1, &m.2)) {
        let tf = foxglove::messages::FrameTransforms::decode(d.as_slice()).unwrap();
        let step = (t - lo) / dt_ns;
        let q = &states[&step]["q"];
        let (q1, q2) = (q[0].as_f64().unwrap(), q[1].as_f64().unwrap());
        // Compose world → slave_link1 → slave_link2 → slave_camera.
        let (mut x, mut y, mut th) = (0.0f64, 0.0f64, 0.0f64);
        for child in ["slave_link1", "slave_link2", "slave_camera"] {
            let f = tf
                .transforms
                .iter()
                .find(|f| f.child_frame_id == child)
                .unwrap();
            let tr = f.translation.as_ref().unwrap();
            x += th.cos() * tr.x - th.sin() * tr.y;
            y += th.sin() * tr.x + th.cos() * tr.y;
            let r = f.rotation.as_ref().unwrap();
            th += 2.0 * r.z.atan2(r.w);
        }
        let (l1, l2) = (0.4, 0.4);
        let tip = (
            l1 * q1.cos() + l2 * (q1 + q2).cos(),
            l1 * q1.sin() + l2 * (q1 + q2).sin(),
        );
        assert!(
            (x - tip.0).abs() < 1e-12 && (y - tip.1).abs() < 1e-12,
            "step {step}"
        );
        assert!(
            tf.transforms
                .iter()
                .any(|f| f.parent_frame_id == "world" && f.child_frame_id == "slave_link1")
        );
        frames += 1;
    }
    assert_eq!(frames, steps / every + 1);
}

/// A copy of a recording with one torque changed at `step`.
fn alter_torque(src: &Path, dst: &Path, step: u64) {
    rewrite(src, dst, Some(step), true)
}

/// A copy of a recording, one torque changed at `step` if given, its
/// metadata kept or left out (as another tool's recording would be).
fn rewrite(src: &Path, dst: &Path, step: Option<u64>, metadata: bool) {
    let bytes = std::fs::read(src).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut w = mcap::WriteOptions::new()
        .create(std::io::BufWriter::new(std::fs::File::create(dst).unwrap()))
        .unwrap();
    for idx in summary.metadata_indexes.iter().filter(|_| metadata) {
        w.write_metadata(&mcap::read::metadata(&bytes, idx).unwrap())
            .unwrap();
    }
    let mut ids = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let id = *ids.entry(m.channel.id).or_insert_with(|| {
            let sid = m
                .channel
                .schema
                .as_ref()
                .map_or(0, |s| w.add_schema(&s.name, &s.encoding, &s.data).unwrap());
            w.add_channel(
                sid,
                &m.channel.topic,
                &m.channel.message_encoding,
                &m.channel.metadata,
            )
            .unwrap()
        });
        let mut data = m.data.into_owned();
        if m.channel.topic == "/vservo/controller/torque" {
            let mut t = json_of(&data);
            if step.is_some_and(|k| t["step"] == k) {
                let v = t["tau"][0].as_f64().unwrap();
                t["tau"][0] = serde_json::json!(v + 1e-9);
                data = serde_json::to_vec(&t).unwrap();
            }
        }
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            },
            &data,
        )
        .unwrap();
    }
    w.finish().unwrap();
}

/// Records a 1 s `paper` run in `mode` into `dir/NAME.mcap`.
fn recorded_run(dir: &Path, name: &str, mode: &str) -> std::path::PathBuf {
    let rec = dir.join(format!("{name}.mcap"));
    let out = vservo()
        .args(["run", "--mode", mode, "--maneuver-time", "1"])
        .args(["--instance", &instance(name), "--record"])
        .arg(&rec)
        .bounded_output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    rec
}

/// `replay` reads what `inspect` reads (issue 24, item 11): a recording
/// cut short, and one without vservo's metadata when `--scenario` names
/// the scenario; `--verify` of a realtime recording says at once that it
/// cannot be verified (exit 2), and replay without it compares open loop.
#[test]
fn replay_reads_cut_short_and_foreign_recordings_and_refuses_to_verify_realtime() {
    let dir = scratch("replay-reads");
    let rec = recorded_run(&dir, "replay-lockstep", "lockstep");
    // Cut short where a killed writer would leave it: no summary, a
    // record broken off.
    let bytes = std::fs::read(&rec).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5]).unwrap();
    let (code, out, err) = replay(&[cut.as_os_str(), "--verify".as_ref()]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("bit for bit"), "{out}");
    // Another tool's recording: the same messages, no vservo metadata.
    let foreign = dir.join("foreign.mcap");
    rewrite(&rec, &foreign, None, false);
    let (code, _, err) = replay(&[foreign.as_os_str()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no vservo scenario in its metadata"), "{err}");
    assert!(!err.contains("not an MCAP file"), "{err}");
    let (code, out, err) = replay(&[foreign.as_os_str(), "--scenario".as_ref(), "paper".as_ref()]);
    assert_eq!(code, 0, "{out}{err}");
    // Realtime.
    let rt = recorded_run(&dir, "replay-realtime", "realtime");
    let (code, _, err) = replay(&[rt.as_os_str(), "--verify".as_ref()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("a realtime recording cannot be verified"),
        "{err}"
    );
    let (code, out, err) = replay(&[rt.as_os_str()]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("what-if"), "{out}");
}

fn replay(args: &[&std::ffi::OsStr]) -> (i32, String, String) {
    let out = vservo().arg("replay").args(args).bounded_output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn replay_verify_passes_on_run_and_sim_recordings_and_names_an_altered_torque() {
    let dir = scratch("replay");
    // A serial arm's recording replays the same: six torques a step.
    for sc in ["paper", "certified", "puma560-3pt"] {
        let rec = dir.join(format!("{sc}.mcap"));
        let (code, _, err) = run_vservo(
            &dir,
            &format!("replay-{sc}"),
            &[
                "--scenario",
                sc,
                "--maneuver-time",
                "2",
                "--record",
                rec.to_str().unwrap(),
            ],
        );
        assert_eq!(code, 0, "{err}");
        let rep = dir.join(format!("{sc}-replay.json"));
        let (code, out, err) = replay(&[
            rec.as_os_str(),
            "--verify".as_ref(),
            "--report".as_ref(),
            rep.as_os_str(),
        ]);
        assert_eq!(code, 0, "{sc}: {out}{err}");
        let r = report(&rep);
        assert_eq!(r["matched"], true);
        assert_eq!(r["mode"], "verify");
        assert_eq!(r["torques_compared"], 4001, "{r}");
        assert_eq!(r["statuses_compared"], 4001, "{r}");
        // One torque changed by a nanonewton-metre: named by its step.
        let bad = dir.join(format!("{sc}-altered.mcap"));
        alter_torque(&rec, &bad, 1234);
        let (code, out, _) = replay(&[bad.as_os_str(), "--verify".as_ref()]);
        assert_eq!(code, 1, "{out}");
        assert!(
            out.contains("first difference at step 1234: torque"),
            "{out}"
        );
    }
    // The in-process loop records the same way, and replays the same,
    // here with uncompressed chunks.
    let rec = dir.join("sim.mcap");
    let out = vservo()
        .args([
            "sim",
            "--scenario",
            "certified",
            "--maneuver-time",
            "2",
            "--record-compression",
            "none",
            "--record",
        ])
        .arg(&rec)
        .bounded_output()
        .unwrap();
    assert!(out.status.success());
    let (code, out, err) = replay(&[rec.as_os_str(), "--verify".as_ref()]);
    assert_eq!(code, 0, "{out}{err}");
    // A what-if with another law is open loop: it runs, and says so.
    let (code, out, _) = replay(&[rec.as_os_str(), "--law".as_ref(), "full".as_ref()]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("open loop"), "{out}");
    // Not a recording: exit 2.
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    let (code, _, err) = replay(&[junk.as_os_str(), "--verify".as_ref()]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn an_independent_reader_decodes_every_message_against_foxgloves_schemas() {
    let dir = scratch("rec-python");
    let py = python_with_checkers();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check-recording.py");
    let run_rec = dir.join("run.mcap");
    let (code, _, err) = run_vservo(
        &dir,
        "rec-python",
        &[
            "--scenario",
            "certified",
            "--maneuver-time",
            "2",
            "--record",
            run_rec.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{err}");
    let sim_rec = dir.join("sim.mcap");
    let out = vservo()
        .args([
            "sim",
            "--scenario",
            "paper",
            "--maneuver-time",
            "2",
            "--record-image-every",
            "10",
            "--record-image-scale",
            "1",
            // Zstandard chunks: the independent reader decodes them too.
            "--record-compression",
            "zstd",
            "--record",
        ])
        .arg(&sim_rec)
        .bounded_output()
        .unwrap();
    assert!(out.status.success());
    // A serial arm's recording: six joints, three points in pixels, the
    // Puma's link frames.
    let puma_rec = dir.join("puma.mcap");
    let (code, _, err) = run_vservo(
        &dir,
        "rec-python-puma",
        &[
            "--scenario",
            "puma560-3pt",
            "--maneuver-time",
            "2",
            "--record",
            puma_rec.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{err}");
    for (rec, every, scale, serial, compression) in [
        (&run_rec, "20", "2", false, "lz4"),
        (&sim_rec, "10", "1", false, "zstd"),
        (&puma_rec, "20", "2", true, "lz4"),
    ] {
        let out = std::process::Command::new(&py)
            .arg(script)
            .arg(rec)
            .args(["--every", every, "--scale", scale, "--lockstep"])
            .args(serial.then_some("--serial"))
            .bounded_output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}: {text}{}",
            rec.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Value = serde_json::from_str(text.trim()).unwrap();
        assert_eq!(v["images"], v["annotations"], "{v}");
        assert!(v["circles_checked"].as_u64().unwrap() > 300, "{v}");
        assert_eq!(v["span_s"], 4.0, "{v}");
        assert_eq!(v["compression"], serde_json::json!([compression]), "{v}");
        assert_eq!(v["schema_violations"], 0, "{v}");
        assert!(
            v["json_messages_validated"].as_u64().unwrap() > 10_000,
            "{v}"
        );
    }
    // The schemas hold where values are absent or broken too: a realtime
    // run, and samples with NaN injected into each hop.
    let rt_rec = dir.join("realtime.mcap");
    let (code, _, err) = run_vservo(
        &dir,
        "rec-python-rt",
        &[
            "--scenario",
            "paper",
            "--mode",
            "realtime",
            "--maneuver-time",
            "1",
            "--record",
            rt_rec.to_str().unwrap(),
        ],
    );
    assert!(code == 0 || code == 3, "{err}");
    let mut recs = vec![rt_rec];
    for hop in ["state", "features", "torque"] {
        let rec = dir.join(format!("nan-{hop}.mcap"));
        let out = vservo()
            .args(["sim", "--scenario", "certified", "--maneuver-time", "1"])
            .args(["--inject-nan", &format!("{hop}@300"), "--record"])
            .arg(&rec)
            .bounded_output()
            .unwrap();
        assert!(out.status.code().is_some_and(|c| c == 0 || c == 3));
        recs.push(rec);
    }
    for rec in &recs {
        let out = std::process::Command::new(&py)
            .arg(script)
            .arg(rec)
            .arg("--schema-only")
            .bounded_output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{}: {text}", rec.display());
        let v: Value = serde_json::from_str(text.trim()).unwrap();
        assert_eq!(v["schema_violations"], 0, "{}: {v}", rec.display());
        assert!(v["json_messages_validated"].as_u64().unwrap() > 1000, "{v}");
    }
}

/// Starts a realtime `run` serving its live view on a free port; returns
/// the child and the view's address, read from its stderr.
fn start_live(name: &str, extra: &[&str]) -> (std::process::Child, String) {
    let mut args = vec![
        "run",
        "--mode",
        "realtime",
        "--maneuver-time",
        "3",
        "--stall-ms",
        "2000",
        "--instance",
    ];
    let inst = crate::support::instance(name);
    args.push(&inst);
    args.extend_from_slice(extra);
    start_live_of(&args)
}

/// `vservo ARGS --foxglove 127.0.0.1:0`, and the address of the live view
/// it announces.
fn start_live_of(args: &[&str]) -> (std::process::Child, String) {
    use std::io::{BufRead, BufReader};
    let mut child = vservo()
        .args(args)
        .args(["--foxglove", "127.0.0.1:0"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let err = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(err).lines().map_while(Result::ok) {
            if let Some(i) = l.find("ws://") {
                let _ = tx.send(l[i..].trim().to_string());
            }
        }
    });
    let url = rx
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("the run announces its live view");
    (child, url)
}

/// `sim` serves the same live view, paced to real time: a viewer sees every
/// channel while the in-process loop runs, and the connection closes
/// with a close frame when it ends; a pace below zero is refused.
#[test]
fn sim_has_a_live_view_paced_to_real_time() {
    let py = python_with_checkers();
    let client = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/foxglove-client.py");
    let t0 = std::time::Instant::now();
    let (mut child, url) =
        start_live_of(&["sim", "--scenario", "certified", "--maneuver-time", "1"]);
    let v = crate::support::python_json(&py, client, &[&url, "--seconds", "60", "--until-close"]);
    assert_eq!(crate::support::wait_bounded(&mut child).code(), Some(0));
    // 1 s of maneuver and 2 s of settling, at real time: no less.
    assert!(
        t0.elapsed() >= std::time::Duration::from_secs(3),
        "{:?}",
        t0.elapsed()
    );
    for t in [
        "/vservo/camera/image",
        "/vservo/camera/calibration",
        "/tf",
        "/vservo/plot",
    ] {
        assert!(v["counts"][t].as_u64().unwrap_or(0) > 0, "{t}: {v}");
    }
    assert_ne!(v["closed"]["code"].as_u64(), Some(1006), "{v}");
    let out = vservo()
        .args(["sim", "--pace", "-1"])
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--pace"));
}

/// At the end of the run the live view closes each viewer's connection
/// with a WebSocket close frame, not by dropping the socket.
#[test]
fn the_live_view_ends_with_a_close_frame() {
    let py = python_with_checkers();
    let client = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/foxglove-client.py");
    let (mut child, url) = start_live("live-close", &[]);
    let v = crate::support::python_json(&py, client, &[&url, "--seconds", "60", "--until-close"]);
    assert_eq!(crate::support::wait_bounded(&mut child).code(), Some(0));
    let code = v["closed"]["code"]
        .as_u64()
        .expect("the server closed the connection");
    // 1006 is what a client reports when the socket went without a close
    // frame; a close frame without a status (1005) or with one is a close.
    assert_ne!(code, 1006, "no close frame: {v}");
    eprintln!("the live view closed with {}", v["closed"]);
}

#[test]
fn the_live_view_serves_every_channel_and_a_stalled_viewer_holds_nothing_up() {
    let py = python_with_checkers();
    let client = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/foxglove-client.py");
    let need = [
        "/vservo/plant/state",
        "/vservo/plant/truth",
        "/vservo/vision/features",
        "/vservo/controller/torque",
        "/vservo/supervisor/status",
        "/vservo/hello",
        "/vservo/camera/image",
        "/vservo/camera/annotations",
        "/vservo/camera/calibration",
        "/tf",
        "/vservo/scene",
        "/vservo/plot",
    ]
    .join(",");
    // No file: the live view alone.
    let (mut child, url) = start_live("live", &[]);
    let v = crate::support::python_json(&py, client, &[&url, "--seconds", "20", "--need", &need]);
    for t in need.split(',') {
        assert!(v["counts"][t].as_u64().unwrap() > 0, "{t}: {v}");
    }
    assert_eq!(crate::support::wait_bounded(&mut child).code(), Some(0));
    // A viewer that subscribes and then stops reading: the run still
    // completes, and its recording keeps every frame.
    let dir = scratch("live-stalled");
    let rec = dir.join("stalled.mcap");
    let (mut child, url) = start_live("live-stalled", &["--record", rec.to_str().unwrap()]);
    let mut stalled = std::process::Command::new(&py)
        .args([client, &url, "--seconds", "30", "--stall"])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    assert_eq!(crate::support::wait_bounded(&mut child).code(), Some(0));
    let _ = stalled.kill();
    let _ = stalled.wait();
    let msgs = messages(&rec);
    assert!(msgs.iter().filter(|m| m.0 == "/vservo/plant/state").count() > 4000);
}

/// A recording whose disk fills mid-run (issue 24, item 10): the run goes
/// on, the report is still written and says why the recording ended, and
/// the file holds what was written until then. The disk is a 2 MiB tmpfs
/// in a mount namespace of the test's own.
#[test]
fn a_full_disk_ends_the_recording_not_the_report() {
    if !nix::unistd::geteuid().is_root() {
        eprintln!("skipped: a mount namespace needs root");
        return;
    }
    let dir = scratch("disk-full");
    let rep = dir.join("r.json");
    let script = format!(
        "mount -t tmpfs -o size=2m tmpfs /mnt && \"$0\" run --maneuver-time 3 --instance {} --record /mnt/r.mcap --report {}; echo rc=$?; \"$0\" inspect /mnt/r.mcap",
        instance("disk-full"),
        rep.display()
    );
    let out = std::process::Command::new("unshare")
        .args(["-m", "--propagation", "private", "bash", "-c", &script])
        .arg(crate::support::vservo_bin())
        .bounded_output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(text.contains("rc=1"), "{text}");
    assert!(
        text.contains("the recording ended before the run"),
        "{text}"
    );
    assert!(
        text.contains("messages recovered"),
        "the file is readable: {text}"
    );
    let v = report(&rep);
    let e = v["recording"]["error"].as_str().unwrap_or("");
    assert!(e.contains("No space left on device"), "{}", v["recording"]);
    assert!(v["steps"].as_u64().unwrap() > 0);
}

/// The pose in the world of `frame` from one `/tf` message, walking its
/// parents up to `world`; None where the chain breaks.
fn world_pose(
    tf: &foxglove::messages::FrameTransforms,
    frame: &str,
) -> Option<nalgebra::Isometry3<f64>> {
    let mut pose = nalgebra::Isometry3::identity();
    let mut at = frame.to_string();
    for _ in 0..64 {
        if at == "world" {
            return Some(pose);
        }
        let f = tf.transforms.iter().find(|f| f.child_frame_id == at)?;
        let t = f.translation.unwrap_or_default();
        let r = f.rotation?;
        let local = nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(t.x, t.y, t.z),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                r.w, r.x, r.y, r.z,
            )),
        );
        pose = local * pose;
        at = f.parent_frame_id.clone();
    }
    None
}

/// What Foxglove's 3-D and image panels do with a recording, written from
/// its published schemas: every image names a frame that `/tf` has at the
/// image's time, a `foxglove.CameraCalibration` of that frame comes with
/// it, and the target's points (the ground truth, in the world) carried
/// through `/tf` into that frame and projected through the calibration's K
/// land on the overlay's circles within 0.5 px, on the paper's mirrored
/// camera and on the Puma's.
#[test]
fn the_target_projected_through_the_calibration_lands_on_the_overlay() {
    let dir = scratch("rec-calibration");
    for sc in ["paper", "puma560-3pt"] {
        let rec = dir.join(format!("{sc}.mcap"));
        let rec_s = rec.to_str().unwrap();
        crate::support::vservo_succeeds(&[
            "sim",
            "--scenario",
            sc,
            "--maneuver-time",
            "2",
            "--record",
            rec_s,
        ]);
        let msgs = messages(&rec);
        let lo = msgs.iter().map(|m| m.1).min().unwrap();
        let at = |topic: &str| -> BTreeMap<u64, &Vec<u8>> {
            msgs.iter()
                .filter(|m| m.0 == topic)
                .map(|m| (m.1, &m.2))
                .collect()
        };
        let (tfs, cals, notes) = (
            at("/tf"),
            at("/vservo/camera/calibration"),
            at("/vservo/camera/annotations"),
        );
        let truths: BTreeMap<u64, Value> = msgs
            .iter()
            .filter(|m| m.0 == "/vservo/plant/truth")
            .map(|m| {
                let g = json_of(&m.2);
                (g["step"].as_u64().unwrap(), g)
            })
            .collect();
        let h = 0.8; // the paper's MASTER plane
        let (mut checked, mut worst) = (0, 0.0f64);
        for (_, t, img) in msgs.iter().filter(|m| m.0 == "/vservo/camera/image") {
            let frame = json_of(img)["frame_id"].as_str().unwrap().to_string();
            let tf = foxglove::messages::FrameTransforms::decode(tfs[t].as_slice()).unwrap();
            let cam = world_pose(&tf, &frame)
                .unwrap_or_else(|| panic!("{sc}: {frame} not in /tf at {t}"));
            let cal = foxglove::messages::CameraCalibration::decode(cals[t].as_slice()).unwrap();
            assert_eq!(cal.frame_id, frame);
            let k = &cal.k;
            let a = foxglove::messages::ImageAnnotations::decode(notes[t].as_slice()).unwrap();
            let g = &truths[&((t - lo) / 1_000_000)];
            let pi: Vec<f64> = g["pi"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let points: Vec<nalgebra::Point3<f64>> = if sc == "paper" {
                vec![
                    nalgebra::Point3::new(pi[0], pi[1], h),
                    nalgebra::Point3::new(pi[2], pi[3], h),
                ]
            } else {
                pi.chunks(3)
                    .map(|p| nalgebra::Point3::new(p[0], p[1], p[2]))
                    .collect()
            };
            if a.circles.len() != points.len() {
                continue; // no valid features at this image
            }
            for (p, c) in points.iter().zip(&a.circles) {
                let q = cam.inverse() * p;
                assert!(q.z > 0.0, "{sc}: the target is in front of the lens");
                let (u, v) = (k[0] * q.x / q.z + k[2], k[4] * q.y / q.z + k[5]);
                let c = c.position.as_ref().unwrap();
                let e = (u - c.x).hypot(v - c.y);
                worst = worst.max(e);
                checked += 1;
            }
        }
        eprintln!("{sc}: {checked} points projected, worst {worst:.4} px off the overlay");
        assert!(checked > 100, "{sc}: {checked}");
        assert!(worst < 0.5, "{sc}: {worst} px");
    }
}

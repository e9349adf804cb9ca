//! Fault injection with the real processes: dropped frames, a dead
//! supervisor, bad files.

use crate::support::Bounded;
use std::time::Duration;

use crate::support::{
    assert_stages_gone, event, instance, report, scratch, start_realtime, start_run, vservo,
    wait_gone,
};

use crate::support::run_vservo as run;

#[test]
fn five_percent_random_drops_on_certified_complete_inside_r2() {
    let dir = scratch("drops5");
    let (code, v, err) = run(
        &dir,
        "drop5",
        &[
            "--scenario",
            "certified",
            "--drop-frames",
            "0.05",
            "--seed",
            "7",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let dropped = v["frames_dropped"].as_u64().unwrap();
    // 12 001 frames at 5 %: about 600.
    assert!((450..750).contains(&dropped), "dropped {dropped}");
    assert!(v["longest_gap_ms"].as_f64().unwrap() >= 1.0);
    assert!(v["psi"]["max"].as_f64().unwrap() < v["psi"]["r2"].as_f64().unwrap());
    assert!(v["monitor"]["hold"].is_null());
    // The same drops in one process give the same trajectory.
    let sim = dir.join("sim.json");
    let out = vservo()
        .args([
            "sim",
            "--scenario",
            "certified",
            "--drop-frames",
            "0.05",
            "--seed",
            "7",
            "--report",
        ])
        .arg(&sim)
        .bounded_output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(report(&sim)["trajectory_digest"], v["trajectory_digest"]);
}

#[test]
fn a_200_ms_burst_ends_in_a_safe_hold_with_exit_code_3() {
    let dir = scratch("burst");
    let rec = dir.join("burst.mcap");
    let rec_s = rec.to_string_lossy().to_string();
    let (code, v, err) = run(
        &dir,
        "burst",
        &[
            "--scenario",
            "certified",
            "--drop-burst",
            "200",
            "--drop-every",
            "3000",
            "--record",
            &rec_s,
        ],
    );
    assert_eq!(code, 3, "{err}");
    let reason = v["monitor"]["fault"]["reason"].as_str().unwrap();
    assert!(reason.contains("features lost"), "{reason}");
    assert!(
        v["events"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e["kind"] == "safe_hold")
    );
    let t = v["monitor"]["hold"]["t_s"].as_f64().unwrap();
    assert!(
        (3.0..3.2).contains(&t),
        "hold at {t} s, the burst starts at 3 s"
    );
    let out = vservo().arg("inspect").arg(&rec).bounded_output().unwrap();
    assert!(out.status.success());
    assert!(v["recording"]["messages"]["event"].as_u64().unwrap() >= 1);
}

#[test]
fn killing_the_supervisor_stops_every_stage_and_the_next_run_starts_clean() {
    let dir = scratch("killsup");
    let rec = dir.join("killed.mcap");
    let mut live = start_realtime(
        &instance("killsup"),
        &["--record".as_ref(), rec.as_os_str()],
    );
    let pids: Vec<u32> = live.pids.values().copied().collect();
    assert_eq!(pids.len(), 3);
    let child = &mut live.child;
    child.kill().unwrap(); // SIGKILL: no cleanup of its own
    crate::support::wait_bounded(child);
    for pid in &pids {
        assert!(
            wait_gone(*pid, Duration::from_secs(5)),
            "stage {pid} outlived the supervisor"
        );
    }
    // What was recorded before the kill is still readable.
    let out = vservo().arg("inspect").arg(&rec).bounded_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("cut short") && text.contains("/vservo/plant/state"),
        "{text}"
    );
    // The dead supervisor's iceoryx2 node is cleaned by the next run (or by
    // another test's run, side by side), which runs normally.
    let (code, v, err) = run(&dir, "killsup", &["--maneuver-time", "1"]);
    assert_eq!(code, 0, "{err}");
    let out = vservo().arg("nodes").bounded_output().unwrap();
    let nodes: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        v["cleaned_dead_nodes"].as_u64().unwrap() >= 1 || nodes["dead"] == 0,
        "no cleanup and dead nodes remain: {nodes}"
    );
}

#[test]
fn a_scenario_with_an_unknown_key_exits_2_naming_it() {
    let dir = scratch("badkey-run");
    let f = dir.join("bad.toml");
    std::fs::write(&f, "[faults]\ndrop_frame = 0.1\n").unwrap();
    let out = vservo()
        .arg("run")
        .arg("--scenario")
        .arg(&f)
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("faults.drop_frame") && err.contains(":2"),
        "{err}"
    );
    let out = vservo()
        .args(["run", "--drop-frames", "1.5"])
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("faults.drop_frames"));
}

#[test]
fn a_killed_stage_is_detected_and_named_and_nothing_is_left_behind() {
    let dir = scratch("killvision");
    let rep = dir.join("kv.json");
    let rec = dir.join("kv.mcap");
    let mut live = start_realtime(
        &instance("killvision"),
        &[
            "--report".as_ref(),
            rep.as_os_str(),
            "--record".as_ref(),
            rec.as_os_str(),
        ],
    );
    let vision = live.pids["vision"];
    let child = &mut live.child;
    // SAFETY: SIGKILL to a process of this test's run.
    unsafe { libc::kill(vision as i32, libc::SIGKILL) };
    let status = crate::support::wait_bounded(child);
    // The plant lived, so the supervisor held it: a fault, exit code 3.
    assert_eq!(status.code(), Some(3));
    let v = report(&rep);
    assert!(!v["monitor"]["hold"].is_null());
    let ev = event(&v, "stage_died");
    assert_eq!(ev["stage"], "vision");
    assert!(ev["detection_ms"].as_f64().is_some());
    assert!(v["error"].as_str().unwrap().contains("stage vision exited"));
    assert_stages_gone(&v);
    let out = vservo().arg("inspect").arg(&rec).bounded_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_hung_stage_is_noticed_by_the_stalled_loop() {
    let dir = scratch("hang");
    let rep = dir.join("hang.json");
    let mut live = start_realtime(
        &instance("hang"),
        &[
            "--stall-ms".as_ref(),
            "200".as_ref(),
            "--report".as_ref(),
            rep.as_os_str(),
        ],
    );
    let controller = live.pids["controller"];
    let child = &mut live.child;
    // SAFETY: SIGSTOP to a process of this test's run (the supervisor kills it at shutdown).
    unsafe { libc::kill(controller as i32, libc::SIGSTOP) };
    let status = crate::support::wait_bounded(child);
    assert_eq!(status.code(), Some(3));
    let v = report(&rep);
    let ev = event(&v, "stage_hung");
    assert_eq!(ev["stage"], "controller");
    assert_eq!(v["monitor"]["final_state"], "fault");
    assert_stages_gone(&v);
}

#[test]
fn a_stalled_plant_moves_its_schedule_on_instead_of_replaying_the_ticks() {
    let dir = scratch("overrun");
    let rep = dir.join("overrun.json");
    let mut live = start_realtime(
        &instance("overrun"),
        &["--report".as_ref(), rep.as_os_str()],
    );
    let plant = live.pids["plant"] as i32;
    // The machine stalling the plant for 50 ms, as a VM's host can.
    // SAFETY: signals to a process of this test's run.
    unsafe { libc::kill(plant, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_millis(50));
    // SAFETY: as above.
    unsafe { libc::kill(plant, libc::SIGCONT) };
    live.progress(2);
    // SAFETY: SIGINT to our own child, the supervisor.
    unsafe { libc::kill(live.child.id() as i32, libc::SIGINT) };
    crate::support::wait_bounded(&mut live.child);
    let v = report(&rep);
    let (overruns, skipped, misses) = (
        v["overruns"].as_u64().unwrap(),
        v["skipped_ticks"].as_u64().unwrap(),
        v["deadline_misses"].as_u64().unwrap(),
    );
    // Lower bounds only: the plant was stopped for at least 50 ms, whatever
    // else the machine did. The schedule moved on (an overrun and the ticks
    // slept through skipped) instead of replaying them, and with the
    // default plant limit (250 ms) the stall is not a hung plant.
    assert!(overruns >= 1, "{overruns} overruns");
    assert!(skipped >= 45, "{skipped} ticks skipped for a 50 ms stall");
    assert!(v["tick_lateness_us"]["max"].as_f64().unwrap() >= 45_000.0);
    assert!(
        !v["events"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e["kind"] == "stage_hung"),
        "{}",
        v["events"]
    );
    let _ = misses;
}

#[test]
fn nan_samples_are_rejected_and_counted_never_turned_into_torque() {
    let dir = scratch("nan");
    for (inj, key) in [
        ("state@500", "held_torques"),
        ("features@500", "invalid_features"),
        ("torque@500", "rejected_torques"),
    ] {
        let sim = dir.join("sim.json");
        let out = vservo()
            .args([
                "sim",
                "--maneuver-time",
                "2",
                "--inject-nan",
                inj,
                "--report",
            ])
            .arg(&sim)
            .bounded_output()
            .unwrap();
        assert!(out.status.success());
        let s = report(&sim);
        let (code, v, err) = run(&dir, "nan", &["--maneuver-time", "2", "--inject-nan", inj]);
        assert_eq!(code, 0, "{err}");
        assert_eq!(v[key], 1, "{inj}: {key} = {}", v[key]);
        assert_eq!(s[key], 1, "{inj} in sim: {key} = {}", s[key]);
        assert_eq!(v["trajectory_digest"], s["trajectory_digest"], "{inj}");
        assert!(v["tip_error_mm"]["max"].as_f64().unwrap().is_finite());
    }
}

#[test]
fn latency_added_at_a_hop_shows_as_deadline_misses_in_realtime() {
    let dir = scratch("delay");
    let (_, v, err) = run(
        &dir,
        "delay",
        &[
            "--mode",
            "realtime",
            "--maneuver-time",
            "0.5",
            "--delay-us",
            "1500",
            "--delay-hop",
            "torque",
            "--stall-ms",
            "2000",
        ],
    );
    let misses = v["deadline_misses"]
        .as_u64()
        .unwrap_or_else(|| panic!("{err}"));
    assert!(
        misses > 1000,
        "a 1.5 ms torque delay must miss every tick: {misses} (steps {}, events {}, error {}): {err}",
        v["steps"],
        v["events"],
        v["error"]
    );
    let (_, v, err) = run(
        &dir,
        "nodelay",
        &[
            "--mode",
            "realtime",
            "--maneuver-time",
            "0.5",
            "--delay-us",
            "200",
            "--delay-hop",
            "torque",
            "--stall-ms",
            "2000",
        ],
    );
    let lat = v["latency_us"]["p50"]
        .as_f64()
        .unwrap_or_else(|| panic!("{err}"));
    assert!(
        lat >= 200.0,
        "the loop latency includes the 200 µs delay: {lat}"
    );
}

#[test]
fn a_killed_vision_is_restarted_and_the_run_completes() {
    let dir = scratch("restart");
    let rep = dir.join("restart.json");
    let mut live = start_run(
        "lockstep",
        &instance("restart"),
        &[
            "--restart".as_ref(),
            "on-failure".as_ref(),
            "--report".as_ref(),
            rep.as_os_str(),
        ],
    );
    // SAFETY: SIGKILL to a process of this test's run.
    unsafe { libc::kill(live.pids["vision"] as i32, libc::SIGKILL) };
    let status = crate::support::wait_bounded(&mut live.child);
    assert_eq!(status.code(), Some(0));
    let v = report(&rep);
    assert_eq!(v["completed"], true);
    assert_eq!(v["restarts"], 1);
    let ev = event(&v, "stage_died");
    assert_eq!(ev["stage"], "vision");
    assert_eq!(ev["restarted"], true);
    assert!(ev["detection_ms"].as_f64().is_some() && ev["resumed_ms"].as_f64().is_some());
    // In lockstep no time passes while vision is away: the run still equals sim.
    let sim = crate::support::sim_digest(&dir, "restart", &["--maneuver-time", "30"]);
    assert_eq!(sim, v["trajectory_digest"]);
}

/// A realtime restart of vision (issue 24, item 7): the arm keeps the
/// torque last sent while the new vision starts, as over dropped frames,
/// instead of the damping brake, under which a converged `certified` arm
/// sagged and ψ came up to R2 at the resume (exit 3). The age limit is
/// raised to 1 s here so that a loaded machine's slow spawn cannot end the
/// run; at the default 50 ms the restart fits too (figures in docs/faults.md).
#[test]
fn a_killed_vision_in_realtime_is_restarted_without_a_hold_and_the_run_completes() {
    let dir = scratch("restart-rt");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/certified.toml"),
    )
    .unwrap()
    .replace(
        "feature_age_limit_ms = 50.0",
        "feature_age_limit_ms = 1000.0",
    );
    let sc = dir.join("certified-1s.toml");
    std::fs::write(&sc, text).unwrap();
    let rep = dir.join("restart-rt.json");
    let live = start_realtime(
        &instance("restart-rt"),
        &[
            "--scenario".as_ref(),
            sc.as_os_str(),
            "--restart".as_ref(),
            "on-failure".as_ref(),
            "--report".as_ref(),
            rep.as_os_str(),
        ],
    );
    // Converged: 2 s into the run.
    live.progress(9);
    let mut live = live;
    // SAFETY: SIGKILL to a process of this test's run.
    unsafe { libc::kill(live.pids["vision"] as i32, libc::SIGKILL) };
    let status = crate::support::wait_bounded(&mut live.child);
    let v = report(&rep);
    assert_eq!(status.code(), Some(0), "{}", v["events"]);
    assert_eq!(v["completed"], true);
    assert_eq!(v["restarts"], 1);
    let ev = event(&v, "stage_died");
    assert_eq!(ev["restarted"], true);
    let resumed = ev["resumed_ms"].as_f64().expect("resumed_ms");
    assert!(resumed > 0.0 && resumed < 1000.0, "{resumed}");
    assert!(
        v["events"]
            .as_array()
            .unwrap()
            .iter()
            .all(|e| e["kind"] != "safe_hold"),
        "{}",
        v["events"]
    );
    // Inside R1 from its entry on: the gap is one of stale features, not
    // a departure (under the brake, ψ rose to about 1100 at the resume).
    let entered = v["psi"]["entered_r1_s"].as_f64().expect("entered R1");
    let changes = v["monitor"]["state_changes"].as_array().unwrap();
    assert!(
        changes
            .iter()
            .filter(|c| c["t_s"].as_f64().unwrap() > entered)
            .all(|c| c["state"] == "ok" || c["reason"] == "features invalid or stale"),
        "{changes:?}"
    );
}

#[test]
fn a_frozen_camera_is_no_measurement_and_a_long_freeze_holds_the_arm() {
    let dir = scratch("freeze");
    // 20 repeated frames: vision publishes them as invalid, the controller
    // holds over the gap, and one process and four agree to the bit.
    let (code, v, err) = run(
        &dir,
        "freeze20",
        &["--maneuver-time", "3", "--freeze-camera", "20@1000"],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(v["invalid_features"], 20, "{}", v["invalid_features"]);
    assert_eq!(v["frames_dropped"], 0);
    let sim = dir.join("sim.json");
    let out = vservo()
        .args([
            "sim",
            "--maneuver-time",
            "3",
            "--freeze-camera",
            "20@1000",
            "--report",
        ])
        .arg(&sim)
        .bounded_output()
        .unwrap();
    assert!(out.status.success());
    let s = report(&sim);
    assert_eq!(s["invalid_features"], 20);
    assert_eq!(s["trajectory_digest"], v["trajectory_digest"]);
    // Longer than the 50 ms feature-age limit: fault and safe hold.
    let (code, v, err) = run(
        &dir,
        "freeze100",
        &["--maneuver-time", "3", "--freeze-camera", "100@1000"],
    );
    assert_eq!(code, 3, "{err}");
    let reason = v["monitor"]["fault"]["reason"].as_str().unwrap();
    assert!(reason.contains("features lost"), "{reason}");
    assert!(!v["monitor"]["hold"].is_null());
}

#[test]
fn a_restarted_stage_runs_the_validated_scenario_not_the_file() {
    let dir = scratch("restart-file");
    let rep = dir.join("r.json");
    let file = dir.join("mine.toml");
    let text = "name = \"mine\"\n[master]\nmaneuver_time = 30.0\n[controller]\nlaw = \"full\"\n";
    std::fs::write(&file, text).unwrap();
    let mut live = start_run(
        "lockstep",
        &instance("rfile"),
        &[
            "--scenario".as_ref(),
            file.as_os_str(),
            "--restart".as_ref(),
            "on-failure".as_ref(),
            "--report".as_ref(),
            rep.as_os_str(),
        ],
    );
    // The user's file goes away mid-run; the restarted vision must not need it.
    std::fs::remove_file(&file).unwrap();
    // SAFETY: SIGKILL to a process of this test's run.
    unsafe { libc::kill(live.pids["vision"] as i32, libc::SIGKILL) };
    let status = crate::support::wait_bounded(&mut live.child);
    let v = report(&rep);
    assert_eq!(status.code(), Some(0), "{}", v["error"]);
    assert_eq!(v["restarts"], 1);
    assert_eq!(v["law"], "full");
    assert_eq!(event(&v, "stage_died")["restarted"], true);
    std::fs::write(&file, text).unwrap();
    let path = file.to_string_lossy().to_string();
    let sim = crate::support::sim_digest(&dir, "rfile", &["--scenario", &path]);
    assert_eq!(sim, v["trajectory_digest"]);
}

#[test]
fn a_killed_plant_is_restarted_from_its_last_state_and_the_run_equals_sim() {
    let dir = scratch("restart-plant");
    let rep = dir.join("r.json");
    let mut live = start_run(
        "lockstep",
        &instance("rplant"),
        &[
            "--restart".as_ref(),
            "on-failure".as_ref(),
            "--report".as_ref(),
            rep.as_os_str(),
        ],
    );
    // SAFETY: SIGKILL to a process of this test's run.
    unsafe { libc::kill(live.pids["plant"] as i32, libc::SIGKILL) };
    let status = crate::support::wait_bounded(&mut live.child);
    let v = report(&rep);
    assert_eq!(status.code(), Some(0), "{}", v["error"]);
    assert_eq!(v["completed"], true);
    assert_eq!(v["restarts"], 1);
    let ev = event(&v, "stage_died");
    assert_eq!(ev["stage"], "plant");
    assert_eq!(ev["restarted"], true);
    // The new plant went on from the state the old one published: in
    // lockstep the run is the one a single plant runs.
    let sim = crate::support::sim_digest(&dir, "rplant", &["--maneuver-time", "30"]);
    assert_eq!(sim, v["trajectory_digest"]);
}

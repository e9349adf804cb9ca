//! The four-process loop over real iceoryx2 shared memory: the supervisor
//! launches plant, vision and controller as processes of the real executable.

use crate::support::Bounded;
use std::io::{BufRead, BufReader};
use std::process::Stdio;

use crate::support::{alive, instance, report, scratch, vservo};

fn sim_digest(dir: &std::path::Path, args: &[&str]) -> serde_json::Value {
    let r = dir.join("sim.json");
    let mut all: Vec<&std::ffi::OsStr> = vec!["sim".as_ref()];
    all.extend(args.iter().map(std::ffi::OsStr::new));
    all.extend([std::ffi::OsStr::new("--report"), r.as_os_str()]);
    crate::support::vservo_succeeds(&all);
    report(&r)
}

use crate::support::run_vservo as run;

fn assert_all_exited(v: &serde_json::Value) {
    for p in v["processes"].as_array().expect("processes") {
        let pid = p["pid"].as_u64().unwrap() as u32;
        assert!(!alive(pid), "{} (pid {pid}) is still running", p["role"]);
    }
}

#[test]
fn lockstep_run_equals_the_in_process_sim() {
    let dir = scratch("lockstep");
    for args in [
        &[
            "--scenario",
            "paper",
            "--law",
            "full",
            "--maneuver-time",
            "5",
        ][..],
        &["--scenario", "certified", "--maneuver-time", "3"][..],
    ] {
        let sim = sim_digest(&dir, args);
        let (code, v, err) = run(&dir, "lock", args);
        assert_eq!(code, 0, "{err}");
        assert_eq!(v["mode"], "lockstep");
        assert_eq!(v["steps"], sim["steps"]);
        // Bit for bit: the digest folds in every state and torque.
        assert_eq!(v["trajectory_digest"], sim["trajectory_digest"], "{args:?}");
        assert_eq!(v["tip_error_mm"]["max"], sim["tip_error_mm"]["max"]);
        let procs = v["processes"].as_array().unwrap();
        assert_eq!(procs.len(), 3);
        assert!(procs.iter().all(|p| p["exit_code"] == 0), "{procs:?}");
        let steps = v["steps"].as_u64().unwrap();
        assert_eq!(v["messages"]["controller/torque"].as_u64(), Some(steps + 1));
        assert!(v["latency_us"]["p50"].as_f64().unwrap() > 0.0);
        // Every torque is taken in lockstep, and each leaves the controller
        // before it reaches the plant.
        let (out, loop_) = (&v["torque_out_us"], &v["latency_us"]);
        assert_eq!(out["count"], loop_["count"]);
        for q in ["p50", "p99", "max"] {
            assert!(
                out[q].as_f64().unwrap() <= loop_[q].as_f64().unwrap(),
                "{q}"
            );
        }
        assert_all_exited(&v);
    }
}

#[test]
fn lockstep_over_unix_sockets_equals_the_in_process_sim() {
    let dir = scratch("uds");
    let args = [
        "--scenario",
        "paper",
        "--law",
        "full",
        "--maneuver-time",
        "1",
    ];
    let sim = sim_digest(&dir, &args);
    let mut all = args.to_vec();
    all.extend(["--transport", "uds"]);
    let (code, v, err) = run(&dir, "uds", &all);
    assert_eq!(code, 0, "{err}");
    assert_eq!(v["transport"], "uds");
    assert_eq!(v["trajectory_digest"], sim["trajectory_digest"]);
    assert_all_exited(&v);
}

#[test]
fn realtime_run_accounts_for_every_step() {
    let dir = scratch("realtime");
    let (code, v, err) = run(
        &dir,
        "rt",
        &[
            "--mode",
            "realtime",
            "--maneuver-time",
            "1",
            "--law",
            "full",
            // Tests run side by side on two CPUs: no stall verdicts here.
            "--stall-ms",
            "2000",
        ],
    );
    // On a two-CPU machine shared with the other tests a realtime run may be
    // starved long enough for the monitor to hold the arm (exit 3): the
    // accounting below must hold either way.
    assert!(code == 0 || code == 3, "exit {code}: {err}");
    assert_eq!(v["mode"], "realtime");
    let steps = v["steps"].as_u64().unwrap();
    assert_eq!(steps, 3000);
    assert_eq!(v["messages"]["plant/state"].as_u64(), Some(steps + 1));
    // Each step's torque either arrived in time or was counted as a miss.
    let misses = v["deadline_misses"].as_u64().unwrap();
    let torques = v["messages"]["controller/torque"].as_u64().unwrap();
    assert!(
        torques + misses >= steps,
        "torques {torques} + misses {misses} < {steps}"
    );
    assert!(v["tick_lateness_us"]["count"].as_u64().unwrap() > steps);
    // The latency counts the torques taken in time; late ones are misses.
    let taken = v["latency_us"]["count"].as_u64().unwrap();
    assert!(taken + misses >= steps, "taken {taken} + misses {misses}");
    assert!(v["torque_out_us"]["count"].as_u64().unwrap() >= taken);
    assert_all_exited(&v);
}

#[test]
fn realtime_stages_run_at_the_priorities_asked_for() {
    let dir = scratch("rt-sched");
    let expect = if crate::support::fifo_permitted() {
        "fifo"
    } else {
        "other"
    };
    for (tag, prio) in [("sched-p40", 40), ("sched-p0", 0)] {
        let (code, v, err) = run(
            &dir,
            tag,
            &[
                "--mode",
                "realtime",
                "--maneuver-time",
                "0.2",
                "--rt-priority",
                &prio.to_string(),
                "--stall-ms",
                "2000",
            ],
        );
        assert!(code == 0 || code == 3, "exit {code}: {err}");
        let procs = v["processes"].as_array().unwrap();
        assert_eq!(procs.len(), 3);
        for p in procs {
            let (want, want_prio) = match (prio, expect) {
                (0, _) | (_, "other") => ("other", 0),
                _ if p["role"] == "plant" => ("fifo", prio + 2),
                _ => ("fifo", prio + 1),
            };
            assert_eq!(p["sched"], want, "{tag}: {p}");
            assert_eq!(p["rt_priority"], want_prio, "{tag}: {p}");
            // A real-time stage locks its memory: no page fault once the
            // loop is under way.
            if want == "fifo" {
                assert_eq!(p["page_faults"]["minor"], 0, "{tag}: {p}");
                assert_eq!(p["page_faults"]["major"], 0, "{tag}: {p}");
            } else {
                assert!(p["page_faults"]["minor"].is_u64(), "{tag}: {p}");
            }
        }
        let sup = if prio == 0 { "other" } else { expect };
        assert_eq!(v["sched"]["supervisor"], sup, "{tag}");
        assert_eq!(v["sched"]["requested_priority"], prio, "{tag}");
        if expect == "other" && prio > 0 {
            assert!(err.contains("SCHED_FIFO priority"), "no warning: {err}");
        }
    }
}

/// Ctrl-C, and the signals whose default action would end the supervisor
/// with no report and no hold (a closed terminal's SIGHUP, SIGUSR1; issue
/// 24, item 9): each stops the run as SIGTERM does.
#[test]
fn ctrl_c_mid_run_leaves_no_process_and_a_readable_recording() {
    for (sig, tag) in [
        (libc::SIGINT, "sigint"),
        (libc::SIGHUP, "sighup"),
        (libc::SIGUSR1, "sigusr1"),
    ] {
        interrupted_by(sig, tag);
    }
}

fn interrupted_by(sig: i32, tag: &str) {
    let dir = scratch(tag);
    let rec = dir.join("run.mcap");
    let rep = dir.join("run.json");
    let mut child = vservo()
        .args([
            "run",
            "--mode",
            "realtime",
            "--maneuver-time",
            "20",
            "--progress-every",
            "0.5",
            "--stall-ms",
            "2000",
        ])
        .args(["--instance", &instance(tag), "--record"])
        .arg(&rec)
        .arg("--report")
        .arg(&rep)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    // Mid-run: the supervisor reports progress every 0.5 s of the run.
    let started = lines
        .by_ref()
        .map_while(Result::ok)
        .any(|l| l.contains("step 500 of"));
    assert!(started, "the run never got going");
    // SAFETY: sending a signal to our own child.
    unsafe { libc::kill(child.id() as i32, sig) };
    let status = crate::support::wait_bounded(&mut child);
    assert_eq!(
        status.code(),
        Some(1),
        "{tag}: an interrupted run is not a completed one"
    );
    let v = report(&rep);
    assert_eq!(v["interrupted"], true, "{tag}");
    assert_all_exited(&v);
    let out = vservo().arg("inspect").arg(&rec).bounded_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for topic in [
        "/vservo/plant/state",
        "/vservo/controller/torque",
        "/vservo/camera/image",
        "/vservo/supervisor/events",
    ] {
        assert!(text.contains(topic), "{topic} missing in\n{text}");
    }
    // The recording holds every state the supervisor read; the plant may
    // have published one or two more before it stopped.
    let n = v["recording"]["messages"]["state"].as_u64().unwrap();
    assert!(n > 0 && n == v["messages_read"]["plant/state"].as_u64().unwrap());
    assert!(v["messages"]["plant/state"].as_u64().unwrap() >= n);
}

/// The stage shells' steady loops, on both arms: every allocation in them
/// is the one iceoryx2 0.10 makes for each sample it loans (a
/// reference-counted state, freed at the send), none is the shells' own.
#[test]
fn the_stage_shells_allocate_nothing_of_their_own_per_step() {
    let dir = scratch("allocs");
    for sc in ["paper", "puma560-3pt"] {
        let file = |role: &str| dir.join(format!("{sc}-{role}.json"));
        let extra: Vec<String> = ["plant", "vision", "controller"]
            .iter()
            .flat_map(|r| {
                let f = file(r);
                [
                    "--stage-args".to_string(),
                    format!("{r}=--alloc-report {}", f.display()),
                ]
            })
            .collect();
        let mut args = vec!["--scenario", sc, "--maneuver-time", "2"];
        args.extend(extra.iter().map(String::as_str));
        let (code, v, err) = run(&dir, &format!("allocs-{sc}"), &args);
        assert_eq!(code, 0, "{err}");
        let steps = v["steps"].as_u64().unwrap();
        // Loans per step: the plant's state, ground truth and frame; one
        // sample each from vision and the controller (beats come on top).
        for (role, per_step) in [("plant", 3), ("vision", 1), ("controller", 1)] {
            let w = report(&file(role));
            let (n, allocs, loans) = (
                w["steps"].as_u64().unwrap(),
                w["allocs"].as_u64().unwrap(),
                w["loans"].as_u64().unwrap(),
            );
            assert!(
                n + 20 >= steps && n <= steps,
                "{sc}/{role}: {w} of {steps} steps"
            );
            assert!(loans >= per_step * n, "{sc}/{role}: {w}");
            assert_eq!(
                allocs, loans,
                "{sc}/{role}: allocations besides iceoryx2's loans: {w}"
            );
        }
    }
}

#[test]
fn a_stage_that_fails_at_start_is_reported_by_name() {
    let dir = scratch("failstart");
    let out = vservo()
        .args([
            "run",
            "--maneuver-time",
            "1",
            "--instance",
            &instance("failstart"),
            "--stage-args",
            "controller=--fail-at-start",
        ])
        .bounded_output()
        .unwrap();
    let _ = dir;
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("stage controller exited") && err.contains("--fail-at-start"),
        "{err}"
    );
}

#[test]
fn two_instances_run_side_by_side() {
    let dir = scratch("parallel");
    let args = [
        "--scenario",
        "paper",
        "--maneuver-time",
        "2",
        "--law",
        "simplified",
    ];
    let sim = sim_digest(&dir, &args);
    let d1 = dir.clone();
    let a = std::thread::spawn(move || run(&d1, "para", &args));
    let (c2, v2, e2) = run(&dir, "parb", &args);
    let (c1, v1, e1) = a.join().unwrap();
    assert_eq!(c1, 0, "{e1}");
    assert_eq!(c2, 0, "{e2}");
    assert_ne!(v1["instance"], v2["instance"]);
    assert_eq!(v1["trajectory_digest"], sim["trajectory_digest"]);
    assert_eq!(v2["trajectory_digest"], sim["trajectory_digest"]);
}

#[test]
fn a_second_run_on_a_live_instance_is_refused_and_the_first_is_untouched() {
    let name = instance("owned");
    let mut live = crate::support::start_realtime(&name, &[]);
    let out = vservo()
        .args(["run", "--maneuver-time", "1", "--instance", &name])
        .bounded_output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "instance {name} is in use by pid {}",
            live.child.id()
        )),
        "{err}"
    );
    // The operator's log has it as a structured event.
    assert!(err.contains("event=\"instance_refused\""), "{err}");
    // The first run goes on: it still makes progress, then stops on SIGINT
    // as an interrupted run (exit 1), not a dead one.
    live.progress(2);
    let st = std::process::Command::new("kill")
        .args(["-INT", &live.child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let status = crate::support::wait_bounded(&mut live.child);
    assert_eq!(status.code(), Some(1));
    // Its instance is free again.
    let out = vservo()
        .args(["run", "--maneuver-time", "0.5", "--instance", &name])
        .bounded_output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

//! A stage started by someone else (issue 14): `run --external vision`
//! waits for a vision process started by hand on the instance's services,
//! supervises it like its own, and computes the same run bit for bit; a
//! killed external stage ends the run in a safe hold.

use std::process::Stdio;

use crate::support::{
    Bounded, event, instance, report, run_vservo, scratch, sim_digest, start_run, vservo,
    wait_bounded,
};

/// `vservo vision` started by hand on `inst` with the run's scenario and
/// maneuver time (it may start before the supervisor: the services are
/// opened or created with the same settings).
fn hand_started_vision(inst: &str, scenario: &str, maneuver: &str) -> std::process::Child {
    let args = [
        "--scenario",
        scenario,
        "--maneuver-time",
        maneuver,
        "--spin-us",
        "200",
    ];
    hand_started("vision", inst, &args)
}

#[test]
fn an_external_vision_stage_runs_the_loop_as_its_own_would() {
    let dir = scratch("external");
    for sc in ["paper", "certified"] {
        let name = format!("external-{sc}");
        let inst = instance(&name);
        let mut vision = hand_started_vision(&inst, sc, "1");
        let args = ["--scenario", sc, "--maneuver-time", "1"];
        let want = sim_digest(&dir, &name, &args);
        let mut run_args = args.to_vec();
        run_args.extend(["--external", "vision"]);
        let (code, v, err) = run_vservo(&dir, &name, &run_args);
        let status = wait_bounded(&mut vision);
        assert_eq!(code, 0, "{err}");
        assert!(status.success(), "the external vision left cleanly");
        assert_eq!(v["trajectory_digest"], want, "{sc}");
        let p = process(&v, "vision");
        assert_eq!(p["external"], true);
        assert_eq!(p["pid"], vision.id());
        assert_eq!(p["exit_code"], 0);
        for p in v["processes"].as_array().unwrap() {
            if p["role"] != "vision" {
                assert_eq!(p["external"], false);
            }
        }
    }
    let bad = vservo()
        .args(["run", "--external", "camera"])
        .bounded_output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--external"));
}

#[test]
fn a_killed_external_stage_ends_the_run_in_a_safe_hold() {
    let dir = scratch("external-kill");
    let inst = instance("external-kill");
    // start_run runs a 30 s maneuver.
    let mut vision = hand_started_vision(&inst, "certified", "30");
    let rep = dir.join("r.json");
    let extra: Vec<&std::ffi::OsStr> = [
        "--scenario".as_ref(),
        "certified".as_ref(),
        "--external".as_ref(),
        "vision".as_ref(),
        "--report".as_ref(),
        rep.as_os_str(),
    ]
    .to_vec();
    let mut run = start_run("lockstep", &inst, &extra);
    vision.kill().unwrap();
    let _ = vision.wait();
    let status = wait_bounded(&mut run.child);
    assert_eq!(status.code(), Some(3), "a dead stage ends in a safe hold");
    let v = report(&rep);
    let died = event(&v, "stage_died");
    assert_eq!(died["stage"], "vision");
    assert!(died["detection_ms"].as_f64().unwrap() >= 0.0);
    let hold = &v["monitor"]["hold"];
    assert!(
        hold["reason"].as_str().unwrap().contains("a stage died"),
        "{hold}"
    );
}

/// The Python vision stage of `examples/python/` (iceoryx2 and numpy from
/// PyPI, in a venv made once under the build's scratch folder) in the
/// vision role of a lockstep run.
#[test]
fn the_python_vision_stage_computes_the_run_rust_vision_does() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let req = root.join("examples/python/requirements.txt");
    let py = crate::support::python_venv("py-vision", &["-r", req.to_str().unwrap()]);
    let dir = scratch("python-vision");
    for sc in ["paper", "certified"] {
        let name = format!("py-{sc}");
        let inst = instance(&name);
        let mut vision = std::process::Command::new(&py)
            .arg(root.join("examples/python/vision.py"))
            .args(["--instance", &inst])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("starting examples/python/vision.py");
        let args = ["--scenario", sc, "--maneuver-time", "1"];
        let (_, sim, _) = crate::support::sim_report(&dir, &name, &args);
        let mut run_args = args.to_vec();
        run_args.extend(["--external", "vision", "--stall-ms", "5000"]);
        let (code, v, err) = run_vservo(&dir, &name, &run_args);
        let status = wait_bounded(&mut vision);
        assert_eq!(code, 0, "{err}");
        assert!(status.success(), "vision.py left cleanly");
        let p = process(&v, "vision");
        assert_eq!(
            (&p["external"], &p["pid"]),
            (&true.into(), &vision.id().into())
        );
        // Noise-free frames weigh each pixel by a whole grey level, so the
        // centroid sums are exact in any order: numpy's features are Rust's
        // to the bit, and so is the whole run.
        assert_eq!(v["trajectory_digest"], sim["trajectory_digest"], "{sc}");
        for k in ["max", "rms"] {
            let (a, b) = (
                v["tip_error_mm"][k].as_f64().unwrap(),
                sim["tip_error_mm"][k].as_f64().unwrap(),
            );
            assert!(
                (a - b).abs() <= 0.01 * b,
                "{sc} tip error {k}: {a} against {b}"
            );
        }
    }
    // A stage that declares two fields of Features the other way round is
    // refused by name before the run starts, not read crossed.
    let inst = instance("py-swapped");
    let mut vision = std::process::Command::new(&py)
        .arg(root.join("examples/python/vision.py"))
        .args(["--instance", &inst, "--swap-fields"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starting examples/python/vision.py");
    let run_args = [
        "--scenario",
        "paper",
        "--maneuver-time",
        "1",
        "--external",
        "vision",
    ];
    let says = [
        "lays out Features (expected step at 0 (8 bytes)",
        "valid at 168 (4 bytes), blobs at 172 (4 bytes)",
    ];
    refused(&mut vision, &inst, &run_args, &says);
}

/// The report's entry for the process of `role`.
fn process<'a>(report: &'a serde_json::Value, role: &str) -> &'a serde_json::Value {
    report["processes"]
        .as_array()
        .expect("processes in the report")
        .iter()
        .find(|p| p["role"] == role)
        .unwrap_or_else(|| panic!("no {role} in {}", report["processes"]))
}

/// `vservo ROLE --instance INST ARGS` started by hand, quietly.
fn hand_started(role: &str, inst: &str, args: &[&str]) -> std::process::Child {
    vservo()
        .args([role, "--instance", inst])
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starting a stage by hand")
}

/// Runs `vservo run RUN_ARGS --instance INST` beside the already started
/// `stage` and checks that it is refused (exit 1) with a message holding
/// every one of `says`.
fn refused(stage: &mut std::process::Child, inst: &str, run_args: &[&str], says: &[&str]) {
    let out = vservo()
        .arg("run")
        .args(run_args)
        .args(["--instance", inst])
        .bounded_output()
        .unwrap();
    let _ = wait_bounded(stage);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(says.iter().all(|s| err.contains(s)), "{err}");
}

#[test]
fn an_external_plant_must_run_the_runs_scenario() {
    let dir = scratch("external-plant");
    let args = ["--scenario", "paper", "--maneuver-time", "1"];
    let want = sim_digest(&dir, "ext-plant", &args);
    // Started with the run's scenario and overrides: the run equals sim.
    let mut plant = hand_started("plant", &instance("ext-plant"), &args);
    let mut run_args = args.to_vec();
    run_args.extend(["--external", "plant"]);
    let (code, v, err) = run_vservo(&dir, "ext-plant", &run_args);
    assert!(wait_bounded(&mut plant).success());
    assert_eq!(code, 0, "{err}");
    assert_eq!(v["trajectory_digest"], want);
    // Started without the run's --maneuver-time it would move the MASTER
    // along another trajectory: refused before the run starts.
    let inst = instance("ext-plant-wrong");
    let mut plant = hand_started("plant", &inst, &["--scenario", "paper"]);
    let says = ["stage plant", "runs another scenario than the run's"];
    refused(&mut plant, &inst, &run_args, &says);
    // A controller started without the run's --law would run another law.
    let inst = instance("ext-controller-law");
    let mut controller = hand_started("controller", &inst, &args);
    let mut run_args = args.to_vec();
    run_args.extend(["--law", "full", "--external", "controller"]);
    let says = ["stage controller", "another scenario"];
    refused(&mut controller, &inst, &run_args, &says);
}

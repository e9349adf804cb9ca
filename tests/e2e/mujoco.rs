//! The arms as MuJoCo sees them, and MuJoCo as the run's plant.
//! `vservo model --mjcf` writes each built-in scenario's arm as MJCF; MuJoCo
//! (PyPI, in a venv made once under the build's scratch folder) loads it,
//! and its M (`mj_fullM`), C q̇ and g (`qfrc_bias`) and camera pose at five
//! states equal `vservo model`'s. `examples/mujoco/plant.py` then joins
//! `vservo run --external plant` in lockstep, and is supervised as any
//! external stage.

use std::ffi::OsStr;
use std::process::Stdio;

use crate::support::{Bounded, assert_success, instance, report, scratch, vservo};

/// The venv of `examples/mujoco/requirements.txt`, made once per build folder.
pub fn mujoco_venv() -> std::path::PathBuf {
    let req = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/mujoco/requirements.txt"
    );
    crate::support::python_venv("py-mujoco", &["-r", req])
}

/// `examples/mujoco/plant.py` in `mode` for the run `inst` of `scenario`
/// (its MJCF written into `dir` first), its stderr kept.
fn mujoco_plant(
    dir: &std::path::Path,
    scenario: &OsStr,
    inst: &str,
    mode: &str,
) -> std::process::Child {
    let xml = dir.join(format!("{inst}.xml"));
    let out = vservo()
        .args(["model", "--scenario"])
        .arg(scenario)
        .arg("--mjcf")
        .arg(&xml)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    std::process::Command::new(mujoco_venv())
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/mujoco/plant.py"
        ))
        .args(["--instance", inst, "--mode", mode, "--mjcf"])
        .arg(&xml)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting examples/mujoco/plant.py")
}

/// `vservo run` of `scenario` in `mode` with the plant external (the MuJoCo
/// plant of [`mujoco_plant`]), its report to `rep`, once it is under way.
fn run_beside_mujoco(
    mode: &str,
    maneuver: &str,
    inst: &str,
    scenario: &OsStr,
    rep: &std::path::Path,
) -> crate::support::LiveRun {
    crate::support::start_run_for(
        mode,
        maneuver,
        inst,
        &[
            "--scenario".as_ref(),
            scenario,
            "--external".as_ref(),
            "plant".as_ref(),
            "--report".as_ref(),
            rep.as_os_str(),
        ],
    )
}

/// Joint values spread over ±1.5 rad and rates over ±2 rad/s, from a fixed
/// recurrence so that the states are the same on every run.
fn states(n: usize, count: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut x = 0.2718_f64;
    let mut next = || {
        x = (x * 997.0 + 0.1234).fract();
        x
    };
    (0..count)
        .map(|_| {
            let q = (0..n).map(|_| 3.0 * next() - 1.5).collect();
            let qd = (0..n).map(|_| 4.0 * next() - 2.0).collect();
            (q, qd)
        })
        .collect()
}

fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.17e}"))
        .collect::<Vec<_>>()
        .join(",")
}

#[test]
fn every_arm_in_mujoco_has_vservo_s_dynamics_and_camera() {
    let py = mujoco_venv();
    let dir = scratch("mujoco");
    for sc in ["paper", "puma560-3pt", "ur5-3pt", "panda-3pt", "so101-3pt"] {
        let xml = dir.join(format!("{sc}.xml"));
        let start = dir.join(format!("{sc}-start.json"));
        let out = vservo()
            .args(["model", "--scenario", sc, "--mjcf"])
            .arg(&xml)
            .arg("--json")
            .arg(&start)
            .bounded_output()
            .unwrap();
        assert_success(&out);
        let mut seen = vec![report(&start)];
        let n = seen[0]["q"].as_array().unwrap().len();
        for (i, (q, qd)) in states(n, 4).iter().enumerate() {
            let f = dir.join(format!("{sc}-{i}.json"));
            let out = vservo()
                .args([
                    "model",
                    "--scenario",
                    sc,
                    "--q",
                    &list(q),
                    "--qd",
                    &list(qd),
                ])
                .arg("--json")
                .arg(&f)
                .bounded_output()
                .unwrap();
            assert_success(&out);
            seen.push(report(&f));
        }
        let all = dir.join(format!("{sc}-states.json"));
        std::fs::write(&all, serde_json::to_string(&seen).unwrap()).unwrap();
        let v = crate::support::python_json(
            &py,
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/tests/e2e/py/mujoco_dynamics.py"
            ),
            &[xml.display().to_string(), all.display().to_string()],
        );
        eprintln!("{sc}: {v}");
        assert_eq!(v["states"], 5, "{sc}: {v}");
        assert_eq!(v["nq"], n, "{sc}: {v}");
        for k in ["c", "g", "camera_pose"] {
            assert!(v[k].as_f64().unwrap() < 1e-12, "{sc}: {k}: {v}");
        }
        // The Puma's third link is given an inertia tensor no rigid body
        // has (Ixx + Izz = 0.0785 < Iyy = 0.086 kg m²); MuJoCo refuses it,
        // so the MJCF raises Ixx and Izz by 0.00375 kg m² each, and M
        // differs by that much. Every other arm's tensors are physical.
        let xml_text = std::fs::read_to_string(&xml).unwrap();
        if sc == "puma560-3pt" {
            let m = v["m_abs"].as_f64().unwrap();
            assert!((m - 0.00375).abs() < 1e-9, "{sc}: {v}");
            assert_eq!(xml_text.matches("raised to a physical one").count(), 2);
            assert!(xml_text.contains("link3's inertia"));
        } else if sc == "paper" {
            // The planar links are given about z only: raised about x and
            // y, about which they never turn.
            assert!(v["m"].as_f64().unwrap() < 1e-12, "{sc}: {v}");
        } else {
            assert!(v["m"].as_f64().unwrap() < 1e-12, "{sc}: {v}");
            assert!(!xml_text.contains("raised to a physical one"), "{sc}");
        }
    }
}

/// The MuJoCo plant in lockstep on `certified` and `puma560-3pt`: the run
/// completes, the report marks the plant external, the monitor watches it
/// under Theorem 2, ‖ψ‖ enters R1 and never leaves R2, and the errors are
/// vservo's own plant's within what the two simulators differ by
/// (docs/mujoco.md).
#[test]
fn the_mujoco_plant_runs_the_loop_in_lockstep() {
    let dir = scratch("mujoco-plant");
    // The Puma at T = 10 s, where its certificate gives R1 and R2; `paper`
    // has no certificate, so only the run itself is checked there.
    for (sc, t) in [("paper", "3"), ("certified", "3"), ("puma560-3pt", "10")] {
        let name = format!("mj-{sc}");
        let mut plant = mujoco_plant(&dir, sc.as_ref(), &instance(&name), "lockstep");
        let args = ["--scenario", sc, "--maneuver-time", t];
        let mut run_args = args.to_vec();
        run_args.extend(["--external", "plant", "--stall-ms", "5000"]);
        let (code, v, err) = crate::support::run_vservo(&dir, &name, &run_args);
        let status = crate::support::wait_bounded(&mut plant);
        assert_eq!(code, 0, "{sc}: {err}");
        assert!(status.success(), "{sc}: plant.py left cleanly");
        assert_eq!(v["completed"], true, "{sc}");
        let p = v["processes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["role"] == "plant")
            .unwrap();
        assert_eq!(p["external"], true, "{sc}: {p}");
        let m = &v["monitor"];
        assert_eq!(m["final_state"], "ok", "{sc}: {m}");
        if sc != "paper" {
            assert_eq!(m["guarantee"], "theorem-2", "{sc}: {m}");
            assert!(
                v["psi"]["entered_r1_s"].as_f64().is_some(),
                "{sc}: {}",
                v["psi"]
            );
            assert_eq!(v["psi"]["left_r2"], false, "{sc}: {}", v["psi"]);
        }
        let (_, own, _) = crate::support::sim_report(&dir, &format!("own-{sc}"), &args);
        let (a, b) = (
            v["tip_error_mm"]["max"].as_f64().unwrap(),
            own["tip_error_mm"]["max"].as_f64().unwrap(),
        );
        eprintln!(
            "{sc}: MuJoCo {}, vservo {}",
            v["tip_error_mm"], own["tip_error_mm"]
        );
        // The transient is the physics', the same in both to 1 %; the
        // steady error sits on the renderers' sub-pixel accuracy.
        assert!(
            (a - b).abs() <= 0.01 * b,
            "{sc}: tip error max {a} against {b}"
        );
        let fin = v["tip_error_mm"]["final"].as_f64().unwrap();
        assert!(fin < 0.1, "{sc}: final tip error {fin} mm");
    }
}

/// The MuJoCo plant killed with SIGKILL in the middle of a lockstep run: an
/// external plant that dies ends the run, exit 1 (no hold: the plant is what
/// holds), the `stage_died` event naming it with its detection time, and no
/// stage left behind (docs/wire.md, "The plant role", 5).
#[test]
fn a_killed_mujoco_plant_ends_the_run_and_leaves_no_stage_behind() {
    let dir = scratch("mujoco-kill");
    let inst = instance("mj-kill");
    let mut plant = mujoco_plant(&dir, "certified".as_ref(), &inst, "lockstep");
    let rep = dir.join("kill.json");
    let mut live = run_beside_mujoco("lockstep", "10", &inst, "certified".as_ref(), &rep);
    let pid = nix::unistd::Pid::from_raw(plant.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGKILL).unwrap();
    let _ = crate::support::wait_bounded(&mut plant);
    let status = crate::support::wait_bounded(&mut live.child);
    assert_eq!(status.code(), Some(1));
    let v = report(&rep);
    let ev = crate::support::event(&v, "stage_died");
    assert_eq!(ev["stage"], "plant", "{ev}");
    let ms = ev["detection_ms"].as_f64().unwrap();
    eprintln!(
        "plant killed at t = {} s, detected within {ms} ms",
        ev["t_s"]
    );
    assert!(ms < 1000.0, "{ev}");
    assert_eq!(v["completed"], false);
    assert!(v["error"].as_str().unwrap().contains("stage plant exited"));
    let events = v["events"].as_array().unwrap();
    assert!(
        events.iter().all(|e| e["kind"] != "safe_hold"),
        "{events:?}"
    );
    crate::support::assert_stages_gone(&v);
}

/// A stopped supervisor stops the arm on MuJoCo's plant too: in realtime
/// (at 100 Hz, which the Python plant keeps) `plant.py` holds the arm once
/// no status has come for 150 ms, and the supervisor, let run again,
/// reports the silence and ends in the safe hold (docs/wire.md, rule 4).
#[test]
fn a_stopped_supervisor_leaves_the_mujoco_plant_holding_the_arm() {
    use std::io::{BufRead, BufReader};
    let dir = scratch("mujoco-silent");
    let sc = dir.join("certified-100hz.toml");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/certified.toml"
    ))
    .unwrap();
    let slow = text.replacen("rate_hz = 1000.0", "rate_hz = 100.0", 1);
    assert_ne!(slow, text, "certified.toml sets run.rate_hz");
    std::fs::write(&sc, slow).unwrap();
    let inst = instance("mj-silent");
    let mut plant = mujoco_plant(&dir, sc.as_os_str(), &inst, "realtime");
    let (tx, said) = std::sync::mpsc::channel();
    let err = plant.stderr.take().unwrap();
    std::thread::spawn(move || {
        for l in BufReader::new(err).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    let rep = dir.join("silent.json");
    let mut live = run_beside_mujoco("realtime", "6", &inst, sc.as_os_str(), &rep);
    let sup = nix::unistd::Pid::from_raw(live.child.id() as i32);
    nix::sys::signal::kill(sup, nix::sys::signal::Signal::SIGSTOP).unwrap();
    let line = loop {
        let l = said
            .recv_timeout(std::time::Duration::from_secs(30))
            .expect("plant.py held the arm and said so");
        if l.contains("holding the arm") {
            break l;
        }
    };
    nix::sys::signal::kill(sup, nix::sys::signal::Signal::SIGCONT).unwrap();
    let status = crate::support::wait_bounded(&mut live.child);
    let _ = crate::support::wait_bounded(&mut plant);
    eprintln!("{line}");
    assert!(line.contains("(limit 150 ms)"), "{line}");
    assert_eq!(status.code(), Some(3), "the run ends in the safe hold");
    let v = report(&rep);
    let events = v["events"].as_array().unwrap();
    assert!(
        events.iter().any(|e| e["kind"] == "supervisor_silent"),
        "{events:?}"
    );
}

/// The MuJoCo plant stopped (SIGSTOP) in the middle of a lockstep run: the
/// loop stops advancing, the supervisor names the hung plant after its
/// stall limit and ends the run as a fault (docs/faults.md), exit 3.
#[test]
fn a_hung_mujoco_plant_is_named_by_the_stalled_loop() {
    let dir = scratch("mujoco-hung");
    let inst = instance("mj-hung");
    let mut plant = mujoco_plant(&dir, "certified".as_ref(), &inst, "lockstep");
    let rep = dir.join("hung.json");
    let mut live = run_beside_mujoco("lockstep", "10", &inst, "certified".as_ref(), &rep);
    let pid = nix::unistd::Pid::from_raw(plant.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGSTOP).unwrap();
    let status = crate::support::wait_bounded(&mut live.child);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGKILL).unwrap();
    let _ = crate::support::wait_bounded(&mut plant);
    let v = report(&rep);
    let ev = crate::support::event(&v, "stage_hung");
    eprintln!("exit {:?}: {ev}", status.code());
    assert_eq!(ev["stage"], "plant", "{ev}");
    assert!(ev["detection_ms"].as_f64().unwrap() >= 2000.0, "{ev}");
    assert_eq!(v["monitor"]["final_state"], "fault");
    assert_eq!(status.code(), Some(3));
}

//! A serial arm in the loop: the Puma 560 servoing on three moving points,
//! seen by the camera in pixels and extracted by the vision stage, in four
//! processes over iceoryx2 as in one, and its sweep of laws.

use crate::support::{
    Bounded, assert_stages_gone, assert_success, report, run_vservo, scratch, sim_report, vservo,
};

#[test]
fn the_puma_servos_in_four_processes_as_in_one_inside_the_certified_balls() {
    let dir = scratch("puma-run");
    // The scenario as built in (T = 10 s): its start lies between R1 and R2
    // (at T = 3 s the larger χ_M puts R1 above ‖ψ(0)‖).
    let args = ["--scenario", "puma560-3pt"];
    let (code, sim, err) = sim_report(&dir, "puma", &args);
    assert_eq!(code, Some(0), "{err}");
    let (code, run, err) = run_vservo(&dir, "puma-lockstep", &args);
    assert_eq!(code, 0, "{err}");
    assert_stages_gone(&run);
    assert_eq!(run["mode"], "lockstep");
    assert_eq!(run["steps"], sim["steps"]);
    // Bit for bit: the same stage cores, split into processes.
    assert_eq!(run["trajectory_digest"], sim["trajectory_digest"], "{err}");
    // The vision stage found the three dots in every frame.
    assert_eq!(run["invalid_features"], 0, "{run}");
    // Theorem 2 in six dimensions: the run starts between R1 and R2,
    // enters R1 and never reaches R2.
    let psi = &run["psi"];
    let (r1, r2) = (psi["r1"].as_f64().unwrap(), psi["r2"].as_f64().unwrap());
    let initial = psi["initial"].as_f64().unwrap();
    assert!(r1 < initial && initial < r2, "{psi}");
    assert!(psi["entered_r1_s"].as_f64().is_some(), "{psi}");
    assert!(psi["final"].as_f64().unwrap() < r1, "{psi}");
    assert_eq!(psi["left_r2"], false, "{psi}");
    assert_eq!(run["monitor"]["watches"], "lyapunov-ball");
    assert_eq!(run["monitor"]["final_state"], "ok", "{}", run["monitor"]);
    // Law (5) holds the camera within a tenth of a millimetre of its
    // desired pose on a target that moves 0.27 m in 10 s (0.044 mm measured).
    assert!(
        run["tip_error_mm"]["steady_max"].as_f64().unwrap() < 0.1,
        "{}",
        run["tip_error_mm"]
    );
}

#[test]
fn the_puma_sweep_puts_law_2_well_below_law_5_whose_error_grows_as_one_over_t_squared() {
    let dir = scratch("puma-sweep");
    let json = dir.join("sweep.json");
    let out = vservo()
        .args([
            "sweep",
            "--scenario",
            "puma560-3pt",
            "--laws",
            "full,simplified,ibvs",
            "--times",
            "3,1.5",
            "--json",
        ])
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    let v = report(&json);
    let steady = |law: &str, t: f64| -> f64 {
        v["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["law"] == law && r["maneuver_time_s"].as_f64() == Some(t))
            .unwrap_or_else(|| panic!("no row {law} T = {t}"))["tip_error_steady_max_mm"]
            .as_f64()
            .unwrap()
    };
    // The start offset dominates the max; the tracking error is the steady one.
    for t in [3.0, 1.5] {
        assert!(
            steady("full", t) < 0.25 * steady("simplified", t),
            "T = {t}: full {} simplified {}",
            steady("full", t),
            steady("simplified", t)
        );
        assert!(steady("simplified", t) < steady("ibvs", t));
    }
    // Halving T multiplies law (5)'s error by about four (the pixel floor
    // makes it a little less).
    let growth = steady("simplified", 1.5) / steady("simplified", 3.0);
    assert!((2.8..4.5).contains(&growth), "growth {growth}");
}

#[test]
fn what_a_serial_arm_does_not_run_is_refused_before_anything_starts() {
    let dir = scratch("puma-refuse");
    let rec = dir.join("r.mcap");
    for (args, says) in [
        (
            vec!["run", "--scenario", "puma560-3pt", "--law", "task-ct"],
            "--law: task-ct",
        ),
        (
            vec![
                "sweep",
                "--scenario",
                "puma560-3pt",
                "--laws",
                "full,task-ct",
            ],
            "--law: task-ct",
        ),
        (
            vec![
                "run",
                "--scenario",
                "puma560-3pt",
                "--record",
                rec.to_str().unwrap(),
            ],
            "--record and --plot",
        ),
        (
            vec!["sim", "--scenario", "puma560-3pt", "--plot", "x.svg"],
            "--record and --plot",
        ),
    ] {
        let out = vservo().args(&args).bounded_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    assert!(!rec.exists());
}

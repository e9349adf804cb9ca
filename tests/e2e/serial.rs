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
    // Assumptions 4 (the state bound) and 5 hold on the Puma's true motion
    // at every step they were checked.
    let v = &run["monitor"]["violations"];
    assert_eq!(v["checked_steps"], 12001, "{v}");
    assert_eq!(v["assumption4_state_bound"], 0, "{v}");
    assert_eq!(v["assumption5"], 0, "{v}");
    assert_eq!(run["monitor"]["final_state"], "ok", "{}", run["monitor"]);
    // Law (5) holds the camera within a tenth of a millimetre of its
    // desired pose on a target that moves 0.27 m in 10 s (0.044 mm measured).
    assert!(
        run["tip_error_mm"]["steady_max"].as_f64().unwrap() < 0.1,
        "{}",
        run["tip_error_mm"]
    );
}

/// Runs `vservo sweep ARGS --json` and reads its rows back.
fn sweep(dir: &std::path::Path, args: &[&str]) -> serde_json::Value {
    let json = dir.join("sweep.json");
    let out = vservo()
        .arg("sweep")
        .args(args)
        .arg("--json")
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    report(&json)
}

/// The steady tip error (mm) of the first row that `pick` takes.
fn steady(v: &serde_json::Value, pick: impl Fn(&serde_json::Value) -> bool) -> f64 {
    v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| pick(r))
        .unwrap_or_else(|| panic!("no such row in {v}"))["tip_error_steady_max_mm"]
        .as_f64()
        .unwrap()
}

#[test]
fn the_puma_sweep_puts_law_2_well_below_law_5_whose_error_grows_as_one_over_t_squared() {
    let dir = scratch("puma-sweep");
    let v = sweep(
        &dir,
        &[
            "--scenario",
            "puma560-3pt",
            "--laws",
            "full,simplified",
            "--times",
            "3,1.5",
        ],
    );
    let steady = |law: &str, t: f64| {
        steady(&v, |r| {
            r["law"] == law && r["maneuver_time_s"].as_f64() == Some(t)
        })
    };
    // The start offset dominates the max; the tracking error is the steady one.
    for t in [3.0, 1.5] {
        assert!(
            steady("full", t) < 0.25 * steady("simplified", t),
            "T = {t}: full {} simplified {}",
            steady("full", t),
            steady("simplified", t)
        );
    }
    // Halving T multiplies law (5)'s error by about four (the pixel floor
    // makes it a little less).
    let growth = steady("simplified", 1.5) / steady("simplified", 3.0);
    assert!((2.8..4.5).contains(&growth), "growth {growth}");
}

#[test]
fn task_space_computed_torque_tracks_exactly_with_exact_kinematics_and_not_with_a_calibration_error()
 {
    let dir = scratch("puma-task-ct");
    let v = sweep(
        &dir,
        &[
            "--scenario",
            "puma560-3pt",
            "--laws",
            "task-ct",
            "--times",
            "10",
            "--vary",
            "controller.task_ct_length_error=0,0.1",
        ],
    );
    let steady = |err: f64| {
        steady(&v, |r| {
            r["controller.task_ct_length_error"].as_f64() == Some(err)
        })
    };
    // Its reference is exact: with the true kinematics the camera rides
    // on its desired pose; links 10 % long put it centimetres off.
    assert!(steady(0.0) < 0.01, "exact kinematics: {} mm", steady(0.0));
    assert!(steady(0.1) > 10.0, "10 % length error: {} mm", steady(0.1));
    assert_eq!(v["rows"][0]["target_motion"], "oracle");
}

#[test]
fn a_serial_arm_s_plot_has_its_joints_points_and_balls() {
    let dir = scratch("puma-plot");
    let (svg, png) = (dir.join("p.svg"), dir.join("p.png"));
    for (p, mode) in [(&svg, "sim"), (&png, "run")] {
        let mut cmd = vservo();
        // At T = 10 s, where the certificate gives R1 and R2.
        cmd.args([mode, "--scenario", "puma560-3pt"])
            .arg("--plot")
            .arg(p);
        if mode == "run" {
            cmd.args(["--instance", &crate::support::instance("pumaplot")]);
        }
        let out = cmd.bounded_output().unwrap();
        assert_success(&out);
    }
    let text = std::fs::read_to_string(&svg).unwrap();
    // Three points on the image plane, each zoomed, ‖ψ‖ against R1 and R2
    // (the nominal balls: a serial arm's are not widened), J_R's
    // condition, six feature error components and three depths.
    for s in [
        "point 3, zoomed",
        "R1 = ",
        "R2 = ",
        "(nominal)",
        "cond(J_R)",
        "image plane",
        "y3",
        "Z3 desired",
    ] {
        assert!(text.contains(s), "no {s} in the plot");
    }
    assert!(!text.contains("point 4") && !text.contains("Z4"));
    // Six joints on their page, each with the gravity it holds.
    let joints = std::fs::read_to_string(dir.join("p-joints.svg")).unwrap();
    for s in ["τ6", "g6(q)", "dq6/dt"] {
        assert!(joints.contains(s), "no {s} on the joints' page");
    }
    assert!(!joints.contains("τ7"));
    assert!(dir.join("p-joints.png").exists());
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}

/// The Puma with joint 3's lower limit moved to just past where the moving
/// target pulls it (−180.3°; the joint reaches −180.4° unhindered): the
/// monitor warns inside `supervisor.joint_limit_warn`, holds inside
/// `joint_limit_hold`, before the stop, in one process and in four, and the
/// gravity-compensated hold keeps the joint off the stop. With the hold off
/// (`alarm-only`) the joint rides its stop instead.
#[test]
fn a_joint_pulled_into_its_limit_is_held_before_the_stop() {
    let dir = scratch("joint-limit");
    let src = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/puma560-3pt.toml"),
    )
    .unwrap();
    let narrowed = src.replace("limits = [-225.0, 45.0]", "limits = [-180.3, 45.0]");
    assert_ne!(narrowed, src);
    let write = |name: &str, policy: &str| {
        let path = dir.join(name);
        let text = format!(
            "{narrowed}\n[supervisor]\npolicy = \"{policy}\"\njoint_limit_warn = 0.2\njoint_limit_hold = 0.1\n"
        );
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_string()
    };
    let held = write("held.toml", "hold");
    let (code, sim, err) = sim_report(&dir, "held", &["--scenario", &held]);
    assert_eq!(code, Some(3), "{err}");
    let watch = &sim["monitor"]["joint_limits"];
    let (warn, hold) = (&watch["first_warn"], &watch["at_hold"]);
    assert_eq!(
        (warn["joint"].as_u64(), hold["joint"].as_u64()),
        (Some(3), Some(3)),
        "{watch}"
    );
    assert!(warn["t_s"].as_f64() < hold["t_s"].as_f64(), "{watch}");
    let at = hold["margin"].as_f64().unwrap();
    assert!(at > 0.0 && at < 0.1f64.to_radians(), "{watch}");
    assert_eq!(sim["monitor"]["hold"]["t_s"], hold["t_s"]);
    assert_eq!(
        sim["joint_stop_contacts"],
        serde_json::json!([0, 0, 0, 0, 0, 0])
    );
    // Four processes: the same warning and hold at the same step.
    let (code, run, err) = run_vservo(&dir, "joint-limit", &["--scenario", &held]);
    assert_eq!(code, 3, "{err}");
    assert_stages_gone(&run);
    assert_eq!(run["monitor"]["joint_limits"], *watch);
    // Unheld, the joint reaches its stop and stays on it.
    let free = write("free.toml", "alarm-only");
    let (code, sim, err) = sim_report(&dir, "free", &["--scenario", &free]);
    assert_eq!(code, Some(0), "{err}");
    let contacts = sim["joint_stop_contacts"].as_array().unwrap();
    assert!(contacts[2].as_u64().unwrap() > 100, "{contacts:?}");
    assert_eq!(sim["joint_limit_margin"][2].as_f64(), Some(0.0));
}

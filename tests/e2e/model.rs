//! `vservo model` against an independent implementation: Corke's robotics
//! toolbox (roboticstoolbox-python from PyPI, in a venv made once under the
//! build's scratch folder) computes the Puma 560's M, C q̇, g and flange pose
//! at the same states.

use crate::support::{Bounded, assert_success, report, scratch, vservo};

/// The venv with Corke's toolbox, made once per build folder.
fn toolbox_venv() -> std::path::PathBuf {
    crate::support::python_venv(
        "py-rtb",
        &[
            "roboticstoolbox-python==1.5.0",
            "spatialmath-python==1.1.19",
            "numpy==2.4.6",
            "scipy==1.17.1",
        ],
    )
}

#[test]
fn the_puma_560_is_the_robotics_toolbox_s() {
    let py = toolbox_venv();
    let dir = scratch("model");
    let states: [([f64; 6], [f64; 6]); 4] = [
        ([0.0; 6], [0.0; 6]),
        (
            [0.0, 0.8, 3.1, 0.0, 0.8, 0.0],
            [0.1, 0.2, -0.3, 0.4, 0.5, -0.6],
        ),
        (
            [0.3, -0.5, 0.2, 1.0, -0.4, 2.0],
            [-1.0, 0.5, 0.25, -0.75, 1.5, 0.3],
        ),
        (
            [-1.2, 1.9, -2.4, 2.8, 1.1, -0.9],
            [2.0, -1.5, 1.0, 3.0, -2.5, 0.7],
        ),
    ];
    let list = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
    let ours: Vec<serde_json::Value> = states
        .iter()
        .enumerate()
        .map(|(i, (q, qd))| {
            let json = dir.join(format!("state{i}.json"));
            let out = vservo()
                .args([
                    "model",
                    "--arm",
                    "puma560",
                    "--q",
                    &list(q),
                    "--qd",
                    &list(qd),
                ])
                .arg("--json")
                .arg(&json)
                .bounded_output()
                .unwrap();
            assert_success(&out);
            report(&json)
        })
        .collect();
    let input: Vec<serde_json::Value> = states
        .iter()
        .map(|(q, qd)| serde_json::json!({"q": q, "qd": qd}))
        .collect();
    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/e2e/py/puma_reference.py");
    let states_file = dir.join("states.json");
    std::fs::write(&states_file, serde_json::to_string(&input).unwrap()).unwrap();
    let out = std::process::Command::new(&py)
        .arg(script)
        .arg(&states_file)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    let theirs: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    fn flat(v: &serde_json::Value) -> Vec<f64> {
        match v {
            serde_json::Value::Array(a) => a.iter().flat_map(flat).collect(),
            x => vec![x.as_f64().expect("a number")],
        }
    }
    for (i, (a, b)) in ours.iter().zip(&theirs).enumerate() {
        for key in ["m", "c", "g", "flange_pose"] {
            let (x, y) = (flat(&a[key]), flat(&b[key]));
            assert_eq!(x.len(), y.len(), "{key} at state {i}");
            let scale = y.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for (u, v) in x.iter().zip(&y) {
                assert!(
                    (u - v).abs() <= 1e-10 * scale,
                    "{key} at state {i}: {u} against the toolbox's {v}"
                );
            }
        }
    }
    // A point on the camera's optical axis, half a metre out, is seen at
    // the principal point; one behind the camera is not seen.
    let pose = &ours[1]["flange_pose"];
    let at = |r: usize, c: usize| pose[r][c].as_f64().unwrap();
    let ahead: Vec<f64> = (0..3).map(|r| at(r, 3) + 0.5 * at(r, 2)).collect();
    let behind: Vec<f64> = (0..3).map(|r| at(r, 3) - 0.5 * at(r, 2)).collect();
    let json = dir.join("view.json");
    let (q, qd) = &states[1];
    let out = vservo()
        .args(["model", "--q", &list(q), "--qd", &list(qd), "--points"])
        .arg(list(&[ahead, behind].concat()))
        .arg("--json")
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    let view = report(&json);
    // Features are pixels from the principal point, ((W − 1)/2, (H − 1)/2).
    let f: Vec<f64> = flat(&view["features"]);
    assert!(f[0].abs() < 1e-9 && f[1].abs() < 1e-9, "{f:?}");
    let px: Vec<f64> = flat(&view["pixels"]);
    assert!(
        (px[0] - 319.5).abs() < 1e-9 && (px[1] - 239.5).abs() < 1e-9,
        "{px:?}"
    );
    assert_eq!(view["visible"], serde_json::json!([true, false]));
    assert_eq!(flat(&view["j_r"]).len(), 4 * 6);
    assert_eq!(flat(&view["j_t"]).len(), 4 * 6);
    // Bad input is refused before anything is computed.
    for (args, says) in [
        (&["model", "--q", "0,0"][..], "--q: expected 6 values"),
        (
            &["model", "--arm", "ur5", "--q", "0"][..],
            "--arm: expected puma560 or two-link",
        ),
        (
            &["model", "--q", "0,0,0,0,0,nan"][..],
            "--q: expected finite values",
        ),
    ] {
        let out = vservo().args(args).bounded_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(says), "{err}");
    }
}

/// Flattens nested JSON arrays of numbers.
fn flat(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(a) => a.iter().flat_map(flat).collect(),
        x => vec![x.as_f64().expect("a number")],
    }
}

/// Runs `vservo ARGS --json FILE` in `dir` and reads the JSON back, with stdout.
fn json_of(dir: &std::path::Path, name: &str, args: &[&str]) -> (serde_json::Value, String) {
    let json = dir.join(name);
    let out = vservo()
        .args(args)
        .arg("--json")
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    (
        report(&json),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

/// The joint limits `vservo model --json` gives for the Puma scenario are
/// the toolbox's qlim; it gives no velocity or torque limits.
fn assert_toolbox_limits(py: &std::path::Path, limits: &serde_json::Value) {
    // The joint limits are the toolbox's qlim; it gives no velocity or
    // torque limits.
    let qlim = std::process::Command::new(py)
        .args([
            "-c",
            "import json, roboticstoolbox as rtb; print(json.dumps(rtb.models.DH.Puma560().qlim.tolist()))",
        ])
        .bounded_output()
        .unwrap();
    assert_success(&qlim);
    let qlim: [Vec<f64>; 2] = serde_json::from_slice(&qlim.stdout).unwrap();
    for (key, want) in [("lower", &qlim[0]), ("upper", &qlim[1])] {
        let got = flat(&limits[key]);
        assert_eq!(got.len(), 6, "{limits}");
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g - w).abs() < 1e-12,
                "{key}: {got:?} against the toolbox's {want:?}"
            );
        }
    }
    assert_eq!(
        limits["velocity"],
        serde_json::Value::Array(vec![serde_json::Value::Null; 6])
    );
    assert_eq!(
        limits["effort"],
        serde_json::Value::Array(vec![serde_json::Value::Null; 6])
    );
}

#[test]
fn the_puma_scenario_is_the_robotics_toolbox_s_with_a_textbook_camera() {
    let py = toolbox_venv();
    let dir = scratch("model-scenario");
    // The built-in scenario with a hand–eye transform and a target frame
    // that are not the identity, so that the pose convention is checked too.
    let src = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/puma560-3pt.toml"),
    )
    .unwrap()
    .replace(
        "hand_eye = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
        "hand_eye = [0.01, -0.02, -0.03, 1.0, -0.8, 2.0]",
    )
    .replace(
        "pose = [1.05, -0.15005, 0.65748, 0.0, 0.0, 0.0]",
        "pose = [1.05, -0.15005, 0.65748, 1.5, -1.0, 2.0]",
    );
    assert!(src.contains("1.0, -0.8, 2.0") && src.contains("1.5, -1.0, 2.0"));
    let scenario = dir.join("puma-tilted.toml");
    std::fs::write(&scenario, src).unwrap();
    let list = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
    let states: [Option<([f64; 6], [f64; 6])>; 3] = [
        None,
        Some((
            [0.05, 0.75, 3.2, -0.1, 0.8, 0.3],
            [0.1, 0.2, -0.3, 0.4, 0.5, -0.6],
        )),
        Some((
            [-0.1, 0.85, 3.05, 0.2, 0.7, -0.2],
            [-1.0, 0.5, 0.25, -0.75, 1.5, 0.3],
        )),
    ];
    let ours: Vec<serde_json::Value> = states
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let json = dir.join(format!("state{i}.json"));
            let mut cmd = vservo();
            cmd.args(["model", "--scenario"]).arg(&scenario);
            if let Some((q, qd)) = s {
                cmd.args(["--q", &list(q), "--qd", &list(qd)]);
            }
            let out = cmd.arg("--json").arg(&json).bounded_output().unwrap();
            assert_success(&out);
            report(&json)
        })
        .collect();
    // The start is the scenario's q0 (deg), at rest: the toolbox's qn,
    // joint 3 at −180°, inside its limits.
    let q0: Vec<f64> = [0.0f64, 45.0, -180.0, 0.0, 45.0, 0.0]
        .iter()
        .map(|d| d.to_radians())
        .collect();
    assert_eq!(flat(&ours[0]["q"]), q0);
    assert_eq!(flat(&ours[0]["qd"]), vec![0.0; 6]);
    assert_eq!(ours[0]["n"], 6);
    assert_eq!(ours[0]["visible"], serde_json::json!([true, true, true]));
    assert_toolbox_limits(&py, &ours[0]["limits"]);
    let input: Vec<serde_json::Value> = ours
        .iter()
        .map(|o| serde_json::json!({"q": o["q"], "qd": o["qd"]}))
        .collect();
    let states_file = dir.join("states.json");
    std::fs::write(&states_file, serde_json::to_string(&input).unwrap()).unwrap();
    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/e2e/py/eye_reference.py");
    let out = std::process::Command::new(&py)
        .arg(script)
        .arg(&scenario)
        .arg(&states_file)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    let theirs: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(theirs.len(), ours.len());
    for (i, (a, b)) in ours.iter().zip(&theirs).enumerate() {
        for key in [
            "m",
            "c",
            "g",
            "flange_pose",
            "camera_pose",
            "features",
            "j_r",
            "j_t",
        ] {
            let (x, y) = (flat(&a[key]), flat(&b[key]));
            assert_eq!(x.len(), y.len(), "{key} at state {i}");
            let scale = y.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let worst = x
                .iter()
                .zip(&y)
                .fold(0.0f64, |m, (u, v)| m.max((u - v).abs() / scale));
            eprintln!("state {i} {key}: largest difference {worst:.2e} of the largest entry");
            for (u, v) in x.iter().zip(&y) {
                assert!(
                    (u - v).abs() <= 1e-10 * scale,
                    "{key} at state {i}: {u} against the toolbox's {v}"
                );
            }
        }
    }
    // Four points: f = 8 rows against 6 joints.
    let (four, stdout) = json_of(&dir, "four.json", &["model", "--scenario", "puma560-4pt"]);
    assert_eq!(flat(&four["j_r"]).len(), 8 * 6);
    assert_eq!(flat(&four["j_t"]).len(), 8 * 12);
    assert!(stdout.contains("f > n"));
    // The paper's planar scenario: the two-link arm and its planar camera.
    let (paper, _) = json_of(&dir, "paper.json", &["model", "--scenario", "paper"]);
    assert_eq!(paper["n"], 2);
    assert_eq!(flat(&paper["j_r"]).len(), 4 * 2);
    assert_eq!(flat(&paper["j_t"]).len(), 4 * 4);
    // Theorem 2 in six dimensions: three points certify, and the start lies
    // between R1 and R2; four points are refused by Assumption 3.
    let (c, _) = json_of(
        &dir,
        "cert3.json",
        &["certify", "--scenario", "puma560-3pt"],
    );
    assert_eq!(c["certified"], true, "{c}");
    assert_eq!((c["f"].as_u64(), c["n"].as_u64()), (Some(6), Some(6)));
    let (r1, r2, psi0) = (
        c["r1"].as_f64().unwrap(),
        c["r2"].as_f64().unwrap(),
        c["psi0"].as_f64().unwrap(),
    );
    assert!(r1 < psi0 && psi0 < r2, "{r1} {psi0} {r2}");
    let (c, _) = json_of(
        &dir,
        "cert4.json",
        &["certify", "--scenario", "puma560-4pt"],
    );
    assert_eq!(c["certified"], false);
    assert!(c["r1"].is_null() && c["r2"].is_null());
    let why = c["failed"].to_string();
    assert!(
        why.contains("Assumption 3") && why.contains("f = 8"),
        "{why}"
    );
    let out = vservo()
        .args(["model", "--scenario", "puma560-3pt", "--points", "0,0,1"])
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn the_puma_servos_on_three_points_in_one_process() {
    let dir = scratch("puma-sim");
    let a = report_of(&dir, "a.json", &["sim", "--scenario", "puma560-3pt"]);
    assert_eq!(a["law"], "simplified");
    assert_eq!(a["steps"], 12000, "{a}");
    // The start is 3.7 mm off the desired view; law (5) takes the camera
    // there and holds it on the moving target.
    let tip = &a["tip_error_mm"];
    assert!(tip["max"].as_f64().unwrap() > 3.0, "{tip}");
    assert!(tip["steady_max"].as_f64().unwrap() < 0.1, "{tip}");
    assert!(
        a["feature_error_px"]["final"].as_f64().unwrap() < 0.01,
        "{a}"
    );
    // It keeps every joint inside the toolbox's limits: joint 3, closest,
    // stays 44.6° from its upper stop.
    let margins = flat(&a["joint_limit_margin"]);
    assert_eq!(margins.len(), 6, "{a}");
    assert!(margins.iter().all(|m| *m > 0.5), "{margins:?} rad");
    // The same run again gives the same bits.
    let b = report_of(&dir, "b.json", &["sim", "--scenario", "puma560-3pt"]);
    assert_eq!(a["trajectory_digest"], b["trajectory_digest"]);
    // `ibvs` is one law file for both arms: with its feed-forward of the
    // estimated target velocity it tracks; the textbook law, its table
    // turning the feed-forward off, lags the moving target.
    let ibvs = report_of(
        &dir,
        "ibvs.json",
        &["sim", "--scenario", "puma560-3pt", "--law", "ibvs"],
    );
    let textbook = dir.join("textbook.toml");
    let src = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/puma560-3pt.toml"),
    )
    .unwrap();
    std::fs::write(
        &textbook,
        format!("{src}\n[controller.ibvs]\nfeedforward = false\n"),
    )
    .unwrap();
    let lagging = report_of(
        &dir,
        "textbook.json",
        &[
            "sim",
            "--scenario",
            textbook.to_str().unwrap(),
            "--law",
            "ibvs",
        ],
    );
    let with_ff = ibvs["tip_error_mm"]["steady_max"].as_f64().unwrap();
    let without = lagging["tip_error_mm"]["steady_max"].as_f64().unwrap();
    assert!(with_ff < 0.2, "{with_ff} mm");
    assert!(without > 10.0 * with_ff, "{without} against {with_ff} mm");
}

/// Runs `vservo ARGS --report FILE` in `dir` and reads the report back.
fn report_of(dir: &std::path::Path, name: &str, args: &[&str]) -> serde_json::Value {
    let json = dir.join(name);
    let out = vservo()
        .args(args)
        .arg("--report")
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    report(&json)
}

/// `ibvs-adaptive` is one law file on both arms: on `paper`, `certified`
/// and `puma560-3pt` its higher gain near the goal tracks the moving target
/// closer than `ibvs`'s constant λ, and `run` in lockstep equals `sim` on
/// the serial arm.
#[test]
fn the_adaptive_gain_ibvs_serves_both_arms() {
    let dir = scratch("ibvs-adaptive");
    for sc in ["paper", "certified", "puma560-3pt"] {
        let steady = |law: &str| {
            let r = report_of(
                &dir,
                &format!("{sc}-{law}.json"),
                &[
                    "sim",
                    "--scenario",
                    sc,
                    "--law",
                    law,
                    "--maneuver-time",
                    "5",
                ],
            );
            assert_eq!(r["law"], law);
            r["tip_error_mm"]["steady_max"].as_f64().unwrap()
        };
        let (adaptive, constant) = (steady("ibvs-adaptive"), steady("ibvs"));
        assert!(
            adaptive < 0.7 * constant,
            "{sc}: ibvs-adaptive {adaptive} mm, ibvs {constant} mm"
        );
    }
    let args = [
        "--scenario",
        "puma560-3pt",
        "--law",
        "ibvs-adaptive",
        "--maneuver-time",
        "1.5",
    ];
    let mut sim_args = vec!["sim"];
    sim_args.extend(args);
    let sim = report_of(&dir, "puma-sim.json", &sim_args);
    let (code, run, err) = crate::support::run_vservo(&dir, "ibvs-adaptive", &args);
    assert_eq!(code, 0, "{err}");
    assert_eq!(run["trajectory_digest"], sim["trajectory_digest"]);
}

/// The venv with Pinocchio and the robots it is written for, made once per
/// build folder.
fn pinocchio_venv() -> std::path::PathBuf {
    crate::support::python_venv("py-pin", &["pin==4.1.0", "example-robot-data==6.0.0"])
}

/// Each shipped URDF robot at 20 random states within its limits: M, c, g,
/// the tip's placement and its world Jacobian from `vservo model` against
/// Pinocchio's crba, rnea, computeGeneralizedGravity, framesForwardKinematics
/// and computeFrameJacobian on the same file, to 1e-9 relative; its limits
/// are the file's.
#[test]
fn the_urdf_robots_are_pinocchio_s() {
    let py = pinocchio_venv();
    let dir = scratch("model-urdf");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let script = root.join("tests/e2e/py/pinocchio_reference.py");
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:e}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    for (k, (scenario, file, tip, locked)) in [
        ("ur5-3pt", "ur5_robot.urdf", "tool0", &[][..]),
        (
            "panda-3pt",
            "panda.urdf",
            "panda_hand",
            &["panda_finger_joint1", "panda_finger_joint2"][..],
        ),
        (
            "so101-3pt",
            "so101.urdf",
            "gripper_frame_link",
            &["gripper"][..],
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let out = std::process::Command::new(&py)
            .arg(&script)
            .arg(root.join("scenarios/robots").join(file))
            .args([tip, "20", &(17 + k).to_string()])
            .bounded_output()
            .unwrap();
        assert_success(&out);
        let theirs: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(theirs["locked"], serde_json::json!(locked), "{scenario}");
        let mut worst = std::collections::BTreeMap::new();
        for (i, s) in theirs["states"].as_array().unwrap().iter().enumerate() {
            let (q, qd) = (flat(&s["q"]), flat(&s["qd"]));
            let (ours, _) = json_of(
                &dir,
                &format!("{scenario}-{i}.json"),
                &[
                    "model",
                    "--scenario",
                    scenario,
                    &format!("--q={}", list(&q)),
                    &format!("--qd={}", list(&qd)),
                ],
            );
            for (key, theirs_key) in [
                ("m", "m"),
                ("c", "c"),
                ("g", "g"),
                ("flange_pose", "tip"),
                ("flange_jacobian", "jacobian"),
            ] {
                let (x, y) = (flat(&ours[key]), flat(&s[theirs_key]));
                assert_eq!(x.len(), y.len(), "{scenario} {key}");
                let scale = y.iter().fold(1e-9f64, |m, v| m.max(v.abs()));
                let err = x
                    .iter()
                    .zip(&y)
                    .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()))
                    / scale;
                let w = worst.entry(key).or_insert(0.0f64);
                *w = w.max(err);
                assert!(
                    err <= 1e-9,
                    "{scenario} {key} at state {i}: relative error {err:e}\nours   {x:?}\nPinocchio {y:?}"
                );
            }
            if i == 0 {
                // The joints vservo holds off the chain are those Pinocchio
                // locked, each at zero.
                let held: Vec<_> = ours["urdf"]["held"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|h| {
                        assert_eq!(h["position"], 0.0, "{scenario} {h}");
                        h["joint"].as_str().unwrap().to_string()
                    })
                    .collect();
                assert_eq!(held, locked, "{scenario}");
                for key in ["lower", "upper", "velocity", "effort"] {
                    let want = flat(&theirs["limits"][key]);
                    let got = flat(&ours["limits"][key]);
                    assert_eq!(got, want, "{scenario} limits.{key}");
                }
            }
        }
        eprintln!("{scenario}: worst relative error over 20 states {worst:?}");
    }
}

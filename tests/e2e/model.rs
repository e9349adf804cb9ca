//! `vservo model` against an independent implementation: Corke's robotics
//! toolbox (roboticstoolbox-python from PyPI, in a venv made once under the
//! build's scratch folder) computes the Puma 560's M, C q̇, g and flange pose
//! at the same states.

use crate::support::{Bounded, assert_success, report, scratch, vservo};

#[test]
fn the_puma_560_is_the_robotics_toolbox_s() {
    let py = crate::support::python_venv(
        "py-rtb",
        &[
            "roboticstoolbox-python==1.5.0",
            "spatialmath-python==1.1.19",
            "numpy==2.4.6",
            "scipy==1.17.1",
        ],
    );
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
    let f: Vec<f64> = flat(&view["features"]);
    assert!(
        (f[0] - 320.0).abs() < 1e-9 && (f[1] - 240.0).abs() < 1e-9,
        "{f:?}"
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

//! The arms as MuJoCo sees them: `vservo model --mjcf` writes each built-in
//! scenario's arm as MJCF, MuJoCo (PyPI, in a venv made once under the
//! build's scratch folder) loads it, and its M (`mj_fullM`), C q̇ and g
//! (`qfrc_bias`) and camera pose at five states equal `vservo model`'s.

use crate::support::{Bounded, assert_success, report, scratch, vservo};

/// The venv with MuJoCo, made once per build folder.
pub fn mujoco_venv() -> std::path::PathBuf {
    crate::support::python_venv("py-mujoco", &["mujoco==4.2.0", "numpy==2.4.6"])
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

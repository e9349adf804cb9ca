//! The `vservo` executable's command line: help, reports, bad input.

use crate::support::Bounded;
use std::process::Command;

fn vservo() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vservo"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("vservo-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn help_lists_the_commands() {
    let out = vservo().arg("--help").bounded_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for cmd in ["sim", "sweep"] {
        assert!(text.contains(cmd), "--help lacks {cmd}: {text}");
    }
}

#[test]
fn sim_report_has_the_contract_keys() {
    let dir = tmp("report");
    let report = dir.join("r.json");
    let out = vservo()
        .args([
            "sim",
            "--scenario",
            "paper",
            "--law",
            "full",
            "--maneuver-time",
            "5",
            "--report",
        ])
        .arg(&report)
        .bounded_output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    for k in [
        "scenario",
        "law",
        "feature_set",
        "target_motion",
        "mode",
        "steps",
        "saturations",
        "steps_per_s",
    ] {
        assert!(v.get(k).is_some(), "report lacks {k}");
    }
    for k in ["max", "rms", "final", "steady_max"] {
        assert!(v["tip_error_mm"][k].is_number(), "tip_error_mm lacks {k}");
    }
    for k in ["max", "rms"] {
        assert!(v["feature_error_px"][k].is_number());
    }
    assert_eq!(v["mode"], "inprocess");
    assert_eq!(v["law"], "full");
    assert_eq!(v["steps"], 7000);
}

#[test]
fn scenario_with_unknown_key_exits_2_naming_it() {
    let dir = tmp("badkey");
    let f = dir.join("bad.toml");
    std::fs::write(
        &f,
        "name = \"bad\"\n[controller]\nbeta = 10.0\ngain_typo = 3.0\n",
    )
    .unwrap();
    let out = vservo()
        .args(["sim", "--scenario"])
        .arg(&f)
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("controller.gain_typo") && err.contains(":4"),
        "{err}"
    );
}

#[test]
fn out_of_range_value_and_unknown_name_exit_2() {
    let dir = tmp("range");
    let f = dir.join("neg.toml");
    std::fs::write(&f, "[arm]\nmasses = [-1.0, 2.0]\n").unwrap();
    let out = vservo()
        .args(["sim", "--scenario"])
        .arg(&f)
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("arm.masses"));
    let out = vservo()
        .args(["sim", "--scenario", "nonesuch"])
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("paper") && err.contains("certified"), "{err}");
    let out = vservo()
        .args(["sim", "--law", "bogus"])
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn sweep_writes_rows_and_a_plot() {
    let dir = tmp("sweep");
    let (json, svg) = (dir.join("s.json"), dir.join("s.svg"));
    let out = vservo()
        .args([
            "sweep",
            "--laws",
            "full,simplified",
            "--times",
            "10,5",
            "--json",
        ])
        .arg(&json)
        .arg("--plot")
        .arg(&svg)
        .bounded_output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    for r in rows {
        for k in [
            "law",
            "feature_set",
            "maneuver_time_s",
            "tip_error_max_mm",
            "tip_error_rms_mm",
            "tip_error_steady_max_mm",
        ] {
            assert!(r.get(k).is_some(), "row lacks {k}");
        }
    }
    let svg_text = std::fs::read_to_string(&svg).unwrap();
    assert!(svg_text.contains("<svg") && svg_text.contains("simplified"));
}

#[test]
fn certify_prints_and_writes_the_certificate() {
    let dir = tmp("certify");
    let json = dir.join("c.json");
    let out = vservo()
        .args(["certify", "--scenario", "certified", "--json"])
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("CERTIFIED") && text.contains("[pass] condition (11)"),
        "{text}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for k in [
        "sigma_rm",
        "gamma",
        "sigma_m",
        "sigma_tm",
        "chi_m",
        "nu",
        "hinf_norm",
        "hinf_peak_rad_s",
        "p_o",
        "riccati_residual",
        "p_o_eigenvalues",
        "beta_tilde",
        "rho",
        "cond11_threshold",
        "r1",
        "r2",
        "certified",
        "failed",
    ] {
        assert!(v.get(k).is_some(), "certificate lacks {k}");
    }
    for k in ["beta", "kappa01", "kappa02", "varsigma"] {
        assert!(v["inputs"][k].is_number());
    }
    assert_eq!(v["certified"], true);
    assert_eq!(v["p_o"].as_array().unwrap().len(), 4);
    let (r1, r2) = (v["r1"].as_f64().unwrap(), v["r2"].as_f64().unwrap());
    assert!(
        (7.0..10.0).contains(&r1) && (1.2e3..1.7e3).contains(&r2),
        "R1 {r1} R2 {r2}"
    );
    let out = vservo()
        .args(["certify", "--scenario", "paper", "--json"])
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["certified"], false);
    assert!(v["r1"].is_null() && v["r2"].is_null());
    assert!(!v["failed"].as_array().unwrap().is_empty());
}

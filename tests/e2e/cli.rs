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

/// docs/cli.md is the reference the command line itself prints: a flag
/// whose help changes without the file fails here.
#[test]
fn the_command_line_reference_is_current() {
    let out = vservo().arg("cli-reference").bounded_output().unwrap();
    assert!(out.status.success());
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cli.md");
    let file = std::fs::read_to_string(&path).unwrap();
    let now = String::from_utf8_lossy(&out.stdout);
    if file != now {
        let line = file
            .lines()
            .zip(now.lines())
            .position(|(a, b)| a != b)
            .map_or(file.lines().count().min(now.lines().count()), |i| i);
        panic!(
            "docs/cli.md is out of date from line {} on: run `cargo run --release -- cli-reference > docs/cli.md`",
            line + 1
        );
    }
}

/// docs/report.md is what `vservo report-schema` prints from the report
/// structs: a field added without the file fails here.
#[test]
fn the_report_schemas_are_current() {
    let out = vservo().arg("report-schema").bounded_output().unwrap();
    assert!(out.status.success());
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/report.md");
    let file = std::fs::read_to_string(&path).unwrap();
    assert!(
        file == String::from_utf8_lossy(&out.stdout),
        "docs/report.md is out of date: run `cargo run --release -- report-schema > docs/report.md`"
    );
}

/// Real reports of every kind hold the schemas docs/report.md gives:
/// `sim` on the two-link arm, a URDF arm and a faulting run, `certify`
/// certified and refused, a four-process `run`, `doctor`, `nodes`, and
/// `model` of the two-link arm, a URDF arm and a bare DH arm, checked by the
/// `jsonschema` package; none has a key the schema does not describe.
#[test]
fn real_reports_hold_their_schemas() {
    let dir = tmp("schemas");
    let py = crate::support::python_with_checkers();
    let p = |name: &str| dir.join(name).display().to_string();
    let mut reports: Vec<(&str, Vec<String>)> = vec![
        ("sim", vec![]),
        ("certify", vec![]),
        ("run", vec![]),
        ("doctor", vec![]),
        ("model", vec![]),
        ("nodes", vec![]),
    ];
    for (i, args) in [
        vec!["--scenario", "certified", "--maneuver-time", "2"],
        vec!["--scenario", "panda-3pt", "--maneuver-time", "1"],
        vec![
            "--scenario",
            "paper",
            "--maneuver-time",
            "1",
            "--inject-nan",
            "features@200",
        ],
    ]
    .into_iter()
    .enumerate()
    {
        let f = p(&format!("sim{i}.json"));
        let out = vservo()
            .arg("sim")
            .args(&args)
            .args(["--report", &f])
            .bounded_output()
            .unwrap();
        assert!(out.status.code().is_some(), "{args:?}");
        reports[0].1.push(f);
    }
    for (i, sc) in ["certified", "paper"].into_iter().enumerate() {
        let f = p(&format!("certify{i}.json"));
        vservo()
            .args(["certify", "--scenario", sc, "--json", &f])
            .bounded_output()
            .unwrap();
        reports[1].1.push(f);
    }
    let (code, _, err) = crate::support::run_vservo(
        &dir,
        "schemas-run",
        &["--scenario", "certified", "--maneuver-time", "1"],
    );
    assert_eq!(code, 0, "{err}");
    reports[2].1.push(p("schemas-run.json"));
    let f = p("doctor.json");
    let out = vservo()
        .args(["doctor", "--seconds", "0.05", "--json", &f])
        .bounded_output()
        .unwrap();
    assert!(matches!(out.status.code(), Some(0 | 1)), "doctor: {out:?}");
    reports[3].1.push(f);
    for (i, args) in [
        vec!["--scenario", "paper"],
        vec!["--scenario", "panda-3pt"],
        vec!["--arm", "puma560", "--q", "0,0.1,0.2,0,0.3,0"],
    ]
    .into_iter()
    .enumerate()
    {
        let f = p(&format!("model{i}.json"));
        let out = vservo()
            .arg("model")
            .args(&args)
            .args(["--json", &f])
            .bounded_output()
            .unwrap();
        crate::support::assert_success(&out);
        reports[4].1.push(f);
    }
    let out = vservo().arg("nodes").bounded_output().unwrap();
    crate::support::assert_success(&out);
    std::fs::write(p("nodes.json"), &out.stdout).unwrap();
    reports[5].1.push(p("nodes.json"));
    for (kind, files) in &reports {
        let schema = dir.join(format!("{kind}.schema.json"));
        let out = vservo()
            .args(["report-schema", "--json", kind])
            .bounded_output()
            .unwrap();
        std::fs::write(&schema, &out.stdout).unwrap();
        let mut args = vec![schema.display().to_string()];
        args.extend(files.iter().cloned());
        let v = crate::support::python_json(
            &py,
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/tests/e2e/py/validate_reports.py"
            ),
            &args,
        );
        assert_eq!(v["reports"], files.len(), "{kind}: {v}");
        assert_eq!(v["violations"], 0, "{kind}: {v}");
        assert_eq!(v["undescribed"], serde_json::json!([]), "{kind}: {v}");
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

/// Every input below once hung, panicked or ran (issue 11): each must exit 2
/// before any computation, naming what was wrong.
#[test]
fn hostile_inputs_exit_2_naming_the_field() {
    let dir = tmp("hostile");
    let files: &[(&str, &str)] = &[
        ("[master]\nq_f_deg = [inf, 30.0]\n", "master.q_f_deg"),
        ("[master]\nq_o_deg = [nan, 0]\n", "master.q_o_deg"),
        ("[run]\nsettle_time = 1e12\n", "run.settle_time"),
        ("[camera]\nwidth = 1921\n", "camera.width"),
        ("[camera]\nheight = 1081\n", "camera.height"),
        ("[camera]\nheight = 0\n", "camera.height"),
        ("[camera]\ndot_radius = 1000\n", "camera.dot_radius"),
        ("[arm]\nmasses = [2.0, 2.0, \"x\", nan]\n", "masses"),
        ("[arm]\nlengths = [0.4, 0.4, 0.4]\n", "lengths"),
        ("[arm]\nlengths = [1e-12, 1]\n", "arm.lengths"),
        ("[target]\nsegment_length = 10\n", "target.segment_length"),
        (
            "[slave]\ninitial_offset_deg = [nan, 0]\n",
            "slave.initial_offset_deg",
        ),
        (
            "[slave]\ninitial_velocity = [1e308, 0]\n",
            "slave.initial_velocity",
        ),
    ];
    for (i, (toml, key)) in files.iter().enumerate() {
        let f = dir.join(format!("bad{i}.toml"));
        std::fs::write(&f, toml).unwrap();
        let out = vservo()
            .args(["sim", "--scenario"])
            .arg(&f)
            .bounded_output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{toml:?}: {err}");
        assert!(err.contains(key), "{toml:?}: expected {key} in {err}");
    }
    let flags: &[(&[&str], &str)] = &[
        (&["sim", "--maneuver-time", "1e12"], "master.maneuver_time"),
        (&["sim", "--drop-frames", "-0.1"], "faults.drop_frames"),
        (
            &["sim", "--inject-nan", "state@999999999"],
            "faults.inject_nan",
        ),
        (&["run", "--ready-timeout", "1e300"], "--ready-timeout"),
        (&["run", "--ready-timeout", "nan"], "--ready-timeout"),
        (&["run", "--ready-timeout", "0"], "--ready-timeout"),
        (
            &["run", "--mode", "realtime", "--spin-us", "1500"],
            "--spin-us",
        ),
        (&["run", "--delay-us", "1000000"], "--delay-us"),
        (&["run", "--instance", "a/b"], "--instance"),
        (&["run", "--instance", "../../x"], "--instance"),
        (&["run", "--instance", ""], "--instance"),
        (&["run", "--instance", "ü"], "--instance"),
        (
            &["run", "--record-compression", "zip"],
            "--record-compression",
        ),
        (
            &["sim", "--record-compression", "gzip"],
            "--record-compression",
        ),
    ];
    for (args, key) in flags {
        let out = vservo().args(*args).bounded_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(key), "{args:?}: expected {key} in {err}");
    }
    // A huge file is refused by its size, before it is parsed.
    let f = dir.join("huge.toml");
    let mut big = String::from("[arm]\nmasses = [");
    big.push_str(&"2.0, ".repeat(300_000));
    big.push_str("2.0]\n");
    std::fs::write(&f, big).unwrap();
    let out = vservo()
        .args(["sim", "--scenario"])
        .arg(&f)
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("at most"));
}

#[test]
fn inspect_refuses_what_is_not_mcap_and_survives_corruption() {
    let dir = tmp("inspect");
    for (name, bytes) in [
        ("text.mcap", b"root:x:0:0:root:/root:/bin/bash\n".to_vec()),
        ("empty.mcap", Vec::new()),
        (
            "random.mcap",
            (0..4096u32)
                .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
                .collect(),
        ),
    ] {
        let f = dir.join(name);
        std::fs::write(&f, bytes).unwrap();
        let out = vservo().arg("inspect").arg(&f).bounded_output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{name}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("not an MCAP file"));
    }
    // A real recording with bytes flipped in its chunks and summary: read up
    // to the damage, never an abort.
    let rec = dir.join("r.mcap");
    let out = vservo()
        .args(["run", "--maneuver-time", "0.5", "--instance"])
        .arg(format!("insp{}", std::process::id()))
        .arg("--record")
        .arg(&rec)
        .bounded_output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let good = std::fs::read(&rec).unwrap();
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    for trial in 0..20 {
        let mut bad = good.clone();
        for _ in 0..2 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let i = 8 + (x as usize) % (bad.len() - 8);
            bad[i] ^= 0xff;
        }
        let f = dir.join(format!("bad{trial}.mcap"));
        std::fs::write(&f, bad).unwrap();
        let out = vservo().arg("inspect").arg(&f).bounded_output().unwrap();
        assert!(
            matches!(out.status.code(), Some(0) | Some(2)),
            "trial {trial}: {:?} {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn a_run_plot_is_svg_or_png_by_its_name_with_the_image_plane_and_torques() {
    let dir = tmp("plots");
    let (svg, png) = (dir.join("c.svg"), dir.join("c.png"));
    for p in [&svg, &png] {
        let out = vservo()
            .args([
                "sim",
                "--scenario",
                "certified",
                "--maneuver-time",
                "2",
                "--plot",
            ])
            .arg(p)
            .bounded_output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let text = std::fs::read_to_string(&svg).unwrap();
    for panel in [
        "run events",
        "image plane",
        "zoomed",
        "cond(J_R)",
        "‖ψ‖",
        "ξd − ξ (px)",
        "depth (m)",
        "(widened)",
    ] {
        assert!(text.contains(panel), "no {panel} panel");
    }
    // The joints' page beside it: one row per joint, torque and rate.
    let joints = std::fs::read_to_string(dir.join("c-joints.svg")).unwrap();
    for s in ["τ1", "τ2", "dq2/dt", "torque (N·m)"] {
        assert!(joints.contains(s), "no {s} on the joints' page");
    }
    assert!(!joints.contains("τ3"));
    assert!(dir.join("c-joints.png").exists());
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // 900 px wide, as the SVG.
    assert_eq!(u32::from_be_bytes(bytes[16..20].try_into().unwrap()), 900);
}

#[test]
fn a_varied_grid_sharded_in_three_and_merged_equals_the_whole_grid_row_for_row() {
    let dir = tmp("shards");
    let grid = [
        "sweep",
        "--laws",
        "simplified,full",
        "--times",
        "3",
        "--vary",
        "camera.noise_sigma=0,1",
        "--vary",
        "camera.dot_radius=3,4",
        "--json",
    ];
    let run = |args: &[&str], json: &std::path::Path| {
        let out = vservo().args(args).arg(json).bounded_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let whole = dir.join("whole.json");
    run(&grid, &whole);
    let mut shards = Vec::new();
    for k in 0..3 {
        let f = dir.join(format!("shard{k}.json"));
        let shard = format!("{k}/3");
        let mut args = grid.to_vec();
        args.pop();
        args.extend(["--shard", &shard, "--json"]);
        run(&args, &f);
        shards.push(f);
    }
    let merged = dir.join("merged.json");
    let out = vservo()
        .args(["sweep", "--merge"])
        .args(&shards)
        .arg("--json")
        .arg(&merged)
        .bounded_output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (w, m) = (read(&whole), read(&merged));
    assert_eq!(w["rows"].as_array().unwrap().len(), 8);
    assert_eq!(w["rows"], m["rows"]);
    // Each row carries the keys varied.
    assert_eq!(w["rows"][7]["camera.noise_sigma"], 1.0);
    assert_eq!(w["rows"][7]["camera.dot_radius"], 4.0);
    // A missing shard is refused, naming the first row it lacks.
    let out = vservo()
        .args(["sweep", "--merge"])
        .args(&shards[..2])
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is in no shard"));
    // A varied value the scenario cannot take is bad input, before any run.
    let out = vservo()
        .args(["sweep", "--vary", "camera.noise_sigma=-1"])
        .bounded_output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn doctor_reports_each_check_and_names_this_kernels_preemption_model() {
    let dir = tmp("doctor");
    let json = dir.join("d.json");
    // Another process under SCHED_FIFO (blocked in a sleep, so it takes no
    // CPU), for the doctor to name; skipped where the policy is refused.
    let mut rt = std::process::Command::new("chrt")
        .args(["-f", "7", "sleep", "30"])
        .spawn()
        .ok()
        .and_then(|mut c| {
            if under_fifo(c.id()) {
                return Some(c);
            }
            let _ = c.kill();
            let _ = c.wait();
            None
        });
    let out = vservo()
        .args(["doctor", "--seconds", "0.05", "--json"])
        .arg(&json)
        .bounded_output()
        .unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let fit = v["fit"].as_bool().unwrap();
    assert_eq!(out.status.code(), Some(if fit { 0 } else { 1 }));
    let checks = v["checks"].as_array().unwrap();
    let by = |n: &str| {
        checks
            .iter()
            .find(|c| c["name"] == n)
            .unwrap_or_else(|| panic!("no {n} check"))
    };
    for n in [
        "preemption",
        "clocksource",
        "cpu_governor",
        "transparent_hugepages",
        "rt_throttling",
        "sched_fifo",
        "memlock",
        "isolated_cpus",
        "smt_siblings",
        "timer_lateness",
        "other_rt_tasks",
    ] {
        let c = by(n);
        assert!(c["ok"].is_boolean() && c["advice"].is_string(), "{c}");
    }
    // Root holds CAP_IPC_LOCK: its memory locks whatever RLIMIT_MEMLOCK says.
    if nix::unistd::geteuid().is_root() {
        assert_eq!(by("memlock")["ok"], true, "{}", by("memlock"));
    }
    // One lateness line per CPU in the text, as in `per_cpu`.
    let text = String::from_utf8_lossy(&out.stdout);
    for c in v["per_cpu"].as_array().unwrap() {
        assert!(text.contains(&format!("CPU {}: p50", c["cpu"])), "{text}");
    }
    if let Some(child) = rt.as_mut() {
        let pid = child.id();
        let seen = v["rt_tasks"].as_array().unwrap().iter().any(|t| {
            t["pid"] == pid && t["policy"] == "fifo" && t["priority"] == 7 && t["cpu"].is_u64()
        });
        let _ = child.kill();
        let _ = child.wait();
        assert!(
            seen,
            "the SCHED_FIFO sleep {pid} is not in {}",
            v["rt_tasks"]
        );
    }
    // The clock source and the preemption model are what the kernel says.
    let cs = std::fs::read_to_string("/sys/devices/system/cpu/clocksource0/current_clocksource")
        .or_else(|_| {
            std::fs::read_to_string(
                "/sys/devices/system/clocksource/clocksource0/current_clocksource",
            )
        })
        .unwrap();
    assert_eq!(by("clocksource")["value"], cs.trim());
    if let Ok(o) = std::process::Command::new("dmesg").output() {
        let log = String::from_utf8_lossy(&o.stdout);
        if let Some(l) = log.lines().find(|l| l.contains("Dynamic Preempt:")) {
            let model = l.rsplit("Dynamic Preempt:").next().unwrap().trim();
            let got = by("preemption")["value"].as_str().unwrap();
            assert!(got.starts_with(model), "{got} vs the boot log's {model}");
        }
    }
    assert!(v["timer_lateness_us"]["p99"].as_f64().is_some());
}

/// Whether process `pid` runs under SCHED_FIFO, waiting up to 10 s for it
/// to get there (chrt sets the policy, then execs); false if it leaves
/// first (the policy refused).
fn under_fifo(pid: u32) -> bool {
    let t0 = std::time::Instant::now();
    while t0.elapsed() < std::time::Duration::from_secs(10) {
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            return false;
        };
        let f: Vec<&str> = stat
            .rsplit_once(')')
            .map_or("", |(_, r)| r)
            .split_whitespace()
            .collect();
        // Field 3 is state; policy is field 41, the state a zombie's `Z`.
        if f.first() == Some(&"Z") {
            return false;
        }
        if f.get(41 - 3) == Some(&"1") && f.get(40 - 3) == Some(&"7") {
            return true;
        }
        std::thread::yield_now();
    }
    false
}

/// A build without the cargo feature `zenoh` refuses the transport as bad
/// input, naming the build command that has it.
#[cfg(not(feature = "zenoh"))]
#[test]
fn zenoh_without_the_feature_names_the_build_that_has_it() {
    for args in [
        &["run", "--transport", "zenoh", "--instance", "no-zenoh"][..],
        &["vision", "--transport", "zenoh", "--instance", "no-zenoh"][..],
    ] {
        let out = vservo().args(args).bounded_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains("cargo build --release --features zenoh"),
            "{err}"
        );
    }
}

/// Output paths are checked before the run (issue 24, item 10): a missing
/// folder, an output that is the scenario it reads, two outputs on one
/// file, an output that is a folder, a sweep time past the hour and an
/// instance that would read as a flag are each exit 2 naming the flag, and
/// nothing is written.
#[test]
fn outputs_and_limits_are_checked_before_anything_runs() {
    let dir = tmp("outputs");
    let sc = dir.join("mine.toml");
    std::fs::write(&sc, "[master]\nmaneuver_time = 1.0\n").unwrap();
    let before = std::fs::read(&sc).unwrap();
    let missing = dir.join("no-such-folder").join("r.json");
    let same = dir.join("same.out");
    let s = sc.to_str().unwrap();
    for (cmd, args, says) in [
        (
            "sim",
            vec!["--report", missing.to_str().unwrap()],
            "does not exist",
        ),
        (
            "run",
            vec!["--plot", missing.to_str().unwrap()],
            "does not exist",
        ),
        ("sim", vec!["--record", s], "the same file as --scenario"),
        (
            "run",
            vec![
                "--record",
                same.to_str().unwrap(),
                "--report",
                same.to_str().unwrap(),
            ],
            "--report",
        ),
        (
            "sim",
            vec!["--report", dir.to_str().unwrap()],
            "is a folder",
        ),
    ] {
        let out = vservo()
            .arg(cmd)
            .args(["--scenario", s])
            .args(&args)
            .bounded_output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd} {args:?}: {err}");
        assert!(err.contains(says), "{cmd} {args:?}: {err}");
    }
    assert_eq!(
        std::fs::read(&sc).unwrap(),
        before,
        "the scenario is untouched"
    );
    assert!(!same.exists(), "nothing was written");
    for (args, says) in [
        (
            &["sweep", "--times", "3601", "--laws", "simplified"][..],
            "at most 3600",
        ),
        (&["sweep", "--times", "1e12"][..], "at most 3600"),
        (&["run", "--instance=-rf"][..], "not starting with -"),
        (&["run", "--ipc-group", "4294967295"][..], "(gid_t) -1"),
    ] {
        let out = vservo().args(args).bounded_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

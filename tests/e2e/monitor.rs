//! Theorem 2 tested empirically, and the safe hold when the guarantee is gone,
//! in one process and in four.

use crate::support::Bounded;
use crate::support::{instance, report, scratch, vservo};

fn check_certified(v: &serde_json::Value) {
    assert_eq!(v["certificate"]["certified"], true);
    let psi = &v["psi"];
    let (r1, r2) = (psi["r1"].as_f64().unwrap(), psi["r2"].as_f64().unwrap());
    let initial = psi["initial"].as_f64().unwrap();
    assert!(
        initial > r1 && initial < r2,
        "‖ψ(0)‖ = {initial} not in ({r1}, {r2})"
    );
    assert!(psi["max"].as_f64().unwrap() < r2, "left R2");
    let entered = psi["entered_r1_s"]
        .as_f64()
        .expect("ψ entered R1 and stayed");
    assert!(entered > 0.0 && entered < 2.0, "entered R1 at {entered} s");
    assert!(psi["final"].as_f64().unwrap() < r1);
    assert_eq!(v["monitor"]["final_state"], "ok");
    assert!(v["monitor"]["hold"].is_null());
    // The run starts 2° off the nominal path: the extremes widen to cover it,
    // which can only grow R1 and shrink R2, and still leave a bound.
    let env = &v["monitor"]["envelope"];
    assert!(env["widenings"].as_u64().unwrap() >= 1, "{env}");
    assert!(env["lost"].is_null(), "{env}");
    assert!(r1 >= psi["r1_nominal"].as_f64().unwrap());
    assert!(r2 <= psi["r2_nominal"].as_f64().unwrap());
    assert!(
        env["widened_to"]["sigma_rm"].as_f64().unwrap()
            < env["nominal"]["sigma_rm"].as_f64().unwrap()
    );
}

#[test]
fn certified_scenario_enters_r1_and_stays_in_sim_and_four_processes() {
    let dir = scratch("certified");
    let sim = dir.join("sim.json");
    crate::support::vservo_succeeds(&[
        "sim".as_ref(),
        "--scenario".as_ref(),
        "certified".as_ref(),
        "--report".as_ref(),
        sim.as_os_str(),
    ]);
    check_certified(&report(&sim));
    let run = dir.join("run.json");
    let out = vservo()
        .args([
            "run",
            "--scenario",
            "certified",
            "--instance",
            &instance("cert"),
            "--report",
        ])
        .arg(&run)
        .bounded_output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = report(&run);
    check_certified(&v);
    let sim = report(&sim);
    assert_eq!(v["psi"]["entered_r1_s"], sim["psi"]["entered_r1_s"]);
    assert_eq!(v["monitor"]["envelope"], sim["monitor"]["envelope"]);
}

#[test]
fn leaving_r2_ends_in_a_safe_hold_with_the_reason_recorded() {
    let dir = scratch("outside-r2");
    let sc = dir.join("far.toml");
    std::fs::write(
        &sc,
        "name = \"far\"\n[master]\nq_start_deg = [0.0, 120.0]\nq_o_deg = [0.0, 0.0]\nq_f_deg = [90.0, 0.0]\nmaneuver_time = 2.0\n\
         [controller]\nfeature_set = \"centroid\"\n[slave]\ninitial_offset_deg = [6.0, -6.0]\n",
    )
    .unwrap();
    let sim = dir.join("sim.json");
    let out = vservo()
        .arg("sim")
        .arg("--scenario")
        .arg(&sc)
        .arg("--report")
        .arg(&sim)
        .bounded_output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = report(&sim);
    assert_eq!(v["monitor"]["final_state"], "fault");
    assert!(
        v["monitor"]["hold"]["reason"]
            .as_str()
            .unwrap()
            .contains("R2")
    );
    let (run, rec) = (dir.join("run.json"), dir.join("run.mcap"));
    let out = vservo()
        .arg("run")
        .arg("--scenario")
        .arg(&sc)
        .args(["--instance", &instance("far"), "--report"])
        .arg(&run)
        .arg("--record")
        .arg(&rec)
        .bounded_output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = report(&run);
    assert!(
        v["monitor"]["fault"]["reason"]
            .as_str()
            .unwrap()
            .contains("R2")
    );
    assert!(
        v["events"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e["kind"] == "safe_hold")
    );
    let counts = &v["recording"]["messages"];
    assert!(counts["event"].as_u64().unwrap() >= 1, "{counts}");
    assert!(counts["status"].as_u64().unwrap() > 0);
    let out = vservo().arg("inspect").arg(&rec).bounded_output().unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("/vservo/supervisor/events"));
}

#[test]
fn each_law_is_watched_under_its_own_guarantee() {
    use crate::support::sim_report;
    let dir = scratch("guarantee");
    // kelly-pd has no Lyapunov-ball guarantee: no Theorem-2 fault, exit 0.
    let (code, v, err) = sim_report(
        &dir,
        "kelly",
        &["--scenario", "certified", "--law", "kelly-pd"],
    );
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["monitor"]["guarantee"], "none");
    assert_eq!(v["monitor"]["watches"], "feature-error");
    assert!(v["monitor"]["fault"].is_null(), "{}", v["monitor"]["fault"]);
    assert!(v["psi"]["r2"].is_null());
    // accel is law (4): held against Theorem 1's ρ, not R1/R2.
    let args = [
        "--scenario",
        "certified",
        "--law",
        "accel",
        "--maneuver-time",
        "3",
    ];
    let (code, v, err) = sim_report(&dir, "accel", &args);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["monitor"]["guarantee"], "theorem-1");
    assert_eq!(v["monitor"]["watches"], "region-of-attraction");
    let rho = v["psi"]["rho"].as_f64().unwrap();
    assert!(v["psi"]["max"].as_f64().unwrap() < rho);
    // simplified keeps Theorem 2.
    let args = ["--scenario", "certified", "--maneuver-time", "3"];
    let (code, v, err) = sim_report(&dir, "simplified", &args);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["monitor"]["watches"], "lyapunov-ball");
    // certify --law says which guarantee applies.
    for (law, g, applies) in [
        ("kelly-pd", "none", false),
        ("accel", "theorem-1", true),
        ("simplified", "theorem-2", true),
    ] {
        let j = dir.join(format!("cert-{law}.json"));
        let out = vservo()
            .args(["certify", "--scenario", "certified", "--law", law, "--json"])
            .arg(&j)
            .bounded_output()
            .unwrap();
        assert!(out.status.success());
        let c = report(&j);
        assert_eq!(c["guarantee"], g, "{law}");
        assert_eq!(c["applies"], applies, "{law}");
        assert_eq!(
            c["certified"], true,
            "the certificate itself does not depend on the law"
        );
    }
}

#[test]
fn a_noisy_camera_converges_to_ok_without_chatter_and_a_departure_still_warns() {
    let dir = scratch("noisy");
    let path = noisy_certified(&dir);
    let (code, v, err) = crate::support::sim_report(&dir, "noisy", &["--scenario", &path]);
    assert_eq!(code, Some(0), "{err}");
    let (psi, mon) = (&v["psi"], &v["monitor"]);
    let changes = mon["state_changes"].as_array().unwrap();
    assert!(
        changes.len() <= 4,
        "{} state changes: {changes:?}",
        changes.len()
    );
    // ‖ψ(0)‖ = 484 is a real departure: warned at once.
    assert_eq!(changes[0]["state"], "warn");
    assert_eq!(mon["final_state"], "ok");
    let (r1, widened, floor) = (
        psi["r1"].as_f64().unwrap(),
        psi["r1_widened"].as_f64().unwrap(),
        psi["noise_floor"].as_f64().unwrap(),
    );
    assert!(
        floor > 1.0 && widened > r1,
        "floor {floor}, R1 {r1} → {widened}"
    );
    // Noise keeps ‖ψ‖ above the theorem's R1 but inside the widened one.
    let last = psi["final"].as_f64().unwrap();
    assert!(last > r1 && last < widened, "final ‖ψ‖ {last}");
    assert!(psi["entered_r1_s"].as_f64().is_some());
}

#[test]
fn widenings_of_the_envelope_reach_the_operators_log_with_their_figures() {
    let dir = scratch("widen-log");
    let path = noisy_certified(&dir);
    let (code, v, err) = crate::support::run_vservo(
        &dir,
        "widen-log",
        &["--scenario", &path, "--maneuver-time", "2"],
    );
    assert_eq!(code, 0, "{err}");
    let widened = v["monitor"]["envelope"]["widenings"].as_u64().unwrap();
    let told = err.matches("event=\"envelope_widened\"").count() as u64;
    // Noise on the measured features widens the certified extremes; each
    // widening the report keeps is one event with its new balls.
    assert!(widened >= 1, "{}", v["monitor"]["envelope"]);
    assert_eq!(
        told,
        widened.min(vservo_safety::monitor::MAX_WIDENINGS as u64),
        "{err}"
    );
    assert!(
        err.contains(" r1=") && err.contains(" quantities="),
        "{err}"
    );
}

/// `certified` with a camera whose pixel noise has σ = 2 grey levels, as a
/// scenario file in `dir`; its path.
fn noisy_certified(dir: &std::path::Path) -> String {
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/certified.toml"
    ))
    .unwrap()
    .replace("noise_sigma = 0.0", "noise_sigma = 2.0");
    assert!(
        src.contains("noise_sigma = 2.0"),
        "the built-in names noise_sigma"
    );
    let f = dir.join("noisy.toml");
    std::fs::write(&f, src).unwrap();
    f.to_string_lossy().to_string()
}

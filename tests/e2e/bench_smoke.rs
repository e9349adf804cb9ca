//! `vservo bench --quick` runs and writes valid JSON with the contract keys
//! (speed itself is never asserted).

use crate::support::Bounded;
use crate::support::{assert_success, report, scratch, vservo};

/// The report at `json` holds the schema `vservo report-schema --json kind`
/// prints, and has no key the schema does not describe.
fn holds_its_schema(kind: &str, json: &std::path::Path, dir: &std::path::Path) {
    let schema = dir.join(format!("{kind}.schema.json"));
    let out = vservo()
        .args(["report-schema", "--json", kind])
        .bounded_output()
        .unwrap();
    assert_success(&out);
    std::fs::write(&schema, &out.stdout).unwrap();
    let checked = crate::support::python_json(
        &crate::support::python_with_checkers(),
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/e2e/py/validate_reports.py"
        ),
        &[schema.display().to_string(), json.display().to_string()],
    );
    assert_eq!(checked["violations"], 0, "{kind}: {checked}");
    assert_eq!(
        checked["undescribed"],
        serde_json::json!([]),
        "{kind}: {checked}"
    );
}

#[test]
fn bench_quick_writes_the_contract_keys() {
    let dir = scratch("bench");
    let json = dir.join("bench.json");
    let out = vservo()
        .args(["bench", "--quick", "--duration", "3", "--json"])
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    let v = report(&json);
    for p in [
        "/machine/cpus",
        "/machine/kernel",
        "/inprocess/steps_per_s",
        "/iceoryx2/steps_per_s",
        "/iceoryx2/latency_us/p50",
        "/iceoryx2/latency_us/p99",
        "/iceoryx2/latency_us/p999",
        "/iceoryx2/latency_us/max",
        "/uds/steps_per_s",
        "/uds/latency_us",
        "/pingpong/small/rtt_us/p50",
        "/pingpong/small/rtt_us/p99",
        "/pingpong/frame/rtt_us/p50",
        "/pingpong/frame/rtt_us/p99",
        "/pingpong_polled/small/rtt_us/p50",
        "/pingpong_polled/small/rtt_us/p99",
        "/realtime/ticks",
        "/realtime/deadline_misses",
        "/realtime/lateness_us/p50",
        "/realtime/lateness_us/p999",
        "/timer_floor/ticks",
        "/timer_floor/late_over_1ms",
        "/timer_floor/lateness_us/max",
        "/cpu_percent/plant",
        "/cpu_percent/vision",
        "/cpu_percent/controller",
        "/cpu_percent/supervisor",
    ] {
        assert!(v.pointer(p).is_some(), "bench JSON lacks {p}");
    }
    assert!(v["inprocess"]["steps_per_s"].as_f64().unwrap() > 0.0);
    // Each loop ran every step, so its digest is comparable, and matched.
    for k in ["iceoryx2", "uds", "recording", "recording_uncompressed"] {
        assert_eq!(v[k]["run_end"]["completed"], true, "{k}: {}", v[k]);
    }
    for k in ["iceoryx2", "uds"] {
        assert_eq!(
            v[k]["trajectory_digest_matches_inprocess"], true,
            "{k}: {}",
            v[k]
        );
    }
    assert!(v["uds"]["steps_per_s"].as_f64().unwrap() > 0.0);
    // The floor's ping-pong went round every time, and recording was measured.
    assert_eq!(
        v["hardware_floor"]["complete"], true,
        "{}",
        v["hardware_floor"]
    );
    assert!(v["hardware_floor"]["rtt_ns"]["p50"].as_f64().unwrap() > 0.0);
    assert!(v["recording"]["steps_per_s"].as_f64().unwrap() > 0.0);
    // Uncompressed, the same records take more bytes.
    let bytes = |k: &str| v[k]["bytes"].as_u64().unwrap();
    assert!(bytes("recording_uncompressed") > bytes("recording"), "{v}");
    // The whole report holds the schema derived from its types.
    holds_its_schema("bench", &json, &dir);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("in-process loop") && text.contains("timer loop without IPC"));
    assert!(text.contains("hardware floor"));
    // Zenoh's row, from the same run, has the keys of the Unix-socket one.
    if cfg!(feature = "zenoh") {
        let keys = |k: &str| {
            let mut v: Vec<String> = v[k].as_object().expect(k).keys().cloned().collect();
            v.sort();
            v
        };
        assert_eq!(keys("zenoh"), keys("uds"));
        assert_eq!(
            v["zenoh"]["run_end"]["completed"], true,
            "zenoh: {}",
            v["zenoh"]
        );
        assert_eq!(
            v["zenoh"]["trajectory_digest_matches_inprocess"], true,
            "zenoh: {}",
            v["zenoh"]
        );
        for k in ["small", "frame"] {
            assert!(v["zenoh_pingpong"][k]["rtt_us"]["p50"].as_f64().unwrap() > 0.0);
        }
        assert!(text.contains("Zenoh four-process lockstep") && text.contains("iceoryx2 / Zenoh"));
    } else {
        assert!(v["zenoh"].is_null());
        assert!(text.contains("Zenoh: not in this build (cargo build --release --features zenoh)"));
    }
}

#[test]
fn bench_rates_runs_the_loop_at_each_rate_beside_its_timer_floor() {
    let dir = scratch("bench-rates");
    let json = dir.join("rates.json");
    let out = vservo()
        .args(["bench", "--rates", "1000,2000", "--duration", "1", "--json"])
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    let v = report(&json);
    let rows = v["rates"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (r, hz) in rows.iter().zip([1000.0, 2000.0]) {
        assert_eq!(r["rate_hz"], hz);
        assert_eq!(r["completed"], true, "{r}");
        for p in [
            "/latency_us/p50",
            "/latency_us/p99",
            "/latency_us/p999",
            "/latency_us/max",
            "/deadline_misses",
            "/overruns",
            "/floor_late_ticks",
            "/cpu_percent/plant",
            "/cpu_percent/supervisor",
        ] {
            assert!(r.pointer(p).is_some(), "rates row lacks {p}: {r}");
        }
        // The timer floor ran one second at the same period.
        assert_eq!(r["floor_ticks"].as_f64().unwrap(), hz);
    }
    // The same experiment at twice the rate takes twice the ticks: the loop
    // really ran at the rate asked for.
    assert_eq!(
        rows[1]["ticks"].as_u64().unwrap(),
        2 * rows[0]["ticks"].as_u64().unwrap()
    );
    holds_its_schema("bench-rates", &json, &dir);
    let bad = vservo()
        .args(["bench", "--rates", "1000,abc"])
        .bounded_output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let bad = vservo()
        .args(["bench", "--rates", "1e9"])
        .bounded_output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--rates"));
}

#[test]
fn bench_resolution_runs_each_camera_size_with_and_without_noise() {
    let dir = scratch("bench-res");
    let json = dir.join("res.json");
    let out = vservo()
        .args([
            "bench",
            "--resolution",
            "640x480,1280x1024",
            "--duration",
            "1",
            "--json",
        ])
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    let v = report(&json);
    let rows = v["resolutions"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    for (r, (w, h, noise)) in rows.iter().zip([
        (640, 480, false),
        (640, 480, true),
        (1280, 1024, false),
        (1280, 1024, true),
    ]) {
        assert_eq!(
            (&r["width"], &r["height"], &r["noise"]),
            (&w.into(), &h.into(), &noise.into())
        );
        // Four processes over frames of that size compute what one does.
        assert_eq!(r["lockstep_digest_matches_inprocess"], true, "{r}");
        assert!(r["lockstep_steps_per_s"].as_f64().unwrap() > 0.0);
        for p in [
            "/latency_us/p50",
            "/latency_us/p99",
            "/deadline_misses",
            "/cpu_percent/plant",
        ] {
            assert!(r.pointer(p).is_some(), "resolution row lacks {p}: {r}");
        }
    }
    holds_its_schema("bench-resolution", &json, &dir);
    for bad in ["640x", "1921x1080", "640x480x2"] {
        let out = vservo()
            .args(["bench", "--resolution", bad])
            .bounded_output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("--resolution"));
    }
}

#[test]
fn bench_soak_reports_every_process_s_memory() {
    let dir = scratch("bench-soak");
    let json = dir.join("soak.json");
    let out = vservo()
        .args(["bench", "--soak", "1", "--json"])
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert_success(&out);
    let v = report(&json);
    assert_eq!(v["soak"]["completed"], true, "{v}");
    for role in ["plant", "vision", "controller", "supervisor"] {
        assert!(
            v["soak"]["rss_kb"][role]["max"].as_u64().unwrap() > 0,
            "{role}: {v}"
        );
        // A run shorter than a minute has no growth after one.
        assert!(v["soak"]["growth_after_1min_kb"][role].is_null(), "{v}");
    }
    holds_its_schema("bench-soak", &json, &dir);
}

//! `vservo bench --quick` runs and writes valid JSON with the contract keys
//! (speed itself is never asserted).

use crate::support::Bounded;
use crate::support::{report, scratch, vservo};

#[test]
fn bench_quick_writes_the_contract_keys() {
    let dir = scratch("bench");
    let json = dir.join("bench.json");
    let out = vservo()
        .args(["bench", "--quick", "--duration", "3", "--json"])
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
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
    assert_eq!(v["iceoryx2"]["trajectory_digest_matches_inprocess"], true);
    assert_eq!(v["uds"]["trajectory_digest_matches_inprocess"], true);
    assert!(v["uds"]["steps_per_s"].as_f64().unwrap() > 0.0);
    // The floor's ping-pong went round every time, and recording was measured.
    assert_eq!(
        v["hardware_floor"]["complete"], true,
        "{}",
        v["hardware_floor"]
    );
    assert!(v["hardware_floor"]["rtt_ns"]["p50"].as_f64().unwrap() > 0.0);
    assert!(v["recording"]["steps_per_s"].as_f64().unwrap() > 0.0);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("in-process loop") && text.contains("timer loop without IPC"));
    assert!(text.contains("hardware floor"));
}

//! The supervisor's watchdog against a stage that never yields under
//! SCHED_FIFO. Its own test binary: cargo runs test binaries one after
//! another, and the hog it starts takes a CPU from every real-time run beside
//! it (until the watchdog of its own run demotes it), so it must not share
//! the machine with the other end-to-end tests.

#[allow(dead_code)]
#[path = "e2e/support.rs"]
mod support;

use support::run_vservo as run;
use support::{assert_stages_gone, event, scratch};

#[test]
fn a_stage_that_never_yields_under_fifo_cannot_starve_the_supervisor() {
    if !support::fifo_permitted() {
        eprintln!("skipped: SCHED_FIFO is not permitted here");
        return;
    }
    let dir = scratch("starve");
    // The controller gets a thread that spins under SCHED_FIFO on the CPU it
    // shares with vision and the supervisor; it gives up by itself after 5 s,
    // so even a failed watchdog leaves the machine usable. A long stall limit:
    // the verdict must come from the watchdog.
    let (code, v, err) = run(
        &dir,
        "starve",
        &[
            "--mode",
            "realtime",
            "--maneuver-time",
            "30",
            "--stall-ms",
            "2000",
            "--stage-args",
            "controller=--hog-after-ms 300",
        ],
    );
    assert_eq!(code, 3, "{err}");
    let ev = event(&v, "supervisor_starved");
    assert!(ev["demoted_threads"].as_u64().unwrap() >= 1, "{ev}");
    assert!(ev["starved_ms"].as_f64().unwrap() >= 100.0, "{ev}");
    assert_eq!(v["monitor"]["final_state"], "fault");
    assert!(err.contains("does not yield"), "{err}");
    assert!(err.contains("event=\"supervisor_starved\""), "{err}");
    assert_stages_gone(&v);
}

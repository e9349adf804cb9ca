//! The summary `run` and `sim` print: errors, latency, misses and the
//! scheduling the stages ran under.

use serde_json::Value;

/// Prints the summary of a report.
pub fn print(v: &Value) {
    let f = |p: &str| v.pointer(p).and_then(Value::as_f64).unwrap_or(f64::NAN);
    println!(
        "vservo {}: scenario {} law {} ({} features, target motion {}), T = {} s, {} steps, {}",
        v["mode"].as_str().unwrap_or("?"),
        v["scenario"].as_str().unwrap_or("?"),
        v["law"].as_str().unwrap_or("?"),
        v["feature_set"].as_str().unwrap_or("?"),
        v["target_motion"].as_str().unwrap_or("?"),
        f("/maneuver_time_s"),
        v["steps"],
        if v["completed"].as_bool().unwrap_or(true) {
            "completed"
        } else {
            "NOT completed"
        },
    );
    println!(
        "  tip error   max {:.4} mm  rms {:.4} mm  final {:.4} mm  steady max (t ≥ 1 s) {:.4} mm",
        f("/tip_error_mm/max"),
        f("/tip_error_mm/rms"),
        f("/tip_error_mm/final"),
        f("/tip_error_mm/steady_max")
    );
    println!(
        "  feature error max {:.4} px  rms {:.4} px",
        f("/feature_error_px/max"),
        f("/feature_error_px/rms")
    );
    if v.get("latency_us").is_some() {
        println!(
            "  loop latency (plant publish k → torque k in) p50 {:.1} µs  p99 {:.1} µs  p99.9 {:.1} µs  max {:.1} µs",
            f("/latency_us/p50"),
            f("/latency_us/p99"),
            f("/latency_us/p999"),
            f("/latency_us/max")
        );
    }
    println!(
        "  {:.0} steps/s, saturations {}{}",
        f("/steps_per_s"),
        v["saturations"],
        v.get("deadline_misses")
            .map(|m| format!(", deadline misses {m}"))
            .unwrap_or_default()
            + &match (v.get("overruns"), v["mode"] == "realtime") {
                (Some(o), true) => format!(
                    ", plant overruns {o} ({} ticks skipped)",
                    v["skipped_ticks"]
                ),
                _ => String::new(),
            }
    );
    if v["mode"] == "realtime"
        && let Some(procs) = v["processes"].as_array()
    {
        let each: Vec<String> = procs
            .iter()
            .map(|p| {
                let (name, prio) = (p["sched"].as_str().unwrap_or("?"), &p["rt_priority"]);
                match name {
                    "fifo" => format!("{} fifo {prio}", p["role"].as_str().unwrap_or("?")),
                    _ => format!("{} {name}", p["role"].as_str().unwrap_or("?")),
                }
            })
            .collect();
        let sup = match v["sched"]["supervisor"].as_str() {
            Some("fifo") => format!("fifo {}", v["sched"]["supervisor_rt_priority"]),
            s => s.unwrap_or("?").to_string(),
        };
        println!("  scheduling: {}, supervisor {sup}", each.join(", "));
    }
}

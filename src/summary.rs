//! The summary `run` and `sim` print: errors, latency, misses and the
//! scheduling the stages ran under, read from the typed reports.

use vservo_runtime::report::{Header, MetricsReport, RunReport, SimReport};

/// Prints the summary of a `sim` report.
pub fn print_sim(r: &SimReport) {
    print(&r.header, &r.metrics, None);
}

/// Prints the summary of a `run` report.
pub fn print_run(r: &RunReport) {
    print(&r.header, &r.metrics, Some(r));
}

fn print(h: &Header, m: &MetricsReport, run: Option<&RunReport>) {
    println!(
        "vservo {}: scenario {} law {} ({} features, target motion {}), T = {} s, {} steps, {}",
        h.mode,
        h.scenario,
        h.law,
        h.feature_set,
        h.target_motion,
        h.maneuver_time_s,
        h.steps,
        if run.is_none_or(|r| r.completed) {
            "completed"
        } else {
            "NOT completed"
        },
    );
    let tip = &m.tip_error_mm;
    println!(
        "  tip error   max {:.4} mm  rms {:.4} mm  final {:.4} mm  steady max (t ≥ 1 s) {:.4} mm",
        tip.max, tip.rms, tip.last, tip.steady_max
    );
    println!(
        "  feature error max {:.4} px  rms {:.4} px",
        m.feature_error_px.max, m.feature_error_px.rms
    );
    if let Some(j) = &m.joint_limit_margin {
        let each: Vec<String> = j.smallest[..j.n]
            .iter()
            .map(|v| {
                if v.is_finite() {
                    format!("{:.1}", v.to_degrees())
                } else {
                    "none".into()
                }
            })
            .collect();
        println!(
            "  smallest margin to the joint limits (deg per joint): {}",
            each.join(" ")
        );
    }
    if let Some(s) = &m.self_motion {
        println!(
            "  self-motion (joint motion the camera does not see): largest {:.4} rad/s, posture drift largest {:.4} rad, final {:.4} rad",
            s.largest_rate_rad_s, s.largest_drift_rad, s.final_drift_rad
        );
    }
    let num = |v: Option<f64>| v.unwrap_or(f64::NAN);
    if let Some(r) = run {
        let l = &r.latency_us;
        println!(
            "  loop latency (plant publish k → torque k in) p50 {:.1} µs  p99 {:.1} µs  p99.9 {:.1} µs  max {:.1} µs",
            num(l.p50),
            num(l.p99),
            num(l.p999),
            num(l.max)
        );
    }
    let realtime = h.mode == "realtime";
    let misses = run.map_or(String::new(), |r| {
        let overruns = if realtime {
            format!(
                ", plant overruns {} ({} ticks skipped)",
                r.overruns, r.skipped_ticks
            )
        } else {
            String::new()
        };
        format!(", deadline misses {}{overruns}", r.deadline_misses)
    });
    println!(
        "  {:.0} steps/s, saturations {}{misses}",
        h.steps_per_s, m.saturations
    );
    if let Some(r) = run.filter(|_| realtime) {
        let each: Vec<String> = r
            .processes
            .iter()
            .map(|p| match (p.sched.as_deref(), p.rt_priority) {
                (Some("fifo"), prio) => format!(
                    "{} fifo {}",
                    p.role,
                    prio.map_or("null".into(), |p| p.to_string())
                ),
                (name, _) => format!("{} {}", p.role, name.unwrap_or("?")),
            })
            .collect();
        let sup = match r.sched.supervisor.as_str() {
            "fifo" => format!("fifo {}", r.sched.supervisor_rt_priority),
            s => s.to_string(),
        };
        println!("  scheduling: {}, supervisor {sup}", each.join(", "));
    }
}

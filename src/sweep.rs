//! `vservo sweep`: the paper's Fig. 2 — max tip error against maneuver time T,
//! one line per law — run in parallel on all cores.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{Value, json};
use vservo_model::{Law, Scenario};

use crate::plot;
use vservo_runtime::inprocess as sim;

/// One grid point.
#[derive(Debug, Clone)]
pub struct Row {
    /// Law.
    pub law: Law,
    /// Maneuver time T (s).
    pub maneuver_time: f64,
    /// Max tip error (m).
    pub tip_max: f64,
    /// RMS tip error (m).
    pub tip_rms: f64,
    /// Max tip error for t ≥ 1 s (m).
    pub tip_steady_max: f64,
    /// Max feature error (px).
    pub feature_max: f64,
    /// Saturated steps.
    pub saturations: u64,
    /// Where Π̇, Π̈ came from.
    pub target_motion: &'static str,
}

/// Runs every (law, T) pair, `jobs` at a time (default: all cores).
pub fn run(sc: &Scenario, laws: &[Law], times: &[f64], jobs: Option<usize>) -> Result<Vec<Row>> {
    let grid: Vec<(Law, f64)> = laws
        .iter()
        .flat_map(|&l| times.iter().map(move |&t| (l, t)))
        .collect();
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, grid.len().max(1));
    let bar = ProgressBar::new(grid.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs {elapsed} {msg}")
            .expect("valid template"),
    );
    let next = AtomicUsize::new(0);
    let rows = Mutex::new(Vec::with_capacity(grid.len()));
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(law, t)) = grid.get(i) else { break };
                    let mut sc = sc.clone();
                    sc.master.maneuver_time = t;
                    let r = sim::run(&sc, Some(law), false, false);
                    let m = &r.metrics;
                    let row = Row {
                        law,
                        maneuver_time: t,
                        tip_max: m.tip.max,
                        tip_rms: m.tip.rms(),
                        tip_steady_max: m.tip_steady.max,
                        feature_max: m.feature.max,
                        saturations: m.saturations,
                        target_motion: r.controller.target_motion,
                    };
                    rows.lock().expect("no worker panicked").push((i, row));
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    let mut rows = rows.into_inner().expect("no worker panicked");
    rows.sort_by_key(|(i, _)| *i);
    Ok(rows.into_iter().map(|(_, r)| r).collect())
}

/// The rows as a text table.
pub fn table(rows: &[Row]) -> String {
    let mut s = format!(
        "{:<11} {:>7} {:>14} {:>14} {:>18} {:>12} {:>6}\n",
        "law", "T (s)", "tip max (mm)", "tip rms (mm)", "tip steady (mm)", "feat max px", "sat"
    );
    for r in rows {
        s += &format!(
            "{:<11} {:>7} {:>14.5} {:>14.5} {:>18.5} {:>12.4} {:>6}\n",
            r.law.name(),
            r.maneuver_time,
            r.tip_max * 1e3,
            r.tip_rms * 1e3,
            r.tip_steady_max * 1e3,
            r.feature_max,
            r.saturations
        );
    }
    s
}

/// The rows as JSON (`{"rows": [...]}`).
pub fn to_json(sc: &Scenario, rows: &[Row]) -> Value {
    json!({
        "scenario": sc.name,
        "feature_set": sc.feature_set().name(),
        "rows": rows.iter().map(|r| json!({
            "law": r.law.name(),
            "feature_set": sc.feature_set().name(),
            "maneuver_time_s": r.maneuver_time,
            "tip_error_max_mm": r.tip_max * 1e3,
            "tip_error_rms_mm": r.tip_rms * 1e3,
            "tip_error_steady_max_mm": r.tip_steady_max * 1e3,
            "feature_error_max_px": r.feature_max,
            "saturations": r.saturations,
            "target_motion": r.target_motion,
        })).collect::<Vec<_>>(),
    })
}

/// Fig. 2: max tip error (log) against T, a line per law.
pub fn plot(path: &Path, sc: &Scenario, rows: &[Row]) -> Result<()> {
    let mut laws: Vec<Law> = Vec::new();
    for r in rows {
        if !laws.contains(&r.law) {
            laws.push(r.law);
        }
    }
    let data: Vec<(Law, Vec<(f64, f64)>)> = laws
        .iter()
        .map(|&l| {
            let mut pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.law == l)
                .map(|r| (r.maneuver_time, r.tip_max * 1e3))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            (l, pts)
        })
        .collect();
    let series = data
        .iter()
        .enumerate()
        .map(|(i, (l, pts))| plot::Series {
            label: l.name().to_string(),
            points: pts,
            color: i,
            reference: false,
        })
        .collect();
    plot::log_panels(
        path,
        &format!(
            "Tip position error against maneuver time ({}, {} features)",
            sc.name,
            sc.feature_set().name()
        ),
        "maneuver time T (s)",
        &[("max tip error (mm)", series)],
    )
}

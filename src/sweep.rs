//! `vservo sweep`: the paper's Fig. 2 — max tip error against maneuver time T,
//! one line per law — run in parallel on all cores; with `--vary`, over any
//! scenario keys as well (the grid is the product), in shards that
//! `--merge` joins, so a large grid runs on a batch engine.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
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
    /// Its place in the whole grid.
    pub index: usize,
    /// The varied keys and the values of this point.
    pub vary: Vec<(String, toml::Value)>,
}

/// A key of the scenario and the values it takes (`--vary KEY=V1,V2,…`).
#[derive(Debug, Clone)]
pub struct Vary {
    /// Dotted path, e.g. `camera.noise_sigma`.
    pub key: String,
    /// TOML values.
    pub values: Vec<toml::Value>,
}

impl Vary {
    /// Parses `KEY=V1,V2,…`; a value is read as TOML (a number, a string in
    /// quotes, an array in brackets whose commas do not split), a bare word
    /// as a string.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (key, vals) = s
            .split_once('=')
            .ok_or_else(|| format!("--vary `{s}`: expected KEY=V1,V2,…"))?;
        let key = key.trim();
        if key.is_empty() || !key.split('.').all(|p| !p.is_empty()) {
            return Err(format!(
                "--vary `{s}`: expected a dotted scenario key before ="
            ));
        }
        let mut values = Vec::new();
        let (mut depth, mut cur) = (0i32, String::new());
        for c in vals.chars().chain(std::iter::once(',')) {
            match c {
                '[' => depth += 1,
                ']' => depth -= 1,
                _ => {}
            }
            if c == ',' && depth == 0 {
                let v = cur.trim();
                if v.is_empty() {
                    return Err(format!("--vary {key}: an empty value"));
                }
                let parsed = toml::from_str::<toml::Table>(&format!("v = {v}"))
                    .ok()
                    .and_then(|mut t| t.remove("v"))
                    .unwrap_or_else(|| toml::Value::String(v.to_string()));
                values.push(parsed);
                cur.clear();
            } else {
                cur.push(c);
            }
        }
        Ok(Self {
            key: key.to_string(),
            values,
        })
    }
}

/// The scenario with `key` set to `value`, validated as a scenario file is.
fn with_value(sc: &Scenario, key: &str, value: &toml::Value) -> Result<Scenario> {
    let mut table: toml::Table = toml::from_str(&sc.to_toml())?;
    let parts: Vec<&str> = key.split('.').collect();
    let (last, path) = parts.split_last().expect("a non-empty key");
    let mut t = &mut table;
    for p in path {
        t = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()))
            .as_table_mut()
            .ok_or_else(|| anyhow::anyhow!("--vary {key}: `{p}` is not a section"))?;
    }
    t.insert(last.to_string(), value.clone());
    // A ScenarioError: bad input (exit 2), naming the key.
    Ok(Scenario::parse(
        &toml::to_string(&table)?,
        &format!("--vary {key}={value}"),
    )?)
}

/// One point of the grid, before it runs.
#[derive(Debug, Clone)]
pub struct Point {
    /// Its place in the whole grid.
    pub index: usize,
    /// Law.
    pub law: Law,
    /// Maneuver time T (s).
    pub maneuver_time: f64,
    /// The scenario with the varied keys set.
    pub scenario: std::sync::Arc<Scenario>,
    /// The varied keys and their values here.
    pub vary: Vec<(String, toml::Value)>,
}

/// The whole grid: every combination of the varied values, then laws, then
/// times, in that order (its index is the row's `index`). Every varied
/// scenario is validated before anything runs.
pub fn grid(sc: &Scenario, laws: &[Law], times: &[f64], vary: &[Vary]) -> Result<Vec<Point>> {
    let mut combos: Vec<(Scenario, Vec<(String, toml::Value)>)> = vec![(sc.clone(), Vec::new())];
    for v in vary {
        let mut next = Vec::new();
        for (base, labels) in &combos {
            for value in &v.values {
                let s = with_value(base, &v.key, value)?;
                let mut l = labels.clone();
                l.push((v.key.clone(), value.clone()));
                next.push((s, l));
            }
        }
        combos = next;
    }
    let mut points = Vec::new();
    for (s, labels) in combos {
        let s = std::sync::Arc::new(s);
        for &law in laws {
            for &t in times {
                points.push(Point {
                    index: points.len(),
                    law,
                    maneuver_time: t,
                    scenario: s.clone(),
                    vary: labels.clone(),
                });
            }
        }
    }
    Ok(points)
}

/// Runs every (law, T) pair, `jobs` at a time (default: all cores).
pub fn run(sc: &Scenario, laws: &[Law], times: &[f64], jobs: Option<usize>) -> Result<Vec<Row>> {
    run_points(&grid(sc, laws, times, &[])?, jobs)
}

/// Runs the given points of a grid, `jobs` at a time (default: all cores).
pub fn run_points(grid: &[Point], jobs: Option<usize>) -> Result<Vec<Row>> {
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
                    let Some(p) = grid.get(i) else { break };
                    let (law, t) = (p.law, p.maneuver_time);
                    let mut sc = (*p.scenario).clone();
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
                        index: p.index,
                        vary: p.vary.clone(),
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

/// The width of a table's law column: the longest law name.
pub fn law_column() -> usize {
    Law::ALL.iter().map(|l| l.name().len()).max().unwrap_or(3)
}

/// The rows as a text table, the varied keys' values last.
pub fn table(rows: &[Row]) -> String {
    let keys: Vec<&str> = rows.first().map_or(Vec::new(), |r| {
        r.vary.iter().map(|(k, _)| k.as_str()).collect()
    });
    let w = law_column();
    let mut s = format!(
        "{:<w$} {:>7} {:>14} {:>14} {:>18} {:>12} {:>6} {}\n",
        "law",
        "T (s)",
        "tip max (mm)",
        "tip rms (mm)",
        "tip steady (mm)",
        "feat max px",
        "sat",
        keys.join(" ")
    );
    for r in rows {
        let vals: Vec<String> = r.vary.iter().map(|(_, v)| v.to_string()).collect();
        s += &format!(
            "{:<w$} {:>7} {:>14.5} {:>14.5} {:>18.5} {:>12.4} {:>6} {}\n",
            r.law.name(),
            r.maneuver_time,
            r.tip_max * 1e3,
            r.tip_rms * 1e3,
            r.tip_steady_max * 1e3,
            r.feature_max,
            r.saturations,
            vals.join(" ")
        );
    }
    s
}

/// `sweep --json`: the grid's rows and what they were run over.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepOutput {
    /// The scenario's name.
    pub scenario: String,
    /// Its feature set.
    pub feature_set: String,
    /// The rows of this file, in grid order.
    pub rows: Vec<SweepRow>,
    /// The varied keys.
    pub vary: Vec<String>,
    /// Points in the whole grid.
    pub grid_size: usize,
    /// `K/N` for a shard, null for the whole grid.
    pub shard: Option<String>,
    /// The laws swept.
    pub laws: Vec<String>,
    /// The maneuver times swept (s).
    pub times: Vec<f64>,
}

/// One row of [`SweepOutput`]; a float that is not finite is null.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// Law.
    pub law: String,
    /// Feature set.
    pub feature_set: String,
    /// T (s).
    pub maneuver_time_s: f64,
    /// Max tip error (mm).
    #[serde(deserialize_with = "nan_if_null")]
    pub tip_error_max_mm: f64,
    /// RMS tip error (mm).
    #[serde(deserialize_with = "nan_if_null")]
    pub tip_error_rms_mm: f64,
    /// Max tip error for t ≥ 1 s (mm).
    #[serde(deserialize_with = "nan_if_null")]
    pub tip_error_steady_max_mm: f64,
    /// Max feature error (px).
    #[serde(deserialize_with = "nan_if_null")]
    pub feature_error_max_px: f64,
    /// Saturated steps.
    pub saturations: u64,
    /// Where Π̇, Π̈ came from.
    pub target_motion: String,
    /// Its place in the whole grid.
    pub index: usize,
    /// Each varied key with its value at this point, as the scenario has it.
    #[serde(flatten)]
    pub vary: BTreeMap<String, toml::Value>,
}

/// JSON writes a float that is not finite as null; it reads back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl SweepOutput {
    /// The output for these rows of a grid of `grid_size` points.
    pub fn new(sc: &Scenario, rows: &[Row], grid: GridInfo) -> Self {
        Self {
            scenario: sc.name.clone(),
            feature_set: sc.feature_set().name().to_string(),
            rows: rows.iter().map(|r| SweepRow::new(sc, r)).collect(),
            vary: grid.vary,
            grid_size: grid.size,
            shard: grid.shard,
            laws: grid.laws.iter().map(|l| l.name().to_string()).collect(),
            times: grid.times,
        }
    }
}

/// What a grid was run over, for [`SweepOutput`].
#[derive(Debug, Clone)]
pub struct GridInfo {
    /// The varied keys.
    pub vary: Vec<String>,
    /// Points in the whole grid.
    pub size: usize,
    /// `K/N` for a shard.
    pub shard: Option<String>,
    /// The laws.
    pub laws: Vec<Law>,
    /// The maneuver times (s).
    pub times: Vec<f64>,
}

impl SweepRow {
    fn new(sc: &Scenario, r: &Row) -> Self {
        Self {
            law: r.law.name().to_string(),
            feature_set: sc.feature_set().name().to_string(),
            maneuver_time_s: r.maneuver_time,
            tip_error_max_mm: r.tip_max * 1e3,
            tip_error_rms_mm: r.tip_rms * 1e3,
            tip_error_steady_max_mm: r.tip_steady_max * 1e3,
            feature_error_max_px: r.feature_max,
            saturations: r.saturations,
            target_motion: r.target_motion.to_string(),
            index: r.index,
            vary: r.vary.iter().cloned().collect(),
        }
    }
}

/// Joins the JSON of a grid's shards (`sweep --shard K/N --json`) into the
/// JSON of the whole grid, rows in grid order; refuses shards of different
/// grids, a row twice, or a missing one, naming it.
pub fn merge(parts: &[(String, SweepOutput)]) -> Result<SweepOutput, String> {
    let first = &parts.first().ok_or("--merge: no files")?.1;
    let size = first.grid_size;
    let mut rows: Vec<Option<SweepRow>> = vec![None; size];
    for (name, v) in parts {
        let differs = [
            ("scenario", v.scenario != first.scenario),
            ("feature_set", v.feature_set != first.feature_set),
            ("grid_size", v.grid_size != first.grid_size),
            ("vary", v.vary != first.vary),
            ("laws", v.laws != first.laws),
            ("times", v.times != first.times),
        ];
        if let Some((k, _)) = differs.iter().find(|(_, d)| *d) {
            return Err(format!(
                "--merge: {name} is a shard of another grid ({k} differs)"
            ));
        }
        for r in &v.rows {
            let i = r.index;
            let slot = rows.get_mut(i).ok_or(format!(
                "--merge: {name}: row {i} is outside the grid of {size}"
            ))?;
            if slot.is_some() {
                return Err(format!("--merge: row {i} is in two shards"));
            }
            *slot = Some(r.clone());
        }
    }
    if let Some(i) = rows.iter().position(Option::is_none) {
        return Err(format!("--merge: row {i} of {size} is in no shard"));
    }
    Ok(SweepOutput {
        rows: rows.into_iter().flatten().collect(),
        shard: None,
        ..first.clone()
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

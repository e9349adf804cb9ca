//! A run's plots: one page of time series that share their time axis (the
//! monitor's state, holds, deadline misses and the supervisor's events on
//! top, then ‖ψ‖ against R1 and R2, the errors, the feature error's
//! components, J_R's condition and the depth) with the image plane below
//! it, and a page of one row per joint (torque beside gravity, joint rate
//! beside its limit), written next to the first as `NAME-joints.EXT`.

use std::ops::Range;
use std::path::{Path, PathBuf};

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use vservo_model::Scenario;
use vservo_runtime::report::Event;
use vservo_runtime::trace::Trace;

use super::{BLACK_INDEX, legend, palette, save};

/// A supervisor event drawn on the time axis: when, and what.
#[derive(Debug, Clone)]
pub struct Mark {
    /// Simulated time (s).
    pub t: f64,
    /// A few words.
    pub label: String,
}

/// The marks of a run's events.
pub fn marks_of(events: &[Event]) -> Vec<Mark> {
    events
        .iter()
        .map(|e| {
            let (t, label) = match e {
                Event::SafeHold { t_s, reason, .. } => (*t_s, format!("safe hold: {reason}")),
                Event::StageExit(g) => (g.t_s, format!("{} left", g.stage)),
                Event::StageDied(g) if g.restarted == Some(true) => {
                    (g.t_s, format!("{} died, restarted", g.stage))
                }
                Event::StageDied(g) => (g.t_s, format!("{} died", g.stage)),
                Event::StageHung { stage, t_s, .. } => (*t_s, format!("{stage} hung")),
                Event::SupervisorStarved { t_s, .. } => (*t_s, "supervisor starved".into()),
                Event::SupervisorSilent { t_s, .. } => (*t_s, "supervisor silent".into()),
                Event::LinkLost { stage, t_s, .. } => (*t_s, format!("{stage}: link lost")),
                Event::Interrupted { signal, t_s } => (*t_s, format!("signal {signal}")),
            };
            Mark { t, label }
        })
        .collect()
}

/// How a panel's y axis is scaled.
#[derive(Clone, Copy, PartialEq)]
enum Axis {
    /// Logarithmic, with a floor: values at or below it (exact zeros too)
    /// are drawn on it, so a line does not end where an error reaches 0.
    Log,
    Linear,
}

/// One line of a time panel.
struct Line {
    label: String,
    points: Vec<(f64, f64)>,
    color: usize,
    /// A reference (a bound, a limit, a model value): thin and dashed.
    reference: bool,
}

impl Line {
    fn data(label: impl Into<String>, points: Vec<(f64, f64)>, color: usize) -> Self {
        Self {
            label: label.into(),
            points,
            color,
            reference: false,
        }
    }

    fn reference(label: impl Into<String>, points: Vec<(f64, f64)>, color: usize) -> Self {
        Self {
            reference: true,
            ..Self::data(label, points, color)
        }
    }
}

/// One time panel.
struct Panel {
    y_label: String,
    axis: Axis,
    lines: Vec<Line>,
}

/// A tick label a reader takes in at a glance: plain numbers from 0.001 to
/// 9999, powers of ten beyond.
pub(crate) fn tick(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if (1e-3..1e4).contains(&a) {
        let s = format!("{:.3}", v);
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        let e = a.log10().round() as i32;
        if (a / 10f64.powi(e) - 1.0).abs() < 1e-9 {
            format!("{}1e{e}", if v < 0.0 { "−" } else { "" })
        } else {
            format!("{v:.0e}")
        }
    }
}

/// The log axis of `values`: from a decade at or below the smallest
/// positive value, but at most eight decades under the largest, to the
/// decade above the largest. None without a positive finite value.
fn log_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| *v > 0.0 && v.is_finite())
        .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    if hi <= 0.0 {
        return None;
    }
    let floor = 10f64.powf(lo.max(hi * 1e-8).log10().floor());
    let top = 10f64.powf(hi.log10().ceil()).max(floor * 10.0);
    Some((floor, top))
}

/// A linear axis's tick label, with as many decimals as ticks `step`
/// apart need (a value within rounding of zero is 0).
fn linear_tick(v: f64, step: f64) -> String {
    if v.abs() < step * 1e-6 {
        return "0".into();
    }
    let decimals = (-step.log10().floor()).clamp(0.0, 9.0) as usize;
    format!("{v:.decimals$}")
}

fn linear_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06)
        .max(hi.abs().max(lo.abs()) * 1e-3)
        .max(1e-9);
    (lo - pad, hi + pad)
}

/// The stretches of `points` between non-finite values, each clamped up
/// to `floor` (log axes).
fn segments(points: &[(f64, f64)], floor: Option<f64>) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for &(t, v) in points {
        let v = match floor {
            Some(f) if v.is_finite() => v.max(f),
            _ => v,
        };
        if v.is_finite() {
            out.last_mut().expect("one").push((t, v));
        } else if !out.last().expect("one").is_empty() {
            out.push(Vec::new());
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// Draws one time panel over `x`, with the marks as dashed verticals.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x: Range<f64>,
    panel: &Panel,
    marks: &[Mark],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let values = || {
        panel
            .lines
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.1))
    };
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(70);
    match panel.axis {
        Axis::Log => {
            let (floor, top) = log_range(values()).unwrap_or((1e-3, 1.0));
            let mut chart = builder.build_cartesian_2d(x.clone(), (floor..top).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(panel.y_label.as_str())
                .y_label_formatter(&|v| tick(*v))
                .draw()?;
            let clamped = values().any(|v| v.is_finite() && v <= floor);
            for l in &panel.lines {
                draw_line(&mut chart, l, Some(floor))?;
            }
            if clamped {
                let grey = RGBColor(150, 150, 150);
                chart
                    .draw_series(DashedLineSeries::new(
                        [(x.start, floor), (x.end, floor)],
                        4,
                        4,
                        grey.stroke_width(1),
                    ))?
                    .label(format!("≤ {} drawn on the floor", tick(floor)))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], grey.stroke_width(1))
                    });
            }
            draw_marks(&mut chart, marks, floor, top)?;
            legend(&mut chart)?;
        }
        Axis::Linear => {
            let (lo, hi) = linear_range(values());
            let mut chart = builder.build_cartesian_2d(x, lo..hi)?;
            let step = (hi - lo) / 10.0;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(panel.y_label.as_str())
                .y_label_formatter(&|v| linear_tick(*v, step))
                .draw()?;
            for l in &panel.lines {
                draw_line(&mut chart, l, None)?;
            }
            draw_marks(&mut chart, marks, lo, hi)?;
            legend(&mut chart)?;
        }
    }
    Ok(())
}

fn draw_line<'a, DB, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    l: &Line,
    floor: Option<f64>,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    Y: Ranged<ValueType = f64>,
{
    let color = palette(l.color);
    let width = if l.reference { 1 } else { 2 };
    let mut first = true;
    for mut seg in segments(&l.points, floor) {
        // One point per pixel: a stretch on one pixel is no line to stroke.
        seg.dedup_by_key(|p| chart.backend_coord(p));
        if seg.len() < 2 {
            continue;
        }
        let drawn = if l.reference {
            chart.draw_series(DashedLineSeries::new(seg, 6, 4, color.stroke_width(width)))?
        } else {
            chart.draw_series(LineSeries::new(seg, color.stroke_width(width)))?
        };
        if std::mem::take(&mut first) && !l.label.is_empty() {
            drawn.label(l.label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        }
    }
    Ok(())
}

fn draw_marks<'a, DB, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    marks: &[Mark],
    lo: f64,
    hi: f64,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    Y: Ranged<ValueType = f64>,
{
    let c = RGBColor(120, 60, 160);
    for m in marks {
        chart.draw_series(DashedLineSeries::new(
            [(m.t, lo), (m.t, hi)],
            3,
            3,
            c.stroke_width(1),
        ))?;
    }
    Ok(())
}

/// The events strip: the monitor's state, the hold and the deadline misses
/// as rows over time, the supervisor's events labelled.
fn draw_events<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x: Range<f64>,
    tr: &Trace,
    marks: &[Mark],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let misses = tr.missed.iter().filter(|m| **m).count();
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .caption(
            format!(
                "run events: monitor state, hold, {misses} deadline miss{}, supervisor events",
                if misses == 1 { "" } else { "es" }
            ),
            ("sans-serif", 15),
        )
        .x_label_area_size(24)
        .y_label_area_size(70)
        .build_cartesian_2d(x.clone(), 0.0..3.0)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(0)
        .x_labels(10)
        .draw()?;
    let dt = (tr.t.get(1).copied().unwrap_or(1.0) - tr.t.first().copied().unwrap_or(0.0)).max(0.0);
    // A row of coloured stretches: one rectangle per run of equal values.
    let mut row = |y: f64, code: &dyn Fn(usize) -> Option<RGBColor>| -> Result<()> {
        let mut start = 0;
        for i in 1..=tr.t.len() {
            if i == tr.t.len() || code(i) != code(start) {
                if let Some(c) = code(start) {
                    let (t0, t1) = (tr.t[start], tr.t[i - 1] + dt);
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(t0, y + 0.15), (t1, y + 0.85)],
                        c.filled(),
                    )))?;
                }
                start = i;
            }
        }
        Ok(())
    };
    row(
        2.0,
        &|i| match tr.state.get(i).copied().unwrap_or(u32::MAX) {
            0 => Some(RGBColor(60, 170, 80)),
            1 => Some(RGBColor(240, 170, 40)),
            2 => Some(RGBColor(210, 40, 40)),
            _ => None,
        },
    )?;
    row(1.0, &|i| {
        (tr.hold.get(i).copied().unwrap_or(0) != 0).then_some(RGBColor(90, 90, 200))
    })?;
    let red = RGBColor(210, 40, 40);
    chart.draw_series(
        tr.t.iter()
            .zip(&tr.missed)
            .filter(|(_, m)| **m)
            .map(|(&t, _)| PathElement::new(vec![(t, 0.15), (t, 0.85)], red.stroke_width(1))),
    )?;
    let font = ("sans-serif", 12).into_font();
    for (y, name) in [(2.5, "monitor"), (1.5, "hold"), (0.5, "misses")] {
        chart.draw_series(std::iter::once(Text::new(
            name,
            (x.start, y),
            TextStyle::from(font.clone()).pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Right,
                plotters::style::text_anchor::VPos::Center,
            )),
        )))?;
    }
    draw_marks(&mut chart, marks, 0.0, 3.0)?;
    // Labels step down the rows so that close events stay legible.
    let label_font = ("sans-serif", 14).into_font().style(FontStyle::Bold);
    for (i, m) in marks.iter().enumerate() {
        chart.draw_series(std::iter::once(Text::new(
            format!(" {}", m.label),
            (m.t, 2.95 - 1.0 * (i % 3) as f64),
            label_font.clone().color(&RGBColor(90, 30, 140)),
        )))?;
    }
    // The monitor's colours, named once.
    let key = [
        ("ok", RGBColor(60, 170, 80)),
        ("warn", RGBColor(240, 170, 40)),
        ("fault", RGBColor(210, 40, 40)),
        ("held", RGBColor(90, 90, 200)),
    ];
    for (name, c) in key {
        chart
            .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 4), (x + 14, y + 4)], c.filled()));
    }
    legend(&mut chart)
}

/// R1 or R2 in the legend: its value, and whether the monitor widened it.
fn ball_label(name: &str, pts: &[(f64, f64)]) -> String {
    let (lo, hi) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    if hi - lo <= 1e-12 * lo.abs() {
        format!("{name} = {} (nominal)", tick_sig(lo))
    } else {
        format!("{name} {} → {} (widened)", tick_sig(lo), tick_sig(hi))
    }
}

/// Three significant digits.
fn tick_sig(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e4) {
        format!("{v:.2e}")
    } else {
        format!("{}", (v * 1e3).round() / 1e3)
    }
}

/// Draws the run's two pages: `p` (the time series and the image plane)
/// and `NAME-joints.EXT` beside it (one row per joint).
pub fn trace(p: &Path, sc: &Scenario, law: &str, tr: &Trace, marks: &[Mark]) -> Result<()> {
    anyhow::ensure!(!tr.t.is_empty(), "nothing to plot: the run has no step");
    let t_end = tr.t.last().copied().unwrap_or(1.0).max(1e-9);
    let x = tr.t.first().copied().unwrap_or(0.0)..t_end;
    let panels = time_panels(sc, tr);
    let title = format!("{} / {} (T = {} s)", sc.name, law, sc.master.maneuver_time);
    let (events_h, panel_h, plane_h) = (150, 260, 620);
    let height = 40 + events_h + panel_h * panels.len() as u32 + plane_h;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(&title, ("sans-serif", 20))?;
        let (top, rest) = root.split_vertically(events_h);
        draw_events(&top, x.clone(), tr, marks)?;
        let (series, bottom) = rest.split_vertically(panel_h * panels.len() as u32);
        for (area, panel) in series.split_evenly((panels.len(), 1)).iter().zip(&panels) {
            draw_panel(area, x.clone(), panel, marks)?;
        }
        draw_image_plane(&bottom, sc, tr)?;
        root.present()?;
    }
    save(p, &svg)?;
    joints_page(&joints_path(p), sc, law, tr, x, marks)
}

/// `NAME-joints.EXT` beside `p`.
pub fn joints_path(p: &Path) -> PathBuf {
    let stem = p.file_stem().map_or("plot".into(), |s| s.to_string_lossy());
    let name = match p.extension() {
        Some(e) => format!("{stem}-joints.{}", e.to_string_lossy()),
        None => format!("{stem}-joints"),
    };
    p.with_file_name(name)
}

fn time_panels(sc: &Scenario, tr: &Trace) -> Vec<Panel> {
    let series = |v: &[f64], scale: f64| -> Vec<(f64, f64)> {
        tr.t.iter().zip(v).map(|(&t, &e)| (t, e * scale)).collect()
    };
    let mut panels = Vec::new();
    if tr.psi.iter().any(|p| p.is_finite()) {
        let mut lines = vec![Line::data("‖ψ‖", series(&tr.psi, 1.0), 2)];
        for (i, name) in ["R1", "R2"].into_iter().enumerate() {
            let pts: Vec<(f64, f64)> =
                tr.t.iter()
                    .zip(&tr.balls)
                    .filter(|(_, b)| b[i].is_finite())
                    .map(|(&t, b)| (t, b[i]))
                    .collect();
            if !pts.is_empty() {
                lines.push(Line::reference(ball_label(name, &pts), pts, i));
            }
        }
        panels.push(Panel {
            y_label: "‖ψ‖".into(),
            axis: Axis::Log,
            lines,
        });
    }
    panels.push(Panel {
        y_label: "tip error (mm)".into(),
        axis: Axis::Log,
        lines: vec![Line::data("tip error", series(&tr.tip_error, 1e3), 0)],
    });
    panels.push(Panel {
        y_label: "feature error (px)".into(),
        axis: Axis::Log,
        lines: vec![Line::data("‖ξd − ξ‖", series(&tr.feature_error, 1.0), 1)],
    });
    panels.push(Panel {
        y_label: "ξd − ξ (px)".into(),
        axis: Axis::Linear,
        lines: feature_components(sc, tr),
    });
    panels.push(Panel {
        y_label: "cond(J_R)".into(),
        axis: Axis::Log,
        lines: vec![Line::data(
            "σmax / σmin of J_R",
            condition_numbers(sc, tr),
            3,
        )],
    });
    panels.push(Panel {
        y_label: "depth (m)".into(),
        axis: Axis::Linear,
        lines: depths(sc, tr),
    });
    panels
}

/// Each feature's error ξd,i − ξi over time (x and y per point).
fn feature_components(sc: &Scenario, tr: &Trace) -> Vec<Line> {
    let (desired, names): (Vec<f64>, Vec<String>) = if sc.is_serial() {
        let (d, _) = sc.desired_view();
        let names = (0..d.len())
            .map(|i| format!("{}{}", ["x", "y"][i % 2], i / 2 + 1))
            .collect();
        (d, names)
    } else {
        let set = sc.feature_set();
        let d = set.desired(sc.camera().k(), sc.target.segment_length / 2.0);
        match set {
            vservo_model::FeatureSet::Points => (
                d.as_slice().to_vec(),
                ["x+", "y+", "x−", "y−"].map(String::from).to_vec(),
            ),
            vservo_model::FeatureSet::Centroid => (vec![d[0], d[1]], vec!["x̄".into(), "ȳ".into()]),
        }
    };
    let centroid = !sc.is_serial() && desired.len() == 2;
    (0..desired.len())
        .map(|j| {
            let pts =
                tr.t.iter()
                    .zip(&tr.points)
                    .map(|(&t, p)| {
                        let v = if centroid {
                            0.5 * (p[j] + p[j + 2])
                        } else {
                            p[j]
                        };
                        (t, desired[j] - v)
                    })
                    .collect();
            Line::data(names[j].clone(), pts, j)
        })
        .collect()
}

/// Depth: the planar arm's estimate Ẑ against the true plane distance; a
/// serial arm's true depth of each point in the camera frame against the
/// desired view's.
fn depths(sc: &Scenario, tr: &Trace) -> Vec<Line> {
    let Some(arm) = sc.serial_arm() else {
        let h = sc.camera.plane_distance;
        return vec![
            Line::data(
                "Ẑ (vision)",
                tr.t.iter().copied().zip(tr.depth.iter().copied()).collect(),
                0,
            ),
            Line::reference(
                format!("h = {h} m"),
                vec![(tr.t[0], h), (*tr.t.last().unwrap_or(&0.0), h)],
                BLACK_INDEX,
            ),
        ];
    };
    let cam = sc.eye_camera();
    let np = tr.pi_len / 3;
    let mut lines: Vec<Line> = (0..np)
        .map(|i| Line::data(format!("Z{}", i + 1), Vec::with_capacity(tr.t.len()), i))
        .collect();
    for ((&t, q), pi) in tr.t.iter().zip(&tr.q).zip(&tr.pi) {
        let q = vservo_model::serial::JointVector::from_column_slice(q);
        let to_cam = (arm.flange(&q) * cam.hand_eye).inverse();
        for (i, l) in lines.iter_mut().enumerate() {
            let p = nalgebra::Point3::new(pi[3 * i], pi[3 * i + 1], pi[3 * i + 2]);
            l.points.push((t, (to_cam * p).z));
        }
    }
    let to_cam = sc.desired_camera_in_target().inverse();
    let t1 = *tr.t.last().unwrap_or(&0.0);
    for (i, p) in sc.target.points.iter().enumerate().take(np) {
        let z = (to_cam * nalgebra::Point3::from(*p)).z;
        lines.push(Line::reference(
            format!("Z{} desired", i + 1),
            vec![(tr.t[0], z), (t1, z)],
            i,
        ));
    }
    lines
}

/// The joints' page: per joint, its torque beside the gravity it holds
/// (serial arms) and its limit, and its rate beside its velocity limit.
fn joints_page(
    p: &Path,
    sc: &Scenario,
    law: &str,
    tr: &Trace,
    x: Range<f64>,
    marks: &[Mark],
) -> Result<()> {
    let n = tr.joints.max(1);
    let limits = sc.serial_limits();
    let arm = sc.serial_arm();
    let row_h = 220;
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (1200, 40 + row_h * n as u32)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!("{} / {}: joint torques and rates", sc.name, law),
            ("sans-serif", 20),
        )?;
        let cells = root.split_evenly((n, 2));
        for j in 0..n {
            let col = |v: &[[f64; vservo_shm_types::MAX_JOINTS]]| -> Vec<(f64, f64)> {
                tr.t.iter().zip(v).map(|(&t, u)| (t, u[j])).collect()
            };
            let mut torque = vec![Line::data(format!("τ{}", j + 1), col(&tr.tau), j)];
            if let Some(arm) = &arm
                && sc.arm.gravity != 0.0
            {
                let g =
                    tr.t.iter()
                        .zip(&tr.q)
                        .map(|(&t, q)| {
                            let q = vservo_model::serial::JointVector::from_column_slice(q);
                            (t, arm.gravity_torque(&q)[j])
                        })
                        .collect();
                torque.push(Line::reference(format!("g{}(q)", j + 1), g, BLACK_INDEX));
            }
            let mut rate = vec![Line::data(format!("dq{}/dt", j + 1), col(&tr.qd), j)];
            let v = limits.velocity[j];
            if sc.is_serial() && v.is_finite() {
                rate.push(Line::reference(
                    format!("±{} limit", tick_sig(v)),
                    vec![(x.start, v), (x.end, v)],
                    BLACK_INDEX,
                ));
                // The pair has one legend entry.
                rate.push(Line::reference(
                    String::new(),
                    vec![(x.start, -v), (x.end, -v)],
                    BLACK_INDEX,
                ));
            }
            let unit =
                |prismatic: bool, a: &str, b: &str| if prismatic { a } else { b }.to_string();
            let prismatic = arm.as_ref().is_some_and(|a| {
                a.links()
                    .get(j)
                    .is_some_and(|l| l.kind == vservo_model::serial::JointKind::Prismatic)
            });
            draw_panel(
                &cells[2 * j],
                x.clone(),
                &Panel {
                    y_label: unit(prismatic, "force (N)", "torque (N·m)"),
                    axis: Axis::Linear,
                    lines: torque,
                },
                marks,
            )?;
            draw_panel(
                &cells[2 * j + 1],
                x.clone(),
                &Panel {
                    y_label: unit(prismatic, "rate (m/s)", "rate (rad/s)"),
                    axis: Axis::Linear,
                    lines: rate,
                },
                marks,
            )?;
        }
        root.present()?;
    }
    save(p, &svg)
}

/// The condition number of the image Jacobian J_R the controller uses
/// (measured ξ, estimated depth), at each step with valid features. A
/// serial arm's J_R (f × n) is evaluated at its desired depths, as
/// `controller.depth = "desired"` does.
fn condition_numbers(sc: &Scenario, tr: &Trace) -> Vec<(f64, f64)> {
    use vservo_model::FeatureSet;
    use vservo_model::linalg::singular_values_2;
    if let Some(arm) = sc.serial_arm() {
        return serial_condition_numbers(sc, &arm, tr);
    }
    let (arm, al) = (sc.arm(), sc.camera().alpha_lambda());
    let set = sc.feature_set();
    tr.t.iter()
        .zip(&tr.q)
        .zip(tr.points.iter().zip(&tr.depth))
        .map(|((&t, q), (p, &z))| {
            if !(p[0].is_finite() && z.is_finite() && z > 0.0) {
                return (t, f64::NAN);
            }
            let q = nalgebra::Vector2::new(q[0], q[1]);
            let jp = arm.jacobian(&q);
            let pts = nalgebra::SVector::<f64, 4>::new(p[0], p[1], p[2], p[3]);
            let (lo, hi) = match set {
                FeatureSet::Points => singular_values_2(
                    &vservo_model::ImageJacobian::<4>::from_points(&pts, al / z, q[0] + q[1], &jp)
                        .jr,
                ),
                FeatureSet::Centroid => singular_values_2(
                    &vservo_model::ImageJacobian::<2>::from_points(&pts, al / z, q[0] + q[1], &jp)
                        .jr,
                ),
            };
            (t, if lo > 0.0 { hi / lo } else { f64::INFINITY })
        })
        .collect()
}

fn serial_condition_numbers(
    sc: &Scenario,
    arm: &vservo_model::serial::SerialArm,
    tr: &Trace,
) -> Vec<(f64, f64)> {
    let cam = sc.eye_camera();
    let to_cam = sc.desired_camera_in_target().inverse();
    let depths: Vec<f64> = sc
        .target
        .points
        .iter()
        .map(|p| (to_cam * nalgebra::Point3::from(*p)).z)
        .collect();
    let (n, f) = (arm.n(), tr.features);
    tr.t.iter()
        .zip(&tr.q)
        .zip(&tr.points)
        .map(|((&t, q), p)| {
            if !p[0].is_finite() {
                return (t, f64::NAN);
            }
            let q = vservo_model::serial::JointVector::from_column_slice(q);
            let jr = cam.jacobian_at(arm, &q, &p[..f], &depths);
            let j = nalgebra::DMatrix::from_fn(f, n, |r, c| jr[(r, c)]);
            let sv = j.singular_values();
            let (lo, hi) = sv
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
            (t, if lo > 0.0 { hi / lo } else { f64::INFINITY })
        })
        .collect()
}

/// The measured image points over the run in the image's pixel frame (u
/// right, v down), each from a circle (start) to a square (end), the
/// desired points as crosses (Corke's `plot_p`): the whole frame, and
/// below it one inset per point zoomed to its motion, all insets at one
/// scale.
fn draw_image_plane<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    tr: &Trace,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (w, h) = (sc.camera.width as f64, sc.camera.height as f64);
    // Every arm's features are about the principal point.
    let (cu, cv) = sc.camera().principal_point();
    let desired: Vec<(f64, f64)> = if sc.is_serial() {
        let (d, _) = sc.desired_view();
        d.chunks(2).map(|p| (cu + p[0], cv + p[1])).collect()
    } else {
        let k = sc.camera().k();
        let d = sc.feature_set().desired(k, sc.target.segment_length / 2.0);
        match sc.feature_set() {
            vservo_model::FeatureSet::Points => {
                vec![(cu + d[0], cv + d[1]), (cu + d[2], cv + d[3])]
            }
            vservo_model::FeatureSet::Centroid => vec![(cu + d[0], cv + d[1])],
        }
    };
    let points = tr.features / 2;
    let paths: Vec<Vec<(f64, f64)>> = (0..points)
        .map(|i| {
            tr.points
                .iter()
                .filter(|p| p[0].is_finite())
                .map(|p| (cu + p[2 * i], cv + p[2 * i + 1]))
                .collect()
        })
        .collect();
    let names: Vec<String> = (0..points)
        .map(|i| match (sc.is_serial(), i) {
            (true, _) => format!("point {}", i + 1),
            (false, 0) => "point +".to_string(),
            (false, _) => "point −".to_string(),
        })
        .collect();
    let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 * 3 / 5);
    let all: Vec<usize> = (0..points).collect();
    let (u, v) = fit((-0.5..w - 0.5, -0.5..h - 0.5), top.dim_in_pixel());
    let plane = Plane {
        paths: &paths,
        desired: &desired,
        names: &names,
        frame: (w, h),
    };
    plane.draw(
        &top,
        "image plane: measured points (○ start, □ end), desired (×)",
        (u, v),
        &all,
    )?;
    // One scale for every inset: the largest motion, with a margin.
    let own = |i: usize| desired.get(i).filter(|_| desired.len() == points);
    let half = (0..points)
        .map(|i| {
            let (lo, hi) = bounds(paths[i].iter().chain(own(i)).copied());
            ((hi.0 - lo.0).max(hi.1 - lo.1) * 0.6).max(3.0)
        })
        .fold(0.0f64, f64::max);
    let cells = bottom.split_evenly((1, points.max(1)));
    for (i, cell) in cells.iter().enumerate().take(points) {
        let (lo, hi) = bounds(paths[i].iter().chain(own(i)).copied());
        let c = ((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0);
        let r = fit(
            (c.0 - half..c.0 + half, c.1 - half..c.1 + half),
            cell.dim_in_pixel(),
        );
        plane.draw(cell, &format!("{}, zoomed", names[i]), r, &[i])?;
    }
    Ok(())
}

/// The smallest and largest (u, v) of finite points.
fn bounds(points: impl Iterator<Item = (f64, f64)>) -> ((f64, f64), (f64, f64)) {
    let (mut lo, mut hi) = ((f64::MAX, f64::MAX), (f64::MIN, f64::MIN));
    for (u, v) in points.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        lo = (lo.0.min(u), lo.1.min(v));
        hi = (hi.0.max(u), hi.1.max(v));
    }
    if lo.0 > hi.0 {
        return ((0.0, 0.0), (0.0, 0.0));
    }
    (lo, hi)
}

/// Widens the narrower of `u` and `v` so that a pixel is as long on both
/// axes of a plot of `dim` pixels (less its axes' labels).
fn fit((u, v): (Range<f64>, Range<f64>), dim: (u32, u32)) -> (Range<f64>, Range<f64>) {
    let aspect = dim.0.saturating_sub(90).max(1) as f64 / dim.1.saturating_sub(80).max(1) as f64;
    let (cx, cy) = ((u.start + u.end) / 2.0, (v.start + v.end) / 2.0);
    let (mut hw, mut hh) = ((u.end - u.start) / 2.0, (v.end - v.start) / 2.0);
    if hw / hh < aspect {
        hw = hh * aspect;
    } else {
        hh = hw / aspect;
    }
    (cx - hw..cx + hw, cy - hh..cy + hh)
}

/// What one image-plane chart draws.
struct Plane<'a> {
    paths: &'a [Vec<(f64, f64)>],
    desired: &'a [(f64, f64)],
    names: &'a [String],
    frame: (f64, f64),
}

impl Plane<'_> {
    /// The points `which` over (u, v): paths, start and end, desired, and
    /// the frame's edge where all of it is in view.
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        caption: &str,
        (u, v): (Range<f64>, Range<f64>),
        which: &[usize],
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let mut chart = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 15))
            .margin(10)
            .x_label_area_size(32)
            .y_label_area_size(58)
            // v grows downwards, as in the image.
            .build_cartesian_2d(u.clone(), v.end..v.start)?;
        let step = (u.end - u.start) / 8.0;
        chart
            .configure_mesh()
            .x_desc("u (px)")
            .y_desc("v (px)")
            .x_label_formatter(&|x| linear_tick(*x, step))
            .y_label_formatter(&|y| linear_tick(*y, step))
            .draw()?;
        let (w, h) = self.frame;
        // Pixel i covers [i − ½, i + ½].
        let edge = [
            (-0.5, -0.5),
            (w - 0.5, -0.5),
            (w - 0.5, h - 0.5),
            (-0.5, h - 0.5),
            (-0.5, -0.5),
        ];
        let within =
            |p: &(f64, f64)| (u.start..=u.end).contains(&p.0) && (v.start..=v.end).contains(&p.1);
        if edge.iter().all(within) {
            chart
                .draw_series(LineSeries::new(edge, BLACK.stroke_width(1)))?
                .label(format!("frame edge ({w} × {h})"))
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(1))
                });
        }
        let inside = |p: &(f64, f64)| u.contains(&p.0) && v.contains(&p.1);
        for &i in which {
            let color = palette(i);
            let mut path: Vec<(f64, f64)> = self.paths[i].iter().copied().filter(inside).collect();
            if let (Some(&s), Some(&e)) = (path.first(), path.last()) {
                // One point per pixel: a path that stays on one pixel is
                // no line to stroke.
                path.dedup_by_key(|p| chart.backend_coord(p));
                if path.len() < 2 {
                    path.clear();
                }
                chart
                    .draw_series(LineSeries::new(path, color.stroke_width(2)))?
                    .label(self.names[i].clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
                chart.draw_series(std::iter::once(Circle::new(s, 5, color.stroke_width(2))))?;
                chart.draw_series(std::iter::once(
                    EmptyElement::at(e) + Rectangle::new([(-4, -4), (4, 4)], color.filled()),
                ))?;
            }
        }
        // The desired points: all of them on the whole frame, a point's own
        // in its inset (the centroid's desired point is no one point's).
        let own = self.desired.len() == self.paths.len();
        let cross = |d: &(f64, f64)| Cross::new(*d, 7, palette(BLACK_INDEX).stroke_width(2));
        if which.len() == self.paths.len() {
            chart.draw_series(self.desired.iter().filter(|d| inside(d)).map(cross))?;
        } else if own {
            chart.draw_series(
                which
                    .iter()
                    .map(|&i| &self.desired[i])
                    .filter(|d| inside(d))
                    .map(cross),
            )?;
        }
        // An inset's caption names its point; a legend would hide it.
        if which.len() == self.paths.len() {
            legend(&mut chart)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_as_numbers_and_powers_of_ten() {
        assert_eq!(tick(9.0), "9");
        assert_eq!(tick(2.5), "2.5");
        assert_eq!(tick(0.001), "0.001");
        assert_eq!(tick(1e-6), "1e-6");
        assert_eq!(tick(1e5), "1e5");
        assert_eq!(tick(0.0), "0");
    }

    #[test]
    fn linear_ticks_have_the_decimals_their_spacing_needs() {
        assert_eq!(linear_tick(0.8005, 0.0002), "0.8005");
        assert_eq!(linear_tick(-7e-18, 0.005), "0");
        assert_eq!(linear_tick(250.0, 10.0), "250");
    }

    #[test]
    fn a_log_axis_has_a_floor_at_most_eight_decades_down() {
        let (f, t) = log_range([1e-116, 0.0, 3.0, 250.0].into_iter()).unwrap();
        assert_eq!((f, t), (1e-6, 1e3));
        assert!(log_range([0.0, f64::NAN].into_iter()).is_none());
        // Exact zeros are drawn on the floor, not dropped.
        let s = segments(
            &[(0.0, 1.0), (1.0, 0.0), (2.0, f64::NAN), (3.0, 2.0)],
            Some(1e-6),
        );
        assert_eq!(s, vec![vec![(0.0, 1.0), (1.0, 1e-6)], vec![(3.0, 2.0)]]);
    }

    #[test]
    fn the_joints_page_sits_beside_the_plot() {
        assert_eq!(
            joints_path(Path::new("/a/run.png")),
            Path::new("/a/run-joints.png")
        );
        assert_eq!(joints_path(Path::new("b.svg")), Path::new("b-joints.svg"));
    }
}

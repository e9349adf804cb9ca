//! SVG plots: the Fig. 2 sweep and run time series.

use std::path::Path;

use anyhow::{Context, Result};
use plotters::prelude::*;
use vservo_model::Scenario;

/// One line of a log-scale plot.
pub struct Series<'a> {
    /// Legend label.
    pub label: String,
    /// (x, y) points; non-positive or non-finite y are skipped.
    pub points: &'a [(f64, f64)],
    /// Colour index.
    pub color: usize,
    /// Dashed reference line instead of a data line.
    pub reference: bool,
}

fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(80, 80, 80),
    ];
    C[i % C.len()]
}

/// Draws several panels stacked vertically, each with a log-scale y axis.
pub fn log_panels(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[(&str, Vec<Series<'_>>)],
) -> Result<()> {
    let height = 320 * panels.len() as u32 + 40;
    let root = SVGBackend::new(path, (900, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 20))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, (y_label, series)) in areas.iter().zip(panels) {
        let pts = series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.1 > 0.0 && p.1.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if x0 >= x1 {
            x1 = x0 + 1.0;
        }
        if y0 > y1 {
            (y0, y1) = (1e-3, 1.0);
        }
        // At most ten decades: an error that decays to round-off (‖ψ‖ reaches
        // 1e-122 at rest) would squash everything else into the top row.
        y0 = y0.max(y1 * 1e-10);
        let (y0, y1) = (
            10f64.powf(y0.log10().floor()),
            10f64.powf(y1.log10().ceil().max(y0.log10().floor() + 1.0)),
        );
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(*y_label)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        for s in series {
            let color = palette(s.color);
            let data: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|p| p.1 > 0.0 && p.1.is_finite())
                .map(|(x, y)| (x, y.max(y0)))
                .collect();
            let style = if s.reference {
                color.stroke_width(1)
            } else {
                color.stroke_width(2)
            };
            let drawn = chart.draw_series(LineSeries::new(data.clone(), style))?;
            drawn.label(s.label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
            if !s.reference && data.len() <= 32 {
                chart.draw_series(data.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Draws a run's tip and feature errors, and ‖ψ‖ against R1 and R2 as they
/// were in force at each step, against time.
pub fn trace(p: &Path, sc: &Scenario, law: &str, tr: &vservo_runtime::trace::Trace) -> Result<()> {
    let series = |v: &[f64], scale: f64| -> Vec<(f64, f64)> {
        tr.t.iter().zip(v).map(|(&t, &e)| (t, e * scale)).collect()
    };
    let (tip, fe, psi) = (
        series(&tr.tip_error, 1e3),
        series(&tr.feature_error, 1.0),
        series(&tr.psi, 1.0),
    );
    // R1 and R2 as they were in force at each step: widening moves them.
    let line = |i: usize| {
        let pts: Vec<(f64, f64)> =
            tr.t.iter()
                .zip(&tr.balls)
                .filter(|(_, b)| b[i].is_finite())
                .map(|(&t, b)| (t, b[i]))
                .collect();
        (!pts.is_empty()).then_some(pts)
    };
    let (r1, r2) = (line(0), line(1));
    let mut psi_series = vec![Series {
        label: "‖ψ‖".into(),
        points: &psi,
        color: 2,
        reference: false,
    }];
    if let Some(r) = &r1 {
        psi_series.push(Series {
            label: "R1".into(),
            points: r,
            color: 0,
            reference: true,
        });
    }
    if let Some(r) = &r2 {
        psi_series.push(Series {
            label: "R2".into(),
            points: r,
            color: 1,
            reference: true,
        });
    }
    let mut panels = Vec::new();
    if psi.iter().any(|p| p.1.is_finite()) {
        panels.push(("‖ψ‖", psi_series));
    }
    panels.push((
        "tip error (mm)",
        vec![Series {
            label: "tip error".into(),
            points: &tip,
            color: 0,
            reference: false,
        }],
    ));
    panels.push((
        "feature error (px)",
        vec![Series {
            label: "‖ξd − ξ‖".into(),
            points: &fe,
            color: 1,
            reference: false,
        }],
    ));
    log_panels(
        p,
        &format!("{} / {} (T = {} s)", sc.name, law, sc.master.maneuver_time),
        "t (s)",
        &panels,
    )
}

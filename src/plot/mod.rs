//! Plots: the Fig. 2 sweep and a run's time series and image-plane
//! trajectories, as SVG, or PNG when the file's name ends in `.png` (the SVG
//! rasterised by resvg, its text in the system's fonts).

mod run;

pub use run::{Mark, marks_of, trace};

use std::path::Path;

use anyhow::{Context, Result};
use plotters::prelude::*;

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

/// The palette's black, for references (bounds, limits, model values).
pub(crate) const BLACK_INDEX: usize = usize::MAX;

pub(crate) fn palette(i: usize) -> RGBColor {
    if i == BLACK_INDEX {
        return RGBColor(0, 0, 0);
    }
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
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, height)).into_drawing_area();
        draw_log_panels(&root, title, x_label, panels)?;
        root.present()?;
    }
    save(path, &svg)
}

/// Writes `svg` to `path`: as it is, or rasterised when the name ends in
/// `.png`.
pub fn save(path: &Path, svg: &str) -> Result<()> {
    let png = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !png {
        return std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()));
    }
    let mut opt = resvg::usvg::Options::default();
    let db = opt.fontdb_mut();
    db.load_system_fonts();
    // The plots ask for the generic `sans-serif`: give it a sans face this
    // machine has (fontdb's default, Arial, is rarely installed on Linux).
    let sans = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "FreeSans"]
        .into_iter()
        .find(|f| {
            db.faces()
                .any(|face| face.families.iter().any(|(n, _)| n == f))
        });
    if let Some(f) = sans {
        db.set_sans_serif_family(f);
    }
    let tree = resvg::usvg::Tree::from_str(svg, &opt).context("reading the plot's SVG")?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .context("a plot of zero size")?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    pixmap
        .save_png(path)
        .with_context(|| format!("writing {}", path.display()))
}

fn draw_log_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    panels: &[(&str, Vec<Series<'_>>)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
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
        legend(&mut chart)?;
    }
    Ok(())
}

/// The legend every panel has, in its upper right corner.
pub(crate) fn legend<'a, DB, CT>(chart: &mut ChartContext<'a, DB, CT>) -> Result<()>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    CT: plotters::coord::CoordTranslate,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}

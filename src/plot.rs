//! Plots: the Fig. 2 sweep and a run's time series and image-plane
//! trajectories, as SVG, or PNG when the file's name ends in `.png` (the SVG
//! rasterised by resvg, its text in the system's fonts).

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
    let cond = condition_numbers(sc, tr);
    panels.push((
        "cond(J_R)",
        vec![Series {
            label: "σmax / σmin of J_R".into(),
            points: &cond,
            color: 3,
            reference: false,
        }],
    ));
    let title = format!("{} / {} (T = {} s)", sc.name, law, sc.master.maneuver_time);
    let log_h = 320 * panels.len() as u32 + 40;
    let (tau_h, plane_h) = (340, 640);
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (900, log_h + tau_h + plane_h)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, rest) = root.split_vertically(log_h);
        let (mid, bottom) = rest.split_vertically(tau_h);
        draw_log_panels(&top, &title, "t (s)", &panels)?;
        draw_torques(&mid, tr)?;
        draw_image_plane(&bottom, sc, tr)?;
        root.present()?;
    }
    save(p, &svg)
}

/// The condition number of the image Jacobian J_R the controller uses
/// (measured ξ, estimated depth), at each step with valid features. A
/// serial arm's J_R (f × n) is evaluated at its desired depths, as
/// `controller.depth = "desired"` does.
fn condition_numbers(sc: &Scenario, tr: &vservo_runtime::trace::Trace) -> Vec<(f64, f64)> {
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
        .filter(|(_, (p, z))| p[0].is_finite() && z.is_finite() && **z > 0.0)
        .map(|((&t, q), (p, &z))| {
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
    tr: &vservo_runtime::trace::Trace,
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
        .filter(|(_, p)| p[0].is_finite())
        .map(|((&t, q), p)| {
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

fn draw_torques<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    tr: &vservo_runtime::trace::Trace,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (t0, t1) = (
        tr.t.first().copied().unwrap_or(0.0),
        tr.t.last().copied().unwrap_or(1.0).max(1e-9),
    );
    let finite = tr
        .tau
        .iter()
        .flat_map(|u| u[..tr.joints].iter())
        .copied()
        .filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let pad = ((hi - lo) * 0.05).max(1e-6);
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("joint torque (N·m)")
        .draw()?;
    for j in 0..tr.joints {
        let color = palette(j);
        let data: Vec<(f64, f64)> =
            tr.t.iter()
                .zip(&tr.tau)
                .filter(|(_, u)| u[j].is_finite())
                .map(|(&t, u)| (t, u[j]))
                .collect();
        chart
            .draw_series(LineSeries::new(data, color.stroke_width(2)))?
            .label(format!("τ{}", j + 1))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    legend(&mut chart)?;
    Ok(())
}

/// The measured image points over the run in the image's pixel frame (u
/// right, v down), each from a circle (start) to a square (end), and the
/// desired points as crosses: Corke's `plot_p`.
fn draw_image_plane<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    sc: &Scenario,
    tr: &vservo_runtime::trace::Trace,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (w, h) = (sc.camera.width as f64, sc.camera.height as f64);
    // A serial arm's features are pixels already; the planar arm's are
    // about the principal point.
    let ((cu, cv), desired): ((f64, f64), Vec<(f64, f64)>) = if sc.is_serial() {
        let (d, _) = sc.desired_view();
        ((0.0, 0.0), d.chunks(2).map(|p| (p[0], p[1])).collect())
    } else {
        let (cu, cv) = sc.camera().principal_point();
        let k = sc.camera().k();
        let d = sc.feature_set().desired(k, sc.target.segment_length / 2.0);
        let desired = match sc.feature_set() {
            vservo_model::FeatureSet::Points => {
                vec![(cu + d[0], cv + d[1]), (cu + d[2], cv + d[3])]
            }
            vservo_model::FeatureSet::Centroid => vec![(cu + d[0], cv + d[1])],
        };
        ((cu, cv), desired)
    };
    let points = tr.features / 2;
    let mut chart = ChartBuilder::on(area)
        .caption(
            "image plane: measured points (○ start, □ end), desired (×)",
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        // v grows downwards, as in the image.
        .build_cartesian_2d(0.0..w, h..0.0)?;
    chart
        .configure_mesh()
        .x_desc("u (px)")
        .y_desc("v (px)")
        .draw()?;
    for i in 0..points {
        let color = palette(i);
        let path: Vec<(f64, f64)> = tr
            .points
            .iter()
            .filter(|p| p[0].is_finite())
            .map(|p| (cu + p[2 * i], cv + p[2 * i + 1]))
            .collect();
        if let (Some(&s), Some(&e)) = (path.first(), path.last()) {
            chart
                .draw_series(LineSeries::new(path, color.stroke_width(2)))?
                .label(match (sc.is_serial(), i) {
                    (true, _) => format!("point {}", i + 1),
                    (false, 0) => "point +".to_string(),
                    (false, _) => "point −".to_string(),
                })
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
            chart.draw_series(std::iter::once(Circle::new(s, 5, color.stroke_width(2))))?;
            chart.draw_series(std::iter::once(Rectangle::new(
                [(e.0 - 4.0, e.1 - 4.0), (e.0 + 4.0, e.1 + 4.0)],
                color.filled(),
            )))?;
        }
    }
    chart.draw_series(
        desired
            .iter()
            .map(|&p| Cross::new(p, 7, palette(5).stroke_width(2))),
    )?;
    legend(&mut chart)?;
    Ok(())
}

/// The legend every panel has, in its upper right corner.
fn legend<'a, DB, CT>(chart: &mut ChartContext<'a, DB, CT>) -> Result<()>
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

//! `vservo sim`: the whole loop in one process, the stage cores called in
//! order each step.

use std::path::PathBuf;

use vservo_model::scenario::VisionMode;
use vservo_runtime::inprocess;
use vservo_runtime::report::{Header, MetricsReport, SafetyReport, SimReport};
use vservo_supervisor::record;

use super::args::{ScenarioArgs, parse_law, write_json};
use super::error::Failure;
use crate::summary;
use vservo_runtime::exit::{EXIT_OK, EXIT_SAFE_HOLD};

/// Run the whole loop in one process, the stage cores called in order each step.
#[derive(clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Write the JSON report here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Draw the run against time (events, ‖ψ‖ with R1 and R2, errors, cond(J_R), depth) over its image plane, and a page per joint as NAME-joints.EXT beside it: SVG, or PNG when the name ends in `.png`.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Record every step to this MCAP file, as `run --record` does (log
    /// time is simulated time).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Record every Nth camera frame (0: none).
    #[arg(long, default_value_t = 20)]
    pub record_image_every: u64,
    /// Downsample recorded frames by this factor per side.
    #[arg(long, default_value_t = 2)]
    pub record_image_scale: u32,
    /// How the recording's chunks are compressed: lz4, zstd (smaller,
    /// slower to write) or none (fastest to write, largest).
    #[arg(long, default_value = "lz4", value_name = "KIND")]
    pub record_compression: String,
    /// Serve the recording's channels live to Foxglove over its WebSocket
    /// protocol at HOST:PORT (port 0: any free one; the address taken is
    /// printed), the loop paced to real time unless --pace says otherwise.
    #[arg(long, value_name = "HOST:PORT")]
    pub foxglove: Option<String>,
    /// Run the loop at this multiple of real time (1: real time; 0: as
    /// fast as it goes, the default without --foxglove).
    #[arg(long, value_name = "FACTOR", allow_hyphen_values = true)]
    pub pace: Option<f64>,
}

/// Runs `vservo sim`.
pub fn run(a: SimArgs) -> Result<i32, Failure> {
    let sc = a.scenario.load_any()?;
    super::args::check_run_outputs(&a.scenario, &a.record, &a.report, &a.plot)?;
    super::run_cmd::compression(&a.record_compression)?;
    let law = a.scenario.law.as_deref().map(parse_law).transpose()?;
    let live = a
        .foxglove
        .as_deref()
        .map(super::run_cmd::foxglove_address)
        .transpose()?;
    let pace = a.pace.unwrap_or(if live.is_some() { 1.0 } else { 0.0 });
    if !(pace.is_finite() && pace >= 0.0) {
        return Err(super::error::BadInput(format!(
            "--pace: expected a factor ≥ 0 (1: real time, 0: as fast as it goes), got {pace}"
        ))
        .into());
    }
    let mut recorder = match (&a.record, live) {
        (None, None) => None,
        (p, live) => Some(start_recorder(
            p.as_deref().unwrap_or(std::path::Path::new("")),
            &sc,
            &a,
            live,
        )?),
    };
    // The wall-clock time step k is due at when paced.
    let started = std::time::Instant::now();
    let step_s = sc.dt() / pace;
    // On a terminal, a bar with the loop's live figures; plain output
    // otherwise.
    let bar = std::io::IsTerminal::is_terminal(&std::io::stderr())
        .then(|| vservo_supervisor::launch::progress_bar(sc.steps()));
    let res = if recorder.is_some() || bar.is_some() || pace > 0.0 {
        let mut tap = |t: inprocess::Tap<'_>| {
            if pace > 0.0 {
                let due = std::time::Duration::from_secs_f64(t.state.step as f64 * step_s);
                if let Some(wait) = due.checked_sub(started.elapsed()) {
                    std::thread::sleep(wait);
                }
            }
            if let Some(r) = recorder.as_mut() {
                record_step(r, &t);
            }
            if let Some(b) = &bar
                && t.state.step.is_multiple_of(1000)
            {
                b.set_position(t.state.step);
                let psi = t.status.map_or(f64::NAN, |s| s.psi);
                b.set_message(format!("t = {:.2} s  ‖ψ‖ {psi:.3}", t.state.sim_time));
            }
        };
        inprocess::run_tapped(&sc, law, a.plot.is_some(), true, Some(&mut tap))
    } else {
        inprocess::run(&sc, law, a.plot.is_some(), true)
    };
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    // A recording that failed (its disk full) is said after the report,
    // which is still written.
    let recording = recorder.map(|r| r.finish()).transpose();
    let info = res.controller;
    let report = SimReport {
        header: Header {
            scenario: sc.name.clone(),
            law: info.law.name().into(),
            feature_set: info.feature_set.name().into(),
            target_motion: info.target_motion.into(),
            vision: match sc.vision.mode {
                VisionMode::Pixels => "pixels",
                VisionMode::Ideal => "ideal",
            }
            .into(),
            depth: info.depth.map(Into::into),
            mode: "inprocess".into(),
            maneuver_time_s: sc.master.maneuver_time,
            gap_policy: sc.controller.gap_policy.name().into(),
            steps: res.steps,
            steps_per_s: res.steps_per_s,
            trajectory_digest: res.digest.hex(),
        },
        metrics: MetricsReport::from(&res.metrics),
        safety: res.monitor.as_ref().map(|(cert, m)| {
            let (psi, monitor) = m.report();
            SafetyReport {
                certificate: cert.report(),
                psi,
                monitor,
            }
        }),
    };
    let held = res
        .monitor
        .as_ref()
        .is_some_and(|(_, m)| m.hold_at.is_some());
    summary::print_sim(&report);
    if let Some(p) = &a.report {
        write_json(p, &report)?;
    }
    if let (Some(p), Some(tr)) = (a.plot.as_deref(), res.trace.as_ref()) {
        crate::plot::trace(p, &sc, info.law.name(), tr, &[])?;
    }
    recording?;
    Ok(if held { EXIT_SAFE_HOLD } else { EXIT_OK })
}

/// The recorder of `sim`: to the file `p` (none when empty) and, with
/// `live`, the Foxglove live view.
fn start_recorder(
    p: &std::path::Path,
    sc: &vservo_model::Scenario,
    a: &SimArgs,
    live: Option<std::net::SocketAddr>,
) -> anyhow::Result<record::Recorder> {
    if a.record_image_scale > 64 {
        return Err(super::error::BadInput(format!(
            "--record-image-scale: expected at most 64, got {}",
            a.record_image_scale
        ))
        .into());
    }
    let images = record::ImageOptions {
        every: a.record_image_every,
        scale: a.record_image_scale.max(1),
    };
    let mut meta = std::collections::BTreeMap::new();
    meta.insert("scenario".into(), sc.name.clone());
    meta.insert("mode".into(), "inprocess".into());
    meta.insert("scenario_toml".into(), sc.to_toml());
    if let Some(l) = &a.scenario.law {
        meta.insert("law".into(), l.clone());
    }
    let mut ctx = record::RecordContext::new(sc, true, images.every);
    ctx.compression = super::run_cmd::compression(&a.record_compression)?;
    ctx.live = live;
    record::Recorder::start_with(p, images, meta, Some(ctx), true)
}

/// One step of the in-process loop, recorded as the supervisor records a
/// four-process step.
fn record_step(r: &mut record::Recorder, t: &inprocess::Tap<'_>) {
    r.push(record::Record::State(*t.state));
    r.push(record::Record::Truth(*t.truth));
    if let Some(f) = t.frame {
        r.push_frame(f);
    }
    r.push(record::Record::Features(*t.features));
    r.push(record::Record::Torque(*t.torque));
    if let Some(s) = t.status {
        r.push(record::Record::Status(*s));
    }
}

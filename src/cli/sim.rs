//! `vservo sim`: the whole loop in one process, the stage cores called in
//! order each step.

use std::path::PathBuf;

use vservo_model::scenario::VisionMode;
use vservo_runtime::inprocess;
use vservo_runtime::report::{Header, MetricsReport, SafetyReport, SimReport, to_json};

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
    /// Draw tip and feature errors against time (SVG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Runs `vservo sim`.
pub fn run(a: SimArgs) -> Result<i32, Failure> {
    let sc = a.scenario.load()?;
    let law = a.scenario.law.as_deref().map(parse_law).transpose()?;
    let res = inprocess::run(&sc, law, a.plot.is_some(), true);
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
            mode: "inprocess".into(),
            maneuver_time_s: sc.master.maneuver_time,
            gap_policy: sc.controller.gap_policy.name().into(),
            steps: res.steps,
            steps_per_s: res.steps_per_s,
            trajectory_digest: res.digest.hex(),
        },
        metrics: MetricsReport::from(&res.metrics),
        safety: res.monitor.as_ref().map(|(cert, m)| {
            let (psi, monitor) = m.to_json();
            SafetyReport {
                certificate: cert.to_json(),
                psi,
                monitor,
            }
        }),
    };
    let held = res
        .monitor
        .as_ref()
        .is_some_and(|(_, m)| m.hold_at.is_some());
    let json = to_json(&report);
    summary::print(&json);
    if let Some(p) = &a.report {
        write_json(p, &json)?;
    }
    if let (Some(p), Some(tr)) = (a.plot.as_deref(), res.trace.as_ref()) {
        crate::plot::trace(p, &sc, info.law.name(), tr)?;
    }
    Ok(if held { EXIT_SAFE_HOLD } else { EXIT_OK })
}

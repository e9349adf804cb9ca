//! `vservo certify`: the stability certificate of Theorems 1–2 along the
//! scenario's nominal trajectory, and which guarantee the run's law has.

use std::path::PathBuf;

use vservo_model::Law;
use vservo_safety::Guarantee;

use super::args::{ScenarioArgs, parse_law, write_json};
use super::error::Failure;

/// Compute the stability certificate of Theorems 1–2 along the scenario's nominal trajectory.
#[derive(clap::Args)]
pub struct CertifyArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Write the certificate as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs `vservo certify`.
pub fn run(a: CertifyArgs) -> Result<i32, Failure> {
    let sc = a.scenario.load_any()?;
    let law = match a.scenario.law.as_deref() {
        Some(l) => parse_law(l)?,
        None => sc.controller.law,
    };
    let c = vservo_safety::certify(&sc);
    let g = Guarantee::of(law);
    print!("{}", vservo_safety::certificate::render(&c, &sc.name));
    let mut verdict = certify_verdict(&c, g, law);
    if sc.is_serial() {
        verdict = format!(
            "{verdict} (in a run of a serial arm the extremes are held as certified, not widened to the run's pose)"
        );
    }
    println!("  law {}: {verdict}", law.name());
    if let Some(p) = &a.json {
        let report = CertifyReport {
            certificate: c.report(),
            law: law.name(),
            guarantee: g.name(),
            guarantee_note: g.describe(law),
            applies: match g {
                Guarantee::Theorem2 => c.certified(),
                Guarantee::Theorem1 => c.theorem1_rho().is_some(),
                Guarantee::None => false,
            },
        };
        write_json(p, &report)?;
    }
    Ok(vservo_runtime::exit::EXIT_OK)
}

/// What the certificate means for the law of the run.
fn certify_verdict(
    c: &vservo_safety::Certificate,
    g: vservo_safety::Guarantee,
    law: Law,
) -> String {
    match g {
        Guarantee::Theorem2 if c.certified() => format!(
            "{}; the monitor holds ‖ψ‖ against R1 and R2",
            g.describe(law)
        ),
        Guarantee::Theorem1 => match c.theorem1_rho() {
            Some(rho) => format!(
                "{}; ρ = {rho:.6}, and the monitor holds ‖ψ‖ against it",
                g.describe(law)
            ),
            None => format!(
                "{}, but its assumptions fail here: the monitor watches the raw feature error",
                g.describe(law)
            ),
        },
        Guarantee::Theorem2 => format!(
            "{}, but the certificate fails here: the monitor watches the raw feature error",
            g.describe(law)
        ),
        Guarantee::None => format!(
            "{}: the certificate above does not apply to it, and the monitor watches the raw feature error",
            g.describe(law)
        ),
    }
}

/// The report of `vservo certify --json`: the certificate and what it means
/// for the law.
#[derive(serde::Serialize, schemars::JsonSchema)]
pub(super) struct CertifyReport {
    /// The certificate's keys, at the top level.
    #[serde(flatten)]
    certificate: vservo_safety::CertificateReport,
    /// The law it was read for.
    law: &'static str,
    /// That law's guarantee.
    guarantee: &'static str,
    /// What the guarantee says.
    guarantee_note: String,
    /// Whether the certificate gives that guarantee here.
    applies: bool,
}

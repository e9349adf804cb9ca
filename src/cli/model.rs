//! `vservo model`: an arm's dynamics and kinematics at one state — what a
//! user checks first when they enter their own arm.

use std::path::PathBuf;

use serde_json::{Value, json};
use vservo_model::serial::{JointVector, MAX_JOINTS, SerialArm};

use super::error::{BadInput, Failure};
use vservo_runtime::exit::EXIT_OK;

/// `vservo model` flags.
#[derive(clap::Args)]
pub struct ModelArgs {
    /// A built-in arm: puma560 (Corke's Puma 560, standard DH, motor
    /// inertia on M's diagonal) or two-link (the paper's arm as a DH table).
    #[arg(long, default_value = "puma560")]
    pub arm: String,
    /// Joint positions, one per joint (rad; m for a prismatic joint).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub q: Vec<f64>,
    /// Joint velocities (rad/s; default zero).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub qd: Vec<f64>,
    /// Write the figures as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

fn joints(flag: &str, v: &[f64], n: usize) -> Result<JointVector, BadInput> {
    if v.len() != n {
        return Err(BadInput(format!(
            "{flag}: expected {n} values, one per joint of the arm, got {}",
            v.len()
        )));
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite() || x.abs() > 1e3) {
        return Err(BadInput(format!(
            "{flag}: expected finite values of at most 1000 in size, got {x}"
        )));
    }
    let mut q = JointVector::zeros();
    q.as_mut_slice()[..n].copy_from_slice(v);
    Ok(q)
}

fn rows(m: impl Fn(usize, usize) -> f64, r: usize, c: usize) -> Value {
    json!(
        (0..r)
            .map(|i| (0..c).map(|j| m(i, j)).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    )
}

/// Runs `vservo model`.
pub fn run(a: ModelArgs) -> Result<i32, Failure> {
    let arm = match a.arm.as_str() {
        "puma560" => SerialArm::puma560(),
        "two-link" => SerialArm::planar_two_link(&vservo_model::ArmParams::paper()),
        other => {
            return Err(BadInput(format!(
                "--arm: expected puma560 or two-link, got `{other}`"
            ))
            .into());
        }
    };
    let n = arm.n();
    debug_assert!(n <= MAX_JOINTS);
    let q = joints("--q", &a.q, n)?;
    let qd = if a.qd.is_empty() {
        JointVector::zeros()
    } else {
        joints("--qd", &a.qd, n)?
    };
    let m = arm.mass_matrix(&q);
    let c = arm.coriolis(&q, &qd);
    let g = arm.gravity_torque(&q);
    let flange = arm.flange(&q).to_homogeneous();
    let j = arm.jacobian(&q, &nalgebra::Isometry3::identity());
    let v = json!({
        "arm": a.arm,
        "n": n,
        "q": &q.as_slice()[..n],
        "qd": &qd.as_slice()[..n],
        "m": rows(|i, k| m[(i, k)], n, n),
        "c": &c.as_slice()[..n],
        "g": &g.as_slice()[..n],
        "flange_pose": rows(|i, k| flange[(i, k)], 4, 4),
        "flange_jacobian": rows(|i, k| j[(i, k)], 6, n),
    });
    let fmt = |x: &[f64]| {
        x.iter()
            .map(|v| format!("{v:>12.6}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!("vservo model: arm {} ({n} joints)", a.arm);
    println!("M(q) (kg m², motor inertia on the diagonal):");
    for i in 0..n {
        let r: Vec<f64> = (0..n).map(|k| m[(i, k)]).collect();
        println!("  {}", fmt(&r));
    }
    println!("c(q, q̇) = C q̇:  {}", fmt(&c.as_slice()[..n]));
    println!("g(q):           {}", fmt(&g.as_slice()[..n]));
    println!("flange pose (world, m):");
    for i in 0..4 {
        let r: Vec<f64> = (0..4).map(|k| flange[(i, k)]).collect();
        println!("  {}", fmt(&r));
    }
    if let Some(p) = &a.json {
        std::fs::write(p, serde_json::to_string_pretty(&v).expect("JSON"))
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", p.display()))?;
    }
    Ok(EXIT_OK)
}

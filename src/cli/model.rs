//! `vservo model`: an arm's dynamics and kinematics at one state — what a
//! user checks first when they enter their own arm.

use std::path::PathBuf;

use serde_json::{Value, json};
use vservo_model::eye_in_hand::{MAX_POINTS, PinholeCamera};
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
    /// Target points in the world frame (m), x,y,z for each, all in one
    /// list (at most 8 points): adds the camera's view of them — a pinhole
    /// of 800 px focal length and 640 × 480 px at the flange, looking along
    /// the flange's z.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub points: Vec<f64>,
    /// Write the figures as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// The built-in camera of `vservo model --points`.
fn flange_camera() -> PinholeCamera {
    PinholeCamera {
        fx: 800.0,
        fy: 800.0,
        cu: 320.0,
        cv: 240.0,
        width: 640.0,
        height: 480.0,
        hand_eye: nalgebra::Isometry3::identity(),
    }
}

fn points(v: &[f64]) -> Result<Vec<nalgebra::Vector3<f64>>, BadInput> {
    if !v.len().is_multiple_of(3) || v.len() / 3 > MAX_POINTS {
        return Err(BadInput(format!(
            "--points: expected x,y,z for each of 1 to {MAX_POINTS} points, got {} values",
            v.len()
        )));
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite() || x.abs() > 1e3) {
        return Err(BadInput(format!(
            "--points: expected finite coordinates of at most 1000 m, got {x}"
        )));
    }
    Ok(v.chunks(3)
        .map(|c| nalgebra::Vector3::new(c[0], c[1], c[2]))
        .collect())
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
    let targets = points(&a.points)?;
    let m = arm.mass_matrix(&q);
    let c = arm.coriolis(&q, &qd);
    let g = arm.gravity_torque(&q);
    let flange = arm.flange(&q).to_homogeneous();
    let j = arm.jacobian(&q, &nalgebra::Isometry3::identity());
    let mut v = json!({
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
    let view = (!targets.is_empty()).then(|| flange_camera().view(&arm, &q, &targets));
    if let Some(w) = &view {
        let np = targets.len();
        let pose = w.camera_pose.to_homogeneous();
        v["camera_pose"] = rows(|i, k| pose[(i, k)], 4, 4);
        v["features"] = json!(&w.features.as_slice()[..2 * np]);
        v["visible"] = json!(&w.visible[..np]);
        v["depth"] = json!(&w.depth[..np]);
        v["j_r"] = rows(|i, k| w.j_r[(i, k)], 2 * np, n);
        // J_T is block-diagonal, one 2 × 3 block per point: f × 3 N_p.
        v["j_t"] = rows(
            |i, k| {
                if i / 2 == k / 3 {
                    w.j_t[i / 2][(i % 2, k % 3)]
                } else {
                    0.0
                }
            },
            2 * np,
            3 * np,
        );
    }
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
    if let Some(w) = &view {
        for i in 0..targets.len() {
            println!(
                "point {i}: (u, v) = ({:.3}, {:.3}) px, Z = {:.4} m{}",
                w.features[2 * i],
                w.features[2 * i + 1],
                w.depth[i],
                if w.visible[i] { "" } else { "  (not seen)" }
            );
        }
    }
    if let Some(p) = &a.json {
        std::fs::write(p, serde_json::to_string_pretty(&v).expect("JSON"))
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", p.display()))?;
    }
    Ok(EXIT_OK)
}

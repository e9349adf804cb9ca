//! `vservo model`: an arm's dynamics and kinematics at one state — what a
//! user checks first when they enter their own arm.

use std::path::PathBuf;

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
    /// A scenario (built-in name or TOML file): its arm, camera and target
    /// at its start, or at --q; instead of --arm and --points.
    #[arg(long, conflicts_with_all = ["arm", "points"])]
    pub scenario: Option<String>,
    /// Joint positions, one per joint (rad; m for a prismatic joint); with
    /// --scenario, the scenario's start when not given.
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
    /// Write the scenario's arm, camera and target as MuJoCo's MJCF here
    /// (with --scenario).
    #[arg(long, requires = "scenario")]
    pub mjcf: Option<PathBuf>,
}

/// The built-in camera of `vservo model --points`.
fn flange_camera() -> PinholeCamera {
    PinholeCamera {
        fx: 800.0,
        fy: 800.0,
        cu: 319.5,
        cv: 239.5,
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

/// What `vservo model --json FILE` writes: the arm's model at one state and,
/// where there is a camera, what it sees. Keys that do not apply are left
/// out.
#[derive(Debug, Clone, Default, serde::Serialize, schemars::JsonSchema)]
pub struct ModelReport {
    /// The scenario, when one was given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scenario: Option<String>,
    /// The built-in arm, when no scenario was given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arm: Option<String>,
    /// A serial arm's joint limits (null: none given).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limits: Option<LimitsReport>,
    /// What of a URDF file the arm's model leaves out or holds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub urdf: Option<UrdfReport>,
    /// Joints.
    pub n: usize,
    /// Joint positions (rad or m).
    pub q: Vec<f64>,
    /// Joint rates.
    pub qd: Vec<f64>,
    /// M(q), n × n, row-major (kg m²).
    pub m: Vec<Vec<f64>>,
    /// c(q, q̇) = C q̇.
    pub c: Vec<f64>,
    /// g(q).
    pub g: Vec<f64>,
    /// The flange's world pose, 4 × 4.
    pub flange_pose: Vec<Vec<f64>>,
    /// The flange's geometric Jacobian [v; ω], 6 × n.
    pub flange_jacobian: Vec<Vec<f64>>,
    /// The camera's world pose, 4 × 4.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera_pose: Option<Vec<Vec<f64>>>,
    /// The features, x and y per point (px from the principal point).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub features: Option<Vec<f64>>,
    /// Their pixels, u and v per point.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pixels: Option<Vec<f64>>,
    /// Whether each point is in front of the camera and on the image.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub visible: Option<Vec<bool>>,
    /// Each point's depth (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub depth: Option<Vec<f64>>,
    /// J_R, f × n, row-major.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub j_r: Option<Vec<Vec<f64>>>,
    /// J_T, f × (dimension of Π), row-major.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub j_t: Option<Vec<Vec<f64>>>,
}

/// A serial arm's joint limits (null where a limit is not given).
#[derive(Debug, Clone, serde::Serialize, schemars::JsonSchema)]
pub struct LimitsReport {
    /// Lower position limits.
    pub lower: Vec<f64>,
    /// Upper position limits.
    pub upper: Vec<f64>,
    /// Rate limits.
    pub velocity: Vec<f64>,
    /// Effort (torque or force) limits.
    pub effort: Vec<f64>,
}

/// What of a URDF file the arm's model leaves out or holds.
#[derive(Debug, Clone, serde::Serialize, schemars::JsonSchema)]
pub struct UrdfReport {
    /// The chain's base link.
    pub base_link: String,
    /// The chain's moving joints, base to tip.
    pub joints: Vec<String>,
    /// Joints off the chain, held at a position.
    pub held: Vec<HeldJoint>,
    /// What the model leaves out.
    pub notes: Vec<String>,
}

/// A joint off the chain, held.
#[derive(Debug, Clone, serde::Serialize, schemars::JsonSchema)]
pub struct HeldJoint {
    /// Its name.
    pub joint: String,
    /// Where it is held.
    pub position: f64,
}

/// What the camera sees, in the shapes of the JSON keys.
struct Seen {
    camera_pose: nalgebra::Matrix4<f64>,
    np: usize,
    features: Vec<f64>,
    /// The features' pixels (u, v per point): features plus the principal point.
    pixels: Vec<f64>,
    visible: Vec<bool>,
    depth: Vec<f64>,
    /// f × n, row-major.
    j_r: Vec<Vec<f64>>,
    /// f × (dimension of Π), row-major.
    j_t: Vec<Vec<f64>>,
}

fn to_rows(m: impl Fn(usize, usize) -> f64, r: usize, c: usize) -> Vec<Vec<f64>> {
    (0..r).map(|i| (0..c).map(|j| m(i, j)).collect()).collect()
}

/// The eye-in-hand view of `targets` (world frame).
fn eye_view(
    cam: &PinholeCamera,
    arm: &SerialArm,
    q: &JointVector,
    targets: &[nalgebra::Vector3<f64>],
) -> Seen {
    let w = cam.view(arm, q, targets);
    let np = targets.len();
    let n = arm.n();
    Seen {
        camera_pose: w.camera_pose.to_homogeneous(),
        np,
        features: w.features.as_slice()[..2 * np].to_vec(),
        pixels: (0..np)
            .flat_map(|i| {
                let (u, v) = cam.pixel(w.features[2 * i], w.features[2 * i + 1]);
                [u, v]
            })
            .collect(),
        visible: w.visible[..np].to_vec(),
        depth: w.depth[..np].to_vec(),
        j_r: to_rows(|i, k| w.j_r[(i, k)], 2 * np, n),
        // J_T is block-diagonal, one 2 × 3 block per point: f × 3 N_p.
        j_t: to_rows(
            |i, k| {
                if i / 2 == k / 3 {
                    w.j_t[i / 2][(i % 2, k % 3)]
                } else {
                    0.0
                }
            },
            2 * np,
            3 * np,
        ),
    }
}

/// The paper's planar camera on the SLAVE tip watching the MASTER's two
/// points at the scenario's start: features (x+, y+, x−, y−) in the paper's
/// image frame, J_R (4 × 2) and J_T (4 × 4, per Π = (P+, P−) in the plane).
fn planar_view(
    sc: &vservo_model::Scenario,
    q: &JointVector,
    flange: &nalgebra::Matrix4<f64>,
) -> Seen {
    let model = vservo_model::ImageModel {
        arm: sc.arm(),
        camera: sc.camera(),
    };
    let q2 = nalgebra::Vector2::new(q[0], q[1]);
    let pi = sc.target().motion(&sc.master_trajectory().at(0.0)).pi;
    let pts = model.points(&q2, &pi);
    let j: vservo_model::ImageJacobian<4> = model.jacobian(&q2, &pi);
    let (cu, cv) = sc.camera().principal_point();
    let (w, h) = (sc.camera.width as f64, sc.camera.height as f64);
    let pixels: Vec<f64> = (0..4)
        .map(|i| pts[i] + if i % 2 == 0 { cu } else { cv })
        .collect();
    // Pixel i covers [i − ½, i + ½].
    let visible = (0..2)
        .map(|i| {
            let (u, v) = (pixels[2 * i], pixels[2 * i + 1]);
            (-0.5..w - 0.5).contains(&u) && (-0.5..h - 0.5).contains(&v)
        })
        .collect();
    Seen {
        camera_pose: *flange,
        np: 2,
        features: pts.as_slice().to_vec(),
        pixels,
        visible,
        depth: vec![sc.camera.plane_distance; 2],
        j_r: to_rows(|i, k| j.jr[(i, k)], 4, 2),
        j_t: to_rows(|i, k| j.jt[(i, k)], 4, 4),
    }
}

/// Runs `vservo model`.
pub fn run(a: ModelArgs) -> Result<i32, Failure> {
    if let Some(name) = &a.scenario {
        let sc = vservo_model::Scenario::load(name).map_err(|e| BadInput(e.to_string()))?;
        if let Some(p) = &a.mjcf {
            std::fs::write(p, super::mjcf::write(&sc))
                .map_err(|e| BadInput(format!("--mjcf {}: {e}", p.display())))?;
        }
        let arm = sc
            .serial_arm()
            .unwrap_or_else(|| SerialArm::planar_two_link(&sc.arm()));
        let q = if a.q.is_empty() {
            if sc.is_serial() {
                sc.serial_q0()
            } else {
                let q0 = sc.slave_q0();
                JointVector::from_fn(|i, _| if i < 2 { q0[i] } else { 0.0 })
            }
        } else {
            joints("--q", &a.q, arm.n())?
        };
        let qd = joint_rates(&a, arm.n())?;
        let flange = arm.flange(&q).to_homogeneous();
        let seen = if sc.is_serial() {
            eye_view(&sc.eye_camera(), &arm, &q, &sc.target_points_world())
        } else {
            planar_view(&sc, &q, &flange)
        };
        let label = format!("scenario {}", sc.name);
        let mut v = ModelReport {
            scenario: Some(sc.name.clone()),
            ..ModelReport::default()
        };
        if sc.is_serial() {
            let l = sc.serial_limits();
            let n = arm.n();
            // JSON has no infinity: a limit not given is written as null.
            v.limits = Some(LimitsReport {
                lower: l.lower[..n].to_vec(),
                upper: l.upper[..n].to_vec(),
                velocity: l.velocity[..n].to_vec(),
                effort: l.effort[..n].to_vec(),
            });
        }
        if let Some(c) = sc.arm.chain.as_deref() {
            v.urdf = Some(UrdfReport {
                base_link: c.base_link.clone(),
                joints: c.joints.iter().map(|j| j.name.clone()).collect(),
                held: c
                    .held
                    .iter()
                    .map(|(joint, at)| HeldJoint {
                        joint: joint.clone(),
                        position: *at,
                    })
                    .collect(),
                notes: c.notes.clone(),
            });
        }
        let done = report(&a, &label, v, &arm, &q, &qd, Some(&seen));
        if let Some(c) = sc.arm.chain.as_deref() {
            for (joint, at) in &c.held {
                println!(
                    "held off the chain: joint \"{joint}\" at {at}, its links load of the link it hangs on"
                );
            }
            for note in &c.notes {
                println!("not modelled: {note}");
            }
        }
        return done;
    }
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
    let qd = joint_rates(&a, n)?;
    let targets = points(&a.points)?;
    let seen = (!targets.is_empty()).then(|| eye_view(&flange_camera(), &arm, &q, &targets));
    let label = format!("arm {}", a.arm);
    report(
        &a,
        &label,
        ModelReport {
            arm: Some(a.arm.clone()),
            ..ModelReport::default()
        },
        &arm,
        &q,
        &qd,
        seen.as_ref(),
    )
}

fn joint_rates(a: &ModelArgs, n: usize) -> Result<JointVector, BadInput> {
    if a.qd.is_empty() {
        Ok(JointVector::zeros())
    } else {
        joints("--qd", &a.qd, n)
    }
}

/// Prints the figures and writes them as JSON.
fn report(
    a: &ModelArgs,
    label: &str,
    mut v: ModelReport,
    arm: &SerialArm,
    q: &JointVector,
    qd: &JointVector,
    seen: Option<&Seen>,
) -> Result<i32, Failure> {
    let n = arm.n();
    let m = arm.mass_matrix(q);
    let c = arm.coriolis(q, qd);
    let g = arm.gravity_torque(q);
    let flange = arm.flange(q).to_homogeneous();
    let j = arm.jacobian(q, &nalgebra::Isometry3::identity());
    v.n = n;
    v.q = q.as_slice()[..n].to_vec();
    v.qd = qd.as_slice()[..n].to_vec();
    v.m = to_rows(|i, k| m[(i, k)], n, n);
    v.c = c.as_slice()[..n].to_vec();
    v.g = g.as_slice()[..n].to_vec();
    v.flange_pose = to_rows(|i, k| flange[(i, k)], 4, 4);
    v.flange_jacobian = to_rows(|i, k| j[(i, k)], 6, n);
    if let Some(w) = seen {
        v.camera_pose = Some(to_rows(|i, k| w.camera_pose[(i, k)], 4, 4));
        v.features = Some(w.features.clone());
        v.pixels = Some(w.pixels.clone());
        v.visible = Some(w.visible.clone());
        v.depth = Some(w.depth.clone());
        v.j_r = Some(w.j_r.clone());
        v.j_t = Some(w.j_t.clone());
    }
    let fmt = |x: &[f64]| {
        x.iter()
            .map(|v| format!("{v:>12.6}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!("vservo model: {label} ({n} joints)");
    println!("q:              {}", fmt(&q.as_slice()[..n]));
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
    if let Some(w) = seen {
        for i in 0..w.np {
            println!(
                "point {i}: features ({:.3}, {:.3}) px, Z = {:.4} m{}",
                w.features[2 * i],
                w.features[2 * i + 1],
                w.depth[i],
                if w.visible[i] { "" } else { "  (not seen)" }
            );
        }
        let jr = nalgebra::DMatrix::from_fn(w.j_r.len(), n, |i, k| w.j_r[i][k]);
        let sv = jr.singular_values();
        let (lo, hi) = (sv.min(), sv.max());
        println!(
            "J_R: {} × {n}, singular values {lo:.4} … {hi:.4} px/rad{}",
            w.j_r.len(),
            if w.j_r.len() > n {
                " (f > n: more features than joints)"
            } else {
                ""
            }
        );
    }
    if let Some(p) = &a.json {
        std::fs::write(p, serde_json::to_string_pretty(&v).expect("JSON"))
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", p.display()))?;
    }
    Ok(EXIT_OK)
}

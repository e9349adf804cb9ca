//! The certificate's trajectory extremes for a serial arm (SPEC §9): J_R is
//! f × n and J = [J_R J_T] is f × (n + 3 N_p) with Π the stacked world
//! coordinates of the N_p points. The nominal SLAVE motion holds the
//! camera at its desired pose relative to the moving target, by inverse
//! kinematics at every sample of the loop rate.

use nalgebra::{DMatrix, DVector, Matrix2, Vector3};
use vservo_model::eye_in_hand::PinholeCamera;
use vservo_model::serial::{JointVector, SerialArm};
use vservo_model::{FeatureSet, Scenario};

use crate::certificate::{AtPose, Certificate, Extremes, certify_sized, inputs_of};

/// J = [J_R J_T] at (q, Π): f × (n + 3 N_p).
fn full_jacobian(
    cam: &PinholeCamera,
    arm: &SerialArm,
    q: &JointVector,
    pts: &[Vector3<f64>],
) -> DMatrix<f64> {
    let (n, np) = (arm.n(), pts.len());
    let v = cam.view(arm, q, pts);
    let mut j = DMatrix::zeros(2 * np, n + 3 * np);
    for r in 0..2 * np {
        for c in 0..n {
            j[(r, c)] = v.j_r[(r, c)];
        }
        let p = r / 2;
        for c in 0..3 {
            j[(r, n + 3 * p + c)] = v.j_t[p][(r % 2, c)];
        }
    }
    j
}

fn smallest(m: &DMatrix<f64>) -> f64 {
    m.singular_values().min()
}

fn largest(m: &DMatrix<f64>) -> f64 {
    m.singular_values().max()
}

/// [`AtPose`] and ‖Δ‖ = ‖I − J_R J_R#‖ (damped with ς) at one pose.
pub fn at_pose(
    cam: &PinholeCamera,
    arm: &SerialArm,
    q: &JointVector,
    pts: &[Vector3<f64>],
    pdd: &[Vector3<f64>],
    varsigma: f64,
) -> (AtPose, f64) {
    const H: f64 = 1e-6;
    let (n, np) = (arm.n(), pts.len());
    let f = 2 * np;
    let j = full_jacobian(cam, arm, q, pts);
    let jr = j.columns(0, n).into_owned();
    let jt = j.columns(n, 3 * np).into_owned();
    // N_i = ∂j_i/∂(q, Π) by central differences of the analytic J: the
    // column c of every N_i comes from one pair of evaluations.
    let dim = n + 3 * np;
    let mut d = Vec::with_capacity(dim);
    for c in 0..dim {
        let (mut qp, mut qm) = (*q, *q);
        let (mut pp, mut pm) = (pts.to_vec(), pts.to_vec());
        if c < n {
            qp[c] += H;
            qm[c] -= H;
        } else {
            pp[(c - n) / 3][(c - n) % 3] += H;
            pm[(c - n) / 3][(c - n) % 3] -= H;
        }
        d.push((full_jacobian(cam, arm, &qp, &pp) - full_jacobian(cam, arm, &qm, &pm)) / (2.0 * H));
    }
    let mut sum = 0.0;
    for i in 0..f {
        let ni = DMatrix::from_fn(dim, dim, |r, c| d[c][(i, r)]);
        sum += largest(&ni).powi(2);
    }
    let pinv = (jr.transpose() * &jr + DMatrix::identity(n, n) * (varsigma * varsigma))
        .cholesky()
        .map(|c| c.solve(&jr.transpose()));
    let delta = pinv.map_or(f64::NAN, |p| largest(&(DMatrix::identity(f, f) - &jr * p)));
    let accel = pdd.iter().map(|a| a.norm_squared()).sum::<f64>().sqrt();
    (
        AtPose {
            sigma_r: smallest(&jr),
            sigma: smallest(&j),
            sigma_t: largest(&jt),
            accel,
            nu: sum.sqrt(),
        },
        delta,
    )
}

/// The extremes along the nominal trajectory, sampled at the loop rate
/// over the whole run, or the time at which the arm cannot hold the
/// desired view (inverse kinematics fails).
pub fn extremes(sc: &Scenario) -> Result<Extremes, f64> {
    let arm = sc.serial_arm().expect("a serial scenario");
    let cam = sc.eye_camera();
    let mut e = Extremes::empty();
    let mut q = sc.serial_q0();
    for k in 0..=sc.steps() {
        let t = k as f64 * sc.dt();
        q = sc.nominal_q(t, &q).ok_or(t)?;
        let m = sc.target_motion_at(t);
        let (a, delta) = at_pose(
            &cam,
            &arm,
            &q,
            &m.p[..m.count],
            &m.pdd[..m.count],
            sc.controller.damping,
        );
        e.sigma_rm = e.sigma_rm.min(a.sigma_r);
        e.sigma_m = e.sigma_m.min(a.sigma);
        e.sigma_tm = e.sigma_tm.max(a.sigma_t);
        e.chi_m = e.chi_m.max(a.accel);
        e.nu = e.nu.max(a.nu);
        e.delta_max = e.delta_max.max(delta);
        e.samples += 1;
    }
    Ok(e)
}

/// ξ̃(0) = ξ_d − ξ(0): the start's feature error (px), the SLAVE at
/// `slave.q0_deg` and at rest, the target at rest at its start pose.
pub fn initial_error(sc: &Scenario) -> DVector<f64> {
    let arm = sc.serial_arm().expect("a serial scenario");
    let m = sc.target_motion_at(0.0);
    let v = sc.eye_camera().view(&arm, &sc.serial_q0(), &m.p[..m.count]);
    let (want, _) = sc.desired_view();
    DVector::from_fn(want.len(), |i, _| want[i] - v.features[i])
}

/// A serial arm's certificate: f = 2 N_p point features, n joints, and
/// ‖ψ(0)‖ of the scenario's start.
pub fn certify(sc: &Scenario) -> Certificate {
    let inputs = inputs_of(sc);
    let f = 2 * sc.target.points.len();
    let n = sc.serial_n();
    match extremes(sc) {
        Ok(e) => {
            let mut c = certify_sized(inputs, FeatureSet::Points, f, n, e);
            if let Some(p) = c.p_o {
                let err = initial_error(sc);
                // At rest: ξ̃̇(0) = −(J_R q̇ + J_T Π̇) = 0.
                let m = Matrix2::new(inputs.beta, 0.0, 0.0, 1.0)
                    * p
                    * Matrix2::new(inputs.beta, 0.0, 0.0, 1.0);
                c.psi0 = Some((m[(0, 0)] * err.norm_squared()).max(0.0).sqrt());
            }
            c
        }
        Err(t) => {
            let nan = f64::NAN;
            let e = Extremes {
                sigma_rm: nan,
                sigma_m: nan,
                sigma_tm: nan,
                chi_m: nan,
                nu: nan,
                delta_max: nan,
                ..Extremes::empty()
            };
            let mut c = certify_sized(inputs, FeatureSet::Points, f, n, e);
            c.failed.push(format!(
                "the nominal path leaves the arm's reach: no joint positions hold the desired view at t = {t:.3} s"
            ));
            c.r1 = None;
            c.r2 = None;
            c.theorem1 = false;
            c
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn at_the_desired_pose_the_square_case_has_delta_gamma() {
        let sc = Scenario::load("puma560-3pt").unwrap();
        let arm = sc.serial_arm().unwrap();
        let q = sc.nominal_q(0.0, &sc.serial_q0()).unwrap();
        let m = sc.target_motion_at(0.0);
        let s = sc.controller.damping;
        let (a, delta) = at_pose(&sc.eye_camera(), &arm, &q, &m.p[..3], &m.pdd[..3], s);
        // f = n: ‖Δ‖ = ς² / (ς² + σ_min²) exactly.
        let gamma = s * s / (s * s + a.sigma_r * a.sigma_r);
        assert!((delta - gamma).abs() < 1e-9, "{delta} vs {gamma}");
        assert!(a.sigma >= a.sigma_r && a.nu > 0.0 && a.sigma_t > 0.0);
        // Four points: J_Rᵀ has a null direction, ‖Δ‖ = 1.
        let sc4 = Scenario::load("puma560-4pt").unwrap();
        let q = sc4.nominal_q(0.0, &sc4.serial_q0()).unwrap();
        let m = sc4.target_motion_at(0.0);
        let (_, delta) = at_pose(&sc4.eye_camera(), &arm, &q, &m.p[..4], &m.pdd[..4], s);
        assert!((delta - 1.0).abs() < 1e-9, "{delta}");
    }
}

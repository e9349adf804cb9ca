//! `vservo model --scenario S --mjcf FILE`: the scenario's arm as MuJoCo's
//! MJCF, written from the same link list vservo's plant integrates (a DH
//! table, a URDF's joints, or the paper's two-link arm as two DH rows), so
//! that a foreign simulator can be set beside vservo's own at the same
//! state: the links' masses, centres of mass and inertia tensors, each
//! joint's armature (J_m G²), viscous friction (as damping) and range, a
//! motor per joint, gravity, the scenario's step with MuJoCo's RK4, the
//! eye-in-hand camera and the target as a mocap body carrying its points.

use std::fmt::Write as _;

use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};
use vservo_model::Scenario;
use vservo_model::serial::{Geometry, JointKind, SerialArm};

fn v3(v: &Vector3<f64>) -> String {
    format!("{:e} {:e} {:e}", v.x, v.y, v.z)
}

fn quat(q: &UnitQuaternion<f64>) -> String {
    format!("{:e} {:e} {:e} {:e}", q.w, q.i, q.j, q.k)
}

fn pose_attrs(p: &Isometry3<f64>) -> String {
    format!(
        "pos=\"{}\" quat=\"{}\"",
        v3(&p.translation.vector),
        quat(&p.rotation)
    )
}

/// An inertia tensor MuJoCo accepts: its principal moments must satisfy
/// A + B ≥ C. Where a link's tensor does not, the two smaller moments are
/// raised equally until it holds, about their own axes: for a link that
/// only turns about the largest one (the Puma's first, the planar arm's)
/// nothing moves differently; for one that also turns about the others
/// (the Puma's third) M differs by the raise. Returns the tensor and the
/// raise (0 when none was needed).
fn physical(i: &Matrix3<f64>) -> (Matrix3<f64>, f64) {
    let eig = i.symmetric_eigen();
    let mut m = eig.eigenvalues;
    let mut k = 0;
    for c in 0..3 {
        if m[c] > m[k] {
            k = c;
        }
    }
    let (a, b) = ((k + 1) % 3, (k + 2) % 3);
    let short = m[k] - m[a] - m[b];
    if short <= 0.0 {
        return (*i, 0.0);
    }
    let raise = short / 2.0;
    m[a] += raise;
    m[b] += raise;
    let v = eig.eigenvectors;
    (v * Matrix3::from_diagonal(&m) * v.transpose(), raise)
}

/// The arm the scenario's plant integrates, as a chain of links.
fn arm_of(sc: &Scenario) -> SerialArm {
    sc.serial_arm()
        .unwrap_or_else(|| SerialArm::planar_two_link(&sc.arm()))
}

/// The MJCF of the scenario's arm, camera and target.
pub fn write(sc: &Scenario) -> String {
    let arm = arm_of(sc);
    let limits = sc.serial_limits();
    let n = arm.n();
    let mut x = String::new();
    let _ = writeln!(
        x,
        "<!-- {}: written by `vservo model --mjcf` from the links vservo's plant integrates. \
         Joint i turns body link<i> about (or slides it along) its axis; motor j<i> applies \
         τ_i. The camera site is vservo's camera frame (z forward from the lens, y down the \
         image); MuJoCo's camera `eye` looks along its −z, so it is that frame turned half \
         a turn about x. -->",
        sc.name
    );
    let _ = writeln!(x, "<mujoco model=\"{}\">", sc.name);
    let _ = writeln!(x, "  <compiler angle=\"radian\" autolimits=\"true\"/>");
    let _ = writeln!(
        x,
        "  <option timestep=\"{:e}\" integrator=\"RK4\" gravity=\"{}\"/>",
        sc.dt(),
        v3(&arm.gravity)
    );
    let _ = writeln!(x, "  <worldbody>");
    let _ = writeln!(x, "    <body name=\"base\" {}>", pose_attrs(&arm.base));
    for (i, l) in arm.links().iter().enumerate() {
        let indent = " ".repeat(6 + 2 * i);
        let a0 = l.transform(0.0);
        // The joint's axis in frame i − 1, then in the link's own frame.
        let (p, u) = match l.geometry {
            Geometry::Dh { .. } => (Vector3::zeros(), Vector3::z()),
            Geometry::Axis { origin, axis, .. } => (
                origin.translation.vector,
                origin.rotation * axis.into_inner(),
            ),
        };
        let inv = a0.inverse();
        let pos = inv * nalgebra::Point3::from(p);
        let dir = inv.rotation * u;
        let _ = writeln!(
            x,
            "{indent}<body name=\"link{}\" {}>",
            i + 1,
            pose_attrs(&a0)
        );
        let (inertia, raise) = physical(&l.inertia);
        if raise > 0.0 {
            let _ = writeln!(
                x,
                "{indent}  <!-- link{}'s inertia tensor raised to a physical one: its two smaller principal moments by {raise:e} kg m² each (MuJoCo requires A + B ≥ C) -->",
                i + 1
            );
        }
        // MuJoCo asks a moving body for some mass; a massless link (the
        // Puma's first) gets a milligram at its frame's origin.
        let mass = l.mass.max(1e-6);
        let _ = writeln!(
            x,
            "{indent}  <inertial pos=\"{}\" mass=\"{:e}\" fullinertia=\"{:e} {:e} {:e} {:e} {:e} {:e}\"/>",
            v3(&l.com),
            mass,
            inertia[(0, 0)],
            inertia[(1, 1)],
            inertia[(2, 2)],
            inertia[(0, 1)],
            inertia[(0, 2)],
            inertia[(1, 2)]
        );
        let kind = match l.kind {
            JointKind::Revolute => "hinge",
            JointKind::Prismatic => "slide",
        };
        let (lo, hi) = (limits.lower[i], limits.upper[i]);
        let range = if lo.is_finite() && hi.is_finite() && sc.is_serial() {
            format!(" range=\"{lo:e} {hi:e}\"")
        } else {
            String::new()
        };
        let _ = writeln!(
            x,
            "{indent}  <joint name=\"j{}\" type=\"{kind}\" pos=\"{}\" axis=\"{}\" armature=\"{:e}\" damping=\"{:e}\"{range}/>",
            i + 1,
            v3(&pos.coords),
            v3(&dir),
            l.armature,
            l.friction
        );
        if i + 1 == n && sc.is_serial() {
            let cam = sc.eye_camera();
            let _ = writeln!(
                x,
                "{indent}  <site name=\"camera\" {} size=\"0.01\"/>",
                pose_attrs(&cam.hand_eye)
            );
            let flip = cam.hand_eye * Isometry3::rotation(Vector3::x() * std::f64::consts::PI);
            let fovy = 2.0 * (cam.height / 2.0 / cam.fy).atan().to_degrees();
            let _ = writeln!(
                x,
                "{indent}  <camera name=\"eye\" {} fovy=\"{fovy:e}\"/>",
                pose_attrs(&flip)
            );
        }
    }
    for depth in (0..=n).rev() {
        let _ = writeln!(x, "{}</body>", " ".repeat(4 + 2 * depth));
    }
    if sc.is_serial() {
        let m = sc.target_motion_at(0.0);
        let _ = writeln!(
            x,
            "    <body name=\"target\" mocap=\"true\" {}>",
            pose_attrs(&m.frame)
        );
        for (i, p) in sc.target.points.iter().enumerate() {
            let _ = writeln!(
                x,
                "      <site name=\"point{}\" pos=\"{}\" size=\"0.005\"/>",
                i + 1,
                v3(&Vector3::from(*p))
            );
        }
        let _ = writeln!(x, "    </body>");
    }
    let _ = writeln!(x, "  </worldbody>");
    let _ = writeln!(x, "  <actuator>");
    for i in 0..n {
        let e = limits.effort[i];
        let lim = if sc.is_serial() && e.is_finite() {
            format!(" ctrlrange=\"{:e} {e:e}\"", -e)
        } else {
            String::new()
        };
        let _ = writeln!(
            x,
            "    <motor name=\"j{}\" joint=\"j{}\" gear=\"1\"{lim}/>",
            i + 1,
            i + 1
        );
    }
    let _ = writeln!(x, "  </actuator>");
    let _ = writeln!(x, "</mujoco>");
    x
}

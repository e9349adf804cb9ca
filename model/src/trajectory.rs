//! The MASTER's quintic joint trajectory (paper, Section 5) and the target
//! points Π it carries, with exact first and second derivatives.

use nalgebra::Vector2;

use crate::{ArmParams, TargetPoints};

/// The quintic blend s(τ) = τ³ (10 − 15 τ + 6 τ²) on [0, 1] and its first two
/// derivatives with respect to τ; constant 0 before and 1 after.
pub fn quintic(tau: f64) -> (f64, f64, f64) {
    if tau <= 0.0 {
        (0.0, 0.0, 0.0)
    } else if tau >= 1.0 {
        (1.0, 0.0, 0.0)
    } else {
        let t2 = tau * tau;
        let s = t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2);
        let sd = 30.0 * t2 * (1.0 - tau) * (1.0 - tau);
        let sdd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau);
        (s, sd, sdd)
    }
}

/// q_M(t) = q_start + (q_f − q_o) s(t/T).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterTrajectory {
    /// Joint angles at t = 0 (rad).
    pub q_start: Vector2<f64>,
    /// Displacement q_f − q_o (rad).
    pub displacement: Vector2<f64>,
    /// Maneuver time T (s).
    pub maneuver_time: f64,
}

/// MASTER joint state at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointMotion {
    /// Angles (rad).
    pub q: Vector2<f64>,
    /// Rates (rad/s).
    pub qd: Vector2<f64>,
    /// Accelerations (rad/s²).
    pub qdd: Vector2<f64>,
}

impl MasterTrajectory {
    /// Joint angles, rates and accelerations at time `t` (s).
    pub fn at(&self, t: f64) -> JointMotion {
        let tm = self.maneuver_time;
        let (s, sd, sdd) = quintic(t / tm);
        JointMotion {
            q: self.q_start + self.displacement * s,
            qd: self.displacement * (sd / tm),
            qdd: self.displacement * (sdd / (tm * tm)),
        }
    }
}

/// The target: two points at the ends of a segment centred on the MASTER tip,
/// along its last link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// MASTER kinematics.
    pub arm: ArmParams,
    /// Half the segment length (metres).
    pub half_length: f64,
}

/// Target points and their derivatives at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetMotion {
    /// Π (m).
    pub pi: TargetPoints,
    /// Π̇ (m/s).
    pub pi_dot: TargetPoints,
    /// Π̈ (m/s²).
    pub pi_ddot: TargetPoints,
    /// MASTER tip p_M (m).
    pub tip: Vector2<f64>,
    /// ṗ_M (m/s).
    pub tip_dot: Vector2<f64>,
    /// p̈_M (m/s²).
    pub tip_ddot: Vector2<f64>,
}

impl Target {
    /// P± = p_M ± a (cos φ_M, sin φ_M), differentiated twice along the MASTER motion.
    pub fn motion(&self, m: &JointMotion) -> TargetMotion {
        let arm = &self.arm;
        let tip = arm.tip(&m.q);
        let jp = arm.jacobian(&m.q);
        let tip_dot = jp * m.qd;
        let tip_ddot = jp * m.qdd + arm.jacobian_dot(&m.q, &m.qd) * m.qd;
        let phi = m.q[0] + m.q[1];
        let w = m.qd[0] + m.qd[1];
        let wd = m.qdd[0] + m.qdd[1];
        let (s, c) = phi.sin_cos();
        let a = self.half_length;
        let u = a * Vector2::new(c, s);
        let ud = a * w * Vector2::new(-s, c);
        let udd = a * (wd * Vector2::new(-s, c) - w * w * Vector2::new(c, s));
        let pair = |p: Vector2<f64>, d: Vector2<f64>| {
            let (a, b) = (p + d, p - d);
            TargetPoints::new(a[0], a[1], b[0], b[1])
        };
        TargetMotion {
            pi: pair(tip, u),
            pi_dot: pair(tip_dot, ud),
            pi_ddot: pair(tip_ddot, udd),
            tip,
            tip_dot,
            tip_ddot,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quintic_derivatives_match_finite_differences() {
        let h = 1e-6;
        for i in 1..20 {
            let t = i as f64 / 20.0;
            let (_, sd, sdd) = quintic(t);
            let fd1 = (quintic(t + h).0 - quintic(t - h).0) / (2.0 * h);
            let fd2 = (quintic(t + h).1 - quintic(t - h).1) / (2.0 * h);
            assert!((fd1 - sd).abs() < 1e-8 && (fd2 - sdd).abs() < 1e-6);
        }
        assert_eq!(quintic(1.0).0, 1.0);
        assert_eq!(quintic(0.0).0, 0.0);
    }

    #[test]
    fn target_derivatives_match_finite_differences() {
        let traj = MasterTrajectory {
            q_start: Vector2::new(0.1, 0.2),
            displacement: Vector2::new(2.0, 1.0),
            maneuver_time: 5.0,
        };
        let target = Target {
            arm: ArmParams::paper(),
            half_length: 0.06,
        };
        let h = 1e-5;
        for i in 1..25 {
            let t = i as f64 * 0.2;
            let m = target.motion(&traj.at(t));
            let p = target.motion(&traj.at(t + h));
            let n = target.motion(&traj.at(t - h));
            let fd1 = (p.pi - n.pi) / (2.0 * h);
            let fd2 = (p.pi_dot - n.pi_dot) / (2.0 * h);
            assert!((fd1 - m.pi_dot).norm() < 1e-8, "Π̇ at {t}");
            assert!((fd2 - m.pi_ddot).norm() < 1e-6, "Π̈ at {t}");
            let fdt = (p.tip_dot - n.tip_dot) / (2.0 * h);
            assert!((fdt - m.tip_ddot).norm() < 1e-6);
            let qm = traj.at(t);
            let fdq = (traj.at(t + h).qd - traj.at(t - h).qd) / (2.0 * h);
            assert!((fdq - qm.qdd).norm() < 1e-7);
        }
    }
}

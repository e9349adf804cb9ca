//! What keeps a serial arm's joints off their limits where the controller
//! can: a push off a position limit inside the null space of a redundant
//! arm (so that the features move as without it), and a brake on a joint
//! that moves faster than a fraction of its velocity limit (on any arm, at
//! the cost of the task while it brakes). Both are exactly zero outside
//! their bands, so that a run that never enters one is the same bit for
//! bit as without them. What the controller cannot keep off is the
//! supervisor's to watch: it warns, then holds the arm.

use vservo_model::Scenario;
use vservo_model::serial::{JointVector, SerialArm};

/// The bands and gains, per joint in SI units.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LimitGuard {
    /// The position bands' inner edges: lower limit + margin, upper − margin
    /// (±∞ where the joint has no limit).
    inner_lower: JointVector,
    inner_upper: JointVector,
    /// K_l (1/s²) of the push; 0: none.
    stiffness: f64,
    /// The speed above which a joint is braked (∞ where it has no limit).
    brake_above: JointVector,
    /// K_v (1/s) of the brake; 0: none.
    brake: f64,
    n: usize,
}

impl LimitGuard {
    /// The scenario's limits with `controller.limit_margin`,
    /// `limit_stiffness`, `velocity_margin` and `velocity_brake`.
    pub(crate) fn new(sc: &Scenario) -> Self {
        let l = sc.serial_limits();
        let margin = sc.controller_limit_margins();
        let c = &sc.controller;
        let n = sc.serial_n();
        let mut g = Self {
            inner_lower: JointVector::repeat(f64::NEG_INFINITY),
            inner_upper: JointVector::repeat(f64::INFINITY),
            stiffness: c.limit_stiffness,
            brake_above: JointVector::repeat(f64::INFINITY),
            brake: c.velocity_brake,
            n,
        };
        for (i, m) in margin.iter().enumerate().take(n) {
            // A band wider than half the range would push from both sides.
            let m = m.min(0.5 * (l.upper[i] - l.lower[i]));
            g.inner_lower[i] = l.lower[i] + m;
            g.inner_upper[i] = l.upper[i] - m;
            g.brake_above[i] = c.velocity_margin * l.velocity[i];
        }
        g
    }

    /// K_l times how deep each joint is inside its band, toward the inside
    /// of its range; None when no joint is inside one (or K_l = 0), so that
    /// the null-space demand stays as it was, to the sign of a zero.
    pub(crate) fn push(&self, q: &JointVector) -> Option<JointVector> {
        if self.stiffness == 0.0 {
            return None;
        }
        let mut out: Option<JointVector> = None;
        for i in 0..self.n {
            let depth = if q[i] < self.inner_lower[i] {
                self.inner_lower[i] - q[i]
            } else if q[i] > self.inner_upper[i] {
                self.inner_upper[i] - q[i]
            } else {
                continue;
            };
            out.get_or_insert_with(JointVector::zeros)[i] = self.stiffness * depth;
        }
        out
    }

    /// `tau` with each joint faster than its brake speed slowed: τ_i −=
    /// M_ii K_v (|q̇_i| − v_b,i) sign q̇_i, M_ii the arm's own inertia at q,
    /// so that K_v is a rate whatever the arm's size. M is evaluated only
    /// when a joint brakes.
    pub(crate) fn brake(
        &self,
        arm: &SerialArm,
        q: &JointVector,
        qd: &JointVector,
        mut tau: JointVector,
    ) -> JointVector {
        if self.brake == 0.0 {
            return tau;
        }
        let mut m = None;
        for i in 0..self.n {
            let excess = qd[i].abs() - self.brake_above[i];
            if excess > 0.0 {
                let m = m.get_or_insert_with(|| arm.mass_matrix(q));
                tau[i] -= m[(i, i)] * self.brake * excess * qd[i].signum();
            }
        }
        tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guard() -> (LimitGuard, SerialArm) {
        let sc = Scenario::load("panda-3pt").unwrap();
        (LimitGuard::new(&sc), sc.serial_arm().unwrap())
    }

    /// Inside the range and its bands nothing is added; inside a band the
    /// push points back into the range, in proportion to the depth.
    #[test]
    fn the_push_acts_only_inside_a_band_and_points_inside() {
        let (g, _) = guard();
        let sc = Scenario::load("panda-3pt").unwrap();
        let l = sc.serial_limits();
        let mid = JointVector::from_fn(|i, _| {
            if i < 7 {
                0.5 * (l.lower[i] + l.upper[i])
            } else {
                0.0
            }
        });
        assert!(g.push(&mid).is_none());
        let mut q = mid;
        q[3] = l.upper[3] - 1f64.to_radians();
        let p = g.push(&q).expect("joint 4 is inside its band");
        assert!(p[3] < 0.0, "{p}");
        assert!(p.iter().enumerate().all(|(i, v)| i == 3 || *v == 0.0));
        q[3] = l.lower[3] + 2f64.to_radians();
        let deeper = g.push(&q).unwrap()[3];
        q[3] = l.lower[3] + 5f64.to_radians();
        let shallower = g.push(&q).unwrap()[3];
        assert!(deeper > shallower && shallower > 0.0);
    }

    /// Below the brake speed the torque is untouched, bit for bit; above,
    /// the joint's torque opposes its motion.
    #[test]
    fn the_brake_acts_only_above_its_speed_and_opposes_the_motion() {
        let (g, arm) = guard();
        let q = JointVector::zeros();
        let tau = JointVector::from_element(1.5);
        let slow = JointVector::from_element(0.1);
        assert_eq!(g.brake(&arm, &q, &slow, tau), tau);
        let mut fast = slow;
        fast[1] = -2.1; // the Panda's joint 2: 2.175 rad/s, braked above 80 %
        let b = g.brake(&arm, &q, &fast, tau);
        assert!(b[1] > tau[1], "{b}");
        assert!(b.iter().enumerate().all(|(i, v)| i == 1 || *v == tau[i]));
    }
}

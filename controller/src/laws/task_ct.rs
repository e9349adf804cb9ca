//! Baseline `task-ct`: task-space computed torque on the target's pose,
//! known exactly, through kinematics whose links are
//! `controller.task_ct_length_error` too long (the paper's solid line in
//! Fig. 2): v = Ĵ# (ẍ_d + K_D (ẋ_d − Ĵ q̇) + K_P (x_d − x̂) − J̇̂ q̇). The task is
//! the arm's own: the two-link arm's tip position on the MASTER tip, a
//! serial arm's full camera pose on the desired pose riding the target.

use nalgebra::Vector6;
use vservo_model::{Law, Scenario};

use crate::law::{ArmStep, ControlLaw, Joints};

/// Task-space computed torque with wrong kinematics.
#[derive(Debug, Clone, Copy)]
pub struct TaskCt {
    length_error: f64,
    /// Damping of Ĵ#.
    damping: f64,
}

impl ControlLaw for TaskCt {
    const LAW: Law = Law::TaskCt;

    fn new(sc: &Scenario) -> Self {
        Self {
            length_error: sc.controller.task_ct_length_error,
            damping: sc.controller.task_ct_damping,
        }
    }

    fn task_length_error(&self) -> Option<f64> {
        Some(self.length_error)
    }

    fn torque<A: ArmStep>(&self, x: &A) -> Option<Joints> {
        let t = x.task()?;
        let g = x.gains();
        let a: Vector6<f64> = t.a_d + t.e_dot * g.kd + t.e * g.kp - t.jdot_qd;
        let acc = x.task_solve(&t, &a, self.damping)?;
        Some(x.computed_torque(&acc))
    }
}

//! Baseline `task-ct`: task-space computed torque on the MASTER tip, known
//! exactly, with SLAVE kinematics whose links are too long (the paper's solid
//! line in Fig. 2): v = Ĵ⁻¹ (p̈_d + K_D (ṗ_d − Ĵ q̇) + K_P (p_d − p̂) − J̇̂ q̇).

use nalgebra::{Matrix2, SMatrix, Vector2};
use vservo_model::linalg::damped_pinv;
use vservo_model::{ArmParams, Law, Scenario};
use vservo_shm_types::head;

use crate::law::{ControlLaw, LawInput};

/// Task-space computed torque with wrong kinematics.
#[derive(Debug, Clone, Copy)]
pub struct TaskCt {
    /// The (wrong) kinematics it inverts.
    arm: ArmParams,
    /// Damping of Ĵ⁻¹ (m/rad).
    damping: f64,
}

impl ControlLaw for TaskCt {
    const LAW: Law = Law::TaskCt;

    fn new(sc: &Scenario, model: &ArmParams) -> Self {
        Self {
            arm: model.scaled(1.0, 1.0 + sc.controller.task_ct_length_error),
            damping: sc.controller.task_ct_damping,
        }
    }

    fn reads_truth(&self) -> bool {
        true
    }

    fn torque<const F: usize>(&self, x: &LawInput<'_, F>) -> Option<Vector2<f64>> {
        let t = x.truth?;
        let (a, q, qd) = (&self.arm, &x.q, &x.qd);
        let jp: Matrix2<f64> = a.jacobian(q);
        let pd = Vector2::from(head::<2, 3>(&t.master_tip));
        let pd_dot = Vector2::from(head::<2, 3>(&t.master_tip_dot));
        let pd_ddot = Vector2::from(head::<2, 3>(&t.master_tip_ddot));
        let g = x.gains;
        let acc = pd_ddot + g.kd * (pd_dot - jp * qd) + g.kp * (pd - a.tip(q))
            - a.jacobian_dot(q, qd) * qd;
        let inv: SMatrix<f64, 2, 2> =
            damped_pinv(&jp, self.damping * self.damping).unwrap_or_else(Matrix2::zeros);
        Some(x.computed_torque(inv * acc))
    }
}

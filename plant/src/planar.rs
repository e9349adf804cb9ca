//! The two-link planar arm of the paper as the plant's [`Body`]: RK4 on
//! its closed-form dynamics, the MASTER that carries the target segment
//! along its trajectory, and the camera on the SLAVE's tip.

use nalgebra::Vector2;
use vservo_model::eye_in_hand::MAX_POINTS;
use vservo_model::{
    ArmParams, ArmState, Camera, JointMotion, MasterTrajectory, Scenario, Target, TargetMotion,
    rk4_step,
};
use vservo_shm_types::{GroundTruth, MAX_JOINTS, PlantState, head, padded};

use crate::body::{Body, Dots, Motors};

/// The two-link planar SLAVE and the MASTER that carries the target.
pub(crate) struct PlanarBody {
    arm: ArmParams,
    camera: Camera,
    trajectory: MasterTrajectory,
    target: Target,
    torque_limit: f64,
    state: ArmState,
    applied: Vector2<f64>,
    master: JointMotion,
    motion: TargetMotion,
}

impl PlanarBody {
    pub(crate) fn new(sc: &Scenario) -> Self {
        let trajectory = sc.master_trajectory();
        let target = sc.target();
        let master = trajectory.at(0.0);
        Self {
            arm: sc.arm(),
            camera: sc.camera(),
            torque_limit: sc.arm.torque_limit,
            state: ArmState {
                q: sc.slave_q0(),
                qd: Vector2::from(sc.slave.initial_velocity),
            },
            applied: Vector2::zeros(),
            motion: target.motion(&master),
            master,
            trajectory,
            target,
        }
    }

    fn move_master(&mut self, t: f64) {
        self.master = self.trajectory.at(t);
        self.motion = self.target.motion(&self.master);
    }

    fn saturate(&self, torque: &[f64; MAX_JOINTS]) -> Vector2<f64> {
        let lim = if self.torque_limit > 0.0 {
            self.torque_limit
        } else {
            f64::INFINITY
        };
        Vector2::new(torque[0].clamp(-lim, lim), torque[1].clamp(-lim, lim))
    }
}

impl Body for PlanarBody {
    /// Goes on from a published state, the MASTER where it is at `t`.
    fn resume(&mut self, st: &PlantState, t: f64) {
        self.state = ArmState {
            q: Vector2::from(head::<2, 7>(&st.q)),
            qd: Vector2::from(head::<2, 7>(&st.qd)),
        };
        self.applied = Vector2::from(head::<2, 7>(&st.applied_torque));
        self.move_master(t);
    }

    fn sense(&self, st: &mut PlantState) {
        st.q = padded(self.state.q.as_slice());
        st.qd = padded(self.state.qd.as_slice());
        st.applied_torque = padded(self.applied.as_slice());
        st.joints = 2;
    }

    fn truth(&self, gt: &mut GroundTruth) {
        let m = &self.motion;
        gt.master_q = padded(self.master.q.as_slice());
        gt.master_qd = padded(self.master.qd.as_slice());
        gt.master_tip = padded(m.tip.as_slice());
        gt.master_tip_dot = padded(m.tip_dot.as_slice());
        gt.master_tip_ddot = padded(m.tip_ddot.as_slice());
        gt.pi = padded(m.pi.as_slice());
        gt.pi_dot = padded(m.pi_dot.as_slice());
        gt.pi_ddot = padded(m.pi_ddot.as_slice());
        gt.slave_tip = padded(self.arm.tip(&self.state.q).as_slice());
        gt.pi_len = 4;
        gt.points = 2;
        gt.master_joints = 2;
    }

    /// Where the segment's two endpoints are imaged (pixel coordinates).
    fn dots(&self) -> (Dots, usize) {
        let tip = self.arm.tip(&self.state.q);
        let phi = self.state.q[0] + self.state.q[1];
        let (cu, cv) = self.camera.principal_point();
        let pi = &self.motion.pi;
        let a = self.camera.project(&tip, phi, &Vector2::new(pi[0], pi[1]));
        let b = self.camera.project(&tip, phi, &Vector2::new(pi[2], pi[3]));
        let mut d = [(f64::NAN, f64::NAN); MAX_POINTS];
        d[0] = (cu + a[0], cv + a[1]);
        d[1] = (cu + b[0], cv + b[1]);
        (d, 2)
    }

    fn advance(&mut self, torque: &[f64; MAX_JOINTS], motors: Motors<'_>, dt: f64, t_next: f64) {
        let u = motors.torque(
            |damping| -damping * self.state.qd,
            || self.saturate(torque),
            self.applied,
        );
        self.state = rk4_step(&self.arm, &self.state, &u, dt);
        self.applied = u;
        self.move_master(t_next);
    }
}

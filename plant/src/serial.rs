//! A serial arm as the plant's [`Body`], from a scenario's DH table or
//! URDF file (SPEC §9): the SLAVE integrated by RK4 with Newton–Euler
//! dynamics and the torque held over the step, the target's points moved
//! along their pose trajectory, and the eye-in-hand camera's view of them.

use vservo_model::Scenario;
use vservo_model::eye_in_hand::{MAX_POINTS, PinholeCamera};
use vservo_model::serial::{JointVector, Posed, SerialArm, matrix_iso};
use vservo_model::serial_scenario::{JointLimits, PointsMotion};
use vservo_shm_types::{GroundTruth, MAX_JOINTS, PlantState, padded};

use crate::body::{Body, Dots, Motors};

/// A serial SLAVE, the target it watches and its camera.
pub(crate) struct SerialBody {
    arm: SerialArm,
    camera: PinholeCamera,
    scenario: Scenario,
    limits: JointVector,
    /// The position stops.
    stops: JointLimits,
    q: JointVector,
    qd: JointVector,
    /// What depends on `q` alone, for the next step's first RK4 stage.
    posed: Posed,
    /// The camera's world pose at `q`, for the truth and the image of one
    /// step alike.
    camera_pose: nalgebra::IsometryMatrix3<f64>,
    applied: JointVector,
    motion: PointsMotion,
    /// The camera's desired pose in the target frame.
    desired: nalgebra::Isometry3<f64>,
}

impl SerialBody {
    /// At the scenario's start, at rest.
    pub(crate) fn new(sc: &Scenario) -> Option<Self> {
        let arm = sc.serial_arm()?;
        let camera = sc.eye_camera();
        let q = sc.serial_q0();
        let posed = arm.posed(&q);
        Some(Self {
            camera_pose: posed.frames[arm.n()] * matrix_iso(&camera.hand_eye),
            posed,
            camera,
            limits: sc.serial_torque_limits(),
            stops: sc.serial_limits(),
            q,
            qd: JointVector::zeros(),
            applied: JointVector::zeros(),
            motion: sc.target_motion_at(0.0),
            desired: sc.desired_camera_in_target(),
            scenario: sc.clone(),
            arm,
        })
    }

    fn n(&self) -> usize {
        self.arm.n()
    }

    /// After `q` changed: what depends on it alone.
    fn moved(&mut self) {
        self.posed = self.arm.posed(&self.q);
        self.camera_pose = self.posed.frames[self.n()] * matrix_iso(&self.camera.hand_eye);
    }

    /// Integrates one step with `u` held (already saturated and checked by
    /// the caller), then moves the target to `t_next`. A singular mass
    /// matrix (not reachable from a validated scenario) stops the arm where
    /// it is.
    fn integrate(&mut self, u: &JointVector, dt: f64, t_next: f64) {
        if let Some((q, qd)) = self
            .arm
            .rk4_step_from(&self.posed, &self.q, &self.qd, u, dt)
        {
            self.q = q;
            self.qd = qd;
        }
        self.stop_at_limits();
        self.moved();
        self.applied = *u;
        self.motion = self.scenario.target_motion_at(t_next);
    }

    /// An inelastic stop at each position limit: a joint the step carried
    /// past one is put back on it and loses its rate into it (its rate
    /// away from it is kept). Joints without limits are untouched.
    fn stop_at_limits(&mut self) {
        let l = &self.stops;
        for i in 0..self.n() {
            if self.q[i] < l.lower[i] {
                self.q[i] = l.lower[i];
                self.qd[i] = self.qd[i].max(0.0);
            } else if self.q[i] > l.upper[i] {
                self.q[i] = l.upper[i];
                self.qd[i] = self.qd[i].min(0.0);
            }
        }
    }

    /// The torque the motors can give: `torque` clipped at each joint's
    /// limit (0: none), past n zero.
    fn saturate(&self, torque: &[f64; MAX_JOINTS]) -> JointVector {
        let mut u = JointVector::zeros();
        for i in 0..self.n() {
            let lim = if self.limits[i] > 0.0 {
                self.limits[i]
            } else {
                f64::INFINITY
            };
            u[i] = torque[i].clamp(-lim, lim);
        }
        u
    }

    /// The safe hold of an arm under gravity: g(q) − D q̇, within the
    /// torque limits. The damping brings the joints to rest and the gravity
    /// torque keeps them there, as a real arm's holding brake would; the
    /// brake alone would let the arm sag onto its stops.
    fn brake(&self, damping: f64) -> JointVector {
        let mut t = [0.0; MAX_JOINTS];
        let u = self.arm.gravity_torque(&self.q) - damping * self.qd;
        t[..self.n()].copy_from_slice(&u.as_slice()[..self.n()]);
        self.saturate(&t)
    }

    /// The gravity torque g(q) at the current state (tests hold the arm with it).
    #[cfg(test)]
    pub(crate) fn gravity(&self) -> JointVector {
        self.arm.gravity_torque(&self.q)
    }
}

impl Body for SerialBody {
    /// Goes on from a published state: its joints, rates and torque, the
    /// target where it is at `t`.
    fn resume(&mut self, st: &PlantState, t: f64) {
        let n = self.n();
        self.q = JointVector::zeros();
        self.qd = JointVector::zeros();
        self.applied = JointVector::zeros();
        self.q.as_mut_slice()[..n].copy_from_slice(&st.q[..n]);
        self.qd.as_mut_slice()[..n].copy_from_slice(&st.qd[..n]);
        self.applied.as_mut_slice()[..n].copy_from_slice(&st.applied_torque[..n]);
        self.motion = self.scenario.target_motion_at(t);
        self.moved();
    }

    /// The encoders' part of the state sample.
    fn sense(&self, st: &mut PlantState) {
        let n = self.n();
        st.q = padded(&self.q.as_slice()[..n]);
        st.qd = padded(&self.qd.as_slice()[..n]);
        st.applied_torque = padded(&self.applied.as_slice()[..n]);
        st.joints = n as u32;
    }

    /// The ground truth: the points' world positions and their derivatives,
    /// where the camera should be (its desired pose relative to the target)
    /// as the MASTER tip and where it is as the SLAVE tip, so that the tip
    /// error is the camera's position error (the tip's rates are not filled).
    fn truth(&self, gt: &mut GroundTruth) {
        let m = &self.motion;
        let np = m.count;
        for i in 0..np {
            for c in 0..3 {
                gt.pi[3 * i + c] = m.p[i][c];
                gt.pi_dot[3 * i + c] = m.pd[i][c];
                gt.pi_ddot[3 * i + c] = m.pdd[i][c];
            }
        }
        gt.pi_len = (3 * np) as u32;
        gt.points = np as u32;
        gt.master_joints = 0;
        gt.master_tip = (m.frame * self.desired).translation.vector.into();
        gt.slave_tip = self.camera_pose.translation.vector.into();
    }

    /// Where each point is imaged (pixels u, v: features plus the principal
    /// point), and how many there are.
    fn dots(&self) -> (Dots, usize) {
        // The projection alone: the renderer needs no image Jacobian.
        let m = &self.motion;
        let c = &self.camera;
        let to_cam = self.camera_pose.inverse();
        let mut dots = [(f64::NAN, f64::NAN); MAX_POINTS];
        for (d, p) in dots.iter_mut().zip(&m.p[..m.count]) {
            let pc = to_cam * nalgebra::Point3::from(*p);
            // A point behind the camera is not drawn.
            if pc.z > 0.0 {
                let (x, y) = (pc.x / pc.z, pc.y / pc.z);
                *d = (c.fx * x + c.cu, c.fy * y + c.cv);
            }
        }
        (dots, m.count)
    }

    fn advance(&mut self, torque: &[f64; MAX_JOINTS], motors: Motors<'_>, dt: f64, t_next: f64) {
        let u = motors.torque(
            |damping| self.brake(damping),
            || self.saturate(torque),
            self.applied,
        );
        self.integrate(&u, dt, t_next);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn gravity_compensation_holds_the_puma_still() {
        let sc = Scenario::load("puma560-3pt").unwrap();
        let mut b = SerialBody::new(&sc).unwrap();
        let q0 = b.q;
        for k in 0..1000 {
            let g = b.gravity();
            b.integrate(&g, 1e-3, (k + 1) as f64 * 1e-3);
        }
        assert!((b.q - q0).norm() < 1e-9, "{}", (b.q - q0).norm());
        // Without it the arm falls.
        let mut f = SerialBody::new(&sc).unwrap();
        for k in 0..100 {
            f.integrate(&JointVector::zeros(), 1e-3, (k + 1) as f64 * 1e-3);
        }
        assert!((f.q - q0).norm() > 1e-3);
    }

    #[test]
    fn the_camera_sees_the_target_s_points_where_the_model_says() {
        let sc = Scenario::load("puma560-3pt").unwrap();
        let b = SerialBody::new(&sc).unwrap();
        let (dots, n) = b.dots();
        assert_eq!(n, 3);
        let arm = sc.serial_arm().unwrap();
        let pts: Vec<Vector3<f64>> = sc.target_points_world();
        let cam = sc.eye_camera();
        let v = cam.view(&arm, &sc.serial_q0(), &pts);
        for (i, d) in dots.iter().enumerate().take(n) {
            assert_eq!(*d, cam.pixel(v.features[2 * i], v.features[2 * i + 1]));
        }
        let mut gt = GroundTruth::default();
        b.truth(&mut gt);
        assert_eq!((gt.pi_len, gt.points, gt.master_joints), (9, 3, 0));
        assert_eq!(&gt.pi[..3], pts[0].as_slice());
    }
}

//! The plant stage: integrates the SLAVE (RK4, torque held over the step),
//! moves the MASTER along its trajectory and renders the camera image.
//!
//! [`Plant`] is a plain struct with no IPC: `vservo sim` calls it directly,
//! and the `plant` process of `vservo-runtime` wraps it.

mod render;
mod serial;

use std::mem::MaybeUninit;

use nalgebra::Vector2;
use vservo_model::{
    ArmParams, ArmState, Camera, JointMotion, MasterTrajectory, Scenario, Target, TargetMotion,
    rk4_step,
};
use vservo_shm_types::{Frame, FrameHeader, FrameMut, GroundTruth, PlantState, head, padded};

pub use render::{RenderParams, Renderer, SplitMix64};

/// The plant core.
pub struct Plant {
    arm: ArmParams,
    camera: Camera,
    trajectory: MasterTrajectory,
    target: Target,
    renderer: Renderer,
    dt: f64,
    steps: u64,
    torque_limit: f64,
    hold_damping: f64,
    state: ArmState,
    step: u64,
    hold: bool,
    applied: Vector2<f64>,
    torque_rx_ns: u64,
    frame_dropped: bool,
    rejected_torques: u64,
    master: JointMotion,
    motion: TargetMotion,
    /// A serial arm from the scenario's DH table: when set, it is the SLAVE
    /// and the target, and the planar fields above are not used.
    serial: Option<serial::SerialBody>,
}

impl Plant {
    /// A plant at step 0 of the scenario.
    pub fn new(sc: &Scenario) -> Self {
        let trajectory = sc.master_trajectory();
        let target = sc.target();
        let master = trajectory.at(0.0);
        let c = &sc.camera;
        let renderer = Renderer::new(RenderParams {
            width: c.width,
            height: c.height,
            radius: c.dot_radius,
            background: c.background,
            level: c.dot_level,
            blur_sigma: c.blur_sigma,
            noise_sigma: c.noise_sigma,
            seed: c.noise_seed,
        });
        Self {
            arm: sc.arm(),
            camera: sc.camera(),
            trajectory,
            target,
            renderer,
            dt: sc.dt(),
            steps: sc.steps(),
            torque_limit: sc.arm.torque_limit,
            hold_damping: sc.supervisor.hold_damping,
            state: ArmState {
                q: sc.slave_q0(),
                qd: Vector2::from(sc.slave.initial_velocity),
            },
            step: 0,
            hold: false,
            applied: Vector2::zeros(),
            torque_rx_ns: 0,
            frame_dropped: false,
            rejected_torques: 0,
            motion: target.motion(&master),
            master,
            serial: serial::SerialBody::new(sc),
        }
    }

    /// A plant that goes on from a state it published before: the step, the
    /// encoders, the torque it last applied, its rejection count and hold —
    /// what a real arm's driver re-reads after a restart. Integrating on from
    /// here gives the same bits as the plant that published `st` would have.
    pub fn resume(sc: &Scenario, st: &PlantState) -> Self {
        let mut p = Self::new(sc);
        p.step = st.step;
        p.state = ArmState {
            q: Vector2::from(head::<2, 7>(&st.q)),
            qd: Vector2::from(head::<2, 7>(&st.qd)),
        };
        p.applied = Vector2::from(head::<2, 7>(&st.applied_torque));
        p.rejected_torques = st.rejected_torques;
        p.hold = st.hold != 0;
        p.torque_rx_ns = st.torque_rx_ns;
        p.master = p.trajectory.at(p.step as f64 * p.dt);
        p.motion = p.target.motion(&p.master);
        let t = p.step as f64 * p.dt;
        if let Some(b) = p.serial.as_mut() {
            b.resume(st, t);
        }
        p.renderer.skip_frames(p.step);
        p
    }

    /// Current step number k.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Number of integration steps in the run; the last sample is step `steps()`.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// SLAVE state at the current step.
    pub fn state(&self) -> &ArmState {
        &self.state
    }

    /// Whether the safe hold is engaged.
    pub fn holding(&self) -> bool {
        self.hold
    }

    /// Engages the safe hold: from now on the joints see only a damping brake
    /// −D q̇ and the controller's torque is ignored.
    pub fn engage_hold(&mut self) {
        self.hold = true;
    }

    /// Releases the safe hold: the controller's torque applies again.
    pub fn release_hold(&mut self) {
        self.hold = false;
    }

    /// Writes the encoder sample and the ground truth of the current step.
    pub fn sense(&self, t_pub_ns: u64, state: &mut PlantState, truth: &mut GroundTruth) {
        let s = &self.state;
        *state = PlantState {
            step: self.step,
            t_pub_ns,
            sim_time: self.step as f64 * self.dt,
            tick_ns: 0,
            q: padded(s.q.as_slice()),
            qd: padded(s.qd.as_slice()),
            applied_torque: padded(self.applied.as_slice()),
            torque_rx_ns: self.torque_rx_ns,
            hold: self.hold as u32,
            last: (self.step >= self.steps) as u32,
            rejected_torques: self.rejected_torques,
            joints: 2,
            reserved: 0,
        };
        if let Some(b) = &self.serial {
            b.sense(state);
            *truth = GroundTruth {
                step: self.step,
                t_pub_ns,
                frame_dropped: self.frame_dropped as u64,
                ..GroundTruth::default()
            };
            b.truth(truth);
            return;
        }
        let m = &self.motion;
        *truth = GroundTruth {
            step: self.step,
            t_pub_ns,
            master_q: padded(self.master.q.as_slice()),
            master_qd: padded(self.master.qd.as_slice()),
            master_tip: padded(m.tip.as_slice()),
            master_tip_dot: padded(m.tip_dot.as_slice()),
            master_tip_ddot: padded(m.tip_ddot.as_slice()),
            pi: padded(m.pi.as_slice()),
            pi_dot: padded(m.pi_dot.as_slice()),
            pi_ddot: padded(m.pi_ddot.as_slice()),
            slave_tip: padded(self.arm.tip(&s.q).as_slice()),
            frame_dropped: self.frame_dropped as u64,
            pi_len: 4,
            points: 2,
            master_joints: 2,
            reserved: 0,
        };
    }

    /// Renders the camera image of the current step in place into `frame`:
    /// [`Plant::prepare_frame`] then [`Plant::draw_frame`].
    pub fn render(&mut self, t_pub_ns: u64, mut frame: FrameMut<'_>) {
        self.renderer.prepare(frame.reborrow());
        self.draw_frame(t_pub_ns, frame);
    }

    /// Pixels of the camera image (width × height).
    pub fn frame_pixels(&self) -> usize {
        self.renderer.pixels()
    }

    /// Writes the background of a loaned frame (every byte of it) and
    /// returns its pixels initialised; independent of the state, so it can
    /// be done ahead of the step.
    pub fn prepare_frame<'a>(
        &mut self,
        header: &mut FrameHeader,
        pixels: &'a mut [MaybeUninit<u8>],
    ) -> &'a mut [u8] {
        self.renderer.prepare_uninit(header, pixels)
    }

    /// [`Plant::prepare_frame`] for a frame in process memory.
    pub fn prepare_frame_buf(&mut self, frame: FrameMut<'_>) {
        self.renderer.prepare(frame);
    }

    /// Draws the target as seen from the current state into a prepared frame.
    pub fn draw_frame(&mut self, t_pub_ns: u64, frame: FrameMut<'_>) {
        self.frame_dropped = false;
        if let Some(b) = &self.serial {
            let (dots, n) = b.dots();
            self.renderer.draw(frame, self.step, t_pub_ns, &dots[..n]);
            return;
        }
        let tip = self.arm.tip(&self.state.q);
        let phi = self.state.q[0] + self.state.q[1];
        let (cu, cv) = self.camera.principal_point();
        let pi = &self.motion.pi;
        let a = self.camera.project(&tip, phi, &Vector2::new(pi[0], pi[1]));
        let b = self.camera.project(&tip, phi, &Vector2::new(pi[2], pi[3]));
        let dots = [(cu + a[0], cv + a[1]), (cu + b[0], cv + b[1])];
        self.renderer.draw(frame, self.step, t_pub_ns, &dots);
    }

    /// Marks the frame of the current step dropped at the camera → vision
    /// boundary (fault injection): vision gets no pixels, and the ground
    /// truth says so.
    pub fn drop_frame(&mut self, t_pub_ns: u64, frame: FrameMut<'_>) {
        let h = frame.header;
        h.step = self.step;
        h.capture_step = self.step;
        h.t_pub_ns = t_pub_ns;
        h.dropped = 1;
        self.frame_dropped = true;
    }

    /// Publishes an earlier capture again as the frame of the current step,
    /// pixels and capture step unchanged: what a stuck camera driver does.
    pub fn repeat_frame(&mut self, t_pub_ns: u64, frame: FrameMut<'_>, held: Frame<'_>) {
        self.frame_dropped = false;
        self.renderer.forget(frame.pixels);
        frame.pixels.copy_from_slice(held.pixels);
        let h = frame.header;
        h.width = held.header.width;
        h.height = held.header.height;
        h.dropped = 0;
        h.capture_step = held.header.capture_step;
        h.step = self.step;
        h.t_pub_ns = t_pub_ns;
    }

    /// Integrates from step k to k + 1 with `torque` held over the step
    /// (saturated at the actuator limit; ignored while holding).
    /// `torque_rx_ns` (when that torque arrived) is only stamped into the
    /// next [`PlantState`] for latency accounting.
    pub fn advance(&mut self, torque: &[f64; vservo_shm_types::MAX_JOINTS], torque_rx_ns: u64) {
        self.torque_rx_ns = torque_rx_ns;
        if self.serial.is_some() {
            self.advance_serial(torque);
            return;
        }
        let u = if self.hold {
            -self.hold_damping * self.state.qd
        } else {
            let lim = if self.torque_limit > 0.0 {
                self.torque_limit
            } else {
                f64::INFINITY
            };
            let t = Vector2::new(torque[0].clamp(-lim, lim), torque[1].clamp(-lim, lim));
            if t.iter().all(|v| v.is_finite()) {
                t
            } else {
                // A non-finite torque never reaches the motors: the
                // previous one is held and the rejection counted.
                self.rejected_torques += 1;
                self.applied
            }
        };
        self.state = rk4_step(&self.arm, &self.state, &u, self.dt);
        self.applied = u;
        self.step += 1;
        self.master = self.trajectory.at(self.step as f64 * self.dt);
        self.motion = self.target.motion(&self.master);
    }
}

impl Plant {
    /// [`Plant::advance`] for a serial arm: the same saturation, rejection
    /// and hold rules, per joint.
    fn advance_serial(&mut self, torque: &[f64; vservo_shm_types::MAX_JOINTS]) {
        let Some(b) = self.serial.as_mut() else {
            return;
        };
        let u = if self.hold {
            b.brake(self.hold_damping)
        } else {
            let t = b.saturate(torque);
            if t.iter().all(|v| v.is_finite()) {
                t
            } else {
                self.rejected_torques += 1;
                b.applied
            }
        };
        self.step += 1;
        b.advance(&u, self.dt, self.step as f64 * self.dt);
    }
}

// The scenario's image-size check and the wire frame agree.
const _: () = assert!(
    vservo_model::MAX_FRAME_WIDTH == vservo_shm_types::MAX_FRAME_WIDTH
        && vservo_model::MAX_FRAME_HEIGHT == vservo_shm_types::MAX_FRAME_HEIGHT
);

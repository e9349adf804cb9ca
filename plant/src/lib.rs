//! The plant stage: integrates the SLAVE (RK4, torque held over the step),
//! moves the MASTER along its trajectory and renders the camera image.
//!
//! [`Plant`] is a plain struct with no IPC: `vservo sim` calls it directly,
//! and the `plant` process of `vservo-runtime` wraps it. Its clock, safe
//! hold, torque rule and renderer serve every arm; the arm itself is the
//! two-link one of the paper or a serial arm (a DH table or a URDF chain).

mod body;
mod planar;
mod render;
mod serial;

use std::mem::MaybeUninit;

use vservo_model::Scenario;
use vservo_shm_types::{Frame, FrameHeader, FrameMut, GroundTruth, PlantState};

pub use render::{RenderParams, Renderer, SplitMix64};

/// The plant core: the clock, the hold and the camera's renderer, shared by
/// every arm, around the arm itself (`body::Body`).
pub struct Plant {
    renderer: Renderer,
    dt: f64,
    steps: u64,
    hold_damping: f64,
    step: u64,
    hold: bool,
    torque_rx_ns: u64,
    frame_dropped: bool,
    rejected_torques: u64,
    /// The arm: the only part that differs between arms.
    body: Box<dyn body::Body + Send>,
}

/// The scenario's arm.
fn body_of(sc: &Scenario) -> Box<dyn body::Body + Send> {
    match serial::SerialBody::new(sc) {
        Some(b) => Box::new(b),
        None => Box::new(planar::PlanarBody::new(sc)),
    }
}

impl Plant {
    /// A plant at step 0 of the scenario.
    pub fn new(sc: &Scenario) -> Self {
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
            renderer,
            dt: sc.dt(),
            steps: sc.steps(),
            hold_damping: sc.supervisor.hold_damping,
            step: 0,
            hold: false,
            torque_rx_ns: 0,
            frame_dropped: false,
            rejected_torques: 0,
            body: body_of(sc),
        }
    }

    /// A plant that goes on from a state it published before: the step, the
    /// encoders, the torque it last applied, its rejection count and hold —
    /// what a real arm's driver re-reads after a restart. Integrating on from
    /// here gives the same bits as the plant that published `st` would have.
    pub fn resume(sc: &Scenario, st: &PlantState) -> Self {
        let mut p = Self::new(sc);
        p.step = st.step;
        p.rejected_torques = st.rejected_torques;
        p.hold = st.hold != 0;
        p.torque_rx_ns = st.torque_rx_ns;
        let t = p.step as f64 * p.dt;
        p.body.resume(st, t);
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
        *state = PlantState {
            step: self.step,
            t_pub_ns,
            sim_time: self.step as f64 * self.dt,
            tick_ns: 0,
            torque_rx_ns: self.torque_rx_ns,
            hold: self.hold as u32,
            last: (self.step >= self.steps) as u32,
            rejected_torques: self.rejected_torques,
            ..PlantState::default()
        };
        *truth = GroundTruth {
            step: self.step,
            t_pub_ns,
            frame_dropped: self.frame_dropped as u64,
            ..GroundTruth::default()
        };
        self.body.sense(state);
        self.body.truth(truth);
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
    ///
    /// # Safety
    ///
    /// As [`Renderer::prepare_uninit`]: a buffer this plant prepared before
    /// must have been written since only by [`Plant::draw_frame`] (or
    /// [`Plant::repeat_frame`], which forgets it).
    pub unsafe fn prepare_frame<'a>(
        &mut self,
        header: &mut FrameHeader,
        pixels: &'a mut [MaybeUninit<u8>],
    ) -> &'a mut [u8] {
        // SAFETY: the caller's contract is the renderer's.
        unsafe { self.renderer.prepare_uninit(header, pixels) }
    }

    /// [`Plant::prepare_frame`] for a frame in process memory.
    pub fn prepare_frame_buf(&mut self, frame: FrameMut<'_>) {
        self.renderer.prepare(frame);
    }

    /// Draws the target as seen from the current state into a prepared frame.
    pub fn draw_frame(&mut self, t_pub_ns: u64, frame: FrameMut<'_>) {
        self.frame_dropped = false;
        let (dots, n) = self.body.dots();
        self.renderer.draw(frame, self.step, t_pub_ns, &dots[..n]);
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
        let motors = body::Motors {
            hold: self.hold,
            damping: self.hold_damping,
            rejected: &mut self.rejected_torques,
        };
        self.step += 1;
        let t_next = self.step as f64 * self.dt;
        self.body.advance(torque, motors, self.dt, t_next);
    }
}

// The scenario's image-size check and the wire frame agree.
const _: () = assert!(
    vservo_model::MAX_FRAME_WIDTH == vservo_shm_types::MAX_FRAME_WIDTH
        && vservo_model::MAX_FRAME_HEIGHT == vservo_shm_types::MAX_FRAME_HEIGHT
);

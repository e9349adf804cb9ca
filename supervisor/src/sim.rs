//! `vservo sim`: the four stage cores called in order, each step, in one
//! process — the reference the four-process loop must reproduce exactly.

use std::mem::MaybeUninit;
use std::time::Instant;

use vservo_controller::{Controller, ControllerInfo};
use vservo_model::{Law, Scenario};
use vservo_plant::Plant;
use vservo_shm_types::{CameraFrame, Features, GroundTruth, PlantState, Torque, monotonic_ns};
use vservo_vision::Vision;

use crate::metrics::Metrics;
use crate::trace::{Digest, Trace};
use vservo_safety::Certificate;
use vservo_safety::Monitor;

/// Result of an in-process run.
pub struct SimResult {
    /// Errors and counts.
    pub metrics: Metrics,
    /// Steps integrated.
    pub steps: u64,
    /// Wall-clock loop rate (steps/s).
    pub steps_per_s: f64,
    /// Bit-level digest of the trajectory (states and torques).
    pub digest: Digest,
    /// Per-step series, when asked for.
    pub trace: Option<Trace>,
    /// What the controller used.
    pub controller: ControllerInfo,
    /// The certificate and the monitor, when monitored.
    pub monitor: Option<(Certificate, Monitor)>,
}

/// The whole loop in one process; [`InProcess::step`] runs one step.
pub struct InProcess {
    /// Plant core.
    pub plant: Plant,
    /// Vision core.
    pub vision: Vision,
    /// Controller core.
    pub controller: Controller,
    /// What the controller uses.
    pub info: ControllerInfo,
    /// Errors and counts so far.
    pub metrics: Metrics,
    /// Digest so far.
    pub digest: Digest,
    /// Series, when kept.
    pub trace: Option<Trace>,
    /// The certificate and its online monitor, when monitored.
    pub monitor: Option<(Certificate, Monitor)>,
    frame: Box<MaybeUninit<CameraFrame>>,
    state: PlantState,
    truth: GroundTruth,
    features: Features,
    torque: Torque,
    dt: f64,
    done: bool,
    ideal: Option<vservo_model::ImageModel>,
    nan: Option<(vservo_model::scenario::Hop, u64)>,
}

impl InProcess {
    /// Stages at step 0; all buffers allocated here.
    pub fn new(sc: &Scenario, law: Option<Law>, keep_trace: bool, monitor: bool) -> Self {
        let plant = Plant::new(sc);
        let controller = Controller::new(sc, law);
        let info = controller.info();
        let steps = plant.steps();
        Self {
            metrics: Metrics::new(controller.desired(), info.feature_set.len(), 1.0, sc.dt()),
            trace: keep_trace.then(|| Trace::with_capacity(steps as usize + 1)),
            vision: Vision::new(sc),
            plant,
            controller,
            info,
            digest: Digest::default(),
            monitor: monitor.then(|| {
                let cert = vservo_safety::certify(sc);
                let m = Monitor::new(sc, &cert, info.law);
                (cert, m)
            }),
            frame: Box::new_uninit(),
            state: PlantState::default(),
            truth: GroundTruth::default(),
            features: Features::default(),
            torque: Torque::default(),
            dt: sc.dt(),
            done: false,
            nan: sc.faults.nan_injection(),
            ideal: (sc.vision.mode == vservo_model::scenario::VisionMode::Ideal).then(|| {
                vservo_model::ImageModel {
                    arm: sc.arm(),
                    camera: sc.camera(),
                }
            }),
        }
    }

    /// Senses, renders, extracts, controls, records and integrates one step;
    /// false once the last sample (step `steps`) has been handled.
    pub fn step(&mut self) -> bool {
        if self.done {
            return false;
        }
        let k = self.plant.step();
        let t_pub = monotonic_ns();
        // Render first, as the plant process does: the frame (and whether it
        // was dropped) belongs to the state sensed at the same instant.
        match &self.ideal {
            Some(model) => {
                self.plant.sense(t_pub, &mut self.state, &mut self.truth);
                Vision::ideal(model, &self.state, &self.truth, &mut self.features);
            }
            None => {
                let f = self.plant.render(t_pub, &mut self.frame);
                self.vision.step(f, monotonic_ns(), &mut self.features);
                self.plant.sense(t_pub, &mut self.state, &mut self.truth);
            }
        }
        // The same NaN injection as the stage processes do at their outputs.
        use vservo_model::scenario::Hop;
        match self.nan {
            Some((Hop::State, s)) if s == k => self.state.q[0] = f64::NAN,
            Some((Hop::Features, s)) if s == k => self.features.points[0] = f64::NAN,
            _ => {}
        }
        let gt = self.info.needs_truth.then_some(&self.truth);
        self.controller.step(
            &self.state,
            &self.features,
            gt,
            monotonic_ns(),
            &mut self.torque,
        );
        if matches!(self.nan, Some((Hop::Torque, s)) if s == k) {
            self.torque.tau[0] = f64::NAN;
        }
        let t = k as f64 * self.dt;
        self.metrics.rejected_torques = self.state.rejected_torques;
        self.metrics
            .record(t, &self.truth, &self.features, &self.torque);
        self.digest.add(&self.state, &self.torque);
        let mut psi = (f64::NAN, f64::NAN, f64::NAN);
        if let Some((_, m)) = self.monitor.as_mut() {
            let v = m.step(t, &self.state, &self.truth, &self.features);
            psi = (v.status.psi, v.status.r1, v.status.r2);
            if v.hold_now {
                self.plant.engage_hold();
            }
        }
        if let Some(tr) = self.trace.as_mut() {
            tr.push(
                t,
                &self.state,
                &self.truth,
                &self.features,
                &self.torque,
                &self.metrics,
            );
            tr.set_psi(psi.0, psi.1, psi.2);
        }
        if k < self.plant.steps() {
            self.plant.advance(&self.torque.tau, monotonic_ns());
        } else {
            self.done = true;
        }
        true
    }
}

/// Runs the scenario in one process.
pub fn run(sc: &Scenario, law: Option<Law>, keep_trace: bool, monitor: bool) -> SimResult {
    let mut lp = InProcess::new(sc, law, keep_trace, monitor);
    let start = Instant::now();
    while lp.step() {}
    let secs = start.elapsed().as_secs_f64();
    let steps = lp.plant.steps();
    SimResult {
        metrics: lp.metrics,
        steps,
        steps_per_s: (steps + 1) as f64 / secs,
        digest: lp.digest,
        trace: lp.trace,
        controller: lp.info,
        monitor: lp.monitor,
    }
}

//! `vservo sim`: the three stage cores called in order, each step, in one
//! process, with the same fault injection and the same per-step supervision
//! as the four-process loop — the reference that loop must reproduce
//! exactly.

use std::time::Instant;

use vservo_controller::{Controller, ControllerInfo};
use vservo_model::scenario::Hop;
use vservo_model::{Law, Scenario};
use vservo_plant::Plant;
use vservo_safety::{Certificate, Monitor};
use vservo_shm_types::{
    Features, Frame, FrameBuf, GroundTruth, PlantState, SupervisorStatus, Torque, monotonic_ns,
};
use vservo_vision::{IdealVision, Vision};

use crate::fault::{CameraHop, FaultPlan, OutputFaults};
use crate::metrics::Metrics;
use crate::observer::Observer;
use crate::trace::{Digest, Trace};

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

/// One step's samples, as a recorder sees them: the state, truth, features
/// and torque of step k, the monitor's status, and the frame (pixels mode).
pub struct Tap<'a> {
    /// PlantState k.
    pub state: &'a PlantState,
    /// GroundTruth k.
    pub truth: &'a GroundTruth,
    /// Features k.
    pub features: &'a Features,
    /// Torque k.
    pub torque: &'a Torque,
    /// The monitor's status of step k (when monitored).
    pub status: Option<&'a SupervisorStatus>,
    /// Frame k (pixels mode).
    pub frame: Option<Frame<'a>>,
}

/// The faults at each hop of one process.
struct Hops {
    camera: CameraHop,
    state: OutputFaults,
    features: OutputFaults,
    torque: OutputFaults,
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
    /// What the run learns from each step.
    pub observer: Observer,
    hops: Hops,
    frame: FrameBuf,
    state: PlantState,
    truth: GroundTruth,
    features: Features,
    torque: Torque,
    done: bool,
    /// `ideal` vision, when the scenario asks for it: features from the
    /// true state, no frame rendered.
    ideal: Option<Box<dyn IdealVision>>,
}

impl InProcess {
    /// Stages at step 0; all buffers allocated here.
    pub fn new(sc: &Scenario, law: Option<Law>, keep_trace: bool, monitor: bool) -> Self {
        let controller = Controller::new(sc, law);
        let info = controller.info();
        let plan = FaultPlan::from_config(&sc.faults);
        let plant = Plant::new(sc);
        let pixels = plant.frame_pixels();
        let mut camera = plan.camera();
        camera.reserve(pixels);
        Self {
            observer: Observer::new(sc, info.law, keep_trace, monitor),
            vision: Vision::new(sc),
            plant,
            controller,
            info,
            hops: Hops {
                camera,
                state: plan.output(Hop::State),
                features: plan.output(Hop::Features),
                torque: plan.output(Hop::Torque),
            },
            frame: FrameBuf::new(pixels),
            state: PlantState::default(),
            truth: GroundTruth::default(),
            features: Features::default(),
            torque: Torque::default(),
            done: false,
            ideal: vservo_vision::ideal_of(sc),
        }
    }

    /// Senses, renders, extracts, controls, observes and integrates one
    /// step; false once the last sample (step `steps`) has been handled.
    pub fn step(&mut self) -> bool {
        self.step_tapped(None)
    }

    /// [`InProcess::step`], showing `tap` the step's samples before the
    /// integration (it only looks: the trajectory is the same).
    pub fn step_tapped(&mut self, tap: Option<&mut (dyn FnMut(Tap<'_>) + '_)>) -> bool {
        if self.done {
            return false;
        }
        let k = self.plant.step();
        let t_pub = monotonic_ns();
        // Render first, as the plant process does: the frame (and whether it
        // was dropped) belongs to the state sensed at the same instant.
        let frame: Option<Frame<'_>> = match &self.ideal {
            Some(ideal) => {
                self.plant.sense(t_pub, &mut self.state, &mut self.truth);
                ideal.measure(&self.state, &self.truth, &mut self.features);
                None
            }
            None => {
                self.plant.prepare_frame_buf(self.frame.frame_mut());
                self.hops
                    .camera
                    .produce(&mut self.plant, self.frame.frame_mut(), t_pub);
                self.vision
                    .step(self.frame.frame(), monotonic_ns(), &mut self.features);
                self.plant.sense(t_pub, &mut self.state, &mut self.truth);
                Some(self.frame.frame())
            }
        };
        self.hops.state.inject(k, &mut self.state);
        self.hops.features.inject(k, &mut self.features);
        let gt = self.info.needs_truth.then_some(&self.truth);
        self.controller.step(
            &self.state,
            &self.features,
            gt,
            monotonic_ns(),
            &mut self.torque,
        );
        self.hops.torque.inject(k, &mut self.torque);
        let verdict = self
            .observer
            .observe(&self.state, &self.truth, &self.features, &self.torque);
        if let Some(tap) = tap {
            tap(Tap {
                state: &self.state,
                truth: &self.truth,
                features: &self.features,
                torque: &self.torque,
                status: verdict.as_ref().map(|v| &v.status),
                frame,
            });
        }
        // The hold takes effect on the integration of this very step.
        if verdict.is_some_and(|v| v.hold_now) {
            self.plant.engage_hold();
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
    run_tapped(sc, law, keep_trace, monitor, None)
}

/// [`run`], showing `tap` every step's samples (a recorder).
pub fn run_tapped(
    sc: &Scenario,
    law: Option<Law>,
    keep_trace: bool,
    monitor: bool,
    mut tap: Option<&mut (dyn FnMut(Tap<'_>) + '_)>,
) -> SimResult {
    let mut lp = InProcess::new(sc, law, keep_trace, monitor);
    let start = Instant::now();
    loop {
        let more = match tap.as_mut() {
            Some(t) => lp.step_tapped(Some(&mut **t)),
            None => lp.step(),
        };
        if !more {
            break;
        }
    }
    let secs = start.elapsed().as_secs_f64();
    let steps = lp.plant.steps();
    SimResult {
        metrics: lp.observer.metrics,
        steps,
        steps_per_s: (steps + 1) as f64 / secs,
        digest: lp.observer.digest,
        trace: lp.observer.trace,
        controller: lp.info,
        monitor: lp.observer.monitor,
    }
}

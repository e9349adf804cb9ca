//! The controller process: the iceoryx2 shell around [`Controller`].
//! It wakes on Features k, pairs them with PlantState k (published before
//! frame k, so already queued) and publishes Torque k. Ground truth is
//! subscribed to only when the law or the scenario asks for `oracle`.

use std::time::Duration;

use anyhow::Result;
use vservo_controller::Controller;
use vservo_ipc::{Depth, Directive, Inbox, Outbox, StageLink};
use vservo_model::scenario::Hop;
use vservo_model::{Law, Scenario};
use vservo_shm_types::{
    Features, GroundTruth, HELLO_EXIT, PlantState, ROLE_CONTROLLER, ServiceNames, Torque,
    monotonic_ns,
};

use crate::Mode;
use crate::fault::FaultPlan;

const RING: usize = 64;

/// Samples indexed by step, so late or early arrivals pair up by step number.
struct StepRing<T: Copy + Default> {
    slots: [(u64, T); RING],
}

impl<T: Copy + Default> StepRing<T> {
    fn new() -> Self {
        Self {
            slots: [(u64::MAX, T::default()); RING],
        }
    }
    fn put(&mut self, step: u64, v: T) {
        self.slots[(step % RING as u64) as usize] = (step, v);
    }
    fn get(&self, step: u64) -> Option<&T> {
        let (s, v) = &self.slots[(step % RING as u64) as usize];
        (*s == step).then_some(v)
    }
}

/// Runs the controller until told to stop or orphaned; returns torques sent.
/// `spin`: lockstep, how long to poll for the next features before blocking;
/// realtime, how early to start polling before they are due.
pub fn run(
    node: &vservo_ipc::IpcNode,
    sc: &Scenario,
    law: Option<Law>,
    names: &ServiceNames,
    parent: Option<u32>,
    spin: Duration,
    mode: Mode,
) -> Result<u64> {
    let fault = FaultPlan::from_config(&sc.faults).output(Hop::Torque);
    let link = StageLink::open(node, names, ROLE_CONTROLLER, parent)?;
    let mut controller = Controller::new(sc, law);
    // The law it runs counts too: `run --law` is not part of the scenario.
    link.set_scenario(crate::stage::controller_fingerprint(
        sc,
        controller.info().law,
    ));
    let needs_truth = controller.info().needs_truth;
    let features_in = Inbox::<Features>::open(node, &names.features, Depth::Stage)?;
    let state_in = Inbox::<PlantState>::open_polled(node, &names.plant_state, Depth::Stage)?;
    let truth_in = if needs_truth {
        Some(Inbox::<GroundTruth>::open_polled(
            node,
            &names.ground_truth,
            Depth::Stage,
        )?)
    } else {
        None
    };
    let out = Outbox::<Torque>::open(node, &names.torque)?;
    let mut states = StepRing::<PlantState>::new();
    let mut truths = StepRing::<GroundTruth>::new();
    let mut sent = 0u64;
    // The torque last sent: Features of a step already answered (a
    // restarted plant publishing its step again) get the same torque, not
    // a second pass through the filters and the estimator.
    let mut last: Option<Torque> = None;
    let period_ns = (sc.dt() * 1e9).round() as u64;
    let mut expected: Option<u64> = None;
    if !link.ready_and_wait_start()? {
        return Ok(0);
    }
    loop {
        match mode {
            Mode::Lockstep => features_in.spin_then_wait(spin, Duration::from_millis(10))?,
            Mode::Realtime => features_in.await_near(expected, spin, Duration::from_millis(10))?,
        };
        while let Some((f, from)) = features_in.take_from()? {
            if !link.admits(vservo_shm_types::ROLE_VISION, from)? {
                continue;
            }
            let rx = monotonic_ns();
            // Features come a camera and a vision hop after the plant's tick.
            expected = Some(f.t_vision_ns.max(f.t_pub_ns) + period_ns);
            while let Some((s, from)) = state_in.take_from()? {
                if link.admits(vservo_shm_types::ROLE_PLANT, from)? {
                    states.put(s.step, s);
                }
            }
            if let Some(t) = &truth_in {
                while let Some((g, from)) = t.take_from()? {
                    if link.admits(vservo_shm_types::ROLE_PLANT, from)? {
                        truths.put(g.step, g);
                    }
                }
            }
            state_in.drain_events()?;
            if let Some(t) = last.filter(|t| f.step <= t.step) {
                if f.step == t.step {
                    out.send(&Torque {
                        t_features_rx_ns: rx,
                        t_ctrl_ns: monotonic_ns(),
                        ..t
                    })?;
                }
                continue;
            }
            let Some(state) = states.get(f.step).copied() else {
                // State k is published before frame k; without it the
                // features cannot be paired, so they are skipped.
                tracing::warn!(step = f.step, "features without a matching plant state");
                continue;
            };
            let truth = if needs_truth {
                truths.get(f.step)
            } else {
                None
            };
            let mut torque = Torque::default();
            controller.step(&state, &f, truth, 0, &mut torque);
            torque.t_features_rx_ns = rx;
            torque.t_ctrl_ns = monotonic_ns();
            fault.delay();
            fault.inject(torque.step, &mut torque);
            out.send(&torque)?;
            last = Some(torque);
            sent += 1;
            crate::allocs::stepped(sent);
            link.set_published([out.sent(), 0, 0, 0]);
            link.beat(f.step, 0)?;
        }
        if link.poll()? == Directive::Stop || link.orphaned() {
            break;
        }
    }
    crate::allocs::ended();
    link.set_published([out.sent(), 0, 0, 0]);
    link.hello(HELLO_EXIT, sent, 0)?;
    Ok(sent)
}

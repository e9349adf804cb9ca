//! The plant process: the iceoryx2 shell around [`Plant`].
//!
//! Each step it publishes PlantState k and GroundTruth k, renders frame k in
//! place into a loaned shared-memory sample, then gets Torque k: in lockstep
//! it waits for it; in realtime it sleeps to the next absolute tick and takes
//! the newest torque, counting a deadline miss (and holding the previous
//! torque) when Torque k is not in.

use std::time::Duration;

use anyhow::Result;
use vservo_ipc::frame::copy_pixels;
use vservo_ipc::{Depth, Directive, FrameOutbox, Inbox, Outbox, StageLink};
use vservo_model::Scenario;
use vservo_model::scenario::Hop;
use vservo_plant::Plant;
use vservo_shm_types::{
    GroundTruth, HELLO_EXIT, MAX_JOINTS, PlantState, ROLE_PLANT, ServiceNames, Torque, monotonic_ns,
};

use crate::Mode;
use crate::fault::FaultPlan;

/// How the plant process runs.
#[derive(Debug, Clone)]
pub struct PlantOptions {
    /// Service names of the run instance.
    pub names: ServiceNames,
    /// Pacing.
    pub mode: Mode,
    /// Supervisor pid, to stop with it.
    pub parent: Option<u32>,
    /// Timer slack to request in realtime mode (ns).
    pub timer_slack_ns: u64,
    /// Go on from this state (a restarted plant) instead of step 0.
    pub resume: Option<PlantState>,
    /// Lockstep: how long to spin for Torque k before blocking. Realtime:
    /// how long before each tick to stop sleeping and poll the clock
    /// (0: plain absolute sleep).
    pub spin: Duration,
    /// Publish every Nth frame also on `camera/recorded`, which loses none,
    /// for the recording (0: none).
    pub record_every: u64,
}

/// How the plant process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlantExit {
    /// Last step published.
    pub last_step: u64,
    /// Realtime deadline misses.
    pub deadline_misses: u64,
    /// Whether the run was cut short (stop, signal or orphaned).
    pub interrupted: bool,
}

/// Runs the plant until the last step, a stop command or a lost supervisor.
pub fn run(sc: &Scenario, opts: &PlantOptions) -> Result<PlantExit> {
    let node = vservo_ipc::node("vservo-plant")?;
    let n = &opts.names;
    let link = StageLink::open(&node, n, ROLE_PLANT, opts.parent)?;
    link.set_scenario(crate::stage::scenario_fingerprint(sc));
    let state_out = Outbox::<PlantState>::open(&node, &n.plant_state)?;
    let truth_out = Outbox::<GroundTruth>::open(&node, &n.ground_truth)?;
    let mut plant = match &opts.resume {
        Some(st) => Plant::resume(sc, st),
        None => Plant::new(sc),
    };
    let pixels = plant.frame_pixels();
    let frame_out = FrameOutbox::open(&node, &n.camera_frame, pixels)?;
    let torque_in = Inbox::<Torque>::open(&node, &n.torque, Depth::Stage)?;
    // In lockstep a full queue waits for the recorder (2 s at most); in
    // realtime the tick never waits, and a frame the recorder has no room
    // for is lost (the report counts it).
    let rec_wait = match opts.mode {
        Mode::Lockstep => Duration::from_secs(2),
        Mode::Realtime => Duration::ZERO,
    };
    let rec_out = (opts.record_every > 0)
        .then(|| FrameOutbox::open_lossless(&node, &n.camera_recorded, pixels, rec_wait))
        .transpose()?;
    let published = |rec: &Option<FrameOutbox>| {
        [
            state_out.sent(),
            truth_out.sent(),
            frame_out.sent(),
            rec.as_ref().map_or(0, FrameOutbox::sent),
        ]
    };
    let plan = FaultPlan::from_config(&sc.faults);
    let mut camera = plan.camera();
    camera.reserve(pixels);
    camera.skip_to(plant.step());
    let state_fault = plan.output(Hop::State);
    let mut exit = PlantExit {
        last_step: 0,
        deadline_misses: 0,
        interrupted: false,
    };
    if !link.ready_and_wait_start()? {
        exit.interrupted = true;
        return Ok(exit);
    }
    if opts.mode == Mode::Realtime {
        vservo_ipc::set_timer_slack(opts.timer_slack_ns);
    }
    let period_ns = (sc.dt() * 1e9).round() as u64;
    // Ticks count from the step the plant starts at (0, or where a restarted
    // plant resumes).
    let k0 = plant.step();
    let mut t0 = monotonic_ns() + 2 * period_ns;
    let mut tau = opts
        .resume
        .map_or([0.0f64; MAX_JOINTS], |st| st.applied_torque);
    let mut next = Some(frame_out.loan()?.init(|h, px| plant.prepare_frame(h, px)));
    loop {
        let k = plant.step();
        let tick = t0 + (k - k0) * period_ns;
        // The tick step k is due by, after any re-anchoring below.
        let mut due = tick;
        // The frame of step k is rendered into shared memory first — the
        // camera's exposure and read-out — and published with the state at
        // the tick (in realtime) or at once (lockstep).
        let mut frame = match next.take() {
            Some(f) => f,
            None => frame_out.loan()?.init(|h, px| plant.prepare_frame(h, px)),
        };
        camera.produce(&mut plant, frame.frame_mut(), 0);
        // The copy kept for the recording is made now, before the plant's
        // sleep to the tick: in realtime it costs the loop nothing.
        let mut kept = match &rec_out {
            Some(out)
                if k.is_multiple_of(opts.record_every) && frame.frame_mut().header.dropped == 0 =>
            {
                let src = frame.frame_mut();
                Some(out.loan()?.init(|h, px| {
                    *h = *src.header;
                    copy_pixels(px, src.pixels)
                }))
            }
            _ => None,
        };
        if opts.mode == Mode::Realtime {
            vservo_ipc::sleep_until_precise(tick, opts.spin);
            // Woken a whole period or more late, the machine stalled the
            // plant itself. The ticks it slept through are not replayed back
            // to back, each with a stale torque: the schedule moves on by
            // whole periods and step k runs on the tick it is at. The
            // supervisor counts such overruns from `tick_ns`, which keeps
            // the tick step k was first due at.
            let late = monotonic_ns().saturating_sub(tick);
            if late >= period_ns {
                let shift = late / period_ns * period_ns;
                t0 += shift;
                due = tick + shift;
            }
        }
        let t_pub = monotonic_ns();
        let mut state = PlantState::default();
        let mut truth = GroundTruth::default();
        plant.sense(t_pub, &mut state, &mut truth);
        if opts.mode == Mode::Realtime {
            state.tick_ns = tick;
        }
        frame.frame_mut().header.t_pub_ns = t_pub;
        state_fault.inject(k, &mut state);
        state_out.send_quiet(&state)?;
        truth_out.send_quiet(&truth)?;
        camera.delay();
        // The recorded copy goes out before the frame vision works on: the
        // supervisor can close step k only once its torque is in, and by
        // then the copy is queued for it (the plant may be preempted
        // between the two sends on a loaded machine).
        if let (Some(out), Some(mut f)) = (&rec_out, kept.take()) {
            f.frame_mut().header.t_pub_ns = t_pub;
            out.send_ready(f)?;
        }
        frame_out.send_ready(frame)?;
        // In lockstep the next frame's background is written while vision
        // and the controller work on this one. In realtime it waits until
        // the torque is in, before the sleep to the next tick: a noisy
        // background is a copy of the whole frame, and reading the torque
        // must not wait for it.
        if opts.mode == Mode::Lockstep {
            next = Some(frame_out.loan()?.init(|h, px| plant.prepare_frame(h, px)));
        }
        exit.last_step = k;
        link.set_published(published(&rec_out));
        link.beat(k, exit.deadline_misses)?;
        let got = match opts.mode {
            Mode::Lockstep => match wait_torque(&torque_in, &link, &mut plant, k, opts.spin)? {
                Wait::Got(t, rx) => Some((t, rx)),
                Wait::Stopped => None,
                // A restarted stage missed step k: publish it again.
                Wait::Resync => continue,
            },
            Mode::Realtime => {
                // Torque k counts if it is in by tick k + 1 (less a 50 µs
                // margin in which the step is integrated); the integration
                // happens before the sleep, so publishing k + 1 is on the
                // tick. After an overrun, tick k + 1 is a period after the
                // tick step k ran on.
                let got = wait_torque_until(&torque_in, k, due + period_ns, opts.spin)?;
                if got.is_none() {
                    exit.deadline_misses += 1;
                }
                got
            }
        };
        let mut stop = false;
        loop {
            match link.poll()? {
                Directive::Hold => plant.engage_hold(),
                Directive::Release => plant.release_hold(),
                Directive::Stop => stop = true,
                // Realtime publishes every tick anyway.
                Directive::Resync => {}
                Directive::Continue => break,
            }
        }
        if stop {
            exit.interrupted = k < plant.steps();
            break;
        }
        if link.orphaned() {
            brake(&mut plant, tau);
            exit.interrupted = true;
            break;
        }
        let rx = match got {
            Some((t, rx)) => {
                tau = t.tau;
                rx
            }
            None if opts.mode == Mode::Lockstep => {
                // Only a stop, a signal or a lost supervisor ends the wait early.
                exit.interrupted = true;
                break;
            }
            None => 0,
        };
        if k >= plant.steps() {
            break;
        }
        plant.advance(&tau, rx);
    }
    link.set_published(published(&rec_out));
    link.hello(HELLO_EXIT, exit.last_step, exit.deadline_misses)?;
    Ok(exit)
}

/// How a lockstep wait for a torque ended.
enum Wait {
    /// Torque k and when it arrived.
    Got(Torque, u64),
    /// Stopped, or the supervisor is gone.
    Stopped,
    /// The supervisor asks for step k again.
    Resync,
}

/// Lockstep: waits for Torque k, discarding older ones (a late sample must not
/// leave the loop a step behind).
fn wait_torque(
    inbox: &Inbox<Torque>,
    link: &StageLink,
    plant: &mut Plant,
    k: u64,
    spin: Duration,
) -> Result<Wait> {
    loop {
        while let Some(t) = inbox.take()? {
            if t.step == k {
                return Ok(Wait::Got(t, monotonic_ns()));
            }
        }
        if inbox.spin_then_wait(spin, Duration::from_millis(10))? {
            continue;
        }
        // Nothing for 10 ms: look after the supervisor and its commands.
        if link.orphaned() {
            return Ok(Wait::Stopped);
        }
        loop {
            match link.poll()? {
                Directive::Stop => return Ok(Wait::Stopped),
                Directive::Hold => plant.engage_hold(),
                Directive::Release => plant.release_hold(),
                Directive::Resync => return Ok(Wait::Resync),
                Directive::Continue => break,
            }
        }
    }
}

/// Realtime: waits on the torque event for Torque k until shortly before
/// `deadline_ns`, so its arrival time is measured, not rounded up to the tick.
fn wait_torque_until(
    inbox: &Inbox<Torque>,
    k: u64,
    deadline_ns: u64,
    spin: Duration,
) -> Result<Option<(Torque, u64)>> {
    // Leave the last 50 µs to the absolute sleep, which is the precise one.
    const MARGIN_NS: u64 = 50_000;
    // Torque k is due within tens of µs of the frame: poll for it first.
    inbox.spin_then_wait(2 * spin, Duration::ZERO)?;
    loop {
        while let Some(t) = inbox.take()? {
            if t.step == k {
                return Ok(Some((t, monotonic_ns())));
            }
        }
        let now = monotonic_ns();
        if now + MARGIN_NS >= deadline_ns || vservo_ipc::stop_requested() {
            return Ok(None);
        }
        inbox.wait(Duration::from_nanos(deadline_ns - MARGIN_NS - now))?;
    }
}

/// The supervisor is gone: engage the damping brake and integrate 50 ms of it
/// so the arm is slowed before the process leaves.
fn brake(plant: &mut Plant, tau: [f64; MAX_JOINTS]) {
    plant.engage_hold();
    for _ in 0..50 {
        plant.advance(&tau, 0);
    }
}

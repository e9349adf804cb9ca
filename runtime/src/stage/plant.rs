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
use vservo_ipc::{Depth, Directive, FrameOutbox, FrameReady, Inbox, Outbox, StageLink};
use vservo_model::Scenario;
use vservo_model::scenario::Hop;
use vservo_plant::Plant;
use vservo_shm_types::{
    GroundTruth, HELLO_EXIT, HOLD_SUPERVISOR_SILENT, MAX_JOINTS, PlantState, ROLE_CONTROLLER,
    ROLE_PLANT, ServiceNames, SupervisorStatus, Torque, monotonic_ns,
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlantExit {
    /// Last step published.
    pub last_step: u64,
    /// Realtime deadline misses.
    pub deadline_misses: u64,
    /// Whether the run was cut short (stop, signal or orphaned).
    pub interrupted: bool,
    /// Whether the plant held the arm itself, its supervisor silent.
    pub supervisor_silent: bool,
}

/// In realtime, how long the plant goes on without a status sample from
/// the supervisor before it holds the arm itself. The supervisor sends one
/// at least every 10 ms (its latest again when no step closes), so only a
/// supervisor that is stopped, dead or kept off its CPU is silent this
/// long; it is one and a half of the supervisor's watchdog limit (100 ms),
/// so a supervisor starved by a stage is first freed by its watchdog.
pub const SILENCE_REALTIME: Duration = Duration::from_millis(150);
/// The same over Zenoh, whose samples cross a network and a thread of the
/// plant's own process.
pub const SILENCE_REALTIME_ZENOH: Duration = Duration::from_millis(500);
/// In lockstep, how far the plant may run ahead of the supervisor's newest
/// verdict (steps): the supervisor reads in batches, and its queues hold
/// 1024 samples, so this never slows a loop whose supervisor keeps up.
pub const LOCKSTEP_LEAD: u64 = 256;
/// In lockstep, how long the plant waits at [`LOCKSTEP_LEAD`] for a
/// verdict before it holds the arm itself (no step is integrated while it
/// waits, so the arm does not move meanwhile).
pub const SILENCE_LOCKSTEP: Duration = Duration::from_secs(10);

/// The supervisor's verdicts as the plant sees them: the newest step
/// judged, and when a status sample last arrived.
struct Verdicts {
    inbox: Inbox<SupervisorStatus>,
    judged: Option<u64>,
    heard_ns: u64,
    limit_ns: u64,
    /// Set once the plant held the arm for a silent supervisor.
    silent: bool,
}

impl Verdicts {
    fn open(node: &vservo_ipc::IpcNode, names: &ServiceNames, mode: Mode) -> Result<Self> {
        let limit = match mode {
            Mode::Lockstep => SILENCE_LOCKSTEP,
            Mode::Realtime if node.transport() == vservo_ipc::Transport::Zenoh => {
                SILENCE_REALTIME_ZENOH
            }
            Mode::Realtime => SILENCE_REALTIME,
        };
        Ok(Self {
            inbox: Inbox::open(node, &names.status, Depth::Stage)?,
            judged: None,
            heard_ns: monotonic_ns(),
            limit_ns: limit.as_nanos() as u64,
            silent: false,
        })
    }

    /// Takes the status samples that came from the supervisor (shared
    /// memory only).
    fn drain(&mut self, link: &StageLink) -> Result<()> {
        let mut heard = false;
        while let Some((s, from)) = self.inbox.take_from()? {
            if !link.from_supervisor(from) {
                continue;
            }
            heard = true;
            self.judged = Some(self.judged.map_or(s.step, |j| j.max(s.step)));
        }
        if heard {
            self.heard_ns = monotonic_ns();
        }
        Ok(())
    }

    /// Whether the supervisor has been silent past the limit; holds the arm
    /// (once) when it has.
    fn hold_if_silent(&mut self, plant: &mut Plant) -> bool {
        let silent_ns = monotonic_ns().saturating_sub(self.heard_ns);
        if !self.silent && silent_ns > self.limit_ns {
            self.silent = true;
            plant.engage_hold();
            // Once a run, off the tick's path: the supervisor learns it
            // from the states (`hold`), this line is for the operator.
            eprintln!(
                "vservo plant: no status from the supervisor for {:.1} ms (limit {} ms): holding the arm at step {}",
                silent_ns as f64 / 1e6,
                self.limit_ns / 1_000_000,
                plant.step()
            );
        }
        self.silent
    }
}

/// Runs the plant until the last step, a stop command or a lost supervisor,
/// its ports on `node`.
pub fn run(sc: &Scenario, opts: &PlantOptions, node: &vservo_ipc::IpcNode) -> Result<PlantExit> {
    let n = &opts.names;
    let link = StageLink::open(node, n, ROLE_PLANT, opts.parent)?;
    link.set_scenario(crate::stage::scenario_fingerprint(sc));
    let mut plant = match &opts.resume {
        Some(st) => Plant::resume(sc, st),
        None => Plant::new(sc),
    };
    let pixels = plant.frame_pixels();
    let out = Outputs::open(node, opts, pixels)?;
    let torque_in = Inbox::<Torque>::open(node, &n.torque, Depth::Stage)?;
    let mut verdicts = Verdicts::open(node, n, opts.mode)?;
    let plan = FaultPlan::from_config(&sc.faults);
    let mut camera = plan.camera();
    camera.reserve(pixels);
    camera.skip_to(plant.step());
    let state_fault = plan.output(Hop::State);
    let mut exit = PlantExit::default();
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
    verdicts.heard_ns = monotonic_ns();
    let mut tau = opts
        .resume
        .map_or([0.0f64; MAX_JOINTS], |st| st.applied_torque);
    let mut next = Some(loan_prepared(&out.frame, &mut plant)?);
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
            None => loan_prepared(&out.frame, &mut plant)?,
        };
        camera.produce(&mut plant, frame.frame_mut(), 0);
        // The copy kept for the recording is made now, before the plant's
        // sleep to the tick: in realtime it costs the loop nothing.
        let mut kept = recorded_copy(out.rec.as_ref(), k, opts.record_every, &mut frame)?;
        if opts.mode == Mode::Realtime {
            due = sleep_to_tick(tick, period_ns, &mut t0, opts.spin);
        }
        let t_pub = monotonic_ns();
        let mut state = PlantState::default();
        let mut truth = GroundTruth::default();
        plant.sense(t_pub, &mut state, &mut truth);
        if opts.mode == Mode::Realtime {
            state.tick_ns = tick;
        }
        if verdicts.silent {
            state.hold = HOLD_SUPERVISOR_SILENT;
        }
        frame.frame_mut().header.t_pub_ns = t_pub;
        state_fault.inject(k, &mut state);
        out.state.send_quiet(&state)?;
        out.truth.send_quiet(&truth)?;
        camera.delay();
        // The recorded copy goes out before the frame vision works on: the
        // supervisor can close step k only once its torque is in, and by
        // then the copy is queued for it (the plant may be preempted
        // between the two sends on a loaded machine).
        if let (Some(out), Some(mut f)) = (&out.rec, kept.take()) {
            f.frame_mut().header.t_pub_ns = t_pub;
            out.send_ready(f)?;
        }
        out.frame.send_ready(frame)?;
        // In lockstep the next frame's background is written while vision
        // and the controller work on this one. In realtime it waits until
        // the torque is in, before the sleep to the next tick: a noisy
        // background is a copy of the whole frame, and reading the torque
        // must not wait for it.
        if opts.mode == Mode::Lockstep {
            next = Some(loan_prepared(&out.frame, &mut plant)?);
        }
        exit.last_step = k;
        link.set_published(out.published());
        link.beat(k, exit.deadline_misses)?;
        crate::allocs::stepped(k - k0 + 1);
        let got = match opts.mode {
            Mode::Lockstep => match wait_torque(&torque_in, &link, &mut plant, k, opts.spin)? {
                Wait::Got(t, rx) => Some((t, rx)),
                Wait::Stopped => None,
                // A restarted stage missed step k: publish it again.
                Wait::Resync => continue,
            },
            // Torque k counts if it is in by tick k + 1 (less a 50 µs
            // margin in which the step is integrated); after an overrun,
            // tick k + 1 is a period after the tick step k ran on.
            Mode::Realtime => wait_torque_until(&torque_in, &link, k, due + period_ns, opts.spin)?
                .or_else(|| {
                    exit.deadline_misses += 1;
                    None
                }),
        };
        let mut stop = apply_directives(&link, &mut plant, verdicts.silent)?;
        verdicts.drain(&link)?;
        match opts.mode {
            Mode::Realtime => {
                verdicts.hold_if_silent(&mut plant);
            }
            Mode::Lockstep if !stop && got.is_some() => {
                stop = !wait_verdicts(&mut verdicts, &link, &mut plant, k)?;
            }
            Mode::Lockstep => {}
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
    crate::allocs::ended();
    exit.supervisor_silent = verdicts.silent;
    link.set_published(out.published());
    link.hello(HELLO_EXIT, exit.last_step, exit.deadline_misses)?;
    Ok(exit)
}

/// What the plant publishes: state, ground truth, the camera's frames, and
/// the frames kept for the recording when one is made.
struct Outputs {
    state: Outbox<PlantState>,
    truth: Outbox<GroundTruth>,
    frame: FrameOutbox,
    rec: Option<FrameOutbox>,
}

impl Outputs {
    /// Opens them. In lockstep a full recording queue waits for the
    /// recorder (2 s at most); in realtime the tick never waits, and a
    /// frame the recorder has no room for is lost (the report counts it).
    fn open(node: &vservo_ipc::IpcNode, opts: &PlantOptions, pixels: usize) -> Result<Self> {
        let n = &opts.names;
        let wait = match opts.mode {
            Mode::Lockstep => Duration::from_secs(2),
            Mode::Realtime => Duration::ZERO,
        };
        Ok(Self {
            state: Outbox::open(node, &n.plant_state)?,
            truth: Outbox::open(node, &n.ground_truth)?,
            frame: FrameOutbox::open(node, &n.camera_frame, pixels)?,
            rec: (opts.record_every > 0)
                .then(|| FrameOutbox::open_lossless(node, &n.camera_recorded, pixels, wait))
                .transpose()?,
        })
    }

    /// Samples sent on each, for the link's heartbeat.
    fn published(&self) -> [u64; 4] {
        [
            self.state.sent(),
            self.truth.sent(),
            self.frame.sent(),
            self.rec.as_ref().map_or(0, FrameOutbox::sent),
        ]
    }
}

/// The copy of step k's frame for the recording, every `every`th step and
/// not for a dropped frame; made before the plant's sleep to the tick, so
/// that in realtime it costs the loop nothing.
fn recorded_copy(
    out: Option<&FrameOutbox>,
    k: u64,
    every: u64,
    frame: &mut FrameReady,
) -> Result<Option<FrameReady>> {
    let src = frame.frame_mut();
    match out {
        Some(out) if k.is_multiple_of(every) && src.header.dropped == 0 => {
            Ok(Some(out.loan()?.init(|h, px| {
                *h = *src.header;
                copy_pixels(px, src.pixels)
            })))
        }
        _ => Ok(None),
    }
}

/// Sleeps to `tick`; returns the tick step k is due by. Woken a whole
/// period or more late, the machine stalled the plant itself. The ticks it
/// slept through are not replayed back to back, each with a stale torque:
/// the schedule (`t0`) moves on by whole periods and step k runs on the
/// tick it is at. The supervisor counts such overruns from `tick_ns`,
/// which keeps the tick step k was first due at.
fn sleep_to_tick(tick: u64, period_ns: u64, t0: &mut u64, spin: Duration) -> u64 {
    vservo_ipc::sleep_until_precise(tick, spin);
    let late = monotonic_ns().saturating_sub(tick);
    if late >= period_ns {
        let shift = late / period_ns * period_ns;
        *t0 += shift;
        tick + shift
    } else {
        tick
    }
}

/// Applies the supervisor's directives of this step; true on a stop. A
/// hold for a silent supervisor (`silent`) stays.
fn apply_directives(link: &StageLink, plant: &mut Plant, silent: bool) -> Result<bool> {
    let mut stop = false;
    loop {
        match link.poll()? {
            Directive::Hold => plant.engage_hold(),
            Directive::Release if !silent => plant.release_hold(),
            Directive::Release => {}
            Directive::Stop => stop = true,
            // Realtime publishes every tick anyway.
            Directive::Resync => {}
            Directive::Continue => return Ok(stop),
        }
    }
}

/// Lockstep: waits while the plant is more than [`LOCKSTEP_LEAD`] steps
/// ahead of the supervisor's newest verdict, so that a stopped supervisor
/// stops the loop instead of leaving it unwatched; past
/// [`SILENCE_LOCKSTEP`] the arm is held and the wait goes on. False when
/// told to stop (or orphaned) meanwhile.
fn wait_verdicts(
    verdicts: &mut Verdicts,
    link: &StageLink,
    plant: &mut Plant,
    k: u64,
) -> Result<bool> {
    while k > verdicts.judged.unwrap_or(0) + LOCKSTEP_LEAD {
        verdicts.hold_if_silent(plant);
        if link.orphaned() {
            return Ok(false);
        }
        loop {
            match link.poll()? {
                Directive::Stop => return Ok(false),
                Directive::Hold => plant.engage_hold(),
                Directive::Release if !verdicts.silent => plant.release_hold(),
                Directive::Continue => break,
                // Only a stage that died asks for a step again, and then
                // the plant waits for a torque, not here.
                Directive::Release | Directive::Resync => {}
            }
        }
        verdicts.inbox.wait(Duration::from_millis(10))?;
        verdicts.drain(link)?;
    }
    Ok(true)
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
        while let Some((t, from)) = inbox.take_from()? {
            if t.step == k && link.admits(ROLE_CONTROLLER, from)? {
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
    link: &StageLink,
    k: u64,
    deadline_ns: u64,
    spin: Duration,
) -> Result<Option<(Torque, u64)>> {
    // Leave the last 50 µs to the absolute sleep, which is the precise one.
    const MARGIN_NS: u64 = 50_000;
    // Torque k is due within tens of µs of the frame: poll for it first.
    inbox.spin_then_wait(2 * spin, Duration::ZERO)?;
    loop {
        while let Some((t, from)) = inbox.take_from()? {
            if t.step == k && link.admits(ROLE_CONTROLLER, from)? {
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

/// A frame loaned from the plant's own camera publisher, its background
/// written.
#[allow(unsafe_code)]
fn loan_prepared(out: &FrameOutbox, plant: &mut Plant) -> Result<FrameReady> {
    // SAFETY: the samples of `out` are this process's own publisher's: no
    // other process writes them, and this one writes them only through the
    // plant's renderer, or through `Plant::repeat_frame`, which forgets the
    // buffer first — the contract of `Plant::prepare_frame`.
    Ok(out
        .loan()?
        .init(|h, px| unsafe { plant.prepare_frame(h, px) }))
}

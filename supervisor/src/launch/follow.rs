//! The supervisor's loop during a run: it gathers every step from the
//! stages, hands each completed step to the observer (metrics, digest,
//! monitor), commands the safe hold on a fault, and watches the stages for
//! death, hangs and signals.

use std::time::{Duration, Instant};

use anyhow::Result;
use vservo_model::Scenario;
use vservo_runtime::Observer;
use vservo_runtime::report::{Event, StageGone};
use vservo_safety::Reason;
use vservo_safety::liveness::Liveness;
use vservo_shm_types::{
    CMD_HOLD, CMD_REFUSE, CMD_RESYNC, CMD_START, HELLO_EXIT, HELLO_READY, ROLE_PLANT,
    SupervisorStatus, Torque, monotonic_ns,
};

use super::gather::Gatherer;
use super::latency::Latency;
use super::options::RunOptions;
use super::ports::{Commander, Ports};
use super::stages::{Stage, role_index, spawn_with, wait_restarted};
use super::watchdog::Watchdog;
use crate::record::{Record, Recorder};

/// The step from which the report counts page faults.
pub const FAULTS_FROM_STEP: u64 = 200;

/// Restarts of dead stages allowed in one run.
const MAX_RESTARTS: u32 = 3;

/// How the loop ended.
#[derive(Debug, Default)]
pub struct Ending {
    /// What ended it early, for the report and the exit code.
    pub error: Option<String>,
    /// A stop signal: SIGINT, SIGTERM, SIGHUP, SIGUSR1 or SIGUSR2.
    pub interrupted: bool,
}

/// The state of the supervisor's loop.
pub struct Follower<'a> {
    opts: &'a RunOptions,
    run_dir: &'a std::path::Path,
    /// Per-step supervision.
    pub observer: Observer,
    /// The open steps.
    pub gather: Gatherer,
    /// Latency histograms.
    pub latency: Latency,
    /// Supervisor events.
    pub events: Vec<Event>,
    /// Steps closed without a torque.
    pub incomplete_steps: u64,
    /// Stages restarted.
    pub restarts: u32,
    steps: u64,
    dt: f64,
    progress_steps: Option<u64>,
    plant_done: bool,
    /// (event index, detection time in monotonic ns, step) of a restart,
    /// filled in when the loop moves again.
    resume_pending: Option<(usize, u64, u64)>,
    /// The features' age limit: how long a restart may leave the arm on
    /// the torque last sent.
    age_limit: Duration,
    liveness: Liveness,
    /// Newest step seen of PlantState, Features and Torque.
    seen: [Option<u64>; 3],
    last_liveness: Instant,
    /// When the run started and memory was last sampled.
    started: Instant,
    last_rss: Instant,
    /// The supervisor's own resident memory.
    pub supervisor_rss: vservo_runtime::report::RssReport,
    /// Realtime under SCHED_FIFO: what frees the supervisor's CPU from a
    /// stage that never yields.
    pub watchdog: Option<Watchdog>,
    /// What stages that died had published, by role index, up to their
    /// last heartbeat.
    pub published_gone: [[u64; 4]; 3],
    /// On a terminal: the loop's progress with its live figures.
    bar: Option<indicatif::ProgressBar>,
    /// Widenings of the envelope, and its loss, sent to the log so far.
    widenings_told: usize,
    lost_told: bool,
    /// Since when the plant is done and no step has closed.
    done_idle: Option<Instant>,
    /// The newest status sent, and when a status was last sent: the plant
    /// holds the arm itself when none comes for a while (docs/wire.md), so
    /// it is sent again while no step closes.
    status: (SupervisorStatus, Instant),
    /// A second stage of a role the run has (its pid, the role), to refuse.
    refuse: Option<(u32, &'static str)>,
    /// The pids of the admitted plant, vision and controller.
    pub admitted: [u32; 3],
}

/// How often the newest status is sent again while no step closes: well
/// within the plant's silence limit of 150 ms.
pub const STATUS_KEEPALIVE: Duration = Duration::from_millis(10);

/// Sends the newest status again when [`STATUS_KEEPALIVE`] passed without
/// one: what tells the plant the supervisor is still there.
pub fn keep_alive(ports: &Ports, status: &mut (SupervisorStatus, Instant)) -> Result<()> {
    if status.1.elapsed() >= STATUS_KEEPALIVE {
        ports.status_out.send_quiet(&status.0)?;
        status.1 = Instant::now();
    }
    Ok(())
}

impl<'a> Follower<'a> {
    /// A follower for the run; `observer` judges each step.
    pub fn new(
        sc: &Scenario,
        opts: &'a RunOptions,
        run_dir: &'a std::path::Path,
        observer: Observer,
    ) -> Self {
        let dt = sc.dt();
        Self {
            opts,
            run_dir,
            observer,
            gather: Gatherer::new(),
            latency: Latency::new((dt * 1e9).round() as u64),
            events: Vec::new(),
            incomplete_steps: 0,
            restarts: 0,
            steps: sc.steps(),
            dt,
            progress_steps: opts
                .progress_every
                .map(|s| ((s / dt).round() as u64).max(1)),
            plant_done: false,
            resume_pending: None,
            age_limit: Duration::from_secs_f64(sc.supervisor.feature_age_limit_ms * 1e-3),
            liveness: Liveness::new(stall_limits(opts), Instant::now()),
            seen: [None; 3],
            last_liveness: Instant::now(),
            started: Instant::now(),
            last_rss: Instant::now(),
            supervisor_rss: Default::default(),
            watchdog: None,
            published_gone: [[0; 4]; 3],
            bar: std::io::IsTerminal::is_terminal(&std::io::stderr())
                .then(|| progress_bar(sc.steps())),
            widenings_told: 0,
            lost_told: false,
            done_idle: None,
            status: (SupervisorStatus::default(), Instant::now()),
            refuse: None,
            admitted: [0; 3],
        }
    }

    /// Takes the progress bar off the terminal.
    pub fn finish_bar(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }

    /// Whether every step was handled.
    pub fn completed(&self) -> bool {
        self.gather.next > self.steps
    }

    fn t(&self) -> f64 {
        self.gather.next as f64 * self.dt
    }

    /// Follows the run until its last step, a fault that ends it, or a
    /// signal.
    pub fn follow(
        &mut self,
        ports: &Ports,
        stages: &mut [Stage],
        cmd: &mut Commander<'_>,
        rec: &mut Option<Recorder>,
    ) -> Result<Ending> {
        loop {
            // The supervisor follows the loop in batches: it wakes at most
            // once a millisecond (or on a stage's hello) instead of on every
            // step, so it does not take CPU time from the stages on a
            // two-core machine. Its queues hold a thousand samples per service.
            ports.hello_in.wait(Duration::from_millis(1))?;
            // What the last batch gathered goes to the writer in one hand-over.
            if let Some(r) = rec.as_mut() {
                r.flush();
            }
            if let Some(e) = self.check_starved(cmd, rec)? {
                return Ok(e);
            }
            ports.drain_events()?;
            self.gather_all(ports, stages, rec)?;
            if let Some((pid, role)) = self.refuse.take() {
                event(
                    rec,
                    "stage_refused",
                    format!(
                        "a second {role} stage (pid {pid}) announced itself: refused, the run has one"
                    ),
                );
                cmd.send(CMD_REFUSE, pid, rec)?;
            }
            if let Some(e) = self.check_plant_held(cmd, rec)? {
                return Ok(e);
            }
            let before = self.gather.next;
            if self.close_steps(ports, cmd, rec)? {
                return Ok(Ending::default());
            }
            keep_alive(ports, &mut self.status)?;
            if let Some(e) = self.check_lost_steps(before) {
                return Ok(e);
            }
            if let Some(e) = self.check_exits(ports, stages, cmd, rec)? {
                return Ok(e);
            }
            if let Some(e) = self.check_hung(cmd, rec)? {
                return Ok(e);
            }
            self.sample_rss(stages, rec);
            // Page faults are counted from here: the stages' ports and
            // samples are all mapped by then.
            if self.gather.next >= FAULTS_FROM_STEP {
                for s in stages.iter_mut().filter(|s| s.faults[0].is_none()) {
                    s.faults[0] = vservo_ipc::page_faults(s.pid);
                }
            }
            if vservo_ipc::stop_requested() {
                let sig = vservo_ipc::stop_signal().unwrap_or(0);
                let t_s = self.t();
                self.events.push(Event::Interrupted { signal: sig, t_s });
                event(
                    rec,
                    "interrupted",
                    format!("signal {sig} at step {}", self.gather.next),
                );
                cmd.send(CMD_HOLD, 2, rec)?;
                return Ok(Ending {
                    error: None,
                    interrupted: true,
                });
            }
        }
    }

    fn gather_all(
        &mut self,
        ports: &Ports,
        stages: &mut [Stage],
        rec: &mut Option<Recorder>,
    ) -> Result<()> {
        let g = &mut self.gather;
        let [plant, vision, controller] = self.admitted;
        let foreign_before: u64 = g.foreign.values().sum();
        let commands = ports.foreign_commands()?;
        if commands > 0 {
            *g.foreign.entry("supervisor/command".into()).or_insert(0) += commands;
        }
        let state = g.take(&ports.state_in, "plant/state", plant, rec)?;
        g.take(&ports.truth_in, "plant/truth", plant, rec)?;
        let features = g.take(&ports.features_in, "vision/features", vision, rec)?;
        let torque = g.take(&ports.torque_in, "controller/torque", controller, rec)?;
        if foreign_before == 0 && g.foreign.values().sum::<u64>() > 0 {
            let what: Vec<String> = g.foreign.keys().cloned().collect();
            event(
                rec,
                "foreign_samples",
                format!(
                    "samples on {} from a process the run did not admit: ignored and counted (foreign_samples in the report)",
                    what.join(", ")
                ),
            );
        }
        for (seen, new) in self.seen.iter_mut().zip([state, features, torque]) {
            if let Some(n) = new {
                *seen = Some(seen.map_or(n, |s| s.max(n)));
            }
        }
        if let Some(frames) = &ports.frame_in {
            let mut n = 0;
            while let Some(f) = frames.receive_frame()? {
                n += 1;
                if let Some(r) = rec.as_mut() {
                    r.push_frame(f.frame());
                }
            }
            if n > 0 {
                g.count("camera/frame", n);
            }
        }
        let mut n = 0;
        while let Some(h) = ports.hello_in.take()? {
            n += 1;
            if let Some(s) = stages.iter_mut().find(|s| s.role == h.role) {
                // A second stage of a role the run has, announcing itself.
                if h.state == HELLO_READY && s.pid != 0 && h.pid != s.pid && !s.remote {
                    self.refuse = Some((h.pid, s.name));
                    continue;
                }
                s.last_hello = Some(h);
                // A stage leaving: its counts before it is reaped.
                if h.state == HELLO_EXIT && s.faults[0].is_some() {
                    s.faults[1] = vservo_ipc::page_faults(s.pid).or(s.faults[1]);
                }
            }
            if let Some(r) = rec.as_mut() {
                r.push(Record::Hello(h));
            }
        }
        if n > 0 {
            g.count("hello", n);
        }
        Ok(())
    }

    /// Handles the complete steps in order; true once the last one is done.
    /// In realtime a step may stay incomplete (its torque missed the
    /// deadline and the controller moved on); it is closed once the plant is
    /// far past it.
    fn close_steps(
        &mut self,
        ports: &Ports,
        cmd: &mut Commander<'_>,
        rec: &mut Option<Recorder>,
    ) -> Result<bool> {
        while let Some(slot) = self.gather.closable(self.plant_done) {
            let next = self.gather.next;
            let state = slot.state.expect("closable");
            let truth = slot.truth.expect("closable");
            let features = slot.features.unwrap_or_default();
            let torque = slot.torque.unwrap_or_else(|| {
                self.incomplete_steps += 1;
                Torque {
                    step: next,
                    held: 1,
                    ..Torque::default()
                }
            });
            let t = next as f64 * self.dt;
            let verdict = self
                .observer
                .observe(&state, &truth, &features, &torque)
                .expect("the supervisor always monitors");
            self.tell_envelope(rec);
            ports.status_out.send_quiet(&verdict.status)?;
            self.status = (verdict.status, Instant::now());
            if let Some(r) = rec.as_mut() {
                r.push(Record::Status(verdict.status));
            }
            if verdict.hold_now {
                let why = self.monitor().fault.map_or("fault", |(_, r)| r.text());
                self.events.push(Event::SafeHold {
                    stage: "plant".into(),
                    t_s: t,
                    reason: why.into(),
                });
                event(
                    rec,
                    "safe_hold",
                    format!("{why} at t = {t:.3} s (step {next})"),
                );
                cmd.send(CMD_HOLD, verdict.status.reason, rec)?;
            }
            self.latency
                .record(&state, &features, &torque, slot.torque, self.steps);
            if let Some((i, t0, k)) = self.resume_pending
                && next > k
                && let Some(tq) = slot.torque
            {
                if let Some(Event::StageDied(g) | Event::StageExit(g)) = self.events.get_mut(i) {
                    // When the first torque after the death was computed,
                    // not when this loop got to it: in realtime the loop
                    // catches up on the steps run meanwhile.
                    g.resumed_ms = Some(tq.t_ctrl_ns.saturating_sub(t0) as f64 * 1e-6);
                    g.restarted = Some(true);
                }
                self.resume_pending = None;
            }
            if let Some(bar) = &self.bar
                && next.is_multiple_of(50)
            {
                bar.set_position(next);
                let st = &verdict.status;
                let err = if st.psi.is_finite() {
                    format!("‖ψ‖ {:.3}", st.psi)
                } else {
                    format!("‖ξd − ξ‖ {:.3} px", st.feature_error)
                };
                bar.set_message(format!(
                    "t = {t:.2} s  {err}  late torques {}",
                    self.incomplete_steps
                ));
            } else if let Some(every) = self.progress_steps
                && self.bar.is_none()
                && next > 0
                && next.is_multiple_of(every)
            {
                eprintln!("vservo: t = {t:.3} s, step {next} of {}", self.steps);
            }
            self.gather.next += 1;
            if state.last != 0 || self.gather.next > self.steps {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// A widening of the certified envelope, or its loss, as an event of the
    /// operator's log and the recording, with its figures as fields. The
    /// first widenings the report keeps are told one by one; the report
    /// counts the rest.
    fn tell_envelope(&mut self, rec: &mut Option<Recorder>) {
        let Some((_, m)) = self.observer.monitor.as_ref() else {
            return;
        };
        let (_, kept) = m.widenings();
        for w in &kept[self.widenings_told..] {
            let quantities = w.quantities();
            tracing::warn!(
                target: "vservo::supervisor",
                event = "envelope_widened",
                t_s = w.t,
                r1 = w.r1,
                r2 = w.r2,
                quantities = %quantities,
                "supervisor event"
            );
            record_event(
                rec,
                "envelope_widened",
                format!(
                    "{quantities} widened at t = {:.3} s: R1 = {:.4}, R2 = {:.4}",
                    w.t, w.r1, w.r2
                ),
            );
        }
        self.widenings_told = kept.len();
        if !self.lost_told
            && let Some((t, why)) = m.envelope_lost()
        {
            self.lost_told = true;
            tracing::error!(
                target: "vservo::supervisor",
                event = "envelope_lost",
                t_s = t,
                reason = why,
                "supervisor event"
            );
            record_event(rec, "envelope_lost", format!("at t = {t:.3} s: {why}"));
        }
    }

    fn monitor(&mut self) -> &mut vservo_safety::Monitor {
        self.observer
            .monitor()
            .expect("the supervisor always monitors")
    }

    /// Child exits, checked every millisecond: a plant that finished leaves
    /// on its own; any other exit is a dead stage, restarted or the end.
    fn check_exits(
        &mut self,
        ports: &Ports,
        stages: &mut [Stage],
        cmd: &mut Commander<'_>,
        rec: &mut Option<Recorder>,
    ) -> Result<Option<Ending>> {
        if self.last_liveness.elapsed() < Duration::from_millis(1) {
            return Ok(None);
        }
        // The stage was seen alive at the previous check: the detection time
        // is at most the time since then.
        let since_check_ms = self.last_liveness.elapsed().as_secs_f64() * 1e3;
        self.last_liveness = Instant::now();
        for s in stages.iter_mut() {
            if s.role == ROLE_PLANT
                && s.poll_exit() == Some(0)
                && s.last_hello
                    .is_some_and(|h| h.state == HELLO_EXIT && h.step >= self.steps)
            {
                // The supervisor drains what is still queued.
                self.plant_done = true;
                continue;
            }
            let Some(code) = s.poll_exit() else {
                continue;
            };
            let next = self.gather.next;
            if s.link_lost {
                return self.link_lost(s, cmd, rec).map(Some);
            }
            let detail = format!("stage {} exited with code {code} at step {next}", s.name);
            let gone = StageGone {
                stage: s.name.into(),
                t_s: self.t(),
                exit_code: code,
                detection_ms: since_check_ms,
                resumed_ms: None,
                restarted: None,
            };
            self.events.push(if code == 0 {
                Event::StageExit(gone)
            } else {
                Event::StageDied(gone)
            });
            event(rec, "stage_exit", detail.clone());
            if self.opts.restart && !s.external() && self.restarts < MAX_RESTARTS {
                if s.role != ROLE_PLANT {
                    self.restart(ports, s, None, cmd, rec)?;
                    continue;
                }
                if let Some(st) = self.gather.newest_state {
                    self.restart(ports, s, Some(st), cmd, rec)?;
                    continue;
                }
            }
            let t = self.t();
            if s.role != ROLE_PLANT && self.monitor().external_fault(t, Reason::StageDead) {
                cmd.send(CMD_HOLD, 1, rec)?;
            }
            return Ok(Some(Ending {
                error: Some(format!("{detail}; its stderr ends:\n{}", s.stderr_tail())),
                interrupted: false,
            }));
        }
        Ok(None)
    }

    /// The link to a remote stage was lost: fault, hold, the end (the
    /// stage may live on, unreachable, so it is not restarted).
    fn link_lost(
        &mut self,
        s: &Stage,
        cmd: &mut Commander<'_>,
        rec: &mut Option<Recorder>,
    ) -> Result<Ending> {
        let t = self.t();
        let lease_ms = vservo_ipc::ZENOH_LEASE_MS;
        let detail = format!(
            "the Zenoh link to stage {} was lost at step {}: its session closed, or it sent nothing within the {lease_ms} ms lease",
            s.name, self.gather.next
        );
        self.events.push(Event::LinkLost {
            stage: s.name.into(),
            t_s: t,
            lease_ms,
        });
        event(rec, "link_lost", detail.clone());
        if self.monitor().external_fault(t, Reason::LinkLost) {
            cmd.send(CMD_HOLD, 1, rec)?;
        }
        Ok(Ending {
            error: Some(detail),
            interrupted: false,
        })
    }

    /// Starts a dead stage again and resumes the run.
    ///
    /// Vision or the controller: the stage restarted, the plant asked to
    /// publish the step the dead stage missed. In realtime the plant keeps
    /// the torque last sent meanwhile, as over a dropped frame: a converged
    /// arm stays where it is, where the damping brake would let it sag, and
    /// if the new stage is not serving within the features' age limit the
    /// arm is held then, as the monitor would hold it. The plant (`from`: the newest state it published): it goes
    /// on from that state, as a real arm's driver re-reads its encoders; it
    /// publishes that step again, and vision and the controller answer a
    /// step they have seen with what they gave the first time. Either way, in
    /// lockstep no time passes meanwhile, so the run is the one without the
    /// death.
    fn restart(
        &mut self,
        ports: &Ports,
        s: &mut Stage,
        from: Option<vservo_shm_types::PlantState>,
        cmd: &mut Commander<'_>,
        rec: &mut Option<Recorder>,
    ) -> Result<()> {
        let t_detect = Instant::now();
        let t_detect_ns = vservo_shm_types::monotonic_ns();
        self.restarts += 1;
        // In lockstep the plant cannot integrate a step without its torque,
        // so the arm stands still while the stage is away and no hold is
        // needed; one could land on the integration of the step in flight
        // and make the run differ from `sim`.
        let realtime = from.is_none() && self.opts.mode == vservo_runtime::Mode::Realtime;
        let resume = match &from {
            Some(st) => vec!["--resume".to_string(), vservo_shm_types::state_to_hex(st)],
            None => Vec::new(),
        };
        if let Some(w) = &self.watchdog {
            w.pause();
        }
        if let Some(h) = s.last_hello {
            let gone = &mut self.published_gone[role_index(s.role)];
            for (g, n) in gone.iter_mut().zip(h.published) {
                *g += n;
            }
        }
        *s = spawn_with(self.opts, self.run_dir, s.role, s.name, &resume)?;
        if let Some(w) = &self.watchdog {
            w.watch(role_index(s.role), s.pid);
        }
        let at = from.map_or(String::new(), |st| format!(" from step {}", st.step));
        event(
            rec,
            "stage_restarted",
            format!(
                "stage {} restarted as pid {}{at} (restart {} of the run)",
                s.name, s.pid, self.restarts
            ),
        );
        let status = &mut self.status;
        let mut held = false;
        let age_limit = self.age_limit;
        wait_restarted(s, &ports.hello_in, self.opts.ready_timeout, &mut || {
            if realtime && !held && t_detect.elapsed() > age_limit {
                cmd.send(CMD_HOLD, 1, rec)?;
                held = true;
            }
            keep_alive(ports, status)
        })?;
        // The new process replaces the dead one, and learns the others.
        if !s.remote {
            self.admitted[role_index(s.role)] = s.pid;
        }
        super::stages::admit(cmd, self.admitted, rec)?;
        cmd.send(CMD_START, 0, rec)?;
        if from.is_none() {
            cmd.send(CMD_RESYNC, 0, rec)?;
        }
        self.resume_pending = Some((self.events.len() - 1, t_detect_ns, self.gather.next));
        // The stall clock restarts with the stage.
        self.liveness.reset(Instant::now());
        Ok(())
    }

    /// Every process's resident memory, once a second (a small `/proc`
    /// read, off the stages' path).
    fn sample_rss(&mut self, stages: &mut [Stage], rec: &mut Option<Recorder>) {
        if self.last_rss.elapsed() < Duration::from_secs(1) {
            return;
        }
        self.last_rss = Instant::now();
        // What the Zenoh router refused since: the first of each kind.
        for r in vservo_ipc::zenoh_refusals() {
            event(rec, "zenoh_refused", format!("Zenoh access control: {r}"));
        }
        let secs = self.started.elapsed().as_secs_f64();
        for s in stages.iter_mut() {
            if let Some(kb) = vservo_ipc::rss_kb(s.pid) {
                s.rss.add(kb, secs);
            }
            if s.faults[0].is_some() {
                s.faults[1] = vservo_ipc::page_faults(s.pid).or(s.faults[1]);
            }
        }
        if let Some(kb) = vservo_ipc::rss_kb(std::process::id()) {
            self.supervisor_rss.add(kb, secs);
        }
    }

    /// The watchdog found the supervisor's loop starved and put the stages
    /// back to time sharing: a fault (the loop went unsupervised), hold, the
    /// end. Otherwise the loop beats it.
    fn check_starved(
        &mut self,
        cmd: &mut Commander<'_>,
        rec: &mut Option<Recorder>,
    ) -> Result<Option<Ending>> {
        let Some(w) = self.watchdog.as_mut() else {
            return Ok(None);
        };
        let Some(st) = w.take_starved() else {
            w.beat();
            return Ok(None);
        };
        w.beat();
        let t = self.t();
        let detail = format!(
            "the supervisor was kept off its CPU for {:.1} ms at step {} by a real-time stage that does not yield; the watchdog put {} stage threads back to time sharing",
            st.starved_ms, self.gather.next, st.demoted_threads
        );
        self.events.push(Event::SupervisorStarved {
            t_s: t,
            starved_ms: st.starved_ms,
            demoted_threads: st.demoted_threads,
        });
        event(rec, "supervisor_starved", detail.clone());
        if self.monitor().external_fault(t, Reason::SupervisorStarved) {
            cmd.send(CMD_HOLD, 1, rec)?;
        }
        Ok(Some(Ending {
            error: Some(detail),
            interrupted: false,
        }))
    }

    /// The plant has finished, yet a step it published never reached the
    /// supervisor whole (a transport that lost it): after half a second
    /// with nothing closing, the run ends with the steps that are missing,
    /// instead of waiting for them for ever.
    fn check_lost_steps(&mut self, before: u64) -> Option<Ending> {
        if !self.plant_done || self.gather.next != before {
            self.done_idle = None;
            return None;
        }
        let since = *self.done_idle.get_or_insert_with(Instant::now);
        (since.elapsed() > Duration::from_millis(500)).then(|| Ending {
            error: Some(format!(
                "the plant finished, but steps {} to {} never reached the supervisor whole (lost in transport)",
                self.gather.next, self.steps
            )),
            interrupted: false,
        })
    }

    /// The plant held the arm itself, the supervisor silent past the
    /// plant's limit (stopped, or kept off its CPU): fault, the end. The
    /// supervisor learns it only once it runs again.
    fn check_plant_held(
        &mut self,
        cmd: &mut Commander<'_>,
        rec: &mut Option<Recorder>,
    ) -> Result<Option<Ending>> {
        let Some(k) = self.gather.plant_held.take() else {
            return Ok(None);
        };
        let t = k as f64 * self.dt;
        let detail = format!(
            "the plant held the arm itself (seen at step {k}, t = {t:.3} s): no status from the supervisor came within its limit (the supervisor was stopped or kept off its CPU)"
        );
        self.events
            .push(Event::SupervisorSilent { t_s: t, step: k });
        event(rec, "supervisor_silent", detail.clone());
        if self.monitor().external_fault(t, Reason::SupervisorSilent) {
            cmd.send(CMD_HOLD, Reason::SupervisorSilent as u32, rec)?;
        }
        Ok(Some(Ending {
            error: Some(detail),
            interrupted: false,
        }))
    }

    /// A hung stage (stopped, deadlocked): fault, hold, the end.
    fn check_hung(
        &mut self,
        cmd: &mut Commander<'_>,
        rec: &mut Option<Recorder>,
    ) -> Result<Option<Ending>> {
        let Some(h) = self
            .liveness
            .observe(self.seen, Instant::now(), self.plant_done)
        else {
            return Ok(None);
        };
        let ms = h.silent_for.as_secs_f64() * 1e3;
        let stage = h.stage.name();
        let detail = format!(
            "no progress for {ms:.1} ms at step {}: stage {stage} is not answering (its own output stopped advancing)",
            self.gather.next
        );
        let t = self.t();
        self.events.push(Event::StageHung {
            stage: stage.into(),
            t_s: t,
            detection_ms: ms,
            resumed_ms: None,
        });
        event(rec, "stage_hung", detail.clone());
        if self.monitor().external_fault(t, Reason::StageHung) {
            cmd.send(CMD_HOLD, 1, rec)?;
        }
        Ok(Some(Ending {
            error: Some(detail),
            interrupted: false,
        }))
    }
}

/// The hung-stage limit of each stage. In lockstep a stage on another host
/// (external, over Zenoh) gets at least one and a half Zenoh leases: its
/// silence is then told as the lost link it is (`link_lost`) before it is
/// judged hung. Lockstep's arm waits for every torque, so the longer limit
/// costs no safety; in realtime the limits stay as they are, and a remote
/// stage's silence ends as `stage_hung` within them.
fn stall_limits(opts: &RunOptions) -> [Duration; 3] {
    let mut limits = [
        opts.plant_stall_timeout,
        opts.stall_timeout,
        opts.stall_timeout,
    ];
    if opts.transport == vservo_ipc::Transport::Zenoh && opts.mode == vservo_runtime::Mode::Lockstep
    {
        let floor = Duration::from_millis(vservo_ipc::ZENOH_LEASE_MS * 3 / 2);
        for (l, remote) in limits.iter_mut().zip(opts.external) {
            if remote {
                *l = (*l).max(floor);
            }
        }
    }
    limits
}

/// The bar a run shows on a terminal: steps done, and the loop's live
/// figures as its message.
pub fn progress_bar(steps: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(steps + 1);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} step {pos}/{len} {elapsed} {msg}")
            .expect("valid template"),
    );
    bar
}

/// Records a supervisor event and sends it to the operator's log as a
/// structured `tracing` event (journald or a collector gets it under the
/// systemd unit, not only the recording).
pub(crate) fn event(rec: &mut Option<Recorder>, kind: &str, detail: String) {
    tracing::warn!(target: "vservo::supervisor", event = kind, detail = %detail, "supervisor event");
    record_event(rec, kind, detail);
}

/// Records a supervisor event only.
fn record_event(rec: &mut Option<Recorder>, kind: &str, detail: String) {
    if let Some(r) = rec.as_mut() {
        r.push(Record::Event {
            t_ns: monotonic_ns(),
            kind: kind.into(),
            detail,
        });
    }
}

/// Hellos still queued when the run ended carry the stages' final counts
/// (deadline misses, CPU time).
pub fn take_late_hellos(
    ports: &Ports,
    stages: &mut [Stage],
    rec: &mut Option<Recorder>,
) -> Result<()> {
    while let Some(h) = ports.hello_in.take()? {
        if let Some(s) = stages.iter_mut().find(|s| s.role == h.role) {
            s.last_hello = Some(h);
        }
        if let Some(r) = rec.as_mut() {
            r.push(Record::Hello(h));
        }
    }
    // An external stage that left after its exit hello left cleanly: the
    // hello may only be read now, after its process was seen gone.
    for s in stages.iter_mut().filter(|s| s.external()) {
        if s.exit == Some(1) && s.last_hello.is_some_and(|h| h.state == HELLO_EXIT) {
            s.exit = Some(0);
        }
    }
    // Frames still queued for the recording are kept too.
    if let (Some(frames), Some(r)) = (&ports.frame_in, rec.as_mut()) {
        while let Some(f) = frames.receive_frame()? {
            r.push_frame(f.frame());
        }
    }
    Ok(())
}

/// Every stage process exited with 0.
pub fn all_clean(stages: &[Stage]) -> bool {
    stages.iter().all(|s| s.exit == Some(0))
}

//! The per-step supervision both runners share: a completed step (state,
//! truth, features, torque of step k) goes to the error metrics, the
//! trajectory digest, the online monitor and the optional series, in that
//! order, and the monitor's verdict comes back. `vservo sim` calls it inline;
//! the supervisor calls it as it gathers each step from the stages.

use vservo_model::{Law, Scenario};
use vservo_safety::{Certificate, Monitor, Verdict};
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque};

use crate::metrics::Metrics;
use crate::trace::{Digest, Trace};

/// Everything a run learns from its completed steps.
pub struct Observer {
    /// Errors and counts so far.
    pub metrics: Metrics,
    /// Digest so far.
    pub digest: Digest,
    /// Series, when kept.
    pub trace: Option<Trace>,
    /// The certificate and its online monitor, when monitored.
    pub monitor: Option<(Certificate, Monitor)>,
    dt: f64,
}

impl Observer {
    /// An observer for a run of `law` on the scenario; `keep_trace` keeps the
    /// per-step series, `monitor` computes the certificate and watches it.
    pub fn new(sc: &Scenario, law: Law, keep_trace: bool, monitor: bool) -> Self {
        let feature_set = sc.feature_set();
        let metrics = if sc.is_serial() {
            let m = Metrics::serial(&sc.desired_view().0, 1.0, sc.dt())
                .with_limits(sc.serial_limits(), sc.serial_n());
            match sc.serial_arm().filter(|a| a.n() > 6) {
                Some(arm) => m.with_self_motion(crate::metrics::SelfMotion::new(
                    arm,
                    sc.eye_camera().hand_eye,
                )),
                None => m,
            }
        } else {
            Metrics::new(
                vservo_controller::desired_features(sc),
                feature_set.len(),
                1.0,
                sc.dt(),
            )
        };
        Self {
            metrics,
            digest: Digest::default(),
            trace: keep_trace.then(|| Trace::with_capacity(sc.steps() as usize + 1)),
            monitor: monitor.then(|| {
                let cert = vservo_safety::certify(sc);
                let m = Monitor::new(sc, &cert, law);
                (cert, m)
            }),
            dt: sc.dt(),
        }
    }

    /// Watches a controller that runs a law of its own: no guarantee, the
    /// raw feature error (before the first step).
    pub fn watch_external_law(&mut self) {
        if let Some((_, m)) = self.monitor.as_mut() {
            m.watch_external_law();
        }
    }

    /// Takes step k; the monitor's verdict, when monitored.
    pub fn observe(
        &mut self,
        state: &PlantState,
        truth: &GroundTruth,
        features: &Features,
        torque: &Torque,
    ) -> Option<Verdict> {
        let t = state.step as f64 * self.dt;
        self.metrics.rejected_torques = state.rejected_torques;
        self.metrics.record(t, truth, features, torque);
        self.metrics.record_joints(&state.q, &torque.tau);
        self.metrics.record_self_motion(&state.q, &state.qd);
        self.digest.add(state, torque);
        let verdict = self
            .monitor
            .as_mut()
            .map(|(_, m)| m.step(t, state, truth, features));
        if let Some(tr) = self.trace.as_mut() {
            tr.push(t, state, truth, features, torque, &self.metrics);
            match &verdict {
                Some(v) => {
                    tr.set_psi(v.status.psi, v.status.r1, v.status.r2);
                    tr.set_state(v.status.state);
                }
                None => tr.set_psi(f64::NAN, f64::NAN, f64::NAN),
            }
        }
        verdict
    }

    /// The monitor, when monitored.
    pub fn monitor(&mut self) -> Option<&mut Monitor> {
        self.monitor.as_mut().map(|(_, m)| m)
    }
}

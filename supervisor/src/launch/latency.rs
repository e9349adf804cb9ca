//! The run's latency histograms: the loop (plant publishes step k → Torque k
//! in), every hop, and in realtime the plant's tick lateness and overruns.

use hdrhistogram::Histogram;
use vservo_runtime::report::{HopsReport, Percentiles};
use vservo_shm_types::{Features, PlantState, Torque};

fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid bounds")
}

/// Percentiles in µs.
pub fn percentiles_us(h: &Histogram<u64>) -> Percentiles {
    if h.is_empty() {
        return Percentiles::default();
    }
    let us = |v: u64| Some(v as f64 / 1e3);
    Percentiles {
        p50: us(h.value_at_quantile(0.5)),
        p99: us(h.value_at_quantile(0.99)),
        p999: us(h.value_at_quantile(0.999)),
        max: us(h.max()),
        count: h.len(),
    }
}

fn rec(h: &mut Histogram<u64>, from: u64, to: u64) {
    if from != 0 && to >= from {
        let _ = h.record((to - from).max(1));
    }
}

/// Per-hop latency histograms (ns) and the plant's overruns.
pub struct Latency {
    loop_: Histogram<u64>,
    /// Plant publish → controller publish, for every torque, late ones too
    /// (`loop_` only sees the torques the plant took in time).
    torque_out: Histogram<u64>,
    camera: Histogram<u64>,
    vision: Histogram<u64>,
    features: Histogram<u64>,
    controller: Histogram<u64>,
    torque: Histogram<u64>,
    lateness: Histogram<u64>,
    period_ns: u64,
    /// Times the plant woke a period or more late.
    pub overruns: u64,
    /// Ticks it slept through.
    pub skipped_ticks: u64,
    prev_state: Option<PlantState>,
    prev_torque: Option<Torque>,
}

impl Latency {
    /// Empty histograms for a loop of period `period_ns`.
    pub fn new(period_ns: u64) -> Self {
        Self {
            loop_: hist(),
            torque_out: hist(),
            camera: hist(),
            vision: hist(),
            features: hist(),
            controller: hist(),
            torque: hist(),
            lateness: hist(),
            period_ns,
            overruns: 0,
            skipped_ticks: 0,
            prev_state: None,
            prev_torque: None,
        }
    }

    /// Takes step k's samples; `torque` is `None` when it never came, and
    /// `last_step` is the run's last step (whose torque is never applied).
    pub fn record(
        &mut self,
        state: &PlantState,
        features: &Features,
        torque: &Torque,
        got_torque: Option<Torque>,
        last_step: u64,
    ) {
        if let Some(p) = self.prev_state
            && state.torque_rx_ns != 0
        {
            rec(&mut self.loop_, p.t_pub_ns, state.torque_rx_ns);
            if let Some(pt) = self.prev_torque.filter(|pt| pt.step == p.step) {
                rec(&mut self.torque, pt.t_ctrl_ns, state.torque_rx_ns);
            }
        }
        if state.step < last_step {
            rec(&mut self.torque_out, state.t_pub_ns, torque.t_ctrl_ns);
        }
        rec(&mut self.camera, state.t_pub_ns, features.t_frame_rx_ns);
        rec(
            &mut self.vision,
            features.t_frame_rx_ns,
            features.t_vision_ns,
        );
        rec(
            &mut self.features,
            features.t_vision_ns,
            torque.t_features_rx_ns,
        );
        rec(
            &mut self.controller,
            torque.t_features_rx_ns,
            torque.t_ctrl_ns,
        );
        if state.tick_ns != 0 {
            rec(&mut self.lateness, state.tick_ns, state.t_pub_ns);
            // The plant woke a period or more late: the machine stalled it,
            // and it moved its schedule on by the ticks it slept through.
            let late = state.t_pub_ns.saturating_sub(state.tick_ns);
            if late >= self.period_ns {
                self.overruns += 1;
                self.skipped_ticks += late / self.period_ns;
            }
        }
        self.prev_state = Some(*state);
        self.prev_torque = got_torque;
    }

    /// The loop latency.
    pub fn loop_us(&self) -> Percentiles {
        percentiles_us(&self.loop_)
    }

    /// Plant publish → controller publish, every torque.
    pub fn torque_out_us(&self) -> Percentiles {
        percentiles_us(&self.torque_out)
    }

    /// Tick lateness (realtime).
    pub fn lateness_us(&self) -> Percentiles {
        percentiles_us(&self.lateness)
    }

    /// Every hop.
    pub fn hops_us(&self) -> HopsReport {
        HopsReport {
            camera: percentiles_us(&self.camera),
            vision: percentiles_us(&self.vision),
            features: percentiles_us(&self.features),
            controller: percentiles_us(&self.controller),
            torque: percentiles_us(&self.torque),
        }
    }
}

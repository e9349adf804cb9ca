//! The supervisor's hang verdict as a pure step: from the newest step seen on
//! each stage's output (PlantState, Features, Torque), which stage stopped
//! answering. A hung stage (stopped, deadlocked) shows as an output that
//! stops advancing while its input moves on (realtime), or as the whole loop
//! stopping (lockstep): then the culprit is the first stage whose output lags
//! its input.

use std::time::{Duration, Instant};

/// The three stages, in the order of the data path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Publishes PlantState (and frames).
    Plant = 0,
    /// Publishes Features.
    Vision = 1,
    /// Publishes Torque.
    Controller = 2,
}

impl Stage {
    /// Report name.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Plant => "plant",
            Stage::Vision => "vision",
            Stage::Controller => "controller",
        }
    }
}

/// A stage found hung.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Hung {
    /// Which.
    pub stage: Stage,
    /// How long its own output has not advanced.
    pub silent_for: Duration,
}

/// Tracks when each stage's output last advanced.
#[derive(Debug, Clone)]
pub struct Liveness {
    newest: [(Option<u64>, Instant); 3],
    limits: [Duration; 3],
}

impl Liveness {
    /// A tracker with a stall limit per stage (plant, vision, controller),
    /// starting at `now`. The plant's is its own: a host that stalls the
    /// plant for tens of ms is survivable (it moves its schedule on), a
    /// vision or controller that stops answering for a few periods is not.
    pub fn new(limits: [Duration; 3], now: Instant) -> Self {
        Self {
            newest: [(None, now); 3],
            limits,
        }
    }

    /// Restarts every clock (a stage was restarted).
    pub fn reset(&mut self, now: Instant) {
        for n in self.newest.iter_mut() {
            n.1 = now;
        }
    }

    /// Takes the newest step seen so far on each output and says whether a
    /// stage is hung. `plant_done`: the plant finished the run and left.
    pub fn observe(
        &mut self,
        seen: [Option<u64>; 3],
        now: Instant,
        plant_done: bool,
    ) -> Option<Hung> {
        for (n, s) in self.newest.iter_mut().zip(seen) {
            if s.is_some() && s != n.0 {
                *n = (s, now);
            }
        }
        let n = &self.newest;
        if n[0].0.is_none() || plant_done {
            return None;
        }
        let silent = |i: usize| now.duration_since(n[i].1);
        let stale = |i: usize| silent(i) >= self.limits[i];
        let lags = |i: usize| n[i].0.unwrap_or(0) < n[i - 1].0.unwrap_or(0);
        // The whole loop stopped: the first stage whose output lags its
        // input is the culprit; none lags: the plant, after its own limit.
        let all_silent = (0..3).all(|i| silent(i) >= self.limits[1].min(self.limits[2]));
        let stage = if all_silent && lags(1) && stale(1) {
            Stage::Vision
        } else if all_silent && !lags(1) && lags(2) && stale(2) {
            Stage::Controller
        } else if all_silent && !lags(1) && !lags(2) && stale(0) {
            Stage::Plant
        } else if all_silent {
            return None;
        } else if stale(1) && lags(1) {
            Stage::Vision
        } else if stale(2) && lags(2) {
            Stage::Controller
        } else {
            return None;
        };
        Some(Hung {
            stage,
            silent_for: now.duration_since(n[stage as usize].1),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn a_silent_vision_is_named_with_its_own_silence_while_the_plant_goes_on() {
        let t0 = Instant::now();
        let mut l = Liveness::new([20 * MS; 3], t0);
        assert_eq!(l.observe([Some(0), Some(0), Some(0)], t0, false), None);
        // Vision stops at step 0; the plant keeps publishing every ms.
        for k in 1..20 {
            assert_eq!(
                l.observe([Some(k), Some(0), Some(0)], t0 + k as u32 * MS, false),
                None
            );
        }
        let h = l
            .observe([Some(25), Some(0), Some(0)], t0 + 25 * MS, false)
            .expect("vision is hung");
        assert_eq!(h.stage, Stage::Vision);
        assert_eq!(
            h.silent_for,
            25 * MS,
            "measured from vision's own last advance"
        );
    }

    #[test]
    fn a_whole_loop_that_stops_blames_the_first_lagging_stage() {
        let t0 = Instant::now();
        let mut l = Liveness::new([20 * MS; 3], t0);
        l.observe([Some(5), Some(5), Some(4)], t0, false);
        let h = l
            .observe([Some(5), Some(5), Some(4)], t0 + 30 * MS, false)
            .unwrap();
        assert_eq!(h.stage, Stage::Controller);
        let mut l = Liveness::new([20 * MS; 3], t0);
        l.observe([Some(5), Some(5), Some(5)], t0, false);
        let h = l
            .observe([Some(5), Some(5), Some(5)], t0 + 30 * MS, false)
            .unwrap();
        assert_eq!(h.stage, Stage::Plant);
        assert_eq!(
            l.observe([Some(5), Some(5), Some(5)], t0 + 30 * MS, true),
            None
        );
    }
}

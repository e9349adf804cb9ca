//! Samples of each step gathered as they arrive from the stages, until the
//! step is complete (state, truth, features and torque of step k) or, in
//! realtime, closed without its torque once the plant is far past it.

use std::collections::BTreeMap;

use anyhow::Result;
use vservo_ipc::Inbox;
use vservo_shm_types::{Features, GroundTruth, PlantState, Torque};

use crate::record::{Record, Recorder};

/// Steps the ring holds; a step still open this far behind the plant is
/// closed.
const RING: usize = 8192;
/// How far the plant must be past an open step before it is closed.
const CLOSE_AFTER: u64 = 256;

/// A sample that belongs to one step.
pub trait Stepped: Copy {
    /// Its step number k.
    fn step(&self) -> u64;
    /// Where it goes in a [`Slot`].
    fn put(self, slot: &mut Slot);
    /// Its recording.
    fn record(self) -> Record;
    /// Anything the gatherer keeps of it beyond its step's slot.
    fn note(&self, _g: &mut Gatherer) {}
}

macro_rules! stepped {
    ($t:ty, $field:ident, $variant:ident) => {
        impl Stepped for $t {
            fn step(&self) -> u64 {
                self.step
            }
            fn put(self, slot: &mut Slot) {
                slot.$field = Some(self);
            }
            fn record(self) -> Record {
                Record::$variant(self)
            }
        }
    };
}

impl Stepped for PlantState {
    fn step(&self) -> u64 {
        self.step
    }
    fn put(self, slot: &mut Slot) {
        slot.state = Some(self);
    }
    fn record(self) -> Record {
        Record::State(self)
    }
    fn note(&self, g: &mut Gatherer) {
        if g.newest_state.is_none_or(|s| s.step <= self.step) {
            g.newest_state = Some(*self);
        }
        if self.hold == vservo_shm_types::HOLD_SUPERVISOR_SILENT && g.plant_held.is_none() {
            g.plant_held = Some(self.step);
        }
    }
}
stepped!(GroundTruth, truth, Truth);
stepped!(Features, features, Features);
stepped!(Torque, torque, Torque);

/// Samples of one step, gathered as they arrive.
#[derive(Clone, Copy, Default)]
pub struct Slot {
    step: u64,
    /// PlantState k.
    pub state: Option<PlantState>,
    /// GroundTruth k.
    pub truth: Option<GroundTruth>,
    /// Features k.
    pub features: Option<Features>,
    /// Torque k.
    pub torque: Option<Torque>,
}

/// The open steps, and what the supervisor has read.
pub struct Gatherer {
    ring: Vec<Slot>,
    /// The next step to close.
    pub next: u64,
    /// Samples read per service.
    pub counts: BTreeMap<String, u64>,
    /// The newest PlantState seen: where a restarted plant goes on from.
    pub newest_state: Option<PlantState>,
    /// The first step at which the plant said it held the arm itself
    /// (`PlantState::hold` = `HOLD_SUPERVISOR_SILENT`), until taken.
    pub plant_held: Option<u64>,
    /// Samples from processes other than the admitted stage, per service.
    pub foreign: BTreeMap<String, u64>,
}

impl Gatherer {
    /// Nothing gathered yet.
    pub fn new() -> Self {
        Self {
            ring: vec![Slot::default(); RING],
            next: 0,
            counts: BTreeMap::new(),
            newest_state: None,
            plant_held: None,
            foreign: BTreeMap::new(),
        }
    }

    /// Takes every queued sample of `inbox` into its step's slot and the
    /// recording; returns the newest step seen, if any.
    pub fn take<T: Stepped + std::fmt::Debug + vservo_ipc::ZeroCopySend + bytemuck::Pod>(
        &mut self,
        inbox: &Inbox<T>,
        key: &str,
        sender: u32,
        recorder: &mut Option<Recorder>,
    ) -> Result<Option<u64>> {
        let mut newest = None;
        let mut n = 0u64;
        while let Some((v, from)) = inbox.take_from()? {
            // Only the admitted stage's samples count (0: any, while a
            // stage's pid is not known).
            if let Some(p) = from
                && sender != 0
                && p != sender
            {
                *self.foreign.entry(key.to_string()).or_insert(0) += 1;
                continue;
            }
            n += 1;
            v.note(self);
            newest = Some(newest.map_or(v.step(), |s: u64| s.max(v.step())));
            if v.step() >= self.next {
                let slot = &mut self.ring[(v.step() % RING as u64) as usize];
                if slot.step != v.step() {
                    *slot = Slot {
                        step: v.step(),
                        ..Slot::default()
                    };
                }
                v.put(slot);
            }
            if let Some(r) = recorder.as_mut() {
                r.push(v.record());
            }
        }
        if n > 0 {
            self.count(key, n);
        }
        Ok(newest)
    }

    /// Adds `n` to the count of `key`.
    pub fn count(&mut self, key: &str, n: u64) {
        match self.counts.get_mut(key) {
            Some(c) => *c += n,
            None => {
                self.counts.insert(key.to_string(), n);
            }
        }
    }

    /// The next step if it can be closed: complete, or (once the plant is
    /// far past it or done) with its state and truth but no torque.
    pub fn closable(&self, plant_done: bool) -> Option<Slot> {
        let next = self.next;
        let slot = self.ring[(next % RING as u64) as usize];
        let complete = slot.step == next
            && slot.state.is_some()
            && slot.truth.is_some()
            && slot.features.is_some()
            && slot.torque.is_some();
        let ahead = self.ring[((next + CLOSE_AFTER) % RING as u64) as usize];
        let stale = plant_done || (ahead.step == next + CLOSE_AFTER && ahead.state.is_some());
        let open_but_sensed = slot.step == next && slot.state.is_some() && slot.truth.is_some();
        (complete || (stale && open_but_sensed)).then_some(slot)
    }
}

impl Default for Gatherer {
    fn default() -> Self {
        Self::new()
    }
}

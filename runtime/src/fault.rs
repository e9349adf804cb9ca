//! Faults injected at the loop's hop boundaries, in one place: the typed
//! [`Fault`] list is parsed once from the scenario's `[faults]` (and the
//! command-line flags folded into it), and both `vservo sim` and the stage
//! processes apply it through [`CameraHop`] (the plant → vision boundary)
//! and [`OutputFaults`] (a stage's output), so one process and four inject
//! the same faults at the same steps.

use std::time::Duration;

use vservo_model::scenario::{FaultConfig, Hop};
use vservo_plant::{Plant, SplitMix64};
use vservo_shm_types::{Features, FrameBuf, FrameMut, PlantState, Torque};

/// One injected fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// Each frame is lost at the camera → vision boundary with this
    /// probability (seeded).
    DropFrames {
        /// Per-frame probability.
        probability: f64,
    },
    /// Bursts of `burst` consecutive lost frames, one every `every` frames.
    DropBursts {
        /// Frames per burst.
        burst: u64,
        /// Period of the bursts (frames).
        every: u64,
    },
    /// Added latency before a stage publishes (four processes only).
    Delay {
        /// The hop it delays.
        hop: Hop,
        /// How long.
        duration: Duration,
    },
    /// NaN written into the sample of one step at a hop.
    Nan {
        /// The hop.
        hop: Hop,
        /// The step.
        step: u64,
    },
    /// From `from` on, the camera repeats its last capture for `steps`
    /// steps, pixels and capture step unchanged (a stuck driver).
    FreezeCamera {
        /// First repeated step.
        from: u64,
        /// How many steps it repeats.
        steps: u64,
    },
}

/// The run's faults, parsed once.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultPlan {
    /// Every fault of the run.
    pub faults: Vec<Fault>,
    /// Seed of the random drops.
    pub seed: u64,
}

impl FaultPlan {
    /// The plan of a validated `[faults]` table.
    pub fn from_config(f: &FaultConfig) -> Self {
        let mut faults = Vec::new();
        if f.drop_frames > 0.0 {
            faults.push(Fault::DropFrames {
                probability: f.drop_frames,
            });
        }
        if f.drop_burst > 0 {
            faults.push(Fault::DropBursts {
                burst: f.drop_burst,
                every: f.drop_every.max(1),
            });
        }
        if f.delay_us > 0 {
            faults.push(Fault::Delay {
                hop: f.delay_hop,
                duration: Duration::from_micros(f.delay_us),
            });
        }
        if let Some((hop, step)) = f.nan_injection() {
            faults.push(Fault::Nan { hop, step });
        }
        if let Some((steps, from)) = f.camera_freeze() {
            faults.push(Fault::FreezeCamera { from, steps });
        }
        Self {
            faults,
            seed: f.seed,
        }
    }

    /// The camera boundary's faults, with their own state.
    pub fn camera(&self) -> CameraHop {
        let mut hop = CameraHop {
            probability: 0.0,
            burst: 0,
            every: 1,
            rng: SplitMix64(self.seed ^ 0x005E_ED0F_D50F),
            freeze: None,
            held: None,
            delay: Duration::ZERO,
        };
        for f in &self.faults {
            match *f {
                Fault::DropFrames { probability } => hop.probability = probability,
                Fault::DropBursts { burst, every } => (hop.burst, hop.every) = (burst, every),
                Fault::FreezeCamera { from, steps } if steps > 0 => {
                    hop.freeze = Some((from, steps));
                    // The copy of the capture to repeat: allocated here, at
                    // start, never in the loop.
                    hop.held = Some(FrameBuf::default());
                }
                Fault::Delay {
                    hop: Hop::Camera,
                    duration,
                } => hop.delay = duration,
                _ => {}
            }
        }
        hop
    }

    /// The faults at the output of the stage that publishes `hop`.
    pub fn output(&self, hop: Hop) -> OutputFaults {
        let mut out = OutputFaults::default();
        for f in &self.faults {
            match *f {
                Fault::Delay { hop: h, duration } if h == hop => out.delay = duration,
                Fault::Nan { hop: h, step } if h == hop => out.nan_at = Some(step),
                _ => {}
            }
        }
        out
    }
}

/// What happens to a frame at the camera → vision boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fate {
    /// Rendered from the current state.
    Fresh,
    /// Lost: vision gets no pixels.
    Dropped,
    /// An earlier capture repeated.
    Frozen,
}

/// The faults of the camera → vision boundary and their state: the seeded
/// drop pattern and the held capture of a camera freeze.
pub struct CameraHop {
    probability: f64,
    burst: u64,
    every: u64,
    rng: SplitMix64,
    freeze: Option<(u64, u64)>,
    /// The capture a freeze repeats.
    held: Option<FrameBuf>,
    delay: Duration,
}

impl CameraHop {
    /// The fate of frame `k`. Frames must be asked for in order: the drop
    /// draw happens every frame, so the pattern does not depend on p.
    pub fn fate(&mut self, k: u64) -> Fate {
        let r = self.rng.uniform();
        if self
            .freeze
            .is_some_and(|(from, n)| from > 0 && k >= from && k < from + n)
        {
            return Fate::Frozen;
        }
        let burst = self.burst > 0 && k >= self.every && k % self.every < self.burst;
        if burst || r < self.probability {
            Fate::Dropped
        } else {
            Fate::Fresh
        }
    }

    /// Moves the drop pattern on to frame `k`, as if frames 0..k had been
    /// asked for (a plant resumed at step k).
    pub fn skip_to(&mut self, k: u64) {
        for _ in 0..k {
            self.rng.uniform();
        }
    }

    /// Makes room for a held capture of `pixels` pixels now, so a freeze
    /// does not allocate in the loop.
    pub fn reserve(&mut self, pixels: usize) {
        if let Some(h) = self.held.as_mut() {
            h.pixels.reserve(pixels);
        }
    }

    /// Produces the frame of the plant's current step into a prepared
    /// `frame`: rendered, marked dropped, or the held capture repeated.
    pub fn produce(&mut self, plant: &mut Plant, mut frame: FrameMut<'_>, t_pub_ns: u64) -> Fate {
        let k = plant.step();
        let fate = self.fate(k);
        match fate {
            Fate::Fresh => {
                plant.draw_frame(t_pub_ns, frame.reborrow());
                if let (Some((from, _)), Some(held)) = (self.freeze, self.held.as_mut())
                    && k + 1 == from
                {
                    held.copy_from(frame.as_frame());
                }
            }
            Fate::Dropped => plant.drop_frame(t_pub_ns, frame),
            Fate::Frozen => match self.held.as_ref() {
                Some(held) => plant.repeat_frame(t_pub_ns, frame, held.frame()),
                None => plant.draw_frame(t_pub_ns, frame),
            },
        }
        fate
    }

    /// The added latency of the camera hop (four processes only).
    pub fn delay(&self) {
        if !self.delay.is_zero() {
            std::thread::sleep(self.delay);
        }
    }
}

/// A sample a NaN can be written into (the fault `Nan`).
pub trait Poison {
    /// Writes NaN into its first value.
    fn poison(&mut self);
}

impl Poison for PlantState {
    fn poison(&mut self) {
        self.q[0] = f64::NAN;
    }
}

impl Poison for Features {
    fn poison(&mut self) {
        self.points[0] = f64::NAN;
    }
}

impl Poison for Torque {
    fn poison(&mut self) {
        self.tau[0] = f64::NAN;
    }
}

/// The faults at one stage's output: an added latency and one NaN sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OutputFaults {
    /// Sleep this long before publishing (four processes only).
    pub delay: Duration,
    /// Write NaN into the sample of this step.
    pub nan_at: Option<u64>,
}

impl OutputFaults {
    /// Writes the NaN into `sample` when `step` is the poisoned one.
    pub fn inject<T: Poison>(&self, step: u64, sample: &mut T) {
        if self.nan_at == Some(step) {
            sample.poison();
        }
    }

    /// The added latency, before publishing.
    pub fn delay(&self) {
        if !self.delay.is_zero() {
            std::thread::sleep(self.delay);
        }
    }
}

//! The vision stage: finds the target's dots in the camera frame and
//! publishes their sub-pixel image coordinates, the depth estimate and a
//! validity flag, as image coordinates about the principal point
//! (x = u − c_u, y = v − c_v) on every arm. Two dots for the planar arm,
//! with depth from their distance; N for a serial arm, no depth: its
//! controller takes depth from `controller.depth`.
//!
//! [`Vision`] is a plain struct with no IPC; the `vision` process wraps it
//! (`vservo-runtime`'s `stage::vision`).

#![forbid(unsafe_code)]

mod extract;
mod ideal;

pub use extract::{Dot, ExtractParams, Extraction, Extractor, MAX_DOTS};
pub use ideal::{IdealVision, ideal_of};

use vservo_model::Scenario;
use vservo_shm_types::{Features, Frame};

/// The vision core.
pub struct Vision {
    extractor: Extractor,
    /// Step and capture of the newest frame extracted: a later step that
    /// shows no later capture is a repeat.
    last: Option<(u64, u64)>,
    /// What that frame gave, for the same step published again.
    last_out: Features,
    principal: (f64, f64),
    /// What the dots stand for.
    target: Target,
}

/// What a scenario's dots stand for, which says how they become features.
#[derive(Debug, Clone, Copy)]
enum Target {
    /// The paper's segment: two dots, the depth from their distance
    /// (αλ times the segment's length over it).
    Segment {
        alpha_lambda: f64,
        segment_length: f64,
    },
    /// A serial arm's N labelled points, in order, no depth (its controller
    /// takes depth from `controller.depth`).
    Points,
}

impl Vision {
    /// A vision core for the scenario's camera and target.
    pub fn new(sc: &Scenario) -> Self {
        let cam = sc.camera();
        let p = ExtractParams {
            threshold: sc.vision.threshold,
            window: sc.vision.track_window,
            radius: sc.camera.dot_radius,
        };
        let (extractor, target) = if sc.is_serial() {
            (
                Extractor::with_reference(p, &sc.start_view()),
                Target::Points,
            )
        } else {
            let target = Target::Segment {
                alpha_lambda: cam.alpha_lambda(),
                segment_length: sc.target.segment_length,
            };
            (Extractor::new(p), target)
        };
        Self {
            extractor,
            target,
            last: None,
            last_out: Features::default(),
            principal: cam.principal_point(),
        }
    }

    /// Extracts the features of one frame into `out`. A dropped frame, or a
    /// new step that repeats a capture already seen (a stuck camera), gives
    /// invalid features: a stale image is not a new measurement. The same
    /// step published again (a resync, a restarted plant) gives the same
    /// features as the first time, bit for bit.
    pub fn step(&mut self, frame: Frame<'_>, t_vision_ns: u64, out: &mut Features) {
        let (pixels, frame) = (frame.pixels, frame.header);
        *out = Features {
            step: frame.step,
            t_pub_ns: frame.t_pub_ns,
            t_vision_ns,
            count: self.extractor.count() as u32,
            ..Features::default()
        };
        if frame.dropped != 0 {
            return;
        }
        if self
            .last
            .is_some_and(|(k, c)| frame.step > k && frame.capture_step <= c)
        {
            return;
        }
        if self.last == Some((frame.step, frame.capture_step)) {
            out.points = self.last_out.points;
            out.depth = self.last_out.depth;
            out.valid = self.last_out.valid;
            out.blobs = self.last_out.blobs;
            return;
        }
        self.last = Some((frame.step, frame.capture_step));
        let (w, h) = (frame.width as usize, frame.height as usize);
        // A header that claims more pixels than the frame holds (a foreign
        // camera stage's bug) is no measurement.
        let Some(px) = pixels.get(..w * h) else {
            return;
        };
        let ex = self.extractor.extract(px, w, h);
        out.blobs = ex.blobs;
        let (cu, cv) = self.principal;
        match self.target {
            Target::Points => {
                let dots = &ex.all[..ex.found];
                for (i, d) in dots.iter().enumerate() {
                    out.points[2 * i] = d.u - cu;
                    out.points[2 * i + 1] = d.v - cv;
                }
                out.valid =
                    (ex.found == self.extractor.count() && dots.iter().all(|d| d.inside)) as u32;
            }
            Target::Segment {
                alpha_lambda,
                segment_length,
            } => {
                if let Some([a, b]) = ex.dots {
                    out.points =
                        vservo_shm_types::padded(&[a.u - cu, a.v - cv, b.u - cu, b.v - cv]);
                    let len = (a.u - b.u).hypot(a.v - b.v);
                    out.depth = alpha_lambda * segment_length / len;
                    out.valid = (a.inside && b.inside && out.depth.is_finite()) as u32;
                }
            }
        }
        self.last_out = *out;
    }
}

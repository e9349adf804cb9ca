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

pub use extract::{Dot, ExtractParams, Extraction, Extractor, MAX_DOTS};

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
    alpha_lambda: f64,
    segment_length: f64,
    /// A serial arm's N points (no depth).
    serial: bool,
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
        let serial = sc.is_serial();
        Self {
            extractor: if serial {
                Extractor::with_reference(p, &sc.start_view())
            } else {
                Extractor::new(p)
            },
            serial,
            last: None,
            last_out: Features::default(),
            principal: cam.principal_point(),
            alpha_lambda: cam.alpha_lambda(),
            segment_length: sc.target.segment_length,
        }
    }

    /// `ideal` vision, for analysis: the exact features from geometry (the
    /// true SLAVE pose and target points), bypassing the pixels.
    pub fn ideal(
        model: &vservo_model::ImageModel,
        state: &vservo_shm_types::PlantState,
        truth: &vservo_shm_types::GroundTruth,
        out: &mut Features,
    ) {
        let q = nalgebra::Vector2::from(vservo_shm_types::head::<2, 7>(&state.q));
        let pi = vservo_model::TargetPoints::from(vservo_shm_types::head::<4, 24>(&truth.pi));
        *out = Features {
            step: state.step,
            t_pub_ns: state.t_pub_ns,
            points: vservo_shm_types::padded(model.points(&q, &pi).as_slice()),
            depth: model.camera.plane_distance,
            valid: 1,
            blobs: 2,
            count: 2,
            ..Features::default()
        };
    }

    /// `ideal` vision of a serial arm: each point's exact features (x, y) from
    /// the true joints and point positions, valid when every point is seen.
    pub fn ideal_serial(
        camera: &vservo_model::eye_in_hand::PinholeCamera,
        arm: &vservo_model::serial::SerialArm,
        state: &vservo_shm_types::PlantState,
        truth: &vservo_shm_types::GroundTruth,
        out: &mut Features,
    ) {
        let n = state.n();
        let mut q = vservo_model::serial::JointVector::zeros();
        q.as_mut_slice()[..n].copy_from_slice(&state.q[..n]);
        let np = (truth.points as usize).min(vservo_shm_types::MAX_POINTS);
        let mut pts = [nalgebra::Vector3::zeros(); vservo_shm_types::MAX_POINTS];
        for (i, p) in pts.iter_mut().enumerate().take(np) {
            *p = nalgebra::Vector3::new(truth.pi[3 * i], truth.pi[3 * i + 1], truth.pi[3 * i + 2]);
        }
        let v = camera.view(arm, &q, &pts[..np]);
        *out = Features {
            step: state.step,
            t_pub_ns: state.t_pub_ns,
            points: vservo_shm_types::padded(&v.features.as_slice()[..2 * np]),
            depth: v.depth[..np].iter().sum::<f64>() / np.max(1) as f64,
            valid: v.visible[..np].iter().all(|s| *s) as u32,
            blobs: np as u32,
            count: np as u32,
            ..Features::default()
        };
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
        if self.serial {
            let dots = &ex.all[..ex.found];
            let (cu, cv) = self.principal;
            for (i, d) in dots.iter().enumerate() {
                out.points[2 * i] = d.u - cu;
                out.points[2 * i + 1] = d.v - cv;
            }
            out.valid =
                (ex.found == self.extractor.count() && dots.iter().all(|d| d.inside)) as u32;
        } else if let Some([a, b]) = ex.dots {
            let (cu, cv) = self.principal;
            out.points = vservo_shm_types::padded(&[a.u - cu, a.v - cv, b.u - cu, b.v - cv]);
            let len = (a.u - b.u).hypot(a.v - b.v);
            out.depth = self.alpha_lambda * self.segment_length / len;
            out.valid = (a.inside && b.inside && out.depth.is_finite()) as u32;
        }
        self.last_out = *out;
    }
}

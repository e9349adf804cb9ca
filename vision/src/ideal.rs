//! `ideal` vision, for analysis: the exact features from geometry (the
//! true SLAVE pose and target points), bypassing the pixels. One
//! implementation per arm, chosen once by [`ideal_of`].

use vservo_model::eye_in_hand::PinholeCamera;
use vservo_model::scenario::VisionMode;
use vservo_model::serial::{JointVector, SerialArm};
use vservo_model::{ImageModel, Scenario, TargetPoints};
use vservo_shm_types::{Features, GroundTruth, MAX_POINTS, PlantState, head, padded};

/// Features from the true state instead of the pixels.
pub trait IdealVision: Send {
    /// The exact features of `state` and `truth`, into `out`.
    fn measure(&self, state: &PlantState, truth: &GroundTruth, out: &mut Features);
}

/// The scenario's ideal vision when it asks for it (`vision.mode =
/// "ideal"`), else None.
pub fn ideal_of(sc: &Scenario) -> Option<Box<dyn IdealVision>> {
    if sc.vision.mode != VisionMode::Ideal {
        return None;
    }
    Some(match sc.serial_arm() {
        Some(arm) => Box::new(SerialIdeal {
            camera: sc.eye_camera(),
            arm,
        }),
        None => Box::new(PlanarIdeal(ImageModel {
            arm: sc.arm(),
            camera: sc.camera(),
        })),
    })
}

/// The two-link arm's: both points under the MASTER's segment, depth h.
struct PlanarIdeal(ImageModel);

impl IdealVision for PlanarIdeal {
    fn measure(&self, state: &PlantState, truth: &GroundTruth, out: &mut Features) {
        let model = &self.0;
        let q = nalgebra::Vector2::from(head::<2, 7>(&state.q));
        let pi = TargetPoints::from(head::<4, 24>(&truth.pi));
        *out = Features {
            step: state.step,
            t_pub_ns: state.t_pub_ns,
            points: padded(model.points(&q, &pi).as_slice()),
            depth: model.camera.plane_distance,
            valid: 1,
            blobs: 2,
            count: 2,
            ..Features::default()
        };
    }
}

/// A serial arm's: each point's exact features (x, y) from the true joints
/// and point positions, valid when every point is seen.
struct SerialIdeal {
    camera: PinholeCamera,
    arm: SerialArm,
}

impl IdealVision for SerialIdeal {
    fn measure(&self, state: &PlantState, truth: &GroundTruth, out: &mut Features) {
        let n = state.n();
        let mut q = JointVector::zeros();
        q.as_mut_slice()[..n].copy_from_slice(&state.q[..n]);
        let np = (truth.points as usize).min(MAX_POINTS);
        let mut pts = [nalgebra::Vector3::zeros(); MAX_POINTS];
        for (i, p) in pts.iter_mut().enumerate().take(np) {
            *p = nalgebra::Vector3::new(truth.pi[3 * i], truth.pi[3 * i + 1], truth.pi[3 * i + 2]);
        }
        let v = self.camera.view(&self.arm, &q, &pts[..np]);
        *out = Features {
            step: state.step,
            t_pub_ns: state.t_pub_ns,
            points: padded(&v.features.as_slice()[..2 * np]),
            depth: v.depth[..np].iter().sum::<f64>() / np.max(1) as f64,
            valid: v.visible[..np].iter().all(|s| *s) as u32,
            blobs: np as u32,
            count: np as u32,
            ..Features::default()
        };
    }
}

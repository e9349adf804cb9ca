//! What the plant core needs of the arm it integrates ([`Body`]): the
//! SLAVE, the target it watches and its camera. The two-link arm of the
//! paper (`planar`) and a serial chain from a DH table or a URDF file
//! (`serial`) implement it; the crate's `body_of` is the one place that
//! tells them apart.

use nalgebra::SVector;
use vservo_model::eye_in_hand::MAX_POINTS;
use vservo_shm_types::{GroundTruth, MAX_JOINTS, PlantState};

/// The image points of a step (px), the first `n` of them used.
pub(crate) type Dots = [(f64, f64); MAX_POINTS];

/// The plant's side of a step's torque: the safe hold with its damping, and
/// the count of commands the motors refused.
pub(crate) struct Motors<'a> {
    pub(crate) hold: bool,
    pub(crate) damping: f64,
    pub(crate) rejected: &'a mut u64,
}

impl Motors<'_> {
    /// The torque that reaches the motors: the safe hold's brake, or the
    /// command saturated at the limits. A non-finite command never reaches
    /// them: the torque applied before is held and the rejection counted.
    /// The one rule for every arm.
    pub(crate) fn torque<const D: usize>(
        self,
        brake: impl FnOnce(f64) -> SVector<f64, D>,
        saturated: impl FnOnce() -> SVector<f64, D>,
        applied: SVector<f64, D>,
    ) -> SVector<f64, D> {
        if self.hold {
            return brake(self.damping);
        }
        let t = saturated();
        if t.iter().all(|v| v.is_finite()) {
            t
        } else {
            *self.rejected += 1;
            applied
        }
    }
}

/// An arm the plant integrates, with its target and its camera.
pub(crate) trait Body {
    /// Goes on from a published state: its joints, rates and torque, the
    /// target where it is at `t`.
    fn resume(&mut self, st: &PlantState, t: f64);
    /// The encoders' part of the state sample.
    fn sense(&self, st: &mut PlantState);
    /// The target's and the arm's part of the ground truth.
    fn truth(&self, gt: &mut GroundTruth);
    /// Where each target point is imaged (px), and how many there are.
    fn dots(&self) -> (Dots, usize);
    /// Integrates one step with the torque the motors give for `torque`
    /// held over it, then moves the target to `t_next`.
    fn advance(&mut self, torque: &[f64; MAX_JOINTS], motors: Motors<'_>, dt: f64, t_next: f64);
}

//! [`ControllerInfo`]: what a controller uses, for the run report.

use vservo_model::scenario::{FeatureRate, TargetMotionSource};
use vservo_model::{FeatureSet, Law, Scenario};

use crate::laws::AnyLaw;

/// What the controller used, for the run report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerInfo {
    /// The law.
    pub law: Law,
    /// The feature set.
    pub feature_set: FeatureSet,
    /// Where Π̇, Π̈ came from: "estimator", "oracle", or "none" for laws that
    /// use neither.
    pub target_motion: &'static str,
    /// Whether the controller reads ground truth at all.
    pub needs_truth: bool,
    /// A serial arm's depth source (`desired`, `pose`, `oracle`); None for
    /// the planar arm, whose depth comes from the segment's image length.
    pub depth: Option<&'static str>,
}

impl ControllerInfo {
    /// What a controller running `law` on the scenario uses, without
    /// building one.
    pub fn of(sc: &Scenario, law: Law) -> Self {
        Self::new(
            &AnyLaw::new(law, sc),
            sc.feature_set(),
            sc.controller.feature_rate,
            sc.controller.target_motion,
        )
    }

    pub(crate) fn new(
        law: &AnyLaw,
        set: FeatureSet,
        rate: FeatureRate,
        source: TargetMotionSource,
    ) -> Self {
        let uses_motion = law.uses_target_motion() || rate == FeatureRate::Model;
        // The two-link arm's task-space law reads the MASTER tip from the truth.
        let target_motion = if law.task_length_error().is_some() {
            "oracle"
        } else if uses_motion {
            source.name()
        } else {
            "none"
        };
        ControllerInfo {
            law: law.law(),
            feature_set: set,
            target_motion,
            needs_truth: target_motion == "oracle",
            depth: None,
        }
    }
}

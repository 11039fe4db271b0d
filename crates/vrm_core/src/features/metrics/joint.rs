//! `joint`: the sum over joints of circular angle distances (the paper's θ-G).

use super::{FeatureForm, FeatureSetup, FrameFeatures, RoadmapMetric, VectorDistance};
use crate::features::joint_distance;
use crate::preprocess::ProcessedFrameSet;
use crate::roadmap::BuildError;

/// `joint` (see [`joint_distance`]): the joint positions of each frame set.
#[derive(Clone, Copy, Debug)]
pub struct JointAngles;

impl RoadmapMetric for JointAngles {
    fn form(&self) -> FeatureForm {
        FeatureForm::Vectors(VectorDistance::Other(joint_distance))
    }

    fn start(
        &self,
        first: &ProcessedFrameSet,
        _: &FeatureSetup<'_>,
        features: &mut FrameFeatures,
    ) -> Result<(), BuildError> {
        let names =
            first.joints.as_ref().map(|j| j.names.clone()).ok_or_else(|| {
                BuildError::Invalid("the joint metric needs joint states; the recording has none".into())
            })?;
        features.dim = names.len();
        Ok(())
    }

    fn extract(
        &self,
        frames: &[ProcessedFrameSet],
        _: &FeatureSetup<'_>,
        features: &mut FrameFeatures,
    ) -> Result<(), BuildError> {
        for fs in frames {
            if let Some(j) = &fs.joints {
                features.rows.extend(j.positions.iter().map(|&p| p as f32));
            }
        }
        Ok(())
    }
}

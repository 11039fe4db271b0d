//! `img-l2`: L2 on the flattened foreground images, views concatenated.

use super::{FeatureForm, FeatureSetup, FrameFeatures, RoadmapMetric};
use crate::preprocess::ProcessedFrameSet;
use crate::roadmap::BuildError;

/// `img-l2` (see [`img_l2_features`](crate::features::img_l2_features)): the vectors are
/// the stored foregrounds themselves, made on use.
#[derive(Clone, Copy, Debug)]
pub struct ImgL2;

impl RoadmapMetric for ImgL2 {
    fn form(&self) -> FeatureForm {
        FeatureForm::Foregrounds
    }

    fn is_image_metric(&self) -> bool {
        true
    }

    fn extract(&self, _: &[ProcessedFrameSet], _: &FeatureSetup<'_>, _: &mut FrameFeatures) -> Result<(), BuildError> {
        Ok(())
    }
}

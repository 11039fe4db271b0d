//! `rp-l2`: L2 on random projections of the foreground images, projected frame by frame
//! (the full-size image vectors never exist all at once).

use super::VectorDistance;
use super::{extract_projections, start_projection, FeatureForm, FeatureSetup, FrameFeatures, RoadmapMetric};
use crate::preprocess::ProcessedFrameSet;
use crate::roadmap::BuildError;

/// `rp-l2` (see [`RandomProjection`](crate::features::RandomProjection)).
#[derive(Clone, Copy, Debug)]
pub struct RpL2;

impl RoadmapMetric for RpL2 {
    fn form(&self) -> FeatureForm {
        FeatureForm::Vectors(VectorDistance::L2)
    }

    fn uses_projection(&self) -> bool {
        true
    }

    fn is_image_metric(&self) -> bool {
        true
    }

    fn start(
        &self,
        _: &ProcessedFrameSet,
        setup: &FeatureSetup<'_>,
        features: &mut FrameFeatures,
    ) -> Result<(), BuildError> {
        start_projection(setup, features)
    }

    fn extract(
        &self,
        frames: &[ProcessedFrameSet],
        setup: &FeatureSetup<'_>,
        features: &mut FrameFeatures,
    ) -> Result<(), BuildError> {
        extract_projections(frames, setup, features)
    }
}

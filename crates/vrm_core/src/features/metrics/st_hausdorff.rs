//! `st-hausdorff`: Shi-Tomasi features per link, compared by the sum of Hausdorff
//! distances; re-ranked (candidates from [`st_embedding`], then the exact distance).

use rayon::prelude::*;

use super::{FeatureForm, FeatureSetup, FrameFeatures, PointSetDistance, RoadmapMetric};
use crate::features::{st_distance, st_embedding, st_features};
use crate::preprocess::ProcessedFrameSet;
use crate::roadmap::BuildError;

/// `st-hausdorff` (see [`st_features`] and [`st_distance`]).
#[derive(Clone, Copy, Debug)]
pub struct StHausdorff;

impl RoadmapMetric for StHausdorff {
    fn form(&self) -> FeatureForm {
        FeatureForm::PointSets(PointSetDistance { distance: st_distance, embedding: st_embedding })
    }

    fn is_image_metric(&self) -> bool {
        true
    }

    fn extract(
        &self,
        frames: &[ProcessedFrameSet],
        setup: &FeatureSetup<'_>,
        features: &mut FrameFeatures,
    ) -> Result<(), BuildError> {
        let params = &setup.options.shi_tomasi;
        let samples = frames
            .par_iter()
            .map(|fs| {
                let images: Vec<_> = fs.views.iter().map(|v| v.foreground.clone()).collect();
                // Every view's link masks, or (when a view has none) one set per view.
                let links: Vec<Vec<_>> = if fs.views.iter().all(|v| !v.links.is_empty()) {
                    fs.views.iter().map(|v| v.links.clone()).collect()
                } else {
                    Vec::new()
                };
                st_features(&images, &links, params)
            })
            .collect::<Result<Vec<_>, _>>()?;
        features.point_sets.extend(samples);
        Ok(())
    }
}

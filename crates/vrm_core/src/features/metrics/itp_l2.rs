//! `itp-l2`: L2 on the ideal tracked points of every view, concatenated (pixel units).

use super::{FeatureForm, FeatureSetup, FrameFeatures, RoadmapMetric, VectorDistance};
use crate::preprocess::ProcessedFrameSet;
use crate::roadmap::BuildError;

/// `itp-l2` (see [`itp_features`](crate::features::itp_features)).
#[derive(Clone, Copy, Debug)]
pub struct ItpL2;

/// Tracked points of every view of a frame set.
fn point_count(frame: &ProcessedFrameSet) -> usize {
    frame.views.iter().map(|v| v.tracked_points.as_ref().map_or(0, Vec::len)).sum()
}

impl RoadmapMetric for ItpL2 {
    fn form(&self) -> FeatureForm {
        FeatureForm::Vectors(VectorDistance::L2)
    }

    fn start(
        &self,
        first: &ProcessedFrameSet,
        _: &FeatureSetup<'_>,
        features: &mut FrameFeatures,
    ) -> Result<(), BuildError> {
        let count = point_count(first);
        if count == 0 {
            return Err(BuildError::Invalid("the itp-l2 metric needs tracked points; the recording has none".into()));
        }
        features.dim = 2 * count;
        Ok(())
    }

    fn check_frame(&self, frame: &ProcessedFrameSet, features: &FrameFeatures) -> Result<(), BuildError> {
        let count = point_count(frame);
        if 2 * count != features.dim {
            return Err(BuildError::Frame {
                time_ns: frame.time_ns,
                what: format!("{count} tracked points, earlier frame sets had {}", features.dim / 2),
            });
        }
        Ok(())
    }

    fn extract(
        &self,
        frames: &[ProcessedFrameSet],
        _: &FeatureSetup<'_>,
        features: &mut FrameFeatures,
    ) -> Result<(), BuildError> {
        for fs in frames {
            for v in &fs.views {
                for p in v.tracked_points.iter().flatten() {
                    features.rows.push(p.u);
                    features.rows.push(p.v);
                }
            }
        }
        Ok(())
    }
}

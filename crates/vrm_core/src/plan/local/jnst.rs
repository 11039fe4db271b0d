//! [`Jnst`]: joins of nearest Shi-Tomasi features between the edge's ends.

use std::borrow::Cow;

use rayon::prelude::*;

use super::{start_pose_swept, start_swept, MotionValidator};
use crate::features::{st_features, ShiTomasiParams, StFeatures};
use crate::plan::pose::PoseImage;
use crate::plan::raster::draw_segment;
use crate::plan::PlanError;
use crate::preprocess::segment_links;
use crate::roadmap::Roadmap;
use crate::BitMask;

/// Join of nearest Shi-Tomasi features: per view and link, each feature of `u` joined
/// to the nearest feature of the same link in `v` and vice versa, the joins drawn
/// as strokes of half-thickness [`radius`](Self::radius), plus `u ∪ v`.
///
/// Features come from, in order: [`precompute`](Self::precompute)d ones; the roadmap's
/// `st` (its point sets are view-major, `sets / views` links per view); else they are
/// computed per call from each view's foreground with the roadmap's Shi-Tomasi
/// parameters, per link when the roadmap's preprocessing has link colours (the link
/// masks are re-segmented from the stored foreground), else the whole foreground as
/// one link.
#[derive(Clone, Debug, PartialEq)]
pub struct Jnst {
    /// Half-thickness of the strokes, pixels (default 1: the features lie on the
    /// silhouette's boundary).
    pub radius: f32,
    features: Option<Vec<StFeatures>>,
}

impl Default for Jnst {
    fn default() -> Self {
        Self { radius: 1.0, features: None }
    }
}

impl Jnst {
    /// A JNST validator drawing strokes of half-thickness `radius` pixels, features
    /// from the roadmap (or computed per call).
    #[must_use]
    pub fn new(radius: f32) -> Self {
        Self { radius, features: None }
    }

    /// A JNST validator whose features are computed once for every node now (in
    /// parallel) from `roadmap.st()` when present, else from the foregrounds.
    pub fn precompute(roadmap: &Roadmap, radius: f32) -> Result<Self, PlanError> {
        let features = match roadmap.st() {
            Some(st) => st.to_vec(),
            None => {
                let params = roadmap.params().shi_tomasi;
                (0..roadmap.len())
                    .into_par_iter()
                    .map(|i| compute_features(roadmap, i, &params))
                    .collect::<Result<Vec<_>, _>>()?
            }
        };
        Ok(Self { radius, features: Some(features) })
    }

    /// Node `i`'s features: borrowed when precomputed or in the roadmap (no copy per
    /// edge), computed otherwise.
    fn features_of<'a>(&'a self, roadmap: &'a Roadmap, i: usize) -> Result<Cow<'a, StFeatures>, PlanError> {
        if let Some(f) = self.features.as_ref().and_then(|f| f.get(i)) {
            return Ok(Cow::Borrowed(f));
        }
        if let Some(f) = roadmap.st().and_then(|f| f.get(i)) {
            return Ok(Cow::Borrowed(f));
        }
        compute_features(roadmap, i, &roadmap.params().shi_tomasi).map(Cow::Owned)
    }

    /// Draws the joins between two feature sets, view by view and link by link.
    fn join(&self, out: &mut [BitMask], fu: &StFeatures, fv: &StFeatures) {
        let views = out.len();
        if views == 0 {
            return;
        }
        let links = fu.sets.len().max(fv.sets.len()) / views;
        let empty: Vec<[f32; 2]> = Vec::new();
        for (vi, m) in out.iter_mut().enumerate() {
            for l in 0..links {
                let s = vi * links + l;
                let a = fu.sets.get(s).unwrap_or(&empty);
                let b = fv.sets.get(s).unwrap_or(&empty);
                for (from, to) in [(a, b), (b, a)] {
                    for &p in from {
                        if let Some(q) = nearest(p, to) {
                            draw_segment(m, p, q, self.radius);
                        }
                    }
                }
            }
        }
    }
}

/// Node `i`'s Shi-Tomasi features for JNST: per link when the roadmap's preprocessing
/// knows link colours (its link masks are re-segmented from the stored foreground, as
/// the preprocessor segmented them), else the whole foreground as one set.
fn compute_features(roadmap: &Roadmap, i: usize, params: &ShiTomasiParams) -> Result<StFeatures, PlanError> {
    let images = roadmap.try_foregrounds(i)?;
    let config = &roadmap.params().preprocess;
    let links: Vec<Vec<BitMask>> = if config.links.is_empty() {
        Vec::new()
    } else {
        roadmap
            .views()
            .iter()
            .zip(&images)
            .map(|(view, image)| {
                let mask = view.mask(i).ok_or(PlanError::NodeOutOfRange { node: i, len: view.len() })?;
                segment_links(image, &mask, &config.links, config.link_tolerance).map_err(PlanError::Links)
            })
            .collect::<Result<_, _>>()?
    };
    st_features(&images, &links, params).map_err(PlanError::Features)
}

fn nearest(p: [f32; 2], set: &[[f32; 2]]) -> Option<[f32; 2]> {
    set.iter().copied().min_by(|a, b| {
        let da = (a[0] - p[0]).powi(2) + (a[1] - p[1]).powi(2);
        let db = (b[0] - p[0]).powi(2) + (b[1] - p[1]).powi(2);
        da.total_cmp(&db)
    })
}

impl MotionValidator for Jnst {
    fn name(&self) -> &str {
        "jnst"
    }

    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
        start_swept(roadmap, u, v, out)?;
        let (fu, fv) = (self.features_of(roadmap, u)?, self.features_of(roadmap, v)?);
        self.join(out, &fu, &fv);
        Ok(())
    }

    fn swept_to_pose(
        &self,
        roadmap: &Roadmap,
        pose: &PoseImage,
        node: usize,
        out: &mut [BitMask],
    ) -> Result<(), PlanError> {
        start_pose_swept(roadmap, pose, node, out)?;
        let fv = self.features_of(roadmap, node)?;
        self.join(out, &pose.st, &fv);
        Ok(())
    }
}

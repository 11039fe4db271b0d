//! The metrics as the roadmap uses them: one [`RoadmapMetric`] implementation per file,
//! and the [`registry`] that names them ([`Metric`]).
//!
//! The builder, insertion and queries ([`crate::roadmap`]) are written once against this
//! trait. A metric says
//! - how a batch of preprocessed frame sets becomes features ([`RoadmapMetric::extract`],
//!   with [`start`](RoadmapMetric::start) on the first frame set and
//!   [`check_frame`](RoadmapMetric::check_frame) for each), and
//! - in which [`FeatureForm`] its features are kept and compared: vectors under L2 (the
//!   exact blocked GEMM k-NN of [`crate::knn`], or NN-descent when asked), vectors under
//!   another distance (brute force), the stored foregrounds themselves, or point sets
//!   whose declared embedding proposes candidates that the exact distance re-ranks.
//!
//! # Adding a metric
//! One file here with a unit struct implementing [`RoadmapMetric`], its `mod` line, and
//! one line in the [`registry`] (`Variant = "name" => file::Struct;`, which also
//! gives the [`Metric`] variant, its name and its parsing). The test-only `rp-l1`
//! (`rp_l1.rs`: L1 on the random projections) is the template: it builds a roadmap end to
//! end and checks its graph against a brute-force L1 k-NN.

mod img_l2;
mod itp_l2;
mod joint;
pub mod registry;
mod rp_l2;
mod st_hausdorff;

#[cfg(test)]
mod rp_l1;

pub use registry::Metric;

use super::{FeatureError, FeatureMatrix, RandomProjection, StFeatures};
use crate::preprocess::ProcessedFrameSet;
use crate::roadmap::{BuildError, BuildOptions};

/// A metric of the Visual Roadmap: how frame sets become features, and in which
/// [`FeatureForm`] the roadmap keeps and compares them (see the [module docs](self)).
pub trait RoadmapMetric: Send + Sync + std::fmt::Debug {
    /// How the features are kept in a roadmap and compared.
    fn form(&self) -> FeatureForm;

    /// Refuses build options the metric cannot build with (the builder itself checks
    /// `k ≥ 1`, and the candidates of [`FeatureForm::PointSets`]).
    fn check_options(&self, _options: &BuildOptions) -> Result<(), BuildError> {
        Ok(())
    }

    /// True when the features are a [`RandomProjection`] of the foregrounds: the
    /// roadmap then keeps the projection it made ([`FrameFeatures::projection`]) for
    /// insertion and queries.
    fn uses_projection(&self) -> bool {
        false
    }

    /// True for an image metric, whose intrinsic dimension is estimated on the
    /// smoothed foregrounds (see [`BuildOptions::dimension_blurs`]).
    fn is_image_metric(&self) -> bool {
        false
    }

    /// Prepares a build's features from its first frame set (before any is checked): a
    /// vector metric sets its row length [`FrameFeatures::dim`]; a metric that needs data
    /// the recording lacks says so.
    fn start(
        &self,
        _first: &ProcessedFrameSet,
        _setup: &FeatureSetup<'_>,
        _features: &mut FrameFeatures,
    ) -> Result<(), BuildError> {
        Ok(())
    }

    /// Refuses a frame set whose data do not fit the first one's (checked for every
    /// frame set of a batch before the batch is featured; cameras, sizes and joint names
    /// are checked by the builder).
    fn check_frame(&self, _frame: &ProcessedFrameSet, _features: &FrameFeatures) -> Result<(), BuildError> {
        Ok(())
    }

    /// Appends the features of a batch of frame sets to `features`: one row of
    /// [`FrameFeatures::dim`] values per frame set for [`FeatureForm::Vectors`], one
    /// point-set sample for [`FeatureForm::PointSets`], nothing for
    /// [`FeatureForm::Foregrounds`].
    fn extract(
        &self,
        frames: &[ProcessedFrameSet],
        setup: &FeatureSetup<'_>,
        features: &mut FrameFeatures,
    ) -> Result<(), BuildError>;
}

/// How a metric's features are kept in a roadmap and compared; the builder, insertion and
/// queries dispatch on it, never on the metric.
#[derive(Clone, Copy, Debug)]
pub enum FeatureForm {
    /// L2 on the image vectors of the stored foregrounds (made on use, not stored twice):
    /// the exact GEMM k-NN, or NN-descent when approximate.
    Foregrounds,
    /// One vector per node in the roadmap's features.
    Vectors(VectorDistance),
    /// Point sets per node (kept as such) and an embedding of them in the roadmap's
    /// features, whose L2 neighbours are the candidates the exact distance re-ranks
    /// ([`BuildOptions::st_candidates`] per node; 0 = exact brute force).
    PointSets(PointSetDistance),
}

/// The distance of [`FeatureForm::Vectors`].
#[derive(Clone, Copy, Debug)]
pub enum VectorDistance {
    /// Euclidean: the exact blocked GEMM k-NN (or NN-descent when approximate).
    L2,
    /// Another distance of two rows: a brute-force k-NN (`n(n−1)/2` evaluations).
    Other(fn(&[f32], &[f32]) -> f32),
}

/// The exact distance of [`FeatureForm::PointSets`] and the embedding that proposes its
/// candidates.
#[derive(Clone, Copy, Debug)]
pub struct PointSetDistance {
    /// The exact distance of two samples (symmetric bit for bit).
    pub distance: fn(&StFeatures, &StFeatures) -> f32,
    /// A vector per sample whose L2 neighbours are good candidates.
    pub embedding: fn(&[StFeatures]) -> Result<FeatureMatrix, FeatureError>,
}

/// What featuring a frame set needs besides the frame set (the same for a build, an
/// insertion and a query).
#[derive(Clone, Copy, Debug)]
pub struct FeatureSetup<'a> {
    /// The build options (random projection, Shi-Tomasi parameters, ...).
    pub options: &'a BuildOptions,
    /// Per-view scale of the image vectors (see [`ViewWeighting`](super::ViewWeighting)).
    pub view_weights: &'a [f32],
    /// Values of the foreground RGB of every view together (a projection's input).
    pub image_dim: usize,
}

/// The features of the frame sets featured so far.
#[derive(Clone, Debug, Default)]
pub struct FrameFeatures {
    /// [`FeatureForm::Vectors`]: values per frame set.
    pub dim: usize,
    /// [`FeatureForm::Vectors`]: the rows so far, row-major.
    pub rows: Vec<f32>,
    /// [`FeatureForm::PointSets`]: one sample per frame set.
    pub point_sets: Vec<StFeatures>,
    /// Metrics on random projections: the projection (made on the first frame set, or
    /// handed in by the roadmap that has one).
    pub projection: Option<RandomProjection>,
}

/// The random projection of a build whose image vectors have `image_dim` values: the one
/// handed in when it fits, else a new one of the options' configuration; sets `dim`.
pub(crate) fn start_projection(setup: &FeatureSetup<'_>, features: &mut FrameFeatures) -> Result<(), BuildError> {
    let rp = match features.projection.take() {
        Some(rp) if rp.input_dim() == setup.image_dim => rp,
        _ => RandomProjection::new(setup.image_dim, &setup.options.rp)?,
    };
    features.dim = rp.output_dim();
    features.projection = Some(rp);
    Ok(())
}

/// Projects the foregrounds of every frame set (in parallel) and appends the rows.
pub(crate) fn extract_projections(
    frames: &[ProcessedFrameSet],
    setup: &FeatureSetup<'_>,
    features: &mut FrameFeatures,
) -> Result<(), BuildError> {
    use rayon::prelude::*;
    let rp = features.projection.as_ref().ok_or_else(|| BuildError::Invalid("projection missing".into()))?;
    let dim = features.dim;
    let mut rows = vec![0.0f32; frames.len() * dim];
    rows.par_chunks_exact_mut(dim.max(1)).zip(frames.par_iter()).try_for_each(|(row, fs)| {
        let images: Vec<_> = fs.views.iter().map(|v| v.foreground.clone()).collect();
        rp.project_views(&images, setup.view_weights, row)
    })?;
    features.rows.extend_from_slice(&rows);
    Ok(())
}

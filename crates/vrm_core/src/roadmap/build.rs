//! Building a roadmap from preprocessed frame sets: the metric's features as the frames
//! stream in ([`RoadmapMetric::extract`] per batch; a random projection is applied frame
//! by frame, so the full-size image vectors of `rp-l2` never exist all at once), then
//! the k-NN graph chosen by the metric's [`FeatureForm`] and the intrinsic dimension.
//! Written once against the trait: no metric is named here.
//!
//! [`RoadmapMetric::extract`]: crate::features::RoadmapMetric::extract

use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dimension::{
    estimate_dof, local_pca_scree, local_pca_scree_of, mle_dimension, mle_dimension_of, DofRule, Scree, ScreeOptions,
};
use crate::features::{
    image_vector, FeatureForm, FeatureMatrix, FeatureSetup, FrameFeatures, Metric, RpConfig, ShiTomasiParams,
    VectorDistance, ViewWeighting,
};
use crate::knn::{
    brute_force, exact_l2, knn_across_passes, knn_across_passes_l2, knn_outside_l2, knn_outside_with, nn_descent,
    nn_descent_prefix, pass_around, rerank, sampled_recall, sampled_recall_l2, window_around, ExactOptions, KnnGraph,
    NnDescentOptions, PointOutside,
};
use crate::preprocess::{BackgroundSet, PreprocessConfig, ProcessedFrameSet};
use crate::roadmap::model::{
    BuildParams, CameraView, DimensionEstimate, DimensionScale, Node, Roadmap, TrackedStore, ViewStore,
};

/// Errors building a roadmap; each names the frame (time) or parameter at fault.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// A frame set does not fit the ones before it.
    #[error("frame set at {time_ns} ns: {what}")]
    Frame {
        /// The frame set's time.
        time_ns: i64,
        /// What is wrong.
        what: String,
    },
    /// The metric needs data the recording does not have, or a parameter is invalid.
    #[error("{0}")]
    Invalid(String),
    /// Too few frame sets for a graph.
    #[error("a roadmap needs at least 2 frame sets, got {0}")]
    TooFew(usize),
    /// Feature extraction failed.
    #[error(transparent)]
    Features(#[from] crate::features::FeatureError),
    /// The k-NN graph failed.
    #[error(transparent)]
    Knn(#[from] crate::knn::KnnError),
    /// The dimension estimate failed.
    #[error(transparent)]
    Dimension(#[from] crate::dimension::DimensionError),
    /// Stored node data read on first use (a mapped file's colours) fail their checksum.
    #[error(transparent)]
    File(#[from] super::RoadmapFileError),
}

/// What to build.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BuildOptions {
    /// The metric (default `rp-l2`).
    pub metric: Metric,
    /// Neighbours per node (default 10).
    pub k: usize,
    /// How views are weighed (default plain concatenation).
    pub view_weighting: ViewWeighting,
    /// Random projection of `rp-l2` (default sparse, 2,000 dimensions).
    pub rp: RpConfig,
    /// Shi-Tomasi parameters of `st-hausdorff`.
    pub shi_tomasi: ShiTomasiParams,
    /// `st-hausdorff` candidates per node from its embedding (0 = exact brute force;
    /// default 8·k).
    pub st_candidates: usize,
    /// The intrinsic-dimension estimate (scree sample and size).
    pub scree: ScreeOptions,
    /// How the estimated DOF is read off the scree.
    pub dof_rule: DofRule,
    /// For the image metrics (`img-l2`, `rp-l2`, `st-hausdorff`), the scree (and the
    /// maximum-likelihood dimension) are computed on the foregrounds blurred by a Gaussian
    /// of σ = a fraction of each view's longer side and sampled every σ pixels
    /// ([`crate::features::blurred_vector`]), at each of these fractions (default 0.04,
    /// 0.06, 0.08, 0.11, 0.16: 4 to 16 px on a 100 px view); the estimate is the DOF the
    /// widest of them that counts reads, and its scree is the roadmap's. A blur counts up
    /// to [`Self::dimension_blur_cap`] neighbour shifts; only the one that decides is
    /// computed (unless [`Self::dimension_uncounted`]). Empty = on the metric's own vectors.
    ///
    /// Images of a moving edge form a manifold that is nowhere differentiable (the L2
    /// distance grows as the square root of the motion, Donoho & Grimes 2005), so the
    /// local PCA of raw foregrounds sees no tangent plane and reports far too many
    /// dimensions (6 for the planar 2-link arm); blurred at the scale of a neighbourhood
    /// the manifold is smooth and its dimension shows. Which blur is that scale depends on
    /// how dense the roadmap is, and a blur off that scale errs: too fine for the
    /// neighbourhoods, the edges' non-differentiability adds dimensions (0.04 reads 4–5 on
    /// the 3-DOF arms at 3,000 nodes); much wider than the neighbourhoods' motion, a short
    /// link's motion drowns under the blur and its dimension is lost (0.16 reads 2 on the
    /// planar 3-link arm's 640×480 cameras at 20,000 nodes, where the neighbours' outlines
    /// are 0.0065 of the view apart: 25 shifts), which is what the cap prevents. Measured
    /// on every simulated scenario and camera format at 3,000 and 20,000 nodes in
    /// docs/results.md ("The DOF estimate"). (A scree of 5×5 area averages instead of
    /// blurs read 4 DOF for a three-camera arm at 3,000 nodes.) The roadmap's
    /// neighbourhoods stay those of the metric.
    pub dimension_blurs: Vec<f64>,
    /// A blur of [`Self::dimension_blurs`] wider than this many times the roadmap's
    /// neighbour shift ([`DimensionEstimate::neighbour_shift`]: how far the robot's outline
    /// moves between neighbours, as a fraction of the view) does not count; the finest
    /// always does. 0 = every blur counts. Default [`DEFAULT_DIMENSION_BLUR_CAP`].
    pub dimension_blur_cap: f64,
    /// Also compute the scree of every blur that does not decide (they are reported in
    /// [`DimensionEstimate::scales`], each marked whether it counts; the estimate is the
    /// same). Default false: a blur that cannot change the estimate costs nothing.
    pub dimension_uncounted: bool,
    /// Which nodes the DOF estimate's neighbourhoods leave out (default
    /// [`DimensionWindow::Auto`]).
    pub dimension_window: DimensionWindow,
    /// On a roadmap of more nodes than this, the DOF estimate reads each sampled point's
    /// neighbours among a seeded random subsample of this many nodes
    /// ([`crate::knn::subsample`], [`crate::knn::knn_among_l2`]) instead of the graph's own
    /// lists: the neighbourhoods of a roadmap of that density, the density the estimate's
    /// threshold and blur cap were calibrated at (3,000 and 20,000 nodes). Denser
    /// neighbourhoods move less between neighbours, so the cap lets only finer blurs count,
    /// and camera noise (JPEG) takes a larger share of their variance: the three-camera
    /// JPEG arm reads 4 DOF on its own graph at 100,000 nodes. Not applied when the
    /// neighbourhoods leave out each point's pass of a video ([`DimensionWindow`]).
    /// 0 = always the graph's own. Default [`DEFAULT_DIMENSION_REFERENCE_NODES`].
    #[serde(default = "default_dimension_reference_nodes")]
    pub dimension_reference_nodes: usize,
    /// For the L2 metrics, an approximate graph by NN-descent (seeded, deterministic)
    /// instead of the exact one: for very large roadmaps (default false).
    pub approximate: bool,
}

/// The neighbourhoods of the DOF estimate on recordings of continuous motion.
///
/// A video's frames are each other's nearest neighbours, so a node's k-NN list is mostly
/// the frames just before and after it: a stretch of one curve, whose local PCA reads one
/// dimension along it whatever the robot's DOF. Leaving out a point's own stretch of the
/// recording (Theiler's window for time series) is not enough: its nearest frames on
/// another pass lie along that pass's curve too. Taking at most one neighbour from each
/// pass of the motion ([`crate::knn::knn_across_passes`]) gives each sampled point `k`
/// neighbours from `k` passes that come near it, across the configuration space's other
/// directions; the scree and the maximum-likelihood dimension read those. The roadmap's
/// graph is not changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum DimensionWindow {
    /// [`DimensionWindow::Passes`] when more than [`VIDEO_TEMPORAL_SHARE`] of the graph's
    /// k-NN entries are a node's own `k` frames before or after it (a video); the graph's
    /// own neighbourhoods otherwise.
    #[default]
    Auto,
    /// Each point's own pass left out ([`crate::knn::pass_around`]: out to where the motion
    /// comes back towards it, or is half the median distance between frames far apart in
    /// the recording from it), and at most one neighbour from each other pass, whatever the
    /// recording.
    Passes,
    /// This many frames each side left out, the rest the nearest (0: the graph's own
    /// neighbourhoods).
    Frames(usize),
}

/// The share of k-NN entries among a node's `k` frames before and after it above which
/// [`DimensionWindow::Auto`] reads the recording as a video: about `2k / n` for
/// independent poses (under 0.01 at a few thousand nodes), near half or more for a video.
pub const VIDEO_TEMPORAL_SHARE: f64 = 0.1;

impl Default for BuildOptions {
    fn default() -> Self {
        Self {
            metric: Metric::RpL2,
            k: 10,
            view_weighting: ViewWeighting::default(),
            rp: RpConfig::default(),
            shi_tomasi: ShiTomasiParams::default(),
            st_candidates: 80,
            scree: ScreeOptions::default(),
            dof_rule: DofRule::default(),
            dimension_blurs: vec![0.04, 0.06, 0.08, 0.11, 0.16],
            dimension_blur_cap: DEFAULT_DIMENSION_BLUR_CAP,
            dimension_uncounted: false,
            dimension_window: DimensionWindow::Auto,
            dimension_reference_nodes: DEFAULT_DIMENSION_REFERENCE_NODES,
            approximate: false,
        }
    }
}

/// The default of [`BuildOptions::dimension_reference_nodes`]: the largest roadmap the DOF
/// estimate was calibrated on (docs/results.md, "The DOF estimate").
pub const DEFAULT_DIMENSION_REFERENCE_NODES: usize = 20_000;

fn default_dimension_reference_nodes() -> usize {
    DEFAULT_DIMENSION_REFERENCE_NODES
}

/// Time spent in each stage, milliseconds.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BuildTimings {
    /// Storing foregrounds and extracting features as frames arrive.
    pub features_ms: f64,
    /// The k-NN graph.
    pub knn_ms: f64,
    /// The intrinsic-dimension estimate.
    pub dimension_ms: f64,
}

/// What a build measured besides the roadmap.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BuildReport {
    /// Time per stage.
    pub timings: BuildTimings,
    /// For an approximate graph (NN-descent, or `st-hausdorff` re-ranking): the fraction
    /// of true k nearest neighbours it lists, estimated on [`RECALL_SAMPLE`] nodes
    /// against a brute-force scan. `None` for exact graphs.
    pub recall: Option<f64>,
}

/// Nodes whose exact neighbours are found to estimate an approximate graph's recall.
pub const RECALL_SAMPLE: usize = 200;

/// The default of [`BuildOptions::dimension_blur_cap`]: calibrated on the simulated
/// scenarios and camera formats (docs/results.md, "The DOF estimate").
pub const DEFAULT_DIMENSION_BLUR_CAP: f64 = 22.0;

/// Accumulates preprocessed frame sets, then builds the [`Roadmap`].
#[derive(Debug)]
pub struct RoadmapBuilder {
    options: BuildOptions,
    preprocess: PreprocessConfig,
    /// The cameras, from the first frame set.
    pub(super) cameras: Option<Vec<CameraView>>,
    /// Per view, the foregrounds so far.
    pub(super) views: Vec<ViewStore>,
    /// Per view, the tracked points so far.
    pub(super) tracked: Vec<TrackedStore>,
    /// Whether every view of the first frame set had tracked points.
    pub(super) has_tracked: Option<bool>,
    /// The nodes so far.
    pub(super) nodes: Vec<Node>,
    /// Joint names, from the first frame set.
    pub(super) joint_names: Option<Vec<String>>,
    weights: Vec<f32>,
    /// The metric's features of the frame sets so far.
    pub(super) features: FrameFeatures,
    timings: BuildTimings,
}

impl RoadmapBuilder {
    /// A builder for frames preprocessed with `preprocess`.
    pub fn new(options: BuildOptions, preprocess: PreprocessConfig) -> Result<Self, BuildError> {
        if options.k == 0 {
            return Err(BuildError::Invalid("k must be at least 1".into()));
        }
        let metric = options.metric.implementation();
        if matches!(metric.form(), FeatureForm::PointSets(_))
            && options.st_candidates != 0
            && options.st_candidates < options.k
        {
            return Err(BuildError::Invalid(format!(
                "{} needs at least k = {} candidates, got {}",
                options.metric, options.k, options.st_candidates
            )));
        }
        metric.check_options(&options)?;
        Ok(Self {
            options,
            preprocess,
            cameras: None,
            views: Vec::new(),
            tracked: Vec::new(),
            has_tracked: None,
            nodes: Vec::new(),
            joint_names: None,
            weights: Vec::new(),
            features: FrameFeatures::default(),
            timings: BuildTimings::default(),
        })
    }

    /// Frame sets added so far.
    #[must_use]
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when nothing was added.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    fn init(&mut self, first: &ProcessedFrameSet) -> Result<(), BuildError> {
        let cameras: Vec<CameraView> = first
            .views
            .iter()
            .map(|v| CameraView {
                name: v.camera.clone(),
                width: v.foreground.width(),
                height: v.foreground.height(),
                source_size: None,
            })
            .collect();
        if cameras.is_empty() {
            return Err(BuildError::Frame { time_ns: first.time_ns, what: "no views".into() });
        }
        self.views = cameras.iter().map(|c| ViewStore::new(c.width, c.height)).collect();
        self.tracked = cameras.iter().map(|_| TrackedStore::new()).collect();
        self.weights = view_weights(&cameras, self.options.view_weighting);
        let setup =
            FeatureSetup { options: &self.options, view_weights: &self.weights, image_dim: image_dim(&cameras) };
        self.options.metric.implementation().start(first, &setup, &mut self.features)?;
        self.joint_names = first.joints.as_ref().map(|j| j.names.clone());
        self.has_tracked = Some(first.views.iter().all(|v| v.tracked_points.is_some()));
        self.cameras = Some(cameras);
        Ok(())
    }

    fn check(&self, fs: &ProcessedFrameSet) -> Result<(), BuildError> {
        let bad = |what: String| BuildError::Frame { time_ns: fs.time_ns, what };
        let cameras = self.cameras.as_deref().unwrap_or_default();
        if fs.views.len() != cameras.len() {
            return Err(bad(format!("{} views, the roadmap has {}", fs.views.len(), cameras.len())));
        }
        for (v, c) in fs.views.iter().zip(cameras) {
            if v.camera != c.name || (v.foreground.width(), v.foreground.height()) != (c.width, c.height) {
                return Err(bad(format!(
                    "view {} {}x{} where the roadmap has {} {}x{}",
                    v.camera,
                    v.foreground.width(),
                    v.foreground.height(),
                    c.name,
                    c.width,
                    c.height
                )));
            }
        }
        match (&self.joint_names, &fs.joints) {
            (Some(names), Some(j)) if &j.names != names || j.positions.len() != names.len() => {
                Err(bad(format!("joints [{}], the roadmap has [{}]", j.names.join(", "), names.join(", "))))
            }
            (Some(_), None) => Err(bad("no joint state, earlier frame sets had one".into())),
            (None, Some(_)) => Err(bad("a joint state, earlier frame sets had none".into())),
            _ => Ok(()),
        }
    }

    /// Adds frame sets (features of a batch are extracted in parallel).
    pub fn push(&mut self, frames: &[ProcessedFrameSet]) -> Result<(), BuildError> {
        let Some(first) = frames.first() else {
            return Ok(());
        };
        let start = Instant::now();
        if self.cameras.is_none() {
            self.init(first)?;
        }
        let metric = self.options.metric.implementation();
        for fs in frames {
            self.check(fs)?;
            metric.check_frame(fs, &self.features)?;
        }
        // Features of the batch (in parallel where the metric can).
        let setup = FeatureSetup {
            options: &self.options,
            view_weights: &self.weights,
            image_dim: image_dim(self.cameras.as_deref().unwrap_or_default()),
        };
        metric.extract(frames, &setup, &mut self.features)?;
        for fs in frames {
            for ((store, tracked), v) in self.views.iter_mut().zip(&mut self.tracked).zip(&fs.views) {
                store.push(&v.foreground, &v.mask).ok_or_else(|| BuildError::Frame {
                    time_ns: fs.time_ns,
                    what: format!("camera {}: mask and image sizes differ", v.camera),
                })?;
                tracked.push(v.tracked_points.as_deref().unwrap_or_default());
            }
            self.nodes.push(Node { time_ns: fs.time_ns, joints: fs.joints.as_ref().map(|j| j.positions.clone()) });
        }
        self.timings.features_ms += start.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }

    /// Builds the graph and the dimension estimate. `source` and `background` describe
    /// the input for the roadmap's parameters; `backgrounds` are the models the frames
    /// were preprocessed with, kept in the roadmap so that its queries (start, goal,
    /// obstacles, IK) are preprocessed the same way: the roadmap comes back complete.
    pub fn finish(
        mut self,
        source: &str,
        background: &str,
        backgrounds: BackgroundSet,
    ) -> Result<(Roadmap, BuildReport), BuildError> {
        let n = self.nodes.len();
        if n < 2 {
            return Err(BuildError::TooFew(n));
        }
        let mut timings = self.timings.clone();
        let options = &self.options;
        let start = Instant::now();
        let form = options.metric.implementation().form();
        let (features, st, graph) = match form {
            FeatureForm::Foregrounds => {
                let x = self.image_features()?;
                let g = l2_graph(&x, options)?;
                (x, None, g)
            }
            FeatureForm::Vectors(distance) => {
                let x = FeatureMatrix::new(n, self.features.dim, std::mem::take(&mut self.features.rows))?;
                let g = match distance {
                    VectorDistance::L2 => l2_graph(&x, options)?,
                    VectorDistance::Other(d) => brute_force(n, options.k, |i, j| d(x.row(i), x.row(j)))?,
                };
                (x, None, g)
            }
            FeatureForm::PointSets(sets) => {
                let samples = &self.features.point_sets;
                let dist = |i: usize, j: usize| (sets.distance)(&samples[i], &samples[j]);
                let emb = (sets.embedding)(samples)?;
                let g = if options.st_candidates == 0 {
                    brute_force(samples.len(), options.k, dist)?
                } else {
                    // Candidates from the embedding's exact L2 k-NN, re-ranked.
                    let candidates = exact_l2(&emb, options.st_candidates.max(options.k), &ExactOptions::default())?;
                    rerank(&candidates, options.k, dist)?
                };
                (emb, Some(samples.clone()), g)
            }
        };
        // The k-NN stage includes the estimate of an approximate graph's recall.
        let recall = match form {
            FeatureForm::Foregrounds | FeatureForm::Vectors(VectorDistance::L2) if options.approximate => {
                Some(sampled_recall_l2(&graph, &features, RECALL_SAMPLE, 0, &ExactOptions::default())?)
            }
            FeatureForm::PointSets(sets) if options.st_candidates > 0 => {
                let samples = &self.features.point_sets;
                Some(sampled_recall(&graph, RECALL_SAMPLE, 0, |i, j| (sets.distance)(&samples[i], &samples[j])))
            }
            _ => None,
        };
        timings.knn_ms = start.elapsed().as_secs_f64() * 1e3;
        let start = Instant::now();
        let image_metric = options.metric.implementation().is_image_metric();
        let blurs: Vec<Option<f64>> = if image_metric && !options.dimension_blurs.is_empty() {
            options.dimension_blurs.iter().map(|&b| Some(b)).collect()
        } else {
            vec![None]
        };
        let video = graph.index_window_share(options.k).is_some_and(|s| s > VIDEO_TEMPORAL_SHARE);
        let leave_out = match options.dimension_window {
            DimensionWindow::Auto if video => Some(DimensionWindow::Passes),
            DimensionWindow::Auto | DimensionWindow::Frames(0) => None,
            other => Some(other),
        };
        let windowed = match leave_out {
            Some(how) => neighbourhoods_outside(&features, &form, &graph, options, how)?,
            None => None,
        };
        let reference = options.dimension_reference_nodes;
        let thinned = if windowed.is_none() && reference > 0 && graph.len() > reference {
            Some(neighbourhoods_among(&features, &form, &graph, options)?)
        } else {
            None
        };
        // The neighbourhoods every part of the estimate reads.
        let hoods = windowed.as_ref().map(|(g, _)| g).or(thinned.as_ref()).unwrap_or(&graph);
        let read = crate::dimension::points_read(hoods, &options.scree);
        let neighbour_shift = if image_metric { self.neighbour_shift(hoods, &options.scree) } else { None };
        // Blurs much wider than the neighbourhoods' motion only erase the small parts of the
        // robot (a short link's motion drowns under the blur while its share of the
        // variance stays): they count only up to `dimension_blur_cap` neighbour shifts;
        // the finest always counts.
        let cap = match neighbour_shift {
            Some(shift) if options.dimension_blur_cap > 0.0 => options.dimension_blur_cap * shift,
            _ => f64::INFINITY,
        };
        let finest = blurs.iter().flatten().copied().fold(f64::INFINITY, f64::min);
        let counts = |blur: Option<f64>| blur.is_none_or(|b| b <= cap || b <= finest);
        // The widest blur that counts decides: the smoothest the neighbourhoods' motion
        // allows (`None` for the metric's own vectors).
        let decisive = blurs.iter().copied().filter(|&b| counts(b)).flatten().reduce(f64::max);
        let decides = |blur: Option<f64>| blur == decisive;
        let blurs: Vec<Option<f64>> =
            blurs.into_iter().filter(|&b| decides(b) || (options.dimension_uncounted && b.is_some())).collect();
        let fractions: Vec<f64> = blurs.iter().flatten().copied().collect();
        let blurred = if fractions.is_empty() { None } else { Some(self.blurred_features(&fractions, &read)?) };
        let mut scales = Vec::with_capacity(blurs.len());
        // (DOF, scree, MLE, blur) of the scale that decides.
        type Kept = (usize, Scree, Option<f64>, Option<f64>);
        let mut chosen: Option<Kept> = None;
        // Either every entry of `blurs` is a blur (the `blurred` matrices, in order) or the
        // one entry is `None` (the metric's own vectors).
        for (at, blur) in blurs.into_iter().enumerate() {
            let (scree, mle) = match (blur, &blurred) {
                (Some(_), Some(b)) => {
                    let (dim, row) = (b.dims[at], move |i: usize| b.row(at, i));
                    (local_pca_scree_of(dim, &row, hoods, &options.scree)?, Some((dim, row)))
                }
                _ => (local_pca_scree(&features, hoods, &options.scree)?, None),
            };
            let dof = estimate_dof(&scree, options.dof_rule);
            scales.push(DimensionScale {
                blur,
                estimated_dof: dof,
                residual: scree.residual.clone(),
                counted: counts(blur),
            });
            if decides(blur) {
                let mle = match mle {
                    Some((dim, row)) => mle_dimension_of(dim, &row, hoods, &options.scree)?,
                    None => mle_dimension(&features, hoods, &options.scree)?,
                };
                chosen = Some((dof, scree, mle, blur));
            }
        }
        let (estimated_dof, scree, mle, blur) =
            chosen.ok_or_else(|| BuildError::Invalid("no scale to estimate the dimension at".into()))?;
        timings.dimension_ms = start.elapsed().as_secs_f64() * 1e3;
        let dimension = DimensionEstimate {
            residual: scree.residual.clone(),
            estimated_dof,
            neighborhoods: scree.used,
            mle,
            blur,
            scales: if scales.len() > 1 { scales } else { Vec::new() },
            neighbour_shift,
            left_out_frames: windowed.as_ref().map(|(_, frames)| *frames),
            neighbours_among: thinned.as_ref().map(|_| reference),
        };
        // Each camera's image size, from its background model (a caller that knows the
        // encoded size, e.g. of JPEG decoded at a reduced scale, sets it afterwards).
        let mut cameras = self.cameras.clone().unwrap_or_default();
        for c in &mut cameras {
            c.source_size = backgrounds.get(&c.name).map(|m| {
                let (w, h) = m.source_size();
                [w, h]
            });
        }
        let params = BuildParams {
            metric: options.metric,
            k: options.k,
            cameras,
            preprocess: self.preprocess.clone(),
            view_weighting: options.view_weighting,
            rp: options.rp,
            shi_tomasi: options.shi_tomasi,
            st_candidates: options.st_candidates,
            approximate: options.approximate,
            source: source.to_string(),
            background: background.to_string(),
            generator: format!("vrm_core {}", env!("CARGO_PKG_VERSION")),
        };
        // Vectors that are the foregrounds themselves (img-l2) are not stored twice.
        let stored = if matches!(form, FeatureForm::Foregrounds) { FeatureMatrix::default() } else { features };
        let roadmap = Roadmap {
            params,
            joint_names: self.joint_names.clone().unwrap_or_default(),
            nodes: self.nodes,
            views: self.views,
            tracked: (self.has_tracked == Some(true)).then_some(self.tracked),
            features: stored,
            st,
            graph,
            dimension: Some(dimension),
            backgrounds,
            projection: super::model::ProjectionCache(
                self.features.projection.take().map(Into::into).unwrap_or_default(),
            ),
            norms: super::model::NormCache::default(),
        };
        Ok((roadmap, BuildReport { timings, recall }))
    }

    /// The foregrounds of the nodes `rows` blurred by a Gaussian of σ = each of
    /// `fractions` of each view's longer side ([`crate::features::blurred_vectors`]): the
    /// vectors the intrinsic dimension is estimated on for image metrics (see
    /// [`BuildOptions::dimension_blurs`]; `rows` = the points the estimate reads, the only
    /// ones computed). Every view gives about `1 / fraction²` samples whatever its size, so
    /// the views weigh about equally here; the metric's view weighting is not applied.
    fn blurred_features(&self, fractions: &[f64], rows: &[usize]) -> Result<BlurredRows, BuildError> {
        let blurred: Vec<Vec<Vec<f32>>> = rows
            .par_iter()
            .map(|&i| {
                let mut images = Vec::with_capacity(self.views.len());
                for v in &self.views {
                    let image = v.try_masked_colors(i)?;
                    images.push(image.ok_or_else(|| BuildError::Invalid(format!("node {i}: not in every view")))?);
                }
                Ok(crate::features::blurred_vectors_masked(&images, fractions))
            })
            .collect::<Result<_, BuildError>>()?;
        let dims: Vec<usize> =
            blurred.first().map_or_else(|| vec![0; fractions.len()], |b| b.iter().map(Vec::len).collect());
        let mut data: Vec<Vec<f32>> = dims.iter().map(|d| Vec::with_capacity(d * rows.len())).collect();
        for (&i, scales) in rows.iter().zip(blurred) {
            for ((d, v), &dim) in data.iter_mut().zip(scales).zip(&dims) {
                if v.len() != dim {
                    return Err(BuildError::Invalid(format!("node {i}: blurred views of another size")));
                }
                d.extend_from_slice(&v);
            }
        }
        let mut index = vec![u32::MAX; self.nodes.len()];
        for (r, &i) in rows.iter().enumerate() {
            index[i] = r as u32;
        }
        Ok(BlurredRows { dims, data, index })
    }

    /// How far the robot's outline moves between a node and its neighbours, as a fraction
    /// of each view's longer side: for each point the scree samples and each neighbour it
    /// reads, `|M_i xor M_j| / |∂M_i|` (the pixels where the two masks differ over the
    /// pixels just outside `M_i`: a shape moved by `v` across its outline differs from
    /// itself by about its outline times `|v|`), over the view's longer side, averaged over
    /// the neighbours and the views that see the robot; the median over the points. `None`
    /// when no sampled point's masks have an outline.
    fn neighbour_shift(&self, graph: &KnnGraph, scree: &ScreeOptions) -> Option<f64> {
        let kk = crate::dimension::neighbours_used(graph, scree);
        let mut shifts: Vec<f64> = crate::dimension::sample_points(self.nodes.len(), scree)
            .par_iter()
            .filter_map(|&i| {
                let ids = graph.knn_ids(i);
                let neighbours = &ids[..kk.min(ids.len())];
                let mut sum = 0.0;
                let mut views = 0usize;
                for v in &self.views {
                    let Some(mi) = v.mask(i) else { continue };
                    let outline = mi.dilated(1).count().saturating_sub(mi.count());
                    if outline == 0 || neighbours.is_empty() {
                        continue;
                    }
                    // Mask words share one layout per view: the differing pixels are the
                    // set bits of their xor.
                    let words = v.mask_words(i);
                    let differ: u64 = neighbours
                        .iter()
                        .flat_map(|&j| words.iter().zip(v.mask_words(j as usize)))
                        .map(|(a, b)| u64::from((a ^ b).count_ones()))
                        .sum();
                    let long_side = f64::from(v.width().max(v.height()));
                    sum += differ as f64 / neighbours.len() as f64 / outline as f64 / long_side;
                    views += 1;
                }
                (views > 0).then(|| sum / views as f64)
            })
            .collect();
        if shifts.is_empty() {
            return None;
        }
        shifts.sort_by(f64::total_cmp);
        Some(shifts[shifts.len() / 2])
    }

    /// The image vectors of every node ([`FeatureForm::Foregrounds`]), from the stored
    /// foregrounds.
    pub(super) fn image_features(&self) -> Result<FeatureMatrix, BuildError> {
        let n = self.nodes.len();
        let dim: usize = self.views.iter().map(|v| v.width() as usize * v.height() as usize * 3).sum();
        let mut x = FeatureMatrix::zeros(n, dim);
        x.data.par_chunks_exact_mut(dim.max(1)).enumerate().try_for_each(|(i, row)| {
            let images = self.views.iter().map(|v| v.try_foreground(i)).collect::<Result<Vec<_>, _>>()?;
            Ok::<_, BuildError>(image_vector(&images, &self.weights, row)?)
        })?;
        Ok(x)
    }
}

/// The blurred vectors of the nodes the dimension estimate reads, one matrix per blur.
struct BlurredRows {
    /// Values per row, per blur.
    dims: Vec<usize>,
    /// Row-major, per blur: the rows in the order of `index`.
    data: Vec<Vec<f32>>,
    /// Node → row (`u32::MAX`: not computed).
    index: Vec<u32>,
}

impl BlurredRows {
    /// Node `i`'s vector at blur `scale`, `None` when it was not computed.
    fn row(&self, scale: usize, i: usize) -> Option<&[f32]> {
        let r = *self.index.get(i)? as usize;
        let dim = *self.dims.get(scale)?;
        self.data.get(scale)?.get(r * dim..(r + 1) * dim)
    }
}

/// The DOF estimate's neighbourhoods leaving out frames as `how` says
/// ([`DimensionWindow`]): each point the scree samples with its nearest nodes outside its
/// range of frames (for [`DimensionWindow::Passes`], at most one a pass), as many as the
/// estimate reads of `graph`'s lists, by the metric the graph was built with (L2 on
/// `features`: the vectors, the foregrounds or a point-set metric's embedding, which the
/// graph's candidates come from; the metric's own distance for the other vector metrics). Also the mean number of frames a point left out.
/// `None` when fewer than half the points have `k` nodes outside their range.
fn neighbourhoods_outside(
    features: &FeatureMatrix,
    form: &FeatureForm,
    graph: &KnnGraph,
    options: &BuildOptions,
    how: DimensionWindow,
) -> Result<Option<(KnnGraph, f64)>, BuildError> {
    let n = graph.len();
    let k = crate::dimension::neighbours_used(graph, &options.scree).max(1);
    let dist = |i: usize, j: usize| match form {
        FeatureForm::Vectors(VectorDistance::Other(d)) => d(features.row(i), features.row(j)),
        _ => crate::knn::kernel::l2_direct(features.row(i), features.row(j)),
    };
    let sample = crate::dimension::sample_points(n, &options.scree);
    // Half the median distance between frames far apart in the recording (each sampled
    // point and the one half the sample later): a pass ends there, its farther frames
    // being as far as unrelated ones.
    let mut apart: Vec<f32> =
        (0..sample.len()).map(|t| dist(sample[t], sample[(t + sample.len() / 2) % sample.len()])).collect();
    apart.sort_by(f32::total_cmp);
    let reach = 0.5 * apart.get(apart.len() / 2).copied().unwrap_or(f32::INFINITY);
    let points: Vec<PointOutside> = sample
        .par_iter()
        .map(|&i| {
            let range = match how {
                DimensionWindow::Frames(w) => window_around(n, i, w),
                DimensionWindow::Auto | DimensionWindow::Passes => pass_around(n, i, reach, |j| dist(i, j)),
            };
            (i, range)
        })
        .collect();
    let left_out = points.iter().map(|(_, r)| r.len() as f64).sum::<f64>() / points.len().max(1) as f64;
    let hoods = if matches!(how, DimensionWindow::Frames(_)) {
        match form {
            FeatureForm::Vectors(VectorDistance::Other(_)) => knn_outside_with(n, &points, k, dist)?,
            _ => knn_outside_l2(features, &points, k, &ExactOptions::default())?,
        }
    } else {
        let pass = |j: usize| pass_around(n, j, reach, |m| dist(j, m));
        match form {
            FeatureForm::Vectors(VectorDistance::Other(_)) => knn_across_passes(n, &points, k, dist, pass)?,
            _ => knn_across_passes_l2(features, &points, k, pass, &ExactOptions::default())?,
        }
    };
    // A motion that never comes back (one sweep) leaves points nothing outside their pass.
    let full = points.iter().filter(|(i, _)| hoods.knn_ids(*i).len() == k).count();
    Ok((2 * full >= points.len()).then_some((hoods, left_out)))
}

/// For each point the DOF estimate samples, its neighbours among a seeded subsample of
/// [`BuildOptions::dimension_reference_nodes`] nodes, by the distance
/// [`neighbourhoods_outside`] reads (see the option).
fn neighbourhoods_among(
    features: &FeatureMatrix,
    form: &FeatureForm,
    graph: &KnnGraph,
    options: &BuildOptions,
) -> Result<KnnGraph, BuildError> {
    let n = graph.len();
    let k = crate::dimension::neighbours_used(graph, &options.scree).max(1);
    let points = crate::dimension::sample_points(n, &options.scree);
    let members = crate::knn::subsample(n, options.dimension_reference_nodes, options.scree.seed);
    Ok(match form {
        FeatureForm::Vectors(VectorDistance::Other(d)) => {
            crate::knn::knn_among_with(n, &points, &members, k, |i, j| d(features.row(i), features.row(j)))?
        }
        _ => crate::knn::knn_among_l2(features, &points, &members, k, &ExactOptions::default())?,
    })
}

/// Per-view scale of the image vectors (see [`ViewWeighting`]); the builder and query
/// featuring share it so that a query's vector matches the nodes' exactly.
pub(super) fn view_weights(cameras: &[CameraView], weighting: ViewWeighting) -> Vec<f32> {
    let pixels: Vec<usize> = cameras.iter().map(|c| c.width as usize * c.height as usize).collect();
    let mean = pixels.iter().sum::<usize>() as f32 / pixels.len().max(1) as f32;
    pixels
        .iter()
        .map(|&p| match weighting {
            ViewWeighting::Concatenate => 1.0,
            ViewWeighting::EqualArea => (mean / p as f32).sqrt(),
        })
        .collect()
}

/// Coordinates of random-projection features that the approximate k-NN's descent reads
/// ([`nn_descent_prefix`]), when the features have at least four times as many.
const DESCENT_PREFIX: usize = 256;

/// The exact (or, when asked, NN-descent) L2 k-NN graph. Random projections of many
/// coordinates descend on their first [`DESCENT_PREFIX`] and keep the nearest of twice `k`
/// candidates by the full distance.
fn l2_graph(x: &FeatureMatrix, options: &BuildOptions) -> Result<KnnGraph, BuildError> {
    Ok(if options.approximate {
        if options.metric == Metric::RpL2 && x.dim >= 4 * DESCENT_PREFIX {
            nn_descent_prefix(x, options.k, DESCENT_PREFIX, options.k, &NnDescentOptions::default())?
        } else {
            nn_descent(x, options.k, &NnDescentOptions::default())?
        }
    } else {
        exact_l2(x, options.k, &ExactOptions::default())?
    })
}

/// Values of the foreground RGB of every view together: the random projection's input.
pub(super) fn image_dim(cameras: &[CameraView]) -> usize {
    cameras.iter().map(|c| c.width as usize * c.height as usize * 3).sum()
}

/// True when `found` are the roadmap's `cameras` by name and working size (their recorded
/// source size is the roadmap's business, not the frame sets').
pub(super) fn same_views(found: Option<&[CameraView]>, cameras: &[CameraView]) -> bool {
    found.is_some_and(|f| {
        f.len() == cameras.len()
            && f.iter().zip(cameras).all(|(a, b)| (&a.name, a.width, a.height) == (&b.name, b.width, b.height))
    })
}

impl Roadmap {
    /// The options the roadmap was built with (scree options at their defaults).
    #[must_use]
    pub fn build_options(&self) -> BuildOptions {
        BuildOptions {
            metric: self.params.metric,
            k: self.params.k,
            view_weighting: self.params.view_weighting,
            rp: self.params.rp,
            shi_tomasi: self.params.shi_tomasi,
            st_candidates: self.params.st_candidates,
            approximate: self.params.approximate,
            ..BuildOptions::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::Metric;
    use crate::mask::BitMask;
    use crate::preprocess::ProcessedView;
    use crate::RgbImage;

    /// 60 nodes of one 100×50 view: a 10×10 block whose left edge is at x = i, so
    /// neighbours are one pixel apart.
    fn sliding_block(options: BuildOptions) -> Roadmap {
        let frame = |i: usize| {
            let x0 = i as u32;
            let mask = BitMask::from_fn(100, 50, |x, y| (x0..x0 + 10).contains(&x) && (20..30).contains(&y));
            let mut foreground = RgbImage::new(100, 50);
            for y in 20..30 {
                for x in x0..x0 + 10 {
                    foreground.put(x, y, [200, 40, 40]);
                }
            }
            ProcessedFrameSet {
                time_ns: i as i64,
                views: vec![ProcessedView {
                    camera: "top".into(),
                    stamp_ns: i as i64,
                    foreground,
                    mask,
                    links: Vec::new(),
                    tracked_points: None,
                }],
                joints: Some(crate::JointState { names: vec!["x".into()], positions: vec![f64::from(x0)] }),
            }
        };
        let mut b = RoadmapBuilder::new(options, PreprocessConfig::default()).unwrap();
        b.push(&(0..60).map(frame).collect::<Vec<_>>()).unwrap();
        b.finish("test", "test", BackgroundSet::default()).unwrap().0
    }

    #[test]
    fn neighbour_shift_is_the_differing_pixels_over_the_outline_and_caps_the_blurs_counted() {
        // Neighbours one pixel apart: the masks differ in 2 columns of 10 pixels, the
        // outline just outside the 10×10 block is 12² − 10² = 44 pixels, the view's
        // longer side 100: 20 / 44 / 100 for every inner node (the two end nodes' second
        // neighbour is two pixels away), so the median.
        let options = BuildOptions {
            metric: Metric::ImgL2,
            k: 2,
            dimension_blurs: vec![0.04, 0.08, 0.16],
            dimension_blur_cap: 25.0,
            dimension_uncounted: true,
            // The graph's own neighbourhoods (the block's one sweep is a video).
            dimension_window: DimensionWindow::Frames(0),
            ..BuildOptions::default()
        };
        let roadmap = sliding_block(options.clone());
        let d = roadmap.dimension().unwrap();
        let shift = d.neighbour_shift.unwrap();
        assert!((shift - 20.0 / 44.0 / 100.0).abs() < 1e-12, "{shift}");
        // 25 shifts = 0.114 of the view: 0.16 does not count; the estimate is read at the
        // widest blur that does, and is its DOF and scree.
        let counted: Vec<(f64, bool)> = d.scales.iter().map(|s| (s.blur.unwrap(), s.counted)).collect();
        assert_eq!(counted, vec![(0.04, true), (0.08, true), (0.16, false)]);
        assert_eq!(d.blur, Some(0.08));
        let decisive = &d.scales[1];
        assert_eq!((d.estimated_dof, &d.residual), (decisive.estimated_dof, &decisive.residual));
        // A cap below every blur: the finest still counts. No cap: all do.
        let tight = sliding_block(BuildOptions { dimension_blur_cap: 1.0, ..options.clone() });
        let flags: Vec<bool> = tight.dimension().unwrap().scales.iter().map(|s| s.counted).collect();
        assert_eq!(flags, vec![true, false, false]);
        assert_eq!(tight.dimension().unwrap().blur, Some(0.04));
        let open = sliding_block(BuildOptions { dimension_blur_cap: 0.0, ..options.clone() });
        assert!(open.dimension().unwrap().scales.iter().all(|s| s.counted));
        assert_eq!(open.dimension().unwrap().blur, Some(0.16));
        // Without the other blurs: the same estimate, from the one blur that decides (no
        // list of scales for a single one).
        let lean = sliding_block(BuildOptions { dimension_uncounted: false, ..options.clone() });
        let l = lean.dimension().unwrap();
        assert!(l.scales.is_empty(), "{:?}", l.scales);
        assert_eq!((l.estimated_dof, l.blur, &l.residual, l.mle), (d.estimated_dof, d.blur, &d.residual, d.mle));
        // Auto reads the block's sweep as a video: each point leaves out its own pass, the
        // frames up to half the distance of frames far apart (the block a few pixels
        // away), and the sweep still has one dimension.
        let auto = sliding_block(BuildOptions { dimension_window: DimensionWindow::Auto, ..options.clone() });
        let a = auto.dimension().unwrap();
        assert!(a.left_out_frames.is_some_and(|f| f > 2.0 && f < 20.0), "{:?}", a.left_out_frames);
        assert_eq!((a.estimated_dof, d.estimated_dof), (1, 1));
        assert_eq!(d.left_out_frames, None);
        // A window wider than the recording leaves no node outside: the graph's own
        // neighbourhoods are kept.
        let wide = sliding_block(BuildOptions { dimension_window: DimensionWindow::Frames(100), ..options.clone() });
        let wd = wide.dimension().unwrap();
        assert_eq!((wd.left_out_frames, &wd.residual), (None, &d.residual));
        // A window of 3 frames: each point leaves out 7 (fewer at the ends), the shift is
        // measured on the neighbours beyond them.
        let windowed = sliding_block(BuildOptions { dimension_window: DimensionWindow::Frames(3), ..options });
        let w = windowed.dimension().unwrap();
        let left_out = w.left_out_frames.unwrap();
        assert!(left_out > 6.0 && left_out <= 7.0, "{left_out}");
        assert!(w.neighbour_shift.unwrap() > 3.5 * shift, "{:?} vs {shift}", w.neighbour_shift);
        // The joint metric reads no images: no shift.
        let joint = sliding_block(BuildOptions { metric: Metric::Joint, k: 2, ..BuildOptions::default() });
        assert_eq!(joint.dimension().map(|d| d.neighbour_shift), Some(None));
    }

    #[test]
    fn a_roadmap_denser_than_the_reference_reads_neighbourhoods_of_a_subsample() {
        let options = BuildOptions {
            metric: Metric::ImgL2,
            k: 2,
            dimension_blurs: vec![0.04],
            dimension_window: DimensionWindow::Frames(0),
            ..BuildOptions::default()
        };
        let own = sliding_block(options.clone());
        let o = own.dimension().unwrap();
        assert_eq!(o.neighbours_among, None, "60 nodes are under the default reference");
        // A reference of 15 of the 60 nodes: each point's neighbours are the nearest of a
        // quarter of the blocks, about four pixels away instead of one; the sweep still has
        // one dimension, and the graph itself is not changed.
        let thinned = sliding_block(BuildOptions { dimension_reference_nodes: 15, ..options.clone() });
        let t = thinned.dimension().unwrap();
        assert_eq!(t.neighbours_among, Some(15));
        assert_eq!((t.estimated_dof, o.estimated_dof), (1, 1));
        let (shift, own_shift) = (t.neighbour_shift.unwrap(), o.neighbour_shift.unwrap());
        assert!(shift > 2.0 * own_shift, "{shift} against {own_shift}");
        assert_eq!(thinned.graph(), own.graph());
        // 0 and a reference at least the roadmap's size: the graph's own lists.
        for reference in [0, 60] {
            let same = sliding_block(BuildOptions { dimension_reference_nodes: reference, ..options.clone() });
            let s = same.dimension().unwrap();
            assert_eq!((s.neighbours_among, &s.residual), (None, &o.residual), "reference {reference}");
        }
    }
}

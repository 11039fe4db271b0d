//! The build: one pass over a source — background, preprocessing, features, the k-NN
//! graph, the dimension estimate — returning a complete roadmap (backgrounds inside).
//!
//! With [`Background::Median`] the background is estimated in the same pass: the first
//! frame sets are buffered (up to a memory bound), the median is taken over a
//! deterministic sample of them, and then they and the rest of the stream are
//! preprocessed. A recording whose frames fit the bound gets exactly the median of a
//! separate full pass; a larger one gets the median of its first frames.

use std::collections::BTreeMap;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vrm_core::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig, Preprocessor, ProcessedFrameSet};
use vrm_core::roadmap::{BuildOptions, Roadmap, RoadmapBuilder};
use vrm_core::{FrameSet, RgbImage};

use crate::error::PipelineError;
use crate::observer::{FrameSetsPreprocessed, Observer, RoadmapBuilt, Stage};
use crate::source::{FrameSetSource, SourceProgress};

/// Frame sets preprocessed per parallel batch.
pub const BATCH: usize = 256;

/// Default memory bound of the frames buffered for the same-pass median background.
pub const MEDIAN_BUFFER_BYTES: usize = 512 << 20;

/// Where the background models come from.
#[derive(Clone, Debug)]
pub enum Background {
    /// Given models (a recording of the empty scene, the simulator's empty scene).
    Models {
        /// The models, per camera.
        models: BackgroundSet,
        /// What they are, for the roadmap's parameters (e.g. `recording bg.mcap`).
        description: String,
    },
    /// The per-pixel median over the source itself, from the frames buffered in the
    /// same pass (at most `buffer_bytes` of pixels).
    Median {
        /// The memory bound of the buffer.
        buffer_bytes: usize,
    },
}

impl Background {
    /// The same-pass median with the default buffer.
    #[must_use]
    pub fn median() -> Self {
        Self::Median { buffer_bytes: MEDIAN_BUFFER_BYTES }
    }
}

/// How to build.
#[derive(Clone, Debug, Default)]
pub struct BuildConfig {
    /// The metric, k, projection and graph options.
    pub options: BuildOptions,
    /// Working resolution, foreground and link parameters.
    pub preprocess: PreprocessConfig,
}

/// Time per stage, milliseconds.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// Reading (the background recording, or the buffered frames) and estimating the
    /// background.
    pub background: f64,
    /// Reading and preprocessing the frame sets (features excluded).
    pub read_and_preprocess: f64,
    /// Storing foregrounds and extracting features.
    pub features: f64,
    /// The k-NN graph.
    pub knn: f64,
    /// The dimension estimate.
    pub dimension: f64,
    /// The whole build.
    pub total: f64,
}

/// What a build reports besides the roadmap.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BuildSummary {
    /// The source.
    pub source: String,
    /// The metric.
    pub metric: String,
    /// Neighbours per node.
    pub k: usize,
    /// Cameras in view order.
    pub cameras: Vec<String>,
    /// Nodes.
    pub nodes: usize,
    /// Edges.
    pub edges: usize,
    /// Connected components.
    pub components: usize,
    /// Nodes of the largest component.
    pub largest_component: usize,
    /// The estimated number of degrees of freedom.
    pub estimated_dof: Option<usize>,
    /// The maximum-likelihood (Levina–Bickel) dimension, the threshold-free second opinion.
    pub dimension_mle: Option<f64>,
    /// Local-PCA residual variance by dimension d = 1, 2, ... (the scree).
    pub residual_variance: Vec<f64>,
    /// The blur the scree was read at (σ as a fraction of each view's longer side).
    pub dimension_blur: Option<f64>,
    /// How far the robot's outline moves between neighbouring nodes (fraction of the
    /// view), which caps the blurs the estimate counts.
    pub dimension_neighbour_shift: Option<f64>,
    /// The frames each of the estimate's neighbourhoods left out on average, when they were
    /// taken outside each node's own stretch of the recording (a video,
    /// [`vrm_core::roadmap::DimensionWindow`]); `None` when they were the graph's own.
    pub dimension_left_out_frames: Option<f64>,
    /// The size of the random subsample the estimate's neighbourhoods were drawn from, on
    /// a roadmap denser than its reference
    /// ([`vrm_core::roadmap::BuildOptions::dimension_reference_nodes`]).
    pub dimension_neighbours_among: Option<usize>,
    /// The share of the k-NN lists' entries that are among the node's `k` frames before
    /// and after it in the recording ([`vrm_core::knn::KnnGraph::index_window_share`]):
    /// near 0 for independent poses, near 1 when a video's frames only find each other.
    pub temporal_neighbours: Option<f64>,
    /// How evenly the roadmap covers its space ([`vrm_core::knn::KnnGraph::coverage`],
    /// window `k` frames).
    pub coverage: Option<vrm_core::knn::Coverage>,
    /// Recall of an approximate graph; `None` when exact.
    pub recall: Option<f64>,
    /// Frame sets the source dropped (incomplete, unsynchronised).
    pub dropped_frame_sets: u64,
    /// Frame sets the same-pass median was taken over; `None` with given models.
    pub background_frame_sets: Option<usize>,
    /// Time per stage.
    pub timings_ms: StageTimings,
}

/// A built roadmap and its summary.
#[derive(Clone, Debug)]
pub struct BuiltRoadmap {
    /// The roadmap, complete (backgrounds inside).
    pub roadmap: Roadmap,
    /// What the build measured.
    pub summary: BuildSummary,
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

fn image_bytes(fs: &FrameSet) -> usize {
    fs.views.iter().map(|v| v.image.as_raw().len()).sum()
}

/// The per-pixel median of every frame of `source` per camera, at the source's
/// resolution (a recording of the empty scene).
pub fn median_background(source: &mut dyn FrameSetSource) -> Result<BackgroundSet, PipelineError> {
    let name = source.info().name.clone();
    let mut per_camera: BTreeMap<String, Vec<RgbImage>> = BTreeMap::new();
    while let Some(fs) = source.next_frame_set() {
        for view in fs?.views {
            per_camera.entry(view.camera).or_default().push(view.image);
        }
    }
    let mut set = BackgroundSet::new();
    for (camera, images) in per_camera {
        let model = BackgroundModel::median_of(&images)
            .map_err(PipelineError::preprocess(format!("{name}: camera {camera}")))?;
        if let Some(model) = model {
            set.insert(camera, model);
        }
    }
    if set.is_empty() {
        return Err(PipelineError::Background {
            source_name: name,
            what: "the background recording has no images".into(),
        });
    }
    Ok(set)
}

/// The next batch of up to [`BATCH`] frame sets (the buffered ones first) and the source's
/// progress after it; an empty batch at the end.
fn read_batch(
    source: &mut dyn FrameSetSource,
    pending: &mut std::vec::IntoIter<FrameSet>,
) -> Result<(Vec<FrameSet>, SourceProgress), PipelineError> {
    let mut batch: Vec<FrameSet> = Vec::with_capacity(BATCH);
    batch.extend(pending.by_ref().take(BATCH));
    while batch.len() < BATCH {
        match source.next_frame_set() {
            Some(fs) => batch.push(fs?),
            None => break,
        }
    }
    Ok((batch, source.progress()))
}

/// Builds the roadmap of `source` in one pass (see the [module docs](self)).
pub fn build_roadmap(
    source: &mut dyn FrameSetSource,
    background: Background,
    config: &BuildConfig,
    observer: &dyn Observer,
) -> Result<BuiltRoadmap, PipelineError> {
    let total = Instant::now();
    let name = source.info().name.clone();
    observer.source_opened(source.info());
    let build_err = |source_name: &str| {
        let source_name = source_name.to_owned();
        move |source| PipelineError::Build { source_name, source }
    };
    let mut builder =
        RoadmapBuilder::new(config.options.clone(), config.preprocess.clone()).map_err(build_err(&name))?;

    let started = Instant::now();
    observer.stage_started(Stage::Background);
    let (models, description, buffered) = match background {
        Background::Models { models, description } => (models, description, Vec::new()),
        Background::Median { buffer_bytes } => {
            let mut estimator = config.preprocess.background_estimator();
            let mut buffered = Vec::new();
            let mut bytes = 0usize;
            while bytes < buffer_bytes.max(1) {
                let Some(fs) = source.next_frame_set() else { break };
                let fs = fs?;
                estimator
                    .push(&fs)
                    .map_err(PipelineError::preprocess(format!("{name}: frame set at {} ns", fs.time_ns)))?;
                bytes += image_bytes(&fs);
                buffered.push(fs);
            }
            let set = estimator.finish();
            if set.is_empty() {
                return Err(PipelineError::Background {
                    source_name: name,
                    what: "no images to estimate a background from".into(),
                });
            }
            (set, "median".to_string(), buffered)
        }
    };
    let background_frame_sets = (description == "median").then_some(buffered.len());
    observer.stage_finished(Stage::Background);
    observer.background_ready(&models);
    let background_ms = ms(started);

    let started = Instant::now();
    observer.stage_started(Stage::Reading);
    // Reading overlaps preprocessing: while a batch is preprocessed and its features
    // extracted (in parallel), the next one is read (decoded) on another rayon worker. The
    // batches, and the order of everything the builder and the observer see, are those
    // of reading and processing one batch after the other.
    let mut pending = buffered.into_iter();
    let mut next = read_batch(source, &mut pending)?;
    // JPEG cameras (their quality is known from the first images read) get a foreground
    // threshold above the codec's error; the roadmap records their quality, so that its
    // queries and obstacle images are thresholded alike. A quality the configuration gives
    // is kept.
    let mut preprocess = config.preprocess.clone();
    for (camera, quality) in source.camera_jpeg_quality() {
        preprocess.jpeg_quality.entry(camera).or_insert(quality);
    }
    if preprocess != config.preprocess {
        builder = RoadmapBuilder::new(config.options.clone(), preprocess.clone()).map_err(build_err(&name))?;
    }
    // Each camera's images at the size the source received them (a JPEG decoded at its
    // working size still came from, and is thresholded as, a camera of its encoded size).
    let pre = Preprocessor::with_camera_sizes(preprocess, models.clone(), &source.camera_sizes())
        .map_err(PipelineError::preprocess(format!("{name}: the background models")))?;
    let mut index = 0u64;
    while !next.0.is_empty() {
        let (batch, progress) = next;
        let (read, processed) = rayon::join(
            || read_batch(source, &mut pending),
            || -> Result<Vec<ProcessedFrameSet>, PipelineError> {
                let processed = batch
                    .par_iter()
                    .map(|fs| {
                        pre.process(fs)
                            .map_err(PipelineError::preprocess(format!("{name}: frame set at {} ns", fs.time_ns)))
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                builder.push(&processed).map_err(build_err(&name))?;
                Ok(processed)
            },
        );
        let processed = processed?;
        observer.frame_sets_preprocessed(&FrameSetsPreprocessed {
            first_index: index,
            raw: &batch,
            processed: &processed,
            progress,
        });
        index += batch.len() as u64;
        next = read?;
    }
    observer.stage_finished(Stage::Reading);
    let read_ms = ms(started);

    observer.stage_started(Stage::Graph);
    let built = builder.finish(&name, &description, models);
    observer.stage_finished(Stage::Graph);
    let (mut roadmap, report) = built.map_err(build_err(&name))?;
    // The encoded size of each camera's images, where the source knows it (JPEG decoded at a
    // reduced scale); the builder took it from the background models.
    let sizes = source.camera_sizes();
    for (camera, &(w, h)) in &sizes {
        roadmap.set_source_size(camera, [w, h]);
    }
    let components = roadmap.graph().connected_components();
    let t = &report.timings;
    let summary = BuildSummary {
        source: name,
        metric: config.options.metric.to_string(),
        k: config.options.k,
        cameras: roadmap.params().cameras.iter().map(|c| c.name.clone()).collect(),
        nodes: roadmap.len(),
        edges: roadmap.graph().edge_count(),
        components: components.count,
        largest_component: components.sizes().into_iter().max().unwrap_or(0),
        estimated_dof: roadmap.dimension().map(|d| d.estimated_dof),
        dimension_mle: roadmap.dimension().and_then(|d| d.mle),
        residual_variance: roadmap.dimension().map(|d| d.residual.clone()).unwrap_or_default(),
        dimension_blur: roadmap.dimension().and_then(|d| d.blur),
        dimension_neighbour_shift: roadmap.dimension().and_then(|d| d.neighbour_shift),
        dimension_left_out_frames: roadmap.dimension().and_then(|d| d.left_out_frames),
        dimension_neighbours_among: roadmap.dimension().and_then(|d| d.neighbours_among),
        temporal_neighbours: roadmap.graph().index_window_share(config.options.k),
        coverage: roadmap.graph().coverage(config.options.k),
        recall: report.recall,
        dropped_frame_sets: source.dropped(),
        background_frame_sets,
        timings_ms: StageTimings {
            background: background_ms,
            // The features are extracted while the frames stream in.
            read_and_preprocess: (read_ms - t.features_ms).max(0.0),
            features: t.features_ms,
            knn: t.knn_ms,
            dimension: t.dimension_ms,
            total: ms(total),
        },
    };
    observer.roadmap_built(&RoadmapBuilt { roadmap: &roadmap, summary: &summary });
    Ok(BuiltRoadmap { roadmap, summary })
}

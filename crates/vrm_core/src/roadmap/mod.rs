//! The Visual Roadmap, one module per job:
//!
//! - [`model`](Roadmap): the roadmap itself: nodes, per-view foreground stores
//!   ([`ViewStore`], [`TrackedStore`]), the metric's features, the k-NN graph, the
//!   estimated number of degrees of freedom and the build parameters. Its parts are
//!   private (read through accessors); a roadmap comes only from the builder, a file or
//!   the checked [`Roadmap::from_parts`], so every one has one entry per node in each
//!   part.
//! - building ([`RoadmapBuilder`]): [`ProcessedFrameSet`](crate::preprocess::ProcessedFrameSet)s
//!   → the metric's features (see [`crate::features::metrics`]) → the symmetric k-NN graph
//!   → the dimension estimate; failures are [`BuildError`]s.
//! - queries ([`Roadmap::query_features`], [`Roadmap::nearest`]): a start, goal or IK
//!   frame set featured as the nodes were, and its nearest nodes; failures are
//!   [`QueryError`]s.
//! - insertion ([`Roadmap::insert`], or [`Roadmap::prepare_insert`] beside the roadmap
//!   then [`Roadmap::apply_insert`]): growing the roadmap without rebuilding it.
//! - the file: [`Roadmap::save`] / [`Roadmap::load`] / [`Roadmap::open`] encode the
//!   roadmap as sections ([`sections`](Roadmap::to_sections)) of the versioned,
//!   checksummed, atomically written container of [`file`](mod@file).

mod build;
pub mod codec;
pub mod file;
mod insert;
mod model;
mod query;
mod sections;
mod store;

pub use build::{
    BuildError, BuildOptions, BuildReport, BuildTimings, DimensionWindow, RoadmapBuilder, DEFAULT_DIMENSION_BLUR_CAP,
    DEFAULT_DIMENSION_REFERENCE_NODES, RECALL_SAMPLE, VIDEO_TEMPORAL_SHARE,
};
pub use file::{RoadmapFileError, Section};
pub use insert::PreparedInsertion;
pub use model::{
    BuildParams, CameraView, DimensionEstimate, DimensionScale, InconsistentRoadmap, Node, Roadmap, RoadmapParts,
    TrackedStore, ViewStore, FORMAT_VERSION,
};
pub use query::{QueryError, QueryFeatures, GRAPH_SEARCH_BEAM, GRAPH_SEARCH_MIN_NODES};

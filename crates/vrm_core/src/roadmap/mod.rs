//! The Visual Roadmap: building it from preprocessed frame sets and keeping it in a file.
//!
//! - [`RoadmapBuilder`] takes [`ProcessedFrameSet`](crate::preprocess::ProcessedFrameSet)s
//!   and builds a [`Roadmap`]: nodes, per-view foregrounds (bit-packed masks and the
//!   colours under them), the metric's features, the symmetric k-NN graph and the
//!   estimated number of degrees of freedom.
//! - [`Roadmap::save`] / [`Roadmap::load`] use the versioned, checksummed, atomically
//!   written container of [`file`](mod@file).

mod build;
pub mod codec;
pub mod file;
mod model;

pub use build::{
    BuildError, BuildOptions, BuildReport, BuildTimings, PreparedInsertion, QueryFeatures, RoadmapBuilder,
    RECALL_SAMPLE,
};
pub use file::{RoadmapFileError, Section};
pub use model::{BuildParams, CameraView, DimensionEstimate, Node, Roadmap, TrackedStore, ViewStore, FORMAT_VERSION};

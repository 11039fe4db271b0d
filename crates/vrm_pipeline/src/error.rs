//! The pipeline's errors. Each keeps its cause (`#[source]`), and names the file, frame
//! set, camera or field at fault.

use vrm_core::plan::PlanError;
use vrm_core::preprocess::PreprocessError;
use vrm_core::roadmap::{BuildError, QueryError, RoadmapFileError};

/// A source could not deliver a frame set (the cause names the file and the record).
#[derive(Debug, thiserror::Error)]
#[error("reading {source_name}")]
pub struct SourceError {
    /// The source (file path, simulated scenario, key expression).
    pub source_name: String,
    /// Why.
    #[source]
    pub cause: Box<dyn std::error::Error + Send + Sync>,
}

impl SourceError {
    /// A failure of `source_name` because of `cause`.
    pub fn new(source_name: impl Into<String>, cause: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> Self {
        Self { source_name: source_name.into(), cause: cause.into() }
    }
}

/// Errors of the pipeline. Not finding a path is a
/// [`PlanStatus`](vrm_core::plan::PlanStatus), not an error.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A source failed.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// A frame set could not be preprocessed.
    #[error("{what}")]
    Preprocess {
        /// Which frame set or image (`file: frame set at T ns`, `start`, ...).
        what: String,
        /// Why.
        #[source]
        source: PreprocessError,
    },
    /// Building the roadmap failed.
    #[error("building the roadmap of {source_name}")]
    Build {
        /// The source.
        source_name: String,
        /// Why.
        #[source]
        source: BuildError,
    },
    /// A query (start, goal, IK image) does not fit the roadmap.
    #[error("{what}")]
    Query {
        /// Which query.
        what: String,
        /// Why.
        #[source]
        source: QueryError,
    },
    /// Planning inputs do not fit the roadmap.
    #[error("{what}")]
    Plan {
        /// What was being done.
        what: String,
        /// Why.
        #[source]
        source: PlanError,
    },
    /// A roadmap file could not be read or written.
    #[error(transparent)]
    RoadmapFile(#[from] RoadmapFileError),
    /// A roadmap without the background models its queries are preprocessed with.
    #[error("{roadmap}: the roadmap holds no background models to preprocess queries with; rebuild it with this vrm")]
    NoBackgrounds {
        /// The roadmap (file or description).
        roadmap: String,
    },
    /// No background could be estimated or read.
    #[error("{source_name}: {what}")]
    Background {
        /// The source.
        source_name: String,
        /// What is wrong.
        what: String,
    },
    /// An image set lacks one of the roadmap's cameras.
    #[error("{what}: no image of camera {camera} (it has {})", if have.is_empty() { "none".to_string() } else { have.join(", ") })]
    MissingCamera {
        /// Which image set.
        what: String,
        /// The roadmap camera.
        camera: String,
        /// The cameras it has.
        have: Vec<String>,
    },
    /// A source has fewer frame sets than the one asked for.
    #[error("{source_name}: has {count} frame sets, no frame set {index}")]
    FrameSetIndex {
        /// The source.
        source_name: String,
        /// The index asked for.
        index: usize,
        /// Frame sets it has.
        count: usize,
    },
    /// An unknown local planner name.
    #[error("unknown local planner {name:?} (auto, {})", vrm_core::plan::VALIDATOR_NAMES.join(", "))]
    UnknownPlanner {
        /// The name.
        name: String,
    },
    /// A joint named as limited that the roadmap does not have.
    #[error("limited joints: the roadmap has no joint {joint:?} (its joints: {})", if have.is_empty() { "none".to_string() } else { have.join(", ") })]
    UnknownJoint {
        /// The name.
        joint: String,
        /// The roadmap's joints.
        have: Vec<String>,
    },
    /// A request or option is invalid.
    #[error("{0}")]
    Invalid(String),
    /// An image of a wire request could not be decoded.
    #[error("image of camera {camera}")]
    WireImage {
        /// The camera.
        camera: String,
        /// Why.
        #[source]
        source: vrm_mcap::decode::DecodeError,
    },
}

impl PipelineError {
    /// A [`PipelineError::Plan`] for `what`.
    pub fn plan(what: impl Into<String>) -> impl FnOnce(PlanError) -> Self {
        let what = what.into();
        move |source| Self::Plan { what, source }
    }

    /// A [`PipelineError::Preprocess`] for `what`.
    pub fn preprocess(what: impl Into<String>) -> impl FnOnce(PreprocessError) -> Self {
        let what = what.into();
        move |source| Self::Preprocess { what, source }
    }
}

//! The evaluation's error type.

/// Why an evaluation could not be run. Each variant's message says what failed; its
/// cause, where there is one, is its [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// An option is out of its range.
    #[error("{option}: {reason}")]
    Option {
        /// The option (its field in the evaluation's options).
        option: &'static str,
        /// What it must be.
        reason: String,
    },
    /// A local planner the experiment does not know.
    #[error("unknown local planner {name:?} ({known})")]
    UnknownPlanner {
        /// The name asked for.
        name: String,
        /// The names it knows, comma-separated.
        known: String,
    },
    /// The scenario has no obstacles to plan around.
    #[error("scenario {scenario}: has no obstacles to plan around")]
    NoObstacles {
        /// The scenario's name.
        scenario: String,
    },
    /// The scenario does not suit the experiment.
    #[error("scenario {scenario}: {reason}")]
    Scenario {
        /// The scenario's name.
        scenario: String,
        /// Why it does not suit.
        reason: String,
    },
    /// Too few free poses among the samples drawn.
    #[error("scenario {scenario}: only {found} free poses in {drawn} samples ({wanted} wanted)")]
    FreePoses {
        /// The scenario's name.
        scenario: String,
        /// Free poses found.
        found: usize,
        /// Poses wanted.
        wanted: usize,
        /// Poses drawn.
        drawn: usize,
    },
    /// A roadmap node without joint states, which the ground truth needs.
    #[error("roadmap node {node} has no joints")]
    MissingJoints {
        /// The node.
        node: usize,
    },
    /// The simulator failed (scenario, rendering, reference grid).
    #[error(transparent)]
    Sim(#[from] vrm_sim::SimError),
    /// The pipeline failed (build, obstacles, queries, IK).
    #[error(transparent)]
    Pipeline(Box<vrm_pipeline::PipelineError>),
    /// A simulated camera's image could not be encoded as its recording would be.
    #[error("camera {camera}: encoding its image")]
    Encode {
        /// The camera.
        camera: String,
        /// Why.
        #[source]
        source: vrm_mcap::EncodeError,
    },
    /// A simulated camera's encoded image could not be decoded as `vrm build` does.
    #[error("camera {camera}: decoding its JPEG")]
    Decode {
        /// The camera.
        camera: String,
        /// Why.
        #[source]
        source: vrm_mcap::decode::DecodeError,
    },
    /// A query pose's images could not be preprocessed.
    #[error("query pose {pose}")]
    Preprocess {
        /// The pose.
        pose: usize,
        /// Why.
        #[source]
        source: vrm_core::preprocess::PreprocessError,
    },
    /// A local planner failed on an edge, or could not be made for the roadmap.
    #[error("local planner {planner}{}", edge.map_or_else(String::new, |(u, v)| format!(": edge ({u}, {v})")))]
    Planner {
        /// The local planner.
        planner: String,
        /// The edge, when one failed.
        edge: Option<(usize, usize)>,
        /// Why.
        #[source]
        source: Box<vrm_core::plan::PlanError>,
    },
    /// Planning a start/goal pair failed.
    #[error(transparent)]
    Plan(Box<vrm_core::plan::PlanError>),
    /// A numerical step (an eigen-decomposition) failed.
    #[error("{what}")]
    Numeric {
        /// The step.
        what: &'static str,
        /// Why.
        #[source]
        source: vrm_core::dimension::DimensionError,
    },
    /// The roadmap's graph does not join the nodes an experiment embeds.
    #[error("the roadmap's graph is not connected: node {node} does not reach every embedded node")]
    NotConnected {
        /// A node that does not reach the others.
        node: usize,
    },
    /// Rank correlation had too few pairs or constant distances.
    #[error("Spearman: fewer than two pairs or constant distances")]
    Spearman,
}

impl From<vrm_pipeline::PipelineError> for EvalError {
    fn from(e: vrm_pipeline::PipelineError) -> Self {
        Self::Pipeline(Box::new(e))
    }
}

impl From<vrm_core::plan::PlanError> for EvalError {
    fn from(e: vrm_core::plan::PlanError) -> Self {
        Self::Plan(Box::new(e))
    }
}

impl EvalError {
    /// An [`EvalError::Option`].
    pub(crate) fn option(option: &'static str, reason: impl Into<String>) -> Self {
        Self::Option { option, reason: reason.into() }
    }
}

/// `Err(EvalError::option(..))` unless `ok`.
pub(crate) fn ensure(ok: bool, option: &'static str, reason: &str) -> Result<(), EvalError> {
    if ok {
        Ok(())
    } else {
        Err(EvalError::option(option, reason))
    }
}

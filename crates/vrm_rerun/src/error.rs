//! The crate's error type.

/// Errors of logging to Rerun. Each names what was being logged or opened.
#[derive(Debug, thiserror::Error)]
pub enum RerunError {
    /// Logging one entity failed (serialisation or a closed stream).
    #[error("logging {entity} to Rerun")]
    Log {
        /// The entity path.
        entity: String,
        /// Rerun's error.
        #[source]
        source: rerun::RecordingStreamError,
    },
    /// Opening the output (file, viewer process, gRPC connection) failed.
    #[error("opening the Rerun output {output}")]
    Open {
        /// What was being opened: the file path, `spawned viewer` or the URL.
        output: String,
        /// Rerun's error.
        #[source]
        source: rerun::RecordingStreamError,
    },
    /// Sending the blueprint (the viewer layout) failed.
    #[error("sending the Rerun blueprint")]
    Blueprint(#[source] rerun::RecordingStreamError),
    /// Flushing the stream at the end failed: the output may be incomplete.
    #[error("flushing the Rerun stream")]
    Flush(#[source] rerun::sink::SinkFlushError),
    /// The data to log does not fit the roadmap (another node or view count).
    #[error("{what}: expected {expected}, got {actual}")]
    Shape {
        /// Which input.
        what: &'static str,
        /// What the roadmap has.
        expected: usize,
        /// What was given.
        actual: usize,
    },
    /// A choice of the command line that this roadmap cannot follow (e.g. colouring by a
    /// joint it did not record).
    #[error("{0}")]
    Choice(String),
    /// A path names a node the roadmap does not have.
    #[error("path step {step}: node {node} is not in the roadmap ({nodes} nodes)")]
    PathNode {
        /// Index in the path.
        step: usize,
        /// The node.
        node: usize,
        /// Nodes in the roadmap.
        nodes: usize,
    },
}

/// Wraps a logging error with its entity path.
pub(crate) fn log_err(entity: &str) -> impl FnOnce(rerun::RecordingStreamError) -> RerunError + '_ {
    move |source| RerunError::Log { entity: entity.to_owned(), source }
}

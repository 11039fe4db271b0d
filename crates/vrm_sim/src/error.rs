//! The simulator's error type.

/// Errors of scenario loading, validation and simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// `Scenario::builtin` was given a name it does not know.
    #[error("unknown scenario `{name}`; known scenarios: {known}")]
    UnknownScenario {
        /// The name asked for.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// A scenario file could not be read.
    #[error("cannot read scenario file {path}")]
    Io {
        /// The file.
        path: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// The scenario is not valid TOML or does not match the scenario format; the message
    /// carries toml's line and column.
    #[error("invalid scenario {origin}: {message}")]
    Toml {
        /// The file (or builtin name) the text came from.
        origin: String,
        /// toml's message, with line and column.
        message: String,
    },
    /// A field has a value that cannot be simulated.
    #[error("invalid scenario {origin}: field `{field}`: {message}")]
    Invalid {
        /// The file (or builtin name) the scenario came from.
        origin: String,
        /// Dotted path of the field, e.g. `robot.links[1].length`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A camera sees no robot pixel in any of the sampled configurations.
    #[error(
        "invalid scenario {origin}: camera `{camera}` sees nothing of the robot in {samples} sampled configurations (check its pose, look-at and field of view)"
    )]
    CameraSeesNothing {
        /// The file (or builtin name) the scenario came from.
        origin: String,
        /// The camera's name.
        camera: String,
        /// How many configurations were tried.
        samples: usize,
    },
    /// No collision-free configuration was found against the scenario's obstacles.
    #[error("scenario {origin}: no collision-free configuration found in {attempts} attempts")]
    NoFreeConfiguration {
        /// The file (or builtin name) the scenario came from.
        origin: String,
        /// Attempts made.
        attempts: usize,
    },
    /// A sample count of zero was asked for.
    #[error("the number of samples must be at least 1")]
    ZeroSamples,
}

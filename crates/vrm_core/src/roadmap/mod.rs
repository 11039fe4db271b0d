//! The Visual Roadmap as a file: nodes, masks, features, graph and build parameters.
//!
//! [`file`] is the container (versioned, checksummed, atomic); the roadmap's own sections
//! are encoded on top of it.

pub mod file;

pub use file::{RoadmapFileError, Section};

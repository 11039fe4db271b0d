//! # vrm_core — the Visual Roadmap's algorithms
//!
//! The data every stage shares and the algorithms of the paper
//! *Visual Generalized Coordinates*: no IO framework, no async, no CLI.
//!
//! Key types:
//! - [`RgbImage`]: a decoded camera image (8-bit RGB, row-major).
//! - [`BitMask`]: a bit-packed binary mask (robot foreground or obstacle), rows word-aligned.
//! - [`FrameSet`]: one [`View`] per camera at one instant, with optional [`JointState`] and
//!   [`TrackedPoint`]s.
//!
//! Where things are:
//! - [`features`]: feature extraction per metric; [`features::metrics`] holds the
//!   [`RoadmapMetric`](features::RoadmapMetric) trait, one file per metric and the
//!   registry behind [`Metric`](features::Metric).
//! - [`knn`]: the exact blocked L2 k-NN kernel (GEMM), brute force, re-ranking, NN-descent,
//!   the symmetric graph and its incremental growth.
//! - [`roadmap`]: the model ([`Roadmap`](roadmap::Roadmap)), the builder, queries,
//!   insertion and the file, one module each.
//! - [`preprocess`], [`dimension`], [`search`], [`plan`], [`ik`]: preprocessing, the
//!   intrinsic dimension, graph search, planning and visual inverse kinematics.
//! - [`embed`]: the graph laid out in 3-D by its geodesics (landmark Isomap), for display.
//!
//! # Adding a metric
//! One file under `features/metrics/` implementing
//! [`RoadmapMetric`](features::RoadmapMetric) (its [`FeatureForm`](features::FeatureForm)
//! chooses the k-NN path: L2 vectors take the GEMM kernel, other vector distances brute
//! force, point sets are re-ranked from a declared embedding), its `mod` line, and one
//! line in [`features::metrics::registry`]; the builder, insertion and queries need no
//! change. The test-only `rp-l1` metric (`features/metrics/rp_l1.rs`) is the template,
//! test included; ARCHITECTURE.md ("Adding a metric") walks through it.
//!
//! # Adding a local planner
//! One file under `plan/local/` implementing [`MotionValidator`](plan::MotionValidator):
//! its `swept` fills the caller's buffers in place (the every-view rule of the default
//! `is_safe` does the rest; draw with [`plan::raster`], allocate nothing per edge), its
//! `mod` and `pub use` lines, and its name in [`validator_by_name`](plan::validator_by_name).
//! The module docs of [`plan::local`] have a test template; ARCHITECTURE.md ("Adding a
//! local planner") lists the tests it joins, among them the allocation count of
//! `tests/swept_allocations.rs`.
//!
//! ```
//! use vrm_core::{BitMask, RgbImage};
//!
//! let mut image = RgbImage::new(4, 4);
//! image.put(1, 2, [255, 0, 0]);
//! let robot = BitMask::from_fn(4, 4, |x, y| image.get(x, y) != Some([0, 0, 0]));
//! let obstacle = BitMask::from_fn(4, 4, |x, _| x == 1);
//! assert!(robot.overlaps(&obstacle));
//! assert_eq!(robot.count(), 1);
//! ```

pub mod dimension;
pub mod embed;
pub mod features;
pub mod frame;
pub mod ik;
pub mod image;
pub mod knn;
pub mod mask;
pub mod plan;
pub mod preprocess;
pub mod roadmap;
pub mod search;
pub mod union_find;

pub use frame::{FrameSet, JointState, TrackedPoint, View};
pub use image::RgbImage;
pub use mask::BitMask;

/// Errors of the core algorithms.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// Pixel data does not match the stated image size.
    #[error("image data for {width}x{height} RGB needs {expected} bytes, got {actual}")]
    ImageSize {
        /// Stated width.
        width: u32,
        /// Stated height.
        height: u32,
        /// Bytes needed.
        expected: usize,
        /// Bytes given.
        actual: usize,
    },
}

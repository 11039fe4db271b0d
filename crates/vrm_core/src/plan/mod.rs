//! Motion planning on the Visual Roadmap, split as in OMPL:
//!
//! - [`validity`]: the validity checker. [`ObstacleSet`] holds one obstacle mask per
//!   view; [`ValidityChecker`] gives every node a [`NodeStatus`] in `O(n)` and updates
//!   it incrementally when the obstacles change. A node **collides iff its mask
//!   overlaps the obstacle in every view** (the Visual Collision Theorem per camera: one
//!   camera that sees the robot miss the obstacle proves the pose free); an empty
//!   obstacle view therefore means nothing collides.
//! - [`local`]: motion validators (the paper's local planners) behind
//!   [`MotionValidator`]: [`NoneValidator`], [`Lts`], [`Itp`], [`Jnst`], and
//!   [`FnValidator`] for a closure from outside (the simulator's gold standard). An edge
//!   is **unsafe only if its swept image overlaps the obstacle in every view**.
//! - [`link_shape`]: [`LinkShape`], what a view's links segmented by colour show of a
//!   pose (read by start and goal images and by [`VisualItp`]).
//! - [`raster`]: the pixel geometry the validators draw with: thick segments
//!   ([`draw_segment`]), grown convex hulls ([`fill_hull`]), the distance transform.
//! - [`pose`]: [`PoseImage`], a start or goal image attached to its nearest nodes; its
//!   attachment edges are checked by the same validators.
//! - [`search`]: the [`Planner`]: lazy (LazyPRM, default) or eager edge validation,
//!   start and goal attached to roadmap nodes, a [`PlanStatus`] (not finding a path is a
//!   status, not an error).
//!
//! ```
//! use vrm_core::plan::{draw_segment, edge_is_safe, masks_collide, ObstacleSet};
//! use vrm_core::BitMask;
//!
//! // Two 8x8 views; the obstacle is column 4 in view 0 and row 4 in view 1.
//! let obstacles = ObstacleSet::from_masks(vec![
//!     BitMask::from_fn(8, 8, |x, _| x == 4),
//!     BitMask::from_fn(8, 8, |_, y| y == 4),
//! ]);
//! // A pose overlapping the obstacle in view 0 only is free: view 1 proves it.
//! let pose = vec![BitMask::from_fn(8, 8, |x, y| x == 4 && y == 0), BitMask::from_fn(8, 8, |x, y| x == 0 && y == 0)];
//! assert!(!masks_collide(&pose, &obstacles));
//! // Overlapping in both views, it collides.
//! let pose = vec![BitMask::from_fn(8, 8, |x, y| x == 4 && y == 0), BitMask::from_fn(8, 8, |x, y| x == 0 && y == 4)];
//! assert!(masks_collide(&pose, &obstacles));
//!
//! // A swept image: a segment from pixel (0, 0) to pixel (7, 0) crosses column 4 in
//! // view 0, and in view 1 the motion stays on row 0: the edge is safe.
//! let mut swept = vec![BitMask::new(8, 8), BitMask::new(8, 8)];
//! for m in &mut swept {
//!     draw_segment(m, [0.5, 0.5], [7.5, 0.5], 0.5);
//! }
//! assert!(swept[0].get(4, 0) && !swept[0].get(4, 1));
//! assert!(edge_is_safe(&swept, &obstacles));
//! ```

pub mod link_shape;
pub mod local;
pub mod pose;
pub mod raster;
pub mod search;
pub mod validity;

#[cfg(test)]
mod tests;

pub use local::{
    check_node, draw_segment, edge_is_safe, fill_hull, link_shapes, roadmap_supports, robot_half_width,
    safest_validator, safest_validator_name, swept_buffers, validator_by_name, validator_names, FnValidator, Itp, Jnst,
    JointLimitGuard, JointSegment, LinkShape, LocalPlannerEntry, Lts, MotionValidator, NoneValidator, SweepOptions,
    ValidatorChoice, ViewVeto, VisualItp, AUTO_VALIDATOR, LOCAL_PLANNERS, VALIDATOR_NAMES,
};
pub use pose::PoseImage;
pub use search::{EdgeCache, Endpoint, Plan, PlanStatus, PlanTimings, Planner, Query, Terminal, Validation};
pub use validity::{
    check_nodes, masks_collide, NodeBoxes, NodeStatus, ObstacleSet, PixelBox, UpdateReport, ValidityChecker,
};

/// Errors of planning: inputs that do not fit the roadmap. Not finding a path is a
/// [`PlanStatus`], not an error.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// A list of masks has the wrong number of views.
    #[error("{what}: {actual} views, the roadmap has {expected}")]
    ViewCount {
        /// What was given.
        what: &'static str,
        /// Views of the roadmap.
        expected: usize,
        /// Views given.
        actual: usize,
    },
    /// A mask does not have its camera's size.
    #[error("camera {camera}: mask is {}x{}, the view is {}x{}", actual.0, actual.1, expected.0, expected.1)]
    MaskSize {
        /// The camera.
        camera: String,
        /// The view's `(width, height)`.
        expected: (u32, u32),
        /// The mask's `(width, height)`.
        actual: (u32, u32),
    },
    /// A node index is out of range.
    #[error("node {node} out of range: the roadmap has {len} nodes")]
    NodeOutOfRange {
        /// The node.
        node: usize,
        /// Nodes of the roadmap.
        len: usize,
    },
    /// A per-node list has the wrong length.
    #[error("{what}: {actual} entries for {expected} nodes")]
    Length {
        /// What was given.
        what: &'static str,
        /// Nodes of the roadmap.
        expected: usize,
        /// Entries given.
        actual: usize,
    },
    /// An attachment edge weight is negative or not finite.
    #[error("attachment to node {node}: weight {weight} is not a finite non-negative number")]
    Weight {
        /// The node.
        node: usize,
        /// The weight.
        weight: f32,
    },
    /// Roadmap data read on first use (a mapped file's colours) fail their checksum.
    #[error(transparent)]
    RoadmapFile(#[from] crate::roadmap::RoadmapFileError),
    /// A validator needs data the roadmap does not have.
    #[error("local planner {validator} needs {what}, which the roadmap does not have")]
    Missing {
        /// The validator.
        validator: &'static str,
        /// What is missing.
        what: &'static str,
    },
    /// The validator decides without a swept image.
    #[error("local planner {validator} has no swept image")]
    NoSweptImage {
        /// The validator.
        validator: String,
    },
    /// Computing Shi-Tomasi features failed.
    #[error("Shi-Tomasi features")]
    Features(#[source] crate::features::FeatureError),
    /// Segmenting a node's links (for per-link features) failed.
    #[error("link segmentation")]
    Links(#[source] crate::preprocess::PreprocessError),
    /// A swept buffer and a node's mask do not have the same size (fails closed: the
    /// edge is not judged on an empty sweep).
    #[error("camera {camera}: swept buffer of {expected} words, node mask of {actual}")]
    MaskWords {
        /// The camera.
        camera: String,
        /// Words of the buffer.
        expected: usize,
        /// Words of the mask.
        actual: usize,
    },
    /// A query frame set has no image of one of the roadmap's cameras.
    #[error("the frame set at {time_ns} ns has no image of camera {camera}")]
    MissingView {
        /// The roadmap camera without an image.
        camera: String,
        /// The frame set's time.
        time_ns: i64,
    },
}

//! [`NoneValidator`]: no local planner, the edge's endpoints only.

use super::{check_node, start_swept, MotionValidator};
use crate::plan::pose::PoseImage;
use crate::plan::validity::{node_collides_in_place, ObstacleSet};
use crate::plan::PlanError;
use crate::roadmap::Roadmap;
use crate::BitMask;

/// No local planner: the edge's endpoints only.
///
/// Its swept image is `u ∪ v`, but [`is_safe`](MotionValidator::is_safe) checks the two
/// endpoints *one at a time* (each against the node rule): the endpoints of an edge the
/// planner considers are already free, so `NoneValidator` never rejects an edge between
/// free nodes. (The union `u ∪ v` itself may overlap the obstacle in every view when
/// `u` and `v` are freed by different cameras, so testing the union would reject some
/// of those edges.)
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoneValidator;

impl MotionValidator for NoneValidator {
    fn name(&self) -> &str {
        "none"
    }

    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
        start_swept(roadmap, u, v, out)
    }

    fn is_safe(&self, roadmap: &Roadmap, obstacles: &ObstacleSet, u: usize, v: usize) -> Result<bool, PlanError> {
        check_node(roadmap, u)?;
        check_node(roadmap, v)?;
        Ok(!node_collides_in_place(roadmap, obstacles, u) && !node_collides_in_place(roadmap, obstacles, v))
    }

    /// Attachment edges are not checked either (the pose has its own status, and the
    /// planner attaches only to free nodes).
    fn pose_edge_is_safe(
        &self,
        roadmap: &Roadmap,
        _obstacles: &ObstacleSet,
        _pose: &PoseImage,
        node: usize,
    ) -> Result<bool, PlanError> {
        check_node(roadmap, node)?;
        Ok(true)
    }
}

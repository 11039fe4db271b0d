//! [`JointLimitGuard`]: rejects the edges a limited joint makes the long way round, and
//! asks its inner validator about the others.

use super::{check_node, MotionValidator};
use crate::plan::pose::PoseImage;
use crate::plan::validity::ObstacleSet;
use crate::plan::PlanError;
use crate::roadmap::Roadmap;
use crate::BitMask;

/// Joints with limits, declared by the user (a URDF's `<limit>` tags, no geometry):
/// such a joint moves between two poses along the straight line between its values,
/// never the other way round. An image shows a revolute joint only modulo a full turn,
/// so when two poses differ by more than half a turn in a limited joint, the motion the
/// images suggest (the short way) is not the one the robot makes (the long way, inside
/// its limits): no image validator can vouch for that edge. [`JointLimitGuard`] rejects
/// it and asks its inner validator about every other edge.
pub struct JointLimitGuard<'a> {
    inner: &'a dyn MotionValidator,
    limited: Vec<bool>,
}

impl<'a> JointLimitGuard<'a> {
    /// Guards `inner` with `limited[j]` = joint `j` (the roadmap's joint order) has limits.
    #[must_use]
    pub fn new(inner: &'a dyn MotionValidator, limited: Vec<bool>) -> Self {
        Self { inner, limited }
    }

    /// True when the joint motion from `a` to `b` is the one the images show: every
    /// limited joint moves less than half a turn. Unknown joints pass.
    #[must_use]
    pub fn moves_the_short_way(&self, a: Option<&[f64]>, b: Option<&[f64]>) -> bool {
        let (Some(a), Some(b)) = (a, b) else {
            return true;
        };
        a.iter().zip(b).zip(&self.limited).all(|((x, y), &limited)| !limited || (x - y).abs() <= std::f64::consts::PI)
    }
}

impl MotionValidator for JointLimitGuard<'_> {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
        self.inner.swept(roadmap, u, v, out)
    }

    fn is_safe(&self, roadmap: &Roadmap, obstacles: &ObstacleSet, u: usize, v: usize) -> Result<bool, PlanError> {
        check_node(roadmap, u)?;
        check_node(roadmap, v)?;
        let joints = |i: usize| roadmap.nodes()[i].joints.as_deref();
        if !self.moves_the_short_way(joints(u), joints(v)) {
            return Ok(false);
        }
        self.inner.is_safe(roadmap, obstacles, u, v)
    }

    fn refuses_cheaply(&self, roadmap: &Roadmap, obstacles: &ObstacleSet, u: usize, v: usize) -> bool {
        if check_node(roadmap, u).is_err() || check_node(roadmap, v).is_err() {
            return false;
        }
        let joints = |i: usize| roadmap.nodes()[i].joints.as_deref();
        !self.moves_the_short_way(joints(u), joints(v)) || self.inner.refuses_cheaply(roadmap, obstacles, u, v)
    }

    fn swept_to_pose(
        &self,
        roadmap: &Roadmap,
        pose: &PoseImage,
        node: usize,
        out: &mut [BitMask],
    ) -> Result<(), PlanError> {
        self.inner.swept_to_pose(roadmap, pose, node, out)
    }

    fn pose_edge_is_safe(
        &self,
        roadmap: &Roadmap,
        obstacles: &ObstacleSet,
        pose: &PoseImage,
        node: usize,
    ) -> Result<bool, PlanError> {
        check_node(roadmap, node)?;
        if !self.moves_the_short_way(pose.joints.as_deref(), roadmap.nodes()[node].joints.as_deref()) {
            return Ok(false);
        }
        self.inner.pose_edge_is_safe(roadmap, obstacles, pose, node)
    }
}

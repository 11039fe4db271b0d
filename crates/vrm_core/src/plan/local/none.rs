//! [`NoneValidator`]: no local planner, the edge's endpoints only.

use super::{check_node, start_swept, MotionValidator};
use crate::plan::pose::PoseImage;
use crate::plan::validity::ObstacleSet;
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
        Ok(!node_collides(roadmap, obstacles, u) && !node_collides(roadmap, obstacles, v))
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

/// True when node `i`'s masks (read in place) collide with `obstacles` under the
/// multi-view rule, as [`masks_collide`] decides for copies of them; obstacles that do not
/// fit the roadmap's views collide (the conservative answer, as there).
fn node_collides(roadmap: &Roadmap, obstacles: &ObstacleSet, i: usize) -> bool {
    let fits = obstacles.len() == roadmap.views().len()
        && obstacles
            .masks()
            .iter()
            .zip(roadmap.views())
            .all(|(o, v)| (o.width(), o.height()) == (v.width(), v.height()));
    if !fits {
        return true;
    }
    if obstacles.is_clear() {
        return false;
    }
    roadmap.views().iter().zip(obstacles.masks()).enumerate().all(|(v, (view, o))| {
        let Some(b) = obstacles.bounding_box(v) else {
            return false;
        };
        let wpr = o.words_per_row() as usize;
        let (w0, w1) = (b.x0 as usize / 64, b.x1 as usize / 64);
        let (a, ob) = (view.mask_words(i), o.words());
        (b.y0 as usize..=b.y1 as usize).any(|y| {
            let r = y * wpr;
            match (a.get(r + w0..=r + w1), ob.get(r + w0..=r + w1)) {
                (Some(ra), Some(rb)) => ra.iter().zip(rb).any(|(x, z)| x & z != 0),
                _ => false,
            }
        })
    })
}

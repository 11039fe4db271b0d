//! [`Lts`]: interpolation on the local tangent space, by superimposition of the masks of
//! the edge's ends and their common neighbours.

use super::{check_node, mask_error, start_pose_swept, start_swept, MotionValidator};
use crate::plan::pose::PoseImage;
use crate::plan::PlanError;
use crate::roadmap::Roadmap;
use crate::BitMask;

/// Interpolation on the local tangent space, by the paper's superimposition shortcut:
/// an image interpolated on the tangent space of `X^(u,v)` is a weighted sum of its
/// images, so for collision it suffices to test the union of the masks of
/// `X^(u,v) = {u, v} ∪ (N(u) ∩ N(v))`, `N` the neighbour lists of the symmetric graph.
/// Common neighbours that collide themselves are included (the test is conservative).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Lts;

impl Lts {
    /// `X^(u,v)`: `u`, `v`, then their common neighbours ascending.
    #[must_use]
    pub fn support(roadmap: &Roadmap, u: usize, v: usize) -> Vec<usize> {
        let mut out = vec![u, v];
        if u >= roadmap.graph().len() || v >= roadmap.graph().len() {
            return out;
        }
        let Ok(()) = Self::for_each_common_neighbor(roadmap, u, v, |q| {
            out.push(q);
            Ok::<(), std::convert::Infallible>(())
        });
        out
    }

    /// Calls `f` with each common neighbour of `u` and `v` other than themselves,
    /// ascending (one merge of the two sorted neighbour lists, no allocation).
    fn for_each_common_neighbor<E>(
        roadmap: &Roadmap,
        u: usize,
        v: usize,
        mut f: impl FnMut(usize) -> Result<(), E>,
    ) -> Result<(), E> {
        let (a, b) = (roadmap.graph().neighbors(u), roadmap.graph().neighbors(v));
        let (mut i, mut j) = (0, 0);
        while i < a.len() && j < b.len() {
            match a[i].cmp(&b[j]) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    let q = a[i] as usize;
                    if q != u && q != v {
                        f(q)?;
                    }
                    i += 1;
                    j += 1;
                }
            }
        }
        Ok(())
    }
}

impl MotionValidator for Lts {
    fn name(&self) -> &str {
        "lts"
    }

    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
        start_swept(roadmap, u, v, out)?;
        // The common neighbours of `X^(u,v)` (as `support`), merged in place.
        Self::for_each_common_neighbor(roadmap, u, v, |q| or_node_masks(roadmap, std::iter::once(q), out))
    }

    /// The pose's neighbourhood is the nodes it is attached to, so `X^(pose, node)` is
    /// `{pose, node}` plus the attached nodes that are neighbours of `node`.
    fn swept_to_pose(
        &self,
        roadmap: &Roadmap,
        pose: &PoseImage,
        node: usize,
        out: &mut [BitMask],
    ) -> Result<(), PlanError> {
        start_pose_swept(roadmap, pose, node, out)?;
        let neighbours: &[u32] = if node < roadmap.graph().len() { roadmap.graph().neighbors(node) } else { &[] };
        let common =
            pose.near.iter().map(|&(q, _)| q).filter(|&q| q != node && neighbours.binary_search(&(q as u32)).is_ok());
        or_node_masks(roadmap, common, out)
    }
}

/// ORs the masks of `nodes` into `out`, view by view, in place; a node out of range is
/// an error (every node is checked before any is ORed). `nodes` is walked once per view
/// and once for the checks, so that nothing is collected per edge.
fn or_node_masks(
    roadmap: &Roadmap,
    nodes: impl Iterator<Item = usize> + Clone,
    out: &mut [BitMask],
) -> Result<(), PlanError> {
    for q in nodes.clone() {
        check_node(roadmap, q)?;
    }
    for (v_index, (m, view)) in out.iter_mut().zip(roadmap.views()).enumerate() {
        for q in nodes.clone() {
            m.or_words(view.mask_words(q)).map_err(|e| mask_error(roadmap, v_index, e))?;
        }
    }
    Ok(())
}

//! [`JointSegment`]: the stored images along an edge's segment in joint space.

use std::f64::consts::{PI, TAU};
use std::sync::OnceLock;

use super::{check_node, start_pose_swept, start_swept, MotionValidator};
use crate::features::circular_distance;
use crate::plan::pose::PoseImage;
use crate::plan::raster::fill_all;
use crate::plan::PlanError;
use crate::roadmap::Roadmap;
use crate::BitMask;

/// Largest number of moving joints the grid index handles (3^d cells are visited per
/// lookup); a roadmap with more is searched by brute force.
const GRID_MAX_DIMS: usize = 8;

/// Where a point of a segment has no node within the radius, the larger radii (multiples of
/// it) tried in turn before the sweep is the whole image: a sparse spot of the recording
/// is judged from the nearest poses seen around it rather than refused outright.
const FALLBACK_RADII: [f64; 2] = [1.5, 2.0];

/// Growth of the roadmap past which a kept joint index is rebuilt with the radius of the
/// grown roadmap (below it, new nodes are added to the index and the radius is kept: the
/// density it follows changes by less than this).
const RADIUS_REGROWTH: f64 = 1.25;

/// Nodes of the roadmap whose neighbour distances set the radius (a deterministic stride
/// over the nodes; more nodes than this give the same median to a few percent).
const RADIUS_SAMPLE: usize = 256;

/// The motion between two poses whose joint positions are known, judged from the
/// recording's own images of the poses along it.
///
/// A robot moving from `u` to `v` passes through the joint positions on the segment
/// between `q_u` and `q_v` (each joint the short way round; declared joint limits are
/// [`JointLimitGuard`](super::JointLimitGuard)'s). The roadmap holds images of poses near
/// that segment: the swept image is `u ∪ v` plus the masks of every node within
/// [`radius`](Self::radius) (joint space, radians) of a point of the segment, the points
/// [`step`](Self::step) radii apart. When a point of the segment has no node within the
/// radius, nothing was seen of the robot there and the sweep is the whole image (the
/// edge is refused in every view that sees an obstacle).
///
/// This is the local tangent space test ([`Lts`](super::Lts)) with the neighbourhood
/// taken where the robot really goes (in joint space) rather than where the images are
/// near: an image metric may join poses far apart in joint space (a 3-D arm's mirror
/// poses, a link hidden in one view) whose common image neighbours say nothing of the
/// motion between them. It needs joint states on every node (real recordings usually
/// have them: `/joint_states`); no tracked points, link colours or calibration.
///
/// The radius is [`radius_factor`](Self::radius_factor) times the roadmap's joint
/// spacing: the median, over sampled nodes, of the distance to the `2 d`-th nearest other
/// node (`d` the number of joints that move in the recording), so it follows the
/// roadmap's density. Joints that never move are ignored. Start and goal images use their
/// recorded joints, else those of the node they are nearest to.
///
/// Near an end whose image is known (a node, or a start or goal with recorded joints) the
/// neighbourhood is [`end_factor`](Self::end_factor) times the distance to that end rather
/// than the radius: the robot a little way along the segment looks like the end's image,
/// which is in the sweep, and the poses a radius to the side of the end are not on the
/// motion. A start beside an obstacle is then attached to the nodes it moves away from the
/// obstacle to, not refused because a node a radius behind it collides; the balls still
/// cover the whole segment (each reaches back to the end), so a motion towards the
/// obstacle takes in the colliding nodes on its way.
#[derive(Debug, Default)]
pub struct JointSegment {
    /// The neighbourhood radius as a multiple of the roadmap's joint spacing.
    pub radius_factor: f64,
    /// The distance between consecutive points of the segment, as a multiple of the radius.
    pub step: f64,
    /// Near an end whose image is known (a node, a pose with recorded joints), the
    /// neighbourhood radius as a multiple of the distance to that end (0: the full radius
    /// everywhere, as on roadmaps of more moving joints than the grid index handles).
    pub end_factor: f64,
    /// The radius in radians instead of one derived from the roadmap.
    fixed_radius: Option<f64>,
    index: OnceLock<Option<JointIndex>>,
}

impl Clone for JointSegment {
    fn clone(&self) -> Self {
        Self {
            end_factor: self.end_factor,
            fixed_radius: self.fixed_radius,
            ..Self::new(self.radius_factor, self.step)
        }
    }
}

impl JointSegment {
    /// Default [`radius_factor`](Self::radius_factor).
    pub const RADIUS_FACTOR: f64 = 1.0;
    /// Default [`step`](Self::step).
    pub const STEP: f64 = 0.5;
    /// Default [`end_factor`](Self::end_factor).
    pub const END_FACTOR: f64 = 1.5;

    /// A validator with the given radius factor and step; its joint index is built from the
    /// roadmap on first use.
    #[must_use]
    pub fn new(radius_factor: f64, step: f64) -> Self {
        Self { radius_factor, step, end_factor: Self::END_FACTOR, fixed_radius: None, index: OnceLock::new() }
    }

    /// This validator with the neighbourhood radius `radius` (radians) on every roadmap,
    /// instead of [`radius_factor`](Self::radius_factor) times the roadmap's spacing.
    #[must_use]
    pub fn with_radius(self, radius: f64) -> Self {
        Self { fixed_radius: Some(radius), index: OnceLock::new(), ..self }
    }

    /// This validator with [`end_factor`](Self::end_factor) `factor`.
    #[must_use]
    pub fn with_end_factor(self, factor: f64) -> Self {
        Self { end_factor: factor, ..self }
    }

    /// The neighbourhood radius on `roadmap`, radians; `None` when a node has no joints.
    pub fn radius(&self, roadmap: &Roadmap) -> Option<f64> {
        self.index(roadmap).map(|i| i.radius)
    }

    fn index(&self, roadmap: &Roadmap) -> Option<&JointIndex> {
        self.index.get_or_init(|| JointIndex::new(roadmap, self.radius_factor, self.fixed_radius)).as_ref()
    }

    fn index_or_error(&self, roadmap: &Roadmap) -> Result<&JointIndex, PlanError> {
        self.index(roadmap).ok_or(PlanError::Missing { validator: "jseg", what: "joint states on every node" })
    }

    /// ORs into `out` the masks of the nodes along the segment `a → b` (full joint
    /// vectors in the roadmap's joint order); false when a point of it has no node near.
    /// `known` says which ends are poses whose own images are already in `out`: near such
    /// an end the neighbourhood shrinks to [`end_factor`](Self::end_factor) times the
    /// distance to it (the robot there differs little from the image seen at the end), and
    /// a point with no node that near is covered by the end's image.
    fn sweep(
        &self,
        roadmap: &Roadmap,
        index: &JointIndex,
        a: &[f64],
        b: &[f64],
        known: [bool; 2],
        out: &mut [BitMask],
    ) -> bool {
        let d = index.dims.len();
        let mut pa = [0.0f64; GRID_MAX_DIMS];
        let mut diff = [0.0f64; GRID_MAX_DIMS];
        let mut p = [0.0f64; GRID_MAX_DIMS];
        let mut len2 = 0.0;
        for (k, &j) in index.dims.iter().enumerate().take(GRID_MAX_DIMS) {
            let (x, y) = (a.get(j).copied().unwrap_or(0.0), b.get(j).copied().unwrap_or(0.0));
            pa[k] = wrap(x);
            diff[k] = wrap(y - x);
            len2 += diff[k] * diff[k];
        }
        if d > GRID_MAX_DIMS {
            return self.sweep_brute(roadmap, index, a, b, out);
        }
        let spacing = (index.radius * self.step.max(1e-3)).max(1e-9);
        let len = len2.sqrt();
        let steps = (len / spacing).ceil().max(1.0) as usize;
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            for k in 0..d {
                p[k] = wrap(pa[k] + t * diff[k]);
            }
            let to_known = [t * len, (1.0 - t) * len]
                .into_iter()
                .zip(known)
                .filter_map(|(dist, k)| k.then_some(dist))
                .fold(f64::INFINITY, f64::min);
            let near = self.end_factor * to_known;
            if self.end_factor > 0.0 && near < index.radius {
                index.for_each_within(&p[..d], near, &mut |node| or_node(roadmap, node, out));
            } else if !index.for_each_near(&p[..d], |node| or_node(roadmap, node, out)) {
                return false;
            }
        }
        true
    }

    /// [`sweep`](Self::sweep) for more moving joints than the grid handles.
    fn sweep_brute(&self, roadmap: &Roadmap, index: &JointIndex, a: &[f64], b: &[f64], out: &mut [BitMask]) -> bool {
        let d = index.dims.len();
        let diff = |k: usize| {
            let j = index.dims[k];
            wrap(b.get(j).copied().unwrap_or(0.0) - a.get(j).copied().unwrap_or(0.0))
        };
        let len = (0..d).map(|k| diff(k).powi(2)).sum::<f64>().sqrt();
        let spacing = (index.radius * self.step.max(1e-3)).max(1e-9);
        let steps = (len / spacing).ceil().max(1.0) as usize;
        let r2 = index.radius * index.radius;
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let mut any = false;
            for node in 0..index.len() {
                let q = index.point(node);
                let dist2: f64 = (0..d)
                    .map(|k| {
                        let j = index.dims[k];
                        wrap(a.get(j).copied().unwrap_or(0.0) + t * diff(k) - q[k]).powi(2)
                    })
                    .sum();
                if dist2 <= r2 {
                    any = true;
                    or_node(roadmap, node, out);
                }
            }
            if !any {
                return false;
            }
        }
        true
    }
}

/// ORs node `node`'s masks into `out` (sizes were checked by `start_swept`).
fn or_node(roadmap: &Roadmap, node: usize, out: &mut [BitMask]) {
    for (m, view) in out.iter_mut().zip(roadmap.views()) {
        // The buffers and the masks were checked to have one size: an error here cannot
        // happen, and ignoring it only leaves the sweep smaller by a node it could not read.
        let _ = m.or_words(view.mask_words(node));
    }
}

/// Every mask set: the sweep when the motion is unknown.
fn fill(out: &mut [BitMask]) {
    for m in out {
        fill_all(m);
    }
}

impl MotionValidator for JointSegment {
    fn warm(&self, roadmap: &Roadmap) {
        let _ = self.index(roadmap);
    }

    /// New nodes join the joint index (the radius kept) until the roadmap has grown by a
    /// quarter since the radius was measured; then the index is rebuilt on next use.
    fn roadmap_grew(&mut self, roadmap: &Roadmap) -> bool {
        let keep = match self.index.get_mut() {
            None => return true,
            Some(None) => false,
            Some(Some(index)) => {
                (roadmap.len() as f64) < index.measured_on as f64 * RADIUS_REGROWTH && index.extend(roadmap)
            }
        };
        if !keep {
            self.index = OnceLock::new();
        }
        true
    }

    fn name(&self) -> &str {
        "jseg"
    }

    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
        start_swept(roadmap, u, v, out)?;
        let index = self.index_or_error(roadmap)?;
        let (Some(a), Some(b)) = (roadmap.nodes()[u].joints.as_deref(), roadmap.nodes()[v].joints.as_deref()) else {
            return Err(PlanError::Missing { validator: "jseg", what: "joint states on every node" });
        };
        if !self.sweep(roadmap, index, a, b, [true, true], out) {
            fill(out);
        }
        Ok(())
    }

    fn swept_to_pose(
        &self,
        roadmap: &Roadmap,
        pose: &PoseImage,
        node: usize,
        out: &mut [BitMask],
    ) -> Result<(), PlanError> {
        start_pose_swept(roadmap, pose, node, out)?;
        let index = self.index_or_error(roadmap)?;
        let Some(b) = roadmap.nodes()[node].joints.as_deref() else {
            return Err(PlanError::Missing { validator: "jseg", what: "joint states on every node" });
        };
        let recorded = pose.joints.as_deref().filter(|q| q.len() == roadmap.joint_names().len());
        let nearest = pose.near.first().and_then(|&(n, _)| roadmap.nodes().get(n)).and_then(|n| n.joints.as_deref());
        let Some(a) = recorded.or(nearest) else {
            fill(out);
            return Ok(());
        };
        if recorded.is_none() {
            check_node(roadmap, pose.near[0].0)?;
            or_node(roadmap, pose.near[0].0, out);
        }
        if !self.sweep(roadmap, index, a, b, [recorded.is_some(), true], out) {
            fill(out);
        }
        Ok(())
    }
}

/// `x` wrapped into `[-π, π)`.
fn wrap(x: f64) -> f64 {
    (x + PI).rem_euclid(TAU) - PI
}

/// The nodes' moving joints, wrapped into `[-π, π)`, in a uniform grid of cells at least
/// one radius wide (periodic in every joint), so the nodes within the radius of a point
/// are in its cell and the adjacent ones.
#[derive(Debug)]
struct JointIndex {
    /// The joints that move (indices into the roadmap's joint order).
    dims: Vec<usize>,
    /// `len × dims` wrapped positions, node-major.
    points: Vec<f64>,
    radius: f64,
    /// Cells per joint (the grid spans `[-π, π)` in each).
    cells: usize,
    /// `(cell key, node)`, sorted.
    keys: Vec<(u64, u32)>,
    /// Keys of nodes added since (sorted), merged into `keys` once they are an eighth of them.
    recent: Vec<(u64, u32)>,
    /// Nodes the radius was measured on.
    measured_on: usize,
}

impl JointIndex {
    fn new(roadmap: &Roadmap, radius_factor: f64, fixed_radius: Option<f64>) -> Option<Self> {
        let joints: Vec<&[f64]> = roadmap.nodes().iter().map(|n| n.joints.as_deref()).collect::<Option<_>>()?;
        let first = *joints.first()?;
        if first.is_empty() || joints.iter().any(|q| q.len() != first.len()) {
            return None;
        }
        let dims: Vec<usize> =
            (0..first.len()).filter(|&j| joints.iter().any(|q| circular_distance(q[j], first[j]) > 1e-9)).collect();
        let d = dims.len().max(1);
        let points: Vec<f64> = joints.iter().flat_map(|q| dims.iter().map(|&j| wrap(q[j]))).collect();
        let mut index = Self {
            dims,
            points,
            radius: 0.0,
            cells: 1,
            keys: Vec::new(),
            recent: Vec::new(),
            measured_on: joints.len(),
        };
        index.radius = match fixed_radius {
            Some(r) => r,
            None => index.spacing(2 * d) * radius_factor.max(1e-6),
        };
        if index.dims.is_empty() || index.radius <= 0.0 || !index.radius.is_finite() {
            // Nothing moves, or every node at one pose: any point within any radius.
            index.radius = index.radius.max(1e-6);
        }
        if index.dims.len() <= GRID_MAX_DIMS {
            index.cells = ((TAU / index.radius).floor() as usize).clamp(1, 1 << 16);
            let cells = index.cells as u64;
            if cells.checked_pow(index.dims.len() as u32).is_some() {
                index.keys = (0..index.len()).map(|n| (index.key(index.point(n)), n as u32)).collect();
                index.keys.sort_unstable();
            }
        }
        Some(index)
    }

    fn len(&self) -> usize {
        self.points.len() / self.dims.len().max(1)
    }

    /// Adds the nodes of `roadmap` past the indexed ones; false when the index cannot hold
    /// them as a rebuild would (a node without the joints, or moving a joint that no
    /// indexed node moves), and leaves it unchanged then.
    fn extend(&mut self, roadmap: &Roadmap) -> bool {
        let nodes = roadmap.nodes();
        let (from, d) = (self.len(), self.dims.len());
        if nodes.len() < from || d == 0 {
            return nodes.len() == from;
        }
        let Some(first) = nodes.first().and_then(|n| n.joints.as_deref()) else {
            return false;
        };
        let mut points = Vec::with_capacity((nodes.len() - from) * d);
        for node in &nodes[from..] {
            let Some(q) = node.joints.as_deref().filter(|q| q.len() == first.len()) else {
                return false;
            };
            let still = (0..q.len()).filter(|j| !self.dims.contains(j));
            if still.into_iter().any(|j| circular_distance(q[j], first[j]) > 1e-9) {
                return false;
            }
            points.extend(self.dims.iter().map(|&j| wrap(q[j])));
        }
        self.points.extend(points);
        if !self.keys.is_empty() {
            let mut added: Vec<(u64, u32)> = (from..self.len()).map(|n| (self.key(self.point(n)), n as u32)).collect();
            added.sort_unstable();
            merge_sorted(&mut self.recent, &added);
            if self.recent.len() > self.keys.len() / 8 {
                let recent = std::mem::take(&mut self.recent);
                merge_sorted(&mut self.keys, &recent);
            }
        }
        true
    }

    fn point(&self, node: usize) -> &[f64] {
        let d = self.dims.len();
        &self.points[node * d..(node + 1) * d]
    }

    fn cell(&self, x: f64) -> usize {
        (((x + PI) / TAU * self.cells as f64).floor() as usize).min(self.cells - 1)
    }

    fn key(&self, p: &[f64]) -> u64 {
        p.iter().rev().fold(0u64, |key, &x| key * self.cells as u64 + self.cell(x) as u64)
    }

    /// The median over sampled nodes of the distance to the `m`-th nearest other node (each
    /// sampled node's `m` nearest kept while its pass over the nodes runs; the samples in
    /// parallel).
    fn spacing(&self, m: usize) -> f64 {
        use rayon::prelude::*;
        let n = self.len();
        if n < 2 || self.dims.is_empty() {
            return 0.0;
        }
        let m = m.clamp(1, n - 1);
        let stride = n.div_ceil(RADIUS_SAMPLE).max(1);
        let samples: Vec<usize> = (0..n).step_by(stride).collect();
        let mut medians: Vec<f64> = samples
            .into_par_iter()
            .map(|i| {
                let p = self.point(i);
                // The `m` least squared distances so far, ascending.
                let mut best = vec![f64::INFINITY; m];
                for j in (0..n).filter(|&j| j != i) {
                    let d = distance2(p, self.point(j));
                    if d < best[m - 1] {
                        let at = best.partition_point(|&b| b <= d);
                        best.pop();
                        best.insert(at, d);
                    }
                }
                best[m - 1].sqrt()
            })
            .collect();
        let mid = medians.len() / 2;
        let (_, median, _) = medians.select_nth_unstable_by(mid, f64::total_cmp);
        *median
    }

    /// Calls `f` with every node within the radius of `p` (wrapped, the moving joints'), or
    /// where there is none, within the smallest of [`FALLBACK_RADII`] times the radius that
    /// has one; false when none of them has a node.
    fn for_each_near(&self, p: &[f64], mut f: impl FnMut(usize)) -> bool {
        std::iter::once(1.0).chain(FALLBACK_RADII).any(|scale| self.for_each_within(p, scale * self.radius, &mut f))
    }

    /// Calls `f` with every node within `radius` of `p`; false when there is none.
    fn for_each_within(&self, p: &[f64], radius: f64, f: &mut impl FnMut(usize)) -> bool {
        let d = self.dims.len();
        let r2 = radius * radius;
        let mut any = false;
        if self.keys.is_empty() {
            for node in 0..self.len() {
                if distance2(p, self.point(node)) <= r2 {
                    any = true;
                    f(node);
                }
            }
            return any;
        }
        // The cells c - reach ..= c + reach of each joint, `reach` cells covering the radius
        // (every cell when that is all of them).
        let width = TAU / self.cells as f64;
        let reach = ((radius / width).ceil() as usize).max(1);
        let all = 2 * reach + 1 >= self.cells;
        let span = if all { self.cells } else { 2 * reach + 1 };
        let mut centre = [0usize; GRID_MAX_DIMS];
        for k in 0..d {
            centre[k] = self.cell(p[k]);
        }
        let mut offset = [0usize; GRID_MAX_DIMS];
        let combos = span.pow(d as u32);
        for _ in 0..combos {
            let mut key = 0u64;
            for k in (0..d).rev() {
                let c = if all { offset[k] } else { (centre[k] + self.cells + offset[k] - reach) % self.cells };
                key = key * self.cells as u64 + c as u64;
            }
            for keys in [&self.keys, &self.recent] {
                let lo = keys.partition_point(|&(k, _)| k < key);
                for &(k, node) in &keys[lo..] {
                    if k != key {
                        break;
                    }
                    if distance2(p, self.point(node as usize)) <= r2 {
                        any = true;
                        f(node as usize);
                    }
                }
            }
            for o in offset.iter_mut().take(d) {
                *o += 1;
                if *o < span {
                    break;
                }
                *o = 0;
            }
        }
        any
    }
}

/// Squared Euclidean distance of two joint vectors wrapped into `[-π, π)`, each joint the
/// short way (their difference lies in `(-2π, 2π)`, so one turn added or taken wraps it).
fn distance2(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let d = x - y;
            let d = if d >= PI {
                d - TAU
            } else if d < -PI {
                d + TAU
            } else {
                d
            };
            d * d
        })
        .sum()
}

/// Merges the sorted `b` into the sorted `a` in place, from the back: one pass, no sort
/// and no allocation beyond `a`'s growth.
fn merge_sorted<T: Ord + Copy>(a: &mut Vec<T>, b: &[T]) {
    let (mut i, mut j) = (a.len(), b.len());
    a.extend_from_slice(b);
    let mut w = a.len();
    while j > 0 {
        w -= 1;
        if i > 0 && a[i - 1] > b[j - 1] {
            a[w] = a[i - 1];
            i -= 1;
        } else {
            a[w] = b[j - 1];
            j -= 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warming_builds_the_joint_index() {
        let roadmap = crate::plan::tests::joint_roadmap(&[0.0, 0.1, 0.2, 0.3]);
        let v = JointSegment::new(JointSegment::RADIUS_FACTOR, JointSegment::STEP);
        assert!(v.index.get().is_none());
        v.warm(&roadmap);
        assert!(v.index.get().is_some_and(Option::is_some));
    }

    #[test]
    fn merging_sorted_keys_equals_sorting_them_together() {
        for (la, lb, seed) in [(0, 5, 1u64), (7, 0, 2), (40, 13, 3), (13, 40, 4), (200, 200, 5)] {
            let mut state = seed;
            let mut next = || {
                state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                (state >> 40, (state >> 8) as u32)
            };
            let mut a: Vec<(u64, u32)> = (0..la).map(|_| next()).collect();
            let mut b: Vec<(u64, u32)> = (0..lb).map(|_| next()).collect();
            a.sort_unstable();
            b.sort_unstable();
            let mut want = [a.clone(), b.clone()].concat();
            want.sort_unstable();
            merge_sorted(&mut a, &b);
            assert_eq!(a, want, "{la} + {lb}");
        }
    }
}

//! The validity checker: which roadmap nodes collide with the obstacles.
//!
//! # The multi-view rule
//! By the Visual Collision Theorem, a pose whose image misses the obstacle's image in
//! *one* camera is free, whatever the other cameras see. So a node **collides iff its
//! mask overlaps the obstacle mask in every view** (a single-view roadmap: in that view).
//! An obstacle view with an empty mask sees no obstacle: nothing can overlap it, so with
//! such a view nothing collides at all (that camera proves every pose free). A roadmap
//! without views has nothing to test and nothing collides.
//!
//! # Cost
//! A full check ([`check_nodes`]) is `O(n)`: per node and view, the AND of the mask words
//! restricted to the obstacle's bounding rows and word columns, in parallel, without
//! allocating per node. [`ValidityChecker::update`] rechecks only the nodes whose mask
//! bounding box ([`NodeBoxes`]) touches the changed part of the obstacle in at least one
//! view; every other node overlaps the new obstacle exactly as it overlapped the old one
//! in every view, so its status cannot change, and the result equals a full recheck.

use rayon::prelude::*;

use super::PlanError;
use crate::roadmap::Roadmap;
use crate::BitMask;

/// An inclusive pixel rectangle `x0..=x1 × y0..=y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelBox {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// Last column (inclusive).
    pub x1: u32,
    /// Last row (inclusive).
    pub y1: u32,
}

impl PixelBox {
    /// True when the two rectangles share a pixel.
    #[must_use]
    pub fn intersects(&self, other: &Self) -> bool {
        self.x0 <= other.x1 && other.x0 <= self.x1 && self.y0 <= other.y1 && other.y0 <= self.y1
    }

    /// The pixels the two rectangles share, or `None` when they share none.
    #[must_use]
    pub fn intersection(&self, other: &Self) -> Option<Self> {
        self.intersects(other).then(|| Self {
            x0: self.x0.max(other.x0),
            y0: self.y0.max(other.y0),
            x1: self.x1.min(other.x1),
            y1: self.y1.min(other.y1),
        })
    }

    /// The smallest rectangle containing both.
    #[must_use]
    pub fn union(&self, other: &Self) -> Self {
        Self {
            x0: self.x0.min(other.x0),
            y0: self.y0.min(other.y0),
            x1: self.x1.max(other.x1),
            y1: self.y1.max(other.y1),
        }
    }

    /// The bounding box of the set bits of packed mask words (`words_per_row` words per
    /// row, as [`BitMask`]), or `None` when no bit is set.
    #[must_use]
    pub fn of_words(words: &[u64], words_per_row: usize) -> Option<Self> {
        if words_per_row == 0 {
            return None;
        }
        let mut b: Option<Self> = None;
        for (y, row) in words.chunks_exact(words_per_row).enumerate() {
            for (wi, &word) in row.iter().enumerate() {
                if word == 0 {
                    continue;
                }
                let base = wi as u32 * 64;
                let lo = base + word.trailing_zeros();
                let hi = base + 63 - word.leading_zeros();
                let y = y as u32;
                b = Some(match b {
                    None => Self { x0: lo, y0: y, x1: hi, y1: y },
                    Some(p) => Self { x0: p.x0.min(lo), y0: p.y0, x1: p.x1.max(hi), y1: y },
                });
            }
        }
        b
    }

    /// The bounding box of `mask`'s set bits.
    #[must_use]
    pub fn of_mask(mask: &BitMask) -> Option<Self> {
        Self::of_words(mask.words(), mask.words_per_row() as usize)
    }
}

/// True when the packed masks `a` and `b` (`words_per_row` words per row) share a set bit
/// inside `bbox` (rows `y0..=y1`, word columns `x0/64..=x1/64`).
#[inline]
fn overlaps_in(a: &[u64], b: &[u64], words_per_row: usize, bbox: &PixelBox) -> bool {
    let (w0, w1) = (bbox.x0 as usize / 64, bbox.x1 as usize / 64);
    for y in bbox.y0 as usize..=bbox.y1 as usize {
        let r = y * words_per_row;
        let (Some(ra), Some(rb)) = (a.get(r + w0..=r + w1), b.get(r + w0..=r + w1)) else {
            return false;
        };
        if ra.iter().zip(rb).any(|(x, y)| x & y != 0) {
            return true;
        }
    }
    false
}

/// One obstacle mask per roadmap view (the same sizes as the view), each with its
/// bounding box.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ObstacleSet {
    masks: Vec<BitMask>,
    boxes: Vec<Option<PixelBox>>,
}

impl ObstacleSet {
    /// Obstacle masks, one per view in the roadmap's view order; the sizes are not
    /// checked against a roadmap (see [`for_roadmap`](Self::for_roadmap)).
    #[must_use]
    pub fn from_masks(masks: Vec<BitMask>) -> Self {
        let boxes = masks.iter().map(PixelBox::of_mask).collect();
        Self { masks, boxes }
    }

    /// Obstacle masks for `roadmap`: one per view, each of its view's size; the error
    /// names the camera whose mask does not fit.
    pub fn for_roadmap(roadmap: &Roadmap, masks: Vec<BitMask>) -> Result<Self, PlanError> {
        check_masks(roadmap, &masks)?;
        Ok(Self::from_masks(masks))
    }

    /// No obstacle in any view of `roadmap` (every node is free).
    #[must_use]
    pub fn empty(roadmap: &Roadmap) -> Self {
        Self::from_masks(roadmap.views().iter().map(|v| BitMask::new(v.width(), v.height())).collect())
    }

    /// Number of views.
    #[must_use]
    pub fn len(&self) -> usize {
        self.masks.len()
    }

    /// True when there is no view.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.masks.is_empty()
    }

    /// The masks, in view order.
    #[must_use]
    pub fn masks(&self) -> &[BitMask] {
        &self.masks
    }

    /// The bounding box of view `v`'s obstacle (`None` when that view sees none, or
    /// `v` is out of range).
    #[must_use]
    pub fn bounding_box(&self, v: usize) -> Option<PixelBox> {
        self.boxes.get(v).copied().flatten()
    }

    /// True when some view sees no obstacle (or there is no view): then nothing collides.
    #[must_use]
    pub fn is_clear(&self) -> bool {
        self.boxes.iter().any(Option::is_none) || self.masks.is_empty()
    }

    /// Per view, the bounding box of the pixels that differ between `self` and `other`
    /// (`None` where the view did not change).
    pub fn changed_region(&self, other: &Self) -> Result<Vec<Option<PixelBox>>, PlanError> {
        if self.masks.len() != other.masks.len() {
            return Err(PlanError::ViewCount {
                what: "obstacle update",
                expected: self.masks.len(),
                actual: other.masks.len(),
            });
        }
        self.masks
            .iter()
            .zip(&other.masks)
            .enumerate()
            .map(|(v, (a, b))| {
                if (a.width(), a.height()) != (b.width(), b.height()) {
                    return Err(PlanError::MaskSize {
                        camera: format!("view {v}"),
                        expected: (a.width(), a.height()),
                        actual: (b.width(), b.height()),
                    });
                }
                let wpr = a.words_per_row() as usize;
                let mut bbox: Option<PixelBox> = None;
                for (y, (ra, rb)) in
                    a.words().chunks_exact(wpr.max(1)).zip(b.words().chunks_exact(wpr.max(1))).enumerate()
                {
                    for (wi, (&x, &z)) in ra.iter().zip(rb).enumerate() {
                        let d = x ^ z;
                        if d == 0 {
                            continue;
                        }
                        let base = wi as u32 * 64;
                        let row = PixelBox {
                            x0: base + d.trailing_zeros(),
                            y0: y as u32,
                            x1: base + 63 - d.leading_zeros(),
                            y1: y as u32,
                        };
                        bbox = Some(bbox.map_or(row, |p| p.union(&row)));
                    }
                }
                Ok(bbox)
            })
            .collect()
    }
}

/// Checks that `masks` holds one mask per view of `roadmap`, each of its view's size.
pub(crate) fn check_masks(roadmap: &Roadmap, masks: &[BitMask]) -> Result<(), PlanError> {
    check_view_masks(roadmap, "obstacle masks", masks)
}

/// An error unless `masks` (called `what` in the error) has one mask per roadmap view,
/// each of its view's size.
pub(crate) fn check_view_masks(roadmap: &Roadmap, what: &'static str, masks: &[BitMask]) -> Result<(), PlanError> {
    if masks.len() != roadmap.views().len() {
        return Err(PlanError::ViewCount { what, expected: roadmap.views().len(), actual: masks.len() });
    }
    for (v, (m, view)) in masks.iter().zip(roadmap.views()).enumerate() {
        if (m.width(), m.height()) != (view.width(), view.height()) {
            return Err(PlanError::MaskSize {
                camera: camera_name(roadmap, v),
                expected: (view.width(), view.height()),
                actual: (m.width(), m.height()),
            });
        }
    }
    Ok(())
}

/// The name of view `v`'s camera (`view {v}` when the parameters do not name it).
pub(crate) fn camera_name(roadmap: &Roadmap, v: usize) -> String {
    roadmap.params().cameras.get(v).map_or_else(|| format!("view {v}"), |c| c.name.clone())
}

/// Whether a roadmap node is free or collides with the obstacles.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NodeStatus {
    /// Free: in at least one view its mask misses the obstacle.
    Free,
    /// In collision: its mask overlaps the obstacle in every view.
    Collides,
}

impl NodeStatus {
    /// True for [`NodeStatus::Free`].
    #[must_use]
    pub fn is_free(self) -> bool {
        self == Self::Free
    }
}

/// True when images (one mask per view, the obstacles' sizes) collide with `obstacles`
/// under the multi-view rule (see the [module docs](self)): they overlap it in every
/// view. Used for swept images of edges and for start and goal images. Masks that do
/// not fit the obstacles (another view count or size) are reported as colliding, the
/// conservative answer; callers that can report an error check the sizes first.
#[must_use]
pub fn masks_collide(masks: &[BitMask], obstacles: &ObstacleSet) -> bool {
    let fits = masks.len() == obstacles.len()
        && masks.iter().zip(&obstacles.masks).all(|(m, o)| (m.width(), m.height()) == (o.width(), o.height()));
    if !fits {
        return true;
    }
    if obstacles.is_clear() {
        return false;
    }
    masks
        .iter()
        .zip(&obstacles.masks)
        .zip(&obstacles.boxes)
        .all(|((m, o), b)| b.is_some_and(|b| overlaps_in(m.words(), o.words(), o.words_per_row() as usize, &b)))
}

/// True when node `i`'s masks (read in place) collide with `obstacles` under the
/// multi-view rule, as [`masks_collide`] decides for copies of them: obstacles that do not
/// fit the roadmap's views (another view count or size) collide, the conservative answer.
pub(crate) fn node_collides_in_place(roadmap: &Roadmap, obstacles: &ObstacleSet, i: usize) -> bool {
    let fits = obstacles.len() == roadmap.views().len()
        && obstacles.masks.iter().zip(roadmap.views()).all(|(o, v)| (o.width(), o.height()) == (v.width(), v.height()));
    !fits || node_collides(roadmap, obstacles, None, i)
}

/// True when node `i` of `roadmap` collides with `obstacles` (whose view count and sizes
/// the caller has checked).
fn node_collides(roadmap: &Roadmap, obstacles: &ObstacleSet, boxes: Option<&NodeBoxes>, i: usize) -> bool {
    if obstacles.is_clear() {
        return false;
    }
    roadmap.views().iter().enumerate().all(|(v, view)| {
        let Some(ob) = obstacles.boxes.get(v).copied().flatten() else {
            return false;
        };
        // With the node's box known, only the pixels both boxes share can overlap.
        let within = match boxes {
            Some(nb) => match nb.get(i, v).and_then(|b| b.intersection(&ob)) {
                Some(shared) => shared,
                None => return false,
            },
            None => ob,
        };
        overlaps_in(
            view.mask_words(i),
            obstacles.masks[v].words(),
            obstacles.masks[v].words_per_row() as usize,
            &within,
        )
    })
}

/// The status of every node of `roadmap` against `obstacles` (see the
/// [module docs](self)); `O(n)`, in parallel.
pub fn check_nodes(roadmap: &Roadmap, obstacles: &ObstacleSet) -> Result<Vec<NodeStatus>, PlanError> {
    check_masks(roadmap, &obstacles.masks)?;
    Ok((0..roadmap.len()).into_par_iter().map(|i| status(node_collides(roadmap, obstacles, None, i))).collect())
}

fn status(collides: bool) -> NodeStatus {
    if collides {
        NodeStatus::Collides
    } else {
        NodeStatus::Free
    }
}

/// Every node's mask bounding box per view, computed once per roadmap (node-major).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeBoxes {
    views: usize,
    boxes: Vec<Option<PixelBox>>,
}

impl NodeBoxes {
    /// The boxes of every node of `roadmap`, in parallel.
    #[must_use]
    pub fn new(roadmap: &Roadmap) -> Self {
        let views = roadmap.views().len();
        let boxes = (0..roadmap.len() * views)
            .into_par_iter()
            .map(|k| {
                let (i, v) = (k / views, k % views);
                let view = &roadmap.views()[v];
                PixelBox::of_words(view.mask_words(i), view.width().div_ceil(64) as usize)
            })
            .collect();
        Self { views, boxes }
    }

    /// Adds the boxes of the nodes of `roadmap` past the ones held (nodes appended to it
    /// since), in parallel; the others are kept.
    fn extend(&mut self, roadmap: &Roadmap) {
        let views = roadmap.views().len();
        let (start, end) = (self.boxes.len(), roadmap.len() * views);
        if views != self.views || end <= start {
            return;
        }
        let added: Vec<Option<PixelBox>> = (start..end)
            .into_par_iter()
            .map(|k| {
                let (i, v) = (k / views, k % views);
                let view = &roadmap.views()[v];
                PixelBox::of_words(view.mask_words(i), view.width().div_ceil(64) as usize)
            })
            .collect();
        self.boxes.extend(added);
    }

    /// Number of nodes.
    #[must_use]
    pub fn len(&self) -> usize {
        self.boxes.len().checked_div(self.views).unwrap_or(0)
    }

    /// True when there is no node.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// The bounding box of node `i`'s mask in view `v` (`None` for an empty mask or
    /// out of range).
    #[must_use]
    pub fn get(&self, i: usize, v: usize) -> Option<PixelBox> {
        if v >= self.views {
            return None;
        }
        self.boxes.get(i * self.views + v).copied().flatten()
    }
}

/// What an obstacle update did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct UpdateReport {
    /// Nodes whose status was recomputed.
    pub rechecked: usize,
    /// Nodes whose status changed.
    pub changed: usize,
}

/// The validity checker of a roadmap: the obstacles, every node's status, and the node
/// bounding boxes that make obstacle updates incremental.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ValidityChecker {
    obstacles: ObstacleSet,
    boxes: NodeBoxes,
    statuses: Vec<NodeStatus>,
}

impl ValidityChecker {
    /// Computes the node boxes and checks every node against `obstacles`.
    pub fn new(roadmap: &Roadmap, obstacles: ObstacleSet) -> Result<Self, PlanError> {
        check_masks(roadmap, &obstacles.masks)?;
        let boxes = NodeBoxes::new(roadmap);
        let statuses = (0..roadmap.len())
            .into_par_iter()
            .map(|i| status(node_collides(roadmap, &obstacles, Some(&boxes), i)))
            .collect();
        Ok(Self { obstacles, boxes, statuses })
    }

    /// Replaces the obstacles by `obstacles`, rechecking only the nodes whose mask box
    /// touches the changed region in at least one view. Equals a full recheck.
    pub fn update(&mut self, roadmap: &Roadmap, obstacles: ObstacleSet) -> Result<UpdateReport, PlanError> {
        check_masks(roadmap, &obstacles.masks)?;
        if self.statuses.len() != roadmap.len() || self.boxes.len() != roadmap.len() {
            return Err(PlanError::Length {
                what: "validity checker",
                expected: roadmap.len(),
                actual: self.statuses.len(),
            });
        }
        let changed = self.obstacles.changed_region(&obstacles)?;
        let boxes = &self.boxes;
        let new = &obstacles;
        let (rechecked, flipped) = self
            .statuses
            .par_iter_mut()
            .enumerate()
            .map(|(i, s)| {
                let touched = changed
                    .iter()
                    .enumerate()
                    .any(|(v, c)| c.is_some_and(|c| boxes.get(i, v).is_some_and(|b| b.intersects(&c))));
                if !touched {
                    return (0, 0);
                }
                let next = status(node_collides(roadmap, new, Some(boxes), i));
                let flip = usize::from(next != *s);
                *s = next;
                (1, flip)
            })
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        self.obstacles = obstacles;
        Ok(UpdateReport { rechecked, changed: flipped })
    }

    /// Takes in the nodes appended to `roadmap` since the checker was made or last
    /// extended (a live roadmap grown by [`Roadmap::insert`]): their boxes and statuses
    /// against the current obstacles, `O(new nodes)`; the other nodes keep theirs, which
    /// the appended nodes cannot change. Equals [`ValidityChecker::new`] on the grown
    /// roadmap with the same obstacles. Returns how many nodes were added; an error (the
    /// roadmap has fewer nodes than the checker, or other views) leaves it unchanged.
    pub fn extend(&mut self, roadmap: &Roadmap) -> Result<usize, PlanError> {
        check_masks(roadmap, &self.obstacles.masks)?;
        let start = self.statuses.len();
        if roadmap.len() < start || (self.boxes.views > 0 && self.boxes.len() != start) {
            return Err(PlanError::Length { what: "validity checker", expected: roadmap.len(), actual: start });
        }
        if roadmap.views().len() != self.boxes.views {
            return Err(PlanError::ViewCount {
                what: "validity checker",
                expected: self.boxes.views,
                actual: roadmap.views().len(),
            });
        }
        self.boxes.extend(roadmap);
        let (obstacles, boxes) = (&self.obstacles, &self.boxes);
        let added: Vec<NodeStatus> = (start..roadmap.len())
            .into_par_iter()
            .map(|i| status(node_collides(roadmap, obstacles, Some(boxes), i)))
            .collect();
        self.statuses.extend(added);
        Ok(roadmap.len() - start)
    }

    /// Every node's status.
    #[must_use]
    pub fn statuses(&self) -> &[NodeStatus] {
        &self.statuses
    }

    /// True when node `i` is free (false out of range).
    #[must_use]
    pub fn is_free(&self, i: usize) -> bool {
        self.statuses.get(i).is_some_and(|s| s.is_free())
    }

    /// Number of free nodes.
    #[must_use]
    pub fn free_count(&self) -> usize {
        self.statuses.iter().filter(|s| s.is_free()).count()
    }

    /// The current obstacles.
    #[must_use]
    pub fn obstacles(&self) -> &ObstacleSet {
        &self.obstacles
    }

    /// The node bounding boxes.
    #[must_use]
    pub fn boxes(&self) -> &NodeBoxes {
        &self.boxes
    }
}

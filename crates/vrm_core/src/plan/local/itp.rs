//! [`Itp`]: ideal tracked points, the hull of each link's points in both poses; and
//! [`robot_half_width`], the growth of those hulls.

use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::OnceLock;

use rayon::prelude::*;

use super::{start_pose_swept, start_swept, MotionValidator};
use crate::plan::pose::PoseImage;
use crate::plan::raster::{fill_all, fill_hull_with, inside_distance, orientation_triangle, signed_area};
use crate::plan::validity::ObstacleSet;
use crate::plan::PlanError;
use crate::roadmap::Roadmap;
use crate::{BitMask, TrackedPoint};

/// Ideal tracked points: per view, `u ∪ v` plus, for every link, the convex hull of
/// that link's tracked points in `u` and in `v`, grown by [`radius`](Self::radius). As the
/// points move from their place in `u` to their place in `v`, the link between them
/// stays inside that hull; the growth covers the link's body around its points.
///
/// That holds while the points move on nearly straight lines, i.e. while no link turns
/// much in the image. A link whose direction (from its first tracked point to any other
/// of its points) turns by more than [`max_turn`](Self::max_turn) between `u` and `v`
/// breaks it: two poses can look alike while the motion between them swings a link
/// through half a turn (a planar arm folded over itself, seen from above). In such a
/// view the sweep is unknown, so the view's swept image is the whole image: that view
/// cannot prove the edge safe, and the other views decide (the every-view rule). The
/// same holds when a link turns over out of the image plane: a triangle of its points is
/// mirrored, or most of its points change visibility.
///
/// Points are ideal (tracked through occlusion: their positions are used whether or not
/// they are seen; the `visible` flag only feeds the visibility test); needs
/// `roadmap.tracked()` (and, for an attachment edge, the pose's tracked points; without
/// them the attachment edge is checked by superimposition).
#[derive(Clone, Debug, PartialEq)]
pub struct Itp {
    /// Half-thickness of the link bodies, pixels (see [`robot_half_width`]).
    pub radius: f32,
    /// Largest turn of a link in the image, radians, that the straight-line sweep is
    /// trusted for (default 30°).
    pub max_turn: f32,
    /// Point pairs closer than this in the image, pixels, have no reliable direction and
    /// are not tested for turning (default 3).
    pub min_link_px: f32,
    /// Largest fraction of a link's points that may change visibility between `u` and
    /// `v` (default 0.3; 1 disables the test). A link that turns its other side to the
    /// camera hides the points it showed, with no turn in the image.
    pub max_visibility_flips: f32,
    /// A link whose points span a triangle of at least this doubled area (px², in both
    /// poses) whose orientation is mirrored between `u` and `v` has turned over out of
    /// the image plane (default 4; points on one line span none and are not tested).
    pub min_flip_area_px: f32,
    /// Which views cannot bound each edge's sweep, remembered for one roadmap when
    /// [`remembering`](Self::remembering) asked for it (off otherwise).
    pub(crate) bounds: BoundsMemo,
}

/// Which views cannot bound an edge's sweep ([`Itp::links_bounded`]), per slot of one
/// roadmap's graph (bit `j`: view `j`; [`KNOWN`] once computed), kept as the search's screen
/// asks: a property of the roadmap alone (the obstacles only decide which views matter), so
/// each edge's tracked points are compared once over all the queries, not once per query.
/// Made for the first roadmap the validator screens (its node and slot counts); edges of
/// another are computed without being kept. A clone starts empty.
#[derive(Default)]
pub(crate) struct BoundsMemo {
    on: bool,
    table: OnceLock<BoundsTable>,
}

struct BoundsTable {
    nodes: usize,
    slots: usize,
    cells: Vec<AtomicU8>,
}

/// A remembered cell's mark.
const KNOWN: u8 = 0x80;
/// Views a cell holds (the bits below [`KNOWN`]).
const MEMO_VIEWS: usize = 7;

/// The switch and the table's size, not its cells.
impl std::fmt::Debug for BoundsMemo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BoundsMemo").field("on", &self.on).field("slots", &self.table.get().map(|t| t.slots)).finish()
    }
}

impl Clone for BoundsMemo {
    fn clone(&self) -> Self {
        Self { on: self.on, table: OnceLock::new() }
    }
}

/// Validators are equal by their parameters: the memo only holds what they compute.
impl PartialEq for BoundsMemo {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl BoundsMemo {
    /// The table for `roadmap` (made on first use), `None` when off or made for another.
    fn table(&self, roadmap: &Roadmap) -> Option<&BoundsTable> {
        if !self.on || roadmap.views().len() > MEMO_VIEWS {
            return None;
        }
        let (nodes, slots) = (roadmap.graph().len(), roadmap.graph().slot_arrays().0.len());
        let table = self.table.get_or_init(|| BoundsTable {
            nodes,
            slots,
            cells: (0..slots).map(|_| AtomicU8::new(0)).collect(),
        });
        (table.nodes == nodes && table.slots == slots).then_some(table)
    }
}

impl BoundsTable {
    /// Slot `slot`'s unbounded views: remembered, or `compute`d now and kept.
    fn get_or_compute(&self, slot: usize, compute: impl FnOnce() -> u8) -> Option<u8> {
        let cell = self.cells.get(slot)?;
        let known = cell.load(Ordering::Relaxed);
        if known & KNOWN != 0 {
            return Some(known & !KNOWN);
        }
        let bits = compute();
        cell.store(bits | KNOWN, Ordering::Relaxed);
        Some(bits)
    }
}

impl Default for Itp {
    fn default() -> Self {
        Self::new(1.0)
    }
}

impl Itp {
    /// ITP with strokes of half-thickness `radius` pixels and the default turn limit.
    #[must_use]
    pub fn new(radius: f32) -> Self {
        Self {
            radius,
            max_turn: 30f32.to_radians(),
            min_link_px: 3.0,
            max_visibility_flips: 0.3,
            min_flip_area_px: 4.0,
            bounds: BoundsMemo::default(),
        }
    }

    /// `self`, remembering for each edge of the roadmap it is used with which views cannot
    /// bound the edge's sweep (see [`BoundsMemo`]): for a validator kept with one roadmap,
    /// as [`validator_by_name`](super::validator_by_name) makes them for a planning service,
    /// whose queries then screen each edge once. A memo made for a roadmap is dropped when
    /// it grows ([`MotionValidator::roadmap_grew`]).
    #[must_use]
    pub fn remembering(self) -> Self {
        Self { bounds: BoundsMemo { on: true, table: OnceLock::new() }, ..self }
    }

    /// The views (bit `j`: view `j`) in which some link's sweep between `u` and `v` is
    /// unbounded, of the views `0..tracked.len()`.
    fn unbounded_views(&self, tracked: &[crate::roadmap::TrackedStore], u: usize, v: usize) -> u8 {
        tracked
            .iter()
            .enumerate()
            .filter(|(_, t)| !self.links_bounded(t.points(u), t.points(v)))
            .fold(0u8, |bits, (j, _)| bits | (1 << j))
    }

    /// [`unbounded_views`](Self::unbounded_views) through the memo, when it holds the
    /// roadmap and `(u, v)` is an edge of its graph.
    fn remembered_unbounded(
        &self,
        roadmap: &Roadmap,
        tracked: &[crate::roadmap::TrackedStore],
        u: usize,
        v: usize,
    ) -> Option<u8> {
        let table = self.bounds.table(roadmap)?;
        let graph = roadmap.graph();
        let adj = graph.slot_arrays().0;
        let slot = graph.edge_slots(u).find(|&s| adj[s] as usize == v)?;
        table.get_or_compute(slot, || self.unbounded_views(tracked, u, v))
    }

    /// Draws the sweep of one view into `mask` (which holds `u ∪ v`): per link (points
    /// grouped by `link`, matched by index between the two poses), the hull of its
    /// points in both poses; the whole image when a link cannot be bounded that way.
    fn sweep(&self, mask: &mut BitMask, a: &[TrackedPoint], b: &[TrackedPoint]) {
        with_hulls(|s| self.sweep_with(mask, a, b, s));
    }

    fn sweep_with(&self, mask: &mut BitMask, a: &[TrackedPoint], b: &[TrackedPoint], s: &mut HullScratch) {
        s.collect_links(a);
        for li in 0..s.links.len() {
            s.link_pairs(li, a, b);
            if !self.sweep_is_bounded(&s.pairs, &mut s.pu, &mut s.pv) {
                fill_all(mask);
                return;
            }
            s.points.clear();
            s.points.extend(s.pairs.iter().flat_map(|(p, q)| [[p.u, p.v], [q.u, q.v]]));
            fill_hull_with(mask, &s.points, self.radius, &mut s.pts, &mut s.hull);
        }
    }

    /// True when every link's sweep between the view's points `a` (in `u`) and `b` (in `v`)
    /// is bounded by the hull of its points ([`sweep_is_bounded`](Self::sweep_is_bounded)),
    /// the test [`sweep_with`](Self::sweep_with) makes before drawing each link.
    fn links_bounded(&self, a: &[TrackedPoint], b: &[TrackedPoint]) -> bool {
        with_hulls(|s| {
            s.collect_links(a);
            (0..s.links.len()).all(|li| {
                s.link_pairs(li, a, b);
                self.sweep_is_bounded(&s.pairs, &mut s.pu, &mut s.pv)
            })
        })
    }

    /// False when one link's points, `(in u, in v)`, move in a way the hull of their
    /// positions does not bound: the link turns too far in the image, turns over out of
    /// it, or shows its other side.
    fn sweep_is_bounded(
        &self,
        pairs: &[(TrackedPoint, TrackedPoint)],
        pu: &mut Vec<[f32; 2]>,
        pv: &mut Vec<[f32; 2]>,
    ) -> bool {
        let Some(&(pa, qa)) = pairs.first() else {
            return true;
        };
        // Most of the link's points went out of sight or came into it: the link turned
        // its other side to the camera, which no image shows as a turn. (The cheapest
        // test first: the search screens every edge it would use with these tests.)
        if self.max_visibility_flips < 1.0 {
            let flips = pairs.iter().filter(|(p, q)| p.visible != q.visible).count();
            if flips as f32 > self.max_visibility_flips * pairs.len() as f32 {
                return false;
            }
        }
        // The link is rigid: the vector from its first point to any other turns with it
        // (in the image, up to foreshortening). It turns by more than `max_turn` when the
        // cosine of the angle between its two positions is below `cos(max_turn)`: the
        // comparison `acos(cos) > max_turn` makes, on squared lengths, without `acos` or
        // `hypot` (a turn of π or more is never refused).
        let min_sq = self.min_link_px.max(0.0).powi(2);
        let cos_max = self.max_turn.cos();
        let judged = self.max_turn < std::f32::consts::PI;
        for &(p, q) in &pairs[1..] {
            let du = [p.u - pa.u, p.v - pa.v];
            let dv = [q.u - qa.u, q.v - qa.v];
            let (lu2, lv2) = (du[0] * du[0] + du[1] * du[1], dv[0] * dv[0] + dv[1] * dv[1]);
            if judged && lu2 >= min_sq && lv2 >= min_sq {
                let dot = du[0] * dv[0] + du[1] * dv[1];
                if dot < cos_max * (lu2 * lv2).sqrt() {
                    return false;
                }
            }
        }
        // A motion in the image plane keeps the orientation of the link's points; only a
        // turn out of the image plane through edge-on mirrors it. The orientation is that
        // of the triangle of three of them: the first, the one farthest from it, and the
        // one farthest from the line through those two (chosen in `u`, the same points
        // in `v`).
        pu.clear();
        pv.clear();
        pu.extend(pairs.iter().map(|(p, _)| [p.u, p.v]));
        pv.extend(pairs.iter().map(|(_, q)| [q.u, q.v]));
        if let Some([i0, i1, i2]) = orientation_triangle(pu) {
            let (area_u, area_v) = (signed_area(pu[i0], pu[i1], pu[i2]), signed_area(pv[i0], pv[i1], pv[i2]));
            if area_u.abs() >= self.min_flip_area_px
                && area_v.abs() >= self.min_flip_area_px
                && (area_u > 0.0) != (area_v > 0.0)
            {
                return false;
            }
        }
        true
    }
}

impl MotionValidator for Itp {
    fn name(&self) -> &str {
        "itp"
    }

    /// Refused without drawing: in every view some link's sweep is unbounded (its swept
    /// image is the whole image) and the view has an obstacle, so the edge overlaps the
    /// obstacle in every view. Most of the edges ITP refuses are such (a link turns more
    /// than [`max_turn`](Self::max_turn)), and telling them costs a few comparisons of
    /// tracked points instead of a raster per view.
    fn refuses_cheaply(&self, roadmap: &Roadmap, obstacles: &ObstacleSet, u: usize, v: usize) -> bool {
        let Some(tracked) = roadmap.tracked() else {
            return false;
        };
        if tracked.is_empty()
            || tracked.len() != roadmap.views().len()
            || obstacles.masks().len() != tracked.len()
            || tracked.iter().any(|t| u >= t.len() || v >= t.len())
        {
            return false;
        }
        // Nothing to hit in a view without an obstacle: it proves the edge safe.
        if (0..tracked.len()).any(|j| obstacles.bounding_box(j).is_none()) {
            return false;
        }
        let every = (1u16 << tracked.len()) - 1;
        match self.remembered_unbounded(roadmap, tracked, u, v) {
            Some(bits) => u16::from(bits) == every,
            None => tracked.iter().all(|t| !self.links_bounded(t.points(u), t.points(v))),
        }
    }

    /// With [`remembering`](Itp::remembering): every edge's unbounded views computed now
    /// (in parallel), so that a service's first queries do not screen edge by edge.
    fn warm(&self, roadmap: &Roadmap) {
        let (Some(table), Some(tracked)) = (self.bounds.table(roadmap), roadmap.tracked()) else {
            return;
        };
        let graph = roadmap.graph();
        let n = graph.len();
        if tracked.len() != roadmap.views().len() || tracked.iter().any(|t| t.len() < n) {
            return;
        }
        let adj = graph.slot_arrays().0;
        (0..n).into_par_iter().for_each(|u| {
            for slot in graph.edge_slots(u) {
                let v = adj[slot] as usize;
                if v < n {
                    table.get_or_compute(slot, || self.unbounded_views(tracked, u, v));
                }
            }
        });
    }

    /// The memo was made for the roadmap before it grew: it is dropped (made again on the
    /// next screen); nothing else depends on the roadmap.
    fn roadmap_grew(&mut self, _roadmap: &Roadmap) -> bool {
        self.bounds = self.bounds.clone();
        true
    }

    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
        let tracked = roadmap.tracked().ok_or(PlanError::Missing { validator: "itp", what: "tracked points" })?;
        if tracked.len() != roadmap.views().len() || tracked.iter().any(|t| u >= t.len() || v >= t.len()) {
            return Err(PlanError::Missing { validator: "itp", what: "tracked points for every view and node" });
        }
        start_swept(roadmap, u, v, out)?;
        for (m, t) in out.iter_mut().zip(tracked) {
            self.sweep(m, t.points(u), t.points(v));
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
        let (Some(tracked), Some(own)) = (roadmap.tracked(), pose.tracked.as_ref()) else {
            return Ok(());
        };
        for ((m, t), p) in out.iter_mut().zip(tracked).zip(own) {
            if node < t.len() {
                self.sweep(m, p, t.points(node));
            }
        }
        Ok(())
    }
}

thread_local! {
    /// Each thread's scratch for ITP's hulls.
    static HULLS: std::cell::RefCell<HullScratch> = std::cell::RefCell::new(HullScratch::default());
}

/// Buffers of ITP's sweep (and visual ITP's: `points`, `pts`, `hull`), reused from edge
/// to edge.
#[derive(Default)]
pub(super) struct HullScratch {
    links: Vec<u16>,
    pairs: Vec<(TrackedPoint, TrackedPoint)>,
    pu: Vec<[f32; 2]>,
    pv: Vec<[f32; 2]>,
    /// The points whose hull is drawn.
    pub(super) points: Vec<[f32; 2]>,
    /// `fill_hull_with`'s point buffer.
    pub(super) pts: Vec<[f32; 2]>,
    /// `fill_hull_with`'s hull buffer.
    pub(super) hull: Vec<[f32; 2]>,
}

/// `f` with the thread's [`HULLS`] scratch (a fresh one when it is in use).
pub(super) fn with_hulls<R>(f: impl FnOnce(&mut HullScratch) -> R) -> R {
    HULLS.with(|cell| match cell.try_borrow_mut() {
        Ok(mut scratch) => f(&mut scratch),
        Err(_) => f(&mut HullScratch::default()),
    })
}

impl HullScratch {
    /// The links of the view's points `a`, sorted, once each, into `links`.
    fn collect_links(&mut self, a: &[TrackedPoint]) {
        self.links.clear();
        self.links.extend(a.iter().map(|p| p.link));
        self.links.sort_unstable();
        self.links.dedup();
    }

    /// The points of link `self.links[li]` in `a` and `b`, matched by index, into `pairs`.
    fn link_pairs(&mut self, li: usize, a: &[TrackedPoint], b: &[TrackedPoint]) {
        let link = self.links[li];
        self.pairs.clear();
        self.pairs.extend(a.iter().zip(b).filter(|(p, q)| p.link == link && q.link == link).map(|(p, q)| (*p, *q)));
    }
}

/// The robot's half-thickness in the images, pixels: per view, twice the mean distance
/// of a foreground pixel to the background (for a band of half-width `w` that mean is
/// `w / 2`) over up to `samples` nodes spread over the roadmap, the largest over the
/// views; at least 0.5. This is the growth of [`Itp`]'s hulls: the links are bodies of
/// this thickness around their tracked points.
#[must_use]
pub fn robot_half_width(roadmap: &Roadmap, samples: usize) -> f32 {
    let n = roadmap.len();
    let picks: Vec<usize> = if n == 0 || samples == 0 {
        Vec::new()
    } else {
        let step = (n / samples.min(n)).max(1);
        (0..n).step_by(step).take(samples).collect()
    };
    let mut best = 0.5f32;
    for view in roadmap.views() {
        let (sum, count) = picks
            .par_iter()
            .filter(|&&i| i < view.len())
            .map(|&i| {
                let d = view.mask(i).map(|m| inside_distance(&m)).unwrap_or_default();
                (d.iter().map(|&x| f64::from(x)).sum::<f64>(), d.iter().filter(|&&x| x > 0.0).count())
            })
            .reduce(|| (0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        if count > 0 {
            best = best.max((2.0 * sum / count as f64) as f32);
        }
    }
    best
}

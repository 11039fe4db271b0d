//! Motion validators (the paper's visual local planners): is the edge `(u, v)` safe?
//!
//! Each image validator builds, per view, a *swept image*: a mask that estimates
//! the image of the robot along the motion from `u` to `v`
//! ([`MotionValidator::swept`]). By the Visual Collision Theorem applied to the swept
//! volume, **an edge is unsafe only if its swept image overlaps the obstacle in every
//! view** ([`edge_is_safe`]) — the same multi-view rule as for nodes; a view whose
//! obstacle is empty makes every edge safe.
//!
//! | validator        | swept image per view                                           |
//! |------------------|----------------------------------------------------------------|
//! | [`NoneValidator`]| `u ∪ v` (but see its docs: it only checks the endpoints)       |
//! | [`Lts`]          | union of the masks of `X^(u,v) = {u, v} ∪ (N(u) ∩ N(v))`       |
//! | [`Itp`]          | `u ∪ v` plus, per link, the convex hull of its tracked points in `u` and in `v`, grown by the link's half-width |
//! | [`Jnst`]         | `u ∪ v` plus, per link, each Shi-Tomasi feature joined to the nearest one of the other node, both ways |
//! | [`FnValidator`]  | none: a closure answers safe / unsafe (e.g. the simulator's gold standard) |
//!
//! The same validators check the edges that attach an external start or goal image
//! ([`PoseImage`]) to roadmap nodes ([`MotionValidator::pose_edge_is_safe`]).
//!
//! ITP's hulls are grown by the robot's half-thickness in the image
//! ([`robot_half_width`]): its tracked points lie on the links' axes, and a link is a
//! body around them. JNST's features lie on the silhouette's boundary, so its joins stay
//! thin (1 px).

use rayon::prelude::*;

use super::pose::PoseImage;
use super::validity::{check_view_masks, masks_collide, ObstacleSet};
use super::PlanError;
use crate::features::{st_features, ShiTomasiParams, StFeatures};
use crate::preprocess::segment_links;
use crate::roadmap::Roadmap;
use crate::{BitMask, TrackedPoint};

/// A local planner: decides whether the edge `(u, v)` of a roadmap is safe.
pub trait MotionValidator: Sync {
    /// Short name (`none`, `lts`, `itp`, `jnst`, ...), as in the plan output.
    fn name(&self) -> &str;

    /// Fills `out` (one mask per view, the views' sizes; see [`swept_buffers`]) with the
    /// swept image of the edge `(u, v)`. Validators that decide without an image return
    /// [`PlanError::NoSweptImage`].
    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError>;

    /// True when the edge `(u, v)` is safe against `obstacles`. The default builds the
    /// swept image and applies [`edge_is_safe`].
    fn is_safe(&self, roadmap: &Roadmap, obstacles: &ObstacleSet, u: usize, v: usize) -> Result<bool, PlanError> {
        with_swept_buffers(roadmap, |out| {
            self.swept(roadmap, u, v, out)?;
            Ok(edge_is_safe(out, obstacles))
        })
    }

    /// True when the edge `(u, v)` is certainly unsafe against `obstacles` by a test that
    /// draws nothing: the lazy search asks it of every edge it relaxes (so it must cost far
    /// less than [`is_safe`](Self::is_safe)) and never relaxes an edge it refuses, so it may
    /// refuse only edges that `is_safe` refuses. False when unsure, and for nodes out of
    /// range (`is_safe` reports those). The default knows nothing.
    fn refuses_cheaply(&self, roadmap: &Roadmap, obstacles: &ObstacleSet, u: usize, v: usize) -> bool {
        let _ = (roadmap, obstacles, u, v);
        false
    }

    /// Fills `out` with the swept image of the attachment edge from the external `pose`
    /// to roadmap node `node`. The default is the superimposition `pose ∪ node`.
    fn swept_to_pose(
        &self,
        roadmap: &Roadmap,
        pose: &PoseImage,
        node: usize,
        out: &mut [BitMask],
    ) -> Result<(), PlanError> {
        start_pose_swept(roadmap, pose, node, out)
    }

    /// True when the attachment edge `pose`–`node` is safe against `obstacles`. The
    /// default builds [`swept_to_pose`](Self::swept_to_pose) and applies [`edge_is_safe`].
    fn pose_edge_is_safe(
        &self,
        roadmap: &Roadmap,
        obstacles: &ObstacleSet,
        pose: &PoseImage,
        node: usize,
    ) -> Result<bool, PlanError> {
        with_swept_buffers(roadmap, |out| {
            self.swept_to_pose(roadmap, pose, node, out)?;
            Ok(edge_is_safe(out, obstacles))
        })
    }
}

/// How the image validators draw their sweeps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepOptions {
    /// ITP: half-thickness of the link bodies around their tracked points, pixels
    /// (typically [`robot_half_width`]: tracked points lie on the links' axes).
    pub radius: f32,
    /// JNST: half-thickness of the joins, pixels (default 1: Shi-Tomasi features are
    /// corners on the silhouette's boundary, so a thicker stroke would spill outside
    /// the body).
    pub jnst_radius: f32,
    /// ITP: the largest turn of a link in the image, radians, that its straight-line
    /// sweep is trusted for (see [`Itp`]).
    pub max_turn: f32,
}

impl Default for SweepOptions {
    fn default() -> Self {
        Self { radius: 1.0, jnst_radius: 1.0, max_turn: Itp::new(1.0).max_turn }
    }
}

/// The image validators by name: `none`, `lts`, `itp` and `jnst`; `None` for another
/// name.
#[must_use]
pub fn validator_by_name(name: &str, sweep: SweepOptions) -> Option<Box<dyn MotionValidator>> {
    match name {
        "none" => Some(Box::new(NoneValidator)),
        "lts" => Some(Box::new(Lts)),
        "itp" => Some(Box::new(Itp { max_turn: sweep.max_turn, ..Itp::new(sweep.radius) })),
        "jnst" => Some(Box::new(Jnst::new(sweep.jnst_radius))),
        _ => None,
    }
}

/// One empty mask per view of `roadmap`, the buffers [`MotionValidator::swept`] fills.
#[must_use]
pub fn swept_buffers(roadmap: &Roadmap) -> Vec<BitMask> {
    roadmap.views().iter().map(|v| BitMask::new(v.width(), v.height())).collect()
}

thread_local! {
    /// Each thread's swept buffers, reused from edge to edge (the validators fill them
    /// whole: `u ∪ v` first, then their sweep).
    static SWEPT: std::cell::RefCell<Vec<BitMask>> = const { std::cell::RefCell::new(Vec::new()) };
    /// Each thread's scratch for ITP's hulls.
    static HULLS: std::cell::RefCell<HullScratch> = std::cell::RefCell::new(HullScratch::default());
}

/// Buffers of ITP's sweep, reused from edge to edge.
#[derive(Default)]
struct HullScratch {
    links: Vec<u16>,
    pairs: Vec<(TrackedPoint, TrackedPoint)>,
    pu: Vec<[f32; 2]>,
    pv: Vec<[f32; 2]>,
    points: Vec<[f32; 2]>,
    pts: Vec<[f32; 2]>,
    hull: Vec<[f32; 2]>,
}

/// `f` with the thread's [`HULLS`] scratch (a fresh one when it is in use).
fn with_hulls<R>(f: impl FnOnce(&mut HullScratch) -> R) -> R {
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

/// Sets every pixel of `mask` (in place).
fn fill_all(mask: &mut BitMask) {
    let (w, per_row) = (mask.width(), mask.words_per_row() as usize);
    let last = if w % 64 == 0 { !0 } else { (1u64 << (w % 64)) - 1 };
    for row in mask.words_mut().chunks_exact_mut(per_row.max(1)) {
        row.fill(!0);
        if let Some(l) = row.last_mut() {
            *l = last;
        }
    }
}

/// Runs `f` with this thread's swept buffers for `roadmap` (one mask per view, the
/// views' sizes), made once per thread and view sizes instead of once per edge; a
/// nested call (a validator that validates inside its sweep) gets fresh buffers.
pub fn with_swept_buffers<R>(roadmap: &Roadmap, f: impl FnOnce(&mut [BitMask]) -> R) -> R {
    SWEPT.with(|cell| match cell.try_borrow_mut() {
        Ok(mut bufs) => {
            let fits = bufs.len() == roadmap.views().len()
                && bufs.iter().zip(roadmap.views()).all(|(m, v)| (m.width(), m.height()) == (v.width(), v.height()));
            if !fits {
                *bufs = swept_buffers(roadmap);
            }
            f(&mut bufs)
        }
        Err(_) => f(&mut swept_buffers(roadmap)),
    })
}

/// True unless the swept image overlaps the obstacle in every view (see the
/// [module docs](self)). A swept image that does not fit the obstacles (view count or
/// sizes) is unsafe.
#[must_use]
pub fn edge_is_safe(swept: &[BitMask], obstacles: &ObstacleSet) -> bool {
    !masks_collide(swept, obstacles)
}

/// Checks `u`, `v` and the buffers, and sets the buffers to `u ∪ v`.
fn start_swept(roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
    check_node(roadmap, u)?;
    check_node(roadmap, v)?;
    check_view_masks(roadmap, "swept buffers", out)?;
    for (v_index, (m, view)) in out.iter_mut().zip(roadmap.views()).enumerate() {
        m.set_union_of_words(view.mask_words(u), view.mask_words(v)).map_err(|e| mask_error(roadmap, v_index, e))?;
    }
    Ok(())
}

/// Checks `node`, the pose and the buffers; sets the buffers to `pose ∪ node`.
fn start_pose_swept(roadmap: &Roadmap, pose: &PoseImage, node: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
    check_node(roadmap, node)?;
    check_view_masks(roadmap, "swept buffers", out)?;
    check_view_masks(roadmap, "pose masks", &pose.masks)?;
    for (v_index, ((m, view), p)) in out.iter_mut().zip(roadmap.views()).zip(&pose.masks).enumerate() {
        m.set_union_of_words(p.words(), view.mask_words(node)).map_err(|e| mask_error(roadmap, v_index, e))?;
    }
    Ok(())
}

/// A swept buffer that cannot be combined with a node's mask: an error, never a
/// silently empty (collision-free) sweep.
fn mask_error(roadmap: &Roadmap, view: usize, e: crate::mask::MaskWordsError) -> PlanError {
    PlanError::MaskWords { camera: super::validity::camera_name(roadmap, view), expected: e.expected, actual: e.actual }
}

/// An error unless `i` is a node of the roadmap, its graph and every view.
pub fn check_node(roadmap: &Roadmap, i: usize) -> Result<(), PlanError> {
    if i >= roadmap.len() || i >= roadmap.graph().len() || roadmap.views().iter().any(|v| i >= v.len()) {
        return Err(PlanError::NodeOutOfRange { node: i, len: roadmap.len() });
    }
    Ok(())
}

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
        Self::for_each_common_neighbor(roadmap, u, v, |q| or_node_masks(roadmap, &[q], out))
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
        let common: Vec<usize> = if node < roadmap.graph().len() {
            let neighbours = roadmap.graph().neighbors(node);
            pose.near
                .iter()
                .map(|&(q, _)| q)
                .filter(|&q| q != node && neighbours.binary_search(&(q as u32)).is_ok())
                .collect()
        } else {
            Vec::new()
        };
        or_node_masks(roadmap, &common, out)?;
        Ok(())
    }
}

/// ORs the masks of `nodes` into `out`, view by view, in place; a node out of range is
/// an error.
fn or_node_masks(roadmap: &Roadmap, nodes: &[usize], out: &mut [BitMask]) -> Result<(), PlanError> {
    for &q in nodes {
        check_node(roadmap, q)?;
    }
    for (v_index, (m, view)) in out.iter_mut().zip(roadmap.views()).enumerate() {
        for &q in nodes {
            m.or_words(view.mask_words(q)).map_err(|e| mask_error(roadmap, v_index, e))?;
        }
    }
    Ok(())
}

/// Sets every pixel of `mask` whose centre `(x + 0.5, y + 0.5)` lies within
/// `max(radius, 0.5)` pixels of the segment `a–b` (coordinates in pixels, pixel centres
/// at `x + 0.5`, as [`crate::TrackedPoint`]); the part outside the mask is clipped. A
/// radius of 0.5 or less draws a thin 8-connected line. Non-finite ends draw nothing.
pub fn draw_segment(mask: &mut BitMask, a: [f32; 2], b: [f32; 2], radius: f32) {
    if !(a[0].is_finite() && a[1].is_finite() && b[0].is_finite() && b[1].is_finite()) {
        return;
    }
    let r = if radius.is_finite() { radius.max(0.5) } else { 0.5 };
    let (w, h) = (mask.width() as f32, mask.height() as f32);
    if w <= 0.0 || h <= 0.0 {
        return;
    }
    let x0 = (a[0].min(b[0]) - r - 0.5).floor().max(0.0);
    let x1 = (a[0].max(b[0]) + r - 0.5).ceil().min(w - 1.0);
    let y0 = (a[1].min(b[1]) - r - 0.5).floor().max(0.0);
    let y1 = (a[1].max(b[1]) + r - 0.5).ceil().min(h - 1.0);
    if x1 < x0 || y1 < y0 {
        return;
    }
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let r2 = r * r + 1e-4;
    for y in y0 as u32..=y1 as u32 {
        let py = y as f32 + 0.5;
        for x in x0 as u32..=x1 as u32 {
            let px = x as f32 + 0.5;
            let t = if len2 > 0.0 { (((px - a[0]) * dx + (py - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let (ex, ey) = (a[0] + t * dx - px, a[1] + t * dy - py);
            if ex * ex + ey * ey <= r2 {
                mask.set(x, y, true);
            }
        }
    }
}

/// Sets every pixel of `mask` whose centre lies in the convex hull of `points` or
/// within `max(radius, 0.5)` pixels of it (coordinates as [`draw_segment`]). One point
/// draws a disc, two a stroke. Non-finite points are skipped.
pub fn fill_hull(mask: &mut BitMask, points: &[[f32; 2]], radius: f32) {
    fill_hull_with(mask, points, radius, &mut Vec::new(), &mut Vec::new());
}

/// [`fill_hull`] with the point and hull buffers given (reused by ITP from edge to edge).
fn fill_hull_with(
    mask: &mut BitMask,
    points: &[[f32; 2]],
    radius: f32,
    pts: &mut Vec<[f32; 2]>,
    hull: &mut Vec<[f32; 2]>,
) {
    pts.clear();
    pts.extend(points.iter().copied().filter(|p| p[0].is_finite() && p[1].is_finite()));
    convex_hull_into(pts, hull);
    let hull = &hull[..];
    match hull.len() {
        0 => return,
        1 => return draw_segment(mask, hull[0], hull[0], radius),
        _ => {}
    }
    for (i, &a) in hull.iter().enumerate() {
        draw_segment(mask, a, hull[(i + 1) % hull.len()], radius);
    }
    if hull.len() < 3 {
        return;
    }
    let (w, h) = (mask.width() as f32, mask.height() as f32);
    let fold = |f: fn(f32, f32) -> f32, axis: usize| hull.iter().map(|p| p[axis]).reduce(f).unwrap_or(0.0);
    let x0 = (fold(f32::min, 0) - 0.5).floor().max(0.0);
    let x1 = (fold(f32::max, 0) - 0.5).ceil().min(w - 1.0);
    let y0 = (fold(f32::min, 1) - 0.5).floor().max(0.0);
    let y1 = (fold(f32::max, 1) - 0.5).ceil().min(h - 1.0);
    if x1 < x0 || y1 < y0 {
        return;
    }
    for y in y0 as u32..=y1 as u32 {
        let py = y as f32 + 0.5;
        for x in x0 as u32..=x1 as u32 {
            let px = x as f32 + 0.5;
            let inside =
                hull.iter().enumerate().all(|(i, &a)| signed_area(a, hull[(i + 1) % hull.len()], [px, py]) >= 0.0);
            if inside {
                mask.set(x, y, true);
            }
        }
    }
}

/// Twice the signed area of the triangle `a b c` (its sign is the triangle's
/// orientation).
fn signed_area(a: [f32; 2], b: [f32; 2], c: [f32; 2]) -> f32 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Indices of three points of `pts` spanning the largest-ish triangle: the first point,
/// the point farthest from it, and the point farthest from the line through both;
/// `None` for fewer than three points.
fn orientation_triangle(pts: &[[f32; 2]]) -> Option<[usize; 3]> {
    if pts.len() < 3 {
        return None;
    }
    let d2 = |a: [f32; 2], b: [f32; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let i1 = (1..pts.len()).max_by(|&i, &j| d2(pts[0], pts[i]).total_cmp(&d2(pts[0], pts[j])))?;
    let i2 = (1..pts.len()).filter(|&i| i != i1).max_by(|&i, &j| {
        signed_area(pts[0], pts[i1], pts[i]).abs().total_cmp(&signed_area(pts[0], pts[i1], pts[j]).abs())
    })?;
    Some([0, i1, i2])
}

/// Andrew's monotone chain: the hull counter-clockwise (in x-right, y-down pixel
/// coordinates: positive cross products), without repeated or collinear points, into
/// `hull` (`pts` is sorted and deduplicated in place).
fn convex_hull_into(pts: &mut Vec<[f32; 2]>, hull: &mut Vec<[f32; 2]>) {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    hull.clear();
    if pts.len() < 3 {
        hull.extend_from_slice(pts);
        return;
    }
    for pass in 0..2 {
        let start = hull.len();
        for k in 0..pts.len() {
            let p = if pass == 0 { pts[k] } else { pts[pts.len() - 1 - k] };
            while hull.len() >= start + 2 && signed_area(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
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

/// For every pixel of `mask`, its distance to the nearest pixel outside it (chamfer
/// 1/√2, the image border counting as outside) less half a pixel, 0 off the mask.
fn inside_distance(mask: &BitMask) -> Vec<f32> {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let mut d: Vec<f32> =
        (0..w * h).map(|i| if mask.get((i % w) as u32, (i / w) as u32) { f32::INFINITY } else { 0.0 }).collect();
    let diag = std::f32::consts::SQRT_2;
    let at = |d: &[f32], x: isize, y: isize| -> f32 {
        if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
            0.0
        } else {
            d[y as usize * w + x as usize]
        }
    };
    for y in 0..h as isize {
        for x in 0..w as isize {
            let i = y as usize * w + x as usize;
            if d[i] > 0.0 {
                let m = (at(&d, x - 1, y) + 1.0)
                    .min(at(&d, x, y - 1) + 1.0)
                    .min(at(&d, x - 1, y - 1) + diag)
                    .min(at(&d, x + 1, y - 1) + diag);
                d[i] = d[i].min(m);
            }
        }
    }
    for y in (0..h as isize).rev() {
        for x in (0..w as isize).rev() {
            let i = y as usize * w + x as usize;
            if d[i] > 0.0 {
                let m = (at(&d, x + 1, y) + 1.0)
                    .min(at(&d, x, y + 1) + 1.0)
                    .min(at(&d, x + 1, y + 1) + diag)
                    .min(at(&d, x - 1, y + 1) + diag);
                d[i] = d[i].min(m);
            }
        }
    }
    d.iter().map(|&x| if x > 0.0 { x - 0.5 } else { 0.0 }).collect()
}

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
/// `roadmap.tracked` (and, for an attachment edge, the pose's tracked points; without
/// them the attachment edge is checked by superimposition).
#[derive(Clone, Copy, Debug, PartialEq)]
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
        }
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
        // The link is rigid: the vector from its first point to any other turns with it
        // (in the image, up to foreshortening).
        for &(p, q) in &pairs[1..] {
            let du = [p.u - pa.u, p.v - pa.v];
            let dv = [q.u - qa.u, q.v - qa.v];
            let (lu, lv) = (du[0].hypot(du[1]), dv[0].hypot(dv[1]));
            if lu >= self.min_link_px && lv >= self.min_link_px {
                let cos = ((du[0] * dv[0] + du[1] * dv[1]) / (lu * lv)).clamp(-1.0, 1.0);
                if cos.acos() > self.max_turn {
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
        // Most of the link's points went out of sight or came into it: the link turned
        // its other side to the camera, which no image shows as a turn.
        let flips = pairs.iter().filter(|(p, q)| p.visible != q.visible).count();
        !(self.max_visibility_flips < 1.0 && flips as f32 > self.max_visibility_flips * pairs.len() as f32)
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
        tracked
            .iter()
            .zip(obstacles.masks())
            .all(|(t, o)| !o.is_empty() && !self.links_bounded(t.points(u), t.points(v)))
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

/// Join of nearest Shi-Tomasi features: per view and link, each feature of `u` joined
/// to the nearest feature of the same link in `v` and vice versa, the joins drawn
/// as strokes of half-thickness [`radius`](Self::radius), plus `u ∪ v`.
///
/// Features come from, in order: [`precompute`](Self::precompute)d ones; the roadmap's
/// `st` (its point sets are view-major, `sets / views` links per view); else they are
/// computed per call from each view's foreground with the roadmap's Shi-Tomasi
/// parameters, per link when the roadmap's preprocessing has link colours (the link
/// masks are re-segmented from the stored foreground), else the whole foreground as
/// one link.
#[derive(Clone, Debug, PartialEq)]
pub struct Jnst {
    /// Half-thickness of the strokes, pixels (default 1: the features lie on the
    /// silhouette's boundary).
    pub radius: f32,
    features: Option<Vec<StFeatures>>,
}

impl Default for Jnst {
    fn default() -> Self {
        Self { radius: 1.0, features: None }
    }
}

impl Jnst {
    /// A JNST validator drawing strokes of half-thickness `radius` pixels, features
    /// from the roadmap (or computed per call).
    #[must_use]
    pub fn new(radius: f32) -> Self {
        Self { radius, features: None }
    }

    /// A JNST validator whose features are computed once for every node now (in
    /// parallel) from `roadmap.st` when present, else from the foregrounds.
    pub fn precompute(roadmap: &Roadmap, radius: f32) -> Result<Self, PlanError> {
        let features = match roadmap.st() {
            Some(st) => st.to_vec(),
            None => {
                let params = roadmap.params().shi_tomasi;
                (0..roadmap.len())
                    .into_par_iter()
                    .map(|i| compute_features(roadmap, i, &params))
                    .collect::<Result<Vec<_>, _>>()?
            }
        };
        Ok(Self { radius, features: Some(features) })
    }

    fn features_of(&self, roadmap: &Roadmap, i: usize) -> Result<StFeatures, PlanError> {
        if let Some(f) = self.features.as_ref().and_then(|f| f.get(i)) {
            return Ok(f.clone());
        }
        if let Some(f) = roadmap.st().and_then(|f| f.get(i)) {
            return Ok(f.clone());
        }
        compute_features(roadmap, i, &roadmap.params().shi_tomasi)
    }

    /// Draws the joins between two feature sets, view by view and link by link.
    fn join(&self, out: &mut [BitMask], fu: &StFeatures, fv: &StFeatures) {
        let views = out.len();
        if views == 0 {
            return;
        }
        let links = fu.sets.len().max(fv.sets.len()) / views;
        let empty: Vec<[f32; 2]> = Vec::new();
        for (vi, m) in out.iter_mut().enumerate() {
            for l in 0..links {
                let s = vi * links + l;
                let a = fu.sets.get(s).unwrap_or(&empty);
                let b = fv.sets.get(s).unwrap_or(&empty);
                for (from, to) in [(a, b), (b, a)] {
                    for &p in from {
                        if let Some(q) = nearest(p, to) {
                            draw_segment(m, p, q, self.radius);
                        }
                    }
                }
            }
        }
    }
}

/// Node `i`'s Shi-Tomasi features for JNST: per link when the roadmap's preprocessing
/// knows link colours (its link masks are re-segmented from the stored foreground, as
/// the preprocessor segmented them), else the whole foreground as one set.
fn compute_features(roadmap: &Roadmap, i: usize, params: &ShiTomasiParams) -> Result<StFeatures, PlanError> {
    let images = roadmap.try_foregrounds(i)?;
    let config = &roadmap.params().preprocess;
    let links: Vec<Vec<BitMask>> = if config.links.is_empty() {
        Vec::new()
    } else {
        roadmap
            .views()
            .iter()
            .zip(&images)
            .map(|(view, image)| {
                let mask = view.mask(i).ok_or(PlanError::NodeOutOfRange { node: i, len: view.len() })?;
                segment_links(image, &mask, &config.links, config.link_tolerance).map_err(PlanError::Links)
            })
            .collect::<Result<_, _>>()?
    };
    st_features(&images, &links, params).map_err(PlanError::Features)
}

fn nearest(p: [f32; 2], set: &[[f32; 2]]) -> Option<[f32; 2]> {
    set.iter().copied().min_by(|a, b| {
        let da = (a[0] - p[0]).powi(2) + (a[1] - p[1]).powi(2);
        let db = (b[0] - p[0]).powi(2) + (b[1] - p[1]).powi(2);
        da.total_cmp(&db)
    })
}

impl MotionValidator for Jnst {
    fn name(&self) -> &str {
        "jnst"
    }

    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
        start_swept(roadmap, u, v, out)?;
        let (fu, fv) = (self.features_of(roadmap, u)?, self.features_of(roadmap, v)?);
        self.join(out, &fu, &fv);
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
        let fv = self.features_of(roadmap, node)?;
        self.join(out, &pose.st, &fv);
        Ok(())
    }
}

/// A validator decided by a closure `(u, v) -> safe`, for local planners that live
/// outside `vrm_core` (e.g. the simulator's gold standard, which interpolates joint
/// angles and renders). It has no swept image.
pub struct FnValidator {
    name: String,
    f: Box<dyn Fn(usize, usize) -> bool + Send + Sync>,
}

impl std::fmt::Debug for FnValidator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FnValidator").field("name", &self.name).finish_non_exhaustive()
    }
}

impl FnValidator {
    /// A validator named `name` that calls `f(u, v)`: true = safe.
    pub fn new(name: impl Into<String>, f: impl Fn(usize, usize) -> bool + Send + Sync + 'static) -> Self {
        Self { name: name.into(), f: Box::new(f) }
    }
}

impl MotionValidator for FnValidator {
    fn name(&self) -> &str {
        &self.name
    }

    fn swept(&self, _roadmap: &Roadmap, _u: usize, _v: usize, _out: &mut [BitMask]) -> Result<(), PlanError> {
        Err(PlanError::NoSweptImage { validator: self.name.clone() })
    }

    fn is_safe(&self, roadmap: &Roadmap, _obstacles: &ObstacleSet, u: usize, v: usize) -> Result<bool, PlanError> {
        check_node(roadmap, u)?;
        check_node(roadmap, v)?;
        Ok((self.f)(u, v))
    }
}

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

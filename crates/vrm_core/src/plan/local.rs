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
//! | [`Itp`]          | `u ∪ v` plus the segments joining corresponding tracked points |
//! | [`Jnst`]         | `u ∪ v` plus, per link, each Shi-Tomasi feature joined to the nearest one of the other node, both ways |
//! | [`FnValidator`]  | none: a closure answers safe / unsafe (e.g. the simulator's gold standard) |

use rayon::prelude::*;

use super::validity::{masks_collide, ObstacleSet};
use super::PlanError;
use crate::features::{st_features, ShiTomasiParams, StFeatures};
use crate::roadmap::Roadmap;
use crate::BitMask;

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
        let mut out = swept_buffers(roadmap);
        self.swept(roadmap, u, v, &mut out)?;
        Ok(edge_is_safe(&out, obstacles))
    }
}

/// The image validators by name: `none`, `lts`, `itp` and `jnst` (segments of
/// half-thickness `radius` pixels for the last two); `None` for another name.
#[must_use]
pub fn validator_by_name(name: &str, radius: f32) -> Option<Box<dyn MotionValidator>> {
    match name {
        "none" => Some(Box::new(NoneValidator)),
        "lts" => Some(Box::new(Lts)),
        "itp" => Some(Box::new(Itp { radius })),
        "jnst" => Some(Box::new(Jnst::new(radius))),
        _ => None,
    }
}

/// One empty mask per view of `roadmap`, the buffers [`MotionValidator::swept`] fills.
#[must_use]
pub fn swept_buffers(roadmap: &Roadmap) -> Vec<BitMask> {
    roadmap
        .views
        .iter()
        .map(|v| BitMask::new(v.width(), v.height()))
        .collect()
}

/// True unless the swept image overlaps the obstacle in every view (see the
/// [module docs](self)). A swept image that does not fit the obstacles (view count or
/// sizes) is unsafe.
#[must_use]
pub fn edge_is_safe(swept: &[BitMask], obstacles: &ObstacleSet) -> bool {
    !masks_collide(swept, obstacles)
}

/// Checks `u`, `v` and the buffers, clears the buffers and ORs `u`'s and `v`'s masks in.
fn start_swept(roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
    check_node(roadmap, u)?;
    check_node(roadmap, v)?;
    if out.len() != roadmap.views.len() {
        return Err(PlanError::ViewCount {
            what: "swept buffers",
            expected: roadmap.views.len(),
            actual: out.len(),
        });
    }
    for (vi, (m, view)) in out.iter_mut().zip(&roadmap.views).enumerate() {
        if (m.width(), m.height()) != (view.width(), view.height()) {
            return Err(PlanError::MaskSize {
                camera: super::validity::camera_name(roadmap, vi),
                expected: (view.width(), view.height()),
                actual: (m.width(), m.height()),
            });
        }
        let words = or_words(view.mask_words(u), view.mask_words(v));
        *m = BitMask::from_words(view.width(), view.height(), words)
            .unwrap_or_else(|| BitMask::new(view.width(), view.height()));
    }
    Ok(())
}

fn or_words(a: &[u64], b: &[u64]) -> Vec<u64> {
    a.iter().zip(b).map(|(x, y)| x | y).collect()
}

pub(crate) fn check_node(roadmap: &Roadmap, i: usize) -> Result<(), PlanError> {
    if i >= roadmap.len() || i >= roadmap.graph.len() || roadmap.views.iter().any(|v| i >= v.len()) {
        return Err(PlanError::NodeOutOfRange {
            node: i,
            len: roadmap.len(),
        });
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
        let node_free = |i: usize| {
            let masks: Vec<BitMask> = roadmap.views.iter().map(|view| view.mask(i)).collect();
            !masks_collide(&masks, obstacles)
        };
        Ok(node_free(u) && node_free(v))
    }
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
        if u >= roadmap.graph.len() || v >= roadmap.graph.len() {
            return out;
        }
        let (a, b) = (roadmap.graph.neighbors(u), roadmap.graph.neighbors(v));
        let (mut i, mut j) = (0, 0);
        while i < a.len() && j < b.len() {
            match a[i].cmp(&b[j]) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    let q = a[i] as usize;
                    if q != u && q != v {
                        out.push(q);
                    }
                    i += 1;
                    j += 1;
                }
            }
        }
        out
    }
}

impl MotionValidator for Lts {
    fn name(&self) -> &str {
        "lts"
    }

    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
        start_swept(roadmap, u, v, out)?;
        let support = Self::support(roadmap, u, v);
        for (m, view) in out.iter_mut().zip(&roadmap.views) {
            let mut words = m.words().to_vec();
            for &q in &support[2..] {
                for (w, x) in words.iter_mut().zip(view.mask_words(q)) {
                    *w |= x;
                }
            }
            *m = BitMask::from_words(view.width(), view.height(), words)
                .unwrap_or_else(|| BitMask::new(view.width(), view.height()));
        }
        Ok(())
    }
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
            let t = if len2 > 0.0 {
                (((px - a[0]) * dx + (py - a[1]) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (ex, ey) = (a[0] + t * dx - px, a[1] + t * dy - py);
            if ex * ex + ey * ey <= r2 {
                mask.set(x, y, true);
            }
        }
    }
}

/// Ideal tracked points: per view, `u ∪ v` plus the segment joining each pair of
/// corresponding tracked points (same index) of `u` and `v`, drawn with
/// [`draw_segment`] at [`radius`](Self::radius). Points are ideal (tracked through
/// occlusion), so the `visible` flag is ignored; needs `roadmap.tracked`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Itp {
    /// Half-thickness of the drawn segments, pixels (default 1).
    pub radius: f32,
}

impl Default for Itp {
    fn default() -> Self {
        Self { radius: 1.0 }
    }
}

impl MotionValidator for Itp {
    fn name(&self) -> &str {
        "itp"
    }

    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
        let tracked = roadmap.tracked.as_ref().ok_or(PlanError::Missing {
            validator: "itp",
            what: "tracked points",
        })?;
        if tracked.len() != roadmap.views.len() || tracked.iter().any(|t| u >= t.len() || v >= t.len()) {
            return Err(PlanError::Missing {
                validator: "itp",
                what: "tracked points for every view and node",
            });
        }
        start_swept(roadmap, u, v, out)?;
        for (m, t) in out.iter_mut().zip(tracked) {
            for (p, q) in t.points(u).iter().zip(t.points(v)) {
                draw_segment(m, [p.u, p.v], [q.u, q.v], self.radius);
            }
        }
        Ok(())
    }
}

/// Join of nearest Shi-Tomasi features: per view and link, each feature of `u` joined
/// to the nearest feature of the same link in `v` and vice versa, the segments drawn
/// with [`draw_segment`] at [`radius`](Self::radius), plus `u ∪ v`.
///
/// Features come from, in order: [`precompute`](Self::precompute)d ones; the roadmap's
/// `st` (its point sets are view-major, `sets / views` links per view); else they are
/// computed per call from each view's foreground with the roadmap's Shi-Tomasi
/// parameters, the whole foreground as one link (the roadmap keeps no link masks).
#[derive(Clone, Debug, PartialEq)]
pub struct Jnst {
    /// Half-thickness of the drawn segments, pixels (default 1).
    pub radius: f32,
    features: Option<Vec<StFeatures>>,
}

impl Default for Jnst {
    fn default() -> Self {
        Self {
            radius: 1.0,
            features: None,
        }
    }
}

impl Jnst {
    /// A JNST validator drawing segments of half-thickness `radius` pixels, features
    /// from the roadmap (or computed per call).
    #[must_use]
    pub fn new(radius: f32) -> Self {
        Self { radius, features: None }
    }

    /// A JNST validator whose features are computed once for every node now (in
    /// parallel) from `roadmap.st` when present, else from the foregrounds.
    pub fn precompute(roadmap: &Roadmap, radius: f32) -> Result<Self, PlanError> {
        let features = match &roadmap.st {
            Some(st) => st.clone(),
            None => {
                let params = roadmap.params.shi_tomasi;
                (0..roadmap.len())
                    .into_par_iter()
                    .map(|i| compute_features(roadmap, i, &params))
                    .collect::<Result<Vec<_>, _>>()?
            }
        };
        Ok(Self {
            radius,
            features: Some(features),
        })
    }

    fn features_of(&self, roadmap: &Roadmap, i: usize) -> Result<StFeatures, PlanError> {
        if let Some(f) = self.features.as_ref().and_then(|f| f.get(i)) {
            return Ok(f.clone());
        }
        if let Some(f) = roadmap.st.as_ref().and_then(|f| f.get(i)) {
            return Ok(f.clone());
        }
        compute_features(roadmap, i, &roadmap.params.shi_tomasi)
    }
}

fn compute_features(roadmap: &Roadmap, i: usize, params: &ShiTomasiParams) -> Result<StFeatures, PlanError> {
    st_features(&roadmap.foregrounds(i), &[], params).map_err(|e| PlanError::Features(e.to_string()))
}

fn nearest(p: [f32; 2], set: &[[f32; 2]]) -> Option<[f32; 2]> {
    set.iter()
        .copied()
        .min_by(|a, b| {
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
        let views = roadmap.views.len();
        if views == 0 {
            return Ok(());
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
        Self {
            name: name.into(),
            f: Box::new(f),
        }
    }
}

impl MotionValidator for FnValidator {
    fn name(&self) -> &str {
        &self.name
    }

    fn swept(&self, _roadmap: &Roadmap, _u: usize, _v: usize, _out: &mut [BitMask]) -> Result<(), PlanError> {
        Err(PlanError::NoSweptImage {
            validator: self.name.clone(),
        })
    }

    fn is_safe(&self, roadmap: &Roadmap, _obstacles: &ObstacleSet, u: usize, v: usize) -> Result<bool, PlanError> {
        check_node(roadmap, u)?;
        check_node(roadmap, v)?;
        Ok((self.f)(u, v))
    }
}

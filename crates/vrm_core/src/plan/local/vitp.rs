//! [`VisualItp`]: ITP's per-link hulls with the correspondences read from the images
//! (links segmented by colour), for recordings without tracked points; and
//! [`LinkShape`], what it reads of each link.

use std::borrow::Cow;
use std::sync::OnceLock;

use rayon::prelude::*;

use super::itp::with_hulls;
use super::{start_pose_swept, start_swept, MotionValidator};
use crate::plan::link_shape::{link_shapes, LinkShape, LINK_MIN_PIXELS};
use crate::plan::pose::PoseImage;
use crate::plan::raster::{fill_all, fill_hull_with};
use crate::plan::validity::ObstacleSet;
use crate::plan::PlanError;
use crate::preprocess::{segment_links, LinkColor};
use crate::roadmap::Roadmap;
use crate::{BitMask, RgbImage};

/// [`VisualItp::veto_min_pixels`]' default: four times [`LINK_MIN_PIXELS`]. On
/// elbow_3cam (three cameras, working sizes 128x96, 128x96, 96x96) at 3,000 nodes the
/// mirror edges a view sees alike are vetoed at every floor up to 32 pixels (2 of them
/// pass at 48), and plans find 0.50 of the pairs at 16 (0.10 with no floor: every edge
/// where a small link crosses the visibility floor in some view is cut).
pub const VETO_MIN_PIXELS: u32 = 16;

/// Which evidence of one view makes [`VisualItp`]'s sweep the whole image in every view.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ViewVeto {
    /// None: a link that one view cannot bound makes only that view's sweep the whole
    /// image, as [`Itp`](super::Itp)'s.
    Off,
    /// A link seen in one pose, with at least
    /// [`veto_min_pixels`](VisualItp::veto_min_pixels), and not in the other, in any view
    /// (the default).
    #[default]
    SeenOnce,
    /// A link that any view cannot bound, for any reason.
    Unbounded,
}

impl ViewVeto {
    /// The [`Unbounded`] reasons that veto.
    fn reasons(self) -> u8 {
        match self {
            Self::Off => 0,
            Self::SeenOnce => Unbounded::SEEN_ONCE,
            Self::Unbounded => Unbounded::ALL,
        }
    }
}

/// Why a link cannot be bounded by its hull in a view: bits of a set.
struct Unbounded;

impl Unbounded {
    /// Seen in one pose with at least `veto_min_pixels` pixels and not in the other.
    const SEEN_ONCE: u8 = 1;
    /// Its pixel count changes by more than `max_change` (or it is seen in one pose
    /// with fewer than `veto_min_pixels` pixels and not in the other).
    const PIXELS: u8 = 2;
    /// Touches no link in both poses.
    const UNHELD: u8 = 4;
    /// A vector between its points changes length by more than `max_change`.
    const STRETCHED: u8 = 8;
    /// A vector between its points turns by more than `max_turn`.
    const TURNED: u8 = 16;
    /// Every reason.
    const ALL: u8 = 31;
}

/// Visual ITP: [`Itp`](super::Itp)'s sweep with its correspondences estimated from the
/// images. Per view, `u ∪ v` plus, for every link (its pixels segmented by the roadmap's
/// link colours), the convex hull of the link's pixels in `u` and in `v`, grown by
/// [`radius`](Self::radius). A convex body that moves without turning sweeps exactly the
/// hull of its two places, and a link turning by a few degrees adds only a sliver
/// along its far end.
///
/// As for ITP, that holds only while no link turns much, and a mask's outline alone
/// cannot tell a link turned by half a turn from one that did not move. The points ITP
/// tracks are read instead from what the images do locate on a link: its junctions with
/// the links it touches (a joint; the centre of the pixels where the two masks meet)
/// and its centroid. The vector from its first junction to each of the others and to
/// its centroid turns and stretches with the link. A link cannot be bounded in a view
/// when:
/// - one of those vectors turns by more than [`max_turn`](Self::max_turn), or its length
///   changes by more than [`max_change`](Self::max_change) (a junction moved along the
///   link, or the link turned out of the image plane);
/// - its pixel count changes by more than `max_change` (part of it went out of sight:
///   hidden by another link, or turned away);
/// - it is seen in one pose and not the other, touches no other link, or touches other
///   links in the two poses.
///
/// Then that view's sweep is the whole image: it cannot prove the edge safe, and the
/// other views decide by the every-view rule. That rule trusts one view's clearance, and
/// a view can see two poses far apart in the joints alike when it does not see what
/// tells them apart: a 3-D arm's mirror poses (waist + 180°, −shoulder, −elbow) differ
/// only by a marker on one side of the upper arm, which a view may show as a pixel or
/// two. A motion small in space is small in every view, so one view's evidence of a
/// large one holds in all; [`veto`](Self::veto) says which evidence makes the sweep the
/// whole image in **every** view. By default ([`ViewVeto::SeenOnce`]) a link that one
/// view sees well in one pose (at least [`veto_min_pixels`](Self::veto_min_pixels)) and
/// not at all in the other: the mirror pose hides the marker behind the arm in the views
/// that face it. On elbow_3cam at 20,000 nodes (docs/results.md) visual ITP without a
/// veto passes 65,574 edges between free nodes, 6 of them unsafe by the gold standard;
/// with the default veto it passes 65,046, none unsafe. Vetoing for every reason
/// ([`ViewVeto::Unbounded`]) passes 28,143, and a veto for any link seen once, however
/// small, 58,145 edges, but those are the edges where a small link crosses the
/// visibility floor in some view: they join the roadmap's regions, and plans found 0.10
/// of the pairs instead of 0.50 at 3,000 nodes.
///
/// Needs the roadmap's foregrounds and link colours (at least two: a link's junctions
/// are where it meets another); needs neither tracked points nor joints.
#[derive(Clone, Debug, PartialEq)]
pub struct VisualItp {
    /// Growth of the hulls, pixels (default 0.5: the pixels whose centres lie in the hull
    /// of the link's pixel centres, i.e. the hull of its pixels; the obstacle masks carry
    /// the margin. At 1 px the sweeps touched obstacles that the robot passes within two
    /// pixels of, and fewer paths were found, none safer: docs/results.md).
    pub radius: f32,
    /// Largest turn of a link in the image, radians, that its hull is trusted for
    /// (default 30°, as ITP).
    pub max_turn: f32,
    /// Largest relative change of a link's pixel count, or of the length of a vector
    /// between its points, between the two poses (default 0.35).
    pub max_change: f32,
    /// Vectors shorter than this, pixels, have no reliable direction (default 3): they
    /// are not tested.
    pub min_link_px: f32,
    /// The evidence of one view that makes the sweep the whole image in every view
    /// (default [`ViewVeto::SeenOnce`]).
    pub veto: ViewVeto,
    /// A link seen in one pose and not the other vetoes (with [`ViewVeto::SeenOnce`])
    /// only if the pose that sees it shows at least this many pixels of it (default
    /// [`VETO_MIN_PIXELS`]): a link just above the [`LINK_MIN_PIXELS`] floor appears and
    /// disappears with the smallest motion, and vetoing every such edge cuts the roadmap
    /// apart along each link's visibility boundary in each view.
    pub veto_min_pixels: u32,
    shapes: ShapeCache,
}

/// One node's link shapes, `[view][link]`.
type NodeShapes = Vec<Vec<LinkShape>>;

/// The link shapes of the roadmap a [`VisualItp`] checks, node by node, read on first
/// use (each edge end is segmented once, not once per edge) or all at once
/// ([`VisualItp::precompute`]). Made for the first roadmap the validator sees; a roadmap
/// of another size bypasses it.
#[derive(Clone, Debug, Default)]
struct ShapeCache(OnceLock<Vec<OnceLock<NodeShapes>>>);

/// Validators are equal by their parameters: the cache only holds what they read.
impl PartialEq for ShapeCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Default for VisualItp {
    fn default() -> Self {
        Self::new(0.5)
    }
}

impl VisualItp {
    /// Visual ITP with hulls grown by `radius` pixels and the default limits; each
    /// edge end's links are segmented when the edge is checked.
    #[must_use]
    pub fn new(radius: f32) -> Self {
        Self {
            radius,
            max_turn: 30f32.to_radians(),
            max_change: 0.35,
            min_link_px: 3.0,
            veto: ViewVeto::default(),
            veto_min_pixels: VETO_MIN_PIXELS,
            shapes: ShapeCache::default(),
        }
    }

    /// The visual ITP that [`validator_by_name`](super::validator_by_name) makes for
    /// `sweep`: the defaults, with links trusted up to a turn of `sweep.max_turn`.
    #[must_use]
    pub fn for_sweep(sweep: &super::SweepOptions) -> Self {
        Self { max_turn: sweep.max_turn, ..Self::default() }
    }

    /// `self` with [`veto`](Self::veto) set to `veto`.
    #[must_use]
    pub fn with_veto(self, veto: ViewVeto) -> Self {
        Self { veto, ..self }
    }

    /// `self` with every node's link shapes read now (in parallel), for checking many
    /// edges (an evaluation of the whole roadmap).
    pub fn precompute(self, roadmap: &Roadmap) -> Result<Self, PlanError> {
        let shapes = (0..roadmap.len())
            .into_par_iter()
            .map(|i| self.node_shapes(roadmap, i).map(OnceLock::from))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { shapes: ShapeCache(OnceLock::from(shapes)), ..self })
    }

    /// Node `i`'s link shapes, `[view][link]`, read from its foregrounds.
    fn node_shapes(&self, roadmap: &Roadmap, i: usize) -> Result<NodeShapes, PlanError> {
        let links = chain_links(roadmap)?;
        let images = roadmap.try_foregrounds(i)?;
        roadmap
            .views()
            .iter()
            .zip(&images)
            .map(|(view, image)| {
                let mask = view.mask(i).ok_or(PlanError::NodeOutOfRange { node: i, len: view.len() })?;
                view_shapes(image, &mask, links, roadmap.params().preprocess.link_tolerance)
            })
            .collect()
    }

    /// Node `i`'s shapes: from the cache, read into it now, or (for a roadmap the cache
    /// was not made for) read without keeping them.
    fn shapes_of<'a>(&'a self, roadmap: &Roadmap, i: usize) -> Result<Cow<'a, [Vec<LinkShape>]>, PlanError> {
        let cells = self.shapes.0.get_or_init(|| (0..roadmap.len()).map(|_| OnceLock::new()).collect());
        let Some(cell) = cells.get(i).filter(|_| cells.len() == roadmap.len()) else {
            return self.node_shapes(roadmap, i).map(Cow::Owned);
        };
        if let Some(shapes) = cell.get() {
            return Ok(Cow::Borrowed(shapes.as_slice()));
        }
        let read = self.node_shapes(roadmap, i)?;
        Ok(Cow::Borrowed(cell.get_or_init(|| read).as_slice()))
    }

    /// Node `i`'s shapes if already read.
    fn cached(&self, i: usize) -> Option<&[Vec<LinkShape>]> {
        self.shapes.0.get()?.get(i)?.get().map(Vec::as_slice)
    }

    /// Why some link of one view cannot be bounded by its hull between the shapes `a`
    /// (in one pose) and `b` (in the other): the [`Unbounded`] bits of every link, 0
    /// when every link can be.
    fn view_unbounded(&self, a: &[LinkShape], b: &[LinkShape]) -> u8 {
        if a.len() != b.len() {
            return Unbounded::UNHELD;
        }
        a.iter().zip(b).fold(0, |bits, (sa, sb)| bits | self.link_unbounded(sa, sb))
    }

    /// Why one link cannot be bounded by its hull between the shapes `a` and `b`: the
    /// [`Unbounded`] bits, 0 when it can be (or is seen in neither pose). The link's
    /// points matched between the two poses are its junctions with the links it touches
    /// in both (the neighbours in the link order first: the chain's joints before
    /// contacts of links crossing it) and its centroid; the link is rigid, so the vector
    /// from the first junction to each other point turns and stretches with it.
    fn link_unbounded(&self, a: &LinkShape, b: &LinkShape) -> u8 {
        let (seen_a, seen_b) = (a.pixels >= LINK_MIN_PIXELS, b.pixels >= LINK_MIN_PIXELS);
        if seen_a != seen_b {
            // Seen once: the pose that sees it sees it well, or it just crossed the floor.
            return if a.pixels.max(b.pixels) >= self.veto_min_pixels {
                Unbounded::SEEN_ONCE
            } else {
                Unbounded::PIXELS
            };
        }
        if !seen_a {
            return 0;
        }
        let mut bits = 0;
        if changed(a.pixels as f32, b.pixels as f32, self.max_change) {
            bits |= Unbounded::PIXELS;
        }
        // The junctions with the links touched in both poses, in `a`'s order (the same
        // links in `b`'s order, as both are sorted alike); none: the link is not held.
        let (Some(oa), Some(ob)) = (common_junctions(a, b).next(), common_junctions(b, a).next()) else {
            return bits | Unbounded::UNHELD;
        };
        let others_a = common_junctions(a, b).skip(1).chain([a.centroid]);
        let others_b = common_junctions(b, a).skip(1).chain([b.centroid]);
        for (pa, pb) in others_a.zip(others_b) {
            let da = [pa[0] - oa[0], pa[1] - oa[1]];
            let db = [pb[0] - ob[0], pb[1] - ob[1]];
            let (la, lb) = (da[0].hypot(da[1]), db[0].hypot(db[1]));
            if la.max(lb) < self.min_link_px {
                continue;
            }
            if changed(la, lb, self.max_change) {
                bits |= Unbounded::STRETCHED;
            }
            let cos = ((da[0] * db[0] + da[1] * db[1]) / (la * lb)).clamp(-1.0, 1.0);
            if la >= self.min_link_px && lb >= self.min_link_px && cos.acos() > self.max_turn {
                bits |= Unbounded::TURNED;
            }
        }
        bits
    }

    /// True when the views' evidence (`a`, `b`: `[view][link]` shapes of the two poses)
    /// vetoes the hulls of every view: some view has a link that cannot be bounded for a
    /// reason of [`veto`](Self::veto).
    fn vetoed(&self, a: &[Vec<LinkShape>], b: &[Vec<LinkShape>]) -> bool {
        let reasons = self.veto.reasons();
        reasons != 0
            && (a.len() != b.len() || a.iter().zip(b).any(|(sa, sb)| self.view_unbounded(sa, sb) & reasons != 0))
    }

    /// Draws every view's sweep into `out` (each holding the two poses' union): every
    /// link's hull of both poses, or the whole image where the hulls are not trusted
    /// (a link not bounded in that view, or a veto from any view).
    fn sweep_views(&self, out: &mut [BitMask], a: &[Vec<LinkShape>], b: &[Vec<LinkShape>]) {
        let vetoed = self.vetoed(a, b);
        for ((mask, sa), sb) in out.iter_mut().zip(a).zip(b) {
            if !vetoed && self.view_unbounded(sa, sb) == 0 {
                self.draw_hulls(mask, sa, sb);
            } else {
                fill_all(mask);
            }
        }
    }

    /// Draws one view's links' hulls of both poses into `mask`.
    fn draw_hulls(&self, mask: &mut BitMask, a: &[LinkShape], b: &[LinkShape]) {
        with_hulls(|s| {
            for (sa, sb) in a.iter().zip(b) {
                s.points.clear();
                s.points.extend(sa.hull.iter().chain(&sb.hull).copied());
                fill_hull_with(mask, &s.points, self.radius, &mut s.pts, &mut s.hull);
            }
        });
    }
}

/// The junctions of `s` with the links that `t` touches too, in `s`'s order.
fn common_junctions<'a>(s: &'a LinkShape, t: &'a LinkShape) -> impl Iterator<Item = [f32; 2]> + 'a {
    s.junctions.iter().filter(|j| t.junctions.iter().any(|k| k.0 == j.0)).map(|j| j.1)
}

/// True when `a` and `b` differ by more than `max` of the larger.
fn changed(a: f32, b: f32, max: f32) -> bool {
    let hi = a.max(b);
    hi > 0.0 && (hi - a.min(b)) > max * hi
}

/// The roadmap's link colours, at least two.
fn chain_links(roadmap: &Roadmap) -> Result<&[LinkColor], PlanError> {
    let links = roadmap.params().preprocess.links.as_slice();
    if links.len() < 2 {
        return Err(PlanError::Missing {
            validator: "vitp",
            what: "the colours of at least two links (vrm build --link-colors)",
        });
    }
    Ok(links)
}

/// The link shapes of one view: `image`'s foreground pixels (`mask`) segmented by the
/// link colours `links` within `tolerance`.
fn view_shapes(
    image: &RgbImage,
    mask: &BitMask,
    links: &[LinkColor],
    tolerance: u16,
) -> Result<Vec<LinkShape>, PlanError> {
    let masks = segment_links(image, mask, links, tolerance).map_err(PlanError::Links)?;
    Ok(link_shapes(&masks))
}

impl MotionValidator for VisualItp {
    fn name(&self) -> &str {
        "vitp"
    }

    /// The nodes' shapes do not change as nodes are appended: the cache keeps them and
    /// gains an empty cell per new node (a roadmap that shrank starts a new cache).
    fn roadmap_grew(&mut self, roadmap: &Roadmap) -> bool {
        match self.shapes.0.get_mut() {
            Some(cells) if cells.len() <= roadmap.len() => cells.resize_with(roadmap.len(), OnceLock::new),
            Some(_) => self.shapes = ShapeCache::default(),
            None => {}
        }
        true
    }

    /// Refused without drawing: every view has an obstacle and no view's sweep is
    /// trusted (with the veto: some link cannot be bounded in some view).
    fn refuses_cheaply(&self, roadmap: &Roadmap, obstacles: &ObstacleSet, u: usize, v: usize) -> bool {
        let (Some(a), Some(b)) = (self.cached(u), self.cached(v)) else {
            return false;
        };
        let masks = obstacles.masks();
        !masks.is_empty()
            && masks.len() == a.len()
            && a.len() == b.len()
            && a.len() == roadmap.views().len()
            && masks.iter().all(|o| !o.is_empty())
            && (self.vetoed(a, b) || a.iter().zip(b).all(|(sa, sb)| self.view_unbounded(sa, sb) != 0))
    }

    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
        start_swept(roadmap, u, v, out)?;
        let (a, b) = (self.shapes_of(roadmap, u)?, self.shapes_of(roadmap, v)?);
        self.sweep_views(out, &a, &b);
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
        let links = chain_links(roadmap)?;
        let b = self.shapes_of(roadmap, node)?;
        // The pose's own shapes (read once, with the pose), else read now.
        let read;
        let a = match &pose.link_shapes {
            Some(shapes) => shapes.as_slice(),
            None => {
                let tolerance = roadmap.params().preprocess.link_tolerance;
                read = pose
                    .foregrounds
                    .iter()
                    .zip(&pose.masks)
                    .map(|(image, mask)| view_shapes(image, mask, links, tolerance))
                    .collect::<Result<Vec<_>, _>>()?;
                read.as_slice()
            }
        };
        self.sweep_views(out, a, &b);
        Ok(())
    }
}

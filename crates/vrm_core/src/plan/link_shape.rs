//! [`LinkShape`]: what the links segmented by colour show of a pose in one view (pixel
//! count, hull, centroid, junctions), read by a start or goal image
//! ([`PoseImage`](super::PoseImage)) and by [`VisualItp`](super::VisualItp).

use crate::plan::raster::convex_hull_into;
use crate::BitMask;

/// A link with fewer pixels in a view is not seen in it.
pub const LINK_MIN_PIXELS: u32 = 4;

/// What [`VisualItp`](crate::plan::VisualItp) reads of one link in one view: its pixels' convex hull, centroid,
/// and its junctions with the other links it touches (the centre of the pixels where
/// the two masks meet: a joint, or the place where the link lies on a static part).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinkShape {
    /// The link's pixels in this view.
    pub pixels: u32,
    /// Convex hull of the link's pixel centres (pixel coordinates, centres at `x + 0.5`),
    /// counter-clockwise; empty when the link is not seen.
    pub hull: Vec<[f32; 2]>,
    /// Centre of the link's pixels (`[0, 0]` when not seen).
    pub centroid: [f32; 2],
    /// `(other link, junction)`: where this link's mask touches another's, the
    /// neighbours in the link order first (`|other − this|` ascending, then `other`).
    pub junctions: Vec<(u16, [f32; 2])>,
}

/// The shapes of one view's link masks: each link's pixel count, hull, centroid and
/// junctions with the links it touches (see [`LinkShape`]).
#[must_use]
pub fn link_shapes(masks: &[BitMask]) -> Vec<LinkShape> {
    let seen: Vec<bool> = masks.iter().map(|m| m.count() >= LINK_MIN_PIXELS as usize).collect();
    let grown: Vec<Option<BitMask>> = masks.iter().zip(&seen).map(|(m, &s)| s.then(|| m.dilated(1))).collect();
    let mut shapes: Vec<LinkShape> = masks
        .iter()
        .zip(&seen)
        .map(|(m, &s)| LinkShape {
            pixels: u32::try_from(m.count()).unwrap_or(u32::MAX),
            hull: if s { pixel_hull(m) } else { Vec::new() },
            centroid: centre(m).unwrap_or_default(),
            junctions: Vec::new(),
        })
        .collect();
    for a in 0..masks.len() {
        for b in a + 1..masks.len() {
            let (Some(ga), Some(gb)) = (&grown[a], &grown[b]) else { continue };
            if let Some(j) = contact_centre(&masks[a], gb, &masks[b], ga) {
                let (ia, ib) = (u16::try_from(a).unwrap_or(u16::MAX), u16::try_from(b).unwrap_or(u16::MAX));
                shapes[a].junctions.push((ib, j));
                shapes[b].junctions.push((ia, j));
            }
        }
    }
    // The neighbours in the link order first (the chain's joints), then by index.
    for (l, shape) in shapes.iter_mut().enumerate() {
        shape.junctions.sort_by_key(|&(o, _)| ((o as usize).abs_diff(l), o));
    }
    shapes
}

/// The centre of the mask's pixels; `None` for an empty mask.
fn centre(mask: &BitMask) -> Option<[f32; 2]> {
    let mut sum = CentreSum::default();
    sum.add(mask.words(), mask.words_per_row() as usize);
    sum.mean()
}

/// The centre of the pixels where masks `a` and `b` touch: those of `a` in `b` grown by
/// one pixel (`b_grown`) and those of `b` in `a_grown`; `None` when they do not touch.
fn contact_centre(a: &BitMask, b_grown: &BitMask, b: &BitMask, a_grown: &BitMask) -> Option<[f32; 2]> {
    let mut sum = CentreSum::default();
    let mut both = Vec::with_capacity(a.words().len());
    for (m, g) in [(a, b_grown), (b, a_grown)] {
        both.clear();
        both.extend(m.words().iter().zip(g.words()).map(|(&x, &y)| x & y));
        sum.add(&both, m.words_per_row() as usize);
    }
    sum.mean()
}

/// The sum of pixel centres (`x + 0.5`, `y + 0.5`) of mask words, and their number.
#[derive(Default)]
struct CentreSum {
    x: f64,
    y: f64,
    n: u64,
}

impl CentreSum {
    /// Adds every set bit of a mask's `words` (`per_row` words a row).
    fn add(&mut self, words: &[u64], per_row: usize) {
        let per_row = per_row.max(1);
        for (wi, &word) in words.iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let bit = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                self.x += ((wi % per_row) * 64 + bit) as f64 + 0.5;
                self.y += (wi / per_row) as f64 + 0.5;
                self.n += 1;
            }
        }
    }

    /// The mean centre; `None` when no pixel was added.
    fn mean(&self) -> Option<[f32; 2]> {
        (self.n > 0).then(|| [(self.x / self.n as f64) as f32, (self.y / self.n as f64) as f32])
    }
}

/// The convex hull of the mask's pixel centres (from each row's first and last pixel).
fn pixel_hull(mask: &BitMask) -> Vec<[f32; 2]> {
    let mut pts = Vec::new();
    for y in 0..mask.height() {
        let row = mask.row(y);
        let first = row.iter().enumerate().find(|(_, &w)| w != 0).map(|(i, w)| i * 64 + w.trailing_zeros() as usize);
        let last =
            row.iter().enumerate().rev().find(|(_, &w)| w != 0).map(|(i, w)| i * 64 + 63 - w.leading_zeros() as usize);
        if let (Some(a), Some(b)) = (first, last) {
            let yc = y as f32 + 0.5;
            pts.push([a as f32 + 0.5, yc]);
            if b != a {
                pts.push([b as f32 + 0.5, yc]);
            }
        }
    }
    let mut hull = Vec::new();
    convex_hull_into(&mut pts, &mut hull);
    hull
}

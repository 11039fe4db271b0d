//! `st-hausdorff`: Shi-Tomasi features per link, compared by Hausdorff distance.
//!
//! A sample's [`StFeatures`] holds one point set per (view, link), view-major. The
//! distance of two samples is `Σ_sets d(A_s, B_s)` with `d` the Hausdorff distance
//! `max(sup_a inf_b |a − b|, sup_b inf_a |a − b|)` when both sets are non-empty, 0 when
//! both are empty, and a fixed penalty — the diagonal of the view, the largest distance
//! two points of the view can have — when exactly one is empty (a link seen in one pose
//! and not in the other is as far as it can be).

use super::shi_tomasi::{grey_from_rgb, link_corners, ShiTomasiParams};
use super::{FeatureError, FeatureMatrix};
use crate::{BitMask, RgbImage};

/// Hausdorff distance of two point sets; `None` when either is empty. `O(|a| · |b|)`.
#[must_use]
pub fn hausdorff(a: &[[f32; 2]], b: &[[f32; 2]]) -> Option<f32> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let directed = |p: &[[f32; 2]], q: &[[f32; 2]]| {
        p.iter()
            .map(|x| {
                q.iter()
                    .map(|y| {
                        let (dx, dy) = (x[0] - y[0], x[1] - y[1]);
                        dx * dx + dy * dy
                    })
                    .fold(f32::INFINITY, f32::min)
            })
            .fold(0.0f32, f32::max)
    };
    Some(directed(a, b).max(directed(b, a)).sqrt())
}

/// One sample's Shi-Tomasi features: a point set per (view, link), view-major.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StFeatures {
    /// Point sets (pixel-centre coordinates), one per (view, link).
    pub sets: Vec<Vec<[f32; 2]>>,
    /// Penalty of each set when exactly one side is empty (its view's diagonal).
    pub penalties: Vec<f32>,
}

/// The Shi-Tomasi features of one sample: for each view, for each of its link masks
/// (`links[v]`; when `links` is empty, one "link" per view = its nonzero foreground),
/// the corners of the foreground grey image restricted to that link.
pub fn st_features(
    views: &[RgbImage],
    links: &[Vec<BitMask>],
    params: &ShiTomasiParams,
) -> Result<StFeatures, FeatureError> {
    if !links.is_empty() && links.len() != views.len() {
        return Err(FeatureError::Inconsistent {
            sample: 0,
            what: format!("{} link-mask lists for {} views", links.len(), views.len()),
        });
    }
    let mut out = StFeatures::default();
    for (v, view) in views.iter().enumerate() {
        let grey = grey_from_rgb(view);
        let diag = (view.width() as f32).hypot(view.height() as f32);
        let fg;
        let masks: &[BitMask] = if links.is_empty() {
            fg = [BitMask::from_fn(view.width(), view.height(), |x, y| view.get(x, y) != Some([0, 0, 0]))];
            &fg
        } else {
            &links[v]
        };
        for (l, m) in masks.iter().enumerate() {
            if (m.width(), m.height()) != (view.width(), view.height()) {
                return Err(FeatureError::Inconsistent {
                    sample: 0,
                    what: format!(
                        "view {v} link {l}: mask {}x{} for image {}x{}",
                        m.width(),
                        m.height(),
                        view.width(),
                        view.height()
                    ),
                });
            }
            out.sets.push(link_corners(&grey, m, params));
            out.penalties.push(diag);
        }
    }
    Ok(out)
}

/// The `st-hausdorff` distance of two samples (see the module docs). Sets are matched
/// by position; a set missing on one side counts as empty. Symmetric bit for bit.
#[must_use]
pub fn st_distance(a: &StFeatures, b: &StFeatures) -> f32 {
    let n = a.sets.len().max(b.sets.len());
    let empty: Vec<[f32; 2]> = Vec::new();
    let mut total = 0.0f32;
    for s in 0..n {
        let sa = a.sets.get(s).unwrap_or(&empty);
        let sb = b.sets.get(s).unwrap_or(&empty);
        total += match hausdorff(sa, sb) {
            Some(d) => d,
            None if sa.is_empty() && sb.is_empty() => 0.0,
            None => {
                let pa = a.penalties.get(s).copied().unwrap_or(0.0);
                let pb = b.penalties.get(s).copied().unwrap_or(0.0);
                pa.max(pb)
            }
        };
    }
    total
}

/// A cheap vector embedding for candidate generation: per set, its bounding box
/// `(min x, min y, max x, max y)` and centroid (6 values; a non-empty set's bounding box
/// differences are lower bounds of the Hausdorff distance); an empty set is placed at
/// `−penalty / sqrt(6)` in every coordinate. All samples must have the same set count.
pub fn st_embedding(features: &[StFeatures]) -> Result<FeatureMatrix, FeatureError> {
    let sets = features.first().map_or(0, |f| f.sets.len());
    let dim = 6 * sets;
    let mut data = Vec::with_capacity(features.len() * dim);
    for (i, f) in features.iter().enumerate() {
        if f.sets.len() != sets {
            return Err(FeatureError::Inconsistent {
                sample: i,
                what: format!("{} feature sets, expected {sets}", f.sets.len()),
            });
        }
        for (s, pts) in f.sets.iter().enumerate() {
            if pts.is_empty() {
                let v = -f.penalties.get(s).copied().unwrap_or(0.0) / 6f32.sqrt();
                data.extend_from_slice(&[v; 6]);
                continue;
            }
            let (mut lo, mut hi, mut sum) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2], [0.0f64; 2]);
            for p in pts {
                for c in 0..2 {
                    lo[c] = lo[c].min(p[c]);
                    hi[c] = hi[c].max(p[c]);
                    sum[c] += f64::from(p[c]);
                }
            }
            let m = pts.len() as f64;
            data.extend_from_slice(&[lo[0], lo[1], hi[0], hi[1], (sum[0] / m) as f32, (sum[1] / m) as f32]);
        }
    }
    FeatureMatrix::new(features.len(), dim, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hausdorff_by_hand() {
        let a = [[0.0, 0.0], [1.0, 0.0]];
        let b = [[0.0, 0.0], [4.0, 3.0]];
        // a->b: max(0, dist((1,0),(0,0))=1) = 1; b->a: dist((4,3),(1,0)) = sqrt(18).
        assert!((hausdorff(&a, &b).unwrap() - 18f32.sqrt()).abs() < 1e-6);
        assert_eq!(hausdorff(&a, &a), Some(0.0));
        assert_eq!(hausdorff(&a, &[]), None);
        let single = [[3.0, 4.0]];
        assert_eq!(hausdorff(&[[0.0, 0.0]], &single), Some(5.0));
        // Subset: the superset's extra far point decides.
        let c = [[0.0, 0.0], [1.0, 0.0], [10.0, 0.0]];
        assert_eq!(hausdorff(&a, &c), Some(9.0));
    }

    #[test]
    fn st_distance_sums_links_with_empty_penalty() {
        let a = StFeatures { sets: vec![vec![[0.0, 0.0]], vec![], vec![]], penalties: vec![50.0; 3] };
        let b = StFeatures { sets: vec![vec![[3.0, 4.0]], vec![[1.0, 1.0]], vec![]], penalties: vec![50.0; 3] };
        assert_eq!(st_distance(&a, &b), 5.0 + 50.0 + 0.0);
        assert_eq!(st_distance(&a, &b), st_distance(&b, &a));
        let e = st_embedding(&[a, b]).unwrap();
        assert_eq!(e.dim, 18);
        assert_eq!(&e.row(1)[..6], &[3.0, 4.0, 3.0, 4.0, 3.0, 4.0]);
    }

    #[test]
    fn features_per_link_mask() {
        let mut img = RgbImage::new(40, 40);
        for y in 5..15 {
            for x in 5..15 {
                img.put(x, y, [200, 200, 200]);
            }
        }
        for y in 25..35 {
            for x in 20..35 {
                img.put(x, y, [90, 90, 90]);
            }
        }
        let l0 = BitMask::from_fn(40, 40, |x, y| (5..15).contains(&x) && (5..15).contains(&y));
        let l1 = BitMask::from_fn(40, 40, |x, y| (20..35).contains(&x) && (25..35).contains(&y));
        let params = ShiTomasiParams { max_corners: 4, quality_level: 0.1, min_distance: 3.0, block_size: 3 };
        let f = st_features(&[img.clone()], &[vec![l0, l1]], &params).unwrap();
        assert_eq!(f.sets.len(), 2);
        assert_eq!(f.sets[0].len(), 4);
        assert!(f.sets[0].iter().all(|p| p[0] < 17.0 && p[1] < 17.0));
        assert_eq!(f.sets[1].len(), 4, "the second square's corners: {:?}", f.sets[1]);
        assert!(f.sets[1].iter().all(|p| p[0] > 18.0 && p[1] > 23.0));
        let whole = st_features(&[img], &[], &ShiTomasiParams { max_corners: 0, ..params }).unwrap();
        assert_eq!(whole.sets.len(), 1);
        assert!(whole.sets[0].len() >= 8, "{:?}", whole.sets[0]);
    }
}

//! Shi-Tomasi "good features to track" (Shi & Tomasi 1994), as OpenCV's
//! `goodFeaturesToTrack` with `useHarrisDetector = false`:
//!
//! 1. Sobel 3×3 gradients `Ix, Iy` (borders replicated);
//! 2. the structure tensor `[ΣIx², ΣIxIy; ΣIxIy, ΣIy²]` summed over a `block_size²` window;
//! 3. its minimum eigenvalue `λ = (a + c)/2 − sqrt(((a − c)/2)² + b²)` per pixel;
//! 4. keep pixels with `λ > quality_level · max λ` (max over the mask) that are a 3×3
//!    local maximum, inside the mask and not on the image border;
//! 5. strongest first (ties: row, then column), greedily drop any closer than
//!    `min_distance` to an accepted one, stop at `max_corners` (0 = no limit).
//!
//! Corners are returned as pixel centres `(x + 0.5, y + 0.5)`, the convention of
//! [`crate::TrackedPoint`].

use crate::{BitMask, RgbImage};

/// A single-channel `f32` image, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct GreyImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width · height` values, row-major.
    pub data: Vec<f32>,
}

impl GreyImage {
    /// A black image.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        Self { width, height, data: vec![0.0; width as usize * height as usize] }
    }

    #[inline]
    fn at_clamped(&self, x: i64, y: i64) -> f32 {
        let x = x.clamp(0, i64::from(self.width) - 1) as usize;
        let y = y.clamp(0, i64::from(self.height) - 1) as usize;
        self.data[y * self.width as usize + x]
    }
}

/// Luma `0.299 R + 0.587 G + 0.114 B` (0..255).
#[must_use]
pub fn grey_from_rgb(image: &RgbImage) -> GreyImage {
    let data = image
        .as_raw()
        .chunks_exact(3)
        .map(|p| 0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2]))
        .collect();
    GreyImage { width: image.width(), height: image.height(), data }
}

/// Parameters of [`good_features_to_track`] (OpenCV's names and meaning).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShiTomasiParams {
    /// At most this many corners, strongest first; 0 = no limit (default 32).
    pub max_corners: usize,
    /// Minimum accepted quality relative to the strongest response (default 0.01).
    pub quality_level: f32,
    /// Minimum Euclidean distance between returned corners, pixels (default 3).
    pub min_distance: f32,
    /// Side of the window the structure tensor is summed over (default 3).
    pub block_size: usize,
}

impl Default for ShiTomasiParams {
    fn default() -> Self {
        Self { max_corners: 32, quality_level: 0.01, min_distance: 3.0, block_size: 3 }
    }
}

/// The minimum eigenvalue of the structure tensor at every pixel (row-major, f32).
#[must_use]
pub fn min_eigenvalue_map(grey: &GreyImage, block_size: usize) -> Vec<f32> {
    let (w, h) = (grey.width as usize, grey.height as usize);
    let n = w * h;
    if n == 0 {
        return Vec::new();
    }
    let mut gxx = vec![0.0f64; n];
    let mut gxy = vec![0.0f64; n];
    let mut gyy = vec![0.0f64; n];
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            let p = |dx: i64, dy: i64| f64::from(grey.at_clamped(x + dx, y + dy));
            let gx = (p(1, -1) + 2.0 * p(1, 0) + p(1, 1)) - (p(-1, -1) + 2.0 * p(-1, 0) + p(-1, 1));
            let gy = (p(-1, 1) + 2.0 * p(0, 1) + p(1, 1)) - (p(-1, -1) + 2.0 * p(0, -1) + p(1, -1));
            let i = y as usize * w + x as usize;
            gxx[i] = gx * gx;
            gxy[i] = gx * gy;
            gyy[i] = gy * gy;
        }
    }
    let b = block_size.max(1) as i64;
    let lo = -(b / 2); // OpenCV's default anchor: the window's centre (b / 2)
    let box_sum = |m: &[f64]| -> Vec<f64> {
        // Separable sum with replicated borders.
        let mut tmp = vec![0.0f64; n];
        for y in 0..h {
            for x in 0..w as i64 {
                let mut s = 0.0;
                for d in lo..lo + b {
                    s += m[y * w + (x + d).clamp(0, w as i64 - 1) as usize];
                }
                tmp[y * w + x as usize] = s;
            }
        }
        let mut out = vec![0.0f64; n];
        for y in 0..h as i64 {
            for x in 0..w {
                let mut s = 0.0;
                for d in lo..lo + b {
                    s += tmp[(y + d).clamp(0, h as i64 - 1) as usize * w + x];
                }
                out[y as usize * w + x] = s;
            }
        }
        out
    };
    let (a, bb, c) = (box_sum(&gxx), box_sum(&gxy), box_sum(&gyy));
    (0..n)
        .map(|i| {
            let half_tr = 0.5 * (a[i] + c[i]);
            let half_diff = 0.5 * (a[i] - c[i]);
            let l = half_tr - (half_diff * half_diff + bb[i] * bb[i]).sqrt();
            l.max(0.0) as f32
        })
        .collect()
}

/// Shi-Tomasi corners of `grey` inside `mask` (all pixels when `None`; a mask of another
/// size selects nothing). See the module docs.
#[must_use]
pub fn good_features_to_track(grey: &GreyImage, mask: Option<&BitMask>, params: &ShiTomasiParams) -> Vec<[f32; 2]> {
    let (w, h) = (grey.width as usize, grey.height as usize);
    if w < 3 || h < 3 {
        return Vec::new();
    }
    if let Some(m) = mask {
        if (m.width() as usize, m.height() as usize) != (w, h) {
            return Vec::new();
        }
    }
    let inside = |x: usize, y: usize| mask.is_none_or(|m| m.get(x as u32, y as u32));
    let eig = min_eigenvalue_map(grey, params.block_size);
    let mut max = 0.0f32;
    for y in 0..h {
        for x in 0..w {
            if inside(x, y) {
                max = max.max(eig[y * w + x]);
            }
        }
    }
    if max <= 0.0 {
        return Vec::new();
    }
    let thr = max * params.quality_level.max(0.0);
    // Thresholded to zero as OpenCV does before the 3x3 local-maximum test.
    let val = |x: usize, y: usize| {
        let v = eig[y * w + x];
        if v > thr {
            v
        } else {
            0.0
        }
    };
    let mut cands: Vec<(f32, u32, u32)> = Vec::new();
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let v = val(x, y);
            if v == 0.0 || !inside(x, y) {
                continue;
            }
            let mut is_max = true;
            'n: for yy in y - 1..=y + 1 {
                for xx in x - 1..=x + 1 {
                    if val(xx, yy) > v {
                        is_max = false;
                        break 'n;
                    }
                }
            }
            if is_max {
                cands.push((v, y as u32, x as u32));
            }
        }
    }
    cands.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let limit = if params.max_corners == 0 { usize::MAX } else { params.max_corners };
    let md = params.min_distance.max(0.0);
    let md2 = md * md;
    // Grid of accepted corners with cells of side min_distance.
    let cell = md.max(1.0);
    let gw = (w as f32 / cell).ceil() as usize + 1;
    let gh = (h as f32 / cell).ceil() as usize + 1;
    let mut grid: Vec<Vec<(f32, f32)>> = vec![Vec::new(); gw * gh];
    let mut out = Vec::new();
    for (_, y, x) in cands {
        if out.len() >= limit {
            break;
        }
        let (fx, fy) = (x as f32, y as f32);
        let (cx, cy) = ((fx / cell) as usize, (fy / cell) as usize);
        let mut ok = true;
        if md2 > 0.0 {
            'g: for gy in cy.saturating_sub(1)..=(cy + 1).min(gh - 1) {
                for gx in cx.saturating_sub(1)..=(cx + 1).min(gw - 1) {
                    for &(px, py) in &grid[gy * gw + gx] {
                        let (dx, dy) = (px - fx, py - fy);
                        if dx * dx + dy * dy < md2 {
                            ok = false;
                            break 'g;
                        }
                    }
                }
            }
        }
        if ok {
            grid[cy * gw + cx].push((fx, fy));
            out.push([fx + 0.5, fy + 0.5]);
        }
    }
    out
}

/// Shi-Tomasi corners of one link: the grey image restricted to `link` (zero outside
/// it), candidates in `link` dilated by one pixel (so the link's silhouette edges and
/// corners count); computed on the dilated mask's bounding box plus a margin.
pub(crate) fn link_corners(grey: &GreyImage, link: &BitMask, params: &ShiTomasiParams) -> Vec<[f32; 2]> {
    let dil = dilate(link);
    let Some((x0, y0, x1, y1)) = dil.bounding_box() else {
        return Vec::new();
    };
    let margin = params.block_size as u32 / 2 + 2;
    let (cx0, cy0) = (x0.saturating_sub(margin), y0.saturating_sub(margin));
    let cx1 = (x1 + margin).min(grey.width - 1);
    let cy1 = (y1 + margin).min(grey.height - 1);
    let (cw, ch) = (cx1 - cx0 + 1, cy1 - cy0 + 1);
    let mut crop = GreyImage::new(cw, ch);
    for y in 0..ch {
        for x in 0..cw {
            let (gx, gy) = (cx0 + x, cy0 + y);
            if link.get(gx, gy) {
                crop.data[(y * cw + x) as usize] = grey.data[(gy * grey.width + gx) as usize];
            }
        }
    }
    let mask = BitMask::from_fn(cw, ch, |x, y| dil.get(cx0 + x, cy0 + y));
    let mut pts = good_features_to_track(&crop, Some(&mask), params);
    for p in &mut pts {
        p[0] += cx0 as f32;
        p[1] += cy0 as f32;
    }
    pts
}

/// The mask dilated by one pixel (3×3).
pub(crate) fn dilate(m: &BitMask) -> BitMask {
    let (w, h) = (m.width(), m.height());
    let mut out = BitMask::new(w, h);
    for y in 0..h {
        for x in 0..w {
            if m.get(x, y) {
                for yy in y.saturating_sub(1)..=(y + 1).min(h.saturating_sub(1)) {
                    for xx in x.saturating_sub(1)..=(x + 1).min(w.saturating_sub(1)) {
                        out.set(xx, yy, true);
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32, inside: impl Fn(f32, f32) -> bool) -> GreyImage {
        let mut g = GreyImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                if inside(x as f32 + 0.5, y as f32 + 0.5) {
                    g.data[(y * w + x) as usize] = 200.0;
                }
            }
        }
        g
    }

    fn near(pts: &[[f32; 2]], want: [f32; 2], tol: f32) -> bool {
        pts.iter().any(|p| (p[0] - want[0]).hypot(p[1] - want[1]) <= tol)
    }

    #[test]
    fn rectangle_corners_within_one_pixel() {
        // Pixels 10..=29 x 15..=34: geometric corners at (10,15), (30,15), (10,35), (30,35).
        let g = image(48, 48, |x, y| (10.0..30.0).contains(&x) && (15.0..35.0).contains(&y));
        let params = ShiTomasiParams { max_corners: 4, quality_level: 0.1, min_distance: 5.0, block_size: 3 };
        let pts = good_features_to_track(&g, None, &params);
        assert_eq!(pts.len(), 4, "{pts:?}");
        for c in [[10.0, 15.0], [30.0, 15.0], [10.0, 35.0], [30.0, 35.0]] {
            assert!(near(&pts, c, 1.0), "corner {c:?} not found in {pts:?}");
        }
    }

    #[test]
    fn triangle_vertices_found() {
        // Right triangle with vertices (8, 8), (40, 8), (8, 40).
        let g = image(50, 50, |x, y| x >= 8.0 && y >= 8.0 && x + y <= 48.0);
        let params = ShiTomasiParams { max_corners: 3, quality_level: 0.05, min_distance: 6.0, block_size: 3 };
        let pts = good_features_to_track(&g, None, &params);
        assert_eq!(pts.len(), 3, "{pts:?}");
        for c in [[8.0, 8.0], [40.0, 8.0], [8.0, 40.0]] {
            assert!(near(&pts, c, 2.0), "vertex {c:?} not found in {pts:?}");
        }
    }

    #[test]
    fn min_distance_max_corners_and_mask() {
        // A checkerboard of 4-pixel squares: many equally strong corners 4 px apart.
        let g = image(40, 40, |x, y| ((x as u32 / 4) + (y as u32 / 4)).is_multiple_of(2));
        let all = good_features_to_track(
            &g,
            None,
            &ShiTomasiParams { max_corners: 0, min_distance: 0.0, ..Default::default() },
        );
        for md in [5.0f32, 9.0] {
            let params = ShiTomasiParams { max_corners: 0, min_distance: md, ..Default::default() };
            let pts = good_features_to_track(&g, None, &params);
            assert!(!pts.is_empty() && pts.len() < all.len());
            for (i, a) in pts.iter().enumerate() {
                for b in &pts[i + 1..] {
                    assert!((a[0] - b[0]).hypot(a[1] - b[1]) >= md, "{a:?} {b:?}");
                }
            }
        }
        let capped = good_features_to_track(&g, None, &ShiTomasiParams { max_corners: 7, ..Default::default() });
        assert_eq!(capped.len(), 7);
        let mask = BitMask::from_fn(40, 40, |x, _| x < 20);
        let left = good_features_to_track(&g, Some(&mask), &ShiTomasiParams { max_corners: 0, ..Default::default() });
        assert!(!left.is_empty() && left.iter().all(|p| p[0] < 20.0));
    }

    #[test]
    fn link_restriction_finds_the_link_silhouette() {
        // Two touching "links" of equal intensity: without restriction their common
        // boundary is invisible; restricted to link 1 its own 4 corners appear.
        let g = image(60, 30, |x, y| (5.0..55.0).contains(&x) && (10.0..20.0).contains(&y));
        let link1 = BitMask::from_fn(60, 30, |x, y| (30..55).contains(&x) && (10..20).contains(&y));
        let params = ShiTomasiParams { max_corners: 4, quality_level: 0.1, min_distance: 4.0, block_size: 3 };
        let pts = link_corners(&g, &link1, &params);
        assert_eq!(pts.len(), 4, "{pts:?}");
        for c in [[30.0, 10.0], [55.0, 10.0], [30.0, 20.0], [55.0, 20.0]] {
            assert!(near(&pts, c, 1.5), "corner {c:?} not in {pts:?}");
        }
    }
}

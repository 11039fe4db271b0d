//! Raster geometry of the swept images, on [`BitMask`]s in pixel coordinates (pixel
//! centres at `x + 0.5`, as [`crate::TrackedPoint`]): thick segments
//! ([`draw_segment`]), grown convex hulls ([`fill_hull`]; Andrew's monotone chain), the
//! orientation of point triangles, and the chamfer distance transform inside a mask
//! (the robot's thickness, [`robot_half_width`](crate::plan::robot_half_width)).

use crate::BitMask;

/// Sets every pixel of `mask` (in place).
pub(super) fn fill_all(mask: &mut BitMask) {
    let (w, per_row) = (mask.width(), mask.words_per_row() as usize);
    let last = if w % 64 == 0 { !0 } else { (1u64 << (w % 64)) - 1 };
    for row in mask.words_mut().chunks_exact_mut(per_row.max(1)) {
        row.fill(!0);
        if let Some(l) = row.last_mut() {
            *l = last;
        }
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
pub(super) fn fill_hull_with(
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
pub(super) fn signed_area(a: [f32; 2], b: [f32; 2], c: [f32; 2]) -> f32 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Indices of three points of `pts` spanning the largest-ish triangle: the first point,
/// the point farthest from it, and the point farthest from the line through both;
/// `None` for fewer than three points.
pub(super) fn orientation_triangle(pts: &[[f32; 2]]) -> Option<[usize; 3]> {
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
pub(super) fn convex_hull_into(pts: &mut Vec<[f32; 2]>, hull: &mut Vec<[f32; 2]>) {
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

/// For every pixel of `mask`, its distance to the nearest pixel outside it (chamfer
/// 1/√2, the image border counting as outside) less half a pixel, 0 off the mask.
pub(super) fn inside_distance(mask: &BitMask) -> Vec<f32> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// xorshift, deterministic (the same sequence as the plan tests' generator).
    struct Rng(u64);

    impl Rng {
        fn below(&mut self, n: u32) -> u32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 % u64::from(n.max(1))) as u32
        }
    }

    fn pixel(w: u32, h: u32, px: u32, py: u32) -> BitMask {
        BitMask::from_fn(w, h, |x, y| x == px && y == py)
    }

    #[test]
    fn fill_hull_fills_points_strokes_and_polygons() {
        let mut m = BitMask::new(12, 12);
        fill_hull(&mut m, &[[5.5, 5.5]], 0.5);
        assert_eq!(m, pixel(12, 12, 5, 5));
        let mut m = BitMask::new(12, 12);
        fill_hull(&mut m, &[[1.5, 1.5], [9.5, 1.5], [5.5, 1.5]], 0.5);
        assert_eq!(m, BitMask::from_fn(12, 12, |x, y| y == 1 && (1..=9).contains(&x)));
        // A triangle with its vertices in any order, duplicates and a non-finite point.
        let mut m = BitMask::new(12, 12);
        fill_hull(&mut m, &[[10.5, 1.5], [1.5, 1.5], [f32::NAN, 0.0], [1.5, 10.5], [1.5, 1.5]], 0.5);
        assert_eq!(m, BitMask::from_fn(12, 12, |x, y| x >= 1 && y >= 1 && x + y <= 11));
        let mut m = BitMask::new(12, 12);
        fill_hull(&mut m, &[], 3.0);
        assert!(m.is_empty());
    }

    /// Squared distance from `p` to the segment `a–b`, in f64.
    fn segment_dist2(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
        (a[0] + t * dx - p[0]).powi(2) + (a[1] + t * dy - p[1]).powi(2)
    }

    /// Squared distance from `p` to the convex hull of `pts` (0 inside), by brute force: a
    /// hull edge has every point on its left (or on it); inside is left of every hull edge.
    fn hull_dist2(p: [f64; 2], pts: &[[f64; 2]]) -> f64 {
        let cross =
            |a: [f64; 2], b: [f64; 2], c: [f64; 2]| (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        let mut edges = Vec::new();
        for (i, &a) in pts.iter().enumerate() {
            for (j, &b) in pts.iter().enumerate() {
                if i != j && a != b && pts.iter().all(|&c| cross(a, b, c) >= 0.0) {
                    edges.push((a, b));
                }
            }
        }
        let nearest = pts.iter().map(|&a| segment_dist2(p, a, a)).fold(f64::INFINITY, f64::min);
        let to_edges = edges.iter().map(|&(a, b)| segment_dist2(p, a, b)).fold(nearest, f64::min);
        let area_spanned = pts.iter().any(|&a| pts.iter().any(|&b| pts.iter().any(|&c| cross(a, b, c).abs() > 1e-9)));
        if area_spanned && edges.iter().all(|&(a, b)| cross(a, b, p) >= 0.0) {
            0.0
        } else {
            to_edges
        }
    }

    /// Checks `mask` against the reference distance `dist2(pixel centre)`: pixels clearly
    /// within `r` (a slack for the f32 arithmetic) are set, pixels clearly outside are not.
    fn assert_drawn(mask: &BitMask, r: f64, dist2: impl Fn([f64; 2]) -> f64, what: &str) -> (usize, usize) {
        let r2 = r * r;
        let (mut inside, mut outside) = (0, 0);
        for y in 0..mask.height() {
            for x in 0..mask.width() {
                let d2 = dist2([f64::from(x) + 0.5, f64::from(y) + 0.5]);
                if d2 <= r2 - 1e-3 {
                    assert!(mask.get(x, y), "{what}: ({x}, {y}) at distance² {d2} ≤ {r2} is not drawn");
                    inside += 1;
                } else if d2 > r2 + 1e-3 {
                    assert!(!mask.get(x, y), "{what}: ({x}, {y}) at distance² {d2} > {r2} is drawn");
                    outside += 1;
                }
            }
        }
        (inside, outside)
    }

    #[test]
    fn draw_segment_and_fill_hull_agree_with_brute_force_distances() {
        let mut rng = Rng(0x7e57_5e9e_a11d_0c0a);
        // Coordinates on a 1/8 px lattice from 4 px outside the 24x16 mask to 4 px beyond it.
        let coord = |rng: &mut Rng, len: u32| (rng.below(8 * (len + 8)) as f32) / 8.0 - 4.0;
        let (mut inside, mut outside, mut clipped) = (0, 0, 0);
        for case in 0..300 {
            let a = [coord(&mut rng, 24), coord(&mut rng, 16)];
            let b = if case % 10 == 0 { a } else { [coord(&mut rng, 24), coord(&mut rng, 16)] };
            let radius = rng.below(13) as f32 / 4.0; // 0 to 3 px: below 0.5 draws at 0.5
            let mut m = BitMask::new(24, 16);
            draw_segment(&mut m, a, b, radius);
            let r = f64::from(radius.max(0.5));
            let (a64, b64) = (a.map(f64::from), b.map(f64::from));
            let (i, o) =
                assert_drawn(&m, r, |p| segment_dist2(p, a64, b64), &format!("segment {a:?}-{b:?} r {radius}"));
            inside += i;
            outside += o;
            let off = |p: [f32; 2]| p[0] < 0.0 || p[1] < 0.0 || p[0] > 24.0 || p[1] > 16.0;
            clipped += usize::from((off(a) || off(b)) && i > 0);
        }
        assert!(inside > 1000 && outside > 1000 && clipped > 20, "{inside} {outside} {clipped}");
        // Hulls of 1 to 7 points.
        let (mut inside, mut outside) = (0, 0);
        for case in 0..200 {
            let pts: Vec<[f32; 2]> = (0..1 + case % 7).map(|_| [coord(&mut rng, 24), coord(&mut rng, 16)]).collect();
            let radius = rng.below(9) as f32 / 4.0;
            let mut m = BitMask::new(24, 16);
            fill_hull(&mut m, &pts, radius);
            let r = f64::from(radius.max(0.5));
            let p64: Vec<[f64; 2]> = pts.iter().map(|p| p.map(f64::from)).collect();
            let (i, o) = assert_drawn(&m, r, |p| hull_dist2(p, &p64), &format!("hull {pts:?} r {radius}"));
            inside += i;
            outside += o;
        }
        assert!(inside > 3000 && outside > 3000, "{inside} {outside}");
        // Non-finite ends draw nothing; an empty mask takes no pixel.
        let mut m = BitMask::new(8, 8);
        draw_segment(&mut m, [f32::NAN, 1.0], [2.0, 2.0], 1.0);
        draw_segment(&mut m, [1.0, 1.0], [2.0, f32::INFINITY], 1.0);
        assert!(m.is_empty());
        draw_segment(&mut m, [1.5, 1.5], [1.5, 1.5], f32::NAN);
        assert_eq!(m, pixel(8, 8, 1, 1), "a non-finite radius draws the thinnest stroke");
        let mut empty = BitMask::new(0, 0);
        draw_segment(&mut empty, [0.0, 0.0], [3.0, 3.0], 2.0);
        fill_hull(&mut empty, &[[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]], 2.0);
        assert_eq!(empty.count(), 0);
    }

    #[test]
    fn convex_hull_is_counter_clockwise_without_inner_or_collinear_points() {
        let mut pts = vec![[0.0, 0.0], [4.0, 0.0], [2.0, 0.0], [4.0, 4.0], [1.0, 2.0], [0.0, 4.0], [4.0, 4.0]];
        let mut hull = Vec::new();
        convex_hull_into(&mut pts, &mut hull);
        assert_eq!(hull, vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]]);
        assert!((0..4).all(|i| signed_area(hull[i], hull[(i + 1) % 4], hull[(i + 2) % 4]) > 0.0));
        assert_eq!(orientation_triangle(&[[0.0, 0.0], [1.0, 0.0], [5.0, 0.0], [2.0, 3.0]]), Some([0, 2, 3]));
        assert_eq!(orientation_triangle(&[[0.0, 0.0], [1.0, 0.0]]), None);
    }

    #[test]
    fn inside_distance_is_the_chamfer_distance_to_the_outside_less_half_a_pixel() {
        let block = BitMask::from_fn(7, 7, |x, y| (2..=4).contains(&x) && (2..=4).contains(&y));
        let d = inside_distance(&block);
        assert_eq!(d[3 * 7 + 3], 1.5, "the centre is two steps from the outside");
        assert_eq!(d[2 * 7 + 2], 0.5);
        assert_eq!(d[3 * 7 + 2], 0.5);
        assert_eq!(d[0], 0.0, "off the mask");
        // The image border counts as outside.
        let full = BitMask::from_fn(3, 1, |_, _| true);
        assert_eq!(inside_distance(&full), vec![0.5, 0.5, 0.5]);
        fill_all(&mut BitMask::new(0, 0));
        // Widths below, at and across the 64-pixel words.
        for w in [1, 63, 64, 65, 70, 128, 130] {
            let mut m = BitMask::new(w, 3);
            fill_all(&mut m);
            assert_eq!(m.count(), 3 * w as usize, "width {w}");
            assert!((0..3).all(|y| (0..w).all(|x| m.get(x, y))), "width {w}: every pixel set");
        }
    }

    /// The octile (chamfer 1/√2) distance from every pixel of `mask` to the nearest pixel
    /// off it, by brute force over the pixels off the mask and the ring of pixels just
    /// outside the image, less half a pixel; 0 off the mask.
    fn octile_reference(mask: &BitMask) -> Vec<f32> {
        let (w, h) = (mask.width() as i64, mask.height() as i64);
        let outside: Vec<(i64, i64)> = (-1..=h)
            .flat_map(|y| (-1..=w).map(move |x| (x, y)))
            .filter(|&(x, y)| x < 0 || y < 0 || x >= w || y >= h || !mask.get(x as u32, y as u32))
            .collect();
        let mut d = Vec::new();
        for y in 0..h {
            for x in 0..w {
                if !mask.get(x as u32, y as u32) {
                    d.push(0.0);
                    continue;
                }
                let best = outside
                    .iter()
                    .map(|&(ox, oy)| {
                        let (dx, dy) = ((ox - x).abs() as f64, (oy - y).abs() as f64);
                        dx.max(dy) - dx.min(dy) + std::f64::consts::SQRT_2 * dx.min(dy)
                    })
                    .fold(f64::INFINITY, f64::min);
                d.push((best - 0.5) as f32);
            }
        }
        d
    }

    #[test]
    fn inside_distance_agrees_with_the_brute_force_octile_distance() {
        let mut rng = Rng(0x0c7a_11e5_d157_a9ce);
        let mut deep = 0;
        for case in 0..60 {
            let (w, h) = (1 + rng.below(14), 1 + rng.below(11));
            // Masks from empty to full, with blobs and holes.
            let fill = rng.below(11);
            let mut m = BitMask::from_fn(w, h, |_, _| rng.below(10) < fill);
            if case % 4 == 0 {
                m = BitMask::from_fn(w, h, |_, _| true);
            }
            let got = inside_distance(&m);
            let want = octile_reference(&m);
            assert_eq!(got.len(), want.len());
            for (i, (g, r)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (g - r).abs() < 1e-4,
                    "{w}x{h} case {case}: pixel ({}, {}) {g} against {r}",
                    i as u32 % w,
                    i as u32 / w
                );
            }
            deep += want.iter().filter(|&&v| v > 1.0).count();
        }
        assert!(deep > 50, "pixels more than one step inside: {deep}");
    }

    #[test]
    fn strokes_that_touch_the_mask_from_outside_draw_their_edge_pixels() {
        // A stroke of radius 0.5 along the right border x = 8 reaches the centres of the
        // last column (x = 7.5) exactly, as along the bottom border y = 8 the last row.
        let mut m = BitMask::new(8, 8);
        draw_segment(&mut m, [8.0, 2.5], [8.0, 5.5], 0.5);
        assert_eq!(m, BitMask::from_fn(8, 8, |x, y| x == 7 && (2..=5).contains(&y)));
        let mut m = BitMask::new(8, 8);
        draw_segment(&mut m, [2.5, 8.0], [5.5, 8.0], 0.5);
        assert_eq!(m, BitMask::from_fn(8, 8, |x, y| y == 7 && (2..=5).contains(&x)));
        // And along the left and top borders.
        let mut m = BitMask::new(8, 8);
        draw_segment(&mut m, [0.0, 2.5], [0.0, 5.5], 0.5);
        draw_segment(&mut m, [2.5, 0.0], [5.5, 0.0], 0.5);
        assert_eq!(
            m,
            BitMask::from_fn(8, 8, |x, y| (x == 0 && (2..=5).contains(&y)) || (y == 0 && (2..=5).contains(&x)))
        );
    }

    #[test]
    fn orientation_triangle_takes_the_farthest_point_and_the_largest_triangle() {
        let mut rng = Rng(0x3a1e_77b0_95c4_d00d);
        for case in 0..200 {
            // Away from the origin, on a 1/4 px lattice (ties are possible and either is right).
            let n = 3 + (case % 6) as usize;
            let pts: Vec<[f32; 2]> =
                (0..n).map(|_| [40.0 + rng.below(200) as f32 / 4.0, 70.0 + rng.below(160) as f32 / 4.0]).collect();
            let [first, i1, i2] = orientation_triangle(&pts).unwrap();
            assert_eq!(first, 0);
            assert!(i1 != 0 && i2 != 0 && i1 != i2 && i1 < n && i2 < n, "{pts:?}: {i1} {i2}");
            let d2 = |p: [f32; 2]| f64::from(p[0] - pts[0][0]).powi(2) + f64::from(p[1] - pts[0][1]).powi(2);
            let far = pts[1..].iter().map(|&p| d2(p)).fold(0.0, f64::max);
            assert_eq!(d2(pts[i1]), far, "{pts:?}: {i1} is not the farthest from the first");
            let area = |p: [f32; 2]| f64::from(signed_area(pts[0], pts[i1], p).abs());
            let largest = (1..n).filter(|&i| i != i1).map(|i| area(pts[i])).fold(0.0, f64::max);
            assert_eq!(area(pts[i2]), largest, "{pts:?}: {i2} does not span the largest triangle");
        }
        // The farthest point is the vertical one here (a sum of squares, not a difference).
        assert_eq!(orientation_triangle(&[[10.0, 10.0], [13.0, 10.0], [10.0, 15.0], [11.0, 11.0]]), Some([0, 2, 1]));
    }
}

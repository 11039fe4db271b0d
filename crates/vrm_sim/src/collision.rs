//! Exact geometric collision tests between robot bodies and obstacles.
//!
//! - 2-D: every shape is a convex core (point, segment or polygon) grown by a radius, so
//!   two shapes meet iff the distance between their cores is at most the sum of radii;
//!   the core distance is computed in closed form (segment–segment distances plus a
//!   containment test).
//! - 3-D: a capsule meets a sphere iff the segment–centre distance is at most the sum of
//!   radii (closed form). For boxes and cylinders the distance from a point of the
//!   segment to the convex solid is a convex function of the segment parameter, so a
//!   golden-section search to 1e-9 finds its minimum; boxes also get an exact slab test.

use crate::math::{V2, V3};
use crate::obstacles::{Shape2, Solid3};

/// Squared distance from `p` to the segment `a`–`b`.
#[must_use]
pub fn point_segment_dist2(p: V2, a: V2, b: V2) -> f64 {
    let ab = b - a;
    let l2 = ab.norm2();
    let t = if l2 > 0.0 { ((p - a).dot(ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (a + ab * t - p).norm2()
}

/// True when `p` is in the closed convex counter-clockwise polygon `v`.
#[must_use]
pub fn point_in_convex(p: V2, v: &[V2]) -> bool {
    let n = v.len();
    if n < 3 {
        return false;
    }
    (0..n).all(|i| (v[(i + 1) % n] - v[i]).cross(p - v[i]) >= 0.0)
}

fn orient(a: V2, b: V2, c: V2) -> f64 {
    (b - a).cross(c - a)
}

/// True when the closed segments `a`–`b` and `c`–`d` share a point.
#[must_use]
pub fn segments_intersect(a: V2, b: V2, c: V2, d: V2) -> bool {
    let d1 = orient(c, d, a);
    let d2 = orient(c, d, b);
    let d3 = orient(a, b, c);
    let d4 = orient(a, b, d);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    let on = |p: V2, q: V2, r: V2, o: f64| {
        o == 0.0 && r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    };
    on(c, d, a, d1) || on(c, d, b, d2) || on(a, b, c, d3) || on(a, b, d, d4)
}

/// Distance between the closed segments `a`–`b` and `c`–`d`.
#[must_use]
pub fn segment_segment_dist(a: V2, b: V2, c: V2, d: V2) -> f64 {
    if segments_intersect(a, b, c, d) {
        return 0.0;
    }
    point_segment_dist2(a, c, d)
        .min(point_segment_dist2(b, c, d))
        .min(point_segment_dist2(c, a, b))
        .min(point_segment_dist2(d, a, b))
        .sqrt()
}

/// Edges of a core: a point is one degenerate edge, a segment one edge, a polygon its
/// closed boundary.
fn edges(core: &[V2]) -> impl Iterator<Item = (V2, V2)> + '_ {
    let n = core.len();
    let count = match n {
        0 => 0,
        1 | 2 => 1,
        _ => n,
    };
    (0..count).map(move |i| (core[i], core[(i + 1) % n]))
}

/// Distance between two convex cores (points, segments, convex CCW polygons); 0 when
/// they intersect.
#[must_use]
pub fn core_distance(p: &[V2], q: &[V2]) -> f64 {
    if p.is_empty() || q.is_empty() {
        return f64::INFINITY;
    }
    if point_in_convex(p[0], q) || point_in_convex(q[0], p) {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for (a, b) in edges(p) {
        for (c, d) in edges(q) {
            best = best.min(segment_segment_dist(a, b, c, d));
            if best == 0.0 {
                return 0.0;
            }
        }
    }
    best
}

/// True when two planar shapes share a point (touching counts).
#[must_use]
pub fn shapes_intersect(s: &Shape2, t: &Shape2) -> bool {
    s.with_core(|p, rp| t.with_core(|q, rq| core_distance(p, q) <= rp + rq))
}

/// Distance from `p` to the segment `a`–`b` in 3-D.
#[must_use]
pub fn point_segment_dist3(p: V3, a: V3, b: V3) -> f64 {
    let ab = b - a;
    let l2 = ab.norm2();
    let t = if l2 > 0.0 { ((p - a).dot(ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (a + ab * t - p).norm()
}

/// Minimum of a convex function on `[0, 1]` by golden-section search to `tol` in the
/// argument, including both ends.
#[must_use]
pub fn golden_min(f: impl Fn(f64) -> f64, tol: f64) -> f64 {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let mut f1 = f(x1);
    let mut f2 = f(x2);
    let mut best = f(0.0).min(f(1.0)).min(f1).min(f2);
    while hi - lo > tol {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
            best = best.min(f1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
            best = best.min(f2);
        }
        if best == 0.0 {
            break;
        }
    }
    best
}

/// Distance between the segment `a`–`b` and a solid (0 when they meet).
#[must_use]
pub fn segment_solid_distance(a: V3, b: V3, solid: &Solid3) -> f64 {
    match solid {
        Solid3::Sphere { c, r } => (point_segment_dist3(*c, a, b) - r).max(0.0),
        _ => {
            if solid.segment_hits(a, b) {
                return 0.0;
            }
            let d = b - a;
            golden_min(|t| solid.distance(a + d * t), 1e-9)
        }
    }
}

/// True when the capsule `a`–`b` of radius `r` meets the solid (touching counts).
#[must_use]
pub fn capsule_hits_solid(a: V3, b: V3, r: f64, solid: &Solid3) -> bool {
    segment_solid_distance(a, b, solid) <= r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> V2 {
        V2::new(x, y)
    }

    #[test]
    fn segment_distances_by_hand() {
        assert_eq!(segment_segment_dist(v(0., 0.), v(2., 2.), v(0., 2.), v(2., 0.)), 0.0);
        assert!((segment_segment_dist(v(0., 0.), v(1., 0.), v(0., 1.), v(1., 1.)) - 1.0).abs() < 1e-12);
        assert!((segment_segment_dist(v(0., 0.), v(1., 0.), v(2., 1.), v(3., 1.)) - 2f64.sqrt()).abs() < 1e-12);
        // Touching end to end.
        assert_eq!(segment_segment_dist(v(0., 0.), v(1., 0.), v(1., 0.), v(1., 1.)), 0.0);
    }

    #[test]
    fn capsule_vs_disc_and_polygon() {
        let link = Shape2::Capsule { a: v(0., 0.), b: v(1., 0.), r: 0.05 };
        // A disc the link axis passes through.
        assert!(shapes_intersect(&link, &Shape2::Disc { c: v(0.5, 0.0), r: 0.1 }));
        // A disc just out of reach: gap 0.2 - 0.05 - 0.1 = 0.05.
        assert!(!shapes_intersect(&link, &Shape2::Disc { c: v(0.5, 0.2), r: 0.1 }));
        // Exactly touching (0.15 = 0.05 + 0.1) counts.
        assert!(shapes_intersect(&link, &Shape2::Disc { c: v(1.15, 0.0), r: 0.1 }));
        // Beyond the round end: the distance is to the end point, not the line.
        assert!(!shapes_intersect(&link, &Shape2::Disc { c: v(1.12, 0.12), r: 0.1 }));
        let sq = |x0: f64, y0: f64, s: f64| {
            Shape2::Polygon(vec![v(x0, y0), v(x0 + s, y0), v(x0 + s, y0 + s), v(x0, y0 + s)])
        };
        assert!(shapes_intersect(&link, &sq(0.4, -0.1, 0.2))); // axis crosses the square
        assert!(shapes_intersect(&link, &sq(0.4, 0.04, 0.2))); // within the radius
        assert!(!shapes_intersect(&link, &sq(0.4, 0.06, 0.2)));
        assert!(shapes_intersect(&link, &sq(-1.0, -1.0, 3.0))); // link fully inside
        assert!(shapes_intersect(&Shape2::Disc { c: v(0.5, 0.5), r: 0.01 }, &sq(0.0, 0.0, 1.0)));
    }

    #[test]
    fn capsule_vs_solids_by_hand() {
        let a = V3::new(0., 0., 0.);
        let b = V3::new(1., 0., 0.);
        let sphere = |x: f64, y: f64, z: f64, r: f64| Solid3::Sphere { c: V3::new(x, y, z), r };
        assert!(capsule_hits_solid(a, b, 0.05, &sphere(0.5, 0.0, 0.0, 0.1)));
        assert!(capsule_hits_solid(a, b, 0.05, &sphere(0.5, 0.14, 0.0, 0.1)));
        assert!(!capsule_hits_solid(a, b, 0.05, &sphere(0.5, 0.16, 0.0, 0.1)));
        assert!(!capsule_hits_solid(a, b, 0.05, &sphere(1.2, 0.0, 0.0, 0.1)));
        let bx =
            |x: f64, y: f64, z: f64, yaw: f64| Solid3::Box { c: V3::new(x, y, z), half: V3::new(0.1, 0.1, 0.1), yaw };
        assert!(capsule_hits_solid(a, b, 0.05, &bx(0.5, 0.0, 0.0, 0.0)));
        // Box above the segment: gap 0.3 - 0.1 = 0.2 from the axis.
        assert!(!capsule_hits_solid(a, b, 0.05, &bx(0.5, 0.0, 0.3, 0.0)));
        assert!(capsule_hits_solid(a, b, 0.21, &bx(0.5, 0.0, 0.3, 0.0)));
        // Rotated 45 degrees: a corner points at the segment, at 0.3 - 0.1*sqrt(2) = 0.1586.
        let yaw = std::f64::consts::FRAC_PI_4;
        let d = segment_solid_distance(a, b, &bx(0.5, 0.3, 0.0, yaw));
        assert!((d - (0.3 - 0.1 * 2f64.sqrt())).abs() < 1e-8, "{d}");
        // Beyond the end: distance from (1,0,0) to the box face at x = 1.2 - 0.1.
        let d = segment_solid_distance(a, b, &bx(1.2, 0.0, 0.0, 0.0));
        assert!((d - 0.1).abs() < 1e-8, "{d}");
        let cyl = Solid3::Cylinder { c: V2::new(0.5, 0.3), r: 0.1, z0: -1.0, z1: 1.0 };
        let d = segment_solid_distance(a, b, &cyl);
        assert!((d - 0.2).abs() < 1e-8, "{d}");
        let low = Solid3::Cylinder { c: V2::new(0.5, 0.0), r: 0.1, z0: -1.0, z1: -0.25 };
        let d = segment_solid_distance(a, b, &low);
        assert!((d - 0.25).abs() < 1e-8, "{d}");
        assert!(capsule_hits_solid(a, b, 0.05, &Solid3::Cylinder { c: V2::new(0.5, 0.0), r: 0.1, z0: -1.0, z1: 1.0 }));
    }
}

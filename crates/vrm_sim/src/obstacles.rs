//! Geometry of what is drawn and tested for collision: planar shapes (capsules, discs,
//! convex polygons) and solids (spheres, yaw-rotated boxes, vertical cylinders), with
//! inside tests and ray intersections for rendering.

use crate::math::{V2, V3};
use crate::scenario::ObstacleSpec;

/// A convex planar shape. Polygons are counter-clockwise.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape2 {
    /// The set of points within `r` of the segment `a`–`b` (a rectangle with round ends).
    Capsule {
        /// One end of the axis.
        a: V2,
        /// The other end of the axis.
        b: V2,
        /// Radius (half the width).
        r: f64,
    },
    /// A filled disc.
    Disc {
        /// Centre.
        c: V2,
        /// Radius.
        r: f64,
    },
    /// A filled convex polygon, counter-clockwise.
    Polygon(Vec<V2>),
}

impl Shape2 {
    /// True when `p` lies in the closed shape.
    #[must_use]
    pub fn contains(&self, p: V2) -> bool {
        match self {
            Self::Capsule { a, b, r } => crate::collision::point_segment_dist2(p, *a, *b) <= r * r,
            Self::Disc { c, r } => (p - *c).norm2() <= r * r,
            Self::Polygon(v) => crate::collision::point_in_convex(p, v),
        }
    }

    /// Axis-aligned bounding box `(min, max)`.
    #[must_use]
    pub fn bbox(&self) -> (V2, V2) {
        match self {
            Self::Capsule { a, b, r } => {
                (V2::new(a.x.min(b.x) - r, a.y.min(b.y) - r), V2::new(a.x.max(b.x) + r, a.y.max(b.y) + r))
            }
            Self::Disc { c, r } => (V2::new(c.x - r, c.y - r), V2::new(c.x + r, c.y + r)),
            Self::Polygon(v) => {
                let mut lo = V2::new(f64::INFINITY, f64::INFINITY);
                let mut hi = V2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
                for p in v {
                    lo = V2::new(lo.x.min(p.x), lo.y.min(p.y));
                    hi = V2::new(hi.x.max(p.x), hi.y.max(p.y));
                }
                (lo, hi)
            }
        }
    }

    /// Calls `f` with the shape as a convex core (point, segment or polygon) and a
    /// radius: the shape is the set of points within the radius of the core.
    pub fn with_core<R>(&self, f: impl FnOnce(&[V2], f64) -> R) -> R {
        match self {
            Self::Capsule { a, b, r } => f(&[*a, *b], *r),
            Self::Disc { c, r } => f(std::slice::from_ref(c), *r),
            Self::Polygon(v) => f(v, 0.0),
        }
    }
}

/// A solid obstacle in 3-D.
#[derive(Clone, Debug, PartialEq)]
pub enum Solid3 {
    /// A ball.
    Sphere {
        /// Centre.
        c: V3,
        /// Radius.
        r: f64,
    },
    /// A box rotated by `yaw` about the vertical through its centre.
    Box {
        /// Centre.
        c: V3,
        /// Half edge lengths along its own axes.
        half: V3,
        /// Rotation about +z, radians.
        yaw: f64,
    },
    /// A vertical cylinder.
    Cylinder {
        /// Axis position.
        c: V2,
        /// Radius.
        r: f64,
        /// Bottom height.
        z0: f64,
        /// Top height.
        z1: f64,
    },
}

impl Solid3 {
    /// World point to the box's own frame (centre at the origin, axes aligned).
    fn to_box_frame(p: V3, c: V3, yaw: f64) -> V3 {
        let d = p - c;
        let (s, co) = yaw.sin_cos();
        V3::new(co * d.x + s * d.y, -s * d.x + co * d.y, d.z)
    }

    /// Euclidean distance from `p` to the solid (0 inside).
    #[must_use]
    pub fn distance(&self, p: V3) -> f64 {
        match self {
            Self::Sphere { c, r } => ((p - *c).norm() - r).max(0.0),
            Self::Box { c, half, yaw } => {
                let l = Self::to_box_frame(p, *c, *yaw);
                let dx = (l.x.abs() - half.x).max(0.0);
                let dy = (l.y.abs() - half.y).max(0.0);
                let dz = (l.z.abs() - half.z).max(0.0);
                (dx * dx + dy * dy + dz * dz).sqrt()
            }
            Self::Cylinder { c, r, z0, z1 } => {
                let dr = ((V2::new(p.x, p.y) - *c).norm() - r).max(0.0);
                let dz = (z0 - p.z).max(p.z - z1).max(0.0);
                (dr * dr + dz * dz).sqrt()
            }
        }
    }

    /// World-space axis-aligned bounding box `(min, max)`.
    #[must_use]
    pub fn bbox(&self) -> (V3, V3) {
        match self {
            Self::Sphere { c, r } => (*c - V3::new(*r, *r, *r), *c + V3::new(*r, *r, *r)),
            Self::Box { c, half, yaw } => {
                let (s, co) = yaw.sin_cos();
                let ex = (co * half.x).abs() + (s * half.y).abs();
                let ey = (s * half.x).abs() + (co * half.y).abs();
                let e = V3::new(ex, ey, half.z);
                (*c - e, *c + e)
            }
            Self::Cylinder { c, r, z0, z1 } => (V3::new(c.x - r, c.y - r, *z0), V3::new(c.x + r, c.y + r, *z1)),
        }
    }

    /// Distance along the unit ray `ro + t rd` to the first surface point with `t > 0`.
    #[must_use]
    pub fn ray(&self, ro: V3, rd: V3) -> Option<f64> {
        match self {
            Self::Sphere { c, r } => ray_sphere(ro, rd, *c, *r),
            Self::Box { c, half, yaw } => {
                let o = Self::to_box_frame(ro, *c, *yaw);
                let (s, co) = yaw.sin_cos();
                let d = V3::new(co * rd.x + s * rd.y, -s * rd.x + co * rd.y, rd.z);
                ray_aabb(o, d, -*half, *half)
            }
            Self::Cylinder { c, r, z0, z1 } => ray_vertical_cylinder(ro, rd, *c, *r, *z0, *z1),
        }
    }

    /// True when the segment `a`–`b` meets the solid (exact for boxes via a slab test).
    #[must_use]
    pub fn segment_hits(&self, a: V3, b: V3) -> bool {
        if let Self::Box { c, half, yaw } = self {
            let o = Self::to_box_frame(a, *c, *yaw);
            let e = Self::to_box_frame(b, *c, *yaw);
            return segment_aabb(o, e, -*half, *half);
        }
        false
    }
}

/// First `t > 0` where the unit ray meets the sphere.
#[must_use]
pub fn ray_sphere(ro: V3, rd: V3, c: V3, r: f64) -> Option<f64> {
    let oc = ro - c;
    let b = oc.dot(rd);
    let cc = oc.norm2() - r * r;
    let h = b * b - cc;
    if h < 0.0 {
        return None;
    }
    let s = h.sqrt();
    let t = -b - s;
    if t > 0.0 {
        Some(t)
    } else if -b + s > 0.0 {
        Some(0.0)
    } else {
        None
    }
}

/// First `t > 0` where the unit ray meets the capsule `a`–`b` of radius `r`: the nearest
/// of the cylinder body and the two end spheres.
#[must_use]
pub fn ray_capsule(ro: V3, rd: V3, a: V3, b: V3, r: f64) -> Option<f64> {
    let ba = b - a;
    let oa = ro - a;
    let baba = ba.dot(ba);
    let bard = ba.dot(rd);
    let baoa = ba.dot(oa);
    let rdoa = rd.dot(oa);
    let oaoa = oa.dot(oa);
    let qa = baba - bard * bard;
    let mut best: Option<f64> = None;
    if qa > 1e-12 * baba.max(1e-300) {
        let qb = baba * rdoa - baoa * bard;
        let qc = baba * oaoa - baoa * baoa - r * r * baba;
        let h = qb * qb - qa * qc;
        if h >= 0.0 {
            let t = (-qb - h.sqrt()) / qa;
            let y = baoa + t * bard;
            if t > 0.0 && y > 0.0 && y < baba {
                best = Some(t);
            }
        }
    }
    for c in [a, b] {
        if let Some(t) = ray_sphere(ro, rd, c, r) {
            best = Some(best.map_or(t, |b0| b0.min(t)));
        }
    }
    best
}

fn ray_aabb(o: V3, d: V3, lo: V3, hi: V3) -> Option<f64> {
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = f64::INFINITY;
    for (oi, di, l, h) in [(o.x, d.x, lo.x, hi.x), (o.y, d.y, lo.y, hi.y), (o.z, d.z, lo.z, hi.z)] {
        if di.abs() < 1e-300 {
            if oi < l || oi > h {
                return None;
            }
        } else {
            let ta = (l - oi) / di;
            let tb = (h - oi) / di;
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    if t0 > t1 || t1 <= 0.0 {
        None
    } else {
        Some(t0.max(0.0))
    }
}

fn segment_aabb(a: V3, b: V3, lo: V3, hi: V3) -> bool {
    let d = b - a;
    let mut t0: f64 = 0.0;
    let mut t1: f64 = 1.0;
    for (oi, di, l, h) in [(a.x, d.x, lo.x, hi.x), (a.y, d.y, lo.y, hi.y), (a.z, d.z, lo.z, hi.z)] {
        if di.abs() < 1e-300 {
            if oi < l || oi > h {
                return false;
            }
        } else {
            let ta = (l - oi) / di;
            let tb = (h - oi) / di;
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    t0 <= t1
}

fn ray_vertical_cylinder(ro: V3, rd: V3, c: V2, r: f64, z0: f64, z1: f64) -> Option<f64> {
    let mut best: Option<f64> = None;
    let mut take = |t: f64| {
        if t > 0.0 {
            best = Some(best.map_or(t, |b: f64| b.min(t)));
        }
    };
    // Side.
    let ox = ro.x - c.x;
    let oy = ro.y - c.y;
    let qa = rd.x * rd.x + rd.y * rd.y;
    if qa > 1e-300 {
        let qb = ox * rd.x + oy * rd.y;
        let qc = ox * ox + oy * oy - r * r;
        let h = qb * qb - qa * qc;
        if h >= 0.0 {
            let s = h.sqrt();
            for t in [(-qb - s) / qa, (-qb + s) / qa] {
                let z = ro.z + t * rd.z;
                if z >= z0 && z <= z1 {
                    take(t);
                }
            }
        }
    }
    // Caps.
    if rd.z.abs() > 1e-300 {
        for zc in [z0, z1] {
            let t = (zc - ro.z) / rd.z;
            let x = ox + t * rd.x;
            let y = oy + t * rd.y;
            if x * x + y * y <= r * r {
                take(t);
            }
        }
    }
    best
}

/// Checks that the vertices form a convex polygon and returns them counter-clockwise;
/// `None` for a non-convex or degenerate polygon.
#[must_use]
pub fn convex_ccw(vertices: &[[f64; 2]]) -> Option<Vec<V2>> {
    if vertices.len() < 3 || vertices.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let mut v: Vec<V2> = vertices.iter().map(|&p| V2::from_array(p)).collect();
    let n = v.len();
    let area: f64 = (0..n).map(|i| v[i].cross(v[(i + 1) % n])).sum::<f64>() * 0.5;
    if area.abs() < 1e-12 {
        return None;
    }
    if area < 0.0 {
        v.reverse();
    }
    for i in 0..n {
        let a = v[i];
        let b = v[(i + 1) % n];
        let c = v[(i + 2) % n];
        if (b - a).cross(c - b) < -1e-12 {
            return None;
        }
    }
    // A star polygon winds more than once: the turning angles must add up to one turn.
    let turn: f64 = (0..n)
        .map(|i| {
            let a = v[(i + 1) % n] - v[i];
            let b = v[(i + 2) % n] - v[(i + 1) % n];
            a.cross(b).atan2(a.dot(b))
        })
        .sum();
    if (turn - std::f64::consts::TAU).abs() > 1e-6 {
        return None;
    }
    Some(v)
}

/// An obstacle ready for rendering and collision.
#[derive(Clone, Debug, PartialEq)]
pub enum Obstacle {
    /// In the plane.
    Planar {
        /// The shape.
        shape: Shape2,
        /// Colour.
        color: [u8; 3],
    },
    /// In space.
    Spatial {
        /// The solid.
        solid: Solid3,
        /// Colour.
        color: [u8; 3],
    },
}

impl Obstacle {
    /// Builds an obstacle from its (validated) specification; `None` for an invalid polygon.
    #[must_use]
    pub fn from_spec(spec: &ObstacleSpec) -> Option<Self> {
        Some(match spec {
            ObstacleSpec::Disc { center, radius, color } => {
                Self::Planar { shape: Shape2::Disc { c: V2::from_array(*center), r: *radius }, color: *color }
            }
            ObstacleSpec::Polygon { vertices, color } => {
                Self::Planar { shape: Shape2::Polygon(convex_ccw(vertices)?), color: *color }
            }
            ObstacleSpec::Sphere { center, radius, color } => {
                Self::Spatial { solid: Solid3::Sphere { c: V3::from_array(*center), r: *radius }, color: *color }
            }
            ObstacleSpec::Box { center, size, yaw_deg, color } => Self::Spatial {
                solid: Solid3::Box {
                    c: V3::from_array(*center),
                    half: V3::from_array(*size) * 0.5,
                    yaw: yaw_deg.to_radians(),
                },
                color: *color,
            },
            ObstacleSpec::Cylinder { center, radius, z_min, z_max, color } => Self::Spatial {
                solid: Solid3::Cylinder { c: V2::from_array(*center), r: *radius, z0: *z_min, z1: *z_max },
                color: *color,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convexity_check() {
        let sq = [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]]; // clockwise
        let v = convex_ccw(&sq).unwrap();
        // Counter-clockwise now: every turn is to the left, and the signed area is +1.
        assert_eq!(v.len(), 4);
        for i in 0..4 {
            assert!((v[(i + 1) % 4] - v[i]).cross(v[(i + 2) % 4] - v[(i + 1) % 4]) > 0.0, "{v:?}");
        }
        let area: f64 = (0..4).map(|i| v[i].cross(v[(i + 1) % 4])).sum::<f64>() * 0.5;
        assert!((area - 1.0).abs() < 1e-12, "{area}");
        // The same corners, only in the other order.
        assert!(sq.iter().all(|p| v.iter().any(|a| a.x == p[0] && a.y == p[1])), "{v:?}");
        // An already counter-clockwise square is kept as given.
        let ccw: Vec<[f64; 2]> = sq.iter().rev().copied().collect();
        let kept = convex_ccw(&ccw).unwrap();
        assert_eq!(kept.len(), 4, "{kept:?}");
        assert!(kept.iter().zip(&ccw).all(|(a, b)| a.x == b[0] && a.y == b[1]), "{kept:?}");
        let dart = [[0.0, 0.0], [2.0, 1.0], [0.0, 2.0], [0.5, 1.0]];
        assert!(convex_ccw(&dart).is_none());
        assert!(convex_ccw(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]).is_none());
    }

    #[test]
    fn rays_hit_solids_by_hand() {
        let ro = V3::new(-5.0, 0.0, 0.0);
        let rd = V3::new(1.0, 0.0, 0.0);
        let s = Solid3::Sphere { c: V3::default(), r: 1.0 };
        assert!((s.ray(ro, rd).unwrap() - 4.0).abs() < 1e-12);
        let b = Solid3::Box { c: V3::default(), half: V3::new(1.0, 1.0, 1.0), yaw: std::f64::consts::FRAC_PI_4 };
        assert!((b.ray(ro, rd).unwrap() - (5.0 - 2f64.sqrt())).abs() < 1e-12);
        let c = Solid3::Cylinder { c: V2::default(), r: 0.5, z0: -1.0, z1: 1.0 };
        assert!((c.ray(ro, rd).unwrap() - 4.5).abs() < 1e-12);
        let down = c.ray(V3::new(0.1, 0.0, 5.0), V3::new(0.0, 0.0, -1.0)).unwrap();
        assert!((down - 4.0).abs() < 1e-12);
        assert!(c.ray(ro, V3::new(0.0, 1.0, 0.0)).is_none());
        let cap = ray_capsule(ro, rd, V3::new(0.0, -1.0, 0.0), V3::new(0.0, 1.0, 0.0), 0.25).unwrap();
        assert!((cap - 4.75).abs() < 1e-12);
        // Along the axis: the end sphere is hit first.
        let along = ray_capsule(ro, rd, V3::new(0.0, 0.0, 0.0), V3::new(1.0, 0.0, 0.0), 0.25).unwrap();
        assert!((along - 4.75).abs() < 1e-12);
    }
}

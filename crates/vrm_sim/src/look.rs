//! The realistic look of a scenario (its `[look]` section): a directional light, Lambert
//! diffuse and Blinn-Phong specular shading with normals computed per pixel from the
//! exact body geometry, cast shadows, and a world-space textured floor under a backdrop.
//!
//! - 3-D: every pixel's ray meets the floor (the square `z = base z` of half side
//!   `floor_extent_m` around the base), an obstacle, a robot body or the backdrop. A
//!   surface point is lit when the ray from it towards the light meets no body and no
//!   obstacle (its own body aside). Shadows keep the ambient term, so a shadowed pixel
//!   is the lit colour scaled down per channel by the same factor (same chromaticity).
//! - 2-D: the plane is the floor seen from straight above; the robot's links are
//!   half-cylinders (discs half-spheres, polygons flat tops) `height_m` above it and the
//!   robot and obstacles cast drop shadows offset from them towards the light's
//!   horizontal opposite by `height_m` times the light's slope.
//!
//! The static part (floor and obstacles with the obstacles' shadows) is computed once per
//! camera; a frame ray casts the robot, shades its pixels and re-shades only the pixels
//! its shadow can reach: for each body, the projection of its bounding box extruded
//! along the light down to the floor, where only that body is tested.

use vrm_core::{BitMask, RgbImage};

use crate::camera::{OrthoCamera, PinholeCamera};
use crate::math::{mix_seed, V2, V3};
use crate::obstacles::{ray_capsule, Shape2, Solid3};
use crate::raster::cast_bodies;
use crate::robot::{Body2, Body3};
use crate::scenario::{FloorKind, LookSpec};

/// Offset of a shadow ray's origin along the surface normal, metres (against the
/// surface shadowing itself through rounding).
const SHADOW_EPS: f64 = 1e-7;

/// Light and material constants of a look.
#[derive(Clone, Debug, PartialEq)]
pub struct Shader {
    /// Unit direction towards the light.
    pub to_light: V3,
    intensity: f64,
    ambient: f64,
    specular: f64,
    shininess: f64,
    floor: FloorKind,
    floor_colors: [[f64; 3]; 2],
    tile: f64,
    /// Half side of the 3-D floor, metres.
    pub floor_extent: f64,
    /// The backdrop colour.
    pub wall: [u8; 3],
    /// 2-D height of robot and obstacles above the plane, metres.
    pub height: f64,
}

fn unit_color(c: [u8; 3]) -> [f64; 3] {
    c.map(|v| f64::from(v) / 255.0)
}

fn to_byte(v: f64) -> u8 {
    (v * 255.0).round().clamp(0.0, 255.0) as u8
}

impl Shader {
    /// From a (validated) look.
    #[must_use]
    pub fn new(look: &LookSpec) -> Self {
        Self {
            to_light: V3::from_array(look.light.direction).normalized(),
            intensity: look.light.intensity,
            ambient: look.light.ambient,
            specular: look.specular,
            shininess: look.shininess,
            floor: look.floor,
            floor_colors: look.floor_colors.map(unit_color),
            tile: look.floor_tile_m,
            floor_extent: look.floor_extent_m,
            wall: look.wall_color,
            height: look.height_m,
        }
    }

    /// The colour of a surface of albedo `albedo` (0–1 per channel) with unit normal `n`,
    /// seen along `view` (unit, from the surface towards the camera): ambient, plus the
    /// diffuse and (when `glossy`) specular terms when `lit`.
    #[must_use]
    pub fn shade(&self, albedo: [f64; 3], n: V3, view: V3, lit: bool, glossy: bool) -> [u8; 3] {
        let ndl = n.dot(self.to_light);
        let direct = if lit && ndl > 0.0 { self.intensity * ndl } else { 0.0 };
        let spec = if lit && ndl > 0.0 && glossy && self.specular > 0.0 {
            let h = (self.to_light + view).normalized();
            self.specular * self.intensity * n.dot(h).max(0.0).powf(self.shininess)
        } else {
            0.0
        };
        albedo.map(|a| to_byte(a * (self.ambient + direct) + spec))
    }

    /// The colour of a surface of albedo `albedo` in shadow (ambient only).
    #[must_use]
    pub fn shade_ambient(&self, albedo: [f64; 3]) -> [u8; 3] {
        albedo.map(|a| to_byte(a * self.ambient))
    }

    /// The floor's albedo at world point `(x, y)`.
    #[must_use]
    pub fn floor_albedo(&self, x: f64, y: f64) -> [f64; 3] {
        let [c0, c1] = self.floor_colors;
        match self.floor {
            FloorKind::Plain => c0,
            FloorKind::Checker => {
                let i = (x / self.tile).floor() as i64 + (y / self.tile).floor() as i64;
                if i.rem_euclid(2) == 0 {
                    c0
                } else {
                    c1
                }
            }
            FloorKind::Wood => {
                // Planks along x, `tile` wide; each plank has its own tone and phase, and
                // plank ends are staggered.
                let v = y / self.tile;
                let plank = v.floor() as i64;
                let hash = |salt: u64| (mix_seed(plank as u64, salt) % 10_000) as f64 / 10_000.0;
                let (tone, phase, stagger) = (hash(1), hash(2), hash(3));
                let plank_len = 4.0 * self.tile;
                let along = x / plank_len + stagger;
                let fv = v - v.floor();
                let seam = fv < 0.04 || along - along.floor() < 0.01;
                let grain = (std::f64::consts::TAU
                    * (fv * 5.0 + 0.35 * (std::f64::consts::TAU * (x / (1.7 * self.tile) + phase)).sin()))
                .sin();
                let m = (0.25 + 0.5 * tone + 0.2 * grain).clamp(0.0, 1.0);
                let c = [0, 1, 2].map(|k| c0[k] * (1.0 - m) + c1[k] * m);
                if seam {
                    c.map(|v| v * 0.7)
                } else {
                    c
                }
            }
        }
    }
}

/// The static part of one camera's view under a look: floor and obstacles, shaded, with
/// the obstacles' shadows, and what a frame needs to add the robot's.
#[derive(Clone, Debug)]
pub struct StaticLook {
    /// The shaded image.
    pub image: RgbImage,
    /// Obstacle pixels.
    pub obstacle_mask: BitMask,
    /// 3-D: ray depth of the visible surface (infinity on the backdrop).
    depth: Vec<f64>,
    /// The visible surface point of each pixel (2-D: on the plane).
    point: Vec<V3>,
    /// The pixel's colour in shadow.
    ambient: Vec<[u8; 3]>,
    /// Pixels that direct light reaches (lit floor, lit obstacle) and the robot's shadow
    /// can darken.
    receives: BitMask,
}

/// Unit normal of a capsule at surface point `p`.
#[must_use]
pub fn capsule_normal(p: V3, a: V3, b: V3) -> V3 {
    let ab = b - a;
    let l2 = ab.norm2();
    let t = if l2 > 1e-300 { ((p - a).dot(ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + ab * t)).normalized()
}

/// Unit outward normal of a solid at surface point `p`.
#[must_use]
pub fn solid_normal(s: &Solid3, p: V3) -> V3 {
    match s {
        Solid3::Sphere { c, .. } => (p - *c).normalized(),
        Solid3::Box { c, half, yaw } => {
            let d = p - *c;
            let (sn, co) = yaw.sin_cos();
            let l = V3::new(co * d.x + sn * d.y, -sn * d.x + co * d.y, d.z);
            let r = [l.x / half.x, l.y / half.y, l.z / half.z];
            let k = (0..3).max_by(|&i, &j| r[i].abs().total_cmp(&r[j].abs())).unwrap_or(2);
            let mut n = [0.0; 3];
            n[k] = r[k].signum();
            V3::new(co * n[0] - sn * n[1], sn * n[0] + co * n[1], n[2])
        }
        Solid3::Cylinder { c, r, z0, z1 } => {
            let radial = V2::new(p.x - c.x, p.y - c.y);
            let side = (radial.norm() - r).abs();
            if (p.z - z1).abs() <= side && (p.z - z1).abs() <= (p.z - z0).abs() {
                V3::new(0.0, 0.0, 1.0)
            } else if (p.z - z0).abs() <= side {
                V3::new(0.0, 0.0, -1.0)
            } else {
                V3::new(radial.x, radial.y, 0.0).normalized()
            }
        }
    }
}

/// True when the ray from `p` towards the light meets a body other than `skip`.
fn bodies_block(p: V3, l: V3, bodies: &[Body3], skip: Option<usize>) -> bool {
    bodies.iter().enumerate().any(|(i, b)| Some(i) != skip && ray_meets_capsule(p, l, b))
}

/// True when the unit ray `p + t l` (t > 0) meets the capsule; a test against the
/// capsule's bounding sphere first rejects most rays cheaply.
fn ray_meets_capsule(p: V3, l: V3, b: &Body3) -> bool {
    let centre = (b.a + b.b) * 0.5;
    let radius = (b.b - b.a).norm() * 0.5 + b.r;
    let d = centre - p;
    let along = d.dot(l);
    let d2 = d.norm2();
    if along < 0.0 && d2 > radius * radius {
        return false;
    }
    if d2 - along.max(0.0).powi(2) > radius * radius {
        return false;
    }
    ray_capsule(p, l, b.a, b.b, b.r).is_some()
}

/// True when the ray from `p` towards the light meets a solid other than `skip`.
fn solids_block(p: V3, l: V3, solids: &[(Solid3, [u8; 3])], skip: Option<usize>) -> bool {
    solids.iter().enumerate().any(|(i, (s, _))| Some(i) != skip && s.ray(p, l).is_some())
}

/// The static view of a pinhole camera: the floor at height `floor_z` around `centre`,
/// the solids (drawn in their colours as albedos) and their shadows.
#[must_use]
pub fn static_spatial(
    cam: &PinholeCamera,
    shader: &Shader,
    floor_z: f64,
    centre: V3,
    solids: &[(Solid3, [u8; 3])],
) -> StaticLook {
    let (w, h) = (cam.width, cam.height);
    let n = w as usize * h as usize;
    let mut st = StaticLook {
        image: RgbImage::filled(w, h, shader.wall),
        obstacle_mask: BitMask::new(w, h),
        depth: vec![f64::INFINITY; n],
        point: vec![V3::default(); n],
        ambient: vec![shader.wall; n],
        receives: BitMask::new(w, h),
    };
    let l = shader.to_light;
    let up = V3::new(0.0, 0.0, 1.0);
    let data = st.image.as_raw_mut();
    for y in 0..h {
        for x in 0..w {
            let i = y as usize * w as usize + x as usize;
            let rd = cam.pixel_ray(x, y);
            let mut best = f64::INFINITY;
            let mut hit: Option<Option<usize>> = None;
            if rd.z < -1e-12 {
                let t = (floor_z - cam.position.z) / rd.z;
                let p = cam.position + rd * t;
                if t > 0.0
                    && (p.x - centre.x).abs() <= shader.floor_extent
                    && (p.y - centre.y).abs() <= shader.floor_extent
                {
                    best = t;
                    hit = Some(None);
                }
            }
            for (k, (s, _)) in solids.iter().enumerate() {
                if let Some(t) = s.ray(cam.position, rd) {
                    if t < best {
                        best = t;
                        hit = Some(Some(k));
                    }
                }
            }
            let Some(what) = hit else { continue };
            let p = cam.position + rd * best;
            let (normal, albedo, glossy) = match what {
                None => (up, shader.floor_albedo(p.x, p.y), false),
                Some(k) => {
                    st.obstacle_mask.set(x, y, true);
                    (solid_normal(&solids[k].0, p), unit_color(solids[k].1), true)
                }
            };
            let lit = normal.dot(l) > 0.0 && !solids_block(p + normal * SHADOW_EPS, l, solids, what);
            let c = shader.shade(albedo, normal, -rd, lit, glossy);
            data[i * 3..i * 3 + 3].copy_from_slice(&c);
            st.depth[i] = best;
            st.point[i] = p + normal * SHADOW_EPS;
            st.ambient[i] = shader.shade_ambient(albedo);
            st.receives.set(x, y, lit);
        }
    }
    st
}

/// One rendered frame's image and masks under a look.
#[derive(Debug)]
pub struct LookFrame {
    /// The image (no noise yet).
    pub image: RgbImage,
    /// The robot's pixels.
    pub robot_mask: BitMask,
    /// Pixels the robot's shadow darkens.
    pub shadow_mask: BitMask,
    /// 3-D: `body + 1` per pixel where a body is seen, 0 elsewhere (empty in 2-D).
    pub owner: Vec<u16>,
}

/// Renders a 3-D pose over the static view `st` (`solids`: the obstacles in the scene,
/// which shadow the robot).
#[must_use]
pub fn render_spatial(
    cam: &PinholeCamera,
    shader: &Shader,
    st: &StaticLook,
    bodies: &[Body3],
    solids: &[(Solid3, [u8; 3])],
    floor_z: f64,
) -> LookFrame {
    let (w, h) = (cam.width, cam.height);
    let wu = w as usize;
    let l = shader.to_light;
    let mut depth = st.depth.clone();
    let mut owner = vec![0u16; depth.len()];
    cast_bodies(cam, bodies, &mut depth, &mut owner);
    let mut image = st.image.clone();
    let mut robot_mask = BitMask::new(w, h);
    let mut shadow_mask = BitMask::new(w, h);
    let data = image.as_raw_mut();
    for (i, &o) in owner.iter().enumerate() {
        let Some(b) = usize::from(o).checked_sub(1).and_then(|k| bodies.get(k).map(|b| (k, b))) else {
            continue;
        };
        let (k, b) = b;
        let (x, y) = ((i % wu) as u32, (i / wu) as u32);
        let rd = cam.pixel_ray(x, y);
        let p = cam.position + rd * depth[i];
        let n = capsule_normal(p, b.a, b.b);
        let q = p + n * SHADOW_EPS;
        let lit = n.dot(l) > 0.0 && !bodies_block(q, l, bodies, Some(k)) && !solids_block(q, l, solids, None);
        let c = shader.shade(unit_color(b.color), n, -rd, lit, true);
        data[i * 3..i * 3 + 3].copy_from_slice(&c);
        robot_mask.set(x, y, true);
    }
    // Everything a body can shadow lies between its box and the floor along the light:
    // within the projection of the box's corners and the corners slid down the light
    // onto the floor. Each body is tested only in its own region.
    for b in bodies {
        let rr = V3::new(b.r, b.r, b.r);
        let (lo, hi) = (b.a.min(b.b) - rr, b.a.max(b.b) + rr);
        let mut corners = [V3::default(); 16];
        for c in 0..8 {
            let p = V3::new(
                if c & 1 == 0 { lo.x } else { hi.x },
                if c & 2 == 0 { lo.y } else { hi.y },
                if c & 4 == 0 { lo.z } else { hi.z },
            );
            corners[2 * c] = p;
            corners[2 * c + 1] = p - l * ((p.z - floor_z).max(0.0) / l.z.max(1e-9));
        }
        let (x0, y0, x1, y1) = cam.points_range(&corners);
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y as usize * wu + x as usize;
                if owner[i] != 0 || !st.receives.get(x, y) || shadow_mask.get(x, y) {
                    continue;
                }
                let p = st.point[i];
                if ray_meets_capsule(p, l, b) {
                    data[i * 3..i * 3 + 3].copy_from_slice(&st.ambient[i]);
                    shadow_mask.set(x, y, true);
                }
            }
        }
    }
    LookFrame { image, robot_mask, shadow_mask, owner }
}

/// The horizontal offset from a point on the plane to the point of a body `height`
/// above it that shadows it.
fn drop_offset(shader: &Shader) -> V2 {
    let l = shader.to_light;
    V2::new(l.x, l.y) * (shader.height / l.z.max(1e-9))
}

/// The static view of an orthographic camera: the floor plane, the obstacles (flat tops,
/// drawn in order, later on top) and their drop shadows.
#[must_use]
pub fn static_planar(cam: &OrthoCamera, shader: &Shader, shapes: &[(Shape2, [u8; 3])]) -> StaticLook {
    let (w, h) = (cam.width, cam.height);
    let n = w as usize * h as usize;
    let mut st = StaticLook {
        image: RgbImage::new(w, h),
        obstacle_mask: BitMask::new(w, h),
        depth: Vec::new(),
        point: vec![V3::default(); n],
        ambient: vec![[0; 3]; n],
        receives: BitMask::new(w, h),
    };
    let up = V3::new(0.0, 0.0, 1.0);
    let off = drop_offset(shader);
    let data = st.image.as_raw_mut();
    for y in 0..h {
        for x in 0..w {
            let i = y as usize * w as usize + x as usize;
            let p = cam.unproject(f64::from(x) + 0.5, f64::from(y) + 0.5);
            let top = shapes.iter().rposition(|(s, _)| s.contains(p));
            let (albedo, lit, glossy) = match top {
                Some(k) => {
                    st.obstacle_mask.set(x, y, true);
                    (unit_color(shapes[k].1), true, true)
                }
                None => {
                    let shadowed = shapes.iter().any(|(s, _)| s.contains(p + off));
                    (shader.floor_albedo(p.x, p.y), !shadowed, false)
                }
            };
            let c = shader.shade(albedo, up, up, lit, glossy);
            data[i * 3..i * 3 + 3].copy_from_slice(&c);
            st.point[i] = p.to_v3();
            st.ambient[i] = shader.shade_ambient(albedo);
            // The robot is as high as the obstacles: its shadow falls on the floor only.
            st.receives.set(x, y, lit && top.is_none());
        }
    }
    st
}

/// Unit normal of a planar body at `p`: links are half-cylinders lying on the plane,
/// discs half-spheres, polygons flat.
fn planar_normal(shape: &Shape2, p: V2) -> V3 {
    let bulge = |c: V2, r: f64| {
        let d = p - c;
        let rho2 = (d.norm2() / (r * r)).min(1.0);
        V3::new(d.x / r, d.y / r, (1.0 - rho2).sqrt()).normalized()
    };
    match shape {
        Shape2::Capsule { a, b, r } => {
            let ab = *b - *a;
            let l2 = ab.norm2();
            let t = if l2 > 1e-300 { ((p - *a).dot(ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
            bulge(*a + ab * t, *r)
        }
        Shape2::Disc { c, r } => bulge(*c, *r),
        Shape2::Polygon(_) => V3::new(0.0, 0.0, 1.0),
    }
}

/// Renders a planar pose over the static view `st`.
#[must_use]
pub fn render_planar(cam: &OrthoCamera, shader: &Shader, st: &StaticLook, bodies: &[Body2]) -> LookFrame {
    let (w, h) = (cam.width, cam.height);
    let wu = w as usize;
    let up = V3::new(0.0, 0.0, 1.0);
    let mut owner = vec![0u16; wu * h as usize];
    let mut image = st.image.clone();
    let mut robot_mask = BitMask::new(w, h);
    let mut shadow_mask = BitMask::new(w, h);
    let mut lo = V2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = V2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    for (k, b) in bodies.iter().enumerate() {
        let (blo, bhi) = b.shape.bbox();
        lo = V2::new(lo.x.min(blo.x), lo.y.min(blo.y));
        hi = V2::new(hi.x.max(bhi.x), hi.y.max(bhi.y));
        let (x0, y0, x1, y1) = cam.pixel_range(blo, bhi);
        for y in y0..y1 {
            for x in x0..x1 {
                let p = cam.unproject(f64::from(x) + 0.5, f64::from(y) + 0.5);
                if b.shape.contains(p) {
                    owner[y as usize * wu + x as usize] = k as u16 + 1;
                }
            }
        }
    }
    let data = image.as_raw_mut();
    for (i, &o) in owner.iter().enumerate() {
        let Some(b) = usize::from(o).checked_sub(1).and_then(|k| bodies.get(k)) else {
            continue;
        };
        let (x, y) = ((i % wu) as u32, (i / wu) as u32);
        let p = cam.unproject(f64::from(x) + 0.5, f64::from(y) + 0.5);
        let c = shader.shade(unit_color(b.color), planar_normal(&b.shape, p), up, true, true);
        data[i * 3..i * 3 + 3].copy_from_slice(&c);
        robot_mask.set(x, y, true);
    }
    if lo.x <= hi.x {
        let off = drop_offset(shader);
        let (x0, y0, x1, y1) = cam.pixel_range(lo - off, hi - off);
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y as usize * wu + x as usize;
                if owner[i] != 0 || !st.receives.get(x, y) {
                    continue;
                }
                let p = st.point[i];
                let q = V2::new(p.x, p.y) + off;
                if bodies.iter().any(|b| b.shape.contains(q)) {
                    data[i * 3..i * 3 + 3].copy_from_slice(&st.ambient[i]);
                    shadow_mask.set(x, y, true);
                }
            }
        }
    }
    LookFrame { image, robot_mask, shadow_mask, owner: Vec::new() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_by_hand() {
        let n = capsule_normal(V3::new(0.5, 0.0, 0.1), V3::new(0.0, 0.0, 0.0), V3::new(1.0, 0.0, 0.0));
        assert!((n.z - 1.0).abs() < 1e-12);
        // Beyond the end: the end sphere's normal.
        let n = capsule_normal(V3::new(1.1, 0.0, 0.0), V3::new(0.0, 0.0, 0.0), V3::new(1.0, 0.0, 0.0));
        assert!((n.x - 1.0).abs() < 1e-12);
        let b = Solid3::Box { c: V3::default(), half: V3::new(1.0, 2.0, 3.0), yaw: std::f64::consts::FRAC_PI_2 };
        // Rotated by 90 degrees: the local +x face faces world +y.
        let n = solid_normal(&b, V3::new(0.0, 1.0, 0.0));
        assert!((n.y - 1.0).abs() < 1e-12 && n.x.abs() < 1e-12, "{n:?}");
        let n = solid_normal(&b, V3::new(0.1, 0.2, 3.0));
        assert!((n.z - 1.0).abs() < 1e-12);
        let c = Solid3::Cylinder { c: V2::default(), r: 0.5, z0: 0.0, z1: 1.0 };
        let n = solid_normal(&c, V3::new(0.0, -0.5, 0.5));
        assert!((n.y + 1.0).abs() < 1e-12);
        let n = solid_normal(&c, V3::new(0.1, 0.0, 1.0));
        assert!((n.z - 1.0).abs() < 1e-12);
    }
}

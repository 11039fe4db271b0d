//! Rasterization without anti-aliasing: a pixel belongs to a shape iff its centre does,
//! so masks are exact.
//!
//! - 2-D: per-pixel inside tests restricted to each shape's bounding box, later shapes
//!   drawn on top.
//! - 3-D: per-pixel ray casting against capsules (and solid obstacles) with a depth
//!   buffer, restricted to the projection of each body's bounding box.

use vrm_core::{BitMask, RgbImage};

use crate::camera::{OrthoCamera, PinholeCamera};
use crate::math::{V2, V3};
use crate::obstacles::{ray_capsule, Shape2, Solid3};
use crate::robot::{Body2, Body3};

fn put(data: &mut [u8], width: u32, x: u32, y: u32, c: [u8; 3]) {
    let i = (y as usize * width as usize + x as usize) * 3;
    data[i..i + 3].copy_from_slice(&c);
}

/// Draws `shape` in `color` and sets its pixels in `mask`.
pub fn draw_shape(cam: &OrthoCamera, shape: &Shape2, color: [u8; 3], image: &mut RgbImage, mask: &mut BitMask) {
    let (lo, hi) = shape.bbox();
    let (x0, y0, x1, y1) = cam.pixel_range(lo, hi);
    let width = cam.width;
    let data = image.as_raw_mut();
    for y in y0..y1 {
        let wy = cam.unproject(0.0, f64::from(y) + 0.5).y;
        for x in x0..x1 {
            let wx = cam.unproject(f64::from(x) + 0.5, 0.0).x;
            if shape.contains(V2::new(wx, wy)) {
                put(data, width, x, y, color);
                mask.set(x, y, true);
            }
        }
    }
}

/// Index of the top-most body (last in draw order) containing `p`.
#[must_use]
pub fn top_body_at(bodies: &[Body2], p: V2) -> Option<usize> {
    bodies.iter().rposition(|b| b.shape.contains(p))
}

/// What a ray meets first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Hit {
    /// A robot body (index into the pose's bodies).
    Body(usize),
    /// An obstacle.
    Obstacle,
}

/// The first thing the unit ray `ro + t rd` meets among robot capsules and solids.
#[must_use]
pub fn first_hit(ro: V3, rd: V3, bodies: &[Body3], solids: &[Solid3]) -> Option<Hit> {
    let mut best = f64::INFINITY;
    let mut hit = None;
    for (i, b) in bodies.iter().enumerate() {
        if let Some(t) = ray_capsule(ro, rd, b.a, b.b, b.r) {
            if t < best {
                best = t;
                hit = Some(Hit::Body(i));
            }
        }
    }
    for s in solids {
        if let Some(t) = s.ray(ro, rd) {
            if t < best {
                best = t;
                hit = Some(Hit::Obstacle);
            }
        }
    }
    hit
}

/// Ray casts the capsules into a depth buffer (`depth` holds the depth of what is already
/// there, e.g. obstacles, or infinity); `owner[i]` becomes `body + 1` where a capsule is
/// nearest.
pub fn cast_bodies(cam: &PinholeCamera, bodies: &[Body3], depth: &mut [f64], owner: &mut [u16]) {
    let w = cam.width as usize;
    for (bi, b) in bodies.iter().enumerate() {
        let rr = V3::new(b.r, b.r, b.r);
        let (x0, y0, x1, y1) = cam.pixel_range(b.a.min(b.b) - rr, b.a.max(b.b) + rr);
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y as usize * w + x as usize;
                if let Some(t) = ray_capsule(cam.position, cam.pixel_ray(x, y), b.a, b.b, b.r) {
                    if t < depth[i] {
                        depth[i] = t;
                        owner[i] = bi as u16 + 1;
                    }
                }
            }
        }
    }
}

/// Ray casts the solids over `image`, returning their depth buffer and setting `mask`.
#[must_use]
pub fn cast_solids(
    cam: &PinholeCamera,
    solids: &[(Solid3, [u8; 3])],
    image: &mut RgbImage,
    mask: &mut BitMask,
) -> Vec<f64> {
    let (w, h) = (cam.width, cam.height);
    let mut depth = vec![f64::INFINITY; w as usize * h as usize];
    let data = image.as_raw_mut();
    for (s, color) in solids {
        let (lo, hi) = s.bbox();
        let (x0, y0, x1, y1) = cam.pixel_range(lo, hi);
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y as usize * w as usize + x as usize;
                if let Some(t) = s.ray(cam.position, cam.pixel_ray(x, y)) {
                    if t < depth[i] {
                        depth[i] = t;
                        put(data, w, x, y, *color);
                        mask.set(x, y, true);
                    }
                }
            }
        }
    }
    depth
}

/// Paints the pixels owned by bodies (see [`cast_bodies`]) and sets them in `mask`.
pub fn paint_owners(width: u32, bodies: &[Body3], owner: &[u16], image: &mut RgbImage, mask: &mut BitMask) {
    let data = image.as_raw_mut();
    let w = width as usize;
    for (i, &o) in owner.iter().enumerate() {
        if o > 0 {
            if let Some(b) = bodies.get(usize::from(o) - 1) {
                data[i * 3..i * 3 + 3].copy_from_slice(&b.color);
                mask.set((i % w) as u32, (i / w) as u32, true);
            }
        }
    }
}

//! Ground truth beyond the images: tracked points with visibility, and the joint-space
//! interpolation of the paper's gold-standard local planner.
//!
//! A tracked point is `visible` when (1) its projection lies inside the image, (2) the
//! line of sight through its exact projection meets its own link first (2-D: no body
//! drawn later covers it; 3-D: the first capsule along the ray belongs to its link) and
//! (3) the pixel it falls in shows its own link. Condition (3) makes the definition
//! conservative by at most a pixel at occlusion edges, and guarantees that the pixel
//! under every visible point has its link's colour in a noise-free image.

use vrm_core::TrackedPoint;

use crate::camera::{OrthoCamera, PinholeCamera};
use crate::math::{V2, V3};
use crate::obstacles::Solid3;
use crate::raster::{first_hit, top_body_at, Hit};
use crate::robot::{Body2, Body3, Joint};

fn in_image(u: f64, v: f64, w: u32, h: u32) -> bool {
    u >= 0.0 && v >= 0.0 && u < f64::from(w) && v < f64::from(h)
}

/// Tracked points of a planar pose seen by an orthographic camera.
#[must_use]
pub fn tracked_points_2d(cam: &OrthoCamera, bodies: &[Body2], points: &[(u16, V2)]) -> Vec<TrackedPoint> {
    points
        .iter()
        .map(|&(link, p)| {
            let (u, v) = cam.project(p);
            let link_at = |q: V2| top_body_at(bodies, q).and_then(|i| bodies[i].link);
            let visible = in_image(u, v, cam.width, cam.height) && link_at(p) == Some(link) && {
                let centre = cam.unproject(u.floor() + 0.5, v.floor() + 0.5);
                link_at(centre) == Some(link)
            };
            TrackedPoint { link, u: u as f32, v: v as f32, visible }
        })
        .collect()
}

/// Tracked points of a 3-D pose seen by a pinhole camera; `owner` is the render's owner
/// buffer (`body + 1` per pixel, 0 where no robot is seen) and `solids` the obstacles in
/// the rendered scene (they can occlude).
#[must_use]
pub fn tracked_points_3d(
    cam: &PinholeCamera,
    bodies: &[Body3],
    solids: &[Solid3],
    owner: &[u16],
    points: &[(u16, V3)],
) -> Vec<TrackedPoint> {
    points
        .iter()
        .map(|&(link, p)| {
            let Some((u, v, _)) = cam.project(p) else {
                return TrackedPoint {
                    link,
                    u: -1.0,
                    v: -1.0,
                    visible: false,
                };
            };
            let body_link = |i: usize| bodies.get(i).and_then(|b| b.link);
            let visible = in_image(u, v, cam.width, cam.height)
                && matches!(first_hit(cam.position, cam.ray(u, v), bodies, solids), Some(Hit::Body(i)) if body_link(i) == Some(link))
                && {
                    let idx = v.floor() as usize * cam.width as usize + u.floor() as usize;
                    owner
                        .get(idx)
                        .is_some_and(|&o| o > 0 && body_link(usize::from(o) - 1) == Some(link))
                };
            TrackedPoint {
                link,
                u: u as f32,
                v: v as f32,
                visible,
            }
        })
        .collect()
}

/// Number of interpolation steps of the gold-standard edge check: the largest joint
/// travel divided by `resolution` (joint units: radians, metres for prismatic joints),
/// rounded up, at least 1.
#[must_use]
pub fn edge_steps(joints: &[Joint], a: &[f64], b: &[f64], resolution: f64) -> usize {
    let travel = joints.iter().zip(a.iter().zip(b)).map(|(j, (x, y))| j.kind.travel(*x, *y)).fold(0.0f64, f64::max);
    let res = if resolution.is_finite() && resolution > 0.0 { resolution } else { 1f64.to_radians() };
    ((travel / res).ceil() as usize).max(1)
}

/// The configuration a fraction `t` of the way from `a` to `b`: the shortest way round
/// for fully rotating joints, linearly otherwise.
#[must_use]
pub fn interpolate(joints: &[Joint], a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    joints.iter().zip(a.iter().zip(b)).map(|(j, (x, y))| j.kind.interpolate(*x, *y, t)).collect()
}

//! Cameras: orthographic top-down views of the plane and perspective pinhole cameras.
//!
//! Pixel `(x, y)` covers `[x, x+1) × [y, y+1)` in image coordinates `(u, v)` (u = column,
//! v = row); its centre is `(x + 0.5, y + 0.5)`.

use crate::math::{V2, V3};
use crate::scenario::{CameraSpec, OrthoSpec, PinholeSpec};

/// An orthographic camera looking straight down at the plane: image columns along +x,
/// rows along -y, square pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct OrthoCamera {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// World point at the image centre.
    pub center: V2,
    /// Metres per pixel.
    pub metres_per_pixel: f64,
}

impl OrthoCamera {
    /// From the scenario's camera.
    #[must_use]
    pub fn from_spec(s: &OrthoSpec) -> Self {
        Self {
            width: s.width,
            height: s.height,
            center: V2::from_array(s.center),
            metres_per_pixel: s.view_width_m / f64::from(s.width),
        }
    }

    /// World point to image `(u, v)`.
    #[must_use]
    pub fn project(&self, p: V2) -> (f64, f64) {
        (
            f64::from(self.width) * 0.5 + (p.x - self.center.x) / self.metres_per_pixel,
            f64::from(self.height) * 0.5 - (p.y - self.center.y) / self.metres_per_pixel,
        )
    }

    /// Image `(u, v)` to the world point.
    #[must_use]
    pub fn unproject(&self, u: f64, v: f64) -> V2 {
        V2::new(
            self.center.x + (u - f64::from(self.width) * 0.5) * self.metres_per_pixel,
            self.center.y - (v - f64::from(self.height) * 0.5) * self.metres_per_pixel,
        )
    }

    /// Pixel range `(x0, y0, x1, y1)` (exclusive ends) whose centres may lie in the world
    /// box `[lo, hi]`; empty ranges have `x0 >= x1` or `y0 >= y1`.
    #[must_use]
    pub fn pixel_range(&self, lo: V2, hi: V2) -> (u32, u32, u32, u32) {
        let (u0, v1) = self.project(lo);
        let (u1, v0) = self.project(hi);
        clamp_range(u0, v0, u1, v1, self.width, self.height)
    }
}

/// Clamps a continuous image box to the pixel range whose centres can lie inside it.
fn clamp_range(u0: f64, v0: f64, u1: f64, v1: f64, w: u32, h: u32) -> (u32, u32, u32, u32) {
    let lo = |a: f64, n: u32| (a - 0.5).ceil().clamp(0.0, f64::from(n)) as u32;
    let hi = |a: f64, n: u32| ((a - 0.5).floor() + 1.0).clamp(0.0, f64::from(n)) as u32;
    (lo(u0, w), lo(v0, h), hi(u1, w), hi(v1, h))
}

/// A perspective pinhole camera with square pixels and the principal point at the
/// image centre.
#[derive(Clone, Debug, PartialEq)]
pub struct PinholeCamera {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Optical centre.
    pub position: V3,
    /// Unit optical axis.
    pub forward: V3,
    /// Unit vector along image columns (+u).
    pub right: V3,
    /// Unit vector along image rows (+v).
    pub down: V3,
    /// Focal length, pixels.
    pub focal_px: f64,
    /// Unit ray directions through every pixel centre, row-major.
    rays: Vec<V3>,
}

impl PinholeCamera {
    /// From the scenario's camera (validated: look-at differs from the position and `up`
    /// is not parallel to the view direction).
    #[must_use]
    pub fn from_spec(s: &PinholeSpec) -> Self {
        let position = V3::from_array(s.position);
        let forward = (V3::from_array(s.look_at) - position).normalized();
        let right = forward.cross(V3::from_array(s.up)).normalized();
        let down = forward.cross(right);
        let focal_px = f64::from(s.height) * 0.5 / (s.fov_y_deg.to_radians() * 0.5).tan();
        let mut cam =
            Self { width: s.width, height: s.height, position, forward, right, down, focal_px, rays: Vec::new() };
        let mut rays = Vec::with_capacity(s.width as usize * s.height as usize);
        for y in 0..s.height {
            for x in 0..s.width {
                rays.push(cam.ray(f64::from(x) + 0.5, f64::from(y) + 0.5));
            }
        }
        cam.rays = rays;
        cam
    }

    /// World point to `(u, v, depth)`; `None` when the point is not in front of the camera.
    #[must_use]
    pub fn project(&self, p: V3) -> Option<(f64, f64, f64)> {
        let d = p - self.position;
        let z = d.dot(self.forward);
        if z <= 1e-9 {
            return None;
        }
        let u = f64::from(self.width) * 0.5 + self.focal_px * d.dot(self.right) / z;
        let v = f64::from(self.height) * 0.5 + self.focal_px * d.dot(self.down) / z;
        Some((u, v, z))
    }

    /// Unit ray direction through image point `(u, v)`.
    #[must_use]
    pub fn ray(&self, u: f64, v: f64) -> V3 {
        let x = (u - f64::from(self.width) * 0.5) / self.focal_px;
        let y = (v - f64::from(self.height) * 0.5) / self.focal_px;
        (self.forward + self.right * x + self.down * y).normalized()
    }

    /// The precomputed ray through the centre of pixel `(x, y)`.
    #[must_use]
    pub fn pixel_ray(&self, x: u32, y: u32) -> V3 {
        self.rays[y as usize * self.width as usize + x as usize]
    }

    /// Pixel range `(x0, y0, x1, y1)` (exclusive ends) covering the projection of the
    /// world box `[lo, hi]`: the whole image when part of the box is behind the camera.
    #[must_use]
    pub fn pixel_range(&self, lo: V3, hi: V3) -> (u32, u32, u32, u32) {
        let mut u0 = f64::INFINITY;
        let mut v0 = f64::INFINITY;
        let mut u1 = f64::NEG_INFINITY;
        let mut v1 = f64::NEG_INFINITY;
        for i in 0..8 {
            let c = V3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            match self.project(c) {
                Some((u, v, _)) => {
                    u0 = u0.min(u);
                    v0 = v0.min(v);
                    u1 = u1.max(u);
                    v1 = v1.max(v);
                }
                None => return (0, 0, self.width, self.height),
            }
        }
        // One pixel of margin against rounding at silhouette edges.
        clamp_range(u0 - 1.0, v0 - 1.0, u1 + 1.0, v1 + 1.0, self.width, self.height)
    }
}

impl PinholeCamera {
    /// Pixel range `(x0, y0, x1, y1)` (exclusive ends) covering the projection of the
    /// points, with one pixel of margin: the whole image when a point is behind the
    /// camera, an empty range for no points.
    #[must_use]
    pub fn points_range(&self, points: &[V3]) -> (u32, u32, u32, u32) {
        if points.is_empty() {
            return (0, 0, 0, 0);
        }
        let mut u0 = f64::INFINITY;
        let mut v0 = f64::INFINITY;
        let mut u1 = f64::NEG_INFINITY;
        let mut v1 = f64::NEG_INFINITY;
        for p in points {
            match self.project(*p) {
                Some((u, v, _)) => {
                    u0 = u0.min(u);
                    v0 = v0.min(v);
                    u1 = u1.max(u);
                    v1 = v1.max(v);
                }
                None => return (0, 0, self.width, self.height),
            }
        }
        clamp_range(u0 - 1.0, v0 - 1.0, u1 + 1.0, v1 + 1.0, self.width, self.height)
    }
}

/// A camera of either kind.
#[derive(Clone, Debug, PartialEq)]
pub enum Camera {
    /// Orthographic, top-down (2-D scenes).
    Ortho(OrthoCamera),
    /// Perspective pinhole (3-D scenes).
    Pinhole(PinholeCamera),
}

impl Camera {
    /// From the scenario's camera.
    #[must_use]
    pub fn from_spec(s: &CameraSpec) -> Self {
        match s {
            CameraSpec::Orthographic(o) => Self::Ortho(OrthoCamera::from_spec(o)),
            CameraSpec::Perspective(p) => Self::Pinhole(PinholeCamera::from_spec(p)),
        }
    }

    /// `(width, height)`, pixels.
    #[must_use]
    pub fn resolution(&self) -> (u32, u32) {
        match self {
            Self::Ortho(c) => (c.width, c.height),
            Self::Pinhole(c) => (c.width, c.height),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ortho_round_trip_and_ranges() {
        let cam = OrthoCamera::from_spec(&OrthoSpec {
            name: "top".into(),
            width: 100,
            height: 100,
            center: [0.0, 0.0],
            view_width_m: 2.0,
        });
        assert_eq!(cam.project(V2::new(0.0, 0.0)), (50.0, 50.0));
        let (u, v) = cam.project(V2::new(0.5, 0.5));
        assert!((u - 75.0).abs() < 1e-12 && (v - 25.0).abs() < 1e-12);
        let p = cam.unproject(75.0, 25.0);
        assert!((p.x - 0.5).abs() < 1e-12 && (p.y - 0.5).abs() < 1e-12);
        // Box covering u in [50, 52] holds the centres 50.5 and 51.5.
        let r = cam.pixel_range(V2::new(0.0, -0.04), V2::new(0.04, 0.0));
        assert_eq!(r, (50, 50, 52, 52));
    }

    #[test]
    fn pinhole_projects_axis_to_centre() {
        let cam = PinholeCamera::from_spec(&PinholeSpec {
            name: "front".into(),
            width: 100,
            height: 80,
            position: [3.0, 0.0, 0.0],
            look_at: [0.0, 0.0, 0.0],
            up: [0.0, 0.0, 1.0],
            fov_y_deg: 90.0,
        });
        let (u, v, z) = cam.project(V3::new(0.0, 0.0, 0.0)).unwrap();
        assert!((u - 50.0).abs() < 1e-12 && (v - 40.0).abs() < 1e-12 && (z - 3.0).abs() < 1e-12);
        // 90 degrees vertical FOV: a point 3 m up at 3 m depth is at the top edge.
        let (_, v, _) = cam.project(V3::new(0.0, 0.0, 3.0)).unwrap();
        assert!(v.abs() < 1e-9, "{v}");
        // Looking along -x with z up: +y world is to the right? right = forward x up = (-1,0,0)x(0,0,1) = (0,1,0).
        let (u, _, _) = cam.project(V3::new(0.0, 1.0, 0.0)).unwrap();
        assert!(u > 50.0);
        assert!(cam.project(V3::new(4.0, 0.0, 0.0)).is_none());
        let r = cam.ray(50.0, 40.0);
        assert!((r.x + 1.0).abs() < 1e-12);
    }
}

//! The preprocessing's masks against the simulator's true ones: how well the foreground
//! is the robot (IoU, shadow pixels called robot) and which free poses a perfect
//! silhouette test would call colliding (the method's own limit).

use vrm_core::preprocess::ProcessedFrameSet;
use vrm_core::{BitMask, RgbImage};
use vrm_sim::RenderedView;

/// One camera's foreground against the true robot masks over a set of images.
#[derive(Debug, serde::Serialize)]
pub struct CameraMasks {
    /// The camera.
    pub camera: String,
    /// Images compared.
    pub images: usize,
    /// Intersection over union of the foreground (resampled to the camera's resolution)
    /// and the true robot mask: mean and smallest over the images.
    pub iou_mean: f64,
    /// See `iou_mean`.
    pub iou_min: f64,
    /// Pixels in the robot's cast shadow (true), summed over the images, and the fraction
    /// of them the foreground calls robot (`None` when the scene casts no shadow).
    pub shadow_pixels: u64,
    /// See `shadow_pixels`.
    pub shadow_called_foreground: Option<f64>,
}

/// Compares each processed view with its rendered truth, per camera.
pub fn compare(processed: &[ProcessedFrameSet], rendered: &[Vec<RenderedView>]) -> Vec<CameraMasks> {
    let cameras = rendered.first().map_or(0, Vec::len);
    (0..cameras)
        .map(|c| {
            let mut ious = Vec::new();
            let (mut shadow, mut shadow_fg) = (0u64, 0u64);
            for (p, r) in processed.iter().zip(rendered) {
                let (Some(pv), Some(rv)) = (p.views.get(c), r.get(c)) else { continue };
                let truth = &rv.robot_mask;
                let fg = resample(&pv.mask, truth.width(), truth.height());
                ious.push(truth.iou(&fg));
                shadow += rv.shadow_mask.count() as u64;
                shadow_fg += rv.shadow_mask.intersection_count(&fg) as u64;
            }
            let n = ious.len();
            CameraMasks {
                camera: rendered[0][c].camera.clone(),
                images: n,
                iou_mean: if n == 0 { 0.0 } else { ious.iter().sum::<f64>() / n as f64 },
                iou_min: ious.iter().copied().fold(f64::INFINITY, f64::min).min(1.0),
                shadow_pixels: shadow,
                shadow_called_foreground: (shadow > 0).then(|| shadow_fg as f64 / shadow as f64),
            }
        })
        .collect()
}

/// Colours of the mask pictures ([`picture`]).
const AGREED: [u8; 3] = [210, 210, 210];
const SHADOW_CALLED_FOREGROUND: [u8; 3] = [240, 200, 0];
const FALSE_FOREGROUND: [u8; 3] = [230, 40, 40];
const MISSED: [u8; 3] = [40, 90, 240];
const SHADOW: [u8; 3] = [70, 70, 70];

/// One picture of a rendered view beside vrm's mask against the truth, at the camera's
/// resolution scaled up to at least 320 pixels wide: grey where both say foreground,
/// blue where vrm misses it, red where vrm calls the background foreground, yellow where
/// that background is the cast shadow, dark grey for the shadow vrm left out. `truth` is the
/// true robot (or obstacle) mask, `shadow` the true cast shadow.
pub fn picture(image: &vrm_core::RgbImage, mask: &BitMask, truth: &BitMask, shadow: &BitMask) -> RgbImage {
    let (w, h) = (image.width(), image.height());
    let fg = resample(mask, w, h);
    let scale = 320u32.div_ceil(w.max(1)).max(1);
    let gap = 4 * scale;
    let (pw, ph) = (2 * w * scale + gap, h * scale);
    let mut rgb = vec![255u8; (pw * ph * 3) as usize];
    for y in 0..ph {
        for x in 0..w * scale {
            let (sx, sy) = (x / scale, y / scale);
            let left = image.get(sx, sy).unwrap_or([0, 0, 0]);
            let right = match (fg.get(sx, sy), truth.get(sx, sy), shadow.get(sx, sy)) {
                (true, true, _) => AGREED,
                (false, true, _) => MISSED,
                (true, false, true) => SHADOW_CALLED_FOREGROUND,
                (true, false, false) => FALSE_FOREGROUND,
                (false, false, true) => SHADOW,
                (false, false, false) => [0, 0, 0],
            };
            for (px, c) in [(x, left), (x + w * scale + gap, right)] {
                let i = 3 * (y * pw + px) as usize;
                rgb[i..i + 3].copy_from_slice(&c);
            }
        }
    }
    // The buffer is `pw × ph × 3` by construction, so `from_raw` accepts it.
    RgbImage::from_raw(pw, ph, rgb).unwrap_or_else(|_| RgbImage::new(pw, ph))
}

/// [`picture`]s by file name: `query<i>_<camera>.png` for the first `count` query poses
/// (the robot's mask) and `obstacles_<camera>.png` (the obstacle masks).
pub fn pictures(
    count: usize,
    processed: &[ProcessedFrameSet],
    rendered: &[Vec<RenderedView>],
    obstacle_masks: &[BitMask],
    obstacles: &[RenderedView],
) -> Vec<(String, RgbImage)> {
    let mut out = Vec::new();
    for (i, (p, views)) in processed.iter().zip(rendered).take(count).enumerate() {
        for (pv, rv) in p.views.iter().zip(views) {
            out.push((
                format!("query{i}_{}.png", rv.camera),
                picture(&rv.image, &pv.mask, &rv.robot_mask, &rv.shadow_mask),
            ));
        }
    }
    for (m, t) in obstacle_masks.iter().zip(obstacles) {
        let no_shadow = BitMask::new(t.image.width(), t.image.height());
        out.push((format!("obstacles_{}.png", t.camera), picture(&t.image, m, &t.obstacle_mask, &no_shadow)));
    }
    out
}

/// Whether the true robot silhouettes overlap the true obstacles in every view: what a
/// silhouette test with perfect masks calls colliding.
pub fn silhouettes_collide(robot: &[RenderedView], obstacles: &[RenderedView]) -> bool {
    !robot.is_empty()
        && robot.len() == obstacles.len()
        && robot.iter().zip(obstacles).all(|(r, o)| r.robot_mask.overlaps(&o.obstacle_mask))
}

/// `mask` resampled to `w × h`: each pixel takes the source pixel under its centre.
pub fn resample(mask: &BitMask, w: u32, h: u32) -> BitMask {
    let (sw, sh) = (u64::from(mask.width()), u64::from(mask.height()));
    if (sw, sh) == (u64::from(w), u64::from(h)) {
        return mask.clone();
    }
    let src = |x: u32, n: u64, s: u64| ((2 * u64::from(x) + 1) * s / (2 * n.max(1))) as u32;
    BitMask::from_fn(w, h, |x, y| mask.get(src(x, u64::from(w), sw), src(y, u64::from(h), sh)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_keeps_the_pixel_under_each_centre() {
        // A 4×2 mask with column 1 set, doubled to 8×4: columns 2 and 3 set.
        let m = BitMask::from_fn(4, 2, |x, _| x == 1);
        let up = resample(&m, 8, 4);
        let cols: Vec<u32> = (0..8).filter(|&x| up.get(x, 0) && up.get(x, 3)).collect();
        assert_eq!(cols, [2, 3]);
        assert_eq!(up.count(), 8);
        // Halved back: column 1 of the 8×4 (source column 0) is clear, column 1 of the
        // halved one samples source column 3, which is set.
        let down = resample(&up, 4, 2);
        assert_eq!(down, m);
    }
}

//! Shadows are background: a floor pixel darkened by the robot's (or an obstacle's) shadow
//! differs from the background image by more than the foreground threshold, but it is the
//! same surface, so it must not grow the robot's or the obstacles' masks.
//!
//! # Test
//! The colour model of Horprasert, Harwood and Davis (1999): a pixel's colour `I` is
//! compared with its background colour `B` as RGB vectors,
//! - *brightness distortion* `α = (I·B) / (B·B)`, the scale of `B` closest to `I`;
//! - *chromaticity distortion* `CD = |I − αB|`, the distance from `I` to the line through
//!   black and `B`.
//!
//! A shadow scales the light a surface receives, so a shadowed pixel is `I ≈ sB` with
//! `0 < s < 1`: `α ≈ s` and `CD ≈ 0`. A pixel that the threshold called foreground is
//! reclassified as background (shadow) when
//! - `α` is in `[min_brightness, max_brightness]` (percent; default 40 %–100 %: darker, but
//!   not nearly black — a deep shadow or a black part stays foreground), and
//! - `CD ≤ chroma_threshold_percent / 100 · t + chroma_brightness_percent / 100 · α|B|`, with
//!   `t` the camera's foreground threshold.
//!
//! The first term is the noise model the threshold already encodes (sensor noise, and for a
//! JPEG camera the codec's error at its quality and working resolution,
//! [`jpeg_foreground_threshold`](super::jpeg_foreground_threshold)): it is absolute, in grey
//! levels, so as a chromaticity (an angle, `CD / α|B|`) the tolerance widens in dark pixels,
//! where the same absolute codec and sensor error is a larger change of hue. The second
//! term admits the small hue shift of real shadows, lit by ambient light of another
//! colour than the direct light (bluish skylight, a coloured wall), in proportion to the
//! shadow's brightness. With `max_brightness` above 100 % brighter pixels of the same
//! chromaticity (highlights, a lamp switched on) are background too; the default keeps
//! them foreground.
//!
//! # Rim
//! Area averaging to the working resolution blends a link's boundary pixels with the
//! floor, and a blend of a grey link with a lighter floor of the same hue is itself a
//! darker version of the floor: the test alone would peel such a link's outline. With
//! `keep_rim` (the default) a shadow candidate that touches (8-neighbourhood) a pixel that
//! stays foreground is kept as foreground: a link's outline survives, and a true shadow
//! only keeps a one-pixel band where it touches the robot or obstacle casting it.
//!
//! # Failure mode
//! By colour alone a surface that is exactly a darker version of the floor behind it is a
//! shadow: a grey link over a grey or white floor with `α ≥ min_brightness` (a mid-grey
//! `[110, 110, 110]` over a white `[240, 240, 240]` floor: `α` = 0.46) disappears from the
//! mask, and so does an obstacle of that colour from the obstacle mask. Links and
//! obstacles darker than `min_brightness` of the floor (a dark grey `[70, 70, 75]` over a
//! white floor: `α` ≈ 0.3), or of another hue than the floor (any saturated colour, and
//! grey over a coloured floor when its `CD` exceeds the tolerance), are unaffected. Where
//! that matters, turn the test off (`"shadow": {"enabled": false}`) or lower
//! `max_brightness`/raise `min_brightness` around the scene's shadows.

use serde::{Deserialize, Serialize};

use crate::image::RgbImage;

/// Parameters of the shadow test (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShadowParams {
    /// Shadow pixels are background; default true (false: the threshold alone decides).
    pub enabled: bool,
    /// Lowest brightness distortion `α` of a shadow, percent of the background's
    /// brightness; default 40. Darker pixels stay foreground.
    pub min_brightness_percent: u16,
    /// Highest brightness distortion `α` of a shadow, percent; default 100 (shadows only;
    /// above 100, highlights of the background's chromaticity are background too).
    pub max_brightness_percent: u16,
    /// Chromaticity tolerance, percent of the camera's foreground threshold; default 100.
    pub chroma_threshold_percent: u16,
    /// Additional chromaticity tolerance, percent of the shadow's brightness `α|B|`;
    /// default 5.
    pub chroma_brightness_percent: u16,
    /// A shadow candidate next to a pixel that stays foreground is foreground; default true.
    pub keep_rim: bool,
}

impl Default for ShadowParams {
    fn default() -> Self {
        Self {
            enabled: true,
            min_brightness_percent: 40,
            max_brightness_percent: 100,
            chroma_threshold_percent: 100,
            chroma_brightness_percent: 5,
            keep_rim: true,
        }
    }
}

impl ShadowParams {
    /// Shadow suppression off: the threshold alone decides.
    #[must_use]
    pub fn off() -> Self {
        Self { enabled: false, ..Self::default() }
    }

    /// True when the pixel `px` over the background `bg` is a shadow (or, with
    /// `max_brightness_percent` above 100, a highlight) for the foreground threshold
    /// `threshold`; whether the pixel passed the threshold is not checked.
    #[must_use]
    pub fn is_shadow(&self, px: [u8; 3], bg: [u8; 3], threshold: u16) -> bool {
        let dot = |a: [u8; 3], b: [u8; 3]| -> u64 { (0..3).map(|c| u64::from(a[c]) * u64::from(b[c])).sum() };
        let (ib, bb, ii) = (dot(px, bg), dot(bg, bg), dot(px, px));
        if bb == 0 {
            // Over black nothing is darker: no shadow to speak of.
            return false;
        }
        // α = ib / bb within [min, max] percent, in integers.
        let (lo, hi) = (u64::from(self.min_brightness_percent), u64::from(self.max_brightness_percent));
        if 100 * ib < lo * bb || 100 * ib > hi * bb {
            return false;
        }
        // CD² = |I|² − (I·B)² / |B|² (Cauchy–Schwarz: never negative).
        let cd2 = (ii * bb).saturating_sub(ib * ib) as f64 / bb as f64;
        let brightness = ib as f64 / (bb as f64).sqrt();
        let tol = f64::from(self.chroma_threshold_percent) / 100.0 * f64::from(threshold)
            + f64::from(self.chroma_brightness_percent) / 100.0 * brightness;
        cd2 <= tol * tol
    }
}

/// Clears the shadow pixels among the set bits of `words` (the mask of `image` against
/// `background`, rows of `ceil(w / 64)` words), for the foreground threshold `threshold`;
/// `candidates` is working memory. Sizes are checked by the caller.
pub(crate) fn suppress(
    image: &RgbImage,
    background: &RgbImage,
    threshold: u16,
    params: &ShadowParams,
    words: &mut [u64],
    candidates: &mut Vec<u64>,
) {
    if !params.enabled {
        return;
    }
    let (w, h) = (image.width() as usize, image.height() as usize);
    let wpr = w.div_ceil(64);
    if w == 0 || h == 0 || words.len() != wpr * h {
        return;
    }
    let (img, bg) = (image.as_raw(), background.as_raw());
    candidates.clear();
    candidates.resize(words.len(), 0);
    let mut any = false;
    for (i, (&word, cand)) in words.iter().zip(candidates.iter_mut()).enumerate() {
        let (y, wi) = (i / wpr, i % wpr);
        let mut bits = word;
        while bits != 0 {
            let bit = bits.trailing_zeros();
            bits &= bits - 1;
            let p = 3 * (y * w + wi * 64 + bit as usize);
            let (Some(px), Some(b)) = (img.get(p..p + 3), bg.get(p..p + 3)) else {
                continue;
            };
            if params.is_shadow([px[0], px[1], px[2]], [b[0], b[1], b[2]], threshold) {
                *cand |= 1 << bit;
                any = true;
            }
        }
    }
    if !any {
        return;
    }
    if params.keep_rim {
        // A candidate touching a pixel that stays foreground, and whose colour is a blend of
        // that pixel's and the background's, is that pixel's object's outline: it stays.
        let tol = f64::from(params.chroma_threshold_percent) / 100.0 * f64::from(threshold);
        let rgb = |raw: &[u8], x: usize, y: usize| -> Option<[f64; 3]> {
            let p = 3 * (y * w + x);
            raw.get(p..p + 3).map(|v| [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])])
        };
        let hard = |x: usize, y: usize| -> bool {
            let (i, bit) = (y * wpr + x / 64, x % 64);
            (words[i] & !candidates[i]) >> bit & 1 == 1
        };
        let mut rim = Vec::new();
        for (i, &cand) in candidates.iter().enumerate() {
            let (y, wi) = (i / wpr, i % wpr);
            let mut bits = cand;
            while bits != 0 {
                let bit = bits.trailing_zeros();
                bits &= bits - 1;
                let x = wi * 64 + bit as usize;
                let (Some(px), Some(b)) = (rgb(img, x, y), rgb(bg, x, y)) else {
                    continue;
                };
                let blend = (y.saturating_sub(1)..(y + 2).min(h)).any(|ny| {
                    (x.saturating_sub(1)..(x + 2).min(w)).any(|nx| {
                        (nx, ny) != (x, y)
                            && hard(nx, ny)
                            && rgb(img, nx, ny).is_some_and(|n| segment_distance(px, b, n) <= tol)
                    })
                });
                if blend {
                    rim.push((i, bit));
                }
            }
        }
        for (i, bit) in rim {
            candidates[i] &= !(1 << bit);
        }
    }
    for (word, &cand) in words.iter_mut().zip(candidates.iter()) {
        *word &= !cand;
    }
}

/// Euclidean distance from `p` to the segment `a`–`b` (RGB).
fn segment_distance(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
    let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let t = if dd > 0.0 { ((v[0] * d[0] + v[1] * d[1] + v[2] * d[2]) / dd).clamp(0.0, 1.0) } else { 0.0 };
    (0..3).map(|c| (v[c] - t * d[c]).powi(2)).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::super::mask::tests::{add_noise, XorShift};
    use super::super::{
        ijg_luminance_steps, resize_mask, BackgroundModel, BackgroundSet, ForegroundParams, MaskResize,
        PreprocessConfig, Preprocessor,
    };
    use super::*;
    use crate::mask::BitMask;

    /// The IJG (libjpeg) standard chrominance quantisation table at quality 50, natural
    /// order: ITU-T T.81 Annex K, Table K.2.
    const IJG_CHROMINANCE: [u16; 64] = [
        17, 18, 24, 47, 99, 99, 99, 99, //
        18, 21, 26, 66, 99, 99, 99, 99, //
        24, 26, 56, 99, 99, 99, 99, 99, //
        47, 66, 99, 99, 99, 99, 99, 99, //
        99, 99, 99, 99, 99, 99, 99, 99, //
        99, 99, 99, 99, 99, 99, 99, 99, //
        99, 99, 99, 99, 99, 99, 99, 99, //
        99, 99, 99, 99, 99, 99, 99, 99,
    ];

    /// A plane of `f64` samples, `w × h`.
    struct Plane {
        w: usize,
        h: usize,
        v: Vec<f64>,
    }

    impl Plane {
        /// Sample at `(x, y)`, clamped to the plane (edge replication).
        fn at(&self, x: usize, y: usize) -> f64 {
            self.v[y.min(self.h - 1) * self.w + x.min(self.w - 1)]
        }
    }

    /// Every 8×8 block of `plane` (edge-replicated to whole blocks) through the forward DCT,
    /// quantisation with `steps`, dequantisation and the inverse DCT, as a baseline JPEG
    /// encoder and decoder do.
    fn quantise(plane: &Plane, steps: &[u16; 64]) -> Plane {
        let c: Vec<[f64; 8]> = (0..8)
            .map(|u| {
                let s = if u == 0 { (1.0f64 / 8.0).sqrt() } else { (2.0f64 / 8.0).sqrt() };
                std::array::from_fn(|x| s * (((2 * x + 1) * u) as f64 * std::f64::consts::PI / 16.0).cos())
            })
            .collect();
        let mut out = Plane { w: plane.w, h: plane.h, v: vec![0.0; plane.v.len()] };
        for by in (0..plane.h).step_by(8) {
            for bx in (0..plane.w).step_by(8) {
                let f: [[f64; 8]; 8] =
                    std::array::from_fn(|y| std::array::from_fn(|x| plane.at(bx + x, by + y) - 128.0));
                // F = C f Cᵀ, quantised and dequantised.
                let mut coef = [[0.0f64; 8]; 8];
                for (v, row) in coef.iter_mut().enumerate() {
                    for (u, out) in row.iter_mut().enumerate() {
                        let mut s = 0.0;
                        for y in 0..8 {
                            for x in 0..8 {
                                s += c[v][y] * c[u][x] * f[y][x];
                            }
                        }
                        let q = f64::from(steps[v * 8 + u]);
                        *out = (s / q).round() * q;
                    }
                }
                // f = Cᵀ F C.
                for y in 0..8 {
                    for x in 0..8 {
                        if by + y >= plane.h || bx + x >= plane.w {
                            continue;
                        }
                        let mut s = 0.0;
                        for (v, row) in coef.iter().enumerate() {
                            for (u, &k) in row.iter().enumerate() {
                                s += c[v][y] * c[u][x] * k;
                            }
                        }
                        out.v[(by + y) * plane.w + bx + x] = (s + 128.0).round().clamp(0.0, 255.0);
                    }
                }
            }
        }
        out
    }

    /// What a baseline JPEG encoder and decoder at `quality` do to `img`: JFIF YCbCr,
    /// chroma averaged over 2×2 (4:2:0), 8×8 DCT quantised with the IJG tables scaled to
    /// `quality`, and back (chroma replicated). The entropy coding in between is lossless,
    /// so it is left out.
    fn jpeg_round_trip(img: &RgbImage, quality: u8) -> RgbImage {
        let (w, h) = (img.width() as usize, img.height() as usize);
        let px = |x: usize, y: usize| img.get(x as u32, y as u32).map_or([0.0; 3], |p| p.map(f64::from));
        let plane = |f: &dyn Fn([f64; 3]) -> f64| Plane {
            w,
            h,
            v: (0..w * h).map(|i| f(px(i % w, i / w)).round().clamp(0.0, 255.0)).collect(),
        };
        let y = plane(&|[r, g, b]| 0.299 * r + 0.587 * g + 0.114 * b);
        let cb = plane(&|[r, g, b]| -0.168_736 * r - 0.331_264 * g + 0.5 * b + 128.0);
        let cr = plane(&|[r, g, b]| 0.5 * r - 0.418_688 * g - 0.081_312 * b + 128.0);
        let sub = |p: &Plane| {
            let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
            let v = (0..cw * ch)
                .map(|i| {
                    let (x, y) = (2 * (i % cw), 2 * (i / cw));
                    (p.at(x, y) + p.at(x + 1, y) + p.at(x, y + 1) + p.at(x + 1, y + 1)) / 4.0
                })
                .collect();
            Plane { w: cw, h: ch, v }
        };
        let q = u32::from(quality.clamp(1, 100));
        let scale = if q < 50 { 5000 / q } else { 200 - 2 * q };
        let chroma_steps = IJG_CHROMINANCE.map(|b| ((u32::from(b) * scale + 50) / 100).clamp(1, 255) as u16);
        let y = quantise(&y, &ijg_luminance_steps(quality));
        let (cb, cr) = (quantise(&sub(&cb), &chroma_steps), quantise(&sub(&cr), &chroma_steps));
        let mut out = RgbImage::new(img.width(), img.height());
        for yy in 0..h {
            for x in 0..w {
                let (l, b, r) = (y.at(x, yy), cb.at(x / 2, yy / 2) - 128.0, cr.at(x / 2, yy / 2) - 128.0);
                let rgb = [l + 1.402 * r, l - 0.344_136 * b - 0.714_136 * r, l + 1.772 * b];
                out.put(x as u32, yy as u32, rgb.map(|v| v.round().clamp(0.0, 255.0) as u8));
            }
        }
        out
    }

    const WHITE: [u8; 3] = [235, 238, 242];
    const LIGHT_BLUE_FLOOR: [u8; 3] = [180, 210, 240];
    const LINK_BLUE: [u8; 3] = [90, 160, 230];
    const COVER_ORANGE: [u8; 3] = [240, 140, 40];
    const LINK_GREY: [u8; 3] = [70, 70, 75];
    /// The shadow's brightness: 55 % of the lit floor, same chromaticity.
    const SHADE: f64 = 0.55;

    /// Distance from `(px, py)` to the segment `a`–`b`.
    fn seg_dist(px: f64, py: f64, a: (f64, f64), b: (f64, f64)) -> f64 {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let t = (((px - a.0) * dx + (py - a.1) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
        ((px - a.0 - t * dx).powi(2) + (py - a.1 - t * dy).powi(2)).sqrt()
    }

    /// Which part of the robot covers `(x, y)` of a 256×192 frame (fractional coordinates).
    fn robot_part(x: f64, y: f64) -> Option<[u8; 3]> {
        if (150.0 - x).hypot(70.0 - y) <= 12.0 {
            return Some(COVER_ORANGE);
        }
        if (100.0..140.0).contains(&x) && y >= 150.0 {
            return Some(COVER_ORANGE);
        }
        if seg_dist(x, y, (120.0, 150.0), (150.0, 70.0)) <= 7.0 {
            return Some(LINK_BLUE);
        }
        if seg_dist(x, y, (150.0, 70.0), (215.0, 45.0)) <= 5.0 {
            return Some(LINK_GREY);
        }
        None
    }

    /// The robot's shadow on the floor at `(x, y)` of a 256×192 frame: the arm's outline
    /// thrown down and to the left, and a flat ellipse beside the base (touching it).
    fn in_shadow(x: f64, y: f64) -> bool {
        let base = ((x - 80.0) / 45.0).powi(2) + ((y - 172.0) / 14.0).powi(2) <= 1.0;
        base || robot_part(x + 70.0, y - 40.0).is_some()
    }

    /// A checker floor of 32-pixel tiles (in 256×192 units), white and light blue.
    fn floor(x: f64, y: f64) -> [u8; 3] {
        if ((x / 32.0) as u32 + (y / 32.0) as u32).is_multiple_of(2) {
            WHITE
        } else {
            LIGHT_BLUE_FLOOR
        }
    }

    fn shade(rgb: [u8; 3], s: f64) -> [u8; 3] {
        rgb.map(|v| (f64::from(v) * s).round() as u8)
    }

    /// Images of a `w × h` camera (the 256×192 layout scaled): the empty floor, the floor
    /// with the robot and its shadow, and the floor with the shadow only; the true robot,
    /// shadow (visible, not under the robot) masks at that size.
    struct Scene {
        background: RgbImage,
        frame: RgbImage,
        shadow_only: RgbImage,
        robot: BitMask,
        shadow: BitMask,
    }

    fn scene(w: u32, h: u32, robot: &dyn Fn(f64, f64) -> Option<[u8; 3]>) -> Scene {
        let s = 256.0 / f64::from(w);
        let at = |x: u32, y: u32| ((f64::from(x) + 0.5) * s, (f64::from(y) + 0.5) * s);
        let mut background = RgbImage::new(w, h);
        let mut frame = RgbImage::new(w, h);
        let mut shadow_only = RgbImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let (fx, fy) = at(x, y);
                let lit = floor(fx, fy);
                let floor_here = if in_shadow(fx, fy) { shade(lit, SHADE) } else { lit };
                background.put(x, y, lit);
                shadow_only.put(x, y, floor_here);
                frame.put(x, y, robot(fx, fy).unwrap_or(floor_here));
            }
        }
        let robot_mask = BitMask::from_fn(w, h, |x, y| {
            let (fx, fy) = at(x, y);
            robot(fx, fy).is_some()
        });
        let shadow = BitMask::from_fn(w, h, |x, y| {
            let (fx, fy) = at(x, y);
            in_shadow(fx, fy) && robot(fx, fy).is_none()
        });
        Scene { background, frame, shadow_only, robot: robot_mask, shadow }
    }

    /// A camera's images as it delivers them: sensor noise of σ 2 and, for a JPEG camera,
    /// the codec's round trip.
    fn camera(img: &RgbImage, quality: Option<u8>, rng: &mut XorShift) -> RgbImage {
        let mut img = img.clone();
        add_noise(&mut img, 2.0, rng);
        quality.map_or(img.clone(), |q| jpeg_round_trip(&img, q))
    }

    fn preprocessor(background: RgbImage, quality: Option<u8>, shadow: ShadowParams) -> Preprocessor {
        let mut config = PreprocessConfig {
            foreground: ForegroundParams { shadow, ..ForegroundParams::default() },
            ..PreprocessConfig::default()
        };
        if let Some(q) = quality {
            config.jpeg_quality.insert("cam".into(), q);
        }
        let set = BackgroundSet::new().with("cam", BackgroundModel::from_image(background));
        Preprocessor::new(config, set).unwrap()
    }

    fn fraction(part: usize, whole: usize) -> f64 {
        part as f64 / whole.max(1) as f64
    }

    /// Figures of one camera setting: the robot's IoU with truth, the fraction of true
    /// shadow pixels called foreground, and the fraction of all pixels called foreground
    /// in a shadow-only frame (frames, and obstacle masks of the same images).
    #[derive(Debug)]
    struct Figures {
        robot_iou: f64,
        robot_iou_off_shadow: f64,
        shadow_fg: f64,
        shadow_only_fg: f64,
        obstacle_iou: f64,
        obstacle_shadow_fg: f64,
    }

    fn measure(source: (u32, u32), quality: Option<u8>, shadow: ShadowParams, seed: u64) -> Figures {
        let mut rng = XorShift(seed);
        let sc = scene(source.0, source.1, &robot_part);
        let bg = camera(&sc.background, quality, &mut rng);
        let frame = camera(&sc.frame, quality, &mut rng);
        let shadow_only = camera(&sc.shadow_only, quality, &mut rng);
        let pre = preprocessor(bg, quality, shadow);
        let (ww, wh) = pre.working_size("cam").unwrap();
        let robot = resize_mask(&sc.robot, ww, wh, MaskResize::Majority);
        // Working pixels wholly in the visible shadow.
        let shadow_truth = {
            let any_robot = resize_mask(&sc.robot, ww, wh, MaskResize::Any);
            let all_shadow = resize_mask(&sc.shadow, ww, wh, MaskResize::Majority);
            BitMask::from_fn(ww, wh, |x, y| all_shadow.get(x, y) && !any_robot.get(x, y))
        };
        let outside = |m: &BitMask| BitMask::from_fn(ww, wh, |x, y| m.get(x, y) && !shadow_truth.get(x, y));
        let m = pre.foreground_mask("cam", &frame).unwrap();
        let s = pre.foreground_mask("cam", &shadow_only).unwrap();
        // The same images as obstacle images (an "obstacle" of the robot's colours and its
        // shadow): conservative downscaling, so compared with any-coverage truth.
        let o = pre.obstacle_mask("cam", &frame).unwrap();
        let robot_any = resize_mask(&sc.robot, ww, wh, MaskResize::Any);
        Figures {
            robot_iou: m.iou(&robot),
            robot_iou_off_shadow: outside(&m).iou(&robot),
            shadow_fg: fraction(m.intersection_count(&shadow_truth), shadow_truth.count()),
            shadow_only_fg: fraction(s.count(), (ww * wh) as usize),
            obstacle_iou: o.iou(&robot_any),
            obstacle_shadow_fg: fraction(o.intersection_count(&shadow_truth), shadow_truth.count()),
        }
    }

    #[test]
    fn shadow_figures_probe() {
        for (source, quality) in [
            ((256, 192), None),
            ((256, 192), Some(85)),
            ((256, 192), Some(75)),
            ((128, 96), Some(85)),
            ((128, 96), Some(75)),
        ] {
            for (name, p) in [
                ("off", ShadowParams::off()),
                ("on, no rim", ShadowParams { keep_rim: false, ..ShadowParams::default() }),
                ("on", ShadowParams::default()),
            ] {
                let f = measure(source, quality, p, 7);
                println!("{source:?} q{quality:?} {name}: {f:.4?}");
            }
        }
    }
}

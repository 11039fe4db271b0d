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
//! # Known robot colours
//! A pixel within the link tolerance of a configured link colour is never a shadow (the
//! [`Preprocessor`](super::Preprocessor) passes its `links` for frames; recordings carry
//! them). On the simulator's flat scenes the dark bases (`[35, 35, 40]`, `[45, 45, 50]`)
//! are a darker version of the darkest palette tiles (`α` ≈ 0.4–0.5); by colour alone
//! parts of such a base are shadow candidates, which the texture evidence keeps (the
//! base is uniform where the tiles change), and with link colours the masks are the
//! threshold's.
//!
//! # Outline rule
//! Area averaging to the working resolution blends a link's boundary pixels with the
//! floor, and a blend of a grey link with a lighter floor of the same hue is itself a
//! darker version of the floor; a JPEG camera's 4:2:0 chroma also blurs the hue of a
//! coloured link's outline, and of the seam between two parts, towards grey. The test alone
//! peels those outlines off (at 256×192 → 128×96, 18 % of a 5-pixel-wide grey link). So a
//! shadow candidate stays foreground when it touches (8-neighbourhood) a pixel that
//! stays foreground and its colour lies within the chromaticity tolerance of the RGB
//! segment from that neighbour's colour to the background's (a blend of the two), or to
//! another such neighbour's (a blend of two parts). A true shadow pixel next to the robot
//! is not such a blend (it is a darker background, not a mix with the link's colour), so
//! the shadow stays background. The rule runs in `outline_passes` passes (default 2), each
//! growing the kept outline by a pixel; more passes recover more JPEG-blurred seams but let
//! more of a shadow that touches the robot through (on the tests' scene at JPEG quality
//! 75, worked at the source size: 0.4 %, 1.1 % and 2.4 % of the shadow for 1, 2 and 4
//! passes).
//!
//! # Texture evidence
//! Colour alone cannot tell a shadow from an object that is a darker version of the
//! surface behind it: a grey link over a white floor, a dark base over a dark tile, an
//! obstacle of the floor's hue. Texture can: a shadow scales the light, so it keeps the
//! background's texture (the checker's edges, the wood's grain) scaled by one factor,
//! while an opaque object covers it with its own, uniform or shaded, colour. Every
//! candidate's window (radius `texture_radius`; the candidates in it whose `α` is within
//! `surface_step_percent` of the centre's, one surface) is read by two models, the shadow
//! `I = sB` (one scale for the window) and the object `I = const`, by their squared
//! residuals: where the background's texture as a shadow would show it exceeds a quarter
//! of the threshold, the window reads *shadow* when the object model's residual is at
//! least four times the shadow model's (and itself above that floor), *object* when the
//! shadow model fits no better than a constant. Then a candidate is shadow when
//! - its *surface* is: candidates grouped 8-connected, either within the band of `α`
//!   around the frame's shadow brightness `ŝ` (the median `α` of the windows that read
//!   shadow; the band's half-width three interquartile ranges of those, between
//!   `shadow_band_percent` and twice that) with one shadow reading, or with `α`
//!   continuous within `surface_step_percent` between neighbours and two shadow readings;
//!   in both cases object readings fewer than a quarter of the shadow readings; or
//! - in one of `penumbra_passes` passes it touches a shadow pixel and is its blended edge
//!   (brighter than `ŝ` and touching the lit background), continues its brightness
//!   (within the band's half-width), or is surrounded by it (five of eight neighbours).
//!
//! A link beside its own shadow, the link shaded so that `α` is continuous, is one
//! surface: its object readings (where it crosses the texture, `I` stays and `B` steps)
//! keep the whole surface foreground.
//!
//! The safe side of every doubt is foreground: a shadow on a uniform surface (a plain
//! wall, the inside of a large tile) has no texture to read and stays foreground, which
//! can only refuse poses, never let the planner through an obstacle or lose a link. On
//! the tests' checker scene a neutral grey link of any level from 40 to 160 over the white
//! and light-blue floor is found whole (by colour alone, levels 90–160 lose up to 99 % of
//! it), and at most 2 % of the shadow stays foreground (3 % of a bluish-tinted one).
//!
//! # Failure mode
//! An object that is exactly a darker copy of the texture behind it (a translucent
//! tinted panel, or a link painted with the floor's pattern) is a shadow by colour and by
//! texture, and disappears from the mask. Where the scene has such things, turn the test
//! off (`"shadow": {"enabled": false}`), or on obstacle images only
//! ([`ShadowParams::obstacles`]). A shadow darker than `min_brightness` of the lit floor
//! stays foreground. `texture_radius = 0` gives the colour test alone (every darker
//! version of the floor is a shadow).

use serde::{Deserialize, Serialize};

use super::background::is_robot_colored;
use crate::image::RgbImage;

/// The robot's known colours (the configured link colours): a pixel within `tolerance`
/// (Euclidean RGB) of one is never a shadow.
#[derive(Debug, Clone, Copy)]
pub struct RobotColors<'a> {
    /// The links' colours.
    pub colors: &'a [[u8; 3]],
    /// Largest colour distance of a robot pixel to a link colour.
    pub tolerance: u16,
}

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
    /// Passes of the outline rule: a shadow candidate next to a pixel that stays foreground,
    /// with a colour between that pixel's and the background's (or another such
    /// neighbour's), stays foreground; each pass grows the outline by a pixel; default 2
    /// (0: no outline rule).
    pub outline_passes: u8,
    /// Radius in pixels of the window in which a shadow candidate's texture is read; default
    /// 2 (5×5). 0: no texture evidence, the colour test alone decides (see the module docs).
    pub texture_radius: u8,
    /// Largest difference of brightness distortion `α` (percent) between a window's centre
    /// and the candidates read with it (one surface); default 12.
    pub surface_step_percent: u16,
    /// Half-width of the band of `α` around the frame's shadow brightness that a shadow
    /// surface lies in, percent, at least (three times the readings' interquartile range,
    /// up to twice this); default 4.
    pub shadow_band_percent: u16,
    /// Passes that add a shadow's blended edge: candidates brighter than the shadow between
    /// a shadow pixel and the lit background; default 2.
    pub penumbra_passes: u8,
    /// The test on obstacle images too; default true. Off, an obstacle's cast shadow is
    /// obstacle: the conservative side for an obstacle that is a darker copy of the floor's
    /// texture (see the failure mode), which the test would erase from its mask, at the price of refusing
    /// every pose whose robot covers the obstacle's shadow in every view (a shadow that
    /// falls where the robot stands refuses them all).
    pub obstacles: bool,
}

impl Default for ShadowParams {
    fn default() -> Self {
        Self {
            enabled: true,
            min_brightness_percent: 40,
            max_brightness_percent: 100,
            chroma_threshold_percent: 100,
            chroma_brightness_percent: 5,
            outline_passes: 2,
            texture_radius: 2,
            surface_step_percent: 12,
            shadow_band_percent: 4,
            penumbra_passes: 2,
            obstacles: true,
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
        let tol = self.tolerance(threshold, ib as f64 / (bb as f64).sqrt());
        cd2 <= tol * tol
    }

    /// The chromaticity tolerance for a colour of brightness (RGB norm) `brightness`.
    fn tolerance(&self, threshold: u16, brightness: f64) -> f64 {
        f64::from(self.chroma_threshold_percent) / 100.0 * f64::from(threshold)
            + f64::from(self.chroma_brightness_percent) / 100.0 * brightness
    }
}

/// Working memory of [`suppress`], kept between frames.
#[derive(Debug, Clone, Default)]
pub(crate) struct ShadowScratch {
    /// Shadow candidates, in the mask's word layout.
    candidates: Vec<u64>,
    /// Candidates an outline pass keeps: (word index, bit).
    outline: Vec<(usize, u32)>,
    /// Per pixel (row-major): the candidate's brightness distortion `α`.
    alpha: Vec<f32>,
    /// Per pixel: the candidate's texture evidence.
    evidence: Vec<Evidence>,
    /// Per pixel: the candidate is shadow.
    shadow: Vec<bool>,
    /// Per pixel: visited by the labelling of surfaces.
    seen: Vec<bool>,
    /// Pixels of the surface being labelled, to visit.
    stack: Vec<usize>,
    /// Pixels of the surface being labelled, in visiting order.
    members: Vec<usize>,
    /// `α` of the windows that read shadow.
    readings: Vec<f32>,
    /// Pixels a penumbra pass adds.
    penumbra: Vec<usize>,
}

/// What a candidate's window says of the surface under it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
enum Evidence {
    /// The background is uniform in the window, or neither model fits clearly better.
    #[default]
    None,
    /// The frame follows the background's texture scaled by one factor: a shadow.
    Shadow,
    /// The frame is uniform where the background is textured: an object over it.
    Object,
}

/// Pixel `(x, y)` of a mask in words (rows of `wpr` words).
fn bit(words: &[u64], wpr: usize, x: usize, y: usize) -> bool {
    words[y * wpr + x / 64] >> (x % 64) & 1 == 1
}

/// The pixels, image geometry and candidates [`window_evidence`] reads.
struct Candidates<'a> {
    img: &'a [u8],
    bg: &'a [u8],
    words: &'a [u64],
    alpha: &'a [f32],
    w: usize,
    h: usize,
    wpr: usize,
}

/// Texture evidence of candidate `(x, y)` from the candidates of its surface (`α` within
/// `step` of its own) in the window of radius `r` around it: the shadow model `I = sB`
/// (one scale `s` for the window) against the object model `I = const`, by their squared
/// residuals. The background must be textured: the shadow's copy of the texture must
/// exceed a quarter of the threshold `t` (rms per pixel).
fn window_evidence(c: &Candidates<'_>, (x, y): (usize, usize), r: usize, step: f32, threshold: u16) -> Evidence {
    let (w, h) = (c.w, c.h);
    let (img, bg) = (c.img, c.bg);
    let centre = c.alpha[y * w + x];
    let (mut n, mut ii, mut ib, mut bb) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut si, mut sb) = ([0.0f64; 3], [0.0f64; 3]);
    for qy in y.saturating_sub(r)..(y + r + 1).min(h) {
        let row = c.words.get(qy * c.wpr..(qy + 1) * c.wpr).unwrap_or_default();
        for qx in x.saturating_sub(r)..(x + r + 1).min(w) {
            let candidate = row.get(qx / 64).is_some_and(|word| word >> (qx % 64) & 1 == 1);
            if !candidate || (c.alpha[qy * w + qx] - centre).abs() > step {
                continue;
            }
            let p = 3 * (qy * w + qx);
            let (Some(i), Some(b)) = (img.get(p..p + 3), bg.get(p..p + 3)) else {
                continue;
            };
            n += 1.0;
            for c in 0..3 {
                let (i, b) = (f64::from(i[c]), f64::from(b[c]));
                ii += i * i;
                ib += i * b;
                bb += b * b;
                si[c] += i;
                sb[c] += b;
            }
        }
    }
    // A window needs a few pixels on each side of a texture edge to say anything.
    if n < 6.0 || bb <= 0.0 {
        return Evidence::None;
    }
    let sq = |v: [f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let object = (ii - sq(si) / n).max(0.0);
    let shadow = (ii - ib * ib / bb).max(0.0);
    let s = ib / bb;
    // The background's texture as the shadow would show it, per pixel (squared).
    let texture = s * s * (bb - sq(sb) / n).max(0.0) / n;
    let floor = (f64::from(threshold) / 4.0).powi(2);
    if texture < floor {
        return Evidence::None;
    }
    if object >= 4.0 * shadow && object / n >= floor {
        Evidence::Shadow
    } else if shadow >= object {
        Evidence::Object
    } else {
        Evidence::None
    }
}

/// Whether two neighbouring pixels (the same pixel: whether it starts a surface) belong to
/// one surface.
type Joins<'a> = dyn Fn(usize, usize) -> bool + 'a;

/// Keeps as shadow candidates only what the frame's texture shows to be shadow (see the
/// [module docs](self)); every other candidate is foreground, and all of them are when no
/// window reads shadow.
fn keep_textured_shadows(
    img: &[u8],
    bg: &[u8],
    (w, h, wpr): (usize, usize, usize),
    threshold: u16,
    params: &ShadowParams,
    words: &[u64],
    scratch: &mut ShadowScratch,
) {
    let ShadowScratch { candidates, alpha, evidence, shadow, seen, stack, members, readings, penumbra, .. } = scratch;
    let r = usize::from(params.texture_radius);
    let step = f32::from(params.surface_step_percent) / 100.0;
    alpha.clear();
    alpha.resize(w * h, 0.0);
    evidence.clear();
    evidence.resize(w * h, Evidence::None);
    let set_bits = |word: u64, i: usize| {
        let (y, wi) = (i / wpr, i % wpr);
        std::iter::successors((word != 0).then_some(word), |&b| {
            let b = b & (b - 1);
            (b != 0).then_some(b)
        })
        .map(move |b| y * w + wi * 64 + b.trailing_zeros() as usize)
    };
    for (i, &word) in candidates.iter().enumerate() {
        for p in set_bits(word, i) {
            let (Some(px), Some(b)) = (img.get(3 * p..3 * p + 3), bg.get(3 * p..3 * p + 3)) else {
                continue;
            };
            let dot = |a: &[u8], c: &[u8]| -> f64 { (0..3).map(|k| f64::from(a[k]) * f64::from(c[k])).sum() };
            let bb = dot(b, b);
            alpha[p] = if bb > 0.0 { (dot(px, b) / bb) as f32 } else { 0.0 };
        }
    }
    let view = Candidates { img, bg, words: candidates, alpha, w, h, wpr };
    readings.clear();
    for (i, &word) in candidates.iter().enumerate() {
        for p in set_bits(word, i) {
            evidence[p] = window_evidence(&view, (p % w, p / w), r, step, threshold);
            if evidence[p] == Evidence::Shadow {
                readings.push(alpha[p]);
            }
        }
    }
    if readings.is_empty() {
        candidates.iter_mut().for_each(|c| *c = 0);
        return;
    }
    readings.sort_by(f32::total_cmp);
    let n = readings.len();
    let shadow_alpha = readings[n / 2];
    let band_min = f32::from(params.shadow_band_percent) / 100.0;
    let band = (3.0 * (readings[3 * n / 4] - readings[n / 4])).clamp(band_min, 2.0 * band_min);
    let is_set = |v: &[u64], p: usize| bit(v, wpr, p % w, p / w);
    let neighbours = move |p: usize| {
        let (x, y) = (p % w, p / w);
        (y.saturating_sub(1)..(y + 2).min(h))
            .flat_map(move |qy| (x.saturating_sub(1)..(x + 2).min(w)).map(move |qx| qy * w + qx))
    };
    shadow.clear();
    shadow.resize(w * h, false);
    // Surfaces within the band around the shadow's brightness with one shadow reading, and
    // surfaces of `α` continuous within `surface_step_percent` with two.
    let in_band = |p: usize| is_set(candidates, p) && (alpha[p] - shadow_alpha).abs() <= band;
    let surfaces: [(&Joins<'_>, usize); 2] = [
        (&|p, q| in_band(p) && in_band(q), 1),
        (&|p, q| is_set(candidates, p) && is_set(candidates, q) && (alpha[q] - alpha[p]).abs() <= step, 2),
    ];
    for (joins, min_readings) in surfaces {
        seen.clear();
        seen.resize(w * h, false);
        for start in 0..w * h {
            if seen[start] || !joins(start, start) {
                continue;
            }
            seen[start] = true;
            stack.clear();
            members.clear();
            stack.push(start);
            let (mut shadow_readings, mut object_readings) = (0usize, 0usize);
            while let Some(p) = stack.pop() {
                members.push(p);
                match evidence[p] {
                    Evidence::Shadow => shadow_readings += 1,
                    Evidence::Object => object_readings += 1,
                    Evidence::None => {}
                }
                for q in neighbours(p) {
                    if !seen[q] && joins(p, q) {
                        seen[q] = true;
                        stack.push(q);
                    }
                }
            }
            if shadow_readings >= min_readings && 4 * object_readings < shadow_readings {
                for &p in members.iter() {
                    shadow[p] = true;
                }
            }
        }
    }
    for _ in 0..params.penumbra_passes {
        penumbra.clear();
        for p in 0..w * h {
            if shadow[p] || !is_set(candidates, p) {
                continue;
            }
            let shadow_neighbours = neighbours(p).filter(|&q| shadow[q]).count();
            // A blend of the shadow and the lit floor, a noisy pixel inside the shadow, or
            // one whose brightness continues a shadow neighbour's.
            let edge = shadow_neighbours > 0 && alpha[p] > shadow_alpha && neighbours(p).any(|q| !is_set(words, q));
            let continues = neighbours(p).any(|q| shadow[q] && (alpha[q] - alpha[p]).abs() <= band);
            if edge || continues || shadow_neighbours >= 5 {
                penumbra.push(p);
            }
        }
        if penumbra.is_empty() {
            break;
        }
        for &p in penumbra.iter() {
            shadow[p] = true;
        }
    }
    for (row, words) in shadow.chunks_exact(w.max(1)).zip(candidates.chunks_exact_mut(wpr.max(1))) {
        for (x, &s) in row.iter().enumerate() {
            if !s {
                words[x / 64] &= !(1u64 << (x % 64));
            }
        }
    }
}

/// Clears the shadow pixels among the set bits of `words` (the mask of `image` against
/// `background`, rows of `ceil(w / 64)` words), for the foreground threshold `threshold`.
/// Sizes are checked by the caller.
pub(crate) fn suppress(
    image: &RgbImage,
    background: &RgbImage,
    threshold: u16,
    params: &ShadowParams,
    robot_colors: Option<&RobotColors<'_>>,
    words: &mut [u64],
    scratch: &mut ShadowScratch,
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
    let candidates = &mut scratch.candidates;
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
            let known = robot_colors.is_some_and(|r| is_robot_colored(px, r.colors, r.tolerance));
            if !known && params.is_shadow([px[0], px[1], px[2]], [b[0], b[1], b[2]], threshold) {
                *cand |= 1 << bit;
                any = true;
            }
        }
    }
    if !any {
        return;
    }
    if params.texture_radius > 0 {
        keep_textured_shadows(img, bg, (w, h, wpr), threshold, params, words, scratch);
    }
    let ShadowScratch { candidates, outline, .. } = scratch;
    let rgb = |raw: &[u8], x: usize, y: usize| -> Option<[f64; 3]> {
        let p = 3 * (y * w + x);
        raw.get(p..p + 3).map(|v| [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])])
    };
    for _ in 0..params.outline_passes {
        // A candidate touching a pixel that stays foreground, and whose colour is a blend of
        // that pixel's and the background's (or of two such pixels'), is the outline of
        // that pixel's object: it stays.
        let hard = |x: usize, y: usize| -> bool {
            let (i, bit) = (y * wpr + x / 64, x % 64);
            (words[i] & !candidates[i]) >> bit & 1 == 1
        };
        outline.clear();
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
                let tol = params.tolerance(threshold, (px[0] * px[0] + px[1] * px[1] + px[2] * px[2]).sqrt());
                let mut hard_colors = [[0.0f64; 3]; 8];
                let mut n = 0;
                for ny in y.saturating_sub(1)..(y + 2).min(h) {
                    for nx in x.saturating_sub(1)..(x + 2).min(w) {
                        if (nx, ny) != (x, y) && hard(nx, ny) {
                            if let Some(c) = rgb(img, nx, ny) {
                                hard_colors[n] = c;
                                n += 1;
                            }
                        }
                    }
                }
                let hard_colors = &hard_colors[..n];
                // A blend of a foreground neighbour with the background, or of two
                // foreground neighbours (where two parts of the robot meet).
                let blend = hard_colors.iter().enumerate().any(|(k, &a)| {
                    segment_distance(px, b, a) <= tol
                        || hard_colors[k + 1..].iter().any(|&c| segment_distance(px, a, c) <= tol)
                });
                if blend {
                    outline.push((i, bit));
                }
            }
        }
        if outline.is_empty() {
            break;
        }
        for &(i, bit) in outline.iter() {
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
        ijg_luminance_steps, resize_mask, BackgroundModel, BackgroundSet, ForegroundParams, LinkColor, MaskResize,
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

    /// `rgb` scaled by `s` per channel (rounded, clamped).
    fn scaled(rgb: [u8; 3], s: [f64; 3]) -> [u8; 3] {
        std::array::from_fn(|c| (f64::from(rgb[c]) * s[c]).round().clamp(0.0, 255.0) as u8)
    }

    /// The test's shadow: [`SHADE`] of the lit colour, same chromaticity.
    fn shade(rgb: [u8; 3]) -> [u8; 3] {
        scaled(rgb, [SHADE; 3])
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

    fn scene(w: u32, h: u32, robot: &dyn Fn(f64, f64) -> Option<[u8; 3]>, shade: &dyn Fn([u8; 3]) -> [u8; 3]) -> Scene {
        let s = 256.0 / f64::from(w);
        let at = |x: u32, y: u32| ((f64::from(x) + 0.5) * s, (f64::from(y) + 0.5) * s);
        let mut background = RgbImage::new(w, h);
        let mut frame = RgbImage::new(w, h);
        let mut shadow_only = RgbImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let (fx, fy) = at(x, y);
                let lit = floor(fx, fy);
                let floor_here = if in_shadow(fx, fy) { shade(lit) } else { lit };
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

    /// A preprocessor for camera `cam` with `background`, at JPEG `quality`, with link
    /// colours `links` (none: no link colours known).
    fn preprocessor(
        background: RgbImage,
        quality: Option<u8>,
        shadow: ShadowParams,
        links: &[[u8; 3]],
    ) -> Preprocessor {
        let links = links.iter().enumerate().map(|(i, &rgb)| LinkColor { name: format!("link{i}"), rgb }).collect();
        let mut config = PreprocessConfig {
            foreground: ForegroundParams { shadow, ..ForegroundParams::default() },
            links,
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

    /// What one camera setting gives, at the working resolution: the robot's IoU with the
    /// majority-coverage truth (whole mask, and outside the true shadow), the fraction of
    /// true shadow pixels called foreground, the fraction of all pixels called foreground
    /// in the shadow-only frame; the same frame as an obstacle image (the robot's colours
    /// standing in for an obstacle with its shadow): IoU with the any-coverage truth (the
    /// obstacle path downscales conservatively) and shadow fraction.
    #[derive(Debug, Clone, Copy)]
    struct Figures {
        robot_iou: f64,
        robot_iou_off_shadow: f64,
        shadow_fg: f64,
        shadow_only_fg: f64,
        obstacle_iou: f64,
        obstacle_shadow_fg: f64,
    }

    /// A camera setting: source size and JPEG quality (`None`: lossless).
    type Setting = ((u32, u32), Option<u8>);

    /// Worked at 128×96 from 256×192 (area-averaged by 2) and at 128×96 itself, lossless
    /// and at JPEG qualities 85 and 75.
    const SETTINGS: [Setting; 6] = [
        ((256, 192), None),
        ((256, 192), Some(85)),
        ((256, 192), Some(75)),
        ((128, 96), None),
        ((128, 96), Some(85)),
        ((128, 96), Some(75)),
    ];

    fn measure(
        (source, quality): Setting,
        shade: &dyn Fn([u8; 3]) -> [u8; 3],
        shadow: ShadowParams,
        seed: u64,
    ) -> Figures {
        let mut rng = XorShift(seed);
        let sc = scene(source.0, source.1, &robot_part, shade);
        let bg = camera(&sc.background, quality, &mut rng);
        let frame = camera(&sc.frame, quality, &mut rng);
        let shadow_only = camera(&sc.shadow_only, quality, &mut rng);
        let pre = preprocessor(bg, quality, shadow, &[]);
        let (ww, wh) = pre.working_size("cam").unwrap();
        let robot = resize_mask(&sc.robot, ww, wh, MaskResize::Majority);
        let robot_any = resize_mask(&sc.robot, ww, wh, MaskResize::Any);
        // Working pixels mostly in the visible shadow and clear of the robot.
        let shadow_truth = {
            let mostly_shadow = resize_mask(&sc.shadow, ww, wh, MaskResize::Majority);
            BitMask::from_fn(ww, wh, |x, y| mostly_shadow.get(x, y) && !robot_any.get(x, y))
        };
        let outside = |m: &BitMask| BitMask::from_fn(ww, wh, |x, y| m.get(x, y) && !shadow_truth.get(x, y));
        let m = pre.foreground_mask("cam", &frame).unwrap();
        let s = pre.foreground_mask("cam", &shadow_only).unwrap();
        let o = pre.obstacle_mask("cam", &frame).unwrap();
        Figures {
            robot_iou: m.iou(&robot),
            robot_iou_off_shadow: outside(&m).iou(&robot),
            shadow_fg: fraction(m.intersection_count(&shadow_truth), shadow_truth.count()),
            shadow_only_fg: fraction(s.count(), (ww * wh) as usize),
            obstacle_iou: o.iou(&robot_any),
            obstacle_shadow_fg: fraction(o.intersection_count(&shadow_truth), shadow_truth.count()),
        }
    }

    /// The worst of each figure over seeds 1–4 (lowest IoU, highest fraction; for `off`, the
    /// lowest shadow fractions too, which its assertions bound from below).
    fn worst(setting: Setting, shade: &dyn Fn([u8; 3]) -> [u8; 3], shadow: ShadowParams) -> Figures {
        let all: Vec<Figures> = (1..=4).map(|seed| measure(setting, shade, shadow, seed)).collect();
        let min = |f: fn(&Figures) -> f64| all.iter().map(f).fold(f64::INFINITY, f64::min);
        let max = |f: fn(&Figures) -> f64| all.iter().map(f).fold(0.0, f64::max);
        let on = shadow.enabled;
        Figures {
            robot_iou: min(|f| f.robot_iou),
            robot_iou_off_shadow: min(|f| f.robot_iou_off_shadow),
            shadow_fg: if on { max(|f| f.shadow_fg) } else { min(|f| f.shadow_fg) },
            shadow_only_fg: if on { max(|f| f.shadow_only_fg) } else { min(|f| f.shadow_only_fg) },
            obstacle_iou: min(|f| f.obstacle_iou),
            obstacle_shadow_fg: if on { max(|f| f.obstacle_shadow_fg) } else { min(|f| f.obstacle_shadow_fg) },
        }
    }

    fn report(label: &str, (source, quality): Setting, f: &Figures) {
        let q = quality.map_or("lossless".to_owned(), |q| format!("JPEG q{q}"));
        println!(
            "{label:>9} {}x{} {q:>8}: robot IoU {:.3} (off shadow {:.3}), shadow fg {:5.1} %, shadow-only fg \
             {:4.2} %; obstacle IoU {:.3}, shadow {:5.1} %",
            source.0,
            source.1,
            f.robot_iou,
            f.robot_iou_off_shadow,
            100.0 * f.shadow_fg,
            100.0 * f.shadow_only_fg,
            f.obstacle_iou,
            100.0 * f.obstacle_shadow_fg
        );
    }

    #[test]
    fn shadow_is_background_and_the_robot_stays() {
        for setting in SETTINGS {
            let off = worst(setting, &shade, ShadowParams::off());
            let on = worst(setting, &shade, ShadowParams::default());
            let frames_only = worst(setting, &shade, ShadowParams { obstacles: false, ..ShadowParams::default() });
            report("off", setting, &off);
            report("default", setting, &on);
            // Off on obstacle images, an obstacle's shadow is obstacle; frames are tested
            // the same either way.
            assert!(frames_only.obstacle_shadow_fg >= 0.5, "{setting:?} {frames_only:?}");
            assert_eq!((frames_only.robot_iou, frames_only.shadow_fg), (on.robot_iou, on.shadow_fg));
            // Without the test the shadow is foreground (so this test can fail), and the
            // robot itself is found.
            assert!(off.shadow_fg >= 0.5 && off.obstacle_shadow_fg >= 0.5, "{setting:?} {off:?}");
            assert!(off.shadow_only_fg > 0.05, "{setting:?} {off:?}");
            assert!(off.robot_iou_off_shadow >= 0.9, "{setting:?} {off:?}");
            // With it (the default) the shadow is background, the robot is kept, and a
            // shadow-only change of the scene adds no foreground.
            // (Pieces of shadow that carry no texture stay foreground: the safe side.)
            let bound = 0.02;
            assert!(on.shadow_fg <= bound && on.obstacle_shadow_fg <= bound, "{setting:?} {on:?}");
            assert!(on.robot_iou >= 0.9 && on.obstacle_iou >= 0.9, "{setting:?} {on:?}");
            assert!(on.shadow_only_fg <= 0.005, "{setting:?} {on:?}");
            // Removing the shadow does not cost robot pixels outside it.
            assert!(on.robot_iou_off_shadow >= off.robot_iou_off_shadow - 0.02, "{setting:?} {on:?} {off:?}");
        }
    }

    #[test]
    fn the_outline_rule_keeps_blended_outlines() {
        // By colour alone (no texture evidence) and without the outline rule the grey link's
        // blended outline (a darker version of the floor) and JPEG-blended outlines of the
        // coloured parts are shadow candidates and are peeled off; with the rule they stay,
        // and the shadow stays background. The default (texture evidence and the rule)
        // keeps the link whole.
        let colour_only = ShadowParams { texture_radius: 0, ..ShadowParams::default() };
        let no_rim = ShadowParams { outline_passes: 0, ..colour_only };
        for setting in SETTINGS {
            let (bare, rim) = (worst(setting, &shade, no_rim), worst(setting, &shade, colour_only));
            report("no outline", setting, &bare);
            report("outline", setting, &rim);
            let grey_bare = part_recall(setting, no_rim, LINK_GREY);
            let grey_rim = part_recall(setting, colour_only, LINK_GREY);
            let grey_default = part_recall(setting, ShadowParams::default(), LINK_GREY);
            println!(
                "   grey link recall: {grey_bare:.3} without the outline rule, {grey_rim:.3} with it, \
                 {grey_default:.3} at the defaults"
            );
            assert!(grey_rim >= 0.99 && grey_rim >= grey_bare, "{setting:?}: {grey_rim} {grey_bare}");
            assert!(grey_default >= 0.99, "{setting:?}: {grey_default}");
            assert!(rim.shadow_fg <= 0.02, "{setting:?} {rim:?}");
        }
        // Area averaging by 2 blends the grey link's outline: the rule is what keeps it.
        let blended = part_recall(((256, 192), None), no_rim, LINK_GREY);
        assert!(blended < 0.9, "{blended}");
    }

    #[test]
    fn tinted_shadow_is_background() {
        // Shadows lit by bluish ambient light: 55 % of the lit colour, blue 8 % stronger
        // than red; the brightness-proportional tolerance absorbs the hue shift (the
        // outline band where the shadow meets the robot is a little wider: up to 3 %).
        let bluish = |rgb: [u8; 3]| scaled(rgb, [0.53, 0.55, 0.57]);
        for setting in SETTINGS {
            let on = worst(setting, &bluish, ShadowParams::default());
            report("bluish", setting, &on);
            assert!(on.shadow_fg <= 0.03 && on.shadow_only_fg <= 0.005, "{setting:?} {on:?}");
            assert!(on.robot_iou >= 0.9, "{setting:?} {on:?}");
        }
    }

    /// The fraction of the majority-coverage truth of the robot part drawn in `color` found
    /// in the mask, worst over seeds 1–2.
    fn part_recall(setting: Setting, shadow: ShadowParams, color: [u8; 3]) -> f64 {
        recall_of(setting, shadow, &[], &robot_part, &|c| c == color)
    }

    /// The fraction of the majority-coverage truth of the robot pixels whose colour passes
    /// `which`, with the robot `robot` and link colours `links`, found in the mask, worst
    /// over seeds 1–2.
    fn recall_of(
        (source, quality): Setting,
        shadow: ShadowParams,
        links: &[[u8; 3]],
        robot: &dyn Fn(f64, f64) -> Option<[u8; 3]>,
        which: &dyn Fn([u8; 3]) -> bool,
    ) -> f64 {
        (1..=2)
            .map(|seed| {
                let mut rng = XorShift(seed);
                let sc = scene(source.0, source.1, robot, &shade);
                let pre = preprocessor(camera(&sc.background, quality, &mut rng), quality, shadow, links);
                let m = pre.foreground_mask("cam", &camera(&sc.frame, quality, &mut rng)).unwrap();
                let (ww, wh) = (m.width(), m.height());
                let s = 256.0 / f64::from(source.0);
                let part = BitMask::from_fn(source.0, source.1, |x, y| {
                    robot((f64::from(x) + 0.5) * s, (f64::from(y) + 0.5) * s).is_some_and(which)
                });
                let truth = resize_mask(&part, ww, wh, MaskResize::Majority);
                fraction(m.intersection_count(&truth), truth.count())
            })
            .fold(1.0, f64::min)
    }

    #[test]
    fn grey_links_failure_mode_measured() {
        // The grey link drawn as exactly `k` times the floor behind it (a darker version of
        // the floor: by colour, a shadow), and as a neutral grey of level `g`; the orange and
        // blue parts as before. Recall of the grey link, 256×192 lossless and at q85.
        let exact = |k: f64| {
            move |x: f64, y: f64| match robot_part(x, y) {
                Some(LINK_GREY) => Some(scaled(floor(x, y), [k; 3])),
                other => other,
            }
        };
        let neutral = |g: u8| {
            move |x: f64, y: f64| match robot_part(x, y) {
                Some(LINK_GREY) => Some([g, g, g]),
                other => other,
            }
        };
        let grey = |c: [u8; 3]| c != COVER_ORANGE && c != LINK_BLUE;
        for setting in [((256, 192), None), ((256, 192), Some(85))] {
            let mut line = String::new();
            for k in [0.2, 0.3, 0.35, 0.45, 0.55, 0.7, 0.85] {
                let r = recall_of(setting, ShadowParams::default(), &[], &exact(k), &grey);
                line += &format!(" k {k}: {r:.2}");
                if k <= 0.3 {
                    assert!(r >= 0.9, "{setting:?} k {k}: {r}");
                }
                let off = recall_of(setting, ShadowParams::off(), &[], &exact(k), &grey);
                if (0.45..=0.7).contains(&k) {
                    // The documented failure: an exact darker copy of the floor's texture
                    // within [min_brightness, 1) is a shadow by colour and by texture, and
                    // is background but for its outline.
                    assert!(r < 0.5, "{setting:?} k {k}: {r}");
                }
                line += &format!(" (off {off:.2})");
                if k <= 0.7 {
                    // Without the test the link is found (at 0.85 the floor's contrast is
                    // near the threshold and blended outline pixels fall below it).
                    assert!(off >= 0.9, "{setting:?} k {k} off: {off}");
                }
            }
            println!("{setting:?} grey link = k x floor, recall:{line}");
            let mut line = String::new();
            for g in [40u8, 70, 90, 110, 130, 160] {
                let r = recall_of(setting, ShadowParams::default(), &[], &neutral(g), &grey);
                // With the link colours configured, the link's own colour is never shadow.
                let known = [COVER_ORANGE, LINK_BLUE, [g, g, g]];
                let with_links = recall_of(setting, ShadowParams::default(), &known, &neutral(g), &grey);
                let colour_only = ShadowParams { texture_radius: 0, ..ShadowParams::default() };
                let by_colour = recall_of(setting, colour_only, &[], &neutral(g), &grey);
                line += &format!(" {g}: {r:.2} (links known {with_links:.2}, by colour alone {by_colour:.2})");
                // A uniform grey does not follow the checker's texture as a shadow does: the
                // texture evidence keeps it at every level, link colours known or not.
                assert!(r >= 0.9, "{setting:?} grey {g}: {r}");
                assert!(with_links >= 0.9, "{setting:?} grey {g}, links known: {with_links}");
                if (110..=130).contains(&g) {
                    // By colour alone a mid grey over the white tiles is a shadow: the
                    // texture evidence is what finds it.
                    assert!(by_colour < 0.9, "{setting:?} grey {g} by colour: {by_colour}");
                }
            }
            println!("{setting:?} neutral grey link over the white/light-blue floor, recall:{line}");
        }
    }

    #[test]
    fn flat_scenarios_without_shadows_are_unchanged() {
        // The simulator's flat look: tiles of muted palette colours (grey levels 75–185,
        // each channel within ±18 of it) behind links of its scenarios' colours, sensor
        // noise of σ 3, no shadows. Saturated colours and markers are found as before; the
        // dark base colours (35–45 grey) are a darker version of the darkest tiles, found
        // as before by their texture (none) and when the link colours are configured.
        let saturated: [[u8; 3]; 8] = [
            [220, 50, 50],
            [40, 90, 220],
            [40, 190, 70],
            [200, 60, 200],
            [230, 120, 30],
            [30, 150, 200],
            [60, 200, 90],
            [240, 200, 20],
        ];
        let dark: [[u8; 3]; 2] = [[35, 35, 40], [45, 45, 50]];
        let colors: Vec<[u8; 3]> = saturated.iter().chain(&dark).copied().collect();
        let (w, h, tile) = (200u32, 160u32, 10u32);
        let mut rng = XorShift(3);
        let mut tiles = Vec::new();
        let l1 = |a: [u8; 3], b: [u8; 3]| (0..3).map(|c| u32::from(a[c].abs_diff(b[c]))).sum::<u32>();
        for t in 0..(w / tile) * (h / tile) {
            let g = 75 + (t * 37 % 111) as i32;
            // As the simulator does: palette colours at L1 distance ≥ 90 from every robot colour.
            let c = loop {
                let c: [u8; 3] = std::array::from_fn(|_| (g + (rng.next_u64() % 37) as i32 - 18).clamp(0, 255) as u8);
                if colors.iter().all(|&r| l1(r, c) >= 90) {
                    break c;
                }
            };
            tiles.push(c);
        }
        let bg = RgbImage::from_raw(
            w,
            h,
            (0..w * h).flat_map(|i| tiles[((i / w / tile) * (w / tile) + (i % w) / tile) as usize]).collect(),
        )
        .unwrap();
        // Each colour as a bar 8 px wide crossing every tile row, on its own column band.
        let part = |x: u32, _y: u32| -> Option<usize> {
            let band = x / 20;
            ((4..12).contains(&(x % 20)) && (band as usize) < colors.len()).then_some(band as usize)
        };
        let mut frame = bg.clone();
        for y in 0..h {
            for x in 0..w {
                if let Some(k) = part(x, y) {
                    frame.put(x, y, colors[k]);
                }
            }
        }
        let mut noisy_bg = bg.clone();
        add_noise(&mut noisy_bg, 3.0, &mut rng);
        add_noise(&mut frame, 3.0, &mut rng);
        let mask = |shadow: ShadowParams, links: &[[u8; 3]]| {
            preprocessor(noisy_bg.clone(), None, shadow, links).foreground_mask("cam", &frame).unwrap()
        };
        let off = mask(ShadowParams::off(), &[]);
        let on = mask(ShadowParams::default(), &[]);
        let on_links = mask(ShadowParams::default(), &colors);
        let (ww, wh) = (off.width(), off.height());
        let s = f64::from(w) / f64::from(ww);
        let truth = |k: usize| {
            let src = BitMask::from_fn(w, h, |x, y| part(x, y) == Some(k));
            resize_mask(&src, ww, wh, MaskResize::Majority)
        };
        assert!(s >= 1.0);
        for (k, &c) in colors.iter().enumerate() {
            let t = truth(k);
            let r = |m: &BitMask| fraction(m.intersection_count(&t), t.count());
            println!("{c:?}: recall off {:.3}, on {:.3}, on with link colours {:.3}", r(&off), r(&on), r(&on_links));
            assert!(r(&off) >= 0.99, "{c:?}");
            assert!(r(&on_links) >= r(&off), "{c:?}");
            if k < saturated.len() {
                assert!(r(&on) >= r(&off), "{c:?}");
            }
        }
        // With the link colours known, and without them (the bars are uniform where the
        // tiles change: no shadow by texture), the masks are the threshold's; by colour
        // alone the dark bars lose pixels over the darkest tiles.
        assert_eq!(on_links, off);
        assert_eq!(on, off);
        let by_colour = mask(ShadowParams { texture_radius: 0, ..ShadowParams::default() }, &[]);
        assert!(by_colour.count() < off.count(), "{} {}", by_colour.count(), off.count());
    }

    #[test]
    fn shadow_test_by_hand() {
        let p = ShadowParams::default();
        let white = [200, 200, 200];
        // α 0.55, no chromaticity change: shadow.
        assert!(p.is_shadow([110, 110, 110], white, 20));
        // α 0.3: too dark for a shadow (a dark link); α 0.41: a shadow.
        assert!(!p.is_shadow([60, 60, 60], white, 20));
        assert!(p.is_shadow([82, 82, 82], white, 20));
        // Orange over white: α 0.7 but CD 116.
        assert!(!p.is_shadow([230, 120, 70], white, 20));
        // CD by hand: [100, 120, 110] over white has α 0.55 and CD sqrt(200) = 14.1; the
        // tolerance is 20 + 5 % of |αB| = 20 + 0.05 · 190.5 = 29.5 at threshold 20, and 5 +
        // 9.5 = 14.5 at threshold 5, 3 + 9.5 = 12.5 at threshold 3.
        assert!(p.is_shadow([100, 120, 110], white, 20));
        assert!(p.is_shadow([100, 120, 110], white, 5));
        assert!(!p.is_shadow([100, 120, 110], white, 3));
        // Brighter is a highlight: foreground unless max_brightness allows it.
        assert!(!p.is_shadow([240, 240, 240], white, 20));
        let highlights = ShadowParams { max_brightness_percent: 130, ..p };
        assert!(highlights.is_shadow([240, 240, 240], white, 20));
        // Nothing is a shadow of black.
        assert!(!p.is_shadow([0, 0, 0], [0, 0, 0], 20));
        assert!(!ShadowParams::off().enabled);
    }

    #[test]
    fn shadow_config_defaults_and_old_files() {
        // A foreground section written before the shadow test loads with it off (as its
        // roadmap was built); the default has it on and writes it; a config can turn it off
        // or change one field; typos are rejected.
        let old: ForegroundParams = serde_json::from_str(
            r#"{"threshold":20,"min_component":5,"max_hole":5,"distance":"max_channel","connectivity":"eight"}"#,
        )
        .unwrap();
        assert_eq!(old, ForegroundParams { shadow: ShadowParams::off(), ..ForegroundParams::default() });
        assert!(ForegroundParams::default().shadow.enabled);
        let off: ForegroundParams = serde_json::from_str(r#"{"shadow":{"enabled":false}}"#).unwrap();
        assert_eq!(off.shadow, ShadowParams::off());
        let on: ForegroundParams = serde_json::from_str(r#"{"shadow":{}}"#).unwrap();
        assert_eq!(on, ForegroundParams::default());
        let p: ShadowParams = serde_json::from_str(r#"{"min_brightness_percent":50}"#).unwrap();
        assert_eq!(p, ShadowParams { min_brightness_percent: 50, ..ShadowParams::default() });
        assert!(serde_json::from_str::<ShadowParams>(r#"{"enable":false}"#).is_err());
        let json = serde_json::to_string(&ForegroundParams::default()).unwrap();
        assert!(json.contains(r#""shadow":{"enabled":true,"min_brightness_percent":40,"#), "{json}");
        assert_eq!(serde_json::from_str::<ForegroundParams>(&json).unwrap(), ForegroundParams::default());
    }
}

//! Foreground masks by colour distance to the background, with a small clean-up, and the
//! foreground RGB image (background pixels zero).
//!
//! One entry point, [`foreground_mask`]: the [`ForegroundOptions`] carry the
//! [`ForegroundParams`] (decision and clean-up, as configured) and, for pixels whose
//! background is unknown, a [`ColorOverride`]; a [`ForegroundScratch`] is the working
//! memory kept between calls.
//!
//! # Decision
//! A pixel is foreground when the distance between its colour and the background's is
//! **strictly greater** than `threshold`; the distance is either the largest absolute
//! channel difference ([`ColorDistance::MaxChannel`], the default) or the Euclidean norm
//! of the channel differences ([`ColorDistance::Euclidean`]). The default threshold 20
//! (max-channel) rejects Gaussian sensor noise of σ = 3 per channel even against a
//! single noisy background image (the difference then has σ ≈ 4.2, so 20 is 4.7σ: about
//! one false pixel per 10 frames of 100×100, which the clean-up then removes).
//!
//! A pixel over the threshold whose colour is a darker version of the background's (a
//! shadow) is background again, before the clean-up: [`ShadowParams`] (on by default).
//!
//! # Clean-up
//! Two passes of connected-component analysis on the bit-packed mask — runs of equal bits
//! per row, joined across consecutive rows by union-find, so the cost is linear in words
//! plus runs (a few hundred at 100×100), not in pixels:
//! 1. foreground components (with [`Connectivity`], 8-connected by default) of fewer
//!    than `min_component` pixels are removed — isolated noise pixels and specks;
//! 2. holes — background components that do not touch the image border — of at most
//!    `max_hole` pixels are filled. Holes use the *dual* connectivity (4 when the
//!    foreground is 8-connected, 8 when it is 4-connected), so that a diagonal gap in an
//!    8-connected outline does not leak and each pixel set has a consistent topology.
//!
//! Connected-component filtering was chosen over a 3×3 morphological open/close because
//! it removes noise and pinholes without moving any boundary: thin robot parts (1–2 px
//! wide at 100×100) and corners survive unchanged, which matters for the mask-overlap
//! collision test. Small components are removed first, so a noise speck inside a pinhole
//! goes away and the whole pinhole is then filled. Set `min_component <= 1` and
//! `max_hole = 0` to disable.
//!
//! # Foreground image
//! [`foreground_image`] copies the input on the mask and writes zero elsewhere. The paper
//! needs "a pixel is non-zero iff it belongs to the robot", so a robot pixel that is
//! exactly black `[0, 0, 0]` is written as `[1, 1, 1]`; every other robot pixel is copied
//! unchanged.

use serde::{Deserialize, Serialize};

use super::background::is_robot_colored;
use super::shadow::{self, RobotColors, ShadowParams, ShadowScratch};
use super::PreprocessError;
use crate::image::RgbImage;
use crate::mask::BitMask;
use crate::union_find::UnionFind;

/// Colour distance used to compare a pixel with the background.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColorDistance {
    /// `max(|Δr|, |Δg|, |Δb|)`; the default.
    #[default]
    MaxChannel,
    /// `sqrt(Δr² + Δg² + Δb²)` (compared squared, in integers).
    Euclidean,
}

/// Pixel connectivity of the foreground.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Connectivity {
    /// Edge neighbours only.
    Four,
    /// Edge and corner neighbours; the default.
    #[default]
    Eight,
}

impl Connectivity {
    /// The complementary connectivity (used for background and holes).
    #[must_use]
    pub fn dual(self) -> Self {
        match self {
            Self::Four => Self::Eight,
            Self::Eight => Self::Four,
        }
    }
}

/// Parameters of the foreground decision and its clean-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ForegroundParams {
    /// Colour distance; default [`ColorDistance::MaxChannel`].
    pub distance: ColorDistance,
    /// A pixel is foreground when its distance to the background exceeds this; default 20.
    pub threshold: u16,
    /// Foreground components with fewer pixels are removed; default 5 (0 or 1: keep all).
    pub min_component: u32,
    /// Holes (background components not touching the border) with at most this many
    /// pixels are filled; default 5 (0: fill none).
    pub max_hole: u32,
    /// Connectivity of the foreground (holes use the dual); default 8.
    pub connectivity: Connectivity,
    /// Shadows of the background's colour are background ([`ShadowParams`]): on in
    /// [`ForegroundParams::default`], so everything built now has it (and records it);
    /// `{"enabled": false}` turns it off. Absent from a stored configuration, it is off: the
    /// file was written before the shadow test, and its roadmap's queries are then
    /// preprocessed as its frames were.
    #[serde(default = "ShadowParams::off")]
    pub shadow: ShadowParams,
}

impl Default for ForegroundParams {
    fn default() -> Self {
        Self {
            distance: ColorDistance::MaxChannel,
            threshold: 20,
            min_component: 5,
            max_hole: 5,
            connectivity: Connectivity::Eight,
            shadow: ShadowParams::default(),
        }
    }
}

/// Reusable working memory for [`foreground_mask`] (a byte per channel sample and the run
/// tables of the clean-up); keep one per thread to avoid allocating per frame (the
/// [`Preprocessor`](super::Preprocessor) does).
#[derive(Debug, Clone, Default)]
pub struct ForegroundScratch {
    exceed: Vec<u8>,
    shadow: ShadowScratch,
    runs: Runs,
}

/// Pixels whose background was never seen: decided by colour (robot iff within
/// `tolerance` of a link colour) instead of by difference to the background.
#[derive(Debug, Clone, Copy)]
pub struct ColorOverride<'a> {
    /// The pixels decided by colour; ignored unless it has the image's size.
    pub pixels: &'a BitMask,
    /// The links' colours.
    pub colors: &'a [[u8; 3]],
    /// Largest colour distance of a robot pixel to a link colour.
    pub tolerance: u16,
}

/// What [`foreground_mask`] computes: the decision and clean-up parameters and, for the
/// pixels whose background is unknown, a decision by colour. The default is
/// [`ForegroundParams::default`] without override.
#[derive(Debug, Clone, Copy, Default)]
pub struct ForegroundOptions<'a> {
    /// Colour distance, threshold and clean-up sizes and connectivity.
    pub params: ForegroundParams,
    /// Pixels decided by link colour, before the clean-up; `None`: every pixel by
    /// difference to the background.
    pub color_override: Option<ColorOverride<'a>>,
    /// The robot's colours, which are never shadow ([`ShadowParams`]); `None`: none known.
    pub robot_colors: Option<RobotColors<'a>>,
}

impl From<ForegroundParams> for ForegroundOptions<'_> {
    fn from(params: ForegroundParams) -> Self {
        Self { params, color_override: None, robot_colors: None }
    }
}

/// The foreground mask of `image` against `background` (same size), with the
/// `options`' colour override applied, cleaned up; `scratch` is working memory reused
/// from call to call.
pub fn foreground_mask(
    image: &RgbImage,
    background: &RgbImage,
    options: &ForegroundOptions<'_>,
    scratch: &mut ForegroundScratch,
) -> Result<BitMask, PreprocessError> {
    let (params, color_override) = (&options.params, options.color_override.as_ref());
    let (w, h) = (image.width(), image.height());
    if background.width() != w || background.height() != h {
        return Err(size_error(background.width(), background.height(), w, h));
    }
    let mut mask = BitMask::new(w, h);
    let wpr = w.div_ceil(64) as usize;
    if mask.words().len() != wpr * h as usize {
        return Err(PreprocessError::InvalidConfig(format!(
            "foreground mask of a {w}x{h} image: {} words, expected {}",
            mask.words().len(),
            wpr * h as usize
        )));
    }
    let words = mask.words_mut();
    threshold(image, background, params, &mut scratch.exceed, words);
    let robot_colors = options.robot_colors.as_ref();
    shadow::suppress(image, background, params.threshold, &params.shadow, robot_colors, words, &mut scratch.shadow);
    if let Some(ov) = color_override {
        if ov.pixels.width() == w && ov.pixels.height() == h {
            let raw = image.as_raw();
            for y in 0..h as usize {
                for (wi, &word) in ov.pixels.row(y as u32).iter().enumerate() {
                    let mut bits = word;
                    while bits != 0 {
                        let bit = bits.trailing_zeros();
                        bits &= bits - 1;
                        let x = wi * 64 + bit as usize;
                        let i = 3 * (y * w as usize + x);
                        let robot = is_robot_colored(&raw[i..i + 3], ov.colors, ov.tolerance);
                        let word = &mut words[y * wpr + wi];
                        if robot {
                            *word |= 1 << bit;
                        } else {
                            *word &= !(1 << bit);
                        }
                    }
                }
            }
        }
    }
    let (w, h) = (w as usize, h as usize);
    if params.min_component > 1 {
        // Remove foreground components of fewer than `min_component` pixels.
        let specks = Prune {
            pixels: PixelClass::Set,
            connectivity: params.connectivity,
            keep_at: params.min_component as usize,
            keep_border_touching: false,
        };
        scratch.runs.prune(words, w, h, &specks);
    }
    if params.max_hole > 0 {
        // Fill background components of at most `max_hole` pixels off the border.
        let holes = Prune {
            pixels: PixelClass::Clear,
            connectivity: params.connectivity.dual(),
            keep_at: params.max_hole as usize + 1,
            keep_border_touching: true,
        };
        scratch.runs.prune(words, w, h, &holes);
    }
    Ok(mask)
}

/// `image` where `mask` is set, zero elsewhere; black robot pixels become `[1, 1, 1]`
/// (see the module docs). Sizes must match.
pub fn foreground_image(image: &RgbImage, mask: &BitMask) -> Result<RgbImage, PreprocessError> {
    let (w, h) = (image.width(), image.height());
    if mask.width() != w || mask.height() != h {
        return Err(size_error(w, h, mask.width(), mask.height()));
    }
    let mut out = RgbImage::new(w, h);
    let row_len = w as usize * 3;
    if row_len == 0 {
        return Ok(out);
    }
    let src = image.as_raw();
    for (y, orow) in out.as_raw_mut().chunks_exact_mut(row_len).enumerate() {
        let irow = &src[y * row_len..(y + 1) * row_len];
        for (wi, &word) in mask.row(y as u32).iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let x = wi * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                copy_nonzero(&mut orow[x * 3..x * 3 + 3], &irow[x * 3..x * 3 + 3]);
            }
        }
    }
    Ok(out)
}

fn copy_nonzero(out: &mut [u8], px: &[u8]) {
    if px[0] | px[1] | px[2] == 0 {
        out.copy_from_slice(&[1, 1, 1]);
    } else {
        out.copy_from_slice(px);
    }
}

fn size_error(expected_width: u32, expected_height: u32, width: u32, height: u32) -> PreprocessError {
    PreprocessError::ImageSize { expected_width, expected_height, width, height }
}

/// The raw foreground bits (before clean-up), packed row-major with word-aligned rows into
/// `words` (`ceil(w / 64) · h` words, zero on entry). Sizes are checked by the caller.
fn threshold(
    image: &RgbImage,
    background: &RgbImage,
    params: &ForegroundParams,
    exceed: &mut Vec<u8>,
    words: &mut [u64],
) {
    let w = image.width() as usize;
    let wpr = w.div_ceil(64);
    if w == 0 {
        return;
    }
    let (img, bg) = (image.as_raw(), background.as_raw());
    let n = img.len();
    exceed.resize(n, 0);
    let (ex, img, bg) = (&mut exceed[..n], &img[..n], &bg[..n]);
    match params.distance {
        ColorDistance::MaxChannel => {
            // max(|d|) > t  <=>  some channel's |d| > t: a byte-wise pass (vectorises),
            // then an OR over each pixel's three bytes.
            let Ok(t) = u8::try_from(params.threshold) else {
                return;
            };
            for i in 0..n {
                // |a - b| as two saturating subtractions, equal-length slices: vectorises.
                let (a, b) = (img[i], bg[i]);
                ex[i] = u8::from((a.saturating_sub(b) | b.saturating_sub(a)) > t);
            }
        }
        ColorDistance::Euclidean => {
            // The decision of each pixel in its first byte, zero in the other two: the same
            // packing as above then takes it.
            let t2 = u32::from(params.threshold) * u32::from(params.threshold);
            for ((e, a), b) in ex.chunks_exact_mut(3).zip(img.chunks_exact(3)).zip(bg.chunks_exact(3)) {
                let d = [0, 1, 2].map(|c| u32::from(a[c].abs_diff(b[c])));
                e[0] = u8::from(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > t2);
                e[1] = 0;
                e[2] = 0;
            }
        }
    }
    pack_any_channel(words, w, wpr, ex);
}

/// Sets bit `x` of row `y` when any of the three 0/1 bytes of pixel `(x, y)` in `exceed`
/// is 1; eight pixels (24 bytes, three little-endian words) at a time.
fn pack_any_channel(words: &mut [u64], w: usize, wpr: usize, exceed: &[u8]) {
    for (row, wrow) in exceed.chunks_exact(3 * w).zip(words.chunks_exact_mut(wpr)) {
        for (chunk, word) in row.chunks(3 * 64).zip(wrow.iter_mut()) {
            let mut bits = 0u64;
            let mut groups = chunk.chunks_exact(24);
            for (k, g) in groups.by_ref().enumerate() {
                bits |= any_of_three(word_at(g, 0), word_at(g, 8), word_at(g, 16)) << (8 * k);
            }
            let done = (chunk.len() - groups.remainder().len()) / 3;
            for (i, p) in groups.remainder().chunks_exact(3).enumerate() {
                bits |= u64::from(p[0] | p[1] | p[2]) << (done + i);
            }
            *word = bits;
        }
    }
}

fn word_at(bytes: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(a)
}

/// Eight pixels' "any channel" bits from 24 bytes that are each 0 or 1 (byte `j` of the
/// 192-bit little-endian value `a, b, c`): pixel `k` owns bytes `3k .. 3k + 3`.
///
/// First each byte is ORed with its two successors, so byte `3k` holds pixel `k`'s
/// answer. Then the bytes `3k` of each word are moved to bits `56 + k` by one multiply:
/// the selected bits sit at distinct positions `p` and the multiplier adds distinct
/// shifts `s`, chosen so that the products `p + s` that land in the top byte are exactly
/// the wanted ones and all others are distinct and below bit 56 or overflow — no carries.
fn any_of_three(a: u64, b: u64, c: u64) -> u64 {
    let oa = a | (a >> 8 | b << 56) | (a >> 16 | b << 48);
    let ob = b | (b >> 8 | c << 56) | (b >> 16 | c << 48);
    let oc = c | c >> 8 | c >> 16;
    // a: bytes 0, 3, 6 (bits 0, 24, 48) -> bits 56, 57, 58.
    let ga = ((oa & 0x0001_0000_0100_0001).wrapping_mul(1 << 56 | 1 << 33 | 1 << 10)) >> 56;
    // b: bytes 1, 4, 7 (bits 8, 32, 56) -> bits 59, 60, 61.
    let gb = ((ob & 0x0100_0001_0000_0100).wrapping_mul(1 << 51 | 1 << 28 | 1 << 5)) >> 56;
    // c: bytes 2, 5 (bits 16, 40) -> bits 62, 63.
    let gc = ((oc & 0x0000_0100_0001_0000).wrapping_mul(1 << 46 | 1 << 23)) >> 56;
    ga | gb | gc
}

/// A horizontal run of same-class pixels `[x0, x1)` in row `y`.
#[derive(Debug, Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32,
}

/// The pixels a pass of the clean-up takes components of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PixelClass {
    /// Set bits: foreground components.
    Set,
    /// Clear bits: background components (holes).
    Clear,
}

/// One pass of the clean-up: which components are flipped to the other class.
#[derive(Debug, Clone, Copy)]
struct Prune {
    /// The class whose components are taken.
    pixels: PixelClass,
    /// How its pixels connect.
    connectivity: Connectivity,
    /// Components of fewer pixels are flipped.
    keep_at: usize,
    /// Components that touch the image border are kept whatever their size.
    keep_border_touching: bool,
}

/// Run-based connected components (union-find over the runs of consecutive rows): the
/// work is linear in words plus runs, not in pixels.
#[derive(Debug, Clone, Default)]
struct Runs {
    runs: Vec<Run>,
    /// Index of the first run of each row, plus one past the last.
    row_start: Vec<u32>,
    sets: UnionFind,
    /// Component size (valid at roots).
    size: Vec<u32>,
    /// Component touches the image border (valid at roots).
    border: Vec<bool>,
}

impl Runs {
    /// Components of `prune.pixels` under `prune.connectivity`; every component with fewer
    /// than `prune.keep_at` pixels (unless it touches the border and
    /// `prune.keep_border_touching`) is flipped to the other class.
    fn prune(&mut self, words: &mut [u64], w: usize, h: usize, prune: &Prune) {
        if w == 0 || h == 0 {
            return;
        }
        let wpr = w.div_ceil(64);
        self.collect(words, w, h, wpr, prune.pixels);
        let n = self.runs.len();
        self.sets.reset(n);
        self.size.clear();
        self.border.clear();
        for r in &self.runs {
            self.size.push(r.x1 - r.x0);
            self.border.push(r.y == 0 || r.y as usize + 1 == h || r.x0 == 0 || r.x1 as usize == w);
        }
        // Reach: runs [a0, a1) and [b0, b1) in consecutive rows touch when they overlap
        // (4-connectivity) or overlap after growing by one pixel (8-connectivity).
        let reach = u32::from(prune.connectivity == Connectivity::Eight);
        for y in 1..h {
            let (mut i, pe) = (self.row_start[y - 1] as usize, self.row_start[y] as usize);
            let (mut j, ce) = (self.row_start[y] as usize, self.row_start[y + 1] as usize);
            while i < pe && j < ce {
                let (a, b) = (self.runs[i], self.runs[j]);
                if a.x0 < b.x1 + reach && b.x0 < a.x1 + reach {
                    self.union(i, j);
                }
                if a.x1 < b.x1 {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
        for k in 0..n {
            let root = self.sets.find(k);
            let small = (self.size[root] as usize) < prune.keep_at;
            if small && !(prune.keep_border_touching && self.border[root]) {
                let r = self.runs[k];
                let row = &mut words[r.y as usize * wpr..(r.y as usize + 1) * wpr];
                // Flipped to the other class: clear pixels become set and set ones clear.
                fill_range(row, r.x0 as usize, r.x1 as usize, prune.pixels == PixelClass::Clear);
            }
        }
    }

    /// Extracts the runs of `pixels` of every row.
    fn collect(&mut self, words: &[u64], w: usize, h: usize, wpr: usize, pixels: PixelClass) {
        self.runs.clear();
        self.row_start.clear();
        let tail = w % 64;
        let last_valid = if tail == 0 { u64::MAX } else { (1u64 << tail) - 1 };
        for y in 0..h {
            self.row_start.push(self.runs.len() as u32);
            let mut open: Option<(u32, u32)> = None;
            for wi in 0..wpr {
                let mut v = words[y * wpr + wi];
                if pixels == PixelClass::Clear {
                    v = !v;
                }
                if wi + 1 == wpr {
                    v &= last_valid;
                }
                let base = (wi * 64) as u32;
                while v != 0 {
                    let s = v.trailing_zeros();
                    let len = (!(v >> s)).trailing_zeros().min(64 - s);
                    let (x0, x1) = (base + s, base + s + len);
                    open = match open {
                        Some((a, b)) if b == x0 => Some((a, x1)),
                        Some((a, b)) => {
                            self.runs.push(Run { y: y as u32, x0: a, x1: b });
                            Some((x0, x1))
                        }
                        None => Some((x0, x1)),
                    };
                    v = if s + len >= 64 { 0 } else { v & (u64::MAX << (s + len)) };
                }
            }
            if let Some((a, b)) = open {
                self.runs.push(Run { y: y as u32, x0: a, x1: b });
            }
        }
        self.row_start.push(self.runs.len() as u32);
    }

    fn union(&mut self, a: usize, b: usize) {
        // The smaller run index is the root (deterministic); its size and border flag
        // take the absorbed set's.
        if let Some((root, child)) = self.sets.union(a, b) {
            self.size[root] += self.size[child];
            self.border[root] |= self.border[child];
        }
    }
}

/// Sets (`value`) or clears bits `x0 .. x1` of a row of words.
fn fill_range(row: &mut [u64], x0: usize, x1: usize, value: bool) {
    let mut x = x0;
    while x < x1 {
        let wi = x / 64;
        let lo = x % 64;
        let hi = (x1 - wi * 64).min(64);
        let bits = if hi - lo == 64 { u64::MAX } else { ((1u64 << (hi - lo)) - 1) << lo };
        if value {
            row[wi] |= bits;
        } else {
            row[wi] &= !bits;
        }
        x = wi * 64 + hi;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The foreground mask with `params` (no colour override) and fresh working memory.
    fn mask_of(image: &RgbImage, background: &RgbImage, params: &ForegroundParams) -> Result<BitMask, PreprocessError> {
        foreground_mask(image, background, &ForegroundOptions::from(*params), &mut ForegroundScratch::default())
    }

    /// Tiny deterministic xorshift64* generator for test noise.
    pub(crate) struct XorShift(pub u64);

    impl XorShift {
        pub(crate) fn next_u64(&mut self) -> u64 {
            let mut x = self.0;
            x ^= x >> 12;
            x ^= x << 25;
            x ^= x >> 27;
            self.0 = x;
            x.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }

        fn uniform(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }

        /// Standard normal by Box–Muller.
        pub(crate) fn gauss(&mut self) -> f64 {
            let u1 = self.uniform().max(1e-300);
            let u2 = self.uniform();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        }
    }

    /// Adds rounded Gaussian noise of `sigma` to every channel, clamped to 0..=255.
    pub(crate) fn add_noise(img: &mut RgbImage, sigma: f64, rng: &mut XorShift) {
        for b in img.as_raw_mut() {
            *b = (f64::from(*b) + sigma * rng.gauss()).round().clamp(0.0, 255.0) as u8;
        }
    }

    /// Textured background: 5x5 tiles of two colours, with diagonal stripes in green.
    pub(crate) fn textured(w: u32, h: u32) -> RgbImage {
        let mut img = RgbImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let tile = (x / 5 + y / 5) % 2 == 0;
                let stripe = (x + y) % 7 < 2;
                let rgb = match (tile, stripe) {
                    (true, false) => [90, 90, 100],
                    (false, false) => [150, 140, 120],
                    (true, true) => [90, 160, 100],
                    (false, true) => [150, 200, 120],
                };
                img.put(x, y, rgb);
            }
        }
        img
    }

    /// A disc and a rotated-looking L-shaped bar, the "robot".
    pub(crate) fn shape(x: u32, y: u32) -> bool {
        let (fx, fy) = (f64::from(x) + 0.5, f64::from(y) + 0.5);
        let disc = (fx - 30.0).powi(2) + (fy - 40.0).powi(2) <= 15.0f64.powi(2);
        let bar = (40..85).contains(&x) && (36..44).contains(&y);
        let upright = (76..84).contains(&x) && (10..44).contains(&y);
        disc || bar || upright
    }

    pub(crate) const ROBOT: [u8; 3] = [220, 40, 30];

    fn draw(bg: &RgbImage, m: &BitMask, rgb: [u8; 3]) -> RgbImage {
        let mut img = bg.clone();
        for y in 0..bg.height() {
            for x in 0..bg.width() {
                if m.get(x, y) {
                    img.put(x, y, rgb);
                }
            }
        }
        img
    }

    /// Reference clean-up: full BFS labelling of every component, pixel by pixel.
    fn reference_cleanup(m: &BitMask, params: &ForegroundParams) -> BitMask {
        let (w, h) = (m.width() as usize, m.height() as usize);
        let mut px: Vec<bool> = (0..w * h).map(|i| m.get((i % w) as u32, (i / w) as u32)).collect();
        let pass = |px: &mut Vec<bool>, class: bool, eight: bool, flip_if: &dyn Fn(usize, bool) -> bool| {
            let mut comp = vec![usize::MAX; w * h];
            let mut members: Vec<Vec<usize>> = Vec::new();
            let mut border = Vec::new();
            for s in 0..w * h {
                if px[s] != class || comp[s] != usize::MAX {
                    continue;
                }
                let id = members.len();
                let mut list = vec![s];
                comp[s] = id;
                let mut k = 0;
                let mut touches = false;
                while k < list.len() {
                    let q = list[k];
                    k += 1;
                    let (x, y) = ((q % w) as isize, (q / w) as isize);
                    touches |= x == 0 || y == 0 || x as usize == w - 1 || y as usize == h - 1;
                    for dy in -1isize..=1 {
                        for dx in -1isize..=1 {
                            if (dx == 0 && dy == 0) || (!eight && dx != 0 && dy != 0) {
                                continue;
                            }
                            let (nx, ny) = (x + dx, y + dy);
                            if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= h {
                                continue;
                            }
                            let nq = ny as usize * w + nx as usize;
                            if px[nq] == class && comp[nq] == usize::MAX {
                                comp[nq] = id;
                                list.push(nq);
                            }
                        }
                    }
                }
                members.push(list);
                border.push(touches);
            }
            for (list, &touches) in members.iter().zip(&border) {
                if flip_if(list.len(), touches) {
                    for &q in list {
                        px[q] = !class;
                    }
                }
            }
        };
        let eight = params.connectivity == Connectivity::Eight;
        let min = params.min_component as usize;
        pass(&mut px, true, eight, &|n, _| n < min);
        let max_hole = params.max_hole as usize;
        pass(&mut px, false, !eight, &|n, touches| n <= max_hole && !touches);
        BitMask::from_fn(w as u32, h as u32, |x, y| px[y as usize * w + x as usize])
    }

    #[test]
    fn run_based_cleanup_matches_pixel_reference() {
        let mut rng = XorShift(0xdead_beef);
        let mut scratch = ForegroundScratch::default();
        let mut checked = 0;
        for &(w, h) in &[(100, 100), (70, 9), (130, 17), (64, 5), (1, 7), (9, 1), (128, 3)] {
            for density in [5u64, 30, 50, 70, 95] {
                for (min_component, max_hole) in [(5, 5), (2, 0), (0, 3), (12, 40), (1, 1)] {
                    for connectivity in [Connectivity::Eight, Connectivity::Four] {
                        let raw = BitMask::from_fn(w, h, |_, _| rng.next_u64() % 100 < density);
                        let params = ForegroundParams { min_component, max_hole, connectivity, ..Default::default() };
                        // Encode the raw mask as an image against a black background.
                        let mut img = RgbImage::new(w, h);
                        for y in 0..h {
                            for x in 0..w {
                                if raw.get(x, y) {
                                    img.put(x, y, [0, 200, 0]);
                                }
                            }
                        }
                        let bg = RgbImage::new(w, h);
                        let got = foreground_mask(&img, &bg, &ForegroundOptions::from(params), &mut scratch).unwrap();
                        let want = reference_cleanup(&raw, &params);
                        assert_eq!(got, want, "{w}x{h} density {density} {params:?}");
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 7 * 5 * 5 * 2);
    }

    fn no_cleanup() -> ForegroundParams {
        ForegroundParams { min_component: 0, max_hole: 0, ..ForegroundParams::default() }
    }

    #[test]
    fn exact_on_textured_background_without_noise() {
        let bg = textured(100, 100);
        let truth = BitMask::from_fn(100, 100, shape);
        let img = draw(&bg, &truth, ROBOT);
        for params in [
            ForegroundParams::default(),
            no_cleanup(),
            ForegroundParams { distance: ColorDistance::Euclidean, ..ForegroundParams::default() },
        ] {
            let m = mask_of(&img, &bg, &params).unwrap();
            assert_eq!(m.iou(&truth), 1.0, "{params:?}");
        }
    }

    #[test]
    fn noisy_frame_and_noisy_background_iou() {
        let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
        let clean_bg = textured(100, 100);
        let truth = BitMask::from_fn(100, 100, shape);
        let mut scratch = ForegroundScratch::default();
        let mut worst_raw = 1.0f64;
        let mut worst = 1.0f64;
        for _ in 0..20 {
            let mut bg = clean_bg.clone();
            add_noise(&mut bg, 3.0, &mut rng);
            let mut img = draw(&clean_bg, &truth, ROBOT);
            add_noise(&mut img, 3.0, &mut rng);
            let raw = foreground_mask(&img, &bg, &ForegroundOptions::from(no_cleanup()), &mut scratch).unwrap();
            let m = foreground_mask(&img, &bg, &ForegroundOptions::from(ForegroundParams::default()), &mut scratch)
                .unwrap();
            worst_raw = worst_raw.min(raw.iou(&truth));
            worst = worst.min(m.iou(&truth));
        }
        println!("sigma 3 on frame and background: worst IoU raw {worst_raw:.5}, cleaned {worst:.5}");
        assert!(worst >= 0.95 && worst_raw >= 0.95, "{worst_raw} {worst}");
        assert!(worst >= worst_raw);
    }

    #[test]
    fn heavy_noise_needs_cleanup() {
        // Sigma 8 against a clean background makes isolated false pixels (20 is 2.5 sigma)
        // and pinholes in the shape; the clean-up must raise the IoU.
        let mut rng = XorShift(42);
        let bg = textured(100, 100);
        let truth = BitMask::from_fn(100, 100, shape);
        let mut img = draw(&bg, &truth, [140, 80, 60]);
        add_noise(&mut img, 8.0, &mut rng);
        let raw = mask_of(&img, &bg, &no_cleanup()).unwrap();
        let m = mask_of(&img, &bg, &ForegroundParams::default()).unwrap();
        let (iou_raw, iou) = (raw.iou(&truth), m.iou(&truth));
        println!("sigma 8: IoU raw {iou_raw:.5}, cleaned {iou:.5}");
        assert!(iou > iou_raw);
        assert!(iou >= 0.95, "{iou}");
    }

    #[test]
    fn cleanup_removes_specks_and_fills_pinholes() {
        let bg = textured(40, 30);
        let truth = BitMask::from_fn(40, 30, |x, y| (10..25).contains(&x) && (8..20).contains(&y));
        let mut img = draw(&bg, &truth, ROBOT);
        // Isolated noise pixels and a 2x2 speck (4 < 5 pixels) far from the shape.
        for (x, y) in [(2, 2), (35, 5), (30, 25), (36, 26), (37, 26), (36, 27), (37, 27)] {
            img.put(x, y, [255, 255, 255]);
        }
        // A diagonal pair is one 8-connected component of 2 pixels: removed too.
        img.put(3, 26, [0, 0, 255]);
        img.put(4, 27, [0, 0, 255]);
        // Pinholes inside the shape: background colour restored at single pixels and a
        // 5-pixel plus-shaped hole (== max_hole).
        for (x, y) in [(12, 10), (20, 17), (17, 13), (16, 13), (18, 13), (17, 12), (17, 14)] {
            img.put(x, y, bg.get(x, y).unwrap());
        }
        let raw = mask_of(&img, &bg, &no_cleanup()).unwrap();
        assert_eq!(raw.count(), truth.count() - 7 + 9);
        let m = mask_of(&img, &bg, &ForegroundParams::default()).unwrap();
        assert_eq!(m, truth);
    }

    #[test]
    fn cleanup_size_limits_are_inclusive_as_documented() {
        let bg = RgbImage::filled(30, 20, [0, 0, 0]);
        // A 5-pixel component (== min_component) is kept; a 4-pixel one is removed.
        let mut img = bg.clone();
        for x in 2..7 {
            img.put(x, 2, [200, 0, 0]);
        }
        for x in 2..6 {
            img.put(x, 10, [200, 0, 0]);
        }
        // A ring around a 6-pixel hole (> max_hole): not filled.
        for y in 4..10 {
            for x in 12..17 {
                let inner = (13..16).contains(&x) && (5..7).contains(&y);
                if !inner {
                    img.put(x, y, [200, 0, 0]);
                }
            }
        }
        // A notch open to the image border is not a hole.
        for y in 12..20 {
            for x in 20..26 {
                if !(x == 22 && y >= 17) {
                    img.put(x, y, [200, 0, 0]);
                }
            }
        }
        let m = mask_of(&img, &bg, &ForegroundParams::default()).unwrap();
        assert!((2..7).all(|x| m.get(x, 2)));
        assert!((2..6).all(|x| !m.get(x, 10)));
        assert!(!m.get(14, 5) && !m.get(13, 6));
        assert!(!m.get(22, 19) && !m.get(22, 17));
        assert_eq!(m.count(), 5 + (30 - 6) + (48 - 3));
    }

    #[test]
    fn hole_connectivity_is_dual() {
        // An 8-connected diamond outline encloses one pixel that is 4-connected only to
        // the outline: with 8-connected foreground the centre is a hole and gets filled.
        let bg = RgbImage::new(9, 9);
        let mut img = bg.clone();
        for (x, y) in [(4, 2), (3, 3), (5, 3), (2, 4), (6, 4), (3, 5), (5, 5), (4, 6)] {
            img.put(x, y, [99, 99, 99]);
        }
        let fill = ForegroundParams { min_component: 0, max_hole: 5, ..Default::default() };
        let m = mask_of(&img, &bg, &fill).unwrap();
        // Inside: (4,3), (3,4), (4,4), (5,4), (4,5): a 4-connected hole of 5 pixels.
        assert_eq!(m.count(), 8 + 5);
        // With 4-connected foreground the diamond's corners do not join: the inside leaks
        // (8-connected background) and nothing is filled.
        let four = ForegroundParams { connectivity: Connectivity::Four, ..fill };
        assert_eq!(mask_of(&img, &bg, &four).unwrap().count(), 8);
        // And with 4-connectivity the outline's pixels are 8 separate components: removed.
        let prune = ForegroundParams { min_component: 2, ..four };
        assert_eq!(mask_of(&img, &bg, &prune).unwrap().count(), 0);
    }

    #[test]
    fn threshold_is_strict_and_distances_differ() {
        let bg = RgbImage::filled(3, 1, [100, 100, 100]);
        let mut img = bg.clone();
        img.put(0, 0, [120, 100, 100]); // max 20, euclid 20
        img.put(1, 0, [121, 100, 100]); // max 21
        img.put(2, 0, [115, 115, 100]); // max 15, euclid 21.2
        let p = ForegroundParams { min_component: 0, max_hole: 0, ..Default::default() };
        let m = mask_of(&img, &bg, &p).unwrap();
        assert_eq!((m.get(0, 0), m.get(1, 0), m.get(2, 0)), (false, true, false));
        let e = ForegroundParams { distance: ColorDistance::Euclidean, ..p };
        let m = mask_of(&img, &bg, &e).unwrap();
        assert_eq!((m.get(0, 0), m.get(1, 0), m.get(2, 0)), (false, true, true));
    }

    #[test]
    fn foreground_rgb_zero_off_mask_equal_on_mask() {
        let bg = textured(70, 50);
        let truth = BitMask::from_fn(70, 50, |x, y| (5..66).contains(&x) && (10..30).contains(&y));
        let mut img = bg.clone();
        for y in 0..50 {
            for x in 0..70 {
                if truth.get(x, y) {
                    img.put(x, y, [200, (x * 3) as u8, 255 - y as u8]);
                }
            }
        }
        let mask = mask_of(&img, &bg, &ForegroundParams::default()).unwrap();
        assert_eq!(mask, truth);
        let fg = foreground_image(&img, &mask).unwrap();
        for y in 0..50 {
            for x in 0..70 {
                let want = if truth.get(x, y) { img.get(x, y) } else { Some([0, 0, 0]) };
                assert_eq!(fg.get(x, y), want, "({x}, {y})");
            }
        }
        // A black robot pixel is written as [1, 1, 1] so that non-zero <=> robot.
        let mut dark = img.clone();
        dark.put(6, 11, [0, 0, 0]);
        let fg = foreground_image(&dark, &mask).unwrap();
        assert_eq!(fg.get(6, 11), Some([1, 1, 1]));
        assert!(foreground_image(&dark, &BitMask::new(70, 49)).is_err());
    }

    #[test]
    fn size_mismatch_is_an_error() {
        let err = mask_of(&RgbImage::new(4, 3), &RgbImage::new(4, 4), &Default::default()).unwrap_err().to_string();
        assert!(err.contains("4x3") && err.contains("4x4"), "{err}");
    }
}

//! Smooth image vectors: foregrounds blurred by a Gaussian and sampled on a grid of the
//! blur's own scale.
//!
//! Images of a moving silhouette are not a differentiable function of the joints (an
//! edge crossing a pixel changes it by a step; the L2 distance grows as the square root
//! of the motion, Donoho & Grimes 2005), so neither a local PCA (the intrinsic dimension,
//! [`crate::dimension`]) nor an affine chart (visual IK, [`crate::ik`]) sees a tangent
//! plane in raw or block-averaged pixels. Blurred by a Gaussian of a few pixels, the
//! images are smooth at the scale of the roadmap's sample spacing. Sampling the blurred
//! image every `σ` pixels keeps what the blur left (a Gaussian of width `σ` passes little
//! above `1 / (2σ)` cycles a pixel) at `1 / σ²` of the pixels.
//!
//! # Cost
//! The blur is separable: a pass down the columns at each sampled row (a weighted sum of
//! whole rows, contiguous and vectorised), then a pass along that row at the sampled
//! columns. Foregrounds are zero off the robot, so the first pass reads each row only
//! over its extent of nonzero pixels (and not at all when it has none), and the second
//! skips the samples whose window meets no such pixel. The image is converted once for
//! all the blurs of [`blurred_vectors`].

#![allow(unsafe_code)]

use super::simd::dot_in_lanes;
use crate::image::RgbImage;

/// The Gaussian blur of `image` (σ = `sigma` pixels, borders extended) sampled at the
/// pixels `(s/2 + i s, s/2 + j s)`, `s = max(1, round(sigma))`: row-major, RGB
/// interleaved, `0..=255`. Only the sampled rows and columns are computed.
#[must_use]
pub fn blurred_samples(image: &RgbImage, sigma: f64) -> Vec<f32> {
    with_loaded(image, |loaded| loaded.blurred(&Kernel::new(sigma)))
}

/// The blurred vector of a frame set's foregrounds: each view blurred with σ = `fraction`
/// of its longer side ([`blurred_samples`]), the views concatenated in order.
#[must_use]
pub fn blurred_vector(foregrounds: &[RgbImage], fraction: f64) -> Vec<f32> {
    blurred_vectors(foregrounds, &[fraction]).pop().unwrap_or_default()
}

/// [`blurred_vector`] at each of `fractions` (in that order), reading each image once.
#[must_use]
pub fn blurred_vectors(foregrounds: &[RgbImage], fractions: &[f64]) -> Vec<Vec<f32>> {
    blur_each(foregrounds, fractions, |image, loaded| {
        loaded.load(image);
        f64::from(image.width().max(image.height()))
    })
}

/// A foreground kept as the roadmap stores it: its bit mask ([`crate::BitMask`]'s layout,
/// `ceil(width / 64)` words a row) and the colours of the mask's pixels in row-major
/// order, RGB (3 bytes a pixel). Zero off the mask.
#[derive(Clone, Copy, Debug)]
pub struct MaskedColors<'a> {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The mask's words, row-major.
    pub mask: &'a [u64],
    /// The mask pixels' colours; pixels past the end of this are black.
    pub colors: &'a [u8],
}

/// [`blurred_vectors`] of foregrounds kept as masks and colours: the same floats, without
/// painting each foreground into a whole image first.
#[must_use]
pub fn blurred_vectors_masked(foregrounds: &[MaskedColors<'_>], fractions: &[f64]) -> Vec<Vec<f32>> {
    blur_each(foregrounds, fractions, |image, loaded| {
        loaded.load_masked(image);
        f64::from(image.width.max(image.height))
    })
}

/// Each image loaded by `load` (which returns its longer side) into this thread's buffer
/// and blurred at each of `fractions` of that side, the views concatenated per fraction.
fn blur_each<I>(images: &[I], fractions: &[f64], load: impl Fn(&I, &mut SparseImage) -> f64) -> Vec<Vec<f32>> {
    let mut out = vec![Vec::new(); fractions.len()];
    for image in images {
        with_buffer(|loaded| {
            let long_side = load(image, loaded);
            for (o, &fraction) in out.iter_mut().zip(fractions) {
                o.extend(loaded.blurred(&Kernel::new(fraction * long_side)));
            }
        });
    }
    out
}

thread_local! {
    /// Each thread's image buffer, reused from image to image.
    static LOADED: std::cell::RefCell<SparseImage> = const {
        std::cell::RefCell::new(SparseImage::EMPTY)
    };
}

/// Runs `f` on this thread's image buffer (a fresh one if `f` is already running on it).
fn with_buffer<T>(f: impl FnOnce(&mut SparseImage) -> T) -> T {
    LOADED.with(|cell| match cell.try_borrow_mut() {
        Ok(mut loaded) => f(&mut loaded),
        Err(_) => {
            let mut own = SparseImage::EMPTY;
            f(&mut own)
        }
    })
}

/// Runs `f` on `image` loaded into this thread's buffer.
fn with_loaded<T>(image: &RgbImage, f: impl FnOnce(&SparseImage) -> T) -> T {
    with_buffer(|loaded| {
        loaded.load(image);
        f(loaded)
    })
}

/// A normalised Gaussian of `2 radius + 1` taps and the step its samples are taken at.
struct Kernel {
    taps: Vec<f32>,
    radius: usize,
    step: usize,
}

impl Kernel {
    fn new(sigma: f64) -> Self {
        let sigma = if sigma.is_finite() { sigma.max(0.0) } else { 0.0 };
        let step = (sigma.round() as usize).max(1);
        let radius = (3.0 * sigma).ceil() as usize;
        let taps = if sigma > 0.0 {
            let k: Vec<f64> = (0..=2 * radius)
                .map(|i| {
                    let d = i as f64 - radius as f64;
                    (-(d * d) / (2.0 * sigma * sigma)).exp()
                })
                .collect();
            let total: f64 = k.iter().sum();
            k.iter().map(|v| (v / total) as f32).collect()
        } else {
            vec![1.0]
        };
        Self { taps, radius, step }
    }
}

/// An RGB image as `f32` values (RGB interleaved) over each row's extent of nonzero
/// pixels, with the extents.
struct SparseImage {
    width: usize,
    height: usize,
    values: Vec<f32>,
    /// First and last column of a nonzero pixel in each row (any channel).
    rows: Vec<Option<(usize, usize)>>,
}

impl SparseImage {
    const EMPTY: Self = Self { width: 0, height: 0, values: Vec::new(), rows: Vec::new() };

    /// Loads `image`: its rows' extents, and its values over them (values outside the
    /// extents are left as they were and never read).
    fn load(&mut self, image: &RgbImage) {
        let (w, h) = (image.width() as usize, image.height() as usize);
        (self.width, self.height) = (w, h);
        self.values.resize(w * h * 3, 0.0);
        self.rows.clear();
        self.rows.resize(h, None);
        for (y, row) in image.as_raw().chunks_exact(3 * w.max(1)).take(h).enumerate() {
            // The first and last nonzero byte, as pixels.
            let extent = row.iter().position(|&b| b != 0).zip(row.iter().rposition(|&b| b != 0));
            let extent = extent.map(|(first, last)| (first / 3, last / 3));
            if let Some((lo, hi)) = extent {
                let at = y * w * 3;
                for (o, &v) in self.values[at + lo * 3..at + (hi + 1) * 3].iter_mut().zip(&row[lo * 3..(hi + 1) * 3]) {
                    *o = f32::from(v);
                }
            }
            self.rows[y] = extent;
        }
    }

    /// Loads a foreground kept as a mask and colours: each row's extent is that of its
    /// mask pixels, the values over it zero but at the mask's pixels. A mask pixel may be
    /// black, so an extent may be wider than that of the nonzero pixels [`Self::load`]
    /// finds; the extra values are zeros, which change no sum, so the blurs are the same.
    fn load_masked(&mut self, image: &MaskedColors<'_>) {
        let (w, h) = (image.width as usize, image.height as usize);
        let words_per_row = w.div_ceil(64);
        (self.width, self.height) = (w, h);
        self.values.resize(w * h * 3, 0.0);
        self.rows.clear();
        self.rows.resize(h, None);
        if words_per_row == 0 {
            return;
        }
        let mut c = 0usize;
        for (y, words) in image.mask.chunks_exact(words_per_row).take(h).enumerate() {
            let Some(first) = words.iter().position(|&m| m != 0) else { continue };
            let last = words.iter().rposition(|&m| m != 0).unwrap_or(first);
            let lo = first * 64 + words[first].trailing_zeros() as usize;
            // Bits past the width (never set in a well-formed mask) are not pixels.
            let hi = (last * 64 + 63 - words[last].leading_zeros() as usize).min(w - 1);
            if lo > hi {
                continue;
            }
            let at = y * w * 3;
            let line = &mut self.values[at + lo * 3..at + (hi + 1) * 3];
            line.fill(0.0);
            for (wi, &word) in words.iter().enumerate().take(last + 1).skip(first) {
                let mut bits = word;
                while bits != 0 {
                    let x = wi * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    if x > hi {
                        break;
                    }
                    if let (Some(o), Some(rgb)) =
                        (line.get_mut((x - lo) * 3..(x - lo) * 3 + 3), image.colors.get(c..c + 3))
                    {
                        for (o, &v) in o.iter_mut().zip(rgb) {
                            *o = f32::from(v);
                        }
                    }
                    c += 3;
                }
            }
            self.rows[y] = Some((lo, hi));
        }
    }

    /// The blurred samples (see [`blurred_samples`]): down the columns at each sampled
    /// row first (a weighted sum of whole rows, over their nonzero extents), then along
    /// that row at the sampled columns. Compiled again with AVX2 and with AVX-512, chosen
    /// at run time; all compute the same floats (no fused multiply-add, sums in the same order).
    fn blurred(&self, kernel: &Kernel) -> Vec<f32> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU has the feature the function is compiled for.
                return unsafe { self.blurred_avx512(kernel) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has the feature the function is compiled for.
                return unsafe { self.blurred_avx2(kernel) };
            }
        }
        self.blurred_portable(kernel)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn blurred_avx2(&self, kernel: &Kernel) -> Vec<f32> {
        self.blurred_portable(kernel)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn blurred_avx512(&self, kernel: &Kernel) -> Vec<f32> {
        self.blurred_portable(kernel)
    }

    #[inline(always)]
    fn blurred_portable(&self, kernel: &Kernel) -> Vec<f32> {
        let (w, h) = (self.width, self.height);
        if w == 0 || h == 0 {
            return Vec::new();
        }
        let (r, taps) = (kernel.radius, kernel.taps.as_slice());
        let xs: Vec<usize> = (kernel.step / 2..w).step_by(kernel.step).collect();
        let ys: Vec<usize> = (kernel.step / 2..h).step_by(kernel.step).collect();
        let mut out = vec![0.0f32; ys.len() * xs.len() * 3];
        let row_len = 3 * w;
        let mut middle = vec![0.0f32; row_len];
        // One channel of the middle row, border extended by `r` values at both ends.
        let mut lines = [vec![0.0f32; w + 2 * r], vec![0.0f32; w + 2 * r], vec![0.0f32; w + 2 * r]];
        let clamp = |y: usize, t: usize| (y + t).saturating_sub(r).min(h - 1);
        for (yi, &y) in ys.iter().enumerate() {
            // The first pass: Σ_t taps[t] · row(y − r + t), rows clamped to the image
            // (the taps of one clamped row summed), over the rows' extents.
            let mut extent: Option<(usize, usize)> = None;
            let mut t = 0;
            while t < taps.len() {
                let source = clamp(y, t);
                let mut weight = taps[t];
                while t + 1 < taps.len() && clamp(y, t + 1) == source {
                    t += 1;
                    weight += taps[t];
                }
                t += 1;
                let Some((lo, hi)) = self.rows[source] else { continue };
                let at = source * row_len;
                axpy(&mut middle[lo * 3..(hi + 1) * 3], &self.values[at + lo * 3..at + (hi + 1) * 3], weight);
                extent = Some(extent.map_or((lo, hi), |(a, b)| (a.min(lo), b.max(hi))));
            }
            let Some((lo, hi)) = extent else { continue };
            // The second pass along the row, border extended, at the sampled columns
            // whose window meets the extent.
            for (c, line) in lines.iter_mut().enumerate() {
                line[..r].fill(middle[c]);
                line[r + w..].fill(middle[row_len - 3 + c]);
                for (o, px) in line[r..r + w].iter_mut().zip(middle.chunks_exact(3)) {
                    *o = px[c];
                }
            }
            for (xi, &x) in xs.iter().enumerate() {
                if window_meets(x, r, w, lo, hi) {
                    let o = (yi * xs.len() + xi) * 3;
                    for (c, line) in lines.iter().enumerate() {
                        out[o + c] = dot_in_lanes(&line[x..x + taps.len()], taps);
                    }
                }
            }
            middle[lo * 3..(hi + 1) * 3].fill(0.0);
        }
        out
    }
}

/// True when the window `at − r ..= at + r` of a line of `len` values (clamped to it, as
/// the extended border reads) meets the nonzero span `lo..=hi`.
fn window_meets(at: usize, r: usize, len: usize, lo: usize, hi: usize) -> bool {
    at.saturating_sub(r) <= hi && (at + r).min(len - 1) >= lo
}

/// `out += weight · values` (vectorised by the compiler).
#[inline(always)]
fn axpy(out: &mut [f32], values: &[f32], weight: f32) {
    for (o, &v) in out.iter_mut().zip(values) {
        *o += weight * v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32, f: impl Fn(u32, u32, usize) -> u8) -> RgbImage {
        let mut data = Vec::with_capacity((w * h * 3) as usize);
        for y in 0..h {
            for x in 0..w {
                for c in 0..3 {
                    data.push(f(x, y, c));
                }
            }
        }
        RgbImage::from_raw(w, h, data).unwrap()
    }

    /// The blurred samples by the definition: a direct two-dimensional Gaussian with the
    /// border extended, in f64.
    fn direct(im: &RgbImage, sigma: f64) -> Vec<f64> {
        let (w, h) = (im.width(), im.height());
        let step = (sigma.round() as u32).max(1);
        let r = (3.0 * sigma).ceil() as i64;
        let g = |d: i64| {
            if sigma > 0.0 {
                (-(d * d) as f64 / (2.0 * sigma * sigma)).exp()
            } else {
                f64::from(u8::from(d == 0))
            }
        };
        let norm: f64 = (-r..=r).map(g).sum::<f64>().powi(2);
        let mut want = Vec::new();
        for y in (step / 2..h).step_by(step as usize) {
            for x in (step / 2..w).step_by(step as usize) {
                for c in 0..3 {
                    let mut acc = 0.0;
                    for dy in -r..=r {
                        for dx in -r..=r {
                            let xx = (i64::from(x) + dx).clamp(0, i64::from(w) - 1) as u32;
                            let yy = (i64::from(y) + dy).clamp(0, i64::from(h) - 1) as u32;
                            acc += g(dx) * g(dy) * f64::from(im.get(xx, yy).unwrap()[c]);
                        }
                    }
                    want.push(acc / norm);
                }
            }
        }
        want
    }

    fn assert_close(got: &[f32], want: &[f64], what: &str) {
        assert_eq!(got.len(), want.len(), "{what}");
        for (a, b) in got.iter().zip(want) {
            assert!((f64::from(*a) - b).abs() < 1e-3, "{what}: {a} against {b}");
        }
    }

    #[test]
    fn blurred_samples_agree_with_a_direct_two_dimensional_gaussian() {
        let im = image(23, 17, |x, y, c| ((x * 37 + y * 11 + c as u32 * 101) % 256) as u8);
        for sigma in [0.0, 1.0, 2.6, 4.0] {
            assert_close(&blurred_samples(&im, sigma), &direct(&im, sigma), &format!("sigma {sigma}"));
        }
        // A constant image stays constant; an empty one has no samples.
        let flat = blurred_samples(&image(9, 9, |_, _, _| 77), 2.0);
        assert_eq!(flat.len(), 4 * 4 * 3, "samples at 1, 3, 5, 7 of 9");
        assert!(flat.iter().all(|v| (v - 77.0).abs() < 1e-3), "{flat:?}");
        assert!(blurred_samples(&image(0, 0, |_, _, _| 0), 2.0).is_empty());
    }

    #[test]
    fn sparse_foregrounds_blur_as_the_definition_says() {
        // Foreground as the roadmap stores it: zero off the robot. A blob on the left
        // border (read by the extended border), one in the middle, a pixel lit in one
        // channel only, rows and whole sampled columns without any.
        let im = image(31, 22, |x, y, c| match (x, y) {
            (0..=2, 3..=7) => 180 + c as u8 * 20,
            (12..=17, 9..=13) => ((x * 13 + y * 7) % 200) as u8 + 30,
            (29, 20) if c == 1 => 255,
            _ => 0,
        });
        for sigma in [0.6, 1.0, 2.6, 4.0, 7.5] {
            assert_close(&blurred_samples(&im, sigma), &direct(&im, sigma), &format!("sparse, sigma {sigma}"));
        }
        let empty = blurred_samples(&image(12, 8, |_, _, _| 0), 2.0);
        assert!(!empty.is_empty() && empty.iter().all(|&v| v == 0.0));
        // Several blurs at once are each blur alone.
        let both = blurred_vectors(std::slice::from_ref(&im), &[0.05, 0.1]);
        assert_eq!(
            both,
            vec![blurred_vector(std::slice::from_ref(&im), 0.05), blurred_vector(std::slice::from_ref(&im), 0.1)]
        );
    }

    #[test]
    fn blurred_vectors_scale_the_blur_with_each_view() {
        let small = image(20, 10, |x, _, _| if x < 10 { 200 } else { 0 });
        let large = image(40, 20, |x, _, _| if x < 20 { 200 } else { 0 });
        // σ = 0.1 of the long side: 2 px and 4 px, sampled every 2 and 4 px: 10×5 and 10×5.
        let v = blurred_vector(&[small.clone(), large.clone()], 0.1);
        assert_eq!(v.len(), 2 * 10 * 5 * 3);
        assert_eq!(&v[..150], blurred_samples(&small, 2.0).as_slice());
        assert_eq!(&v[150..], blurred_samples(&large, 4.0).as_slice());
    }

    #[test]
    fn masked_foregrounds_blur_to_the_same_floats_as_painted_ones() {
        // 70 px wide: two mask words a row. A disc with black pixels inside it, rows
        // without any pixel above and below, and a column at the far right edge.
        let (w, h) = (70u32, 31u32);
        let inside = |x: u32, y: u32| {
            let (dx, dy) = (f64::from(x) - 40.0, f64::from(y) - 15.0);
            (dx * dx + dy * dy < 144.0 && y > 2 && y < 28) || (x == w - 1 && (10..20).contains(&y))
        };
        let colour = |x: u32, y: u32, c: usize| {
            if (x + y).is_multiple_of(5) {
                0
            } else {
                ((x * 13 + y * 7 + c as u32 * 50) % 255) as u8
            }
        };
        let painted = image(w, h, |x, y, c| if inside(x, y) { colour(x, y, c) } else { 0 });
        let mask = crate::BitMask::from_fn(w, h, inside);
        let mut colors = Vec::new();
        for y in 0..h {
            for x in 0..w {
                if inside(x, y) {
                    colors.extend((0..3).map(|c| colour(x, y, c)));
                }
            }
        }
        let masked = MaskedColors { width: w, height: h, mask: mask.words(), colors: &colors };
        let fractions = [0.0, 0.02, 0.05, 0.11, 0.3];
        let want = blurred_vectors(std::slice::from_ref(&painted), &fractions);
        let got = blurred_vectors_masked(&[masked], &fractions);
        assert_eq!(got.len(), want.len());
        for ((g, e), f) in got.iter().zip(&want).zip(fractions) {
            assert!(!e.is_empty() && e.iter().any(|&v| v > 0.0), "blur {f}: nothing to compare");
            let same = g.len() == e.len() && g.iter().zip(e).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "blur {f}: the masked load differs");
        }
        // Colours cut short: the pixels past them are black, as the store paints them.
        let short = MaskedColors { colors: &colors[..colors.len() / 2], ..masked };
        let mut half = painted.clone();
        let mut seen = 0;
        for y in 0..h {
            for x in 0..w {
                if inside(x, y) {
                    seen += 3;
                    if seen > colors.len() / 2 / 3 * 3 {
                        half.put(x, y, [0, 0, 0]);
                    }
                }
            }
        }
        assert_eq!(blurred_vectors_masked(&[short], &[0.05]), blurred_vectors(std::slice::from_ref(&half), &[0.05]),);
    }

    #[test]
    fn every_compiled_blur_gives_the_portable_bits() {
        let im = image(
            97,
            61,
            |x, y, c| if (x + 2 * y) % 7 < 3 { 0 } else { ((x * 31 + y * 17 + c as u32 * 91) % 256) as u8 },
        );
        let mut loaded = SparseImage::EMPTY;
        loaded.load(&im);
        let bits = |v: Vec<f32>| v.into_iter().map(f32::to_bits).collect::<Vec<_>>();
        for sigma in [0.0, 1.0, 3.84, 7.3, 15.4] {
            let kernel = Kernel::new(sigma);
            let want = bits(loaded.blurred_portable(&kernel));
            assert!(!want.is_empty());
            assert_eq!(bits(loaded.blurred(&kernel)), want, "sigma {sigma}");
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has the feature.
                    assert_eq!(bits(unsafe { loaded.blurred_avx2(&kernel) }), want, "avx2, sigma {sigma}");
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has the feature.
                    assert_eq!(bits(unsafe { loaded.blurred_avx512(&kernel) }), want, "avx512, sigma {sigma}");
                }
            }
        }
    }
}

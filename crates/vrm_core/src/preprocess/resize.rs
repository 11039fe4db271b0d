//! Resizing to the working resolution by exact area averaging (box filter with
//! fractional pixel coverage), for RGB images and for bit masks.
//!
//! # The filter
//! Source pixel `j` of an axis of length `src` covers `[j, j + 1)`; destination pixel `i`
//! of length `dst` covers `[i * src / dst, (i + 1) * src / dst)` of the same axis. A
//! destination pixel is the coverage-weighted mean of the source pixels under it. Both
//! axes are scaled by `src * dst`, so every coverage weight is an integer and the whole
//! computation is exact integer arithmetic; the final mean is rounded to nearest with
//! halves rounded up. Consequences:
//! - equal sizes are the identity (a copy);
//! - integer ratios are plain block means (4×4 → 2×2 averages 2×2 blocks);
//! - non-integer ratios weight the boundary pixels by their fractional coverage
//!   (3 → 2: output 0 is `(2·p0 + p1) / 3`, output 1 is `(p1 + 2·p2) / 3`);
//! - **upscaling** (along either axis, independently) integrates the piecewise-constant
//!   source: it is nearest-neighbour where a destination pixel lies inside one source
//!   pixel and a coverage-weighted blend where it straddles two (2 → 3: `p0`,
//!   `(p0 + p1) / 2`, `p1`). Integer upscaling is exact pixel replication.
//!
//! The filter is separable: per output row, a vertical pass accumulates the covered source
//! rows into a row buffer (contiguous, vectorised), then a horizontal pass applies the
//! column weights. Everything is integer arithmetic (`u32` sums, at most `255 · 2^23`), and
//! the rounded mean is one multiply and shift by a precomputed reciprocal that is exact for
//! every possible sum (`Divider`); each output pixel takes a fixed number of column taps
//! (zero-padded), so the loops have constant trip counts. Sources above 2^23 pixels use
//! the floating-point kernel (sums held exactly in f32/f64, one exact f64 division per
//! value). The weights are made once per size pair (`AreaResizer`, which the
//! preprocessor caches per thread with its output and row buffers: no allocation per
//! view); [`resize_area`] makes them per call.
//!
//! The integer kernel is faster than an f64 one (`cargo bench -p vrm_core --bench ingest`,
//! stage `resize`; figures in docs/performance.md, "Area resize: integer against
//! floating-point kernel"). Integer factors (the native working sizes: 640×480 → 128×96)
//! take plain block sums with the same bytes ([`block_kernel`]).
//!
//! # Why not a resize crate
//! Against `fast_image_resize` 6.2 with its box convolution (`cargo bench -p vrm_core
//! --bench resize_crates`; figures in docs/performance.md, "Area resize against
//! `fast_image_resize`") this kernel is faster on the integer factors and exact, where the
//! crate's fixed-point weights are up to one level off. For fixed non-integer sizes the
//! crate is faster but its box filter is no area average, so it could not replace this
//! kernel there either. When the working size equals the camera's nothing is resized at
//! all (the preprocessor borrows the image).

use crate::image::RgbImage;
use crate::mask::BitMask;
use serde::{Deserialize, Serialize};

/// Coverage weights of one axis: destination pixel `i` takes source pixels
/// `first[i] .. first[i] + (offsets[i + 1] - offsets[i])` with weights
/// `weights[offsets[i] .. offsets[i + 1]]`; the weights of every destination pixel sum to
/// `src` (the source length).
#[derive(Debug, Clone)]
struct AxisWeights {
    first: Vec<u32>,
    offsets: Vec<u32>,
    weights: Vec<u32>,
}

impl AxisWeights {
    /// Weights for resampling an axis of `src` pixels to `dst` pixels (`src, dst > 0`).
    fn new(src: u32, dst: u32) -> Self {
        let (s, d) = (u64::from(src), u64::from(dst));
        let mut first = Vec::with_capacity(dst as usize);
        let mut offsets = Vec::with_capacity(dst as usize + 1);
        let mut weights = Vec::new();
        offsets.push(0);
        for i in 0..d {
            // Destination pixel i covers [i*s, (i+1)*s) in units of 1/d source pixels;
            // source pixel j covers [j*d, (j+1)*d).
            let lo = i * s;
            let hi = (i + 1) * s;
            let j0 = lo / d;
            let j1 = hi.div_ceil(d); // exclusive
            first.push(j0 as u32);
            for j in j0..j1 {
                let a = lo.max(j * d);
                let b = hi.min((j + 1) * d);
                weights.push(b.saturating_sub(a) as u32);
            }
            offsets.push(weights.len() as u32);
        }
        Self { first, offsets, weights }
    }

    /// The most source pixels any destination pixel takes.
    fn max_taps(&self) -> usize {
        self.offsets.windows(2).map(|w| (w[1] - w[0]) as usize).max().unwrap_or(0)
    }

    /// `(first source index, weights)` of destination pixel `i`.
    fn taps(&self, i: usize) -> (usize, &[u32]) {
        let a = self.offsets[i] as usize;
        let b = self.offsets[i + 1] as usize;
        (self.first[i] as usize, &self.weights[a..b])
    }
}

/// Resizes `src` to `width × height` by exact area averaging (see the module docs).
///
/// Equal sizes return a copy. An empty source (zero width or height) gives a black
/// image of the requested size; a zero requested size gives an empty image.
#[must_use]
pub fn resize_area(src: &RgbImage, width: u32, height: u32) -> RgbImage {
    if (src.width(), src.height()) == (width, height) {
        return src.clone();
    }
    let mut out = RgbImage::new(width, height);
    AreaResizer::new(src.width(), src.height(), width, height).resize_into(src, &mut out, &mut Vec::new());
    out
}

/// Column taps of the integer kernel: every output pixel takes exactly `taps` source
/// pixels from `first[x] / 3` on, with weights `weights[x * taps..][..taps]` (zero-padded).
#[derive(Debug, Clone)]
struct ColumnTaps {
    taps: usize,
    first: Vec<usize>,
    weights: Vec<u32>,
}

/// How one size is resized to another.
#[derive(Debug, Clone)]
enum Plan {
    /// Equal sizes.
    Copy,
    /// A zero size on either side: the output is black (or empty).
    Black,
    /// Integer factors `fx × fy` on both axes (downscaling, or one axis equal): plain
    /// block sums, the same means as the integer kernel's (see [`block_kernel`]).
    Block { fx: usize, fy: usize, div: Divider },
    /// The integer kernel (at most 2^23 source pixels).
    Integer { div: Divider, columns: ColumnTaps },
    /// The floating-point kernel otherwise.
    Float,
}

/// An exact area resize from one size to another, its weights computed once: resizing into
/// a caller's image and row buffer allocates nothing (when the image already has the
/// output size). The preprocessor keeps one per thread.
#[derive(Debug, Clone)]
pub struct AreaResizer {
    src: (u32, u32),
    dst: (u32, u32),
    xw: AxisWeights,
    yw: AxisWeights,
    plan: Plan,
}

impl AreaResizer {
    /// The resize of `src_width × src_height` images to `width × height`.
    #[must_use]
    pub fn new(src_width: u32, src_height: u32, width: u32, height: u32) -> Self {
        let (src, dst) = ((src_width, src_height), (width, height));
        let empty = src_width == 0 || src_height == 0 || width == 0 || height == 0;
        let (xw, yw) = if empty {
            (AxisWeights::new(1, 1), AxisWeights::new(1, 1))
        } else {
            (AxisWeights::new(src_width, width), AxisWeights::new(src_height, height))
        };
        let block = !empty && src_width.is_multiple_of(width) && src_height.is_multiple_of(height);
        let block_div = if block { Divider::new(u64::from((src_width / width) * (src_height / height))) } else { None };
        let plan = if src == dst {
            Plan::Copy
        } else if empty {
            Plan::Black
        } else if let Some(div) = block_div {
            Plan::Block { fx: (src_width / width) as usize, fy: (src_height / height) as usize, div }
        } else {
            let taps = xw.max_taps();
            match Divider::new(u64::from(src_width) * u64::from(src_height)) {
                Some(div) => {
                    let mut first = Vec::with_capacity(width as usize);
                    let mut weights = vec![0u32; width as usize * taps];
                    for (ox, w) in weights.chunks_exact_mut(taps).enumerate() {
                        let (i0, ws) = xw.taps(ox);
                        first.push(i0 * 3);
                        w[..ws.len()].copy_from_slice(ws);
                    }
                    Plan::Integer { div, columns: ColumnTaps { taps, first, weights } }
                }
                _ => Plan::Float,
            }
        };
        Self { src, dst, xw, yw, plan }
    }

    /// Source size this resizer is for.
    #[must_use]
    pub fn source_size(&self) -> (u32, u32) {
        self.src
    }

    /// Output size.
    #[must_use]
    pub fn output_size(&self) -> (u32, u32) {
        self.dst
    }

    /// Resizes `src` (of [`source_size`](Self::source_size); another size is resized by a
    /// fresh resizer) into `out`, which is reallocated only when it is not of the output
    /// size; `row` is the kernel's row buffer.
    pub fn resize_into(&self, src: &RgbImage, out: &mut RgbImage, row: &mut Vec<u32>) {
        if (src.width(), src.height()) != self.src {
            return Self::new(src.width(), src.height(), self.dst.0, self.dst.1).resize_into(src, out, row);
        }
        if (out.width(), out.height()) != self.dst {
            *out = RgbImage::new(self.dst.0, self.dst.1);
        }
        match &self.plan {
            Plan::Copy => out.as_raw_mut().copy_from_slice(src.as_raw()),
            Plan::Black => out.as_raw_mut().fill(0),
            Plan::Block { fx, fy, div } => block_kernel(src, *fx, *fy, div, out, row),
            Plan::Integer { div, columns } => match columns.taps {
                1 => integer_kernel::<1>(src, columns, &self.yw, div, out, row),
                2 => integer_kernel::<2>(src, columns, &self.yw, div, out, row),
                3 => integer_kernel::<3>(src, columns, &self.yw, div, out, row),
                4 => integer_kernel::<4>(src, columns, &self.yw, div, out, row),
                5 => integer_kernel::<5>(src, columns, &self.yw, div, out, row),
                6 => integer_kernel::<6>(src, columns, &self.yw, div, out, row),
                7 => integer_kernel::<7>(src, columns, &self.yw, div, out, row),
                8 => integer_kernel::<8>(src, columns, &self.yw, div, out, row),
                _ => integer_kernel_any(src, columns, &self.yw, div, out, row),
            },
            Plan::Float => float_kernel(src, &self.xw, &self.yw, out),
        }
    }
}

/// The floating-point kernel, for sources of more than 2^23 pixels.
fn float_kernel(src: &RgbImage, xw: &AxisWeights, yw: &AxisWeights, out: &mut RgbImage) {
    // The vertical sums are integers up to 255 * src_height: exact in f32 below 2^24.
    if 255 * u64::from(src.height()) < 1 << 24 {
        area_kernel::<f32>(src, xw, yw, out);
    } else {
        area_kernel::<f64>(src, xw, yw, out);
    }
}

/// Exact `floor((n + half) / total)` for `n <= 255 · total` by one multiply and shift:
/// with `2^shift >= 256 · total²` and `magic = ceil(2^shift / total) = (2^shift + e) / total`
/// (`0 <= e < total`), `n' · magic / 2^shift = n' / total + n' · e / (total · 2^shift)` and the
/// second term is below `1 / total` for every `n' = n + half < 256 · total`, so the floor is
/// the quotient's. The product stays below 2^64 while `shift <= 55`, i.e. for `total <= 2^23`.
#[derive(Debug, Clone, Copy)]
struct Divider {
    half: u64,
    magic: u64,
    shift: u32,
}

impl Divider {
    fn new(total: u64) -> Option<Self> {
        if total == 0 || total > 1 << 23 {
            return None;
        }
        // Smallest shift with 2^shift >= 256 · total².
        let need = 256 * total * total;
        let shift = 64 - (need - 1).leading_zeros();
        let magic = (1u64 << shift).div_ceil(total);
        Some(Self { half: total / 2, magic, shift })
    }

    #[inline(always)]
    fn mean(&self, sum: u32) -> u8 {
        (((u64::from(sum) + self.half) * self.magic) >> self.shift) as u8
    }
}

/// The integer kernel: per output row, the covered source rows are accumulated in `u32`
/// (at most `255 · src_height`; contiguous, vectorises), then every output pixel takes
/// exactly `T` column taps (padded with zero weights: constant trip counts, no per-pixel
/// slices), and the exact rounded mean is a multiply and a shift ([`Divider`]). Sums are
/// at most `255 · 2^23 < 2^32`. The same result as [`area_kernel`], which is exact.
fn integer_kernel<const T: usize>(
    src: &RgbImage,
    columns: &ColumnTaps,
    yw: &AxisWeights,
    div: &Divider,
    out: &mut RgbImage,
    vacc: &mut Vec<u32>,
) {
    let sw = src.width() as usize;
    let raw = src.as_raw();
    let src_row_len = sw * 3;
    let dst_row_len = out.width() as usize * 3;
    // The padded taps of the last columns read the T spare zero pixels at the end.
    vacc.clear();
    vacc.resize(src_row_len + 3 * T, 0);
    let columns = columns.first.iter().zip(columns.weights.chunks_exact(T));
    for (oy, out_row) in out.as_raw_mut().chunks_exact_mut(dst_row_len).enumerate() {
        vertical_pass(raw, src_row_len, yw, oy, &mut vacc[..src_row_len]);
        for (px, (&base, w)) in out_row.chunks_exact_mut(3).zip(columns.clone()) {
            let Ok(w) = <&[u32; T]>::try_from(w) else { continue };
            let v = &vacc[base..base + 3 * T];
            let (mut r, mut g, mut b) = (0u32, 0u32, 0u32);
            for t in 0..T {
                r += w[t] * v[3 * t];
                g += w[t] * v[3 * t + 1];
                b += w[t] * v[3 * t + 2];
            }
            px[0] = div.mean(r);
            px[1] = div.mean(g);
            px[2] = div.mean(b);
        }
    }
}

/// Integer factors: output pixel `(x, y)` is the rounded mean of the `fx × fy` block at
/// `(x·fx, y·fy)`. Every coverage weight of the general kernels is then the same (`w` along
/// x, `h` along y), so their mean `floor((w·h·S + ⌊w·h·F/2⌋) / (w·h·F))` of a block sum `S`
/// over `F = fx·fy` pixels equals `floor((S + ⌊F/2⌋) / F)` (both round up exactly when
/// `S mod F ≥ ⌈F/2⌉`): the same bytes, from plain sums — no multiplies.
///
/// Per output row the `fy` source rows are summed as they are laid out, in `u16` lanes
/// while `255 · fy` fits (`fy ≤ 257`, every native working size), else in `u32`; then each
/// output pixel adds its `fx` column sums (a constant trip count for `fx ≤ 10`). The loops
/// are plain Rust compiled twice, for the baseline CPU and with AVX2 (16 lanes of `u16`
/// adds), and the best one this CPU runs is chosen at run time; both compute the same
/// integers.
///
/// Measured (`cargo bench -p vrm_core --bench resize_crates`): see that bench's header
/// for this kernel against the general one and `fast_image_resize`.
#[allow(unsafe_code)]
fn block_kernel(src: &RgbImage, fx: usize, fy: usize, div: &Divider, out: &mut RgbImage, acc: &mut Vec<u32>) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has the feature the function is compiled for.
            unsafe { block_kernel_avx2(src, fx, fy, div, out, acc) };
            return;
        }
    }
    block_kernel_portable(src, fx, fy, div, out, acc);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn block_kernel_avx2(src: &RgbImage, fx: usize, fy: usize, div: &Divider, out: &mut RgbImage, acc: &mut Vec<u32>) {
    block_kernel_portable(src, fx, fy, div, out, acc);
}

#[inline(always)]
fn block_kernel_portable(src: &RgbImage, fx: usize, fy: usize, div: &Divider, out: &mut RgbImage, acc: &mut Vec<u32>) {
    let row_len = src.width() as usize * 3;
    if fy <= 257 {
        // `u16` lanes: the buffer of `u32` holds two per element.
        acc.clear();
        acc.resize(row_len.div_ceil(2), 0);
        let lanes: &mut [u16] = bytemuck::cast_slice_mut(acc.as_mut_slice());
        block_rows(src, fx, fy, div, out, &mut lanes[..row_len]);
    } else {
        acc.clear();
        acc.resize(row_len, 0);
        block_rows(src, fx, fy, div, out, acc.as_mut_slice());
    }
}

/// A column-sum lane of [`block_rows`]: `u16` or `u32`.
trait Lane: Copy + Into<u32> {
    fn from_u8(v: u8) -> Self;
    fn add_u8(self, v: u8) -> Self;
}

impl Lane for u16 {
    #[inline(always)]
    fn from_u8(v: u8) -> Self {
        u16::from(v)
    }
    #[inline(always)]
    fn add_u8(self, v: u8) -> Self {
        self.wrapping_add(u16::from(v))
    }
}

impl Lane for u32 {
    #[inline(always)]
    fn from_u8(v: u8) -> Self {
        u32::from(v)
    }
    #[inline(always)]
    fn add_u8(self, v: u8) -> Self {
        self.wrapping_add(u32::from(v))
    }
}

/// The block kernel over lanes `L` (`acc` is one source row long; column sums of at most
/// `255 · fy`, which the caller chose `L` to hold).
#[inline(always)]
fn block_rows<L: Lane>(src: &RgbImage, fx: usize, fy: usize, div: &Divider, out: &mut RgbImage, acc: &mut [L]) {
    let row_len = acc.len();
    let dst_row_len = out.width() as usize * 3;
    let raw = src.as_raw();
    for (oy, out_row) in out.as_raw_mut().chunks_exact_mut(dst_row_len).enumerate() {
        let rows = &raw[oy * fy * row_len..(oy + 1) * fy * row_len];
        let mut rows = rows.chunks_exact(row_len);
        if let Some(first) = rows.next() {
            for (a, &p) in acc.iter_mut().zip(first) {
                *a = L::from_u8(p);
            }
        }
        for row in rows {
            for (a, &p) in acc.iter_mut().zip(row) {
                *a = a.add_u8(p);
            }
        }
        match fx {
            1 => block_columns::<L, 1>(acc, div, out_row),
            2 => block_columns::<L, 2>(acc, div, out_row),
            3 => block_columns::<L, 3>(acc, div, out_row),
            4 => block_columns::<L, 4>(acc, div, out_row),
            5 => block_columns::<L, 5>(acc, div, out_row),
            6 => block_columns::<L, 6>(acc, div, out_row),
            7 => block_columns::<L, 7>(acc, div, out_row),
            8 => block_columns::<L, 8>(acc, div, out_row),
            9 => block_columns::<L, 9>(acc, div, out_row),
            10 => block_columns::<L, 10>(acc, div, out_row),
            _ => block_columns_any(acc, fx, div, out_row),
        }
    }
}

/// One output row from its column sums: each pixel the rounded mean of `FX` pixels' sums.
#[inline(always)]
fn block_columns<L: Lane, const FX: usize>(acc: &[L], div: &Divider, out_row: &mut [u8]) {
    for (px, block) in out_row.chunks_exact_mut(3).zip(acc.chunks_exact(3 * FX)) {
        let (mut r, mut g, mut b) = (0u32, 0u32, 0u32);
        for t in 0..FX {
            r += block[3 * t].into();
            g += block[3 * t + 1].into();
            b += block[3 * t + 2].into();
        }
        px[0] = div.mean(r);
        px[1] = div.mean(g);
        px[2] = div.mean(b);
    }
}

/// [`block_columns`] for any factor.
#[inline(always)]
fn block_columns_any<L: Lane>(acc: &[L], fx: usize, div: &Divider, out_row: &mut [u8]) {
    for (px, block) in out_row.chunks_exact_mut(3).zip(acc.chunks_exact(3 * fx)) {
        let (mut r, mut g, mut b) = (0u32, 0u32, 0u32);
        for p in block.chunks_exact(3) {
            r += p[0].into();
            g += p[1].into();
            b += p[2].into();
        }
        px[0] = div.mean(r);
        px[1] = div.mean(g);
        px[2] = div.mean(b);
    }
}

/// Output row `oy`'s vertical sums: `acc = Σ_k wy_k · source row (j0 + k)`, at most
/// `255 · src_height` (contiguous; vectorises).
#[inline(always)]
fn vertical_pass(raw: &[u8], src_row_len: usize, yw: &AxisWeights, oy: usize, acc: &mut [u32]) {
    let (j0, wys) = yw.taps(oy);
    for (k, &wy) in wys.iter().enumerate() {
        let row = &raw[(j0 + k) * src_row_len..(j0 + k + 1) * src_row_len];
        if k == 0 {
            for (a, &p) in acc.iter_mut().zip(row) {
                *a = wy * u32::from(p);
            }
        } else {
            for (a, &p) in acc.iter_mut().zip(row) {
                *a += wy * u32::from(p);
            }
        }
    }
}

/// [`integer_kernel`] for any number of column taps (downscaling by more than 8).
fn integer_kernel_any(
    src: &RgbImage,
    columns: &ColumnTaps,
    yw: &AxisWeights,
    div: &Divider,
    out: &mut RgbImage,
    vacc: &mut Vec<u32>,
) {
    let taps = columns.taps;
    let src_row_len = src.width() as usize * 3;
    let dst_row_len = out.width() as usize * 3;
    vacc.clear();
    vacc.resize(src_row_len + 3 * taps, 0);
    for (oy, out_row) in out.as_raw_mut().chunks_exact_mut(dst_row_len).enumerate() {
        vertical_pass(src.as_raw(), src_row_len, yw, oy, &mut vacc[..src_row_len]);
        for (px, (&base, w)) in
            out_row.chunks_exact_mut(3).zip(columns.first.iter().zip(columns.weights.chunks_exact(taps)))
        {
            let mut sum = [0u32; 3];
            for (p, &wt) in vacc[base..base + 3 * taps].chunks_exact(3).zip(w) {
                for c in 0..3 {
                    sum[c] += wt * p[c];
                }
            }
            for c in 0..3 {
                px[c] = div.mean(sum[c]);
            }
        }
    }
}

/// Accumulator of the vertical pass: holds integers exactly (see [`resize_area`]).
trait Acc: Copy + Default + std::ops::AddAssign + std::ops::Mul<Output = Self> + Into<f64> {
    fn from_u8(v: u8) -> Self;
    fn from_weight(w: u32) -> Self;
}

impl Acc for f32 {
    fn from_u8(v: u8) -> Self {
        f32::from(v)
    }
    fn from_weight(w: u32) -> Self {
        w as f32
    }
}

impl Acc for f64 {
    fn from_u8(v: u8) -> Self {
        f64::from(v)
    }
    fn from_weight(w: u32) -> Self {
        f64::from(w)
    }
}

/// Per output row: a vertical pass accumulates the covered source rows (contiguous,
/// vectorises), then a horizontal pass applies the column weights in f64. Every value is
/// an integer held exactly (vertical sums below 2^24 in f32, or f64; horizontal sums at
/// most 255 * src_width * src_height, below 2^53), so the result equals the exact
/// integer computation.
fn area_kernel<A: Acc>(src: &RgbImage, xw: &AxisWeights, yw: &AxisWeights, out: &mut RgbImage) {
    let (sw, sh) = (src.width(), src.height());
    let total = f64::from(sw) * f64::from(sh);
    let half = (u64::from(sw) * u64::from(sh) / 2) as f64;
    let raw = src.as_raw();
    let src_row_len = sw as usize * 3;
    let dst_row_len = out.width() as usize * 3;
    let mut vacc = vec![A::default(); src_row_len];
    for (oy, out_row) in out.as_raw_mut().chunks_exact_mut(dst_row_len).enumerate() {
        let (j0, wys) = yw.taps(oy);
        for (k, &wy) in wys.iter().enumerate() {
            let j = j0 + k;
            let row = &raw[j * src_row_len..(j + 1) * src_row_len];
            let wy = A::from_weight(wy);
            if k == 0 {
                for (a, &p) in vacc.iter_mut().zip(row) {
                    *a = wy * A::from_u8(p);
                }
            } else {
                for (a, &p) in vacc.iter_mut().zip(row) {
                    *a += wy * A::from_u8(p);
                }
            }
        }
        for (ox, px) in out_row.chunks_exact_mut(3).enumerate() {
            let (i0, wxs) = xw.taps(ox);
            let taps = &vacc[i0 * 3..(i0 + wxs.len()) * 3];
            let (mut r, mut g, mut b) = (0f64, 0f64, 0f64);
            for (p, &w) in taps.chunks_exact(3).zip(wxs) {
                let w = f64::from(w);
                r += w * p[0].into();
                g += w * p[1].into();
                b += w * p[2].into();
            }
            px[0] = rounded_mean(r, half, total);
            px[1] = rounded_mean(g, half, total);
            px[2] = rounded_mean(b, half, total);
        }
    }
}

/// `floor((sum + half) / total)` for an integral `sum <= 255 * total` and
/// `half = floor(total / 2)`: round to nearest, halves up. One f64 division is exact
/// here: the operands are integers below 2^53, an integral quotient is represented
/// exactly, and a non-integral one is at least `1 / total` away from the next integer,
/// far more than the division's rounding error.
fn rounded_mean(sum: f64, half: f64, total: f64) -> u8 {
    ((sum + half) / total) as u8
}

/// How a resized mask pixel is decided from the source pixels it covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaskResize {
    /// Set when any covered source pixel (coverage > 0) is set. Conservative for
    /// obstacles: a downscaled obstacle never loses a collision. The default.
    #[default]
    Any,
    /// Set when set source pixels cover at least half of the destination pixel's area
    /// (ties set).
    Majority,
}

/// Resizes a mask to `width × height` with the same coverage geometry as
/// [`resize_area`], deciding each pixel by `rule`. Equal sizes return a copy; an empty
/// source gives an empty (all false) mask of the requested size.
#[must_use]
pub fn resize_mask(src: &BitMask, width: u32, height: u32, rule: MaskResize) -> BitMask {
    let (sw, sh) = (src.width(), src.height());
    if sw == width && sh == height {
        return src.clone();
    }
    let mut words = vec![0u64; width.div_ceil(64) as usize * height as usize];
    if sw == 0 || sh == 0 || width == 0 || height == 0 {
        return BitMask::new(width, height);
    }
    let xw = AxisWeights::new(sw, width);
    let yw = AxisWeights::new(sh, height);
    let total = u64::from(sw) * u64::from(sh);
    let wpr = width.div_ceil(64) as usize;
    for oy in 0..height as usize {
        let (j0, wys) = yw.taps(oy);
        for ox in 0..width as usize {
            let (i0, wxs) = xw.taps(ox);
            let mut area = 0u64;
            for (dy, &wy) in wys.iter().enumerate() {
                let y = (j0 + dy) as u32;
                for (dx, &wx) in wxs.iter().enumerate() {
                    if wx > 0 && wy > 0 && src.get((i0 + dx) as u32, y) {
                        area += u64::from(wx) * u64::from(wy);
                    }
                }
            }
            let set = match rule {
                MaskResize::Any => area > 0,
                MaskResize::Majority => 2 * area >= total,
            };
            if set {
                words[oy * wpr + ox / 64] |= 1 << (ox % 64);
            }
        }
    }
    // Filled in place: `words` was laid out for exactly this size.
    let mut mask = BitMask::new(width, height);
    mask.words_mut().copy_from_slice(&words);
    mask
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gray(width: u32, height: u32, values: &[u8]) -> RgbImage {
        let data = values.iter().flat_map(|&v| [v, v, v]).collect();
        RgbImage::from_raw(width, height, data).unwrap()
    }

    fn values(img: &RgbImage) -> Vec<u8> {
        img.as_raw().chunks_exact(3).map(|p| p[0]).collect()
    }

    #[test]
    fn axis_weights_by_hand() {
        // 3 -> 2: output 0 covers [0, 1.5): p0 fully, p1 half; in units of 1/2 pixel: 2, 1.
        let w = AxisWeights::new(3, 2);
        assert_eq!(w.taps(0), (0, &[2, 1][..]));
        assert_eq!(w.taps(1), (1, &[1, 2][..]));
        // 2 -> 3: output pixel 1 covers [2/3, 4/3): a third of p0 and a third of p1.
        let w = AxisWeights::new(2, 3);
        assert_eq!(w.taps(0), (0, &[2][..]));
        assert_eq!(w.taps(1), (0, &[1, 1][..]));
        assert_eq!(w.taps(2), (1, &[2][..]));
    }

    #[test]
    fn downscale_4x4_to_2x2_block_means() {
        #[rustfmt::skip]
        let img = gray(4, 4, &[
            0, 4, 10, 20,
            8, 12, 30, 40,
            100, 100, 1, 2,
            100, 100, 3, 5,
        ]);
        let out = resize_area(&img, 2, 2);
        // (0+4+8+12)/4 = 6, (10+20+30+40)/4 = 25, 100, (1+2+3+5)/4 = 2.75 -> 3.
        assert_eq!(values(&out), vec![6, 25, 100, 3]);
        // Channels are independent.
        let mut rgb = RgbImage::new(4, 4);
        for y in 0..4 {
            for x in 0..4 {
                rgb.put(x, y, [x as u8 * 10, y as u8 * 20, 7]);
            }
        }
        let out = resize_area(&rgb, 2, 2);
        assert_eq!(out.get(0, 0), Some([5, 10, 7]));
        assert_eq!(out.get(1, 1), Some([25, 50, 7]));
    }

    #[test]
    fn downscale_3x3_to_2x2_fractional_coverage() {
        // Output (0,0) covers [0,1.5)^2: weights 1, .5 per axis -> p00*1 + p01*.5 + p10*.5 +
        // p11*.25 over area 2.25, i.e. (4 p00 + 2 p01 + 2 p10 + p11) / 9.
        #[rustfmt::skip]
        let img = gray(3, 3, &[
            90, 0, 9,
            0, 0, 0,
            18, 0, 180,
        ]);
        let out = resize_area(&img, 2, 2);
        // (4*90)/9 = 40; (4*9)/9 = 4; (4*18)/9 = 8; (4*180)/9 = 80.
        assert_eq!(values(&out), vec![40, 4, 8, 80]);
        // The centre pixel contributes a quarter of its area to every output: 1/9 weight.
        let img = gray(3, 3, &[0, 0, 0, 0, 90, 0, 0, 0, 0]);
        assert_eq!(values(&resize_area(&img, 2, 2)), vec![10, 10, 10, 10]);
        // Edge-middle pixel: weight 2/9 in the two outputs it touches.
        let img = gray(3, 3, &[0, 90, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(values(&resize_area(&img, 2, 2)), vec![20, 20, 0, 0]);
        // A corner pixel lies under one output only, with weight 4/9.
        let img = gray(3, 3, &[0, 0, 0, 0, 0, 0, 0, 0, 81]);
        assert_eq!(values(&resize_area(&img, 2, 2)), vec![0, 0, 0, 36]);
        // Rounding: halves round up, (4 + 5) / 2 = 4.5 -> 5.
        let img = gray(2, 1, &[4, 5]);
        assert_eq!(values(&resize_area(&img, 1, 1)), vec![5]);
    }

    #[test]
    fn identity_and_constant_images() {
        let mut img = RgbImage::new(5, 3);
        for (i, b) in img.as_raw_mut().iter_mut().enumerate() {
            *b = (i * 37 % 256) as u8;
        }
        assert_eq!(resize_area(&img, 5, 3), img);
        let flat = RgbImage::filled(37, 23, [12, 200, 99]);
        assert_eq!(resize_area(&flat, 10, 7), RgbImage::filled(10, 7, [12, 200, 99]));
        assert_eq!(resize_area(&flat, 100, 51), RgbImage::filled(100, 51, [12, 200, 99]));
    }

    #[test]
    fn upscaling_replicates_and_blends() {
        let img = gray(2, 2, &[10, 20, 30, 40]);
        assert_eq!(
            values(&resize_area(&img, 4, 4)),
            vec![10, 10, 20, 20, 10, 10, 20, 20, 30, 30, 40, 40, 30, 30, 40, 40]
        );
        let img = gray(2, 1, &[10, 21]);
        // 2 -> 3: p0, (p0 + p1)/2 = 15.5 -> 16, p1.
        assert_eq!(values(&resize_area(&img, 3, 1)), vec![10, 16, 21]);
        // Mixed: downscale x (4 -> 2), upscale y (1 -> 2).
        let img = gray(4, 1, &[0, 10, 20, 40]);
        assert_eq!(values(&resize_area(&img, 2, 2)), vec![5, 30, 5, 30]);
    }

    #[test]
    fn empty_sizes() {
        assert_eq!(resize_area(&RgbImage::new(0, 0), 2, 2), RgbImage::new(2, 2));
        assert_eq!(resize_area(&RgbImage::new(3, 3), 0, 4).pixel_count(), 0);
        assert_eq!(resize_mask(&BitMask::new(0, 3), 2, 2, MaskResize::Any), BitMask::new(2, 2));
    }

    #[test]
    fn divider_is_exact() {
        let check = |total: u64, n: u32| {
            let d = Divider::new(total).unwrap();
            assert_eq!(u64::from(d.mean(n)), (u64::from(n) + total / 2) / total, "{n} / {total}");
        };
        for total in 1..=300u64 {
            for n in 0..=(255 * total) as u32 {
                check(total, n);
            }
        }
        // Large totals: the ends, multiples of the total and their neighbours.
        for total in [9216u64, 10_000, 65_536, 307_200, 2_073_600, (1 << 23) - 1, 1 << 23] {
            for q in (0..=255u64).step_by(17).chain([254, 255]) {
                for n in [q * total, q * total + total / 2, (q * total + total / 2).saturating_sub(1), q * total + 1] {
                    if n <= 255 * total {
                        check(total, n as u32);
                    }
                }
            }
        }
        assert!(Divider::new(0).is_none() && Divider::new((1 << 23) + 1).is_none());
    }

    #[test]
    fn integer_kernel_equals_the_float_kernel() {
        // Pseudo-random images through every tap count and ratio class: identity, integer
        // up and down, fractional up (96 -> 100) and down, mixed axes.
        let mut seed = 0x1234_5678_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let sizes = [
            (96, 96, 100, 100),
            (100, 100, 96, 96),
            (200, 100, 100, 100),
            (640, 480, 100, 100),
            (7, 5, 3, 2),
            (3, 3, 2, 2),
            (2, 2, 7, 9),
            (13, 1, 5, 4),
            (50, 50, 100, 100),
            (101, 99, 100, 100),
            (333, 20, 100, 7),
            (1000, 30, 47, 10),
            (640, 480, 64, 64),
            // Integer factors (the block kernel): native working sizes and mixed axes.
            (640, 480, 128, 96),
            (1280, 720, 128, 72),
            (256, 192, 128, 96),
            (12, 9, 4, 9),
            (12, 9, 12, 3),
            (30, 20, 1, 1),
            // Column sums in u16 up to their limit (257 rows of 255), and in u32 beyond.
            (6, 514, 2, 2),
            (4, 600, 2, 1),
        ];
        for (sw, sh, w, h) in &sizes[sizes.len() - 8..] {
            let r = AreaResizer::new(*sw, *sh, *w, *h);
            assert!(matches!(r.plan, Plan::Block { .. }), "{sw}x{sh} -> {w}x{h} takes the block kernel");
        }
        for (sw, sh, w, h) in sizes {
            let data = (0..sw * sh * 3).map(|_| (next() >> 24) as u8).collect();
            let img = RgbImage::from_raw(sw, sh, data).unwrap();
            let mut want = RgbImage::new(w, h);
            float_kernel(&img, &AxisWeights::new(sw, w), &AxisWeights::new(sh, h), &mut want);
            assert_eq!(resize_area(&img, w, h), want, "{sw}x{sh} -> {w}x{h}");
            // Extremes: all 255 (the largest sums) and all 0.
            let white = RgbImage::filled(sw, sh, [255, 255, 255]);
            assert_eq!(resize_area(&white, w, h), RgbImage::filled(w, h, [255, 255, 255]));
            // The baseline build of the block kernel gives the bytes of the one this CPU runs.
            if let Plan::Block { fx, fy, div } = AreaResizer::new(sw, sh, w, h).plan {
                let mut portable = RgbImage::new(w, h);
                block_kernel_portable(&img, fx, fy, &div, &mut portable, &mut Vec::new());
                assert_eq!(portable, want, "{sw}x{sh} -> {w}x{h}, baseline block kernel");
            }
        }
    }

    #[test]
    fn mask_resize_any_and_majority() {
        // 4x4 -> 2x2: top-left block has 1 of 4 set, top-right 2 of 4, bottom-left 3, none.
        let m = BitMask::from_fn(4, 4, |x, y| matches!((x, y), (0, 0) | (2, 0) | (3, 0) | (0, 2) | (1, 2) | (0, 3)));
        let any = resize_mask(&m, 2, 2, MaskResize::Any);
        assert_eq!(any, BitMask::from_fn(2, 2, |x, y| !(x == 1 && y == 1)));
        let maj = resize_mask(&m, 2, 2, MaskResize::Majority);
        assert_eq!(maj, BitMask::from_fn(2, 2, |x, y| (x, y) == (1, 0) || (x, y) == (0, 1)));
        // 3x3 -> 2x2 with only the centre set: it touches all four outputs (any), but covers
        // only 1/9 of each (majority: none).
        let c = BitMask::from_fn(3, 3, |x, y| x == 1 && y == 1);
        assert_eq!(resize_mask(&c, 2, 2, MaskResize::Any).count(), 4);
        assert_eq!(resize_mask(&c, 2, 2, MaskResize::Majority).count(), 0);
        // Upscaling a mask replicates it; identity is a copy; word boundaries are handled.
        let s = BitMask::from_fn(50, 2, |x, y| (x + y) % 2 == 0);
        let big = resize_mask(&s, 100, 4, MaskResize::Majority);
        assert_eq!(big, BitMask::from_fn(100, 4, |x, y| (x / 2 + y / 2) % 2 == 0));
        assert_eq!(resize_mask(&s, 50, 2, MaskResize::Any), s);
    }
}

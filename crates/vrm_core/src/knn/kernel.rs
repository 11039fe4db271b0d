//! The reviewed SIMD micro-kernels of the exact k-NN (the only `unsafe` of `vrm_core`).
//!
//! A micro-kernel computes `C[MR×NR] += Σ_k A[k][r] · B[k][c]` on *packed* panels:
//! `ap` holds `kc` groups of `MR` values (the `MR` rows' `k`-th coordinates), `bp` holds
//! `kc` groups of `NR` values, `c` is a row-major tile with leading dimension `ldc`.
//! Each element of `C` is one sequential fused multiply-add chain over `k` (the kernel
//! loads `C`, chains, stores), so a dot product's value does not depend on the tiling: it
//! is the same chain as `norm_sq` of the same ISA. That makes the distance of a pair
//! bit-identical whatever block it is computed in (rebuild = incremental insertion, and
//! a duplicate point is at distance exactly 0).
//!
//! Variants, chosen at run time by [`Isa::detect`]:
//! - [`Isa::Avx512`]: 8×32 tile, 16 `zmm` accumulators, `vfmadd` (AVX-512F).
//! - [`Isa::Avx2`]: 6×16 tile, 12 `ymm` accumulators, `vfmadd` (AVX2 + FMA).
//! - [`Isa::Portable`]: 4×16 tile of fixed-size arrays, plain `a * b + c` (no fusion), that
//!   the compiler vectorises for the baseline target.
#![allow(unsafe_code)]

/// Which micro-kernel the exact k-NN runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Isa {
    /// Safe Rust on fixed-size arrays; any target.
    Portable,
    /// x86-64 AVX2 + FMA intrinsics.
    Avx2,
    /// x86-64 AVX-512F intrinsics.
    Avx512,
}

impl Isa {
    /// The best kernel this CPU runs.
    #[must_use]
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Self::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                return Self::Avx2;
            }
        }
        Self::Portable
    }

    /// True when this CPU can run the kernel.
    #[must_use]
    pub fn is_available(self) -> bool {
        match self {
            Self::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Rows of the micro-tile.
    #[must_use]
    pub const fn mr(self) -> usize {
        match self {
            Self::Portable => PORTABLE_MR,
            Self::Avx2 => 6,
            Self::Avx512 => 8,
        }
    }

    /// Columns of the micro-tile.
    #[must_use]
    pub const fn nr(self) -> usize {
        match self {
            Self::Portable => PORTABLE_NR,
            Self::Avx2 => 16,
            Self::Avx512 => 32,
        }
    }

    /// Short name (for benchmarks and logs).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Portable => "portable",
            Self::Avx2 => "avx2+fma",
            Self::Avx512 => "avx512f",
        }
    }
}

const PORTABLE_MR: usize = 4;
const PORTABLE_NR: usize = 16;

/// `C[mr×nr] += A·Bᵀ` on packed panels with the given ISA.
///
/// `ap.len() >= kc * mr`, `bp.len() >= kc * nr`, `c.len() >= (mr - 1) * ldc + nr`,
/// `ldc >= nr` are checked (panics on violation: a bug of the caller, never data).
/// An unavailable ISA falls back to the portable kernel.
#[inline]
pub(crate) fn micro(isa: Isa, kc: usize, ap: &[f32], bp: &[f32], c: &mut [f32], ldc: usize) {
    let (mr, nr) = (isa.mr(), isa.nr());
    assert!(ap.len() >= kc * mr && bp.len() >= kc * nr, "packed panel too short");
    assert!(ldc >= nr && c.len() >= (mr - 1) * ldc + nr, "C tile too short");
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 if std::arch::is_x86_feature_detected!("avx512f") => {
            // SAFETY: the CPU supports AVX-512F (checked just above; the detection result
            // is cached by std), and the slice lengths were checked against the kernel's
            // reads and writes.
            unsafe { x86::micro_avx512(kc, ap.as_ptr(), bp.as_ptr(), c.as_mut_ptr(), ldc) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") => {
            // SAFETY: AVX2 and FMA are supported (checked above); lengths checked above.
            unsafe { x86::micro_avx2(kc, ap.as_ptr(), bp.as_ptr(), c.as_mut_ptr(), ldc) }
        }
        _ => micro_portable(kc, ap, bp, c, ldc),
    }
}

/// `‖a‖²` as the same multiply-add chain the ISA's micro-kernel uses for a dot product.
pub(crate) fn norm_sq(isa: Isa, a: &[f32]) -> f32 {
    norm_sq_from(isa, a, 0.0)
}

/// The chain of [`norm_sq`] continued from `acc`.
pub(crate) fn norm_sq_from(isa: Isa, a: &[f32], acc: f32) -> f32 {
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 | Isa::Avx2 if std::arch::is_x86_feature_detected!("fma") => {
            // SAFETY: FMA is supported (checked above); the function only reads `a`.
            unsafe { x86::norm_sq_fma(a, acc) }
        }
        _ => {
            let mut acc = acc;
            for &x in a {
                acc += x * x;
            }
            acc
        }
    }
}

/// Dot products of `x` with several rows, as the same chain the micro-kernel uses
/// (used by the direct, unblocked paths: queries and tests).
pub(crate) fn dot(isa: Isa, a: &[f32], b: &[f32]) -> f32 {
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 | Isa::Avx2 if std::arch::is_x86_feature_detected!("fma") => {
            // SAFETY: FMA is supported (checked above); the function only reads both slices.
            unsafe { x86::dot_fma(a, b) }
        }
        _ => {
            let mut acc = 0.0f32;
            for (&x, &y) in a.iter().zip(b) {
                acc += x * y;
            }
            acc
        }
    }
}

/// Rows per panel of [`pack_lanes`] / [`dot_lanes`].
pub(crate) const LANES: usize = 16;

/// `rows` (each `dim` long) interleaved in panels of [`LANES`] rows: panel `p` holds
/// coordinate `t` of its rows at `[p·dim·LANES + t·LANES ..][..LANES]`; missing rows of
/// the last panel are zeros.
pub(crate) fn pack_lanes(rows: &[&[f32]], dim: usize) -> Vec<f32> {
    let panels = rows.len().div_ceil(LANES);
    let mut packed = vec![0.0f32; panels * dim * LANES];
    for (r, row) in rows.iter().enumerate() {
        let base = (r / LANES) * dim * LANES + r % LANES;
        for (t, &v) in row.iter().take(dim).enumerate() {
            packed[base + t * LANES] = v;
        }
    }
    packed
}

/// Old rows [`dot_lanes`] reads at once (each packed value loaded serves all of them).
pub(crate) const LANE_ROWS: usize = 4;

/// The dot products of each of `rows` (at most [`LANE_ROWS`], each `dim` long) with
/// every row packed by [`pack_lanes`]: `out[r·stride + p]` for row `r` and packed row
/// `p`, where `stride` is every lane of every panel. Each is the same chain as
/// [`dot`]`(isa, rows[r], packed row p)`, so each pair's value is the blocked kernel's.
pub(crate) fn dot_lanes(isa: Isa, rows: &[&[f32]], packed: &[f32], out: &mut [f32]) {
    let Some(dim) = rows.first().map(|r| r.len()) else {
        return;
    };
    let panels = packed.len().checked_div(dim * LANES).unwrap_or(0);
    let stride = panels * LANES;
    let packed = &packed[..panels * dim * LANES];
    let rows = &rows[..rows.len().min(LANE_ROWS)];
    let out = &mut out[..rows.len() * stride];
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma") => {
            match <&[&[f32]; LANE_ROWS]>::try_from(rows) {
                Ok(four) if four.iter().all(|r| r.len() == dim) => {
                    let panels_ptr = packed.as_ptr();
                    let row_ptrs = four.map(<[f32]>::as_ptr);
                    // SAFETY: AVX-512F and FMA are supported (checked above); each row has
                    // `dim` values, `packed` has `panels` panels of `dim × LANES` (sliced
                    // above) and `out` has `LANE_ROWS × stride` values with `stride =
                    // panels × LANES` (sliced above): the kernel's reads and writes.
                    unsafe { x86::dot_lanes4_avx512(row_ptrs, dim, panels_ptr, panels, out.as_mut_ptr(), stride) }
                }
                // SAFETY: as above; the function only indexes the slices it is given.
                _ => unsafe { x86::dot_lanes_avx512(rows, packed, out) },
            }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 | Isa::Avx2
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") =>
        {
            // SAFETY: AVX2 and FMA are supported (checked above); as above.
            unsafe { x86::dot_lanes_avx2(rows, packed, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 | Isa::Avx2 if std::arch::is_x86_feature_detected!("fma") => {
            // SAFETY: FMA is supported (checked above); as above.
            unsafe { x86::dot_lanes_fma(rows, packed, out) }
        }
        _ => dot_lanes_body(rows, packed, out, |x, y, acc| acc + x * y),
    }
}

/// [`dot_lanes`] with the chain step `step(row_t, packed_t, acc)`: [`LANE_ROWS`] rows
/// against two panels at a time (their 2·16 chains each), then the last panel; fewer
/// rows one by one.
#[inline(always)]
fn dot_lanes_body(rows: &[&[f32]], packed: &[f32], out: &mut [f32], step: impl Fn(f32, f32, f32) -> f32 + Copy) {
    let dim = rows.first().map_or(0, |r| r.len());
    let width = dim * LANES;
    let stride = packed.len().checked_div(width).unwrap_or(0) * LANES;
    if let Ok(four) = <&[&[f32]; LANE_ROWS]>::try_from(rows) {
        lanes_block::<LANE_ROWS>(four, packed, out, stride, step);
    } else {
        for (r, row) in rows.iter().enumerate() {
            lanes_block::<1>(&[row], packed, &mut out[r * stride..(r + 1) * stride], stride, step);
        }
    }
}

/// `R` rows against every panel, two panels at a time: `2·R` vectors of chains.
#[inline(always)]
fn lanes_block<const R: usize>(
    rows: &[&[f32]; R],
    packed: &[f32],
    out: &mut [f32],
    stride: usize,
    step: impl Fn(f32, f32, f32) -> f32 + Copy,
) {
    let dim = rows[0].len();
    let width = dim * LANES;
    let rows: [&[f32]; R] = std::array::from_fn(|r| &rows[r][..dim.min(rows[r].len())]);
    let mut p = 0;
    while p * width < packed.len() {
        let pair = (p + 1) * width < packed.len();
        let a = &packed[p * width..(p + 1) * width];
        let b = if pair { &packed[(p + 1) * width..(p + 2) * width] } else { a };
        let mut acc = [[[0.0f32; LANES]; 2]; R];
        for (t, (ya, yb)) in a.chunks_exact(LANES).zip(b.chunks_exact(LANES)).enumerate() {
            let ya: &[f32; LANES] = ya.try_into().unwrap_or(&[0.0; LANES]);
            let yb: &[f32; LANES] = yb.try_into().unwrap_or(&[0.0; LANES]);
            for (row, lanes) in rows.iter().zip(acc.iter_mut()) {
                let x = row.get(t).copied().unwrap_or(0.0);
                for l in 0..LANES {
                    lanes[0][l] = step(x, ya[l], lanes[0][l]);
                    lanes[1][l] = step(x, yb[l], lanes[1][l]);
                }
            }
        }
        for (r, lanes) in acc.iter().enumerate() {
            let at = r * stride + p * LANES;
            out[at..at + LANES].copy_from_slice(&lanes[0]);
            if pair {
                out[at + LANES..at + 2 * LANES].copy_from_slice(&lanes[1]);
            }
        }
        p += if pair { 2 } else { 1 };
    }
}

/// `‖a − b‖` computed directly (differences first, 16 f32 partial sums, then f64): the
/// accurate distance used for edge weights, free of the GEMM identity's cancellation.
pub(crate) fn l2_direct(a: &[f32], b: &[f32]) -> f32 {
    l2_sq_direct(a, b).sqrt() as f32
}

/// The square of [`l2_direct`], in f64 (NN-descent's keys, rounded to f32).
pub(crate) fn l2_sq_direct(a: &[f32], b: &[f32]) -> f64 {
    const L: usize = 16;
    let mut acc = [0.0f32; L];
    let (ca, cb) = (a.chunks_exact(L), b.chunks_exact(L));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for t in 0..L {
            let d = x[t] - y[t];
            acc[t] += d * d;
        }
    }
    let mut tail = 0.0f64;
    for (&x, &y) in ra.iter().zip(rb) {
        let d = f64::from(x) - f64::from(y);
        tail += d * d;
    }
    // The same association as the blocked path's direct distance (bit-identical).
    acc.iter().map(|&v| f64::from(v)).sum::<f64>() + tail
}

fn micro_portable(kc: usize, ap: &[f32], bp: &[f32], c: &mut [f32], ldc: usize) {
    const MR: usize = PORTABLE_MR;
    const NR: usize = PORTABLE_NR;
    let mut acc = [[0.0f32; NR]; MR];
    for (r, row) in acc.iter_mut().enumerate() {
        row.copy_from_slice(&c[r * ldc..r * ldc + NR]);
    }
    for (a, b) in ap[..kc * MR].chunks_exact(MR).zip(bp[..kc * NR].chunks_exact(NR)) {
        let a: &[f32; MR] = a.try_into().unwrap_or(&[0.0; MR]);
        let b: &[f32; NR] = b.try_into().unwrap_or(&[0.0; NR]);
        for (row, &ar) in acc.iter_mut().zip(a) {
            for (x, &bc) in row.iter_mut().zip(b) {
                *x += ar * bc;
            }
        }
    }
    for (r, row) in acc.iter().enumerate() {
        c[r * ldc..r * ldc + NR].copy_from_slice(row);
    }
}

// The AVX-512 intrinsics and `target_feature(enable = "avx512f")` are stable since Rust
// 1.89 (the workspace's `rust-version` says 1.85: building the crate needs 1.89).
#[cfg(target_arch = "x86_64")]
#[allow(clippy::incompatible_msrv)]
mod x86 {
    use std::arch::x86_64::{
        __m256, __m512, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_set1_ps, _mm256_storeu_ps, _mm512_fmadd_ps,
        _mm512_loadu_ps, _mm512_set1_ps, _mm512_setzero_ps, _mm512_storeu_ps,
    };

    /// 8×32 AVX-512 micro-kernel.
    ///
    /// # Safety
    /// The CPU supports AVX-512F; `ap` is readable for `kc * 8` floats, `bp` for
    /// `kc * 32`, `c` readable and writable at `r * ldc + 0..32` for `r < 8`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn micro_avx512(kc: usize, ap: *const f32, bp: *const f32, c: *mut f32, ldc: usize) {
        const MR: usize = 8;
        // SAFETY (all blocks below): every offset is inside the ranges stated in the
        // function's contract; unaligned loads and stores are used throughout.
        let mut acc: [[__m512; 2]; MR] = unsafe {
            let mut acc = [[_mm512_set1_ps(0.0); 2]; MR];
            for (r, row) in acc.iter_mut().enumerate() {
                row[0] = _mm512_loadu_ps(c.add(r * ldc));
                row[1] = _mm512_loadu_ps(c.add(r * ldc + 16));
            }
            acc
        };
        for k in 0..kc {
            unsafe {
                let b0 = _mm512_loadu_ps(bp.add(k * 32));
                let b1 = _mm512_loadu_ps(bp.add(k * 32 + 16));
                let a = ap.add(k * MR);
                for (r, row) in acc.iter_mut().enumerate() {
                    let ar = _mm512_set1_ps(*a.add(r));
                    row[0] = _mm512_fmadd_ps(ar, b0, row[0]);
                    row[1] = _mm512_fmadd_ps(ar, b1, row[1]);
                }
            }
        }
        unsafe {
            for (r, row) in acc.iter().enumerate() {
                _mm512_storeu_ps(c.add(r * ldc), row[0]);
                _mm512_storeu_ps(c.add(r * ldc + 16), row[1]);
            }
        }
    }

    /// 6×16 AVX2 + FMA micro-kernel.
    ///
    /// # Safety
    /// The CPU supports AVX2 and FMA; `ap` is readable for `kc * 6` floats, `bp` for
    /// `kc * 16`, `c` readable and writable at `r * ldc + 0..16` for `r < 6`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn micro_avx2(kc: usize, ap: *const f32, bp: *const f32, c: *mut f32, ldc: usize) {
        const MR: usize = 6;
        // SAFETY (all blocks below): offsets within the contract's ranges; unaligned access.
        let mut acc: [[__m256; 2]; MR] = unsafe {
            let mut acc = [[_mm256_set1_ps(0.0); 2]; MR];
            for (r, row) in acc.iter_mut().enumerate() {
                row[0] = _mm256_loadu_ps(c.add(r * ldc));
                row[1] = _mm256_loadu_ps(c.add(r * ldc + 8));
            }
            acc
        };
        for k in 0..kc {
            unsafe {
                let b0 = _mm256_loadu_ps(bp.add(k * 16));
                let b1 = _mm256_loadu_ps(bp.add(k * 16 + 8));
                let a = ap.add(k * MR);
                for (r, row) in acc.iter_mut().enumerate() {
                    let ar = _mm256_set1_ps(*a.add(r));
                    row[0] = _mm256_fmadd_ps(ar, b0, row[0]);
                    row[1] = _mm256_fmadd_ps(ar, b1, row[1]);
                }
            }
        }
        unsafe {
            for (r, row) in acc.iter().enumerate() {
                _mm256_storeu_ps(c.add(r * ldc), row[0]);
                _mm256_storeu_ps(c.add(r * ldc + 8), row[1]);
            }
        }
    }

    /// Sequential fused chain `Σ a_k²` (the micro-kernels' per-element order).
    ///
    /// # Safety
    /// The CPU supports FMA.
    #[target_feature(enable = "fma")]
    pub(super) unsafe fn norm_sq_fma(a: &[f32], acc: f32) -> f32 {
        let mut acc = acc;
        for &x in a {
            acc = x.mul_add(x, acc);
        }
        acc
    }

    /// [`super::dot_lanes`] of four rows on AVX-512: four panels at a time, 16 `zmm`
    /// accumulators (each packed vector loaded once for the four rows, each row value
    /// broadcast once for the four panels), then the remaining panels one by one. Each
    /// lane is the sequential fused chain of [`dot_fma`].
    ///
    /// # Safety
    /// The CPU supports AVX-512F and FMA; `rows[r]` points to `dim` values, `packed` to
    /// `panels · dim · 16` and `out` to `4 · stride` with `stride ≥ panels · 16`.
    #[target_feature(enable = "avx512f,fma")]
    pub(super) unsafe fn dot_lanes4_avx512(
        rows: [*const f32; 4],
        dim: usize,
        packed: *const f32,
        panels: usize,
        out: *mut f32,
        stride: usize,
    ) {
        let width = dim * 16;
        let mut p = 0;
        while p + 4 <= panels {
            let base = packed.add(p * width);
            let mut c = [_mm512_setzero_ps(); 16];
            for t in 0..dim {
                let y = [
                    _mm512_loadu_ps(base.add(t * 16)),
                    _mm512_loadu_ps(base.add(width + t * 16)),
                    _mm512_loadu_ps(base.add(2 * width + t * 16)),
                    _mm512_loadu_ps(base.add(3 * width + t * 16)),
                ];
                for r in 0..4 {
                    let x = _mm512_set1_ps(*rows[r].add(t));
                    for q in 0..4 {
                        c[r * 4 + q] = _mm512_fmadd_ps(x, y[q], c[r * 4 + q]);
                    }
                }
            }
            for r in 0..4 {
                for q in 0..4 {
                    _mm512_storeu_ps(out.add(r * stride + (p + q) * 16), c[r * 4 + q]);
                }
            }
            p += 4;
        }
        while p < panels {
            let base = packed.add(p * width);
            let mut c = [_mm512_setzero_ps(); 4];
            for t in 0..dim {
                let y = _mm512_loadu_ps(base.add(t * 16));
                for (acc, row) in c.iter_mut().zip(rows) {
                    *acc = _mm512_fmadd_ps(_mm512_set1_ps(*row.add(t)), y, *acc);
                }
            }
            for (r, acc) in c.iter().enumerate() {
                _mm512_storeu_ps(out.add(r * stride + p * 16), *acc);
            }
            p += 1;
        }
    }

    /// [`super::dot_lanes`]' fused chains, vectorised for AVX-512.
    ///
    /// # Safety
    /// The CPU supports AVX-512F and FMA.
    #[target_feature(enable = "avx512f,fma")]
    pub(super) unsafe fn dot_lanes_avx512(rows: &[&[f32]], packed: &[f32], out: &mut [f32]) {
        super::dot_lanes_body(rows, packed, out, |x, y, acc| x.mul_add(y, acc));
    }

    /// [`super::dot_lanes`]' fused chains, vectorised for AVX2.
    ///
    /// # Safety
    /// The CPU supports AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn dot_lanes_avx2(rows: &[&[f32]], packed: &[f32], out: &mut [f32]) {
        super::dot_lanes_body(rows, packed, out, |x, y, acc| x.mul_add(y, acc));
    }

    /// [`super::dot_lanes`]' fused chains with FMA only.
    ///
    /// # Safety
    /// The CPU supports FMA.
    #[target_feature(enable = "fma")]
    pub(super) unsafe fn dot_lanes_fma(rows: &[&[f32]], packed: &[f32], out: &mut [f32]) {
        super::dot_lanes_body(rows, packed, out, |x, y, acc| x.mul_add(y, acc));
    }

    /// Sequential fused chain `Σ a_k b_k`.
    ///
    /// # Safety
    /// The CPU supports FMA.
    #[target_feature(enable = "fma")]
    pub(super) unsafe fn dot_fma(a: &[f32], b: &[f32]) -> f32 {
        let mut acc = 0.0f32;
        for (&x, &y) in a.iter().zip(b) {
            acc = x.mul_add(y, acc);
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_dots_are_the_single_dots_bit_for_bit() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut value = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % 2001) as f32 / 1000.0 - 1.0
        };
        for isa in [Isa::Portable, Isa::Avx2, Isa::Avx512].into_iter().filter(|i| i.is_available()) {
            for (dim, count) in [(1usize, 1usize), (37, 5), (300, 64), (2000, 70)] {
                let rows: Vec<Vec<f32>> = (0..count).map(|_| (0..dim).map(|_| value()).collect()).collect();
                let refs: Vec<&[f32]> = rows.iter().map(Vec::as_slice).collect();
                let packed = pack_lanes(&refs, dim);
                let stride = count.div_ceil(LANES) * LANES;
                for m in [1, 3, LANE_ROWS] {
                    let olds: Vec<Vec<f32>> = (0..m).map(|_| (0..dim).map(|_| value()).collect()).collect();
                    let old_refs: Vec<&[f32]> = olds.iter().map(Vec::as_slice).collect();
                    let mut out = vec![f32::NAN; m * stride];
                    dot_lanes(isa, &old_refs, &packed, &mut out);
                    for (o, a) in olds.iter().enumerate() {
                        let out = &out[o * stride..(o + 1) * stride];
                        for (r, row) in rows.iter().enumerate() {
                            assert_eq!(
                                out[r].to_bits(),
                                dot(isa, a, row).to_bits(),
                                "{isa:?} dim {dim} {m} rows, {o}·{r}"
                            );
                        }
                        assert!(out[count..].iter().all(|&v| v == 0.0), "padding lanes are zero");
                    }
                }
            }
        }
    }

    fn naive(kc: usize, mr: usize, nr: usize, ap: &[f32], bp: &[f32]) -> Vec<f64> {
        let mut c = vec![0.0f64; mr * nr];
        for k in 0..kc {
            for r in 0..mr {
                for col in 0..nr {
                    c[r * nr + col] += f64::from(ap[k * mr + r]) * f64::from(bp[k * nr + col]);
                }
            }
        }
        c
    }

    #[test]
    fn every_available_kernel_matches_naive_and_its_own_chain() {
        for isa in [Isa::Portable, Isa::Avx2, Isa::Avx512] {
            if !isa.is_available() {
                continue;
            }
            let (mr, nr) = (isa.mr(), isa.nr());
            let kc = 37;
            // Small integers: every product and partial sum is exact in f32.
            let ap: Vec<f32> = (0..kc * mr).map(|i| ((i * 7 + 3) % 11) as f32 - 5.0).collect();
            let bp: Vec<f32> = (0..kc * nr).map(|i| ((i * 5 + 1) % 13) as f32 - 6.0).collect();
            let ldc = nr + 3;
            let mut c = vec![1.0f32; mr * ldc];
            micro(isa, kc, &ap, &bp, &mut c, ldc);
            let want = naive(kc, mr, nr, &ap, &bp);
            for r in 0..mr {
                for col in 0..nr {
                    assert_eq!(f64::from(c[r * ldc + col]), want[r * nr + col] + 1.0, "{isa:?}");
                }
                for pad in nr..ldc {
                    assert_eq!(c[r * ldc + pad], 1.0, "{isa:?} wrote outside the tile");
                }
            }
            // Non-integer data: the tile equals the ISA's sequential chain bit for bit.
            let ap: Vec<f32> = (0..kc * mr).map(|i| (i as f32 * 0.37).sin()).collect();
            let bp: Vec<f32> = (0..kc * nr).map(|i| (i as f32 * 0.11).cos()).collect();
            let mut c = vec![0.0f32; mr * nr];
            micro(isa, kc, &ap, &bp, &mut c, nr);
            for r in 0..mr {
                let a: Vec<f32> = (0..kc).map(|k| ap[k * mr + r]).collect();
                for col in 0..nr {
                    let b: Vec<f32> = (0..kc).map(|k| bp[k * nr + col]).collect();
                    assert_eq!(c[r * nr + col].to_bits(), dot(isa, &a, &b).to_bits(), "{isa:?}");
                }
                assert_eq!(norm_sq(isa, &a).to_bits(), dot(isa, &a, &a).to_bits());
            }
        }
    }
}

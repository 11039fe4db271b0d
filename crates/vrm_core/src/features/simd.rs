//! Generating the rows of a sparse random projection: `k` counter-based hashes per row
//! ([`super::hash`]), the hot loop of [`super::RandomProjection::new`] (`D · k` hashes:
//! 180 M for three 100×100 views and `k = 2000`).
//!
//! The loop is plain Rust that the compiler vectorises; it is compiled a second time
//! with AVX-512 (`vpmullq`, 8 lanes of 64-bit multiplies) and AVX2 enabled, and the best
//! one this CPU runs is chosen at run time. All versions compute the same integers, so
//! the matrix does not depend on the CPU. Calling a `#[target_feature]` function is the
//! only `unsafe` here, after the feature was detected.
#![allow(unsafe_code)]

use super::hash::hash_in_row;

/// Entries looked at per block (one bit each in a `u64`).
const BLOCK: usize = 64;

/// Appends the nonzeros of one row to `out`: for `j in 0..k`, with `m = hash_in_row(key, j)
/// >> 11` (the 53 bits of [`super::hash::uniform`]), entry `j` is nonzero when `m < below`,
/// and negative when moreover `m >= half`; it is pushed as `j << 1 | negative`.
pub(crate) fn sparse_row(key: u64, k: usize, below: u64, half: u64, out: &mut Vec<u32>) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512dq") {
            // SAFETY: the CPU has the features the function is compiled for.
            unsafe { sparse_row_avx512(key, k, below, half, out) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            unsafe { sparse_row_avx2(key, k, below, half, out) };
            return;
        }
    }
    sparse_row_portable(key, k, below, half, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw,avx2,bmi1")]
fn sparse_row_avx512(key: u64, k: usize, below: u64, half: u64, out: &mut Vec<u32>) {
    sparse_row_portable(key, k, below, half, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,bmi1")]
fn sparse_row_avx2(key: u64, k: usize, below: u64, half: u64, out: &mut Vec<u32>) {
    sparse_row_portable(key, k, below, half, out);
}

#[inline(always)]
fn sparse_row_portable(key: u64, k: usize, below: u64, half: u64, out: &mut Vec<u32>) {
    let mut j0 = 0usize;
    let mut m = [0u64; BLOCK];
    while j0 < k {
        let n = BLOCK.min(k - j0);
        for (t, v) in m.iter_mut().enumerate() {
            *v = hash_in_row(key, (j0 + t) as u64) >> 11;
        }
        let mut bits = 0u64;
        for (t, &v) in m.iter().enumerate() {
            bits |= u64::from(v < below) << t;
        }
        if n < BLOCK {
            bits &= (1u64 << n) - 1;
        }
        while bits != 0 {
            let t = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            out.push(((j0 + t) as u32) << 1 | u32::from(m[t] >= half));
        }
        j0 += BLOCK;
    }
}

/// `Σ a_i b_i` in eight lanes summed in a fixed order: the compiler vectorises it at the
/// width the caller is compiled for, and every width gives the same value (no fused
/// multiply-add, the lanes' order fixed here). Inlined into its callers, which compile it
/// again for AVX2 where they choose that at run time.
#[inline(always)]
pub(crate) fn dot_in_lanes<T>(a: &[T], b: &[T]) -> T
where
    T: Copy + Default + std::ops::Add<Output = T> + std::ops::Mul<Output = T>,
{
    let mut lanes = [T::default(); 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let mut tail = T::default();
    for (&x, &y) in ca.remainder().iter().zip(cb.remainder()) {
        tail = tail + x * y;
    }
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            lanes[l] = lanes[l] + x[l] * y[l];
        }
    }
    ((lanes[0] + lanes[4]) + (lanes[1] + lanes[5])) + ((lanes[2] + lanes[6]) + (lanes[3] + lanes[7])) + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::hash::{row_key, uniform};

    #[test]
    fn rows_match_the_scalar_definition() {
        // Thresholds as the projection uses them: p = 1/s, entries negative above p/2.
        for (seed, i, k, s) in
            [(0u64, 0u64, 2000usize, 300.0f64), (7, 12_345, 130, 3.0), (1, 5, 64, 1.0), (3, 9, 1, 2.0)]
        {
            let p = 1.0 / s;
            let below = (p * (1u64 << 53) as f64).ceil() as u64;
            let half = (0.5 * p * (1u64 << 53) as f64).ceil() as u64;
            let mut want = Vec::new();
            for j in 0..k {
                let u = uniform(seed, i, j as u64);
                if u < p {
                    want.push((j as u32) << 1 | u32::from(u >= 0.5 * p));
                }
            }
            let mut got = Vec::new();
            sparse_row(row_key(seed, i), k, below, half, &mut got);
            assert_eq!(got, want, "seed {seed} row {i} k {k} s {s}");
            let mut portable = Vec::new();
            sparse_row_portable(row_key(seed, i), k, below, half, &mut portable);
            assert_eq!(portable, want);
        }
    }
}

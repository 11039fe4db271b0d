//! A locality order of rows for the exact kernel's zero-panel skipping.
//!
//! Foreground images are mostly zero, but a panel of 32 *random* images covers most of
//! the robot's reachable area, so few packed panels are entirely zero. Blocking similar
//! images together (a pose's panel covers little more than one pose's pixels) makes the
//! zero panels — and the zero intersections of two dissimilar panels — frequent.
//!
//! The order is a k-d tree's leaf order on coarse signatures: per group of
//! [`SUB`](super::exact::SUB) coordinates, the row's sum of `|value|`; each node splits at
//! the median of its highest-variance signature coordinate (median positions rounded to
//! multiples of 32, the widest micro-panel, so leaves align with panels), ties by index.
//! It only permutes the blocking; the result of the search is unchanged.

use rayon::prelude::*;

use super::exact::SUB;

const LEAF: usize = 32;

/// Rows of `x` (`n × dim`, row-major) in locality order.
pub(crate) fn locality_order(x: &[f32], n: usize, dim: usize) -> Vec<u32> {
    let mut ids: Vec<u32> = (0..n as u32).collect();
    if n <= LEAF || dim == 0 {
        return ids;
    }
    let g = dim.div_ceil(SUB);
    let mut sig = vec![0.0f32; n * g];
    sig.par_chunks_exact_mut(g).enumerate().for_each(|(i, s)| {
        for (o, chunk) in s.iter_mut().zip(x[i * dim..(i + 1) * dim].chunks(SUB)) {
            *o = chunk.iter().map(|v| v.abs()).sum();
        }
    });
    split(&mut ids, &sig, g);
    ids
}

fn split(ids: &mut [u32], sig: &[f32], g: usize) {
    let len = ids.len();
    if len <= LEAF {
        return;
    }
    // Highest-variance coordinate (f64 moments).
    let mut sum = vec![0.0f64; g];
    let mut sq = vec![0.0f64; g];
    for &i in ids.iter() {
        let row = &sig[i as usize * g..(i as usize + 1) * g];
        for c in 0..g {
            let v = f64::from(row[c]);
            sum[c] += v;
            sq[c] += v * v;
        }
    }
    let mut best = (0usize, -1.0f64);
    for c in 0..g {
        let var = sq[c] - sum[c] * sum[c] / len as f64;
        if var > best.1 {
            best = (c, var);
        }
    }
    if best.1 <= 0.0 {
        return;
    }
    let c = best.0;
    let mid = ((len / 2).div_ceil(LEAF) * LEAF).clamp(1, len - 1);
    let key = |i: &u32| (sig[*i as usize * g + c], *i);
    ids.select_nth_unstable_by(mid, |a, b| {
        let (ka, kb) = (key(a), key(b));
        ka.0.total_cmp(&kb.0).then(ka.1.cmp(&kb.1))
    });
    let (lo, hi) = ids.split_at_mut(mid);
    if len > 4096 {
        rayon::join(|| split(lo, sig, g), || split(hi, sig, g));
    } else {
        split(lo, sig, g);
        split(hi, sig, g);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn is_a_permutation_grouping_similar_rows() {
        // Two kinds of rows (support in the first or the second half), interleaved.
        let (n, dim) = (200, 256);
        let mut x = vec![0.0f32; n * dim];
        for i in 0..n {
            let half = i % 2;
            for c in 0..dim / 2 {
                x[i * dim + half * dim / 2 + c] = 1.0 + (i % 7) as f32;
            }
        }
        let order = locality_order(&x, n, dim);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..n as u32).collect::<Vec<_>>());
        // Runs of one kind: far fewer kind changes than the 199 of the input order.
        let changes = order.windows(2).filter(|w| w[0] % 2 != w[1] % 2).count();
        assert!(changes <= 8, "{changes}");
    }
}

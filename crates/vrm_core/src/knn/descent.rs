//! Approximate k-NN by NN-descent (Dong, Charikar & Li 2011), seeded and deterministic.
//!
//! Each node starts with `k` pseudo-random neighbours (a counter-based hash of the seed);
//! each iteration joins, for every node, its sampled *new* forward and reverse
//! neighbours with each other and with its *old* ones ("a neighbour of a neighbour is
//! likely a neighbour"), offering each computed pair to both ends. It stops after
//! `max_iterations` or when fewer than `delta · n · k` list entries changed. Distances
//! are computed in parallel per chunk of nodes and applied in node order, so the result
//! is the same for every thread count. Distances are computed directly (vectorised,
//! zero sub-chunks skipped), not by the GEMM identity.

use rayon::prelude::*;

use super::exact::Prepared;
use super::topk::{TopK, EMPTY};
use super::{check, pick_isa, ExactOptions, KeyKind, KnnError, KnnGraph};
use crate::features::hash::hash3;
use crate::features::FeatureMatrix;

/// Options of [`nn_descent`].
#[derive(Clone, Debug, PartialEq)]
pub struct NnDescentOptions {
    /// Seed of the initial random lists (default 0).
    pub seed: u64,
    /// Iteration cap (default 12).
    pub max_iterations: usize,
    /// New/old neighbours sampled per node and iteration; 0 (default) means `k`.
    pub sample: usize,
    /// Stop when fewer than `delta · n · k` entries changed in an iteration (default 0.001).
    pub delta: f64,
    /// Kernel options for the distances (the same squared-L2 expression as `exact_l2`).
    pub exact: ExactOptions,
}

impl Default for NnDescentOptions {
    fn default() -> Self {
        Self { seed: 0, max_iterations: 12, sample: 0, delta: 0.001, exact: ExactOptions::default() }
    }
}

/// Pushes `(key, id)` into `row` keeping `flags` (true = new) aligned; returns whether
/// the entry was inserted (unique ids per row).
fn push_flagged(top: &mut TopK, flags: &mut [bool], row: usize, key: f32, id: u32) -> bool {
    let k = top.k;
    let b = row * k;
    let (lk, li) = (top.keys[b + k - 1], top.ids[b + k - 1]);
    if !(key < lk || (key == lk && id < li)) || top.ids[b..b + k].contains(&id) {
        return false;
    }
    let mut p = k - 1;
    while p > 0 {
        let (pk, pi) = (top.keys[b + p - 1], top.ids[b + p - 1]);
        if !(key < pk || (key == pk && id < pi)) {
            break;
        }
        top.keys[b + p] = pk;
        top.ids[b + p] = pi;
        flags[b + p] = flags[b + p - 1];
        p -= 1;
    }
    top.keys[b + p] = key;
    top.ids[b + p] = id;
    flags[b + p] = true;
    true
}

/// Approximate symmetric k-NN graph of `features` under L2 (see the module docs).
/// With `k ≥ n − 1` it is exact (every list holds all other nodes).
pub fn nn_descent(features: &FeatureMatrix, k: usize, options: &NnDescentOptions) -> Result<KnnGraph, KnnError> {
    if k == 0 {
        return Err(KnnError::ZeroK);
    }
    check(features, options.exact.check_finite)?;
    let n = features.n;
    if n <= k + 1 {
        return super::exact_l2(features, k, &options.exact);
    }
    let isa = pick_isa(&options.exact)?;
    let p = Prepared::new(&features.data, n, features.dim, isa, false);
    let sample = if options.sample == 0 { k } else { options.sample };
    let mut top = TopK::new(n, k);
    let mut flags = vec![true; n * k];
    for i in 0..n {
        let mut c = 0u64;
        let mut filled = 0;
        while filled < k {
            let j = (hash3(options.seed, i as u64, c) % n as u64) as usize;
            c += 1;
            if j != i && push_flagged(&mut top, &mut flags, i, p.direct_sq_f32(i.min(j), i.max(j)), j as u32) {
                filled += 1;
            }
        }
    }
    descend(&p, &mut top, &mut flags, sample, options.seed, options.max_iterations, options.delta);
    Ok(KnnGraph::from_topk(top, n, KeyKind::SquaredL2, Some(&|i, j| p.direct(i, j))))
}

/// The iterations of NN-descent on the lists `top` (`flags`: which entries are new), at
/// most `iterations`, stopping when fewer than `delta · n · k` entries changed.
fn descend(
    p: &Prepared<'_>,
    top: &mut TopK,
    flags: &mut [bool],
    sample: usize,
    seed: u64,
    iterations: usize,
    delta: f64,
) {
    let (n, k) = (top.rows(), top.k);
    let mut new_lists: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut old_lists: Vec<Vec<u32>> = vec![Vec::new(); n];
    for iter in 0..iterations {
        for l in new_lists.iter_mut().chain(old_lists.iter_mut()) {
            l.clear();
        }
        // Forward samples (nearest new ones first), marked old once sampled.
        for i in 0..n {
            let mut taken = 0;
            for t in 0..k {
                let b = i * k + t;
                let id = top.ids[b];
                if id == EMPTY {
                    continue;
                }
                if flags[b] {
                    if taken < sample {
                        new_lists[i].push(id);
                        flags[b] = false;
                        taken += 1;
                    }
                } else {
                    old_lists[i].push(id);
                }
            }
        }
        // Reverse lists, capped at `sample` by a seeded priority.
        let mut rev_new: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut rev_old: Vec<Vec<u32>> = vec![Vec::new(); n];
        for i in 0..n {
            for &j in &new_lists[i] {
                rev_new[j as usize].push(i as u32);
            }
            for &j in &old_lists[i] {
                rev_old[j as usize].push(i as u32);
            }
        }
        let salt = seed ^ (iter as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        for (j, l) in rev_new.iter_mut().chain(rev_old.iter_mut()).enumerate() {
            if l.len() > sample {
                l.sort_unstable_by_key(|&i| hash3(salt, j as u64, u64::from(i)));
                l.truncate(sample);
            }
        }
        for i in 0..n {
            let (a, b) = (std::mem::take(&mut rev_new[i]), std::mem::take(&mut rev_old[i]));
            new_lists[i].extend(a);
            new_lists[i].sort_unstable();
            new_lists[i].dedup();
            old_lists[i].extend(b);
            old_lists[i].sort_unstable();
            old_lists[i].dedup();
        }
        // Local joins, chunk by chunk: distances in parallel, updates in order.
        let mut changed = 0usize;
        const CHUNK: usize = 1024;
        for c0 in (0..n).step_by(CHUNK) {
            let proposals: Vec<Vec<(u32, u32, f32)>> = (c0..(c0 + CHUNK).min(n))
                .into_par_iter()
                .map(|i| {
                    let nw = &new_lists[i];
                    let od = &old_lists[i];
                    let mut out = Vec::with_capacity(nw.len() * (nw.len() + od.len()));
                    for (x, &u) in nw.iter().enumerate() {
                        for &v in nw[x + 1..].iter().chain(od.iter()) {
                            if u != v {
                                let (lo, hi) = (u.min(v), u.max(v));
                                out.push((lo, hi, p.direct_sq_f32(lo as usize, hi as usize)));
                            }
                        }
                    }
                    out
                })
                .collect();
            for list in proposals {
                for (u, v, d) in list {
                    changed += usize::from(push_flagged(top, flags, u as usize, d, v));
                    changed += usize::from(push_flagged(top, flags, v as usize, d, u));
                }
            }
        }
        if (changed as f64) < delta * (n * k) as f64 {
            break;
        }
    }
}

/// Iterations of descent by the full distance after [`nn_descent_prefix`]'s on the prefix.
const PREFIX_REFINEMENTS: usize = 2;

/// NN-descent on the first `prefix` coordinates of `features`, then each node's `k`
/// nearest by the full distance among its neighbours in that graph (`candidates` per node
/// and their reverse edges). For random-projection features the first coordinates are
/// themselves a random projection of the same input (Johnson–Lindenstrauss: distances kept
/// to a few percent at a few hundred coordinates), so the descent's many distances cost
/// `prefix / dim` of theirs, and the full distances are computed only for the candidates.
/// Not for features whose coordinates are not such a projection (raw pixels, points):
/// there the prefix says little of the distance. With `prefix ≥ dim` it is
/// [`nn_descent`]. Deterministic, as [`nn_descent`].
pub fn nn_descent_prefix(
    features: &FeatureMatrix,
    k: usize,
    prefix: usize,
    candidates: usize,
    options: &NnDescentOptions,
) -> Result<KnnGraph, KnnError> {
    if k == 0 {
        return Err(KnnError::ZeroK);
    }
    check(features, options.exact.check_finite)?;
    let (n, dim) = (features.n, features.dim);
    let candidates = candidates.max(k);
    if prefix == 0 || prefix >= dim || n <= candidates + 1 {
        return nn_descent(features, k, options);
    }
    let reduced: Vec<f32> = features.data.chunks_exact(dim).flat_map(|row| row[..prefix].iter().copied()).collect();
    let coarse = nn_descent(&FeatureMatrix::new(n, prefix, reduced)?, candidates, options)?;
    let isa = pick_isa(&options.exact)?;
    let p = Prepared::new(&features.data, n, dim, isa, false);
    let rows: Vec<Vec<(f32, u32)>> = (0..n)
        .into_par_iter()
        .map(|i| {
            coarse.neighbors(i).iter().map(|&j| (p.direct_sq_f32(i.min(j as usize), i.max(j as usize)), j)).collect()
        })
        .collect();
    drop(coarse);
    // A node's neighbours in the coarse graph are distinct and not itself.
    let mut top = TopK::new(n, k);
    for (i, row) in rows.into_iter().enumerate() {
        for (d, j) in row {
            top.push(i, d, j);
        }
    }
    // Then descent by the full distance from those lists, every entry new: the few pairs
    // the prefix ranked wrong are mended by their neighbours' neighbours.
    let mut flags = vec![true; n * k];
    let sample = if options.sample == 0 { k } else { options.sample };
    descend(&p, &mut top, &mut flags, sample, options.seed ^ 1, PREFIX_REFINEMENTS, options.delta);
    Ok(KnnGraph::from_topk(top, n, KeyKind::SquaredL2, Some(&|i, j| p.direct(i, j))))
}

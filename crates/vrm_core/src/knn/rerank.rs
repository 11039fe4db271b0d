//! Candidate generation + exact re-ranking, and recall against an exact graph.

use rayon::prelude::*;

use super::topk::{TopK, EMPTY};
use super::{brute_force, check, exact_l2, kernel, pick_isa, ExactOptions, FeatureMatrix, KeyKind, KnnError, KnnGraph};
use crate::features::{st_distance, st_embedding, StFeatures};

/// How [`st_hausdorff`] builds the graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum StMode {
    /// Every pair (`n(n−1)/2` Hausdorff sums).
    Exact,
    /// Candidates from the exact L2 k-NN (`k = candidates`) of [`st_embedding`], re-ranked
    /// by [`st_distance`].
    Rerank {
        /// Candidates per node `C` (≥ `k`; 4–8 × `k` gives recall ≥ 0.99 on the tests' arm).
        candidates: usize,
    },
}

/// The `st-hausdorff` k-NN graph of `features` (see [`StMode`]).
pub fn st_hausdorff(features: &[StFeatures], k: usize, mode: StMode) -> Result<KnnGraph, KnnError> {
    let dist = |i: usize, j: usize| st_distance(&features[i], &features[j]);
    match mode {
        StMode::Exact => brute_force(features.len(), k, dist),
        StMode::Rerank { candidates } => {
            let emb = st_embedding(features)?;
            let cand = exact_l2(&emb, candidates.max(k), &ExactOptions::default())?;
            rerank(&cand, k, dist)
        }
    }
}

/// Re-ranks candidates by the real distance: node `i`'s candidates are its neighbours in
/// `candidates` (the symmetric adjacency of a cheap embedding's k-NN graph built with
/// `k = C`), each scored by `dist(min(i, j), max(i, j))`; the `k` best are kept.
///
/// The result is approximate (a true neighbour missing from the candidates is missed);
/// measure it with [`recall`]. Cost `n · C'` distance evaluations (`C'` ≈ the candidate
/// graph's mean degree, between `C` and `2C`).
pub fn rerank<F>(candidates: &KnnGraph, k: usize, dist: F) -> Result<KnnGraph, KnnError>
where
    F: Fn(usize, usize) -> f32 + Sync,
{
    if k == 0 {
        return Err(KnnError::ZeroK);
    }
    let n = candidates.len();
    let mut top = TopK::new(n, k);
    let results: Vec<Result<(), KnnError>> = top
        .keys
        .par_chunks_mut(k)
        .zip(top.ids.par_chunks_mut(k))
        .enumerate()
        .map(|(i, (keys, ids))| {
            let mut row = TopK { k, keys: keys.to_vec(), ids: ids.to_vec() };
            for &j in candidates.neighbors(i) {
                let j = j as usize;
                if j == i {
                    continue;
                }
                let d = if i < j { dist(i, j) } else { dist(j, i) };
                if d.is_nan() {
                    return Err(KnnError::NanDistance(i, j));
                }
                row.push(0, d, j as u32);
            }
            keys.copy_from_slice(&row.keys);
            ids.copy_from_slice(&row.ids);
            Ok(())
        })
        .collect();
    results.into_iter().collect::<Result<Vec<()>, _>>()?;
    Ok(KnnGraph::from_topk(top, n, KeyKind::Distance, None))
}

/// Recall of `approx`'s directed lists against `exact`'s: the fraction of exact
/// neighbour ids (over all nodes) that `approx` also lists for the same node.
/// 1.0 when `exact` has no entries. Both graphs must have the same nodes.
#[must_use]
pub fn recall(approx: &KnnGraph, exact: &KnnGraph) -> f64 {
    let n = approx.len().min(exact.len());
    let (mut hit, mut total) = (0usize, 0usize);
    for i in 0..n {
        let a = approx.knn_ids(i);
        for &j in exact.knn_ids(i) {
            if j != EMPTY {
                total += 1;
                hit += usize::from(a.contains(&j));
            }
        }
    }
    if total == 0 {
        1.0
    } else {
        hit as f64 / total as f64
    }
}

/// Recall of `approx` estimated on a seeded sample of `sample` nodes (all when fewer):
/// each sampled node's exact k-NN is found by scanning all nodes with `dist` (symmetric,
/// evaluated as `dist(min, max)`), ties by index. Cost `sample · n` evaluations, so it
/// works on real data where the exact graph is too expensive.
pub fn sampled_recall<F>(approx: &KnnGraph, sample: usize, seed: u64, dist: F) -> f64
where
    F: Fn(usize, usize) -> f32 + Sync,
{
    let n = approx.len();
    let k = approx.k();
    let nodes = recall_sample(n, sample, seed);
    let (hit, total) = nodes
        .par_iter()
        .map(|&i| {
            let mut row = TopK::new(1, k);
            for j in (0..n).filter(|&j| j != i) {
                let d = if i < j { dist(i, j) } else { dist(j, i) };
                if !d.is_nan() {
                    row.push(0, d, j as u32);
                }
            }
            let exact: Vec<u32> = row.ids.iter().copied().filter(|&j| j != EMPTY).collect();
            listed(approx, i, &exact)
        })
        .reduce(|| (0, 0), |x, y| (x.0 + y.0, x.1 + y.1));
    if total == 0 {
        1.0
    } else {
        hit as f64 / total as f64
    }
}

/// [`sampled_recall`] of an L2 graph over the rows of `features`, the exact neighbours
/// found by the blocked kernel in one pass over the rows: each row is read once against
/// the whole sample (packed in panels, [`kernel::dot_lanes`]), instead of once per
/// sampled node. Squared distances are the exact kernel's (`‖a‖² + ‖b‖² − 2a·b`), ties by
/// index; the same nodes are sampled as by [`sampled_recall`] with the same seed.
pub fn sampled_recall_l2(
    approx: &KnnGraph,
    features: &FeatureMatrix,
    sample: usize,
    seed: u64,
    options: &ExactOptions,
) -> Result<f64, KnnError> {
    let (n, k) = (approx.len(), approx.k());
    check(features, false)?;
    if features.n != n {
        return Err(KnnError::Rows { rows: features.n, nodes: n });
    }
    if k == 0 || n < 2 {
        return Ok(1.0);
    }
    let isa = pick_isa(options)?;
    let nodes = recall_sample(n, sample, seed);
    // Each sampled node's k + 1 nearest, itself among them (at distance 0, or tied with a
    // duplicate of it), so that its k nearest others remain once it is taken out.
    let top = nearest_rows_l2(features, &nodes, n, |j| j, k + 1, isa);
    let (hit, total) = nodes
        .iter()
        .enumerate()
        .map(|(s, &i)| {
            let exact: Vec<u32> =
                top.row(s).1.iter().copied().filter(|&j| j != EMPTY && j as usize != i).take(k).collect();
            listed(approx, i, &exact)
        })
        .fold((0, 0), |x, y| (x.0 + y.0, x.1 + y.1));
    Ok(if total == 0 { 1.0 } else { hit as f64 / total as f64 })
}

/// The `keep` nearest of `m` candidate rows (`candidate(c)`, `c < m`, a row of `features`)
/// to each of the rows `queries`, in one pass over the candidates: each candidate row is
/// read once against all the queries, packed in panels ([`kernel::dot_lanes`]). Keys are
/// the exact kernel's squared distances (`max(0, ‖a‖² + ‖b‖² − 2a·b)`), ids the candidates'
/// rows, ties by the smaller row; row `s` of the result is query `s`'s.
pub(super) fn nearest_rows_l2(
    features: &FeatureMatrix,
    queries: &[usize],
    m: usize,
    candidate: impl Fn(usize) -> usize + Sync,
    keep: usize,
    isa: kernel::Isa,
) -> TopK {
    let rows: Vec<&[f32]> = queries.iter().map(|&i| features.row(i)).collect();
    let norms: Vec<f32> = rows.iter().map(|r| kernel::norm_sq(isa, r)).collect();
    let packed = kernel::pack_lanes(&rows, features.dim);
    let stride = queries.len().div_ceil(kernel::LANES) * kernel::LANES;
    const CHUNK: usize = 1024;
    (0..m.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut top = TopK::new(queries.len(), keep);
            let mut out = vec![0.0f32; kernel::LANE_ROWS * stride];
            let end = ((c + 1) * CHUNK).min(m);
            for at in (c * CHUNK..end).step_by(kernel::LANE_ROWS) {
                let count = kernel::LANE_ROWS.min(end - at);
                let ids: [usize; kernel::LANE_ROWS] = std::array::from_fn(|r| candidate(at + r.min(count - 1)));
                let old: [&[f32]; kernel::LANE_ROWS] = std::array::from_fn(|r| features.row(ids[r]));
                kernel::dot_lanes(isa, &old[..count], &packed, &mut out);
                for (r, dots) in out.chunks_exact(stride).take(count).enumerate() {
                    let nj = kernel::norm_sq(isa, old[r]);
                    for (s, (&dot, &ns)) in dots.iter().zip(&norms).enumerate() {
                        let d = (ns + nj - 2.0 * dot).max(0.0);
                        if !d.is_nan() {
                            top.push(s, d, ids[r] as u32);
                        }
                    }
                }
            }
            top
        })
        .reduce(
            || TopK::new(queries.len(), keep),
            |mut a, b| {
                a.merge(&b);
                a
            },
        )
}

/// The nodes [`sampled_recall`] reads: `sample` of the `n` by a seeded hash (all when fewer).
fn recall_sample(n: usize, sample: usize, seed: u64) -> Vec<usize> {
    let mut nodes: Vec<usize> = (0..n).collect();
    if sample < n {
        nodes.sort_by_key(|&i| (crate::features::hash::hash3(seed, i as u64, 1), i));
        nodes.truncate(sample);
    }
    nodes
}

/// How many of `exact` node `i`'s list in `approx` holds, and how many there are.
fn listed(approx: &KnnGraph, i: usize, exact: &[u32]) -> (usize, usize) {
    let a = approx.knn_ids(i);
    (exact.iter().filter(|j| a.contains(j)).count(), exact.len())
}

//! Candidate generation + exact re-ranking, and recall against an exact graph.

use rayon::prelude::*;

use super::topk::{TopK, EMPTY};
use super::{brute_force, exact_l2, ExactOptions, KeyKind, KnnError, KnnGraph};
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
    let mut nodes: Vec<usize> = (0..n).collect();
    if sample < n {
        nodes.sort_by_key(|&i| (crate::features::hash::hash3(seed, i as u64, 1), i));
        nodes.truncate(sample);
    }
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
            let a = approx.knn_ids(i);
            let exact: Vec<u32> = row.ids.iter().copied().filter(|&j| j != EMPTY).collect();
            let hit = exact.iter().filter(|j| a.contains(j)).count();
            (hit, exact.len())
        })
        .reduce(|| (0, 0), |x, y| (x.0 + y.0, x.1 + y.1));
    if total == 0 {
        1.0
    } else {
        hit as f64 / total as f64
    }
}

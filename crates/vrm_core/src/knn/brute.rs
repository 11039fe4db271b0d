//! Exact k-NN for any symmetric distance by evaluating every pair once.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::topk::TopK;
use super::{KeyKind, KnnError, KnnGraph};

/// Rows per work item.
const ROWS: usize = 64;

/// Pairs `(i, j)` with `i` in `[first_row, n)` and `j` in `j_start(i)..n` for which
/// `take(i, j)` is `Some(update_j)`; each pair updates `i`, and `j` when `update_j`.
fn run<F, S, T>(n: usize, first_row: usize, k: usize, dist: &F, j_start: S, take: T) -> Result<TopK, KnnError>
where
    F: Fn(usize, usize) -> f32 + Sync,
    S: Fn(usize) -> usize + Sync,
    T: Fn(usize, usize) -> Option<bool> + Sync,
{
    let items = (n - first_row).div_ceil(ROWS);
    let next = AtomicUsize::new(0);
    let workers = rayon::current_num_threads().clamp(1, items.max(1));
    let states: Vec<Result<TopK, KnnError>> = (0..workers)
        .into_par_iter()
        .map(|_| {
            let mut top = TopK::new(n, k);
            loop {
                let t = next.fetch_add(1, Ordering::Relaxed);
                if t >= items {
                    break;
                }
                let r0 = first_row + t * ROWS;
                for i in r0..(r0 + ROWS).min(n) {
                    for j in j_start(i)..n {
                        let Some(update_j) = take(i, j) else {
                            continue;
                        };
                        let d = dist(i, j);
                        if d.is_nan() {
                            return Err(KnnError::NanDistance(i, j));
                        }
                        top.push(i, d, j as u32);
                        if update_j {
                            top.push(j, d, i as u32);
                        }
                    }
                }
            }
            Ok(top)
        })
        .collect();
    let mut out: Option<TopK> = None;
    for s in states {
        let s = s?;
        match out.as_mut() {
            None => out = Some(s),
            Some(o) => o.merge(&s),
        }
    }
    Ok(out.unwrap_or_else(|| TopK::new(n, k)))
}

/// Exact symmetric k-NN graph of `n` nodes under the distance `dist(i, j)`.
///
/// `dist` must be symmetric and not NaN (NaN is an error); it is evaluated once per
/// unordered pair, `dist(i, j)` with `i < j`, in parallel. Use it for the `joint`
/// metric and for the exact mode of `st-hausdorff`.
pub fn brute_force<F>(n: usize, k: usize, dist: F) -> Result<KnnGraph, KnnError>
where
    F: Fn(usize, usize) -> f32 + Sync,
{
    if k == 0 {
        return Err(KnnError::ZeroK);
    }
    if n >= u32::MAX as usize {
        return Err(KnnError::TooManyPoints(n));
    }
    let top = run(n, 0, k, &dist, |i| i + 1, |_, _| Some(true))?;
    Ok(KnnGraph::from_topk(top, n, KeyKind::Distance, None))
}

/// Lists for new nodes `[n_old, n_new)` against all nodes, plus the old nodes' candidates.
pub(crate) fn insert_topk<F>(n_old: usize, n_new: usize, k: usize, dist: &F) -> Result<TopK, KnnError>
where
    F: Fn(usize, usize) -> f32 + Sync,
{
    // Every pair with a new node once: new i with old j, and new i with new j > i,
    // evaluated as dist(min, max) like the full build; both ends updated.
    run(
        n_new,
        n_old,
        k,
        &|i: usize, j: usize| if j < i { dist(j, i) } else { dist(i, j) },
        |_| 0,
        move |i, j| (j < n_old || j > i).then_some(true),
    )
}

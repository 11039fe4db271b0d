//! Best-first search of a k-NN graph for the nodes nearest a query: the search of HNSW's
//! bottom layer, run on the roadmap's own graph. It locates start and goal images in a
//! large roadmap and finds an inserted node's neighbours in an approximate graph.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::KnnGraph;

/// Entry points a search starts from: the nearest of its [`entry_sample`].
pub(crate) const ENTRIES: usize = 8;

/// The sample whose nearest nodes a search enters by: `(count, stride)`, every
/// `stride`-th of the `n` nodes, about `4√n` of them (at least 64, or all).
pub(crate) fn entry_sample(n: usize) -> (usize, usize) {
    let count = ((4.0 * (n as f64).sqrt()) as usize).clamp(64.min(n), n);
    (count, n.checked_div(count).unwrap_or(1).max(1))
}

/// Moves the [`ENTRIES`] nearest of the `(key, node)` pairs `measured` (ties by node) to
/// its front, in no particular order, and returns how many those are.
pub(crate) fn nearest_entries(measured: &mut [(f32, u32)]) -> usize {
    let nearest = measured.len().min(ENTRIES);
    if nearest > 0 && nearest < measured.len() {
        measured.select_nth_unstable_by(nearest - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    }
    nearest
}

/// Best-first search of `graph` from `entries` (`(key, node)`, any order) that keeps the
/// `beam` nearest nodes measured and stops when the nearest candidate left is farther
/// than all of them. Each neighbour of a node taken from the candidates that `seen` had
/// not seen (`seen(v)` marks `v` and says whether it already was) is measured by `key`
/// and given to `visit` with its key. Entries are not given to `visit`; the caller marks
/// them seen. Keys are distances: NaN counts as infinite, negatives as 0.
pub(crate) fn beam_search(
    graph: &KnnGraph,
    entries: &[(f32, u32)],
    beam: usize,
    mut seen: impl FnMut(u32) -> bool,
    mut key: impl FnMut(u32) -> f32,
    mut visit: impl FnMut(u32, f32),
) {
    let beam = beam.max(1);
    let mut candidates: BinaryHeap<Reverse<(u32, u32)>> =
        entries.iter().map(|&(d, j)| Reverse((order_bits(d), j))).collect();
    let mut nearest: BinaryHeap<(u32, u32)> = entries.iter().map(|&(d, j)| (order_bits(d), j)).collect();
    while nearest.len() > beam {
        nearest.pop();
    }
    while let Some(Reverse((d, u))) = candidates.pop() {
        if nearest.len() >= beam && nearest.peek().is_some_and(|&(far, _)| d > far) {
            break;
        }
        for &v in graph.neighbors(u as usize) {
            if seen(v) {
                continue;
            }
            let dv = key(v);
            visit(v, dv);
            let e = (order_bits(dv), v);
            if nearest.len() < beam || nearest.peek().is_some_and(|&far| e < far) {
                candidates.push(Reverse(e));
                nearest.push(e);
                if nearest.len() > beam {
                    nearest.pop();
                }
            }
        }
    }
}

/// A distance as bits that order as the distances do (NaN as infinity, negatives as 0).
fn order_bits(d: f32) -> u32 {
    sanitized(d).to_bits()
}

/// NaN as infinity, negatives (and −0) as 0.
pub(crate) fn sanitized(d: f32) -> f32 {
    if d.is_nan() {
        f32::INFINITY
    } else {
        d.max(0.0)
    }
}

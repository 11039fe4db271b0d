//! Shortest paths on the roadmap graph: Dijkstra from one node, over the nodes a filter
//! admits (free nodes, when obstacles have removed some); and the planner's search from
//! attached start nodes to attached goal nodes, from scratch ([`shortest_to_goal`]) or
//! kept up to date while edges are refused ([`IncrementalSearch`], see [`incremental`]);
//! either as A* towards the goal with landmark lower bounds ([`Landmarks`], see
//! [`landmarks`]).
//!
//! ```
//! use vrm_core::features::FeatureMatrix;
//! use vrm_core::knn::{exact_l2, ExactOptions};
//! use vrm_core::search::{dijkstra, path_to};
//!
//! // Points on a line 0, 1, 2, 3: a chain under k = 1.
//! let x = FeatureMatrix::new(4, 1, vec![0.0, 1.0, 2.0, 3.0]).unwrap();
//! let g = exact_l2(&x, 1, &ExactOptions::default()).unwrap();
//! let tree = dijkstra(&g, 0, |_| true);
//! assert_eq!(tree.dist[3], 3.0);
//! assert_eq!(path_to(&tree, 3), Some(vec![0, 1, 2, 3]));
//! // With node 1 removed, 3 cannot be reached from 0.
//! let tree = dijkstra(&g, 0, |i| i != 1);
//! assert!(tree.dist[3].is_infinite());
//! ```

// Why not `petgraph`: `cargo bench -p vrm_core --bench plan -- dijkstra` (20,000 nodes of a
// 3-D k-NN graph, k = 10, release, machine load ~7 on 2 cores): this Dijkstra 4.10 ms
// median against `petgraph::algo::dijkstra` 8.11 ms (a HashMap of distances, no
// predecessors, no node filter, no multi-source or early exit at the goal, which the
// planner needs). Ours stays; `petgraph` is only a dev-dependency, for that comparison.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::knn::KnnGraph;

pub mod incremental;
pub mod landmarks;

pub use incremental::{shortest_to_goal, shortest_to_goal_towards, IncrementalSearch, IncrementalStats};
pub use landmarks::{GoalBound, Landmarks, DEFAULT_LANDMARKS};

/// The least cost the planner's searches ([`shortest_to_goal`], [`IncrementalSearch`]) add
/// for an edge: an edge's weight below it (duplicate images give zero-weight edges) counts
/// as this. A zero weight leaves a distance unchanged, which ties Dijkstra's queue order to
/// the search's history and sends the incremental search back to searches from scratch;
/// with the floor every edge lengthens a path (up to distances of about 10⁹, past which the
/// incremental search still falls back). Far below the distance between any two distinct
/// images of the metrics; a path's cost grows by at most this per zero-weight edge.
pub const MIN_EDGE_COST: f64 = 1e-6;

/// The cost the planner's searches add for an edge of weight `w` ([`MIN_EDGE_COST`]).
#[inline]
#[must_use]
pub fn edge_cost(w: f32) -> f64 {
    f64::from(w).max(MIN_EDGE_COST)
}

/// Distances and predecessors of a shortest-path tree.
#[derive(Clone, Debug, PartialEq)]
pub struct ShortestPaths {
    /// The source node.
    pub source: usize,
    /// Distance from the source (sum of edge weights); infinite where unreachable.
    pub dist: Vec<f64>,
    /// Predecessor on a shortest path; `u32::MAX` for the source and unreachable nodes.
    pub prev: Vec<u32>,
}

/// A Dijkstra queue entry: a min-heap on distance, ties by node index (deterministic).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct HeapEntry {
    pub(crate) dist: f64,
    pub(crate) node: u32,
}

use HeapEntry as Entry;

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on distance; ties by node index for determinism.
        other.dist.total_cmp(&self.dist).then_with(|| other.node.cmp(&self.node))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Dijkstra from `source` over the nodes `allowed` admits (the source must be admitted,
/// else nothing is reached).
pub fn dijkstra(graph: &KnnGraph, source: usize, allowed: impl Fn(usize) -> bool) -> ShortestPaths {
    let n = graph.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![u32::MAX; n];
    if source >= n || !allowed(source) {
        return ShortestPaths { source, dist, prev };
    }
    let mut heap = BinaryHeap::new();
    dist[source] = 0.0;
    heap.push(Entry { dist: 0.0, node: source as u32 });
    while let Some(Entry { dist: d, node }) = heap.pop() {
        let u = node as usize;
        if d > dist[u] {
            continue;
        }
        for (v, w) in graph.edges_of(u) {
            let v = v as usize;
            if !allowed(v) {
                continue;
            }
            let nd = d + f64::from(w);
            if nd < dist[v] {
                dist[v] = nd;
                prev[v] = node;
                heap.push(Entry { dist: nd, node: v as u32 });
            }
        }
    }
    ShortestPaths { source, dist, prev }
}

/// The node sequence from the tree's source to `target`, or `None` when unreachable.
#[must_use]
pub fn path_to(tree: &ShortestPaths, target: usize) -> Option<Vec<usize>> {
    if target >= tree.dist.len() || !tree.dist[target].is_finite() {
        return None;
    }
    let mut path = vec![target];
    let mut at = target;
    while at != tree.source {
        let p = tree.prev[at];
        if p == u32::MAX || path.len() > tree.dist.len() {
            return None;
        }
        at = p as usize;
        path.push(at);
    }
    path.reverse();
    Some(path)
}

/// Spearman's rank correlation of two equally long samples (average ranks for ties);
/// `None` for fewer than two values or a constant sample.
#[must_use]
pub fn spearman(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let ra = ranks(a);
    let rb = ranks(b);
    let n = a.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
    let mut r = vec![0.0; v.len()];
    let mut s = 0;
    while s < idx.len() {
        let mut e = s + 1;
        while e < idx.len() && v[idx[e]] == v[idx[s]] {
            e += 1;
        }
        let avg = (s + e - 1) as f64 / 2.0 + 1.0;
        for &i in &idx[s..e] {
            r[i] = avg;
        }
        s = e;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::FeatureMatrix;
    use crate::knn::{exact_l2, ExactOptions};

    #[test]
    fn grid_distances_by_hand() {
        // A 3x3 grid of unit spacing under k = 2 (ties by index) has exactly the 12 grid
        // edges, so shortest paths are Manhattan distances.
        let pts: Vec<f32> = (0..9).flat_map(|i| [(i % 3) as f32, (i / 3) as f32]).collect();
        let x = FeatureMatrix::new(9, 2, pts).unwrap();
        let g = exact_l2(&x, 2, &ExactOptions::default()).unwrap();
        assert_eq!(g.edge_count(), 12);
        let t = dijkstra(&g, 0, |_| true);
        for i in 0..9 {
            let manhattan = ((i % 3) + (i / 3)) as f64;
            assert!((t.dist[i] - manhattan).abs() < 1e-6, "node {i}: {} vs {manhattan}", t.dist[i]);
        }
        let p = path_to(&t, 8).unwrap();
        assert_eq!((p.first(), p.last(), p.len()), (Some(&0), Some(&8), 5));
        // Removing the centre and node 1 forces the way round through 3, 6, 7.
        let t = dijkstra(&g, 0, |i| i != 4 && i != 1);
        assert_eq!(path_to(&t, 8), Some(vec![0, 3, 6, 7, 8]));
        assert!(dijkstra(&g, 0, |i| i != 0).dist.iter().all(|d| d.is_infinite()));
    }

    #[test]
    fn spearman_by_hand() {
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]), Some(1.0));
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(-1.0));
        // Ranks (1, 2, 3, 4) vs (2, 1, 4, 3): 1 − 6·4 / (4·15) = 0.6.
        let r = spearman(&[1.0, 2.0, 3.0, 4.0], &[2.0, 1.0, 4.0, 3.0]).unwrap();
        assert!((r - 0.6).abs() < 1e-12);
        assert_eq!(spearman(&[1.0, 1.0], &[1.0, 2.0]), None);
    }

    #[test]
    fn spearman_ties_take_average_ranks() {
        // Tied values share the mean of the ranks they span.
        assert_eq!(ranks(&[2.0, 1.0, 2.0, 2.0]), vec![3.0, 1.0, 3.0, 3.0]);
        assert_eq!(ranks(&[5.0, 5.0, 1.0, 1.0]), vec![3.5, 3.5, 1.5, 1.5]);
        // Ranks (1, 2.5, 2.5, 4) vs (1, 2, 3, 4): Pearson on the ranks is 4.5 / √(4.5·5) = 3/√10.
        let r = spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((r - 3.0 / 10f64.sqrt()).abs() < 1e-12, "{r}");
        // Ranks (3.5, 3.5, 1.5, 1.5) vs (4, 3, 2, 1): 4 / √(4·5) = 2/√5.
        let r = spearman(&[5.0, 5.0, 1.0, 1.0], &[4.0, 3.0, 2.0, 1.0]).unwrap();
        assert!((r - 2.0 / 5f64.sqrt()).abs() < 1e-12, "{r}");
        // Without the average ranks (ties broken by position) the first would be 1.
        assert!(spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 3.0, 4.0]).unwrap() < 0.99);
    }
}

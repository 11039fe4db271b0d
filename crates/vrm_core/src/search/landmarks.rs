//! Lower bounds of graph distances from a few landmarks (ALT: A*, landmarks and the
//! triangle inequality; Goldberg & Harrelson 2005), which let the planner's searches
//! settle the nodes towards the goal instead of every node closer than it.
//!
//! [`Landmarks::compute`] runs one Dijkstra per landmark over the whole graph (every node,
//! every edge) and keeps each node's distance from each landmark. For any nodes `v`, `g`
//! and landmark `l`, `|d(l, g) − d(l, v)| ≤ d(v, g)` (the graph is symmetric), and
//! removing nodes (obstacles) or edges (refusals) only lengthens distances, so the bound
//! holds on every graph a query searches. [`GoalBound`] turns it into the search's
//! potential towards a set of goal nodes with their goal costs.
//!
//! # Why the searches stay exact
//! The potential `π(v)` is `(1 − ε)` times the largest landmark bound, less a rounding
//! margin: it is a lower bound of the cost from `v` to the goal and, along every edge,
//! `π(u) − π(v) < cost(u, v)` (the bound is 1-Lipschitz in the graph distance; the factor
//! leaves every reduced cost at least `ε · cost`). The searches run Dijkstra on the
//! reduced costs `cost(u, v) + π(v) − π(u)`, which are positive, so every argument of
//! [`incremental`](super::incremental) carries over unchanged, and a path is shortest
//! under the reduced costs exactly when it is shortest under the costs (they differ by
//! `π(end) − π(start)` along every path).
//!
//! # Cost
//! Memory: `count` f32 per node (16: 64 B, one cache line). Computing: `count` Dijkstras
//! over the whole graph. Any change of the graph's edges (an insertion) invalidates the
//! table (its owner drops it; [`Landmarks::fits`] checks the size); obstacles and
//! refusals do not.
//!
//! ```
//! use vrm_core::features::FeatureMatrix;
//! use vrm_core::knn::{exact_l2, ExactOptions};
//! use vrm_core::search::Landmarks;
//!
//! // Points on a line 0, 1, ..., 9: a chain under k = 1, graph distance |i − j|.
//! let x = FeatureMatrix::new(10, 1, (0..10).map(|i| i as f32).collect()).unwrap();
//! let g = exact_l2(&x, 1, &ExactOptions::default()).unwrap();
//! let lm = Landmarks::compute(&g, 2, 0);
//! assert!(lm.fits(&g));
//! // One landmark sits at an end of the chain, so the bound is the distance itself
//! // (less the rounding margin).
//! let b = lm.lower_bound(2, 7);
//! assert!(b <= 5.0 && b > 5.0 - 1e-5, "{b}");
//! ```

use std::time::Instant;

use super::dijkstra;
use crate::features::hash::hash3;
use crate::knn::KnnGraph;

/// Landmarks [`Landmarks::compute`] chooses by default.
pub const DEFAULT_LANDMARKS: usize = 16;

/// The share of the landmark bound the potential leaves out, so that every reduced cost
/// stays at least this share of the edge's cost (see the [module docs](self)).
const SLACK: f64 = 1e-3;

/// Relative rounding margin of a bound from f32 distances: each stored distance is within
/// 2⁻²⁴ of its f64 value, so a difference of two is within 2⁻²³ of the larger; twice that
/// covers it and the f64 sums' own rounding.
const MARGIN: f64 = 1.0 / (1u64 << 22) as f64;

/// Graph distances from a few landmark nodes to every node (see the [module docs](self)).
#[derive(Clone, Debug, PartialEq)]
pub struct Landmarks {
    /// The landmark nodes, in the order they were chosen.
    nodes: Vec<u32>,
    /// Node-major: `dist[v · count + l]` is node `v`'s distance from landmark `l`
    /// (infinite where unreachable).
    dist: Vec<f32>,
    /// The size of the graph the table was computed on: nodes and CSR slots (an insertion
    /// adds nodes).
    graph_nodes: usize,
    graph_slots: usize,
    /// How long computing took, milliseconds.
    compute_ms: f64,
}

impl Landmarks {
    /// Chooses `count` landmarks on `graph` (at most its node count) and computes every
    /// node's distance from each. The first is a node picked by `seed`, the second the
    /// node farthest from it; then two at a time (their Dijkstras run in parallel): the
    /// node farthest from those chosen (one none of them reaches first, so that every
    /// component gets landmarks), and the node farthest from those and from it by the
    /// landmark bound. Ties by index.
    #[must_use]
    pub fn compute(graph: &KnnGraph, count: usize, seed: u64) -> Self {
        let started = Instant::now();
        let n = graph.len();
        let count = count.min(n);
        let mut nodes: Vec<u32> = Vec::with_capacity(count);
        let mut dist = vec![f32::INFINITY; n * count];
        // Per node: the least distance from the landmarks chosen so far.
        let mut nearest = vec![f64::INFINITY; n];
        let farthest = |score: &dyn Fn(usize) -> f64| {
            let mut best = 0usize;
            for v in 1..n {
                if score(v) > score(best) {
                    best = v;
                }
            }
            best
        };
        while nodes.len() < count {
            let chosen = nodes.len();
            let first = if chosen == 0 {
                (hash3(seed, 0x4c41_4e44, n as u64) % n as u64) as usize
            } else {
                farthest(&|v| nearest[v])
            };
            // The second of a pair: far from the chosen landmarks and, by their bound, from
            // the first (its own distances are not known yet).
            // None when no node is known to be away from both (the first lies where no
            // chosen landmark reaches): the next round's first is then far from it.
            let second = (chosen >= 2 && chosen + 1 < count)
                .then(|| {
                    let row = |v: usize| &dist[v * count..v * count + chosen];
                    let score =
                        |v: usize| if v == first { 0.0 } else { nearest[v].min(bound_between(row(first), row(v))) };
                    let best = farthest(&score);
                    (score(best) > 0.0).then_some(best)
                })
                .flatten();
            let (a, b) = rayon::join(
                || dijkstra(graph, first, |_| true).dist,
                || second.map(|s| dijkstra(graph, s, |_| true).dist),
            );
            for (node, tree) in std::iter::once((first, a)).chain(second.zip(b)) {
                let l = nodes.len();
                nodes.push(node as u32);
                for (v, &d) in tree.iter().enumerate() {
                    dist[v * count + l] = d as f32;
                    nearest[v] = nearest[v].min(d);
                }
                // A landmark's own distance is zero: never chosen again.
                nearest[node] = 0.0;
            }
        }
        Self {
            nodes,
            dist,
            graph_nodes: n,
            graph_slots: graph.slot_arrays().0.len(),
            compute_ms: started.elapsed().as_secs_f64() * 1e3,
        }
    }

    /// True when `graph` has the size of the graph the table was computed on (nodes and
    /// edges; an insertion adds nodes). A cheap check, not a proof: the owner of a table
    /// keeps it with its graph and drops it when the graph changes.
    #[must_use]
    pub fn fits(&self, graph: &KnnGraph) -> bool {
        graph.len() == self.graph_nodes && graph.slot_arrays().0.len() == self.graph_slots
    }

    /// The landmark nodes.
    #[must_use]
    pub fn nodes(&self) -> &[u32] {
        &self.nodes
    }

    /// Milliseconds [`compute`](Self::compute) took.
    #[must_use]
    pub fn compute_ms(&self) -> f64 {
        self.compute_ms
    }

    /// Bytes the table holds.
    #[must_use]
    pub fn bytes(&self) -> usize {
        self.dist.len() * std::mem::size_of::<f32>() + self.nodes.len() * std::mem::size_of::<u32>()
    }

    fn row(&self, v: usize) -> &[f32] {
        let c = self.nodes.len();
        self.dist.get(v * c..(v + 1) * c).unwrap_or_default()
    }

    /// A lower bound of the graph distance between `u` and `v` on the graph the table was
    /// computed on and on any of its subgraphs (0 for nodes out of range).
    #[must_use]
    pub fn lower_bound(&self, u: usize, v: usize) -> f64 {
        bound_between(self.row(u), self.row(v))
    }

    /// The potential towards `goals` (`(node, goal cost)`): a lower bound of the least
    /// `distance to g + goal cost of g` over the goals (see the [module docs](self)).
    ///
    /// Per landmark it keeps the range of the goals' distances and takes a node's distance
    /// to that range, plus the least goal cost: a bound of each goal's, so of the least,
    /// at one comparison per landmark whatever the number of goals (a query's goals are
    /// the attachments of one pose, close together).
    #[must_use]
    pub fn towards(&self, goals: &[(usize, f64)]) -> GoalBound<'_> {
        let goals: Vec<(usize, f64)> =
            goals.iter().copied().filter(|&(g, c)| g < self.graph_nodes && c < f64::INFINITY).collect();
        let count = self.nodes.len();
        let mut ranges = vec![(f64::INFINITY, f64::NEG_INFINITY); count];
        for &(g, _) in &goals {
            for (range, &d) in ranges.iter_mut().zip(self.row(g)) {
                // A landmark that does not reach every goal bounds nothing (NaN stays).
                *range = if d.is_finite() && !range.0.is_nan() {
                    (range.0.min(f64::from(d)), range.1.max(f64::from(d)))
                } else {
                    (f64::NAN, f64::NAN)
                };
            }
        }
        let base = goals.iter().map(|&(_, c)| c).fold(f64::INFINITY, f64::min);
        let usable = !goals.is_empty() && base.is_finite();
        GoalBound { landmarks: self, ranges: if usable { ranges } else { Vec::new() }, base }
    }
}

/// `max over l of |a_l − b_l|`, less the rounding margin, over the landmarks that reach
/// both (0 when none does).
fn bound_between(a: &[f32], b: &[f32]) -> f64 {
    let mut best = 0.0f64;
    for (&x, &y) in a.iter().zip(b) {
        if x.is_finite() && y.is_finite() {
            let (x, y) = (f64::from(x), f64::from(y));
            best = best.max((x - y).abs() - MARGIN * x.max(y));
        }
    }
    best
}

/// The search's potential towards a set of goals (see [`Landmarks::towards`]).
#[derive(Clone, Debug)]
pub struct GoalBound<'a> {
    landmarks: &'a Landmarks,
    /// Per landmark: the least and the largest of the goals' distances from it (NaN when
    /// it does not reach them all); empty without goals.
    ranges: Vec<(f64, f64)>,
    /// The least goal cost.
    base: f64,
}

impl GoalBound<'_> {
    /// The potential of node `v`: at most the cost of its cheapest way to a goal, and
    /// along every edge lower by less than the edge's cost (0 off the table).
    #[must_use]
    pub fn at(&self, v: usize) -> f64 {
        if self.ranges.is_empty() || v >= self.landmarks.graph_nodes {
            return 0.0;
        }
        let mut best = 0.0f64;
        for (&(lo, hi), &x) in self.ranges.iter().zip(self.landmarks.row(v)) {
            // NaN ranges and infinite distances fail every comparison: no bound.
            if x.is_finite() && lo <= hi {
                let x = f64::from(x);
                let gap = if x < lo { lo - x } else { (x - hi).max(0.0) };
                best = best.max(gap - MARGIN * x.max(hi));
            }
        }
        (1.0 - SLACK) * (best + self.base)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::incremental::tests::Rng;

    /// A k-NN graph (k 3–7) of 30–229 random points in the plane, and its size.
    fn random_graph(rng: &mut Rng) -> (usize, KnnGraph) {
        let n = 30 + rng.below(200);
        let pts: Vec<f32> = (0..2 * n).map(|_| rng.below(1 << 16) as f32 / 256.0).collect();
        let x = crate::features::FeatureMatrix::new(n, 2, pts).unwrap();
        (n, crate::knn::exact_l2(&x, 3 + rng.below(5), &crate::knn::ExactOptions::default()).unwrap())
    }

    #[test]
    fn bounds_are_below_the_distances_and_tight_along_a_landmark() {
        let mut rng = Rng(0x1a4d);
        for trial in 0..40 {
            let (n, g) = random_graph(&mut rng);
            let lm = Landmarks::compute(&g, 1 + rng.below(8), trial);
            assert!(lm.fits(&g));
            // Distinct landmarks, as many as asked for.
            let mut nodes = lm.nodes().to_vec();
            nodes.sort_unstable();
            nodes.dedup();
            assert_eq!(nodes.len(), lm.nodes().len());
            for _ in 0..20 {
                let (u, v) = (rng.below(n), rng.below(n));
                let exact = dijkstra(&g, u, |_| true).dist[v];
                let b = lm.lower_bound(u, v);
                assert!(b >= 0.0 && b <= exact, "trial {trial}: bound {b} above the distance {exact}");
            }
            // From a landmark, the bound is the distance (up to the margin).
            let l = lm.nodes()[0] as usize;
            let tree = dijkstra(&g, l, |_| true);
            for v in 0..n {
                if tree.dist[v].is_finite() {
                    let b = lm.lower_bound(l, v);
                    assert!((tree.dist[v] - b).abs() <= 1e-5 * (1.0 + tree.dist[v]), "{b} vs {}", tree.dist[v]);
                }
            }
        }
    }

    #[test]
    fn the_potential_is_a_consistent_lower_bound_towards_the_goals() {
        let mut rng = Rng(0x90a1);
        for trial in 0..40 {
            let (n, g) = random_graph(&mut rng);
            let lm = Landmarks::compute(&g, 4, trial);
            let goals: Vec<(usize, f64)> = (0..1 + rng.below(4)).map(|_| (rng.below(n), rng.below(8) as f64)).collect();
            let pi = lm.towards(&goals);
            // The true cost to the goals: a Dijkstra from each goal, plus its cost.
            let mut to_goal = vec![f64::INFINITY; n];
            for &(gn, c) in &goals {
                for (v, d) in dijkstra(&g, gn, |_| true).dist.into_iter().enumerate() {
                    to_goal[v] = to_goal[v].min(d + c);
                }
            }
            for (v, &cost) in to_goal.iter().enumerate() {
                let p = pi.at(v);
                assert!(p >= 0.0 && (p <= cost || cost.is_infinite()), "trial {trial} node {v}");
                for (u, w) in g.edges_of(v) {
                    let c = crate::search::edge_cost(w);
                    let reduced = c + pi.at(u as usize) - p;
                    assert!(reduced >= 0.5 * SLACK * c, "trial {trial}: reduced cost {reduced} of {c}");
                }
            }
            for &(gn, c) in &goals {
                assert!(pi.at(gn) <= c);
            }
        }
    }

    #[test]
    fn an_insertion_invalidates_the_table() {
        let x = crate::features::FeatureMatrix::new(6, 1, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        let g = crate::knn::exact_l2(&x, 1, &crate::knn::ExactOptions::default()).unwrap();
        let lm = Landmarks::compute(&g, 2, 7);
        // The second landmark is the end farthest from the first.
        let (a, b) = (lm.nodes()[0] as usize, lm.nodes()[1] as usize);
        assert_eq!(b, if a < 3 { 5 } else { 0 });
        let y = crate::features::FeatureMatrix::new(7, 1, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 2.5]).unwrap();
        let h = crate::knn::exact_l2(&y, 1, &crate::knn::ExactOptions::default()).unwrap();
        assert!(!lm.fits(&h));
        // The same nodes, more edges.
        let z = crate::features::FeatureMatrix::new(6, 1, vec![0.0, 1.0, 2.0, 3.0, 4.0, 9.0]).unwrap();
        let k2 = crate::knn::exact_l2(&z, 2, &crate::knn::ExactOptions::default()).unwrap();
        assert!(!lm.fits(&k2));
        assert_eq!(lm.bytes(), 6 * 2 * 4 + 2 * 4);
    }
}

//! Shortest paths from attached start nodes to attached goal nodes, kept up to date while
//! edges are refused (LazyPRM: the edges of each candidate path are validated, the
//! invalid ones removed, and the search repeated).
//!
//! [`shortest_to_goal`] is one multi-source Dijkstra, run from scratch.
//! [`IncrementalSearch`] gives the same answers (same cost, same path) without starting
//! over after each refusal: it keeps the shortest-path tree, the settled set and the
//! queue of the previous search, and when edges are refused it only resets the nodes
//! whose tree path used one of them (the subtrees below the refused tree edges), seeds
//! them again from their settled neighbours outside, and continues the search from the
//! old queue until the goal is settled again (the deletion repair of Ramalingam and Reps,
//! specialised to distances that only grow).
//!
//! # Why the answers are the same
//! Both searches compute, in floating point, `dist(v) = min over admitted paths` of the
//! left-to-right sum of the path's edge costs ([`edge_cost`](super::edge_cost): the weight,
//! at least [`MIN_EDGE_COST`](super::MIN_EDGE_COST); float addition is monotone, so
//! Dijkstra's argument holds). When no relaxation ever adds a cost that leaves the distance
//! unchanged (`d + w == d`: a vanishing cost, on distances past about 10⁹), nodes leave the from-scratch
//! queue in `(dist, index)` order, and its predecessor of `v` is the first settled node
//! `u`, in that order, with `dist(u) + w(u, v) == dist(v)` (a start attachment, set
//! before any node is settled, wins every tie); its goal is the first node, in that
//! order, of least `dist + goal cost`. That is a function of the admitted graph alone,
//! and the incremental search maintains exactly that function: it breaks ties between
//! predecessors by `(dist, index)` explicitly, and between goals the same way. When a
//! relaxation does add a vanishing cost, the queue order depends on the search's history; the incremental search notices (it
//! performs, over its lifetime, every relaxation the from-scratch search would) and
//! answers this and every later search of the query from scratch instead.
//!
//! # Cost
//! A from-scratch search settles every node closer than the goal. A repair touches the
//! reset subtrees and their borders, and settles only the nodes whose distance changed
//! (plus the nodes between the old and the new goal distance). For the ITP validator,
//! which refuses many candidate paths per query, that is most of a query's time saved
//! (figures in `vrm bench plan`).

use std::collections::BinaryHeap;

use super::landmarks::GoalBound;
use super::{edge_cost, HeapEntry as Entry};
use crate::knn::KnnGraph;

const NONE: u32 = u32::MAX;

/// Multi-source Dijkstra from `start` (`(node, initial distance)`) over the nodes
/// `node_ok` admits (start nodes are not tested) and the CSR edges `edge_ok(u, slot, v)`
/// admits, to the cheapest `dist + goal_cost` (`goal_cost[v]` infinite off the goal):
/// the path from a start node to the goal node, and its cost (`None` when no goal node
/// is reached). Ties are broken by the queue order, `(dist, index)`. `edge_ok` is asked
/// only about the edges that would lower their end's distance (the others change nothing),
/// so a caller may remember its answers.
pub fn shortest_to_goal(
    graph: &KnnGraph,
    start: &[(usize, f64)],
    goal_cost: &[f64],
    node_ok: impl Fn(usize) -> bool,
    edge_ok: impl FnMut(usize, usize, usize) -> bool,
) -> Option<(Vec<usize>, f64)> {
    shortest_to_goal_by(graph, start, goal_cost, node_ok, edge_ok, &|_| 0.0)
}

/// [`shortest_to_goal`] as A*: the search settles nodes in the order of their distance
/// plus `bound`'s potential ([`GoalBound`], a lower bound of the cost to the goal), so it
/// settles the nodes towards the goal rather than every node closer than it. The same
/// cost as [`shortest_to_goal`] (a path of another order may win a tie).
pub fn shortest_to_goal_towards(
    graph: &KnnGraph,
    start: &[(usize, f64)],
    goal_cost: &[f64],
    node_ok: impl Fn(usize) -> bool,
    edge_ok: impl FnMut(usize, usize, usize) -> bool,
    bound: &GoalBound<'_>,
) -> Option<(Vec<usize>, f64)> {
    let found = shortest_to_goal_by(graph, start, goal_cost, node_ok, edge_ok, &|v| bound.at(v))?;
    let (path, _) = found;
    let cost = path_cost(graph, start, goal_cost, &path)?;
    Some((path, cost))
}

/// The cost of a reduced edge: `cost + π(v) − π(u)`, never negative (a potential that is
/// consistent leaves it at least a share of `cost`; see [`super::landmarks`]). Without a
/// potential, `cost` itself.
#[inline]
fn reduced(cost: f64, pu: f64, pv: f64) -> f64 {
    (cost + pv - pu).max(0.0)
}

/// The goal cost of a node of potential `p`, reduced as its edges are.
#[inline]
fn reduced_goal(cost: f64, p: f64) -> f64 {
    if cost < f64::INFINITY {
        (cost - p).max(0.0)
    } else {
        f64::INFINITY
    }
}

/// [`shortest_to_goal`] on the costs reduced by the potential `pi` (zero: the costs); the
/// cost returned is the reduced one.
fn shortest_to_goal_by(
    graph: &KnnGraph,
    start: &[(usize, f64)],
    goal_cost: &[f64],
    node_ok: impl Fn(usize) -> bool,
    mut edge_ok: impl FnMut(usize, usize, usize) -> bool,
    pi: &dyn Fn(usize) -> f64,
) -> Option<(Vec<usize>, f64)> {
    let n = graph.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![NONE; n];
    let mut heap = BinaryHeap::new();
    for &(s, w) in start {
        if s >= n {
            continue;
        }
        let key = w + pi(s);
        if key < dist[s] {
            dist[s] = key;
            heap.push(Entry { dist: key, node: s as u32 });
        }
    }
    let mut best = (f64::INFINITY, usize::MAX);
    while let Some(Entry { dist: d, node }) = heap.pop() {
        if d >= best.0 {
            break;
        }
        let u = node as usize;
        if d > dist[u] {
            continue;
        }
        let pu = pi(u);
        let total = d + reduced_goal(goal_cost.get(u).copied().unwrap_or(f64::INFINITY), pu);
        if total < best.0 {
            best = (total, u);
        }
        for (idx, (v, w)) in graph.edges_of(u).enumerate() {
            let vu = v as usize;
            let nd = d + reduced(edge_cost(w), pu, pi(vu));
            // An edge that would not lower the distance changes nothing, admitted or
            // not: `edge_ok` (the dearer test) is asked only about the others.
            if nd < dist[vu] && node_ok(vu) && edge_ok(u, graph.edge_slots(u).start + idx, vu) {
                dist[vu] = nd;
                prev[vu] = node;
                heap.push(Entry { dist: nd, node: v });
            }
        }
    }
    if best.1 == usize::MAX {
        return None;
    }
    trace(&prev, best.1).map(|path| (path, best.0))
}

/// The cost of `path` as a search without a potential sums it: its start weight (the
/// least of its first node's), each edge's cost and its last node's goal cost, left to
/// right. `None` when a step is not an edge of `graph`.
fn path_cost(graph: &KnnGraph, start: &[(usize, f64)], goal_cost: &[f64], path: &[usize]) -> Option<f64> {
    let (&first, &last) = (path.first()?, path.last()?);
    let mut cost = start.iter().filter(|&&(s, _)| s == first).map(|&(_, w)| w).fold(f64::INFINITY, f64::min);
    for e in path.windows(2) {
        let slot = slot_of(graph, e[0], e[1])?;
        cost += edge_cost(graph.slot_arrays().1[slot]);
    }
    Some(cost + goal_cost.get(last).copied().unwrap_or(f64::INFINITY))
}

/// The path from the tree's root to `end` along `prev` (`None` on a cycle).
fn trace(prev: &[u32], end: usize) -> Option<Vec<usize>> {
    let mut path = vec![end];
    let mut at = end;
    while prev[at] != NONE {
        at = prev[at] as usize;
        path.push(at);
        if path.len() > prev.len() {
            return None;
        }
    }
    path.reverse();
    Some(path)
}

/// What an [`IncrementalSearch`] did, for benchmarks and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct IncrementalStats {
    /// Searches answered.
    pub searches: usize,
    /// Of those, answered from scratch (after a vanishing-weight relaxation was seen).
    pub from_scratch: usize,
    /// Nodes settled over all searches (a node settled again after a repair counts again).
    pub settled: usize,
    /// Nodes reset by repairs.
    pub reset: usize,
    /// Edges refused by the screen of [`search_screened`](IncrementalSearch::search_screened)
    /// when first relaxed (each direction counts).
    pub screened: usize,
}

/// The shortest path of one query, kept while edges are refused (see the
/// [module docs](self)). Make one per query: [`refuse`](Self::refuse) the edges found
/// invalid, then [`search`](Self::search) again.
#[derive(Clone, Debug)]
pub struct IncrementalSearch<'a> {
    /// Start attachments as given (the from-scratch fallback takes them as they are).
    start: Vec<(usize, f64)>,
    /// Per node: the least start attachment weight plus the node's potential (infinite
    /// off the start).
    source: Vec<f64>,
    goal_cost: Vec<f64>,
    /// The A* potential ([`with_bound`](Self::with_bound)); distances are then reduced
    /// distances, `dist + π`.
    potential: Option<GoalBound<'a>>,
    goals: Vec<usize>,
    /// Per CSR slot: the edge was refused.
    refused: Vec<bool>,
    /// Per CSR slot: the screen of [`search_screened`](Self::search_screened) was asked.
    screened: Vec<bool>,
    /// Refused edges not yet repaired.
    pending: Vec<(u32, u32)>,
    dist: Vec<f64>,
    prev: Vec<u32>,
    settled: Vec<bool>,
    heap: BinaryHeap<Entry>,
    started: bool,
    /// False once a relaxation added a vanishing weight: from then on, from scratch.
    exact: bool,
    mark: Vec<bool>,
    stack: Vec<u32>,
    reset: Vec<u32>,
    border: Vec<u32>,
    stats: IncrementalStats,
}

impl<'a> IncrementalSearch<'a> {
    /// A search on `graph` from `start` (`(node, initial distance)`) to the cheapest
    /// `dist + goal_cost` (`goal_cost[v]` infinite off the goal; its length is the graph's).
    /// Start nodes out of range are ignored, as [`shortest_to_goal`] does.
    #[must_use]
    pub fn new(graph: &KnnGraph, start: &[(usize, f64)], goal_cost: Vec<f64>) -> Self {
        Self::make(graph, start, goal_cost, None)
    }

    /// [`new`](Self::new) as A*, guided by `bound` (a lower bound of the cost to the goal,
    /// [`Landmarks::towards`](super::Landmarks::towards) the same goals): it settles the
    /// nodes towards the goal rather than every node closer than it, and answers every
    /// search as [`shortest_to_goal_towards`] does (the cost of [`shortest_to_goal`]).
    #[must_use]
    pub fn with_bound(graph: &KnnGraph, start: &[(usize, f64)], goal_cost: Vec<f64>, bound: GoalBound<'a>) -> Self {
        Self::make(graph, start, goal_cost, Some(bound))
    }

    fn make(graph: &KnnGraph, start: &[(usize, f64)], goal_cost: Vec<f64>, potential: Option<GoalBound<'a>>) -> Self {
        let n = graph.len();
        let mut source = vec![f64::INFINITY; n];
        for &(s, w) in start {
            if s >= n {
                continue;
            }
            let key = w + potential.as_ref().map_or(0.0, |p| p.at(s));
            if key < source[s] {
                source[s] = key;
            }
        }
        let mut goal_cost = goal_cost;
        goal_cost.resize(n, f64::INFINITY);
        let goals = (0..n).filter(|&g| goal_cost[g] < f64::INFINITY).collect();
        Self {
            start: start.to_vec(),
            source,
            goal_cost,
            potential,
            goals,
            refused: vec![false; graph.slot_arrays().0.len()],
            screened: vec![false; graph.slot_arrays().0.len()],
            pending: Vec::new(),
            dist: vec![f64::INFINITY; n],
            prev: vec![NONE; n],
            settled: vec![false; n],
            heap: BinaryHeap::new(),
            started: false,
            exact: true,
            mark: vec![false; n],
            stack: Vec::new(),
            reset: Vec::new(),
            border: Vec::new(),
            stats: IncrementalStats::default(),
        }
    }

    /// What the search did so far.
    #[must_use]
    pub fn stats(&self) -> IncrementalStats {
        self.stats
    }

    /// True when the edge `(u, v)` has been refused.
    #[must_use]
    pub fn is_refused(&self, graph: &KnnGraph, u: usize, v: usize) -> bool {
        slot_of(graph, u, v).is_some_and(|s| self.refused[s])
    }

    /// Removes the edge `(u, v)` (both directions) from the graph the next searches see;
    /// a pair that is not an edge of `graph` is ignored.
    pub fn refuse(&mut self, graph: &KnnGraph, u: usize, v: usize) {
        let (Some(a), Some(b)) = (slot_of(graph, u, v), slot_of(graph, v, u)) else {
            return;
        };
        if self.refused[a] && self.refused[b] {
            return;
        }
        self.refused[a] = true;
        self.refused[b] = true;
        self.pending.push((u as u32, v as u32));
    }

    /// The shortest path over the nodes `node_ok` admits (the same for every search of
    /// the query) and the edges not refused: the path from a start node to the goal
    /// node and its cost, `None` when the goal cannot be reached. Equals
    /// [`shortest_to_goal`] on the same graph.
    pub fn search(&mut self, graph: &KnnGraph, node_ok: impl Fn(usize) -> bool) -> Option<(Vec<usize>, f64)> {
        self.search_screened(graph, node_ok, |_, _| false)
    }

    /// [`search`](Self::search), where an edge `u → v` that `screen(u, v)` refuses when it is
    /// first relaxed is refused as if by [`refuse`](Self::refuse) (in that direction; the
    /// other direction is screened when relaxed). A screen costs one call per edge relaxed
    /// and, unlike a refusal after the search, no repair: the edge never entered the tree.
    /// Give every search of a query the same `screen`. Equals [`shortest_to_goal`] over the
    /// edges neither refused nor screened out.
    pub fn search_screened(
        &mut self,
        graph: &KnnGraph,
        node_ok: impl Fn(usize) -> bool,
        screen: impl Fn(usize, usize) -> bool,
    ) -> Option<(Vec<usize>, f64)> {
        self.stats.searches += 1;
        if self.exact {
            if self.started {
                self.repair(graph, &node_ok, &screen);
            } else {
                self.started = true;
                for (s, &w) in self.source.iter().enumerate() {
                    if w < f64::INFINITY {
                        self.dist[s] = w;
                        self.heap.push(Entry { dist: w, node: s as u32 });
                    }
                }
            }
            let best = self.run(graph, &node_ok, &screen);
            if self.exact {
                let (cost, end) = best?;
                let path = trace(&self.prev, end)?;
                return match self.potential {
                    None => Some((path, cost)),
                    Some(_) => path_cost(graph, &self.start, &self.goal_cost, &path).map(|cost| (path, cost)),
                };
            }
        }
        self.stats.from_scratch += 1;
        // Each edge is screened once over the query's searches, as in the incremental
        // ones: a refusal is kept with the edges refused by validation.
        let (refused, screened, stats) = (&mut self.refused, &mut self.screened, &mut self.stats);
        let edge_ok = |u: usize, slot: usize, v: usize| {
            if refused[slot] {
                return false;
            }
            if !screened[slot] {
                screened[slot] = true;
                if screen(u, v) {
                    refused[slot] = true;
                    stats.screened += 1;
                    return false;
                }
            }
            true
        };
        match &self.potential {
            None => shortest_to_goal(graph, &self.start, &self.goal_cost, node_ok, edge_ok),
            Some(p) => {
                let found = shortest_to_goal_by(graph, &self.start, &self.goal_cost, node_ok, edge_ok, &|v| p.at(v))?;
                let cost = path_cost(graph, &self.start, &self.goal_cost, &found.0)?;
                Some((found.0, cost))
            }
        }
    }

    /// The potential of `v` (0 without one).
    fn pi(&self, v: usize) -> f64 {
        self.potential.as_ref().map_or(0.0, |p| p.at(v))
    }

    /// The cheapest settled goal node `(dist + goal cost, node)`, of potential `pu`; ties by
    /// `(dist, index)`.
    fn consider(&self, best: &mut Option<(f64, usize)>, u: usize, pu: f64) {
        let total = self.dist[u] + reduced_goal(self.goal_cost[u], pu);
        if total == f64::INFINITY {
            return;
        }
        let better = match *best {
            None => true,
            Some((b, g)) => total < b || (total == b && self.before(u, g)),
        };
        if better {
            *best = Some((total, u));
        }
    }

    /// True when `u` precedes `p` in the from-scratch queue order `(dist, index)`.
    fn before(&self, u: usize, p: usize) -> bool {
        let (du, dp) = (self.dist[u], self.dist[p]);
        du < dp || (du == dp && u < p)
    }

    /// Settles nodes from the queue until the cheapest goal is settled and nothing left
    /// in the queue could tie with it.
    fn run(
        &mut self,
        graph: &KnnGraph,
        node_ok: &impl Fn(usize) -> bool,
        screen: &impl Fn(usize, usize) -> bool,
    ) -> Option<(f64, usize)> {
        let mut best = None;
        for i in 0..self.goals.len() {
            let g = self.goals[i];
            if self.settled[g] {
                let pg = self.pi(g);
                self.consider(&mut best, g, pg);
            }
        }
        while let Some(&Entry { dist: d, node }) = self.heap.peek() {
            if best.is_some_and(|(b, _)| d > b) {
                break;
            }
            self.heap.pop();
            let u = node as usize;
            if self.settled[u] || d != self.dist[u] {
                continue;
            }
            self.settled[u] = true;
            self.stats.settled += 1;
            let pu = self.pi(u);
            self.consider(&mut best, u, pu);
            self.relax(graph, node_ok, screen, u, false);
            if !self.exact {
                return None;
            }
        }
        best
    }

    /// Relaxes the admitted edges of the settled node `u` (only into marked nodes when
    /// `marked_only`), breaking ties between predecessors by `(dist, index)`.
    fn relax(
        &mut self,
        graph: &KnnGraph,
        node_ok: &impl Fn(usize) -> bool,
        screen: &impl Fn(usize, usize) -> bool,
        u: usize,
        marked_only: bool,
    ) {
        let (adj, weights) = graph.slot_arrays();
        let d = self.dist[u];
        let pu = self.pi(u);
        for slot in graph.edge_slots(u) {
            let v = adj[slot] as usize;
            if self.refused[slot] || (marked_only && !self.mark[v]) || !node_ok(v) {
                continue;
            }
            let pv = self.pi(v);
            let nd = d + reduced(edge_cost(weights[slot]), pu, pv);
            if nd <= d {
                // A vanishing weight: the queue order may leave (dist, index) order.
                self.exact = false;
            }
            if self.settled[v] {
                continue;
            }
            let improves = nd < self.dist[v];
            let p = self.prev[v];
            let wins_tie = !improves && nd == self.dist[v] && p != NONE && self.before(u, p as usize);
            if !improves && !wins_tie {
                // Admitted or not, the edge changes nothing: its screen can wait until it
                // would (most relaxations are such, and the screen is the dearer test).
                continue;
            }
            if !self.screened[slot] {
                self.screened[slot] = true;
                if screen(u, v) {
                    self.refused[slot] = true;
                    self.stats.screened += 1;
                    continue;
                }
            }
            self.prev[v] = u as u32;
            if improves {
                self.dist[v] = nd;
                self.heap.push(Entry { dist: nd, node: v as u32 });
            }
        }
    }

    /// Resets the subtrees below the refused tree edges and seeds them again from their
    /// start weights and their settled neighbours outside.
    fn repair(&mut self, graph: &KnnGraph, node_ok: &impl Fn(usize) -> bool, screen: &impl Fn(usize, usize) -> bool) {
        if self.pending.is_empty() {
            return;
        }
        self.stack.clear();
        self.reset.clear();
        for i in 0..self.pending.len() {
            let (a, b) = self.pending[i];
            for (x, y) in [(a, b), (b, a)] {
                if self.prev[y as usize] == x && !self.mark[y as usize] {
                    self.mark[y as usize] = true;
                    self.stack.push(y);
                }
            }
        }
        self.pending.clear();
        while let Some(x) = self.stack.pop() {
            self.reset.push(x);
            for &y in graph.neighbors(x as usize) {
                if self.prev[y as usize] == x && !self.mark[y as usize] {
                    self.mark[y as usize] = true;
                    self.stack.push(y);
                }
            }
        }
        self.stats.reset += self.reset.len();
        for &x in &self.reset {
            let x = x as usize;
            self.dist[x] = self.source[x];
            self.prev[x] = NONE;
            self.settled[x] = false;
        }
        // The border: settled nodes outside the reset set next to it. Their distances
        // are final; their edges into the reset set are relaxed again.
        self.border.clear();
        for i in 0..self.reset.len() {
            let x = self.reset[i] as usize;
            for &z in graph.neighbors(x) {
                let z = z as usize;
                if !self.mark[z] && self.settled[z] {
                    // Use `settled` as the border's visited flag while collecting.
                    self.settled[z] = false;
                    self.border.push(z as u32);
                }
            }
        }
        for &z in &self.border {
            self.settled[z as usize] = true;
        }
        for i in 0..self.border.len() {
            let z = self.border[i] as usize;
            self.relax(graph, node_ok, screen, z, true);
        }
        for i in 0..self.reset.len() {
            let x = self.reset[i] as usize;
            self.mark[x] = false;
            if self.dist[x] < f64::INFINITY {
                self.heap.push(Entry { dist: self.dist[x], node: x as u32 });
            }
        }
    }
}

/// The slot of the edge `u → v` (neighbours are sorted).
fn slot_of(graph: &KnnGraph, u: usize, v: usize) -> Option<usize> {
    if u >= graph.len() || v > u32::MAX as usize {
        return None;
    }
    graph.neighbors(u).binary_search(&(v as u32)).ok().map(|i| graph.edge_slots(u).start + i)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::features::FeatureMatrix;
    use crate::knn::{exact_l2, ExactOptions};
    use crate::search::Landmarks;

    /// Deterministic xorshift64 for the random graphs of the search tests (also used by
    /// plan/search.rs's tests).
    pub(crate) struct Rng(pub(crate) u64);

    impl Rng {
        pub(crate) fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        pub(crate) fn below(&mut self, n: usize) -> usize {
            (self.next() % n.max(1) as u64) as usize
        }
    }

    /// `n ≤ 256` random points in 2-D: on a grid (many exactly equal path costs), with
    /// duplicates (zero-weight edges), or anywhere.
    fn graph(rng: &mut Rng, n: usize, k: usize, kind: usize) -> KnnGraph {
        let pts: Vec<f32> = match kind {
            0 => {
                // Distinct cells of a 16 × 16 grid (unit weights: many equal path costs).
                let mut cells: Vec<usize> = (0..256).collect();
                for i in (1..cells.len()).rev() {
                    cells.swap(i, rng.below(i + 1));
                }
                cells[..n].iter().flat_map(|&c| [(c % 16) as f32, (c / 16) as f32]).collect()
            }
            1 => {
                let base: Vec<f32> = (0..n).map(|_| rng.below(1000) as f32 / 10.0).collect();
                (0..2 * n).map(|i| base[(i / 2 + i % 2 * 7) % (n / 2).max(1)]).collect()
            }
            _ => (0..2 * n).map(|_| rng.below(1 << 20) as f32 / 4096.0).collect(),
        };
        exact_l2(&FeatureMatrix::new(n, 2, pts).unwrap(), k, &ExactOptions::default()).unwrap()
    }

    /// What [`lazy_loop_against_from_scratch`] covered.
    #[derive(Default)]
    struct Covered {
        rounds: usize,
        repaired: usize,
        ties: usize,
        fallbacks: usize,
        /// Queries on graphs with duplicate points (zero-weight edges) and small distances,
        /// repaired incrementally (no fallback).
        duplicates_repaired: usize,
        screened: usize,
        /// Directed edges the screen was asked about (each once).
        screen_calls: usize,
        /// Of those, in queries that fell back to from-scratch searches.
        fallback_screen_calls: usize,
        /// Rounds whose A* path was compared with the plain search's cost.
        guided: usize,
    }

    /// The lazy loop of the planner with a refusal oracle on 1,500 random graphs: each
    /// round's path is validated, its refused edges removed, until a path survives or none
    /// is left; with `screen`, also a directed screen (`u → v` refused when first relaxed,
    /// as [`IncrementalSearch::search_screened`] does). The reference runs
    /// `shortest_to_goal` from scratch every round, over the same edges. With `landmarks`
    /// both are A* towards the goals (a few landmarks per graph), and every round's cost
    /// is also checked against the plain search's.
    fn lazy_loop_against_from_scratch(seed: u64, screen: bool, landmarks: bool) -> Covered {
        let mut rng = Rng(seed);
        let mut c = Covered::default();
        for trial in 0..1500 {
            let kind = trial % 3;
            let n = 20 + rng.below(120);
            let k = 2 + rng.below(6);
            let g = graph(&mut rng, n, k, kind);
            let free: Vec<bool> = (0..n).map(|_| rng.below(10) != 0).collect();
            let node_ok = |v: usize| free[v];
            // Half the graphs with duplicates start at distances so large that the
            // floor of a zero-weight edge's cost vanishes (the fallback's case).
            let far = kind == 1 && trial % 2 == 1;
            let offset = if far { 1e12 } else { 0.0 };
            let start: Vec<(usize, f64)> =
                (0..1 + rng.below(3)).map(|_| (rng.below(n), offset + rng.below(4) as f64 * 0.5)).collect();
            let mut goal_cost = vec![f64::INFINITY; n];
            for _ in 0..1 + rng.below(3) {
                goal_cost[rng.below(n)] = rng.below(4) as f64 * 0.25;
            }
            let seed = rng.next();
            let bad = |a: usize, b: usize| {
                let (a, b) = (a.min(b) as u64, a.max(b) as u64);
                (a.wrapping_mul(0x9e37_79b9).wrapping_add(b.wrapping_mul(0x85eb_ca6b)) ^ seed).is_multiple_of(3)
            };
            // Directed: `u → v` and `v → u` are screened apart.
            let screened = |u: usize, v: usize| {
                screen && ((u as u64).wrapping_mul(0x2545_f491).wrapping_add(v as u64) ^ seed).is_multiple_of(4)
            };
            // How often the search asked the screen about each directed edge: once at most
            // over the query's rounds, incremental or from scratch.
            let asked = std::cell::RefCell::new(std::collections::HashMap::<(usize, usize), usize>::new());
            let counted = |u: usize, v: usize| {
                *asked.borrow_mut().entry((u, v)).or_default() += 1;
                screened(u, v)
            };
            let table = Landmarks::compute(&g, 1 + trial % 6, trial as u64);
            let goals: Vec<(usize, f64)> =
                (0..n).filter(|&v| goal_cost[v] < f64::INFINITY).map(|v| (v, goal_cost[v])).collect();
            let bound = table.towards(&goals);
            let mut inc = if landmarks {
                IncrementalSearch::with_bound(&g, &start, goal_cost.clone(), bound.clone())
            } else {
                IncrementalSearch::new(&g, &start, goal_cost.clone())
            };
            let mut refused = std::collections::HashSet::new();
            for round in 0.. {
                let admitted =
                    |u: usize, _: usize, v: usize| !refused.contains(&(u.min(v), u.max(v))) && !screened(u, v);
                let plain = shortest_to_goal(&g, &start, &goal_cost, node_ok, admitted);
                let want = if landmarks {
                    let towards = shortest_to_goal_towards(&g, &start, &goal_cost, node_ok, admitted, &bound);
                    // The same cost as the plain search (a tie may pick another path).
                    match (&towards, &plain) {
                        (Some((_, a)), Some((_, b))) => {
                            assert!(
                                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                                "trial {trial} round {round}: {a} vs {b}"
                            );
                            c.guided += 1;
                        }
                        (None, None) => {}
                        _ => panic!("trial {trial} round {round}: {towards:?} vs {plain:?}"),
                    }
                    towards
                } else {
                    plain
                };
                let got = if screen { inc.search_screened(&g, node_ok, counted) } else { inc.search(&g, node_ok) };
                assert_eq!(got, want, "trial {trial} (kind {kind}, n {n}) round {round}");
                c.rounds += 1;
                let Some((path, _)) = want else { break };
                assert!(path.windows(2).all(|e| !screened(e[0], e[1])), "a screened edge on the path");
                let refusals: Vec<(usize, usize)> =
                    path.windows(2).map(|e| (e[0], e[1])).filter(|&(a, b)| bad(a, b)).collect();
                if refusals.is_empty() {
                    break;
                }
                for (a, b) in refusals {
                    refused.insert((a.min(b), a.max(b)));
                    inc.refuse(&g, a, b);
                    assert!(inc.is_refused(&g, b, a));
                }
                c.repaired += 1;
            }
            let twice: Vec<_> = asked.borrow().iter().filter(|(_, &n)| n > 1).map(|(e, _)| *e).collect();
            assert!(twice.is_empty(), "trial {trial}: edges screened more than once: {twice:?}");
            let s = inc.stats();
            c.screen_calls += asked.borrow().len();
            c.fallback_screen_calls += if s.from_scratch > 0 { asked.borrow().len() } else { 0 };
            c.fallbacks += usize::from(s.from_scratch > 0);
            c.duplicates_repaired += usize::from(kind == 1 && !far && s.from_scratch == 0 && s.searches > 1);
            assert!(far || s.from_scratch == 0, "trial {trial}: a search from scratch at small distances");
            c.ties += usize::from(kind == 0 && s.from_scratch == 0 && s.searches > 1);
            c.screened += s.screened;
        }
        eprintln!(
            "{} rounds, {} repaired, {} tied, {} fallbacks, {} edges screened",
            c.rounds, c.repaired, c.ties, c.fallbacks, c.screened
        );
        c
    }

    #[test]
    fn incremental_equals_from_scratch_under_refusals() {
        let c = lazy_loop_against_from_scratch(0x5eed_1234, false, false);
        // The cases the comparison must cover: many repaired searches, graphs full of
        // equal costs answered incrementally, zero-weight graphs answered incrementally at
        // small distances and from scratch where the floor's cost vanishes.
        assert!(c.rounds > 2000 && c.repaired > 1000, "{} rounds, {} with refusals", c.rounds, c.repaired);
        assert!(c.ties > 50, "{} tied-cost queries repaired incrementally", c.ties);
        assert!(c.duplicates_repaired > 20, "{} zero-weight queries repaired incrementally", c.duplicates_repaired);
        assert!(c.fallbacks > 20, "{} queries fell back to from-scratch", c.fallbacks);
        assert_eq!(c.screened, 0);
    }

    #[test]
    fn screened_search_equals_from_scratch_over_the_edges_it_admits() {
        let c = lazy_loop_against_from_scratch(0x5c4e_e9ed, true, false);
        assert!(c.rounds > 1500 && c.repaired > 500, "{} rounds, {} with refusals", c.rounds, c.repaired);
        assert!(c.ties > 30, "{} tied-cost queries repaired incrementally", c.ties);
        assert!(c.duplicates_repaired > 20, "{} zero-weight queries repaired incrementally", c.duplicates_repaired);
        assert!(c.fallbacks > 20, "{} queries fell back to from-scratch", c.fallbacks);
        assert!(c.screened > 5000, "{} edges screened", c.screened);
        assert!(c.fallback_screen_calls > 1000, "{} screen calls in from-scratch queries", c.fallback_screen_calls);
        assert!(c.screen_calls >= c.screened);
    }

    #[test]
    fn landmark_guided_search_equals_its_from_scratch_and_the_plain_cost() {
        for screen in [false, true] {
            let c = lazy_loop_against_from_scratch(0xa1_7000 + u64::from(screen), screen, true);
            assert!(c.rounds > 1500 && c.repaired > 500, "{} rounds, {} with refusals", c.rounds, c.repaired);
            assert!(c.guided > 1000, "{} rounds compared with the plain search", c.guided);
            assert!(c.ties > 30, "{} tied-cost queries repaired incrementally", c.ties);
            assert!(c.duplicates_repaired > 20, "{} zero-weight queries repaired incrementally", c.duplicates_repaired);
            assert!(c.fallbacks > 20, "{} queries fell back to from-scratch", c.fallbacks);
        }
    }

    #[test]
    fn landmark_guided_search_settles_fewer_nodes() {
        // A 60 × 60 grid, start and goal at opposite ends of a row: Dijkstra settles
        // every node closer than the goal (about half the grid); A* with landmarks at the
        // corners settles little more than the row.
        let side = 60usize;
        let pts: Vec<f32> = (0..side * side).flat_map(|i| [(i % side) as f32, (i / side) as f32]).collect();
        let g = exact_l2(&FeatureMatrix::new(side * side, 2, pts).unwrap(), 4, &ExactOptions::default()).unwrap();
        let (s, t) = (30 * side, 30 * side + side - 1);
        let mut goal = vec![f64::INFINITY; side * side];
        goal[t] = 0.0;
        let table = Landmarks::compute(&g, 8, 1);
        let mut plain = IncrementalSearch::new(&g, &[(s, 0.0)], goal.clone());
        let mut guided = IncrementalSearch::with_bound(&g, &[(s, 0.0)], goal, table.towards(&[(t, 0.0)]));
        let (a, b) = (plain.search(&g, |_| true).unwrap(), guided.search(&g, |_| true).unwrap());
        assert_eq!(a.1, (side - 1) as f64);
        assert_eq!(b.1, a.1);
        assert_eq!(b.0.len(), side);
        let (ps, gs) = (plain.stats().settled, guided.stats().settled);
        assert!(ps > side * side / 3, "plain settled {ps}");
        assert!(gs < 4 * side, "guided settled {gs}, plain {ps}");
    }

    #[test]
    fn refused_tree_edges_reroute_by_hand() {
        // Points 0, 1, 2, 3 on a line at unit spacing and 4 at (1.5, 1). Under k = 2 the
        // graph's edges are 0-1, 1-2, 2-3, 0-4, 1-4, 2-4 and 3-4 (worked out by hand).
        let x = FeatureMatrix::new(5, 2, vec![0.0, 0.0, 1.0, 0.0, 2.0, 0.0, 3.0, 0.0, 1.5, 1.0]).unwrap();
        let g = exact_l2(&x, 2, &ExactOptions::default()).unwrap();
        assert_eq!(g.edge_count(), 7);
        let mut goal = vec![f64::INFINITY; 5];
        goal[3] = 0.0;
        let mut s = IncrementalSearch::new(&g, &[(0, 0.0)], goal);
        let (path, cost) = s.search(&g, |_| true).unwrap();
        assert_eq!((path, cost), (vec![0, 1, 2, 3], 3.0));
        // Without 1-2: 0-4-3 (2·√3.25 = 3.61) beats 0-1-4-2-3 (2 + 2·√1.25 = 4.24).
        s.refuse(&g, 2, 1);
        let (path, cost) = s.search(&g, |_| true).unwrap();
        assert_eq!(path, vec![0, 4, 3]);
        assert!((cost - 2.0 * 3.25f64.sqrt()).abs() < 1e-5, "{cost}");
        // Without 4-3 as well: 0-4-2-3 (√3.25 + √1.25 + 1 = 3.92).
        s.refuse(&g, 4, 3);
        let (path, cost) = s.search(&g, |_| true).unwrap();
        assert_eq!(path, vec![0, 4, 2, 3]);
        assert!((cost - (3.25f64.sqrt() + 1.25f64.sqrt() + 1.0)).abs() < 1e-5, "{cost}");
        // Node 3's last edge gone: unreachable.
        s.refuse(&g, 2, 3);
        assert_eq!(s.search(&g, |_| true), None);
        assert_eq!(s.stats().from_scratch, 0);
        assert!(s.stats().reset > 0);
    }
}

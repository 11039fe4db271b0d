//! The k-nearest-neighbour graph of the Visual Roadmap.
//!
//! Nodes `i` and `j` are joined when either is among the other's `k` nearest (the
//! paper's §"Visual Roadmap"); the edge weight is their distance. [`KnnGraph`] keeps both
//! the symmetric adjacency (one segment of slots per node, neighbours sorted by index) and every node's
//! directed k-NN list (ids + distances, ascending, exact ties broken by the smaller
//! index), which is what [incremental insertion](KnnGraph::insert_l2) updates.
//!
//! Builders:
//! - [`exact_l2`]: exact, for vector metrics (`img-l2`, `rp-l2`, `itp-l2`): a blocked GEMM
//!   `‖a‖² + ‖b‖² − 2a·b` in f32 with SIMD micro-kernels ([`Isa`]), zero-block skipping
//!   for sparse foreground images, the pair symmetry exploited. Neighbours are ranked by
//!   `max(0, ·)` of that expression (a pair's value does not depend on the blocking, so
//!   exact ties are real ties); the reported distances (edge weights) are then
//!   recomputed directly as `‖a − b‖`, free of the identity's cancellation error. Two
//!   neighbours closer in distance than that error (`≈ 1e-7 · (‖a‖² + ‖b‖²)` in squared
//!   distance) may be listed in either order.
//! - [`brute_force`]: exact for any symmetric distance `d(i, j)` (the `joint` metric,
//!   `st-hausdorff`'s exact mode): `n(n−1)/2` evaluations.
//! - [`rerank`]: candidates from a cheap embedding's exact k-NN, re-ranked by the real
//!   distance (`st-hausdorff`); [`recall`] measures it against an exact graph.
//! - [`nn_descent`]: approximate, for very large `n` (seeded, deterministic).
//! - [`knn_across_passes_l2`] / [`knn_across_passes`]: exact k-NN of chosen nodes outside
//!   a range of frames each (the node's own pass of a motion, [`pass_around`]), at most one
//!   from each other pass: the DOF estimate's neighbourhoods on a video;
//!   [`knn_outside_l2`] / [`knn_outside_with`] the same with every other node eligible
//!   (a fixed window, [`window_around`]).
//! - [`st_hausdorff`]: the `st-hausdorff` graph, exact or re-ranked ([`StMode`]).
//! - [`KnnGraph::insert_l2`] / [`KnnGraph::insert_with`]: incremental insertion, equal
//!   to a rebuild.
//!
//! Measured on the 2-core AVX-512 development machine (`benches/knn.rs`, n = 20 000,
//! k = 10): rp-l2 features (2 000 dims) → graph 4.1–4.3 s (≈ 390 GFLOP/s counted as
//! `2n²D/t`, ≈ 200 GFLOP/s executed: symmetry halves the work); img-l2 foreground
//! vectors (30 000 dims, 3.7 % nonzero) 8.7 s, 14.3 s at 10 % nonzero; peak memory
//! 1.3–1.6 × the features.
//!
//! ```
//! use vrm_core::features::FeatureMatrix;
//! use vrm_core::knn::{exact_l2, ExactOptions};
//!
//! // Six points on a line: 0, 1, 2, 10, 11, 12.
//! let x = FeatureMatrix::new(6, 1, vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0]).unwrap();
//! let g = exact_l2(&x, 1, &ExactOptions::default()).unwrap();
//! assert_eq!(g.neighbors(0), &[1]);
//! assert_eq!(g.neighbors(1), &[0, 2]); // 1's nearest is 0 (tie with 2, smaller index)
//! assert_eq!(g.edge_count(), 4);
//! assert_eq!(g.connected_components().count, 2);
//! let nn = g.knn(3).next().unwrap();
//! assert_eq!((nn.id, nn.dist), (4, 1.0));
//! ```

mod adjacency;
mod among;
mod beam;
mod brute;
mod coverage;
mod descent;
mod exact;
mod grow;
pub mod kernel;
mod order;
mod parts;
mod rerank;
mod topk;
mod windowed;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::features::FeatureMatrix;

pub use among::{knn_among_l2, knn_among_with, subsample};
pub(crate) use beam::{beam_search, entry_sample, nearest_entries, sanitized, ENTRIES};
pub use brute::brute_force;
pub use coverage::Coverage;
pub use descent::{nn_descent, nn_descent_prefix, NnDescentOptions};
pub use exact::KC;
pub use grow::{row_norms, GraphInsertion, IN_PLACE_INSERT_MAX};
pub use kernel::Isa;
pub use rerank::{recall, rerank, sampled_recall, sampled_recall_l2, st_hausdorff, StMode};
pub use windowed::{
    knn_across_passes, knn_across_passes_l2, knn_outside_l2, knn_outside_with, pass_around, window_around, PointOutside,
};

use adjacency::Adjacency;
use topk::{TopK, EMPTY};

/// Errors of the k-NN builders.
#[derive(Debug, thiserror::Error)]
pub enum KnnError {
    /// `k` must be at least 1.
    #[error("k must be at least 1")]
    ZeroK,
    /// More than `u32::MAX - 1` points.
    #[error("{0} points: at most u32::MAX - 1 are supported")]
    TooManyPoints(usize),
    /// The feature matrix's data does not have `n * dim` values.
    #[error("feature matrix {n}x{dim} has {actual} values")]
    Shape {
        /// Rows.
        n: usize,
        /// Columns.
        dim: usize,
        /// Values present.
        actual: usize,
    },
    /// A feature value is NaN or infinite.
    #[error("feature {row}:{col} is not finite")]
    NotFinite {
        /// Row of the value.
        row: usize,
        /// Column of the value.
        col: usize,
    },
    /// The requested kernel does not run on this CPU.
    #[error("kernel {0:?} is not available on this CPU")]
    KernelUnavailable(Isa),
    /// A feature matrix given for a graph with another number of nodes.
    #[error("{rows} feature rows for a graph of {nodes} nodes")]
    Rows {
        /// Rows of the feature matrix.
        rows: usize,
        /// Nodes of the graph.
        nodes: usize,
    },
    /// Incremental insertion with an incompatible graph or feature matrix.
    #[error("cannot insert: {0}")]
    Insert(String),
    /// Features of a non-vector metric are inconsistent.
    #[error("the metric's features are inconsistent")]
    Features(#[from] crate::features::FeatureError),
    /// A distance evaluated to NaN.
    #[error("distance of {0} and {1} is NaN")]
    NanDistance(usize, usize),
}

/// Options of [`exact_l2`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExactOptions {
    /// The micro-kernel; `None` (default) picks the best one of this CPU ([`Isa::detect`]).
    pub isa: Option<Isa>,
    /// Skip packed micro-panels that are all zero (default true; exact either way).
    pub skip_zero_blocks: bool,
    /// Check that every value is finite first (default true).
    pub check_finite: bool,
    /// Block rows in a locality order so that zero panels are frequent (default
    /// [`Reorder::Auto`]); never changes the result.
    pub reorder: Reorder,
}

impl Default for ExactOptions {
    fn default() -> Self {
        Self { isa: None, skip_zero_blocks: true, check_finite: true, reorder: Reorder::Auto }
    }
}

/// Whether [`exact_l2`] blocks rows in a locality order.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Reorder {
    /// When zero-block skipping is on and at least half of the values are zero.
    #[default]
    Auto,
    /// Always.
    Always,
    /// Never (input order).
    Never,
}

/// Insertions of at most this many rows scan directly instead of blocking.
const DIRECT_INSERT_MAX: usize = 8;

/// The direct distance of two rows (edge weights of L2 graphs).
type DirectFn<'a> = dyn Fn(usize, usize) -> f32 + Sync + 'a;

/// How the directed lists' keys relate to distances.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum KeyKind {
    /// Keys are squared L2 distances from the GEMM kernel; distance = `sqrt(key)`.
    SquaredL2,
    /// Keys are the distances.
    Distance,
}

/// One entry of a directed k-NN list.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Neighbor {
    /// Node index.
    pub id: u32,
    /// Distance.
    pub dist: f32,
}

/// Connected components of a graph.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Components {
    /// Number of components.
    pub count: usize,
    /// Component of each node; components are numbered by their smallest node.
    pub labels: Vec<u32>,
}

impl Components {
    /// Sizes of the components, by label.
    #[must_use]
    pub fn sizes(&self) -> Vec<usize> {
        let mut s = vec![0; self.count];
        for &l in &self.labels {
            s[l as usize] += 1;
        }
        s
    }
}

/// The symmetric k-NN graph, with each node's directed k-NN list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KnnGraph {
    n: usize,
    k: usize,
    key_kind: KeyKind,
    /// Directed lists, `n × k`, ascending `(key, id)`; empty slots `(inf, u32::MAX)` last.
    knn_keys: Vec<f32>,
    knn_ids: Vec<u32>,
    /// Distances of the directed entries (for L2: recomputed directly, not from the key).
    knn_dist: Vec<f32>,
    /// The symmetric adjacency.
    adj: Adjacency,
}

impl KnnGraph {
    /// A graph from directed lists; for [`KeyKind::SquaredL2`] pass the features so the
    /// distances are recomputed directly.
    fn from_topk(top: TopK, n: usize, key_kind: KeyKind, x: Option<&DirectFn<'_>>) -> Self {
        let mut g = Self {
            n,
            k: top.k,
            key_kind,
            knn_keys: top.keys,
            knn_ids: top.ids,
            knn_dist: Vec::new(),
            adj: Adjacency::default(),
        };
        g.compute_distances(x, None);
        g.symmetrise();
        g
    }

    /// Fills `knn_dist`; entries whose `(row, id)` appear in `previous` are reused.
    fn compute_distances(&mut self, x: Option<&DirectFn<'_>>, previous: Option<(&[u32], &[f32])>) {
        let k = self.k;
        let mut dist = vec![f32::INFINITY; self.knn_ids.len()];
        if k == 0 {
            self.knn_dist = dist;
            return;
        }
        let ids = &self.knn_ids;
        let keys = &self.knn_keys;
        let kind = self.key_kind;
        dist.par_chunks_mut(k).enumerate().for_each(|(i, row)| {
            for t in 0..k {
                let j = ids[i * k + t];
                if j == EMPTY {
                    continue;
                }
                let old = previous.and_then(|(pid, pd)| {
                    let b = i * k;
                    (b + k <= pid.len()).then(|| (0..k).find(|&s| pid[b + s] == j).map(|s| pd[b + s])).flatten()
                });
                row[t] = match (old, kind, x) {
                    (Some(d), _, _) => d,
                    (None, KeyKind::SquaredL2, Some(direct)) => direct(i, j as usize),
                    (None, KeyKind::SquaredL2, None) => keys[i * k + t].sqrt(),
                    (None, KeyKind::Distance, _) => keys[i * k + t],
                };
            }
        });
        self.knn_dist = dist;
    }

    /// Rebuilds the CSR adjacency from the directed lists (`O(n·k)`).
    fn symmetrise(&mut self) {
        let (n, k) = (self.n, self.k);
        let mut deg = vec![0usize; n + 1];
        for i in 0..n {
            for &j in &self.knn_ids[i * k..(i + 1) * k] {
                if j != EMPTY {
                    deg[i] += 1;
                    deg[j as usize] += 1;
                }
            }
        }
        // Exclusive prefix sum -> slot starts.
        let mut start = vec![0usize; n + 1];
        for i in 0..n {
            start[i + 1] = start[i] + deg[i];
        }
        let mut fill = start.clone();
        let total = start[n];
        let mut pairs = vec![(0u32, 0.0f32); total];
        for i in 0..n {
            for t in 0..k {
                let j = self.knn_ids[i * k + t];
                if j == EMPTY {
                    continue;
                }
                let w = self.knn_dist[i * k + t];
                pairs[fill[i]] = (j, w);
                fill[i] += 1;
                let ju = j as usize;
                pairs[fill[ju]] = (i as u32, w);
                fill[ju] += 1;
            }
        }
        let mut offsets = Vec::with_capacity(n + 1);
        let mut adj = Vec::with_capacity(total);
        let mut weights = Vec::with_capacity(total);
        offsets.push(0);
        for i in 0..n {
            let seg = &mut pairs[start[i]..start[i + 1]];
            seg.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
            let mut last = EMPTY;
            for &(j, w) in seg.iter() {
                if j != last {
                    adj.push(j);
                    weights.push(w);
                    last = j;
                }
            }
            offsets.push(adj.len());
        }
        self.adj = Adjacency::from_csr(&offsets, adj, weights);
    }

    /// Number of nodes.
    #[must_use]
    pub fn len(&self) -> usize {
        self.n
    }

    /// True for a graph without nodes.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The `k` it was built with.
    #[must_use]
    pub fn k(&self) -> usize {
        self.k
    }

    /// How the directed lists' keys relate to distances.
    #[must_use]
    pub fn key_kind(&self) -> KeyKind {
        self.key_kind
    }

    /// Neighbours of `i` in the symmetric graph, ascending by index.
    #[must_use]
    pub fn neighbors(&self, i: usize) -> &[u32] {
        self.adj.neighbors(i)
    }

    /// Edge weights (distances) of `i`'s neighbours, aligned with [`neighbors`](Self::neighbors).
    #[must_use]
    pub fn weights(&self, i: usize) -> &[f32] {
        self.adj.weights(i)
    }

    /// `(neighbour, weight)` pairs of `i` in the symmetric graph.
    pub fn edges_of(&self, i: usize) -> impl Iterator<Item = (u32, f32)> + '_ {
        self.neighbors(i).iter().copied().zip(self.weights(i).iter().copied())
    }

    /// Degree of `i` in the symmetric graph.
    #[must_use]
    pub fn degree(&self, i: usize) -> usize {
        self.adj.degree(i)
    }

    /// Number of undirected edges.
    #[must_use]
    pub fn edge_count(&self) -> usize {
        self.adj.live() / 2
    }

    /// Every undirected edge once, as `(i, j, weight)` with `i < j`.
    pub fn edges(&self) -> impl Iterator<Item = (u32, u32, f32)> + '_ {
        (0..self.n).flat_map(move |i| {
            self.edges_of(i).filter(move |&(j, _)| (j as usize) > i).map(move |(j, w)| (i as u32, j, w))
        })
    }

    /// The slots of `i`'s edges in [`slot_arrays`](Self::slot_arrays): the entries of
    /// [`neighbors`](Self::neighbors) and [`weights`](Self::weights). A slot names a
    /// directed edge until the graph next changes (an insertion).
    #[must_use]
    pub fn edge_slots(&self, i: usize) -> std::ops::Range<usize> {
        self.adj.slots(i)
    }

    /// Every slot's neighbour and weight (see [`edge_slots`](Self::edge_slots)); slots of
    /// no node's edges hold neighbour `u32::MAX`. Per-edge state of a search is an array
    /// of this length.
    #[must_use]
    pub fn slot_arrays(&self) -> (&[u32], &[f32]) {
        self.adj.arrays()
    }

    /// `i`'s directed k-NN list, nearest first (`min(k, n − 1)` entries for exact graphs).
    pub fn knn(&self, i: usize) -> impl Iterator<Item = Neighbor> + '_ {
        let k = self.k;
        self.knn_ids[i * k..(i + 1) * k]
            .iter()
            .zip(&self.knn_dist[i * k..(i + 1) * k])
            .take_while(|(&id, _)| id != EMPTY)
            .map(|(&id, &dist)| Neighbor { id, dist })
    }

    /// The ids of `i`'s directed k-NN list, nearest first.
    #[must_use]
    pub fn knn_ids(&self, i: usize) -> &[u32] {
        let row = &self.knn_ids[i * self.k..(i + 1) * self.k];
        let len = row.iter().position(|&id| id == EMPTY).unwrap_or(row.len());
        &row[..len]
    }

    /// The share of the directed k-NN entries `j` of nodes `i` with `|i − j| ≤ window`:
    /// for nodes in recording order, how much of each node's list is the frames just
    /// before and after it (a video's frames are each other's nearest neighbours, and a
    /// roadmap of such lists is a chain along the recording). About `2·window / n` for
    /// independent poses; `None` for a graph without entries.
    #[must_use]
    pub fn index_window_share(&self, window: usize) -> Option<f64> {
        let (mut near, mut all) = (0usize, 0usize);
        for i in 0..self.n {
            let ids = self.knn_ids(i);
            all += ids.len();
            near += ids.iter().filter(|&&j| (j as usize).abs_diff(i) <= window).count();
        }
        (all > 0).then(|| near as f64 / all as f64)
    }

    /// Connected components (union–find over the edges).
    #[must_use]
    pub fn connected_components(&self) -> Components {
        let n = self.n;
        // A root is its component's smallest node, so labels follow node order.
        let mut sets = crate::union_find::UnionFind::new(n);
        for i in 0..n {
            for &j in self.neighbors(i) {
                sets.union(i, j as usize);
            }
        }
        let mut labels = vec![u32::MAX; n];
        let mut count = 0usize;
        for i in 0..n {
            let r = sets.find(i);
            if labels[r] == u32::MAX {
                labels[r] = count as u32;
                count += 1;
            }
            labels[i] = labels[r];
        }
        Components { count, labels }
    }

    /// Adds the rows `[self.len(), features.n)` of `features` (whose first `self.len()`
    /// rows must be the points the graph was built on) to a graph built by [`exact_l2`]:
    /// the new points' k-NN against all points, existing lists updated where a new
    /// point enters their top `k`, then the adjacency re-symmetrised. The result equals
    /// [`exact_l2`] on all rows (same kernel, same options), bit for bit.
    pub fn insert_l2(&mut self, features: &FeatureMatrix, options: &ExactOptions) -> Result<(), KnnError> {
        if self.key_kind != KeyKind::SquaredL2 {
            return Err(KnnError::Insert("the graph was not built by exact_l2".into()));
        }
        if features.n < self.n {
            return Err(KnnError::Insert(format!("{} feature rows for a graph of {} nodes", features.n, self.n)));
        }
        check(features, options.check_finite)?;
        if features.n == self.n {
            return Ok(());
        }
        let isa = pick_isa(options)?;
        if features.n - self.n <= DIRECT_INSERT_MAX {
            self.insert_direct(features, isa);
            return Ok(());
        }
        let mut p = exact::Prepared::new(&features.data, features.n, features.dim, isa, options.skip_zero_blocks);
        p.prepack();
        let fresh = exact::insert(&p, self.k, self.n);
        self.merge_new(fresh, features.n, Some(&|i, j| p.direct(i, j)));
        Ok(())
    }

    /// A few new rows: scanned against all rows without blocking or packing, with the
    /// kernel's own chains (so the result is still the rebuild's, bit for bit).
    fn insert_direct(&mut self, features: &FeatureMatrix, isa: Isa) {
        self.insert_direct_rows(features.n, &|i| features.row(i), isa);
    }

    /// [`insert_direct`](Self::insert_direct) on rows `[0, n_new)` given by `row`.
    fn insert_direct_rows<'r>(&mut self, n_new: usize, row: &(dyn Fn(usize) -> &'r [f32] + Sync), isa: Isa) {
        let (n_old, k) = (self.n, self.k);
        let norms: Vec<f32> = (0..n_new).into_par_iter().map(|j| kernel::norm_sq(isa, row(j))).collect();
        let mut fresh = TopK::new(n_new, k);
        for i in n_old..n_new {
            let xi = row(i);
            let cand: Vec<(u32, f32)> = (0..n_new)
                .into_par_iter()
                .filter(|&j| j < n_old || j > i)
                .map(|j| {
                    let dot = kernel::dot(isa, xi, row(j));
                    (j as u32, (norms[i] + norms[j] - 2.0 * dot).max(0.0))
                })
                .collect();
            for (j, d2) in cand {
                fresh.push(i, d2, j);
                fresh.push(j as usize, d2, i as u32);
            }
        }
        self.merge_new(fresh, n_new, Some(&|i, j| kernel::l2_direct(row(i), row(j))));
    }

    /// The graph with the rows of `new` added after those of `old` (the rows the graph
    /// was built on), computed beside `self` without concatenating the two matrices: what
    /// [`insert_l2`](Self::insert_l2) on the concatenation makes (so [`exact_l2`] on all
    /// rows, bit for bit). The live service computes a grown graph this way while the
    /// current one keeps answering.
    pub fn inserted_l2(
        &self,
        old: &FeatureMatrix,
        new: &FeatureMatrix,
        options: &ExactOptions,
    ) -> Result<Self, KnnError> {
        if self.key_kind != KeyKind::SquaredL2 {
            return Err(KnnError::Insert("the graph was not built by exact_l2".into()));
        }
        if old.n != self.n {
            return Err(KnnError::Insert(format!("{} feature rows for a graph of {} nodes", old.n, self.n)));
        }
        check(old, options.check_finite)?;
        check(new, options.check_finite)?;
        let mut grown = self.clone();
        if new.n == 0 {
            return Ok(grown);
        }
        if old.n > 0 && new.dim != old.dim {
            return Err(KnnError::Insert(format!("{} feature dimensions, the graph's have {}", new.dim, old.dim)));
        }
        let n_all = old.n + new.n;
        if n_all >= u32::MAX as usize {
            return Err(KnnError::TooManyPoints(n_all));
        }
        let isa = pick_isa(options)?;
        let row = |i: usize| if i < old.n { old.row(i) } else { new.row(i - old.n) };
        if new.n <= DIRECT_INSERT_MAX {
            grown.insert_direct_rows(n_all, &row, isa);
            return Ok(grown);
        }
        let mut p = exact::Prepared::split(&old.data, &new.data, old.n, new.dim, isa, options.skip_zero_blocks);
        p.prepack();
        let fresh = exact::insert(&p, grown.k, grown.n);
        grown.merge_new(fresh, n_all, Some(&|i, j| p.direct(i, j)));
        Ok(grown)
    }

    /// Adds nodes `[self.len(), n_new)` to a graph built by [`brute_force`] with the same
    /// symmetric distance `dist`; the result equals [`brute_force`] on all `n_new` nodes.
    pub fn insert_with<F>(&mut self, n_new: usize, dist: F) -> Result<(), KnnError>
    where
        F: Fn(usize, usize) -> f32 + Sync,
    {
        self.check_distance_growth(n_new)?;
        if n_new == self.n {
            return Ok(());
        }
        let fresh = brute::insert_topk(self.n, n_new, self.k, &dist)?;
        self.merge_new(fresh, n_new, None);
        Ok(())
    }

    /// Whether this graph can grow to `n_new` nodes under a distance of
    /// [`brute_force`]'s.
    fn check_distance_growth(&self, n_new: usize) -> Result<(), KnnError> {
        if self.key_kind != KeyKind::Distance {
            return Err(KnnError::Insert("the graph was not built by brute_force".into()));
        }
        if n_new < self.n {
            return Err(KnnError::Insert(format!("{n_new} < {} nodes", self.n)));
        }
        if n_new >= u32::MAX as usize {
            return Err(KnnError::TooManyPoints(n_new));
        }
        Ok(())
    }

    fn merge_new(&mut self, fresh: TopK, n_new: usize, x: Option<&DirectFn<'_>>) {
        let old_ids = self.knn_ids.clone();
        let old_dist = std::mem::take(&mut self.knn_dist);
        let mut top =
            TopK { k: self.k, keys: std::mem::take(&mut self.knn_keys), ids: std::mem::take(&mut self.knn_ids) };
        top.grow(n_new);
        top.merge(&fresh);
        self.knn_keys = top.keys;
        self.knn_ids = top.ids;
        self.n = n_new;
        self.compute_distances(x, Some((&old_ids, &old_dist)));
        self.symmetrise();
    }
}

pub(crate) fn pick_isa(options: &ExactOptions) -> Result<Isa, KnnError> {
    match options.isa {
        None => Ok(Isa::detect()),
        Some(isa) if isa.is_available() => Ok(isa),
        Some(isa) => Err(KnnError::KernelUnavailable(isa)),
    }
}

fn check(x: &FeatureMatrix, finite: bool) -> Result<(), KnnError> {
    if x.data.len() != x.n.saturating_mul(x.dim) {
        return Err(KnnError::Shape { n: x.n, dim: x.dim, actual: x.data.len() });
    }
    if x.n >= u32::MAX as usize {
        return Err(KnnError::TooManyPoints(x.n));
    }
    if finite {
        if let Some(pos) = x.data.iter().position(|v| !v.is_finite()) {
            return Err(KnnError::NotFinite { row: pos / x.dim.max(1), col: pos % x.dim.max(1) });
        }
    }
    Ok(())
}

/// Exact symmetric k-NN graph of the rows of `features` under L2.
///
/// `k ≥ 1`; with `k ≥ n − 1` every node lists all others. Cost `n²·dim` multiply-adds
/// (halved by symmetry, less for sparse rows), memory `features + O(threads · n · k)`.
pub fn exact_l2(features: &FeatureMatrix, k: usize, options: &ExactOptions) -> Result<KnnGraph, KnnError> {
    if k == 0 {
        return Err(KnnError::ZeroK);
    }
    check(features, options.check_finite)?;
    let isa = pick_isa(options)?;
    let mut p = exact::Prepared::new(&features.data, features.n, features.dim, isa, options.skip_zero_blocks);
    let reorder = match options.reorder {
        Reorder::Never => false,
        Reorder::Always => true,
        Reorder::Auto => {
            options.skip_zero_blocks
                && features.n > 2 * exact::block_size(isa)
                && 2 * features.data.par_iter().filter(|&&v| v == 0.0).count() >= features.data.len()
        }
    };
    if reorder {
        p.reorder_for_locality();
    }
    p.prepack();
    let top = exact::build(&p, k);
    Ok(KnnGraph::from_topk(top, features.n, KeyKind::SquaredL2, Some(&|i, j| p.direct(i, j))))
}

/// The `k` nearest rows of `features` to `query` under L2 among those `allowed` accepts,
/// nearest first, ties by index (for attaching start/goal images and visual IK).
/// Squared distances use the same expression as [`exact_l2`].
pub fn query_l2(
    features: &FeatureMatrix,
    query: &[f32],
    k: usize,
    allowed: impl Fn(usize) -> bool + Sync,
) -> Result<Vec<Neighbor>, KnnError> {
    if k == 0 {
        return Err(KnnError::ZeroK);
    }
    check(features, false)?;
    if query.len() != features.dim {
        return Err(KnnError::Shape { n: 1, dim: features.dim, actual: query.len() });
    }
    let isa = Isa::detect();
    let nq = kernel::norm_sq(isa, query);
    let mut top = TopK::new(1, k);
    for i in 0..features.n {
        if !allowed(i) {
            continue;
        }
        let row = features.row(i);
        let d2 = (nq + kernel::norm_sq(isa, row) - 2.0 * kernel::dot(isa, query, row)).max(0.0);
        top.push(0, d2, i as u32);
    }
    let (_, ids) = top.row(0);
    Ok(ids
        .iter()
        .take_while(|&&id| id != EMPTY)
        .map(|&id| Neighbor { id, dist: kernel::l2_direct(query, features.row(id as usize)) })
        .collect())
}

#[cfg(test)]
mod tests;

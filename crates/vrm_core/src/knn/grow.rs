//! Growing a graph by a small batch of nodes without touching the others: the new nodes'
//! directed lists and the old lists a new node enters, computed beside the graph
//! ([`GraphInsertion`], which only reads it), then written into it in place
//! ([`KnnGraph::apply_insertion`]), the adjacency edited segment by segment.
//!
//! The distance work is `b·n` pairs for `b` new nodes; besides the batch's own lists
//! nothing of size `n` is allocated, and applying costs `O(b·k)` plus the changed lists.

use rayon::prelude::*;

use super::kernel::{self, Isa};
use super::topk::{less, TopK, EMPTY};
use super::{
    beam_search, check, entry_sample, nearest_entries, pick_isa, ExactOptions, KeyKind, KnnError, KnnGraph, ENTRIES,
};
use crate::features::FeatureMatrix;

/// Batches of at most this many nodes are inserted in place ([`GraphInsertion`]); larger
/// ones are merged into a copy of the graph with the blocked kernel.
pub const IN_PLACE_INSERT_MAX: usize = 512;

/// Old rows per work item.
const CHUNK: usize = 256;

/// A graph's growth by new nodes `[n_old, n_new)`, made beside it: their directed
/// lists, and every old list that a new node enters.
#[derive(Clone, Debug)]
pub struct GraphInsertion {
    n_old: usize,
    n_new: usize,
    k: usize,
    key_kind: KeyKind,
    /// The new nodes' lists, `(n_new − n_old) × k`.
    keys: Vec<f32>,
    ids: Vec<u32>,
    dist: Vec<f32>,
    /// The old rows whose lists change, ascending, and their new lists (`× k` each).
    changed: Vec<u32>,
    changed_keys: Vec<f32>,
    changed_ids: Vec<u32>,
    changed_dist: Vec<f32>,
}

impl GraphInsertion {
    /// The graph's size it was made for.
    #[must_use]
    pub fn first_node(&self) -> usize {
        self.n_old
    }

    /// The graph's size once applied.
    #[must_use]
    pub fn nodes(&self) -> usize {
        self.n_new
    }

    /// Old nodes whose k-NN lists change.
    #[must_use]
    pub fn changed_rows(&self) -> usize {
        self.changed.len()
    }
}

/// What a batch's distances come from.
struct Pairs<'a> {
    /// Fills `out[r·stride + i]` with the key of old row `j + r` and new node `n_old + i`
    /// for `r < rows` (`stride` is [`lane_stride`] of the batch).
    old_new: &'a (dyn Fn(usize, usize, &mut [f32]) + Sync),
    /// The key of new nodes `i < j` (absolute indices).
    new_new: &'a (dyn Fn(usize, usize) -> f32 + Sync),
    /// The edge weight of the directed entry `(row, id)`.
    direct: &'a (dyn Fn(usize, usize) -> f32 + Sync),
}

impl KnnGraph {
    /// The growth of this graph (built by [`exact_l2`](super::exact_l2) on the rows of
    /// `old`) by the rows of `new`, computed beside it: what
    /// [`inserted_l2`](Self::inserted_l2) makes, as an edit of at most
    /// [`IN_PLACE_INSERT_MAX`] rows. `old_norms` are `old`'s squared row norms
    /// ([`row_norms`] with the same options). Each old row is read once.
    pub fn insertion_l2(
        &self,
        old: &FeatureMatrix,
        old_norms: &[f32],
        new: &FeatureMatrix,
        options: &ExactOptions,
    ) -> Result<GraphInsertion, KnnError> {
        if self.key_kind != KeyKind::SquaredL2 {
            return Err(KnnError::Insert("the graph was not built by exact_l2".into()));
        }
        if old.n != self.n || old_norms.len() != old.n {
            return Err(KnnError::Insert(format!(
                "{} feature rows and {} norms for a graph of {} nodes",
                old.n,
                old_norms.len(),
                self.n
            )));
        }
        check(new, options.check_finite)?;
        if old.n > 0 && new.n > 0 && new.dim != old.dim {
            return Err(KnnError::Insert(format!("{} feature dimensions, the graph's have {}", new.dim, old.dim)));
        }
        let isa = pick_isa(options)?;
        let n_old = old.n;
        let new_rows: Vec<&[f32]> = (0..new.n).map(|i| new.row(i)).collect();
        let new_norms: Vec<f32> = new_rows.iter().map(|r| kernel::norm_sq(isa, r)).collect();
        let packed = kernel::pack_lanes(&new_rows, new.dim);
        let row = |i: usize| if i < n_old { old.row(i) } else { new.row(i - n_old) };
        let stride = lane_stride(new.n);
        let old_new = |j: usize, rows: usize, out: &mut [f32]| {
            let old_rows: [&[f32]; kernel::LANE_ROWS] = std::array::from_fn(|r| old.row((j + r).min(j + rows - 1)));
            kernel::dot_lanes(isa, &old_rows[..rows], &packed, out);
            for (r, keys) in out.chunks_exact_mut(stride).take(rows).enumerate() {
                for (v, &ni) in keys.iter_mut().zip(&new_norms) {
                    *v = (ni + old_norms[j + r] - 2.0 * *v).max(0.0);
                }
            }
        };
        let new_new = |i: usize, j: usize| {
            let (a, b) = (i - n_old, j - n_old);
            (new_norms[a] + new_norms[b] - 2.0 * kernel::dot(isa, new_rows[a], new_rows[b])).max(0.0)
        };
        let direct = |i: usize, j: usize| kernel::l2_direct(row(i), row(j));
        self.insertion(new.n, &Pairs { old_new: &old_new, new_new: &new_new, direct: &direct })
    }

    /// The growth of this approximate L2 graph (built by [`nn_descent`](super::nn_descent)
    /// on the rows of `old`) by the rows of `new`, found by a search of the graph instead
    /// of a scan: for each new row, a best-first search with a beam of `beam` nodes from
    /// the nearest of a stride sample of `4√n` old rows (the search of HNSW's bottom
    /// layer, on the graph itself). The new row's list is the nearest of the old rows the
    /// search measured and of the batch; an old row's list takes the new row when the
    /// search measured it and it is nearer than the row's `k`-th. Keys are NN-descent's
    /// (the directly computed squared distance), so the graph stays one NN-descent could
    /// have made; a neighbour the search does not reach is missed (the recall is tested
    /// against the exact graph). About `b·(4√n + beam·degree)` distances for `b` rows.
    pub fn insertion_l2_by_search(
        &self,
        old: &FeatureMatrix,
        new: &FeatureMatrix,
        beam: usize,
        options: &ExactOptions,
    ) -> Result<GraphInsertion, KnnError> {
        if self.key_kind != KeyKind::SquaredL2 {
            return Err(KnnError::Insert("the graph is not an L2 graph".into()));
        }
        if old.n != self.n {
            return Err(KnnError::Insert(format!("{} feature rows for a graph of {} nodes", old.n, self.n)));
        }
        check(new, options.check_finite)?;
        if old.n > 0 && new.n > 0 && new.dim != old.dim {
            return Err(KnnError::Insert(format!("{} feature dimensions, the graph's have {}", new.dim, old.dim)));
        }
        let (n_old, k, count) = (self.n, self.k, new.n);
        if n_old + count >= u32::MAX as usize {
            return Err(KnnError::TooManyPoints(n_old + count));
        }
        let row = |i: usize| if i < n_old { old.row(i) } else { new.row(i - n_old) };
        let key = |i: usize, j: usize| kernel::l2_sq_direct(row(i.min(j)), row(i.max(j))) as f32;
        let (sample, stride) = entry_sample(n_old);
        let beam = beam.max(k).max(1);
        // Per new row: every old row the search measured, with its key.
        let measured: Vec<Vec<(f32, u32)>> = (0..count)
            .into_par_iter()
            .map(|i| {
                let q = n_old + i;
                let mut seen = std::collections::HashSet::new();
                let mut out: Vec<(f32, u32)> = (0..sample)
                    .map(|s| s * stride)
                    .filter(|&j| j < n_old && seen.insert(j as u32))
                    .map(|j| (key(q, j), j as u32))
                    .collect();
                let nearest = nearest_entries(&mut out);
                let entries: [(f32, u32); ENTRIES] = std::array::from_fn(|e| out.get(e).copied().unwrap_or_default());
                beam_search(
                    self,
                    &entries[..nearest],
                    beam,
                    |v| !seen.insert(v),
                    |j| key(q, j as usize),
                    |v, d| out.push((d, v)),
                );
                out
            })
            .collect();
        let mut top = TopK::new(count, k);
        let mut entering = Vec::new();
        for (i, list) in measured.iter().enumerate() {
            let id = (n_old + i) as u32;
            for &(d, j) in list {
                if d.is_nan() {
                    return Err(KnnError::NanDistance(j as usize, id as usize));
                }
                top.push(i, d, j);
                let ju = j as usize;
                if less(d, id, self.knn_keys[ju * k + k - 1], self.knn_ids[ju * k + k - 1]) {
                    entering.push((j, d, id));
                }
            }
        }
        entering.sort_unstable_by_key(|e| (e.0, e.2));
        let direct = |i: usize, j: usize| kernel::l2_direct(row(i), row(j));
        self.finish(count, top, entering, &key, &direct)
    }

    /// The growth of this graph (built by [`brute_force`](super::brute_force) with the
    /// symmetric distance `dist`) to `n_new` nodes, computed beside it: what
    /// [`insert_with`](Self::insert_with) makes, as an edit.
    pub fn insertion_with<F>(&self, n_new: usize, dist: F) -> Result<GraphInsertion, KnnError>
    where
        F: Fn(usize, usize) -> f32 + Sync,
    {
        self.check_distance_growth(n_new)?;
        let n_old = self.n;
        // Pairs evaluated as dist(min, max), as the build does.
        let stride = lane_stride(n_new - n_old);
        let old_new = |j: usize, rows: usize, out: &mut [f32]| {
            for (r, keys) in out.chunks_exact_mut(stride).take(rows).enumerate() {
                for (i, v) in keys.iter_mut().take(n_new - n_old).enumerate() {
                    *v = dist(j + r, n_old + i);
                }
            }
        };
        let new_new = |i: usize, j: usize| dist(i, j);
        let direct = |i: usize, j: usize| if i < j { dist(i, j) } else { dist(j, i) };
        self.insertion(n_new - n_old, &Pairs { old_new: &old_new, new_new: &new_new, direct: &direct })
    }

    fn insertion(&self, count: usize, pairs: &Pairs<'_>) -> Result<GraphInsertion, KnnError> {
        let (n_old, k) = (self.n, self.k);
        let n_new = n_old + count;
        if n_new >= u32::MAX as usize {
            return Err(KnnError::TooManyPoints(n_new));
        }
        let nan = |i: usize, j: usize| KnnError::NanDistance(i.min(j), i.max(j));
        // Old rows against the batch: per chunk, the batch's lists among the chunk and
        // the old rows a new node enters (with its key), in row order.
        type Part = (TopK, Vec<(u32, f32, u32)>);
        let chunks = n_old.div_ceil(CHUNK);
        let parts: Vec<Result<Part, KnnError>> = (0..chunks)
            .into_par_iter()
            .map(|c| {
                let mut top = TopK::new(count, k);
                let mut entering = Vec::new();
                let stride = lane_stride(count);
                let mut keys = vec![0.0f32; kernel::LANE_ROWS * stride];
                let end = ((c + 1) * CHUNK).min(n_old);
                for j0 in (c * CHUNK..end).step_by(kernel::LANE_ROWS) {
                    let rows = kernel::LANE_ROWS.min(end - j0);
                    (pairs.old_new)(j0, rows, &mut keys);
                    for (j, row_keys) in (j0..j0 + rows).zip(keys.chunks_exact(stride)) {
                        let (worst_key, worst_id) = (self.knn_keys[j * k + k - 1], self.knn_ids[j * k + k - 1]);
                        for (i, &key) in row_keys[..count].iter().enumerate() {
                            if key.is_nan() {
                                return Err(nan(j, n_old + i));
                            }
                            top.push(i, key, j as u32);
                            let id = (n_old + i) as u32;
                            if less(key, id, worst_key, worst_id) {
                                entering.push((j as u32, key, id));
                            }
                        }
                    }
                }
                Ok((top, entering))
            })
            .collect();
        let mut top = TopK::new(count, k);
        let mut entering = Vec::new();
        for part in parts {
            let (t, e) = part?;
            top.merge(&t);
            entering.extend(e);
        }
        self.finish(count, top, entering, pairs.new_new, pairs.direct)
    }

    /// The rest of an insertion of `count` nodes, given the batch's lists among the old
    /// nodes (`top`) and the old rows the new nodes enter (`(row, key, new id)`, ascending
    /// by row): the batch among itself, the edge weights and the changed old lists.
    fn finish(
        &self,
        count: usize,
        mut top: TopK,
        entering: Vec<(u32, f32, u32)>,
        new_new: &(dyn Fn(usize, usize) -> f32 + Sync),
        direct: &(dyn Fn(usize, usize) -> f32 + Sync),
    ) -> Result<GraphInsertion, KnnError> {
        let (n_old, k) = (self.n, self.k);
        let n_new = n_old + count;
        let nan = |i: usize, j: usize| KnnError::NanDistance(i.min(j), i.max(j));
        // The batch among itself.
        for i in n_old..n_new {
            for j in i + 1..n_new {
                let key = new_new(i, j);
                if key.is_nan() {
                    return Err(nan(i, j));
                }
                top.push(i - n_old, key, j as u32);
                top.push(j - n_old, key, i as u32);
            }
        }
        let dist: Vec<f32> = top
            .ids
            .par_iter()
            .enumerate()
            .map(|(slot, &id)| if id == EMPTY { f32::INFINITY } else { direct(n_old + slot / k, id as usize) })
            .collect();
        // The old rows' new lists: each row's entries offered to its current list.
        let mut changed = Vec::new();
        let (mut changed_keys, mut changed_ids, mut changed_dist) = (Vec::new(), Vec::new(), Vec::new());
        let mut at = 0;
        while at < entering.len() {
            let j = entering[at].0 as usize;
            let mut row = TopK {
                k,
                keys: self.knn_keys[j * k..(j + 1) * k].to_vec(),
                ids: self.knn_ids[j * k..(j + 1) * k].to_vec(),
            };
            while at < entering.len() && entering[at].0 as usize == j {
                row.push(0, entering[at].1, entering[at].2);
                at += 1;
            }
            changed.push(j as u32);
            for t in 0..k {
                let id = row.ids[t];
                let d = match self.knn_ids[j * k..(j + 1) * k].iter().position(|&o| o == id) {
                    Some(p) => self.knn_dist[j * k + p],
                    None if id == EMPTY => f32::INFINITY,
                    None => direct(j, id as usize),
                };
                changed_dist.push(d);
            }
            changed_keys.extend(row.keys);
            changed_ids.extend(row.ids);
        }
        Ok(GraphInsertion {
            n_old,
            n_new,
            k,
            key_kind: self.key_kind,
            keys: top.keys,
            ids: top.ids,
            dist,
            changed,
            changed_keys,
            changed_ids,
            changed_dist,
        })
    }

    /// Writes `insertion` (made from this graph) into it: the new nodes' lists appended,
    /// the changed lists replaced, and the edges that appear or go edited in the
    /// adjacency. The result equals the graph [`inserted_l2`](Self::inserted_l2) or
    /// [`insert_with`](Self::insert_with) makes. A mismatch is an error and leaves the
    /// graph unchanged.
    pub fn apply_insertion(&mut self, insertion: GraphInsertion) -> Result<(), KnnError> {
        let GraphInsertion {
            n_old,
            n_new,
            k,
            key_kind,
            keys,
            ids,
            dist,
            changed,
            changed_keys,
            changed_ids,
            changed_dist,
        } = insertion;
        if n_old != self.n || k != self.k || key_kind != self.key_kind {
            return Err(KnnError::Insert(format!(
                "the insertion was made for {n_old} nodes and k = {k}, the graph has {} and k = {}",
                self.n, self.k
            )));
        }
        // Directed lists.
        self.knn_keys.extend_from_slice(&keys);
        self.knn_ids.extend_from_slice(&ids);
        self.knn_dist.extend_from_slice(&dist);
        self.n = n_new;
        self.adj.grow(n_new);
        let mut dropped = Vec::new();
        for (c, &j) in changed.iter().enumerate() {
            let j = j as usize;
            let new_ids = &changed_ids[c * k..(c + 1) * k];
            for &o in &self.knn_ids[j * k..(j + 1) * k] {
                if o != EMPTY && !new_ids.contains(&o) {
                    dropped.push((j, o as usize));
                }
            }
            self.knn_keys[j * k..(j + 1) * k].copy_from_slice(&changed_keys[c * k..(c + 1) * k]);
            self.knn_ids[j * k..(j + 1) * k].copy_from_slice(new_ids);
            self.knn_dist[j * k..(j + 1) * k].copy_from_slice(&changed_dist[c * k..(c + 1) * k]);
        }
        // Edges that appear: every entry of a new list, the new nodes in changed lists.
        for i in n_old..n_new {
            for t in 0..k {
                let j = self.knn_ids[i * k + t];
                if j != EMPTY {
                    self.adj.add_edge(i, j as usize, self.knn_dist[i * k + t]);
                }
            }
        }
        for &j in &changed {
            let j = j as usize;
            for t in 0..k {
                let id = self.knn_ids[j * k + t];
                if id != EMPTY && id as usize >= n_old {
                    self.adj.add_edge(j, id as usize, self.knn_dist[j * k + t]);
                }
            }
        }
        // Entries that left a list: the edge stays while the other end still lists it
        // (with that entry's weight), else it goes.
        for (j, o) in dropped {
            match self.knn_ids[o * k..(o + 1) * k].iter().position(|&x| x as usize == j) {
                Some(t) => self.adj.set_weight(j, o, self.knn_dist[o * k + t]),
                None => self.adj.remove_edge(j, o),
            }
        }
        Ok(())
    }
}

/// Keys per old row in [`Pairs::old_new`]'s output: every lane of the batch's panels.
fn lane_stride(count: usize) -> usize {
    count.div_ceil(kernel::LANES) * kernel::LANES
}

/// The squared norms of `features`' rows as the exact kernel computes them (for
/// [`KnnGraph::insertion_l2`]).
pub fn row_norms(features: &FeatureMatrix, options: &ExactOptions) -> Result<Vec<f32>, KnnError> {
    let isa: Isa = pick_isa(options)?;
    Ok((0..features.n).into_par_iter().map(|i| kernel::norm_sq(isa, features.row(i))).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::knn::{brute_force, exact_l2};

    /// `n × dim` values on a coarse grid, so that exact ties and duplicate rows occur.
    fn points(n: usize, dim: usize, seed: u64) -> Vec<f32> {
        let mut state = seed;
        (0..n * dim)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state % 7) as f32
            })
            .collect()
    }

    #[test]
    fn l2_batches_applied_in_place_equal_a_rebuild() {
        let (dim, k) = (24, 6);
        let data = points(400, dim, 0x51ab_9d1c);
        let options = ExactOptions::default();
        for (first, batches) in [(300usize, vec![1usize, 7, 16, 33, 43]), (3, vec![2, 1, 30]), (0, vec![5, 64])] {
            let base = FeatureMatrix::new(first, dim, data[..first * dim].to_vec()).unwrap();
            let mut graph = exact_l2(&base, k, &options).unwrap();
            let mut n = first;
            for b in batches {
                let old = FeatureMatrix::new(n, dim, data[..n * dim].to_vec()).unwrap();
                let new = FeatureMatrix::new(b, dim, data[n * dim..(n + b) * dim].to_vec()).unwrap();
                let norms = row_norms(&old, &options).unwrap();
                let insertion = graph.insertion_l2(&old, &norms, &new, &options).unwrap();
                assert_eq!((insertion.first_node(), insertion.nodes()), (n, n + b));
                let copied = graph.inserted_l2(&old, &new, &options).unwrap();
                graph.apply_insertion(insertion).unwrap();
                n += b;
                let all = FeatureMatrix::new(n, dim, data[..n * dim].to_vec()).unwrap();
                let rebuilt = exact_l2(&all, k, &options).unwrap();
                assert_eq!(graph, rebuilt, "{first} + … + {b} nodes");
                assert_eq!(graph, copied);
                assert_eq!(graph.edge_count(), rebuilt.edge_count());
            }
        }
    }

    #[test]
    fn batches_found_by_searching_the_graph_keep_the_recall_of_an_exact_graph() {
        use crate::knn::{nn_descent, recall, NnDescentOptions};
        // A 3-D torus-like manifold in 48 dimensions: smooth functions of three angles.
        let (dim, k, n0, batch) = (48, 10, 3000, 64);
        let mut state = 0x7f4a_7c15u64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = n0 + 4 * batch;
        let data: Vec<f32> = (0..n)
            .flat_map(|_| {
                let a: [f64; 3] = std::array::from_fn(|_| uniform() * std::f64::consts::TAU);
                (0..dim).map(move |t| {
                    let w = (t + 1) as f64;
                    ((a[t % 3] * (1.0 + (t / 3 % 3) as f64)).sin() + 0.3 * (a[(t + 1) % 3] + w).cos()) as f32
                })
            })
            .collect::<Vec<f32>>();
        let options = ExactOptions::default();
        let base = FeatureMatrix::new(n0, dim, data[..n0 * dim].to_vec()).unwrap();
        let mut graph = nn_descent(&base, k, &NnDescentOptions::default()).unwrap();
        for b in 0..4 {
            let m = n0 + b * batch;
            let old = FeatureMatrix::new(m, dim, data[..m * dim].to_vec()).unwrap();
            let new = FeatureMatrix::new(batch, dim, data[m * dim..(m + batch) * dim].to_vec()).unwrap();
            let insertion = graph.insertion_l2_by_search(&old, &new, 64, &options).unwrap();
            graph.apply_insertion(insertion).unwrap();
        }
        let all = FeatureMatrix::new(n, dim, data).unwrap();
        let exact = exact_l2(&all, k, &options).unwrap();
        let overall = recall(&graph, &exact);
        let (mut hit, mut total) = (0, 0);
        for i in n0..n {
            let got = graph.knn_ids(i);
            total += exact.knn_ids(i).len();
            hit += exact.knn_ids(i).iter().filter(|j| got.contains(j)).count();
        }
        let inserted = hit as f64 / total as f64;
        assert!(overall >= 0.95 && inserted >= 0.9, "recall {overall:.3} overall, {inserted:.3} of the inserted rows");
        // The adjacency is the symmetrisation of the directed lists.
        let (keys, ids, dist) = graph.directed_parts();
        let again =
            KnnGraph::from_directed(n, k, graph.key_kind(), keys.to_vec(), ids.to_vec(), dist.to_vec()).unwrap();
        assert_eq!(graph, again);
        // Deterministic.
        let old = FeatureMatrix::new(n - batch, dim, all.data[..(n - batch) * dim].to_vec()).unwrap();
        let new = FeatureMatrix::new(batch, dim, all.data[(n - batch) * dim..].to_vec()).unwrap();
        let a = exact_l2(&old, k, &options).unwrap().insertion_l2_by_search(&old, &new, 64, &options).unwrap();
        let b = exact_l2(&old, k, &options).unwrap().insertion_l2_by_search(&old, &new, 64, &options).unwrap();
        assert_eq!((a.ids, a.changed), (b.ids, b.changed));
    }

    #[test]
    fn distance_batches_applied_in_place_equal_a_rebuild() {
        let (dim, k) = (5, 4);
        let data = points(200, dim, 0x0c0f_fee5);
        let l1 = |i: usize, j: usize| (0..dim).map(|t| (data[i * dim + t] - data[j * dim + t]).abs()).sum::<f32>();
        let mut graph = brute_force(120, k, l1).unwrap();
        let mut n = 120;
        for b in [1usize, 9, 30, 40] {
            let insertion = graph.insertion_with(n + b, l1).unwrap();
            graph.apply_insertion(insertion).unwrap();
            n += b;
            assert_eq!(graph, brute_force(n, k, l1).unwrap(), "{n} nodes");
        }
    }

    #[test]
    fn an_insertion_for_another_graph_is_refused_and_changes_nothing() {
        let dim = 3;
        let data = points(40, dim, 7);
        let options = ExactOptions::default();
        let old = FeatureMatrix::new(30, dim, data[..30 * dim].to_vec()).unwrap();
        let new = FeatureMatrix::new(10, dim, data[30 * dim..].to_vec()).unwrap();
        let graph = exact_l2(&old, 3, &options).unwrap();
        let insertion = graph.insertion_l2(&old, &row_norms(&old, &options).unwrap(), &new, &options).unwrap();
        let mut other = exact_l2(&new, 3, &options).unwrap();
        let before = other.clone();
        assert!(other.apply_insertion(insertion).is_err());
        assert_eq!(other, before);
        let bad_norms = vec![0.0; 29];
        assert!(graph.insertion_l2(&old, &bad_norms, &new, &options).is_err());
        let nan = FeatureMatrix::new(1, dim, vec![0.0, f32::NAN, 1.0]).unwrap();
        assert!(graph.insertion_l2(&old, &row_norms(&old, &options).unwrap(), &nan, &options).is_err());
    }
}

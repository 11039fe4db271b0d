//! The symmetric adjacency of a [`KnnGraph`](super::KnnGraph): one segment of
//! `(neighbour, weight)` slots per node, neighbours ascending, in two flat arrays.
//!
//! A segment may have spare slots after its entries, and segments need not be in node
//! order: an edge added to a full segment moves that segment to the end of the arrays
//! with twice the room, leaving a hole. Growing the graph therefore touches only the
//! segments of the nodes it changes (amortised `O(1)` per edge), and the arrays are
//! compacted once holes outnumber the entries. A slot index (into
//! [`targets`](Adjacency::targets)) names a directed edge until the graph next changes.

use std::ops::Range;

use serde::{Deserialize, Serialize};

/// Per-node segments of sorted `(neighbour, weight)` slots.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub(crate) struct Adjacency {
    /// First slot of each node's segment.
    starts: Vec<usize>,
    /// Entries in each node's segment.
    lens: Vec<u32>,
    /// Slots reserved for each node's segment (`≥ lens`).
    caps: Vec<u32>,
    /// Neighbour of each slot (`u32::MAX` in unused slots).
    targets: Vec<u32>,
    /// Weight of each slot.
    weights: Vec<f32>,
    /// Entries in all segments (directed edges).
    live: usize,
}

/// Unused slot.
const HOLE: u32 = u32::MAX;

impl Adjacency {
    /// Compact segments from each node's sorted, duplicate-free entries: node `i`'s are
    /// `targets[offsets[i]..offsets[i + 1]]`.
    pub(crate) fn from_csr(offsets: &[usize], targets: Vec<u32>, weights: Vec<f32>) -> Self {
        let n = offsets.len().saturating_sub(1);
        let starts = offsets[..n].to_vec();
        let lens: Vec<u32> = offsets.windows(2).map(|w| (w[1] - w[0]) as u32).collect();
        let live = targets.len();
        Self { starts, caps: lens.clone(), lens, targets, weights, live }
    }

    /// Nodes.
    pub(crate) fn len(&self) -> usize {
        self.starts.len()
    }

    /// The slots of `i`'s entries.
    #[inline]
    pub(crate) fn slots(&self, i: usize) -> Range<usize> {
        let s = self.starts[i];
        s..s + self.lens[i] as usize
    }

    /// `i`'s neighbours, ascending.
    #[inline]
    pub(crate) fn neighbors(&self, i: usize) -> &[u32] {
        &self.targets[self.slots(i)]
    }

    /// The weights of `i`'s entries.
    #[inline]
    pub(crate) fn weights(&self, i: usize) -> &[f32] {
        &self.weights[self.slots(i)]
    }

    /// Entries of `i`.
    #[inline]
    pub(crate) fn degree(&self, i: usize) -> usize {
        self.lens[i] as usize
    }

    /// Directed edges (entries) in all segments.
    pub(crate) fn live(&self) -> usize {
        self.live
    }

    /// Every slot's neighbour (`u32::MAX` where unused) and weight.
    pub(crate) fn arrays(&self) -> (&[u32], &[f32]) {
        (&self.targets, &self.weights)
    }

    /// Appends nodes without entries up to `n`.
    pub(crate) fn grow(&mut self, n: usize) {
        let at = self.targets.len();
        self.starts.resize(n, at);
        self.lens.resize(n, 0);
        self.caps.resize(n, 0);
    }

    /// Makes `u – v` an edge of weight `w` in both segments; an edge already there keeps
    /// the smaller weight (as the symmetrisation of two directed entries does).
    pub(crate) fn add_edge(&mut self, u: usize, v: usize, w: f32) {
        self.add_entry(u, v as u32, w);
        self.add_entry(v, u as u32, w);
    }

    /// Removes `u – v` from both segments (nothing when absent).
    pub(crate) fn remove_edge(&mut self, u: usize, v: usize) {
        self.remove_entry(u, v as u32);
        self.remove_entry(v, u as u32);
    }

    /// Sets the weight of `u – v` in both segments (nothing when absent).
    pub(crate) fn set_weight(&mut self, u: usize, v: usize, w: f32) {
        for (a, b) in [(u, v as u32), (v, u as u32)] {
            let range = self.slots(a);
            if let Ok(p) = self.targets[range.clone()].binary_search(&b) {
                self.weights[range.start + p] = w;
            }
        }
    }

    fn add_entry(&mut self, u: usize, v: u32, w: f32) {
        let range = self.slots(u);
        let p = match self.targets[range.clone()].binary_search(&v) {
            Ok(p) => {
                let slot = range.start + p;
                if w < self.weights[slot] {
                    self.weights[slot] = w;
                }
                return;
            }
            Err(p) => p,
        };
        if self.lens[u] == self.caps[u] {
            self.relocate(u);
        }
        let start = self.starts[u];
        let len = self.lens[u] as usize;
        let seg = start..start + len + 1;
        self.targets[seg.clone()].copy_within(p..len, p + 1);
        self.weights[seg].copy_within(p..len, p + 1);
        self.targets[start + p] = v;
        self.weights[start + p] = w;
        self.lens[u] += 1;
        self.live += 1;
    }

    fn remove_entry(&mut self, u: usize, v: u32) {
        let range = self.slots(u);
        let Ok(p) = self.targets[range.clone()].binary_search(&v) else {
            return;
        };
        let (start, len) = (range.start, range.len());
        self.targets[start..start + len].copy_within(p + 1..len, p);
        self.weights[start..start + len].copy_within(p + 1..len, p);
        self.targets[start + len - 1] = HOLE;
        self.lens[u] -= 1;
        self.live -= 1;
    }

    /// Moves `u`'s segment to the end of the arrays with twice its room (at least 4
    /// slots), compacting everything first when holes outnumber entries.
    fn relocate(&mut self, u: usize) {
        if self.targets.len() > 2 * self.live + 64 {
            self.compact();
            if self.lens[u] < self.caps[u] {
                return;
            }
        }
        let range = self.slots(u);
        let len = range.len();
        let cap = (2 * len).max(4);
        let at = self.targets.len();
        self.targets.extend_from_within(range.clone());
        self.weights.extend_from_within(range.clone());
        self.targets.resize(at + cap, HOLE);
        self.weights.resize(at + cap, 0.0);
        self.targets[range].fill(HOLE);
        self.starts[u] = at;
        self.caps[u] = cap as u32;
    }

    /// Rewrites the arrays in node order, each segment with a quarter more room than its
    /// entries (at least one spare slot).
    fn compact(&mut self) {
        let room = |len: usize| len + len / 4 + 1;
        let total: usize = self.lens.iter().map(|&l| room(l as usize)).sum();
        let mut targets = Vec::with_capacity(total);
        let mut weights = Vec::with_capacity(total);
        for i in 0..self.len() {
            let range = self.slots(i);
            let cap = room(range.len());
            self.starts[i] = targets.len();
            self.caps[i] = cap as u32;
            targets.extend_from_slice(&self.targets[range.clone()]);
            weights.extend_from_slice(&self.weights[range.clone()]);
            targets.resize(self.starts[i] + cap, HOLE);
            weights.resize(self.starts[i] + cap, 0.0);
        }
        self.targets = targets;
        self.weights = weights;
    }
}

impl PartialEq for Adjacency {
    /// Equal when every node has the same entries (however the slots are laid out).
    fn eq(&self, other: &Self) -> bool {
        self.len() == other.len()
            && self.live == other.live
            && (0..self.len()).all(|i| {
                self.neighbors(i) == other.neighbors(i)
                    && self.weights(i).iter().zip(other.weights(i)).all(|(a, b)| a.to_bits() == b.to_bits())
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The adjacency of an undirected edge list, built from scratch.
    fn reference(n: usize, edges: &[(usize, usize, f32)]) -> Adjacency {
        let mut lists: Vec<Vec<(u32, f32)>> = vec![Vec::new(); n];
        for &(u, v, w) in edges {
            for (a, b) in [(u, v), (v, u)] {
                match lists[a].iter_mut().find(|e| e.0 == b as u32) {
                    Some(e) => e.1 = e.1.min(w),
                    None => lists[a].push((b as u32, w)),
                }
            }
        }
        let mut offsets = vec![0];
        let (mut targets, mut weights) = (Vec::new(), Vec::new());
        for list in &mut lists {
            list.sort_by_key(|e| e.0);
            targets.extend(list.iter().map(|e| e.0));
            weights.extend(list.iter().map(|e| e.1));
            offsets.push(targets.len());
        }
        Adjacency::from_csr(&offsets, targets, weights)
    }

    #[test]
    fn edits_match_a_rebuild_of_the_same_edges() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |m: usize| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % m as u64) as usize
        };
        let mut n = 20;
        let mut edges: Vec<(usize, usize, f32)> = Vec::new();
        let mut adj = reference(n, &edges);
        for round in 0..3000 {
            if round % 100 == 99 {
                n += 3;
                adj.grow(n);
            }
            let (u, v) = (next(n), next(n));
            if u == v {
                continue;
            }
            let w = next(1000) as f32;
            let present = edges.iter().position(|e| (e.0, e.1) == (u, v) || (e.0, e.1) == (v, u));
            match (next(3), present) {
                (0, Some(p)) => {
                    edges.swap_remove(p);
                    adj.remove_edge(u, v);
                }
                (1, Some(p)) => {
                    edges[p].2 = w;
                    adj.set_weight(u, v, w);
                }
                (_, Some(p)) => {
                    edges[p].2 = edges[p].2.min(w);
                    adj.add_edge(u, v, w);
                }
                (_, None) => {
                    edges.push((u, v, w));
                    adj.add_edge(u, v, w);
                }
            }
            if round % 97 == 0 {
                assert_eq!(adj, reference(n, &edges), "round {round}");
            }
        }
        assert_eq!(adj, reference(n, &edges));
        assert_eq!(adj.live(), 2 * edges.len());
        // Segments moved and holes were reclaimed: the arrays stay within a small
        // multiple of the entries.
        assert!(adj.arrays().0.len() <= 3 * adj.live() + 128, "{} slots for {}", adj.arrays().0.len(), adj.live());
        for i in 0..n {
            assert!(adj.neighbors(i).windows(2).all(|w| w[0] < w[1]));
        }
    }
}

//! A graph taken apart and put back together (the roadmap file stores the directed
//! lists; the symmetric adjacency is rebuilt from them on load).

use super::{KeyKind, KnnError, KnnGraph};
use crate::knn::topk::EMPTY;

impl KnnGraph {
    /// The directed k-NN lists: `(keys, ids, distances)`, each `len() × k()`, row-major,
    /// ascending; empty slots are `(inf, u32::MAX, inf)`.
    #[must_use]
    pub fn directed_parts(&self) -> (&[f32], &[u32], &[f32]) {
        (&self.knn_keys, &self.knn_ids, &self.knn_dist)
    }

    /// Rebuilds a graph from [`directed_parts`](Self::directed_parts); the result equals
    /// the graph they were taken from. Inconsistent parts are an error, never a panic.
    pub fn from_directed(
        n: usize,
        k: usize,
        key_kind: KeyKind,
        keys: Vec<f32>,
        ids: Vec<u32>,
        dist: Vec<f32>,
    ) -> Result<Self, KnnError> {
        let len = n.checked_mul(k).ok_or(KnnError::TooManyPoints(n))?;
        if keys.len() != len || ids.len() != len || dist.len() != len {
            return Err(KnnError::Insert(format!(
                "directed lists of {} / {} / {} entries for {n} nodes × k = {k}",
                keys.len(),
                ids.len(),
                dist.len()
            )));
        }
        if n >= u32::MAX as usize {
            return Err(KnnError::TooManyPoints(n));
        }
        for (slot, &j) in ids.iter().enumerate() {
            if j != EMPTY && (j as usize >= n || j as usize == slot / k.max(1)) {
                return Err(KnnError::Insert(format!(
                    "node {} lists neighbour {j}, which is itself or not a node",
                    slot / k.max(1)
                )));
            }
        }
        let mut g =
            Self { n, k, key_kind, knn_keys: keys, knn_ids: ids, knn_dist: dist, adj: super::Adjacency::default() };
        g.symmetrise();
        Ok(g)
    }
}

#[cfg(test)]
mod tests {
    use crate::features::FeatureMatrix;
    use crate::knn::{exact_l2, ExactOptions, KnnGraph};

    #[test]
    fn parts_round_trip() {
        let x = FeatureMatrix::new(7, 2, (0..14).map(|v| (v * v % 11) as f32).collect()).unwrap();
        let g = exact_l2(&x, 3, &ExactOptions::default()).unwrap();
        let (keys, ids, dist) = g.directed_parts();
        let back =
            KnnGraph::from_directed(g.len(), g.k(), g.key_kind(), keys.to_vec(), ids.to_vec(), dist.to_vec()).unwrap();
        assert_eq!(back, g);
        let mut bad = ids.to_vec();
        bad[0] = 99;
        assert!(KnnGraph::from_directed(7, 3, g.key_kind(), keys.to_vec(), bad, dist.to_vec()).is_err());
        assert!(KnnGraph::from_directed(7, 2, g.key_kind(), keys.to_vec(), ids.to_vec(), dist.to_vec()).is_err());
    }
}

//! How evenly a graph's nodes cover their space, read off the k-NN lists.
//!
//! A recording covers the robot's configuration space unevenly (a video most of all: it
//! follows the motion), and a roadmap is only as good as its sparsest region. Two signs
//! tell a user to record more: nodes whose `k`-th nearest neighbour is far (few nodes
//! around them), and nodes whose whole k-NN list is their own frames of the recording (no
//! other pass of the motion comes near: the roadmap there is a single chain).

use serde::{Deserialize, Serialize};

use super::KnnGraph;

/// How evenly a graph's nodes cover their space ([`KnnGraph::coverage`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Coverage {
    /// Each node's distance to its `k`-th nearest node (the radius of its neighbourhood):
    /// median, 90th percentile and largest, in the metric's units.
    pub radius_median: f32,
    /// The 90th percentile of the radius.
    pub radius_p90: f32,
    /// The largest radius.
    pub radius_max: f32,
    /// The node with the largest radius: the middle of the sparsest region.
    pub sparsest_node: u32,
    /// The share of nodes whose radius is more than twice the median: regions with few
    /// nodes (about 1 % for independent uniform poses of a 3-DOF arm).
    pub sparse_share: f64,
    /// The share of nodes whose every k-NN entry is within `window` frames of it in the
    /// recording: nodes that only their own pass of the motion comes near.
    pub chain_share: f64,
    /// The window of frames `chain_share` counts (the graph's `k`).
    pub window: usize,
}

impl KnnGraph {
    /// The graph's [`Coverage`], with `window` frames each side for
    /// [`Coverage::chain_share`] (nodes in recording order); `None` for a graph without
    /// k-NN entries.
    #[must_use]
    pub fn coverage(&self, window: usize) -> Option<Coverage> {
        let mut radii: Vec<(f32, u32)> = Vec::with_capacity(self.n);
        let mut chains = 0usize;
        for i in 0..self.n {
            let list: Vec<_> = self.knn(i).collect();
            let Some(last) = list.last() else { continue };
            radii.push((last.dist, i as u32));
            if list.iter().all(|nb| (nb.id as usize).abs_diff(i) <= window) {
                chains += 1;
            }
        }
        if radii.is_empty() {
            return None;
        }
        let nodes = radii.len();
        radii.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let at = |q: f64| radii[((q * (nodes - 1) as f64).round() as usize).min(nodes - 1)].0;
        let median = at(0.5);
        let (radius_max, sparsest_node) = radii[nodes - 1];
        let sparse = radii.iter().filter(|(r, _)| *r > 2.0 * median).count();
        Some(Coverage {
            radius_median: median,
            radius_p90: at(0.9),
            radius_max,
            sparsest_node,
            sparse_share: sparse as f64 / nodes as f64,
            chain_share: chains as f64 / nodes as f64,
            window,
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::features::FeatureMatrix;
    use crate::knn::{exact_l2, ExactOptions};

    #[test]
    fn a_line_with_a_gap_has_its_sparse_nodes_at_the_gap_and_is_one_chain() {
        // Points 0, 1, ..., 9 and 20, 21, ..., 29 on a line, in order, k = 2.
        let xs: Vec<f32> = (0..10).chain(20..30).map(|v| v as f32).collect();
        let x = FeatureMatrix::new(20, 1, xs).unwrap();
        let g = exact_l2(&x, 2, &ExactOptions::default()).unwrap();
        let c = g.coverage(2).unwrap();
        // Inner points: neighbours at ±1, radius 1; the four ends of the runs: radius 2.
        assert_eq!(c.radius_median, 1.0);
        assert_eq!(c.radius_max, 2.0);
        assert_eq!(c.sparse_share, 0.0, "twice the median is not more than it");
        // Every list is its node's own frames: the recording is one chain.
        assert_eq!(c.chain_share, 1.0);
        assert_eq!(g.coverage(0).unwrap().chain_share, 0.0);
        // A point far out: its radius is far beyond twice the median.
        let xs: Vec<f32> = (0..10).map(|v| v as f32).chain([100.0]).collect();
        let g = exact_l2(&FeatureMatrix::new(11, 1, xs).unwrap(), 2, &ExactOptions::default()).unwrap();
        let c = g.coverage(2).unwrap();
        assert_eq!((c.sparsest_node, c.radius_max), (10, 92.0));
        assert!((c.sparse_share - 1.0 / 11.0).abs() < 1e-12, "{c:?}");
    }
}

//! Visual inverse kinematics: locate a new image on the roadmap.
//!
//! The query's `k` nearest nodes span a patch of the manifold (a local chart). The query
//! is written as an affine combination of them with the weights of locally linear
//! embedding — minimise `‖x − Σ w_j x_j‖²` subject to `Σ w_j = 1`, regularised — then
//! negative weights are clipped and the rest renormalised, so the estimate stays inside
//! the patch. When the nodes have joints, the estimated joints are the weighted circular
//! mean of theirs (`atan2(Σ w sin q, Σ w cos q)` per joint). `st-hausdorff` has no
//! vectors: its weights are inverse distances.
//!
//! ```
//! use vrm_core::ik::{circular_mean, lle_weights};
//!
//! // The midpoint of two points is their equal mix.
//! let w = lle_weights(&[1.0, 0.0], &[vec![0.0, 0.0], vec![2.0, 0.0]], 1e-3);
//! assert!((w[0] - 0.5).abs() < 1e-6 && (w[1] - 0.5).abs() < 1e-6);
//! // The circular mean of 350 and 10 degrees is 0, not 180.
//! let m = circular_mean(&[350f64.to_radians(), 10f64.to_radians()], &[0.5, 0.5]);
//! assert!(m.abs() < 1e-9);
//! ```

use serde::Serialize;

use crate::roadmap::{QueryFeatures, Roadmap};

/// A neighbour whose joints differ from the nearest node's by more than this (radians,
/// in any joint) is taken for a visual alias and left out of the joint average.
pub const ALIAS_RADIUS: f64 = 0.6;

/// One node of an IK estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Weighted {
    /// Roadmap node.
    pub node: usize,
    /// Its weight (the weights sum to 1).
    pub weight: f64,
    /// The metric's distance from the query.
    pub distance: f32,
}

/// Where a query lies on the roadmap.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IkEstimate {
    /// The nearest nodes with their interpolation weights, nearest first.
    pub neighbors: Vec<Weighted>,
    /// The estimated joints, when the roadmap's nodes have joints.
    pub joints: Option<Vec<f64>>,
}

/// Locates a query among its `k` nearest nodes (see the [module docs](self)).
#[must_use]
pub fn locate(roadmap: &Roadmap, query: &QueryFeatures, k: usize) -> IkEstimate {
    let near = roadmap.nearest(query, k.max(1), |_| true);
    let weights: Vec<f64> = match query {
        QueryFeatures::Vector(q) | QueryFeatures::Image(q) => {
            let nodes: Vec<Vec<f32>> = near.iter().filter_map(|n| roadmap.node_vector(n.id as usize)).collect();
            if nodes.len() == near.len() {
                lle_weights(q, &nodes, 1e-3)
            } else {
                inverse_distance(&near)
            }
        }
        QueryFeatures::Shapes(_) => inverse_distance(&near),
    };
    let neighbors: Vec<Weighted> = near
        .iter()
        .zip(&weights)
        .map(|(n, &weight)| Weighted { node: n.id as usize, weight, distance: n.dist })
        .collect();
    let joints = neighbors
        .iter()
        .map(|w| roadmap.nodes().get(w.node).and_then(|n| n.joints.clone()))
        .collect::<Option<Vec<Vec<f64>>>>()
        .filter(|j| !j.is_empty())
        .map(|per_node| {
            // Neighbours in image space that are far from the nearest one in joint space
            // are visual aliases (poses the cameras cannot tell apart, such as an arm
            // mirrored through its base): averaging across them would land between the
            // branches, so only the nearest node's branch is averaged.
            let branch: Vec<f64> = per_node
                .iter()
                .zip(&weights)
                .map(|(q, &w)| {
                    let far = q
                        .iter()
                        .zip(&per_node[0])
                        .any(|(a, b)| crate::features::circular_distance(*a, *b) > ALIAS_RADIUS);
                    if far {
                        0.0
                    } else {
                        w
                    }
                })
                .collect();
            let total: f64 = branch.iter().sum();
            let w: Vec<f64> = if total > 0.0 {
                branch.iter().map(|v| v / total).collect()
            } else {
                (0..branch.len()).map(|i| f64::from(u8::from(i == 0))).collect()
            };
            let dof = per_node[0].len();
            (0..dof)
                .map(|d| {
                    let angles: Vec<f64> = per_node.iter().map(|q| q.get(d).copied().unwrap_or(0.0)).collect();
                    circular_mean(&angles, &w)
                })
                .collect()
        });
    IkEstimate { neighbors, joints }
}

fn inverse_distance(near: &[crate::knn::Neighbor]) -> Vec<f64> {
    if let Some(exact) = near.iter().position(|n| n.dist == 0.0) {
        return (0..near.len()).map(|i| f64::from(u8::from(i == exact))).collect();
    }
    let inv: Vec<f64> = near.iter().map(|n| 1.0 / f64::from(n.dist).max(1e-12)).collect();
    let total: f64 = inv.iter().sum();
    inv.iter().map(|v| v / total.max(1e-300)).collect()
}

/// Locally-linear-embedding weights of `x` on `nodes` (sum 1, negatives clipped, then
/// renormalised); `reg` scales the regulariser by the trace of the local Gram matrix.
#[must_use]
pub fn lle_weights(x: &[f32], nodes: &[Vec<f32>], reg: f64) -> Vec<f64> {
    let m = nodes.len();
    if m == 0 {
        return Vec::new();
    }
    let diffs: Vec<Vec<f64>> = nodes.iter().map(|n| x.iter().zip(n).map(|(a, b)| f64::from(a - b)).collect()).collect();
    let mut c = vec![0.0f64; m * m];
    for a in 0..m {
        for b in a..m {
            let v: f64 = diffs[a].iter().zip(&diffs[b]).map(|(p, q)| p * q).sum();
            c[a * m + b] = v;
            c[b * m + a] = v;
        }
    }
    let trace: f64 = (0..m).map(|i| c[i * m + i]).sum();
    let eps = reg * trace.max(1e-12);
    for i in 0..m {
        c[i * m + i] += eps;
    }
    let mut w = solve(&mut c, vec![1.0; m], m).unwrap_or_else(|| vec![1.0; m]);
    for v in &mut w {
        *v = v.max(0.0);
    }
    let total: f64 = w.iter().sum();
    if total > 0.0 {
        w.iter().map(|v| v / total).collect()
    } else {
        vec![1.0 / m as f64; m]
    }
}

/// Gaussian elimination with partial pivoting; `None` for a singular system.
fn solve(a: &mut [f64], mut b: Vec<f64>, m: usize) -> Option<Vec<f64>> {
    for col in 0..m {
        let pivot = (col..m).max_by(|&i, &j| a[i * m + col].abs().total_cmp(&a[j * m + col].abs()))?;
        if a[pivot * m + col].abs() < 1e-300 {
            return None;
        }
        if pivot != col {
            for k in 0..m {
                a.swap(pivot * m + k, col * m + k);
            }
            b.swap(pivot, col);
        }
        for row in col + 1..m {
            let f = a[row * m + col] / a[col * m + col];
            for k in col..m {
                a[row * m + k] -= f * a[col * m + k];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; m];
    for row in (0..m).rev() {
        let s: f64 = (row + 1..m).map(|k| a[row * m + k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row * m + row];
    }
    Some(x)
}

/// The weighted circular mean of angles (radians), in `(-π, π]`.
#[must_use]
pub fn circular_mean(angles: &[f64], weights: &[f64]) -> f64 {
    let (s, c) = angles.iter().zip(weights).fold((0.0, 0.0), |(s, c), (a, w)| (s + w * a.sin(), c + w * a.cos()));
    s.atan2(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lle_weights_reconstruct_points_inside_the_patch() {
        // x = 0.2 a + 0.3 b + 0.5 c exactly.
        let (a, b, c) = (vec![0.0f32, 0.0], vec![1.0, 0.0], vec![0.0, 1.0]);
        let x = [0.3f32, 0.5];
        let w = lle_weights(&x, &[a, b, c], 1e-9);
        assert_eq!(w.len(), 3, "{w:?}");
        for (got, want) in w.iter().zip([0.2, 0.3, 0.5]) {
            assert!((got - want).abs() < 1e-4, "{w:?}");
        }
        // A point outside the hull gets no negative weight.
        let w = lle_weights(&[-1.0, -1.0], &[vec![0.0, 0.0], vec![1.0, 0.0], vec![0.0, 1.0]], 1e-3);
        assert!(w.iter().all(|v| *v >= 0.0) && (w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn circular_mean_by_hand() {
        let d = f64::to_radians;
        assert!((circular_mean(&[d(170.0), d(-170.0)], &[0.5, 0.5]).abs() - d(180.0)).abs() < 1e-9);
        assert!((circular_mean(&[d(10.0), d(40.0)], &[2.0 / 3.0, 1.0 / 3.0]) - d(20.0)).abs() < d(0.2));
        assert!((circular_mean(&[d(30.0)], &[1.0]) - d(30.0)).abs() < 1e-12);
    }
}

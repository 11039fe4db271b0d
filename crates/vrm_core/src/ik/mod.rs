//! Visual inverse kinematics: locate a new image on the roadmap.
//!
//! The query's `k` nearest nodes (by the roadmap's metric) are reported with weights:
//! those of locally linear embedding — minimise `‖x − Σ w_j x_j‖²` subject to
//! `Σ w_j = 1`, regularised, negative weights clipped and the rest renormalised (for
//! `st-hausdorff`, which has no vectors, inverse distances).
//!
//! When the nodes have joints, the joints are estimated on the **local chart**
//! ([`chart_joints`]): an affine model of the images in the joints, fitted on the query's
//! [`LocateOptions::chart_nodes`] nearest nodes, each weighted by a Gaussian of its
//! distance, and inverted at the query. The images are the foregrounds blurred by a
//! Gaussian ([`blurred_vector`]): raw silhouettes are not a differentiable function of the
//! joints, blurred ones are. The nodes are first split into **branches** — groups whose
//! joints lie within [`ALIAS_RADIUS`] of each other — because images alone may not tell
//! two poses apart (an arm mirrored through its base looks almost the same); a chart is
//! fitted on each branch with a wider blur ([`LocateOptions::branch_blur`]), the branch
//! whose chart explains the query best (smallest residual) is kept, and its chart at the
//! finer blur gives the joints. Without the query's foregrounds, or when no chart can be
//! fitted, the joints are the weighted circular mean of the `k` nodes' joints on the
//! nearest node's branch ([`JointsSource`] says which).
//!
//! How much the chart gains over the weighted mean, and how many poses the branch choice
//! keeps off the mirrored branch, is measured in docs/performance.md ("Visual IK: the
//! local chart against the weighted mean").
//!
//! ```
//! use vrm_core::ik::{chart_joints, circular_mean, lle_weights};
//!
//! // The midpoint of two points is their equal mix.
//! let w = lle_weights(&[1.0, 0.0], &[vec![0.0, 0.0], vec![2.0, 0.0]], 1e-3);
//! assert!((w[0] - 0.5).abs() < 1e-6 && (w[1] - 0.5).abs() < 1e-6);
//! // The circular mean of 350 and 10 degrees is 0, not 180.
//! let m = circular_mean(&[350f64.to_radians(), 10f64.to_radians()], &[0.5, 0.5]);
//! assert!(m.abs() < 1e-9);
//! // Images x = (2q, q) of one joint: the chart inverts them between and beyond nodes.
//! let nodes: Vec<Vec<f32>> = vec![vec![0.0, 0.0], vec![0.2, 0.1], vec![0.4, 0.2]];
//! let refs: Vec<&[f32]> = nodes.iter().map(Vec::as_slice).collect();
//! let joints = vec![vec![0.0], vec![0.1], vec![0.2]];
//! let at = chart_joints(&[0.5, 0.25], &refs, &joints, &[1.0; 3], 2.0).unwrap();
//! assert!((at.joints[0] - 0.25).abs() < 1e-6);
//! ```

mod chart;

use rayon::prelude::*;
use serde::Serialize;

use crate::features::blurred_vector;
use crate::image::RgbImage;
use crate::roadmap::{QueryFeatures, Roadmap};

pub use chart::{chart_joints, ChartEstimate};

/// Nodes whose joints differ from a branch's first node by no more than this (radians,
/// in every joint) are on its branch; farther ones are taken for visual aliases.
pub const ALIAS_RADIUS: f64 = 0.6;

/// How [`locate`] works.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LocateOptions {
    /// Nearest nodes reported with their weights, and averaged when no chart can be
    /// fitted (default 6).
    pub k: usize,
    /// Nearest nodes the local chart is fitted on (default 60).
    pub chart_nodes: usize,
    /// A node at distance `d` from the query weighs `exp(−chart_kernel · (d / d_max)²)`,
    /// `d_max` the farthest chart node's distance (default 8: the chart's weight is on
    /// its nearest fifth or so).
    pub chart_kernel: f64,
    /// Blur of the chart's images, σ as a fraction of each view's longer side (default
    /// 0.08: 8 px on a 100 px view).
    pub chart_blur: f64,
    /// Blur of the images that choose the branch (default 0.16).
    pub branch_blur: f64,
    /// Fewest nodes a branch needs for its chart (default 5).
    pub min_branch_nodes: usize,
    /// A chart's solution may lie this many times the chart's extent from its nodes'
    /// mean (default 1.5; farther is not trusted).
    pub reach: f64,
}

impl Default for LocateOptions {
    fn default() -> Self {
        Self {
            k: 6,
            chart_nodes: 60,
            chart_kernel: 8.0,
            chart_blur: 0.08,
            branch_blur: 0.16,
            min_branch_nodes: 5,
            reach: 1.5,
        }
    }
}

/// Where an estimate's joints come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointsSource {
    /// The local chart of the branch that explains the query best.
    Chart,
    /// The weighted circular mean of the nearest nodes' joints (no chart could be fitted,
    /// or the query's foregrounds were not given).
    Neighbors,
}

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
    /// How the joints were estimated (`None` without joints).
    pub joints_from: Option<JointsSource>,
}

/// Locates a query among the roadmap's nodes (see the [module docs](self));
/// `foregrounds` are the query's preprocessed views (in the roadmap's camera order), for
/// the local chart.
#[must_use]
pub fn locate(
    roadmap: &Roadmap,
    query: &QueryFeatures,
    foregrounds: Option<&[RgbImage]>,
    options: &LocateOptions,
) -> IkEstimate {
    let k = options.k.max(1);
    let wide = roadmap.nearest(query, k.max(options.chart_nodes), |_| true);
    let near = &wide[..k.min(wide.len())];
    let weights: Vec<f64> = match query {
        QueryFeatures::Vector(q) | QueryFeatures::Image(q) => {
            let nodes: Vec<Vec<f32>> = near.iter().filter_map(|n| roadmap.node_vector(n.id as usize)).collect();
            if nodes.len() == near.len() {
                lle_weights(q, &nodes, 1e-3)
            } else {
                inverse_distance(near)
            }
        }
        QueryFeatures::Shapes(_) => inverse_distance(near),
    };
    let neighbors: Vec<Weighted> = near
        .iter()
        .zip(&weights)
        .map(|(n, &weight)| Weighted { node: n.id as usize, weight, distance: n.dist })
        .collect();
    let joints_of = |id: u32| roadmap.nodes().get(id as usize).and_then(|n| n.joints.clone()).filter(|j| !j.is_empty());
    let Some(per_node) = near.iter().map(|n| joints_of(n.id)).collect::<Option<Vec<Vec<f64>>>>() else {
        return IkEstimate { neighbors, joints: None, joints_from: None };
    };
    let chart = foregrounds.and_then(|fg| {
        let wide_joints = wide.iter().map(|n| joints_of(n.id)).collect::<Option<Vec<_>>>()?;
        chart_estimate(roadmap, &wide, &wide_joints, fg, options)
    });
    let (joints, from) = match chart {
        Some(joints) => (joints, JointsSource::Chart),
        None => (branch_mean(&per_node, &weights), JointsSource::Neighbors),
    };
    IkEstimate { neighbors, joints: Some(joints), joints_from: Some(from) }
}

/// The weighted circular mean of the nodes' joints on the first node's branch.
fn branch_mean(per_node: &[Vec<f64>], weights: &[f64]) -> Vec<f64> {
    // Neighbours in image space that are far from the nearest one in joint space are
    // visual aliases (poses the cameras cannot tell apart, such as an arm mirrored
    // through its base): averaging across them would land between the branches, so
    // only the nearest node's branch is averaged.
    let branch: Vec<f64> =
        per_node.iter().zip(weights).map(|(q, &w)| if same_branch(q, &per_node[0]) { w } else { 0.0 }).collect();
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
}

/// Whether two poses are within [`ALIAS_RADIUS`] of each other in every joint.
fn same_branch(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| crate::features::circular_distance(*x, *y) <= ALIAS_RADIUS)
}

/// The joints on the chart of the branch (of the `wide` nodes, nearest first) whose
/// chart at the branch blur explains the query best, refined at the chart blur; `None`
/// when no branch has a chart.
fn chart_estimate(
    roadmap: &Roadmap,
    wide: &[crate::knn::Neighbor],
    joints: &[Vec<f64>],
    foregrounds: &[RgbImage],
    options: &LocateOptions,
) -> Option<Vec<f64>> {
    let node_images: Vec<Vec<RgbImage>> =
        wide.iter().map(|n| roadmap.try_foregrounds(n.id as usize).ok()).collect::<Option<_>>()?;
    let far = f64::from(wide.last()?.dist);
    let kernel: Vec<f64> = wide
        .iter()
        .map(|n| {
            let d = if far > 0.0 { f64::from(n.dist) / far } else { 0.0 };
            (-options.chart_kernel * d * d).exp()
        })
        .collect();
    let vectors = |fraction: f64, members: &[usize]| -> Vec<Vec<f32>> {
        members.par_iter().map(|&i| blurred_vector(&node_images[i], fraction)).collect()
    };
    let fit = |query: &[f32], vecs: &[Vec<f32>], members: &[usize]| {
        let refs: Vec<&[f32]> = vecs.iter().map(Vec::as_slice).collect();
        let js: Vec<Vec<f64>> = members.iter().map(|&i| joints[i].clone()).collect();
        let ws: Vec<f64> = members.iter().map(|&i| kernel[i]).collect();
        chart_joints(query, &refs, &js, &ws, options.reach)
    };
    let coarse_query = blurred_vector(foregrounds, options.branch_blur);
    let mut best: Option<(f64, Vec<usize>, Vec<f64>)> = None;
    for members in branches(joints) {
        if members.len() < options.min_branch_nodes.max(1) {
            continue;
        }
        if let Some(c) = fit(&coarse_query, &vectors(options.branch_blur, &members), &members) {
            if best.as_ref().is_none_or(|(residual, ..)| c.residual < *residual) {
                best = Some((c.residual, members, c.joints));
            }
        }
    }
    let (_, members, coarse) = best?;
    let fine = fit(&blurred_vector(foregrounds, options.chart_blur), &vectors(options.chart_blur, &members), &members);
    Some(fine.map_or(coarse, |c| c.joints))
}

/// Splits nodes (nearest first) into branches: the first node not yet on a branch starts
/// one, with every node not yet on a branch within [`ALIAS_RADIUS`] of it.
fn branches(joints: &[Vec<f64>]) -> Vec<Vec<usize>> {
    let mut taken = vec![false; joints.len()];
    let mut out = Vec::new();
    while let Some(seed) = taken.iter().position(|t| !t) {
        let members: Vec<usize> =
            (0..joints.len()).filter(|&i| !taken[i] && same_branch(&joints[i], &joints[seed])).collect();
        for &i in &members {
            taken[i] = true;
        }
        out.push(members);
    }
    out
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

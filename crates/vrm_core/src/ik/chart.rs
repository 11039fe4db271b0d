//! The local chart of visual IK: an affine model of the images in the joints, fitted on
//! nodes near the query and inverted at the query.
//!
//! Near a node, images blurred at the scale of the chart
//! ([`crate::features::blurred_vector`]) are to first order an affine function of the
//! joints, `x ≈ x̄ + J (q − q̄)`, with `q̄` and `x̄` the weighted means of the chart's nodes. With the nodes' joints known, `J` (image
//! dimensions × joints) is the weighted least-squares fit `J = M S⁻¹`, `S = Σ w Δq Δqᵀ`,
//! `M = Σ w Δx Δqᵀ`; the query's joints are the least-squares solution of
//! `J (q − q̄) = x − x̄`. Unlike a weighted average of the nodes' joints, this reaches
//! poses between the nodes and beyond the nearest ones. Only `dof × dof` systems are
//! solved: `Jᵀ J = S⁻¹ (Mᵀ M) S⁻¹` and `Jᵀ r = S⁻¹ Mᵀ r`, so the image dimension enters
//! in `O(nodes × dim × dof)` sums.

use nalgebra::{DMatrix, DVector};

/// A query located on a local chart.
#[derive(Clone, Debug, PartialEq)]
pub struct ChartEstimate {
    /// The query's joints (radians, in `(-π, π]`).
    pub joints: Vec<f64>,
    /// The squared distance from the query to the chart's image at those joints: how
    /// well the chart explains the query (compared between charts of one query).
    pub residual: f64,
}

/// The joints of `query` on the chart of `nodes` (vectors of the query's length) whose
/// joints are `joints` (radians, revolute: offsets are taken on the circle from
/// `joints[0]`), weighted by `weights` (negative and non-finite weights count as 0).
///
/// `None` when the chart cannot be fitted or inverted: lengths that differ, fewer than
/// `dof + 1` nodes of positive weight, no spread in the joints or in the images, or a
/// solution further from the nodes' weighted mean (in joint space) than `reach` times the
/// farthest node of positive weight.
#[must_use]
pub fn chart_joints(
    query: &[f32],
    nodes: &[&[f32]],
    joints: &[Vec<f64>],
    weights: &[f64],
    reach: f64,
) -> Option<ChartEstimate> {
    let dof = joints.first()?.len();
    let dim = query.len();
    if dof == 0
        || nodes.len() != joints.len()
        || nodes.len() != weights.len()
        || joints.iter().any(|q| q.len() != dof)
        || nodes.iter().any(|x| x.len() != dim)
    {
        return None;
    }
    let positive = |v: f64| v.is_finite() && v > 0.0;
    let total: f64 = weights.iter().copied().filter(|&v| positive(v)).sum();
    if weights.iter().filter(|&&v| positive(v)).count() < dof + 1 {
        return None;
    }
    let w: Vec<f64> = weights.iter().map(|&v| if positive(v) { v / total } else { 0.0 }).collect();
    let reference = &joints[0];
    let offsets: Vec<DVector<f64>> =
        joints.iter().map(|q| DVector::from_iterator(dof, q.iter().zip(reference).map(|(a, b)| wrap(a - b)))).collect();
    let mean_q = offsets.iter().zip(&w).fold(DVector::zeros(dof), |s, (d, &wj)| s + d * wj);
    let dq: Vec<DVector<f64>> = offsets.iter().map(|d| d - &mean_q).collect();
    let mut mean_x = vec![0.0f64; dim];
    for (x, &wj) in nodes.iter().zip(&w) {
        for (s, &v) in mean_x.iter_mut().zip(x.iter()) {
            *s += wj * f64::from(v);
        }
    }
    let mut s = DMatrix::<f64>::zeros(dof, dof);
    for (d, &wj) in dq.iter().zip(&w) {
        s += d * d.transpose() * wj;
    }
    // Mᵀ (joints × image dimensions).
    let mut mt = DMatrix::<f64>::zeros(dof, dim);
    for ((x, d), &wj) in nodes.iter().zip(&dq).zip(&w) {
        if wj == 0.0 {
            continue;
        }
        for (i, (&v, mu)) in x.iter().zip(&mean_x).enumerate() {
            let y = wj * (f64::from(v) - mu);
            for a in 0..dof {
                mt[(a, i)] += y * d[a];
            }
        }
    }
    let s_inv = ridge(s)?.try_inverse()?;
    let r = DVector::from_iterator(dim, query.iter().zip(&mean_x).map(|(&v, mu)| f64::from(v) - mu));
    let jtj = &s_inv * (&mt * mt.transpose()) * &s_inv;
    let jtr = &s_inv * (&mt * &r);
    let step = ridge(jtj.clone())?.lu().solve(&jtr)?;
    let spread = dq.iter().zip(&w).filter(|(_, &wj)| wj > 0.0).map(|(d, _)| d.norm()).fold(0.0, f64::max);
    if !step.iter().all(|v| v.is_finite()) || step.norm() > reach * spread {
        return None;
    }
    let residual = r.norm_squared() - 2.0 * step.dot(&jtr) + (step.transpose() * &jtj * &step)[(0, 0)];
    Some(ChartEstimate {
        joints: reference.iter().zip(mean_q.iter()).zip(step.iter()).map(|((r, m), s)| wrap(r + m + s)).collect(),
        residual: residual.max(0.0),
    })
}

/// `a` with a small ridge (a millionth of its trace) on the diagonal; `None` when the
/// trace is not positive and finite (no spread).
fn ridge(mut a: DMatrix<f64>) -> Option<DMatrix<f64>> {
    let trace = a.trace();
    if !(trace.is_finite() && trace > 0.0) {
        return None;
    }
    for i in 0..a.nrows() {
        a[(i, i)] += 1e-6 * trace;
    }
    Some(a)
}

/// An angle in `(-π, π]`.
fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = a.rem_euclid(t);
    if w > std::f64::consts::PI {
        w - t
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Images that are an affine function of the joints are inverted exactly, anywhere
    /// inside the chart and beyond its nodes (within reach), across the ±π seam too.
    #[test]
    fn an_affine_image_map_is_inverted_exactly() {
        let a = [[2.0, -1.0], [0.5, 3.0], [1.0, 1.0], [-2.0, 0.25]];
        let image = |q: [f64; 2], at: [f64; 2]| -> Vec<f32> {
            let d = [wrap(q[0] - at[0]), wrap(q[1] - at[1])];
            a.iter().map(|row| (10.0 + row[0] * d[0] + row[1] * d[1]) as f32).collect()
        };
        for centre in [[0.3, -0.2], [3.1, -3.1]] {
            let offsets = [[0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [-0.1, 0.05], [0.07, -0.08]];
            let joints: Vec<Vec<f64>> =
                offsets.iter().map(|o| vec![wrap(centre[0] + o[0]), wrap(centre[1] + o[1])]).collect();
            let vecs: Vec<Vec<f32>> = joints.iter().map(|q| image([q[0], q[1]], centre)).collect();
            let refs: Vec<&[f32]> = vecs.iter().map(Vec::as_slice).collect();
            for target in [[0.03, 0.04], [-0.05, -0.02], [0.15, 0.1]] {
                let truth = [wrap(centre[0] + target[0]), wrap(centre[1] + target[1])];
                let est = chart_joints(&image(truth, centre), &refs, &joints, &[1.0, 2.0, 1.0, 0.5, 1.0], 2.0)
                    .expect("a well-posed chart");
                for (e, t) in est.joints.iter().zip(truth) {
                    assert!(wrap(e - t).abs() < 1e-6, "centre {centre:?} target {target:?}: {:?}", est.joints);
                }
                assert!(est.residual < 1e-6, "an image of the chart: {}", est.residual);
            }
        }
    }

    #[test]
    fn the_residual_is_the_distance_to_the_charts_image() {
        // One joint, images (q, 0): a query off the line by 3 has residual 9.
        let joints: Vec<Vec<f64>> = vec![vec![0.0], vec![0.1], vec![0.2]];
        let vecs: Vec<Vec<f32>> = vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![2.0, 0.0]];
        let refs: Vec<&[f32]> = vecs.iter().map(Vec::as_slice).collect();
        let est = chart_joints(&[1.5, 3.0], &refs, &joints, &[1.0; 3], 2.0).unwrap();
        assert!((est.joints[0] - 0.15).abs() < 1e-6, "{est:?}");
        assert!((est.residual - 9.0).abs() < 1e-4, "{est:?}");
    }

    #[test]
    fn degenerate_charts_give_none() {
        let joints: Vec<Vec<f64>> = vec![vec![0.0], vec![0.1], vec![0.2]];
        let vecs: Vec<Vec<f32>> = vec![vec![0.0], vec![1.0], vec![2.0]];
        let refs: Vec<&[f32]> = vecs.iter().map(Vec::as_slice).collect();
        // Too few weighted nodes, no spread in the joints or the images, lengths that differ.
        assert!(chart_joints(&[1.0], &refs, &joints, &[1.0, 0.0, -1.0], 2.0).is_none());
        assert!(chart_joints(&[1.0], &refs, &vec![vec![0.1]; 3], &[1.0; 3], 2.0).is_none());
        let flat: Vec<&[f32]> = vec![&[1.0], &[1.0], &[1.0]];
        assert!(chart_joints(&[1.0], &flat, &joints, &[1.0; 3], 2.0).is_none());
        assert!(chart_joints(&[1.0, 2.0], &refs, &joints, &[1.0; 3], 2.0).is_none());
        assert!(chart_joints(&[1.0], &refs, &joints, &[1.0; 2], 2.0).is_none());
        assert!(chart_joints(&[1.0], &refs, &[], &[], 2.0).is_none());
        // Beyond reach: the query's image is 10 node spacings off the chart.
        assert!(chart_joints(&[20.0], &refs, &joints, &[1.0; 3], 2.0).is_none());
        assert!(chart_joints(&[2.1], &refs, &joints, &[1.0; 3], 2.0).is_some());
    }
}

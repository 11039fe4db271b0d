//! The roadmap graph laid out in three dimensions by its own geodesics: landmark Isomap
//! (de Silva and Tenenbaum, *Global versus local methods in nonlinear dimensionality
//! reduction*, 2003), for display.
//!
//! Isomap places nodes so that Euclidean distances follow shortest-path distances on the
//! k-NN graph, which is what makes the torus of a 2-link arm look like a torus, where the
//! first principal components of the images show a ball. Landmark Isomap keeps it linear in
//! the nodes:
//! 1. per connected component, `L` landmarks chosen by max–min distance (each the node
//!    farthest, along the graph, from those chosen so far; the first the node farthest from
//!    the component's smallest node), one Dijkstra each;
//! 2. classical MDS of the landmarks' squared geodesic distances `Δ` (`B = -½ H Δ H`,
//!    eigenvectors by [`symmetric_eigen`]), the three largest positive eigenvalues kept;
//! 3. every node placed by distance-based triangulation from its squared distances to the
//!    landmarks, `x = -½ L♯ (δ_x − δ_μ)` (`L♯` the pseudo-inverse of the landmark
//!    coordinates, `δ_μ` the mean column of `Δ`). A landmark lands exactly on its MDS
//!    coordinates.
//!
//! Cost: `L + 1` Dijkstras over the graph and an `L × L` eigen-decomposition per
//! component: about a second for 100,000 nodes at the default 64 landmarks. The result is
//! deterministic (no random start): same graph, same positions, bit for bit. Each axis's
//! sign puts its largest-magnitude landmark coordinate on the positive side; coordinates are
//! divided by the largest component's standard deviation along its first axis, so the cloud
//! spans a few units whatever the metric's scale. Components are laid side by side along the
//! first axis, largest first; components of fewer than four nodes are placed on a line.
//!
//! ```
//! use vrm_core::embed::{landmark_isomap, IsomapOptions};
//! use vrm_core::features::FeatureMatrix;
//! use vrm_core::knn::{exact_l2, ExactOptions};
//!
//! // 200 points on a circle: its k-NN graph is a ring, and Isomap lays it out as one.
//! let n = 200;
//! let data: Vec<f32> = (0..n)
//!     .flat_map(|i| {
//!         let a = i as f32 / n as f32 * std::f32::consts::TAU;
//!         [a.cos(), a.sin()]
//!     })
//!     .collect();
//! let x = FeatureMatrix::new(n, 2, data).unwrap();
//! let graph = exact_l2(&x, 4, &ExactOptions::default()).unwrap();
//! let e = landmark_isomap(&graph, &IsomapOptions::default()).unwrap();
//! assert_eq!(e.positions.len(), n);
//! assert_eq!(e.components, 1);
//! // Two axes carry the ring; the third nearly nothing.
//! assert!(e.eigenvalues[1] > 0.5 * e.eigenvalues[0]);
//! assert!(e.eigenvalues[2] < 0.15 * e.eigenvalues[0]);
//! ```

use crate::dimension::{symmetric_eigen, DimensionError};
use crate::knn::KnnGraph;
use crate::search::dijkstra;

/// Options of [`landmark_isomap`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IsomapOptions {
    /// Landmarks in all, shared among the components by their sizes (at least 4 each, at
    /// most the component's size). Default 64.
    pub landmarks: usize,
}

impl Default for IsomapOptions {
    fn default() -> Self {
        Self { landmarks: 64 }
    }
}

/// A 3-D layout of every node of a graph.
#[derive(Clone, Debug, PartialEq)]
pub struct GeodesicEmbedding {
    /// One position per node, in node order.
    pub positions: Vec<[f32; 3]>,
    /// The largest component's three largest MDS eigenvalues (of `B`, before scaling);
    /// zero where `B` has fewer positive ones.
    pub eigenvalues: [f64; 3],
    /// Connected components of the graph.
    pub components: usize,
    /// Landmarks used, over all components.
    pub landmarks: usize,
}

/// Lays `graph` out in 3-D by landmark Isomap (see the [module docs](self)).
pub fn landmark_isomap(graph: &KnnGraph, options: &IsomapOptions) -> Result<GeodesicEmbedding, DimensionError> {
    let n = graph.len();
    let comps = graph.connected_components();
    let sizes = comps.sizes();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); comps.count];
    for (i, &l) in comps.labels.iter().enumerate() {
        members[l as usize].push(i);
    }
    // Largest first; ties by label (the smallest node), so the order is fixed.
    let mut order: Vec<usize> = (0..comps.count).collect();
    order.sort_by(|&a, &b| sizes[b].cmp(&sizes[a]).then(a.cmp(&b)));

    let mut local: Vec<Option<Layout>> = vec![None; comps.count];
    let mut landmarks_used = 0;
    for &c in &order {
        let size = sizes[c];
        if size < 4 {
            continue;
        }
        let share = (options.landmarks.max(4) as f64 * size as f64 / n as f64).round() as usize;
        let count = share.max(4).min(size);
        let layout = embed_component(graph, &members[c], count)?;
        landmarks_used += layout.landmarks;
        local[c] = Some(layout);
    }
    let largest = order.first().and_then(|&c| local[c].as_ref());
    let eigenvalues = largest.map_or([0.0; 3], |l| l.eigenvalues);
    let scale =
        largest.map(|l| l.eigenvalues[0] / l.landmarks as f64).filter(|v| *v > 0.0).map_or(1.0, |v| 1.0 / v.sqrt());

    let mut positions = vec![[0.0f32; 3]; n];
    let mut next_x = 0.0f64;
    const GAP: f64 = 1.0;
    for &c in &order {
        let nodes = &members[c];
        match &local[c] {
            Some(layout) => {
                let (lo, hi) = layout.coords.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p[0] * scale), hi.max(p[0] * scale))
                });
                let shift = if c == order[0] { 0.0 } else { next_x - lo };
                for (&i, p) in nodes.iter().zip(&layout.coords) {
                    positions[i] = [(p[0] * scale + shift) as f32, (p[1] * scale) as f32, (p[2] * scale) as f32];
                }
                next_x = hi + shift + GAP;
            }
            None => {
                // Too small for MDS: a short line at the next free place.
                for (t, &i) in nodes.iter().enumerate() {
                    positions[i] = [(next_x + 0.25 * t as f64) as f32, 0.0, 0.0];
                }
                next_x += 0.25 * nodes.len() as f64 + GAP;
            }
        }
    }
    Ok(GeodesicEmbedding { positions, eigenvalues, components: comps.count, landmarks: landmarks_used })
}

/// One component's unscaled coordinates, aligned with its member list.
#[derive(Clone, Debug)]
struct Layout {
    coords: Vec<[f64; 3]>,
    eigenvalues: [f64; 3],
    landmarks: usize,
}

/// Landmark MDS of the component `nodes` (ascending node indices) with `count` landmarks.
fn embed_component(graph: &KnnGraph, nodes: &[usize], count: usize) -> Result<Layout, DimensionError> {
    let Some(&first) = nodes.first() else {
        return Ok(Layout { coords: Vec::new(), eigenvalues: [0.0; 3], landmarks: 0 });
    };
    // Max–min landmarks, kept as positions in the member list; `min_dist` over the members.
    // The member position farthest by `d(t)` (finite values only; ties: the smallest node),
    // and that distance.
    let far = |d: &dyn Fn(usize) -> f64| -> (usize, f64) {
        let mut best = (0, f64::NEG_INFINITY);
        for t in 0..nodes.len() {
            let v = d(t);
            if v.is_finite() && v > best.1 {
                best = (t, v);
            }
        }
        best
    };
    let start = dijkstra(graph, first, |_| true);
    let mut landmark = far(&|t| start.dist[nodes[t]]).0;
    let mut at = Vec::with_capacity(count);
    let mut rows: Vec<Vec<f64>> = Vec::with_capacity(count);
    let mut min_dist = vec![f64::INFINITY; nodes.len()];
    for _ in 0..count {
        let tree = dijkstra(graph, nodes[landmark], |_| true);
        let row: Vec<f64> = nodes.iter().map(|&i| tree.dist[i]).collect();
        for (m, &d) in min_dist.iter_mut().zip(&row) {
            *m = m.min(d);
        }
        at.push(landmark);
        rows.push(row);
        let (next, gap) = far(&|t| min_dist[t]);
        if gap <= 0.0 {
            break; // every member is a landmark already (or at distance 0 from one)
        }
        landmark = next;
    }
    let l = at.len();
    let mut delta = vec![0.0f64; l * l];
    for a in 0..l {
        for b in 0..l {
            let d = 0.5 * (rows[a][at[b]] + rows[b][at[a]]);
            delta[a * l + b] = d * d;
        }
    }
    let DoubleCentred { gram, mean } = double_centre(&delta, l);
    let eig = symmetric_eigen(&gram, l)?;
    let mut eigenvalues = [0.0f64; 3];
    // Per axis: the pseudo-inverse row v_k / sqrt(λ_k), signed so that the landmark with
    // the largest |v_k| is on the positive side.
    let mut pinv: Vec<Vec<f64>> = Vec::new();
    for (k, slot) in eigenvalues.iter_mut().enumerate().take(l) {
        let lambda = eig.values[k];
        if lambda <= 1e-12 * eig.values[0].abs().max(1e-300) {
            break;
        }
        *slot = lambda;
        let v: Vec<f64> = (0..l).map(|r| eig.vectors[r * l + k]).collect();
        let big = v.iter().copied().fold(0.0f64, |best, x| if x.abs() > best.abs() { x } else { best });
        let sign = if big < 0.0 { -1.0 } else { 1.0 };
        pinv.push(v.iter().map(|x| sign * x / lambda.sqrt()).collect());
    }
    let coords = (0..nodes.len())
        .map(|t| {
            let mut p = [0.0f64; 3];
            for (k, row) in pinv.iter().enumerate() {
                let mut s = 0.0;
                for (a, r) in rows.iter().enumerate() {
                    let d = r[t];
                    s += row[a] * (d * d - mean[a]);
                }
                p[k] = -0.5 * s;
            }
            p
        })
        .collect();
    Ok(Layout { coords, eigenvalues, landmarks: l })
}

/// Classical MDS's inner-product matrix of a symmetric `m × m` matrix of squared distances
/// (row-major), and its column means.
#[derive(Clone, Debug, PartialEq)]
pub struct DoubleCentred {
    /// `B = -½ H Δ H` (`H` the centring matrix), row-major `m × m`: its eigenvectors of
    /// largest eigenvalue, scaled by their roots, are the MDS coordinates.
    pub gram: Vec<f64>,
    /// The mean of each column of `Δ` (`δ_μ` of distance-based triangulation).
    pub mean: Vec<f64>,
}

/// Double-centres the squared distances `squared` (`m × m`, row-major, symmetric): the
/// step of classical MDS that both the landmark layout and a full Isomap take.
#[must_use]
pub fn double_centre(squared: &[f64], m: usize) -> DoubleCentred {
    let mean: Vec<f64> = (0..m).map(|b| (0..m).map(|a| squared[a * m + b]).sum::<f64>() / m as f64).collect();
    let total = mean.iter().sum::<f64>() / m as f64;
    let mut gram = vec![0.0f64; m * m];
    for a in 0..m {
        for b in 0..m {
            gram[a * m + b] = -0.5 * (squared[a * m + b] - mean[a] - mean[b] + total);
        }
    }
    DoubleCentred { gram, mean }
}

/// How well a layout keeps the graph's neighbourhoods: over `samples` nodes at an even
/// stride (all of them when fewer), the mean fraction of a node's graph neighbours that are
/// among its `degree` nearest nodes in `positions` (Euclidean; ties by index). 1 when every
/// node's graph neighbours are its nearest points; about `degree / n` for a random layout.
#[must_use]
pub fn neighbourhood_preservation(graph: &KnnGraph, positions: &[[f32; 3]], samples: usize) -> f64 {
    let n = graph.len().min(positions.len());
    let m = samples.min(n);
    if m == 0 {
        return 0.0;
    }
    let mut total = 0.0;
    let mut counted = 0usize;
    let mut dist: Vec<(f32, u32)> = Vec::with_capacity(n);
    for s in 0..m {
        let i = s * n / m;
        let neighbours = graph.neighbors(i);
        if neighbours.is_empty() {
            continue;
        }
        let p = positions[i];
        dist.clear();
        dist.extend((0..n).filter(|&j| j != i).map(|j| {
            let q = positions[j];
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2), j as u32)
        }));
        let d = neighbours.len().min(dist.len());
        if d == 0 {
            continue;
        }
        dist.select_nth_unstable_by(d - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let near = &dist[..d];
        let kept = neighbours.iter().filter(|&&j| near.iter().any(|&(_, k)| k == j)).count();
        total += kept as f64 / neighbours.len() as f64;
        counted += 1;
    }
    if counted == 0 {
        0.0
    } else {
        total / counted as f64
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::features::FeatureMatrix;
    use crate::knn::{exact_l2, ExactOptions};

    fn graph(points: &[Vec<f32>], k: usize) -> KnnGraph {
        let dim = points[0].len();
        let data: Vec<f32> = points.iter().flatten().copied().collect();
        exact_l2(&FeatureMatrix::new(points.len(), dim, data).unwrap(), k, &ExactOptions::default()).unwrap()
    }

    /// Three points on a line at 0, 1 and 3: B = -½ H Δ H is the Gram matrix of the
    /// centred points (-4/3, -1/3, 5/3), by hand.
    #[test]
    fn double_centring_gives_the_gram_matrix_of_the_centred_points() {
        let x = [0.0f64, 1.0, 3.0];
        let squared: Vec<f64> = (0..9).map(|k| (x[k / 3] - x[k % 3]).powi(2)).collect();
        let DoubleCentred { gram, mean } = double_centre(&squared, 3);
        let c = [-4.0 / 3.0, -1.0 / 3.0, 5.0 / 3.0];
        for a in 0..3 {
            for b in 0..3 {
                assert!((gram[a * 3 + b] - c[a] * c[b]).abs() < 1e-12, "{a},{b}: {}", gram[a * 3 + b]);
            }
        }
        assert!((mean[0] - 10.0 / 3.0).abs() < 1e-12 && (mean[2] - 13.0 / 3.0).abs() < 1e-12, "{mean:?}");
    }

    /// A flat grid in 3-D whose graph geodesics are (nearly) its Euclidean distances:
    /// Isomap gives back the grid up to a rigid motion, so pairwise distances agree.
    #[test]
    fn a_flat_grid_comes_back_with_its_distances() {
        let mut pts = Vec::new();
        for i in 0..20 {
            for j in 0..10 {
                pts.push(vec![i as f32, j as f32, 0.0]);
            }
        }
        let g = graph(&pts, 8);
        let e = landmark_isomap(&g, &IsomapOptions { landmarks: 30 }).unwrap();
        assert_eq!(e.components, 1);
        assert!(e.eigenvalues[2] < 0.05 * e.eigenvalues[0], "{:?}", e.eigenvalues);
        // Ratio of embedded to true distances is one constant (the display scale).
        let d = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f32>().sqrt();
        let pairs = [(0usize, 199usize), (0, 9), (5, 150), (33, 77), (100, 101)];
        let ratios: Vec<f32> =
            pairs.iter().map(|&(a, b)| d(&e.positions[a], &e.positions[b]) / d(&pts[a], &pts[b])).collect();
        for r in &ratios {
            assert!((r / ratios[0] - 1.0).abs() < 0.12, "{ratios:?}");
        }
        assert!(neighbourhood_preservation(&g, &e.positions, 200) > 0.9);
    }

    /// A swiss roll (a rolled-up sheet): Isomap unrolls it, PCA-like straight distances
    /// would not. The unrolled first axis follows the roll's arc length.
    #[test]
    fn a_swiss_roll_is_unrolled() {
        let mut pts = Vec::new();
        let mut arc = Vec::new();
        for i in 0..120 {
            let t = 1.5 * std::f32::consts::PI * (1.0 + 2.0 * i as f32 / 120.0);
            for h in 0..8 {
                pts.push(vec![t * t.cos(), h as f32 * 1.5, t * t.sin()]);
                // Arc length of the spiral r = t from its start, ½(t√(1+t²) + asinh t).
                arc.push(0.5 * (t * (1.0 + t * t).sqrt() + t.asinh()));
            }
        }
        let g = graph(&pts, 10);
        let e = landmark_isomap(&g, &IsomapOptions::default()).unwrap();
        let x: Vec<f64> = e.positions.iter().map(|p| f64::from(p[0])).collect();
        let a: Vec<f64> = arc.iter().map(|&v| f64::from(v)).collect();
        let rho = crate::search::spearman(&x, &a).unwrap();
        assert!(rho.abs() > 0.98, "Spearman of axis 1 against arc length {rho}");
    }

    #[test]
    fn components_are_laid_side_by_side_and_deterministic() {
        let mut pts = Vec::new();
        for i in 0..50 {
            pts.push(vec![i as f32 * 0.1, 0.0]);
        }
        for i in 0..30 {
            pts.push(vec![100.0 + i as f32 * 0.1, 5.0]);
        }
        for i in 0..3 {
            pts.push(vec![-500.0, -500.0 + i as f32 * 0.1]);
        }
        let g = graph(&pts, 2);
        let e = landmark_isomap(&g, &IsomapOptions::default()).unwrap();
        assert_eq!(e.components, 3);
        let span = |r: std::ops::Range<usize>| {
            r.map(|i| e.positions[i][0]).fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)))
        };
        let (a, b, c) = (span(0..50), span(50..80), span(80..83));
        assert!(a.1 < b.0 && b.1 < c.0, "{a:?} {b:?} {c:?}");
        assert!(e.positions.iter().all(|p| p.iter().all(|v| v.is_finite())));
        assert_eq!(e, landmark_isomap(&g, &IsomapOptions::default()).unwrap());
    }

    #[test]
    fn preservation_of_a_random_layout_is_low() {
        let pts: Vec<Vec<f32>> = (0..300).map(|i| vec![i as f32, 0.0]).collect();
        let g = graph(&pts, 4);
        let line: Vec<[f32; 3]> = (0..300).map(|i| [i as f32, 0.0, 0.0]).collect();
        let kept = neighbourhood_preservation(&g, &line, 300);
        assert!(kept > 0.95, "{kept}");
        // A fixed scramble: i ↦ 7i mod 300 spreads neighbours apart.
        let scrambled: Vec<[f32; 3]> = (0..300).map(|i| [((i * 7) % 300) as f32, 0.0, 0.0]).collect();
        assert!(neighbourhood_preservation(&g, &scrambled, 300) < 0.2);
    }
}

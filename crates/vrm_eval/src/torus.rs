//! `vrm eval torus`: the paper's Fig. 1 on the planar 2-link arm, whose configuration
//! space is a torus. Per metric: Spearman's rank correlation between the roadmap's
//! graph distances and the true geodesic distances on the torus — under the metric the
//! images see (workspace-induced: the root-mean-square displacement of points along the
//! links, by Dijkstra on a fine grid of the torus) and under the flat torus (unit weight
//! per joint) — and the estimated DOF with its scree plot. Then a 3-D Isomap embedding
//! of one roadmap (graph geodesics, classical MDS), the paper's Fig. 1d, as CSV
//! ([`embedding_csv`]) and PLY ([`embedding_ply`]) coloured by the first joint.

use std::collections::BinaryHeap;
use std::fmt::Write as _;
use std::time::Instant;

use rayon::prelude::*;
use vrm_core::features::{circular_distance, Metric};
use vrm_core::roadmap::{BuildOptions, Roadmap};
use vrm_core::search::{dijkstra, spearman};
use vrm_pipeline::elapsed_ms;
use vrm_sim::{Scenario, Simulator};

use crate::error::ensure;
use crate::gold::node_joints;
use crate::{source, EvalError, Progress};

/// What [`run`] measures.
#[derive(Clone, Debug)]
pub struct Options {
    /// A scenario with a 2-joint arm of fully rotating joints (planar2).
    pub scenario: Scenario,
    /// Roadmap nodes (simulated frame sets).
    pub samples: usize,
    /// Seed of the roadmap's frames.
    pub seed: u64,
    /// Neighbours per node.
    pub k: usize,
    /// The metrics to correlate.
    pub metrics: Vec<Metric>,
    /// The metric of the Isomap embedding.
    pub isomap_metric: Metric,
    /// Nodes embedded by Isomap (evenly spaced; geodesics on the whole graph).
    pub isomap_nodes: usize,
    /// Source nodes of the correlation (every other node is a target).
    pub sources: usize,
    /// Cells per joint of the grid the workspace-induced geodesics are computed on.
    pub grid: usize,
}

/// One metric's roadmap against the torus.
#[derive(Debug, serde::Serialize)]
pub struct MetricResult {
    /// The metric.
    pub metric: String,
    /// Spearman against the workspace-induced torus geodesics.
    pub spearman_induced: f64,
    /// Spearman against the flat torus (unit weight per joint).
    pub spearman_flat: f64,
    /// Pairs correlated.
    pub pairs: usize,
    /// Connected components of the roadmap's graph.
    pub components: usize,
    /// The estimated DOF.
    pub estimated_dof: Option<usize>,
    /// The local-PCA scree behind it.
    pub scree: Vec<f64>,
}

/// Every metric's correlations and the Isomap embedding's spectrum.
#[derive(Debug, serde::Serialize)]
pub struct Report {
    /// The scenario's name.
    pub scenario: String,
    /// Roadmap nodes.
    pub samples: usize,
    /// Seed of the roadmaps' frames.
    pub seed: u64,
    /// Neighbours per node.
    pub k: usize,
    /// Per metric.
    pub metrics: Vec<MetricResult>,
    /// The metric of the Isomap embedding.
    pub isomap_metric: String,
    /// Nodes embedded.
    pub isomap_nodes: usize,
    /// Each component's share of the positive eigenvalues among the 8 of largest
    /// magnitude of the doubly centred squared-geodesic matrix.
    pub isomap_variance: [f64; 3],
    /// Time of the experiment, milliseconds.
    pub total_ms: f64,
}

/// The Isomap embedding of the paper's Fig. 1d.
#[derive(Debug)]
pub struct Embedding {
    /// The embedded roadmap nodes.
    pub nodes: Vec<usize>,
    /// Their 3-D coordinates.
    pub coords: Vec<[f64; 3]>,
    /// Their joints.
    pub joints: Vec<Vec<f64>>,
}

/// Measures the torus (see the [module docs](self)).
pub fn run(args: &Options, progress: &dyn Progress) -> Result<(Report, Embedding), EvalError> {
    ensure(args.k > 0, "k", "must be at least 1")?;
    ensure(args.samples >= 10, "samples", "must be at least 10")?;
    ensure(args.sources >= 2 && args.grid >= 8, "sources", "must be at least 2, and the grid at least 8")?;
    ensure(args.isomap_nodes >= 4, "isomap_nodes", "must be at least 4")?;
    let started = Instant::now();
    let sim = Simulator::new(args.scenario.clone())?;
    if sim.dof() != 2 {
        return Err(EvalError::Scenario {
            scenario: sim.scenario().name.clone(),
            reason: format!("{} joints; the torus experiment needs the 2-link arm (planar2)", sim.dof()),
        });
    }
    let geodesics = InducedTorus::new(&sim, args.grid);
    let mut metrics = Vec::new();
    let mut isomap_roadmap = None;
    let mut wanted = args.metrics.clone();
    if !wanted.contains(&args.isomap_metric) {
        wanted.push(args.isomap_metric);
    }
    for &metric in &wanted {
        let options = BuildOptions { metric, k: args.k, ..BuildOptions::default() };
        let roadmap = source::roadmap(progress, &sim, args.samples, args.seed, options)?;
        if args.metrics.contains(&metric) {
            let (induced, flat, pairs) = correlations(&roadmap, &geodesics, args.sources)?;
            let (scree, dof) =
                roadmap.dimension().map_or((Vec::new(), None), |d| (d.residual.clone(), Some(d.estimated_dof)));
            metrics.push(MetricResult {
                metric: metric.to_string(),
                spearman_induced: induced,
                spearman_flat: flat,
                pairs,
                components: roadmap.graph().connected_components().sizes().len(),
                estimated_dof: dof,
                scree,
            });
        }
        if metric == args.isomap_metric {
            isomap_roadmap = Some(roadmap);
        }
    }
    // The Isomap metric is always among the roadmaps built.
    let Some(roadmap) = isomap_roadmap else {
        return Err(EvalError::option("isomap_metric", "no roadmap was built for it"));
    };
    let (nodes, coords, variance) = isomap(&roadmap, args.isomap_nodes)?;
    let joints = node_joints(&roadmap)?;
    let embedding = Embedding { joints: nodes.iter().map(|&i| joints[i].to_vec()).collect(), nodes, coords };
    let report = Report {
        scenario: sim.scenario().name.clone(),
        samples: args.samples,
        seed: args.seed,
        k: args.k,
        metrics,
        isomap_metric: args.isomap_metric.to_string(),
        isomap_nodes: embedding.nodes.len(),
        isomap_variance: variance,
        total_ms: elapsed_ms(started),
    };
    Ok((report, embedding))
}

/// The metrics as CSV.
pub fn csv(report: &Report) -> String {
    let mut csv = String::from("metric,spearman_induced,spearman_flat,pairs,components,estimated_dof\n");
    for m in &report.metrics {
        let _ = writeln!(
            csv,
            "{},{:.4},{:.4},{},{},{}",
            m.metric,
            m.spearman_induced,
            m.spearman_flat,
            m.pairs,
            m.components,
            m.estimated_dof.map_or_else(String::new, |d| d.to_string())
        );
    }
    csv
}

/// Geodesic distances on the torus of a 2-link arm under the metric the images see: the
/// root-mean-square workspace displacement of 8 points along each link, by Dijkstra on
/// a `g × g` grid with 16 moves per cell.
struct InducedTorus {
    g: usize,
    /// Per cell, the link points (x, y).
    points: Vec<Vec<[f64; 2]>>,
}

impl InducedTorus {
    fn new(sim: &Simulator, g: usize) -> Self {
        let points = (0..g * g)
            .into_par_iter()
            .map(|c| {
                let q = [Self::angle(g, c / g), Self::angle(g, c % g)];
                let fk = sim.forward_kinematics(&q);
                fk.windows(2)
                    .flat_map(|w| {
                        (1..=8).map(move |s| {
                            let t = f64::from(s) / 8.0;
                            [w[0][0] + t * (w[1][0] - w[0][0]), w[0][1] + t * (w[1][1] - w[0][1])]
                        })
                    })
                    .collect()
            })
            .collect();
        Self { g, points }
    }

    fn angle(g: usize, i: usize) -> f64 {
        -std::f64::consts::PI + (i as f64 + 0.5) * std::f64::consts::TAU / g as f64
    }

    fn cell(&self, q: &[f64]) -> usize {
        let c = |a: f64| {
            let t = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU;
            ((t * self.g as f64) as usize).min(self.g - 1)
        };
        c(q[0]) * self.g + c(q[1])
    }

    fn step(&self, a: usize, b: usize) -> f64 {
        let (pa, pb) = (&self.points[a], &self.points[b]);
        let ms: f64 = pa.iter().zip(pb).map(|(p, q)| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sum::<f64>()
            / pa.len() as f64;
        ms.sqrt()
    }

    /// Distances from `source` (a cell) to every cell.
    fn from(&self, source: usize) -> Vec<f64> {
        let g = self.g as i64;
        let moves: Vec<(i64, i64)> = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]
            .iter()
            .flat_map(|&(a, b)| [(a, b), (-a, -b)])
            .collect();
        let mut dist = vec![f64::INFINITY; self.g * self.g];
        let mut heap = BinaryHeap::new();
        dist[source] = 0.0;
        heap.push((std::cmp::Reverse(0u64), source));
        while let Some((std::cmp::Reverse(bits), c)) = heap.pop() {
            let d = f64::from_bits(bits);
            if d > dist[c] {
                continue;
            }
            let (ci, cj) = ((c / self.g) as i64, (c % self.g) as i64);
            for &(di, dj) in &moves {
                let n = ((ci + di).rem_euclid(g) * g + (cj + dj).rem_euclid(g)) as usize;
                let nd = d + self.step(c, n);
                if nd < dist[n] {
                    dist[n] = nd;
                    heap.push((std::cmp::Reverse(nd.to_bits()), n));
                }
            }
        }
        dist
    }
}

/// `(induced, flat, pairs)`: Spearman of graph distances from `sources` evenly spaced
/// nodes to every other reachable node, against both torus geodesics.
fn correlations(roadmap: &Roadmap, geo: &InducedTorus, sources: usize) -> Result<(f64, f64, usize), EvalError> {
    let joints = node_joints(roadmap)?;
    let n = roadmap.len();
    let step = (n / sources).max(1);
    let per_source: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = (0..n)
        .step_by(step)
        .take(sources)
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|s| {
            let tree = dijkstra(roadmap.graph(), s, |_| true);
            let field = geo.from(geo.cell(joints[s]));
            let (mut graph, mut induced, mut flat) = (Vec::new(), Vec::new(), Vec::new());
            for (t, d) in tree.dist.iter().enumerate() {
                if t == s || !d.is_finite() {
                    continue;
                }
                graph.push(*d);
                induced.push(field[geo.cell(joints[t])]);
                flat.push(
                    joints[s].iter().zip(joints[t]).map(|(a, b)| circular_distance(*a, *b).powi(2)).sum::<f64>().sqrt(),
                );
            }
            (graph, induced, flat)
        })
        .collect();
    let (mut graph, mut induced, mut flat) = (Vec::new(), Vec::new(), Vec::new());
    for (g, i, f) in per_source {
        graph.extend(g);
        induced.extend(i);
        flat.extend(f);
    }
    let rho = |truth: &[f64]| spearman(&graph, truth).ok_or(EvalError::Spearman);
    Ok((rho(&induced)?, rho(&flat)?, graph.len()))
}

/// Isomap: graph geodesics between `count` evenly spaced nodes (Dijkstra on the whole
/// graph), classical MDS to 3 dimensions by deterministic orthogonal iteration.
/// Returns the nodes, their coordinates, and each component's share of the positive
/// spectrum's energy.
#[allow(clippy::type_complexity)]
fn isomap(roadmap: &Roadmap, count: usize) -> Result<(Vec<usize>, Vec<[f64; 3]>, [f64; 3]), EvalError> {
    let n = roadmap.len();
    let m = count.min(n);
    let nodes: Vec<usize> = (0..m).map(|i| i * n / m).collect();
    let rows: Vec<Vec<f64>> = nodes
        .par_iter()
        .map(|&s| {
            let tree = dijkstra(roadmap.graph(), s, |_| true);
            nodes.iter().map(|&t| tree.dist[t]).collect()
        })
        .collect();
    if let Some(bad) = rows.iter().position(|r| r.iter().any(|d| !d.is_finite())) {
        return Err(EvalError::NotConnected { node: nodes[bad] });
    }
    // B = -1/2 J D² J, D symmetrised against rounding of the two directions.
    let mut squared = vec![0.0f64; m * m];
    for i in 0..m {
        for j in 0..m {
            let d = 0.5 * (rows[i][j] + rows[j][i]);
            squared[i * m + j] = d * d;
        }
    }
    let b = vrm_core::embed::double_centre(&squared, m).gram;
    // Orthogonal iteration on R vectors from a fixed start converges to the eigenvectors
    // of largest |eigenvalue|; geodesic distances are not Euclidean, so some of those
    // are negative. Rayleigh-Ritz on that subspace, then the 3 largest eigenvalues.
    const R: usize = 8;
    let r = R.min(m);
    let mut v: Vec<Vec<f64>> =
        (0..m).map(|i| (0..r).map(|c| (((i + 1) * (7919 + 104_729 * c)) % 1009) as f64 - 504.0).collect()).collect();
    orthonormalise(&mut v, r);
    let multiply = |v: &[Vec<f64>]| -> Vec<Vec<f64>> {
        (0..m)
            .into_par_iter()
            .map(|i| {
                let row = &b[i * m..(i + 1) * m];
                let mut acc = vec![0.0; r];
                for (x, vj) in row.iter().zip(v) {
                    for c in 0..r {
                        acc[c] += x * vj[c];
                    }
                }
                acc
            })
            .collect()
    };
    for _ in 0..200 {
        let mut w = multiply(&v);
        orthonormalise(&mut w, r);
        v = w;
    }
    let bv = multiply(&v);
    let mut h = vec![0.0; r * r];
    for a in 0..r {
        for c in 0..r {
            h[a * r + c] = v.iter().zip(&bv).map(|(x, y)| x[a] * y[c]).sum();
        }
    }
    let eig = vrm_core::dimension::symmetric_eigen(&h, r)
        .map_err(|source| EvalError::Numeric { what: "Isomap: eigen-decomposition", source })?;
    // The positive spectrum's energy, for the shares: the trace counts negative values too.
    let positive: f64 = eig.values.iter().filter(|&&x| x > 0.0).sum();
    let mut coords = vec![[0.0f64; 3]; m];
    let mut share = [0.0; 3];
    for (d, item) in share.iter_mut().enumerate().take(3.min(r)) {
        let lambda = eig.values[d].max(0.0);
        *item = if positive > 0.0 { lambda / positive } else { 0.0 };
        for (i, c) in coords.iter_mut().enumerate() {
            let x: f64 = (0..r).map(|a| v[i][a] * eig.vectors[a * r + d]).sum();
            c[d] = x * lambda.sqrt();
        }
    }
    Ok((nodes, coords, share))
}

/// Gram-Schmidt on the first `r` columns of `v`.
fn orthonormalise(v: &mut [Vec<f64>], r: usize) {
    for c in 0..r {
        for p in 0..c {
            let dot: f64 = v.iter().map(|x| x[c] * x[p]).sum();
            for x in v.iter_mut() {
                x[c] -= dot * x[p];
            }
        }
        let norm = v.iter().map(|x| x[c] * x[c]).sum::<f64>().sqrt();
        if norm > 0.0 {
            for x in v.iter_mut() {
                x[c] /= norm;
            }
        }
    }
}

/// A joint angle as a hue in [0, 1).
pub fn angle_hue(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU
}

/// A fully saturated colour of hue `h` in [0, 1).
pub fn hue_rgb(h: f64) -> [u8; 3] {
    let x = h.rem_euclid(1.0) * 6.0;
    let f = x - x.floor();
    let (r, g, b) = match x as u32 {
        0 => (1.0, f, 0.0),
        1 => (1.0 - f, 1.0, 0.0),
        2 => (0.0, 1.0, f),
        3 => (0.0, 1.0 - f, 1.0),
        4 => (f, 0.0, 1.0),
        _ => (1.0, 0.0, 1.0 - f),
    };
    [(r * 230.0) as u8, (g * 230.0) as u8, (b * 230.0) as u8]
}

/// The embedding as CSV: node, coordinates, joints.
pub fn embedding_csv(e: &Embedding) -> String {
    let mut csv = String::from("node,x,y,z,theta1,theta2\n");
    for ((&i, c), q) in e.nodes.iter().zip(&e.coords).zip(&e.joints) {
        let _ = writeln!(csv, "{i},{:.6},{:.6},{:.6},{:.6},{:.6}", c[0], c[1], c[2], q[0], q[1]);
    }
    csv
}

/// The embedding as an ASCII PLY point cloud coloured by the first joint.
pub fn embedding_ply(report: &Report, e: &Embedding) -> String {
    let mut ply = format!(
        "ply\nformat ascii 1.0\ncomment vrm eval torus: Isomap of the {} roadmap ({}), coloured by joint 1\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        report.scenario,
        report.isomap_metric,
        e.nodes.len()
    );
    for (c, q) in e.coords.iter().zip(&e.joints) {
        let [r, g, b] = hue_rgb(angle_hue(q[0]));
        let _ = writeln!(ply, "{:.6} {:.6} {:.6} {r} {g} {b}", c[0], c[1], c[2]);
    }
    ply
}

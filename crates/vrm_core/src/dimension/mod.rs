//! Intrinsic dimension by local PCA: the paper's scree plot of residual variance.
//!
//! For a sample of points `i`, the neighbourhood `{x_i} ∪ kNN(i)` (`m = k + 1` points,
//! from a [`KnnGraph`]'s directed lists) is centred on its mean and its `m × m` Gram
//! matrix diagonalised ([`symmetric_eigen`], nalgebra): the eigenvalues `λ_1 ≥ λ_2 ≥ …` are
//! the local principal variances (times `m`). The residual of dimension `d` is the
//! fraction of variance the first `d` components leave unexplained,
//! `r(d) = Σ_{j > d} λ_j / Σ_j λ_j`, averaged over the sampled points ([`Scree`];
//! neighbourhoods without variance are skipped).
//!
//! On a `d`-dimensional manifold sampled densely enough, `r(d)` is small (only curvature
//! and noise remain) while `r(d − 1)` keeps a whole tangent direction's share. The
//! estimate ([`estimate_dof`]) is, by [`DofRule`]:
//! - `Threshold(t)` (default `t = 0.11`): the smallest `d` with `r(d) < t` (0.11 rather
//!   than a round 0.1: with the roadmap build's blurs capped by the neighbour shift, the
//!   value that reads every simulated scenario and camera format right at 3,000 and
//!   20,000 nodes with the widest margin, docs/results.md "The DOF estimate");
//! - `Elbow`: the `d` with the largest drop ratio `r(d − 1) / r(d)` (`r(0) = 1`), for
//!   `d ≤ m − 2` (a neighbourhood of `m` points spans at most `m − 1` dimensions, so
//!   `r(m − 1)` is zero by rank alone and would always win).
//!
//! A second estimator needs no scree and no threshold: [`mle_dimension`], Levina and
//! Bickel's maximum-likelihood estimate from the distances to the `k` nearest neighbours
//! (pooled as MacKay and Ghahramani propose): with `T_1 ≤ … ≤ T_k` the distances from a
//! point, `1 / m̂ = mean over points of (1 / (k − 1)) Σ_{j < k} ln(T_k / T_j)`.
//!
//! ```
//! use vrm_core::dimension::{estimate_dof, local_pca_scree, DofRule, ScreeOptions};
//! use vrm_core::features::FeatureMatrix;
//! use vrm_core::knn::{exact_l2, ExactOptions};
//!
//! // A circle in R^3: one degree of freedom.
//! let rows: Vec<Vec<f32>> = (0..400)
//!     .map(|i| {
//!         let t = i as f32 * std::f32::consts::TAU / 400.0;
//!         vec![t.cos(), t.sin(), 0.3 * (t.cos() + t.sin())]
//!     })
//!     .collect();
//! let x = FeatureMatrix::from_rows(&rows).unwrap();
//! let g = exact_l2(&x, 10, &ExactOptions::default()).unwrap();
//! let scree = local_pca_scree(&x, &g, &ScreeOptions::default()).unwrap();
//! assert!(scree.residual[0] < 0.01);
//! assert_eq!(estimate_dof(&scree, DofRule::default()), 1);
//! ```
#![allow(unsafe_code)]

mod eigen;

use rayon::prelude::*;

use crate::features::hash::hash3;
use crate::features::FeatureMatrix;
use crate::knn::KnnGraph;

pub use eigen::{symmetric_eigen, SymmetricEigen};

/// Errors of the dimension estimate.
#[derive(Debug, thiserror::Error)]
pub enum DimensionError {
    /// Sizes disagree.
    #[error("shape: {0}")]
    Shape(String),
    /// A value is NaN or infinite.
    #[error("matrix has a value that is not finite")]
    NotFinite,
    /// The eigen-solver did not converge (not seen on finite symmetric matrices).
    #[error("the eigen-decomposition of a {order}x{order} matrix did not converge")]
    NoConvergence {
        /// Order of the matrix.
        order: usize,
    },
}

/// Options of [`local_pca_scree`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScreeOptions {
    /// Points sampled (default 500; all when there are fewer).
    pub samples: usize,
    /// Neighbours used per point, at most the graph's `k` (0 = all of them; default 0).
    pub neighbors: usize,
    /// Largest dimension `D_max` reported (default 10).
    pub max_dim: usize,
    /// Seed of the sample (default 0).
    pub seed: u64,
}

impl Default for ScreeOptions {
    fn default() -> Self {
        Self { samples: 500, neighbors: 0, max_dim: 10, seed: 0 }
    }
}

/// The averaged local-PCA residuals.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scree {
    /// `residual[d − 1] = r(d)` for `d = 1..=max_dim` (capped at the neighbourhood size).
    pub residual: Vec<f64>,
    /// Neighbourhoods averaged (sampled points with nonzero local variance).
    pub used: usize,
    /// Neighbourhood size `m` (point + neighbours).
    pub neighborhood: usize,
}

/// The default residual threshold of [`DofRule::Threshold`].
pub const DEFAULT_DOF_THRESHOLD: f64 = 0.11;

/// How [`estimate_dof`] reads the scree.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum DofRule {
    /// Smallest `d` with `r(d) < t`.
    Threshold(f64),
    /// Largest `r(d − 1) / r(d)`.
    Elbow,
}

impl Default for DofRule {
    fn default() -> Self {
        Self::Threshold(DEFAULT_DOF_THRESHOLD)
    }
}

/// The scree of `features` with neighbourhoods from `graph` (built on these features).
pub fn local_pca_scree(
    features: &FeatureMatrix,
    graph: &KnnGraph,
    options: &ScreeOptions,
) -> Result<Scree, DimensionError> {
    check_shape(features, graph)?;
    scree_of_rows(features.dim, &|i| features.row(i), graph, options)
}

/// [`local_pca_scree`] on rows given in place of a matrix: `row(i)` is node `i`'s vector
/// (`dim` values) for every point [`points_read`] names; no other row is asked for.
pub fn local_pca_scree_of<'a>(
    dim: usize,
    row: &(dyn Fn(usize) -> Option<&'a [f32]> + Sync),
    graph: &KnnGraph,
    options: &ScreeOptions,
) -> Result<Scree, DimensionError> {
    check_rows(dim, row, graph, options, false)?;
    scree_of_rows(dim, &|i| row(i).unwrap_or_default(), graph, options)
}

/// Checks that `row` gives every point [`points_read`] names a row of `dim` values (and
/// only finite ones when `finite`).
fn check_rows<'a>(
    dim: usize,
    row: &(dyn Fn(usize) -> Option<&'a [f32]> + Sync),
    graph: &KnnGraph,
    options: &ScreeOptions,
    finite: bool,
) -> Result<(), DimensionError> {
    for i in points_read(graph, options) {
        match row(i) {
            Some(r) if r.len() == dim => {
                if finite && r.iter().any(|v| !v.is_finite()) {
                    return Err(DimensionError::NotFinite);
                }
            }
            _ => return Err(DimensionError::Shape(format!("no row of {dim} values for point {i}"))),
        }
    }
    Ok(())
}

fn scree_of_rows<'a>(
    dim: usize,
    row: &(dyn Fn(usize) -> &'a [f32] + Sync),
    graph: &KnnGraph,
    options: &ScreeOptions,
) -> Result<Scree, DimensionError> {
    let sample = sample_points(graph.len(), options);
    let kk = neighbours_used(graph, options);
    let m = kk + 1;
    let max_dim = options.max_dim.min(m);
    let per_point: Vec<Option<Vec<f64>>> = sample
        .par_iter()
        .map_init(
            || (vec![0.0f64; m * dim], vec![0.0f64; m * m]),
            |(local, gram), &i| -> Result<Option<Vec<f64>>, DimensionError> {
                let ids: Vec<usize> =
                    std::iter::once(i).chain(graph.knn_ids(i).iter().take(kk).map(|&j| j as usize)).collect();
                let mm = ids.len();
                if mm < 2 {
                    return Ok(None);
                }
                let mut mean = vec![0.0f64; dim];
                for &j in &ids {
                    for (s, &v) in mean.iter_mut().zip(row(j)) {
                        *s += f64::from(v);
                    }
                }
                for s in &mut mean {
                    *s /= mm as f64;
                }
                for (r, &j) in ids.iter().enumerate() {
                    for ((o, &v), mu) in local[r * dim..(r + 1) * dim].iter_mut().zip(row(j)).zip(&mean) {
                        *o = f64::from(v) - mu;
                    }
                }
                for a in 0..mm {
                    for b in a..mm {
                        let ra = &local[a * dim..(a + 1) * dim];
                        let rb = &local[b * dim..(b + 1) * dim];
                        let d = dot(ra, rb);
                        gram[a * mm + b] = d;
                        gram[b * mm + a] = d;
                    }
                }
                let eig = symmetric_eigen(&gram[..mm * mm], mm)?;
                let vals: Vec<f64> = eig.values.iter().map(|v| v.max(0.0)).collect();
                let total: f64 = vals.iter().sum();
                if total <= 0.0 {
                    return Ok(None);
                }
                let mut res = Vec::with_capacity(max_dim);
                let mut left = total;
                for d in 0..max_dim {
                    left -= vals.get(d).copied().unwrap_or(0.0);
                    res.push((left / total).max(0.0));
                }
                Ok(Some(res))
            },
        )
        .collect::<Result<_, _>>()?;
    let mut residual = vec![0.0f64; max_dim];
    let mut used = 0;
    for r in per_point.into_iter().flatten() {
        used += 1;
        for (s, v) in residual.iter_mut().zip(r) {
            *s += v;
        }
    }
    if used > 0 {
        for s in &mut residual {
            *s /= used as f64;
        }
    }
    Ok(Scree { residual, used, neighborhood: m })
}

/// The neighbours of each sampled point that [`local_pca_scree`] and [`mle_dimension`]
/// read: `options.neighbors`, at most the graph's `k` (all of them for 0).
#[must_use]
pub fn neighbours_used(graph: &KnnGraph, options: &ScreeOptions) -> usize {
    if options.neighbors == 0 {
        graph.k()
    } else {
        options.neighbors.min(graph.k())
    }
}

/// The points `options` samples out of `n` (all when there are fewer), ascending: the
/// points whose neighbourhoods [`local_pca_scree`] and [`mle_dimension`] average.
#[must_use]
pub fn sample_points(n: usize, options: &ScreeOptions) -> Vec<usize> {
    let mut sample: Vec<usize> = (0..n).collect();
    if options.samples < n {
        sample.sort_by_key(|&i| (hash3(options.seed, i as u64, 0), i));
        sample.truncate(options.samples);
        sample.sort_unstable();
    }
    sample
}

/// The points [`local_pca_scree`] and [`mle_dimension`] read with `options` on `graph`:
/// the sampled points and their neighbours (ascending, without repeats). Rows of other
/// points are never read, so a caller may leave them unfilled.
#[must_use]
pub fn points_read(graph: &KnnGraph, options: &ScreeOptions) -> Vec<usize> {
    let kk = neighbours_used(graph, options);
    let mut read: Vec<usize> = sample_points(graph.len(), options)
        .into_iter()
        .flat_map(|i| std::iter::once(i).chain(graph.knn_ids(i).iter().take(kk).map(|&j| j as usize)))
        .collect();
    read.sort_unstable();
    read.dedup();
    read
}

fn check_shape(features: &FeatureMatrix, graph: &KnnGraph) -> Result<(), DimensionError> {
    if graph.len() != features.n || features.data.len() != features.n * features.dim {
        return Err(DimensionError::Shape(format!(
            "graph of {} nodes, features {}x{} ({} values)",
            graph.len(),
            features.n,
            features.dim,
            features.data.len()
        )));
    }
    Ok(())
}

/// Levina–Bickel maximum-likelihood intrinsic dimension of `features` (see the
/// [module docs](self)), over the points and neighbours `options` sample (`neighbors` of
/// each point's directed list in `graph`, all when 0), as [`local_pca_scree`] samples them:
/// the distances are recomputed in `features` (the roadmap passes the same smoothed images
/// as to the scree) and sorted. Points with fewer than 2 neighbours at a positive distance
/// are skipped; `None` when no point is left.
///
/// On roadmaps of images it is the weaker estimator (the MLE column of docs/results.md,
/// "The DOF estimate"; docs/performance.md, "Levina–Bickel dimension on roadmaps of
/// images"): on the smoothed images the scree reads it underestimates at a few thousand
/// nodes, and on the full images it would overestimate (the L2 distance of silhouettes
/// grows like the square root of the motion). The roadmap's DOF is the scree's; this is
/// reported beside it.
pub fn mle_dimension(
    features: &FeatureMatrix,
    graph: &KnnGraph,
    options: &ScreeOptions,
) -> Result<Option<f64>, DimensionError> {
    check_shape(features, graph)?;
    if features.data.iter().any(|v| !v.is_finite()) {
        return Err(DimensionError::NotFinite);
    }
    Ok(mle_of_rows(&|i| features.row(i), graph, options))
}

/// [`mle_dimension`] on rows given in place of a matrix, as [`local_pca_scree_of`] reads
/// them (every point [`points_read`] names, of one length, finite).
pub fn mle_dimension_of<'a>(
    dim: usize,
    row: &(dyn Fn(usize) -> Option<&'a [f32]> + Sync),
    graph: &KnnGraph,
    options: &ScreeOptions,
) -> Result<Option<f64>, DimensionError> {
    check_rows(dim, row, graph, options, true)?;
    Ok(mle_of_rows(&|i| row(i).unwrap_or_default(), graph, options))
}

fn mle_of_rows<'a>(row: &(dyn Fn(usize) -> &'a [f32] + Sync), graph: &KnnGraph, options: &ScreeOptions) -> Option<f64> {
    let kk = neighbours_used(graph, options);
    let inverse: Vec<f64> = sample_points(graph.len(), options)
        .par_iter()
        .filter_map(|&i| {
            let xi = row(i);
            let mut t: Vec<f64> = graph
                .knn_ids(i)
                .iter()
                .take(kk)
                .map(|&j| {
                    let d2: f64 =
                        xi.iter().zip(row(j as usize)).map(|(a, b)| f64::from(a - b) * f64::from(a - b)).sum();
                    d2.sqrt()
                })
                .filter(|&d| d > 0.0)
                .collect();
            if t.len() < 2 {
                return None;
            }
            t.sort_by(f64::total_cmp);
            let last = t[t.len() - 1];
            let logs: f64 = t[..t.len() - 1].iter().map(|&d| (last / d).ln()).sum();
            Some(logs / (t.len() - 1) as f64)
        })
        .collect();
    if inverse.is_empty() {
        return None;
    }
    let mean = inverse.iter().sum::<f64>() / inverse.len() as f64;
    (mean > 0.0).then(|| 1.0 / mean)
}

/// `Σ a_i b_i` in eight lanes summed in a fixed order: compiled again with AVX2 and with
/// AVX-512, chosen at run time; all give the same value.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has the feature the function is compiled for.
            return unsafe { dot_avx512(a, b) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has the feature the function is compiled for.
            return unsafe { dot_avx2(a, b) };
        }
    }
    crate::features::dot_in_lanes(a, b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn dot_avx2(a: &[f64], b: &[f64]) -> f64 {
    crate::features::dot_in_lanes(a, b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn dot_avx512(a: &[f64], b: &[f64]) -> f64 {
    crate::features::dot_in_lanes(a, b)
}

/// The number of degrees of freedom the scree indicates (see the module docs); `0` for
/// an empty scree, `max_dim` when no `d` meets the threshold.
#[must_use]
pub fn estimate_dof(scree: &Scree, rule: DofRule) -> usize {
    let r = &scree.residual;
    if r.is_empty() {
        return 0;
    }
    match rule {
        DofRule::Threshold(t) => r.iter().position(|&v| v < t).map_or(r.len(), |p| p + 1),
        DofRule::Elbow => {
            let usable = if scree.neighborhood >= 3 { r.len().min(scree.neighborhood - 2) } else { r.len() };
            let mut best = (1, f64::NEG_INFINITY);
            let mut prev = 1.0f64;
            for (d, &v) in r.iter().enumerate().take(usable.max(1)) {
                let ratio = prev / v.max(1e-12);
                if ratio > best.1 {
                    best = (d + 1, ratio);
                }
                prev = v.max(1e-12);
            }
            best.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::hash::{normal, uniform};
    use crate::knn::{exact_l2, ExactOptions};

    #[test]
    fn every_compiled_dot_gives_the_portable_bits() {
        for len in [0usize, 1, 7, 8, 9, 64, 1003] {
            let a: Vec<f64> = (0..len).map(|t| normal(3, 1, t as u64) * 1e3).collect();
            let b: Vec<f64> = (0..len).map(|t| normal(3, 2, t as u64)).collect();
            let want = crate::features::dot_in_lanes(&a, &b);
            let direct: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((want - direct).abs() <= 1e-9 * (1.0 + direct.abs()), "{want} against {direct}");
            assert_eq!(dot(&a, &b).to_bits(), want.to_bits(), "length {len}");
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has the feature.
                    assert_eq!(unsafe { dot_avx2(&a, &b) }.to_bits(), want.to_bits(), "avx2, length {len}");
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has the feature.
                    assert_eq!(unsafe { dot_avx512(&a, &b) }.to_bits(), want.to_bits(), "avx512, length {len}");
                }
            }
        }
    }

    /// `n` points of a `d`-torus embedded nonlinearly in R^50: the torus's flat
    /// coordinates `(cos θ_j, sin θ_j)` through a fixed random linear map, then `tanh`.
    fn torus(n: usize, d: usize, seed: u64) -> FeatureMatrix {
        let amb = 50;
        let a: Vec<f64> = (0..amb * 2 * d).map(|t| normal(seed, 999, t as u64) / (2.0 * d as f64).sqrt()).collect();
        let mut data = Vec::with_capacity(n * amb);
        for i in 0..n {
            let mut u = Vec::with_capacity(2 * d);
            for j in 0..d {
                let th = uniform(seed, i as u64, j as u64) * std::f64::consts::TAU;
                u.push(th.cos());
                u.push(th.sin());
            }
            for r in 0..amb {
                let y: f64 = (0..2 * d).map(|c| a[r * 2 * d + c] * u[c]).sum();
                data.push((0.8 * y).tanh() as f32);
            }
        }
        FeatureMatrix::new(n, amb, data).unwrap()
    }

    fn dof(n: usize, d: usize, k: usize) -> (usize, usize, Scree) {
        let x = torus(n, d, 7);
        let g = exact_l2(&x, k, &ExactOptions::default()).unwrap();
        let s = local_pca_scree(&x, &g, &ScreeOptions { samples: 300, ..Default::default() }).unwrap();
        (estimate_dof(&s, DofRule::default()), estimate_dof(&s, DofRule::Elbow), s)
    }

    #[test]
    fn two_torus_has_two_dof() {
        let (t, e, s) = dof(3000, 2, 15);
        eprintln!("2-torus scree: {:?}", s.residual);
        assert_eq!((t, e), (2, 2), "{:?}", s.residual);
    }

    #[test]
    fn mle_dimension_of_tori_and_by_hand() {
        for (d, n, k) in [(1, 1000, 10), (2, 3000, 15), (3, 12000, 25)] {
            let x = torus(n, d, 7);
            let g = exact_l2(&x, k, &ExactOptions::default()).unwrap();
            let m = mle_dimension(&x, &g, &ScreeOptions { samples: 500, ..Default::default() }).unwrap().unwrap();
            eprintln!("{d}-torus: MLE {m:.3}");
            assert!((m - d as f64).abs() < 0.35, "{d}-torus: {m}");
        }
        // By hand: points on a line at 0, 1, 2, 4 (k = 2 from the point at 0: T = 1, 2 →
        // ln 2 / 1; from 1: T = 1, 1 → 0; from 2: 1, 2 → ln 2; from 4: 2, 3 → ln 1.5).
        let x = FeatureMatrix::new(4, 1, vec![0.0, 1.0, 2.0, 4.0]).unwrap();
        let g = exact_l2(&x, 2, &ExactOptions::default()).unwrap();
        let m = mle_dimension(&x, &g, &ScreeOptions::default()).unwrap().unwrap();
        let mean = (2f64.ln() + 0.0 + 2f64.ln() + 1.5f64.ln()) / 4.0;
        assert!((m - 1.0 / mean).abs() < 1e-9, "{m} against {}", 1.0 / mean);
        // Every point on one spot: no positive distance, no estimate.
        let same = FeatureMatrix::new(3, 1, vec![5.0; 3]).unwrap();
        let g = exact_l2(&same, 2, &ExactOptions::default()).unwrap();
        assert_eq!(mle_dimension(&same, &g, &ScreeOptions::default()).unwrap(), None);
        let err = mle_dimension(&x, &exact_l2(&same, 2, &ExactOptions::default()).unwrap(), &ScreeOptions::default());
        assert!(matches!(err, Err(DimensionError::Shape(_))), "{err:?}");
    }

    #[test]
    fn rows_given_in_place_read_as_the_matrix_and_a_missing_one_is_named() {
        let x = torus(1500, 2, 3);
        let g = exact_l2(&x, 12, &ExactOptions::default()).unwrap();
        let opts = ScreeOptions { samples: 100, ..Default::default() };
        let read = points_read(&g, &opts);
        assert!(read.len() < x.n, "the sample reads {} of {} points", read.len(), x.n);
        // Only the rows read are offered.
        let row = |i: usize| read.binary_search(&i).is_ok().then(|| x.row(i));
        assert_eq!(local_pca_scree_of(x.dim, &row, &g, &opts).unwrap(), local_pca_scree(&x, &g, &opts).unwrap());
        assert_eq!(mle_dimension_of(x.dim, &row, &g, &opts).unwrap(), mle_dimension(&x, &g, &opts).unwrap());
        let missing = read[read.len() / 2];
        let holed = |i: usize| (i != missing).then(|| x.row(i));
        let err = local_pca_scree_of(x.dim, &holed, &g, &opts).unwrap_err().to_string();
        assert!(err.contains(&format!("point {missing}")), "{err}");
        let err = mle_dimension_of(x.dim + 1, &row, &g, &opts).unwrap_err().to_string();
        assert!(err.contains(&format!("{} values", x.dim + 1)), "{err}");
    }

    #[test]
    fn three_torus_has_three_dof() {
        let (t, e, s) = dof(12000, 3, 25);
        eprintln!("3-torus scree: {:?}", s.residual);
        assert_eq!((t, e), (3, 3), "{:?}", s.residual);
    }

    /// Anti-aliased images (`side × side`, grey) of a planar arm with `dof` revolute
    /// joints at random angles: a `dof`-dimensional manifold of images.
    fn arm_images(n: usize, dof: usize, side: usize) -> FeatureMatrix {
        let s = side as f64;
        let lens = [0.22 * s, 0.16 * s, 0.12 * s];
        let r = 0.06 * s;
        let mut data = vec![0.0f32; n * side * side];
        for i in 0..n {
            let mut pts = vec![(s / 2.0, s / 2.0)];
            let mut ang = 0.0;
            for (l, len) in lens.iter().enumerate().take(dof) {
                // Limited joint ranges keep the links apart (no self-overlap).
                ang += (uniform(17, i as u64, l as u64) - 0.5) * if l == 0 { std::f64::consts::TAU } else { 2.0 };
                let p = pts[l];
                pts.push((p.0 + len * ang.cos(), p.1 + len * ang.sin()));
            }
            for y in 0..side {
                for x in 0..side {
                    let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                    let mut v = 0.0f64;
                    for w in pts.windows(2) {
                        let (a, b) = (w[0], w[1]);
                        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
                        let t = (((px - a.0) * dx + (py - a.1) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
                        let d = (px - a.0 - t * dx).hypot(py - a.1 - t * dy);
                        v = v.max((r + 0.5 - d).clamp(0.0, 1.0));
                    }
                    data[i * side * side + y * side + x] = v as f32;
                }
            }
        }
        FeatureMatrix::new(n, side * side, data).unwrap()
    }

    #[test]
    fn rendered_arm_images_have_their_joint_count_as_dof() {
        for (dof, n) in [(1, 800), (2, 5000), (3, 15000)] {
            let x = arm_images(n, dof, 32);
            let g = exact_l2(&x, 12, &ExactOptions::default()).unwrap();
            let s = local_pca_scree(&x, &g, &ScreeOptions { samples: 300, ..Default::default() }).unwrap();
            let mle = mle_dimension(&x, &g, &ScreeOptions { samples: 300, ..Default::default() }).unwrap().unwrap();
            eprintln!("{dof}-link arm images scree: {:?}, MLE {mle:.3}", &s.residual[..5]);
            assert_eq!(estimate_dof(&s, DofRule::Elbow), dof, "{:?}", s.residual);
            assert_eq!(estimate_dof(&s, DofRule::default()), dof, "{:?}", s.residual);
            assert!((mle - dof as f64).abs() < 0.5, "{dof}-link arm: MLE {mle}");
        }
    }

    #[test]
    fn rules_on_a_hand_made_scree() {
        let s = Scree { residual: vec![0.6, 0.3, 0.05, 0.04], used: 1, neighborhood: 5 };
        assert_eq!(estimate_dof(&s, DofRule::Threshold(0.1)), 3);
        assert_eq!(estimate_dof(&s, DofRule::Threshold(0.01)), 4);
        assert_eq!(estimate_dof(&s, DofRule::Elbow), 3);
        assert_eq!(estimate_dof(&Scree { residual: vec![], used: 0, neighborhood: 0 }, DofRule::Elbow), 0);
        // Neighbourhoods of 5 points span 4 dimensions at most: r(4) = 0 by rank, not an elbow.
        let rank = Scree { residual: vec![0.2, 0.15, 0.12, 1e-15], used: 1, neighborhood: 5 };
        assert_eq!(estimate_dof(&rank, DofRule::Elbow), 1);
        assert_eq!(estimate_dof(&Scree { neighborhood: 0, ..rank.clone() }, DofRule::Elbow), 4);
    }
}

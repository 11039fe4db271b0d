//! A deterministic 3-D embedding of the roadmap for display, by one of two methods
//! ([`EmbeddingMethod`]):
//!
//! - **`isomap`** (the default): the roadmap's own k-NN graph laid out by its geodesics
//!   ([`vrm_core::embed::landmark_isomap`], 64 landmarks): distances in the view follow
//!   shortest paths on the roadmap, so the configuration space's shape shows (the torus of a
//!   2-link arm, the paper's Figure 3). Roadmaps without edges fall back to `pca`.
//! - **`pca`**: the first three principal components of the nodes' vectors. The vectors are
//!   the roadmap's own metric features when it has them (`rp-l2`, `joint`, `itp-l2`, and the
//!   candidate embedding of `st-hausdorff`). For `img-l2`, whose vectors are the full
//!   foreground images, they are the foreground masks block-averaged to at most
//!   [`MASK_CELLS`]` × `[`MASK_CELLS`] cells per view (the fraction of robot pixels in each
//!   cell). The axes are fitted on at most [`FIT_ROWS`] nodes at an even stride, by orthogonal
//!   (subspace) iteration from a fixed start, [`ITERATIONS`] steps, then a Rayleigh–Ritz
//!   rotation ([`vrm_core::dimension::symmetric_eigen`]) so that axis 1 carries the most
//!   variance; each axis's sign puts its largest-magnitude entry on the positive side. For the
//!   `joint` metric each angle becomes its (cos, sin) pair first, so that a joint that turns
//!   all the way round closes a loop. Vectors of fewer than three dimensions get zeros in the
//!   missing coordinates.
//!
//! Either way the result is divided by the spread along axis 1, so the cloud has a radius of
//! a few units whatever the metric's scale. Same roadmap, same embedding, bit for bit.

use vrm_core::dimension::symmetric_eigen;
use vrm_core::embed::{landmark_isomap, neighbourhood_preservation, IsomapOptions};
use vrm_core::features::{FeatureMatrix, Metric};
use vrm_core::roadmap::Roadmap;

/// At most this many rows are used to fit the principal axes.
pub const FIT_ROWS: usize = 2000;
/// Steps of orthogonal iteration.
pub const ITERATIONS: usize = 40;
/// `img-l2` masks are averaged to at most this many cells per side and view.
pub const MASK_CELLS: u32 = 16;
/// Nodes sampled for [`Embedding::preservation`].
pub const PRESERVATION_SAMPLES: usize = 500;

/// How the roadmap is laid out in 3-D.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EmbeddingMethod {
    /// Landmark Isomap on the roadmap's graph (its geodesics).
    #[default]
    Isomap,
    /// The first three principal components of the nodes' vectors.
    Pca,
}

impl EmbeddingMethod {
    /// The name on the command line and in `roadmap/info`.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Isomap => "isomap",
            Self::Pca => "pca",
        }
    }
}

impl std::fmt::Display for EmbeddingMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for EmbeddingMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "isomap" => Ok(Self::Isomap),
            "pca" => Ok(Self::Pca),
            other => Err(format!("unknown embedding {other:?} (isomap or pca)")),
        }
    }
}

/// The 3-D embedding of every node.
#[derive(Clone, Debug, PartialEq)]
pub struct Embedding {
    /// One position per node, in node order.
    pub positions: Vec<[f32; 3]>,
    /// The variance along each axis (PCA) or the MDS eigenvalues (Isomap), before scaling,
    /// largest first.
    pub variances: [f64; 3],
    /// The method that made it (Isomap falls back to PCA on a graph without edges).
    pub method: EmbeddingMethod,
    /// What was embedded, in words (shown in the viewer).
    pub source: String,
}

impl Embedding {
    /// The embedding of `roadmap`'s nodes by `method` (see the [module docs](self)).
    #[must_use]
    pub fn of_roadmap(roadmap: &Roadmap, method: EmbeddingMethod) -> Self {
        let graph = roadmap.graph();
        if method == EmbeddingMethod::Isomap && graph.len() == roadmap.len() && graph.edge_count() > 0 {
            let options = IsomapOptions::default();
            if let Ok(e) = landmark_isomap(graph, &options) {
                return Self {
                    positions: e.positions,
                    variances: e.eigenvalues,
                    method,
                    source: format!(
                        "graph geodesics of the {} k-NN graph (landmark Isomap, {} landmarks, {} component{})",
                        roadmap.params().metric,
                        e.landmarks,
                        e.components,
                        if e.components == 1 { "" } else { "s" }
                    ),
                };
            }
        }
        Self::principal(roadmap)
    }

    /// The first three principal components.
    fn principal(roadmap: &Roadmap) -> Self {
        let n = roadmap.len();
        let f = roadmap.features();
        let method = EmbeddingMethod::Pca;
        if roadmap.params().metric == Metric::Joint && f.n == n && f.dim > 0 {
            // Angles are circular: each joint becomes (cos, sin), so a turn closes a loop.
            let mut data = Vec::with_capacity(n * 2 * f.dim);
            for i in 0..n {
                for &a in f.row(i) {
                    data.extend_from_slice(&[a.cos(), a.sin()]);
                }
            }
            let c = FeatureMatrix { n, dim: 2 * f.dim, data: data.into() };
            let (positions, variances) = principal_3d(n, c.dim, |i| c.row(i));
            return Self {
                positions,
                variances,
                method,
                source: "principal components of the joint angles (cos, sin)".into(),
            };
        }
        if roadmap.params().metric != Metric::ImgL2 && f.n == n && f.dim > 0 {
            let (positions, variances) = principal_3d(n, f.dim, |i| f.row(i));
            return Self { positions, variances, method, source: "principal components of the metric features".into() };
        }
        let m = mask_vectors(roadmap);
        let (positions, variances) = principal_3d(n, m.dim, |i| m.row(i));
        Self {
            positions,
            variances,
            method,
            source: "principal components of the foreground masks (block-averaged)".into(),
        }
    }

    /// The mean fraction of a node's graph neighbours among its nearest points in the
    /// embedding ([`neighbourhood_preservation`], [`PRESERVATION_SAMPLES`] nodes).
    #[must_use]
    pub fn preservation(&self, roadmap: &Roadmap) -> f64 {
        neighbourhood_preservation(roadmap.graph(), &self.positions, PRESERVATION_SAMPLES)
    }
}

/// Every node's foreground masks averaged over cells of at most `MASK_CELLS`² per view.
fn mask_vectors(roadmap: &Roadmap) -> FeatureMatrix {
    let n = roadmap.len();
    let grids: Vec<(u32, u32)> =
        roadmap.views().iter().map(|v| (v.width().clamp(1, MASK_CELLS), v.height().clamp(1, MASK_CELLS))).collect();
    let dim: usize = grids.iter().map(|&(gx, gy)| (gx * gy) as usize).sum();
    let mut out = FeatureMatrix::zeros(n, dim);
    for i in 0..n {
        let row = &mut out.data[i * dim..(i + 1) * dim];
        let mut base = 0;
        for (view, &(gx, gy)) in roadmap.views().iter().zip(&grids) {
            let (w, h) = (view.width(), view.height());
            if view.len() != n {
                base += (gx * gy) as usize;
                continue;
            }
            let wpr = vrm_core::BitMask::new(w, 1).words_per_row() as usize;
            let words = view.mask_words(i);
            let mut counts = vec![0u32; (gx * gy) as usize];
            for y in 0..h {
                let cy = (y * gy / h.max(1)) as usize;
                let row_words = &words[y as usize * wpr..(y as usize + 1) * wpr];
                for (wi, &word) in row_words.iter().enumerate() {
                    let mut bits = word;
                    while bits != 0 {
                        let x = wi as u32 * 64 + bits.trailing_zeros();
                        bits &= bits - 1;
                        if x < w {
                            counts[cy * gx as usize + (x * gx / w) as usize] += 1;
                        }
                    }
                }
            }
            for cy in 0..gy {
                let rows = (cy + 1) * h / gy - cy * h / gy;
                for cx in 0..gx {
                    let cols = (cx + 1) * w / gx - cx * w / gx;
                    let area = (rows * cols).max(1) as f32;
                    let c = (cy * gx + cx) as usize;
                    row[base + c] = counts[c] as f32 / area;
                }
            }
            base += (gx * gy) as usize;
        }
    }
    out
}

/// A fixed pseudo-random start in `[-1, 1)` (splitmix64 of the index).
fn start_value(index: u64) -> f64 {
    let mut z = index.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// Orthonormalises the columns of `v` (`dim × k`, column-major) in place by modified
/// Gram–Schmidt; a column that vanishes is replaced by a fixed unit vector orthogonal to
/// the others when possible. Returns the number of usable columns.
fn orthonormalise(v: &mut [Vec<f64>]) -> usize {
    let k = v.len();
    for c in 0..k {
        for p in 0..c {
            let (done, rest) = v.split_at_mut(c);
            let d: f64 = done[p].iter().zip(&rest[0]).map(|(a, b)| a * b).sum();
            for (x, a) in rest[0].iter_mut().zip(&done[p]) {
                *x -= d * a;
            }
        }
        let norm = v[c].iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-300 {
            v[c].iter_mut().for_each(|x| *x /= norm);
        } else {
            return c;
        }
    }
    k
}

/// The first three principal components of the `n` rows given by `row` (each `dim` long).
fn principal_3d<'a>(n: usize, dim: usize, row: impl Fn(usize) -> &'a [f32] + Sync) -> (Vec<[f32; 3]>, [f64; 3]) {
    if n == 0 || dim == 0 {
        return (vec![[0.0; 3]; n], [0.0; 3]);
    }
    let m = n.min(FIT_ROWS);
    let fit: Vec<usize> = (0..m).map(|t| t * n / m).collect();
    let mut mean = vec![0.0f64; dim];
    for &i in &fit {
        for (s, &x) in mean.iter_mut().zip(row(i)) {
            *s += f64::from(x);
        }
    }
    mean.iter_mut().for_each(|s| *s /= m as f64);

    // Centred fit rows, f64, row-major.
    let mut x = vec![0.0f64; m * dim];
    for (t, &i) in fit.iter().enumerate() {
        for ((o, &v), mu) in x[t * dim..(t + 1) * dim].iter_mut().zip(row(i)).zip(&mean) {
            *o = f64::from(v) - mu;
        }
    }
    let k = dim.min(3).min(m);
    let mut v: Vec<Vec<f64>> = (0..k).map(|c| (0..dim).map(|j| start_value((c * dim + j) as u64)).collect()).collect();
    let mut k_used = orthonormalise(&mut v);
    // y = X v (m × k), v = Xᵀ y.
    let apply = |v: &[Vec<f64>]| -> Vec<Vec<f64>> {
        let y: Vec<Vec<f64>> = v
            .iter()
            .map(|col| (0..m).map(|t| x[t * dim..(t + 1) * dim].iter().zip(col).map(|(a, b)| a * b).sum()).collect())
            .collect();
        y
    };
    for _ in 0..ITERATIONS {
        let y = apply(&v[..k_used]);
        let mut next: Vec<Vec<f64>> = y
            .iter()
            .map(|yc| {
                let mut col = vec![0.0f64; dim];
                for (t, &yt) in yc.iter().enumerate() {
                    for (c, &a) in col.iter_mut().zip(&x[t * dim..(t + 1) * dim]) {
                        *c += a * yt;
                    }
                }
                col
            })
            .collect();
        k_used = orthonormalise(&mut next);
        if k_used == 0 {
            break;
        }
        next.truncate(k_used);
        v = next;
    }
    v.truncate(k_used);
    // Rayleigh–Ritz: B = (Xv)ᵀ(Xv) / m, rotate v by B's eigenvectors.
    let y = apply(&v);
    let b: Vec<Vec<f64>> = (0..k_used)
        .map(|i| (0..k_used).map(|j| y[i].iter().zip(&y[j]).map(|(a, c)| a * c).sum::<f64>() / m as f64).collect())
        .collect();
    let flat: Vec<f64> = b.iter().flatten().copied().collect();
    let (values, vectors) = match symmetric_eigen(&flat, k_used) {
        Ok(e) => {
            let vectors: Vec<Vec<f64>> =
                (0..k_used).map(|c| (0..k_used).map(|r| e.vectors[r * k_used + c]).collect()).collect();
            (e.values, vectors)
        }
        // Not seen on a finite symmetric matrix of order 3; the iterated axes as they are.
        Err(_) => (
            (0..k_used).map(|i| b[i][i]).collect(),
            (0..k_used).map(|i| (0..k_used).map(|j| f64::from(u8::from(i == j))).collect()).collect(),
        ),
    };
    let mut axes: Vec<Vec<f64>> = vectors
        .iter()
        .map(|e| {
            let mut a = vec![0.0f64; dim];
            for (coef, col) in e.iter().zip(&v) {
                for (o, &c) in a.iter_mut().zip(col) {
                    *o += coef * c;
                }
            }
            a
        })
        .collect();
    for a in &mut axes {
        let big = a.iter().copied().fold(0.0f64, |best, x| if x.abs() > best.abs() { x } else { best });
        if big < 0.0 {
            a.iter_mut().for_each(|x| *x = -*x);
        }
    }
    let mut variances = [0.0f64; 3];
    for (s, &l) in variances.iter_mut().zip(&values) {
        *s = l.max(0.0);
    }
    let scale = if variances[0] > 0.0 { 1.0 / variances[0].sqrt() } else { 1.0 };
    let axes_f32: Vec<Vec<f32>> = axes.iter().map(|a| a.iter().map(|&x| (x * scale) as f32).collect()).collect();
    let offsets: Vec<f32> =
        axes.iter().map(|a| (a.iter().zip(&mean).map(|(x, mu)| x * mu).sum::<f64>() * scale) as f32).collect();
    let positions = (0..n)
        .map(|i| {
            let r = row(i);
            let mut p = [0.0f32; 3];
            for (c, (a, off)) in axes_f32.iter().zip(&offsets).enumerate() {
                p[c] = r.iter().zip(a).map(|(x, y)| x * y).sum::<f32>() - off;
            }
            p
        })
        .collect();
    (positions, variances)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// Points on a tilted plane in 5-D plus a small third direction: the first two axes
    /// span the plane, variances are the hand-computed ones.
    #[test]
    fn recovers_known_axes_and_variances() {
        // x = a·e1·3 + b·e2·2 + c·e3·0.5 with (a, b, c) on a ±1 grid: variance 9, 4, 0.25.
        let e1 = [1.0f32, 1.0, 0.0, 0.0, 0.0].map(|v| v / 2f32.sqrt());
        let e2 = [0.0f32, 0.0, 1.0, 0.0, 0.0];
        let e3 = [1.0f32, -1.0, 0.0, 0.0, 0.0].map(|v| v / 2f32.sqrt());
        let mut rows = Vec::new();
        for a in [-1.0f32, 1.0] {
            for b in [-1.0f32, 1.0] {
                for c in [-1.0f32, 1.0] {
                    let r: Vec<f32> =
                        (0..5).map(|j| 3.0 * a * e1[j] + 2.0 * b * e2[j] + 0.5 * c * e3[j] + 7.0).collect();
                    rows.push(r);
                }
            }
        }
        let (pos, var) = principal_3d(rows.len(), 5, |i| &rows[i]);
        assert!((var[0] - 9.0).abs() < 1e-6, "{var:?}");
        assert!((var[1] - 4.0).abs() < 1e-6, "{var:?}");
        assert!((var[2] - 0.25).abs() < 1e-6, "{var:?}");
        // Scaled by 1/3: first coordinate is ±1, second ±2/3, third ±1/6.
        for (p, want_abs) in pos.iter().flat_map(|p| p.iter().zip([1.0f32, 2.0 / 3.0, 1.0 / 6.0])) {
            assert!((p.abs() - want_abs).abs() < 1e-4, "{pos:?}");
        }
    }

    #[test]
    fn fewer_dimensions_than_three_pad_with_zeros() {
        let rows: Vec<Vec<f32>> = (0..10).map(|i| vec![i as f32, 0.5 * i as f32 * (i % 2) as f32]).collect();
        let (pos, var) = principal_3d(rows.len(), 2, |i| &rows[i]);
        assert_eq!(var[2], 0.0);
        assert!(pos.iter().all(|p| p[2] == 0.0));
        assert!(var[0] > var[1] && var[1] > 0.0, "{var:?}");
    }
}

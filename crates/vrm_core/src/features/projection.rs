//! `rp-l2`: random projection of the image vector (Johnson–Lindenstrauss).
//!
//! `y = Rᵀx / sqrt(k)` with `R` a `D × k` matrix of independent unit-variance entries, so
//! `E‖y‖² = ‖x‖²` and squared distances are preserved within `≈ sqrt(2/k)` relative
//! standard deviation (3 % at `k = 2000`).
//!
//! - [`ProjectionKind::Sparse`] (default): entries `±sqrt(s)` with probability `1/(2s)`
//!   each, 0 otherwise (Achlioptas 2003 for `s = 3`; Li, Hastie & Church 2006 "very
//!   sparse" for `s = sqrt(D)`, the default). Stored as a per-input-coordinate list of
//!   nonzeros (`D · k / s` entries: 350 k for `D = 30 000, k = 2000`), so projecting costs
//!   `nnz(x) · k / s` multiply-adds.
//! - [`ProjectionKind::Gaussian`]: `N(0, 1)` entries, as in the paper; dense `D × k`
//!   (240 MB for `D = 30 000, k = 2000`), `nnz(x) · k` multiply-adds.
//!
//! The matrix is a pure function of `(seed, D, k, kind)`: entry `(i, j)` comes from the
//! counter-based hash of `(seed, i, j)` ([`super::hash`]). Only nonzero input values are
//! visited (foreground images are mostly zero).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::hash::{normal, uniform};
use super::image::layout;
use super::{FeatureError, FeatureMatrix, ViewWeighting};
use crate::RgbImage;

/// Density parameter `s` of a sparse projection.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum SparseDensity {
    /// `s = sqrt(D)` (Li's very sparse projection; default).
    SqrtDim,
    /// `s = 3` (Achlioptas).
    Achlioptas,
    /// A given `s ≥ 1`.
    Fixed(f64),
}

/// The distribution of the projection's entries.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum ProjectionKind {
    /// `±sqrt(s)` with probability `1/(2s)` each, else 0.
    Sparse(SparseDensity),
    /// Standard normal.
    Gaussian,
}

/// Parameters of a random projection.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RpConfig {
    /// Output dimension `k` (default 2000, the paper's).
    pub dim: usize,
    /// Entry distribution (default sparse, `s = sqrt(D)`).
    pub kind: ProjectionKind,
    /// Seed (default 0).
    pub seed: u64,
}

impl Default for RpConfig {
    fn default() -> Self {
        Self { dim: 2000, kind: ProjectionKind::Sparse(SparseDensity::SqrtDim), seed: 0 }
    }
}

impl RpConfig {
    /// The default configuration with another output dimension.
    #[must_use]
    pub fn with_dim(dim: usize) -> Self {
        Self { dim, ..Self::default() }
    }
}

#[derive(Clone, Debug)]
enum Storage {
    /// Nonzeros of input coordinate `i`: `cols[ptr[i]..ptr[i+1]]`, values `vals[..]`.
    Sparse { ptr: Vec<usize>, cols: Vec<u32>, vals: Vec<f32> },
    /// Row-major `D × k`.
    Dense(Vec<f32>),
    /// Nothing stored: each input coordinate's entries are generated when it is used
    /// (the same counter-based values in the same order, so the same results to the
    /// bit). For a few query images, whose few nonzero pixels touch a few rows.
    OnTheFly {
        /// Sparse: entry probability `1/s` and magnitude; `None` for Gaussian.
        sparse: Option<(f64, f32)>,
        /// `1/sqrt(k)` (Gaussian).
        inv_sqrt_k: f64,
    },
}

/// A `D → k` random projection (see the module docs).
#[derive(Clone, Debug)]
pub struct RandomProjection {
    input_dim: usize,
    config: RpConfig,
    storage: Storage,
}

impl RandomProjection {
    /// The projection of `input_dim`-vectors with nothing stored: entries are generated
    /// as they are used. Projecting gives exactly what [`new`](Self::new)'s does, at the
    /// cost of `k` generated values per nonzero input coordinate, and creating it costs
    /// nothing; for projecting a few vectors (query images).
    pub fn on_the_fly(input_dim: usize, config: &RpConfig) -> Result<Self, FeatureError> {
        let k = config.dim;
        if k == 0 || k > u32::MAX as usize {
            return Err(FeatureError::Parameter(format!("projection dimension {k}")));
        }
        let inv_sqrt_k = 1.0 / (k as f64).sqrt();
        let sparse = match config.kind {
            ProjectionKind::Gaussian => None,
            ProjectionKind::Sparse(density) => {
                let s = sparse_s(density, input_dim)?;
                Some((1.0 / s, (s.sqrt() * inv_sqrt_k) as f32))
            }
        };
        Ok(Self { input_dim, config: *config, storage: Storage::OnTheFly { sparse, inv_sqrt_k } })
    }

    /// Generates the projection of `input_dim`-vectors.
    pub fn new(input_dim: usize, config: &RpConfig) -> Result<Self, FeatureError> {
        let k = config.dim;
        if k == 0 || k > u32::MAX as usize {
            return Err(FeatureError::Parameter(format!("projection dimension {k}")));
        }
        let inv_sqrt_k = 1.0 / (k as f64).sqrt();
        let seed = config.seed;
        let storage = match config.kind {
            ProjectionKind::Gaussian => {
                let mut m = vec![0.0f32; input_dim * k];
                m.par_chunks_mut(k).enumerate().for_each(|(i, row)| {
                    for (j, v) in row.iter_mut().enumerate() {
                        *v = (normal(seed, i as u64, j as u64) * inv_sqrt_k) as f32;
                    }
                });
                Storage::Dense(m)
            }
            ProjectionKind::Sparse(density) => {
                let s = sparse_s(density, input_dim)?;
                let p = 1.0 / s;
                let value = (s.sqrt() * inv_sqrt_k) as f32;
                let rows: Vec<(Vec<u32>, Vec<f32>)> = (0..input_dim)
                    .into_par_iter()
                    .map(|i| {
                        let mut cols = Vec::new();
                        let mut vals = Vec::new();
                        for j in 0..k {
                            let u = uniform(seed, i as u64, j as u64);
                            if u < p {
                                cols.push(j as u32);
                                // Lower half positive, upper half negative: P = 1/(2s) each.
                                vals.push(if u < 0.5 * p { value } else { -value });
                            }
                        }
                        (cols, vals)
                    })
                    .collect();
                let mut ptr = Vec::with_capacity(input_dim + 1);
                ptr.push(0);
                let total: usize = rows.iter().map(|r| r.0.len()).sum();
                let mut cols = Vec::with_capacity(total);
                let mut vals = Vec::with_capacity(total);
                for (c, v) in rows {
                    cols.extend(c);
                    vals.extend(v);
                    ptr.push(cols.len());
                }
                Storage::Sparse { ptr, cols, vals }
            }
        };
        Ok(Self { input_dim, config: *config, storage })
    }

    /// Input dimension `D`.
    #[must_use]
    pub fn input_dim(&self) -> usize {
        self.input_dim
    }

    /// Output dimension `k`.
    #[must_use]
    pub fn output_dim(&self) -> usize {
        self.config.dim
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &RpConfig {
        &self.config
    }

    /// Stored nonzeros of the matrix.
    #[must_use]
    pub fn nonzeros(&self) -> usize {
        match &self.storage {
            Storage::Sparse { vals, .. } => vals.len(),
            Storage::Dense(m) => m.len(),
            Storage::OnTheFly { .. } => 0,
        }
    }

    /// `out += value · R[i, :]` (the contribution of input coordinate `i`).
    #[inline]
    fn add_coordinate(&self, i: usize, value: f32, out: &mut [f32]) {
        let k = self.config.dim;
        match &self.storage {
            Storage::Sparse { ptr, cols, vals } => {
                let (a, b) = (ptr[i], ptr[i + 1]);
                for (&c, &v) in cols[a..b].iter().zip(&vals[a..b]) {
                    out[c as usize] += value * v;
                }
            }
            Storage::Dense(m) => {
                for (o, &r) in out.iter_mut().zip(&m[i * k..(i + 1) * k]) {
                    *o += value * r;
                }
            }
            &Storage::OnTheFly { sparse: Some((p, magnitude)), .. } => {
                let seed = self.config.seed;
                for (j, o) in out.iter_mut().enumerate() {
                    let u = uniform(seed, i as u64, j as u64);
                    if u < p {
                        *o += value * if u < 0.5 * p { magnitude } else { -magnitude };
                    }
                }
            }
            &Storage::OnTheFly { sparse: None, inv_sqrt_k } => {
                let seed = self.config.seed;
                for (j, o) in out.iter_mut().enumerate() {
                    *o += value * (normal(seed, i as u64, j as u64) * inv_sqrt_k) as f32;
                }
            }
        }
    }

    /// Projects `x` (`D` values) into `out` (`k` values, overwritten); zeros are skipped.
    pub fn project(&self, x: &[f32], out: &mut [f32]) -> Result<(), FeatureError> {
        self.check(x.len(), out.len())?;
        out.fill(0.0);
        for (i, &v) in x.iter().enumerate() {
            if v != 0.0 {
                self.add_coordinate(i, v, out);
            }
        }
        Ok(())
    }

    /// Projects the concatenated vector of `views` (as [`super::image_vector`] with
    /// `weights`) without building it: only nonzero bytes are visited.
    pub fn project_views(&self, views: &[RgbImage], weights: &[f32], out: &mut [f32]) -> Result<(), FeatureError> {
        self.check(super::views_dim(views), out.len())?;
        out.fill(0.0);
        let mut off = 0;
        for (view, &w) in views.iter().zip(weights) {
            let s = w / 255.0;
            let raw = view.as_raw();
            // Whole zero pixels are skipped three bytes at a time.
            for (px, rgb) in raw.chunks_exact(3).enumerate() {
                if rgb == [0, 0, 0] {
                    continue;
                }
                for (c, &b) in rgb.iter().enumerate() {
                    if b != 0 {
                        self.add_coordinate(off + px * 3 + c, f32::from(b) * s, out);
                    }
                }
            }
            off += raw.len();
        }
        Ok(())
    }

    /// Projects every row of `m`.
    pub fn project_matrix(&self, m: &FeatureMatrix) -> Result<FeatureMatrix, FeatureError> {
        self.check(m.dim, self.config.dim)?;
        let k = self.config.dim;
        let mut out = FeatureMatrix::zeros(m.n, k);
        if m.n == 0 {
            return Ok(out);
        }
        if m.dim == 0 {
            return Ok(out);
        }
        out.data
            .par_chunks_exact_mut(k)
            .zip(m.data.par_chunks_exact(m.dim))
            .try_for_each(|(o, x)| self.project(x, o))?;
        Ok(out)
    }

    fn check(&self, input: usize, output: usize) -> Result<(), FeatureError> {
        if input != self.input_dim {
            return Err(FeatureError::InputDim { expected: self.input_dim, actual: input });
        }
        if output != self.config.dim {
            return Err(FeatureError::InputDim { expected: self.config.dim, actual: output });
        }
        Ok(())
    }
}

/// The sparse projection's `s` (entries nonzero with probability `1/s`).
fn sparse_s(density: SparseDensity, input_dim: usize) -> Result<f64, FeatureError> {
    match density {
        SparseDensity::SqrtDim => Ok((input_dim as f64).sqrt().max(1.0)),
        SparseDensity::Achlioptas => Ok(3.0),
        SparseDensity::Fixed(s) if s >= 1.0 && s.is_finite() => Ok(s),
        SparseDensity::Fixed(s) => Err(FeatureError::Parameter(format!("sparsity s = {s} (need s >= 1)"))),
    }
}

/// The `rp-l2` features: the random projection of each sample's `img-l2` vector,
/// computed from the images directly (the `D`-vectors are never materialised).
pub fn rp_l2_features<S: AsRef<[RgbImage]> + Sync>(
    samples: &[S],
    weighting: ViewWeighting,
    config: &RpConfig,
) -> Result<FeatureMatrix, FeatureError> {
    let (weights, dim) = layout(samples, weighting)?;
    let rp = RandomProjection::new(dim, config)?;
    let k = config.dim;
    let mut out = FeatureMatrix::zeros(samples.len(), k);
    out.data
        .par_chunks_exact_mut(k)
        .zip(samples.par_iter())
        .try_for_each(|(o, s)| rp.project_views(s.as_ref(), &weights, o))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::img_l2_features;

    fn sq(a: &[f32], b: &[f32]) -> f64 {
        a.iter().zip(b).map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2)).sum()
    }

    #[test]
    fn on_the_fly_projection_equals_the_stored_one_to_the_bit() {
        let d = 900;
        let x = sparse_vectors(6, d, 11);
        for kind in [
            ProjectionKind::Gaussian,
            ProjectionKind::Sparse(SparseDensity::SqrtDim),
            ProjectionKind::Sparse(SparseDensity::Achlioptas),
        ] {
            let config = RpConfig { dim: 64, kind, seed: 5 };
            let stored = RandomProjection::new(d, &config).unwrap();
            let lazy = RandomProjection::on_the_fly(d, &config).unwrap();
            assert_eq!(lazy.nonzeros(), 0);
            let (a, b) = (stored.project_matrix(&x).unwrap(), lazy.project_matrix(&x).unwrap());
            assert_eq!(a.data, b.data, "{kind:?}");
        }
        let bad = RpConfig { kind: ProjectionKind::Sparse(SparseDensity::Fixed(0.5)), ..RpConfig::default() };
        assert!(RandomProjection::on_the_fly(d, &bad).is_err());
    }

    /// Synthetic "foreground" vectors: a random ~15 % of coordinates nonzero.
    fn sparse_vectors(n: usize, d: usize, seed: u64) -> FeatureMatrix {
        let mut m = FeatureMatrix::zeros(n, d);
        for i in 0..n {
            for j in 0..d {
                if uniform(seed, i as u64, j as u64) < 0.15 {
                    m.data[i * d + j] = uniform(seed + 1, i as u64, j as u64) as f32;
                }
            }
        }
        m
    }

    fn mean_rel_error(kind: ProjectionKind, d: usize) -> f64 {
        let x = sparse_vectors(40, d, 5);
        let rp = RandomProjection::new(d, &RpConfig { dim: 2000, kind, seed: 11 }).unwrap();
        let y = rp.project_matrix(&x).unwrap();
        let (mut sum, mut count) = (0.0, 0);
        for i in 0..x.n {
            for j in i + 1..x.n {
                let (dx, dy) = (sq(x.row(i), x.row(j)), sq(y.row(i), y.row(j)));
                sum += ((dy - dx) / dx).abs();
                count += 1;
            }
        }
        sum / f64::from(count)
    }

    #[test]
    fn johnson_lindenstrauss_within_bound() {
        for kind in [
            ProjectionKind::Sparse(SparseDensity::SqrtDim),
            ProjectionKind::Sparse(SparseDensity::Achlioptas),
            ProjectionKind::Gaussian,
        ] {
            let e = mean_rel_error(kind, 6000);
            // Expected |rel. error| ≈ sqrt(2/k)·sqrt(2/π) ≈ 2.5 %.
            assert!(e < 0.05, "{kind:?}: mean relative error {e}");
        }
    }

    #[test]
    fn sparse_density_and_determinism() {
        let d = 10_000;
        let rp = RandomProjection::new(d, &RpConfig::default()).unwrap();
        let expected = d as f64 * 2000.0 / (d as f64).sqrt();
        let got = rp.nonzeros() as f64;
        assert!((got - expected).abs() < 0.05 * expected, "{got} vs {expected}");
        let again = RandomProjection::new(d, &RpConfig::default()).unwrap();
        let x: Vec<f32> = (0..d).map(|i| if i % 7 == 0 { (i % 13) as f32 } else { 0.0 }).collect();
        let (mut a, mut b) = (vec![0.0; 2000], vec![0.0; 2000]);
        rp.project(&x, &mut a).unwrap();
        again.project(&x, &mut b).unwrap();
        assert_eq!(a, b);
        let other = RandomProjection::new(d, &RpConfig { seed: 1, ..RpConfig::default() }).unwrap();
        other.project(&x, &mut b).unwrap();
        assert_ne!(a, b);
    }

    #[test]
    fn projecting_images_equals_projecting_their_vectors() {
        let mut img = RgbImage::new(10, 6);
        for (x, y) in [(1, 1), (4, 2), (9, 5), (3, 3)] {
            img.put(x, y, [200, 0, (x * 20) as u8]);
        }
        let samples = vec![vec![img.clone(), RgbImage::filled(5, 5, [9, 9, 9])]];
        for w in [ViewWeighting::Concatenate, ViewWeighting::EqualArea] {
            let x = img_l2_features(&samples, w).unwrap();
            let cfg = RpConfig::with_dim(50);
            let direct = rp_l2_features(&samples, w, &cfg).unwrap();
            let rp = RandomProjection::new(x.dim, &cfg).unwrap();
            let via = rp.project_matrix(&x).unwrap();
            assert_eq!((direct.n, direct.dim), (1, 50));
            assert_eq!(direct.data.len(), via.data.len());
            for (a, b) in direct.data.iter().zip(&via.data) {
                assert!((a - b).abs() < 1e-5);
            }
        }
    }
}

//! `rp-l2`: random projection of the image vector (Johnson–Lindenstrauss).
//!
//! `y = Rᵀx / sqrt(k)` with `R` a `D × k` matrix of independent unit-variance entries, so
//! `E‖y‖² = ‖x‖²` and squared distances are preserved within `≈ sqrt(2/k)` relative
//! standard deviation (3 % at `k = 2000`).
//!
//! - [`ProjectionKind::Sparse`] (default): entries `±sqrt(s)` with probability `1/(2s)`
//!   each, 0 otherwise (Achlioptas 2003 for `s = 3`; Li, Hastie & Church 2006 "very
//!   sparse" for `s = sqrt(D)`, the default). Stored as a per-input-coordinate list of
//!   nonzeros (`D · k / s` entries: 350 k for `D = 30 000, k = 2000`), each two bytes
//!   (column and sign; every nonzero has the same magnitude), so projecting costs
//!   `nnz(x) · k / s` additions into the output. Making it costs `D · k` hashes (180 M for
//!   three 100×100 views), vectorised (`features::simd`). (Padding every row to a fixed
//!   length, so that the scatter loop's exit is predicted, was tried: no measurable gain.)
//! - [`ProjectionKind::Gaussian`]: `N(0, 1)` entries, as in the paper; dense `D × k`
//!   (240 MB for `D = 30 000, k = 2000`), `nnz(x) · k` multiply-adds.
//!
//! The matrix is a pure function of `(seed, D, k, kind)`: entry `(i, j)` comes from the
//! counter-based hash of `(seed, i, j)` ([`super::hash`]). Only nonzero input values are
//! visited (foreground images are mostly zero), in coordinate order: every output is the
//! same sequence of `f32` additions as the definition's, so the features do not depend on
//! the storage (stored, on the fly) or the CPU, to the bit.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use std::borrow::Borrow;

use super::hash::{normal, row_key};
use super::image::layout;
use super::simd::sparse_row;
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
    /// Nonzeros of input coordinate `i`: `entries[ptr[i]..ptr[i+1]]`, each `column << 1 |
    /// negative`; every nonzero is `±value`.
    Sparse { ptr: Vec<u32>, entries: Entries, value: f32 },
    /// Row-major `D × k`.
    Dense(Vec<f32>),
    /// Nothing stored: each input coordinate's entries are generated when it is used
    /// (the same counter-based values in the same order, so the same results to the
    /// bit). For a few query images, whose few nonzero pixels touch a few rows.
    OnTheFly {
        /// Sparse: the thresholds of [`SparseRule`] and the magnitude; `None` for Gaussian.
        sparse: Option<(SparseRule, f32)>,
        /// `1/sqrt(k)` (Gaussian).
        inv_sqrt_k: f64,
    },
}

/// The sparse entries, two bytes each when `2k` fits in 16 bits (`k ≤ 32768`): the
/// matrix of three 100×100 views and `k = 2000` is then 1.2 MB, within a core's L2.
#[derive(Clone, Debug)]
enum Entries {
    Narrow(Vec<u16>),
    Wide(Vec<u32>),
}

impl Entries {
    fn len(&self) -> usize {
        match self {
            Self::Narrow(e) => e.len(),
            Self::Wide(e) => e.len(),
        }
    }
}

/// A packed sparse entry `column << 1 | negative`.
trait Entry: Copy {
    fn column(self) -> usize;
    /// The sign bit of an `f32` to flip: `1 << 31` for a negative entry, else 0.
    fn sign(self) -> u32;
}

impl Entry for u16 {
    #[inline(always)]
    fn column(self) -> usize {
        usize::from(self >> 1)
    }
    #[inline(always)]
    fn sign(self) -> u32 {
        u32::from(self & 1) << 31
    }
}

impl Entry for u32 {
    #[inline(always)]
    fn column(self) -> usize {
        (self >> 1) as usize
    }
    #[inline(always)]
    fn sign(self) -> u32 {
        (self & 1) << 31
    }
}

/// Which hashed uniforms `u = m · 2⁻⁵³` become entries: `u < p = 1/s` (`m < below`), negative
/// when `u ≥ p/2` (`m ≥ half`). In integers the comparisons are exact: `m < p · 2⁵³ ⇔ m <
/// ceil(p · 2⁵³)` for an integer `m`, and scaling by a power of two is exact.
#[derive(Clone, Copy, Debug, PartialEq)]
struct SparseRule {
    below: u64,
    half: u64,
}

impl SparseRule {
    fn new(s: f64) -> Self {
        let p = 1.0 / s;
        let scale = (1u64 << 53) as f64;
        Self { below: (p * scale).ceil() as u64, half: (0.5 * p * scale).ceil() as u64 }
    }

    /// The nonzeros of row `i` (packed as [`Entry`]) appended to `out`.
    fn row(self, seed: u64, i: usize, k: usize, out: &mut Vec<u32>) {
        sparse_row(row_key(seed, i as u64), k, self.below, self.half, out);
    }
}

/// `out[column] ±= product` for the entries of one input coordinate. `x - y` and `x + (-y)`
/// are the same IEEE operation, and `value · (−v) = −(value · v)`: this adds exactly what
/// `out[c] += value * entry` with signed entries adds.
#[inline(always)]
fn scatter<E: Entry>(entries: &[E], product: f32, out: &mut [f32]) {
    let bits = product.to_bits();
    for &e in entries {
        if let Some(o) = out.get_mut(e.column()) {
            *o += f32::from_bits(bits ^ e.sign());
        }
    }
}

/// Calls `f(byte index, byte)` for every nonzero byte of `raw`, in order; eight pixels
/// (three words) of zeros are skipped at a time (foreground images are mostly zero).
#[inline(always)]
fn for_each_nonzero(raw: &[u8], mut f: impl FnMut(usize, u8)) {
    let mut chunks = raw.chunks_exact(24);
    let mut base = 0;
    for chunk in chunks.by_ref() {
        let word = |a: usize| {
            let mut w = [0u8; 8];
            w.copy_from_slice(&chunk[a..a + 8]);
            u64::from_ne_bytes(w)
        };
        if word(0) | word(8) | word(16) != 0 {
            for (t, &b) in chunk.iter().enumerate() {
                if b != 0 {
                    f(base + t, b);
                }
            }
        }
        base += 24;
    }
    for (t, &b) in chunks.remainder().iter().enumerate() {
        if b != 0 {
            f(base + t, b);
        }
    }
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
                Some((SparseRule::new(s), (s.sqrt() * inv_sqrt_k) as f32))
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
                let rule = SparseRule::new(s);
                let value = (s.sqrt() * inv_sqrt_k) as f32;
                // Rows in blocks, in parallel; each block's entries and row lengths.
                const ROWS: usize = 1024;
                let blocks: Vec<(Vec<u32>, Vec<u32>)> = (0..input_dim.div_ceil(ROWS))
                    .into_par_iter()
                    .map(|b| {
                        let rows = b * ROWS..((b + 1) * ROWS).min(input_dim);
                        let mut lens = Vec::with_capacity(rows.len());
                        let mut entries = Vec::with_capacity(rows.len() * (k as f64 / s).ceil() as usize + 16);
                        for i in rows {
                            let before = entries.len();
                            rule.row(seed, i, k, &mut entries);
                            lens.push((entries.len() - before) as u32);
                        }
                        (lens, entries)
                    })
                    .collect();
                let total: usize = blocks.iter().map(|b| b.1.len()).sum();
                if u32::try_from(total).is_err() {
                    return Err(FeatureError::Parameter(format!(
                        "a sparse projection of {input_dim} x {k} with {total} nonzeros (at most 2^32 - 1)"
                    )));
                }
                let mut ptr = Vec::with_capacity(input_dim + 1);
                ptr.push(0u32);
                let mut at = 0u32;
                for len in blocks.iter().flat_map(|b| &b.0) {
                    at += len;
                    ptr.push(at);
                }
                let entries = if k <= 1 << 15 {
                    // Every packed entry is below 2k <= 2^16.
                    Entries::Narrow(blocks.iter().flat_map(|b| &b.1).map(|&e| e as u16).collect())
                } else {
                    let mut all = Vec::with_capacity(total);
                    for b in &blocks {
                        all.extend_from_slice(&b.1);
                    }
                    Entries::Wide(all)
                };
                Storage::Sparse { ptr, entries, value }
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
            Storage::Sparse { entries, .. } => entries.len(),
            Storage::Dense(m) => m.len(),
            Storage::OnTheFly { .. } => 0,
        }
    }

    /// `out += value · R[i, :]` (the contribution of input coordinate `i`); `scratch`
    /// holds the generated entries of an on-the-fly sparse row.
    #[inline]
    fn add_coordinate(&self, i: usize, value: f32, out: &mut [f32], scratch: &mut Vec<u32>) {
        let k = self.config.dim;
        match &self.storage {
            Storage::Sparse { ptr, entries, value: v } => {
                let (a, b) = (ptr[i] as usize, ptr[i + 1] as usize);
                match entries {
                    Entries::Narrow(e) => scatter(&e[a..b], value * v, out),
                    Entries::Wide(e) => scatter(&e[a..b], value * v, out),
                }
            }
            Storage::Dense(m) => {
                for (o, &r) in out.iter_mut().zip(&m[i * k..(i + 1) * k]) {
                    *o += value * r;
                }
            }
            &Storage::OnTheFly { sparse: Some((rule, magnitude)), .. } => {
                scratch.clear();
                rule.row(self.config.seed, i, k, scratch);
                scatter(scratch, value * magnitude, out);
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
        let mut scratch = Vec::new();
        for (i, &v) in x.iter().enumerate() {
            if v != 0.0 {
                self.add_coordinate(i, v, out, &mut scratch);
            }
        }
        Ok(())
    }

    /// Projects the concatenated vector of `views` (as [`super::image_vector`] with
    /// `weights`) without building it: only nonzero bytes are visited, in coordinate
    /// order, so each output is the same sum in the same order as [`project`](Self::project)'s.
    pub fn project_views<V: Borrow<RgbImage>>(
        &self,
        views: &[V],
        weights: &[f32],
        out: &mut [f32],
    ) -> Result<(), FeatureError> {
        let dim: usize = views.iter().map(|v| v.borrow().as_raw().len()).sum();
        self.check(dim, out.len())?;
        out.fill(0.0);
        let mut off = 0;
        let mut scratch = Vec::new();
        for (view, &w) in views.iter().zip(weights) {
            let s = w / 255.0;
            let raw = view.borrow().as_raw();
            match &self.storage {
                // The hot path, monomorphised per entry width.
                Storage::Sparse { ptr, entries: Entries::Narrow(e), value } => {
                    project_sparse(raw, off, s, *value, ptr, e, out);
                }
                Storage::Sparse { ptr, entries: Entries::Wide(e), value } => {
                    project_sparse(raw, off, s, *value, ptr, e, out);
                }
                _ => for_each_nonzero(raw, |t, b| self.add_coordinate(off + t, f32::from(b) * s, out, &mut scratch)),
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

/// `out += R[off + t, :] · (byte_t · s)` for the nonzero bytes `t` of one view.
fn project_sparse<E: Entry>(raw: &[u8], off: usize, s: f32, value: f32, ptr: &[u32], e: &[E], out: &mut [f32]) {
    let rows = &ptr[off..off + raw.len() + 1];
    for_each_nonzero(raw, |t, b| {
        let (a, z) = (rows[t] as usize, rows[t + 1] as usize);
        scatter(&e[a..z], f32::from(b) * s * value, out);
    });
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
    use crate::features::hash::uniform;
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

    /// The projection as the module docs define it, entry by entry in coordinate order:
    /// `out[j] += (byte · w / 255) · R[i, j]` with `R[i, j] = ±sqrt(s)/sqrt(k)` when
    /// `uniform(seed, i, j) < 1/s` (positive below `1/(2s)`).
    fn reference_sparse(views: &[RgbImage], weights: &[f32], config: &RpConfig, s: f64) -> Vec<f32> {
        let k = config.dim;
        let p = 1.0 / s;
        let magnitude = (s.sqrt() * (1.0 / (k as f64).sqrt())) as f32;
        let mut out = vec![0.0f32; k];
        let mut i = 0u64;
        for (view, &w) in views.iter().zip(weights) {
            let scale = w / 255.0;
            for &b in view.as_raw() {
                if b != 0 {
                    let value = f32::from(b) * scale;
                    for (j, o) in out.iter_mut().enumerate() {
                        let u = uniform(config.seed, i, j as u64);
                        if u < p {
                            *o += value * if u < 0.5 * p { magnitude } else { -magnitude };
                        }
                    }
                }
                i += 1;
            }
        }
        out
    }

    #[test]
    fn sparse_projection_equals_the_definition_to_the_bit() {
        // Three views of different sizes, foreground blobs of varied colours, odd tails.
        let mut views = vec![RgbImage::new(13, 7), RgbImage::new(9, 9), RgbImage::new(5, 3)];
        for (v, view) in views.iter_mut().enumerate() {
            for y in 0..view.height() {
                for x in 0..view.width() {
                    if uniform(v as u64, u64::from(x), u64::from(y)) < 0.4 {
                        let c = |t: u64| (uniform(9, u64::from(x * 31 + y), t) * 256.0) as u8;
                        view.put(x, y, [c(0), c(1), c(2) / 4]);
                    }
                }
            }
        }
        let d: usize = views.iter().map(|v| v.as_raw().len()).sum();
        for (k, density, weights) in [
            (300, SparseDensity::SqrtDim, [1.0f32, 1.0, 1.0]),
            (64, SparseDensity::Achlioptas, [0.7, 1.3, 2.0]),
            (1, SparseDensity::Fixed(1.0), [1.0, 1.0, 1.0]),
            (40_000, SparseDensity::SqrtDim, [1.0, 0.5, 1.0]),
        ] {
            let config = RpConfig { dim: k, kind: ProjectionKind::Sparse(density), seed: 3 };
            let s = sparse_s(density, d).unwrap();
            let want = reference_sparse(&views, &weights, &config, s);
            for rp in [RandomProjection::new(d, &config).unwrap(), RandomProjection::on_the_fly(d, &config).unwrap()] {
                let mut got = vec![f32::NAN; k];
                rp.project_views(&views, &weights, &mut got).unwrap();
                let same = got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "k {k} {density:?}: {:?} vs {:?}", &got[..k.min(6)], &want[..k.min(6)]);
                // Views by reference give the same.
                let refs: Vec<&RgbImage> = views.iter().collect();
                let mut again = vec![0.0f32; k];
                rp.project_views(&refs, &weights, &mut again).unwrap();
                assert_eq!(again, got);
            }
        }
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
            for (a, b) in direct.data.iter().zip(via.data.iter()) {
                assert!((a - b).abs() < 1e-5);
            }
        }
    }
}

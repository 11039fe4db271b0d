//! Metrics of the Visual Roadmap (the paper's Table I): feature extractors and distances.
//!
//! | metric         | features                                   | distance                        |
//! |----------------|--------------------------------------------|---------------------------------|
//! | `img-l2`       | [`img_l2_features`]: foreground RGB, flat  | L2 ([`crate::knn::exact_l2`])   |
//! | `rp-l2`        | [`rp_l2_features`]: [`RandomProjection`]   | L2                              |
//! | `joint`        | [`joint_features`]: joint positions        | [`joint_distance`] (circular)   |
//! | `itp-l2`       | [`itp_features`]: tracked points `(u, v)`  | L2                              |
//! | `st-hausdorff` | [`st_features`]: Shi-Tomasi per link       | [`st_distance`] (Σ Hausdorff)   |
//!
//! Vector features are a row-major [`FeatureMatrix`] of `f32`.
//!
//! Each metric is one [`RoadmapMetric`] implementation, one file under
//! [`metrics`] (`img_l2.rs`, `rp_l2.rs`, `joint.rs`, `itp_l2.rs`, `st_hausdorff.rs`),
//! named in one place, the [registry](metrics::registry) behind [`Metric`]: the roadmap's
//! builder, insertion and queries dispatch on the metric's [`FeatureForm`], never on the
//! metric. See [`metrics`] for adding one.
//!
//! # Views in the joint manifold
//! Several cameras observe the robot at once; a sample is the tuple of its views. The
//! image metrics concatenate the views' vectors ([`ViewWeighting::Concatenate`], the
//! default): every pixel channel of every view weighs the same, so the squared distance
//! is the sum of the views' squared distances and a larger view counts more.
//! [`ViewWeighting::EqualArea`] scales view `v` by `sqrt(P̄ / P_v)` (`P_v` its pixel
//! count, `P̄` the mean) so that each view weighs as if it had the mean resolution; for
//! views of one size the two are the same. Pixel values are `byte / 255`.
//! `itp-l2` concatenates the points of all views (pixel units) and `st-hausdorff` sums
//! over every (view, link) pair.
//!
//! ```
//! use vrm_core::features::{img_l2_features, rp_l2_features, RpConfig, ViewWeighting};
//! use vrm_core::RgbImage;
//!
//! let mut a = RgbImage::new(8, 8);
//! a.put(2, 3, [255, 0, 0]);
//! let b = RgbImage::new(8, 8);
//! let samples = vec![vec![a.clone(), b.clone()], vec![b.clone(), a.clone()]];
//! let x = img_l2_features(&samples, ViewWeighting::Concatenate).unwrap();
//! assert_eq!((x.n, x.dim), (2, 2 * 8 * 8 * 3));
//! assert_eq!(x.row(0)[(3 * 8 + 2) * 3], 1.0);
//! let rp = rp_l2_features(&samples, ViewWeighting::Concatenate, &RpConfig::with_dim(64)).unwrap();
//! assert_eq!((rp.n, rp.dim), (2, 64));
//! ```

mod blur;
mod data;
pub mod hash;
mod hausdorff;
mod image;
mod itp;
mod joint;
pub mod metrics;
mod projection;
mod shi_tomasi;
mod simd;

use serde::{Deserialize, Serialize};

pub use blur::{blurred_samples, blurred_vector, blurred_vectors, blurred_vectors_masked, MaskedColors};
pub use data::{FeatureData, SharedBytes};
pub use hausdorff::{hausdorff, st_distance, st_embedding, st_features, StFeatures};
pub use image::{image_vector, img_l2_features, views_dim};
pub use itp::itp_features;
pub use joint::{circular_distance, joint_distance, joint_features};
pub use metrics::{FeatureForm, FeatureSetup, FrameFeatures, Metric, PointSetDistance, RoadmapMetric, VectorDistance};
pub use projection::{rp_l2_features, ProjectionKind, RandomProjection, RpConfig, SparseDensity};
pub use shi_tomasi::{good_features_to_track, grey_from_rgb, min_eigenvalue_map, GreyImage, ShiTomasiParams};
pub(crate) use simd::dot_in_lanes;

/// Errors of the feature extractors.
#[derive(Debug, thiserror::Error)]
pub enum FeatureError {
    /// The data of a matrix does not have `n * dim` values.
    #[error("feature matrix {n}x{dim} needs {} values, got {actual}", n * dim)]
    Shape {
        /// Rows.
        n: usize,
        /// Columns.
        dim: usize,
        /// Values given.
        actual: usize,
    },
    /// Samples disagree on their views (count or sizes).
    #[error("sample {sample}: {what}")]
    Inconsistent {
        /// Index of the offending sample.
        sample: usize,
        /// What differs.
        what: String,
    },
    /// A parameter is out of range.
    #[error("invalid parameter: {0}")]
    Parameter(String),
    /// A vector's length does not match the projection's input.
    #[error("input has {actual} values, the projection expects {expected}")]
    InputDim {
        /// Expected length.
        expected: usize,
        /// Given length.
        actual: usize,
    },
}

/// `n` feature vectors of `dim` values, row-major (`data.len() == n * dim`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FeatureMatrix {
    /// Rows (samples).
    pub n: usize,
    /// Columns (feature dimension).
    pub dim: usize,
    /// Row-major values (in memory, or in place in a mapped roadmap file).
    pub data: FeatureData,
}

impl FeatureMatrix {
    /// Wraps row-major data; fails when `data.len() != n * dim`.
    pub fn new(n: usize, dim: usize, data: Vec<f32>) -> Result<Self, FeatureError> {
        if Some(data.len()) != n.checked_mul(dim) {
            return Err(FeatureError::Shape { n, dim, actual: data.len() });
        }
        Ok(Self { n, dim, data: data.into() })
    }

    /// An `n × dim` matrix over values read in place (see [`FeatureData::shared`]);
    /// fails when `data.len() != n * dim`.
    pub fn from_data(n: usize, dim: usize, data: FeatureData) -> Result<Self, FeatureError> {
        if Some(data.len()) != n.checked_mul(dim) {
            return Err(FeatureError::Shape { n, dim, actual: data.len() });
        }
        Ok(Self { n, dim, data })
    }

    /// An `n × dim` matrix of zeros.
    #[must_use]
    pub fn zeros(n: usize, dim: usize) -> Self {
        Self { n, dim, data: vec![0.0; n * dim].into() }
    }

    /// Stacks rows of equal length.
    pub fn from_rows<R: AsRef<[f32]>>(rows: &[R]) -> Result<Self, FeatureError> {
        let dim = rows.first().map_or(0, |r| r.as_ref().len());
        let mut data = Vec::with_capacity(rows.len() * dim);
        for (i, r) in rows.iter().enumerate() {
            let r = r.as_ref();
            if r.len() != dim {
                return Err(FeatureError::Inconsistent {
                    sample: i,
                    what: format!("row of {} values, expected {dim}", r.len()),
                });
            }
            data.extend_from_slice(r);
        }
        Ok(Self { n: rows.len(), dim, data: data.into() })
    }

    /// Row `i` (panics when `i >= n`).
    #[must_use]
    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Row `i`, mutable.
    pub fn row_mut(&mut self, i: usize) -> &mut [f32] {
        &mut self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Appends a row; fails when its length is not `dim` (an empty matrix with `dim == 0`
    /// and no rows takes the row's length).
    pub fn push_row(&mut self, row: &[f32]) -> Result<(), FeatureError> {
        if self.n == 0 && self.dim == 0 {
            self.dim = row.len();
        }
        if row.len() != self.dim {
            return Err(FeatureError::InputDim { expected: self.dim, actual: row.len() });
        }
        self.data.to_mut().extend_from_slice(row);
        self.n += 1;
        Ok(())
    }

    /// Size of the values in bytes.
    #[must_use]
    pub fn bytes(&self) -> usize {
        self.data.len() * std::mem::size_of::<f32>()
    }
}

/// How the views of a sample are weighed in the image metrics (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ViewWeighting {
    /// Plain concatenation: every pixel channel of every view weighs the same.
    #[default]
    Concatenate,
    /// View `v` scaled by `sqrt(mean pixel count / P_v)`: each view weighs equally.
    EqualArea,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_shape_checks_and_metric_names() {
        assert!(FeatureMatrix::new(2, 3, vec![0.0; 5]).is_err());
        let mut m = FeatureMatrix::default();
        m.push_row(&[1.0, 2.0]).unwrap();
        m.push_row(&[3.0, 4.0]).unwrap();
        assert!(m.push_row(&[1.0]).is_err());
        assert_eq!(m.row(1), &[3.0, 4.0]);
        for metric in Metric::ALL {
            assert_eq!(metric.name().parse::<Metric>().unwrap(), metric);
        }
        assert!("l2".parse::<Metric>().is_err());
    }
}

//! `img-l2`: foreground images flattened, views concatenated.

use rayon::prelude::*;

use super::{FeatureError, FeatureMatrix, ViewWeighting};
use crate::RgbImage;

/// Checks that every sample has the first sample's views (count and sizes); returns the
/// per-view weights and the total dimension `Σ 3 · P_v`.
pub(crate) fn layout<S: AsRef<[RgbImage]>>(
    samples: &[S],
    weighting: ViewWeighting,
) -> Result<(Vec<f32>, usize), FeatureError> {
    let Some(first) = samples.first() else {
        return Ok((Vec::new(), 0));
    };
    let first = first.as_ref();
    for (s, views) in samples.iter().enumerate() {
        let views = views.as_ref();
        if views.len() != first.len() {
            return Err(FeatureError::Inconsistent {
                sample: s,
                what: format!("{} views, expected {}", views.len(), first.len()),
            });
        }
        for (v, (a, b)) in views.iter().zip(first).enumerate() {
            if (a.width(), a.height()) != (b.width(), b.height()) {
                return Err(FeatureError::Inconsistent {
                    sample: s,
                    what: format!("view {v} is {}x{}, expected {}x{}", a.width(), a.height(), b.width(), b.height()),
                });
            }
        }
    }
    Ok((view_weights(first, weighting), views_dim(first)))
}

/// Per-view scale factors of a weighting.
pub(crate) fn view_weights(views: &[RgbImage], weighting: ViewWeighting) -> Vec<f32> {
    match weighting {
        ViewWeighting::Concatenate => vec![1.0; views.len()],
        ViewWeighting::EqualArea => {
            let mean = views.iter().map(|v| v.pixel_count() as f64).sum::<f64>() / views.len().max(1) as f64;
            views
                .iter()
                .map(|v| {
                    let p = v.pixel_count() as f64;
                    if p == 0.0 {
                        1.0
                    } else {
                        (mean / p).sqrt() as f32
                    }
                })
                .collect()
        }
    }
}

/// Dimension of the concatenated vector of these views (`Σ 3 · width · height`).
#[must_use]
pub fn views_dim(views: &[RgbImage]) -> usize {
    views.iter().map(|v| v.as_raw().len()).sum()
}

/// Writes one sample's vector (`byte / 255 · weight_v`, views concatenated) into `out`
/// (`out.len() == views_dim(views)`, `weights.len() == views.len()`).
pub fn image_vector(views: &[RgbImage], weights: &[f32], out: &mut [f32]) -> Result<(), FeatureError> {
    let dim = views_dim(views);
    if out.len() != dim || weights.len() != views.len() {
        return Err(FeatureError::InputDim { expected: dim, actual: out.len() });
    }
    let mut off = 0;
    for (view, &w) in views.iter().zip(weights) {
        let raw = view.as_raw();
        let s = w / 255.0;
        for (o, &b) in out[off..off + raw.len()].iter_mut().zip(raw) {
            *o = f32::from(b) * s;
        }
        off += raw.len();
    }
    Ok(())
}

/// The `img-l2` features: one row per sample, its views' foreground RGB values
/// (`byte / 255`, weighted per [`ViewWeighting`]) concatenated in view order.
///
/// Every sample must have the same number of views with the same sizes.
pub fn img_l2_features<S: AsRef<[RgbImage]> + Sync>(
    samples: &[S],
    weighting: ViewWeighting,
) -> Result<FeatureMatrix, FeatureError> {
    let (weights, dim) = layout(samples, weighting)?;
    let mut m = FeatureMatrix::zeros(samples.len(), dim);
    if dim == 0 {
        return Ok(m);
    }
    m.data
        .par_chunks_exact_mut(dim)
        .zip(samples.par_iter())
        .try_for_each(|(row, s)| image_vector(s.as_ref(), &weights, row))?;
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn concatenation_and_equal_area_weights() {
        let mut a = RgbImage::new(2, 1);
        a.put(1, 0, [255, 51, 0]);
        let b = RgbImage::filled(2, 2, [255, 255, 255]);
        let x = img_l2_features(&[vec![a.clone(), b.clone()]], ViewWeighting::Concatenate).unwrap();
        assert_eq!(x.dim, 6 + 12);
        for (a, b) in x.row(0)[..6].iter().zip([0.0, 0.0, 0.0, 1.0, 0.2, 0.0]) {
            assert!((a - b).abs() < 1e-6);
        }
        assert!(x.row(0)[6..].iter().all(|&v| v == 1.0));
        let y = img_l2_features(&[vec![a, b]], ViewWeighting::EqualArea).unwrap();
        // Mean area 3: view 0 (2 px) scaled sqrt(3/2), view 1 (4 px) sqrt(3/4).
        assert!((y.row(0)[3] - 1.5f32.sqrt()).abs() < 1e-6);
        assert!((y.row(0)[6] - 0.75f32.sqrt()).abs() < 1e-6);
        // Each view's squared norm per pixel channel now weighs the same.
        let bad = vec![vec![RgbImage::new(2, 1)], vec![RgbImage::new(1, 2)]];
        assert!(img_l2_features(&bad, ViewWeighting::Concatenate).is_err());
    }
}

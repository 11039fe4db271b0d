//! `itp-l2`: ideal tracked points, concatenated.

use super::{FeatureError, FeatureMatrix};
use crate::TrackedPoint;

/// The `itp-l2` features: per sample, `(u, v)` of every tracked point of every view, in
/// view order then point order (pixel units). Ideal tracked points are known in every
/// pose, so occluded points (`visible == false`) keep their projected coordinates.
/// Every sample must have the same number of views and of points per view.
pub fn itp_features<S, V>(samples: &[S]) -> Result<FeatureMatrix, FeatureError>
where
    S: AsRef<[V]>,
    V: AsRef<[TrackedPoint]>,
{
    let Some(first) = samples.first() else {
        return Ok(FeatureMatrix::default());
    };
    let counts: Vec<usize> = first.as_ref().iter().map(|v| v.as_ref().len()).collect();
    let dim = 2 * counts.iter().sum::<usize>();
    let mut data = Vec::with_capacity(samples.len() * dim);
    for (s, views) in samples.iter().enumerate() {
        let views = views.as_ref();
        if views.len() != counts.len() || views.iter().zip(&counts).any(|(v, &c)| v.as_ref().len() != c) {
            return Err(FeatureError::Inconsistent {
                sample: s,
                what: format!("tracked points per view differ from {counts:?}"),
            });
        }
        for p in views.iter().flat_map(|v| v.as_ref().iter()) {
            data.push(p.u);
            data.push(p.v);
        }
    }
    FeatureMatrix::new(samples.len(), dim, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tp(link: u16, u: f32, v: f32) -> TrackedPoint {
        TrackedPoint { link, u, v, visible: link != 1 }
    }

    #[test]
    fn concatenates_views_and_points() {
        let s0 = vec![vec![tp(0, 1.0, 2.0), tp(1, 3.0, 4.0)], vec![tp(0, 5.0, 6.0)]];
        let s1 = vec![vec![tp(0, 0.0, 0.0), tp(1, 0.0, 1.0)], vec![tp(0, 2.0, 2.0)]];
        let m = itp_features(&[s0, s1]).unwrap();
        assert_eq!((m.n, m.dim), (2, 6));
        assert_eq!(m.row(0), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let bad = vec![vec![vec![tp(0, 1.0, 2.0)]], vec![vec![]]];
        assert!(itp_features(&bad).is_err());
    }
}

//! `joint`: the sum over joints of circular angle distances (the paper's θ-G).

use super::{FeatureError, FeatureMatrix};
use crate::JointState;

/// `min(|a − b| mod 2π, 2π − (|a − b| mod 2π))`: the shortest way around the circle.
#[must_use]
pub fn circular_distance(a: f64, b: f64) -> f64 {
    let d = (a - b).abs().rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

/// `Σ_j circular_distance(a_j, b_j)` (every joint treated as revolute, radians), in f64,
/// returned as f32. Symmetric bit for bit.
#[must_use]
pub fn joint_distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(&x, &y)| circular_distance(f64::from(x), f64::from(y))).sum::<f64>() as f32
}

/// The `joint` features: one row of joint positions per sample, in the first sample's
/// joint order. Samples naming the same joints in another order are reordered; a
/// missing joint is an error.
pub fn joint_features(states: &[JointState]) -> Result<FeatureMatrix, FeatureError> {
    let Some(first) = states.first() else {
        return Ok(FeatureMatrix::default());
    };
    let dim = first.positions.len();
    let mut data = Vec::with_capacity(states.len() * dim);
    for (s, st) in states.iter().enumerate() {
        if st.positions.len() != dim {
            return Err(FeatureError::Inconsistent {
                sample: s,
                what: format!("{} joint positions, expected {dim}", st.positions.len()),
            });
        }
        if st.names == first.names || st.names.is_empty() || first.names.is_empty() {
            data.extend(st.positions.iter().map(|&p| p as f32));
            continue;
        }
        for name in &first.names {
            let Some(idx) = st.names.iter().position(|n| n == name) else {
                return Err(FeatureError::Inconsistent { sample: s, what: format!("no joint {name:?}") });
            };
            data.push(st.positions.get(idx).copied().unwrap_or(0.0) as f32);
        }
    }
    FeatureMatrix::new(states.len(), dim, data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn circular_distance_by_hand() {
        assert!((circular_distance(0.1, 2.0 * PI - 0.1) - 0.2).abs() < 1e-12);
        assert!((circular_distance(-PI + 0.05, PI - 0.05) - 0.1).abs() < 1e-12);
        assert!((circular_distance(0.0, PI) - PI).abs() < 1e-12);
        assert!((circular_distance(1.0, 1.0 + 4.0 * PI + 0.5) - 0.5).abs() < 1e-9);
        let d = joint_distance(&[0.1, 3.0], &[6.2, -3.0]);
        let want = (0.1 + 2.0 * PI - 6.2) + (2.0 * PI - 6.0);
        assert!((f64::from(d) - want).abs() < 1e-5, "{d} {want}");
    }

    #[test]
    fn features_reorder_by_name() {
        let a = JointState { names: vec!["a".into(), "b".into()], positions: vec![1.0, 2.0] };
        let b = JointState { names: vec!["b".into(), "a".into()], positions: vec![4.0, 3.0] };
        let m = joint_features(&[a, b]).unwrap();
        assert_eq!(*m.data, [1.0, 2.0, 3.0, 4.0]);
        let c = JointState { names: vec!["a".into(), "c".into()], positions: vec![0.0, 0.0] };
        assert!(joint_features(&[m_state(), c]).is_err());
    }

    fn m_state() -> JointState {
        JointState { names: vec!["a".into(), "b".into()], positions: vec![0.0, 0.0] }
    }
}

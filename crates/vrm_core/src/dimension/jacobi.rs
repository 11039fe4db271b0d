//! Cyclic Jacobi eigen-solver for small dense symmetric matrices (`m ≤ 64` intended).

use super::DimensionError;

/// Eigen-decomposition of a symmetric matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct SymmetricEigen {
    /// Order `m`.
    pub m: usize,
    /// Eigenvalues, descending.
    pub values: Vec<f64>,
    /// Eigenvectors, row-major `m × m`: column `c` (entries `vectors[r * m + c]`) is the
    /// unit eigenvector of `values[c]`.
    pub vectors: Vec<f64>,
    /// Sweeps used.
    pub sweeps: usize,
}

/// Eigenvalues and eigenvectors of the symmetric `m × m` row-major matrix `a` (only
/// the upper triangle is read; it is mirrored). Cyclic Jacobi rotations (Rutishauser's
/// formulation) until the off-diagonal mass is below `1e-15` of the total (≤ 100 sweeps).
pub fn symmetric_eigen(a: &[f64], m: usize) -> Result<SymmetricEigen, DimensionError> {
    if a.len() != m * m {
        return Err(DimensionError::Shape(format!("{} values for a {m}x{m} matrix", a.len())));
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(DimensionError::NotFinite);
    }
    let mut s = vec![0.0f64; m * m];
    for r in 0..m {
        for c in r..m {
            s[r * m + c] = a[r * m + c];
            s[c * m + r] = a[r * m + c];
        }
    }
    let mut v = vec![0.0f64; m * m];
    for i in 0..m {
        v[i * m + i] = 1.0;
    }
    let total: f64 = s.iter().map(|x| x * x).sum();
    let mut sweeps = 0;
    while sweeps < 100 {
        let off: f64 = (0..m)
            .flat_map(|r| (0..m).filter(move |&c| c != r).map(move |c| (r, c)))
            .map(|(r, c)| s[r * m + c] * s[r * m + c])
            .sum();
        if off <= 1e-30 * total.max(f64::MIN_POSITIVE) || off == 0.0 {
            break;
        }
        sweeps += 1;
        for p in 0..m {
            for q in p + 1..m {
                let apq = s[p * m + q];
                if apq == 0.0 {
                    continue;
                }
                let (app, aqq) = (s[p * m + p], s[q * m + q]);
                let theta = (aqq - app) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let sn = t * c;
                // S ← Jᵀ S J with J the rotation in the (p, q) plane.
                for k in 0..m {
                    let (skp, skq) = (s[k * m + p], s[k * m + q]);
                    s[k * m + p] = c * skp - sn * skq;
                    s[k * m + q] = sn * skp + c * skq;
                }
                for k in 0..m {
                    let (spk, sqk) = (s[p * m + k], s[q * m + k]);
                    s[p * m + k] = c * spk - sn * sqk;
                    s[q * m + k] = sn * spk + c * sqk;
                }
                s[p * m + q] = 0.0;
                s[q * m + p] = 0.0;
                for k in 0..m {
                    let (vkp, vkq) = (v[k * m + p], v[k * m + q]);
                    v[k * m + p] = c * vkp - sn * vkq;
                    v[k * m + q] = sn * vkp + c * vkq;
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| s[j * m + j].total_cmp(&s[i * m + i]).then(i.cmp(&j)));
    let values = order.iter().map(|&i| s[i * m + i]).collect();
    let mut vectors = vec![0.0; m * m];
    for (c, &i) in order.iter().enumerate() {
        for r in 0..m {
            vectors[r * m + c] = v[r * m + i];
        }
    }
    Ok(SymmetricEigen { m, values, vectors, sweeps })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-10 * (1.0 + b.abs())
    }

    #[test]
    fn two_by_two_by_hand() {
        // [[2, 1], [1, 2]]: eigenvalues 3 (1, 1)/√2 and 1 (1, −1)/√2.
        let e = symmetric_eigen(&[2.0, 1.0, 1.0, 2.0], 2).unwrap();
        assert!(close(e.values[0], 3.0) && close(e.values[1], 1.0), "{:?}", e.values);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!(close(e.vectors[0].abs(), h) && close(e.vectors[2].abs(), h));
        assert!(close(e.vectors[0] * e.vectors[2], 0.5)); // same sign: (1, 1)
        assert!(close(e.vectors[1] * e.vectors[3], -0.5)); // opposite: (1, -1)
    }

    #[test]
    fn three_by_three_by_hand() {
        // [[2, -1, 0], [-1, 2, -1], [0, -1, 2]]: 2 + √2, 2, 2 − √2.
        let a = [2.0, -1.0, 0.0, -1.0, 2.0, -1.0, 0.0, -1.0, 2.0];
        let e = symmetric_eigen(&a, 3).unwrap();
        let r2 = 2f64.sqrt();
        assert_eq!(e.values.len(), 3, "{:?}", e.values);
        for (got, want) in e.values.iter().zip([2.0 + r2, 2.0, 2.0 - r2]) {
            assert!(close(*got, want), "{:?}", e.values);
        }
        // Diagonal, repeated and zero eigenvalues; 1x1 and 0x0.
        let d = symmetric_eigen(&[0.0, 0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 5.0], 3).unwrap();
        assert_eq!(d.values, vec![5.0, 5.0, 0.0]);
        assert_eq!(symmetric_eigen(&[4.0], 1).unwrap().values, vec![4.0]);
        assert!(symmetric_eigen(&[], 0).unwrap().values.is_empty());
        assert!(symmetric_eigen(&[1.0, 2.0], 2).is_err());
    }

    #[test]
    fn reconstructs_a_random_symmetric_matrix() {
        let m = 40;
        let mut a = vec![0.0; m * m];
        for r in 0..m {
            for c in r..m {
                let v = crate::features::hash::uniform(3, r as u64, c as u64) - 0.5;
                a[r * m + c] = v;
                a[c * m + r] = v;
            }
        }
        let e = symmetric_eigen(&a, m).unwrap();
        // A = V Λ Vᵀ and VᵀV = I.
        for r in 0..m {
            for c in 0..m {
                let rec: f64 = (0..m).map(|t| e.vectors[r * m + t] * e.values[t] * e.vectors[c * m + t]).sum();
                assert!((rec - a[r * m + c]).abs() < 1e-10, "{r},{c}");
                let dot: f64 = (0..m).map(|t| e.vectors[t * m + r] * e.vectors[t * m + c]).sum();
                assert!((dot - f64::from(u8::from(r == c))).abs() < 1e-10);
            }
        }
        let trace: f64 = (0..m).map(|i| a[i * m + i]).sum();
        assert!((e.values.iter().sum::<f64>() - trace).abs() < 1e-10);
        assert!(e.values.windows(2).all(|w| w[0] >= w[1]));
    }
}

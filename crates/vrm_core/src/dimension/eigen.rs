//! Eigen-decomposition of small dense symmetric matrices (the local-PCA Gram matrices,
//! `m = k + 1 ≤ 64` typically), by nalgebra's [`nalgebra::SymmetricEigen`]
//! (Householder tridiagonalisation, then implicit symmetric QR steps).
//!
//! nalgebra replaced a hand-written cyclic Jacobi solver. The eigenvalues agree to
//! rounding (`≤ 1e-12` relative on the tests below); the residual variances of a scree,
//! which sum them, differ in the last digits only.

use nalgebra::DMatrix;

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
}

/// Iterations of the QR steps before [`DimensionError::NoConvergence`] (nalgebra's own
/// default is "no limit"); a 64×64 matrix takes a few hundred at most.
const MAX_ITERATIONS: usize = 100_000;

/// The matrix nalgebra takes: `a` row-major, upper triangle mirrored.
fn checked_matrix(a: &[f64], m: usize) -> Result<DMatrix<f64>, DimensionError> {
    if a.len() != m * m {
        return Err(DimensionError::Shape(format!("{} values for a {m}x{m} matrix", a.len())));
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(DimensionError::NotFinite);
    }
    Ok(DMatrix::from_fn(m, m, |r, c| if r <= c { a[r * m + c] } else { a[c * m + r] }))
}

/// Eigenvalues and eigenvectors of the symmetric `m × m` row-major matrix `a` (only
/// the upper triangle is read; it is mirrored).
pub fn symmetric_eigen(a: &[f64], m: usize) -> Result<SymmetricEigen, DimensionError> {
    let matrix = checked_matrix(a, m)?;
    if m == 0 {
        return Ok(SymmetricEigen { m, values: Vec::new(), vectors: Vec::new() });
    }
    let eig = nalgebra::SymmetricEigen::try_new(matrix, f64::EPSILON, MAX_ITERATIONS)
        .ok_or(DimensionError::NoConvergence { order: m })?;
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]).then(i.cmp(&j)));
    let values = order.iter().map(|&i| eig.eigenvalues[i]).collect();
    let mut vectors = vec![0.0; m * m];
    for (c, &i) in order.iter().enumerate() {
        for r in 0..m {
            vectors[r * m + c] = eig.eigenvectors[(r, i)];
        }
    }
    Ok(SymmetricEigen { m, values, vectors })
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

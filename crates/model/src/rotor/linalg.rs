//! Dense linear algebra for the rotor, on faer: the symmetric generalized eigenproblem
//! (K, M) with M-orthonormal modes, a solve in the complement of the rigid mode, and
//! small helpers for faer matrices.

use faer::Mat;
use faer::prelude::*;
use nalgebra::DMatrix;

/// Error of an eigen-decomposition.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("eigendecomposition failed to converge: {0}")]
pub struct EigenError(pub String);

/// Eigenpairs of K·φ = λ·M·φ for symmetric K and SPD M, λ ascending, φ M-orthonormal
/// (columns of the returned matrix).
///
/// Uses nalgebra's symmetric eigensolver: faer 0.24.4's `self_adjoint_eigen` returned
/// eigenvectors with residuals of 1e3·λ for the smallest eigenvalues of a matrix whose
/// spectrum spans ten decades (its eigenvalues-only path is fine), which is exactly the
/// rotor's case; nalgebra's residuals there are 1e-7·λ.
pub fn generalized_symmetric(
    k: &Mat<f64>,
    m: &Mat<f64>,
) -> Result<(Vec<f64>, Mat<f64>), EigenError> {
    let n = m.nrows();
    // Jacobi scaling: translations and rotations differ by orders of magnitude.
    let sc: Vec<f64> = (0..n)
        .map(|i| 1.0 / m[(i, i)].abs().max(f64::MIN_POSITIVE).sqrt())
        .collect();
    let ms = DMatrix::from_fn(n, n, |i, j| sc[i] * m[(i, j)] * sc[j]);
    let ks = DMatrix::from_fn(n, n, |i, j| sc[i] * k[(i, j)] * sc[j]);
    let em = ms.symmetric_eigen();
    if em.eigenvalues.iter().any(|&d| d.is_nan() || d <= 0.0) {
        return Err(EigenError("mass matrix is not positive definite".into()));
    }
    // M^{-1/2} = U·D^{-1/2}·Uᵀ
    let dinv = DMatrix::from_diagonal(&em.eigenvalues.map(|d| 1.0 / d.sqrt()));
    let mhalf = &em.eigenvectors * dinv * em.eigenvectors.transpose();
    let a = &mhalf * ks * &mhalf;
    let a = (&a + a.transpose()) * 0.5;
    let ea = a.symmetric_eigen();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&x, &y| ea.eigenvalues[x].total_cmp(&ea.eigenvalues[y]));
    let lam: Vec<f64> = order.iter().map(|&i| ea.eigenvalues[i]).collect();
    let phis = &mhalf * &ea.eigenvectors;
    let phi = Mat::from_fn(n, n, |i, j| sc[i] * phis[(i, order[j])]);
    Ok((lam, phi))
}

/// Solves K·x = b in the M-orthogonal complement of the null vector `n` (K·n = 0,
/// b ⊥ n): adds (M·n)(M·n)ᵀ scaled to K's size, which leaves the solution with
/// nᵀ·M·x = 0.
pub fn solve_complement(k: &Mat<f64>, m: &Mat<f64>, n: &[f64], b: &[f64]) -> Vec<f64> {
    let dim = k.nrows();
    let nv = Mat::from_fn(dim, 1, |i, _| n[i]);
    let w = m * &nv;
    let wn: f64 = (0..dim).map(|i| w[(i, 0)] * w[(i, 0)]).sum();
    let kscale = (0..dim).map(|i| k[(i, i)].abs()).fold(0.0, f64::max);
    let s = kscale / wn.max(f64::MIN_POSITIVE);
    let a = Mat::from_fn(dim, dim, |i, j| k[(i, j)] + s * w[(i, 0)] * w[(j, 0)]);
    let rhs = Mat::from_fn(dim, 1, |i, _| b[i]);
    let x = a.partial_piv_lu().solve(&rhs);
    (0..dim).map(|i| x[(i, 0)]).collect()
}

/// Column `j` of a matrix as a Vec.
pub fn col(a: &Mat<f64>, j: usize) -> Vec<f64> {
    (0..a.nrows()).map(|i| a[(i, j)]).collect()
}

/// aᵀ·b.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// A·x for a dense matrix and a slice.
pub fn mat_vec(a: &Mat<f64>, x: &[f64]) -> Vec<f64> {
    (0..a.nrows())
        .map(|i| (0..a.ncols()).map(|j| a[(i, j)] * x[j]).sum())
        .collect()
}

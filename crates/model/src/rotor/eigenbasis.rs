//! The complex eigenbasis of the reduced rotor's first-order state matrix, in which the
//! Newmark step is diagonal ([`super::spectral::SpectralNewmark`]).
//!
//! With q the modal coordinates (mass I, mean stiffness Λ diagonal, damping
//! D' = D + Ω·G), the state is scaled as ξ = [√Λ·q; q̇], so that
//! ξ̇ = A·ξ + [0; forces] with A = [[0, √Λ], [−√Λ, −D']]: a skew-symmetric matrix plus
//! the (small, symmetric) damping. A is then nearly normal and its eigenvectors well
//! conditioned: measured cond(X) 2–23 for the 20 kHz reduction and the full model, at
//! 0–3000 rpm, eigen-residuals ≤ 5e-10 relative (`cargo test --release --test spectral`
//! prints them). In the unscaled form [[0, I], [−Λ, −D']] the entries span ten decades
//! and the same solver's eigenvectors were too inaccurate to use.
//!
//! A is real, so its eigenvalues are real or come in conjugate pairs. One member of each
//! pair (Im μ > 0) and every real eigenvalue is kept: ξ = Σ_j w_j·Re(x_j·z_j) with
//! weight w_j = 2 for a pair and 1 for a real eigenvalue. The left vectors are the rows
//! of X⁻¹ for X = [x_P, x̄_P, x_R] built from the kept columns, so the conjugate
//! structure is exact by construction.

use super::linalg::EigenError;
use super::reduce::ReducedModel;
use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, c64};

/// Largest eigenvector condition number accepted (the step's rounding grows with it).
pub const MAX_CONDITION: f64 = 1e6;
/// Largest relative eigen-residual ‖A·x − μ·x‖ / (‖A‖·‖x‖) accepted.
pub const MAX_RESIDUAL: f64 = 1e-8;

/// Eigen-decomposition of the scaled state matrix.
#[derive(Debug, Clone)]
pub struct Eigenbasis {
    /// Size of the reduced model (A is 2n × 2n).
    pub n: usize,
    /// √Λ, the scale of the displacement half of ξ.
    pub scale: Vec<f64>,
    /// Kept eigenvalues μ_j (rad/s; Im ≥ 0).
    pub mu: Vec<c64>,
    /// 2 for a conjugate pair, 1 for a real eigenvalue.
    pub weight: Vec<f64>,
    /// Right eigenvectors x_j (column j, 2n long each, stored column after column).
    pub right: Vec<c64>,
    /// Left eigenvectors y_j (row j of X⁻¹, 2n long each): y_jᵀ·x_k = δ_jk.
    pub left: Vec<c64>,
    /// cond(X) in the ∞-norm.
    pub condition: f64,
    /// Largest relative eigen-residual of the kept vectors.
    pub residual: f64,
}

impl Eigenbasis {
    /// Decomposes the state matrix of `red` at spin `omega` (rad/s). Fails when the
    /// eigen-solver fails, the eigenvalues do not pair up, or the basis is too poorly
    /// conditioned or inaccurate for the diagonal step (the caller then uses the dense
    /// step, which needs no eigenvectors).
    pub fn new(red: &ReducedModel, omega: f64) -> Result<Self, EigenError> {
        let n = red.n;
        let n2 = 2 * n;
        if red.lambda.iter().any(|&l| !(l > 0.0 && l.is_finite())) {
            return Err(EigenError("a mean modal stiffness is not positive".into()));
        }
        let scale: Vec<f64> = red.lambda.iter().map(|l| l.sqrt()).collect();
        let a = Mat::from_fn(n2, n2, |i, j| match (i < n, j < n) {
            (true, false) => f64::from(j - n == i) * scale[i],
            (false, true) => -f64::from(i - n == j) * scale[j],
            (false, false) => {
                -(red.damping[(i - n, j - n)] + omega * red.gyroscopic[(i - n, j - n)])
            }
            (true, true) => 0.0,
        });
        let evd = a
            .eigen()
            .map_err(|e| EigenError(format!("state matrix: {e:?}")))?;
        let (u, s) = (evd.U(), evd.S().column_vector());
        let anorm = (0..n2)
            .map(|i| (0..n2).map(|j| a[(i, j)].abs()).sum::<f64>())
            .fold(0.0, f64::max);
        // An eigenvalue is real when its imaginary part is at rounding level.
        let tiny = |m: c64| m.im.abs() <= 1e-12 * m.norm().max(f64::MIN_POSITIVE);
        let pos: Vec<usize> = (0..n2).filter(|&j| !tiny(s[j]) && s[j].im > 0.0).collect();
        let neg = (0..n2).filter(|&j| !tiny(s[j]) && s[j].im < 0.0).count();
        let real: Vec<usize> = (0..n2).filter(|&j| tiny(s[j])).collect();
        if pos.len() != neg {
            return Err(EigenError(format!(
                "{} eigenvalues above the real axis, {neg} below",
                pos.len()
            )));
        }
        let kept: Vec<usize> = pos.iter().chain(&real).copied().collect();
        let m = kept.len();
        let mut mu = Vec::with_capacity(m);
        let mut weight = Vec::with_capacity(m);
        let mut right = Vec::with_capacity(m * n2);
        let mut residual = 0.0f64;
        for (c, &j) in kept.iter().enumerate() {
            let is_real = c >= pos.len();
            let mj = if is_real {
                c64::new(s[j].re, 0.0)
            } else {
                s[j]
            };
            // Normalised to unit ∞-norm (real vectors kept real).
            let big = (0..n2).map(|i| u[(i, j)].norm()).fold(0.0, f64::max);
            let col: Vec<c64> = (0..n2)
                .map(|i| {
                    let x = u[(i, j)] / big;
                    if is_real { c64::new(x.re, 0.0) } else { x }
                })
                .collect();
            for i in 0..n2 {
                let ax: c64 = (0..n2).map(|l| col[l] * a[(i, l)]).sum();
                residual = residual.max((ax - mj * col[i]).norm() / anorm);
            }
            mu.push(mj);
            weight.push(if is_real { 1.0 } else { 2.0 });
            right.extend(col);
        }
        // X = [x_P, x̄_P, x_R]: its inverse's first |P| rows are the left vectors of the
        // kept pairs, its last |R| rows those of the real eigenvalues.
        let np = pos.len();
        let x = Mat::from_fn(n2, n2, |i, c| {
            if c < np {
                right[c * n2 + i]
            } else if c < 2 * np {
                right[(c - np) * n2 + i].conj()
            } else {
                right[(c - np) * n2 + i]
            }
        });
        let xinv = x.partial_piv_lu().inverse();
        let norm_inf = |mm: &Mat<c64>| {
            (0..n2)
                .map(|i| (0..n2).map(|j| mm[(i, j)].norm()).sum::<f64>())
                .fold(0.0, f64::max)
        };
        let condition = norm_inf(&x) * norm_inf(&xinv);
        let mut left = Vec::with_capacity(m * n2);
        for c in 0..m {
            let row = if c < np { c } else { c + np };
            left.extend((0..n2).map(|i| xinv[(row, i)]));
        }
        if condition.is_nan() || condition > MAX_CONDITION {
            return Err(EigenError(format!(
                "eigenvector condition number {condition:.2e} above {MAX_CONDITION:e}"
            )));
        }
        if residual.is_nan() || residual > MAX_RESIDUAL {
            return Err(EigenError(format!(
                "eigen-residual {residual:.2e} above {MAX_RESIDUAL:e}"
            )));
        }
        Ok(Self {
            n,
            scale,
            mu,
            weight,
            right,
            left,
            condition,
            residual,
        })
    }

    /// Number of kept eigenvalues (complex states of the diagonal step).
    pub fn len(&self) -> usize {
        self.mu.len()
    }

    /// True when no eigenvalue was kept (an empty model).
    pub fn is_empty(&self) -> bool {
        self.mu.is_empty()
    }

    /// Right eigenvector j (2n).
    pub fn x(&self, j: usize) -> &[c64] {
        &self.right[j * 2 * self.n..(j + 1) * 2 * self.n]
    }

    /// Left eigenvector j (2n).
    pub fn y(&self, j: usize) -> &[c64] {
        &self.left[j * 2 * self.n..(j + 1) * 2 * self.n]
    }
}

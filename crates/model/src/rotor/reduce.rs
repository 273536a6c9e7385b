//! Modal reduction of the rotor for time integration.
//!
//! Basis: the undamped, non-rotating modes of (K0 + k̄·V·Vᵀ, M) below a cutoff, plus two
//! static attachment shapes (the response to a unit mesh force along V and to the load
//! torques), all in the M-orthogonal complement of the rigid rolling mode, re-diagonalised
//! so that the reduced mass is I and the reduced mean stiffness diagonal. The attachment
//! shapes carry the mesh's residual flexibility, which is what truncation would otherwise
//! lose when k12(θ) moves away from k̄; tests compare against the full model. With no
//! cutoff every non-rigid mode is kept: the reduction is then exact (the full model).
//!
//! The rigid rolling mode is removed: no force does work on it (balanced torques, Vᵀn = 0,
//! G acts on tilts only, Rayleigh damping is orthogonal to it), so it stays at rest.

use super::linalg::{EigenError, col, dot, generalized_symmetric, mat_vec, solve_complement};
use super::model::RotorModel;
use super::modes::natural_frequencies;
use super::spec::Damping;
use faer::Mat;

/// The reduced linear system q̈ + (C + Ω·G)·q̇ + (Λ + Δk(t)·v·vᵀ)·q = f_r·(1 + δ(t)) + v·φ(t).
#[derive(Debug, Clone)]
pub struct ReducedModel {
    /// Number of generalized coordinates.
    pub n: usize,
    /// Basis Φ (ndof × n): u = Φ·q.
    pub basis: Mat<f64>,
    /// Diagonal of the reduced mean stiffness (ω² of the kept modes, rad²/s²).
    pub lambda: Vec<f64>,
    /// v = Φᵀ·V.
    pub mesh: Vec<f64>,
    /// f_r = Φᵀ·F (load torques).
    pub load: Vec<f64>,
    /// Φᵀ·G·Φ per rad/s of shaft 1.
    pub gyroscopic: Mat<f64>,
    /// Φᵀ·(α·M + β·K0)·Φ + c_m·v·vᵀ.
    pub damping: Mat<f64>,
    /// Rows of Φ at the channel DOFs (channels × n).
    pub channel_rows: Mat<f64>,
    /// Mean mesh stiffness k̄ built into Λ (N/m).
    pub k_mean: f64,
    /// Mesh damping coefficient c_m (N·s/m).
    pub c_mesh: f64,
    /// Frequency of the highest kept mode (Hz).
    pub highest_hz: f64,
}

impl ReducedModel {
    /// Builds the reduced model; `cutoff_hz = None` keeps every mode.
    pub fn new(
        model: &RotorModel,
        k_mean: f64,
        cutoff_hz: Option<f64>,
        damp: Damping,
    ) -> Result<Self, EigenError> {
        let nd = model.ndof;
        let kbar = model.stiffness_with_mesh(k_mean);
        let (lam, phi) = generalized_symmetric(&kbar, &model.mass)?;
        // Drop the rigid mode: the mode closest to M-parallel with `rigid`.
        let mn = mat_vec(&model.mass, &model.rigid);
        let rnorm = dot(&model.rigid, &mn).sqrt();
        let rigid_idx = (0..nd)
            .max_by(|&a, &b| {
                let pa = dot(&col(&phi, a), &mn).abs();
                let pb = dot(&col(&phi, b), &mn).abs();
                pa.total_cmp(&pb)
            })
            .ok_or_else(|| EigenError("the model has no modes".into()))?;
        let wcut = cutoff_hz.map(|f| (2.0 * std::f64::consts::PI * f).powi(2));
        // Each candidate vector travels with K̄ times itself, known exactly from identities
        // (K̄φ = λMφ, K̄·K̄⁺V = V, K̄·K̄⁺F = F, K̄n = 0): forming Φᵀ·K̄·Φ by products in
        // physical DOFs cancels catastrophically (stiffness entries ~1e11 against modal
        // energies ~1e7) and was measured to spoil K-orthogonality by 1e-2.
        let mut vecs: Vec<(Vec<f64>, Vec<f64>)> = (0..nd)
            .filter(|&j| j != rigid_idx && wcut.is_none_or(|w| lam[j] <= w))
            .map(|j| {
                let v = col(&phi, j);
                let kv = mat_vec(&model.mass, &v)
                    .into_iter()
                    .map(|x| lam[j] * x)
                    .collect();
                (v, kv)
            })
            .collect();
        if cutoff_hz.is_some() {
            for rhs in [&model.mesh, &model.load] {
                vecs.push((
                    solve_complement(&kbar, &model.mass, &model.rigid, rhs),
                    rhs.clone(),
                ));
            }
        }
        // M-orthonormalise (modified Gram–Schmidt, twice), rigid mode projected out.
        let mut basis: Vec<Vec<f64>> = Vec::new();
        let mut kbasis: Vec<Vec<f64>> = Vec::new();
        let mut mbasis: Vec<Vec<f64>> = Vec::new();
        for (mut v, mut kv) in vecs {
            let before = dot(&v, &mat_vec(&model.mass, &v)).sqrt();
            for _ in 0..2 {
                let c = dot(&v, &mn) / (rnorm * rnorm);
                v.iter_mut()
                    .zip(&model.rigid)
                    .for_each(|(a, r)| *a -= c * r);
                for ((b, mb), kb) in basis.iter().zip(&mbasis).zip(&kbasis) {
                    let c = dot(&v, mb);
                    v.iter_mut().zip(b).for_each(|(a, x)| *a -= c * x);
                    kv.iter_mut().zip(kb).for_each(|(a, x)| *a -= c * x);
                }
            }
            let mv = mat_vec(&model.mass, &v);
            let nrm = dot(&v, &mv).sqrt();
            if nrm > 1e-6 * before {
                v.iter_mut().for_each(|a| *a /= nrm);
                kv.iter_mut().for_each(|a| *a /= nrm);
                basis.push(v);
                kbasis.push(kv);
                mbasis.push(mv.into_iter().map(|a| a / nrm).collect());
            }
        }
        let nb = basis.len();
        let b = Mat::from_fn(nd, nb, |i, j| basis[j][i]);
        // Re-diagonalise in the subspace.
        let kr = Mat::from_fn(nb, nb, |i, j| {
            0.5 * (dot(&basis[i], &kbasis[j]) + dot(&basis[j], &kbasis[i]))
        });
        let mr = Mat::from_fn(nb, nb, |i, j| {
            0.5 * (dot(&basis[i], &mbasis[j]) + dot(&basis[j], &mbasis[i]))
        });
        let (lam_r, q) = generalized_symmetric(&kr, &mr)?;
        let phi_r = &b * &q;
        let pt = phi_r.transpose();
        let mesh = mat_vec(&pt.to_owned(), &model.mesh);
        let load = mat_vec(&pt.to_owned(), &model.load);
        let gyro = pt * &model.gyroscopic * &phi_r;
        let c_mesh = 2.0 * damp.mesh_ratio * (k_mean * model.mesh_mass).sqrt();
        // Rayleigh α·M + β·K0 with Φᵀ·K0·Φ = Λ − k̄·v·vᵀ (exact, see above).
        let damping = Mat::from_fn(nb, nb, |i, j| {
            let diag = f64::from(i == j) * (damp.alpha + damp.beta * lam_r[i]);
            diag - damp.beta * k_mean * mesh[i] * mesh[j] + c_mesh * mesh[i] * mesh[j]
        });
        let channel_rows = Mat::from_fn(model.channels.len(), nb, |c, j| {
            phi_r[(model.channels[c].dof, j)]
        });
        let highest_hz = lam_r
            .last()
            .map_or(0.0, |l| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI));
        Ok(Self {
            n: nb,
            basis: phi_r,
            lambda: lam_r,
            mesh,
            load,
            gyroscopic: gyro,
            damping,
            channel_rows,
            k_mean,
            c_mesh,
            highest_hz,
        })
    }

    /// A reduced model from its parts (for custom or test systems): mass I, diagonal
    /// mean stiffness `lambda`, mesh vector, load vector, gyroscopic and damping matrices,
    /// channel rows (channels × n).
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        lambda: Vec<f64>,
        mesh: Vec<f64>,
        load: Vec<f64>,
        gyroscopic: Mat<f64>,
        damping: Mat<f64>,
        channel_rows: Mat<f64>,
        k_mean: f64,
        c_mesh: f64,
    ) -> Self {
        let n = lambda.len();
        let highest_hz =
            lambda.iter().copied().fold(0.0, f64::max).sqrt() / (2.0 * std::f64::consts::PI);
        Self {
            n,
            basis: Mat::from_fn(n, n, |i, j| f64::from(i == j)),
            lambda,
            mesh,
            load,
            gyroscopic,
            damping,
            channel_rows,
            k_mean,
            c_mesh,
            highest_hz,
        }
    }

    /// Reduced stiffness with mesh stiffness `k`: Λ + (k − k̄)·v·vᵀ.
    pub fn stiffness(&self, k: f64) -> Mat<f64> {
        let dk = k - self.k_mean;
        Mat::from_fn(self.n, self.n, |i, j| {
            f64::from(i == j) * self.lambda[i] + dk * self.mesh[i] * self.mesh[j]
        })
    }

    /// Natural frequencies (Hz) of the reduced system at spin `omega` and mesh stiffness `k`.
    pub fn natural_frequencies(&self, k: f64, omega: f64) -> Result<Vec<f64>, EigenError> {
        let eye = Mat::from_fn(self.n, self.n, |i, j| f64::from(i == j));
        natural_frequencies(&eye, &self.stiffness(k), &self.gyroscopic, omega)
    }
}

/// Natural frequencies (Hz, ascending, rigid rolling mode excluded) of the assembled
/// rotor with mesh stiffness `k_mesh` at spin `omega` (rad/s of shaft 1), gyroscopic terms
/// included, undamped.
///
/// The state matrix is formed in the M-orthonormal modal coordinates of the
/// non-rotating system rather than in physical DOFs: physical M⁻¹K mixes translations and
/// rotations whose scales differ by many orders of magnitude, and the general eigen-solver
/// then loses about 0.2 % on the low modes (measured), while the modal form is well scaled.
pub fn coupled_frequencies(
    model: &RotorModel,
    k_mesh: f64,
    omega: f64,
) -> Result<Vec<f64>, EigenError> {
    let none = Damping {
        mesh_ratio: 0.0,
        alpha: 0.0,
        beta: 0.0,
    };
    let red = ReducedModel::new(model, k_mesh, None, none)?;
    red.natural_frequencies(k_mesh, omega)
}

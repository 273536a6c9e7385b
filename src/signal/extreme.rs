//! Extreme values: a Gumbel distribution fitted to block maxima, for the false-alarm
//! rate a setpoint implies. A detector's healthy statistic exceeds a high setpoint so
//! rarely that no run can count it; the maxima of blocks of revolutions follow a Gumbel
//! law when the statistic's tail is exponential-like, and its fit extrapolates the
//! exceedance rate from the blocks that were seen.
//!
//! The fit uses L-moments (Hosking 1990): β = λ₂ / ln 2, μ = λ₁ − γ·β, with λ₁ the mean
//! and λ₂ = 2·b₁ − b₀ from the sorted sample. They are unbiased and steadier than
//! ordinary moments on a few hundred maxima.

/// Euler–Mascheroni constant γ.
const EULER_GAMMA: f64 = 0.577_215_664_901_532_9;

/// A Gumbel (type I extreme value) distribution: P(X ≤ x) = exp(−exp(−(x − μ)/β)).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Gumbel {
    /// Location μ.
    pub mu: f64,
    /// Scale β (> 0).
    pub beta: f64,
}

impl Gumbel {
    /// Fits block maxima by L-moments. None with fewer than 10 finite values or no
    /// spread (a degenerate sample has no tail to extrapolate).
    pub fn fit(maxima: &[f64]) -> Option<Self> {
        let mut x: Vec<f64> = maxima.iter().copied().filter(|v| v.is_finite()).collect();
        if x.len() < 10 {
            return None;
        }
        x.sort_by(f64::total_cmp);
        let n = x.len() as f64;
        let b0 = x.iter().sum::<f64>() / n;
        let b1 = x
            .iter()
            .enumerate()
            .map(|(i, v)| i as f64 / (n - 1.0) * v)
            .sum::<f64>()
            / n;
        let l2 = 2.0 * b1 - b0;
        if l2.is_nan() || l2 <= 0.0 {
            return None;
        }
        let beta = l2 / std::f64::consts::LN_2;
        Some(Self {
            mu: b0 - EULER_GAMMA * beta,
            beta,
        })
    }

    /// P(block maximum > x).
    pub fn exceedance(&self, x: f64) -> f64 {
        // 1 − exp(−e) computed as −expm1(−e) so that tiny probabilities keep their digits.
        -(-(-(x - self.mu) / self.beta).exp()).exp_m1()
    }

    /// The level a block maximum exceeds with probability `p` (0 < p < 1).
    pub fn level(&self, p: f64) -> f64 {
        // exp(−exp(−(x−μ)/β)) = 1 − p  ⇒  x = μ − β·ln(−ln(1 − p)).
        self.mu - self.beta * (-(-p).ln_1p()).ln()
    }
}

/// Maxima of consecutive blocks of `block` values (a last partial block is dropped).
pub fn block_maxima(values: &[f64], block: usize) -> Vec<f64> {
    values
        .chunks_exact(block.max(1))
        .map(|c| c.iter().copied().fold(f64::NEG_INFINITY, f64::max))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Gumbel samples drawn by the inverse CDF (seeded) are fitted back within a few
    /// standard errors: with n = 2000 the L-moment estimates' standard errors are about
    /// 0.025·β for μ and 0.02·β for β.
    #[test]
    fn fit_recovers_the_parameters_of_gumbel_samples() {
        let truth = Gumbel { mu: 3.0, beta: 0.7 };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let x: Vec<f64> = (0..2000)
            .map(|_| {
                let u: f64 = rng.random_range(1e-12..1.0);
                truth.mu - truth.beta * (-u.ln()).ln()
            })
            .collect();
        let g = Gumbel::fit(&x).unwrap();
        assert!((g.mu - truth.mu).abs() < 0.1 * truth.beta, "{g:?}");
        assert!((g.beta - truth.beta).abs() < 0.08 * truth.beta, "{g:?}");
    }

    /// Exceedance and level are inverse to each other, and the exceedance is the closed
    /// form 1 − exp(−exp(−z)) at the standard Gumbel's points.
    #[test]
    fn exceedance_and_level_are_inverse() {
        let g = Gumbel { mu: 0.0, beta: 1.0 };
        assert!((g.exceedance(0.0) - (1.0 - (-1.0f64).exp())).abs() < 1e-15);
        let z: f64 = 20.0;
        let closed = (-z).exp(); // 1 − exp(−e^−z) ≈ e^−z for large z
        assert!((g.exceedance(z) / closed - 1.0).abs() < 1e-8);
        let h = Gumbel { mu: 2.0, beta: 0.5 };
        for p in [0.5, 1e-3, 1e-9] {
            assert!((h.exceedance(h.level(p)) / p - 1.0).abs() < 1e-9, "p {p}");
        }
    }

    /// Too few values, or none spread, give no fit; block maxima drop a partial block.
    #[test]
    fn degenerate_samples_and_blocks() {
        assert!(Gumbel::fit(&[1.0; 5]).is_none());
        assert!(Gumbel::fit(&[1.0; 50]).is_none());
        assert_eq!(block_maxima(&[1.0, 3.0, 2.0, 5.0, 4.0], 2), vec![3.0, 5.0]);
    }
}

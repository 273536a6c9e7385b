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

/// The sample L-moments λ₁, λ₂ and the L-skewness τ₃ of the finite values (None with
/// fewer than 10 or no spread).
fn l_moments(values: &[f64]) -> Option<(f64, f64, f64)> {
    let mut x: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if x.len() < 10 {
        return None;
    }
    x.sort_by(f64::total_cmp);
    let n = x.len() as f64;
    let (mut b0, mut b1, mut b2) = (0.0, 0.0, 0.0);
    for (i, v) in x.iter().enumerate() {
        let i = i as f64;
        b0 += v;
        b1 += i / (n - 1.0) * v;
        b2 += i * (i - 1.0) / ((n - 1.0) * (n - 2.0)) * v;
    }
    let (b0, b1, b2) = (b0 / n, b1 / n, b2 / n);
    let l2 = 2.0 * b1 - b0;
    let l3 = 6.0 * b2 - 6.0 * b1 + b0;
    (l2 > 0.0).then_some((b0, l2, l3 / l2))
}

/// Γ(x) for x > 0 (Lanczos, g = 7, nine terms: relative error below 1e-13).
fn gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin(πx).
        return std::f64::consts::PI / ((std::f64::consts::PI * x).sin() * gamma(1.0 - x));
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let a = C[1..]
        .iter()
        .enumerate()
        .fold(C[0], |a, (i, c)| a + c / (x + i as f64 + 1.0));
    (2.0 * std::f64::consts::PI).sqrt() * t.powf(x + 0.5) * (-t).exp() * a
}

/// The generalised extreme-value law in Hosking's form: P(X ≤ x) = exp(−(1 − k(x −
/// ξ)/α)^(1/k)). k > 0 bounds the tail above (at ξ + α/k: maxima of a Gaussian-like
/// statistic over finite blocks lean that way), k → 0 is the Gumbel law, k < 0 a heavy
/// tail. Fitted by L-moments (Hosking, Wallis and Wood 1985), so it says from the
/// maxima themselves whether the Gumbel fit's exponential tail over- or under-states
/// the far exceedances.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Gev {
    pub xi: f64,
    pub alpha: f64,
    pub k: f64,
}

impl Gev {
    /// Fits block maxima (None with fewer than 10 finite values or no spread).
    pub fn fit(maxima: &[f64]) -> Option<Self> {
        let (l1, l2, t3) = l_moments(maxima)?;
        let c = 2.0 / (3.0 + t3) - std::f64::consts::LN_2 / 3f64.ln();
        let k = 7.8590 * c + 2.9554 * c * c;
        if k.abs() < 1e-6 {
            let alpha = l2 / std::f64::consts::LN_2;
            return Some(Self {
                xi: l1 - EULER_GAMMA * alpha,
                alpha,
                k: 0.0,
            });
        }
        let g = gamma(1.0 + k);
        let alpha = l2 * k / ((1.0 - 2f64.powf(-k)) * g);
        Some(Self {
            xi: l1 - alpha * (1.0 - g) / k,
            alpha,
            k,
        })
    }

    /// −ln P(X ≤ x): the expected number of exceedances-like "reduced" variate.
    fn y(&self, x: f64) -> f64 {
        if self.k == 0.0 {
            return (-(x - self.xi) / self.alpha).exp();
        }
        let u = 1.0 - self.k * (x - self.xi) / self.alpha;
        if u <= 0.0 {
            // Past the bound (k > 0: never exceeded) or below it (k < 0: always).
            return if self.k > 0.0 { 0.0 } else { f64::INFINITY };
        }
        u.powf(1.0 / self.k)
    }

    /// P(block maximum > x).
    pub fn exceedance(&self, x: f64) -> f64 {
        -(-self.y(x)).exp_m1()
    }

    /// The level a block maximum exceeds with probability `p` (0 < p < 1); for k > 0
    /// it never passes the upper bound ξ + α/k.
    pub fn level(&self, p: f64) -> f64 {
        let y = -(-p).ln_1p();
        if self.k == 0.0 {
            return self.xi - self.alpha * y.ln();
        }
        self.xi + self.alpha / self.k * (1.0 - y.powf(self.k))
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

    /// Γ against closed forms: Γ(5) = 24, Γ(1/2) = √π, Γ(1.5) = √π/2, Γ(0.3) by
    /// reflection from Γ(0.7) (tabulated 1.298055332647558).
    #[test]
    fn gamma_matches_closed_forms() {
        let sp = std::f64::consts::PI.sqrt();
        for (x, want) in [
            (5.0, 24.0),
            (0.5, sp),
            (1.5, sp / 2.0),
            (0.7, 1.298_055_332_647_558),
        ] {
            assert!(
                (gamma(x) / want - 1.0).abs() < 1e-12,
                "Γ({x}) = {}",
                gamma(x)
            );
        }
        let r = gamma(0.3) * gamma(0.7) * (std::f64::consts::PI * 0.3).sin();
        assert!((r / std::f64::consts::PI - 1.0).abs() < 1e-12);
    }

    /// GEV samples by the inverse CDF (seeded, k = 0.15 and −0.1, n = 4000) are fitted
    /// back: k within 0.05 (its L-moment standard error is about 0.015 here), and the
    /// level and the exceedance are inverse to each other.
    #[test]
    fn gev_samples_are_fitted_back() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        for k in [0.15, -0.1] {
            let truth = Gev {
                xi: 3.0,
                alpha: 0.8,
                k,
            };
            let x: Vec<f64> = (0..4000)
                .map(|_| truth.level(rng.random_range(1e-9..1.0 - 1e-9)))
                .collect();
            let g = Gev::fit(&x).unwrap();
            assert!((g.k - k).abs() < 0.05, "k {k}: fitted {g:?}");
            assert!(
                (g.xi - 3.0).abs() < 0.1 && (g.alpha / 0.8 - 1.0).abs() < 0.1,
                "{g:?}"
            );
            for p in [0.3, 1e-3, 1e-7] {
                let back = g.exceedance(g.level(p));
                assert!((back / p - 1.0).abs() < 1e-6, "p {p}: {back}");
            }
        }
    }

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

//! The mean run length of a CUSUM of i.i.d. Gaussian increments, exactly enough for the
//! false-alarm rates the sequential decision is solved for: Siegmund's corrected
//! diffusion ([`siegmund_arl`]) times a tabulated correction.
//!
//! Why a correction: Siegmund's approximation is exact in the limit of a small drift
//! per step against the increments' σ. The bank's largest design shift (5.6 σ, drift
//! −2.8 σ per revolution) is far from that limit: there a crossing is one or two large
//! revolutions, not a slow accumulation, and Siegmund's run length is 2.6-3.2 times the
//! true one at the probes' and the production thresholds (1.15 times at 2.8 σ; within
//! 2 % at 0.7 and 1.4 σ). Measured on a healthy half hour at 20 dB: at the 10³ probe the
//! 5.6 σ CUSUM crossed 25 times where its share predicted 5.5.
//!
//! The true run length comes from the Markov-chain approximation of Brook and Evans
//! (1972): the CUSUM's range [0, h) cut into N states, the transition probabilities
//! from the increment's distribution, the run length from state 0 the solution of
//! (I − P) x = 1. The solve uses the Grassmann-Taksar-Heyman elimination (every
//! diagonal formed as a sum of positive terms, never by subtraction), so that run
//! lengths of 10¹⁵ and beyond keep their relative accuracy. Computing chains for every
//! quadrature node of [`super::sequential::NullModel::rate`] would take seconds per
//! design, so the correction ln(chain / Siegmund) is tabulated over the drift and the
//! threshold in σ units (`arl_table.rs`, written by the ignored test
//! `write_the_correction_table`) and interpolated bilinearly; the table is checked
//! against fresh chains in the unit tests.

#[path = "arl_table.rs"]
mod table;
use table::{B_STEP, CORRECTION, M_MIN, M_STEP};

/// States per σ of threshold in the tabulated chains (plus [`MIN_STATES`]): at 30 per σ
/// the run length has converged to better than 0.1 % (the tests compare 30 and 60).
pub const STATES_PER_SIGMA: f64 = 30.0;
/// Fewest states of a chain.
pub const MIN_STATES: usize = 60;

/// Complementary error function (Numerical Recipes' Chebyshev fit, relative error below
/// 1.2e-7 everywhere).
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let p = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * p.exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// Standard normal distribution function.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// Siegmund's approximation of the mean run length of `S_n = max(0, S_{n−1} + X_n)` to
/// `S ≥ h`, for i.i.d. Gaussian increments of mean `mu` and σ `sd`: with m = μ/σ and
/// b = h/σ + 1.166, ARL = (e^{−2mb} + 2mb − 1) / (2m²) (b² at m = 0). Accurate to a few
/// per cent for h of a few σ and more (the unit tests check it against simulation).
pub fn siegmund_arl(mu: f64, sd: f64, h: f64) -> f64 {
    let m = mu / sd;
    let b = h / sd + 1.166;
    if m.abs() < 1e-8 {
        return b * b;
    }
    let x = -2.0 * m * b;
    if x > 700.0 {
        return f64::INFINITY;
    }
    (x.exp_m1() - x) / (2.0 * m * m)
}

/// Standard normal upper tail, accurate in relative terms far out (erfc's fit).
fn upper(x: f64) -> f64 {
    normal_cdf(-x)
}

/// The probability of a standard normal between `a` and `b` (a < b), without
/// cancellation in either tail.
fn between(a: f64, b: f64) -> f64 {
    if a > 0.0 {
        upper(a) - upper(b)
    } else if b < 0.0 {
        upper(-b) - upper(-a)
    } else {
        1.0 - upper(-a) - upper(b)
    }
}

/// The mean run length to `S ≥ b` of `S_n = max(0, S_{n−1} + X_n)`, `X ~ N(m, 1)`,
/// started at 0, by a Markov chain of `states` states (Brook & Evans; state 0 holds the
/// CUSUM's atom at 0 and the half-width above it, state i the width around i·w with
/// w = b / (states − ½)). Infinite when the chain cannot leave (every exit probability
/// below the smallest double).
pub fn chain_arl(m: f64, b: f64, states: usize) -> f64 {
    let n = states.max(2);
    if b <= 0.0 {
        return 1.0;
    }
    let w = b / (n as f64 - 0.5);
    // a[i][j] = P(i → j) off the diagonal as a positive magnitude, leak[i] = P(exit).
    let mut a = vec![0.0_f64; n * n];
    let mut leak = vec![0.0_f64; n];
    for i in 0..n {
        let c = i as f64 * w + m;
        a[i * n] = normal_cdf(0.5 * w - c);
        for j in 1..n {
            a[i * n + j] = between((j as f64 - 0.5) * w - c, (j as f64 + 0.5) * w - c);
        }
        leak[i] = upper(b - c);
    }
    // Diagonal of I − P as its row's leak plus the other outflows (GTH): the
    // self-transition's 1 − P_ii is never formed by subtraction.
    let mut rhs = vec![1.0_f64; n];
    for k in 0..n {
        let diag = leak[k] + (k + 1..n).map(|j| a[k * n + j]).sum::<f64>();
        if diag.is_nan() || diag <= 0.0 {
            return f64::INFINITY;
        }
        a[k * n + k] = diag;
        for i in k + 1..n {
            let f = a[i * n + k] / diag;
            if f == 0.0 {
                continue;
            }
            // Row i ← row i + f · row k (the off-diagonals are magnitudes of negative
            // entries, so every update adds).
            for j in k + 1..n {
                if j != i {
                    a[i * n + j] += f * a[k * n + j];
                }
            }
            leak[i] += f * leak[k];
            rhs[i] += f * rhs[k];
        }
    }
    let mut x = vec![0.0_f64; n];
    for k in (0..n).rev() {
        let s = rhs[k] + (k + 1..n).map(|j| a[k * n + j] * x[j]).sum::<f64>();
        x[k] = s / a[k * n + k];
    }
    x[0]
}

/// States of the chain for a threshold of `b` σ.
pub fn states_for(b: f64) -> usize {
    MIN_STATES + (STATES_PER_SIGMA * b.max(0.0)).ceil() as usize
}

/// ln(chain / Siegmund) at drift `m` and threshold `b` (σ units), bilinear in the
/// table; clamped to the table's edges (beyond its largest threshold the correction has
/// converged to its drift's constant; beyond its drifts no design shift goes).
pub fn correction(m: f64, b: f64) -> f64 {
    let rows = CORRECTION.len();
    let cols = CORRECTION[0].len();
    let fm = ((m - M_MIN) / M_STEP).clamp(0.0, (rows - 1) as f64);
    let fb = (b / B_STEP).clamp(0.0, (cols - 1) as f64);
    let (i, j) = (
        (fm.floor() as usize).min(rows - 2),
        (fb.floor() as usize).min(cols - 2),
    );
    let (u, v) = (fm - i as f64, fb - j as f64);
    let at = |r: usize, c: usize| CORRECTION[r][c];
    (1.0 - u) * ((1.0 - v) * at(i, j) + v * at(i, j + 1))
        + u * ((1.0 - v) * at(i + 1, j) + v * at(i + 1, j + 1))
}

/// The mean run length to `h` of a CUSUM of i.i.d. N(`mu`, `sd`²) increments started at
/// 0: Siegmund's approximation with the tabulated correction.
pub fn arl(mu: f64, sd: f64, h: f64) -> f64 {
    let s = siegmund_arl(mu, sd, h);
    if !s.is_finite() {
        return s;
    }
    s * correction(mu / sd, h / sd).exp()
}

/// The table's drifts and thresholds (σ units).
pub fn grid() -> (Vec<f64>, Vec<f64>) {
    let rows = CORRECTION.len();
    let cols = CORRECTION[0].len();
    (
        (0..rows).map(|i| M_MIN + i as f64 * M_STEP).collect(),
        (0..cols).map(|j| j as f64 * B_STEP).collect(),
    )
}

#[cfg(test)]
#[path = "arl_tests.rs"]
mod tests;

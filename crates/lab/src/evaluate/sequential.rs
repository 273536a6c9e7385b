//! The sequential decision in an evaluation: the rate its thresholds imply, the null
//! model's prediction at lower thresholds checked against the alarms counted there
//! (probe banks in the healthy run), and per crack case Lorden's bound beside the
//! measured delay.
//!
//! The check: at thresholds solved for run lengths of 10³, 10⁴ and 10⁵ revolutions
//! (frequent enough to count in hours), the healthy run's crossings are compared with
//! the null model's prediction, a 90 % interval that combines the model's own
//! uncertainty (the baseline's finite learning: `detect::sequential::implied_rate`) with
//! the Poisson scatter of a count. The production threshold's rate then rests on the
//! same model at a higher threshold: a checked extrapolation.

use gearwatch_detect::baseline::Baseline;
use gearwatch_detect::offline::ProbeCount;
use gearwatch_detect::sequential::{Design, implied_rate};
use serde::{Deserialize, Serialize};

/// The run lengths of the probes (revolutions).
pub const PROBE_ARLS: [f64; 3] = [1e3, 1e4, 1e5];

/// One probe's prediction and count.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct ProbeCheck {
    /// Run length to a false alarm the probe's thresholds were solved for.
    pub arl_revolutions: f64,
    pub revolutions: u64,
    /// Crossings the null model expects over those revolutions, and its 90 % interval
    /// (model uncertainty and Poisson scatter).
    pub predicted_alarms: f64,
    pub predicted_low: u64,
    pub predicted_high: u64,
    /// The model's own 90 % interval of the expected count, before the Poisson scatter.
    pub expected_low: f64,
    pub expected_high: f64,
    pub measured_alarms: u64,
    /// measured within [low, high].
    pub within: bool,
}

impl ProbeCheck {
    /// One line for people: the threshold's run length, the count, the prediction.
    pub fn summary(&self) -> String {
        format!(
            "null check at a run length of {:.0e} revolutions: {} crossings in {} healthy revolutions, predicted {:.1} (90 %: {} to {}){}",
            self.arl_revolutions,
            self.measured_alarms,
            self.revolutions,
            self.predicted_alarms,
            self.predicted_low,
            self.predicted_high,
            if self.within { "" } else { ", outside" }
        )
    }
}

/// The probes' checks for the baseline `b` the healthy run judged with.
pub fn check_probes(b: &Baseline, counts: &[ProbeCount]) -> Vec<ProbeCheck> {
    let Some(null) = b.null else {
        return Vec::new();
    };
    counts
        .iter()
        .map(|c| {
            let design = Design::for_arl(&null, c.arl);
            let (i, _) = implied_rate(&null, &design);
            let n = c.revolutions as f64;
            let (low, high) = (
                poisson_quantile(n * i.low, 0.05),
                poisson_quantile(n * i.high, 0.95),
            );
            ProbeCheck {
                arl_revolutions: c.arl,
                revolutions: c.revolutions,
                predicted_alarms: n * i.estimate,
                predicted_low: low,
                predicted_high: high,
                expected_low: n * i.low,
                expected_high: n * i.high,
                measured_alarms: c.alarms,
                within: low <= c.alarms && c.alarms <= high,
            }
        })
        .collect()
}

/// The probes of several healthy runs (a matrix's cells) pooled per run length: counts
/// and expectations add; the interval is the Poisson one around the pooled model ends.
pub fn pool_probes(per_run: &[&[ProbeCheck]]) -> Vec<ProbeCheck> {
    let mut out: Vec<ProbeCheck> = Vec::new();
    for checks in per_run {
        for c in *checks {
            match out
                .iter_mut()
                .find(|p| p.arl_revolutions == c.arl_revolutions)
            {
                Some(p) => {
                    p.revolutions += c.revolutions;
                    p.predicted_alarms += c.predicted_alarms;
                    p.expected_low += c.expected_low;
                    p.expected_high += c.expected_high;
                    p.measured_alarms += c.measured_alarms;
                }
                None => out.push(*c),
            }
        }
    }
    for p in &mut out {
        p.predicted_low = poisson_quantile(p.expected_low, 0.05);
        p.predicted_high = poisson_quantile(p.expected_high, 0.95);
        p.within = p.predicted_low <= p.measured_alarms && p.measured_alarms <= p.predicted_high;
    }
    out
}

/// Measured delay over Lorden's bound across cases: how many had both, the median and
/// the largest ratio, and how many were within 1.5.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct BoundSummary {
    pub cases: usize,
    pub median_delay_over_bound: Option<f64>,
    pub max_delay_over_bound: Option<f64>,
    pub within_1_5: usize,
}

/// The bound summary of `ratios` (delay / bound per detected case).
pub fn bound_summary(mut ratios: Vec<f64>) -> BoundSummary {
    ratios.retain(|r| r.is_finite());
    ratios.sort_by(f64::total_cmp);
    BoundSummary {
        cases: ratios.len(),
        median_delay_over_bound: ratios.get(ratios.len() / 2).copied(),
        max_delay_over_bound: ratios.last().copied(),
        within_1_5: ratios.iter().filter(|r| **r <= 1.5).count(),
    }
}

/// The smallest k with P(N ≤ k) ≥ p for N ~ Poisson(λ): by summation up to λ = 200,
/// by the normal approximation with continuity correction beyond.
pub fn poisson_quantile(lambda: f64, p: f64) -> u64 {
    if lambda.is_nan() || lambda <= 0.0 {
        return 0;
    }
    if lambda > 200.0 {
        let z = inverse_normal(p);
        return (lambda + z * lambda.sqrt() - 0.5).ceil().max(0.0) as u64;
    }
    let mut term = (-lambda).exp();
    let mut cdf = term;
    let mut k = 0u64;
    while cdf < p && k < 10_000 {
        k += 1;
        term *= lambda / k as f64;
        cdf += term;
    }
    k
}

/// The standard normal quantile (Acklam's rational approximation, relative error below
/// 1.2e-9; enough for interval ends).
fn inverse_normal(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.024_25 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.024_25 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Poisson quantiles against tabulated values (λ = 3: P(N ≤ 0) = 0.050, P(N ≤ 6) =
    /// 0.966) and the normal end against summation where both apply.
    #[test]
    fn poisson_quantiles() {
        assert_eq!(poisson_quantile(3.0, 0.04), 0);
        assert_eq!(poisson_quantile(3.0, 0.06), 1);
        assert_eq!(poisson_quantile(3.0, 0.95), 6);
        assert_eq!(poisson_quantile(0.0, 0.95), 0);
        // λ = 400: 5 % and 95 % at 400 ∓ 1.645·20.
        assert_eq!(poisson_quantile(400.0, 0.05), 367);
        assert_eq!(poisson_quantile(400.0, 0.95), 433);
        assert!((inverse_normal(0.975) - 1.959_964).abs() < 1e-6);
        assert!((inverse_normal(0.001) + 3.090_232).abs() < 1e-6);
    }
}

//! The evaluation's check of a crack already present while the baselines are learnt
//! (`detect::cross_load`): per condition, baselines learnt at the cell's load and at a
//! second load (`cross_load_factor` times it), healthy and with each depth present from
//! the first revolution, then compared as the daemon compares them. Reports the z, the
//! state the evidence calls for, and the depth range against the truth; the grid's
//! healthy z give the comparison's null for a fitted tail ([`null_tail`]).

use super::settings::Settings;
use gearwatch_detect::State;
use gearwatch_detect::baseline::Baseline;
use gearwatch_detect::cross_load::{self, ALERT_Z, SUSPECT_Z};
use gearwatch_detect::offline::{self, Setup};
use gearwatch_detect::reference::reference_for;
use gearwatch_model::rotor::SimError;
use gearwatch_model::signal::extreme::Gumbel;
use serde::Serialize;

/// Seed offset of the cross-load learning runs (beside the evaluation's own seeds).
const SEED_OFFSET: u64 = 3000;

/// One comparison: healthy (`depth_mm` None) or with a crack present while both
/// baselines were learnt.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub depth_mm: Option<f64>,
    pub z: f64,
    /// The correlation's peak, median and spread over lags (m/s²; z is their ratio).
    pub peak: f64,
    pub median: f64,
    pub spread: f64,
    /// The state the evidence calls for where the judge finds nothing ("OK" when it
    /// calls for none).
    pub state: State,
    pub estimated_depth_mm: Option<f64>,
    pub depth_range_mm: Option<[f64; 2]>,
    /// Whether the range holds the true depth (None: healthy or no range).
    pub range_holds_truth: Option<bool>,
}

/// The check for one condition.
#[derive(Debug, Clone, Serialize)]
pub struct CrossLoadEval {
    /// The two loads as the frames read them (N·m).
    pub loads_nm: [f64; 2],
    /// The z from which the evidence makes the state NOT_OK, and ALERT.
    pub setpoints_z: [f64; 2],
    pub healthy: Comparison,
    pub cases: Vec<Comparison>,
}

/// Learns a baseline at `load_nm` with a crack of `depth_mm` (if any) present from the
/// start.
fn learn(
    setup: &Setup,
    load_nm: f64,
    s: &Settings,
    depth_mm: Option<f64>,
    seed: u64,
) -> Result<Baseline, SimError> {
    let mut setup = setup.clone();
    setup.gearbox.load_nm = load_nm;
    offline::learn_baseline_with(&setup, Some(s.snr_db), seed, depth_mm.map(|q| s.crack(q)))
}

/// Runs the check: `healthy` is the evaluation's baseline at the cell's load (learnt
/// with seed `s.seed`); `factor` sets the second load.
pub fn evaluate(
    setup: &Setup,
    s: &Settings,
    healthy: &Baseline,
    factor: f64,
    danger_depth_mm: f64,
    log: &mut dyn FnMut(String),
) -> Result<CrossLoadEval, SimError> {
    if !(factor.is_finite() && (factor - 1.0).abs() >= cross_load::MIN_LOAD_STEP) {
        return Err(SimError::Invalid(format!(
            "cross_load_factor {factor}: the second load must differ by at least {:.0} %",
            cross_load::MIN_LOAD_STEP * 100.0
        )));
    }
    let gb = &setup.gearbox;
    let (load, second) = (gb.load_nm, gb.load_nm * factor);
    let ch = gb
        .measurement_channel()
        .ok_or_else(|| SimError::Invalid("no measurement channel".into()))?;
    let r = reference_for(gb, &setup.detector, (gb.speed_rpm, load), ch)?;
    let compare = |a: &Baseline, b: &Baseline, depth_mm: Option<f64>| {
        let e = cross_load::compare(a, b, &r).ok_or_else(|| {
            SimError::Invalid(format!(
                "baselines at {:.1} and {:.1} N·m cannot be compared",
                a.load_nm, b.load_nm
            ))
        })?;
        Ok::<_, SimError>((
            e.loads_nm,
            Comparison {
                depth_mm,
                z: e.z,
                peak: e.peak,
                median: e.median,
                spread: e.spread,
                state: e.state(danger_depth_mm).unwrap_or(State::Ok),
                estimated_depth_mm: e.depth_mm,
                depth_range_mm: e.depth_range_mm,
                range_holds_truth: depth_mm
                    .zip(e.depth_range_mm)
                    .map(|(q, [lo, hi])| lo <= q && q <= hi),
            },
        ))
    };
    let seed = s.seed + SEED_OFFSET;
    let b = learn(setup, second, s, None, seed)?;
    let (loads_nm, healthy) = compare(healthy, &b, None)?;
    log(format!(
        "cross-load, healthy at {:.1} and {:.1} N·m: z {:.1}",
        loads_nm[0], loads_nm[1], healthy.z
    ));
    let mut cases = Vec::new();
    for (i, &q) in s.depths_mm.iter().enumerate() {
        let k = seed + 2 * (i as u64 + 1);
        let a = learn(setup, load, s, Some(q), k)?;
        let b = learn(setup, second, s, Some(q), k + 1)?;
        let (_, c) = compare(&a, &b, Some(q))?;
        log(format!(
            "cross-load, {q:.2} mm present while learning: z {:.1}, {}, depth {} (range {})",
            c.z,
            c.state.as_str(),
            c.estimated_depth_mm
                .map_or("-".into(), |v| format!("{v:.2} mm")),
            c.depth_range_mm
                .map_or("-".into(), |[lo, hi]| format!("{lo:.2}-{hi:.2} mm")),
        ));
        cases.push(c);
    }
    Ok(CrossLoadEval {
        loads_nm,
        setpoints_z: [SUSPECT_Z, ALERT_Z],
        healthy,
        cases,
    })
}

/// The comparison's null over many conditions: a Gumbel law fitted to the healthy z
/// (each the largest correlation over about a thousand lags, so a maximum itself), and
/// what it predicts at the two setpoints per comparison (a comparison is made each time
/// a baseline is learnt, so a few hundred per machine and year at most).
#[derive(Debug, Clone, Serialize)]
pub struct NullTail {
    pub comparisons: usize,
    pub largest_z: f64,
    pub location: f64,
    pub scale: f64,
    /// Probability per healthy comparison of reaching the NOT_OK and the ALERT setpoint.
    pub predicted_per_comparison: [f64; 2],
    /// z reached with probability 1e-4 and 1e-6 per comparison.
    pub z_for_1e4: f64,
    pub z_for_1e6: f64,
    /// Healthy comparisons at or above the NOT_OK setpoint, measured.
    pub measured_suspect: usize,
    /// The fit checked where the comparisons can check it: at each level, how many
    /// healthy z reached it against how many the fitted law predicts, and the exact
    /// (Clopper-Pearson) 95 % interval of the per-comparison probability the count
    /// allows, whatever the law.
    pub exceedances: Vec<Exceedance>,
}

/// Healthy comparisons at or above one level of z.
#[derive(Debug, Clone, Serialize)]
pub struct Exceedance {
    pub z: f64,
    pub measured: usize,
    pub predicted: f64,
    /// 95 % interval of the probability per comparison (two-sided, exact binomial).
    pub probability_95: [f64; 2],
}

/// Levels at which the healthy exceedances are counted: where a few hundred comparisons
/// still see some (4-6), and the two setpoints.
pub const EXCEEDANCE_LEVELS: [f64; 5] = [4.0, 5.0, 6.0, SUSPECT_Z, ALERT_Z];

/// Fits the null over the healthy z of many comparisons (None with fewer than 10).
pub fn null_tail(healthy_z: &[f64]) -> Option<NullTail> {
    let g = Gumbel::fit(healthy_z)?;
    Some(NullTail {
        comparisons: healthy_z.len(),
        largest_z: healthy_z.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        location: g.mu,
        scale: g.beta,
        predicted_per_comparison: [g.exceedance(SUSPECT_Z), g.exceedance(ALERT_Z)],
        z_for_1e4: g.level(1e-4),
        z_for_1e6: g.level(1e-6),
        measured_suspect: healthy_z.iter().filter(|z| **z >= SUSPECT_Z).count(),
        exceedances: EXCEEDANCE_LEVELS
            .iter()
            .map(|&z| {
                let k = healthy_z.iter().filter(|v| **v >= z).count();
                Exceedance {
                    z,
                    measured: k,
                    predicted: healthy_z.len() as f64 * g.exceedance(z),
                    probability_95: clopper_pearson(k, healthy_z.len(), 0.95),
                }
            })
            .collect(),
    })
}

/// The exact binomial interval of a probability from `k` events in `n` trials, at
/// confidence `level` (two-sided, Clopper-Pearson): the ends are the p at which seeing
/// k or fewer, and k or more, each have probability (1 − level)/2. Found by bisection
/// on the binomial tail, summed in logarithms (exact to 1e-12 for n up to millions).
pub fn clopper_pearson(k: usize, n: usize, level: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let a = (1.0 - level) / 2.0;
    // P(X <= k) for X ~ Binomial(n, p): falls from 1 to 0 as p rises.
    let cdf = |k: usize, p: f64| -> f64 {
        if p <= 0.0 {
            return 1.0;
        }
        if p >= 1.0 {
            return if k >= n { 1.0 } else { 0.0 };
        }
        let (lp, lq) = (p.ln(), (-p).ln_1p());
        let mut ln_c = 0.0; // ln C(n, 0)
        let mut sum = 0.0;
        for i in 0..=k.min(n) {
            if i > 0 {
                ln_c += ((n - i + 1) as f64).ln() - (i as f64).ln();
            }
            sum += (ln_c + i as f64 * lp + (n - i) as f64 * lq).exp();
        }
        sum.min(1.0)
    };
    // The p at which the binomial cdf of `k` (falling in p) equals `target`.
    let solve = |k: usize, target: f64| {
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if cdf(k, mid) > target {
                lo = mid
            } else {
                hi = mid
            }
        }
        0.5 * (lo + hi)
    };
    // Lower end: P(X >= k) = a, i.e. P(X <= k - 1) = 1 - a; upper end: P(X <= k) = a.
    let low = if k == 0 { 0.0 } else { solve(k - 1, 1.0 - a) };
    let high = if k >= n { 1.0 } else { solve(k, a) };
    [low, high]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No event in n: the upper end is 1 − (α/2)^(1/n) in closed form (3.7/n for 95 %,
    /// the "rule of three" at 97.5 %); the ends of k and n − k mirror each other.
    #[test]
    fn clopper_pearson_matches_its_closed_form_and_mirrors() {
        for n in [1usize, 20, 200, 5000] {
            let [lo, hi] = clopper_pearson(0, n, 0.95);
            let exact = 1.0 - 0.025f64.powf(1.0 / n as f64);
            assert_eq!(lo, 0.0);
            assert!(
                (hi - exact).abs() < 1e-12 * exact.max(1e-3),
                "{n}: {hi} vs {exact}"
            );
            let [lo_all, hi_all] = clopper_pearson(n, n, 0.95);
            assert!((lo_all - 0.025f64.powf(1.0 / n as f64)).abs() < 1e-12 && hi_all == 1.0);
        }
        for (k, n) in [(3usize, 200usize), (17, 40), (1, 1000)] {
            let [lo, hi] = clopper_pearson(k, n, 0.95);
            let [lo_m, hi_m] = clopper_pearson(n - k, n, 0.95);
            assert!((lo - (1.0 - hi_m)).abs() < 1e-12 && (hi - (1.0 - lo_m)).abs() < 1e-12);
            let f = k as f64 / n as f64;
            assert!(lo < f && f < hi);
        }
        // A value from the beta quantiles (scipy.stats.beta.ppf): 3 of 200 at 95 %: 0.003104-0.043208.
        let [lo, hi] = clopper_pearson(3, 200, 0.95);
        assert!(
            (lo - 0.003_104_1).abs() < 1e-6 && (hi - 0.043_208_3).abs() < 1e-6,
            "{lo} {hi}"
        );
    }

    /// The counts at each level are the healthy z at or above it, beside the fit's
    /// prediction for as many comparisons.
    #[test]
    fn the_null_tail_counts_exceedances_at_each_level() {
        let z: Vec<f64> = (0..200).map(|i| 2.5 + 0.02 * i as f64).collect(); // 2.5..6.48
        let t = null_tail(&z).unwrap();
        let at = |l: f64| t.exceedances.iter().find(|e| e.z == l).unwrap();
        assert_eq!(at(4.0).measured, 125);
        assert_eq!(at(5.0).measured, 75);
        assert_eq!(at(6.0).measured, 25);
        assert_eq!((at(SUSPECT_Z).measured, at(ALERT_Z).measured), (0, 0));
        assert!(at(SUSPECT_Z).probability_95[1] > 0.018 && at(SUSPECT_Z).probability_95[1] < 0.019);
        assert!(at(4.0).predicted > at(6.0).predicted && at(6.0).predicted > 0.0);
    }
}

//! The sequential decision of the model judge: Page's CUSUM on the per-revolution
//! whitened matched-filter output, at every lag (which tooth is cracked is not known)
//! and for a small bank of design shifts (how deep it is is not known), with thresholds
//! derived from one setting, the false alarms per machine-year, through a null model
//! that can be checked.
//!
//! Why sequential: a fixed average with an M-of-N rule stops accumulating evidence at
//! its length; the CUSUM of the log-likelihood ratio keeps accumulating for as long as a
//! small crack needs and trips at once on a large one, and it is optimal in Lorden's
//! sense (its delay approaches ln(ARL) / KL per revolution).
//!
//! - Statistic: per revolution t and lag τ, `z_t(τ)` is the whitened matched filter's
//!   correlation of that revolution's residual (minus the learnt template) divided by
//!   its null σ per revolution ([`NullModel::sigma`]). For design shift δ (in those σ),
//!   `S ← clamp(S + δ·z − δ²/2, 0, CAP·h_δ)`; evidence ratio `max S/h_δ`; ALERT at 1.
//! - Null model ([`NullModel`]): the per-revolution z is Gaussian with unit variance,
//!   revolution-to-revolution correlation (its long-run variance factor), the template's
//!   estimation error from finitely many learning revolutions (per slot of the hunting
//!   cycle an added variance; averaged over the cycle a bias common to every revolution
//!   of a baseline at each lag), and an effective number of independent lags.
//!   Each lag's run length to a false alarm is Siegmund's corrected-diffusion
//!   approximation times a Markov chain's correction ([`crate::arl`]: Siegmund's alone
//!   is 2.6-3.2 times too long for the largest shift); the union over every lag of the
//!   revolution ([`NullModel::lag_count`]) and over the shifts gives the rate
//!   ([`implied_rate`]).
//! - Thresholds ([`Design::for_rate`]): each shift gets an equal share of the configured
//!   rate, and `h_δ` is solved from the null model's expected rate.

pub use crate::arl::{erfc, normal_cdf, siegmund_arl};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Design shifts of the CUSUM bank, in per-revolution null σ of the matched output: a
/// 0.64 mm crack at 10 dB is near the lowest, a 2.57 mm one at 20 dB past the highest.
pub const SHIFTS: [f64; 4] = [0.7, 1.4, 2.8, 5.6];
/// A CUSUM is held below this many times its threshold, so that it falls back below the
/// clear level within a bounded time once the condition is gone.
pub const CAP: f64 = 2.0;
/// A design shift is used only while its threshold is at most this many times the
/// lowest of the bank's (see [`Design::for_rate`]).
pub const USEFUL: f64 = 4.0;
/// Clear level (hysteresis) as a fraction of every threshold. Above the healthy bank's
/// own level: the maximum over lags and shifts of CUSUMs that restart at zero sits at
/// about 0.2 of the thresholds on a healthy gear and reaches 0.37 (the soak's healthy
/// stretches, plant with teeth that differ), so a clear level of 0.25 could hold an
/// alarm for minutes after the crack was gone.
pub const CLEAR_FRACTION: f64 = 0.5;
/// Seconds in a (Julian) year.
pub const SECONDS_PER_YEAR: f64 = 365.25 * 86_400.0;

/// What the baseline tells about the per-revolution matched output's null.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NullModel {
    /// Per-revolution σ of the whitened matched output at one lag (its units).
    pub sigma: f64,
    /// Long-run variance factor 1 + 2 Σ ρ_k of that output from revolution to revolution
    /// (Bartlett-weighted over 16 lags): slow speed fluctuations correlate neighbours.
    pub long_run: f64,
    /// Variance (per-revolution units) of the template's error at one lag averaged over
    /// the hunting cycle: a bias every revolution of this baseline carries.
    pub bias_var: f64,
    /// Variance (per-revolution units) of the template's error at one lag in one slot of
    /// the hunting cycle: a pattern that repeats every cycle, adding to each revolution's
    /// variance over short windows (it averages to `bias_var` over whole cycles).
    #[serde(default)]
    pub slot_var: f64,
    /// Effective number of independent lags: the per-revolution maximum over all lags
    /// behaves like the maximum of this many independent standard normals.
    pub lags: f64,
    /// Revolutions the null was estimated from.
    pub revolutions: usize,
    /// Relative error of each lag's own σ (the baseline's `null_lag_sigma`, shrunk
    /// towards the pooled σ as far as the lags' spread allows): a lag whose σ came out
    /// low alarms more often, so the rate is averaged over it too. 0: one pooled σ.
    #[serde(default)]
    pub scale_sd: f64,
    /// Lags of the revolution (0: unknown, [`Self::lags`] used). The rate's union runs
    /// over all of them: at the CUSUM's crossing levels (5-7 σ) the lags' maxima are
    /// nearly independent, although at the 3 σ of one revolution's maximum they behave
    /// like [`Self::lags`] (Gaussian extremes separate as the level rises: measured on a
    /// healthy half hour at 20 dB, 750 independent lags of 1024 at 3 σ, 893 at 4 σ,
    /// 994 at 4.5 σ).
    #[serde(default)]
    pub lag_count: f64,
}

/// Thresholds of the bank (nats of log-likelihood ratio), one per shift in [`SHIFTS`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Design {
    pub thresholds: [f64; 4],
    /// The false-alarm rate per revolution the thresholds were solved for.
    pub rate_per_revolution: f64,
}

/// An estimate with its 90 % interval.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Interval {
    pub estimate: f64,
    pub low: f64,
    pub high: f64,
}

/// What a running sequential decision is set for and what its thresholds imply, as the
/// detector's status and the evaluations report it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RateReport {
    /// As configured (`[detector] false_alarms_per_year`).
    pub false_alarms_per_year: f64,
    /// What the thresholds imply under the baseline's null model: expectation and 90 %
    /// interval.
    pub implied_false_alarms_per_year: Interval,
    /// Share of that interval's width (log scale) that the template's estimation error
    /// alone gives (the rest: the null σ estimated from finitely many revolutions).
    pub template_error_share: f64,
    /// The thresholds, nats of log-likelihood ratio per design shift (null: a shift
    /// left out, see [`Design::for_rate`]).
    pub thresholds_nats: [Option<f64>; 4],
    /// The design shifts, per-revolution null σ.
    pub shifts: [f64; 4],
}

impl NullModel {
    /// The false-alarm rate per revolution of one lag's CUSUM with shift `delta` and
    /// threshold `h`, given that lag's template bias `b` (per-revolution σ) and the
    /// relative error `scale` of its σ. The run length is the Markov chain's
    /// ([`crate::arl`]): Siegmund's alone is 2.6-3.2 times too long for the largest
    /// design shift.
    fn lag_rate(&self, delta: f64, h: f64, b: f64, scale: f64) -> f64 {
        let mu = delta * b - 0.5 * delta * delta;
        let sd = delta * scale * (self.long_run.max(0.1) + self.slot_var.max(0.0)).sqrt();
        1.0 / crate::arl::arl(mu, sd, h)
    }

    /// Lags the rate's union runs over (see [`Self::lag_count`]).
    pub fn union_lags(&self) -> f64 {
        if self.lag_count >= 1.0 {
            self.lag_count
        } else {
            self.lags
        }
    }

    /// Expected rate per revolution of the CUSUM with shift `delta` and threshold `h`
    /// over all lags: the effective lags times the lag rate averaged over the template
    /// bias's distribution (a normal of variance `bias_var`, by quadrature).
    pub fn rate(&self, delta: f64, h: f64) -> f64 {
        let sb = self.bias_var.max(0.0).sqrt();
        // Midpoint rules over ±8 σ of the bias and ±4 σ of a lag's scale error: the
        // rate is convex in both, so the upper tails matter; the grids resolve them far
        // better than the estimates' own errors.
        let grid = |n: usize, half: f64| {
            let step = 2.0 * half / n as f64;
            (0..n).map(move |i| {
                let u = -half + (i as f64 + 0.5) * step;
                (
                    u,
                    (-0.5 * u * u).exp() * step / (2.0 * std::f64::consts::PI).sqrt(),
                )
            })
        };
        let biases: Vec<(f64, f64)> = if sb > 0.0 {
            grid(160, 8.0).map(|(u, w)| (u * sb, w)).collect()
        } else {
            vec![(0.0, 1.0)]
        };
        let scales: Vec<(f64, f64)> = if self.scale_sd > 0.0 {
            grid(16, 4.0)
                .map(|(u, w)| ((1.0 + u * self.scale_sd).max(0.5), w))
                .collect()
        } else {
            vec![(1.0, 1.0)]
        };
        let mut sum = 0.0;
        for &(b, wb) in &biases {
            for &(k, wk) in &scales {
                sum += wb * wk * self.lag_rate(delta, h, b, k);
            }
        }
        self.union_lags() * sum
    }
}

impl Design {
    /// Thresholds for `per_revolution` false alarms per judged revolution in all: each of
    /// the bank's shifts gets an equal share, and its threshold is where the null
    /// model's expected rate meets that share (bisection on h; the rate falls with h).
    pub fn for_rate(null: &NullModel, per_revolution: f64) -> Self {
        let solve = |delta: f64, share: f64| {
            let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
            while null.rate(delta, hi) > share && hi < 1e4 {
                hi *= 2.0;
            }
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if null.rate(delta, mid) > share {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            hi
        };
        let equal = per_revolution / SHIFTS.len() as f64;
        let first = SHIFTS.map(|d| solve(d, equal));
        // A shift whose threshold the template bias drives past USEFUL times the lowest
        // one would take its share of the rate and detect nothing in time: it is left
        // out (infinite threshold) and the others share the rate.
        let lowest = first.iter().copied().fold(f64::INFINITY, f64::min);
        let useful = first.map(|h| h <= USEFUL * lowest);
        let n = useful.iter().filter(|u| **u).count().max(1);
        let share = per_revolution / n as f64;
        let mut thresholds = [f64::INFINITY; 4];
        for k in 0..SHIFTS.len() {
            if useful[k] {
                thresholds[k] = solve(SHIFTS[k], share);
            }
        }
        Self {
            thresholds,
            rate_per_revolution: per_revolution,
        }
    }

    /// Thresholds for a run length of `arl` revolutions to a false alarm: a probe
    /// design whose alarms are frequent enough to count.
    pub fn for_arl(null: &NullModel, arl: f64) -> Self {
        Self::for_rate(null, 1.0 / arl)
    }
}

/// Driven-gear revolutions per year at `driving_rpm` with `teeth` = [driving, driven].
pub fn revolutions_per_year(driving_rpm: f64, teeth: [u32; 2]) -> f64 {
    driving_rpm / 60.0 * teeth[0] as f64 / teeth[1] as f64 * SECONDS_PER_YEAR
}

/// The false-alarm rate per revolution that `design` implies under `null`: the
/// expectation, and a 90 % interval over what one baseline's finite learning leaves
/// uncertain: the template bias at each of the effective lags (one draw per lag), each
/// lag's own σ (relative error `scale_sd`, one draw per lag), and the pooled σ estimated
/// from `null.revolutions` revolutions (relative error √(long_run / 2n)). Seeded: the same inputs give the same interval. Also returns the
/// share of the interval's width (in log rate) that the template bias alone gives.
pub fn implied_rate(null: &NullModel, design: &Design) -> (Interval, f64) {
    let estimate = SHIFTS
        .iter()
        .zip(design.thresholds)
        .filter(|(_, h)| h.is_finite())
        .map(|(&d, h)| null.rate(d, h))
        .sum::<f64>();
    let lags = null.union_lags().round().max(1.0) as usize;
    let sb = null.bias_var.max(0.0).sqrt();
    let rel_sigma = (null.long_run.max(0.1) / (2.0 * null.revolutions.max(2) as f64)).sqrt();
    let unit = Normal::new(0.0, 1.0).expect("unit normal");
    let draw_set = |with_scale: bool, seed: u64| -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out: Vec<f64> = (0..400)
            .map(|_| {
                let scale = if with_scale {
                    1.0 + rel_sigma * unit.sample(&mut rng)
                } else {
                    1.0
                };
                let mut r = 0.0;
                for _ in 0..lags {
                    let b = sb * unit.sample(&mut rng);
                    let k = if with_scale {
                        (scale * (1.0 + null.scale_sd * unit.sample(&mut rng))).max(0.5)
                    } else {
                        1.0
                    };
                    for (&d, h) in SHIFTS.iter().zip(design.thresholds) {
                        if h.is_finite() {
                            r += null.lag_rate(d, h, b, k);
                        }
                    }
                }
                r
            })
            .collect();
        out.sort_by(f64::total_cmp);
        out
    };
    let q = |v: &[f64], p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    let all = draw_set(true, 0x6e75_6c6c);
    let bias_only = draw_set(false, 0x6269_6173);
    let (low, high) = (q(&all, 0.05), q(&all, 0.95));
    let width = |lo: f64, hi: f64| (hi.max(1e-300) / lo.max(1e-300)).ln();
    let w_all = width(low, high);
    let share = if w_all > 0.0 {
        (width(q(&bias_only, 0.05), q(&bias_only, 0.95)) / w_all).min(1.0)
    } else {
        0.0
    };
    (
        Interval {
            estimate,
            low: low.min(estimate),
            high: high.max(estimate),
        },
        share,
    )
}

/// [`Design::for_rate`] and [`implied_rate`] of one null model and target rate,
/// remembered per process: a pure function of the two that takes a few hundred
/// milliseconds (about 170 on an AMD EPYC Zen 5: 44 the thresholds, 127 the interval's
/// 400 draws over the lags), paid once per judged channel as a detector starts. A
/// detector judging many machines from one commissioning baseline (identical gearboxes,
/// or the channels-per-core bench) pays it once; distinct baselines each pay it. The last
/// [`DESIGNS_KEPT`] distinct inputs are kept, keyed on their exact bits.
pub fn design_and_implied(null: &NullModel, rate: f64) -> (Design, (Interval, f64)) {
    type Entry = (String, Design, (Interval, f64));
    static KEPT: std::sync::Mutex<Vec<Entry>> = std::sync::Mutex::new(Vec::new());
    // Debug prints every f64 in its shortest form that reads back to the same bits.
    let key = format!("{null:?} {rate:?}");
    // Computed under the lock: the machines of a detector start on their own threads at
    // the same moment (when their shared reference is ready), and each would compute the
    // same design unless the first one's is waited for.
    let mut kept = KEPT
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(e) = kept.iter().find(|e| e.0 == key) {
        return (e.1, e.2);
    }
    let design = Design::for_rate(null, rate);
    let implied = implied_rate(null, &design);
    if kept.len() >= DESIGNS_KEPT {
        kept.remove(0);
    }
    kept.push((key, design, implied));
    (design, implied)
}

/// How many distinct (null model, rate) designs [`design_and_implied`] keeps.
pub const DESIGNS_KEPT: usize = 32;

/// The expected value of the largest of `m` independent standard normals (numerical
/// integration of 1 − Φ(x)^m, which is exact to 1e-6 here).
pub fn expected_max_of_normals(m: f64) -> f64 {
    // E[max] = ∫_0^∞ (1 − F(x)) dx − ∫_{−∞}^0 F(x) dx with F = Φ^m.
    let step = 0.002;
    let mut e = 0.0;
    let mut x = -10.0;
    while x < 12.0 {
        let mid = x + 0.5 * step;
        let f = normal_cdf(mid).powf(m);
        e += if mid >= 0.0 { 1.0 - f } else { -f } * step;
        x += step;
    }
    e
}

/// The effective number of independent standard normals whose maximum has mean `mean_max`
/// (bisection on a log scale over 1..10⁶).
pub fn effective_count(mean_max: f64) -> f64 {
    let (mut lo, mut hi) = (0.0_f64, 6.0 * std::f64::consts::LN_10);
    if mean_max <= expected_max_of_normals(1.0) {
        return 1.0;
    }
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if expected_max_of_normals(mid.exp()) < mean_max {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (0.5 * (lo + hi)).exp()
}

#[cfg(test)]
#[path = "sequential_tests.rs"]
mod tests;

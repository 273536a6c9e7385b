//! The healthy baseline of one operating point, learnt in two stages:
//! 1. the repeatable part of the model residual per revolution of the hunting cycle
//!    (plant deviations the model does not know: transmission errors, runout, bearing
//!    scatter), as a quadratic in the revolution's speed deviation ([`Template`]);
//! 2. the null distribution of the decision statistics: block-bootstrap draws of fast
//!    and slow averages from the stored baseline revolutions (contiguous blocks keep the
//!    slow fluctuations' correlation), seeded, so thresholds are reproducible.
//!
//! Stage 1 and 2 revolutions together make the final template (see `finish`).

use super::indicators::{MatchedFilter, OrderFilter, peak_window_power, power};
use super::sequential::{NullModel, effective_count};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mean and standard deviation.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct MeanSd {
    pub mean: f64,
    pub sd: f64,
}

impl MeanSd {
    /// The alert setpoint `k` σ above the mean, and at least `floor_pct` % above it (a
    /// nearly constant statistic must not alarm on a hair's change).
    pub fn setpoint(&self, k: f64, floor_pct: f64) -> f64 {
        (self.mean + k * self.sd).max(self.mean * (1.0 + floor_pct / 100.0))
    }

    pub fn of(v: &[f64]) -> Self {
        let n = v.len().max(1) as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
        Self {
            mean,
            sd: var.sqrt(),
        }
    }

    /// Distance of `x` from the mean in σ (0 when σ is 0).
    pub fn z(&self, x: f64) -> f64 {
        if self.sd > 0.0 {
            (x - self.mean) / self.sd
        } else {
            0.0
        }
    }
}

pub use super::template::Template;

/// Everything learnt from the healthy baseline.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Baseline {
    /// Operating point (rpm, N·m) and angle-domain resolution it belongs to.
    pub speed_rpm: f64,
    pub load_nm: f64,
    pub bins: usize,
    pub template: Template,
    /// Null statistics of the fast and slow averages: peak window power and power.
    pub peak_fast: MeanSd,
    pub peak_slow: MeanSd,
    pub power_fast: MeanSd,
    pub power_slow: MeanSd,
    /// Null statistics of the matched-filter peak of the fast and slow averages.
    pub matched_fast: MeanSd,
    pub matched_slow: MeanSd,
    /// Null spread of the cross-correlation at one fixed lag, fast and slow: the noise
    /// on the matched amplitude at the crack's own lag (the depth estimate's range). The
    /// maximum over lags has a smaller spread and a positive mean.
    #[serde(default)]
    pub matched_lag_fast: MeanSd,
    #[serde(default)]
    pub matched_lag_slow: MeanSd,
    /// Weights per FFT bin of the whitened matched filter (the inverse of the slow
    /// average's null power); `matched_fast`/`matched_slow` are its statistics. Empty in
    /// baselines saved without them (older files): the plain matched filter is used then.
    #[serde(default)]
    pub matched_weights: Vec<f64>,
    /// Per-revolution statistics for the relative changes (eq. 32).
    pub rms: MeanSd,
    pub kurtosis: MeanSd,
    pub residual_rms: MeanSd,
    pub residual_kurtosis: MeanSd,
    /// Variance of the classic residual (NA4* denominator).
    pub classic_variance: f64,
    /// The per-revolution whitened matched output's null, from which the sequential
    /// decision's thresholds follow (None in baselines saved without it: those are
    /// judged by the fixed averages' σ setpoints instead).
    #[serde(default)]
    pub null: Option<NullModel>,
    /// Per lag, the σ the sequential statistic divides that lag's matched output by
    /// (empty: the null model's pooled σ at every lag). The null is not the same at
    /// every lag where the plant's own residual, phase-locked to the teeth, outweighs
    /// the noise (low noise, large plant deviations).
    #[serde(default)]
    pub null_lag_sigma: Vec<f64>,
    /// When it was learnt, seconds since the Unix epoch: set by whoever keeps it (the
    /// detector daemon, when it adds it to its library; this crate reads no clock).
    /// Absent in baselines learnt offline and in files of older versions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learnt_unix_s: Option<f64>,
}

/// Collects the template revolutions, then the statistics revolutions.
pub struct Learner {
    pub hunting: usize,
    pub template_target: usize,
    pub stats_target: usize,
    bins: usize,
    first: Vec<(usize, f64, Vec<f64>)>,
    template: Option<Template>,
    /// Stage-2 revolutions: slot, speed deviation, model residual r.
    pub stored: Vec<(usize, f64, Vec<f64>)>,
    /// Per-revolution values for the relative-change baselines.
    pub per_rev: [Vec<f64>; 4],
    pub classic_var: Vec<f64>,
    /// A predicted template, kept as it is ([`Learner::predicted`]): the stored
    /// revolutions then only calibrate the null, and the null of a template known from
    /// the model instead of from these revolutions comes from `calibration::calibrate`.
    fixed: Option<super::calibration::Hint>,
}

impl Learner {
    pub fn new(hunting: usize, bins: usize, template_revs: usize, stats_revs: usize) -> Self {
        let h = hunting.max(1);
        Self {
            hunting: h,
            template_target: template_revs.div_ceil(h) * h,
            stats_target: stats_revs,
            bins,
            first: Vec::new(),
            template: None,
            stored: Vec::new(),
            per_rev: Default::default(),
            classic_var: Vec::new(),
            fixed: None,
        }
    }

    /// A learner that keeps `template` (predicted at this operating point from a
    /// baseline learnt elsewhere) and collects `revs` revolutions to calibrate the null
    /// against it. `hint`: the source baseline's null model, whose revolution-to-
    /// revolution correlation and effective number of lags a few cycles cannot measure.
    pub fn predicted(
        hunting: usize,
        bins: usize,
        template: Template,
        revs: usize,
        hint: super::calibration::Hint,
    ) -> Self {
        let mut l = Self::new(hunting, bins, 0, revs);
        l.template = Some(template);
        l.fixed = Some(hint);
        l
    }

    /// Keeps the per-lag σ raises of calibration `b` as the limit of this learner's
    /// later ones (`calibration::Hint::keep_raised`); nothing for a learner that is not
    /// [`Learner::predicted`] or has kept them already.
    pub fn keep_raised(&mut self, b: &Baseline) {
        if let Some(h) = self.fixed.as_mut()
            && h.raised.is_empty()
        {
            h.keep_raised(b.null, &b.null_lag_sigma);
        }
    }

    /// True for a learner of [`Learner::predicted`].
    pub fn is_predicted(&self) -> bool {
        self.fixed.is_some()
    }

    /// Hunting-cycle slot of driven revolution `index`.
    pub fn slot(&self, index: i64) -> usize {
        index.rem_euclid(self.hunting as i64) as usize
    }

    /// Stage-1 input. Returns true once the (first) template is complete.
    pub fn add_template(&mut self, index: i64, delta: f64, r: &[f64]) -> bool {
        if self.template.is_some() {
            return true;
        }
        self.first.push((self.slot(index), delta, r.to_vec()));
        let mut counts = vec![0usize; self.hunting];
        self.first.iter().for_each(|f| counts[f.0] += 1);
        if self.first.len() >= self.template_target && counts.iter().all(|&c| c >= 3) {
            self.template = Some(Template::fit(self.hunting, self.bins, &self.first));
        }
        self.template.is_some()
    }

    pub fn template(&self) -> Option<&Template> {
        self.template.as_ref()
    }

    /// Revolutions seen in stage 1 (for progress reports).
    pub fn template_seen(&self) -> usize {
        self.first.len()
    }

    /// Stage-2 complete?
    pub fn stats_done(&self) -> bool {
        self.stored.len() >= self.stats_target
    }

    /// Finishes stage 2. The template is refitted on both stages' revolutions; the null
    /// statistics of the fast (`kf`) and slow (`ks`) averages come from block-bootstrap
    /// draws of the stage-2 residuals of that fit (inflated by n/(n−3) for the fit's
    /// degrees of freedom), plus the expected power of the template's own estimation
    /// error, a fixed pattern every later average carries: σ²·3H/N · Σ_s c_s² / K² for
    /// c_s revolutions of slot s in an average of K.
    ///
    /// `use_template` false (the no-template ablation) keeps a zero template: the
    /// residual's repeatable part then stays in the null, and no template error is added.
    pub fn finish(
        &self,
        (speed_rpm, load_nm): (f64, f64),
        [kf, ks]: [usize; 2],
        window: usize,
        filter: &mut OrderFilter,
        matched: &mut MatchedFilter,
        use_template: bool,
    ) -> Baseline {
        let h = self.hunting;
        let bins = self.bins;
        let all: Vec<(usize, f64, Vec<f64>)> =
            self.first.iter().chain(&self.stored).cloned().collect();
        let (template, n_total, inflate) = if self.fixed.is_some() {
            // The prediction's constant terms corrected by the calibration's own slot
            // means; its speed terms as predicted (a few revolutions per slot cannot
            // give them).
            let t = match &self.template {
                Some(p) => super::calibration::Early::new(self.stored.clone()).template(p),
                None => Template::zero(h, bins),
            };
            (t, f64::INFINITY, 1.0)
        } else if use_template {
            let n = all.len() as f64;
            let t = Template::fit(h, bins, &all);
            (t, n, (n / (n - 3.0 * h as f64).max(1.0)).sqrt())
        } else {
            // An infinite count: the template's estimation error terms vanish.
            (Template::zero(h, bins), f64::INFINITY, 1.0)
        };
        let mut pred = Vec::new();
        let centred: Vec<Vec<f64>> = self
            .stored
            .iter()
            .map(|(s, dl, r)| {
                template.predict(*s, *dl, &mut pred);
                r.iter()
                    .zip(&pred)
                    .map(|(v, m)| (v - m) * inflate)
                    .collect()
            })
            .collect();
        let mut out = Vec::new();
        let noise = centred
            .iter()
            .map(|d| {
                filter.apply(d, &mut out);
                power(&out)
            })
            .sum::<f64>()
            / centred.len().max(1) as f64;
        let bias = |k: usize| {
            let (q, r) = (k / h, k % h);
            let sum_c2 = ((h - r) * q * q + r * (q + 1) * (q + 1)) as f64;
            noise * 3.0 * h as f64 / n_total * sum_c2 / (k * k) as f64
        };
        let block = kf.min(centred.len());
        // A template corrected by these same few revolutions: the noise alone (the
        // revolutions less their slot's mean, rescaled) gives the whitening and the
        // null σ, and the slots' counts the template's error (`calibration::calibrate`).
        let noise_only = self
            .fixed
            .as_ref()
            .map(|_| super::calibration::noise_only(&self.stored, &centred, h));
        let white = noise_only.as_ref().map_or(&centred, |n| &n.0);
        let wblock = kf.min(white.len());
        // The slow average's null power per FFT bin (its own seeded draws), whose inverse
        // weights the whitened matched filter.
        let mut rng = ChaCha8Rng::seed_from_u64(0x7768_6974);
        let mut avg = vec![0.0; bins];
        let mut spectrum = vec![0.0; bins];
        const SPECTRUM_DRAWS: usize = 200;
        for _ in 0..SPECTRUM_DRAWS {
            bootstrap_average(white, wblock, ks, &mut rng, &mut avg);
            filter.apply(&avg, &mut out);
            matched.accumulate_power(&out, &mut spectrum);
        }
        let top = spectrum.iter().copied().fold(0.0, f64::max);
        let weights: Vec<f64> = match &self.fixed {
            // A few cycles give a poor spectrum: the source baseline's whitening (its
            // null σ then measured here with it).
            Some(hint) if hint.weights.len() == bins => hint.weights.clone(),
            _ => spectrum
                .iter()
                .map(|&p| {
                    if p > 1e-9 * top {
                        SPECTRUM_DRAWS as f64 / p
                    } else {
                        0.0
                    }
                })
                .collect(),
        };
        let mut whitened = matched.whitened(&weights);
        let (null, null_lag_sigma, lag_var) =
            match estimate_null(white, filter, &mut whitened, n_total, h) {
                Some((n, l, v)) => (Some(n), l, v),
                None => (None, Vec::new(), Vec::new()),
            };
        let (null, null_lag_sigma) = match (&self.fixed, null, noise_only) {
            (Some(hint), Some(n), Some((_, means))) => {
                super::calibration::calibrate(n, hint, null_lag_sigma, &lag_var, &means)
            }
            (_, n, _) => (n, null_lag_sigma),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(0x6765_6172);
        let mut draw = |k: usize, rng: &mut ChaCha8Rng| -> [f64; 4] {
            bootstrap_average(&centred, block, k, rng, &mut avg);
            filter.apply(&avg, &mut out);
            matched.peak(&out);
            [
                peak_window_power(&out, window) + bias(k),
                power(&out) + bias(k),
                whitened.peak(&out),
                matched.at_lag(0),
            ]
        };
        const DRAWS: usize = 400;
        let col = |v: &[[f64; 4]], i: usize| -> MeanSd {
            MeanSd::of(&v.iter().map(|d| d[i]).collect::<Vec<_>>())
        };
        let f: Vec<[f64; 4]> = (0..DRAWS).map(|_| draw(kf, &mut rng)).collect();
        let sl: Vec<[f64; 4]> = (0..DRAWS).map(|_| draw(ks, &mut rng)).collect();
        Baseline {
            speed_rpm,
            load_nm,
            bins,
            template,
            peak_fast: col(&f, 0),
            peak_slow: col(&sl, 0),
            power_fast: col(&f, 1),
            power_slow: col(&sl, 1),
            matched_fast: col(&f, 2),
            matched_slow: col(&sl, 2),
            matched_lag_fast: col(&f, 3),
            matched_lag_slow: col(&sl, 3),
            matched_weights: weights,
            rms: MeanSd::of(&self.per_rev[0]),
            kurtosis: MeanSd::of(&self.per_rev[1]),
            residual_rms: MeanSd::of(&self.per_rev[2]),
            residual_kurtosis: MeanSd::of(&self.per_rev[3]),
            classic_variance: MeanSd::of(&self.classic_var).mean,
            null,
            null_lag_sigma,
            learnt_unix_s: None,
        }
    }
}

/// The null of the per-revolution whitened matched output (what the sequential decision
/// is built on) from the baseline's centred revolutions, in the order they ran: its σ
/// per lag, its revolution-to-revolution long-run variance factor (Bartlett weights over
/// 16 revolutions, at least 1), the effective number of independent lags (from the mean of the
/// per-revolution maxima over lags), and the template error's variance at one lag, per
/// slot 3H/N of the per-revolution variance for a quadratic fitted per slot of H from N
/// revolutions in all, and averaged over the hunting cycle 3/N; and each lag's variance
/// as measured (unshrunk). None with fewer than 32 revolutions.
fn estimate_null(
    centred: &[Vec<f64>],
    filter: &mut OrderFilter,
    whitened: &mut MatchedFilter,
    n_total: f64,
    hunting: usize,
) -> Option<(NullModel, Vec<f64>, Vec<f64>)> {
    const MAX_LAG: usize = 16;
    if centred.len() < 2 * MAX_LAG {
        return None;
    }
    let mut c = Vec::new();
    let corr: Vec<Vec<f64>> = centred
        .iter()
        .map(|d| {
            filter.spectrum_only(d);
            whitened.correlate_spectrum(filter.spectrum(), &mut c);
            c.clone()
        })
        .collect();
    let lags = corr[0].len();
    let t = corr.len();
    let var = corr.iter().flatten().map(|v| v * v).sum::<f64>() / (t * lags) as f64;
    if var.is_nan() || var <= 0.0 {
        return None;
    }
    // Each lag's variance, shrunk towards the pooled one by how much more the lags
    // differ than estimation from t revolutions alone would make them (variance 2/t of
    // the ratio): homogeneous lags keep the pooled σ and its smaller error.
    let per: Vec<f64> = (0..lags)
        .map(|j| corr.iter().map(|r| r[j] * r[j]).sum::<f64>() / t as f64)
        .collect();
    let spread = per.iter().map(|v| (v / var - 1.0).powi(2)).sum::<f64>() / lags as f64;
    let noise = 2.0 / t as f64;
    let w = if spread > noise {
        1.0 - noise / spread
    } else {
        0.0
    };
    let lag_sigma: Vec<f64> = per
        .iter()
        .map(|v| (w * v + (1.0 - w) * var).sqrt())
        .collect();
    let mut corr = corr;
    for r in &mut corr {
        for (v, s) in r.iter_mut().zip(&lag_sigma) {
            *v /= s;
        }
    }
    let mut long_run = 1.0;
    for k in 1..=MAX_LAG {
        let cov = (0..t - k)
            .map(|i| {
                corr[i]
                    .iter()
                    .zip(&corr[i + k])
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
            })
            .sum::<f64>()
            / ((t - k) * lags) as f64;
        long_run += 2.0 * (1.0 - k as f64 / (MAX_LAG + 1) as f64) * cov;
    }
    let long_run = long_run.max(1.0);
    let mean_max = corr
        .iter()
        .map(|r| r.iter().copied().fold(f64::MIN, f64::max))
        .sum::<f64>()
        / t as f64;
    let null = NullModel {
        sigma: var.sqrt(),
        // Residuals of a template fitted on the same revolutions are slightly
        // anti-correlated (within a slot, and through the fit's noise); a live stream's
        // are not, so a factor below 1 would understate its variance: floored at 1.
        long_run: long_run.max(1.0),
        bias_var: 3.0 / n_total.max(1.0),
        slot_var: 3.0 * hunting as f64 / n_total.max(1.0),
        lags: effective_count(mean_max).min(lags as f64),
        revolutions: t,
        scale_sd: w * (long_run / (2.0 * t as f64)).sqrt(),
        lag_count: lags as f64,
    };
    Some((null, lag_sigma, per))
}

/// Mean of `k` revolutions drawn from `centred` in contiguous blocks of `block` (the
/// block bootstrap: blocks keep the slow fluctuations' correlation between revolutions).
pub(super) fn bootstrap_average(
    centred: &[Vec<f64>],
    block: usize,
    k: usize,
    rng: &mut ChaCha8Rng,
    avg: &mut [f64],
) {
    avg.iter_mut().for_each(|v| *v = 0.0);
    let mut taken = 0;
    while taken < k {
        let start = rng.random_range(0..=centred.len() - block);
        for r in &centred[start..start + block.min(k - taken)] {
            for (a, v) in avg.iter_mut().zip(r) {
                *a += v;
            }
            taken += 1;
        }
    }
    avg.iter_mut().for_each(|v| *v /= k as f64);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bootstrap σ of the mean of K white-noise revolutions is σ/√K-consistent: the
    /// power of an average of K revolutions of unit noise is 1/K (less removed orders).
    #[test]
    fn bootstrap_power_scales_with_k() {
        use rand_distr::{Distribution, Normal};
        let bins = 256;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = Normal::new(0.0, 1.0).unwrap();
        let mut l = Learner::new(1, bins, 3, 400);
        for i in 0..3 {
            l.add_template(i, 0.0, &vec![0.0; bins]);
        }
        for i in 0..400 {
            let delta = 1e-3 * (i as f64 * 0.1).sin();
            l.stored
                .push((0, delta, (0..bins).map(|_| n.sample(&mut rng)).collect()));
        }
        let mut f = OrderFilter::new(bins, 1000, 0, 0);
        let mut sig = vec![0.0; bins];
        (sig[0], sig[1]) = (1.0, 0.5);
        let mut mf = MatchedFilter::new(&sig);
        let b = l.finish((1000.0, 50.0), [8, 64], 8, &mut f, &mut mf, true);
        // Expected: noise power kept/K of the average plus 3·kept/N of the template
        // error (three fitted terms from N = 403 revolutions).
        let kept = (bins - 1) as f64 / bins as f64;
        for (k, p) in [(8.0, b.power_fast.mean), (64.0, b.power_slow.mean)] {
            let want = kept * (1.0 / k + 3.0 / 403.0);
            assert!((p / want - 1.0).abs() < 0.05, "K = {k}: {p} vs {want}");
        }
    }
}

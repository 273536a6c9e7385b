//! The fair model-free competitors ([`Method::Classic`], [`Method::ClassicMatched`],
//! [`Method::Ar`]): judgements on time-synchronous averages as practitioners run them,
//! against a learnt healthy baseline and at the configured false-alarm rate, so that a
//! comparison with the model judge compares what each sees, not a threshold recipe.
//!
//! - **Whole hunting cycles.** The fast and slow TSAs average whole hunting cycles (H
//!   driven revolutions, 11 for 55/75): every tooth pair meets equally often, so the
//!   mating gear's pattern is the same in every average and in the baseline.
//! - **Difference from baseline** (classic, classic-matched): the healthy TSA (mean of
//!   the learning revolutions) is subtracted from each TSA, then the residual (shaft
//!   orders 0..2 and mesh harmonics removed) and difference signal (first sidebands too)
//!   are taken. Statistics: window peak power of the fast and slow residual; of the slow
//!   TSA: FM4 and M6A of the difference signal, NA4* of the residual, NB4* of the mesh
//!   band's envelope, the energy operator's kurtosis of the residual, and the sideband
//!   energy ratio of the raw TSA (a ratio to the mesh amplitude, which the subtraction
//!   would remove). classic-matched adds the plain matched filter with the model's crack
//!   signature on both residuals.
//! - **AR** (Wang & Wong 2002): an autoregressive prediction-error filter fitted to the
//!   healthy gear's fast TSAs in the signal band (their mean autocorrelation, noise floor
//!   included; order by AIC); statistics: window peak power and
//!   kurtosis of the prediction error of the fast and slow TSAs in that band, the
//!   healthy TSA's own error subtracted
//!   (by linearity, the filter applied to the difference from the healthy TSA): without
//!   that, the healthy gear's own largest local error sets every maximum, and a crack on
//!   another tooth must outgrow it before the peak moves.
//! - **Decisions once per hunting cycle**, when the fast TSA is a fresh block (as a
//!   monitoring system takes one acquisition after another); between them the last
//!   verdict holds. ALERT when any statistic passes its setpoint; no severity, no DANGER.
//! - **Setpoints at the configured rate.** The null of each statistic comes from seeded
//!   bootstrap draws of whole-cycle blocks of the learning revolutions (the baseline's
//!   own estimation error added: the deviation from the healthy TSA is scaled by
//!   √(1 + K/N) for an average of K from N); a Gumbel law fitted to maxima of 20 draws
//!   extrapolates each statistic's tail to the per-decision probability
//!   rate / (decisions per year × statistics), the union bound over both.

use super::baseline::MeanSd;
use super::gear_metrics::{ArModel, MeshEnvelope, energy_operator, m6a, nb4_star};
use super::indicators::{self, MatchedFilter, OrderFilter, peak_window_power, power};
use super::judge::{Average, Judge, Judgement, Method, Outcome, Progress, Statistics};
use super::latch::slots;
use super::reference::Reference;
use super::resample::Revolution;
use super::sequential::revolutions_per_year;
use super::settings::DetectorConfig;
use super::state::{Indicators, Thresholds};
use gearwatch_model::signal::extreme::Gumbel;
use gearwatch_model::signal::stats;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The statistics of classic-matched; classic's are its first eight.
static CLASSIC_MATCHED: [&str; 10] = [
    "peak power fast",
    "peak power slow",
    "FM4 slow",
    "M6A slow",
    "NA4* slow",
    "NB4* slow",
    "SER slow",
    "energy operator slow",
    "matched filter fast",
    "matched filter slow",
];
static AR: [&str; 4] = [
    "AR error peak power fast",
    "AR error peak power slow",
    "AR error kurtosis fast",
    "AR error kurtosis slow",
];

/// Bootstrap draws per average length, and draws per Gumbel block.
const DRAWS: usize = 2000;
const BLOCK: usize = 20;
/// Highest AR order tried (AIC picks the order up to it).
const AR_MAX_ORDER: usize = 40;
/// The mesh band's half-width (orders) for NB4*: the six sidebands SER counts.
const ENVELOPE_HALF_BAND: usize = 6;

/// The statistics' names of a TSA method.
fn names(kind: Method) -> &'static [&'static str] {
    match kind {
        Method::ClassicMatched => &CLASSIC_MATCHED,
        Method::Ar => &AR,
        _ => &CLASSIC_MATCHED[..8],
    }
}

/// What a TSA judge learns from the healthy start of an operating point.
#[derive(Debug, Clone)]
pub struct TsaBaseline {
    /// The healthy TSA (mean of the learning revolutions, whole cycles).
    pub healthy: Vec<f64>,
    /// The AR judge's prediction-error filter.
    pub ar: Option<ArModel>,
    /// NA4*'s and NB4*'s fixed denominators: the null slow residual's and envelope's
    /// variance.
    pub residual_variance: f64,
    pub envelope_variance: f64,
    /// Per statistic: its null, and its setpoint at the configured rate.
    pub null: Vec<MeanSd>,
    pub setpoint: Vec<f64>,
    /// Per-revolution RMS and kurtosis of the raw signal (eq. 32's relative changes).
    pub rms: MeanSd,
    pub kurtosis: MeanSd,
}

/// The signal work of one pair of TSAs.
struct Views {
    kind: Method,
    teeth: usize,
    window: usize,
    classic: OrderFilter,
    difference: OrderFilter,
    raw: OrderFilter,
    /// The signal band (orders 1 to the highest the indicators use), in front of the AR
    /// filter.
    band: OrderFilter,
    envelope: MeshEnvelope,
    matched: MatchedFilter,
    res_f: Vec<f64>,
    res_s: Vec<f64>,
    diff_s: Vec<f64>,
    env: Vec<f64>,
    psi: Vec<f64>,
}

/// One evaluation's raw values; NA4* and NB4* as fourth moments when the denominators
/// are not known yet, with the second moments that make them.
struct Values {
    v: [f64; 10],
    residual_power: f64,
    envelope_power: f64,
}

impl Views {
    /// The statistics of fast and slow TSAs: `fast`/`slow` are the deviations from the
    /// healthy TSA (AR: through the filter `ar`); `slow_raw` the slow TSA itself (SER).
    fn values(
        &mut self,
        fast: &[f64],
        slow: &[f64],
        slow_raw: &[f64],
        ar: Option<&ArModel>,
        denominators: Option<(f64, f64)>,
    ) -> Values {
        let mut v = [f64::NAN; 10];
        if self.kind == Method::Ar {
            if let Some(m) = ar {
                // The signal band only (above it the resampler's images, below it the
                // mean), as the filter was fitted.
                self.band
                    .apply2(fast, slow, &mut self.diff_s, &mut self.env);
                m.error(&self.diff_s, &mut self.res_f);
                m.error(&self.env, &mut self.res_s);
                v[0] = peak_window_power(&self.res_f, self.window);
                v[1] = peak_window_power(&self.res_s, self.window);
                v[2] = stats::kurtosis(&self.res_f);
                v[3] = stats::kurtosis(&self.res_s);
            }
            return Values {
                v,
                residual_power: power(&self.res_s),
                envelope_power: f64::NAN,
            };
        }
        self.classic
            .apply2(fast, slow, &mut self.res_f, &mut self.res_s);
        self.difference.apply(slow, &mut self.diff_s);
        self.envelope.envelope(slow, &mut self.env);
        self.raw.spectrum_only(slow_raw);
        energy_operator(&self.res_s, &mut self.psi);
        let (rv, ev) = denominators.unwrap_or((1.0, 1.0));
        v[0] = peak_window_power(&self.res_f, self.window);
        v[1] = peak_window_power(&self.res_s, self.window);
        v[2] = stats::kurtosis(&self.diff_s);
        v[3] = m6a(&self.diff_s);
        v[4] = indicators::na4_star(&self.res_s, rv);
        v[5] = nb4_star(&self.env, ev);
        v[6] = indicators::sideband_energy_ratio(&self.raw.amplitude, self.teeth);
        v[7] = stats::kurtosis(&self.psi);
        if self.kind == Method::ClassicMatched {
            v[8] = self.matched.peak(&self.res_f);
            v[9] = self.matched.peak(&self.res_s);
        }
        let e = stats::rms(&self.env);
        Values {
            v,
            residual_power: power(&self.res_s),
            envelope_power: e * e,
        }
    }
}

/// What a TSA judge needs of a reference.
struct Parts<'a> {
    bins: usize,
    teeth: [u32; 2],
    hunting: usize,
    speed_rpm: f64,
    max_order: usize,
    signature: &'a [f64],
}

/// A fair model-free judge of one operating point.
pub(super) struct TsaJudge {
    hunting: usize,
    kf: usize,
    ks: usize,
    per_year: f64,
    evaluations_per_year: f64,
    views: Views,
    fast: Average,
    slow: Average,
    learn_target: usize,
    stored: Vec<Vec<f64>>,
    per_rev: [Vec<f64>; 2],
    baseline: Option<TsaBaseline>,
    /// Revolutions in the averages since they last started, and the last verdict
    /// (held between decisions).
    since: usize,
    last: Option<Judgement>,
    avg_f: Vec<f64>,
    avg_s: Vec<f64>,
    dev_f: Vec<f64>,
    dev_s: Vec<f64>,
}

impl TsaJudge {
    pub(super) fn new(kind: Method, r: &Reference, c: &DetectorConfig) -> Self {
        Self::from_parts(
            kind,
            Parts {
                bins: r.bins,
                teeth: r.teeth,
                hunting: r.hunting_revolutions(),
                speed_rpm: r.speed_rpm,
                max_order: r.max_order(),
                signature: &r.signature,
            },
            c,
        )
    }

    /// The judge for `p`'s geometry (what it needs of a reference).
    fn from_parts(kind: Method, p: Parts<'_>, c: &DetectorConfig) -> Self {
        let bins = p.bins;
        let teeth = p.teeth[1] as usize;
        let h = p.hunting.max(1);
        let cycles = |k: usize| ((k as f64 / h as f64).round() as usize).max(1);
        let kf = cycles(c.fast_average_revolutions) * h;
        let ks = cycles(c.slow_average_revolutions).max(kf / h + 1) * h;
        let max = p.max_order;
        Self {
            hunting: h,
            kf,
            ks,
            per_year: c.false_alarms_per_year,
            evaluations_per_year: revolutions_per_year(p.speed_rpm, p.teeth) / h as f64,
            views: Views {
                kind,
                teeth,
                window: ((c.window_teeth * bins as f64 / teeth as f64).round() as usize).max(1),
                classic: OrderFilter::new(bins, teeth, 2, 0).with_max_order(max),
                difference: OrderFilter::new(bins, teeth, 2, 1).with_max_order(max),
                raw: OrderFilter::new(bins, teeth, 0, 0),
                // A "gear" of `bins` teeth has no mesh harmonic below bins/2.
                band: OrderFilter::new(bins, bins, 0, 0).with_max_order(max),
                envelope: MeshEnvelope::new(bins, teeth, ENVELOPE_HALF_BAND),
                matched: MatchedFilter::new(p.signature),
                res_f: Vec::with_capacity(bins),
                res_s: Vec::with_capacity(bins),
                diff_s: Vec::with_capacity(bins),
                env: Vec::with_capacity(bins),
                psi: Vec::with_capacity(bins),
            },
            fast: Average::new(kf, bins),
            slow: Average::new(ks, bins),
            learn_target: c.template_revolutions + c.stats_revolutions,
            stored: Vec::new(),
            per_rev: Default::default(),
            baseline: None,
            since: 0,
            last: None,
            avg_f: Vec::with_capacity(bins),
            avg_s: Vec::with_capacity(bins),
            dev_f: Vec::with_capacity(bins),
            dev_s: Vec::with_capacity(bins),
        }
    }

    /// The learnt baseline (None while learning).
    #[cfg(test)]
    pub(super) fn tsa_baseline(&self) -> Option<&TsaBaseline> {
        self.baseline.as_ref()
    }

    /// Mean of `cycles` blocks of `h` consecutive stored revolutions from seeded starts.
    fn draw(stored: &[Vec<f64>], h: usize, cycles: usize, rng: &mut ChaCha8Rng, out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        for _ in 0..cycles {
            let s = rng.random_range(0..=stored.len() - h);
            for r in &stored[s..s + h] {
                for (a, v) in out.iter_mut().zip(r) {
                    *a += v;
                }
            }
        }
        let k = (cycles * h) as f64;
        out.iter_mut().for_each(|v| *v /= k);
    }

    /// The baseline from the stored revolutions, setpoints for `c`'s rate.
    fn learn(&mut self, c: &DetectorConfig) -> TsaBaseline {
        let h = self.hunting;
        let whole = (self.stored.len() / h).max(1) * h;
        let stored = &self.stored[..whole.min(self.stored.len())];
        let bins = stored[0].len();
        let n = stored.len() as f64;
        let mut healthy = vec![0.0; bins];
        for r in stored {
            for (a, v) in healthy.iter_mut().zip(r) {
                *a += v / n;
            }
        }
        let kind = self.views.kind;
        // The AR model of the healthy TSA as the judge sees it: averaged over the fast
        // length, in the signal band, so that the noise floor of such an average is part
        // of what it predicts (fitted to the 700-revolution mean alone, its inverse would
        // amplify the orders where that mean is weakest without bound).
        let ar = if kind == Method::Ar {
            let mut blocks = Vec::new();
            let mut avg = vec![0.0; bins];
            for chunk in stored.chunks_exact(self.kf) {
                avg.iter_mut().for_each(|v| *v = 0.0);
                for r in chunk {
                    for (a, v) in avg.iter_mut().zip(r) {
                        *a += v / self.kf as f64;
                    }
                }
                let mut band = Vec::new();
                self.views.band.apply(&avg, &mut band);
                blocks.push(band);
            }
            ArModel::fit_many(&blocks, AR_MAX_ORDER)
        } else {
            None
        };
        let mut rng = ChaCha8Rng::seed_from_u64(0x7473_6132);
        let (mut af, mut as_) = (vec![0.0; bins], vec![0.0; bins]);
        let (mut df, mut ds) = (vec![0.0; bins], vec![0.0; bins]);
        // The deviation of an average of K live revolutions from a healthy TSA of N
        // has variance σ²(1/K + 1/N); a draw from the same N revolutions, σ²(1 − 1/N)/K.
        let scale = |k: usize| ((1.0 + k as f64 / n) / (1.0 - 1.0 / n).max(1e-9)).sqrt();
        let (sf, ss) = (scale(self.kf), scale(self.ks));
        let mut draws: Vec<Values> = Vec::with_capacity(DRAWS);
        for _ in 0..DRAWS {
            Self::draw(stored, h, self.kf / h, &mut rng, &mut af);
            Self::draw(stored, h, self.ks / h, &mut rng, &mut as_);
            for j in 0..bins {
                df[j] = (af[j] - healthy[j]) * sf;
                ds[j] = (as_[j] - healthy[j]) * ss;
            }
            let v = self.views.values(&df, &ds, &as_, ar.as_ref(), None);
            draws.push(v);
        }
        let rv = draws.iter().map(|d| d.residual_power).sum::<f64>() / DRAWS as f64;
        let ev = draws.iter().map(|d| d.envelope_power).sum::<f64>() / DRAWS as f64;
        let count = names(kind).len();
        // The union bound: each statistic gets an equal share of the rate per decision.
        let p = self.per_year / (self.evaluations_per_year * count as f64);
        let (mut null, mut setpoint) = (Vec::new(), Vec::new());
        for i in 0..count {
            let col: Vec<f64> = draws
                .iter()
                .map(|d| match i {
                    4 if kind != Method::Ar && rv > 0.0 => d.v[4] / (rv * rv),
                    5 if kind != Method::Ar && ev > 0.0 => d.v[5] / (ev * ev),
                    _ => d.v[i],
                })
                .collect();
            let m = MeanSd::of(&col);
            let maxima: Vec<f64> = col
                .chunks(BLOCK)
                .map(|b| b.iter().copied().fold(f64::NEG_INFINITY, f64::max))
                .collect();
            let tail = Gumbel::fit(&maxima).map(|g| g.level((BLOCK as f64 * p).min(0.5)));
            let floor = m.setpoint(0.0, c.floor_pct);
            setpoint.push(tail.map_or(m.setpoint(c.alert_sigma, c.floor_pct), |t| t.max(floor)));
            null.push(m);
        }
        TsaBaseline {
            healthy,
            ar,
            residual_variance: rv,
            envelope_variance: ev,
            null,
            setpoint,
            rms: MeanSd::of(&self.per_rev[0]),
            kurtosis: MeanSd::of(&self.per_rev[1]),
        }
    }

    /// Judges the current pair of averages.
    fn decide(&mut self, mut ind: Indicators, c: &DetectorConfig) -> Judgement {
        // Cannot be None: decide runs only with a baseline.
        let b = self.baseline.as_ref().expect("baseline learnt");
        let kind = self.views.kind;
        self.fast.mean(&mut self.avg_f);
        self.slow.mean(&mut self.avg_s);
        let bins = self.avg_f.len();
        self.dev_f.clear();
        self.dev_s.clear();
        self.dev_f
            .extend((0..bins).map(|j| self.avg_f[j] - b.healthy[j]));
        self.dev_s
            .extend((0..bins).map(|j| self.avg_s[j] - b.healthy[j]));
        let vals = self.views.values(
            &self.dev_f,
            &self.dev_s,
            &self.avg_s,
            b.ar.as_ref(),
            Some((b.residual_variance, b.envelope_variance)),
        );
        let count = names(kind).len();
        let v = &vals.v;
        let z: [f64; 10] = std::array::from_fn(|i| {
            if i < count {
                b.null[i].z(v[i])
            } else {
                f64::NAN
            }
        });
        let sigma: [f64; 10] = std::array::from_fn(|i| {
            if i < count {
                b.null[i].z(b.setpoint[i])
            } else {
                f64::NAN
            }
        });
        let ratio = (0..count)
            .map(|i| {
                let span = b.setpoint[i] - b.null[i].mean;
                if span > 0.0 {
                    (v[i] - b.null[i].mean) / span
                } else {
                    f64::NAN
                }
            })
            .filter(|r| r.is_finite())
            .fold(f64::NEG_INFINITY, f64::max);
        let exceed = (0..count).any(|i| v[i] >= b.setpoint[i]);
        let below = (0..count).all(|i| {
            let m = &b.null[i];
            v[i].is_nan() || v[i] < m.mean + c.clear_sigma * m.sd
        });
        ind.rms_change_pct = stats::relative_change_pct(ind.rms, b.rms.mean);
        ind.kurtosis_change_pct = stats::relative_change_pct(ind.kurtosis, b.kurtosis.mean);
        ind.tsa_residual_rms = power(&self.views.res_f).sqrt();
        ind.tsa_residual_kurtosis = stats::kurtosis(&self.views.res_f);
        ind.peak_power_fast = v[0];
        ind.peak_power_slow = v[1];
        ind.z_fast = z[0];
        ind.z_slow = z[1];
        ind.sequential = ratio;
        if kind != Method::Ar {
            ind.fm4 = v[2];
            ind.z_fm4 = z[2];
            ind.m6a = v[3];
            ind.z_m6a = z[3];
            ind.na4 = v[4];
            ind.z_na4 = z[4];
            ind.nb4 = v[5];
            ind.z_nb4 = z[5];
            ind.sideband_energy_ratio = v[6];
            ind.z_ser = z[6];
            ind.energy_operator = v[7];
            ind.z_energy_operator = z[7];
            ind.crest_factor = indicators::crest_factor(&self.views.res_s);
        }
        if kind == Method::ClassicMatched {
            ind.matched_fast = v[8];
            ind.matched_slow = v[9];
            ind.z_matched_fast = z[8];
            ind.z_matched_slow = z[9];
        }
        let clear = |i: usize| b.null[i].mean + c.clear_sigma * b.null[i].sd;
        Judgement {
            ind,
            thresholds: Thresholds {
                alert_fast: b.setpoint[0],
                alert_slow: b.setpoint[1],
                clear_fast: clear(0),
                clear_slow: clear(1),
                alert_matched_fast: f64::NAN,
                alert_matched_slow: f64::NAN,
                clear_matched_fast: f64::NAN,
                clear_matched_slow: f64::NAN,
                danger_depth_mm: f64::NAN,
                sequential_nats: None,
            },
            exceed,
            danger: false,
            below,
            statistics: Statistics {
                signal: if kind == Method::Ar {
                    "AR prediction error of the TSA"
                } else {
                    "TSA minus the healthy TSA"
                },
                names: names(kind),
                z: slots(&z[..count]),
                sigma: slots(&sigma[..count]),
            },
            persistence: [1, 1],
        }
    }
}

impl Judge for TsaJudge {
    fn revolution(
        &mut self,
        rev: &Revolution,
        _fs: f64,
        c: &DetectorConfig,
        machine: &str,
    ) -> Outcome {
        let x = &rev.signals[0];
        let ind = Indicators {
            revolution: rev.index,
            rms: stats::rms(x),
            kurtosis: stats::kurtosis(x),
            ..Indicators::not_available()
        };
        if self.baseline.is_none() {
            self.stored.push(x.clone());
            self.per_rev[0].push(ind.rms);
            self.per_rev[1].push(ind.kurtosis);
            if self.stored.len() >= self.learn_target.max(self.ks) {
                let b = self.learn(c);
                tracing::info!(machine = %machine, method = %self.views.kind, "baseline learnt");
                self.baseline = Some(b);
                self.stored = Vec::new();
            }
            return Outcome::Learning(ind);
        }
        self.fast.push(x);
        self.slow.push(x);
        self.since += 1;
        if !self.slow.full() {
            return Outcome::Learning(ind);
        }
        if self.since.is_multiple_of(self.hunting) || self.last.is_none() {
            let j = self.decide(ind, c);
            self.last = Some(j.clone());
            return Outcome::Judged(j);
        }
        // Between decisions the last verdict holds; the per-revolution values are new.
        match &self.last {
            Some(l) => {
                let mut held = l.clone();
                held.ind.revolution = rev.index;
                held.ind.rms = ind.rms;
                held.ind.kurtosis = ind.kurtosis;
                Outcome::Judged(held)
            }
            None => Outcome::Learning(ind),
        }
    }

    fn restart(&mut self) {
        self.fast.clear();
        self.slow.clear();
        self.since = 0;
        self.last = None;
    }

    fn learning(&self) -> Option<Progress> {
        self.baseline.is_none().then_some(Progress {
            template_seen: 0,
            template_target: 0,
            stats_seen: self.stored.len(),
            stats_target: self.learn_target.max(self.ks),
        })
    }

    fn baseline(&self) -> Option<&super::baseline::Baseline> {
        None
    }

    fn uses_model_residual(&self) -> bool {
        false
    }
}

#[cfg(test)]
#[path = "tsa_judge_tests.rs"]
mod tests;

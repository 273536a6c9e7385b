//! The model-free judgement ([`super::judge::Method::Classic`]), as condition-monitoring
//! toolboxes ship it (MATLAB's tsa / tsaresidual / tsadifference / gearConditionMetrics,
//! ../shared/reference/condition-indicators.md): the time-synchronous average of the raw
//! signal over the fast and the slow number of revolutions, its residual (shaft orders
//! 0..2 and the mesh harmonics removed) and difference signal (their first sidebands
//! too), and per judged revolution five decision statistics against setpoints from a
//! healthy baseline:
//! - peak power (sliding window of a few teeth) of the fast and of the slow residual;
//! - FM4 of the slow difference signal, NA4* of the slow residual, the sideband energy
//!   ratio of the slow average.
//!
//! The baseline: the raw revolutions of the learning period (as long as the model
//! judge's two stages together, so both methods learn for the same time) are stored,
//! and the null of each statistic comes from seeded block-bootstrap draws of fast and
//! slow averages of them, the same method the model judge uses for its own statistics:
//! a comparison of the two methods compares the signals, not the threshold recipe.
//! Setpoints: mean + `alert_sigma` σ (fast) or `alert_sigma_slow` σ (slow), with the
//! floor; clear below mean + `clear_sigma` σ. Nothing here uses the model: no residual
//! against it, no crack signature, and so no severity (no depth, no DANGER).

use super::baseline::{MeanSd, bootstrap_average};
use super::indicators::{self, OrderFilter, peak_window_power, power};
use super::judge::{Averages, Judge, Judgement, Outcome, Progress, Statistics, Window};
use super::latch::slots;
use super::reference::Reference;
use super::resample::Revolution;
use super::settings::DetectorConfig;
use super::state::{Indicators, Thresholds};
use gearwatch_model::signal::stats;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The decision statistics, in the order of [`ClassicBaseline::statistics`].
pub const CLASSIC_STATISTICS: [&str; 5] = [
    "peak power fast",
    "peak power slow",
    "FM4 slow",
    "NA4* slow",
    "SER slow",
];

/// What the classic judge learns from the healthy start of an operating point.
#[derive(Debug, Clone)]
pub struct ClassicBaseline {
    /// Null of each decision statistic (order of [`CLASSIC_STATISTICS`]).
    pub statistics: [MeanSd; 5],
    /// The slow residual's null variance: NA4*'s fixed denominator.
    pub variance: f64,
    /// Per-revolution RMS and kurtosis of the raw signal (eq. 32's relative changes).
    pub rms: MeanSd,
    pub kurtosis: MeanSd,
}

/// Indicator work on one pair of averages.
struct Views {
    classic: OrderFilter,
    difference: OrderFilter,
    window: usize,
    teeth: usize,
    res_f: Vec<f64>,
    res_s: Vec<f64>,
    diff_s: Vec<f64>,
}

/// Raw values (not z) of the five statistics, NaN where the slow average is missing,
/// plus the slow residual's power.
struct Values {
    v: [f64; 5],
    crest: f64,
    res_power_fast: f64,
}

impl Views {
    /// The statistics of a fast and (if full) a slow average. NA4* needs the baseline
    /// variance: `variance` None leaves it as the slow residual's fourth moment.
    fn values(&mut self, fast: &[f64], slow: Option<&[f64]>, variance: Option<f64>) -> Values {
        let mut v = [f64::NAN; 5];
        let mut crest = f64::NAN;
        match slow {
            Some(slow) => {
                self.classic
                    .apply2(fast, slow, &mut self.res_f, &mut self.res_s);
                // The difference filter records the slow average's order amplitudes.
                self.difference.apply(slow, &mut self.diff_s);
                v[1] = peak_window_power(&self.res_s, self.window);
                v[2] = stats::kurtosis(&self.diff_s);
                v[3] = indicators::na4_star(&self.res_s, variance.unwrap_or(1.0));
                v[4] = indicators::sideband_energy_ratio(&self.difference.amplitude, self.teeth);
                crest = indicators::crest_factor(&self.res_s);
            }
            None => self.classic.apply(fast, &mut self.res_f),
        }
        v[0] = peak_window_power(&self.res_f, self.window);
        Values {
            v,
            crest,
            res_power_fast: power(&self.res_f),
        }
    }
}

/// The classic judge of one operating point.
pub(super) struct ClassicJudge {
    bins: usize,
    views: Views,
    averages: Averages,
    /// Revolutions to learn from, and those stored so far (raw signal).
    learn_target: usize,
    stored: Vec<Vec<f64>>,
    per_rev: [Vec<f64>; 2],
    baseline: Option<ClassicBaseline>,
    avg_f: Vec<f64>,
    avg_s: Vec<f64>,
}

impl ClassicJudge {
    pub(super) fn new(r: &Reference, c: &DetectorConfig) -> Self {
        let teeth = r.teeth[1] as usize;
        Self::with_filters(
            r.bins,
            teeth,
            OrderFilter::new(r.bins, teeth, 2, 0).with_max_order(r.max_order()),
            OrderFilter::new(r.bins, teeth, 2, 1).with_max_order(r.max_order()),
            c,
        )
    }

    /// The judge for `bins` points per revolution of a gear of `teeth`, with its residual
    /// (`classic`) and difference filters.
    fn with_filters(
        bins: usize,
        teeth: usize,
        classic: OrderFilter,
        difference: OrderFilter,
        c: &DetectorConfig,
    ) -> Self {
        Self {
            bins,
            views: Views {
                classic,
                difference,
                window: ((c.window_teeth * bins as f64 / teeth as f64).round() as usize).max(1),
                teeth,
                res_f: Vec::with_capacity(bins),
                res_s: Vec::with_capacity(bins),
                diff_s: Vec::with_capacity(bins),
            },
            averages: Averages::new(
                [c.fast_average_revolutions, c.slow_average_revolutions],
                bins,
            ),
            learn_target: c.template_revolutions + c.stats_revolutions,
            stored: Vec::new(),
            per_rev: Default::default(),
            baseline: None,
            avg_f: Vec::with_capacity(bins),
            avg_s: Vec::with_capacity(bins),
        }
    }

    /// The learnt baseline (None while learning).
    #[cfg(test)]
    pub(super) fn classic_baseline(&self) -> Option<&ClassicBaseline> {
        self.baseline.as_ref()
    }

    /// The null of the five statistics from seeded block-bootstrap averages of the
    /// stored revolutions (400 draws each of the fast and the slow length).
    fn learn(&mut self, kf: usize, ks: usize) -> ClassicBaseline {
        const DRAWS: usize = 400;
        let bins = self.bins;
        let n = self.stored.len();
        let block = kf.min(n);
        let mut rng = ChaCha8Rng::seed_from_u64(0x7473_6121);
        let (mut af, mut as_) = (vec![0.0; bins], vec![0.0; bins]);
        // Fast and slow averages drawn as a pair: the slow one's statistics are the four
        // slow ones, NA4* first as a raw fourth moment (its denominator is learnt here).
        let mut draws: Vec<Values> = Vec::with_capacity(DRAWS);
        let mut slow_power = Vec::with_capacity(DRAWS);
        for _ in 0..DRAWS {
            bootstrap_average(&self.stored, block, kf, &mut rng, &mut af);
            bootstrap_average(&self.stored, block, ks, &mut rng, &mut as_);
            let v = self.views.values(&af, Some(&as_), None);
            slow_power.push(power(&self.views.res_s));
            draws.push(v);
        }
        let variance = MeanSd::of(&slow_power).mean;
        let col = |i: usize| -> MeanSd {
            let v: Vec<f64> = draws
                .iter()
                .map(|d| {
                    if i == 3 && variance > 0.0 {
                        d.v[3] / (variance * variance)
                    } else {
                        d.v[i]
                    }
                })
                .collect();
            MeanSd::of(&v)
        };
        ClassicBaseline {
            statistics: [col(0), col(1), col(2), col(3), col(4)],
            variance,
            rms: MeanSd::of(&self.per_rev[0]),
            kurtosis: MeanSd::of(&self.per_rev[1]),
        }
    }
}

impl Judge for ClassicJudge {
    fn revolution(
        &mut self,
        rev: &Revolution,
        _fs: f64,
        c: &DetectorConfig,
        machine: &str,
    ) -> Outcome {
        let x = &rev.signals[0];
        self.averages.push(x);
        let mut ind = Indicators {
            revolution: rev.index,
            rms: stats::rms(x),
            kurtosis: stats::kurtosis(x),
            ..Indicators::not_available()
        };
        if self.baseline.is_none() {
            self.stored.push(x.clone());
            self.per_rev[0].push(ind.rms);
            self.per_rev[1].push(ind.kurtosis);
            if self.stored.len() >= self.learn_target {
                let b = self.learn(c.fast_average_revolutions, c.slow_average_revolutions);
                tracing::info!(machine = %machine, method = "classic", "baseline learnt");
                self.baseline = Some(b);
                self.stored = Vec::new();
            }
            return Outcome::Learning(ind);
        }
        if !self.averages.full(Window::Fast) {
            return Outcome::Learning(ind);
        }
        let Some(b) = self.baseline.as_ref() else {
            return Outcome::Learning(ind);
        };
        self.averages.mean(Window::Fast, &mut self.avg_f);
        let slow_full = self.averages.full(Window::Slow);
        if slow_full {
            self.averages.mean(Window::Slow, &mut self.avg_s);
        }
        let Values {
            v,
            crest,
            res_power_fast,
        } = self.views.values(
            &self.avg_f,
            slow_full.then_some(&self.avg_s[..]),
            Some(b.variance),
        );
        let st = &b.statistics;
        let z: [f64; 5] = std::array::from_fn(|i| {
            if v[i].is_nan() {
                f64::NAN
            } else {
                st[i].z(v[i])
            }
        });
        let sigma = [
            c.alert_sigma,
            c.alert_sigma_slow,
            c.alert_sigma_slow,
            c.alert_sigma_slow,
            c.alert_sigma_slow,
        ];
        let setpoint: [f64; 5] = std::array::from_fn(|i| st[i].setpoint(sigma[i], c.floor_pct));
        let clear: [f64; 5] = std::array::from_fn(|i| st[i].mean + c.clear_sigma * st[i].sd);
        // A slow average not yet full (NaN) neither raises nor holds the condition up.
        let exceed = (0..5).any(|i| v[i] > setpoint[i]);
        let below = (0..5).all(|i| v[i].is_nan() || v[i] < clear[i]);
        ind.rms_change_pct = stats::relative_change_pct(ind.rms, b.rms.mean);
        ind.kurtosis_change_pct = stats::relative_change_pct(ind.kurtosis, b.kurtosis.mean);
        ind.tsa_residual_rms = res_power_fast.sqrt();
        ind.tsa_residual_kurtosis = stats::kurtosis(&self.views.res_f);
        ind.peak_power_fast = v[0];
        ind.peak_power_slow = v[1];
        ind.z_fast = z[0];
        ind.z_slow = z[1];
        ind.fm4 = v[2];
        ind.na4 = v[3];
        ind.sideband_energy_ratio = v[4];
        ind.crest_factor = crest;
        ind.z_fm4 = z[2];
        ind.z_na4 = z[3];
        ind.z_ser = z[4];
        let thresholds = Thresholds {
            alert_fast: setpoint[0],
            alert_slow: setpoint[1],
            clear_fast: clear[0],
            clear_slow: clear[1],
            alert_matched_fast: f64::NAN,
            alert_matched_slow: f64::NAN,
            clear_matched_fast: f64::NAN,
            clear_matched_slow: f64::NAN,
            danger_depth_mm: f64::NAN,
            sequential_nats: None,
        };
        Outcome::Judged(Judgement {
            ind,
            thresholds,
            exceed,
            danger: false,
            below,
            statistics: Statistics {
                signal: "synchronous average",
                names: &CLASSIC_STATISTICS,
                z: slots(&z),
                sigma: slots(&sigma),
            },
            persistence: c.persistence,
        })
    }

    fn restart(&mut self) {
        self.averages.clear();
    }

    fn learning(&self) -> Option<Progress> {
        self.baseline.is_none().then_some(Progress {
            template_seen: 0,
            template_target: 0,
            stats_seen: self.stored.len(),
            stats_target: self.learn_target,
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
mod tests {
    use super::*;
    use rand_distr::{Distribution, Normal};

    /// A revolution of white noise around a fixed gear signal (mesh harmonics, a shaft
    /// order), plus `bump` on a few bins near one tooth: a local change.
    fn revolution(
        i: i64,
        bins: usize,
        teeth: usize,
        rng: &mut ChaCha8Rng,
        bump: f64,
    ) -> Revolution {
        let n = Normal::new(0.0, 0.3).unwrap();
        let x = (0..bins)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / bins as f64;
                let local = if (100..106).contains(&k) { bump } else { 0.0 };
                (teeth as f64 * a).sin() + 0.2 * a.cos() + n.sample(rng) + local
            })
            .collect();
        Revolution {
            index: i,
            signals: vec![x, vec![0.0; bins]],
            samples: 600.0,
        }
    }

    fn judge(c: &DetectorConfig) -> ClassicJudge {
        let (bins, teeth) = (256, 20);
        ClassicJudge::with_filters(
            bins,
            teeth,
            OrderFilter::new(bins, teeth, 2, 0),
            OrderFilter::new(bins, teeth, 2, 1),
            c,
        )
    }

    /// The judge learns for the model judge's two stages, then judges: healthy
    /// revolutions stay below every setpoint with z near the null's, and a local bump
    /// drives the slow statistics past theirs; there is never a depth or DANGER.
    #[test]
    fn learns_then_tells_a_local_change_from_the_null() {
        let c = crate::monitor::tests::embedded_settings();
        let mut j = judge(&c);
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let (bins, teeth) = (256, 20);
        let mut i = 0;
        while j.learning().is_some() {
            let p = j.learning().unwrap();
            assert_eq!(p.stats_target, c.template_revolutions + c.stats_revolutions);
            let o = j.revolution(&revolution(i, bins, teeth, &mut rng, 0.0), 1e4, &c, "t");
            assert!(matches!(o, Outcome::Learning(_)));
            i += 1;
        }
        assert_eq!(i as usize, c.template_revolutions + c.stats_revolutions);
        let b = j.classic_baseline().unwrap();
        assert!(b.variance > 0.0 && b.statistics.iter().all(|m| m.sd > 0.0));
        let mut peak_z = [0.0f64; 5];
        for _ in 0..200 {
            let o = j.revolution(&revolution(i, bins, teeth, &mut rng, 0.0), 1e4, &c, "t");
            i += 1;
            if let Outcome::Judged(jd) = o {
                assert!(
                    !jd.exceed && !jd.danger,
                    "healthy revolution {i}: {:?}",
                    jd.statistics.z
                );
                assert!(jd.ind.estimated_depth_mm.is_none());
                for (p, z) in peak_z.iter_mut().zip(jd.statistics.z) {
                    *p = p.max(z);
                }
            }
        }
        assert!(peak_z.iter().all(|z| *z < 6.0), "healthy peaks {peak_z:?}");
        let mut raised = false;
        for _ in 0..100 {
            let o = j.revolution(&revolution(i, bins, teeth, &mut rng, 1.5), 1e4, &c, "t");
            i += 1;
            if let Outcome::Judged(jd) = o {
                assert!(!jd.danger);
                raised |= jd.exceed;
            }
        }
        assert!(raised, "a bump of 1.5 on 6 bins was not seen");
    }
}

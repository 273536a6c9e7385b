//! The model-based judgement ([`super::judge::Method::Model`]), revolution by
//! revolution: the model residual minus its learnt repeatable part, the fast and slow
//! synchronous averages, the indicators, the baseline's learning, and each judged
//! revolution's setpoints and verdict (above the ALERT setpoint, below the clear level,
//! DANGER on the lower end of the depth range) with the depth estimate.
//!
//! Two ablations run the same code with one part taken out, to measure what it buys:
//! `model-generic-shape` (a unit impulse for the model's crack signature: no severity)
//! and `model-no-template` (no learnt template: the residual's repeatable part stays).
//!
//! What happens across revolutions (persistence, latching, acknowledgement, NOT_OK) is
//! the monitor's (`monitor.rs`); what happens within a frame (angles, model residual,
//! resampling into revolutions) is the monitor's too, on [`super::judge::Processing`]'s
//! buffers.

use super::baseline::{Baseline, Learner, MeanSd};
use super::calibration::Early;
use super::cusum::Sequential;
use super::indicators::{self, MatchedFilter, OrderFilter, peak_window_power};
use super::judge::{
    Average, Averages, Judge, Judgement, Method, Outcome, Progress, Statistics, Window,
};
use super::latch::slots;
use super::predicted::{self, PredictedState, Prediction, Refusal};
use super::reading;
use super::reference::{Reference, order_filter};
use super::resample::Revolution;
use super::sequential::{
    CLEAR_FRACTION, Design, Interval, RateReport, SHIFTS, design_and_implied, revolutions_per_year,
};
use super::settings::DetectorConfig;
use super::shared_work::Pool;
use super::state::{Indicators, Thresholds};
use super::tooth_gain;
use gearwatch_model::signal::stats;
use rustfft::num_complex::Complex;
use std::sync::Arc;

/// The decision statistics of the model judge, as its ALERT reason names them.
const MODEL_STATISTICS: [&str; 4] = [
    "peak power fast",
    "peak power slow",
    "matched filter fast",
    "matched filter slow",
];

/// The sequential decision's statistic, as the ALERT reason names it.
const SEQUENTIAL_STATISTICS: [&str; 1] = ["sequential evidence / threshold"];

/// The sequential decision of a baseline with a null model, and what its thresholds
/// imply.
struct Decision {
    seq: Sequential,
    /// Per lag, 1 / the null σ of the matched output (z = correlation / σ).
    inv_sigma: Vec<f64>,
    /// The configured rate the thresholds were solved for (per year).
    per_year: f64,
    /// The rate they imply (per year) with its 90 % interval, and the share of that
    /// interval the template's estimation error gives.
    implied: (Interval, f64),
}

/// The decision for baseline `b` at the reference's speed and `c`'s rate; `probes` adds
/// probe banks at those run lengths. None for a baseline without a null model or
/// whitening weights.
fn decision_for(
    b: &Baseline,
    r: &Reference,
    c: &DetectorConfig,
    probes: &[f64],
) -> Option<Decision> {
    let null = b.null?;
    if b.matched_weights.is_empty() || null.sigma.is_nan() || null.sigma <= 0.0 {
        return None;
    }
    let per_year_revs = revolutions_per_year(r.speed_rpm, r.teeth);
    let (design, (i, share)) = design_and_implied(&null, c.false_alarms_per_year / per_year_revs);
    let mut seq = Sequential::new(b.bins, design);
    let probe_designs: Vec<(f64, Design)> = probes
        .iter()
        .map(|&a| (a, Design::for_arl(&null, a)))
        .collect();
    seq.set_probes(&probe_designs);
    let year = |v: f64| v * per_year_revs;
    Some(Decision {
        seq,
        inv_sigma: if b.null_lag_sigma.len() == b.bins {
            b.null_lag_sigma.iter().map(|s| 1.0 / s).collect()
        } else {
            vec![1.0 / null.sigma; b.bins]
        },
        per_year: c.false_alarms_per_year,
        implied: (
            Interval {
                estimate: year(i.estimate),
                low: year(i.low),
                high: year(i.high),
            },
            share,
        ),
    })
}

/// The model-based judge of one operating point.
pub(super) struct ModelJudge {
    reference: Arc<Reference>,
    filter: OrderFilter,
    classic: OrderFilter,
    difference: OrderFilter,
    learner: Learner,
    baseline: Option<Baseline>,
    /// The residual's fast and slow averages, as the running sums of its kept orders
    /// 0..=bins/2 (spectra).
    averages: Averages<Complex<f64>>,
    raw: Average,
    window: usize,
    matched: MatchedFilter,
    /// The plain matched filter on the reference's deep signature, which reads a deep
    /// crack's severity where the amplitude on `matched` saturates (None for the
    /// generic shape, and for a reference without one).
    deep: Option<MatchedFilter>,
    /// The whitened matched filter of the baseline (None while learning, or for a
    /// baseline without weights).
    whitened: Option<MatchedFilter>,
    /// The sequential decision, once a baseline with a null model is in use.
    decision: Option<Decision>,
    /// Probe run lengths for every decision made (offline null runs).
    probe_arls: Vec<f64>,
    /// The per-revolution order filter (the same orders as `filter`) in front of the
    /// sequential statistic.
    rev_filter: OrderFilter,
    /// Run [`Processing::revolution`] compiled for AVX2/FMA.
    vector: bool,
    /// Ablations (`[detector] method`): a unit impulse instead of the model's crack
    /// signature (no severity then), and no learnt template (a zero one).
    generic_shape: bool,
    no_template: bool,
    /// While the point is judged with a predicted template: its calibration's learner
    /// (until it has its revolutions), and what the background learning found.
    calibration: Option<Learner>,
    background: Option<Background>,
    /// Per driven tooth, how much larger a crack shows on it than on the ideal tooth
    /// (`crate::tooth_gain`), for the baseline in use: None until first needed after
    /// the baseline changed, then empty where it cannot be had.
    gains: Option<Vec<tooth_gain::ToothGains>>,
    /// The driven tooth a measurable crack was placed on (`crate::reading`) and the z
    /// of the reading that placed it, kept until the crack is no longer measurable.
    crack_tooth: Option<(usize, f64)>,
}

/// The calibration of a predicted template is refined up to this many times its first
/// length (8 × 33 = 264 revolutions at 55/75, against 710 for the learnt baseline).
const REFINE: usize = 8;

/// A judge on a predicted baseline learning this point's own in the background.
#[derive(Debug, Default)]
struct Background {
    /// The prediction's decision exceeded its threshold while learning.
    alarmed: bool,
    /// The learnt baseline was refused (learning stops; the prediction keeps judging).
    refused: Option<Refusal>,
    /// The first cycles' template (the calibration's), which the learnt one is checked
    /// against.
    early: Option<Early>,
}

/// Stores one stage-2 revolution (and its per-revolution values) in `l`.
fn store(l: &mut Learner, slot: usize, delta: f64, r: &[f64], ind: &Indicators, classic_var: f64) {
    l.stored.push((slot, delta, r.to_vec()));
    l.per_rev[0].push(ind.rms);
    l.per_rev[1].push(ind.kurtosis);
    l.per_rev[2].push(ind.residual_rms);
    l.per_rev[3].push(ind.residual_kurtosis);
    l.classic_var.push(classic_var);
}

/// The baseline `l` has learnt at `r`'s operating point with `c`'s averages.
fn finish_at(
    l: &Learner,
    r: &Reference,
    c: &DetectorConfig,
    window: usize,
    filter: &mut OrderFilter,
    matched: &mut MatchedFilter,
    use_template: bool,
) -> Baseline {
    l.finish(
        (r.speed_rpm, r.load_nm),
        [c.fast_average_revolutions, c.slow_average_revolutions],
        window,
        filter,
        matched,
        use_template,
    )
}

/// The generic shape of the `model-generic-shape` ablation: a unit impulse, so that the
/// whitened matched filter becomes the whitened residual itself (no knowledge of what a
/// crack looks like beyond "something local").
fn unit_impulse(bins: usize) -> Vec<f64> {
    let mut v = vec![0.0; bins];
    if let Some(x) = v.first_mut() {
        *x = 1.0;
    }
    v
}

/// Work buffers of [`ModelJudge::revolution_body`], lent by [`SCRATCH`] for one
/// revolution so that judging allocates nothing and every machine's judge of the
/// process uses the same warm ones (`crate::shared_work`).
#[derive(Default)]
struct Scratch {
    pred: Vec<f64>,
    d: Vec<f64>,
    avg: Vec<f64>,
    filt: Vec<f64>,
    filt2: Vec<f64>,
    diff: Vec<f64>,
    corr: Vec<f64>,
}

static SCRATCH: Pool<Scratch> = Pool::new();

/// The whitened matched filter for a baseline's weights (None when it has none).
fn whitened_for(plain: &MatchedFilter, b: &Baseline) -> Option<MatchedFilter> {
    (!b.matched_weights.is_empty()).then(|| plain.whitened(&b.matched_weights))
}

impl ModelJudge {
    /// The stages for reference `r`; `baseline` (a saved one, already matched to the
    /// operating point) skips learning.
    pub(super) fn new(r: Arc<Reference>, baseline: Option<Baseline>, c: &DetectorConfig) -> Self {
        let bins = r.bins;
        let teeth = r.teeth[1] as usize;
        let generic_shape = c.method == Method::ModelGenericShape;
        let no_template = c.method == Method::ModelNoTemplate;
        // A given baseline must be of the same method (the daemon stores the model
        // method's only; offline evaluations learn one per method).
        let matched = if generic_shape {
            MatchedFilter::new(&unit_impulse(bins))
        } else {
            MatchedFilter::new(&r.signature)
        };
        let whitened = baseline.as_ref().and_then(|b| whitened_for(&matched, b));
        let decision = baseline.as_ref().and_then(|b| decision_for(b, &r, c, &[]));
        let deep = (!generic_shape && r.deep_signature.len() == bins)
            .then(|| MatchedFilter::new(&r.deep_signature));
        Self {
            deep,
            decision,
            probe_arls: Vec::new(),
            rev_filter: order_filter(bins, r.teeth[1], r.max_order()),
            filter: order_filter(bins, r.teeth[1], r.max_order()),
            classic: OrderFilter::new(bins, teeth, 2, 0).with_max_order(r.max_order()),
            difference: OrderFilter::new(bins, teeth, 2, 1).with_max_order(r.max_order()),
            learner: Learner::new(
                r.hunting_revolutions(),
                bins,
                c.template_revolutions,
                c.stats_revolutions,
            ),
            baseline,
            averages: Averages::new(
                [c.fast_average_revolutions, c.slow_average_revolutions],
                bins / 2 + 1,
            ),
            raw: Average::new(c.fast_average_revolutions, bins),
            window: ((c.window_teeth * bins as f64 / teeth as f64).round() as usize).max(1),
            whitened,
            vector: crate::resample::vector_paths(),
            matched,
            reference: r,
            generic_shape,
            no_template,
            calibration: None,
            background: None,
            gains: None,
            crack_tooth: None,
        }
    }

    /// Starts from a predicted template instead of learning first
    /// (`crate::predicted`): judging after its calibration's few cycles, this point's
    /// own baseline learnt meanwhile. Ignored with a given baseline, and by the
    /// ablations (the prediction is the model judge's).
    pub(super) fn predicting(mut self, p: Prediction) -> Self {
        if self.baseline.is_some() || self.generic_shape || self.no_template {
            return self;
        }
        let h = self.reference.hunting_revolutions();
        if p.template.coef.len() != h
            || p.template
                .coef
                .iter()
                .any(|c| c[0].len() != self.reference.bins)
        {
            tracing::warn!(
                "predicted template of the wrong shape ({} slots), learning instead",
                p.template.coef.len()
            );
            return self;
        }
        let revs = predicted::calibration_revolutions(h);
        self.calibration = Some(Learner::predicted(
            h,
            self.reference.bins,
            p.template,
            revs,
            p.hint,
        ));
        self.background = Some(Background::default());
        self
    }

    /// Judges with `b` from now on (its whitened filter and sequential decision);
    /// `restart`: the averages start afresh (they were of another template). (Inside
    /// `revolution_body` the same three assignments are written out: its work buffers
    /// hold a borrow of the judge.)
    fn adopt(&mut self, b: Baseline, c: &DetectorConfig, restart: bool) {
        self.whitened = whitened_for(&self.matched, &b);
        self.decision = decision_for(&b, &self.reference, c, &self.probe_arls);
        self.baseline = Some(b);
        self.gains = None;
        if restart {
            self.averages.clear();
            self.raw.clear();
        }
    }

    /// The background learning's baseline is complete: takes it over if it agrees with
    /// the prediction, else keeps the prediction and says why.
    fn take_over_or_refuse(&mut self, c: &DetectorConfig, machine: &str) {
        let b = finish_at(
            &self.learner,
            &self.reference,
            c,
            self.window,
            &mut self.filter,
            &mut self.matched,
            true,
        );
        let Some(bg) = self.background.as_mut() else {
            return;
        };
        let verdict = match &bg.early {
            _ if bg.alarmed => Err(Refusal::AlarmWhileLearning),
            Some(e) => predicted::check_learnt(&b, e, &self.matched, &mut self.filter),
            None => Ok(()),
        };
        // The learnt revolutions are not needed either way.
        self.learner.stored = Vec::new();
        match verdict {
            Ok(()) => {
                tracing::info!(machine = %machine, speed_rpm = b.speed_rpm, "baseline learnt at the predicted point agrees with the prediction: judging with it");
                self.background = None;
                self.adopt(b, c, true);
            }
            Err(why) => {
                tracing::warn!(machine = %machine, "{why}; judging on with the predicted template");
                bg.refused = Some(why);
            }
        }
    }
}

impl Judge for ModelJudge {
    /// Where the detector's vector paths run ([`crate::resample::vector_paths`]) the same
    /// code is compiled for them: its two dozen passes over a revolution's 1024 points
    /// run four-wide instead of the baseline's two. The arithmetic is the same (no
    /// contraction into FMA), so both give the same bits.
    fn revolution(
        &mut self,
        rev: &Revolution,
        fs: f64,
        c: &DetectorConfig,
        machine: &str,
    ) -> Outcome {
        #[cfg(target_arch = "x86_64")]
        if self.vector {
            // SAFETY: `vector` is set only when the CPU has AVX2 and FMA.
            return unsafe { self.revolution_avx2(rev, fs, c, machine) };
        }
        self.revolution_body(rev, fs, c, machine)
    }

    fn restart(&mut self) {
        self.averages.clear();
        self.raw.clear();
        if let Some(d) = &mut self.decision {
            d.seq.reset();
        }
    }

    /// Against the template the revolution would be judged with: the baseline's, else
    /// the calibration's or the learner's (as [`ModelJudge::revolution_body`] picks).
    fn slot_misfit(&mut self, rev: &Revolution, fs: f64, out: &mut Vec<f64>) -> bool {
        if self.no_template {
            return false;
        }
        let r = &rev.signals[1];
        let ratio = self.reference.teeth[1] as f64 / self.reference.teeth[0] as f64;
        let rpm = 60.0 * fs / rev.samples.max(1.0) * ratio;
        let delta = rpm / self.reference.speed_rpm - 1.0;
        let template = match &self.baseline {
            Some(b) => Some(&b.template),
            None => self
                .calibration
                .as_ref()
                .and_then(Learner::template)
                .or(self.learner.template()),
        };
        let Some(t) = template else {
            return false;
        };
        let mut scratch = SCRATCH.take();
        let pred = &mut scratch.pred;
        out.clear();
        for o in 0..self.learner.hunting {
            t.predict(self.learner.slot(rev.index + o as i64), delta, pred);
            out.push(
                r.iter()
                    .zip(pred.iter())
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum(),
            );
        }
        true
    }

    fn sequential(&self) -> Option<&Sequential> {
        self.decision.as_ref().map(|d| &d.seq)
    }

    fn mark(&mut self) {
        if let Some(d) = &mut self.decision {
            d.seq.mark();
        }
    }

    fn set_probes(&mut self, arls: &[f64]) {
        self.probe_arls = arls.to_vec();
        if let (Some(d), Some(b)) = (&mut self.decision, &self.baseline)
            && let Some(null) = b.null
        {
            let designs: Vec<(f64, Design)> = arls
                .iter()
                .map(|&a| (a, Design::for_arl(&null, a)))
                .collect();
            d.seq.set_probes(&designs);
        }
    }

    fn rate_report(&self) -> Option<RateReport> {
        self.decision.as_ref().map(|d| RateReport {
            false_alarms_per_year: d.per_year,
            implied_false_alarms_per_year: d.implied.0,
            template_error_share: d.implied.1,
            thresholds_nats: d
                .seq
                .design()
                .thresholds
                .map(|h| h.is_finite().then_some(h)),
            shifts: SHIFTS,
        })
    }

    fn learning(&self) -> Option<Progress> {
        let l = self.calibration.as_ref().unwrap_or(&self.learner);
        self.baseline.is_none().then(|| Progress {
            template_seen: l.template_seen().min(l.template_target),
            template_target: l.template_target,
            stats_seen: l.stored.len(),
            stats_target: l.stats_target,
        })
    }

    fn baseline(&self) -> Option<&Baseline> {
        // A predicted baseline is not a learnt one: it is never stored.
        self.baseline.as_ref().filter(|_| self.background.is_none())
    }

    fn predicted(&self) -> Option<PredictedState> {
        let bg = self.background.as_ref()?;
        Some(match (&self.calibration, &bg.refused) {
            (Some(l), _) if self.baseline.is_none() => PredictedState::Calibrating {
                seen: l.stored.len(),
                target: l.stats_target,
            },
            (_, Some(r)) => PredictedState::Refused(r.clone()),
            (_, None) => PredictedState::Judging,
        })
    }
}

impl ModelJudge {
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn revolution_avx2(
        &mut self,
        rev: &Revolution,
        fs: f64,
        c: &DetectorConfig,
        machine: &str,
    ) -> Outcome {
        self.revolution_body(rev, fs, c, machine)
    }

    #[inline(always)]
    fn revolution_body(
        &mut self,
        rev: &Revolution,
        fs: f64,
        c: &DetectorConfig,
        machine: &str,
    ) -> Outcome {
        let p = self;
        let (x, r) = (&rev.signals[0], &rev.signals[1]);
        // The revolution's mean driving speed from its length in samples.
        let ratio = p.reference.teeth[1] as f64 / p.reference.teeth[0] as f64;
        let rpm = 60.0 * fs / rev.samples.max(1.0) * ratio;
        let delta = rpm / p.reference.speed_rpm - 1.0;
        // Learning in the background while a predicted template judges; else first.
        // A background baseline completed by the last revolution is taken over (or
        // refused) before this one is judged.
        if p.background.as_ref().is_some_and(|b| b.refused.is_none()) && p.learner.stats_done() {
            p.take_over_or_refuse(c, machine);
        }
        let background = p.background.as_ref().is_some_and(|b| b.refused.is_none());
        if background {
            p.learner.add_template(rev.index, delta, r);
        } else if p.baseline.is_none() && !p.learner.add_template(rev.index, delta, r) {
            return Outcome::Template;
        }
        let slot = p.learner.slot(rev.index);
        let mut scratch = SCRATCH.take();
        let Scratch {
            pred,
            d,
            avg,
            filt,
            filt2,
            diff,
            corr,
        } = &mut *scratch;
        match &p.baseline {
            Some(b) => b.template.predict(slot, delta, pred),
            None => match p
                .calibration
                .as_ref()
                .and_then(Learner::template)
                .or(p.learner.template())
            {
                Some(t) => t.predict(slot, delta, pred),
                None => return Outcome::Template,
            },
        }
        if p.no_template {
            pred.iter_mut().for_each(|v| *v = 0.0);
        }
        d.clear();
        d.extend(r.iter().zip(pred.iter()).map(|(a, b)| a - b));
        let d = &*d;
        // The sequential statistic: this revolution's whitened matched output at every
        // lag, in null σ, into the CUSUM bank, once a decision exists and from the
        // revolution the judgement resumes at (the fast average full again after a gap
        // or a restart: a restarted plant's start-up transient stays out of the
        // evidence, as it stays out of the averages' verdicts). The configured rate is
        // re-read: a changed one (SIGHUP) gives new thresholds.
        if let Some(dec) = p.decision.as_ref()
            && dec.per_year != c.false_alarms_per_year
            && let Some(b) = p.baseline.as_ref()
        {
            p.decision = decision_for(b, &p.reference, c, &p.probe_arls);
        }
        let resumed = p.averages.full(Window::Fast)
            || p.averages.len(Window::Fast) + 1 >= c.fast_average_revolutions;
        p.raw.push(x);
        // This revolution's residual and the raw signal's average (the classic view:
        // its TSA with orders 0..2 and the mesh harmonics removed, through the classic
        // and the difference filter at once) share one forward transform, two real
        // records in one complex FFT. The residual's kept orders feed the sequential
        // statistic and the residual's averages, which are kept as spectra: an
        // average's spectrum is the average of the spectra, so the averages need no
        // forward transform of their own.
        p.raw.mean(avg);
        OrderFilter::forward_pair(&mut p.rev_filter, d, &mut p.classic, avg);
        p.classic.inverse_with(&p.difference, filt, diff);
        p.averages
            .push(&p.rev_filter.spectrum()[..p.reference.bins / 2 + 1]);
        let evidence = match (p.decision.as_mut(), p.whitened.as_mut()) {
            (Some(dec), Some(w)) if resumed => {
                w.correlate_spectrum(p.rev_filter.spectrum(), corr);
                for (v, k) in corr.iter_mut().zip(&dec.inv_sigma) {
                    *v *= k;
                }
                Some(dec.seq.update(corr))
            }
            _ => None,
        };
        let (rms, kurtosis) = stats::rms_and_kurtosis(x);
        let (residual_rms, residual_kurtosis) = stats::rms_and_kurtosis(d);
        let mut ind = Indicators {
            revolution: rev.index,
            rms,
            kurtosis,
            residual_rms,
            residual_kurtosis,
            z_fm4: f64::NAN,
            z_na4: f64::NAN,
            z_ser: f64::NAN,
            m6a: f64::NAN,
            nb4: f64::NAN,
            energy_operator: f64::NAN,
            z_m6a: f64::NAN,
            z_nb4: f64::NAN,
            z_energy_operator: f64::NAN,
            sequential: evidence.map_or(f64::NAN, |e| e.ratio),
            ..Default::default()
        };
        // The classic view's mean and power in one pass (the same bits as apart).
        let (classic_mean, classic_var) = stats::mean_and_power(filt);
        ind.crest_factor = indicators::crest_factor_about(filt, classic_mean);
        ind.sideband_energy_ratio =
            indicators::sideband_energy_ratio(&p.classic.amplitude, p.reference.teeth[1] as usize);
        ind.fm4 = stats::kurtosis(diff);
        // Residual averages, filtered, from their spectra (one inverse transform).
        let slow_full = p.averages.full(Window::Slow);
        let slow = slow_full.then(|| (p.averages.sum(Window::Slow), p.averages.len(Window::Slow)));
        p.filter.from_half_sums(
            p.averages.sum(Window::Fast),
            p.averages.len(Window::Fast),
            slow,
            filt,
            filt2,
        );
        let (fast_mean, ef) = stats::mean_and_power(filt);
        let pf = peak_window_power(filt, p.window);
        // The decision statistic: the whitened matched filter (the plain one while the
        // baseline has no weights) of both averages, through one inverse transform. The
        // plain filter's amplitude (severity) is taken below, only when it is read.
        let slow_spectrum = slow_full.then(|| p.filter.spectrum2());
        let (mf, ms) = match p.whitened.as_mut() {
            Some(w) => w.peaks_of_spectra(p.filter.spectrum(), slow_spectrum),
            None => p
                .matched
                .peaks_of_spectra(p.filter.spectrum(), slow_spectrum),
        };
        ind.matched_fast = mf;
        ind.tsa_residual_rms = ef.sqrt();
        ind.tsa_residual_kurtosis = stats::rms_and_kurtosis_about(filt, fast_mean).1;
        ind.peak_power_fast = pf;
        let ps = if slow_full {
            peak_window_power(filt2, p.window)
        } else {
            f64::NAN
        };
        ind.matched_slow = ms;
        ind.peak_power_slow = ps;
        if background && p.learner.template().is_some() && !p.learner.stats_done() {
            store(&mut p.learner, slot, delta, r, &ind, classic_var);
        }
        // The calibration: its first cycles start the judgement; then, doubled up to
        // `REFINE` times as many, each gives a finer template (the error of a slot's
        // mean halves) and lower thresholds, until the point's own baseline takes
        // over. A refinement is skipped, and refining stops, once evidence builds up
        // (above the clear level) or an alarm was raised: the new template would take
        // in what the evidence is of, and the decision would start afresh.
        let first = p.baseline.is_none();
        let building = p.background.as_ref().is_some_and(|b| b.alarmed)
            || evidence.is_some_and(|e| e.ratio >= CLEAR_FRACTION);
        if !first && building {
            p.calibration = None;
        }
        if let Some(cal) = p.calibration.as_mut() {
            store(cal, slot, delta, r, &ind, classic_var);
            if cal.stats_done() {
                let b = finish_at(
                    cal,
                    &p.reference,
                    c,
                    p.window,
                    &mut p.filter,
                    &mut p.matched,
                    true,
                );
                tracing::info!(machine = %machine, speed_rpm = b.speed_rpm, revolutions = cal.stored.len(), "predicted template calibrated: judging with it while learning this point's baseline");
                let early = first.then(|| Early::new(cal.stored.clone()));
                cal.keep_raised(&b);
                let first_target = predicted::calibration_revolutions(cal.hunting);
                if cal.stats_target < REFINE * first_target {
                    cal.stats_target *= 2;
                } else {
                    p.calibration = None;
                }
                // The averages go on: they were of the same (predicted) template.
                p.whitened = whitened_for(&p.matched, &b);
                p.decision = decision_for(&b, &p.reference, c, &p.probe_arls);
                p.baseline = Some(b);
                p.gains = None;
                if let (Some(e), Some(bg)) = (early, p.background.as_mut()) {
                    bg.early = Some(e);
                }
            }
            if first {
                return Outcome::Learning(ind);
            }
        }
        if p.baseline.is_none() {
            store(&mut p.learner, slot, delta, r, &ind, classic_var);
            if p.learner.stats_done() {
                let use_template = !p.no_template;
                let b = finish_at(
                    &p.learner,
                    &p.reference,
                    c,
                    p.window,
                    &mut p.filter,
                    &mut p.matched,
                    use_template,
                );
                tracing::info!(machine = %machine, speed_rpm = b.speed_rpm, "baseline learnt");
                // The averages restart on the final template.
                p.whitened = whitened_for(&p.matched, &b);
                p.decision = decision_for(&b, &p.reference, c, &p.probe_arls);
                p.baseline = Some(b);
                p.gains = None;
                p.averages.clear();
                p.raw.clear();
            }
            return Outcome::Learning(ind);
        }
        if !p.averages.full(Window::Fast) {
            return Outcome::Learning(ind);
        }
        let Some(b) = p.baseline.as_ref() else {
            return Outcome::Learning(ind);
        };
        ind.na4 = indicators::na4_star(filt, b.classic_variance);
        ind.rms_change_pct = stats::relative_change_pct(ind.rms, b.rms.mean);
        ind.kurtosis_change_pct = stats::relative_change_pct(ind.kurtosis, b.kurtosis.mean);
        ind.residual_rms_change_pct =
            stats::relative_change_pct(ind.residual_rms, b.residual_rms.mean);
        ind.residual_kurtosis_change_pct =
            stats::relative_change_pct(ind.residual_kurtosis, b.residual_kurtosis.mean);
        let z_or_nan = |m: &MeanSd, v: f64| if v.is_nan() { f64::NAN } else { m.z(v) };
        ind.z_fast = b.peak_fast.z(pf);
        ind.z_slow = z_or_nan(&b.peak_slow, ps);
        ind.z_matched_fast = b.matched_fast.z(mf);
        ind.z_matched_slow = z_or_nan(&b.matched_slow, ms);
        let setpoint = |m: &MeanSd, k: f64| m.setpoint(k, c.floor_pct);
        let th = Thresholds {
            alert_fast: setpoint(&b.peak_fast, c.alert_sigma),
            alert_slow: setpoint(&b.peak_slow, c.alert_sigma_slow),
            clear_fast: b.peak_fast.mean + c.clear_sigma * b.peak_fast.sd,
            clear_slow: b.peak_slow.mean + c.clear_sigma * b.peak_slow.sd,
            alert_matched_fast: setpoint(&b.matched_fast, c.alert_sigma),
            alert_matched_slow: setpoint(&b.matched_slow, c.alert_sigma_slow),
            clear_matched_fast: b.matched_fast.mean + c.clear_sigma * b.matched_fast.sd,
            clear_matched_slow: b.matched_slow.mean + c.clear_sigma * b.matched_slow.sd,
            danger_depth_mm: c.danger_depth_mm,
            sequential_nats: p.decision.as_ref().map(|d| {
                d.seq
                    .design()
                    .thresholds
                    .map(|h| h.is_finite().then_some(h))
            }),
        };
        // With a null model the sequential statistic alone decides (its thresholds are
        // the configured rate's); without one, the fixed averages' σ setpoints do.
        let (exceed, below) = match (&p.decision, evidence) {
            (Some(dec), Some(e)) => (e.ratio >= 1.0, dec.seq.below_clear()),
            _ => (
                pf > th.alert_fast
                    || ps > th.alert_slow
                    || mf > th.alert_matched_fast
                    || ms > th.alert_matched_slow,
                // A slow average not yet full (NaN) does not hold the condition up.
                pf < th.clear_fast
                    && (ps.is_nan() || ps < th.clear_slow)
                    && mf < th.clear_matched_fast
                    && (ms.is_nan() || ms < th.clear_matched_slow),
            ),
        };
        // Severity: the matched amplitude of the fast average when it is clearly out of
        // the null, else of the slow one, through the model's sweep of the same amplitude.
        // Within the null (z < 3) nothing is measurable and the estimate is 0; above it
        // the maximum sits on the crack's lag, where the noise is the per-lag spread.
        let fast_chosen = ind.z_matched_fast > 10.0 || ms.is_nan();
        let (z, sd) = if fast_chosen {
            (ind.z_matched_fast, b.matched_lag_fast.sd)
        } else {
            (ind.z_matched_slow, b.matched_lag_slow.sd)
        };
        // The plain matched amplitude of the chosen average (one more inverse transform,
        // only once the reading is out of the null; the statistic itself when the
        // baseline has no whitening weights).
        let a_sig = if z < 3.0 {
            0.0
        } else {
            match (p.whitened.is_some(), fast_chosen) {
                (false, true) => mf,
                (false, false) => ms,
                (true, true) => p.matched.peak_of_spectrum(p.filter.spectrum()),
                (true, false) => p.matched.peak_of_spectrum(p.filter.spectrum2()),
            }
        };
        let reference = &p.reference;
        // Past a sweep's end the amplitude on the signature no longer tells depths apart
        // (it saturates): there the same average's amplitude on the deep signature reads
        // them (one more inverse transform, only then). Past that too, the estimate is
        // the deepest swept point, a lower bound. The range spans every crack geometry
        // of the reference's family whose amplitude at some depth lies within the
        // measured amplitude ± 2σ, up to the depth at which the model takes the tooth
        // as broken. Always a value and a range.
        // (A generic shape's amplitude is not the sweep's: no severity, no DANGER.)
        let danger = if p.generic_shape {
            false
        } else {
            let spectrum = if fast_chosen {
                p.filter.spectrum()
            } else {
                p.filter.spectrum2()
            };
            // The tooth the crack is on, and how much larger its own and its
            // neighbours' errors make a crack there show than the sweeps' ideal tooth
            // (`crate::reading`; one more inverse transform for the lag, only while a
            // crack is measurable).
            let gains: &[tooth_gain::ToothGains] = if a_sig > 0.0 && c.severity_tooth_errors {
                p.gains.get_or_insert_with(|| {
                    reference
                        .interaction
                        .as_ref()
                        .and_then(|i| i.gains(&b.template, b.bins, &b.matched_weights))
                        .filter(|g| g.len() == reference.teeth[1] as usize)
                        .unwrap_or_default()
                })
            } else {
                &[]
            };
            // The tooth is placed on the clearest reading yet (the largest z) whose
            // amplitude lies within the assumed geometry's near sweep: there the crack's
            // response has the signature's shape, so its peak lag falls on its tooth (a
            // deep crack's response moves away and may peak a tooth off). Kept while the
            // crack stays measurable.
            if a_sig <= 0.0 {
                p.crack_tooth = None;
            } else if !gains.is_empty()
                && p.crack_tooth.is_none_or(|(_, z0)| z > z0)
                && reference.depth_for_matched(a_sig).is_some()
            {
                let lag = p.matched.peak_lag_of_spectrum(spectrum);
                let t = tooth_gain::tooth_at_lag(lag, reference.bins, gains.len());
                p.crack_tooth = Some((t, z));
            } else if p.crack_tooth.is_none() && !gains.is_empty() {
                // Found deep at once: the deep signature's lag places it.
                if let Some(m) = p.deep.as_mut() {
                    let lag = m.peak_lag_of_spectrum(spectrum);
                    let t = tooth_gain::tooth_at_lag(lag, reference.bins, gains.len());
                    p.crack_tooth = Some((t, z));
                }
            }
            let deep_filter = &mut p.deep;
            let s = reading::read(
                reference,
                gains,
                p.crack_tooth.map(|t| t.0),
                a_sig,
                sd,
                || deep_filter.as_mut().map(|m| m.peak_of_spectrum(spectrum)),
            );
            ind.cracked_tooth = s.tooth;
            ind.tooth_gain = s.gain;
            ind.estimated_depth_mm = Some(s.depth * 1e3);
            let [lo, hi] = s.depth_range;
            ind.depth_range_mm = Some([lo * 1e3, hi * 1e3]);
            // The same amplitudes as the stiffness the cracked tooth has lost.
            ind.stiffness_loss_pct = Some(100.0 * s.loss);
            ind.stiffness_loss_range_pct = Some(s.loss_range.map(|l| 100.0 * l));
            // DANGER on evidence: the lower end of the depth range, not the point
            // estimate, has to pass the setpoint, so an uncertain estimate does not trip it.
            exceed && lo * 1e3 >= c.danger_depth_mm
        };
        if let Some(bg) = p.background.as_mut() {
            bg.alarmed |= exceed;
        }
        let sequential = p.decision.is_some() && evidence.is_some();
        let statistics = if sequential {
            Statistics {
                signal: "residual",
                names: &SEQUENTIAL_STATISTICS,
                z: slots(&[ind.sequential]),
                sigma: slots(&[1.0]),
            }
        } else {
            Statistics {
                signal: "residual",
                names: &MODEL_STATISTICS,
                z: slots(&[
                    ind.z_fast,
                    ind.z_slow,
                    ind.z_matched_fast,
                    ind.z_matched_slow,
                ]),
                sigma: slots(&[
                    c.alert_sigma,
                    c.alert_sigma_slow,
                    c.alert_sigma,
                    c.alert_sigma_slow,
                ]),
            }
        };
        Outcome::Judged(Judgement {
            ind,
            thresholds: th,
            exceed,
            danger,
            below,
            statistics,
            persistence: if sequential { [1, 1] } else { c.persistence },
        })
    }
}

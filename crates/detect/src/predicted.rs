//! Judging an operating point no baseline was learnt at, at once: the healthy template
//! predicted there by the model from a baseline learnt elsewhere (`predict`), its null
//! calibrated on the first few hunting cycles at the new point, and the baseline learnt
//! there meanwhile taken over only if it agrees with the prediction.
//!
//! Why a short calibration and not none: the noise level and spectrum at a new speed or
//! load differ from the source's, and the false-alarm rate rests on the per-lag σ of
//! the whitened matched output. A few cycles (at least 32 revolutions) give that σ
//! pooled over a thousand lags to a few per cent, and the slots' means over them measure
//! how far the prediction is off at this point: that error repeats every cycle, so it
//! enters the null model as the template's error (`NullModel::slot_var`, `bias_var`),
//! as a learnt template's finite-sample error does, and the thresholds solved for the
//! configured rate grow with it.
//!
//! Why the learnt baseline is checked: a crack that starts or grows while the new point
//! is learnt would be learnt as healthy. The judge keeps judging with the prediction
//! while it learns, and refuses the learnt baseline (with the reason) if the
//! prediction's decision raised an alarm meanwhile, or if the learnt template exceeds
//! the one of the first cycles at the point (the calibration's, [`Early`]) by a crack's
//! signature by more than their noise explains. (Against the prediction itself the
//! check would be blind to all but large cracks: the prediction's own error is
//! heavier-tailed over the lags than a Gaussian, and a healthy learnt baseline differed
//! from it by z 5.1 at a 1250 rpm step, beyond a 10⁻³ setpoint of 4.7.)

use super::baseline::{Baseline, Template};
use super::calibration::{Early, Hint};
use super::indicators::{MatchedFilter, OrderFilter};
use super::predict::{self, Kernels, Source};
use super::sequential::normal_cdf;
use gearwatch_model::rotor::Gearbox;
use gearwatch_model::rotor::sim::SimError;

/// A predicted template handed to a judge, with what the baseline it was predicted
/// from lends its calibration.
#[derive(Debug, Clone)]
pub struct Prediction {
    pub template: Template,
    pub hint: Hint,
    /// The source baseline's operating point (rpm, N·m).
    pub from: (f64, f64),
}

/// Where a judge that started from a prediction stands.
#[derive(Debug, Clone, PartialEq)]
pub enum PredictedState {
    /// Collecting the calibration's revolutions (not judging yet).
    Calibrating { seen: usize, target: usize },
    /// Judging with the predicted template, learning this point's baseline meanwhile.
    Judging,
    /// Judging with the predicted template; the baseline learnt here was refused.
    Refused(Refusal),
}

/// The prediction at `point` from `from` ([`predict_template`]); None when `from` has
/// no null model (a baseline saved by an older version).
pub fn prediction_for(
    gb: &Gearbox,
    from: &Baseline,
    point: (f64, f64),
    channel: usize,
    bins: usize,
) -> Result<Option<Prediction>, SimError> {
    let Some(null) = from.null else {
        return Ok(None);
    };
    Ok(Some(Prediction {
        template: predict_template(gb, from, point, channel, bins)?,
        hint: Hint::new(
            null,
            from.matched_weights.clone(),
            from.null_lag_sigma.clone(),
        ),
        from: (from.speed_rpm, from.load_nm),
    }))
}

/// Revolutions the null is calibrated on at a predicted point: whole hunting cycles, at
/// least three per slot and at least 32 in all (the null's estimate needs them). A
/// slot's mean needs a second revolution to tell noise from the prediction's error;
/// with two, on the 19/48 rig (38 revolutions), the per-lag variances measured from
/// the pairs were too low where the prediction errs with the speed fluctuation (both
/// revolutions of a slot at nearly the same speed), and its +20 % speed and +60 % load
/// steps raised false alarms in 5 of 12 runs even with [`crate::calibration`]'s
/// raised lags; with three (57) in none of 12.
pub fn calibration_revolutions(hunting: usize) -> usize {
    let h = hunting.max(1);
    h * 3usize.max(32usize.div_ceil(h))
}

/// Relative speed step of the side kernels the predicted speed terms come from
/// ([`predict::ToothSpectra::template_with_step`]). At the 1250 rpm step of
/// `tests/unseen_point.rs` the learnt template's speed term was matched best from
/// ±5 % (predicted minus learnt 0.55 σ RMS per slot against 1.59 σ from ±0.2 %, the
/// template's own scale, and 0.75 σ from ±2 %).
pub const SPEED_STEP: f64 = 0.05;

/// The healthy template at `point` (rpm, N·m), `bins` per revolution, predicted from
/// the learnt baseline `from`: the plant's teeth identified from its template on the
/// model's kernels at its own point, and the model's response to them at `point`, with
/// `from`'s speed terms' scale. Nominal bearings: the transfer path is the model's.
/// Simulates 4 kernel sets (7 short runs each; about 2 s at 1000 rpm).
pub fn predict_template(
    gb: &Gearbox,
    from: &Baseline,
    point: (f64, f64),
    channel: usize,
    bins: usize,
) -> Result<Template, SimError> {
    let k0 = Kernels::build(gb, (from.speed_rpm, from.load_nm), channel, None, &[])?;
    let spectra = predict::identify(&[Source {
        template: &from.template,
        bins: from.bins,
        weights: &from.matched_weights,
        kernels: &k0,
    }])
    .ok_or_else(|| SimError::Invalid("the learnt template gives no equations".into()))?;
    let scale = from.template.scale;
    let ks = predict::kernels_at(gb, point, channel, SPEED_STEP, &[])?;
    Ok(spectra.template_with_step([&ks[0], &ks[1], &ks[2]], bins, SPEED_STEP, scale))
}

/// Each slot's mean (of `means`) as the whitened matched output per lag, in units of the
/// per-lag null σ (`lag_sigma`, or `sigma` at every lag when empty).
fn slot_z(
    means: &[(usize, Vec<f64>)],
    filter: &mut OrderFilter,
    whitened: &mut MatchedFilter,
    sigma: f64,
    lag_sigma: &[f64],
) -> Vec<(usize, Vec<f64>)> {
    let mut corr = Vec::new();
    means
        .iter()
        .filter(|(n, _)| *n > 0)
        .map(|(n, m)| {
            filter.spectrum_only(m);
            whitened.correlate_spectrum(filter.spectrum(), &mut corr);
            let z = corr
                .iter()
                .enumerate()
                .map(|(j, v)| v / lag_sigma.get(j).copied().unwrap_or(sigma))
                .collect();
            (*n, z)
        })
        .collect()
}

/// Why a baseline learnt at a predicted point was not taken over.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// The prediction's decision raised an alarm while the baseline was learnt: the
    /// revolutions it was learnt from may hold a crack.
    AlarmWhileLearning,
    /// The learnt template exceeds the first cycles' by the crack's signature: `z` (the
    /// largest cycle-mean whitened matched difference over both templates' noise) at
    /// least `setpoint`.
    CrackSignature { z: f64, setpoint: f64 },
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::AlarmWhileLearning => write!(
                f,
                "the baseline learnt here was refused: an alarm was raised while it was learnt"
            ),
            Self::CrackSignature { z, setpoint } => write!(
                f,
                "the baseline learnt here was refused: it exceeds the first cycles' template by a crack's signature (z {z:.1}, setpoint {setpoint:.1})"
            ),
        }
    }
}

/// One-sided standard normal quantile: the z whose upper tail is `p` (bisection).
fn upper_quantile(p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 40.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if 1.0 - normal_cdf(mid) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Probability that a healthy learnt baseline is refused for its signature: small, a
/// refusal keeps the prediction judging (the cost of a wrong one is only that the
/// learnt baseline's smaller error is not used).
pub const REFUSAL_PROBABILITY: f64 = 1e-3;

/// Checks the baseline `learnt` at a point against the first cycles there (`early`,
/// the calibration's revolutions, taken while the prediction judged): a crack that
/// started or grew while the point was learnt is in the learnt template and not in
/// those revolutions, whose residual against the learnt template then carries the
/// signature inverted. Per slot the mean of the early revolutions less the learnt
/// template at their own speed deviations, as the learnt baseline's whitened matched
/// output per lag over its σ, averaged over the cycle; against its noise (1/c per slot
/// of c revolutions, and the learnt template's own `bias_var`), one-sided, at the
/// Gaussian maximum over the learnt null's effective lags for [`REFUSAL_PROBABILITY`].
/// A crack already there in the first cycles is not this check's: the decision judges
/// it as any crack.
pub fn check_learnt(
    learnt: &Baseline,
    early: &Early,
    matched: &MatchedFilter,
    filter: &mut OrderFilter,
) -> Result<(), Refusal> {
    let Some(nl) = learnt.null else {
        return Ok(());
    };
    let h = learnt.template.coef.len();
    if learnt.matched_weights.is_empty() || early.revolutions.iter().any(|r| r.0 >= h) {
        return Ok(());
    }
    let mut means: Vec<(usize, Vec<f64>)> = vec![(0, vec![0.0; learnt.bins]); h];
    let mut pred = Vec::new();
    for (slot, delta, r) in &early.revolutions {
        learnt.template.predict(*slot, *delta, &mut pred);
        let m = &mut means[*slot];
        m.0 += 1;
        m.1.iter_mut()
            .zip(r.iter().zip(&pred))
            .for_each(|(a, (v, p))| *a += v - p);
    }
    for (n, m) in &mut means {
        if *n > 0 {
            let k = 1.0 / *n as f64;
            m.iter_mut().for_each(|v| *v *= k);
        }
    }
    let mut whitened = matched.whitened(&learnt.matched_weights);
    let z = slot_z(
        &means,
        filter,
        &mut whitened,
        nl.sigma,
        &learnt.null_lag_sigma,
    );
    let slots = z.len().max(1) as f64;
    let lags = z.first().map_or(0, |s| s.1.len());
    let mut cycle = vec![0.0; lags];
    let mut noise = nl.bias_var;
    for (n, zs) in &z {
        noise += 1.0 / (*n as f64 * slots * slots);
        cycle.iter_mut().zip(zs).for_each(|(c, v)| *c += v / slots);
    }
    let worst = -cycle.iter().copied().fold(f64::MAX, f64::min) / noise.sqrt().max(1e-9);
    let setpoint = upper_quantile(REFUSAL_PROBABILITY / nl.lags.max(1.0));
    if worst >= setpoint {
        return Err(Refusal::CrackSignature { z: worst, setpoint });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibration_takes_whole_cycles_of_at_least_32_revolutions() {
        assert_eq!(calibration_revolutions(11), 33);
        assert_eq!(calibration_revolutions(19), 57);
        assert_eq!(calibration_revolutions(1), 32);
        assert_eq!(calibration_revolutions(40), 120);
    }

    #[test]
    fn the_upper_quantile_inverts_the_normal_tail() {
        for p in [0.5, 0.025, 1e-3, 1e-6] {
            let z = upper_quantile(p);
            assert!(
                (1.0 - normal_cdf(z) - p).abs() < 1e-6 * p.max(1e-3),
                "{p}: {z}"
            );
        }
        assert!((upper_quantile(0.025) - 1.959_964).abs() < 1e-4);
    }
}

//! The per-revolution judgement behind a trait, and the processing of one operating
//! point that feeds it.
//!
//! A [`Judge`] turns each angle-domain revolution of the driven gear into an
//! [`Outcome`]: still learning, or judged (indicators, setpoints, above the ALERT
//! setpoint or below the clear level, DANGER evidence). Two implementations, chosen by
//! `[detector] method` ([`Method`]):
//! - [`Method::Model`] (`model_judge.rs`): the model residual minus its learnt repeatable
//!   part, the model's crack signature as a matched filter, severity from the model's
//!   depth sweep.
//! - [`Method::Classic`] (`classic_judge.rs`): model-free, as condition-monitoring
//!   toolboxes ship it: the time-synchronous average of the raw signal, its residual and
//!   difference signal, FM4, NA4* and the sideband energy ratio against baseline
//!   setpoints. No severity.
//!
//! Both feed the same alarm logic (the monitor's persistence, hysteresis, latching and
//! NOT_OK), so a comparison of the two in `gearctl evaluate` compares only what each sees.
//! `processing.rs` owns what both need per frame (the reference of the operating point,
//! the angle resampler, the frame's work buffers) and the judge in use.

use super::baseline::Baseline;
use super::cusum::Sequential;
pub use super::latch::Statistics;
pub use super::method::Method;
use super::resample::Revolution;
use super::settings::DetectorConfig;
use super::state::{Indicators, Thresholds};
use std::collections::VecDeque;

/// Learning progress, for the NOT_OK reason: (seen, target) of the template stage (0 of
/// 0 for a judge without one) and of the statistics stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub template_seen: usize,
    pub template_target: usize,
    pub stats_seen: usize,
    pub stats_target: usize,
}

/// What one revolution gave. Held by value, not boxed: a revolution allocates nothing
/// in steady state (the variants' size difference costs a copy of a few hundred bytes).
#[allow(clippy::large_enum_variant)]
pub(super) enum Outcome {
    /// The template is still being learnt: nothing to report.
    Template,
    /// Not judged (statistics being learnt, or the fast average refilling): the
    /// indicators so far.
    Learning(Indicators),
    /// Judged against the baseline.
    Judged(Judgement),
}

/// A judged revolution.
#[derive(Clone)]
pub(super) struct Judgement {
    pub(super) ind: Indicators,
    pub(super) thresholds: Thresholds,
    /// Some statistic above its ALERT setpoint.
    pub(super) exceed: bool,
    /// The evidence for DANGER holds this revolution (the model: the lower end of the
    /// depth range at or past the setpoint; the classic judge has no severity: never).
    pub(super) danger: bool,
    /// Every statistic below its clear level.
    pub(super) below: bool,
    /// The statistics behind `exceed`, for the ALERT reason.
    pub(super) statistics: Statistics,
    /// ALERT persistence [M, N]: the configured one for fixed averages, [1, 1] for a
    /// sequential statistic (it accumulates its own evidence).
    pub(super) persistence: [usize; 2],
}

/// One way of judging revolutions. Implementations allocate nothing per revolution once
/// their baseline is learnt (`tests/detector_alloc.rs`).
pub(super) trait Judge: Send {
    /// One revolution of the driven gear (signals: original, model residual) at output
    /// sample rate `fs`.
    fn revolution(
        &mut self,
        rev: &Revolution,
        fs: f64,
        c: &DetectorConfig,
        machine: &str,
    ) -> Outcome;
    /// Forgets the averages (after a gap or restart); the baseline stays.
    fn restart(&mut self);
    /// The misfit Σ(r − template)² of the revolution's model residual against the
    /// template's slot for the revolution counted `rev.index + o`, for every o of the
    /// hunting cycle, into `out` (the hunting phase's search, [`crate::hunting`]).
    /// False when there is no template to score against.
    fn slot_misfit(&mut self, _rev: &Revolution, _fs: f64, _out: &mut Vec<f64>) -> bool {
        false
    }
    /// Learning progress while learning; None once the baseline is ready.
    fn learning(&self) -> Option<Progress>;
    /// The model baseline (what `--baseline` saves and loads); None for a judge whose
    /// baseline is of another kind or not yet learnt.
    fn baseline(&self) -> Option<&Baseline>;
    /// Whether it reads the model residual (the revolution's second signal). A judge
    /// that does not spares the monitor the healthy model's evaluation per sample; the
    /// second signal is then zero.
    fn uses_model_residual(&self) -> bool {
        true
    }
    /// The sequential decision's state, when it decides.
    fn sequential(&self) -> Option<&Sequential> {
        None
    }
    /// Starts the sequential decision's shift tracker from the next revolution (offline
    /// evaluations, at a crack's onset).
    fn mark(&mut self) {}
    /// Probe banks at these run lengths to a false alarm (offline null runs), from now
    /// on and in every baseline learnt later.
    fn set_probes(&mut self, _arls: &[f64]) {}
    /// The sequential decision's configured and implied false-alarm rates; None when no
    /// sequential decision is in use.
    fn rate_report(&self) -> Option<super::sequential::RateReport> {
        None
    }
    /// Where a judge that started from a predicted template stands (None: it did not,
    /// or it has taken over the baseline learnt at this point).
    fn predicted(&self) -> Option<super::predicted::PredictedState> {
        None
    }
}

/// Synchronous average of the last K revolutions (running sum).
pub(super) struct Average {
    k: usize,
    ring: VecDeque<Vec<f64>>,
    sum: Vec<f64>,
}

impl Average {
    pub(super) fn new(k: usize, bins: usize) -> Self {
        Self {
            k,
            ring: VecDeque::with_capacity(k + 1),
            sum: vec![0.0; bins],
        }
    }
    #[inline(always)]
    pub(super) fn push(&mut self, d: &[f64]) {
        for (s, v) in self.sum.iter_mut().zip(d) {
            *s += v;
        }
        // The revolution leaving the window lends its buffer to the one entering.
        let leaving = if self.ring.len() >= self.k {
            self.ring.pop_front()
        } else {
            None
        };
        let mut slot = if let Some(old) = leaving {
            for (s, v) in self.sum.iter_mut().zip(&old) {
                *s -= v;
            }
            old
        } else {
            Vec::with_capacity(d.len())
        };
        slot.clear();
        slot.extend_from_slice(d);
        self.ring.push_back(slot);
    }
    pub(super) fn full(&self) -> bool {
        self.ring.len() == self.k
    }
    /// Revolutions in the average now.
    pub(super) fn len(&self) -> usize {
        self.ring.len()
    }
    #[inline(always)]
    pub(super) fn mean(&self, out: &mut Vec<f64>) {
        out.clear();
        let n = self.ring.len().max(1) as f64;
        out.extend(self.sum.iter().map(|s| s / n));
    }
    pub(super) fn clear(&mut self) {
        self.ring.clear();
        self.sum.iter_mut().for_each(|s| *s = 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The running sum is the mean of the last K revolutions, also after the window
    /// slides, and a cleared average starts again from nothing.
    #[test]
    fn the_average_is_the_mean_of_the_last_k_revolutions() {
        let mut a = Average::new(3, 2);
        let mut m = Vec::new();
        for (i, r) in [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]]
            .iter()
            .enumerate()
        {
            a.push(r);
            assert_eq!(a.full(), i >= 2);
        }
        a.mean(&mut m);
        assert_eq!(m, vec![5.0, 6.0]);
        a.clear();
        assert!(!a.full());
        a.push(&[2.0, 2.0]);
        a.mean(&mut m);
        assert_eq!(m, vec![2.0, 2.0]);
    }
}

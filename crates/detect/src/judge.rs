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
    #[cfg(test)]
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

/// Which window of [`Averages`].
#[derive(Clone, Copy)]
pub(super) enum Window {
    Fast = 0,
    Slow = 1,
}

/// The fast and the slow synchronous average of one signal (running sums of its last
/// `k[0]` and `k[1]` revolutions) over one ring of revolutions: the fast window is the
/// newest part of the slow one, so each revolution is stored once, and one pass over it
/// updates both sums. Each sum adds and subtracts in the same order as an [`Average`]
/// of its own (the same bits). `T`: f64 for records, complex for spectra (an average's
/// spectrum is the average of the spectra).
pub(super) struct Averages<T = f64> {
    k: [usize; 2],
    ring: VecDeque<Vec<T>>,
    sum: [Vec<T>; 2],
    /// What a window subtracts while no revolution leaves it.
    zeros: Vec<T>,
}

impl<T> Averages<T>
where
    T: Copy + Default + std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::AddAssign,
{
    pub(super) fn new(k: [usize; 2], len: usize) -> Self {
        let k = k.map(|v| v.max(1));
        Self {
            k,
            ring: VecDeque::with_capacity(k[0].max(k[1]) + 1),
            sum: [vec![T::default(); len], vec![T::default(); len]],
            zeros: vec![T::default(); len],
        }
    }

    #[inline(always)]
    pub(super) fn push(&mut self, d: &[T]) {
        let len = self.ring.len();
        // The revolution leaving each window (None while the window fills).
        let leaving = |w: usize| (len >= self.k[w]).then(|| len - self.k[w]);
        let (lf, ls) = (leaving(0), leaving(1));
        let [sf, ss] = &mut self.sum;
        let n = d.len().min(sf.len()).min(ss.len());
        let (sf, ss, d) = (&mut sf[..n], &mut ss[..n], &d[..n]);
        // A window with no revolution leaving subtracts zeros: (s + v) − 0 is s + v.
        let of = lf.map_or(&self.zeros[..], |i| &self.ring[i][..]);
        let os = ls.map_or(&self.zeros[..], |i| &self.ring[i][..]);
        let (of, os) = (&of[..n.min(of.len())], &os[..n.min(os.len())]);
        for ((((a, b), v), x), y) in sf.iter_mut().zip(ss.iter_mut()).zip(d).zip(of).zip(os) {
            *a = (*a + *v) - *x;
            *b = (*b + *v) - *y;
        }
        // The revolution leaving the ring lends its buffer to the one entering.
        let mut slot = if len >= self.k[0].max(self.k[1]) {
            self.ring.pop_front().unwrap_or_default()
        } else {
            Vec::with_capacity(d.len())
        };
        slot.clear();
        slot.extend_from_slice(d);
        self.ring.push_back(slot);
    }

    /// Revolutions in window `w` now.
    pub(super) fn len(&self, w: Window) -> usize {
        self.ring.len().min(self.k[w as usize])
    }

    pub(super) fn full(&self, w: Window) -> bool {
        self.ring.len() >= self.k[w as usize]
    }

    /// The running sum of window `w` (divide by [`Averages::len`] for the mean).
    pub(super) fn sum(&self, w: Window) -> &[T] {
        &self.sum[w as usize]
    }

    pub(super) fn clear(&mut self) {
        self.ring.clear();
        self.sum
            .iter_mut()
            .for_each(|s| s.iter_mut().for_each(|v| *v = T::default()));
    }
}

impl Averages<f64> {
    #[inline(always)]
    pub(super) fn mean(&self, w: Window, out: &mut Vec<f64>) {
        out.clear();
        let n = self.len(w).max(1) as f64;
        out.extend(self.sum[w as usize].iter().map(|s| s / n));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both windows of one ring give what two separate averages give, bit for bit,
    /// while they fill, once they slide, and after a clear; also with the fast window
    /// the longer one.
    #[test]
    fn the_two_windows_equal_two_averages() {
        for (kf, ks) in [(3, 7), (4, 4), (5, 2)] {
            let mut pair = Averages::new([kf, ks], 3);
            let (mut f, mut s) = (Average::new(kf, 3), Average::new(ks, 3));
            let (mut m1, mut m2) = (Vec::new(), Vec::new());
            let mut x = 0.3_f64;
            for i in 0..40 {
                if i == 25 {
                    pair.clear();
                    f.clear();
                    s.clear();
                }
                let r: Vec<f64> = (0..3)
                    .map(|_| {
                        x = (x * 3.7 + 0.11).fract();
                        x * 10.0 - 5.0
                    })
                    .collect();
                pair.push(&r);
                f.push(&r);
                s.push(&r);
                assert_eq!(pair.full(Window::Fast), f.full());
                assert_eq!(pair.full(Window::Slow), s.full());
                assert_eq!(pair.len(Window::Fast), f.len());
                pair.mean(Window::Fast, &mut m1);
                f.mean(&mut m2);
                assert_eq!(m1, m2, "fast, revolution {i}");
                pair.mean(Window::Slow, &mut m1);
                s.mean(&mut m2);
                assert_eq!(m1, m2, "slow, revolution {i}");
            }
        }
    }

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

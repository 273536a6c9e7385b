//! The processing of one operating point: the reference (the detector's model at that
//! point), the angle resampler that cuts frames into driven-gear revolutions, the
//! monitor's per-frame work buffers, and the [`Judge`] of each revolution, chosen by
//! `[detector] method` (`judge.rs` says what a judge is; `model_judge.rs` and
//! `classic_judge.rs` are the two).

use super::baseline::Baseline;
use super::classic_judge::ClassicJudge;
use super::judge::{Judge, Method, Outcome, Progress};
use super::model_judge::ModelJudge;
use super::predicted::{PredictedState, Prediction};
use super::reference::{PhasorWork, Reference};
use super::resample::{AngleResampler, Revolution};
use super::settings::DetectorConfig;
use super::tsa_judge::TsaJudge;
use std::sync::Arc;

/// Lends a frame's work buffers (`crate::shared_work`): every machine of the process
/// uses the same warm ones.
pub(super) static FRAME_SCRATCH: super::shared_work::Pool<FrameScratch> =
    super::shared_work::Pool::new();

/// Buffers of the monitor's per-frame work (angles, model residual, the healthy
/// model's phasors), lent by [`FRAME_SCRATCH`] for one frame.
#[derive(Default)]
pub(super) struct FrameScratch {
    pub(super) angles: [Vec<f64>; 2],
    pub(super) residual: Vec<f64>,
    pub(super) phasors: PhasorWork,
}

/// Processing of one operating point: the reference, the resampler into revolutions,
/// the frame buffers, and the judge of each revolution.
pub(super) struct Processing {
    pub(super) reference: Arc<Reference>,
    pub(super) resampler: AngleResampler,
    judge: Box<dyn Judge>,
}

impl Processing {
    /// The stages for reference `r` with the configured method; `baseline` (a saved
    /// baseline of the same method, already matched to the operating point) skips the
    /// model judge's learning. The model-free judges always learn their own.
    /// `prediction`: a template predicted at this point, judged with after a short
    /// calibration while the point's own baseline is learnt (model method only).
    pub(super) fn new(
        r: Arc<Reference>,
        baseline: Option<Baseline>,
        prediction: Option<Prediction>,
        c: &DetectorConfig,
    ) -> Self {
        let judge: Box<dyn Judge> = match c.method {
            m if m.is_model() => {
                let j = ModelJudge::new(Arc::clone(&r), baseline, c);
                Box::new(match prediction {
                    Some(p) => j.predicting(p),
                    None => j,
                })
            }
            Method::ClassicRaw => Box::new(ClassicJudge::new(&r, c)),
            m => Box::new(TsaJudge::new(m, &r, c)),
        };
        Self {
            resampler: AngleResampler::new(r.bins, 2),
            reference: r,
            judge,
        }
    }

    /// The learnt (or loaded) model baseline.
    pub(super) fn baseline(&self) -> Option<&Baseline> {
        self.judge.baseline()
    }

    /// Forgets the partial revolution and the averages (after a gap or restart).
    pub(super) fn restart(&mut self) {
        self.resampler.reset();
        self.judge.restart();
    }

    /// Whether the judge reads the model residual (else the monitor leaves it zero).
    pub(super) fn uses_model_residual(&self) -> bool {
        self.judge.uses_model_residual()
    }

    /// Learning progress, while learning.
    pub(super) fn learning(&self) -> Option<Progress> {
        self.judge.learning()
    }

    /// The judge's sequential decision, when one decides.
    pub(super) fn sequential(&self) -> Option<&super::cusum::Sequential> {
        self.judge.sequential()
    }

    /// See [`Judge::rate_report`].
    pub(super) fn rate_report(&self) -> Option<super::sequential::RateReport> {
        self.judge.rate_report()
    }

    /// See [`Judge::predicted`].
    pub(super) fn predicted(&self) -> Option<PredictedState> {
        self.judge.predicted()
    }

    /// See [`Judge::mark`].
    pub(super) fn mark(&mut self) {
        self.judge.mark();
    }

    /// See [`Judge::set_probes`].
    pub(super) fn set_probes(&mut self, arls: &[f64]) {
        self.judge.set_probes(arls);
    }

    /// See [`Judge::slot_misfit`].
    pub(super) fn slot_misfit(&mut self, rev: &Revolution, fs: f64, out: &mut Vec<f64>) -> bool {
        self.judge.slot_misfit(rev, fs, out)
    }

    /// The hunting cycle's length in driven revolutions.
    pub(super) fn hunting_revolutions(&self) -> usize {
        self.reference.hunting_revolutions()
    }

    /// Judges one revolution.
    pub(super) fn revolution(
        &mut self,
        rev: &Revolution,
        fs: f64,
        c: &DetectorConfig,
        machine: &str,
    ) -> Outcome {
        self.judge.revolution(rev, fs, c, machine)
    }
}

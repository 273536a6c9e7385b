//! The crack detector: a healthy model of the gearbox, the residual of the measured
//! signal against it, indicators per driven-gear revolution, and alarm states.
//!
//! Built on [`gearwatch_model::rotor`] (its reference model is the same physics, ideal and healthy)
//! and [`gearwatch_model::signal`]; knows nothing of files, processes or shared memory.
//!
//! - [`settings`]: [`DetectorConfig`], the `[detector]` settings.
//! - [`reference`](mod@reference): the detector's own model at an operating point
//!   ([`reference::Reference`]: healthy response as a function of shaft angle, crack-depth
//!   sweep for severity), built by [`reference::reference_for`] from model runs that
//!   [`sim_runs`] keeps for a while (every channel's reference at a point shares
//!   them); [`severity`]: reading
//!   a measured amplitude on a sweep (and, past it, on the deep signature's).
//! - [`resample`]: angle-domain revolutions from samples and angles; [`tach`]: shaft
//!   angles rebuilt from a tachometer's pulse train; [`tach_stream`]: from key phasors
//!   in live frames; [`hunting`]: the hunting cycle's revolution found from the
//!   template when one key phasor cannot tell it.
//! - [`indicators`]: order filtering, matched filter and indicator arithmetic;
//!   [`gear_metrics`]: M6A, the energy operator, NB4* and the AR prediction-error filter.
//!   [`shared_work`]: the FFT plans and per-revolution work buffers every machine's
//!   judge of a process shares (one planner, pooled buffers), so that a detector of
//!   many machines keeps them warm.
//! - [`baseline`]: what is learnt from the healthy start of each operating point
//!   ([`baseline::Baseline`]); [`baselines`]: one per operating point learnt, and their
//!   versioned text form (the daemon keeps it in the `--baseline` file);
//!   [`cross_load`]: the baselines of two loads compared for a crack learnt as healthy;
//!   [`predict`]: the template at a point never learnt, from per-tooth deviations
//!   identified on the model's response kernels; [`predicted`]: judging with it at
//!   once (the learnt baseline checked against the first cycles); [`calibration`]:
//!   its few cycles' calibration; [`template`]: a baseline's learnt template.
//! - [`frame_fault`]: what can be wrong with a frame ([`FrameFault`]); [`method`]: which
//!   judge, model-based or classic ([`Method`]).
//! - [`monitor`]: [`Monitor`], frames in, states out, for one machine; a judge does its
//!   per-revolution work ([`judge`]: the [`Method`] trait object, `model_judge`: the
//!   model-based one and its ablations, `tsa_judge`: the fair model-free competitors on
//!   whole-hunting-cycle TSAs against a healthy baseline, `classic_judge`: the raw
//!   classic one; `processing` holds the one in use with the reference and the
//!   resampler).
//! - [`sequential`]: the model judge's decision, a CUSUM bank on the per-revolution
//!   matched output with thresholds from the false alarms per year, and its null model;
//!   [`cusum`]: the running bank, its probes and the shift tracker.
//! - [`latch`]: [`AlarmLatch`] (persistence, latching, acknowledgement) and [`Reason`];
//!   [`reason_code`]: each reason's [`ReasonCode`], what programs match.
//! - [`state`]: states, the frame view [`FrameIn`], and the records emitted
//!   ([`StateChange`], [`Trend`], [`Status`]), serialised as JSON lines.
//! - [`offline`]: the same monitor over the in-process simulator (`gearctl evaluate`);
//!   [`score`]: delays and false alarms of alarm lines against a known onset (offline
//!   and in the demo alike).
//!
//! Nothing here reads a file or the clock: time stamps of the records come from the
//! caller's frames and [`Monitor`]'s clock argument where it takes one.

pub mod arl;
pub mod baseline;
pub mod baselines;
pub mod calibration;
mod classic_judge;
pub mod cross_load;
pub mod cusum;
pub mod frame_fault;
pub mod gear_metrics;
pub mod hunting;
pub mod indicators;
pub mod judge;
pub mod latch;
pub mod method;
mod model_judge;
pub mod monitor;
pub mod offline;
pub mod predict;
pub mod predicted;
mod processing;
pub mod reading;
pub mod reason_code;
pub mod reference;
pub mod resample;
pub mod score;
pub mod sequential;
pub mod settings;
pub mod severity;
pub mod shared_work;
pub mod sim_runs;
pub mod state;
pub mod tach;
pub mod tach_stream;
pub mod template;
pub mod tooth_gain;
mod tsa_judge;

pub use frame_fault::FrameFault;
pub use latch::{AlarmLatch, Interruption, Reason};
pub use method::{ALL_METHODS, Method};
pub use monitor::{Feed, Monitor, Summary};
pub use reason_code::ReasonCode;
pub use settings::DetectorConfig;
pub use state::{Event, EventKind, FrameIn, Indicators, State, StateChange, Status, Trend};

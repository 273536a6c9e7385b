//! The crack detector: a healthy model of the gearbox, the residual of the measured
//! signal against it, indicators per driven-gear revolution, and alarm states.
//!
//! - [`settings`]: the `[detector]` config section.
//! - [`reference`]: the detector's own model at an operating point (healthy response as
//!   a function of shaft angle; crack-depth sweep for severity).
//! - [`resample`]: angle-domain revolutions from samples and angles.
//! - [`indicators`]: order filtering and indicator arithmetic.
//! - [`baseline`]: what is learnt from the healthy start of each operating point.
//! - [`monitor`]: frames in, states out, for one machine; `pipeline` does its
//!   per-revolution work.
//! - [`state`]: states and log records.
//! - [`offline`]: the same monitor over the in-process simulator (`gearctl evaluate`).

pub mod baseline;
pub mod indicators;
pub mod latch;
pub mod monitor;
pub mod offline;
mod pipeline;
pub mod reference;
pub mod resample;
pub mod settings;
pub mod state;

pub use latch::{AlarmLatch, Reason};
pub use monitor::{Feed, Monitor};
pub use settings::DetectorConfig;
pub use state::{Event, EventKind, FrameIn, Indicators, State, StateChange, Status, Trend};

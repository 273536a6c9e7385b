//! gearwatch-lab: what runs offline or drives the daemons from outside, and so may link
//! plotting and statistics crates the daemons never need.
//!
//! - [`evaluate`]: detection quality offline (`gearctl evaluate`): one condition or a
//!   matrix of plants, operating points, noise and crack shapes; null tails.
//! - [`bench`]: the latency benchmark's frames, publisher loop and percentiles
//!   (`gearctl bench`).
//! - [`report`]: the paper reproduced in figures (plotters, SVG) and tables
//!   (`gearctl report`).
//! - [`recording`]: recorded acceleration files (CSV, `.npy`) and their shaft angles
//!   (angle columns, a tachometer channel, or a nominal speed); [`analyze`]: a
//!   recording judged by the daemon's monitor (`gearctl analyze`).

pub mod analyze;
pub mod bench;
pub mod evaluate;
pub mod recording;
mod recording_wav;
pub mod report;

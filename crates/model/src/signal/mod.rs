//! Signal processing: statistics, spectra, decimation.
//!
//! - [`stats`]: RMS, kurtosis and relative change (eqs. 30–32).
//! - [`decimate`]: the anti-alias FIR decimator of the simulator's output.
//! - [`spectrum`]: amplitude spectra (rustfft, plans made once).
//! - [`extreme`]: a Gumbel fit of block maxima (false-alarm rates of setpoints).
//! - [`key_phasor`]: a once-per-revolution key phasor's sampled signal.

pub mod decimate;
pub mod extreme;
pub mod key_phasor;
pub mod spectrum;
pub mod stats;

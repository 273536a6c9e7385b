//! What the simulator daemon is started with: its command line as a type
//! ([`SimSettings`]) and how fast it runs ([`Pace`]). Its own file so that the daemon's
//! parts (`core.rs`, `mod.rs`) can share it without importing each other.

use std::path::PathBuf;

/// How fast to run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// As fast as possible.
    Max,
    /// A multiple of wall-clock time (1 = real time).
    Factor(f64),
}

impl std::str::FromStr for Pace {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "realtime" => Ok(Pace::Factor(1.0)),
            "max" => Ok(Pace::Max),
            x => match x.parse::<f64>() {
                Ok(f) if f.is_finite() && f > 0.0 => Ok(Pace::Factor(f)),
                _ => Err(format!(
                    "{x:?}: use realtime, max, or a positive number (multiple of real time)"
                )),
            },
        }
    }
}

/// What the simulator daemon is started with (the command line).
#[derive(Debug, Clone)]
pub struct SimSettings {
    /// Gearbox configuration; the embedded one when `None`.
    pub config: Option<PathBuf>,
    /// Machine name (default: the config's).
    pub machine: Option<String>,
    pub pace: Pace,
    /// Seed of the measurement noise.
    pub seed: u64,
    /// Simulate the ideal gearbox (no plant deviations).
    pub ideal: bool,
    /// Noise SNR (dB); the config's `simulation.noise_snr_db` when `None`.
    pub noise_snr_db: Option<f64>,
    /// No measurement noise at all.
    pub no_noise: bool,
    /// Samples per channel per frame.
    pub frame_samples: usize,
    /// `--iox-prefix` (see `daemon::use_prefix`).
    pub iox_prefix: Option<String>,
    /// Send a once-per-revolution key phasor per shaft in two more channels instead of
    /// the angle fields (the frame header's key-phasor flag), as an acquisition system
    /// without an encoder does.
    pub key_phasors: bool,
    /// With `key_phasors`: the driven shaft's key phasor only (one more channel; the
    /// header's one-key-phasor flag), as a single once-per-revolution tachometer gives.
    pub one_key_phasor: bool,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            config: None,
            machine: None,
            pace: Pace::Factor(1.0),
            seed: 1,
            ideal: false,
            noise_snr_db: None,
            no_noise: false,
            frame_samples: 1024,
            key_phasors: false,
            one_key_phasor: false,
            iox_prefix: None,
        }
    }
}

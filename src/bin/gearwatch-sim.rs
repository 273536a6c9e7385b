//! gearwatch-sim: runs the geared-rotor model continuously and publishes acceleration
//! frames over iceoryx2 shared memory; takes crack, speed, load and noise changes on its
//! control service; SIGHUP reloads, SIGINT/SIGTERM stop. This binary parses arguments
//! and installs logging and signals; the daemon is `gearwatch::daemon::sim`.

use clap::Parser;
use gearwatch::daemon::Signals;
use gearwatch::daemon::sim::{self, Pace, SimSettings};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "gearwatch-sim",
    version,
    about = "Geared-rotor simulator publishing acceleration frames"
)]
struct Args {
    /// Gearbox configuration (TOML); the embedded paper gearbox when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine name [default: machine.name from the config]
    #[arg(long)]
    machine: Option<String>,
    /// realtime, max, or a multiple of real time.
    #[arg(long, default_value = "realtime")]
    pace: Pace,
    /// Seed of the measurement noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulate the ideal gearbox (no plant deviations).
    #[arg(long)]
    ideal: bool,
    /// Measurement noise SNR (dB vs the healthy RMS, -40..=200) [default: simulation.noise_snr_db]
    #[arg(long, allow_negative_numbers = true)]
    noise_snr_db: Option<f64>,
    /// No measurement noise.
    #[arg(long, conflicts_with = "noise_snr_db")]
    no_noise: bool,
    /// Samples per channel per frame.
    #[arg(long, default_value_t = 1024)]
    frame_samples: usize,
    /// Send a once-per-revolution key phasor per shaft (two more channels) instead of
    /// exact angles: the detector rebuilds the angles from them.
    #[arg(long)]
    key_phasors: bool,
    /// With --key-phasors: the driven shaft's key phasor only (one more channel), as a
    /// single once-per-revolution tachometer gives; the detector finds the hunting
    /// cycle's revolution from its template.
    #[arg(long, requires = "key_phasors")]
    one_key_phasor: bool,
    #[command(flatten)]
    prefix: gearwatch::cli::PrefixArg,
}

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    gearwatch::cli::daemon_main("gearwatch-sim", || -> anyhow::Result<()> {
        let settings = SimSettings {
            config: a.config,
            machine: a.machine,
            pace: a.pace,
            seed: a.seed,
            ideal: a.ideal,
            noise_snr_db: a.noise_snr_db,
            no_noise: a.no_noise,
            frame_samples: a.frame_samples,
            key_phasors: a.key_phasors,
            one_key_phasor: a.one_key_phasor,
            iox_prefix: a.prefix.iox_prefix,
        };
        Ok(sim::run(settings, &Signals::install()?)?)
    })
}

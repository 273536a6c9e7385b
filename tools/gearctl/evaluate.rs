//! `gearctl evaluate`: detection quality offline at max speed (the library's
//! `evaluate`: simulator + the daemon's monitor): detection delay and depth estimate per
//! crack depth, false alarms per hour of healthy running with noise.

use anyhow::Result;
use clap::Args;
use gearwatch::config::Config;
use gearwatch::evaluate::{Settings, evaluate};
use std::path::PathBuf;

#[derive(Args)]
pub struct EvaluateArgs {
    /// Gearbox configuration (TOML); the embedded paper gearbox when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Measurement noise SNR (dB, relative to the healthy RMS).
    #[arg(long = "snr-db", default_value_t = 20.0, allow_negative_numbers = true)]
    snr_db: f64,
    /// Simulated hours of healthy running for the false-alarm rate (0 = skip).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    hours: f64,
    /// Crack depths (mm) to evaluate [default: 10 % and Table 3's 20, 40, 60 %].
    #[arg(
        long = "depth-mm",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    depths_mm: Option<Vec<f64>>,
    /// Revolutions each crack case runs after its onset.
    #[arg(long, default_value_t = 150)]
    revolutions: usize,
    /// Seed of the measurement noise (cases use seed + case number).
    #[arg(long, default_value_t = 11)]
    seed: u64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

pub fn run(a: EvaluateArgs) -> Result<()> {
    let cfg = Config::load(a.config.as_deref())?;
    let d = Settings::default();
    let s = Settings {
        snr_db: a.snr_db,
        hours: a.hours,
        depths_mm: a.depths_mm.unwrap_or(d.depths_mm),
        revolutions: a.revolutions,
        seed: a.seed,
    };
    let quiet = a.json;
    let e = evaluate(&cfg, &s, &mut |line| {
        if !quiet {
            eprintln!("{line}");
        }
    })?;
    if a.json {
        println!("{}", serde_json::to_string(&e)?);
    }
    Ok(())
}

//! What the simulator accepts, checked before anything changes: operating points,
//! noise levels (SNR and σ), and the noise σ that gives an SNR at an operating point.
//! Every refusal names the field and the range.

use super::sim::{Block, SimError, SimOptions, Simulator};
use super::spec::Gearbox;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::Normal;

/// Speeds and loads the simulator accepts.
pub const SPEED_RANGE_RPM: (f64, f64) = (10.0, 10_000.0);
pub const LOAD_MAX_NM: f64 = 10_000.0;

/// Rejects an operating point outside what the model is built for, naming the field.
pub fn check_operating(speed_rpm: f64, load_nm: f64) -> Result<(), SimError> {
    let (lo, hi) = SPEED_RANGE_RPM;
    if !(speed_rpm.is_finite() && (lo..=hi).contains(&speed_rpm)) {
        return Err(SimError::Invalid(format!(
            "speed_rpm = {speed_rpm}: must lie in {lo}..={hi}"
        )));
    }
    if !(load_nm.is_finite() && (0.0..=LOAD_MAX_NM).contains(&load_nm)) {
        return Err(SimError::Invalid(format!(
            "load_nm = {load_nm}: must lie in 0..={LOAD_MAX_NM}"
        )));
    }
    Ok(())
}

/// SNRs the simulator accepts for its measurement noise (dB vs the healthy RMS).
pub const SNR_RANGE_DB: (f64, f64) = (-40.0, 200.0);

/// Rejects an SNR outside [`SNR_RANGE_DB`] (or not a number), naming the value.
pub fn check_snr(snr_db: f64) -> Result<(), SimError> {
    let (lo, hi) = SNR_RANGE_DB;
    if snr_db.is_finite() && (lo..=hi).contains(&snr_db) {
        Ok(())
    } else {
        Err(SimError::Invalid(format!(
            "noise_snr_db = {snr_db}: must lie in {lo}..={hi} dB"
        )))
    }
}

/// The noise generator for σ per channel (missing channels: no noise).
pub(super) fn noise_source(
    sigma: &[f64],
    channels: usize,
    seed: u64,
) -> Result<(ChaCha8Rng, Vec<Normal<f64>>), SimError> {
    let dists = (0..channels)
        .map(|c| {
            let s = sigma.get(c).copied().unwrap_or(0.0);
            Normal::new(0.0, s).map_err(|_| {
                SimError::Invalid(format!(
                    "noise sigma {s} m/s² on channel {c}: must be a finite number >= 0"
                ))
            })
        })
        .collect::<Result<_, _>>()?;
    Ok((ChaCha8Rng::seed_from_u64(seed), dists))
}

/// Noise σ per channel for an SNR in dB relative to the noise-free healthy RMS of each
/// channel under `opts` (crack and noise ignored), from `seconds` of simulation.
pub fn noise_sigma_for_snr(
    gb: &Gearbox,
    opts: &SimOptions,
    snr_db: f64,
    seconds: f64,
) -> Result<Vec<f64>, SimError> {
    check_snr(snr_db)?;
    let mut o = opts.clone();
    o.crack = None;
    o.noise_sigma = None;
    let mut sim = Simulator::new(gb, &o)?;
    let mut b = Block::default();
    let n = (seconds * sim.sample_rate()).round().max(16.0) as usize;
    sim.run(n, &mut b);
    Ok(b.channels
        .iter()
        .map(|c| crate::signal::stats::rms(c) / 10f64.powf(snr_db / 20.0))
        .collect())
}

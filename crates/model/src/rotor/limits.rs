//! What the simulator accepts, checked before anything changes: operating points,
//! noise levels (SNR and σ), and the noise σ that gives an SNR at an operating point.
//! Every refusal names the field and the range; [`SimError`] is what building or
//! changing a simulator can fail with.

use super::linalg::EigenError;
use crate::gear::{CrackError, PairError};
use crate::num::show;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::Normal;

/// Why a simulator could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Pair(#[from] PairError),
    #[error(transparent)]
    Crack(#[from] CrackError),
    #[error(transparent)]
    Eigen(#[from] EigenError),
    #[error("{0}")]
    Invalid(String),
}

/// Speeds and loads the simulator accepts.
pub const SPEED_RANGE_RPM: (f64, f64) = (10.0, 10_000.0);
pub const LOAD_MAX_NM: f64 = 10_000.0;

/// Rejects an operating point outside what the model is built for, naming the field.
pub fn check_operating(speed_rpm: f64, load_nm: f64) -> Result<(), SimError> {
    let (lo, hi) = SPEED_RANGE_RPM;
    if !(speed_rpm.is_finite() && (lo..=hi).contains(&speed_rpm)) {
        return Err(SimError::Invalid(format!(
            "speed_rpm = {}: must lie in {lo}..={hi}",
            show(speed_rpm)
        )));
    }
    if !(load_nm.is_finite() && (0.0..=LOAD_MAX_NM).contains(&load_nm)) {
        return Err(SimError::Invalid(format!(
            "load_nm = {}: must lie in 0..={LOAD_MAX_NM}",
            show(load_nm)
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
            "noise_snr_db = {}: must lie in {lo}..={hi} dB",
            show(snr_db)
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
            // rand_distr takes a negative σ (mirrored); refuse it here, with non-finite ones.
            let bad = || {
                SimError::Invalid(format!(
                    "noise sigma {s} m/s² on channel {c}: must be a finite number >= 0"
                ))
            };
            if !(s.is_finite() && s >= 0.0) {
                return Err(bad());
            }
            Normal::new(0.0, s).map_err(|_| bad())
        })
        .collect::<Result<_, _>>()?;
    Ok((ChaCha8Rng::seed_from_u64(seed), dists))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_name_the_field_and_the_range() {
        assert!(check_operating(1000.0, 50.0).is_ok());
        let e = check_operating(f64::NAN, 50.0).unwrap_err().to_string();
        assert!(e.starts_with("speed_rpm = NaN"), "{e}");
        let e = check_operating(1000.0, -1.0).unwrap_err().to_string();
        assert!(e.starts_with("load_nm = -1"), "{e}");
        assert!(check_snr(20.0).is_ok());
        for bad in [-7000.0, f64::INFINITY, f64::NAN, 201.0] {
            let e = check_snr(bad).unwrap_err().to_string();
            assert!(e.contains("noise_snr_db") && e.contains("-40..=200"), "{e}");
        }
        assert!(noise_source(&[0.1, 0.0], 2, 1).is_ok());
        let e = noise_source(&[0.1, -1.0], 2, 1).unwrap_err().to_string();
        assert!(e.contains("channel 1"), "{e}");
    }
}

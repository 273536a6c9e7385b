//! Statistical indicators of a record (the paper's eqs. 30–32).

/// Mean.
pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

/// RMS about the mean (eq. 30).
pub fn rms(x: &[f64]) -> f64 {
    let m = mean(x);
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

/// Kurtosis, not excess: 3 for Gaussian noise (eq. 31). 0 for a constant record.
pub fn kurtosis(x: &[f64]) -> f64 {
    let m = mean(x);
    let n = x.len().max(1) as f64;
    let m2 = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
    let m4 = x.iter().map(|v| (v - m).powi(4)).sum::<f64>() / n;
    if m2 > 0.0 { m4 / (m2 * m2) } else { 0.0 }
}

/// Relative change in percent (eq. 32).
pub fn relative_change_pct(cracked: f64, healthy: f64) -> f64 {
    (cracked - healthy) / healthy * 100.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_forms() {
        // A sine of amplitude A: RMS A/√2, kurtosis 1.5.
        let x: Vec<f64> = (0..10_000)
            .map(|i| 3.0 * (std::f64::consts::TAU * i as f64 / 100.0).sin() + 7.0)
            .collect();
        assert!((rms(&x) - 3.0 / 2f64.sqrt()).abs() < 1e-9);
        assert!((kurtosis(&x) - 1.5).abs() < 1e-9);
        assert_eq!(kurtosis(&[2.0; 10]), 0.0);
        assert_eq!(relative_change_pct(1.1, 1.0).round(), 10.0);
    }
}

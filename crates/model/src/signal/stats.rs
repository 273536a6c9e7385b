//! Statistical indicators of a record (the paper's eqs. 30–32).

/// Σ f(v) over `x` with eight independent partial sums: a plain iterator sum is one
/// chain of dependent additions (a few cycles each, 1024 of them per revolution record,
/// several records per revolution); eight chains fill the vector units. The order of
/// the additions differs from a left-to-right sum by rounding only (~1e-16 relative).
#[inline]
pub fn sum_by(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut acc = [0.0; 8];
    let mut chunks = x.chunks_exact(8);
    for c in &mut chunks {
        for q in 0..8 {
            acc[q] += f(c[q]);
        }
    }
    let tail: f64 = chunks.remainder().iter().map(|v| f(*v)).sum();
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7])) + tail
}

/// Mean.
#[inline]
pub fn mean(x: &[f64]) -> f64 {
    sum_by(x, |v| v) / x.len().max(1) as f64
}

/// RMS about the mean (eq. 30).
#[inline]
pub fn rms(x: &[f64]) -> f64 {
    let m = mean(x);
    (sum_by(x, |v| (v - m) * (v - m)) / x.len().max(1) as f64).sqrt()
}

/// Kurtosis, not excess: 3 for Gaussian noise (eq. 31). 0 for a constant record.
#[inline]
pub fn kurtosis(x: &[f64]) -> f64 {
    let m = mean(x);
    let n = x.len().max(1) as f64;
    let m2 = sum_by(x, |v| (v - m) * (v - m)) / n;
    let m4 = sum_by(x, |v| {
        let d2 = (v - m) * (v - m);
        d2 * d2
    }) / n;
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

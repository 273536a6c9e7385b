//! Statistical indicators of a record (the paper's eqs. 30–32).

/// Σ f(v) over `x` with eight independent partial sums: a plain iterator sum is one
/// chain of dependent additions (a few cycles each, 1024 of them per revolution record,
/// several records per revolution); eight chains fill the vector units. The order of
/// the additions differs from a left-to-right sum by rounding only (~1e-16 relative).
#[inline(always)]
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
#[inline(always)]
pub fn mean(x: &[f64]) -> f64 {
    sum_by(x, |v| v) / x.len().max(1) as f64
}

/// RMS about the mean (eq. 30).
#[inline(always)]
pub fn rms(x: &[f64]) -> f64 {
    let m = mean(x);
    (sum_by(x, |v| (v - m) * (v - m)) / x.len().max(1) as f64).sqrt()
}

/// Kurtosis, not excess: 3 for Gaussian noise (eq. 31). 0 for a constant record.
#[inline(always)]
pub fn kurtosis(x: &[f64]) -> f64 {
    rms_and_kurtosis(x).1
}

/// The mean and the mean square of one record in one pass: the same bits as [`mean`]
/// and `sum_by(x, |v| v * v) / n` (each sum's lanes add the same terms in the same
/// order as [`sum_by`] alone).
#[inline(always)]
pub fn mean_and_power(x: &[f64]) -> (f64, f64) {
    let (mut a1, mut a2) = ([0.0; 8], [0.0; 8]);
    let mut chunks = x.chunks_exact(8);
    for c in &mut chunks {
        for q in 0..8 {
            a1[q] += c[q];
            a2[q] += c[q] * c[q];
        }
    }
    let t1: f64 = chunks.remainder().iter().sum();
    let t2: f64 = chunks.remainder().iter().map(|v| v * v).sum();
    let fold =
        |a: [f64; 8], t: f64| ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7])) + t;
    let n = x.len().max(1) as f64;
    (fold(a1, t1) / n, fold(a2, t2) / n)
}

/// [`rms`] and [`kurtosis`] of one record in two passes instead of five (the mean, then
/// the second and fourth central moments side by side). Each moment's lanes add the same
/// terms in the same order as [`sum_by`] alone: the same bits as the two calls.
#[inline(always)]
pub fn rms_and_kurtosis(x: &[f64]) -> (f64, f64) {
    rms_and_kurtosis_about(x, mean(x))
}

/// [`rms_and_kurtosis`] about a mean `m` already computed (by [`mean_and_power`]).
#[inline(always)]
pub fn rms_and_kurtosis_about(x: &[f64], m: f64) -> (f64, f64) {
    let n = x.len().max(1) as f64;
    let (mut a2, mut a4) = ([0.0; 8], [0.0; 8]);
    let mut chunks = x.chunks_exact(8);
    for c in &mut chunks {
        for q in 0..8 {
            let d2 = (c[q] - m) * (c[q] - m);
            a2[q] += d2;
            a4[q] += d2 * d2;
        }
    }
    let (mut t2, mut t4) = (0.0, 0.0);
    for v in chunks.remainder() {
        let d2 = (v - m) * (v - m);
        t2 += d2;
        t4 += d2 * d2;
    }
    let fold =
        |a: [f64; 8], t: f64| ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7])) + t;
    let (m2, m4) = (fold(a2, t2) / n, fold(a4, t4) / n);
    (m2.sqrt(), if m2 > 0.0 { m4 / (m2 * m2) } else { 0.0 })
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
        // The fused pass gives rms's own bits (a length with a remainder past the lanes).
        let y = &x[..1003];
        assert_eq!(rms_and_kurtosis(y).0.to_bits(), rms(y).to_bits());
        // The mean and power in one pass: each one's own bits.
        let (m, p) = mean_and_power(y);
        assert_eq!(m.to_bits(), mean(y).to_bits());
        let p1 = sum_by(y, |v| v * v) / y.len() as f64;
        assert_eq!(p.to_bits(), p1.to_bits());
        assert!((p - (3.0f64.powi(2) / 2.0 + 49.0)).abs() < 0.1, "{p}");
        assert_eq!(relative_change_pct(1.1, 1.0).round(), 10.0);
    }
}

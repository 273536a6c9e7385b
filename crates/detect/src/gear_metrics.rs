//! The model-free gear metrics the fair competitors add to `indicators.rs`'s: M6A, the
//! energy operator, NB4* (NA4* of the mesh band's envelope), and the autoregressive
//! prediction-error filter of Wang & Wong (2002). Definitions:
//! ../shared/reference/condition-indicators.md (Lebold et al. 2000); each has a
//! closed-form unit test below.

use gearwatch_model::signal::stats;
use rustfft::Fft;
use rustfft::num_complex::Complex;
use std::sync::Arc;

/// M6A = N²·Σ(d − d̄)⁶ / [Σ(d − d̄)²]³: the sixth normalised moment of a difference
/// signal (more sensitive than FM4 to a few large values). 0 for a constant record.
pub fn m6a(d: &[f64]) -> f64 {
    let n = d.len() as f64;
    let m = stats::mean(d);
    let m2 = stats::sum_by(d, |v| (v - m) * (v - m));
    let m6 = stats::sum_by(d, |v| (v - m).powi(6));
    if m2 > 0.0 {
        n * n * m6 / (m2 * m2 * m2)
    } else {
        0.0
    }
}

/// The Teager-Kaiser energy operator of a periodic record, Ψ[x]ₙ = xₙ² − xₙ₋₁·xₙ₊₁
/// (indices wrap: a revolution's record is one period), into `out`.
pub fn energy_operator(x: &[f64], out: &mut Vec<f64>) {
    let n = x.len();
    out.clear();
    out.extend((0..n).map(|i| {
        let (p, q) = (x[(i + n - 1) % n.max(1)], x[(i + 1) % n.max(1)]);
        x[i] * x[i] - p * q
    }));
}

/// NB4*'s envelope: the band of orders `teeth ± half_band` (the mesh frequency and its
/// sidebands) of a record, made analytic (negative orders dropped, positive doubled),
/// and its magnitude. Plans made once.
pub struct MeshEnvelope {
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    gain: Vec<f64>,
    buf: Vec<Complex<f64>>,
}

impl MeshEnvelope {
    /// For records of `bins` points per revolution of a gear of `teeth`, the band
    /// `teeth − half_band ..= teeth + half_band` (orders above bins/2 dropped).
    pub fn new(bins: usize, teeth: usize, half_band: usize) -> Self {
        let (fwd, inv) = crate::shared_work::forward_and_inverse(bins);
        let mut gain = vec![0.0; bins];
        for o in teeth.saturating_sub(half_band).max(1)..=(teeth + half_band) {
            if 2 * o < bins {
                gain[o] = 2.0 / bins as f64;
            }
        }
        Self {
            fwd,
            inv,
            gain,
            buf: vec![Complex::default(); bins],
        }
    }

    /// The envelope of `x`'s mesh band into `out`.
    pub fn envelope(&mut self, x: &[f64], out: &mut Vec<f64>) {
        for (b, v) in self.buf.iter_mut().zip(x) {
            *b = Complex::new(*v, 0.0);
        }
        crate::shared_work::run(&*self.fwd, &mut self.buf);
        for (b, g) in self.buf.iter_mut().zip(&self.gain) {
            *b *= *g;
        }
        crate::shared_work::run(&*self.inv, &mut self.buf);
        out.clear();
        out.extend(self.buf.iter().map(|c| c.norm()));
    }
}

/// NB4* of an envelope: its fourth central moment over the square of the healthy
/// envelope's variance (held at the baseline, as NA4* holds its denominator).
pub fn nb4_star(envelope: &[f64], baseline_variance: f64) -> f64 {
    super::indicators::na4_star(envelope, baseline_variance)
}

/// An autoregressive model xₙ = −Σₖ aₖ·xₙ₋ₖ + eₙ of a periodic record (Wang & Wong 2002:
/// fitted to the healthy gear's TSA, it predicts the regular meshing; a crack leaves a
/// local error it cannot predict).
#[derive(Debug, Clone, PartialEq)]
pub struct ArModel {
    /// a₁..a_p of the prediction-error filter eₙ = xₙ + Σₖ aₖ·xₙ₋ₖ.
    pub a: Vec<f64>,
    /// The prediction error's variance on the fitted record.
    pub error_variance: f64,
}

impl ArModel {
    /// Yule-Walker by Levinson-Durbin on the record's circular autocorrelation (mean
    /// removed), of the order up to `max_order` with the smallest Akaike criterion
    /// N·ln σ²ₚ + 2p. None for a record with no variance.
    pub fn fit(x: &[f64], max_order: usize) -> Option<Self> {
        Self::fit_many(std::slice::from_ref(&x), max_order)
    }

    /// [`ArModel::fit`] on the mean autocorrelation of several records of one length
    /// (the spectrum they share, their noise floor included).
    pub fn fit_many<R: AsRef<[f64]>>(records: &[R], max_order: usize) -> Option<Self> {
        let n = records.first()?.as_ref().len();
        let max_order = max_order.min(n.saturating_sub(1));
        let mut r = vec![0.0; max_order + 1];
        for rec in records {
            let x = rec.as_ref();
            let m = stats::mean(x);
            for (k, rk) in r.iter_mut().enumerate() {
                *rk += (0..n)
                    .map(|i| (x[i] - m) * (x[(i + k) % n] - m))
                    .sum::<f64>()
                    / (n * records.len()) as f64;
            }
        }
        if r[0].is_nan() || r[0] <= 0.0 {
            return None;
        }
        let mut a: Vec<f64> = Vec::with_capacity(max_order);
        let mut err = r[0];
        let mut best = (n as f64 * err.ln(), Vec::new(), err);
        for p in 1..=max_order {
            let acc = r[p]
                + a.iter()
                    .enumerate()
                    .map(|(k, ak)| ak * r[p - 1 - k])
                    .sum::<f64>();
            let kp = -acc / err;
            let prev = a.clone();
            for (k, ak) in a.iter_mut().enumerate() {
                *ak += kp * prev[p - 2 - k];
            }
            a.push(kp);
            err *= 1.0 - kp * kp;
            if err.is_nan() || err <= 0.0 {
                // Predicted exactly (a record of a few pure tones): no order can do better.
                best = (f64::NEG_INFINITY, a.clone(), 0.0);
                break;
            }
            let aic = n as f64 * err.ln() + 2.0 * p as f64;
            if aic < best.0 {
                best = (aic, a.clone(), err);
            }
        }
        Some(Self {
            a: best.1,
            error_variance: best.2,
        })
    }

    /// The prediction error eₙ = xₙ + Σₖ aₖ·xₙ₋ₖ of a periodic record into `out`.
    pub fn error(&self, x: &[f64], out: &mut Vec<f64>) {
        let n = x.len();
        out.clear();
        out.extend((0..n).map(|i| {
            let mut e = x[i];
            for (k, ak) in self.a.iter().enumerate() {
                e += ak * x[(i + n - 1 - k % n) % n];
            }
            e
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};
    use std::f64::consts::TAU;

    /// M6A: a ±1 square wave gives 1 exactly; one spike of height h in N zeros gives
    /// N²·(h⁶(1−1/N)⁶ + (N−1)(h/N)⁶) / (h²(1−1/N)² + (N−1)(h/N)²)³ (the moments about
    /// the mean h/N).
    #[test]
    fn m6a_against_closed_forms() {
        let sq: Vec<f64> = (0..64)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        assert!((m6a(&sq) - 1.0).abs() < 1e-12);
        let (n, h) = (50usize, 3.0);
        let mut x = vec![0.0; n];
        x[7] = h;
        let nf = n as f64;
        let (a, b) = (h * (1.0 - 1.0 / nf), h / nf);
        let want =
            nf * nf * (a.powi(6) + (nf - 1.0) * b.powi(6)) / (a * a + (nf - 1.0) * b * b).powi(3);
        assert!(
            (m6a(&x) / want - 1.0).abs() < 1e-12,
            "{} vs {want}",
            m6a(&x)
        );
        assert_eq!(m6a(&[2.0; 8]), 0.0);
    }

    /// The energy operator of A·sin(Ωn + φ) is A²·sin²Ω at every sample (a whole number
    /// of periods in the record, so the wrap-around holds too).
    #[test]
    fn energy_operator_of_a_sinusoid_is_constant() {
        let (n, a, cycles, phi) = (256usize, 1.7, 9.0, 0.4);
        let w = TAU * cycles / n as f64;
        let x: Vec<f64> = (0..n).map(|i| a * (w * i as f64 + phi).sin()).collect();
        let mut psi = Vec::new();
        energy_operator(&x, &mut psi);
        let want = a * a * w.sin().powi(2);
        assert!(
            psi.iter().all(|v| (v - want).abs() < 1e-12),
            "{:?}",
            &psi[..4]
        );
    }

    /// The mesh band's envelope of an amplitude-modulated mesh tone (1 + m·cos kθ)·cos Zθ,
    /// its sidebands inside the band, is 1 + m·cos kθ; NB4* of it over a baseline
    /// variance v is then (3m⁴/8) / v².
    #[test]
    fn envelope_and_nb4_of_an_am_mesh_tone() {
        let (bins, teeth, k, m) = (512usize, 40usize, 3usize, 0.3);
        let th = |i: usize| TAU * i as f64 / bins as f64;
        let x: Vec<f64> = (0..bins)
            .map(|i| (1.0 + m * (k as f64 * th(i)).cos()) * (teeth as f64 * th(i)).cos())
            .collect();
        let mut env = MeshEnvelope::new(bins, teeth, 6);
        let mut e = Vec::new();
        env.envelope(&x, &mut e);
        for (i, v) in e.iter().enumerate() {
            let want = 1.0 + m * (k as f64 * th(i)).cos();
            assert!((v - want).abs() < 1e-9, "bin {i}: {v} vs {want}");
        }
        let v = 0.02;
        let want = 3.0 * m.powi(4) / 8.0 / (v * v);
        assert!((nb4_star(&e, v) / want - 1.0).abs() < 1e-9);
    }

    /// NA4* of A·cos θ over a baseline variance v is (3A⁴/8) / v² (its fourth moment over
    /// a whole period); SER of a mesh tone of amplitude 2 with six sidebands of 0.1 on
    /// each side, through the order filter's amplitudes, is 12·0.1 / 2 = 0.6.
    #[test]
    fn na4_star_and_ser_against_closed_forms() {
        let (bins, teeth) = (512usize, 40usize);
        let th = |i: usize| TAU * i as f64 / bins as f64;
        let a = 1.3;
        let x: Vec<f64> = (0..bins).map(|i| a * (7.0 * th(i)).cos()).collect();
        let v = 0.4;
        let want = 3.0 * a.powi(4) / 8.0 / (v * v);
        let got = crate::indicators::na4_star(&x, v);
        assert!((got / want - 1.0).abs() < 1e-12, "{got} vs {want}");
        let y: Vec<f64> = (0..bins)
            .map(|i| {
                let side: f64 = (1..=6)
                    .map(|k| {
                        0.1 * (((teeth - k) as f64) * th(i)).cos()
                            + 0.1 * (((teeth + k) as f64) * th(i) + 0.3).cos()
                    })
                    .sum();
                2.0 * (teeth as f64 * th(i)).cos() + side
            })
            .collect();
        let mut f = crate::indicators::OrderFilter::new(bins, teeth, 0, 0);
        f.spectrum_only(&y);
        let ser = crate::indicators::sideband_energy_ratio(&f.amplitude, teeth);
        assert!((ser - 0.6).abs() < 1e-9, "{ser}");
    }

    /// Levinson-Durbin on an AR(2) process xₙ = 1.2xₙ₋₁ − 0.6xₙ₋₂ + eₙ (seeded, 20 000
    /// samples) recovers a = [−1.2, 0.6] within 0.03 (the estimate's standard error is
    /// about 0.006), picks order 2 or close by AIC, and its prediction error has the
    /// innovation's variance within 5 %.
    #[test]
    fn ar_fit_recovers_an_ar2_process() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 20_000;
        let mut x = vec![0.0; n];
        for i in 2..n {
            let e: f64 = StandardNormal.sample(&mut rng);
            x[i] = 1.2 * x[i - 1] - 0.6 * x[i - 2] + e;
        }
        let m = ArModel::fit(&x, 12).unwrap();
        assert!(m.a.len() >= 2 && m.a.len() <= 5, "order {}", m.a.len());
        assert!(
            (m.a[0] + 1.2).abs() < 0.03 && (m.a[1] - 0.6).abs() < 0.03,
            "{:?}",
            m.a
        );
        let mut e = Vec::new();
        m.error(&x, &mut e);
        let var = e[20..].iter().map(|v| v * v).sum::<f64>() / (n - 20) as f64;
        assert!((var - 1.0).abs() < 0.05, "error variance {var}");
        assert!((m.error_variance - 1.0).abs() < 0.05);
    }

    /// A pure sinusoid is predicted exactly by an AR(2) filter (xₙ = 2cosΩ·xₙ₋₁ − xₙ₋₂):
    /// the fit's error is tiny, and a local bump then stands out in the error alone.
    #[test]
    fn ar_filter_predicts_a_tone_and_shows_a_bump() {
        let (n, w) = (512usize, TAU * 25.0 / 512.0);
        let x: Vec<f64> = (0..n).map(|i| (w * i as f64).sin()).collect();
        let m = ArModel::fit(&x, 8).unwrap();
        assert!(m.error_variance < 1e-6, "{}", m.error_variance);
        let mut y = x.clone();
        y[200] += 0.5;
        let mut e = Vec::new();
        m.error(&y, &mut e);
        let (peak, at) =
            e.iter().enumerate().fold(
                (0.0f64, 0),
                |(p, j), (i, v)| if v.abs() > p { (v.abs(), i) } else { (p, j) },
            );
        assert!((200..200 + m.a.len() + 1).contains(&at), "peak at {at}");
        assert!(peak > 0.4);
    }
}

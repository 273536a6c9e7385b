//! Single-sided amplitude spectra with rustfft; the plan is made once per length.

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Amplitude spectrum of records of a fixed length (Hann window, amplitude-corrected so a
/// sine of amplitude A on a bin shows A).
pub struct Spectrum {
    fft: Arc<dyn Fft<f64>>,
    window: Vec<f64>,
    buf: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl Spectrum {
    /// Plans a transform of length `n`.
    pub fn new(n: usize) -> Self {
        let fft = FftPlanner::new().plan_fft_forward(n);
        let window: Vec<f64> = (0..n)
            .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
            .collect();
        let scratch = vec![Complex::default(); fft.get_inplace_scratch_len()];
        Self {
            fft,
            window,
            buf: vec![Complex::default(); n],
            scratch,
        }
    }

    /// Amplitudes at bins 0..=n/2 (bin k is k·fs/n Hz), written into `out`.
    pub fn amplitudes(&mut self, x: &[f64], out: &mut Vec<f64>) {
        let n = self.buf.len();
        let m = x.iter().take(n).sum::<f64>() / n as f64;
        for (i, b) in self.buf.iter_mut().enumerate() {
            *b = Complex::new((x[i] - m) * self.window[i], 0.0);
        }
        self.fft
            .process_with_scratch(&mut self.buf, &mut self.scratch);
        let wsum: f64 = self.window.iter().sum();
        out.clear();
        out.extend(self.buf[..=n / 2].iter().map(|c| 2.0 * c.norm() / wsum));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_naive_dft_and_reads_sine_amplitudes() {
        let n = 1000;
        let fs = 10_000.0;
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                2.0 * (std::f64::consts::TAU * 920.0 * t).sin()
                    + 0.5 * (std::f64::consts::TAU * 1840.0 * t).cos()
            })
            .collect();
        let mut s = Spectrum::new(n);
        let mut a = Vec::new();
        s.amplitudes(&x, &mut a);
        assert!((a[92] - 2.0).abs() < 1e-9 && (a[184] - 0.5).abs() < 1e-9);
        // Naive DFT of the windowed record.
        let w: Vec<f64> = (0..n)
            .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
            .collect();
        let m = x.iter().sum::<f64>() / n as f64;
        let wsum: f64 = w.iter().sum();
        for k in [0, 7, 92, 300, 500] {
            let (mut re, mut im) = (0.0, 0.0);
            for i in 0..n {
                let ph = std::f64::consts::TAU * (k * i) as f64 / n as f64;
                re += (x[i] - m) * w[i] * ph.cos();
                im -= (x[i] - m) * w[i] * ph.sin();
            }
            assert!(
                (a[k] - 2.0 * (re * re + im * im).sqrt() / wsum).abs() < 1e-9,
                "bin {k}"
            );
        }
    }
}

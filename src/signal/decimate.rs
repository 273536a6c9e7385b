//! Multichannel FIR decimator: the anti-alias filter between the integrator's rate and
//! the output sample rate.
//!
//! A linear-phase low-pass (windowed sinc, Kaiser window β = 8, cut-off at 0.4 of the
//! output rate) of odd length L delays every frequency by D = (L − 1)/2 input steps; the
//! caller reads an output whenever the sample D steps back falls on the output grid and
//! stamps it with that time, so that sample and shaft angle belong together.

use crate::simd::Aligned;

/// Kaiser window parameter (about 80 dB stop-band attenuation).
const KAISER_BETA: f64 = 8.0;
/// Cut-off as a fraction of the output sample rate.
pub const CUTOFF_FRACTION: f64 = 0.4;

/// Zeroth-order modified Bessel function of the first kind (power series).
pub fn bessel_i0(x: f64) -> f64 {
    let (mut sum, mut term, mut k) = (1.0, 1.0, 1.0);
    while term > 1e-17 * sum {
        term *= (x / (2.0 * k)).powi(2);
        sum += term;
        k += 1.0;
    }
    sum
}

/// Low-pass taps of odd length `len` with cut-off `fc` (fraction of the input rate),
/// normalised to unit DC gain.
pub fn lowpass(len: usize, fc: f64) -> Vec<f64> {
    let m = (len - 1) as f64 / 2.0;
    let mut h: Vec<f64> = (0..len)
        .map(|i| {
            let t = i as f64 - m;
            let sinc = if t == 0.0 {
                2.0 * fc
            } else {
                (std::f64::consts::TAU * fc * t).sin() / (std::f64::consts::PI * t)
            };
            let r = if m > 0.0 { t / m } else { 0.0 };
            sinc * bessel_i0(KAISER_BETA * (1.0 - r * r).max(0.0).sqrt()) / bessel_i0(KAISER_BETA)
        })
        .collect();
    let s: f64 = h.iter().sum();
    h.iter_mut().for_each(|x| *x /= s);
    h
}

/// Gain of the taps at frequency `f` (fraction of the input rate).
pub fn gain(taps: &[f64], f: f64) -> f64 {
    let (mut re, mut im) = (0.0, 0.0);
    for (i, h) in taps.iter().enumerate() {
        let ph = std::f64::consts::TAU * f * i as f64;
        re += h * ph.cos();
        im -= h * ph.sin();
    }
    (re * re + im * im).sqrt()
}

/// FIR history of several channels.
#[derive(Debug, Clone)]
pub struct Decimator {
    taps: Vec<f64>,
    nch: usize,
    /// Doubled ring of samples (sample-major), so the last L are contiguous; aligned so
    /// that with 8 channels each sample is one cache line.
    buf: Aligned,
    pos: usize,
}

impl Decimator {
    /// A filter of `len` taps for decimation by `ratio`, over `nch` channels.
    pub fn new(len: usize, ratio: usize, nch: usize) -> Self {
        let taps = lowpass(len, CUTOFF_FRACTION / ratio as f64);
        Self {
            taps,
            nch,
            buf: Aligned::zeros(2 * len * nch),
            pos: 0,
        }
    }

    /// Group delay in input steps.
    pub fn delay(&self) -> usize {
        (self.taps.len() - 1) / 2
    }

    /// The filter taps.
    pub fn taps(&self) -> &[f64] {
        &self.taps
    }

    /// Appends one input sample (one value per channel).
    #[inline]
    pub fn push(&mut self, x: &[f64]) {
        let (l, c) = (self.taps.len(), self.nch);
        let a = self.pos * c;
        let b = (self.pos + l) * c;
        let buf = self.buf.as_mut_slice();
        buf[a..a + c].copy_from_slice(&x[..c]);
        buf[b..b + c].copy_from_slice(&x[..c]);
        self.pos = (self.pos + 1) % l;
    }

    /// Filtered value of every channel at the current position (the input D steps ago).
    /// Eight channels (the default model) take an AVX-512 kernel when the CPU has one.
    #[inline]
    pub fn output(&self, out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.nch == 8 && std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the feature the function is compiled for was just detected.
            unsafe { self.output8_avx512(out) };
            return;
        }
        self.output_any(out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn output8_avx512(&self, out: &mut [f64]) {
        self.output8(out);
    }

    /// Eight channels: each sample is one line; four partial sums (taps i mod 4) break
    /// the add chain. The filter is symmetric, so tap i may multiply the i-th oldest.
    #[inline(always)]
    fn output8(&self, out: &mut [f64]) {
        let l = self.taps.len();
        let hist = &self.buf.as_slice()[self.pos * 8..(self.pos + l) * 8];
        let mut acc = [[0.0f64; 8]; 4];
        let mut taps = self.taps.chunks_exact(4);
        let mut samples = hist.chunks_exact(32);
        for (h, s) in (&mut taps).zip(&mut samples) {
            for k in 0..4 {
                for r in 0..8 {
                    acc[k][r] += h[k] * s[8 * k + r];
                }
            }
        }
        let rest = &hist[hist.len() - 8 * taps.remainder().len()..];
        for (h, s) in taps.remainder().iter().zip(rest.chunks_exact(8)) {
            for r in 0..8 {
                acc[0][r] += h * s[r];
            }
        }
        for (r, o) in out[..8].iter_mut().enumerate() {
            *o = (acc[0][r] + acc[1][r]) + (acc[2][r] + acc[3][r]);
        }
    }

    /// Any number of channels, in register blocks of 8 with four partial sums.
    fn output_any(&self, out: &mut [f64]) {
        let (l, c) = (self.taps.len(), self.nch);
        // Samples pos..pos+l (in the doubled ring) are oldest..newest.
        let hist = &self.buf.as_slice()[self.pos * c..(self.pos + l) * c];
        for c0 in (0..c).step_by(8) {
            let width = (c - c0).min(8);
            let mut acc = [[0.0f64; 8]; 4];
            for (i, h) in self.taps.iter().enumerate() {
                let s = &hist[i * c + c0..i * c + c0 + width];
                for (a, v) in acc[i % 4].iter_mut().zip(s) {
                    *a += h * v;
                }
            }
            for (k, o) in out[c0..c0 + width].iter_mut().enumerate() {
                *o = (acc[0][k] + acc[1][k]) + (acc[2][k] + acc[3][k]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_delayed_sine_comes_out_at_the_stated_delay() {
        let mut d = Decimator::new(161, 10, 2);
        let f = 500.0 / 1e5;
        let mut out = [0.0; 2];
        for i in 0..2000 {
            let x = (std::f64::consts::TAU * f * i as f64).sin();
            d.push(&[x, 2.0 * x]);
            if i > 400 {
                d.output(&mut out);
                let t = (i - d.delay()) as f64;
                let expect = (std::f64::consts::TAU * f * t).sin() * gain(d.taps(), f);
                assert!((out[0] - expect).abs() < 1e-9 && (out[1] - 2.0 * expect).abs() < 1e-9);
            }
        }
    }

    /// The eight-channel kernel (AVX-512 where the CPU has it) against the general path,
    /// and both against a naive convolution of the last L inputs.
    #[test]
    fn eight_channel_kernel_matches_the_general_path_and_a_naive_sum() {
        let (len, nch) = (321, 8);
        let mut d = Decimator::new(len, 20, nch);
        let mut hist: Vec<[f64; 8]> = Vec::new();
        let (mut a, mut b) = ([0.0; 8], [0.0; 8]);
        for i in 0..1000 {
            let x: [f64; 8] =
                std::array::from_fn(|c| ((i * 7 + c * 13) as f64 * 0.37).sin() * (c + 1) as f64);
            d.push(&x);
            hist.push(x);
            if i % 97 == 96 {
                d.output(&mut a);
                d.output_any(&mut b);
                for c in 0..nch {
                    let naive: f64 = (0..len)
                        .map(|k| {
                            d.taps()[k] * hist.len().checked_sub(1 + k).map_or(0.0, |j| hist[j][c])
                        })
                        .sum();
                    assert!(
                        (a[c] - b[c]).abs() < 1e-12 && (a[c] - naive).abs() < 1e-12,
                        "{c}: {} {} {naive}",
                        a[c],
                        b[c]
                    );
                }
            }
        }
    }
}

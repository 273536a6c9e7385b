//! Multichannel two-stage decimator: the anti-alias filter between the integrator's rate
//! R·fs and the output rate fs, specified as a data-acquisition filter is: flat within
//! 0.1 dB from 0 to 0.45·fs, and at least 80 dB down from 0.55·fs up, where everything
//! that would alias into 0–0.45·fs lies (tests/decimation.rs measures it with tones).
//!
//! - Stage A (rate R·fs → 2·fs, R even): Kaiser-windowed sinc, cut-off fs, 5·R + 1 taps.
//!   Its transition may run from 0.45·fs to 1.55·fs: what lies in 0.55–1.55·fs folds to
//!   0.45–1.45·fs at 2·fs, which stage B removes.
//! - Stage B (2·fs → fs): a half-band filter, 111 taps of which 56 are non-zero,
//!   transition 0.45–0.55·fs.
//!
//! Both are designed for 85 dB (Kaiser β = 8.41) so that the cascade keeps 80 dB. Stage
//! A spans 2.5 output periods either side for every R, stage B 27.5: the delay is 30
//! output periods whatever the step, and the history of stage A covers the same time for
//! every R, which lets [`Decimator::retime`] change R mid-run (the simulator's step
//! follows the speed). Output k is the filtered signal at time k/fs, where the caller's
//! step g is at time g/(R·fs).

use crate::simd::{Aligned, Kernel};

/// Kaiser window parameter for 85 dB: 0.1102·(85 − 8.7).
const KAISER_BETA: f64 = 8.41;
/// Upper edge of the flat band, as a fraction of the output rate.
pub const PASS_FRACTION: f64 = 0.45;
/// Lower edge of the rejected band, as a fraction of the output rate.
pub const STOP_FRACTION: f64 = 0.55;
/// Taps of the half-band stage (4·k + 3, so that its end taps are non-zero).
const HALF_BAND_TAPS: usize = 111;
/// Stage A's half-length in output periods (its taps: 2·A_SPAN·R + 1).
const A_SPAN_TWICE: usize = 5;
/// Delay from input to output, in output periods: 2.5 (stage A) + 27.5 (stage B).
pub const DELAY_OUTPUTS: i64 = 30;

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

/// Kaiser-windowed sinc low-pass of odd length `len`, cut-off `fc` (fraction of the
/// input rate), unit DC gain.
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

/// The half-band stage's taps (every second one, except the centre, is exactly 0).
pub fn half_band() -> Vec<f64> {
    let mut h = lowpass(HALF_BAND_TAPS, 0.25);
    let c = HALF_BAND_TAPS / 2;
    for (i, x) in h.iter_mut().enumerate() {
        if i != c && (i as i64 - c as i64) % 2 == 0 {
            *x = 0.0;
        }
    }
    h
}

/// Stage A's taps for `ratio` steps per output sample.
pub fn stage_a(ratio: usize) -> Vec<f64> {
    lowpass(A_SPAN_TWICE * ratio + 1, 1.0 / ratio as f64)
}

/// Gain of the whole cascade for a tone at `f` Hz, output rate `fs`, `ratio` steps per
/// output (the tone's level in the output after aliasing).
pub fn cascade_gain(ratio: usize, fs: f64, f: f64) -> f64 {
    gain(&stage_a(ratio), f / (ratio as f64 * fs)) * gain(&half_band(), f / (2.0 * fs))
}

/// A ring of the last `len` samples of `nch` channels, doubled so that they are always
/// contiguous (sample-major; with 8 channels each sample is one cache line).
#[derive(Debug, Clone)]
struct Ring {
    len: usize,
    nch: usize,
    buf: Aligned,
    pos: usize,
}

impl Ring {
    fn new(len: usize, nch: usize) -> Self {
        Self {
            len,
            nch,
            buf: Aligned::zeros(2 * len * nch),
            pos: 0,
        }
    }

    #[inline]
    fn push(&mut self, x: &[f64]) {
        let (c, a, b) = (
            self.nch,
            self.pos * self.nch,
            (self.pos + self.len) * self.nch,
        );
        let buf = self.buf.as_mut_slice();
        if c == 8 {
            // A fixed-size copy compiles to two vector moves (not a memmove call).
            let line: [f64; 8] = std::array::from_fn(|i| x[i]);
            buf[a..a + 8].copy_from_slice(&line);
            buf[b..b + 8].copy_from_slice(&line);
        } else {
            buf[a..a + c].copy_from_slice(&x[..c]);
            buf[b..b + c].copy_from_slice(&x[..c]);
        }
        self.pos += 1;
        if self.pos == self.len {
            self.pos = 0;
        }
    }

    /// The last `len` samples, oldest first.
    #[inline]
    fn history(&self) -> &[f64] {
        &self.buf.as_slice()[self.pos * self.nch..(self.pos + self.len) * self.nch]
    }
}

/// The two-stage FIR decimator of several channels (see the module doc).
#[derive(Debug, Clone)]
pub struct Decimator {
    nch: usize,
    ratio: usize,
    a_taps: Vec<f64>,
    a: Ring,
    /// Non-zero half-band taps and their positions in stage B's history.
    b_taps: Vec<f64>,
    b_at: Vec<usize>,
    b: Ring,
    a_out: Vec<f64>,
    out: Vec<f64>,
    kernel: Kernel,
    /// The next step at which stage A produces a sample (`i64::MIN`: not known yet).
    next_a: i64,
}

impl Decimator {
    /// A decimator for `ratio` (even, ≥ 2) steps per output sample over `nch` channels.
    pub fn new(ratio: usize, nch: usize) -> Result<Self, String> {
        check_ratio(ratio)?;
        let a_taps = stage_a(ratio);
        let hb = half_band();
        let (b_at, b_taps): (Vec<usize>, Vec<f64>) = hb
            .iter()
            .enumerate()
            .filter(|(_, h)| **h != 0.0)
            .map(|(i, h)| (i, *h))
            .unzip();
        let mut me = Self {
            nch,
            ratio,
            a: Ring::new(a_taps.len(), nch),
            a_taps,
            b_taps,
            b_at,
            b: Ring::new(HALF_BAND_TAPS, nch),
            a_out: vec![0.0; nch],
            out: vec![0.0; nch],
            kernel: Kernel::Portable,
            next_a: i64::MIN,
        };
        let k = crate::simd::pick("the decimator", ratio * 64 + nch, |k| me.time_pushes(k));
        me.kernel = k;
        Ok(me)
    }

    /// Wall time of 40 output samples' worth of steps through a copy with kernel `k`
    /// (the kernel calibration's probe).
    fn time_pushes(&self, k: Kernel) -> f64 {
        let mut probe = self.clone();
        probe.kernel = k;
        let x = vec![0.0; self.nch];
        let t = std::time::Instant::now();
        for g in 0..(40 * self.ratio) as i64 {
            std::hint::black_box(probe.push(g, std::hint::black_box(&x)));
        }
        t.elapsed().as_secs_f64()
    }

    /// The build of the filter in use.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Steps per output sample.
    pub fn ratio(&self) -> usize {
        self.ratio
    }

    /// Delay from input to output in steps (30 output periods).
    pub fn delay_steps(&self) -> i64 {
        DELAY_OUTPUTS * self.ratio as i64
    }

    /// Appends the input at step `g` (consecutive calls: consecutive steps). Returns the
    /// index k of the output sample it completes (the filtered signal at time k/fs, now
    /// in [`Decimator::output`]), if any.
    #[inline]
    pub fn push(&mut self, g: i64, x: &[f64]) -> Option<i64> {
        self.a.push(x);
        // Stage A fires every r1 = R/2 steps: a comparison per step (a remainder only
        // when the steps are not the consecutive ones expected).
        let r1 = (self.ratio / 2) as i64;
        let ga = g - (self.a_taps.len() as i64 - 1) / 2;
        if g != self.next_a {
            let r = ga.rem_euclid(r1);
            self.next_a = g - r + r1;
            if r != 0 {
                return None;
            }
        }
        self.next_a = g + r1;
        fir(
            self.kernel,
            self.a.history(),
            &self.a_taps,
            None,
            self.nch,
            &mut self.a_out,
        );
        self.b.push(&self.a_out);
        let m = ga.div_euclid(r1) - (HALF_BAND_TAPS as i64 - 1) / 2;
        if m.rem_euclid(2) != 0 {
            return None;
        }
        fir(
            self.kernel,
            self.b.history(),
            &self.b_taps,
            Some(&self.b_at),
            self.nch,
            &mut self.out,
        );
        Some(m.div_euclid(2))
    }

    /// The last completed output sample, one value per channel.
    pub fn output(&self) -> &[f64] {
        &self.out
    }

    /// Continues at `ratio` steps per output from the next push. Call it when the last
    /// step pushed lies on the output grid (a multiple of the old ratio), and renumber
    /// the steps: step g becomes g·new/old. Stage A's history (the same span of time for
    /// every ratio) is resampled onto the new steps by cubic interpolation; stage B's
    /// runs at 2·fs either way and is kept.
    pub fn retime(&mut self, ratio: usize) -> Result<(), String> {
        check_ratio(ratio)?;
        if ratio == self.ratio {
            return Ok(());
        }
        let old = self.a.history().to_vec();
        let (n_old, nch) = (self.a_taps.len(), self.nch);
        let taps = stage_a(ratio);
        let mut ring = Ring::new(taps.len(), nch);
        let scale = self.ratio as f64 / ratio as f64;
        let mut x = vec![0.0; nch];
        for j in (0..taps.len()).rev() {
            // New sample j steps back lies s old steps back (the oldest ones coincide).
            let s = j as f64 * scale;
            let pos = (n_old - 1) as f64 - s;
            let i = (pos.floor() as usize).min(n_old - 1);
            let t = pos - i as f64;
            let at = |k: isize| -> usize { (i as isize + k).clamp(0, n_old as isize - 1) as usize };
            let w = catmull_rom(t);
            for (c, xc) in x.iter_mut().enumerate() {
                *xc = (0..4)
                    .map(|k| w[k] * old[at(k as isize - 1) * nch + c])
                    .sum();
            }
            ring.push(&x);
        }
        self.ratio = ratio;
        self.a_taps = taps;
        self.a = ring;
        self.next_a = i64::MIN;
        Ok(())
    }
}

/// Weights of samples i−1, i, i+1, i+2 for a point at i + t (Catmull–Rom cubic).
fn catmull_rom(t: f64) -> [f64; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

fn check_ratio(ratio: usize) -> Result<(), String> {
    if ratio >= 2 && ratio.is_multiple_of(2) {
        Ok(())
    } else {
        Err(format!(
            "{ratio} integration steps per output sample: the decimator needs an even number"
        ))
    }
}

/// out[c] = Σ_i taps[i]·hist[at(i)][c] with at(i) = i (dense) or `at[i]` (sparse).
#[inline]
fn fir(
    kernel: Kernel,
    hist: &[f64],
    taps: &[f64],
    at: Option<&[usize]>,
    nch: usize,
    out: &mut [f64],
) {
    if nch == 8 {
        match kernel {
            // SAFETY: `simd::pick` returns only kernels this CPU runs.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { fir8_avx512(hist, taps, at, out) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { fir8_avx2(hist, taps, at, out) },
            _ => fir8(hist, taps, at, out),
        }
        return;
    }
    for c0 in (0..nch).step_by(8) {
        let width = (nch - c0).min(8);
        let mut acc = [[0.0f64; 8]; 4];
        for (i, h) in taps.iter().enumerate() {
            let row = at.map_or(i, |a| a[i]) * nch + c0;
            for (a, v) in acc[i % 4].iter_mut().zip(&hist[row..row + width]) {
                *a += h * v;
            }
        }
        for (k, o) in out[c0..c0 + width].iter_mut().enumerate() {
            *o = (acc[0][k] + acc[1][k]) + (acc[2][k] + acc[3][k]);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fir8_avx512(hist: &[f64], taps: &[f64], at: Option<&[usize]>, out: &mut [f64]) {
    fir8(hist, taps, at, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fir8_avx2(hist: &[f64], taps: &[f64], at: Option<&[usize]>, out: &mut [f64]) {
    fir8(hist, taps, at, out);
}

/// Eight channels: each sample is one line; four partial sums (taps i mod 4) break the
/// add chain.
#[inline(always)]
fn fir8(hist: &[f64], taps: &[f64], at: Option<&[usize]>, out: &mut [f64]) {
    let (lines, _) = hist.as_chunks::<8>();
    let mut acc = [[0.0f64; 8]; 4];
    let (quads, rest) = taps.as_chunks::<4>();
    match at {
        None => {
            let (lq, _) = lines.as_chunks::<4>();
            for (h, s) in quads.iter().zip(lq) {
                for k in 0..4 {
                    for r in 0..8 {
                        acc[k][r] += h[k] * s[k][r];
                    }
                }
            }
            let tail = &lines[4 * quads.len()..];
            for (h, s) in rest.iter().zip(tail) {
                for r in 0..8 {
                    acc[0][r] += h * s[r];
                }
            }
        }
        Some(at) => {
            let (aq, ar) = at.as_chunks::<4>();
            for (h, j) in quads.iter().zip(aq) {
                for k in 0..4 {
                    let s = &lines[j[k]];
                    for r in 0..8 {
                        acc[k][r] += h[k] * s[r];
                    }
                }
            }
            for (h, &j) in rest.iter().zip(ar) {
                for r in 0..8 {
                    acc[0][r] += h * lines[j][r];
                }
            }
        }
    }
    for (r, o) in out[..8].iter_mut().enumerate() {
        *o = (acc[0][r] + acc[1][r]) + (acc[2][r] + acc[3][r]);
    }
}

//! Angle-domain resampling: turns a sampled signal with a known shaft angle per sample
//! into whole revolutions of the driven gear, `bins` points per revolution, by
//! band-limited (Kaiser-windowed sinc) interpolation at the fractional sample index where
//! the angle reaches each bin's angle. This is what makes synchronous averaging exact
//! under speed fluctuation: a bin is a shaft angle, not a sample count.
//!
//! Revolution m covers driven-gear angles [2πm, 2π(m+1)); bin j is at 2π(m + j/bins).

use gearwatch_model::signal::decimate::bessel_i0;
use std::f64::consts::{PI, TAU};

/// Half-length of the interpolation kernel (samples each side).
const HALF: usize = 8;
/// Kaiser β of the kernel window.
const BETA: f64 = 8.0;

/// One completed revolution of each resampled signal.
#[derive(Debug, Clone)]
pub struct Revolution {
    /// Driven-gear revolution number (floor of angle / 2π).
    pub index: i64,
    /// One vector of `bins` values per signal.
    pub signals: Vec<Vec<f64>>,
    /// Length of the revolution in (fractional) samples: its mean speed.
    pub samples: f64,
}

impl Revolution {
    /// Becomes a copy of `other`, reusing its own buffers (no allocation once they
    /// have the size).
    pub fn copy_from(&mut self, other: &Revolution) {
        self.index = other.index;
        self.samples = other.samples;
        self.signals.resize_with(other.signals.len(), Vec::new);
        for (d, s) in self.signals.iter_mut().zip(&other.signals) {
            d.clear();
            d.extend_from_slice(s);
        }
    }
}

/// Streaming resampler of `nsig` signals sharing one angle track.
pub struct AngleResampler {
    bins: usize,
    angle: Vec<f64>,
    data: Vec<Vec<f64>>,
    /// Next bin to produce: revolution and bin index; None until the first sample.
    next: Option<(i64, usize)>,
    current: Vec<Vec<f64>>,
    /// Index into `angle` where the search for the next bin starts.
    cursor: usize,
    /// Samples dropped from the front of the buffers (global index offset).
    dropped: usize,
    /// Global fractional sample index of the current revolution's bin 0.
    rev_start: f64,
    /// The interpolated weights of one bin.
    weights: [f64; 2 * HALF],
    /// Use the AVX2/FMA bin ([`vector_paths`]).
    vector: bool,
    table: &'static [f64],
    /// The revolution being filled (handed to the caller by reference when complete).
    done: Revolution,
}

/// Kaiser-windowed sinc; `inv_i0_beta` = 1 / I0(β).
fn kernel(t: f64, inv_i0_beta: f64) -> f64 {
    let h = HALF as f64;
    if t.abs() >= h {
        return 0.0;
    }
    let sinc = if t.abs() < 1e-12 {
        1.0
    } else {
        (PI * t).sin() / (PI * t)
    };
    sinc * bessel_i0(BETA * (1.0 - (t / h).powi(2)).sqrt()) * inv_i0_beta
}

/// Fractional offsets tabulated per sample: the kernel's 2·HALF taps at offsets p/PHASES,
/// p = 0..=PHASES, interpolated linearly in between. The taps' second derivative is at
/// most π²/3, so the weights are within (1/PHASES)²/8·π²/3 ≈ 1.6e-6 of the kernel's
/// (and then normalised to unit sum): one table read per tap instead of a sine and a
/// Bessel series, which were 80 % of the detector's time per frame.
const PHASES: usize = 512;

/// The polyphase table, `(PHASES + 1) × 2·HALF`, row p holding kernel(p/PHASES − d) for
/// d = 1 − HALF ..= HALF; built once per process.
fn table() -> &'static [f64] {
    static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let inv = 1.0 / bessel_i0(BETA);
        let mut t = Vec::with_capacity((PHASES + 1) * 2 * HALF);
        for p in 0..=PHASES {
            let u = p as f64 / PHASES as f64;
            let row: Vec<f64> = (0..2 * HALF)
                .map(|m| kernel(u - (m as f64 + 1.0 - HALF as f64), inv))
                .collect();
            // Unit sum per row (DC gain 1), so that the interpolated weights sum to 1 too
            // (interpolation is linear) and a bin needs no division by their sum.
            let sum: f64 = row.iter().sum();
            t.extend(row.iter().map(|w| w / sum));
        }
        t
    })
}

/// True when the detector's AVX2/FMA builds (the resampler's bin loop, the revolution's
/// passes, the healthy harmonics) run: `GEARWATCH_KERNEL` when it is set (`portable`
/// turns them off), else a calibration once per process: the resampler, its largest
/// share, timed on a synthetic signal with each build (`simd::pick_among`), so that a
/// CPU where the vector build is not faster runs the portable one.
pub fn vector_paths() -> bool {
    use gearwatch_model::simd::{Kernel, pick_among};
    static V: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *V.get_or_init(|| {
        let n = 4096;
        let ang: Vec<f64> = (0..n).map(|i| 0.0077 * i as f64).collect();
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let time = |k: Kernel| {
            // Not `new`: it asks this very function.
            let mut rs = AngleResampler::with_vector(1024, 2, k != Kernel::Portable);
            let t = std::time::Instant::now();
            rs.push(&ang, &[&x, &x], |r| {
                std::hint::black_box(r);
            });
            t.elapsed().as_secs_f64()
        };
        pick_among(
            "the detector's vector paths",
            1,
            &[Kernel::Avx2, Kernel::Portable],
            time,
        ) != Kernel::Portable
    })
}

impl AngleResampler {
    /// `bins` points per revolution, `nsig` signals.
    pub fn new(bins: usize, nsig: usize) -> Self {
        Self::with_vector(bins, nsig, vector_paths())
    }

    fn with_vector(bins: usize, nsig: usize, vector: bool) -> Self {
        Self {
            bins,
            angle: Vec::new(),
            data: vec![Vec::new(); nsig],
            next: None,
            current: vec![vec![0.0; bins]; nsig],
            cursor: 0,
            dropped: 0,
            rev_start: 0.0,
            weights: [0.0; 2 * HALF],
            vector,
            table: table(),
            done: Revolution {
                index: 0,
                signals: vec![vec![0.0; bins]; nsig],
                samples: 0.0,
            },
        }
    }

    /// Points per revolution.
    pub fn bins(&self) -> usize {
        self.bins
    }

    /// Forgets everything (after a gap): the next revolution starts at the next whole
    /// revolution after the next sample.
    pub fn reset(&mut self) {
        self.angle.clear();
        self.data.iter_mut().for_each(Vec::clear);
        self.next = None;
        self.cursor = 0;
        self.dropped = 0;
    }

    /// Appends samples (angle in rad, increasing; one slice per signal, each as long as
    /// `angle`) and calls `done` for every revolution completed. The revolution is lent:
    /// a caller that keeps it copies it (into buffers it reuses, with
    /// [`Revolution::copy_from`]); nothing here allocates once the buffers have grown to
    /// a frame's size.
    pub fn push(&mut self, angle: &[f64], signals: &[&[f64]], mut done: impl FnMut(&Revolution)) {
        if angle.is_empty() {
            return;
        }
        self.angle.extend_from_slice(angle);
        for (d, s) in self.data.iter_mut().zip(signals) {
            d.extend_from_slice(s);
        }
        if self.next.is_none() {
            // Start at the first whole revolution with HALF samples of history before it.
            let a = self.angle[HALF.min(self.angle.len() - 1)];
            self.next = Some(((a / TAU).floor() as i64 + 1, 0));
        }
        #[cfg(target_arch = "x86_64")]
        if self.vector {
            // SAFETY: `vector` is set only when the CPU has AVX2 and FMA.
            unsafe { self.bins_avx2(&mut done) };
            self.trim();
            return;
        }
        self.fill_bins::<false>(&mut done);
        self.trim();
    }

    /// [`Self::fill_bins`] compiled for AVX2/FMA, its bin kernel inlined (one call per bin
    /// across a feature boundary cost as much as the bin).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn bins_avx2(&mut self, done: &mut impl FnMut(&Revolution)) {
        self.fill_bins::<true>(done);
    }

    /// Every bin the buffered samples allow; `VECTOR`: with [`bin_avx2`].
    #[inline(always)]
    fn fill_bins<const VECTOR: bool>(&mut self, done: &mut impl FnMut(&Revolution)) {
        let n = self.angle.len();
        let bin_angle = TAU / self.bins as f64;
        while let Some((m, j)) = self.next {
            let target = TAU * m as f64 + bin_angle * j as f64;
            // A branch, on purpose: taken branch-free (cursor += (angle <= target)) the
            // cursor becomes a data dependence from bin to bin and the loop ran 20 %
            // slower (0.039 against 0.032 µs per sample, `cargo bench --bench detector`).
            while self.cursor + 1 < n && self.angle[self.cursor + 1] <= target {
                self.cursor += 1;
            }
            let i = self.cursor;
            if i + HALF >= n || self.angle[i] > target {
                break; // need more samples after the target
            }
            if i < HALF {
                // Not enough history (start after a reset): skip to the next revolution.
                self.next = Some((m + 1, 0));
                continue;
            }
            let (a0, a1) = (self.angle[i], self.angle[i + 1]);
            let u = ((target - a0) / (a1 - a0).max(1e-300)).clamp(0.0, 1.0);
            let pf = u * PHASES as f64;
            let p = (pf as usize).min(PHASES - 1);
            let f = pf - p as f64;
            let (r0, r1) = (
                &self.table[p * 2 * HALF..(p + 1) * 2 * HALF],
                &self.table[(p + 1) * 2 * HALF..(p + 2) * 2 * HALF],
            );
            let lo = i + 1 - HALF;
            #[cfg(target_arch = "x86_64")]
            let done_vector = VECTOR
                // SAFETY: VECTOR is true only inside `bins_avx2`, whose caller checked
                // that the CPU has AVX2 and FMA.
                && unsafe { bin_avx2(r0, r1, f, &self.data, lo, &mut self.current, j) };
            #[cfg(not(target_arch = "x86_64"))]
            let done_vector = false;
            if !done_vector {
                for ((w, a), b) in self.weights.iter_mut().zip(r0).zip(r1) {
                    *w = a + f * (b - a);
                }
                for (d, c) in self.data.iter().zip(&mut self.current) {
                    let x = &d[lo..lo + 2 * HALF];
                    // Four partial sums: independent chains kept in registers.
                    let mut acc = [0.0; 4];
                    for k in (0..2 * HALF).step_by(4) {
                        for q in 0..4 {
                            acc[q] += self.weights[k + q] * x[k + q];
                        }
                    }
                    c[j] = (acc[0] + acc[1]) + (acc[2] + acc[3]);
                }
            }
            let at = (self.dropped + i) as f64 + u;
            if j == 0 {
                self.rev_start = at;
            }
            if j + 1 == self.bins {
                let b = self.bins as f64;
                // Swapped, not copied: `current` takes the old buffers for the next one.
                std::mem::swap(&mut self.done.signals, &mut self.current);
                self.done.index = m;
                self.done.samples = (at - self.rev_start) * b / (b - 1.0);
                done(&self.done);
                self.next = Some((m + 1, 0));
            } else {
                self.next = Some((m, j + 1));
            }
        }
    }

    /// Drops samples no longer needed (keeps HALF of history before the cursor).
    fn trim(&mut self) {
        let keep_from = self.cursor.saturating_sub(HALF);
        if keep_from > 4096 {
            self.angle.drain(..keep_from);
            self.data.iter_mut().for_each(|d| {
                d.drain(..keep_from);
            });
            self.cursor -= keep_from;
            self.dropped += keep_from;
        }
    }
}

/// One bin with AVX2/FMA: the 16 weights interpolated in four registers, then one dot
/// product per signal (the baseline x86-64 build does all of it in scalar SSE2).
/// Writes bin `j` of every signal from taps `lo..lo + 2·HALF`; false (nothing written)
/// if a slice is too short, which the caller's indexing never makes.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn bin_avx2(
    r0: &[f64],
    r1: &[f64],
    f: f64,
    data: &[Vec<f64>],
    lo: usize,
    out: &mut [Vec<f64>],
    j: usize,
) -> bool {
    use std::arch::x86_64::*;
    // The dot products below are written out for 16 taps.
    const N: usize = 2 * HALF;
    const _: () = assert!(N == 16);
    if r0.len() < N
        || r1.len() < N
        || data.iter().any(|d| d.len() < lo + N)
        || out.iter().any(|c| c.len() <= j)
    {
        return false;
    }
    let vf = _mm256_set1_pd(f);
    let mut w = [_mm256_setzero_pd(); N / 4];
    for (q, wq) in w.iter_mut().enumerate() {
        // SAFETY: 4q + 4 ≤ N ≤ the length of r0 and r1 (checked above).
        unsafe {
            let a = _mm256_loadu_pd(r0.as_ptr().add(4 * q));
            let b = _mm256_loadu_pd(r1.as_ptr().add(4 * q));
            *wq = _mm256_fmadd_pd(vf, _mm256_sub_pd(b, a), a);
        }
    }
    for (d, c) in data.iter().zip(out.iter_mut()) {
        // SAFETY: lo + N ≤ d.len() (checked above).
        let acc = unsafe {
            let x = d.as_ptr().add(lo);
            let mut a0 = _mm256_mul_pd(w[0], _mm256_loadu_pd(x));
            let mut a1 = _mm256_mul_pd(w[1], _mm256_loadu_pd(x.add(4)));
            a0 = _mm256_fmadd_pd(w[2], _mm256_loadu_pd(x.add(8)), a0);
            a1 = _mm256_fmadd_pd(w[3], _mm256_loadu_pd(x.add(12)), a1);
            _mm256_add_pd(a0, a1)
        };
        let s = _mm_add_pd(_mm256_castpd256_pd128(acc), _mm256_extractf128_pd(acc, 1));
        c[j] = _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
    }
    true
}

/// Upper edge of the band the indicators use, as a fraction of the sample rate: the
/// simulator's decimation (as a data-acquisition anti-alias filter) is flat and alias-free
/// to 0.45·fs ([`gearwatch_model::signal::decimate::PASS_FRACTION`]); above it, what comes back
/// aliased does not follow the shaft angle.
pub const BAND_FRACTION: f64 = gearwatch_model::signal::decimate::PASS_FRACTION;

/// Angle-domain points per driven revolution: a power of two with at least 20 % more
/// points than samples, so the resampling never decimates.
pub fn bins_for(speed_rpm: f64, teeth: [u32; 2], fs: f64) -> usize {
    let f2 = speed_rpm / 60.0 * teeth[0] as f64 / teeth[1] as f64;
    ((1.2 * fs / f2).ceil() as usize)
        .next_power_of_two()
        .max(64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 bin and the portable one give the same revolutions (to rounding).
    #[test]
    fn vector_and_portable_bins_agree() {
        let n = 20_000;
        let ang: Vec<f64> = (0..n)
            .map(|i| 0.0077 * i as f64 + 1e-3 * (i as f64 * 1e-3).sin())
            .collect();
        let x: Vec<f64> = (0..n)
            .map(|i| (i as f64 * 0.37).sin() + 0.1 * (i as f64 * 1.9).cos())
            .collect();
        let y: Vec<f64> = x.iter().map(|v| v * v - 0.3).collect();
        let run = |vector: bool| {
            let mut rs = AngleResampler::new(1024, 2);
            rs.vector = vector;
            let mut out = Vec::new();
            for c in 0..20 {
                let r = c * 1000..(c + 1) * 1000;
                rs.push(&ang[r.clone()], &[&x[r.clone()], &y[r]], |rev| {
                    out.push(rev.clone())
                });
            }
            out
        };
        let (a, b) = (run(true), run(false));
        assert!(a.len() >= 10 && a.len() == b.len());
        let worst = a
            .iter()
            .zip(&b)
            .flat_map(|(p, q)| p.signals.iter().flatten().zip(q.signals.iter().flatten()))
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-13, "worst {worst:e}");
    }

    /// Every bin against a direct evaluation: the bin's sample interval found by binary
    /// search, the exact Kaiser-windowed sinc at its 16 offsets (normalised to unit
    /// sum), under a speed that varies by ±30 % (up to 2 bins per sample and below one)
    /// and frames of uneven length. The table's interpolation is within 1.6e-6 of the
    /// kernel, so the bins agree to 1e-5 of the signal's amplitude.
    #[test]
    fn bins_equal_a_direct_evaluation() {
        let n = 30_000;
        let ang: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64;
                0.0077 * t + 0.0077 * 0.3 * 1500.0 / TAU * (TAU * t / 1500.0).sin()
            })
            .collect();
        let x: Vec<f64> = (0..n)
            .map(|i| (i as f64 * 0.37).sin() + 0.1 * (i as f64 * 1.9).cos())
            .collect();
        let inv = 1.0 / bessel_i0(BETA);
        let direct = |m: i64, j: usize| {
            let theta = TAU * (m as f64 + j as f64 / 1024.0);
            let i = ang.partition_point(|a| *a <= theta) - 1;
            let u = (theta - ang[i]) / (ang[i + 1] - ang[i]);
            let w: Vec<f64> = (0..2 * HALF)
                .map(|q| kernel(u - (q as f64 + 1.0 - HALF as f64), inv))
                .collect();
            let sum: f64 = w.iter().sum();
            (0..2 * HALF)
                .map(|q| w[q] / sum * x[i + 1 - HALF + q])
                .sum::<f64>()
        };
        for vector in [true, false] {
            let mut rs = AngleResampler::with_vector(1024, 1, vector);
            let (mut revs, mut worst) = (0, 0.0_f64);
            let mut at = 0;
            for len in [1, 7, 300, 1024, 2500, 64].iter().cycle() {
                if at + len > n {
                    break;
                }
                let r = at..at + len;
                at += len;
                rs.push(&ang[r.clone()], &[&x[r]], |rev| {
                    revs += 1;
                    for (j, v) in rev.signals[0].iter().enumerate() {
                        worst = worst.max((v - direct(rev.index, j)).abs());
                    }
                });
            }
            assert!(revs >= 25, "{revs} revolutions");
            assert!(worst < 1e-5, "vector {vector}: worst {worst:e}");
        }
    }

    /// A signal that is a pure order of the revolution comes out as that order, exactly
    /// in angle, under a strongly varying speed.
    #[test]
    fn order_signal_under_varying_speed() {
        let fs = 10_000.0;
        let n = 40_000;
        // Angle with ±5 % speed wobble: θ(t) = ω t + a sin(2π f t).
        let (w, a, f) = (76.8, 0.05 * 76.8 / (TAU * 0.7), 0.7);
        let ang: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                w * t + a * (TAU * f * t).sin()
            })
            .collect();
        let order = 30.0;
        let x: Vec<f64> = ang.iter().map(|th| (order * th).cos()).collect();
        let mut rs = AngleResampler::new(1024, 1);
        let mut worst: f64 = 0.0;
        let mut revs = 0;
        for c in 0..(n / 1000) {
            let r = c * 1000..(c + 1) * 1000;
            rs.push(&ang[r.clone()], &[&x[r]], |rev| {
                revs += 1;
                for (j, v) in rev.signals[0].iter().enumerate() {
                    let th = TAU * (rev.index as f64 + j as f64 / 1024.0);
                    worst = worst.max((v - (order * th).cos()).abs());
                }
            });
        }
        assert!(revs >= 40, "{revs} revolutions");
        // Order 30 at ~12 rev/s is ~370 Hz at 10 kHz: the kernel is accurate to 1e-3.
        assert!(worst < 2e-3, "worst interpolation error {worst}");
    }
}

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
    /// The interpolated weights of one bin (portable build).
    weights: [f64; 2 * HALF],
    /// Use the AVX2/FMA bin ([`vector_paths`]).
    vector: bool,
    table: &'static [f64],
    /// The vector build's table ([`paired_table`]).
    pairs: &'static [f64],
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
            pairs: paired_table(),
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

    /// Every bin the buffered samples allow, a stretch of one revolution's ready bins
    /// at a time; `VECTOR`: with [`stretch_avx2`].
    #[inline(always)]
    fn fill_bins<const VECTOR: bool>(&mut self, done: &mut impl FnMut(&Revolution)) {
        let n = self.angle.len();
        if n <= HALF {
            return;
        }
        let bins = self.bins;
        let bin_angle = TAU / bins as f64;
        // A bin is ready when HALF samples follow its interval: when its angle is below
        // this sample's (the angles increase). The last interval a ready bin can have:
        let a_lim = self.angle[n - HALF];
        let hi = n - 1 - HALF;
        while let Some((m, j0)) = self.next {
            let base = TAU * m as f64;
            let target = |j: usize| base + bin_angle * j as f64;
            let t0 = target(j0);
            // The first bin's interval: the last sample at or before its angle.
            let mut i = self.cursor;
            while i + 1 < n && self.angle[i + 1] <= t0 {
                i += 1;
            }
            self.cursor = i;
            if i + HALF >= n || self.angle[i] > t0 {
                break; // need more samples after the target
            }
            if i < HALF {
                // Not enough history (start after a reset): skip to the next revolution.
                self.next = Some((m + 1, 0));
                continue;
            }
            // The first bin not ready, estimated, then made exact (rounding can put the
            // estimate one off).
            let mut j_end = (((a_lim - base) / bin_angle).ceil().max(j0 as f64) as usize).min(bins);
            while j_end > j0 && target(j_end - 1) >= a_lim {
                j_end -= 1;
            }
            while j_end < bins && target(j_end) < a_lim {
                j_end += 1;
            }
            if j_end == j0 {
                break; // angles that do not increase
            }
            if j0 == 0 {
                self.rev_start = (self.dropped + i) as f64 + frac(&self.angle, i, t0);
            }
            let stretch = Stretch {
                base,
                bin_angle,
                bins: j0..j_end,
                first: i,
                hi,
            };
            #[cfg(target_arch = "x86_64")]
            let last = if VECTOR {
                // SAFETY: VECTOR is true only inside `bins_avx2`, whose caller checked
                // that the CPU has AVX2 and FMA.
                unsafe {
                    match self.data.len() {
                        1 => stretch_avx2::<1>(
                            &self.angle,
                            &self.data,
                            &mut self.current,
                            self.pairs,
                            &stretch,
                        ),
                        2 => stretch_avx2::<2>(
                            &self.angle,
                            &self.data,
                            &mut self.current,
                            self.pairs,
                            &stretch,
                        ),
                        _ => None,
                    }
                }
            } else {
                None
            };
            #[cfg(not(target_arch = "x86_64"))]
            let last = None;
            let (i, u) = last.unwrap_or_else(|| self.stretch_portable(&stretch));
            self.cursor = i;
            if j_end == bins {
                let at = (self.dropped + i) as f64 + u;
                let b = bins as f64;
                // Swapped, not copied: `current` takes the old buffers for the next one.
                std::mem::swap(&mut self.done.signals, &mut self.current);
                self.done.index = m;
                self.done.samples = (at - self.rev_start) * b / (b - 1.0);
                done(&self.done);
                self.next = Some((m + 1, 0));
            } else {
                self.next = Some((m, j_end));
            }
        }
    }

    /// A stretch's bins in the portable build (any number of signals); returns the last
    /// bin's interval and fraction ([`frac`]).
    fn stretch_portable(&mut self, s: &Stretch) -> (usize, f64) {
        let (mut i, mut u) = (s.first, 0.0);
        for j in s.bins.clone() {
            let target = s.base + s.bin_angle * j as f64;
            while i < s.hi && self.angle[i + 1] <= target {
                i += 1;
            }
            u = frac(&self.angle, i, target);
            let pf = u * PHASES as f64;
            let p = (pf as usize).min(PHASES - 1);
            let f = pf - p as f64;
            let (r0, r1) = (
                &self.table[p * 2 * HALF..(p + 1) * 2 * HALF],
                &self.table[(p + 1) * 2 * HALF..(p + 2) * 2 * HALF],
            );
            for ((w, a), b) in self.weights.iter_mut().zip(r0).zip(r1) {
                *w = a + f * (b - a);
            }
            let lo = i + 1 - HALF;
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
        (i, u)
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

/// Where bin angle `target` falls in sample interval i, as a fraction in [0, 1].
#[inline(always)]
fn frac(angle: &[f64], i: usize, target: f64) -> f64 {
    let (a0, a1) = (angle[i], angle[i + 1]);
    ((target - a0) / (a1 - a0).max(1e-300)).clamp(0.0, 1.0)
}

/// One revolution's run of ready bins: bin j at angle `base + bin_angle·j`, the first's
/// sample interval `first` (at least HALF), none beyond `hi` (HALF samples before the
/// buffer's end).
struct Stretch {
    base: f64,
    bin_angle: f64,
    bins: std::ops::Range<usize>,
    first: usize,
    hi: usize,
}

/// The vector build's table ([`table`]'s rows paired): row p then row p + 1 less row
/// p, for p < PHASES, so that a bin's 16 weights are four fused multiply-adds of one
/// contiguous 256-byte read (the same values as interpolating the two rows: the
/// difference is the one the interpolation would compute).
fn paired_table() -> &'static [f64] {
    static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let t = table();
        let n = 2 * HALF;
        let mut out = Vec::with_capacity(PHASES * 2 * n);
        for p in 0..PHASES {
            let (r0, r1) = (&t[p * n..(p + 1) * n], &t[(p + 1) * n..(p + 2) * n]);
            out.extend_from_slice(r0);
            out.extend(r0.iter().zip(r1).map(|(a, b)| b - a));
        }
        out
    })
}

/// A stretch's bins with AVX2/FMA for `S` signals, the same values as the portable
/// build to rounding. Bounds are checked once per stretch, not per bin, and the bins go
/// in blocks whose passes do not wait on each other: with the search, the division and
/// the dot products of one bin in one chain, and per-bin checks and state, a bin took
/// twice as long (10.7 against 5.5 FFT units per frame, the `resample_alone` figure in
/// docs/performance.md). Returns the last bin's interval and fraction; None (nothing
/// written) when the buffers do not hold the stretch, which the caller's choice never
/// makes.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn stretch_avx2<const S: usize>(
    angle: &[f64],
    data: &[Vec<f64>],
    out: &mut [Vec<f64>],
    pairs: &[f64],
    s: &Stretch,
) -> Option<(usize, f64)> {
    use std::arch::x86_64::*;
    // The dot products below are written out for 16 taps.
    const N: usize = 2 * HALF;
    const _: () = assert!(N == 16);
    let end = s.hi + HALF + 1; // one past the last tap any bin reads
    if data.len() != S
        || out.len() != S
        || s.first < HALF
        || s.first > s.hi
        || angle.len() < end
        || pairs.len() < PHASES * 2 * N
        || data.iter().any(|d| d.len() < end)
        || out.iter().any(|c| c.len() < s.bins.end)
    {
        return None;
    }
    let ap = angle.as_ptr();
    let tp = pairs.as_ptr();
    let dp: [*const f64; S] = std::array::from_fn(|k| data[k].as_ptr());
    let op: [*mut f64; S] = std::array::from_fn(|k| out[k].as_mut_ptr());
    let (mut i, mut u) = (s.first, 0.0);
    // j as f64, counted in floating point (exact: integers) instead of converted per bin.
    let mut jf = s.bins.start as f64;
    // In blocks of B bins, three passes each: the intervals (a scalar search), the
    // fractions and table rows (four bins per instruction), the dot products (no bin
    // waiting on another's division or search).
    const B: usize = 64;
    let mut ix = [0usize; B];
    let (mut num, mut den) = ([0.0f64; B], [0.0f64; B]);
    let mut row = [0u32; B];
    let mut fr = [0.0f64; B];
    let mut j = s.bins.start;
    while j < s.bins.end {
        let nb = B.min(s.bins.end - j);
        // SAFETY (every read and write below): first ≤ i ≤ hi, so the angles i and
        // i + 1 < end and the taps i + 1 − HALF ≥ 1 to i + HALF < end are in every
        // buffer (checked above); a row < PHASES, so its paired rows are in `pairs`;
        // j + b is below the stretch's end, within every output; b < nb ≤ B.
        unsafe {
            for b in 0..nb {
                let target = s.base + s.bin_angle * jf;
                jf += 1.0;
                while i < s.hi && *ap.add(i + 1) <= target {
                    i += 1;
                }
                let a0 = *ap.add(i);
                *ix.get_unchecked_mut(b) = i;
                *num.get_unchecked_mut(b) = target - a0;
                *den.get_unchecked_mut(b) = *ap.add(i + 1) - a0;
            }
            // Four at a time over the whole block (the tail's lanes are left-overs of
            // earlier blocks or zeros: computed, never read).
            let (tiny, zero, one) = (
                _mm256_set1_pd(1e-300),
                _mm256_setzero_pd(),
                _mm256_set1_pd(1.0),
            );
            let (phases, last) = (
                _mm256_set1_pd(PHASES as f64),
                _mm_set1_epi32(PHASES as i32 - 1),
            );
            for q in (0..nb).step_by(4) {
                let d = _mm256_max_pd(_mm256_loadu_pd(den.as_ptr().add(q)), tiny);
                let uq = _mm256_div_pd(_mm256_loadu_pd(num.as_ptr().add(q)), d);
                // max(0, u) then min(1, ·) in this operand order: f64::clamp's, NaN kept.
                let uq = _mm256_min_pd(one, _mm256_max_pd(zero, uq));
                let pf = _mm256_mul_pd(uq, phases);
                // The truncation as `as` does it for pf in [0, PHASES]; NaN gives the
                // last row (its bins are NaN either way).
                let pq = _mm_min_epu32(_mm256_cvttpd_epi32(pf), last);
                _mm_storeu_si128(row.as_mut_ptr().add(q).cast(), pq);
                _mm256_storeu_pd(
                    fr.as_mut_ptr().add(q),
                    _mm256_sub_pd(pf, _mm256_cvtepi32_pd(pq)),
                );
                _mm256_storeu_pd(num.as_mut_ptr().add(q), uq);
            }
            for b in 0..nb {
                let vf = _mm256_set1_pd(*fr.get_unchecked(b));
                let r = tp.add(*row.get_unchecked(b) as usize * 2 * N);
                let w0 = _mm256_fmadd_pd(vf, _mm256_loadu_pd(r.add(N)), _mm256_loadu_pd(r));
                let w1 =
                    _mm256_fmadd_pd(vf, _mm256_loadu_pd(r.add(N + 4)), _mm256_loadu_pd(r.add(4)));
                let w2 =
                    _mm256_fmadd_pd(vf, _mm256_loadu_pd(r.add(N + 8)), _mm256_loadu_pd(r.add(8)));
                let w3 = _mm256_fmadd_pd(
                    vf,
                    _mm256_loadu_pd(r.add(N + 12)),
                    _mm256_loadu_pd(r.add(12)),
                );
                let lo = *ix.get_unchecked(b) + 1 - HALF;
                for k in 0..S {
                    let x = dp[k].add(lo);
                    let mut a0 = _mm256_mul_pd(w0, _mm256_loadu_pd(x));
                    let mut a1 = _mm256_mul_pd(w1, _mm256_loadu_pd(x.add(4)));
                    a0 = _mm256_fmadd_pd(w2, _mm256_loadu_pd(x.add(8)), a0);
                    a1 = _mm256_fmadd_pd(w3, _mm256_loadu_pd(x.add(12)), a1);
                    let acc = _mm256_add_pd(a0, a1);
                    let h = _mm_add_pd(_mm256_castpd256_pd128(acc), _mm256_extractf128_pd(acc, 1));
                    *op[k].add(j + b) = _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)));
                }
            }
            u = *num.get_unchecked(nb - 1);
        }
        j += nb;
    }
    Some((i, u))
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

    /// Angles that stall, step back or are NaN (a broken tachometer) give no panic and
    /// no read outside the buffers, in both builds, with signal counts that take the
    /// vector build's kernels (1, 2) and the portable fallback (3).
    #[test]
    fn angles_that_do_not_increase_do_not_panic() {
        let n = 12_000;
        let ang: Vec<f64> = (0..n)
            .map(|i| match i {
                3000..=3400 => 3000.0 * 0.0077,         // stalls
                5000..=5100 => 0.0077 * i as f64 - 2.0, // steps back
                7000..=7010 => f64::NAN,
                _ => 0.0077 * i as f64,
            })
            .collect();
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        for nsig in 1..=3 {
            for vector in [true, false] {
                let mut rs = AngleResampler::with_vector(1024, nsig, vector);
                let mut revs = 0;
                for c in 0..n / 1000 {
                    let r = c * 1000..(c + 1) * 1000;
                    let sig: Vec<&[f64]> = (0..nsig).map(|_| &x[r.clone()]).collect();
                    rs.push(&ang[r], &sig, |_| revs += 1);
                }
                assert!(revs >= 3, "nsig {nsig} vector {vector}: {revs} revolutions");
            }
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

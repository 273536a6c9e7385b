//! Indicator arithmetic on angle-domain revolutions (`bins` points per driven-gear
//! revolution): order filtering by FFT (plans made once), the sliding-window peak power,
//! and the classic gear metrics (crest factor, FM4, NA4*, sideband energy ratio).
//! Definitions: ../shared/reference/condition-indicators.md.

use gearwatch_model::signal::stats;
use rustfft::Fft;
use rustfft::num_complex::Complex;
use std::sync::Arc;

/// Removes chosen orders (integer multiples of the revolution) from a revolution record.
pub struct OrderFilter {
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    keep: Vec<bool>,
    buf: Vec<Complex<f64>>,
    /// Amplitude per order 0..=bins/2 of the last record given to `apply`.
    pub amplitude: Vec<f64>,
    /// The spectrum of the last output (the kept orders of the input's): a matched
    /// filter applied to the output starts from it instead of transforming it again.
    spectrum: Vec<Complex<f64>>,
    /// The second output's spectrum after [`OrderFilter::apply2`].
    spectrum2: Vec<Complex<f64>>,
}

impl OrderFilter {
    /// Removes orders 0..=`shaft_orders` and every multiple of `teeth` (the mesh
    /// harmonics), each with `±sidebands` neighbours.
    pub fn new(bins: usize, teeth: usize, shaft_orders: usize, sidebands: usize) -> Self {
        let (fwd, inv) = crate::shared_work::forward_and_inverse(bins);
        let half = bins / 2;
        let mut keep = vec![true; bins];
        let mut drop = |o: usize| {
            if o <= half {
                keep[o] = false;
                keep[(bins - o) % bins] = false;
            }
        };
        (0..=shaft_orders).for_each(&mut drop);
        let mut h = teeth;
        while h <= half + sidebands {
            for o in h.saturating_sub(sidebands)..=h + sidebands {
                drop(o);
            }
            h += teeth;
        }
        Self {
            fwd,
            inv,
            keep,
            buf: vec![Complex::default(); bins],
            amplitude: vec![0.0; half + 1],
            spectrum: vec![Complex::default(); bins],
            spectrum2: vec![Complex::default(); bins],
        }
    }

    /// The spectrum (unnormalised DFT) of the last output of [`OrderFilter::apply`].
    pub fn spectrum(&self) -> &[Complex<f64>] {
        &self.spectrum
    }

    /// Also removes every order above `max` (the aliased band).
    pub fn with_max_order(mut self, max: usize) -> Self {
        let n = self.keep.len();
        for o in (max + 1)..=n / 2 {
            self.keep[o] = false;
            self.keep[(n - o) % n] = false;
        }
        self
    }

    /// The DFT of the real record `x` into the work buffer.
    #[inline(always)]
    fn transform(&mut self, x: &[f64]) {
        for (b, v) in self.buf.iter_mut().zip(x) {
            *b = Complex::new(*v, 0.0);
        }
        crate::shared_work::run(&*self.fwd, &mut self.buf);
    }

    /// The DFT of the real record `x` into the work buffer, and its order amplitudes.
    #[inline(always)]
    fn forward(&mut self, x: &[f64]) {
        self.transform(x);
        self.amplitudes();
    }

    /// The order amplitudes of the spectrum in the work buffer.
    #[inline(always)]
    fn amplitudes(&mut self) {
        let n = self.buf.len();
        // A power of two (`resample::bins_for`): multiplying by 1/n is exact, as
        // dividing was, and a multiply costs a fraction of a divide.
        let inv_n = 1.0 / n as f64;
        for (k, a) in self.amplitude.iter_mut().enumerate() {
            let s = if k == 0 || 2 * k == n { 1.0 } else { 2.0 };
            // |X_k| without hypot (a libm call; no overflow at these magnitudes).
            *a = s * self.buf[k].norm_sqr().sqrt() * inv_n;
        }
    }

    /// The kept orders of `x` into [`OrderFilter::spectrum`], without the inverse
    /// transform (for a matched filter that starts from the spectrum), and the order
    /// amplitudes of `x`.
    #[inline(always)]
    pub fn spectrum_only(&mut self, x: &[f64]) {
        self.forward(x);
        self.keep_spectrum();
    }

    /// [`OrderFilter::spectrum_only`] without the order amplitudes (left as they were),
    /// for a caller that does not read them.
    #[inline(always)]
    pub fn kept_spectrum(&mut self, x: &[f64]) {
        self.transform(x);
        self.keep_spectrum();
    }

    /// The kept orders of the work buffer into [`OrderFilter::spectrum`].
    #[inline(always)]
    fn keep_spectrum(&mut self) {
        for ((b, k), sp) in self.buf.iter().zip(&self.keep).zip(&mut self.spectrum) {
            *sp = if *k { *b } else { Complex::default() };
        }
    }

    /// Filters `x` into `out` (same length) and records the order amplitudes of `x`.
    #[inline(always)]
    pub fn apply(&mut self, x: &[f64], out: &mut Vec<f64>) {
        let n = self.buf.len();
        // A power of two (`resample::bins_for`): multiplying by 1/n is exact, as
        // dividing was, and a multiply costs a fraction of a divide.
        let inv_n = 1.0 / n as f64;
        self.forward(x);
        for ((b, k), sp) in self.buf.iter_mut().zip(&self.keep).zip(&mut self.spectrum) {
            if !k {
                *b = Complex::default();
            }
            *sp = *b;
        }
        crate::shared_work::run(&*self.inv, &mut self.buf);
        out.clear();
        out.extend(self.buf.iter().map(|c| c.re * inv_n));
    }
}

impl OrderFilter {
    /// Two records through this filter with one forward and one inverse transform (two
    /// real records ride as the real and imaginary parts of one complex one; the mask is
    /// symmetric, so it keeps them apart). Outputs into `out_x`, `out_y`; the spectra of
    /// both outputs are kept ([`OrderFilter::spectrum`] is x's, [`OrderFilter::spectrum2`]
    /// y's). [`OrderFilter::amplitude`] is left as it was.
    #[inline(always)]
    pub fn apply2(&mut self, x: &[f64], y: &[f64], out_x: &mut Vec<f64>, out_y: &mut Vec<f64>) {
        let n = self.buf.len();
        // A power of two (`resample::bins_for`): multiplying by 1/n is exact, as
        // dividing was, and a multiply costs a fraction of a divide.
        let inv_n = 1.0 / n as f64;
        for ((b, a), c) in self.buf.iter_mut().zip(x).zip(y) {
            *b = Complex::new(*a, *c);
        }
        crate::shared_work::run(&*self.fwd, &mut self.buf);
        for (b, k) in self.buf.iter_mut().zip(&self.keep) {
            if !k {
                *b = Complex::default();
            }
        }
        // X_k = (Z_k + conj Z_{n−k}) / 2, Y_k = (Z_k − conj Z_{n−k}) / 2i.
        self.spectrum2.resize(n, Complex::default());
        // Bin 0 is its own mirror; bins 1..n mirror n−1..1 (a reversed walk, no branch).
        let split = |z: Complex<f64>, zc: Complex<f64>| {
            let d = (z - zc) * 0.5;
            ((z + zc) * 0.5, Complex::new(d.im, -d.re))
        };
        (self.spectrum[0], self.spectrum2[0]) = split(self.buf[0], self.buf[0].conj());
        for (((x, y), z), m) in self.spectrum[1..]
            .iter_mut()
            .zip(self.spectrum2[1..].iter_mut())
            .zip(&self.buf[1..])
            .zip(self.buf[1..].iter().rev())
        {
            (*x, *y) = split(*z, m.conj());
        }
        crate::shared_work::run(&*self.inv, &mut self.buf);
        out_x.clear();
        out_x.extend(self.buf.iter().map(|c| c.re * inv_n));
        out_y.clear();
        out_y.extend(self.buf.iter().map(|c| c.im * inv_n));
    }

    /// The spectra of two real records through one forward transform (they ride as the
    /// real and imaginary parts of one complex record): `x`'s kept orders into `a`'s
    /// [`OrderFilter::spectrum`], as [`OrderFilter::kept_spectrum`] leaves them; `y`'s
    /// spectrum into `b`'s work buffer with its order amplitudes, as the forward half of
    /// [`OrderFilter::apply_with`] leaves them, for [`OrderFilter::inverse_with`]. Both
    /// filters are of the same length.
    #[inline(always)]
    pub fn forward_pair(a: &mut OrderFilter, x: &[f64], b: &mut OrderFilter, y: &[f64]) {
        let n = a.buf.len();
        debug_assert_eq!(n, b.buf.len());
        for ((z, u), v) in a.buf.iter_mut().zip(x).zip(y) {
            *z = Complex::new(*u, *v);
        }
        crate::shared_work::run(&*a.fwd, &mut a.buf);
        // X_k = (Z_k + conj Z_{n−k}) / 2, Y_k = (Z_k − conj Z_{n−k}) / 2i; bin 0 is its
        // own mirror, bins 1..n mirror n−1..1 (a reversed walk, no branch).
        let split = |z: Complex<f64>, zc: Complex<f64>| {
            let d = (z - zc) * 0.5;
            ((z + zc) * 0.5, Complex::new(d.im, -d.re))
        };
        let (x0, y0) = split(a.buf[0], a.buf[0].conj());
        a.spectrum[0] = if a.keep[0] { x0 } else { Complex::default() };
        b.buf[0] = y0;
        for ((((sx, k), by), z), m) in a.spectrum[1..]
            .iter_mut()
            .zip(&a.keep[1..])
            .zip(b.buf[1..].iter_mut())
            .zip(&a.buf[1..])
            .zip(a.buf[1..].iter().rev())
        {
            let (xs, ys) = split(*z, m.conj());
            *sx = if *k { xs } else { Complex::default() };
            *by = ys;
        }
        b.amplitudes();
    }

    /// The filtered averages of records from the running sums of their kept spectra's
    /// orders 0..=n/2 (running sums of [`OrderFilter::spectrum`]'s first halves, as the
    /// model judge keeps its averages): `a` over `na` revolutions into `out_a` and [`OrderFilter::spectrum`],
    /// and `b` over `nb` (if given) into `out_b` and [`OrderFilter::spectrum2`], through
    /// one inverse transform. An average's spectrum is the average of the spectra, so
    /// there is no forward transform; the orders above n/2 are the conjugates (real
    /// records).
    #[inline(always)]
    pub fn from_half_sums(
        &mut self,
        a: &[Complex<f64>],
        na: usize,
        b: Option<(&[Complex<f64>], usize)>,
        out_a: &mut Vec<f64>,
        out_b: &mut Vec<f64>,
    ) {
        let n = self.buf.len();
        let h = n / 2;
        let inv_n = 1.0 / n as f64;
        let sa = 1.0 / na.max(1) as f64;
        let a = &a[..(h + 1).min(a.len())];
        self.spectrum2.resize(n, Complex::default());
        if a.len() <= h || b.is_some_and(|(b, _)| b.len() <= h) {
            // Sums shorter than the orders 0..=n/2: the orders they lack are zero (not
            // what the buffers held from the last call).
            self.buf.fill(Complex::default());
            self.spectrum.fill(Complex::default());
            self.spectrum2.fill(Complex::default());
        }
        match b {
            Some((b, nb)) => {
                let sb = 1.0 / nb.max(1) as f64;
                let b = &b[..a.len().min(b.len())];
                for (k, (x, y)) in a.iter().zip(b).enumerate() {
                    let (x, y) = (x * sa, y * sb);
                    self.spectrum[k] = x;
                    self.spectrum2[k] = y;
                    self.buf[k] = x + Complex::new(-y.im, y.re);
                    if k > 0 && k < h {
                        let (xc, yc) = (x.conj(), y.conj());
                        self.spectrum[n - k] = xc;
                        self.spectrum2[n - k] = yc;
                        self.buf[n - k] = xc + Complex::new(-yc.im, yc.re);
                    }
                }
            }
            None => {
                for (k, x) in a.iter().enumerate() {
                    let x = x * sa;
                    self.spectrum[k] = x;
                    self.buf[k] = x;
                    if k > 0 && k < h {
                        self.spectrum[n - k] = x.conj();
                        self.buf[n - k] = x.conj();
                    }
                }
            }
        }
        crate::shared_work::run(&*self.inv, &mut self.buf);
        out_a.clear();
        out_a.extend(self.buf.iter().map(|c| c.re * inv_n));
        if b.is_some() {
            out_b.clear();
            out_b.extend(self.buf.iter().map(|c| c.im * inv_n));
        }
    }

    /// The spectrum of the second output of the last [`OrderFilter::apply2`].
    pub fn spectrum2(&self) -> &[Complex<f64>] {
        &self.spectrum2
    }

    /// One record through this filter and `other` with one forward and one inverse
    /// transform: the input's spectrum is masked twice and the two (real) outputs ride
    /// in the real and imaginary parts of one inverse. This filter's amplitudes are
    /// recorded as by [`OrderFilter::apply`]; `other`'s spectrum is not kept.
    #[inline(always)]
    pub fn apply_with(
        &mut self,
        other: &OrderFilter,
        x: &[f64],
        out: &mut Vec<f64>,
        out_other: &mut Vec<f64>,
    ) {
        self.forward(x);
        self.inverse_with(other, out, out_other);
    }

    /// The second half of [`OrderFilter::apply_with`]: the spectrum in the work buffer
    /// (of [`OrderFilter::forward_pair`], or of `apply_with`'s own forward transform)
    /// through this filter and `other`.
    #[inline(always)]
    pub fn inverse_with(
        &mut self,
        other: &OrderFilter,
        out: &mut Vec<f64>,
        out_other: &mut Vec<f64>,
    ) {
        let n = self.buf.len();
        // A power of two (`resample::bins_for`): multiplying by 1/n is exact, as
        // dividing was, and a multiply costs a fraction of a divide.
        let inv_n = 1.0 / n as f64;
        for (((b, k), ko), sp) in self
            .buf
            .iter_mut()
            .zip(&self.keep)
            .zip(&other.keep)
            .zip(&mut self.spectrum)
        {
            let x = *b;
            let mine = if *k { x } else { Complex::default() };
            let theirs = if *ko { x } else { Complex::default() };
            *sp = mine;
            *b = mine + Complex::new(-theirs.im, theirs.re);
        }
        crate::shared_work::run(&*self.inv, &mut self.buf);
        out.clear();
        out.extend(self.buf.iter().map(|c| c.re * inv_n));
        out_other.clear();
        out_other.extend(self.buf.iter().map(|c| c.im * inv_n));
    }
}

/// The matched filter for an event of known shape at an unknown position (which tooth is
/// cracked is not known): the largest circular cross-correlation of a record with the
/// signature over all lags, divided by the signature's norm. For white noise of variance
/// σ² per bin it is a maximum of N(0, σ²) values; a signature of energy E adds √E.
///
/// [`MatchedFilter::whitened`] weights the correlation by the inverse of the null's
/// power per order (the optimal detector for a known shape in coloured noise): the
/// residual's null is not white, the plant's speed-fluctuation response piles up in some
/// orders, and the orders where the crack is clearest against the null then count most.
#[derive(Clone)]
pub struct MatchedFilter {
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    /// The signature's spectrum, unweighted and unscaled.
    spec: Vec<Complex<f64>>,
    sig: Vec<Complex<f64>>,
    buf: Vec<Complex<f64>>,
}

impl MatchedFilter {
    /// Plans the transforms for records of the signature's length.
    pub fn new(signature: &[f64]) -> Self {
        let n = signature.len().max(1);
        let (fwd, inv) = crate::shared_work::forward_and_inverse(n);
        let mut spec: Vec<Complex<f64>> = signature.iter().map(|v| Complex::new(*v, 0.0)).collect();
        spec.resize(n, Complex::default());
        crate::shared_work::run(&*fwd, &mut spec);
        let mut m = Self {
            fwd,
            inv,
            sig: spec.clone(),
            spec,
            buf: vec![Complex::default(); n],
        };
        m.weigh(&[]);
        m
    }

    /// The same signature with the correlation weighted by `weights` per FFT bin (the
    /// inverse null power; empty = unweighted). The output is normalised so that the
    /// signature itself scores √(Σ_k |S_k|²·w_k / n), which for unit weights is its norm.
    pub fn whitened(&self, weights: &[f64]) -> Self {
        let mut m = self.clone();
        m.weigh(weights);
        m
    }

    fn weigh(&mut self, weights: &[f64]) {
        let n = self.spec.len();
        let w = |k: usize| {
            if weights.is_empty() {
                1.0
            } else {
                weights.get(k).copied().unwrap_or(0.0)
            }
        };
        let energy = (0..n).map(|k| self.spec[k].norm_sqr() * w(k)).sum::<f64>() / n as f64;
        let scale = if energy > 0.0 {
            1.0 / (energy.sqrt() * n as f64)
        } else {
            0.0
        };
        for k in 0..n {
            self.sig[k] = self.spec[k].conj() * (w(k) * scale);
        }
    }

    /// Adds |X_k|² of `x` to `acc` (the null power spectrum for [`MatchedFilter::whitened`]).
    pub fn accumulate_power(&mut self, x: &[f64], acc: &mut [f64]) {
        for (b, v) in self.buf.iter_mut().zip(x) {
            *b = Complex::new(*v, 0.0);
        }
        crate::shared_work::run(&*self.fwd, &mut self.buf);
        for (a, b) in acc.iter_mut().zip(&self.buf) {
            *a += b.norm_sqr();
        }
    }

    /// max over lags m of `Σ_j x[j]·s[j − m]` / ‖s‖.
    pub fn peak(&mut self, x: &[f64]) -> f64 {
        for (b, v) in self.buf.iter_mut().zip(x) {
            *b = Complex::new(*v, 0.0);
        }
        crate::shared_work::run(&*self.fwd, &mut self.buf);
        for (b, s) in self.buf.iter_mut().zip(&self.sig) {
            *b *= s;
        }
        crate::shared_work::run(&*self.inv, &mut self.buf);
        lane_max(&self.buf, |c| (c.re, 0.0)).0
    }

    /// [`MatchedFilter::peak`] of a record given by its spectrum (its unnormalised DFT,
    /// e.g. [`OrderFilter::spectrum`]): one inverse transform, no forward one.
    #[inline(always)]
    pub fn peak_of_spectrum(&mut self, spectrum: &[Complex<f64>]) -> f64 {
        for ((b, x), s) in self.buf.iter_mut().zip(spectrum).zip(&self.sig) {
            *b = x * s;
        }
        crate::shared_work::run(&*self.inv, &mut self.buf);
        lane_max(&self.buf, |c| (c.re, 0.0)).0
    }

    /// The lag at which [`MatchedFilter::peak_of_spectrum`] finds its maximum (one
    /// inverse transform).
    pub fn peak_lag_of_spectrum(&mut self, spectrum: &[Complex<f64>]) -> usize {
        self.peak_of_spectrum(spectrum);
        self.buf
            .iter()
            .enumerate()
            .fold(
                (0, f64::MIN),
                |(i, m), (j, c)| if c.re > m { (j, c.re) } else { (i, m) },
            )
            .0
    }

    /// The correlation at every lag of a record given by its spectrum, into `out`
    /// (what [`MatchedFilter::peak_of_spectrum`] takes the maximum of).
    #[inline(always)]
    pub fn correlate_spectrum(&mut self, spectrum: &[Complex<f64>], out: &mut Vec<f64>) {
        for ((b, x), s) in self.buf.iter_mut().zip(spectrum).zip(&self.sig) {
            *b = x * s;
        }
        crate::shared_work::run(&*self.inv, &mut self.buf);
        out.clear();
        out.extend(self.buf.iter().map(|c| c.re));
    }

    /// [`MatchedFilter::peak_of_spectrum`] of two records at once (`b` None: of `a`
    /// alone, NaN for the second), with one inverse transform: the correlation of each
    /// real record with the (real) signature is real, so `a`'s rides in the real part
    /// and `b`'s in the imaginary part. Returns (a's peak, b's peak).
    #[inline(always)]
    pub fn peaks_of_spectra(
        &mut self,
        a: &[Complex<f64>],
        b: Option<&[Complex<f64>]>,
    ) -> (f64, f64) {
        let Some(b) = b else {
            return (self.peak_of_spectrum(a), f64::NAN);
        };
        for (((o, x), y), s) in self.buf.iter_mut().zip(a).zip(b).zip(&self.sig) {
            *o = (x + Complex::new(-y.im, y.re)) * s;
        }
        crate::shared_work::run(&*self.inv, &mut self.buf);
        lane_max(&self.buf, |c| (c.re, c.im))
    }

    /// The cross-correlation of the last [`MatchedFilter::peak`] record at lag `m` (the
    /// baseline's per-lag spread comes from it).
    pub fn at_lag(&self, m: usize) -> f64 {
        self.buf.get(m).map_or(f64::NAN, |c| c.re)
    }
}

/// The largest first and second values `f` gives over `xs` (NaN ignored, as
/// `f64::max` ignores it; `f64::MIN` for none), kept in eight lanes: one fold is a chain
/// of dependent maxima a few cycles each, eight lanes fill the vector units. A maximum
/// does not round, so the lanes give the same value as the single fold.
#[inline(always)]
fn lane_max<T>(xs: &[T], f: impl Fn(&T) -> (f64, f64)) -> (f64, f64) {
    const L: usize = 8;
    let (mut a, mut b) = ([f64::MIN; L], [f64::MIN; L]);
    let mut chunks = xs.chunks_exact(L);
    for c in &mut chunks {
        for q in 0..L {
            let (u, v) = f(&c[q]);
            a[q] = if u > a[q] { u } else { a[q] };
            b[q] = if v > b[q] { v } else { b[q] };
        }
    }
    for x in chunks.remainder() {
        let (u, v) = f(x);
        a[0] = if u > a[0] { u } else { a[0] };
        b[0] = if v > b[0] { v } else { b[0] };
    }
    let top = |l: [f64; L]| l.iter().fold(f64::MIN, |m, v| m.max(*v));
    (top(a), top(b))
}

/// Mean square of `x`.
#[inline(always)]
pub fn power(x: &[f64]) -> f64 {
    stats::sum_by(x, |v| v * v) / x.len().max(1) as f64
}

/// Largest mean square over circular windows of `w` points: the energy of a localized
/// event (one tooth) stands out of it where the whole-record power dilutes it.
#[inline(always)]
pub fn peak_window_power(x: &[f64], w: usize) -> f64 {
    let n = x.len();
    if n == 0 {
        return 0.0;
    }
    let w = w.clamp(1, n);
    // The window [i + 1, i + w] slides once round; its end wraps at n − w (no modulo).
    // Four stretches of the circle slide side by side, each from its own first window:
    // four independent chains of additions instead of one (the loop is bound by the
    // chain's latency), and fewer steps of rounding in each running sum.
    const CHAINS: usize = 4;
    let seg = n / CHAINS;
    let at = |j: usize| if j < n { j } else { j - n };
    let first = |a: usize| (a..a + w).map(|j| x[at(j)] * x[at(j)]).sum::<f64>();
    let step = |s: &mut f64, best: &mut f64, i: usize| {
        let j = at(i + w);
        *s += x[j] * x[j] - x[i] * x[i];
        *best = best.max(*s);
    };
    if seg < w.max(8) {
        let mut s = first(0);
        let mut best = s;
        for i in 0..n {
            step(&mut s, &mut best, i);
        }
        return best / w as f64;
    }
    let mut s: [f64; CHAINS] = std::array::from_fn(|k| first(k * seg));
    let mut best = s;
    for t in 0..seg {
        for k in 0..CHAINS {
            step(&mut s[k], &mut best[k], k * seg + t);
        }
    }
    // The last stretch takes what n / CHAINS leaves over.
    for i in CHAINS * seg..n {
        step(&mut s[CHAINS - 1], &mut best[CHAINS - 1], i);
    }
    best.iter().fold(f64::MIN, |a, b| a.max(*b)) / w as f64
}

/// Crest factor: peak |x| over RMS.
#[inline(always)]
pub fn crest_factor(x: &[f64]) -> f64 {
    crest_factor_about(x, stats::mean(x))
}

/// [`crest_factor`] about a mean `m` already computed (the same bits).
#[inline(always)]
pub fn crest_factor_about(x: &[f64], m: f64) -> f64 {
    let r = (stats::sum_by(x, |v| (v - m) * (v - m)) / x.len().max(1) as f64).sqrt();
    let p = lane_max(x, |v| (v.abs(), 0.0)).0.max(0.0);
    if r > 0.0 { p / r } else { 0.0 }
}

/// NA4* of a residual record: its fourth moment over the square of the healthy
/// baseline's variance (the baseline held fixed, as NA4* prescribes).
#[inline(always)]
pub fn na4_star(x: &[f64], baseline_variance: f64) -> f64 {
    let m = stats::mean(x);
    let m4 = stats::sum_by(x, |v| (v - m).powi(4)) / x.len().max(1) as f64;
    if baseline_variance > 0.0 {
        m4 / (baseline_variance * baseline_variance)
    } else {
        0.0
    }
}

/// Sideband energy ratio around the first mesh harmonic (order `teeth`): the six
/// sidebands each side spaced by the revolution, over the mesh amplitude.
pub fn sideband_energy_ratio(amplitude: &[f64], teeth: usize) -> f64 {
    let a = amplitude.get(teeth).copied().unwrap_or(0.0);
    let sb: f64 = (1..=6)
        .map(|i| {
            amplitude.get(teeth - i).copied().unwrap_or(0.0)
                + amplitude.get(teeth + i).copied().unwrap_or(0.0)
        })
        .sum();
    if a > 0.0 { sb / a } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// A pseudo-random record (fixed LCG seed) of n values in [−1, 1).
    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut x = seed;
        (0..n)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect()
    }

    /// The matched filter from the order filter's spectrum equals the matched filter of
    /// the order filter's output (what it replaces: a second forward transform).
    #[test]
    fn matched_filter_from_the_spectrum_equals_from_the_record() {
        let n = 1024;
        let mut f = OrderFilter::new(n, 75, 1, 0).with_max_order(400);
        let x = noise(n, 7);
        let mut out = Vec::new();
        f.apply(&x, &mut out);
        let sig = noise(n, 11);
        let mut m = MatchedFilter::new(&sig);
        let from_record = m.peak(&out);
        let from_spectrum = m.peak_of_spectrum(f.spectrum());
        assert!(
            (from_record - from_spectrum).abs() < 1e-12 * from_record.abs().max(1.0),
            "{from_record} vs {from_spectrum}"
        );
    }

    /// Paired transforms give what single ones give: two records through one filter,
    /// and one record through two filters (outputs and the spectra kept).
    #[test]
    fn paired_order_filters_equal_single_ones() {
        let n = 1024;
        let (x, y) = (noise(n, 21), noise(n, 22));
        let mut f = OrderFilter::new(n, 75, 1, 0).with_max_order(400);
        let mut g = OrderFilter::new(n, 75, 2, 1);
        let (mut ox, mut oy, mut sx, mut sy) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        f.apply(&x, &mut sx);
        let spec_x = f.spectrum().to_vec();
        f.apply(&y, &mut sy);
        let spec_y = f.spectrum().to_vec();
        f.apply2(&x, &y, &mut ox, &mut oy);
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(u, v)| (u - v).abs() < 1e-12);
        assert!(close(&ox, &sx) && close(&oy, &sy));
        let cclose = |a: &[Complex<f64>], b: &[Complex<f64>]| {
            a.iter().zip(b).all(|(u, v)| (u - v).norm() < 1e-9)
        };
        assert!(cclose(f.spectrum(), &spec_x) && cclose(f.spectrum2(), &spec_y));
        let (mut a1, mut b1, mut a2, mut b2) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        g.apply(&x, &mut b1);
        f.apply(&x, &mut a1);
        let amp = f.amplitude.clone();
        f.apply_with(&g, &x, &mut a2, &mut b2);
        assert!(close(&a1, &a2) && close(&b1, &b2));
        assert!(close(&amp, &f.amplitude));
        assert!(cclose(f.spectrum(), &spec_x));
        // Two records' spectra through one forward transform: `x`'s kept orders in one
        // filter, `y` through the other pair of filters, as each alone gives them.
        let mut h = OrderFilter::new(n, 75, 1, 0).with_max_order(400);
        h.kept_spectrum(&x);
        let kept_x = h.spectrum().to_vec();
        f.apply_with(&g, &y, &mut a1, &mut b1);
        let amp_y = f.amplitude.clone();
        let mut h2 = OrderFilter::new(n, 75, 1, 0).with_max_order(400);
        OrderFilter::forward_pair(&mut h2, &x, &mut f, &y);
        f.inverse_with(&g, &mut a2, &mut b2);
        assert!(cclose(h2.spectrum(), &kept_x));
        assert!(close(&a1, &a2) && close(&b1, &b2));
        assert!(close(&amp_y, &f.amplitude));
    }

    /// One matched filter on two records through one inverse transform gives what it
    /// gives each alone (plain and whitened), and on one record what `peak` gives.
    #[test]
    fn a_matched_filter_on_two_records_equals_each_alone() {
        let n = 1024;
        let mut f = OrderFilter::new(n, 75, 1, 0).with_max_order(400);
        let (mut o1, mut o2) = (Vec::new(), Vec::new());
        f.apply2(&noise(n, 5), &noise(n, 6), &mut o1, &mut o2);
        let plain = MatchedFilter::new(&noise(n, 9));
        let weights: Vec<f64> = (0..n)
            .map(|k| 1.0 / (1.0 + (k.min(n - k) as f64 / 50.0).powi(2)))
            .collect();
        for mut m in [plain.clone(), plain.whitened(&weights)] {
            let (a, b) = m.peaks_of_spectra(f.spectrum(), Some(f.spectrum2()));
            let (a1, b1) = (
                m.peak_of_spectrum(f.spectrum()),
                m.peak_of_spectrum(f.spectrum2()),
            );
            assert!((a - a1).abs() < 1e-12 * a1.abs().max(1.0), "{a} vs {a1}");
            assert!((b - b1).abs() < 1e-12 * b1.abs().max(1.0), "{b} vs {b1}");
            let (c, d) = m.peaks_of_spectra(f.spectrum(), None);
            assert_eq!(c, a1);
            assert!(d.is_nan());
        }
        let mut m = plain.clone();
        let p = m.peak(&o1);
        let a = m.peak_of_spectrum(f.spectrum());
        assert!((p - a).abs() < 1e-12 * a.abs().max(1.0), "{p} vs {a}");
    }

    /// The sliding window against a direct sum over every circular window.
    #[test]
    fn peak_window_power_matches_a_direct_sum() {
        // 200 and 203 points (the four stretches, one with a remainder), windows from one
        // point to the whole record (the single chain).
        for (x, w) in [1, 7, 50, 51, 200]
            .into_iter()
            .flat_map(|w| [(noise(200, 3), w), (noise(203, 4), w)])
        {
            let direct = (0..x.len())
                .map(|i| (0..w).map(|k| x[(i + k) % x.len()].powi(2)).sum::<f64>())
                .fold(f64::MIN, f64::max)
                / w as f64;
            let got = peak_window_power(&x, w);
            assert!((got - direct).abs() < 1e-12, "w {w}: {got} vs {direct}");
        }
    }

    /// A naive DFT's amplitudes and the filter's removal of mesh orders.
    #[test]
    fn order_filter_against_naive_dft() {
        let n = 256;
        let x: Vec<f64> = (0..n)
            .map(|j| {
                let t = TAU * j as f64 / n as f64;
                1.5 + 2.0 * (25.0 * t).cos() + 0.5 * (7.0 * t + 0.3).sin() + 0.25 * (50.0 * t).sin()
            })
            .collect();
        let mut f = OrderFilter::new(n, 25, 1, 0);
        let mut out = Vec::new();
        f.apply(&x, &mut out);
        for k in [0usize, 7, 25, 50, 3] {
            let (mut re, mut im) = (0.0, 0.0);
            for (j, v) in x.iter().enumerate() {
                let p = TAU * (k * j) as f64 / n as f64;
                re += v * p.cos();
                im -= v * p.sin();
            }
            let s = if k == 0 { 1.0 } else { 2.0 };
            let naive = s * (re * re + im * im).sqrt() / n as f64;
            assert!((naive - f.amplitude[k]).abs() < 1e-9, "order {k}");
        }
        // Orders 0, 1, 25, 50 removed: the order-7 sine is what remains.
        for (j, v) in out.iter().enumerate() {
            let t = TAU * j as f64 / n as f64;
            assert!((v - 0.5 * (7.0 * t + 0.3).sin()).abs() < 1e-9);
        }
    }

    /// A six-point burst at the start of an n-point record (the tests' crack signature).
    fn short_signature(n: usize) -> Vec<f64> {
        (0..n)
            .map(|j| if j < 6 { (j as f64 * 0.9).sin() } else { 0.0 })
            .collect()
    }

    /// The matched filter finds a shifted copy of its signature with its full norm, and
    /// agrees with a naive correlation.
    #[test]
    fn matched_filter_against_naive_correlation() {
        let n = 128;
        let sig = short_signature(n);
        let norm = sig.iter().map(|v| v * v).sum::<f64>().sqrt();
        let x: Vec<f64> = (0..n)
            .map(|j| 2.0 * sig[(j + n - 40) % n] + 0.01 * (j as f64).cos())
            .collect();
        let mut mf = MatchedFilter::new(&sig);
        let naive = (0..n)
            .map(|m| (0..n).map(|j| x[j] * sig[(j + n - m) % n]).sum::<f64>() / norm)
            .fold(f64::MIN, f64::max);
        let got = mf.peak(&x);
        assert!((got - naive).abs() < 1e-9, "{got} vs {naive}");
        assert!((got - 2.0 * norm).abs() < 0.05 * norm);
    }

    /// Whitening: unit weights change nothing; with weights w_k the signature scores
    /// √(Σ|S_k|²·w_k / n) at its lag (the normalisation the baseline's z rests on), and
    /// a tone the weights suppress no longer moves the statistic while the plain filter
    /// follows it.
    #[test]
    fn whitened_matched_filter() {
        let n = 128;
        let sig = short_signature(n);
        let mut plain = MatchedFilter::new(&sig);
        let mut unit = plain.whitened(&vec![1.0; n]);
        let x: Vec<f64> = (0..n).map(|j| sig[(j + n - 40) % n]).collect();
        assert!((plain.peak(&x) - unit.peak(&x)).abs() < 1e-12);
        // Weight 0 on bin ±5 (a strong null tone), 1 elsewhere.
        let mut w = vec![1.0; n];
        (w[5], w[n - 5]) = (0.0, 0.0);
        let mut white = plain.whitened(&w);
        let spec: Vec<f64> = (0..n)
            .map(|k| {
                let (re, im) = (0..n).fold((0.0, 0.0), |(a, b), j| {
                    let ph = -std::f64::consts::TAU * (k * j) as f64 / n as f64;
                    (a + sig[j] * ph.cos(), b + sig[j] * ph.sin())
                });
                re * re + im * im
            })
            .collect();
        let expect = ((0..n).map(|k| spec[k] * w[k]).sum::<f64>() / n as f64).sqrt();
        assert!((white.peak(&sig) - expect).abs() < 1e-9);
        let tone: Vec<f64> = (0..n)
            .map(|j| 3.0 * (std::f64::consts::TAU * 5.0 * j as f64 / n as f64).cos())
            .collect();
        let with: Vec<f64> = x.iter().zip(&tone).map(|(a, b)| a + b).collect();
        let (w0, w1) = (white.peak(&x), white.peak(&with));
        assert!((w0 - w1).abs() < 1e-9, "{w0} vs {w1}");
        assert!((plain.peak(&with) - plain.peak(&x)).abs() > 0.1);
    }

    #[test]
    fn peak_window_finds_a_burst() {
        let mut x = vec![0.1; 100];
        x[98] = 3.0;
        x[1] = 3.0; // wraps around the record's end
        let p = peak_window_power(&x, 5);
        assert!((p - (2.0 * 9.0 + 3.0 * 0.01) / 5.0).abs() < 1e-12);
        assert!((crest_factor(&[1.0, -1.0, 1.0, -1.0]) - 1.0).abs() < 1e-12);
    }
}

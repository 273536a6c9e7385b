//! Angle-domain resampling: turns a sampled signal with a known shaft angle per sample
//! into whole revolutions of the driven gear, `bins` points per revolution, by
//! band-limited (Kaiser-windowed sinc) interpolation at the fractional sample index where
//! the angle reaches each bin's angle. This is what makes synchronous averaging exact
//! under speed fluctuation: a bin is a shaft angle, not a sample count.
//!
//! Revolution m covers driven-gear angles [2πm, 2π(m+1)); bin j is at 2π(m + j/bins).

use crate::signal::decimate::bessel_i0;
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
    /// Per-signal accumulator of one bin (reused: nothing is allocated per bin).
    acc: Vec<f64>,
    inv_i0_beta: f64,
}

/// Kaiser-windowed sinc; `inv_i0_beta` = 1 / I0(β), computed once per resampler.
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

impl AngleResampler {
    /// `bins` points per revolution, `nsig` signals.
    pub fn new(bins: usize, nsig: usize) -> Self {
        Self {
            bins,
            angle: Vec::new(),
            data: vec![Vec::new(); nsig],
            next: None,
            current: vec![vec![0.0; bins]; nsig],
            cursor: 0,
            dropped: 0,
            rev_start: 0.0,
            acc: vec![0.0; nsig],
            inv_i0_beta: 1.0 / bessel_i0(BETA),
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

    /// Appends samples (angle in rad, increasing; one slice per signal) and calls `done`
    /// for every revolution completed.
    pub fn push(&mut self, angle: &[f64], signals: &[&[f64]], mut done: impl FnMut(Revolution)) {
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
        let n = self.angle.len();
        while let Some((m, j)) = self.next {
            let target = TAU * (m as f64 + j as f64 / self.bins as f64);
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
            let u = (target - a0) / (a1 - a0).max(1e-300);
            let mut wsum = 0.0;
            self.acc.iter_mut().for_each(|a| *a = 0.0);
            for k in (i + 1 - HALF)..=(i + HALF) {
                let w = kernel(u - (k as f64 - i as f64), self.inv_i0_beta);
                wsum += w;
                for (a, d) in self.acc.iter_mut().zip(&self.data) {
                    *a += w * d[k];
                }
            }
            for (c, a) in self.current.iter_mut().zip(&self.acc) {
                c[j] = a / wsum;
            }
            let at = (self.dropped + i) as f64 + u;
            if j == 0 {
                self.rev_start = at;
            }
            if j + 1 == self.bins {
                let b = self.bins as f64;
                done(Revolution {
                    index: m,
                    signals: self.current.clone(),
                    samples: (at - self.rev_start) * b / (b - 1.0),
                });
                self.next = Some((m + 1, 0));
            } else {
                self.next = Some((m, j + 1));
            }
        }
        // Drop samples no longer needed (keep HALF of history before the cursor).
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

#[cfg(test)]
mod tests {
    use super::*;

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

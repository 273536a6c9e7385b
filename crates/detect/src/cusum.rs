//! The running CUSUM bank of [`super::sequential`]: one Page CUSUM per lag and design
//! shift over the per-revolution matched output in null σ, its evidence ratio (largest
//! S/h, ALERT at 1), the clear level, probe banks at lower thresholds that count their
//! own crossings (the checked extrapolation of the false-alarm rate: offline runs only),
//! and a split-half estimate of the mean shift since a mark (the signal-to-noise ratio
//! behind Lorden's bound, for evaluations). Allocates nothing per revolution.

use super::sequential::{CLEAR_FRACTION, Design, SHIFTS};

/// The largest CUSUM relative to its threshold.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Evidence {
    /// max over shifts and lags of S/h: ALERT at ≥ 1.
    pub ratio: f64,
    /// Index into [`SHIFTS`] of that maximum.
    pub shift: usize,
    /// Its lag (bin of the revolution).
    pub lag: usize,
}

/// A bank of per-lag CUSUMs for the shifts of [`SHIFTS`].
#[derive(Debug, Clone)]
pub struct Bank {
    lags: usize,
    design: Design,
    /// `[shift][lag]`.
    s: Vec<f64>,
}

impl Bank {
    pub fn new(lags: usize, design: Design) -> Self {
        Self {
            lags,
            design,
            s: vec![0.0; lags * SHIFTS.len()],
        }
    }

    pub fn design(&self) -> &Design {
        &self.design
    }

    /// Takes one revolution's z per lag; returns the evidence after it. Each CUSUM is
    /// held at or below `cap` times its threshold.
    #[inline(always)]
    pub fn update(&mut self, z: &[f64], cap: f64) -> Evidence {
        let mut best = Evidence::default();
        for (k, (&d, &h)) in SHIFTS.iter().zip(&self.design.thresholds).enumerate() {
            if !h.is_finite() {
                // A shift left out of the design (`Design::for_rate`).
                continue;
            }
            let (a, c, top) = (d, 0.5 * d * d, cap * h);
            let row = &mut self.s[k * self.lags..(k + 1) * self.lags];
            // The update and the largest sum in eight lanes (vectorised; a maximum does
            // not round), then the first lag holding it, looked up only when it is the
            // best so far: the same lag as a single scan keeping the first maximum.
            const L: usize = 8;
            let mut lanes = [0.0_f64; L];
            let mut rows = row.chunks_exact_mut(L);
            let mut zs = z.chunks_exact(L);
            for (sc, xc) in (&mut rows).zip(&mut zs) {
                for q in 0..L {
                    let v = (sc[q] + a * xc[q] - c).clamp(0.0, top);
                    sc[q] = v;
                    lanes[q] = if v > lanes[q] { v } else { lanes[q] };
                }
            }
            for (s, &x) in rows.into_remainder().iter_mut().zip(zs.remainder()) {
                let v = (*s + a * x - c).clamp(0.0, top);
                *s = v;
                lanes[0] = if v > lanes[0] { v } else { lanes[0] };
            }
            let m = lanes
                .iter()
                .fold(0.0_f64, |m, v| if *v > m { *v } else { m });
            let r = m / h;
            if r > best.ratio {
                let at = if m > 0.0 {
                    row.iter().position(|v| *v == m).unwrap_or(0)
                } else {
                    0
                };
                best = Evidence {
                    ratio: r,
                    shift: k,
                    lag: at,
                };
            }
        }
        best
    }

    pub fn reset(&mut self) {
        self.s.iter_mut().for_each(|v| *v = 0.0);
    }
}

/// A probe: a bank at a lower threshold that restarts after each crossing and counts
/// them, so its alarms can be compared with the null model's prediction.
#[derive(Debug, Clone)]
pub struct Probe {
    /// The run length to a false alarm the probe's thresholds were solved for.
    pub arl: f64,
    bank: Bank,
    pub alarms: u64,
    pub revolutions: u64,
}

/// The model judge's sequential state: the deciding bank, its probes, and the
/// split-half mean-shift tracker.
#[derive(Debug, Clone)]
pub struct Sequential {
    bank: Bank,
    probes: Vec<Probe>,
    last: Evidence,
    /// Sums of z per lag since the mark, of even and of odd revolutions.
    sums: [Vec<f64>; 2],
    counts: [usize; 2],
    tracking: bool,
}

impl Sequential {
    pub fn new(lags: usize, design: Design) -> Self {
        Self {
            bank: Bank::new(lags, design),
            probes: Vec::new(),
            last: Evidence::default(),
            sums: [vec![0.0; lags], vec![0.0; lags]],
            counts: [0, 0],
            tracking: false,
        }
    }

    /// The deciding thresholds.
    pub fn design(&self) -> &Design {
        self.bank.design()
    }

    /// Adds probes with the given designs (each with its expected run length).
    pub fn set_probes(&mut self, designs: &[(f64, Design)]) {
        self.probes = designs
            .iter()
            .map(|&(arl, d)| Probe {
                arl,
                bank: Bank::new(self.bank.lags, d),
                alarms: 0,
                revolutions: 0,
            })
            .collect();
    }

    pub fn probes(&self) -> &[Probe] {
        &self.probes
    }

    /// One judged revolution's z per lag.
    #[inline(always)]
    pub fn update(&mut self, z: &[f64]) -> Evidence {
        self.last = self.bank.update(z, super::sequential::CAP);
        for p in &mut self.probes {
            p.revolutions += 1;
            if p.bank.update(z, 1.0).ratio >= 1.0 {
                p.alarms += 1;
                p.bank.reset();
            }
        }
        if self.tracking {
            let i = self.counts[0] + self.counts[1];
            let half = i % 2;
            for (s, &x) in self.sums[half].iter_mut().zip(z) {
                *s += x;
            }
            self.counts[half] += 1;
        }
        self.last
    }

    /// The last evidence.
    pub fn evidence(&self) -> Evidence {
        self.last
    }

    /// Every CUSUM below [`CLEAR_FRACTION`] of its threshold.
    pub fn below_clear(&self) -> bool {
        self.last.ratio < CLEAR_FRACTION
    }

    /// Forgets the accumulated evidence (after a gap or restart). Probes restart too,
    /// without counting.
    pub fn reset(&mut self) {
        self.bank.reset();
        self.probes.iter_mut().for_each(|p| p.bank.reset());
        self.last = Evidence::default();
    }

    /// Starts the mean-shift tracker from the next revolution.
    pub fn mark(&mut self) {
        self.sums
            .iter_mut()
            .for_each(|s| s.iter_mut().for_each(|v| *v = 0.0));
        self.counts = [0, 0];
        self.tracking = true;
    }

    /// The mean z shift at the crack's lag since the mark, in null σ: the lag is chosen
    /// on one half of the revolutions and the mean read on the other (and the other way
    /// round), so the choice of the best of many lags does not bias it upwards. None
    /// before four revolutions.
    pub fn mean_shift(&self) -> Option<f64> {
        let [a, b] = self.counts;
        if a < 2 || b < 2 {
            return None;
        }
        let pick = |s: &[f64]| {
            s.iter()
                .enumerate()
                .max_by(|x, y| x.1.total_cmp(y.1))
                .map_or(0, |m| m.0)
        };
        let (la, lb) = (pick(&self.sums[0]), pick(&self.sums[1]));
        let from_b = self.sums[1][la] / b as f64;
        let from_a = self.sums[0][lb] / a as f64;
        Some(0.5 * (from_a + from_b))
    }
}

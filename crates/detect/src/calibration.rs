//! The calibration of a template predicted at an operating point never learnt
//! (`crate::predicted`): a few cycles of revolutions there correct its constant terms
//! and give its null (σ from the noise alone, the template's error from the counts),
//! with what the source baseline lends; and those revolutions kept for the check of
//! the baseline learnt later.

use super::sequential::NullModel;
use super::template::Template;

/// What the source baseline lends a predicted point's calibration, which a few cycles
/// cannot measure well: its null model (revolution-to-revolution correlation,
/// effective lags, the relative error of its per-lag σ), its whitening weights and the
/// shape of its per-lag σ over the lags (scaled to the σ measured at the new point).
#[derive(Debug, Clone)]
pub struct Hint {
    pub null: NullModel,
    pub weights: Vec<f64>,
    pub lag_sigma: Vec<f64>,
    /// The factors the first calibration raised each lag's σ by ([`raise`]); empty
    /// until it is done. A refinement raises no lag further: its longer run may hold a
    /// crack that started after the first cycles, which would raise the σ at the
    /// crack's own lags and hide it (at 1250 rpm a 1.28 mm crack from revolution 60
    /// then went unseen).
    pub raised: Vec<f64>,
}

impl Hint {
    /// The source baseline's null, whitening and per-lag σ, nothing raised yet.
    pub fn new(null: NullModel, weights: Vec<f64>, lag_sigma: Vec<f64>) -> Self {
        Self {
            null,
            weights,
            lag_sigma,
            raised: Vec::new(),
        }
    }

    /// The factors a calibrated baseline (its null model and per-lag σ) raised its
    /// lags' σ by over this hint's shape (scaled to its pooled σ), kept as the limit of
    /// later calibrations.
    pub fn keep_raised(&mut self, null: Option<NullModel>, lag_sigma: &[f64]) {
        let Some(null) = null else { return };
        if self.null.sigma <= 0.0 || lag_sigma.len() != self.lag_sigma.len() {
            return;
        }
        let k = null.sigma / self.null.sigma;
        self.raised = lag_sigma
            .iter()
            .zip(&self.lag_sigma)
            .map(|(l, s)| {
                if *s > 0.0 {
                    (l / (s * k)).max(1.0)
                } else {
                    1.0
                }
            })
            .collect();
    }
}

/// A slot's count of revolutions and their mean.
pub(super) type SlotMean = (usize, Vec<f64>);

/// The calibration's revolutions less their slot's mean (scaled by √(c/(c−1)) for the
/// c revolutions of that slot, so that they keep the noise's variance), in order, of the
/// slots seen at least twice; and per slot the count and the mean of its centred
/// revolutions (the prediction's error plus noise / √c).
pub(super) fn noise_only(
    stored: &[(usize, f64, Vec<f64>)],
    centred: &[Vec<f64>],
    hunting: usize,
) -> (Vec<Vec<f64>>, Vec<SlotMean>) {
    let bins = centred.first().map_or(0, Vec::len);
    let mut means: Vec<SlotMean> = vec![(0, vec![0.0; bins]); hunting];
    for ((slot, _, _), c) in stored.iter().zip(centred) {
        let m = &mut means[*slot];
        m.0 += 1;
        m.1.iter_mut().zip(c).for_each(|(a, v)| *a += v);
    }
    for (n, m) in &mut means {
        if *n > 0 {
            let k = 1.0 / *n as f64;
            m.iter_mut().for_each(|v| *v *= k);
        }
    }
    let noise = stored
        .iter()
        .zip(centred)
        .filter(|((slot, _, _), _)| means[*slot].0 >= 2)
        .map(|((slot, _, _), c)| {
            let (n, m) = &means[*slot];
            let k = (*n as f64 / (*n as f64 - 1.0)).sqrt();
            c.iter().zip(m).map(|(v, a)| (v - a) * k).collect()
        })
        .collect();
    (noise, means)
}

/// The null model of the calibrated template: σ per lag from the noise alone (`noise`,
/// estimated on [`noise_only`]'s revolutions); the template's error from the slots'
/// counts, as for a learnt template: per slot the mean of c revolutions is off by 1/c
/// of the per-revolution variance, over the cycle by Σ 1/c over the slots squared
/// (the speed terms' error, the prediction's, is left out: at the plant's ±0.3 % speed
/// fluctuation they are a small part); and from the source baseline (`hint`) the
/// revolution-to-revolution correlation, the effective number of lags and the per-lag
/// σ's shape and relative error, which a few cycles whose slot means were removed
/// cannot measure well. Each lag's σ is the source's shape scaled to the σ measured
/// here, raised where this point's own variance at that lag (`lag_var`, unshrunk)
/// exceeds it by more than the noise of a few cycles' estimate explains ([`raise`]):
/// where the prediction's speed terms are wrong at this point, the residual moves with
/// the speed fluctuation at a few lags the source's shape knows nothing of (the 19/48
/// rig at +20 % speed: lags 834-869 at 3× the median variance, correlated with the
/// speed deviation at ±0.75), and the source's shape alone set those lags' σ too low,
/// a false ALERT 3.4 s after judging began. (`lag_sigma`, estimated here and shrunk
/// towards the pooled σ, is kept only without the source's shape.)
pub(super) fn calibrate(
    noise: NullModel,
    hint: &Hint,
    lag_sigma: Vec<f64>,
    lag_var: &[f64],
    means: &[(usize, Vec<f64>)],
) -> (Option<NullModel>, Vec<f64>) {
    let seen: Vec<f64> = means
        .iter()
        .filter(|(n, _)| *n > 0)
        .map(|(n, _)| *n as f64)
        .collect();
    let slots = seen.len().max(1) as f64;
    let slot_var = seen.iter().map(|n| 1.0 / n).sum::<f64>() / slots;
    let src = &hint.null;
    let n = hint.lag_sigma.len();
    let (lag_sigma, scale_sd) = if n == lag_var.len() && n > 0 && src.sigma > 0.0 {
        // Degrees of freedom of each lag's variance: the revolutions less one per slot
        // mean removed.
        let dof = means
            .iter()
            .filter(|(c, _)| *c >= 2)
            .map(|(c, _)| *c as f64 - 1.0)
            .sum::<f64>();
        let k = noise.sigma / src.sigma;
        let shape: Vec<f64> = hint.lag_sigma.iter().map(|s| s * k).collect();
        let mut factors = raise(&shape, lag_var, dof, src.lags);
        if hint.raised.len() == n {
            factors
                .iter_mut()
                .zip(&hint.raised)
                .for_each(|(f, first)| *f = f.min(*first));
        }
        let lag_sigma = shape.iter().zip(&factors).map(|(s, f)| s * f).collect();
        (lag_sigma, src.scale_sd)
    } else {
        (lag_sigma, noise.scale_sd)
    };
    let null = NullModel {
        long_run: noise.long_run.max(src.long_run),
        bias_var: slot_var / slots,
        slot_var,
        lags: src.lags,
        scale_sd,
        ..noise
    };
    (Some(null), lag_sigma)
}

/// The factor (≥ 1) each lag's σ of `shape` is raised by where the measured variance
/// `var` (`dof` degrees of freedom per lag) exceeds its square: the ratio of the two
/// per lag, averaged over ±[`SMOOTH_LAGS`] neighbours, shrunk towards 1 by how much
/// more those averages spread than estimation noise alone makes them (variance 2/dof
/// over the independent lags among the neighbours, `independent` of all the lags
/// being so; empirical Bayes, as `estimate_null` shrinks a learnt baseline's lags
/// towards their pooled σ), and never below 1: a lag the source knows to be noisy
/// stays so, and a few cycles' chance low estimate does not make a lag more sensitive.
pub(super) fn raise(shape: &[f64], var: &[f64], dof: f64, independent: f64) -> Vec<f64> {
    let n = shape.len();
    let ratio: Vec<f64> = shape
        .iter()
        .zip(var)
        .map(|(s, v)| if *s > 0.0 { v / (s * s) } else { 1.0 })
        .collect();
    let mean = ratio.iter().sum::<f64>() / n.max(1) as f64;
    if n == 0 || mean.is_nan() || mean <= 0.0 || dof <= 0.0 {
        return vec![1.0; n];
    }
    // Averaged over neighbouring lags (circularly): a prediction's error spans a
    // tooth's response, tens of lags, where one lag's estimate is noise.
    let half = SMOOTH_LAGS.min(n / 2);
    let width = 2 * half + 1;
    let mut smooth = vec![0.0; n];
    let mut acc: f64 = (0..width).map(|i| ratio[(i + n - half) % n]).sum();
    for (j, v) in smooth.iter_mut().enumerate() {
        *v = acc / width as f64;
        acc += ratio[(j + half + 1) % n] - ratio[(j + n - half) % n];
    }
    // The neighbours are correlated: `independent` of the lags are.
    let per = (width as f64 * (independent / n as f64).clamp(0.0, 1.0)).max(1.0);
    let noise = 2.0 / (dof * per);
    let spread = smooth.iter().map(|r| (r / mean - 1.0).powi(2)).sum::<f64>() / n as f64;
    let w = if spread > noise {
        1.0 - noise / spread
    } else {
        0.0
    };
    smooth
        .iter()
        .map(|r| (1.0 + w * (r - 1.0)).max(1.0).sqrt())
        .collect()
}

/// Half-width (lags) of the average [`raise`] takes the per-lag variance ratios over.
const SMOOTH_LAGS: usize = 8;

/// The calibration's revolutions (slot, speed deviation, model residual), kept for the
/// check of the baseline learnt later ([`check_learnt`]).
#[derive(Debug, Clone)]
pub struct Early {
    pub revolutions: Vec<(usize, f64, Vec<f64>)>,
}

impl Early {
    /// The calibration's revolutions (a calibration learner's stored ones).
    pub fn new(revolutions: Vec<(usize, f64, Vec<f64>)>) -> Self {
        Self { revolutions }
    }

    /// The template they give: the prediction's speed terms scaled by the one factor
    /// in [0, 1] that fits these revolutions best (least squares about each slot's
    /// mean: the predicted speed terms are sometimes further off than none, and a
    /// wrong one moves the residual with the slow speed fluctuation, which the
    /// sequential decision accumulates), and its constant terms corrected by each
    /// slot's mean of its revolutions less that (at their own speed deviations).
    pub fn template(&self, predicted: &Template) -> Template {
        let h = predicted.coef.len();
        let bins = predicted.coef.first().map_or(0, |c| c[0].len());
        // g_i: the predicted speed part of revolution i; fit r_i − mean_s(r) ≈ w·(g_i − mean_s(g)).
        let mut counts = vec![0usize; h];
        let mut mr = vec![vec![0.0; bins]; h];
        let mut mg = vec![vec![0.0; bins]; h];
        let speed_part = |slot: usize, delta: f64, j: usize| {
            let u = delta / predicted.scale;
            let c = &predicted.coef[slot];
            u * (c[1][j] + u * c[2][j])
        };
        for (slot, delta, r) in &self.revolutions {
            counts[*slot] += 1;
            for j in 0..bins {
                mr[*slot][j] += r[j];
                mg[*slot][j] += speed_part(*slot, *delta, j);
            }
        }
        for s in 0..h {
            if counts[s] > 0 {
                let k = 1.0 / counts[s] as f64;
                mr[s].iter_mut().for_each(|v| *v *= k);
                mg[s].iter_mut().for_each(|v| *v *= k);
            }
        }
        let (mut num, mut den) = (0.0, 0.0);
        for (slot, delta, r) in &self.revolutions {
            for j in 0..bins {
                let g = speed_part(*slot, *delta, j) - mg[*slot][j];
                num += (r[j] - mr[*slot][j]) * g;
                den += g * g;
            }
        }
        let w = if den > 0.0 {
            (num / den).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let mut scaled = predicted.clone();
        for c in &mut scaled.coef {
            c[1].iter_mut().for_each(|v| *v *= w);
            c[2].iter_mut().for_each(|v| *v *= w);
        }
        self.corrected(&scaled)
    }

    /// `predicted` with its constant terms corrected by the slots' means.
    fn corrected(&self, predicted: &Template) -> Template {
        let h = predicted.coef.len();
        let bins = predicted.coef.first().map_or(0, |c| c[0].len());
        let mut counts = vec![0usize; h];
        let mut sums = vec![vec![0.0; bins]; h];
        let mut pred = Vec::new();
        for (slot, delta, r) in &self.revolutions {
            predicted.predict(*slot, *delta, &mut pred);
            counts[*slot] += 1;
            sums[*slot]
                .iter_mut()
                .zip(r.iter().zip(&pred))
                .for_each(|(s, (v, p))| *s += v - p);
        }
        let mut template = predicted.clone();
        for ((c, s), n) in template.coef.iter_mut().zip(&sums).zip(&counts) {
            if *n > 0 {
                let k = 1.0 / *n as f64;
                c[0].iter_mut().zip(s).for_each(|(a, v)| *a += v * k);
            }
        }
        template
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A source shape of unit σ everywhere, measured variances of pure estimation noise
    /// (χ² with 22 degrees of freedom) except a band of 40 lags at 3×: the band is
    /// raised to close to √3 and the noise alone raises almost nothing.
    #[test]
    fn raise_lifts_a_band_of_excess_variance_and_not_the_noise() {
        use rand::SeedableRng;
        use rand_distr::{ChiSquared, Distribution};
        let (n, dof) = (2048, 22.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let chi = ChiSquared::new(dof).unwrap();
        let var: Vec<f64> = (0..n)
            .map(|j| {
                let v = chi.sample(&mut rng) / dof;
                if (830..870).contains(&j) { 3.0 * v } else { v }
            })
            .collect();
        // Independent lags: about half of them, as the whitened matched output has.
        let f = raise(&vec![1.0; n], &var, dof, 1000.0);
        let band = f[840..860].iter().sum::<f64>() / 20.0;
        assert!(band > 1.5 && band < 1.8, "band {band}");
        let elsewhere: Vec<f64> = f[..800].iter().chain(&f[900..]).copied().collect();
        let mean = elsewhere.iter().sum::<f64>() / elsewhere.len() as f64;
        let top = elsewhere.iter().copied().fold(0.0, f64::max);
        assert!(mean < 1.03, "mean factor off the band {mean}");
        assert!(top < 1.2, "largest factor off the band {top}");
        // Pure noise everywhere: nothing to raise beyond the noise's own shrunk share.
        let flat: Vec<f64> = (0..n).map(|_| chi.sample(&mut rng) / dof).collect();
        let g = raise(&vec![1.0; n], &flat, dof, 1000.0);
        let top = g.iter().copied().fold(0.0, f64::max);
        assert!(top < 1.1, "largest factor on pure noise {top}");
    }

    /// Three revolutions per slot of a known error plus unit noise: the noise-only
    /// revolutions keep the noise's variance, and each slot's mean is its error.
    #[test]
    fn noise_only_keeps_the_noise_variance_and_the_slots_means() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let (h, bins, per) = (4, 512, 3);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = Normal::new(0.0, 1.0).unwrap();
        let mut stored = Vec::new();
        let mut centred = Vec::new();
        for i in 0..h * per {
            let slot = i % h;
            let r: Vec<f64> = (0..bins)
                .map(|_| slot as f64 + n.sample(&mut rng))
                .collect();
            stored.push((slot, 0.0, r.clone()));
            centred.push(r);
        }
        let (noise, means) = noise_only(&stored, &centred, h);
        assert_eq!(noise.len(), h * per);
        let var = noise.iter().flatten().map(|v| v * v).sum::<f64>() / (h * per * bins) as f64;
        // 6144 values of unit variance: the estimate's σ is about 1.8 %.
        assert!((var - 1.0).abs() < 0.06, "{var}");
        for (slot, (c, m)) in means.iter().enumerate() {
            assert_eq!(*c, per);
            let mean = m.iter().sum::<f64>() / bins as f64;
            assert!((mean - slot as f64).abs() < 0.1, "{slot}: {mean}");
        }
    }
}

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
/// cannot measure (`lag_sigma`, estimated here, is kept only without the source's).
pub(super) fn calibrate(
    noise: NullModel,
    hint: &Hint,
    lag_sigma: Vec<f64>,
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
    let (lag_sigma, scale_sd) = if hint.lag_sigma.len() == lag_sigma.len() && src.sigma > 0.0 {
        let k = noise.sigma / src.sigma;
        (hint.lag_sigma.iter().map(|s| s * k).collect(), src.scale_sd)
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

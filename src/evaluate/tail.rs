//! The healthy null's tail per decision statistic (what `gearctl evaluate` reports beside
//! the measured false alarms): a Gumbel fit of the maxima of blocks of judged healthy
//! revolutions, the exceedance rate it predicts for the configured setpoint (per block,
//! per hour, per year of continuous running), the count of blocks that did exceed it,
//! and the z the fit would put the setpoint at for one exceedance per year.
//!
//! An exceedance here is one revolution's statistic above its setpoint; an alarm needs
//! the persistence on top (3 of 5 revolutions), so the predicted rate bounds the
//! false-alarm rate from above.

use crate::signal::extreme::{Gumbel, block_maxima};
use serde::Serialize;

/// Judged revolutions per block. At 1000 rpm (16.7 driven revolutions per second) a
/// block is 6 s; an hour gives about 440 blocks.
pub const BLOCK_REVOLUTIONS: usize = 100;

/// Seconds in a year of continuous running.
const YEAR_S: f64 = 365.25 * 24.0 * 3600.0;

/// One statistic's tail.
#[derive(Debug, Clone, Serialize)]
pub struct TailFit {
    pub statistic: &'static str,
    /// The configured setpoint, in σ of the baseline null (z).
    pub setpoint_sigma: f64,
    pub block_revolutions: usize,
    pub blocks: usize,
    /// None when the blocks cannot be fitted (too few, or no spread).
    pub gumbel: Option<Gumbel>,
    /// blocks × P(block maximum > setpoint), and how many blocks did exceed it.
    pub predicted_block_exceedances: Option<f64>,
    pub measured_block_exceedances: usize,
    /// The fit's exceedances per hour and per year of continuous running.
    pub predicted_exceedances_per_hour: Option<f64>,
    pub predicted_exceedances_per_year: Option<f64>,
    /// The z at which the fit predicts one exceedance per year.
    pub z_for_one_per_year: Option<f64>,
}

/// Fits each of the four statistics of `z` (revolutions in order; NaN where a statistic
/// was not available) against its setpoint `sigma` (z), at `f2` driven revolutions per
/// second. Empty when there are fewer than ten blocks.
pub fn fit(z: &[[f64; 5]], names: &[&'static str], sigma: [f64; 5], f2: f64) -> Vec<TailFit> {
    if z.len() < 10 * BLOCK_REVOLUTIONS {
        return Vec::new();
    }
    let block_s = BLOCK_REVOLUTIONS as f64 / f2;
    let blocks_per_year = YEAR_S / block_s;
    (0..names.len().min(5))
        .map(|k| {
            let column: Vec<f64> = z.iter().map(|r| r[k]).collect();
            let maxima: Vec<f64> = block_maxima(&column, BLOCK_REVOLUTIONS)
                .into_iter()
                .filter(|m| m.is_finite())
                .collect();
            let g = Gumbel::fit(&maxima);
            let p = g.map(|g| g.exceedance(sigma[k]));
            TailFit {
                statistic: names[k],
                setpoint_sigma: sigma[k],
                block_revolutions: BLOCK_REVOLUTIONS,
                blocks: maxima.len(),
                gumbel: g,
                predicted_block_exceedances: p.map(|p| p * maxima.len() as f64),
                measured_block_exceedances: maxima.iter().filter(|m| **m > sigma[k]).count(),
                predicted_exceedances_per_hour: p.map(|p| p * 3600.0 / block_s),
                predicted_exceedances_per_year: p.map(|p| p * blocks_per_year),
                z_for_one_per_year: g.map(|g| g.level(1.0 / blocks_per_year)),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// A Gaussian null (seeded): the maxima of 100 standard normals are Gumbel-like, so
    /// the fit's exceedance of z = 3 per block matches the exact 1 − Φ(3)^100 = 0.126
    /// within 30 %, the blocks counted agree with the prediction, and the level for one
    /// per year lies far above the block maxima seen.
    #[test]
    fn a_gaussian_null_is_extrapolated_sensibly() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let z: Vec<[f64; 5]> = (0..100_000)
            .map(|_| {
                let v: f64 = StandardNormal.sample(&mut rng);
                [v, v, v, f64::NAN, v]
            })
            .collect();
        let t = fit(&z, &["a", "b", "c", "d"], [3.0; 5], 16.7);
        assert_eq!(t.len(), 4);
        let a = &t[0];
        assert_eq!(a.blocks, 1000);
        let per_block = a.predicted_block_exceedances.unwrap() / a.blocks as f64;
        let exact = 1.0 - (1.0f64 - 0.001_349_898).powi(100);
        assert!(
            (per_block / exact - 1.0).abs() < 0.3,
            "{per_block} vs {exact}"
        );
        let measured = a.measured_block_exceedances as f64;
        assert!((measured - a.predicted_block_exceedances.unwrap()).abs() < 0.3 * measured);
        assert!(a.z_for_one_per_year.unwrap() > 4.5);
        // A statistic never available: no blocks, no fit.
        assert_eq!(t[3].blocks, 0);
        assert!(t[3].gumbel.is_none());
    }
}

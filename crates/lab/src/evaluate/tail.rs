//! The healthy null's tail per decision statistic (what `gearctl evaluate` reports beside
//! the measured false alarms): a Gumbel fit of the maxima of blocks of judged healthy
//! revolutions, the exceedance rate it predicts for the configured setpoint (per block,
//! per hour, per year of continuous running), the count of blocks that did exceed it,
//! and the z the fit would put the setpoint at for one exceedance per year.
//!
//! An exceedance there is one revolution's statistic above its setpoint. An alarm needs
//! the persistence on top (M of the last N revolutions, 3 of 5 by default), and the
//! averages make neighbouring revolutions' values nearly equal, so the same fit is also
//! made of the statistic as the alarm rule sees it: the M-th largest of the last N
//! revolutions' values ([`persistent`]), whose block maxima keep the autocorrelation.
//! [`fit_rule`] does that for the rule itself: per revolution the largest of the
//! statistics' z over their setpoints (ALERT when it passes 1), under the persistence,
//! so its fit predicts false alarms per year and the factor on every setpoint that would
//! give one per year.

use gearwatch_model::signal::extreme::{Gev, Gumbel, block_maxima};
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
    /// The same three for the statistic under the persistence rule ([`persistent`]):
    /// what this statistic alone would raise, and the setpoint for one alarm per year.
    pub persistent_measured_block_exceedances: usize,
    pub persistent_predicted_per_year: Option<f64>,
    pub persistent_z_for_one_per_year: Option<f64>,
    /// The persistent statistic's block maxima fitted by the GEV law instead (its shape
    /// k says whether the Gumbel tail overstates, k > 0, or understates, k < 0), and
    /// the z for one per year by it.
    pub persistent_gev: Option<Gev>,
    pub persistent_gev_z_for_one_per_year: Option<f64>,
}

/// The alarm rule's tail: per revolution max over the statistics of z / setpoint,
/// under the persistence; an alarm when it passes 1.
#[derive(Debug, Clone, Serialize)]
pub struct RuleTail {
    pub persistence: [usize; 2],
    pub block_revolutions: usize,
    pub blocks: usize,
    pub gumbel: Option<Gumbel>,
    /// Blocks whose maximum passed 1 (an alarm would have been raised in them).
    pub measured_block_alarms: usize,
    pub predicted_alarms_per_hour: Option<f64>,
    pub predicted_alarms_per_year: Option<f64>,
    /// The factor on every setpoint at which the fit predicts one alarm per year (below
    /// 1: the setpoints are higher than that rate needs).
    pub setpoint_factor_for_one_per_year: Option<f64>,
    /// The same maxima fitted by the GEV law: its shape, false alarms per year and the
    /// setpoint factor for one per year.
    pub gev: Option<Gev>,
    pub gev_predicted_alarms_per_year: Option<f64>,
    pub gev_setpoint_factor_for_one_per_year: Option<f64>,
}

/// Setpoints from the tails: for the fast and for the slow statistics, the largest z at
/// which a statistic's fit under the persistence rule predicts one alarm per year
/// (Gumbel), i.e. what `alert_sigma` and `alert_sigma_slow` would be for at most one
/// false alarm per year per statistic.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DerivedSetpoints {
    pub alarms_per_year_per_statistic: f64,
    pub alert_sigma: Option<f64>,
    pub alert_sigma_slow: Option<f64>,
}

/// [`DerivedSetpoints`] from fits whose statistics are slow where `slow` says so.
pub fn derive(fits: &[TailFit], slow: &[bool]) -> DerivedSetpoints {
    let pick = |want: bool| {
        fits.iter()
            .zip(slow)
            .filter(|(_, s)| **s == want)
            .filter_map(|(t, _)| t.persistent_z_for_one_per_year)
            .reduce(f64::max)
    };
    DerivedSetpoints {
        alarms_per_year_per_statistic: 1.0,
        alert_sigma: pick(false),
        alert_sigma_slow: pick(true),
    }
}

/// The statistic as an M-of-N rule sees it: at each revolution from the N-th on, the
/// M-th largest of the last N values (NaN counts as never above anything).
pub fn persistent(values: &[f64], [m, n]: [usize; 2]) -> Vec<f64> {
    let (m, n) = (m.max(1), n.max(1));
    let mut w = Vec::with_capacity(n);
    (n - 1..values.len())
        .map(|t| {
            w.clear();
            w.extend(
                values[t + 1 - n..=t]
                    .iter()
                    .map(|v| if v.is_nan() { f64::NEG_INFINITY } else { *v }),
            );
            w.sort_by(|a, b| b.total_cmp(a));
            w[m.min(n) - 1]
        })
        .collect()
}

/// Block maxima of `v` that can be fitted (finite).
fn finite_maxima(v: &[f64]) -> Vec<f64> {
    block_maxima(v, BLOCK_REVOLUTIONS)
        .into_iter()
        .filter(|m| m.is_finite())
        .collect()
}

/// The alarm rule's tail (see [`RuleTail`]) over the first `k` statistics of `z`, with
/// setpoints `sigma` and persistence `rule`, at `f2` driven revolutions per second. None
/// with fewer than ten blocks.
pub fn fit_rule(
    z: &[[f64; 5]],
    k: usize,
    sigma: [f64; 5],
    rule: [usize; 2],
    f2: f64,
) -> Option<RuleTail> {
    if z.len() < 10 * BLOCK_REVOLUTIONS {
        return None;
    }
    let u: Vec<f64> = z
        .iter()
        .map(|r| {
            (0..k.min(5))
                .filter(|&i| r[i].is_finite() && sigma[i] > 0.0)
                .map(|i| r[i] / sigma[i])
                .fold(f64::NAN, f64::max)
        })
        .collect();
    let maxima = finite_maxima(&persistent(&u, rule));
    let g = Gumbel::fit(&maxima);
    let block_s = BLOCK_REVOLUTIONS as f64 / f2;
    let blocks_per_year = YEAR_S / block_s;
    let p = g.map(|g| g.exceedance(1.0));
    let gev = Gev::fit(&maxima);
    Some(RuleTail {
        persistence: rule,
        block_revolutions: BLOCK_REVOLUTIONS,
        blocks: maxima.len(),
        gumbel: g,
        measured_block_alarms: maxima.iter().filter(|m| **m > 1.0).count(),
        predicted_alarms_per_hour: p.map(|p| p * 3600.0 / block_s),
        predicted_alarms_per_year: p.map(|p| p * blocks_per_year),
        setpoint_factor_for_one_per_year: g.map(|g| g.level(1.0 / blocks_per_year)),
        gev,
        gev_predicted_alarms_per_year: gev.map(|g| g.exceedance(1.0) * blocks_per_year),
        gev_setpoint_factor_for_one_per_year: gev.map(|g| g.level(1.0 / blocks_per_year)),
    })
}

/// Fits each of the four statistics of `z` (revolutions in order; NaN where a statistic
/// was not available) against its setpoint `sigma` (z), at `f2` driven revolutions per
/// second. Empty when there are fewer than ten blocks.
pub fn fit(
    z: &[[f64; 5]],
    names: &[&'static str],
    sigma: [f64; 5],
    rule: [usize; 2],
    f2: f64,
) -> Vec<TailFit> {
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
            let pm = finite_maxima(&persistent(&column, rule));
            let pg = Gumbel::fit(&pm);
            let pv = Gev::fit(&pm);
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
                persistent_measured_block_exceedances: pm.iter().filter(|m| **m > sigma[k]).count(),
                persistent_predicted_per_year: pg.map(|g| g.exceedance(sigma[k]) * blocks_per_year),
                persistent_z_for_one_per_year: pg.map(|g| g.level(1.0 / blocks_per_year)),
                persistent_gev: pv,
                persistent_gev_z_for_one_per_year: pv.map(|g| g.level(1.0 / blocks_per_year)),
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
        let t = fit(&z, &["a", "b", "c", "d"], [3.0; 5], [3, 5], 16.7);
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
        // Under 3 of 5 an independent null needs three exceedances in five: a far
        // lower setpoint gives one per year.
        assert!(a.persistent_z_for_one_per_year.unwrap() < a.z_for_one_per_year.unwrap() - 1.0);
    }

    /// The M-of-N transform against the binomial closed form: for independent
    /// standard normals, P(at least 3 of 5 above x) = Σ_{k≥3} C(5,k) p^k (1−p)^(5−k),
    /// p = 1 − Φ(x); at x = 1.5 (p = 0.0668) that is 0.00269. 200 000 seeded values,
    /// within 12 % (about 540 windows above; the windows overlap, so their count
    /// scatters more than a Poisson count's 4 %).
    #[test]
    fn persistence_matches_the_binomial_closed_form() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let v: Vec<f64> = (0..200_000)
            .map(|_| StandardNormal.sample(&mut rng))
            .collect();
        let q = persistent(&v, [3, 5]);
        assert_eq!(q.len(), v.len() - 4);
        let p: f64 = 0.066_807;
        let exact = 10.0 * p.powi(3) * (1.0 - p).powi(2) + 5.0 * p.powi(4) * (1.0 - p) + p.powi(5);
        let measured = q.iter().filter(|x| **x > 1.5).count() as f64 / q.len() as f64;
        assert!(
            (measured / exact - 1.0).abs() < 0.12,
            "{measured} vs {exact}"
        );
        // NaN never counts: a window with three NaN has no third value above anything.
        let w = persistent(&[f64::NAN, 5.0, f64::NAN, 5.0, f64::NAN], [3, 5]);
        assert_eq!(w, vec![f64::NEG_INFINITY]);
        // The rule over two statistics takes each z over its own setpoint.
        let z: Vec<[f64; 5]> = (0..2000)
            .map(|i| {
                let a = if i % 7 == 0 { 12.0 } else { 1.0 };
                [a, 1.0, 0.0, 0.0, 0.0]
            })
            .collect();
        let r = fit_rule(&z, 2, [10.0, 6.0, 0.0, 0.0, 0.0], [1, 1], 16.7).unwrap();
        assert_eq!(r.blocks, 20);
        assert_eq!(r.measured_block_alarms, 20);
    }
}

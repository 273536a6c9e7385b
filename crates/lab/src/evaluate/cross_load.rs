//! The evaluation's check of a crack already present while the baselines are learnt
//! (`detect::cross_load`): per condition, baselines learnt at the cell's load and at a
//! second load (`cross_load_factor` times it), healthy and with each depth present from
//! the first revolution, then compared as the daemon compares them. Reports the z, the
//! state the evidence calls for, and the depth range against the truth; the grid's
//! healthy z give the comparison's null for a fitted tail ([`null_tail`]).

use super::settings::Settings;
use gearwatch_detect::State;
use gearwatch_detect::baseline::Baseline;
use gearwatch_detect::cross_load::{self, ALERT_Z, SUSPECT_Z};
use gearwatch_detect::offline::{self, Setup};
use gearwatch_detect::reference::reference_for;
use gearwatch_model::rotor::SimError;
use gearwatch_model::signal::extreme::Gumbel;
use serde::Serialize;

/// Seed offset of the cross-load learning runs (beside the evaluation's own seeds).
const SEED_OFFSET: u64 = 3000;

/// One comparison: healthy (`depth_mm` None) or with a crack present while both
/// baselines were learnt.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub depth_mm: Option<f64>,
    pub z: f64,
    /// The correlation's peak, median and spread over lags (m/s²; z is their ratio).
    pub peak: f64,
    pub median: f64,
    pub spread: f64,
    /// The state the evidence calls for where the judge finds nothing ("OK" when it
    /// calls for none).
    pub state: State,
    pub estimated_depth_mm: Option<f64>,
    pub depth_range_mm: Option<[f64; 2]>,
    /// Whether the range holds the true depth (None: healthy or no range).
    pub range_holds_truth: Option<bool>,
}

/// The check for one condition.
#[derive(Debug, Clone, Serialize)]
pub struct CrossLoadEval {
    /// The two loads as the frames read them (N·m).
    pub loads_nm: [f64; 2],
    /// The z from which the evidence makes the state NOT_OK, and ALERT.
    pub setpoints_z: [f64; 2],
    pub healthy: Comparison,
    pub cases: Vec<Comparison>,
}

/// Learns a baseline at `load_nm` with a crack of `depth_mm` (if any) present from the
/// start.
fn learn(
    setup: &Setup,
    load_nm: f64,
    s: &Settings,
    depth_mm: Option<f64>,
    seed: u64,
) -> Result<Baseline, SimError> {
    let mut setup = setup.clone();
    setup.gearbox.load_nm = load_nm;
    offline::learn_baseline_with(&setup, Some(s.snr_db), seed, depth_mm.map(|q| s.crack(q)))
}

/// Runs the check: `healthy` is the evaluation's baseline at the cell's load (learnt
/// with seed `s.seed`); `factor` sets the second load.
pub fn evaluate(
    setup: &Setup,
    s: &Settings,
    healthy: &Baseline,
    factor: f64,
    danger_depth_mm: f64,
    log: &mut dyn FnMut(String),
) -> Result<CrossLoadEval, SimError> {
    if !(factor.is_finite() && (factor - 1.0).abs() >= cross_load::MIN_LOAD_STEP) {
        return Err(SimError::Invalid(format!(
            "cross_load_factor {factor}: the second load must differ by at least {:.0} %",
            cross_load::MIN_LOAD_STEP * 100.0
        )));
    }
    let gb = &setup.gearbox;
    let (load, second) = (gb.load_nm, gb.load_nm * factor);
    let ch = gb
        .measurement_channel()
        .ok_or_else(|| SimError::Invalid("no measurement channel".into()))?;
    let r = reference_for(gb, &setup.detector, (gb.speed_rpm, load), ch)?;
    let compare = |a: &Baseline, b: &Baseline, depth_mm: Option<f64>| {
        let e = cross_load::compare(a, b, &r).ok_or_else(|| {
            SimError::Invalid(format!(
                "baselines at {:.1} and {:.1} N·m cannot be compared",
                a.load_nm, b.load_nm
            ))
        })?;
        Ok::<_, SimError>((
            e.loads_nm,
            Comparison {
                depth_mm,
                z: e.z,
                peak: e.peak,
                median: e.median,
                spread: e.spread,
                state: e.state(danger_depth_mm).unwrap_or(State::Ok),
                estimated_depth_mm: e.depth_mm,
                depth_range_mm: e.depth_range_mm,
                range_holds_truth: depth_mm
                    .zip(e.depth_range_mm)
                    .map(|(q, [lo, hi])| lo <= q && q <= hi),
            },
        ))
    };
    let seed = s.seed + SEED_OFFSET;
    let b = learn(setup, second, s, None, seed)?;
    let (loads_nm, healthy) = compare(healthy, &b, None)?;
    log(format!(
        "cross-load, healthy at {:.1} and {:.1} N·m: z {:.1}",
        loads_nm[0], loads_nm[1], healthy.z
    ));
    let mut cases = Vec::new();
    for (i, &q) in s.depths_mm.iter().enumerate() {
        let k = seed + 2 * (i as u64 + 1);
        let a = learn(setup, load, s, Some(q), k)?;
        let b = learn(setup, second, s, Some(q), k + 1)?;
        let (_, c) = compare(&a, &b, Some(q))?;
        log(format!(
            "cross-load, {q:.2} mm present while learning: z {:.1}, {}, depth {} (range {})",
            c.z,
            c.state.as_str(),
            c.estimated_depth_mm
                .map_or("-".into(), |v| format!("{v:.2} mm")),
            c.depth_range_mm
                .map_or("-".into(), |[lo, hi]| format!("{lo:.2}-{hi:.2} mm")),
        ));
        cases.push(c);
    }
    Ok(CrossLoadEval {
        loads_nm,
        setpoints_z: [SUSPECT_Z, ALERT_Z],
        healthy,
        cases,
    })
}

/// The comparison's null over many conditions: a Gumbel law fitted to the healthy z
/// (each the largest correlation over about a thousand lags, so a maximum itself), and
/// what it predicts at the two setpoints per comparison (a comparison is made each time
/// a baseline is learnt, so a few hundred per machine and year at most).
#[derive(Debug, Clone, Serialize)]
pub struct NullTail {
    pub comparisons: usize,
    pub largest_z: f64,
    pub location: f64,
    pub scale: f64,
    /// Probability per healthy comparison of reaching the NOT_OK and the ALERT setpoint.
    pub predicted_per_comparison: [f64; 2],
    /// z reached with probability 1e-4 and 1e-6 per comparison.
    pub z_for_1e4: f64,
    pub z_for_1e6: f64,
    /// Healthy comparisons at or above the NOT_OK setpoint, measured.
    pub measured_suspect: usize,
}

/// Fits the null over the healthy z of many comparisons (None with fewer than 10).
pub fn null_tail(healthy_z: &[f64]) -> Option<NullTail> {
    let g = Gumbel::fit(healthy_z)?;
    Some(NullTail {
        comparisons: healthy_z.len(),
        largest_z: healthy_z.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        location: g.mu,
        scale: g.beta,
        predicted_per_comparison: [g.exceedance(SUSPECT_Z), g.exceedance(ALERT_Z)],
        z_for_1e4: g.level(1e-4),
        z_for_1e6: g.level(1e-6),
        measured_suspect: healthy_z.iter().filter(|z| **z >= SUSPECT_Z).count(),
    })
}

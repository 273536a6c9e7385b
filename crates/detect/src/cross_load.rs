//! A crack that was already there when a baseline was learnt, found by comparing the
//! baselines of two loads.
//!
//! Why loads: at one operating point a crack present while learning goes into the
//! template, and by its shape it cannot be told from the healthy gear's own pitch,
//! profile and runout errors, whose model residual is several times larger (a matched
//! amplitude of 150–680 against 57 for a 2.57 mm crack at the default tolerances). The
//! two differ in how they scale with the load. The errors are displacement excitations:
//! the plant's response to them, and so their part of the model residual, does not
//! depend on the load (the model is linear in the load; its stiffness does not depend on
//! it). A crack is a loss of stiffness: its part is the static deflection it adds,
//! proportional to the load. The difference of the templates learnt at two loads is
//! therefore the crack's signature times the load step, with the errors cancelled.
//!
//! The statistic: the two templates evaluated at one speed (midway between the
//! baselines' points), differenced slot by slot and averaged over the slots, order
//! filtered like the residual, then correlated with the model's crack signature at every
//! lag. Its z is the largest correlation against the median over the lags, in units of
//! the MAD-based spread over the lags once the best-fitting signature is taken out:
//! with no crack the difference holds only the two templates' learning noise, and the
//! peak is the largest of about a thousand noise values (z ≈ 3–4).

use super::baseline::Baseline;
use super::indicators::MatchedFilter;
use super::reference::{Reference, order_filter};
use super::state::State;

/// Loads must differ by at least this fraction of the larger one: the crack's part of
/// the difference is proportional to the step.
pub const MIN_LOAD_STEP: f64 = 0.2;

/// Speeds must agree within this fraction: the plant's response to its errors changes
/// with the speed (resonances), which the difference would then keep.
pub const MAX_SPEED_MISMATCH: f64 = 0.01;

/// z at and above which the pair of baselines is taken to hold a crack (NOT_OK "baseline
/// suspect"). Its rate: a Gumbel law fitted to the healthy z of 20 comparisons over
/// plants, speeds, loads and noise (`gearctl evaluate --matrix
/// config/evaluate/cross-load-null.toml`: largest 4.19, location 3.01, scale 0.39) puts
/// 8 at 3e-6 per healthy comparison, and a comparison runs once per baseline learnt or
/// restored. Cracks present while learning, at 20 dB: 1.28 mm z 8–16 in most cells,
/// 2.57 mm z 30 and more (docs/detector.md).
pub const SUSPECT_Z: f64 = 8.0;

/// z at and above which the evidence is strong enough for an ALERT. The fitted null
/// puts 16 at 3e-15 per comparison; the margin over [`SUSPECT_Z`] is for what 20
/// healthy values cannot show, a tail heavier than the fit's (with twice the fitted
/// scale 16 would still be 6e-8). See [`CrossLoad::state`].
pub const ALERT_Z: f64 = 16.0;

/// The evidence from one pair of baselines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrossLoad {
    /// The two baselines' loads (N·m), the lower first.
    pub loads_nm: [f64; 2],
    /// Largest correlation of the templates' difference with the crack signature (m/s²).
    pub peak: f64,
    /// The correlation's median and MAD-based spread over all lags (m/s²).
    pub median: f64,
    pub spread: f64,
    /// The peak against the spread over lags: (peak − median) / spread.
    pub z: f64,
    /// The depth (mm) whose model signature at the reference's load has the crack's
    /// amplitude there (the peak times load / load step) at the assumed geometry (past
    /// the model's sweep, its end: a lower bound), and the range over the reference's
    /// geometries within ±2 spreads; None when no crack is indicated.
    pub depth_mm: Option<f64>,
    pub depth_range_mm: Option<[f64; 2]>,
}

impl CrossLoad {
    /// True when the evidence says a crack was present while both were learnt.
    pub fn suspect(&self) -> bool {
        self.z >= SUSPECT_Z
    }

    /// The state this evidence calls for where the judge finds nothing: None below
    /// [`SUSPECT_Z`]; NOT_OK ("baseline suspect") from it; ALERT from [`ALERT_Z`];
    /// DANGER when, at ALERT strength, the lower end of the depth range is at or past
    /// `danger_depth_mm` (as the judge's DANGER: on the range, not the estimate).
    pub fn state(&self, danger_depth_mm: f64) -> Option<State> {
        if !self.suspect() {
            return None;
        }
        if self.z < ALERT_Z {
            return Some(State::NotOk);
        }
        Some(match self.depth_range_mm {
            Some([lo, _]) if lo >= danger_depth_mm => State::Danger,
            _ => State::Alert,
        })
    }
}

/// Compares two baselines of one speed and different loads with the crack signature of
/// `r` (a reference at either point). None when they cannot be compared: other
/// resolutions or slot counts, speeds apart, or loads too close.
pub fn compare(a: &Baseline, b: &Baseline, r: &Reference) -> Option<CrossLoad> {
    let (lo, hi) = if a.load_nm <= b.load_nm {
        (a, b)
    } else {
        (b, a)
    };
    let slots = lo.template.coef.len();
    if lo.bins != hi.bins
        || lo.bins != r.bins
        || slots == 0
        || hi.template.coef.len() != slots
        || r.signature.len() != r.bins
    {
        return None;
    }
    let speed = lo.speed_rpm.abs().max(hi.speed_rpm.abs());
    if speed <= 0.0 || (lo.speed_rpm - hi.speed_rpm).abs() > MAX_SPEED_MISMATCH * speed {
        return None;
    }
    if hi.load_nm <= 0.0 || (hi.load_nm - lo.load_nm) < MIN_LOAD_STEP * hi.load_nm {
        return None;
    }
    // Both templates at one speed, midway: their points are tachometer readings that
    // the plant's speed fluctuation puts some 0.3 % apart, and the error response moves
    // with the speed by more than a small crack's signature.
    let mid = 0.5 * (lo.speed_rpm + hi.speed_rpm);
    let (d_lo, d_hi) = (mid / lo.speed_rpm - 1.0, mid / hi.speed_rpm - 1.0);
    let mut diff = vec![0.0; lo.bins];
    let (mut tl, mut th) = (Vec::with_capacity(lo.bins), Vec::with_capacity(lo.bins));
    for slot in 0..slots {
        lo.template.predict(slot, d_lo, &mut tl);
        hi.template.predict(slot, d_hi, &mut th);
        if tl.len() != lo.bins || th.len() != lo.bins {
            return None;
        }
        for ((d, l), h) in diff.iter_mut().zip(&tl).zip(&th) {
            *d += (h - l) / slots as f64;
        }
    }
    let mut filtered = Vec::with_capacity(lo.bins);
    order_filter(r.bins, r.teeth[1], r.max_order()).apply(&diff, &mut filtered);
    let mut m = MatchedFilter::new(&r.signature);
    let peak = m.peak(&filtered);
    let mut lags: Vec<f64> = (0..lo.bins).map(|k| m.at_lag(k)).collect();
    let median = median_of(&mut lags);
    // The noise's spread over the lags, with the best-fitting signature at the peak's
    // lag taken out first: a strong crack's correlation away from its own lag (the
    // signature's autocorrelation) would otherwise count as noise. At 2400 rpm it grew
    // the plain spread fivefold with a 3.85 mm crack, and z stopped growing with the
    // depth. (The slots' deviations from their mean were tried as the noise instead:
    // they miss the slowly varying part that neighbouring slots share, and the healthy
    // z rose to 5.3.)
    let at = lags_peak_index(&m, lo.bins);
    let mut auto = MatchedFilter::new(&r.signature);
    auto.peak(&r.signature);
    let r0 = auto.at_lag(0);
    let gain_fit = if r0 > 0.0 { peak / r0 } else { 0.0 };
    let mut cleaned: Vec<f64> = (0..lo.bins)
        .map(|k| m.at_lag(k) - gain_fit * auto.at_lag((k + lo.bins - at) % lo.bins))
        .collect();
    let centre = median_of(&mut cleaned);
    let mut dev: Vec<f64> = cleaned.iter().map(|v| (v - centre).abs()).collect();
    let spread = 1.4826 * median_of(&mut dev);
    let z = if spread > 0.0 {
        (peak - median) / spread
    } else {
        0.0
    };
    // The crack's part of a template is proportional to the load: at the reference's
    // load it is the difference scaled by load / step, comparable with the reference's
    // matched severity sweep.
    let gain = r.load_nm / (hi.load_nm - lo.load_nm);
    let suspect = z >= SUSPECT_Z;
    // Past the sweep's end the amplitude no longer tells depths apart: the estimate is
    // the end, a lower bound (as the judge's own estimate).
    let top = r.severity_matched.last().map(|s| s.0);
    let depth_mm = suspect
        .then(|| r.depth_for_matched(peak * gain).or(top))
        .flatten()
        .map(|q| q * 1e3);
    let depth_range_mm = suspect.then(|| {
        let [a, b] = r.depth_range(peak * gain, spread * gain);
        [a * 1e3, b * 1e3]
    });
    Some(CrossLoad {
        loads_nm: [lo.load_nm, hi.load_nm],
        peak,
        median,
        spread,
        z,
        depth_mm,
        depth_range_mm,
    })
}

/// The lag of the largest correlation the filter last computed.
fn lags_peak_index(m: &MatchedFilter, bins: usize) -> usize {
    (0..bins)
        .max_by(|a, b| m.at_lag(*a).total_cmp(&m.at_lag(*b)))
        .unwrap_or(0)
}

/// Median (sorts `v`); 0 for an empty slice.
fn median_of(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

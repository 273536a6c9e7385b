//! What the severity ranges say, per crack depth over a grid's detected cases: how often
//! the depth range and the stiffness-loss range hold the truth, how wide they are, and
//! how often they lie within ±30 % of it. The truth of the loss is the cracked tooth's
//! loss of mesh stiffness computed from the true crack on the nominal geometry
//! ([`true_loss_pct`]), the quantity the reference's severity sweeps report.

use super::case::Case;
use gearwatch_model::gear::{CrackSpec, GearPair, MeshStiffness};
use gearwatch_model::rotor::{Gearbox, SimError};
use serde::Serialize;

/// The band around the truth a range must lie within to count as "within ±30 %".
pub const WITHIN: f64 = 0.30;

/// The cracked tooth's loss of mesh stiffness (%) for `crack` on `gb`'s gears: one
/// minus the cracked pair's stiffness integral over the healthy pair's.
pub fn true_loss_pct(gb: &Gearbox, crack: &CrackSpec) -> Result<f64, SimError> {
    let [g1, g2] = &gb.gears;
    let pair = GearPair::with_grid(g1, g2, gb.stiffness.method, gb.stiffness.contact_grid_nodes)?;
    let table = MeshStiffness::build(&pair, Some(crack), gb.stiffness.width_slices)?;
    Ok(100.0 * table.pair_loss())
}

/// Over the detected cases of one depth.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SeverityByDepth {
    pub depth_mm: f64,
    pub detected: usize,
    /// Detected cases with a depth range; of them, those holding the true depth, those
    /// lying within ±30 % of it, and the ranges' median width.
    pub depth_ranges: usize,
    pub depth_range_holds: usize,
    pub depth_range_within_30pct: usize,
    pub median_depth_range_width_mm: Option<f64>,
    /// The same for the stiffness loss (%), and the median true loss of these cases.
    pub loss_ranges: usize,
    pub loss_range_holds: usize,
    pub loss_range_within_30pct: usize,
    pub median_loss_range_width_pct: Option<f64>,
    pub median_true_loss_pct: Option<f64>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied()
}

/// Whether `[lo, hi]` holds `truth`, and whether it lies within ±30 % of it.
pub fn judge_range([lo, hi]: [f64; 2], truth: f64) -> (bool, bool) {
    (
        lo <= truth && truth <= hi,
        lo >= (1.0 - WITHIN) * truth && hi <= (1.0 + WITHIN) * truth,
    )
}

/// One row per depth (ascending) over the detected cases of `cases`.
pub fn by_depth(cases: &[&Case]) -> Vec<SeverityByDepth> {
    let mut depths: Vec<f64> = cases.iter().map(|c| c.depth_mm).collect();
    depths.sort_by(f64::total_cmp);
    depths.dedup();
    depths
        .into_iter()
        .map(|q| {
            let these: Vec<&&Case> = cases
                .iter()
                .filter(|c| c.depth_mm == q && c.detected)
                .collect();
            let depth: Vec<(bool, bool, f64)> = these
                .iter()
                .filter_map(|c| c.depth_range_mm)
                .map(|r| {
                    let (h, w) = judge_range(r, q);
                    (h, w, r[1] - r[0])
                })
                .collect();
            let loss: Vec<(bool, bool, f64, f64)> = these
                .iter()
                .filter_map(|c| c.stiffness_loss_range_pct.zip(c.true_stiffness_loss_pct))
                .map(|(r, t)| {
                    let (h, w) = judge_range(r, t);
                    (h, w, r[1] - r[0], t)
                })
                .collect();
            SeverityByDepth {
                depth_mm: q,
                detected: these.len(),
                depth_ranges: depth.len(),
                depth_range_holds: depth.iter().filter(|d| d.0).count(),
                depth_range_within_30pct: depth.iter().filter(|d| d.1).count(),
                median_depth_range_width_mm: median(depth.iter().map(|d| d.2).collect()),
                loss_ranges: loss.len(),
                loss_range_holds: loss.iter().filter(|d| d.0).count(),
                loss_range_within_30pct: loss.iter().filter(|d| d.1).count(),
                median_loss_range_width_pct: median(loss.iter().map(|d| d.2).collect()),
                median_true_loss_pct: median(
                    these
                        .iter()
                        .filter_map(|c| c.true_stiffness_loss_pct)
                        .collect(),
                ),
            }
        })
        .collect()
}

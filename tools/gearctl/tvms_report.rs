//! What `gearctl tvms` reports (a gearctl-only report, above the library): the stiffness curve over a chosen span and the means the
//! paper's tables quote, computed from a configuration and an optional crack.

use gearwatch::config::{Config, Which};
use gearwatch::gear::crack::{self, CrackSpec};
use gearwatch::gear::{GearPair, MeshStiffness, Method, PairError};
use serde::Serialize;

/// Which stretch of pinion rotation the curve covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Span {
    /// The tables' averaging window: two mesh periods from the cracked tooth's entry.
    Window,
    /// One mesh period from the cracked tooth's entry.
    Mesh,
    /// A whole revolution of the driven gear.
    Revolution,
}

/// The report, with SI values converted to the units named in the keys.
#[derive(Debug, Clone, Serialize)]
pub struct TvmsSummary {
    pub method: &'static str,
    pub contact_ratio: f64,
    /// q1_max for the crack's (or the default) direction and position; `None` for ν = 0.
    pub q1_max_mm: Option<f64>,
    /// Depth limit of the model at that direction and position; `None` for ν = 0.
    pub depth_limit_mm: Option<f64>,
    pub mean_n_per_m: f64,
    pub mesh_period_mean_n_per_m: f64,
    pub min_n_per_m: f64,
    pub max_n_per_m: f64,
    pub healthy_mean_n_per_m: f64,
    pub reduction_pct: f64,
    pub bore_radius_mm: [f64; 2],
    pub mesh_period_deg: f64,
    pub warnings: Vec<String>,
    pub angle_deg: Vec<f64>,
    pub stiffness_n_per_m: Vec<f64>,
}

/// Errors of the summary: pair setup or crack validation.
#[derive(Debug, thiserror::Error)]
pub enum SummaryError {
    #[error(transparent)]
    Pair(#[from] PairError),
    #[error(transparent)]
    Crack(#[from] crack::CrackError),
}

/// Computes the curve and means.
///
/// `direction`/`position` are used for q1_max when `crack` is `None`.
/// `samples_per_period` sets the resolution of the returned curve only; the means are
/// integrals over the contact grid.
pub fn summarize(
    cfg: &Config,
    method: Method,
    crack: Option<&CrackSpec>,
    direction: f64,
    position: f64,
    samples_per_period: usize,
    span: Span,
) -> Result<TvmsSummary, SummaryError> {
    let g1 = cfg.gear_geometry(Which::Driving);
    let g2 = cfg.gear_geometry(Which::Driven);
    let pair = GearPair::with_grid(&g1, &g2, method, cfg.stiffness.contact_grid_nodes)?;
    let slices = cfg.stiffness.width_slices;
    let table = MeshStiffness::build(&pair, crack, slices)?;
    let healthy = MeshStiffness::build(&pair, None, slices)?;
    let (nu, psi) = crack.map_or((direction, position), |c| (c.direction, c.position));
    let finite = |v: f64| v.is_finite().then_some(v * 1e3);
    let (q1, limit) = if method == Method::Improved {
        (
            finite(crack::q1_max(&pair.gear, nu, psi)),
            finite(crack::depth_limit(&pair.gear, nu, psi)),
        )
    } else {
        (None, None)
    };
    let periods = match span {
        Span::Window => 2,
        Span::Mesh => 1,
        Span::Revolution => g2.teeth as usize,
    };
    let n = samples_per_period.max(1) * periods;
    let t = pair.mesh_period;
    let angle: Vec<f64> = (0..n)
        .map(|i| t * periods as f64 * i as f64 / n as f64)
        .collect();
    let k: Vec<f64> = angle.iter().map(|&a| table.at(a)).collect();
    let mut warnings = pair.pinion.foundation.warnings.clone();
    warnings.extend(pair.gear.foundation.warnings.iter().cloned());
    let mean = table.window_mean();
    let hmean = healthy.window_mean();
    Ok(TvmsSummary {
        method: method.name(),
        contact_ratio: pair.contact_ratio,
        q1_max_mm: q1,
        depth_limit_mm: limit,
        mean_n_per_m: mean,
        mesh_period_mean_n_per_m: healthy.healthy_mean(),
        min_n_per_m: k.iter().copied().fold(f64::INFINITY, f64::min),
        max_n_per_m: k.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        healthy_mean_n_per_m: hmean,
        reduction_pct: (mean / hmean - 1.0) * 100.0,
        bore_radius_mm: [g1.bore_radius * 1e3, g2.bore_radius * 1e3],
        mesh_period_deg: t.to_degrees(),
        warnings,
        angle_deg: angle.iter().map(|a| a.to_degrees()).collect(),
        stiffness_n_per_m: k,
    })
}

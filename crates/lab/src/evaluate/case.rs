//! One crack case of an evaluation as its JSON reports it ([`Case`]): the delay, the
//! severity against the truth, the decision statistics' peaks. Its own file so that the
//! evaluation (`mod.rs`) and the severity summary (`severity.rs`) share it without
//! importing each other.

use serde::Serialize;

/// One crack case.
#[derive(Debug, Clone, Serialize)]
pub struct Case {
    pub depth_mm: f64,
    pub detected: bool,
    pub delay_revolutions: Option<f64>,
    pub danger_delay_revolutions: Option<f64>,
    pub estimated_depth_mm: Option<f64>,
    pub depth_range_mm: Option<[f64; 2]>,
    /// Whether the reported range holds the true depth (None: no range reported).
    pub range_holds_truth: Option<bool>,
    /// The cracked tooth's loss of mesh stiffness (%) the judge reports and its range
    /// (of the same revolution as the depth), the true crack's loss
    /// ([`super::severity::true_loss_pct`]), and whether the range holds it.
    pub stiffness_loss_pct: Option<f64>,
    pub stiffness_loss_range_pct: Option<[f64; 2]>,
    pub true_stiffness_loss_pct: Option<f64>,
    pub loss_range_holds_truth: Option<bool>,
    pub false_alarms_before_onset: usize,
    pub peak_z: PeakZ,
    /// The crack's mean per-revolution shift of the matched output at its lag (null σ),
    /// measured from the onset on (the sequential decision only).
    pub shift_sigma: Option<f64>,
    /// Lorden's lower bound on the mean delay at the configured false-alarm rate for
    /// that shift (revolutions), and the measured delay over it.
    pub bound_revolutions: Option<f64>,
    pub delay_over_bound: Option<f64>,
}

/// Largest decision statistics (σ) before and after the onset (the method's
/// statistics, [`Method::statistics`]).
#[derive(Debug, Clone, Serialize)]
pub struct PeakZ {
    pub names: &'static [&'static str],
    pub before_onset: Vec<f64>,
    pub after_onset: Vec<f64>,
}

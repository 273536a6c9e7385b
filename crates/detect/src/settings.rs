//! `[detector]`: the detector daemon's settings (channel, baseline, thresholds,
//! persistence, hysteresis, deadlines). Documented defaults live in config/gearbox.toml.

use serde::Deserialize;

/// `[detector] channel` naming every channel of the gearbox, each judged on its own.
pub const ALL_CHANNELS: &str = "all";

/// `[detector]` of the configuration file.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DetectorConfig {
    /// The per-revolution judgement: "model" (model residual, crack signature,
    /// severity) or "classic" (model-free TSA indicators, no severity).
    #[serde(default)]
    pub method: super::method::Method,
    /// Monitored channel name; "" = the channel the frame header names as measurement;
    /// "all" = every channel of the gearbox, each judged on its own (its own reference,
    /// baseline and state; alarm lines and trend records name it).
    pub channel: String,
    /// Speeds the healthy model is trusted for (driving shaft, rpm); outside: NOT_OK.
    pub speed_range_rpm: [f64; 2],
    /// A reported speed this far (%) from the reference's sustained over two frames
    /// means a new operating point: a new reference is prepared and learnt.
    pub speed_tolerance_pct: f64,
    /// The same for the load torque (%).
    pub load_tolerance_pct: f64,
    /// Driven-gear revolutions averaged into the healthy residual's repeatable part
    /// (rounded up to whole hunting cycles).
    pub template_revolutions: usize,
    /// Revolutions of indicator statistics after the template (thresholds).
    pub stats_revolutions: usize,
    /// Revolutions in the fast and slow synchronous averages of the residual.
    pub fast_average_revolutions: usize,
    pub slow_average_revolutions: usize,
    /// Length of the sliding window of the peak-power indicator (tooth pitches).
    pub window_teeth: f64,
    /// The design point: false alarms per machine-year (at the operating point's speed)
    /// the model judge's sequential decision is set for; its thresholds, and the rate
    /// they imply, follow from it and the baseline's null model.
    #[serde(default = "one_per_year")]
    pub false_alarms_per_year: f64,
    /// At an operating point no stored baseline serves, the model judge judges after a
    /// few cycles with the template predicted there (`crate::predicted`) instead of
    /// learning first. On by default (a configuration without the key judges too):
    /// no false alarm at the healthy steps of the evaluation's plants, operating points
    /// and noise, nor of the 19/48 rig (docs/detector.md, "An operating point never
    /// learnt").
    #[serde(default = "yes")]
    pub judge_unseen_points: bool,
    /// The severity allows for the cracked tooth's own errors: the driven teeth's
    /// deviations identified from the learnt template say how much larger or smaller a
    /// crack shows on the tooth it is found on than on the model's ideal tooth
    /// (`crate::tooth_gain`). On by default; false reads the ideal tooth's sweeps as
    /// they are.
    #[serde(default = "yes")]
    pub severity_tooth_errors: bool,
    /// ALERT setpoint of the fast average's statistics: baseline mean + this many
    /// baseline σ (the classic judge, and model baselines saved without a null model).
    pub alert_sigma: f64,
    /// ALERT setpoint of the slow average's statistics (its null is narrower in the tail
    /// than the fast one's: see config/gearbox.toml).
    pub alert_sigma_slow: f64,
    /// Clear level (hysteresis): below mean + this many σ.
    pub clear_sigma: f64,
    /// Threshold floor: at least this much (%) above the baseline mean.
    pub floor_pct: f64,
    /// Persistence: raise when M of the last N revolutions exceed ([M, N]).
    pub persistence: [usize; 2],
    /// Consecutive revolutions below the clear level before the condition counts as gone.
    pub clear_revolutions: usize,
    /// DANGER when the estimated depth reaches this (mm), with the same persistence.
    pub danger_depth_mm: f64,
    /// No frame for this long (wall seconds): NOT_OK.
    pub frame_deadline_s: f64,
    /// Depths of the detector model's severity sweep (mm, ascending).
    pub severity_depths_mm: Vec<f64>,
    /// One trend record every this many revolutions (with --trend-log).
    pub trend_interval_revolutions: usize,
}

fn one_per_year() -> f64 {
    1.0
}

fn yes() -> bool {
    true
}

impl DetectorConfig {
    /// Value checks; returns the key (below `detector.`) and the reason.
    pub fn check(&self) -> Result<(), (String, String)> {
        let bad = |k: &str, r: String| Err((format!("detector.{k}"), r));
        let [lo, hi] = self.speed_range_rpm;
        if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo < hi) {
            return bad(
                "speed_range_rpm",
                format!("[{lo}, {hi}]: need 0 < low < high"),
            );
        }
        for (k, v) in [
            ("speed_tolerance_pct", self.speed_tolerance_pct),
            ("load_tolerance_pct", self.load_tolerance_pct),
            ("window_teeth", self.window_teeth),
            ("alert_sigma", self.alert_sigma),
            ("alert_sigma_slow", self.alert_sigma_slow),
            ("frame_deadline_s", self.frame_deadline_s),
            ("danger_depth_mm", self.danger_depth_mm),
            ("false_alarms_per_year", self.false_alarms_per_year),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(k, format!("{v}: must be a finite number > 0"));
            }
        }
        let lowest = self.alert_sigma.min(self.alert_sigma_slow);
        if !(self.clear_sigma.is_finite() && self.clear_sigma < lowest) {
            return bad(
                "clear_sigma",
                format!(
                    "{}: must be below alert_sigma and alert_sigma_slow ({lowest})",
                    self.clear_sigma
                ),
            );
        }
        if !(self.floor_pct.is_finite() && self.floor_pct >= 0.0) {
            return bad("floor_pct", format!("{}: must be >= 0", self.floor_pct));
        }
        for (k, v) in [
            ("template_revolutions", self.template_revolutions),
            ("stats_revolutions", self.stats_revolutions),
            ("fast_average_revolutions", self.fast_average_revolutions),
            ("clear_revolutions", self.clear_revolutions),
            (
                "trend_interval_revolutions",
                self.trend_interval_revolutions,
            ),
        ] {
            if v == 0 {
                return bad(k, "0: must be at least 1".into());
            }
        }
        if self.slow_average_revolutions < self.fast_average_revolutions {
            return bad(
                "slow_average_revolutions",
                format!(
                    "{}: must be >= fast_average_revolutions ({})",
                    self.slow_average_revolutions, self.fast_average_revolutions
                ),
            );
        }
        let [m, n] = self.persistence;
        if !(1 <= m && m <= n && n <= 64) {
            return bad("persistence", format!("[{m}, {n}]: need 1 <= M <= N <= 64"));
        }
        let d = &self.severity_depths_mm;
        if d.len() < 2
            || d.windows(2)
                .any(|w| w[0].partial_cmp(&w[1]) != Some(std::cmp::Ordering::Less))
            || d[0] <= 0.0
        {
            return bad(
                "severity_depths_mm",
                "need at least two positive depths in ascending order".into(),
            );
        }
        Ok(())
    }
}

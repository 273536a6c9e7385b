//! Which per-revolution judgement the detector runs (`[detector] method`, `--method`),
//! and what each reports as its decision statistics (names, z, setpoints), so that
//! evaluations and reports read either the same way. The judges themselves are
//! `model_judge.rs` and `classic_judge.rs` behind `judge.rs`'s trait.

use super::state::Indicators;

/// Which judgement the detector runs (`[detector] method`, `--method`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Model residual, learnt template, the model's crack signature, severity.
    #[default]
    Model,
    /// Model-free: TSA of the raw signal, FM4, NA4*, SER; no severity.
    Classic,
}

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Model => "model",
            Method::Classic => "classic",
        }
    }
}

impl Method {
    /// The decision statistics' names as evaluations report them (JSON keys).
    pub fn statistics(self) -> &'static [&'static str] {
        match self {
            Method::Model => &[
                "peak_power_fast",
                "peak_power_slow",
                "matched_fast",
                "matched_slow",
            ],
            Method::Classic => &[
                "peak_power_fast",
                "peak_power_slow",
                "fm4_slow",
                "na4_slow",
                "ser_slow",
            ],
        }
    }

    /// The decision statistics' z of a revolution's indicators, in the order of
    /// [`Method::statistics`] (unused places NaN).
    pub fn decision_z(self, i: &Indicators) -> [f64; 5] {
        match self {
            Method::Model => [
                i.z_fast,
                i.z_slow,
                i.z_matched_fast,
                i.z_matched_slow,
                f64::NAN,
            ],
            Method::Classic => [i.z_fast, i.z_slow, i.z_fm4, i.z_na4, i.z_ser],
        }
    }

    /// Which of them are of the slow average (set by `alert_sigma_slow`), same order.
    pub fn slow(self) -> &'static [bool] {
        match self {
            Method::Model => &[false, true, false, true],
            Method::Classic => &[false, true, true, true, true],
        }
    }

    /// Their ALERT setpoints (σ), same order, from `alert_sigma` (`f`) and
    /// `alert_sigma_slow` (`s`).
    pub fn setpoints_sigma(self, f: f64, s: f64) -> [f64; 5] {
        match self {
            Method::Model => [f, s, f, s, f64::NAN],
            Method::Classic => [f, s, s, s, s],
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "model" => Ok(Method::Model),
            "classic" => Ok(Method::Classic),
            _ => Err(format!("{s:?}: expected \"model\" or \"classic\"")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn methods_parse_and_print_their_names() {
        for m in [Method::Model, Method::Classic] {
            assert_eq!(m.as_str().parse::<Method>(), Ok(m));
        }
        assert!("tsa".parse::<Method>().unwrap_err().contains("tsa"));
    }
}

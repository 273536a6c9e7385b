//! Which per-revolution judgement the detector runs (`[detector] method`, `--method`),
//! and what each reports as its decision statistics (names, z, setpoints), so that
//! evaluations and reports read all of them the same way. The judges themselves are
//! `model_judge.rs` (the model and its two ablations), `tsa_judge.rs` (the fair
//! model-free competitors) and `classic_judge.rs` (the raw classic one) behind
//! `judge.rs`'s trait.

use super::state::Indicators;

/// Which judgement the detector runs (`[detector] method`, `--method`).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Model residual, learnt template, the model's crack signature, severity.
    #[default]
    Model,
    /// Model-free, as practitioners run it against a healthy baseline: TSA over whole
    /// hunting cycles minus the healthy TSA, its residual and difference signals, peak
    /// power, FM4, M6A, NA4*, NB4, SER and the energy operator, setpoints at the
    /// configured false-alarm rate; no severity.
    Classic,
    /// The raw classic judge: TSA of the raw signal over the fast and slow averages
    /// (not whole hunting cycles), no baseline subtraction, FM4, NA4*, SER and peak
    /// power at σ setpoints.
    ClassicRaw,
    /// Wang & Wong (2002): an autoregressive prediction-error filter fitted to the
    /// healthy TSA; the monitored TSA's prediction error's kurtosis and peak power.
    Ar,
    /// The fair classic judge plus the model's crack signature as a matched filter on
    /// its baseline-subtracted TSA residual.
    ClassicMatched,
    /// Ablation: the model judge with a unit impulse instead of the model's crack
    /// signature in the matched filter (no severity then).
    ModelGenericShape,
    /// Ablation: the model judge without its learnt template (the model residual as it
    /// comes, only order-filtered).
    ModelNoTemplate,
}

/// Every method, in the order `--method all` runs them.
pub const ALL_METHODS: [Method; 7] = [
    Method::Model,
    Method::Classic,
    Method::ClassicRaw,
    Method::Ar,
    Method::ClassicMatched,
    Method::ModelGenericShape,
    Method::ModelNoTemplate,
];

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Model => "model",
            Method::Classic => "classic",
            Method::ClassicRaw => "classic-raw",
            Method::Ar => "ar",
            Method::ClassicMatched => "classic-matched",
            Method::ModelGenericShape => "model-generic-shape",
            Method::ModelNoTemplate => "model-no-template",
        }
    }

    /// The model judge or one of its ablations (reads the model residual).
    pub fn is_model(self) -> bool {
        matches!(
            self,
            Method::Model | Method::ModelGenericShape | Method::ModelNoTemplate
        )
    }

    /// One of the judges on baseline-subtracted whole-hunting-cycle TSAs
    /// (`tsa_judge.rs`).
    pub fn is_tsa(self) -> bool {
        matches!(self, Method::Classic | Method::Ar | Method::ClassicMatched)
    }

    /// The decision statistics' names as evaluations report them (JSON keys).
    pub fn statistics(self) -> &'static [&'static str] {
        match self {
            Method::Model | Method::ModelGenericShape | Method::ModelNoTemplate => &[
                "peak_power_fast",
                "peak_power_slow",
                "matched_fast",
                "matched_slow",
            ],
            Method::ClassicRaw => &[
                "peak_power_fast",
                "peak_power_slow",
                "fm4_slow",
                "na4_slow",
                "ser_slow",
            ],
            // The TSA judges decide on their largest statistic relative to its setpoint
            // (all setpoints at the configured rate), reported as one ratio.
            Method::Classic | Method::Ar | Method::ClassicMatched => &["decision_ratio"],
        }
    }

    /// The decision statistics' z of a revolution's indicators, in the order of
    /// [`Method::statistics`] (unused places NaN).
    pub fn decision_z(self, i: &Indicators) -> [f64; 5] {
        let n = f64::NAN;
        match self {
            Method::Model | Method::ModelGenericShape | Method::ModelNoTemplate => {
                [i.z_fast, i.z_slow, i.z_matched_fast, i.z_matched_slow, n]
            }
            Method::ClassicRaw => [i.z_fast, i.z_slow, i.z_fm4, i.z_na4, i.z_ser],
            Method::Classic | Method::Ar | Method::ClassicMatched => [i.sequential, n, n, n, n],
        }
    }

    /// Which of them are of the slow average (set by `alert_sigma_slow`), same order.
    pub fn slow(self) -> &'static [bool] {
        match self {
            Method::Model | Method::ModelGenericShape | Method::ModelNoTemplate => {
                &[false, true, false, true]
            }
            Method::ClassicRaw => &[false, true, true, true, true],
            Method::Classic | Method::Ar | Method::ClassicMatched => &[false],
        }
    }

    /// Their ALERT setpoints (σ), same order, from `alert_sigma` (`f`) and
    /// `alert_sigma_slow` (`s`); the TSA judges' ratio has its setpoint at 1.
    pub fn setpoints_sigma(self, f: f64, s: f64) -> [f64; 5] {
        let n = f64::NAN;
        match self {
            Method::Model | Method::ModelGenericShape | Method::ModelNoTemplate => [f, s, f, s, n],
            Method::ClassicRaw => [f, s, s, s, s],
            Method::Classic | Method::Ar | Method::ClassicMatched => [1.0, n, n, n, n],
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
        ALL_METHODS
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = ALL_METHODS.iter().map(|m| m.as_str()).collect();
                format!("{s:?}: expected one of {}", names.join(", "))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn methods_parse_and_print_their_names() {
        for m in ALL_METHODS {
            assert_eq!(m.as_str().parse::<Method>(), Ok(m));
            // The config's spelling is the same as the CLI's.
            let toml = format!("m = {:?}", m.as_str());
            #[derive(serde::Deserialize)]
            struct T {
                m: Method,
            }
            assert_eq!(toml::from_str::<T>(&toml).unwrap().m, m);
        }
        assert!("tsa".parse::<Method>().unwrap_err().contains("tsa"));
    }
}

//! Monitor states and the records the monitor emits (state changes, trend records,
//! acknowledgements), serialised as the JSON lines of the alarm and trend logs. The same
//! types deserialise those lines: `gearctl`, the tests and other programs read them
//! through these structs, so a key renamed here is renamed everywhere.

pub use super::reason_code::ReasonCode;
use serde::{Deserialize, Deserializer, Serialize};

/// serde_json writes a non-finite f64 as `null`; this reads `null` back as NaN, so a
/// record with a not-yet-defined indicator (NaN) survives the round trip.
pub fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// As [`f64_or_nan`] for an optional pair (a depth range with a NaN bound).
pub fn pair_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 2]>, D::Error> {
    Ok(Option::<[Option<f64>; 2]>::deserialize(d)?
        .map(|[a, b]| [a.unwrap_or(f64::NAN), b.unwrap_or(f64::NAN)]))
}

/// Monitor state of one machine, ordered by severity for OK/ALERT/DANGER.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum State {
    #[serde(rename = "OK")]
    Ok,
    #[serde(rename = "ALERT")]
    Alert,
    #[serde(rename = "DANGER")]
    Danger,
    /// Bad or missing input, or no reference/baseline yet: no judgement possible.
    #[serde(rename = "NOT_OK")]
    NotOk,
}

impl State {
    /// The log's spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            State::Ok => "OK",
            State::Alert => "ALERT",
            State::Danger => "DANGER",
            State::NotOk => "NOT_OK",
        }
    }

    /// Wire code (alarm service): 0 OK, 1 ALERT, 2 DANGER, 3 NOT_OK.
    pub fn code(self) -> u32 {
        self as u32
    }

    /// From the wire code.
    pub fn from_code(c: u32) -> Option<Self> {
        [State::Ok, State::Alert, State::Danger, State::NotOk]
            .get(c as usize)
            .copied()
    }
}

/// Indicator values of the latest judged revolution. Power values are in (m/s²)².
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Indicators {
    /// Driven-gear revolution number.
    pub revolution: i64,
    /// Original signal, one revolution (eqs. 30–31) and change vs baseline (eq. 32, %).
    #[serde(deserialize_with = "f64_or_nan")]
    pub rms: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub kurtosis: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub rms_change_pct: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub kurtosis_change_pct: f64,
    /// Model residual minus its learnt repeatable part, one revolution.
    #[serde(deserialize_with = "f64_or_nan")]
    pub residual_rms: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub residual_kurtosis: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub residual_rms_change_pct: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub residual_kurtosis_change_pct: f64,
    /// Synchronous averages of that residual (fast, slow) with shaft and mesh orders
    /// removed: RMS, kurtosis, and peak power over a window of a few teeth.
    #[serde(deserialize_with = "f64_or_nan")]
    pub tsa_residual_rms: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub tsa_residual_kurtosis: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub peak_power_fast: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub peak_power_slow: f64,
    /// Their distance from the baseline in baseline σ (decision statistics).
    #[serde(deserialize_with = "f64_or_nan")]
    pub z_fast: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub z_slow: f64,
    /// Whitened matched filter (the model's crack signature, best lag, orders weighted by
    /// the inverse null power: dimensionless) on both averages, and its distance from the
    /// baseline in σ (decision statistics). The plain filter's m/s² amplitude is what the
    /// depth estimate inverts.
    #[serde(deserialize_with = "f64_or_nan")]
    pub matched_fast: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub matched_slow: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub z_matched_fast: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub z_matched_slow: f64,
    /// Classic, model-free view on the TSA of the raw signal: crest factor, FM4 of the
    /// difference signal, NA4* and sideband energy ratio of the residual.
    #[serde(deserialize_with = "f64_or_nan")]
    pub crest_factor: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub fm4: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub na4: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub sideband_energy_ratio: f64,
    /// The classic judge's decision statistics on the slow TSA (`[detector] method =
    /// "classic"`): FM4, NA4* and SER in baseline σ; NaN (null) for the model judge.
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub z_fm4: f64,
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub z_na4: f64,
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub z_ser: f64,
    /// The fair classic judge's further statistics on the slow TSA minus the healthy
    /// one: M6A of the difference signal, NB4* of the mesh band's envelope, the energy
    /// operator's kurtosis of the residual, and their z; NaN (null) for other judges.
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub m6a: f64,
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub nb4: f64,
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub energy_operator: f64,
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub z_m6a: f64,
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub z_nb4: f64,
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub z_energy_operator: f64,
    /// The decision relative to its threshold at the configured false-alarm rate (ALERT
    /// at 1): the model judge's sequential evidence (the largest CUSUM of the
    /// per-revolution matched output over its threshold), or a TSA judge's largest
    /// statistic's distance from its null mean over its setpoint's (classic,
    /// classic-matched, ar). NaN (null) for classic-raw and for model baselines without
    /// a null model.
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub sequential: f64,
    /// Severity: equivalent uniform crack depth (ν 45°, ψ 35°) and a ±2σ range; past the
    /// model sweep's end, the end (a lower bound) and a range up to the depth limit.
    pub estimated_depth_mm: Option<f64>,
    #[serde(deserialize_with = "pair_or_nan")]
    pub depth_range_mm: Option<[f64; 2]>,
    /// Severity as what the vibration sees: the cracked tooth's loss of mesh stiffness
    /// (% of a healthy pair's, integrated over its contact) at the assumed geometry,
    /// and its ±2σ range over the crack geometries of the depth range (narrower than
    /// the depth's: geometries that give the same signature take about the same
    /// stiffness). Absent in lines of older versions.
    #[serde(default)]
    pub stiffness_loss_pct: Option<f64>,
    #[serde(default, deserialize_with = "pair_or_nan")]
    pub stiffness_loss_range_pct: Option<[f64; 2]>,
    /// The driven-gear tooth (the model's numbering, 0 at the key's mark) the crack's
    /// signature peaks on, and the factor its own and its neighbours' errors, identified
    /// from the learnt template, make a crack there show by against the ideal tooth: the
    /// severity reads the amplitude divided by it (`[detector] severity_tooth_errors`;
    /// `crate::tooth_gain`). Absent without a measurable crack.
    #[serde(default)]
    pub cracked_tooth: Option<usize>,
    #[serde(default)]
    pub tooth_gain: Option<f64>,
}

fn nan() -> f64 {
    f64::NAN
}

impl Indicators {
    /// Every value NaN and no severity: what a judge has not computed stays visibly
    /// missing (null in JSON) instead of reading as 0.
    pub fn not_available() -> Self {
        let n = f64::NAN;
        Indicators {
            revolution: 0,
            rms: n,
            kurtosis: n,
            rms_change_pct: n,
            kurtosis_change_pct: n,
            residual_rms: n,
            residual_kurtosis: n,
            residual_rms_change_pct: n,
            residual_kurtosis_change_pct: n,
            tsa_residual_rms: n,
            tsa_residual_kurtosis: n,
            peak_power_fast: n,
            peak_power_slow: n,
            z_fast: n,
            z_slow: n,
            matched_fast: n,
            matched_slow: n,
            z_matched_fast: n,
            z_matched_slow: n,
            crest_factor: n,
            fm4: n,
            na4: n,
            sideband_energy_ratio: n,
            z_fm4: n,
            z_na4: n,
            z_ser: n,
            m6a: n,
            nb4: n,
            energy_operator: n,
            z_m6a: n,
            z_nb4: n,
            z_energy_operator: n,
            sequential: n,
            estimated_depth_mm: None,
            depth_range_mm: None,
            stiffness_loss_pct: None,
            stiffness_loss_range_pct: None,
            cracked_tooth: None,
            tooth_gain: None,
        }
    }
}

/// Setpoints that decide the state (peak power in (m/s²)², whitened matched filter
/// dimensionless).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    #[serde(deserialize_with = "f64_or_nan")]
    pub alert_fast: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub alert_slow: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub clear_fast: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub clear_slow: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub alert_matched_fast: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub alert_matched_slow: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub clear_matched_fast: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub clear_matched_slow: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub danger_depth_mm: f64,
    /// The sequential decision's thresholds (nats of log-likelihood ratio, one per
    /// design shift of `detect::sequential::SHIFTS`; null for a shift left out); None
    /// when the fixed averages' setpoints decide.
    #[serde(default)]
    pub sequential_nats: Option<[Option<f64>; 4]>,
}

/// What an alarm-log line records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The state changed (`previous_state` → `state`).
    StateChange,
    /// An operator acknowledged the latched alarms (the state may stay).
    Acknowledge,
}

/// One line of the alarm log: a state change (or an acknowledgement).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateChange {
    pub time: String,
    pub machine: String,
    /// The judged channel, when the machine's channels are judged each on its own
    /// (`[detector] channel = "all"`); absent when one channel is judged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<String>,
    /// `state_change` or `acknowledge`.
    pub event: EventKind,
    pub state: State,
    pub previous_state: State,
    /// Why, for people.
    pub reason: String,
    /// Why, for programs (absent in lines of older versions).
    #[serde(default)]
    pub reason_code: ReasonCode,
    pub sequence: u64,
    pub sample_index: u64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub speed_rpm: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub load_nm: f64,
    pub estimated_depth_mm: Option<f64>,
    #[serde(deserialize_with = "pair_or_nan")]
    pub depth_range_mm: Option<[f64; 2]>,
    /// The cracked tooth's loss of mesh stiffness (%) and its range ([`Indicators`]).
    #[serde(default)]
    pub stiffness_loss_pct: Option<f64>,
    #[serde(default, deserialize_with = "pair_or_nan")]
    pub stiffness_loss_range_pct: Option<[f64; 2]>,
    pub indicators: Indicators,
    pub thresholds: Thresholds,
}

impl StateChange {
    /// One alarm line for people.
    pub fn summary(&self) -> String {
        let c = self;
        let depth = c
            .estimated_depth_mm
            .map(|q| {
                let [lo, hi] = c.depth_range_mm.unwrap_or([f64::NAN; 2]);
                format!(", estimated depth {q:.2} mm ({lo:.2}..{hi:.2})")
            })
            .unwrap_or_default();
        let loss = c
            .stiffness_loss_pct
            .map(|l| {
                let [lo, hi] = c.stiffness_loss_range_pct.unwrap_or([f64::NAN; 2]);
                format!(", tooth stiffness loss {l:.1} % ({lo:.1}..{hi:.1})")
            })
            .unwrap_or_default();
        let event = match c.event {
            EventKind::StateChange => "state_change",
            EventKind::Acknowledge => "acknowledge",
        };
        let who = match &c.channel {
            Some(ch) => format!("{} [{ch}]", c.machine),
            None => c.machine.clone(),
        };
        format!(
            "{} {who} {event} {} -> {}: {}{depth}{loss} (frame {}, sample {})",
            c.time,
            c.previous_state.as_str(),
            c.state.as_str(),
            c.reason,
            c.sequence,
            c.sample_index
        )
    }
}

/// What the monitor takes from a frame: the measurement channel and the header fields a
/// real acquisition system has (no ground truth).
#[derive(Debug, Clone, Copy)]
pub struct FrameIn<'a> {
    pub sequence: u64,
    pub first_sample: u64,
    pub sample_rate_hz: f64,
    pub speed_rpm: f64,
    pub load_nm: f64,
    pub angle_driving_rad: f64,
    pub angle_driven_rad: f64,
    /// False when the angles do not tell which revolution of the hunting cycle the
    /// driven gear is in (they come from its key phasor alone): the monitor then finds
    /// it by matching revolutions to its template, after every interruption.
    pub hunting_known: bool,
    pub samples: &'a [f32],
}

/// Per-machine status for status queries.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Status {
    pub machine: String,
    /// The judged channel, when the machine's channels are judged each on its own
    /// (`[detector] channel = "all"`); absent when one channel is judged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<String>,
    pub state: State,
    /// When the detector entered `state` (RFC 3339; absent in replies of older versions).
    #[serde(default)]
    pub since: Option<String>,
    /// Why the detector is in `state`, for people.
    pub reason: String,
    /// Why, for programs (absent in replies of older versions).
    #[serde(default)]
    pub reason_code: ReasonCode,
    pub baseline_ready: bool,
    pub frames_processed: u64,
    pub gaps_seen: u64,
    pub revolutions: u64,
    pub reference_speed_rpm: Option<f64>,
    pub indicators: Indicators,
    pub acknowledged: bool,
    /// The false alarms per machine-year the decision is set for and what its
    /// thresholds imply for the baseline in use (absent while learning, for the classic
    /// judge, and in replies of older versions).
    #[serde(default)]
    pub false_alarm_rate: Option<super::sequential::RateReport>,
}

/// One line of the trend log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trend {
    pub time: String,
    pub machine: String,
    /// The judged channel, when the machine's channels are judged each on its own
    /// (`[detector] channel = "all"`); absent when one channel is judged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<String>,
    pub state: State,
    pub sequence: u64,
    pub indicators: Indicators,
}

/// What the monitor reports to its owner.
#[derive(Debug, Clone)]
pub enum Event {
    Change(Box<StateChange>),
    Trend(Box<Trend>),
}

/// Where the monitor's record times come from: given the sample index of the latest
/// frame and the sample rate, an RFC 3339 time. The monitor reads no clock itself; its
/// owner passes one (the daemon, the wall clock: `gearwatch_ipc::wall_clock`).
pub type Clock = fn(sample_index: u64, sample_rate_hz: f64) -> String;

/// The default [`Clock`]: the stream's own time, as if it had started at the UNIX epoch
/// (`1970-01-01T00:00:12.345Z` is 12.345 s of signal). Offline runs reproduce bit for
/// bit with it.
pub fn stream_clock(sample_index: u64, sample_rate_hz: f64) -> String {
    let s = if sample_rate_hz > 0.0 {
        sample_index as f64 / sample_rate_hz
    } else {
        0.0
    };
    let t = std::time::UNIX_EPOCH + std::time::Duration::from_secs_f64(s.max(0.0));
    humantime::format_rfc3339_millis(t).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The alarm line keeps the keys other programs read, spells states and events as
    /// the log does, and reads back into the same record.
    #[test]
    fn an_alarm_line_keeps_its_keys_and_round_trips() {
        let c = StateChange {
            time: "2026-12-16T00:00:00.000Z".into(),
            machine: "m".into(),
            channel: None,
            event: EventKind::StateChange,
            state: State::Alert,
            previous_state: State::Ok,
            reason: "r".into(),
            reason_code: ReasonCode::Alert,
            sequence: 3,
            sample_index: 4096,
            speed_rpm: 1000.0,
            load_nm: 50.0,
            estimated_depth_mm: Some(1.3),
            depth_range_mm: Some([1.1, 1.5]),
            stiffness_loss_pct: None,
            stiffness_loss_range_pct: None,
            indicators: Indicators {
                kurtosis: f64::NAN,
                ..Indicators::default()
            },
            thresholds: Thresholds::default(),
        };
        let line = serde_json::to_string(&c).unwrap();
        // NaN goes out as null and comes back as NaN (PartialEq would fail on NaN, so
        // compare the JSON).
        let back: StateChange = serde_json::from_str(&line).unwrap();
        assert!(back.indicators.kurtosis.is_nan());
        assert_eq!(serde_json::to_string(&back).unwrap(), line);
        let j: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(j["event"], "state_change");
        assert_eq!(
            (j["state"].as_str(), j["previous_state"].as_str()),
            (Some("ALERT"), Some("OK"))
        );
        assert_eq!(j["depth_range_mm"], serde_json::json!([1.1, 1.5]));
        assert_eq!(j["reason_code"], "alert");
        // A line of an older version, without the code, still reads.
        let mut old = j.clone();
        old.as_object_mut().unwrap().remove("reason_code");
        let old: StateChange = serde_json::from_value(old).unwrap();
        assert_eq!(old.reason_code, ReasonCode::WaitingForFrames);
        for k in [
            "time",
            "machine",
            "reason",
            "reason_code",
            "sequence",
            "sample_index",
            "indicators",
            "thresholds",
        ] {
            assert!(j.get(k).is_some(), "{k}");
        }
        assert_eq!(State::from_code(State::NotOk.code()), Some(State::NotOk));
        assert_eq!(State::from_code(4), None);
    }

    /// Each code is spelt on the wire as `as_str` says, and the reasons map onto them.
    #[test]
    fn reason_codes_are_spelt_as_documented() {
        use crate::latch::{AlarmCause, Reason};
        let all = [
            ReasonCode::WaitingForFrames,
            ReasonCode::NoFrames,
            ReasonCode::ServicesLost,
            ReasonCode::MalformedFrame,
            ReasonCode::SpeedOutOfRange,
            ReasonCode::PreparingReference,
            ReasonCode::Learning,
            ReasonCode::Resynchronising,
            ReasonCode::SuspectBaseline,
            ReasonCode::NoCrackIndication,
            ReasonCode::Danger,
            ReasonCode::Alert,
            ReasonCode::AlarmCleared,
            ReasonCode::Acknowledged,
        ];
        for c in all {
            assert_eq!(serde_json::to_value(c).unwrap(), c.as_str());
        }
        let danger = AlarmCause::Danger {
            depth_mm: 2.6,
            setpoint_mm: 2.5,
            count: 3,
            of: 5,
        };
        let alarm = |cleared| Reason::Alarm {
            cause: danger,
            cleared,
        };
        assert_eq!(alarm(false).code(), ReasonCode::Danger);
        assert_eq!(alarm(true).code(), ReasonCode::AlarmCleared);
        assert_eq!(
            Reason::NoFrames { deadline_s: 1.0 }.code().as_str(),
            "no_frames"
        );
    }
}

//! The JSON that crosses hosts: the trend record (from the detector's fixed-size
//! [`TrendRecord`]), the machine's state record, the bridge's stamp on every record, and
//! the fleet view's entry (`gearctl fleet --json`: keep its key names, other tools read
//! them).

use super::MachineKey;
use gearwatch_detect::State;
use gearwatch_detect::state::{f64_or_nan, pair_or_nan};
use gearwatch_ipc::trend::TrendRecord;
use serde::{Deserialize, Serialize};

/// The wall clock in nanoseconds since the Unix epoch (0 before it): the time base of
/// records that cross hosts (`unix_ns` of a trend record, `sent_unix_ns` of a batch).
pub fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Adds the bridge's stamp to a record object: where it comes from and its place in the
/// machine's sequence of records of this kind.
pub fn stamp(
    mut v: serde_json::Value,
    key: &MachineKey,
    bridge_id: &str,
    seq: u64,
) -> serde_json::Value {
    if let Some(o) = v.as_object_mut() {
        o.insert("site".into(), key.site.clone().into());
        o.insert("host".into(), key.host.clone().into());
        o.insert("bridge_id".into(), bridge_id.into());
        o.insert("bridge_seq".into(), seq.into());
    }
    v
}

/// `record`'s JSON with the bridge's stamp, serialised in one pass (the trend path: one
/// per revolution per machine).
pub fn stamped_text<T: Serialize>(
    record: &T,
    key: &MachineKey,
    bridge_id: &str,
    seq: u64,
) -> String {
    #[derive(Serialize)]
    struct Stamped<'a, T: Serialize> {
        #[serde(flatten)]
        record: &'a T,
        site: &'a str,
        host: &'a str,
        bridge_id: &'a str,
        bridge_seq: u64,
    }
    // cannot fail: records are structs of numbers, strings and options.
    serde_json::to_string(&Stamped {
        record,
        site: &key.site,
        host: &key.host,
        bridge_id,
        bridge_seq: seq,
    })
    .unwrap_or_default()
}

/// The bridge's stamp read back from a record.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct Stamp {
    pub bridge_id: String,
    pub bridge_seq: u64,
}

/// One judged revolution, as the fleet sees it. NaN goes out as null.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrendJson {
    pub time: String,
    /// The same instant in nanoseconds since the Unix epoch (latency measurements).
    pub unix_ns: u64,
    pub machine: String,
    pub revolution: u64,
    pub frame_sequence: u64,
    pub state: State,
    #[serde(deserialize_with = "f64_or_nan")]
    pub speed_rpm: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub load_nm: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub rms: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub kurtosis: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub residual_rms: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub residual_kurtosis: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub z_fast: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub z_slow: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub z_matched_fast: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub z_matched_slow: f64,
    pub estimated_depth_mm: Option<f64>,
    #[serde(deserialize_with = "pair_or_nan")]
    pub depth_range_mm: Option<[f64; 2]>,
    /// The decision relative to its ALERT threshold (ALERT at 1); null where the judge
    /// has none (records of older versions too).
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub sequential: f64,
    /// The cracked tooth's loss of mesh stiffness (%) and its range; absent in records
    /// of older versions.
    #[serde(default)]
    pub stiffness_loss_pct: Option<f64>,
    #[serde(default, deserialize_with = "pair_or_nan")]
    pub stiffness_loss_range_pct: Option<[f64; 2]>,
}

fn nan() -> f64 {
    f64::NAN
}

impl TrendJson {
    /// The JSON form of a detector's record for `machine`. `None` for a record whose
    /// state code no gearwatch state has (another version's record).
    pub fn of(machine: &str, r: &TrendRecord) -> Option<Self> {
        let time = std::time::UNIX_EPOCH + std::time::Duration::from_nanos(r.unix_ns);
        let finite = |x: f64| x.is_finite().then_some(x);
        Some(Self {
            time: humantime::format_rfc3339_millis(time).to_string(),
            unix_ns: r.unix_ns,
            machine: machine.into(),
            revolution: r.revolution,
            frame_sequence: r.frame_sequence,
            state: r.state()?,
            speed_rpm: r.speed_rpm,
            load_nm: r.load_nm,
            rms: r.rms,
            kurtosis: r.kurtosis,
            residual_rms: r.residual_rms,
            residual_kurtosis: r.residual_kurtosis,
            z_fast: r.z_fast,
            z_slow: r.z_slow,
            z_matched_fast: r.z_matched_fast,
            z_matched_slow: r.z_matched_slow,
            estimated_depth_mm: finite(r.estimated_depth_mm),
            depth_range_mm: (r.depth_low_mm.is_finite() && r.depth_high_mm.is_finite())
                .then_some([r.depth_low_mm, r.depth_high_mm]),
            sequential: r.sequential,
            stiffness_loss_pct: finite(r.stiffness_loss_pct),
            stiffness_loss_range_pct: (r.stiffness_loss_low_pct.is_finite()
                && r.stiffness_loss_high_pct.is_finite())
            .then_some([r.stiffness_loss_low_pct, r.stiffness_loss_high_pct]),
        })
    }
}

/// The latest alarm a machine raised (from its alarm line).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LastAlarm {
    pub time: String,
    pub state: State,
    pub previous_state: State,
    pub reason: String,
}

/// A machine's state as its bridge sees it: the detector's state and why, since when,
/// the severity, the latest alarm, and which daemons answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateRecord {
    pub machine: String,
    /// The detector's state; NOT_OK when no detector answers.
    pub state: State,
    pub since: Option<String>,
    pub reason: String,
    pub estimated_depth_mm: Option<f64>,
    pub depth_range_mm: Option<[f64; 2]>,
    pub last_alarm: Option<LastAlarm>,
    /// A detector answered the latest status request.
    pub detector: bool,
    /// A simulator serves the machine's frames.
    pub simulator: bool,
}

impl StateRecord {
    /// The same state as `other` for the fleet (what a change is published for).
    pub fn same_state(&self, other: &StateRecord) -> bool {
        self.state == other.state
            && self.since == other.since
            && self.detector == other.detector
            && self.simulator == other.simulator
            && self.last_alarm == other.last_alarm
    }
}

/// One machine in the fleet view (`gearctl fleet --json`'s `machines` entries; with
/// `--follow`, each line adds `event`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetEntry {
    pub site: String,
    pub host: String,
    pub machine: String,
    /// OK, ALERT, DANGER or NOT_OK.
    pub state: State,
    pub since: Option<String>,
    pub estimated_depth_mm: Option<f64>,
    pub last_alarm: Option<LastAlarm>,
    pub reachable: bool,
    /// Why the state is what it is (the detector's reason).
    pub reason: String,
    /// With `--follow`: state, alarm, reachable or unreachable.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub event: Option<String>,
}

impl FleetEntry {
    /// The entry of a machine from its state record.
    pub fn of(key: &MachineKey, s: &StateRecord, reachable: bool) -> Self {
        Self {
            site: key.site.clone(),
            host: key.host.clone(),
            machine: key.machine.clone(),
            state: s.state,
            since: s.since.clone(),
            estimated_depth_mm: s.estimated_depth_mm,
            last_alarm: s.last_alarm.clone(),
            reachable,
            reason: s.reason.clone(),
            event: None,
        }
    }

    /// The machine this entry is about.
    pub fn key(&self) -> MachineKey {
        MachineKey {
            site: self.site.clone(),
            host: self.host.clone(),
            machine: self.machine.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gearwatch_detect::Indicators;

    #[test]
    fn a_trend_record_becomes_json_with_nan_as_null_and_reads_back() {
        let ind = Indicators {
            rms: f64::NAN,
            z_fast: 3.5,
            estimated_depth_mm: Some(1.2),
            depth_range_mm: Some([1.0, 1.4]),
            ..Indicators::default()
        };
        let r = TrendRecord::of(7, 70, State::Alert, (1000.0, 50.0), &ind);
        let j = TrendJson::of("m", &r).unwrap();
        let text = serde_json::to_string(&j).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["state"], "ALERT");
        assert_eq!(v["z_fast"], 3.5);
        assert!(v["rms"].is_null(), "NaN goes out as null: {text}");
        assert_eq!(v["depth_range_mm"], serde_json::json!([1.0, 1.4]));
        let back: TrendJson = serde_json::from_str(&text).unwrap();
        assert_eq!(back.revolution, 7);
        assert!(back.rms.is_nan());
        let key = MachineKey::parse("s/h/m").unwrap();
        let stamped = stamp(v, &key, "b1", 9);
        let st: Stamp = serde_json::from_value(stamped.clone()).unwrap();
        assert_eq!((st.bridge_id.as_str(), st.bridge_seq), ("b1", 9));
        assert_eq!(stamped["site"], "s");
        // The one-pass form says the same.
        let text = stamped_text(&j, &key, "b1", 9);
        let one: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(one, stamped);
    }
}

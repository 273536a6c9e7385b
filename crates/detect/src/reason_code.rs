//! The codes of the reasons a monitor gives for its state ([`ReasonCode`]): what programs
//! match in the alarm log and the status (`reason_code`), beside the `reason` text for
//! people. Its own file, below both the latch (which maps each reason onto its code) and
//! the records (which carry it).

/// The code of a [`Reason`](crate::Reason): what programs match (the alarm log's and the status's
/// `reason_code`), while the `reason` text beside it is for people and may change.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum ReasonCode {
    /// No frame has arrived yet (also what a record of an older version reads as).
    #[default]
    WaitingForFrames,
    NoFrames,
    ServicesLost,
    MalformedFrame,
    SpeedOutOfRange,
    PreparingReference,
    Learning,
    Resynchronising,
    /// The baselines of two loads differ by a crack's signature.
    SuspectBaseline,
    NoCrackIndication,
    /// A latched DANGER: the depth estimate's lower end passed its setpoint.
    Danger,
    /// A latched ALERT: a decision statistic passed its setpoint.
    Alert,
    /// A latched alarm whose condition has cleared, awaiting acknowledgement.
    AlarmCleared,
    Acknowledged,
}

impl ReasonCode {
    /// The code as it is on the wire (`"no_crack_indication"`).
    pub fn as_str(self) -> &'static str {
        match self {
            ReasonCode::WaitingForFrames => "waiting_for_frames",
            ReasonCode::NoFrames => "no_frames",
            ReasonCode::ServicesLost => "services_lost",
            ReasonCode::MalformedFrame => "malformed_frame",
            ReasonCode::SpeedOutOfRange => "speed_out_of_range",
            ReasonCode::PreparingReference => "preparing_reference",
            ReasonCode::Learning => "learning",
            ReasonCode::Resynchronising => "resynchronising",
            ReasonCode::SuspectBaseline => "suspect_baseline",
            ReasonCode::NoCrackIndication => "no_crack_indication",
            ReasonCode::Danger => "danger",
            ReasonCode::Alert => "alert",
            ReasonCode::AlarmCleared => "alarm_cleared",
            ReasonCode::Acknowledged => "acknowledged",
        }
    }
}

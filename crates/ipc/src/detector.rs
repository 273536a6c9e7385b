//! The detector's services: `gearwatch/<m>/detector` (request-response: status, acknowledge)
//! and `gearwatch/<m>/alarms` (publish-subscribe: one message per state change, carrying
//! the alarm log's JSON line, with a history so a late `gearctl alarms` sees recent ones).

use super::errors::{OpenError, OpenKind};
use super::{IpcError, service_name};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::server::ServerCreateError;
use std::time::{Duration, Instant};

/// Request kinds.
pub mod kind {
    pub const STATUS: u32 = 0;
    pub const ACK: u32 = 1;
}

/// Bytes of JSON a reply or alarm message carries.
pub const JSON_BYTES: usize = 8192;

#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("gearwatch::DetectorRequest/1")]
pub struct DetectorRequest {
    pub kind: u32,
    pub reserved: u32,
}

/// A reply or an alarm: a status code and a JSON document.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("gearwatch::DetectorJson/1")]
pub struct JsonMessage {
    pub ok: u32,
    pub len: u32,
    pub json: [u8; JSON_BYTES],
}

impl Default for JsonMessage {
    fn default() -> Self {
        Self {
            ok: 0,
            len: 0,
            json: [0; JSON_BYTES],
        }
    }
}

impl JsonMessage {
    /// A message carrying `text`; refused (not truncated: a cut JSON document is not
    /// JSON) when it does not fit in [`JSON_BYTES`].
    pub fn new(ok: bool, text: &str) -> Result<Self, IpcError> {
        if text.len() > JSON_BYTES {
            return Err(IpcError::TooLong {
                what: "a detector message".into(),
                len: text.len(),
                max: JSON_BYTES,
            });
        }
        let mut m = Self {
            ok: ok as u32,
            ..Default::default()
        };
        m.json[..text.len()].copy_from_slice(text.as_bytes());
        m.len = text.len() as u32;
        Ok(m)
    }

    /// A message carrying `value` as JSON.
    pub fn of<T: serde::Serialize>(ok: bool, value: &T) -> Result<Self, IpcError> {
        let text = serde_json::to_string(value)
            .map_err(|e| IpcError::failed("serialising a detector message", e))?;
        Self::new(ok, &text)
    }

    /// The message's JSON as `T`.
    pub fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, serde_json::Error> {
        serde_json::from_str(self.text())
    }

    pub fn text(&self) -> &str {
        std::str::from_utf8(&self.json[..(self.len as usize).min(JSON_BYTES)]).unwrap_or("")
    }
}

pub fn detector_service(machine: &str) -> String {
    format!("gearwatch/{machine}/detector")
}

pub fn alarm_service(machine: &str) -> String {
    format!("gearwatch/{machine}/alarms")
}

/// Alarm messages kept for late subscribers.
pub const ALARM_HISTORY: usize = 32;

type Rr = iceoryx2::service::port_factory::request_response::PortFactory<
    ipc::Service,
    DetectorRequest,
    (),
    JsonMessage,
    (),
>;

fn rr(node: &Node<ipc::Service>, machine: &str) -> Result<Rr, IpcError> {
    let name = detector_service(machine);
    node.service_builder(&service_name(&name)?)
        .request_response::<DetectorRequest, JsonMessage>()
        .max_servers(1)
        .max_clients(16)
        .open_or_create()
        .map_err(|e| e.into_ipc(&name))
}

/// The detector's status/ack server for `machine`. Fails if another detector serves it.
pub fn server(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<Server<ipc::Service, DetectorRequest, (), JsonMessage, ()>, IpcError> {
    rr(node, machine)?
        .server_builder()
        .create()
        .map_err(|e| match e {
            ServerCreateError::ExceedsMaxSupportedServers => IpcError::Occupied {
                who: "detector",
                role: "serves",
                service: detector_service(machine),
            },
            e => IpcError::failed(format!("serving {}", detector_service(machine)), e),
        })
}

fn alarm_port_factory(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, JsonMessage, ()>,
    IpcError,
> {
    let name = alarm_service(machine);
    node.service_builder(&service_name(&name)?)
        .publish_subscribe::<JsonMessage>()
        .history_size(ALARM_HISTORY)
        .subscriber_max_buffer_size(ALARM_HISTORY)
        .max_publishers(1)
        .max_subscribers(16)
        .open_or_create()
        .map_err(|e| e.into_ipc(&name))
}

/// The alarm publisher of `machine`.
pub fn alarm_publisher(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<Publisher<ipc::Service, JsonMessage, ()>, IpcError> {
    alarm_port_factory(node, machine)?
        .publisher_builder()
        .create()
        .map_err(|e| IpcError::failed(format!("publishing on {}", alarm_service(machine)), e))
}

/// A subscriber to `machine`'s alarms (history included).
pub fn alarm_subscriber(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<Subscriber<ipc::Service, JsonMessage, ()>, IpcError> {
    alarm_port_factory(node, machine)?
        .subscriber_builder()
        .buffer_size(ALARM_HISTORY)
        .create()
        .map_err(|e| IpcError::failed(format!("subscribing to {}", alarm_service(machine)), e))
}

/// Sends one request to the detector of `machine` and waits for the reply (and, within
/// `timeout`, for the service to appear).
pub fn request(
    node: &Node<ipc::Service>,
    machine: &str,
    req: DetectorRequest,
    timeout: Duration,
) -> Result<JsonMessage, IpcError> {
    request_with(node, machine, req, timeout, timeout)
}

/// As [`request`], but waits at most `open_wait` for the service to exist (zero: only
/// ask a detector that is already there).
pub fn request_with(
    node: &Node<ipc::Service>,
    machine: &str,
    req: DetectorRequest,
    open_wait: Duration,
    timeout: Duration,
) -> Result<JsonMessage, IpcError> {
    let t0 = Instant::now();
    let name = detector_service(machine);
    let sname = service_name(&name)?;
    let svc = loop {
        match node
            .service_builder(&sname)
            .request_response::<DetectorRequest, JsonMessage>()
            .open()
        {
            Ok(s) => break s,
            Err(e) if e.kind() == OpenKind::Missing && t0.elapsed() < open_wait => {
                std::thread::sleep(Duration::from_millis(50))
            }
            Err(e) => return Err(e.into_ipc(&name)),
        }
    };
    super::round_trip(&svc, req, "the detector", t0 + timeout)?.ok_or_else(|| IpcError::Timeout {
        what: format!("the detector of machine {machine:?}"),
        seconds: timeout.as_secs_f64(),
    })
}

/// Processing time of one frame in the detector (µs): the latest and the largest.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Latency {
    #[serde(deserialize_with = "gearwatch_detect::state::f64_or_nan")]
    pub last: f64,
    #[serde(deserialize_with = "gearwatch_detect::state::f64_or_nan")]
    pub max: f64,
}

/// Where the baseline in use came from, as a code (`baseline_origin_code`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaselineOrigin {
    /// Read from the `--baseline` file: judged at once, not relearnt.
    LoadedFromFile,
    /// Learnt by this process (and saved, if a file is given).
    LearntThisRun,
    /// Being learnt: no stored baseline serves this operating point.
    Learning,
    /// Being learnt by the classic judge, which learns at every operating point.
    LearningClassic,
    /// No stored baseline serves this point: judged with the template the model
    /// predicts here from the nearest stored one (after a few cycles' calibration),
    /// this point's own being learnt meanwhile and taken over once it agrees.
    Predicted,
}

/// What comparing the baselines of two loads found, as a code (`baseline_check_code`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaselineCheck {
    /// No two baselines of this speed with loads far enough apart yet.
    NotChecked,
    /// The two loads' baselines agree: no crack was learnt as healthy.
    Agree,
    /// They differ by a crack's signature: a crack was probably present while learning.
    CrackSignature,
}

/// The detector's reply to a status request (and to an acknowledgement): the monitor's
/// status and the frame path's counters. `gearctl` reads it through this struct.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DetectorStatus {
    #[serde(flatten)]
    pub monitor: gearwatch_detect::Status,
    pub processing_latency_us: Latency,
    /// Frames missing from the sequence (lost before the detector read them).
    pub frames_lost: u64,
    /// Frames refused (wrong format version or size).
    pub frames_rejected: u64,
    /// Age of the latest frame when its processing ended: send (CLOCK_MONOTONIC) to
    /// decision (µs).
    #[serde(deserialize_with = "gearwatch_detect::state::f64_or_nan")]
    pub frame_to_decision_us: f64,
    /// Where the baseline in use came from: "loaded from PATH" (a restart with
    /// `--baseline` does not relearn from a possibly cracked gear), "learnt this run"
    /// (", saved to PATH"), or why a saved one was not used. `None` before any.
    #[serde(default)]
    pub baseline_origin: Option<String>,
    /// `baseline_origin` for programs (absent in replies of older versions).
    #[serde(default)]
    pub baseline_origin_code: Option<BaselineOrigin>,
    /// What comparing the baselines of two loads at this speed found: "not checked"
    /// (one load so far: a crack present while learning cannot be excluded yet), "the
    /// baselines ... agree", or "crack signature between ..." (`detect::cross_load`).
    #[serde(default)]
    pub baseline_check: Option<String>,
    /// `baseline_check` for programs (absent in replies of older versions).
    #[serde(default)]
    pub baseline_check_code: Option<BaselineCheck>,
    /// Why the alarm log cannot be written, while it cannot (the lines wait in memory
    /// and are published meanwhile).
    #[serde(default)]
    pub alarm_log_error: Option<String>,
    /// Alarm lines waiting for the log.
    #[serde(default)]
    pub alarm_lines_unwritten: u64,
    /// When the baseline in use was learnt (s since the Unix epoch); absent while
    /// learning, for baselines of files written by older versions, and in replies of
    /// older versions.
    #[serde(default)]
    pub baseline_learnt_unix_s: Option<f64>,
    /// Every judged channel, when the machine's channels are judged each on its own
    /// (`[detector] channel = "all"`); the fields above are then the channel in the
    /// worst state's (its name in `channel`), the frame counts the machine's. Empty
    /// (and absent) when one channel is judged.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub channels: Vec<ChannelStatus>,
}

/// One judged channel of a machine whose channels are judged each on its own.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChannelStatus {
    pub channel: String,
    pub state: gearwatch_detect::State,
    pub reason_code: gearwatch_detect::ReasonCode,
    pub revolutions: u64,
    pub estimated_depth_mm: Option<f64>,
    pub stiffness_loss_pct: Option<f64>,
    pub baseline_origin_code: Option<BaselineOrigin>,
}

impl DetectorStatus {
    /// The status of a detector that has processed no frame yet: the monitor's, with
    /// every counter at zero (stand-ins for a detector: the fleet's load generator,
    /// tests).
    pub fn fresh(monitor: gearwatch_detect::Status) -> Self {
        Self {
            monitor,
            processing_latency_us: Latency::default(),
            frames_lost: 0,
            frames_rejected: 0,
            frame_to_decision_us: 0.0,
            baseline_origin: None,
            baseline_origin_code: None,
            baseline_check: None,
            baseline_check_code: None,
            alarm_log_error: None,
            alarm_lines_unwritten: 0,
            baseline_learnt_unix_s: None,
            channels: Vec::new(),
        }
    }
}

/// The detector's reply to a request it refuses.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ErrorReply {
    pub error: String,
}

//! The detector's services: `gearwatch/<m>/detector` (request-response: status, acknowledge)
//! and `gearwatch/<m>/alarms` (publish-subscribe: one message per state change, carrying
//! the alarm log's JSON line, with a history so a late `gearctl alarms` sees recent ones).

use super::{IpcError, service_name};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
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
    /// A message carrying `text` (truncated at a char boundary if too long).
    pub fn new(ok: bool, text: &str) -> Self {
        let mut m = Self {
            ok: ok as u32,
            ..Default::default()
        };
        let mut n = text.len().min(JSON_BYTES);
        while !text.is_char_boundary(n) {
            n -= 1;
        }
        m.json[..n].copy_from_slice(&text.as_bytes()[..n]);
        m.len = n as u32;
        m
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

fn rr(node: &Node<ipc::Service>, machine: &str, create: bool) -> Result<Rr, IpcError> {
    let name = detector_service(machine);
    let b = node
        .service_builder(&service_name(&name)?)
        .request_response::<DetectorRequest, JsonMessage>()
        .max_servers(1)
        .max_clients(16);
    if create {
        b.open_or_create()
            .map_err(|e| IpcError::new(format!("opening {name}"), e))
    } else {
        node.service_builder(&service_name(&name)?)
            .request_response::<DetectorRequest, JsonMessage>()
            .open()
            .map_err(|e| IpcError::new(format!("no detector serves {name}"), e))
    }
}

/// The detector's status/ack server for `machine`. Fails if another detector serves it.
pub fn server(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<Server<ipc::Service, DetectorRequest, (), JsonMessage, ()>, IpcError> {
    rr(node, machine, true)?
        .server_builder()
        .create()
        .map_err(|e| {
            IpcError::new(
                format!(
                    "serving {} (is another detector watching this machine?)",
                    detector_service(machine)
                ),
                e,
            )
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
        .map_err(|e| IpcError::new(format!("opening {name}"), e))
}

/// The alarm publisher of `machine`.
pub fn alarm_publisher(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<Publisher<ipc::Service, JsonMessage, ()>, IpcError> {
    alarm_port_factory(node, machine)?
        .publisher_builder()
        .create()
        .map_err(|e| IpcError::new(format!("publishing on {}", alarm_service(machine)), e))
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
        .map_err(|e| IpcError::new(format!("subscribing to {}", alarm_service(machine)), e))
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
    let svc = loop {
        match rr(node, machine, false) {
            Ok(s) => break s,
            Err(_) if t0.elapsed() < open_wait => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => return Err(e),
        }
    };
    super::round_trip(&svc, req, "the detector", t0 + timeout)?.ok_or_else(|| {
        IpcError::new(
            format!("the detector of machine {machine:?} did not answer"),
            format!("within {} s", timeout.as_secs_f64()),
        )
    })
}

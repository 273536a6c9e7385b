//! `gearwatch/<m>/stamps`: per-frame timestamps a detector started with `--stamps`
//! publishes for latency benchmarks (`gearctl bench`). A fixed-size `#[repr(C)]` record
//! sent by copy through shared memory, so stamping allocates nothing and the figures do
//! not pass through a log or a socket.

use super::errors::OpenError;
use super::{IpcError, service_name};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// Stamps a slow reader may hold before it loses the oldest (a bench drains every
/// few milliseconds; frames come at most every few microseconds in a payload sweep).
pub const STAMP_BUFFER: usize = 4096;

/// One frame's instants on CLOCK_MONOTONIC (ns), as the detector saw them.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("gearwatch::FrameStamp/1")]
pub struct FrameStamp {
    /// The frame's sequence number.
    pub sequence: u64,
    /// The header's send time.
    pub send_ns: u64,
    /// When the detector had the frame in hand (the receive call returned).
    pub receive_ns: u64,
    /// When the detector's work on it had finished: the monitor's frame step and any
    /// revolution (decision) it completed.
    pub done_ns: u64,
    /// Revolutions judged while handling this frame (0 for most frames).
    pub revolutions: u32,
    /// 1 when the frame was rejected (wrong version or size), else 0.
    pub rejected: u32,
}

/// Service name of a machine's stamps.
pub fn stamps_service(machine: &str) -> String {
    format!("gearwatch/{machine}/stamps")
}

type Factory =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, FrameStamp, ()>;

fn factory(node: &Node<ipc::Service>, machine: &str) -> Result<Factory, IpcError> {
    let name = stamps_service(machine);
    node.service_builder(&service_name(&name)?)
        .publish_subscribe::<FrameStamp>()
        .max_publishers(1)
        .max_subscribers(4)
        .subscriber_max_buffer_size(STAMP_BUFFER)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| e.into_ipc(&name))
}

/// The detector's side.
pub fn stamp_publisher(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<Publisher<ipc::Service, FrameStamp, ()>, IpcError> {
    factory(node, machine)?
        .publisher_builder()
        .create()
        .map_err(|e| IpcError::failed(format!("publishing on {}", stamps_service(machine)), e))
}

/// The bench's side.
pub fn stamp_subscriber(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<Subscriber<ipc::Service, FrameStamp, ()>, IpcError> {
    factory(node, machine)?
        .subscriber_builder()
        .buffer_size(STAMP_BUFFER)
        .create()
        .map_err(|e| IpcError::failed(format!("subscribing to {}", stamps_service(machine)), e))
}

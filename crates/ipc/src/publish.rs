//! The simulator's side of `gearwatch/<m>/accel`: one publisher (a second simulator for
//! the same machine is refused), frames written in place into loaned shared memory.

use super::{FrameFactory, FrameHeader, IpcError, accel_event_service, accel_service};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::prelude::*;

/// Frames a slow subscriber may hold before it loses the oldest.
pub const SUBSCRIBER_BUFFER: usize = 16;
/// Most subscribers per machine (detectors, recorders, benchmarks).
pub const MAX_SUBSCRIBERS: usize = 16;

/// Publisher + notifier of one machine's frames.
pub struct FramePublisher {
    service: FrameFactory,
    publisher: Publisher<ipc::Service, [f32], FrameHeader>,
    notifier: Notifier<ipc::Service>,
    len: usize,
}

impl FramePublisher {
    /// Opens (or creates) the machine's services and becomes their only publisher.
    pub fn new(
        node: &Node<ipc::Service>,
        machine: &str,
        channels: usize,
        samples: usize,
    ) -> Result<Self, IpcError> {
        let name = accel_service(machine);
        let (svc, evs) = super::open_accel(node, machine)?;
        let len = channels * samples;
        let publisher = svc
            .publisher_builder()
            .initial_max_slice_len(len)
            .create()
            .map_err(|e| match e {
                PublisherCreateError::ExceedsMaxSupportedPublishers => IpcError::Occupied {
                    who: "simulator",
                    role: "publishes on",
                    service: name.clone(),
                },
                e => IpcError::failed(format!("creating the publisher of {name}"), e),
            })?;
        let ev = accel_event_service(machine);
        let notifier = evs
            .notifier_builder()
            .create()
            .map_err(|e| IpcError::failed(format!("notifier of {ev}"), e))?;
        Ok(Self {
            service: svc,
            publisher,
            notifier,
            len,
        })
    }

    /// Subscribers connected to the machine's frames now (a replay waits for its
    /// detector before its first frame).
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Loans a frame from shared memory, lets `fill` write the payload in place
    /// (channel-major, `channels × samples` values), then stamps the send time into the
    /// header and sends it: zero copy, the subscriber reads this very memory. Then wakes the
    /// subscribers. Returns the number of subscribers reached.
    pub fn publish(
        &self,
        mut header: FrameHeader,
        fill: impl FnMut(usize) -> f32,
    ) -> Result<usize, IpcError> {
        let sample = self
            .publisher
            .loan_slice_uninit(self.len)
            .map_err(|e| IpcError::failed("loaning a frame", e))?;
        let mut sample = sample.write_from_fn(fill);
        // Stamped once the payload is written: send → receive is the transport alone.
        header.send_time_ns = super::monotonic_ns();
        *sample.user_header_mut() = header;
        let n = sample
            .send()
            .map_err(|e| IpcError::failed("sending a frame", e))?;
        self.notifier
            .notify()
            .map_err(|e| IpcError::failed("notifying subscribers", e))?;
        Ok(n)
    }
}

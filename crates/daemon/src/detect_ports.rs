//! One machine's iceoryx2 ports in the detector daemon, opened together and dropped
//! together so that services removed underneath (files deleted from /dev/shm) can be
//! recreated in place ([`gearwatch_ipc::health`]), and the alarm messages that could not be
//! published meanwhile, kept until the ports are back.

use super::DaemonError;
use gearwatch_ipc as ipc;
use gearwatch_ipc::detector::{
    self, DetectorRequest, JsonMessage, alarm_service, detector_service,
};
use gearwatch_ipc::health::Watched;
use gearwatch_ipc::stamps::{FrameStamp, stamp_publisher, stamps_service};
use gearwatch_ipc::trend::{TrendRecord, trend_publisher, trend_service};
use gearwatch_ipc::{accel_event_service, accel_service};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::{MessagingPattern, ipc as ioxipc};
use std::collections::VecDeque;

/// Alarm messages kept while the alarm service is being recreated; the oldest go first
/// beyond this (the alarm log on disk has every line regardless).
pub const UNPUBLISHED_ALARMS: usize = 256;

/// The detector's ports for one machine.
pub struct DetectPorts {
    pub server: Server<ioxipc::Service, DetectorRequest, (), JsonMessage, ()>,
    pub alarms: Publisher<ioxipc::Service, JsonMessage, ()>,
    /// One record per revolution on `gearwatch/<m>/trend` (what the fleet bridge reads).
    pub trend: Publisher<ioxipc::Service, TrendRecord, ()>,
    pub stamps: Option<Publisher<ioxipc::Service, FrameStamp, ()>>,
    // Kept last: the ports above must drop before their node.
    pub node: iceoryx2::node::Node<ioxipc::Service>,
}

impl DetectPorts {
    /// Opens the machine's services (the detector's server fails if another detector
    /// serves this machine).
    pub fn open(machine: &str, stamps: bool) -> Result<Self, DaemonError> {
        let node = ipc::node(&format!("gearwatch-detect-{machine}"))?;
        let server = detector::server(&node, machine)?;
        let alarms = detector::alarm_publisher(&node, machine)?;
        let trend = trend_publisher(&node, machine)?;
        let stamps = if stamps {
            Some(stamp_publisher(&node, machine)?)
        } else {
            None
        };
        Ok(Self {
            server,
            alarms,
            trend,
            stamps,
            node,
        })
    }
}

/// The services a detector checks are still there: its own, and the frame services
/// when it reads shared memory.
pub fn watched_services(machine: &str, stamps: bool, shared_memory: bool) -> Vec<Watched> {
    use MessagingPattern::*;
    let mut v = vec![
        Watched::new(detector_service(machine), RequestResponse),
        Watched::new(alarm_service(machine), PublishSubscribe),
        Watched::new(trend_service(machine), PublishSubscribe),
    ];
    if stamps {
        v.push(Watched::new(stamps_service(machine), PublishSubscribe));
    }
    if shared_memory {
        v.push(Watched::new(accel_service(machine), PublishSubscribe));
        v.push(Watched::new(accel_event_service(machine), Event));
    }
    v
}

/// Alarm messages not yet on the alarm service, oldest first.
#[derive(Debug, Default)]
pub struct Unpublished {
    queue: VecDeque<JsonMessage>,
    /// Messages dropped because the queue was full.
    pub dropped: u64,
}

impl Unpublished {
    pub fn push(&mut self, m: JsonMessage) {
        if self.queue.len() == UNPUBLISHED_ALARMS {
            self.queue.pop_front();
            self.dropped += 1;
        }
        self.queue.push_back(m);
    }

    pub fn len(&self) -> usize {
        self.queue.len()
    }

    /// Sends the kept messages in order; stops at the first failure (kept for later).
    pub fn flush(&mut self, alarms: &Publisher<ioxipc::Service, JsonMessage, ()>) {
        while let Some(m) = self.queue.front() {
            if alarms.send_copy(*m).is_err() {
                return;
            }
            self.queue.pop_front();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_queue_drops_the_oldest_and_counts_it() {
        let mut u = Unpublished::default();
        for i in 0..UNPUBLISHED_ALARMS + 3 {
            u.push(JsonMessage::new(true, &format!("{{\"n\":{i}}}")).unwrap());
        }
        assert_eq!((u.len(), u.dropped), (UNPUBLISHED_ALARMS, 3));
        let first = u.queue.front().unwrap();
        assert_eq!(first.text(), "{\"n\":3}");
    }
}

//! The reader's side of `gearwatch/<m>/accel`: a subscriber woken by the frame event, with
//! a deadline that fires when the simulator falls silent, and gap counting from the
//! sequence numbers.

use super::publish::SUBSCRIBER_BUFFER;
use super::{FrameHeader, IpcError, accel_event_service, accel_service};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::time::Duration;

/// What waiting for frames produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// Frames were handled.
    Frames,
    /// Nothing arrived within the deadline.
    Silent,
    /// A signal interrupted the wait (check the caller's flags).
    Interrupted,
}

/// Subscriber + listener of one machine's frames.
pub struct FrameSubscriber {
    subscriber: Subscriber<ipc::Service, [f32], FrameHeader>,
    listener: Listener<ipc::Service>,
    next_sequence: Option<u64>,
    /// Frames lost so far (sequence gaps).
    pub lost: u64,
}

impl FrameSubscriber {
    /// Opens (or creates, if the simulator is not up yet) the machine's services.
    pub fn new(node: &Node<ipc::Service>, machine: &str) -> Result<Self, IpcError> {
        let name = accel_service(machine);
        let (svc, evs) = super::open_accel(node, machine)?;
        let subscriber = svc
            .subscriber_builder()
            .buffer_size(SUBSCRIBER_BUFFER)
            .create()
            .map_err(|e| IpcError::new(format!("subscribing to {name}"), e))?;
        let ev = accel_event_service(machine);
        let listener = evs
            .listener_builder()
            .create()
            .map_err(|e| IpcError::new(format!("listener of {ev}"), e))?;
        Ok(Self {
            subscriber,
            listener,
            next_sequence: None,
            lost: 0,
        })
    }

    /// Sleeps until frames arrive (or `deadline` passes), then hands each frame's header
    /// and payload to `on_frame`, in order, reading shared memory in place.
    pub fn wait(
        &mut self,
        deadline: Duration,
        mut on_frame: impl FnMut(&FrameHeader, &[f32]),
    ) -> Result<Wake, IpcError> {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| IpcError::new("creating a waitset", e))?;
        let guard = waitset
            .attach_deadline(&self.listener, deadline)
            .map_err(|e| IpcError::new("attaching the frame event", e))?;
        let mut result = Wake::Silent;
        let mut failure = None;
        let run = waitset.wait_and_process_once_with_timeout(
            |id| {
                if id.has_event_from(&guard) {
                    let _ = self.listener.try_wait(|_| {});
                    result = Wake::Frames;
                } else if id.has_missed_deadline(&guard) {
                    result = Wake::Silent;
                }
                CallbackProgression::Continue
            },
            deadline,
        );
        match run {
            Ok(WaitSetRunResult::Interrupt) | Ok(WaitSetRunResult::TerminationRequest) => {
                result = Wake::Interrupted
            }
            Ok(_) => {}
            Err(e) => return Err(IpcError::new("waiting for frames", e)),
        }
        // Drain whatever is there, even after a deadline (a frame may race the timer).
        loop {
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    let h = *sample.user_header();
                    if let Some(next) = self.next_sequence
                        && h.sequence > next
                    {
                        self.lost += h.sequence - next;
                    }
                    self.next_sequence = Some(h.sequence + 1);
                    on_frame(&h, sample.payload());
                    result = Wake::Frames;
                }
                Ok(None) => break,
                Err(e) => {
                    failure = Some(IpcError::new("receiving a frame", e));
                    break;
                }
            }
        }
        failure.map_or(Ok(result), Err)
    }
}

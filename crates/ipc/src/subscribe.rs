//! The reader's side of `gearwatch/<m>/accel`: a subscriber woken by the frame event, with
//! a deadline that fires when the simulator falls silent, and gap counting from the
//! sequence numbers.

use super::publish::SUBSCRIBER_BUFFER;
pub use super::source::{BUSY_SPIN, Wake};
use super::source::{FrameSource, GapCounter};
use super::{FrameHeader, IpcError, accel_event_service, accel_service};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::time::Duration;

/// Subscriber + listener of one machine's frames.
pub struct FrameSubscriber {
    subscriber: Subscriber<ipc::Service, [f32], FrameHeader>,
    listener: Listener<ipc::Service>,
    /// Frames lost so far (sequence gaps).
    pub gaps: GapCounter,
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
            .map_err(|e| IpcError::failed(format!("subscribing to {name}"), e))?;
        let ev = accel_event_service(machine);
        let listener = evs
            .listener_builder()
            .create()
            .map_err(|e| IpcError::failed(format!("listener of {ev}"), e))?;
        Ok(Self {
            subscriber,
            listener,
            gaps: GapCounter::default(),
        })
    }

    /// Sleeps until frames arrive (or `deadline` passes; a zero deadline spins on the
    /// subscriber for up to [`BUSY_SPIN`] instead of sleeping), then hands each frame's header and payload to `on_frame`, in order,
    /// reading shared memory in place.
    pub fn wait(
        &mut self,
        deadline: Duration,
        mut on_frame: impl FnMut(&FrameHeader, &[f32]),
    ) -> Result<Wake, IpcError> {
        // Sleep on the listener itself: no per-wait WaitSet (and no epoll set to build and
        // tear down per frame). A signal ends the wait early (InterruptSignal).
        let mut result = Wake::Silent;
        if !deadline.is_zero() {
            match self.listener.timed_wait(|_| {}, deadline) {
                Ok(n) if n > 0 => result = Wake::Frames,
                Ok(_) => {}
                Err(ListenerWaitError::InterruptSignal) => result = Wake::Interrupted,
                Err(e) => return Err(IpcError::failed("waiting for frames", e)),
            }
        } else {
            // Busy-poll mode: spin on the subscriber alone (a few hundred ns per look)
            // until a frame is there or the spin's time is up; the notifications are
            // consumed once frames arrived, off the latency path (the listener's check is
            // a system call).
            let t = std::time::Instant::now();
            while !self.subscriber.has_samples().unwrap_or(true) && t.elapsed() < BUSY_SPIN {
                std::hint::spin_loop();
            }
        }
        // Drain whatever is there, even after a deadline (a frame may race the timer).
        let (got, failure) = self.drain(&mut on_frame);
        if got {
            result = Wake::Frames;
        }
        if deadline.is_zero() && result == Wake::Frames {
            let _ = self.listener.try_wait(|_| {});
        }
        failure.map_or(Ok(result), Err)
    }

    /// The wake-ups first (so that a frame sent after them wakes the next wait), then
    /// every frame there: nothing waits.
    pub fn take_ready(
        &mut self,
        mut on_frame: impl FnMut(&FrameHeader, &[f32]),
    ) -> Result<Wake, IpcError> {
        match self.listener.try_wait(|_| {}) {
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(IpcError::failed("taking the frame wake-ups", e)),
        }
        let (got, failure) = self.drain(&mut on_frame);
        match failure {
            Some(e) => Err(e),
            None if got => Ok(Wake::Frames),
            None => Ok(Wake::Silent),
        }
    }

    /// Hands every frame there to `on_frame`, in order: whether there was one, and a
    /// receive failure (after the frames before it).
    fn drain(
        &mut self,
        on_frame: &mut impl FnMut(&FrameHeader, &[f32]),
    ) -> (bool, Option<IpcError>) {
        let mut got = false;
        loop {
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    let h = *sample.user_header();
                    self.gaps.see(h.sequence);
                    on_frame(&h, sample.payload());
                    got = true;
                }
                Ok(None) => return (got, None),
                Err(e) => return (got, Some(IpcError::failed("receiving a frame", e))),
            }
        }
    }
}

impl FrameSource for FrameSubscriber {
    fn wait(
        &mut self,
        deadline: Duration,
        on_frame: &mut dyn FnMut(&FrameHeader, &[f32], u64),
    ) -> Result<Wake, IpcError> {
        FrameSubscriber::wait(self, deadline, |h, p| on_frame(h, p, super::monotonic_ns()))
    }

    fn lost(&self) -> u64 {
        self.gaps.lost
    }

    fn wake_fd(&self) -> Option<i32> {
        // SAFETY: the descriptor is only read (registered with epoll), never closed
        // here; it lives as long as the listener, which outlives its registration
        // (the caller drops the registration when the source is replaced).
        Some(unsafe { self.listener.file_descriptor().native_handle() })
    }

    fn take_ready(
        &mut self,
        on_frame: &mut dyn FnMut(&FrameHeader, &[f32], u64),
    ) -> Result<Wake, IpcError> {
        FrameSubscriber::take_ready(self, |h, p| on_frame(h, p, super::monotonic_ns()))
    }
}

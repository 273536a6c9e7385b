//! Where a detector's frames come from, as the detector's loop sees it: a
//! [`FrameSource`] hands over each frame's header and payload with the instant it was
//! received. Shared memory (`FrameSubscriber`, subscribe.rs) in production, a Unix
//! socket (`UdsFrameSource`, uds.rs) for the benchmark's comparison, Zenoh
//! (`ZenohFrameSource`, fleet/frames.rs) for a detector on another host: the monitor
//! does not know which. Also here: what a wait produced ([`Wake`]) and gap counting.

use super::{FrameHeader, IpcError};
use std::time::Duration;

/// How long a busy-polling wait spins before returning to the caller's other work
/// (status requests, deadlines): short against the 1 s stream deadline, long against a
/// frame's processing.
pub const BUSY_SPIN: Duration = Duration::from_millis(1);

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

/// A stream of frames.
pub trait FrameSource {
    /// Waits until frames arrive or `deadline` passes (zero: a busy poll of at most
    /// [`BUSY_SPIN`]), then hands every frame already there to
    /// `on_frame` in order, with its receive instant (CLOCK_MONOTONIC ns).
    fn wait(
        &mut self,
        deadline: Duration,
        on_frame: &mut dyn FnMut(&FrameHeader, &[f32], u64),
    ) -> Result<Wake, IpcError>;

    /// Frames missing from the sequence so far (lost before they were read).
    fn lost(&self) -> u64;

    /// A file descriptor that turns readable when frames arrive, for a loop that
    /// sleeps on many sources at once (`epoll`) and then calls
    /// [`FrameSource::take_ready`]; `None` for a source that can only be waited on
    /// with [`FrameSource::wait`]. It stays the same for the source's life.
    fn wake_fd(&self) -> Option<i32> {
        None
    }

    /// Hands every frame already there to `on_frame`, without waiting, and consumes
    /// the wake-ups that announced them (`Wake::Silent` when there were none).
    fn take_ready(
        &mut self,
        on_frame: &mut dyn FnMut(&FrameHeader, &[f32], u64),
    ) -> Result<Wake, IpcError> {
        self.wait(Duration::ZERO, on_frame)
    }
}

/// Counts the frames missing between sequence numbers (a restart, sequence going back,
/// counts nothing: the stream starts again).
#[derive(Debug, Clone, Copy, Default)]
pub struct GapCounter {
    next: Option<u64>,
    pub lost: u64,
}

impl GapCounter {
    /// Takes the next frame's sequence number.
    pub fn see(&mut self, sequence: u64) {
        if let Some(next) = self.next
            && sequence > next
        {
            self.lost += sequence - next;
        }
        self.next = Some(sequence.saturating_add(1));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_are_counted_and_a_restart_is_not_a_gap() {
        let mut g = GapCounter::default();
        for s in [5, 6, 9, 10, 0, 1, 3] {
            g.see(s);
        }
        assert_eq!(g.lost, 2 + 1);
    }
}

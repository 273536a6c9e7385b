//! The publisher process of `gearctl bench`: sends [`Replay`] frames at a fixed interval
//! over shared memory (the production [`FramePublisher`]) or a Unix socket, first as
//! warm-up until told to measure, then the measured frames, then a few trailing ones
//! (the detector judges a frame when the next arrives, so the last measured frame needs
//! one after it). A fixed interval, never a burst to catch up: queueing behind a slow
//! detector must not pass for transport latency.

use super::replay::Replay;
use gearwatch_ipc as ipc;
use gearwatch_ipc::publish::FramePublisher;
use gearwatch_ipc::uds::UdsFrameSender;
use gearwatch_ipc::{IpcError, monotonic_ns};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Frames sent after the measured ones.
pub const TRAILING_FRAMES: u64 = 4;

/// How frames travel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 shared memory (zero copy).
    SharedMemory,
    /// A Unix stream socket the detector listens on.
    UnixSocket(PathBuf),
}

/// What the publisher is told.
#[derive(Debug, Clone)]
pub struct PublisherSettings {
    /// The machines whose frames are sent, in turn (one frame each per round; a Unix
    /// socket carries one machine).
    pub machines: Vec<String>,
    pub transport: Transport,
    /// Between two sends (with several machines: between two machines' frames, so one
    /// machine's frames are `machines × interval` apart).
    pub interval: Duration,
    /// Spin until each send time instead of sleeping.
    pub busy: bool,
    /// Measured frames per machine.
    pub frames: u64,
}

/// What the publisher reports as it goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Measured frames start at this sequence number.
    Measuring { first: u64 },
    /// All measured frames (and the trailing ones) are sent.
    Done { first: u64, sent: u64 },
}

// One per process, never moved in a loop: the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
enum Port {
    Shm {
        publishers: Vec<FramePublisher>,
        // Kept last: the port must drop before its node.
        _node: iceoryx2::node::Node<iceoryx2::prelude::ipc::Service>,
    },
    Uds(UdsFrameSender),
}

/// Sleeps (or spins) until `deadline` on CLOCK_MONOTONIC (ns).
fn wait_until(deadline: u64, busy: bool) {
    if busy {
        while monotonic_ns() < deadline {
            std::hint::spin_loop();
        }
        return;
    }
    let ts = libc::timespec {
        tv_sec: (deadline / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: an absolute CLOCK_MONOTONIC sleep on a timespec we own; a signal ends it
    // early, which only makes this frame a little early.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
}

/// Sends warm-up frames until `go` is set (or `stop`), then the measured and trailing
/// frames; `progress` hears when measuring starts and ends.
pub fn run(
    replay: &Replay,
    s: &PublisherSettings,
    go: &AtomicBool,
    stop: &AtomicBool,
    mut progress: impl FnMut(Progress),
) -> Result<(), IpcError> {
    let mut port = match &s.transport {
        Transport::SharedMemory => {
            let node = ipc::node(&format!("gearctl-bench-pub-{}", std::process::id()))?;
            let publishers = s
                .machines
                .iter()
                .map(|m| FramePublisher::new(&node, m, replay.channels(), replay.samples()))
                .collect::<Result<_, _>>()?;
            Port::Shm {
                publishers,
                _node: node,
            }
        }
        Transport::UnixSocket(_) if s.machines.len() != 1 => {
            return Err(IpcError::Invalid {
                what: format!("{} machines over one Unix socket", s.machines.len()),
                reason: "a socket carries one machine's frames".into(),
            });
        }
        Transport::UnixSocket(path) => {
            Port::Uds(UdsFrameSender::connect(path, Duration::from_secs(30))?)
        }
    };
    let step = s.interval.as_nanos() as u64;
    let values = replay.values();
    let n = s.machines.len().max(1) as u64;
    let mut next = monotonic_ns();
    // Sends so far; send `k` is frame k / n of machine k % n.
    let mut k = 0u64;
    let mut first: Option<u64> = None;
    while !stop.load(Ordering::Relaxed) {
        let (seq, j) = (k / n, (k % n) as usize);
        // Measuring starts at a round's first machine, so every machine's measured
        // frames are the same sequence numbers.
        if first.is_none() && j == 0 && go.load(Ordering::Relaxed) {
            first = Some(seq);
            progress(Progress::Measuring { first: seq });
        }
        if let Some(f) = first
            && seq >= f + s.frames + TRAILING_FRAMES
        {
            progress(Progress::Done {
                first: f,
                sent: s.frames,
            });
            return Ok(());
        }
        // Warm-up frames are paced by sleeping even in busy mode: spinning then would
        // only take a core from the detector's reference build.
        wait_until(next, s.busy && first.is_some());
        let h = replay.header(seq);
        match &mut port {
            Port::Shm { publishers, .. } => {
                publishers[j].publish(h, |i| replay.value(seq, i))?;
            }
            Port::Uds(u) => u.send(h, values, |i| replay.value(seq, i))?,
        }
        k += 1;
        // The next send one interval on; after a stall, one interval from now.
        next = (next + step).max(monotonic_ns());
    }
    Ok(())
}

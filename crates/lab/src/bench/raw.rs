//! The anchors of `gearctl bench`: the same frames' bytes sent by plain iceoryx2
//! publish-subscribe and by a plain Unix stream socket, with no gearwatch code on the
//! path (no frame header, no frame path, no monitor), measured in the same run, with the
//! same payload size, interval and pinning as the detector's runs. A latency on a shared
//! VM moves by tens of per cent from minute to minute; the detector's receive median over
//! the raw iceoryx2 one measured beside it does not.
//!
//! The publisher stamps CLOCK_MONOTONIC into the first bytes just before the send; the
//! receiver spins and takes the difference as soon as it has the bytes in hand (shared
//! memory: the sample; socket: the whole message read into its reused buffer).

use super::stats::{Latencies, Percentiles};
use gearwatch_ipc::{IpcError, monotonic_ns};
use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Where the raw frames go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RawTransport {
    /// An iceoryx2 publish-subscribe service of bytes with this name.
    Iceoryx2(String),
    /// A Unix stream socket at this path (the receiver listens).
    Uds(PathBuf),
}

/// One anchor run, both sides.
#[derive(Debug, Clone)]
pub struct RawSettings {
    pub transport: RawTransport,
    /// Bytes per message (at least [`STAMP_BYTES`]).
    pub bytes: usize,
    /// Unmeasured messages first (the caches and the page tables warm up).
    pub warmup: u64,
    /// Measured messages.
    pub frames: u64,
    pub interval: Duration,
}

/// The message's first 16 bytes: send time (ns, CLOCK_MONOTONIC) and sequence number.
pub const STAMP_BYTES: usize = 16;

/// What the receiver measured.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RawResult {
    /// Send → the receiver has the message.
    pub receive: Percentiles,
    /// Messages of the measured range expected and received.
    pub sent: u64,
    pub received: u64,
    pub lost: u64,
    /// Messages of the measured range that arrived after a later one.
    pub out_of_order: u64,
}

fn failed(what: &str, e: impl std::error::Error + Send + Sync + 'static) -> IpcError {
    IpcError::failed(what.to_string(), e)
}

fn stamp(buf: &mut [u8], seq: u64) {
    buf[8..16].copy_from_slice(&seq.to_le_bytes());
    buf[..8].copy_from_slice(&monotonic_ns().to_le_bytes());
}

fn read_stamp(buf: &[u8]) -> (u64, u64) {
    let w = |r: std::ops::Range<usize>| {
        let mut a = [0u8; 8];
        a.copy_from_slice(&buf[r]);
        u64::from_le_bytes(a)
    };
    (w(0..8), w(8..16))
}

/// Counts the measured messages as they arrive.
struct Tally {
    s: RawSettings,
    lat: Latencies,
    received: u64,
    out_of_order: u64,
    last: Option<u64>,
}

impl Tally {
    fn new(s: &RawSettings) -> Self {
        Self {
            s: s.clone(),
            lat: Latencies::default(),
            received: 0,
            out_of_order: 0,
            last: None,
        }
    }

    /// Takes one message's stamp; true once the last measured message has arrived.
    fn take(&mut self, now: u64, sent: u64, seq: u64) -> bool {
        let first = self.s.warmup;
        let end = first + self.s.frames;
        if (first..end).contains(&seq) {
            self.lat.record(now.saturating_sub(sent));
            self.received += 1;
            if self.last.is_some_and(|l| seq < l) {
                self.out_of_order += 1;
            }
            self.last = Some(self.last.map_or(seq, |l| l.max(seq)));
        }
        seq + 1 >= end
    }

    fn result(&self) -> RawResult {
        RawResult {
            receive: self.lat.percentiles(),
            sent: self.s.frames,
            received: self.received,
            lost: self.s.frames - self.received.min(self.s.frames),
            out_of_order: self.out_of_order,
        }
    }
}

type Bytes =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>;

fn service(node: &Node<ipc::Service>, name: &str) -> Result<Bytes, IpcError> {
    node.service_builder(&gearwatch_ipc::service_name(name)?)
        .publish_subscribe::<[u8]>()
        .max_publishers(1)
        .max_subscribers(1)
        .subscriber_max_buffer_size(16)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| failed(&format!("opening the raw service {name}"), e))
}

/// The receiving side: set up, then `ready` is called (the publisher may start), then
/// spins until the last measured message, `stop`, or `timeout` after `ready`.
pub fn receive(
    s: &RawSettings,
    stop: &AtomicBool,
    timeout: Duration,
    ready: impl FnOnce(),
) -> Result<RawResult, IpcError> {
    let mut t = Tally::new(s);
    match &s.transport {
        RawTransport::Iceoryx2(name) => {
            let node = gearwatch_ipc::node(&format!("gearctl-raw-sub-{}", std::process::id()))?;
            let svc = service(&node, name)?;
            let sub = svc
                .subscriber_builder()
                .create()
                .map_err(|e| failed("creating the raw subscriber", e))?;
            ready();
            let t0 = Instant::now();
            'outer: while !stop.load(Ordering::Relaxed) && t0.elapsed() < timeout {
                while let Some(m) = sub
                    .receive()
                    .map_err(|e| failed("receiving a raw sample", e))?
                {
                    let now = monotonic_ns();
                    let (sent, seq) = read_stamp(m.payload());
                    if t.take(now, sent, seq) {
                        break 'outer;
                    }
                }
                std::hint::spin_loop();
            }
        }
        RawTransport::Uds(path) => {
            let _ = std::fs::remove_file(path);
            let l = UnixListener::bind(path)
                .map_err(|e| failed(&format!("binding {}", path.display()), e))?;
            ready();
            let (mut c, _) = l
                .accept()
                .map_err(|e| failed("accepting the raw socket", e))?;
            c.set_nonblocking(true)
                .map_err(|e| failed("a non-blocking raw socket", e))?;
            let mut buf = vec![0u8; s.bytes];
            let t0 = Instant::now();
            let mut have = 0usize;
            while !stop.load(Ordering::Relaxed) && t0.elapsed() < timeout {
                match c.read(&mut buf[have..]) {
                    Ok(0) => break,
                    Ok(n) => have += n,
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                        std::hint::spin_loop();
                        continue;
                    }
                    Err(e) => return Err(failed("reading the raw socket", e)),
                }
                if have == buf.len() {
                    have = 0;
                    let now = monotonic_ns();
                    let (sent, seq) = read_stamp(&buf);
                    if t.take(now, sent, seq) {
                        break;
                    }
                }
            }
            let _ = std::fs::remove_file(path);
        }
    }
    Ok(t.result())
}

/// Spins until `deadline` (CLOCK_MONOTONIC, ns).
fn spin_until(deadline: u64) {
    while monotonic_ns() < deadline {
        std::hint::spin_loop();
    }
}

/// The sending side: connects (waiting up to `connect_within` for the receiver), then
/// sends `warmup + frames` messages and a few more, one every interval, spinning between
/// them; each message is a copy of one prepared buffer with its stamp written last.
pub fn publish(
    s: &RawSettings,
    stop: &AtomicBool,
    connect_within: Duration,
) -> Result<(), IpcError> {
    if s.bytes < STAMP_BYTES {
        return Err(IpcError::Invalid {
            what: format!("raw message of {} bytes", s.bytes),
            reason: format!("at least {STAMP_BYTES} bytes"),
        });
    }
    let pattern: Vec<u8> = (0..s.bytes).map(|i| (i * 31 % 251) as u8).collect();
    let total = s.warmup + s.frames + 4;
    let step = s.interval.as_nanos() as u64;
    match &s.transport {
        RawTransport::Iceoryx2(name) => {
            let node = gearwatch_ipc::node(&format!("gearctl-raw-pub-{}", std::process::id()))?;
            let svc = service(&node, name)?;
            let publ = svc
                .publisher_builder()
                .initial_max_slice_len(s.bytes)
                .create()
                .map_err(|e| failed("creating the raw publisher", e))?;
            let t0 = Instant::now();
            while svc.dynamic_config().number_of_subscribers() == 0 {
                if t0.elapsed() > connect_within || stop.load(Ordering::Relaxed) {
                    return Err(failed(
                        "waiting for the raw subscriber",
                        std::io::Error::new(std::io::ErrorKind::TimedOut, "none came"),
                    ));
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            let mut next = monotonic_ns();
            for seq in 0..total {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                spin_until(next);
                let m = publ
                    .loan_slice_uninit(s.bytes)
                    .map_err(|e| failed("loaning a raw sample", e))?;
                let mut m = m.write_from_slice(&pattern);
                stamp(m.payload_mut(), seq);
                m.send().map_err(|e| failed("sending a raw sample", e))?;
                next = (next + step).max(monotonic_ns());
            }
        }
        RawTransport::Uds(path) => {
            let t0 = Instant::now();
            let mut c = loop {
                match UnixStream::connect(path) {
                    Ok(c) => break c,
                    Err(_) if t0.elapsed() < connect_within && !stop.load(Ordering::Relaxed) => {
                        std::thread::sleep(Duration::from_millis(5))
                    }
                    Err(e) => return Err(failed(&format!("connecting {}", path.display()), e)),
                }
            };
            let mut buf = pattern;
            let mut next = monotonic_ns();
            for seq in 0..total {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                spin_until(next);
                stamp(&mut buf, seq);
                match c.write_all(&buf) {
                    Ok(()) => {}
                    // The receiver leaves once it has the measured range.
                    Err(_) if seq >= s.warmup + s.frames => break,
                    Err(e) => return Err(failed("writing the raw socket", e)),
                }
                next = (next + step).max(monotonic_ns());
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tally_counts_the_measured_range_only_and_sees_reordering() {
        let s = RawSettings {
            transport: RawTransport::Uds("/nonexistent".into()),
            bytes: 64,
            warmup: 2,
            frames: 4,
            interval: Duration::from_micros(10),
        };
        let mut t = Tally::new(&s);
        assert!(!t.take(1000, 0, 0)); // warm-up
        assert!(!t.take(1000, 500, 3));
        assert!(!t.take(1000, 400, 2)); // after 3: out of order
        assert!(t.take(1000, 900, 5)); // last of the range; 4 never came
        let r = t.result();
        assert_eq!((r.received, r.lost, r.out_of_order), (3, 1, 1));
        assert_eq!(r.receive.count, 3);
        assert!((r.receive.max_us - 0.6).abs() < 0.01, "{:?}", r.receive);
    }

    #[test]
    fn a_socket_round_trip_measures_every_message() {
        let path = std::env::temp_dir().join(format!("gw-raw-{}.sock", std::process::id()));
        let s = RawSettings {
            transport: RawTransport::Uds(path),
            bytes: 4096,
            warmup: 5,
            frames: 50,
            interval: Duration::from_micros(200),
        };
        let stop = AtomicBool::new(false);
        let (tx, rx) = std::sync::mpsc::channel();
        let s2 = s.clone();
        let h = std::thread::spawn(move || {
            let stop = AtomicBool::new(false);
            receive(&s2, &stop, Duration::from_secs(20), || tx.send(()).unwrap())
        });
        rx.recv().unwrap();
        publish(&s, &stop, Duration::from_secs(5)).unwrap();
        let r = h.join().unwrap().unwrap();
        assert_eq!((r.received, r.lost, r.out_of_order), (50, 0, 0));
        assert!(r.receive.median_us > 0.0);
    }
}

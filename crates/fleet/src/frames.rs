//! Acceleration frames over Zenoh, for a detector on another host than the sensor: the
//! bridge's [`FrameForwarder`] reads a machine's frames from shared memory and puts them
//! on `gearwatch/<site>/<host>/<machine>/frames`; a detector started with
//! `--source zenoh` reads them through [`ZenohFrameSource`], a [`FrameSource`] like the
//! shared-memory one, so the same monitor code runs on them.
//!
//! Wire layout (little-endian, hosts may differ): the 4 bytes `GWF1`, the header's
//! [`HEADER_BYTES`] as on the benchmark's socket, then `channels × samples` f32 values.
//! The send time in the header stays the sensor host's CLOCK_MONOTONIC: comparable with
//! the receive time only on one host (the latency figures are measured that way).

use super::session::{self, Role};
use super::{FleetError, MachineKey};
use gearwatch_config::fleet::FleetConfig;
use gearwatch_ipc::source::{FrameSource, GapCounter};
use gearwatch_ipc::subscribe::{BUSY_SPIN, FrameSubscriber, Wake};
use gearwatch_ipc::uds::{HEADER_BYTES, header_bytes, header_from};
use gearwatch_ipc::{FrameHeader, IpcError, monotonic_ns};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;

/// First bytes of every frame on Zenoh (format and version).
pub const MAGIC: &[u8; 4] = b"GWF1";
/// Frames a remote detector's subscriber holds before Zenoh's receive task waits.
const QUEUE: usize = 64;

/// A frame's bytes: magic, header, payload (appended to `out`, which is cleared first).
pub fn encode(h: &FrameHeader, payload: &[f32], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(4 + HEADER_BYTES + 4 * payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&header_bytes(h));
    for v in payload {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// A frame from its bytes, the payload into `payload` (reused). The error says what is
/// wrong with the bytes; whether header and payload agree is the monitor's check.
pub fn decode(bytes: &[u8], payload: &mut Vec<f32>) -> Result<FrameHeader, String> {
    if bytes.len() < 4 + HEADER_BYTES || &bytes[..4] != MAGIC {
        return Err(format!(
            "{} bytes not starting with a gearwatch frame header ({MAGIC:?} + {HEADER_BYTES} bytes)",
            bytes.len()
        ));
    }
    let rest = &bytes[4 + HEADER_BYTES..];
    if !rest.len().is_multiple_of(4) {
        return Err(format!(
            "payload of {} bytes is not whole f32 values",
            rest.len()
        ));
    }
    let mut hb = [0u8; HEADER_BYTES];
    hb.copy_from_slice(&bytes[4..4 + HEADER_BYTES]);
    payload.clear();
    payload.extend(
        rest.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
    );
    Ok(header_from(&hb))
}

/// The bridge's side: one machine's shared-memory frames onto Zenoh. A slow remote
/// reader loses frames (congestion control drops), never slows the bridge.
pub struct FrameForwarder {
    sub: FrameSubscriber,
    publisher: Publisher<'static>,
    buf: Vec<u8>,
    /// Frames put on Zenoh so far.
    pub forwarded: u64,
}

impl FrameForwarder {
    pub fn new(
        node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
        session: &zenoh::Session,
        key: &MachineKey,
    ) -> Result<Self, FleetError> {
        let sub = FrameSubscriber::new(node, &key.machine)?;
        let publisher = session
            .declare_publisher(key.key("frames"))
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(|e| FleetError::zenoh(format!("declaring {}", key.key("frames")), e))?;
        Ok(Self {
            sub,
            publisher,
            buf: Vec::new(),
            forwarded: 0,
        })
    }

    /// Forwards every frame waiting in shared memory (waits at most `deadline`).
    pub fn pump(&mut self, deadline: Duration) -> Result<Wake, FleetError> {
        let (buf, publisher, n) = (&mut self.buf, &self.publisher, &mut self.forwarded);
        let mut failed = None;
        let wake = self.sub.wait(deadline, |h, p| {
            encode(h, p, buf);
            match publisher.put(buf.as_slice()).wait() {
                Ok(()) => *n += 1,
                Err(e) => failed = Some(e.to_string()),
            }
        })?;
        match failed {
            Some(reason) => Err(FleetError::Zenoh {
                what: "forwarding a frame".into(),
                reason,
            }),
            None => Ok(wake),
        }
    }
}

/// A remote detector's side: the frames of `key` from Zenoh.
pub struct ZenohFrameSource {
    key: MachineKey,
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    payload: Vec<f32>,
    gaps: GapCounter,
    /// Messages on the frame key that were not frames (logged, skipped).
    pub malformed: u64,
    // Kept last: the subscriber drops before its session.
    _session: zenoh::Session,
}

impl ZenohFrameSource {
    /// Opens a session from `fleet` (as a viewer: it listens nowhere and keeps trying
    /// endpoints that are down) and subscribes to `key`'s frames.
    pub fn open(fleet: &FleetConfig, key: &MachineKey) -> Result<Self, FleetError> {
        let s = session::open(fleet, Role::Viewer { retry: true })?;
        let subscriber = s
            .declare_subscriber(key.key("frames"))
            .with(zenoh::handlers::FifoChannel::new(QUEUE))
            .wait()
            .map_err(|e| FleetError::zenoh(format!("subscribing to {}", key.key("frames")), e))?;
        tracing::info!(machine = %key, "reading frames from Zenoh");
        Ok(Self {
            key: key.clone(),
            subscriber,
            payload: Vec::new(),
            gaps: GapCounter::default(),
            malformed: 0,
            _session: s,
        })
    }

    fn handle(&mut self, s: &Sample, on_frame: &mut dyn FnMut(&FrameHeader, &[f32], u64)) -> bool {
        let bytes = s.payload().to_bytes();
        match decode(&bytes, &mut self.payload) {
            Ok(h) => {
                let at = monotonic_ns();
                self.gaps.see(h.sequence);
                on_frame(&h, &self.payload, at);
                true
            }
            Err(why) => {
                self.malformed += 1;
                tracing::warn!(machine = %self.key, "not a frame on {}: {why}", s.key_expr());
                false
            }
        }
    }
}

impl FrameSource for ZenohFrameSource {
    fn wait(
        &mut self,
        deadline: Duration,
        on_frame: &mut dyn FnMut(&FrameHeader, &[f32], u64),
    ) -> Result<Wake, IpcError> {
        let key = self.key.to_string();
        let key = &key;
        let failed = |e: zenoh::Error| IpcError::Failed {
            what: format!("receiving frames of {key} from Zenoh"),
            source: e,
        };
        let first = if deadline.is_zero() {
            let t = Instant::now();
            loop {
                match self.subscriber.try_recv().map_err(failed)? {
                    Some(s) => break Some(s),
                    None if t.elapsed() >= BUSY_SPIN => break None,
                    None => std::hint::spin_loop(),
                }
            }
        } else {
            self.subscriber.recv_timeout(deadline).map_err(failed)?
        };
        let Some(first) = first else {
            return Ok(Wake::Silent);
        };
        let mut any = self.handle(&first, on_frame);
        while let Some(s) = self.subscriber.try_recv().map_err(failed)? {
            any |= self.handle(&s, on_frame);
        }
        Ok(if any { Wake::Frames } else { Wake::Silent })
    }

    fn lost(&self) -> u64 {
        self.gaps.lost
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_round_trips_and_bad_bytes_are_named() {
        let h = FrameHeader {
            version: gearwatch_ipc::FORMAT_VERSION,
            channels: 2,
            samples: 3,
            sequence: 42,
            sample_rate_hz: 10_000.0,
            speed_rpm: 1000.0,
            ..FrameHeader::default()
        };
        let p = [1.0f32, -2.0, 3.5, 4.0, 5.0, f32::NAN];
        let mut buf = Vec::new();
        encode(&h, &p, &mut buf);
        let mut out = Vec::new();
        let back = decode(&buf, &mut out).unwrap();
        assert_eq!(back, h);
        assert_eq!(&out[..5], &p[..5]);
        assert!(out[5].is_nan());
        assert!(
            decode(&buf[..50], &mut out)
                .unwrap_err()
                .contains("50 bytes")
        );
        assert!(
            decode(&buf[..buf.len() - 1], &mut out)
                .unwrap_err()
                .contains("f32")
        );
        buf[0] = b'X';
        assert!(decode(&buf, &mut out).is_err());
    }
}

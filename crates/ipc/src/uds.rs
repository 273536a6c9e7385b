//! Frames over a Unix domain stream socket: the comparison transport of `gearctl bench`
//! (shared memory is the production one). The sender writes the header's bytes then the
//! payload's (one `write`); the reader reads both into buffers it reuses and hands them
//! to the same frame path as a shared-memory frame, so the two transports differ only
//! in how the bytes travel.
//!
//! Wire layout: [`HEADER_BYTES`] bytes of [`FrameHeader`] fields in declaration order,
//! little-endian, then `channels × samples` f32 values (native order: both ends are
//! on one host).

use super::source::{FrameSource, GapCounter};
use super::subscribe::{BUSY_SPIN, Wake};
use super::{FrameHeader, IpcError};
use std::io::{ErrorKind, Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Bytes of a header on the socket: four u32, ten 8-byte fields, four u32 and three
/// f64 (the shared-memory layout's size).
pub const HEADER_BYTES: usize = 136;
/// Largest payload accepted (values): 16 Mi values, 64 MiB. A header asking for more is
/// refused and the connection dropped (its stream can no longer be framed).
pub const MAX_VALUES: usize = 1 << 24;

/// The header's fields as bytes.
pub fn header_bytes(h: &FrameHeader) -> [u8; HEADER_BYTES] {
    let mut b = [0u8; HEADER_BYTES];
    let u32s = [h.version, h.channels, h.samples, h.measurement_channel];
    for (i, v) in u32s.iter().enumerate() {
        b[4 * i..4 * i + 4].copy_from_slice(&v.to_le_bytes());
    }
    let u64s: [[u8; 8]; 10] = [
        h.sequence.to_le_bytes(),
        h.first_sample.to_le_bytes(),
        h.sample_rate_hz.to_le_bytes(),
        h.send_time_ns.to_le_bytes(),
        h.speed_rpm.to_le_bytes(),
        h.load_nm.to_le_bytes(),
        h.angle_driving_rad.to_le_bytes(),
        h.angle_driven_rad.to_le_bytes(),
        h.crack_state_id.to_le_bytes(),
        h.crack_since_sample.to_le_bytes(),
    ];
    for (i, v) in u64s.iter().enumerate() {
        b[16 + 8 * i..24 + 8 * i].copy_from_slice(v);
    }
    let keys = [
        h.flags,
        h.tach_channel_driving,
        h.tach_channel_driven,
        h.reserved,
    ];
    for (i, v) in keys.iter().enumerate() {
        b[96 + 4 * i..100 + 4 * i].copy_from_slice(&v.to_le_bytes());
    }
    let f64s = [
        h.tach_threshold,
        h.tach_angle_driving_rad,
        h.tach_angle_driven_rad,
    ];
    for (i, v) in f64s.iter().enumerate() {
        b[112 + 8 * i..120 + 8 * i].copy_from_slice(&v.to_le_bytes());
    }
    b
}

/// A header from its bytes (the inverse of [`header_bytes`]).
pub fn header_from(b: &[u8; HEADER_BYTES]) -> FrameHeader {
    let u = |i: usize| u32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]]);
    let w = |i: usize| {
        let mut a = [0u8; 8];
        a.copy_from_slice(&b[16 + 8 * i..24 + 8 * i]);
        a
    };
    FrameHeader {
        version: u(0),
        channels: u(1),
        samples: u(2),
        measurement_channel: u(3),
        sequence: u64::from_le_bytes(w(0)),
        first_sample: u64::from_le_bytes(w(1)),
        sample_rate_hz: f64::from_le_bytes(w(2)),
        send_time_ns: u64::from_le_bytes(w(3)),
        speed_rpm: f64::from_le_bytes(w(4)),
        load_nm: f64::from_le_bytes(w(5)),
        angle_driving_rad: f64::from_le_bytes(w(6)),
        angle_driven_rad: f64::from_le_bytes(w(7)),
        crack_state_id: u64::from_le_bytes(w(8)),
        crack_since_sample: u64::from_le_bytes(w(9)),
        flags: u(24),
        tach_channel_driving: u(25),
        tach_channel_driven: u(26),
        reserved: u(27),
        tach_threshold: f64::from_le_bytes(w(12)),
        tach_angle_driving_rad: f64::from_le_bytes(w(13)),
        tach_angle_driven_rad: f64::from_le_bytes(w(14)),
    }
}

fn io_err(what: impl Into<String>, e: std::io::Error) -> IpcError {
    IpcError::failed(what, e)
}

/// The writer's side: one connection, one reused buffer of header + payload.
pub struct UdsFrameSender {
    stream: UnixStream,
    buf: Vec<u8>,
}

impl UdsFrameSender {
    /// Connects to the reader at `path`, retrying until it listens or `timeout` passes.
    pub fn connect(path: &Path, timeout: Duration) -> Result<Self, IpcError> {
        let t = Instant::now();
        loop {
            match UnixStream::connect(path) {
                Ok(stream) => {
                    return Ok(Self {
                        stream,
                        buf: Vec::new(),
                    });
                }
                // Not listening yet: the reader may still be starting.
                Err(_) if t.elapsed() < timeout => std::thread::sleep(Duration::from_millis(10)),
                Err(e) => return Err(io_err(format!("connecting to {}", path.display()), e)),
            }
        }
    }

    /// Lets `fill` write the payload (channel-major) into the send buffer, stamps the
    /// send time and writes header + payload in one call.
    pub fn send(
        &mut self,
        mut header: FrameHeader,
        values: usize,
        mut fill: impl FnMut(usize) -> f32,
    ) -> Result<(), IpcError> {
        self.buf.resize(HEADER_BYTES + 4 * values, 0);
        for (i, c) in self.buf[HEADER_BYTES..].chunks_exact_mut(4).enumerate() {
            c.copy_from_slice(&fill(i).to_ne_bytes());
        }
        header.send_time_ns = super::monotonic_ns();
        self.buf[..HEADER_BYTES].copy_from_slice(&header_bytes(&header));
        self.stream
            .write_all(&self.buf)
            .map_err(|e| io_err("writing a frame to the socket", e))
    }
}

/// The reader's side: listens at a path, takes one writer at a time.
pub struct UdsFrameSource {
    path: PathBuf,
    listener: UnixListener,
    stream: Option<UnixStream>,
    header: [u8; HEADER_BYTES],
    payload: Vec<f32>,
    /// Frames lost so far (sequence gaps).
    pub gaps: GapCounter,
}

/// Waits until `fd` is readable, at most `timeout` (zero: just checks). `Ok(false)` when
/// it is not; an interrupting signal counts as not readable.
fn readable(fd: i32, timeout: Duration) -> std::io::Result<bool> {
    let mut p = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
    // SAFETY: one pollfd we own, count 1.
    let n = unsafe { libc::poll(&mut p, 1, ms) };
    if n < 0 {
        let e = std::io::Error::last_os_error();
        return if e.kind() == ErrorKind::Interrupted {
            Ok(false)
        } else {
            Err(e)
        };
    }
    Ok(n > 0)
}

impl UdsFrameSource {
    /// Binds `path` (a stale socket file there is removed first).
    pub fn bind(path: &Path) -> Result<Self, IpcError> {
        if path.exists() {
            let _ = std::fs::remove_file(path);
        }
        let listener = UnixListener::bind(path)
            .map_err(|e| io_err(format!("binding {}", path.display()), e))?;
        Ok(Self {
            path: path.to_path_buf(),
            listener,
            stream: None,
            header: [0; HEADER_BYTES],
            payload: Vec::new(),
            gaps: GapCounter::default(),
        })
    }

    /// Sleeps until a frame arrives (or `deadline`; zero polls), then hands every frame
    /// already there to `on_frame` with the instant it was read in full
    /// (CLOCK_MONOTONIC ns). A writer that hangs up or sends a header that cannot be
    /// framed is dropped (logged) and the next one accepted.
    pub fn wait(
        &mut self,
        deadline: Duration,
        mut on_frame: impl FnMut(&FrameHeader, &[f32], u64),
    ) -> Result<Wake, IpcError> {
        let Some(stream) = &mut self.stream else {
            if readable(self.listener.as_raw_fd(), deadline)
                .map_err(|e| io_err("waiting for a writer", e))?
            {
                let (s, _) = self
                    .listener
                    .accept()
                    .map_err(|e| io_err(format!("accepting on {}", self.path.display()), e))?;
                self.stream = Some(s);
            }
            return Ok(Wake::Silent);
        };
        let mut wait = deadline;
        let mut result = Wake::Silent;
        if deadline.is_zero() {
            // Busy polling: spin on a non-blocking poll(2) for up to BUSY_SPIN, as the
            // shared-memory subscriber spins on its queue.
            let t = Instant::now();
            while !readable(stream.as_raw_fd(), Duration::ZERO).unwrap_or(true)
                && t.elapsed() < BUSY_SPIN
            {
                std::hint::spin_loop();
            }
        }
        loop {
            match readable(stream.as_raw_fd(), wait) {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => return Err(io_err("waiting for a frame", e)),
            }
            wait = Duration::ZERO;
            match read_frame(stream, &mut self.header, &mut self.payload) {
                Ok(h) => {
                    let at = super::monotonic_ns();
                    self.gaps.see(h.sequence);
                    on_frame(&h, &self.payload, at);
                    result = Wake::Frames;
                }
                Err(why) => {
                    tracing::warn!(
                        "frame socket {}: {why}; waiting for a new writer",
                        self.path.display()
                    );
                    self.stream = None;
                    break;
                }
            }
        }
        Ok(result)
    }
}

impl FrameSource for UdsFrameSource {
    fn wait(
        &mut self,
        deadline: Duration,
        on_frame: &mut dyn FnMut(&FrameHeader, &[f32], u64),
    ) -> Result<Wake, IpcError> {
        UdsFrameSource::wait(self, deadline, on_frame)
    }

    fn lost(&self) -> u64 {
        self.gaps.lost
    }
}

impl Drop for UdsFrameSource {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Reads one header and its payload (blocking: the writer sends a frame in one write).
fn read_frame(
    s: &mut UnixStream,
    header: &mut [u8; HEADER_BYTES],
    payload: &mut Vec<f32>,
) -> Result<FrameHeader, String> {
    s.read_exact(header).map_err(|e| match e.kind() {
        ErrorKind::UnexpectedEof => "the writer hung up".to_string(),
        _ => format!("reading a header: {e}"),
    })?;
    let h = header_from(header);
    let n = h.channels as usize * h.samples as usize;
    if n > MAX_VALUES {
        return Err(format!(
            "a header announces {} × {} values, more than {MAX_VALUES}",
            h.channels, h.samples
        ));
    }
    payload.resize(n, 0.0);
    // SAFETY: the f32 buffer viewed as its 4·n bytes; every bit pattern is a valid f32,
    // and the view ends before the buffer is used again.
    let bytes = unsafe { std::slice::from_raw_parts_mut(payload.as_mut_ptr().cast::<u8>(), 4 * n) };
    s.read_exact(bytes)
        .map_err(|e| format!("reading a payload of {n} values: {e}"))?;
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every field survives the byte layout.
    #[test]
    fn header_round_trips_through_its_bytes() {
        let h = FrameHeader {
            version: 1,
            channels: 4,
            samples: 1024,
            measurement_channel: 2,
            sequence: 77,
            first_sample: 77 * 1024,
            sample_rate_hz: 10_000.0,
            send_time_ns: 123_456_789,
            speed_rpm: 1000.25,
            load_nm: -50.5,
            angle_driving_rad: 12.5,
            angle_driven_rad: 9.125,
            crack_state_id: 3,
            crack_since_sample: 99,
            ..Default::default()
        };
        assert_eq!(header_from(&header_bytes(&h)), h);
    }

    /// Frames written by the sender arrive in order with their payloads, and a writer
    /// that hangs up is dropped without an error.
    #[test]
    fn frames_cross_the_socket_in_order() {
        let path = std::env::temp_dir().join(format!("gw-uds-test-{}.sock", std::process::id()));
        let mut src = UdsFrameSource::bind(&path).unwrap();
        let writer = std::thread::spawn({
            let path = path.clone();
            move || {
                let mut tx = UdsFrameSender::connect(&path, Duration::from_secs(5)).unwrap();
                for seq in 0..5u64 {
                    let h = FrameHeader {
                        channels: 2,
                        samples: 3,
                        sequence: seq,
                        ..Default::default()
                    };
                    tx.send(h, 6, |i| (seq * 10 + i as u64) as f32).unwrap();
                }
            }
        });
        let mut got = Vec::new();
        let t = Instant::now();
        while got.len() < 5 && t.elapsed() < Duration::from_secs(5) {
            src.wait(Duration::from_millis(50), |h, p, at| {
                assert!(at >= h.send_time_ns);
                got.push((h.sequence, p.to_vec()));
            })
            .unwrap();
        }
        writer.join().unwrap();
        assert_eq!(got.len(), 5);
        for (i, (seq, p)) in got.iter().enumerate() {
            assert_eq!(*seq, i as u64);
            let want: Vec<f32> = (0..6).map(|j| (i * 10 + j) as f32).collect();
            assert_eq!(p, &want);
        }
        // The writer is gone: the next wait drops the connection quietly.
        assert_eq!(
            src.wait(Duration::from_millis(50), |_, _, _| {}).unwrap(),
            Wake::Silent
        );
        assert_eq!(src.gaps.lost, 0);
    }
}

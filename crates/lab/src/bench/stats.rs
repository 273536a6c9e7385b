//! Latency summaries of `gearctl bench`: per-frame stamps into hdrhistogram percentiles,
//! and the JSON shape other tools read (`receive`, `decision`, `frames_per_s`, `sent`,
//! `received`, `lost`; percentiles as `median_us` … `max_us`). Keep the key names.

use gearwatch_ipc::stamps::FrameStamp;
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Percentiles of one latency (µs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    pub median_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    /// Frames the figures are over.
    pub count: u64,
}

/// Latencies in nanoseconds, 3 significant digits, 1 ns to 100 s.
pub struct Latencies(Histogram<u64>);

impl Default for Latencies {
    fn default() -> Self {
        // cannot fail: 1 ≤ low, high ≥ 2·low, sigfig 3 ≤ 5 are valid bounds.
        Self(
            Histogram::new_with_bounds(1, 100_000_000_000, 3).unwrap_or_else(|_| {
                Histogram::new(3).unwrap_or_else(|_| unreachable!("3 significant figures"))
            }),
        )
    }
}

impl Latencies {
    /// Adds one latency (ns); values beyond the range are clamped to it.
    pub fn record(&mut self, ns: u64) {
        self.0.saturating_record(ns.max(1));
    }

    /// The summary in microseconds (zeros when empty).
    pub fn percentiles(&self) -> Percentiles {
        let h = &self.0;
        if h.is_empty() {
            return Percentiles::default();
        }
        let q = |p: f64| h.value_at_quantile(p) as f64 / 1e3;
        Percentiles {
            median_us: q(0.5),
            p90_us: q(0.9),
            p99_us: q(0.99),
            p999_us: q(0.999),
            max_us: h.max() as f64 / 1e3,
            count: h.len(),
        }
    }
}

/// One transport's result in one mode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransportResult {
    /// Send → the detector has the frame.
    pub receive: Percentiles,
    /// Send → the detector's work on it (and any revolution it completes) is done.
    pub decision: Percentiles,
    /// The same two over the frames that completed a revolution.
    pub decision_frames: DecisionFrames,
    /// Frames received per second of the measured span.
    pub frames_per_s: f64,
    pub sent: u64,
    pub received: u64,
    pub lost: u64,
    /// Stamps that arrived out of sequence order (0 when delivery was in order).
    pub out_of_order: u64,
    /// Medians of send → receive per minute (long runs; empty below one minute).
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub receive_median_per_minute_us: Vec<f64>,
}

/// Latencies of the frames whose handling judged a revolution.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DecisionFrames {
    pub receive: Percentiles,
    pub decision: Percentiles,
}

/// Summarises the stamps of frames `first..first + sent`; stamps of other frames
/// (warm-up, trailing) are ignored.
pub fn summarise(stamps: &[FrameStamp], first: u64, sent: u64) -> TransportResult {
    let (mut rx, mut dec, mut rx_d, mut dec_d) = (
        Latencies::default(),
        Latencies::default(),
        Latencies::default(),
        Latencies::default(),
    );
    let in_run = |s: &&FrameStamp| s.sequence >= first && s.sequence < first + sent;
    let mut prev: Option<u64> = None;
    let mut out_of_order = 0;
    let (mut t_lo, mut t_hi) = (u64::MAX, 0u64);
    let mut minutes: Vec<Latencies> = Vec::new();
    let mut received = 0;
    let mut t_start: Option<u64> = None;
    for s in stamps.iter().filter(in_run) {
        received += 1;
        if prev.is_some_and(|p| s.sequence <= p) {
            out_of_order += 1;
        }
        prev = Some(s.sequence);
        let r = s.receive_ns.saturating_sub(s.send_ns);
        let d = s.done_ns.saturating_sub(s.send_ns);
        rx.record(r);
        dec.record(d);
        if s.revolutions > 0 {
            rx_d.record(r);
            dec_d.record(d);
        }
        t_lo = t_lo.min(s.receive_ns);
        t_hi = t_hi.max(s.receive_ns);
        let t0 = *t_start.get_or_insert(s.send_ns);
        let minute = (s.send_ns.saturating_sub(t0) / 60_000_000_000) as usize;
        if minutes.len() <= minute {
            minutes.resize_with(minute + 1, Latencies::default);
        }
        minutes[minute].record(r);
    }
    let span = t_hi.saturating_sub(t_lo) as f64 / 1e9;
    // Only whole minutes count (the last, partial one would be noisy).
    let per_minute = if minutes.len() > 1 {
        minutes[..minutes.len() - 1]
            .iter()
            .map(|m| m.percentiles().median_us)
            .collect()
    } else {
        Vec::new()
    };
    TransportResult {
        receive: rx.percentiles(),
        decision: dec.percentiles(),
        decision_frames: DecisionFrames {
            receive: rx_d.percentiles(),
            decision: dec_d.percentiles(),
        },
        frames_per_s: if span > 0.0 {
            (received.max(1) - 1) as f64 / span
        } else {
            0.0
        },
        sent,
        received,
        lost: sent.saturating_sub(received),
        out_of_order,
        receive_median_per_minute_us: per_minute,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stamp(seq: u64, send: u64, rx: u64, done: u64, revs: u32) -> FrameStamp {
        FrameStamp {
            sequence: seq,
            send_ns: send,
            receive_ns: rx,
            done_ns: done,
            revolutions: revs,
            rejected: 0,
        }
    }

    /// Percentiles against a hand count: 1000 frames with receive latencies 1..=1000 µs.
    #[test]
    fn percentiles_match_a_hand_count() {
        let stamps: Vec<FrameStamp> = (0..1000u64)
            .map(|i| {
                let send = i * 2_000_000;
                stamp(
                    i,
                    send,
                    send + (i + 1) * 1000,
                    send + (i + 1) * 2000,
                    (i % 10 == 0) as u32,
                )
            })
            .collect();
        let r = summarise(&stamps, 0, 1000);
        let close = |a: f64, b: f64| (a - b).abs() <= 0.002 * b;
        assert!(close(r.receive.median_us, 500.0), "{}", r.receive.median_us);
        assert!(close(r.receive.p90_us, 900.0), "{}", r.receive.p90_us);
        assert!(close(r.receive.p99_us, 990.0), "{}", r.receive.p99_us);
        assert!(close(r.receive.max_us, 1000.0), "{}", r.receive.max_us);
        assert!(
            close(r.decision.median_us, 1000.0),
            "{}",
            r.decision.median_us
        );
        assert_eq!(r.decision_frames.receive.count, 100);
        assert_eq!(
            (r.sent, r.received, r.lost, r.out_of_order),
            (1000, 1000, 0, 0)
        );
    }

    /// Frames outside the measured run are ignored, missing ones counted lost, and a
    /// sequence that goes back counted out of order.
    #[test]
    fn losses_and_order_are_counted() {
        let stamps = vec![
            stamp(4, 0, 10, 20, 0),
            stamp(5, 0, 10, 20, 0),
            stamp(7, 0, 10, 20, 0),
            stamp(6, 0, 10, 20, 0),
            stamp(20, 0, 10, 20, 0),
        ];
        let r = summarise(&stamps, 5, 4);
        assert_eq!((r.received, r.lost, r.out_of_order), (3, 1, 1));
    }
}

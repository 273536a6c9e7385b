//! A detector's frame path, apart from the frame source (so that the source's callback
//! can borrow it): each frame checked, handed to the [`Monitor`], timed and stamped;
//! and which channels are judged.

use super::DaemonError;
use gearwatch_config::Config;
use gearwatch_detect::tach_stream::KeyAngles;
use gearwatch_detect::{Event, Feed, FrameFault, Monitor};
use gearwatch_ipc::detector::Latency;
use gearwatch_ipc::stamps::FrameStamp;
use gearwatch_ipc::{FrameHeader, monotonic_ns};
use std::time::Instant;

/// The judged channels: the one `[detector] channel` names, or the header's
/// measurement channel when it is empty (`[None]`), or every channel of the gearbox
/// for "all", each judged on its own. An unknown name is an error naming it.
pub fn judged_channels(cfg: &Config) -> Result<Vec<Option<usize>>, DaemonError> {
    let want = &cfg.detector.channel;
    if want.is_empty() {
        return Ok(vec![None]);
    }
    let names = cfg.channel_names();
    if want == gearwatch_detect::settings::ALL_CHANNELS {
        return Ok((0..names.len()).map(Some).collect());
    }
    names
        .iter()
        .position(|n| n == want)
        .map(|i| vec![Some(i)])
        .ok_or_else(|| {
            DaemonError::Invalid(format!(
                "detector.channel = {want:?}: not a channel; the channels are {} (or \"all\")",
                names.join(", ")
            ))
        })
}

/// The frame path: what each frame goes through, apart from the subscriber (so that
/// the subscriber's callback can borrow it).
pub struct FramePath {
    pub monitor: Monitor,
    /// Configured channel (`None`: the header's measurement channel).
    pub channel: Option<usize>,
    /// The channel the latest frame was read from.
    pub last_channel: usize,
    pub events: Vec<Event>,
    pub rejected: u64,
    pub latency: Latency,
    pub frame_to_decision_us: f64,
    /// Receive and stamp only; the monitor sees no frame (transport benchmarks).
    pub transport_only: bool,
    /// The gear pair's teeth [driving, driven], for frames whose angles come from key
    /// phasors.
    teeth: [u32; 2],
    /// Their angles, rebuilt across frames (made at the first such frame).
    keys: Option<KeyAngles>,
    t0: Instant,
}

impl FramePath {
    /// `teeth` = [driving, driven] of the monitored pair.
    pub fn new(monitor: Monitor, channel: Option<usize>, teeth: [u32; 2]) -> Self {
        Self {
            monitor,
            channel,
            last_channel: 0,
            events: Vec::new(),
            rejected: 0,
            latency: Latency::default(),
            frame_to_decision_us: 0.0,
            transport_only: false,
            teeth,
            keys: None,
            t0: Instant::now(),
        }
    }

    /// Seconds since the path was built (the monitor's clock).
    pub fn now(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
    }

    /// One frame, received at `receive_ns` (CLOCK_MONOTONIC): checked, handed to the
    /// monitor, timed. Returns its stamps. The monitor judges a frame when the next one
    /// arrives (it needs that frame's first angles to place its last samples), so the
    /// revolutions a frame completes are judged, and counted here, one frame later.
    pub fn on_frame(&mut self, h: &FrameHeader, payload: &[f32], receive_ns: u64) -> FrameStamp {
        let recv = Instant::now();
        let mut stamp = FrameStamp {
            sequence: h.sequence,
            send_ns: h.send_time_ns,
            receive_ns,
            ..Default::default()
        };
        let channel = self.channel.unwrap_or(h.measurement_channel as usize);
        if h.angles_from_key_phasors() {
            self.on_key_frame(h, payload, channel, &mut stamp);
        } else {
            self.keys = None;
            // The wire checks here; the value checks are the monitor's own (one pass over
            // the samples per frame), its rejection seen in its feed afterwards.
            let f = match h.frame_in(payload, channel) {
                Ok(f) => f,
                Err(fault) => {
                    self.reject(fault, &mut stamp);
                    return stamp;
                }
            };
            self.last_channel = channel;
            if !self.transport_only {
                let now = self.now();
                let before = self.monitor.revolutions();
                self.monitor.push_frame(&f, now, &mut self.events);
                stamp.revolutions = (self.monitor.revolutions() - before) as u32;
                if matches!(self.monitor.feed(), Feed::Malformed(_)) {
                    self.rejected += 1;
                    stamp.rejected = 1;
                }
            }
        }
        let us = recv.elapsed().as_secs_f64() * 1e6;
        self.latency = Latency {
            last: us,
            max: self.latency.max.max(us),
        };
        stamp.done_ns = monotonic_ns();
        self.frame_to_decision_us = stamp.done_ns.saturating_sub(h.send_time_ns) as f64 / 1e3;
        stamp
    }

    /// NOT_OK with the fault as the reason (the monitor logs it once).
    fn reject(&mut self, fault: FrameFault, stamp: &mut FrameStamp) {
        self.rejected += 1;
        self.monitor
            .reject_frame(fault, self.now(), &mut self.events);
        stamp.rejected = 1;
        stamp.done_ns = monotonic_ns();
    }

    /// A frame whose angles come from its key-phasor channels: checked, its angles
    /// rebuilt across frames ([`KeyAngles`]), and every frame whose angles are now known
    /// handed to the monitor (a frame or two after it arrived).
    fn on_key_frame(
        &mut self,
        h: &FrameHeader,
        payload: &[f32],
        channel: usize,
        stamp: &mut FrameStamp,
    ) {
        let k = match h.key_frame(payload, channel) {
            Ok(k) => k,
            Err(fault) => return self.reject(fault, stamp),
        };
        self.last_channel = channel;
        if self.transport_only {
            return;
        }
        let now = self.now();
        let before = self.monitor.revolutions();
        let keys = self.keys.get_or_insert_with(|| KeyAngles::new(self.teeth));
        let (monitor, events) = (&mut self.monitor, &mut self.events);
        let mut malformed = false;
        let r = keys.push(&k, |f| {
            monitor.push_frame(f, now, events);
            malformed |= matches!(monitor.feed(), Feed::Malformed(_));
        });
        stamp.revolutions = (self.monitor.revolutions() - before) as u32;
        if let Err(e) = r {
            return self.reject(FrameFault::KeyAngles(e), stamp);
        }
        if malformed {
            self.rejected += 1;
            stamp.rejected = 1;
        }
    }
}

//! A detector's monitor in steady state, fed [`Replay`] frames in process: what the
//! detector compute bench (`cargo bench --bench detector`) and the zero-allocation test
//! measure. The reference is built at once (the daemon builds it on a worker) and the
//! baseline learnt from the replayed healthy frames, so every later frame takes the
//! production path: residual, resampling, and for each revolution it completes the
//! averages, order filters, matched filters, indicators and the alarm state machine.

use super::replay::Replay;
use gearwatch_config::Config;
use gearwatch_detect::reference::reference_for;
use gearwatch_detect::{Event, FrameIn, Monitor};
use gearwatch_ipc::FrameHeader;
use gearwatch_model::rotor::SimError;

/// Frames fed at most while waiting for the baseline (it needs ~720 revolutions, about
/// 590 frames of 1024 samples at the defaults).
const MAX_LEARNING_FRAMES: u64 = 20_000;

/// A monitor past learning, and the frames that feed it.
pub struct SteadyMonitor {
    pub monitor: Monitor,
    replay: Replay,
    seq: u64,
    buf: Vec<f32>,
    /// Events of the latest frame (kept to reuse its buffer).
    pub events: Vec<Event>,
}

impl SteadyMonitor {
    /// Builds the reference and learns the baseline on healthy frames of `frame_samples`.
    pub fn new(cfg: &Config, frame_samples: usize) -> Result<Self, SimError> {
        let gb = cfg.gearbox();
        let nch = gb.channel_names().len();
        let replay = Replay::new(cfg, frame_samples, nch)?;
        let mut s = Self {
            monitor: Monitor::new("bench", cfg.detector.clone()),
            replay,
            seq: 0,
            buf: Vec::new(),
            events: Vec::new(),
        };
        while s.seq < MAX_LEARNING_FRAMES {
            if let Some(point) = s.monitor.wanted_reference() {
                let ch = s.replay.header(0).measurement_channel as usize;
                let r = reference_for(&gb, &cfg.detector, point, ch)?;
                s.monitor.set_reference(r, None);
            }
            s.frame();
            let st = s.monitor.status();
            if st.baseline_ready && st.state != gearwatch_detect::State::NotOk {
                return Ok(s);
            }
        }
        Err(SimError::Invalid(format!(
            "no steady state after {MAX_LEARNING_FRAMES} frames: {}",
            s.monitor.status().reason
        )))
    }

    /// The learnt monitor, the frames and the next frame's sequence number, to drive
    /// the monitor another way (the bad-input tests feed it through the daemon's
    /// `FramePath`).
    pub fn into_parts(self) -> (Monitor, Replay, u64) {
        (self.monitor, self.replay, self.seq)
    }

    /// Pushes the next frame; returns the revolutions judged meanwhile.
    pub fn frame(&mut self) -> u64 {
        self.prepare();
        self.push()
    }

    /// Writes the next frame's payload into the frame buffer (outside a bench's timing).
    pub fn prepare(&mut self) {
        let values = self.replay.values();
        let seq = self.seq;
        self.buf.clear();
        self.buf
            .extend((0..values).map(|i| self.replay.value(seq, i)));
    }

    /// Hands the prepared frame to the monitor: the detector's work per frame. Returns
    /// the revolutions judged meanwhile (the monitor judges a frame when the next one
    /// arrives).
    pub fn push(&mut self) -> u64 {
        let h = self.replay.header(self.seq);
        let (ch, n) = (h.measurement_channel as usize, h.samples as usize);
        let f = frame_in(&h, &self.buf[ch * n..(ch + 1) * n]);
        let before = self.monitor.revolutions();
        self.events.clear();
        // The monitor's clock: the frame's own time, so no deadline fires.
        let now = h.first_sample as f64 / h.sample_rate_hz;
        self.monitor.push_frame(&f, now, &mut self.events);
        self.seq += 1;
        self.monitor.revolutions() - before
    }

    /// The prepared frame's header and its measurement channel's samples, for feeding
    /// other monitors the same frame ([`super::fleet_steady`]); [`SteadyMonitor::advance`]
    /// moves on to the next.
    pub fn prepared(&self) -> (FrameHeader, &[f32]) {
        let h = self.replay.header(self.seq);
        let ch = h.measurement_channel as usize;
        let n = h.samples as usize;
        (h, &self.buf[ch * n..(ch + 1) * n])
    }

    /// Moves on to the next frame without feeding this monitor.
    pub fn advance(&mut self) {
        self.seq += 1;
    }
}

/// The monitor's view of a replayed frame: its header's fields and the measurement
/// channel's samples.
pub fn frame_in<'a>(h: &FrameHeader, samples: &'a [f32]) -> FrameIn<'a> {
    FrameIn {
        sequence: h.sequence,
        first_sample: h.first_sample,
        sample_rate_hz: h.sample_rate_hz,
        speed_rpm: h.speed_rpm,
        load_nm: h.load_nm,
        angle_driving_rad: h.angle_driving_rad,
        angle_driven_rad: h.angle_driven_rad,
        hunting_known: true,
        samples,
    }
}

//! The frames `gearctl bench` sends: a stretch of the simulator's output replayed in a
//! loop. A detector must see frames at hundreds per second (far above what the model
//! computes live), with angles that stay continuous and a signal that matches them, so
//! the loop is exactly one hunting period of the gear pair (lcm of the tooth counts in
//! mesh periods, 9000 samples at the defaults): every gear and tooth pair is back where
//! it started and the replayed signal is what the gearbox would produce. The ideal
//! gearbox with measurement noise: the detector does its full production work on it.

use crate::config::Config;
use crate::ipc::{FORMAT_VERSION, FrameHeader};
use crate::rotor::SimError;
use crate::rotor::sim::{Block, SimOptions, Simulator, noise_sigma_for_snr};

/// Seconds simulated and discarded before the loop starts (start-up transient).
const SETTLE_S: f64 = 1.0;

/// One hunting period of the simulator's output, f32, in frame order.
#[derive(Debug, Clone)]
pub struct Replay {
    /// Loop length (samples).
    pub period: usize,
    /// `channels[c][i]`: the loop's sample i of source channel c.
    channels: Vec<Vec<f32>>,
    /// Which source channel each frame channel carries: the model's channels in order,
    /// repeated when more are asked for.
    map: Vec<usize>,
    /// The measurement channel (same index in frames and model).
    measurement: usize,
    frame_samples: usize,
    fs: f64,
    speed_rpm: f64,
    load_nm: f64,
    /// Angles at the loop's first sample and their rates (rad/s).
    angle0: [f64; 2],
    rate: [f64; 2],
}

/// Greatest common divisor.
fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 { a } else { gcd(b, a % b) }
}

impl Replay {
    /// Simulates the configured gearbox (ideal, healthy, noise at the config's SNR) and
    /// keeps one hunting period. Frames carry `channels` channels of `frame_samples`
    /// samples: the model's channels in order (repeated if more are asked for than it
    /// has), which must include the measurement channel.
    pub fn new(cfg: &Config, frame_samples: usize, channels: usize) -> Result<Self, SimError> {
        if frame_samples == 0 || channels == 0 {
            return Err(SimError::Invalid(format!(
                "frames of {channels} channels × {frame_samples} samples: both must be > 0"
            )));
        }
        let gb = cfg.gearbox();
        let mut opts = SimOptions::nominal(&gb);
        opts.plant = false;
        let (n1, n2) = (
            cfg.gears.driving.teeth as u64,
            cfg.gears.driven.teeth as u64,
        );
        let fs = cfg.simulation.output_rate_hz;
        // Hunting period: lcm(N1, N2) mesh periods = N2/gcd pinion revolutions.
        let revs = n2 / gcd(n1, n2);
        let samples = revs as f64 * fs * 60.0 / opts.speed_rpm;
        let period = samples.round() as usize;
        if (samples - period as f64).abs() > 1e-6 * samples || period == 0 {
            return Err(SimError::Invalid(format!(
                "the hunting period is {samples:.4} samples at {} rpm and {fs} Hz, not a whole \
                 number: the replay would jump (choose a speed that makes it whole)",
                opts.speed_rpm
            )));
        }
        opts.noise_sigma = Some(noise_sigma_for_snr(
            &gb,
            &opts,
            cfg.simulation.noise_snr_db,
            1.0,
        )?);
        let mut sim = Simulator::new(&gb, &opts)?;
        let mut b = Block::default();
        let skip = (SETTLE_S * fs) as usize;
        sim.run(skip + period, &mut b);
        let nch = b.channels.len();
        let m = sim.measurement;
        if m >= channels {
            return Err(SimError::Invalid(format!(
                "frames of {channels} channels: the measurement channel is channel {m} of the \
                 model's {nch}, so frames need at least {} (the detector's reference is built \
                 for the channel the header names)",
                m + 1
            )));
        }
        let map = (0..channels).map(|c| c % nch).collect();
        let (w1, w2) = (
            opts.speed_rpm * std::f64::consts::TAU / 60.0,
            opts.speed_rpm * std::f64::consts::TAU / 60.0 * n1 as f64 / n2 as f64,
        );
        Ok(Self {
            period,
            channels: b
                .channels
                .iter()
                .map(|c| c[skip..].iter().map(|v| *v as f32).collect())
                .collect(),
            map,
            measurement: m,
            frame_samples,
            fs,
            speed_rpm: opts.speed_rpm,
            load_nm: opts.load_nm,
            angle0: [b.angle[0][skip], b.angle[1][skip]],
            rate: [w1, w2],
        })
    }

    /// Channels per frame.
    pub fn channels(&self) -> usize {
        self.map.len()
    }

    /// Samples per channel per frame.
    pub fn samples(&self) -> usize {
        self.frame_samples
    }

    /// Values per frame.
    pub fn values(&self) -> usize {
        self.map.len() * self.frame_samples
    }

    /// The header of frame `seq` (send time left 0: the transport stamps it).
    pub fn header(&self, seq: u64) -> FrameHeader {
        let first = seq * self.frame_samples as u64;
        let t = first as f64 / self.fs;
        FrameHeader {
            version: FORMAT_VERSION,
            channels: self.map.len() as u32,
            samples: self.frame_samples as u32,
            measurement_channel: self.measurement as u32,
            sequence: seq,
            first_sample: first,
            sample_rate_hz: self.fs,
            send_time_ns: 0,
            speed_rpm: self.speed_rpm,
            load_nm: self.load_nm,
            angle_driving_rad: self.angle0[0] + self.rate[0] * t,
            angle_driven_rad: self.angle0[1] + self.rate[1] * t,
            crack_state_id: 0,
            crack_since_sample: 0,
        }
    }

    /// Value `i` (channel-major) of frame `seq`.
    #[inline]
    pub fn value(&self, seq: u64, i: usize) -> f32 {
        let (c, j) = (i / self.frame_samples, i % self.frame_samples);
        let s = (seq as usize * self.frame_samples + j) % self.period;
        self.channels[self.map[c]][s]
    }
}

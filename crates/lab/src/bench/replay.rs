//! The frames `gearctl bench` sends: a stretch of the simulator's output replayed in a
//! loop. A detector must see frames at hundreds per second (far above what the model
//! computes live), with angles that stay continuous and a signal that matches them, so
//! the loop is exactly one hunting period of the gear pair (lcm of the tooth counts in
//! mesh periods, 9000 samples at the defaults): every gear and tooth pair is back where
//! it started and the replayed signal is what the gearbox would produce. The ideal
//! gearbox with measurement noise: the detector does its full production work on it.
//!
//! The noise is not looped with the signal: a noise realisation repeated every hunting
//! period (11 revolutions) does not average out of the synchronous averages, and the
//! detector raised ALERT on the healthy replay. It comes from its own table of
//! [`NOISE_LEN`] samples (longer than the detector's learning), read at the frame's
//! global sample index.

use gearwatch_config::Config;
use gearwatch_ipc::{FORMAT_VERSION, FrameHeader};
use gearwatch_model::rotor::SimError;
use gearwatch_model::rotor::sim::{Block, SimOptions, Simulator, noise_sigma_for_snr};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Seconds simulated and discarded before the loop starts (start-up transient).
const SETTLE_S: f64 = 1.0;

/// Length of the noise table (samples): 105 s at 10 kHz, beyond the ~720 revolutions
/// (59 s at the defaults) the detector learns on, so learning never sees noise twice.
pub const NOISE_LEN: usize = 1 << 20;

/// Offset between channels' reads of the noise table (odd, so channels never share a
/// sample at the same instant).
const CHANNEL_STRIDE: usize = 262_147;

/// Seed of the noise table (fixed: every bench run replays the same frames).
const NOISE_SEED: u64 = 0x6765_6172;

/// One hunting period of the simulator's output, f32, in frame order.
#[derive(Debug, Clone)]
pub struct Replay {
    /// Loop length (samples).
    pub period: usize,
    /// `channels[c][i]`: the loop's noiseless sample i of source channel c.
    channels: Vec<Vec<f32>>,
    /// Noise standard deviation of each source channel (the config's SNR).
    sigma: Vec<f32>,
    /// Standard normal samples, [`NOISE_LEN`] of them.
    noise: Vec<f32>,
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
        let sigma = noise_sigma_for_snr(&gb, &opts, cfg.simulation.noise_snr_db, 1.0)?;
        let mut rng = ChaCha8Rng::seed_from_u64(NOISE_SEED);
        let noise = (0..NOISE_LEN)
            .map(|_| StandardNormal.sample(&mut rng))
            .map(|v: f64| v as f32)
            .collect();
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
            sigma: sigma.iter().map(|&v| v as f32).collect(),
            noise,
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
            ..Default::default()
        }
    }

    /// Value `i` (channel-major) of frame `seq`.
    #[inline]
    pub fn value(&self, seq: u64, i: usize) -> f32 {
        let (c, j) = (i / self.frame_samples, i % self.frame_samples);
        let g = seq as usize * self.frame_samples + j;
        let src = self.map[c];
        let n = self.noise[(g + c * CHANNEL_STRIDE) % NOISE_LEN];
        self.channels[src][g % self.period] + self.sigma[src] * n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The signal repeats every hunting period, the noise does not: a sample and the one
    /// a period later differ by two independent noise draws (RMS √2·σ, within 10 % over
    /// 4000 pairs), and within one frame the noise has the configured σ.
    #[test]
    fn noise_does_not_loop_with_the_signal() {
        let cfg = Config::embedded();
        let nch = cfg.gearbox().channel_names().len();
        let r = Replay::new(&cfg, 1000, nch).expect("replay");
        let m = r.measurement;
        let sigma = r.sigma[r.map[m]] as f64;
        assert!(sigma > 0.0);
        // Frame seq covers samples seq·1000.., so frame seq + period (in samples, over
        // 1000) starts exactly one period later when period is a multiple of 1000.
        assert_eq!(
            r.period % 1000,
            0,
            "the default hunting period is whole frames"
        );
        let shift = (r.period / 1000) as u64;
        let mut sq = 0.0;
        let n = 4000;
        for k in 0..n {
            let (seq, i) = ((k / 1000) as u64, m * 1000 + k % 1000);
            let d = r.value(seq, i) as f64 - r.value(seq + shift, i) as f64;
            sq += d * d;
        }
        let rms = (sq / n as f64).sqrt();
        let expected = std::f64::consts::SQRT_2 * sigma;
        assert!(
            (rms / expected - 1.0).abs() < 0.1,
            "difference one period apart: RMS {rms:.4e}, expected {expected:.4e}"
        );
    }
}

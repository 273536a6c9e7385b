//! The recording options `gearctl analyze` and `gearctl replay` share: the file, the
//! channel judged, and where the shaft angles come from (the file's angle columns, a
//! tachometer channel, or a nominal speed). `open` reads and checks all of it before
//! anything is judged or published.

use anyhow::{Result, bail};
use gearwatch::config::Config;
use gearwatch::detect::offline::FRAME;
use gearwatch::detect::tach::{self, TachSpec};
use gearwatch::recording::{AngleSource, Recording, Track};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct RecordingArgs {
    /// The recording: `gearctl record`'s CSV or .npy, or plain CSV / .npy / WAV channels
    /// (a WAV's or a plain .npy's channels are named ch0, ch1, …).
    pub file: PathBuf,
    /// The channel to judge [default: detector.channel, else the measurement channel,
    /// else the recording's only channel].
    #[arg(long)]
    channel: Option<String>,
    /// Sample rate of a file without a time_s column (Hz); an .npy given a rate is read
    /// as plain channels.
    #[arg(long)]
    sample_rate_hz: Option<f64>,
    /// A WAV file's full-scale sample in m/s² (integer PCM: required; float: a factor).
    #[arg(long)]
    full_scale_m_s2: Option<f64>,
    /// Rebuild the shaft angles from this tachometer channel.
    #[arg(long, conflicts_with = "speed_rpm")]
    tach_channel: Option<String>,
    /// Tachometer pulses per revolution.
    #[arg(long, default_value_t = 1, requires = "tach_channel")]
    pulses_per_rev: u32,
    /// A pulse starts where the tachometer signal rises through this level [default:
    /// half-way between its lowest and highest value].
    #[arg(long, requires = "tach_channel")]
    tach_threshold: Option<f64>,
    /// Shaft angle at the first pulse (degrees; 0 = the instant the gears' teeth 0 meet).
    #[arg(long, default_value_t = 0.0, requires = "tach_channel")]
    tach_angle_deg: f64,
    /// The tachometer is on the driven shaft (default: the driving one).
    #[arg(long, requires = "tach_channel")]
    tach_on_driven: bool,
    /// No angles recorded: a constant driving speed (rpm) from angle 0 at the first sample.
    #[arg(long)]
    speed_rpm: Option<f64>,
    /// Load torque during the recording (N·m) [default: operating.load_torque_nm of the config].
    #[arg(long)]
    load_nm: Option<f64>,
}

/// A recording opened: its samples, the angle track, the judged channel (an index into
/// `rec.channels`), the model's channel it stands for, and the load.
pub struct Opened {
    pub rec: Recording,
    pub track: Track,
    pub channel: usize,
    pub model_channel: usize,
    pub load_nm: f64,
}

impl RecordingArgs {
    /// Reads the file and derives the angles; every error names the file and what in it.
    pub fn open(&self, cfg: &Config) -> Result<Opened> {
        let mut rec =
            Recording::load_scaled(&self.file, self.sample_rate_hz, self.full_scale_m_s2)?;
        let names = cfg.channel_names();
        // An .npy of `gearctl record` has no column names: its channels are the config's.
        if rec.channels.len() == names.len()
            && rec.angles.is_some()
            && rec
                .channels
                .iter()
                .enumerate()
                .all(|(k, c)| c.name == format!("ch{k}"))
        {
            for (c, n) in rec.channels.iter_mut().zip(&names) {
                c.name = n.clone();
            }
        }
        let teeth = [cfg.gears.driving.teeth, cfg.gears.driven.teeth];
        let source = match (&self.tach_channel, self.speed_rpm) {
            (Some(t), _) => {
                let ch = rec.channel(t)?;
                let threshold = self.tach_threshold.unwrap_or_else(|| {
                    let (lo, hi) = tach::span(&ch.values);
                    0.5 * (lo + hi)
                });
                AngleSource::Tach {
                    channel: t.clone(),
                    spec: TachSpec {
                        pulses_per_rev: self.pulses_per_rev,
                        threshold,
                        first_angle_rad: self.tach_angle_deg.to_radians(),
                    },
                    driven: self.tach_on_driven,
                }
            }
            (None, Some(s)) => AngleSource::Nominal { speed_rpm: s },
            (None, None) => AngleSource::Recorded,
        };
        let track = rec.track(&source, teeth)?;
        if track.driving.len() < 2 * FRAME {
            bail!(
                "{}: {} samples with angles: need at least two frames of {FRAME}",
                self.file.display(),
                track.driving.len()
            );
        }
        let channel = self.choose_channel(&rec, cfg)?;
        let name = &rec.channels[channel].name;
        let model_channel = match names.iter().position(|n| n == name) {
            Some(i) => i,
            None => {
                let m = &cfg.simulation.measurement_channel;
                eprintln!(
                    "gearctl: note: channel {name:?} is not one of the model's; judged as if it were at {m}"
                );
                names.iter().position(|n| n == m).unwrap_or(0)
            }
        };
        let load_nm = self.load_nm.unwrap_or(cfg.operating.load_torque_nm);
        if !load_nm.is_finite() {
            bail!("--load-nm {load_nm}: not a number");
        }
        Ok(Opened {
            rec,
            track,
            channel,
            model_channel,
            load_nm,
        })
    }

    /// The channel to judge: the one asked for, else the detector's, else the
    /// measurement channel, else the only channel that is not the tachometer.
    fn choose_channel(&self, rec: &Recording, cfg: &Config) -> Result<usize> {
        let index = |name: &str| -> Result<usize> {
            let c = rec.channel(name)?;
            Ok(rec
                .channels
                .iter()
                .position(|x| x.name == c.name)
                .unwrap_or(0))
        };
        if let Some(n) = &self.channel {
            return index(n);
        }
        for n in [&cfg.detector.channel, &cfg.simulation.measurement_channel] {
            if !n.is_empty()
                && let Ok(i) = index(n)
            {
                return Ok(i);
            }
        }
        let tach = self.tach_channel.as_deref();
        let rest: Vec<usize> = (0..rec.channels.len())
            .filter(|&i| Some(rec.channels[i].name.as_str()) != tach)
            .collect();
        match rest[..] {
            [i] => Ok(i),
            _ => bail!(
                "{}: give --channel: the recording has {} channels ({}) and none is the measurement channel {}",
                rec.path.display(),
                rest.len(),
                rest.iter()
                    .map(|&i| rec.channels[i].name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                cfg.simulation.measurement_channel
            ),
        }
    }
}

//! `gearctl analyze FILE`: a recording judged offline by the detector's own monitor.
//! Prints the alarm lines the daemon would have written (JSON lines) and a summary on
//! stderr, or with `--json` one JSON object with both. The angles come from the file,
//! a tachometer channel or a nominal speed (`gearwatch::recording`).

use anyhow::{Context, Result, bail};
use gearwatch::analyze;
use gearwatch::config::Config;
use gearwatch::detect::baselines::Baselines;
use gearwatch::detect::tach::TachSpec;
use gearwatch::recording::{AngleSource, Recording};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct AnalyzeArgs {
    /// The recording: `gearctl record`'s CSV or .npy, or plain CSV / .npy channels.
    file: PathBuf,
    /// Gearbox configuration (the model, the detector settings, the channel names).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine name in the alarm lines [default: machine.name from the config]
    #[arg(long)]
    machine: Option<String>,
    /// Stored baselines (a detector's --baseline file); without one the detector learns
    /// from the recording's start, as the daemon does.
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// The channel to judge [default: detector.channel, else the measurement channel,
    /// else the recording's only channel].
    #[arg(long)]
    channel: Option<String>,
    /// Sample rate of a file without a time_s column (Hz); an .npy given a rate is read
    /// as plain channels.
    #[arg(long)]
    sample_rate_hz: Option<f64>,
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
    /// Load torque during the recording (N·m) [default: operating.load_nm of the config].
    #[arg(long)]
    load_nm: Option<f64>,
    /// One JSON object (summary and alarm lines) instead of lines and a summary.
    #[arg(long)]
    json: bool,
}

pub fn run(a: AnalyzeArgs) -> Result<()> {
    let mut cfg = Config::load(a.config.as_deref())?;
    cfg.machine.name = cfg
        .machine_name(a.machine.as_deref())
        .map_err(anyhow::Error::msg)?;
    let mut rec = Recording::load(&a.file, a.sample_rate_hz)?;
    let names = cfg.channel_names();
    // An .npy of `gearctl record` has no column names: its channels are the config's.
    if rec.channels.len() == names.len()
        && rec
            .channels
            .iter()
            .enumerate()
            .all(|(k, c)| c.name == format!("ch{k}"))
        && rec.angles.is_some()
    {
        for (c, n) in rec.channels.iter_mut().zip(&names) {
            c.name = n.clone();
        }
    }
    let teeth = [cfg.gears.driving.teeth, cfg.gears.driven.teeth];
    let source = match (&a.tach_channel, a.speed_rpm) {
        (Some(t), _) => {
            let ch = rec.channel(t)?;
            let threshold = a.tach_threshold.unwrap_or_else(|| {
                let (lo, hi) = ch
                    .values
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                        (l.min(v), h.max(v))
                    });
                0.5 * (lo + hi)
            });
            AngleSource::Tach {
                channel: t.clone(),
                spec: TachSpec {
                    pulses_per_rev: a.pulses_per_rev,
                    threshold,
                    first_angle_rad: a.tach_angle_deg.to_radians(),
                },
                driven: a.tach_on_driven,
            }
        }
        (None, Some(s)) => AngleSource::Nominal { speed_rpm: s },
        (None, None) => AngleSource::Recorded,
    };
    let track = rec.track(&source, teeth)?;
    let ch = choose_channel(&rec, &cfg, a.channel.as_deref(), a.tach_channel.as_deref())?;
    let model_channel = match names.iter().position(|n| *n == ch.name) {
        Some(i) => i,
        None => {
            let m = &cfg.simulation.measurement_channel;
            eprintln!(
                "gearctl: note: channel {:?} is not one of the model's; judged as if it were at {m}",
                ch.name
            );
            names.iter().position(|n| n == m).unwrap_or(0)
        }
    };
    let baselines = match &a.baseline {
        Some(p) => Some(
            Baselines::from_json(
                &std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?,
            )
            .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?,
        ),
        None => None,
    };
    let load = a.load_nm.unwrap_or(cfg.operating.load_torque_nm);
    if track.driving.len() < 2 * gearwatch::detect::offline::FRAME {
        bail!(
            "{}: {} samples with angles: need at least two frames of {}",
            a.file.display(),
            track.driving.len(),
            gearwatch::detect::offline::FRAME
        );
    }
    let out = analyze::analyze(
        &cfg.offline_setup(),
        &rec,
        ch,
        &track,
        load,
        model_channel,
        baselines.as_ref(),
    )?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    for c in &out.changes {
        println!("{}", serde_json::to_string(c)?);
    }
    let alarms = out
        .changes
        .iter()
        .filter(|c| {
            matches!(
                c.state,
                gearwatch::detect::State::Alert | gearwatch::detect::State::Danger
            ) && c.event == gearwatch::detect::EventKind::StateChange
        })
        .count();
    eprintln!(
        "{}: {} frames ({:.1} s, {} revolutions) of channel {}; {} alarm line(s); ends {}; baseline {}",
        a.file.display(),
        out.frames,
        out.seconds,
        out.revolutions,
        ch.name,
        alarms,
        out.final_state.as_str(),
        if out.from_stored_baseline {
            "stored"
        } else {
            "learnt from the recording"
        }
    );
    Ok(())
}

/// The channel to judge: the one asked for, else the detector's, else the measurement
/// channel, else the only channel that is not the tachometer.
fn choose_channel<'a>(
    rec: &'a Recording,
    cfg: &Config,
    asked: Option<&str>,
    tach: Option<&str>,
) -> Result<&'a gearwatch::recording::Channel> {
    if let Some(n) = asked {
        return Ok(rec.channel(n)?);
    }
    for n in [&cfg.detector.channel, &cfg.simulation.measurement_channel] {
        if !n.is_empty()
            && let Ok(c) = rec.channel(n)
        {
            return Ok(c);
        }
    }
    let rest: Vec<_> = rec
        .channels
        .iter()
        .filter(|c| Some(c.name.as_str()) != tach)
        .collect();
    match rest[..] {
        [c] => Ok(c),
        _ => bail!(
            "{}: give --channel: the recording has {} channels ({}) and none is the measurement channel {}",
            a_path(rec),
            rest.len(),
            rest.iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            cfg.simulation.measurement_channel
        ),
    }
}

fn a_path(rec: &Recording) -> String {
    rec.path.display().to_string()
}

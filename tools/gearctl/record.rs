//! `gearctl record`: subscribes to a machine's frames and writes S seconds of signal
//! (sample time) to CSV or NumPy `.npy`, one row per sample: time, both shaft angles,
//! then every channel. Reports sequence gaps. CSV rows are written as frames arrive;
//! SIGINT/SIGTERM end a recording early with what it has (and its iceoryx2 ports closed).

use anyhow::{Context, Result, bail};
use gearwatch::config::Config;
use gearwatch::ipc::{
    self,
    subscribe::{FrameSubscriber, Wake},
};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct RecordArgs {
    /// Gearbox configuration (for the channel names).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine name [default: machine.name from the config]
    #[arg(long)]
    machine: Option<String>,
    /// Seconds of signal to record (sample time, not wall time).
    #[arg(long)]
    seconds: f64,
    /// Write CSV here.
    #[arg(long, conflicts_with = "npy")]
    csv: Option<PathBuf>,
    /// Write a NumPy .npy array (float64, rows × columns) here.
    #[arg(long)]
    npy: Option<PathBuf>,
    /// Start at this sample index (frame header `first_sample` counting; earlier samples
    /// are skipped), e.g. to record the same stretch of two machines.
    #[arg(long, default_value_t = 0)]
    from_sample: u64,
    /// Give up when no frame arrives for this long (s).
    #[arg(long, default_value_t = 5.0)]
    timeout_s: f64,
}

/// Where the rows go: CSV is written as the frames arrive (a long recording needs no
/// memory); `.npy` needs its row count up front, so its rows are kept until the end.
enum Sink {
    Csv(std::io::BufWriter<std::fs::File>),
    Npy(Vec<f64>),
}

pub fn run(a: RecordArgs) -> Result<()> {
    let cfg = Config::load(a.config.as_deref())?;
    let machine = cfg
        .machine_name(a.machine.as_deref())
        .map_err(anyhow::Error::msg)?;
    anyhow::ensure!(
        a.seconds.is_finite() && a.seconds > 0.0,
        "--seconds {}: must be > 0",
        a.seconds
    );
    let mut sink = match (&a.csv, &a.npy) {
        (Some(p), _) => Sink::Csv(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))?,
        )),
        (None, Some(_)) => Sink::Npy(Vec::new()),
        (None, None) => bail!("give --csv PATH or --npy PATH"),
    };
    // SIGINT/SIGTERM end the recording early, keeping what was recorded.
    let stop = gearwatch::daemon::Signals::install_stop()?;
    let node = ipc::node(&format!("gearctl-record-{}", std::process::id()))?;
    let mut sub = FrameSubscriber::new(&node, &machine)?;
    let mut rows = 0usize;
    let mut needed: Option<usize> = None;
    let mut channels = 0;
    let mut last_frame = Instant::now();
    let ratio = cfg.gears.driving.teeth as f64 / cfg.gears.driven.teeth as f64;
    let names = cfg.channel_names();
    let mut row: Vec<f64> = Vec::new();
    let mut io_error: Option<std::io::Error> = None;
    while needed.is_none_or(|n| rows < n) && !stop.load(Ordering::Relaxed) {
        let wake = sub.wait(Duration::from_millis(500), |h, payload| {
            let fs = h.sample_rate_hz;
            let n = *needed.get_or_insert((a.seconds * fs).round() as usize);
            if rows == 0 && channels == 0 {
                channels = h.channels as usize;
                if let Sink::Csv(f) = &mut sink {
                    let mut header = vec![
                        "time_s".to_string(),
                        "angle_driving_rad".into(),
                        "angle_driven_rad".into(),
                    ];
                    header.extend((0..channels).map(|c| {
                        format!("{}_m_s2", names.get(c).cloned().unwrap_or(format!("ch{c}")))
                    }));
                    if let Err(e) = writeln!(f, "{}", header.join(",")) {
                        io_error.get_or_insert(e);
                    }
                }
            }
            let s = h.samples as usize;
            let w1 = h.angle_driving_rad;
            // Within a frame the angles advance at the tachometer speed (the header gives
            // them exactly at the first sample).
            let rate = h.speed_rpm * std::f64::consts::TAU / 60.0 / fs;
            for k in 0..s {
                if rows >= n {
                    break;
                }
                let idx = h.first_sample + k as u64;
                if idx < a.from_sample {
                    continue;
                }
                let th1 = w1 + rate * k as f64;
                let th2 = h.angle_driven_rad + rate * k as f64 * ratio;
                row.clear();
                row.extend([idx as f64 / fs, th1, th2]);
                row.extend((0..channels).map(|c| payload[c * s + k] as f64));
                match &mut sink {
                    Sink::Csv(f) => {
                        let line: Vec<String> = row.iter().map(|v| format!("{v:.9e}")).collect();
                        if let Err(e) = writeln!(f, "{}", line.join(",")) {
                            io_error.get_or_insert(e);
                        }
                    }
                    Sink::Npy(v) => v.extend_from_slice(&row),
                }
                rows += 1;
            }
        })?;
        if let Some(e) = io_error.take() {
            return Err(e).context("writing the CSV file");
        }
        match wake {
            Wake::Frames => last_frame = Instant::now(),
            Wake::Interrupted => {}
            Wake::Silent if last_frame.elapsed().as_secs_f64() > a.timeout_s => {
                bail!(
                    "no frames from machine {machine:?} for {} s (is gearwatch-sim running?)",
                    a.timeout_s
                )
            }
            Wake::Silent => {}
        }
    }
    if sub.gaps.lost > 0 {
        eprintln!(
            "gearctl: warning: {} frame(s) lost to sequence gaps while recording",
            sub.gaps.lost
        );
    }
    match sink {
        Sink::Csv(mut f) => f.flush().context("writing the CSV file")?,
        Sink::Npy(v) => {
            if let Some(p) = &a.npy {
                write_npy(p, &v, 3 + channels)?;
            }
        }
    }
    let early = if stop.load(Ordering::Relaxed) {
        " (stopped by a signal)"
    } else {
        ""
    };
    eprintln!(
        "recorded {rows} samples × {channels} channels ({} frames lost){early}",
        sub.gaps.lost
    );
    Ok(())
}

/// A NumPy `.npy` array (little-endian f64, C order, rows × cols from the row-major
/// `values`), written by npyz.
fn write_npy(path: &PathBuf, values: &[f64], cols: usize) -> Result<()> {
    use npyz::WriterBuilder;
    let file = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?,
    );
    let mut w = npyz::WriteOptions::<f64>::new()
        .default_dtype()
        .shape(&[(values.len() / cols.max(1)) as u64, cols as u64])
        .writer(file)
        .begin_nd()
        .with_context(|| format!("writing {}", path.display()))?;
    w.extend(values.iter().copied())
        .with_context(|| format!("writing {}", path.display()))?;
    w.finish()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

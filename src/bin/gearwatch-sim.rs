//! gearwatch-sim: runs the geared-rotor model continuously and publishes acceleration
//! frames on `gearwatch/<machine>/accel` (iceoryx2 shared memory, zero copy).
//!
//! This binary owns arguments, pacing and signals; the model is `gearwatch::rotor::sim`
//! and the wire is `gearwatch::ipc`. Not yet here (issue 4, next): the control service
//! (crack, speed, load, noise changes mid-run, status), SIGHUP reload.

use anyhow::{Context, Result};
use clap::Parser;
use gearwatch::config::Config;
use gearwatch::ipc::{self, FORMAT_VERSION, FrameHeader, publish::FramePublisher};
use gearwatch::rotor::sim::{Block, SimOptions, Simulator};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How fast to run.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Pace {
    /// As fast as possible.
    Max,
    /// A multiple of wall-clock time (1 = real time).
    Factor(f64),
}

fn parse_pace(s: &str) -> Result<Pace, String> {
    match s {
        "realtime" => Ok(Pace::Factor(1.0)),
        "max" => Ok(Pace::Max),
        x => match x.parse::<f64>() {
            Ok(f) if f.is_finite() && f > 0.0 => Ok(Pace::Factor(f)),
            _ => Err(format!(
                "{x:?}: use realtime, max, or a positive number (multiple of real time)"
            )),
        },
    }
}

#[derive(Parser)]
#[command(
    name = "gearwatch-sim",
    version,
    about = "Geared-rotor simulator publishing acceleration frames"
)]
struct Args {
    /// Gearbox configuration (TOML); the embedded paper gearbox when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine name [default: machine.name from the config]
    #[arg(long)]
    machine: Option<String>,
    /// realtime, max, or a multiple of real time.
    #[arg(long, default_value = "realtime", value_parser = parse_pace)]
    pace: Pace,
    /// Seed of the measurement noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulate the ideal gearbox (no plant deviations).
    #[arg(long)]
    ideal: bool,
    /// Samples per channel per frame.
    #[arg(long, default_value_t = 1024)]
    frame_samples: usize,
}

fn main() -> std::process::ExitCode {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .init();
    match run(Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gearwatch-sim: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(a: Args) -> Result<()> {
    let cfg = Config::load(a.config.as_deref())?;
    let machine = a
        .machine
        .clone()
        .unwrap_or_else(|| cfg.machine.name.clone());
    anyhow::ensure!(
        !machine.is_empty()
            && machine
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_'),
        "--machine {machine:?}: use letters, digits, '-' or '_'"
    );
    anyhow::ensure!(
        (1..=65536).contains(&a.frame_samples),
        "--frame-samples {}: must be 1..=65536",
        a.frame_samples
    );
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("installing signal handlers")?;
    }
    let mut opts = SimOptions::from_config(&cfg);
    opts.plant = !a.ideal;
    opts.seed = a.seed;
    let node = ipc::node(&format!("gearwatch-sim-{machine}"))?;
    let mut sim = Simulator::new(&cfg, &opts)?;
    let nch = sim.channels();
    let publisher = FramePublisher::new(&node, &machine, nch, a.frame_samples)?;
    let fs = sim.sample_rate();
    let frame_s = a.frame_samples as f64 / fs;
    tracing::info!(
        machine = %machine, channels = nch, samples = a.frame_samples, sample_rate_hz = fs,
        plant = !a.ideal, pace = ?a.pace, "publishing on {}", ipc::accel_service(&machine)
    );
    let mut block = Block::default();
    let start = Instant::now();
    let mut seq: u64 = 0;
    while !stop.load(Ordering::Relaxed) {
        sim.run(a.frame_samples, &mut block);
        let t0 = block.time[0];
        let (speed, load) = sim.operating_at(t0 + 0.5 * frame_s);
        let header = FrameHeader {
            version: FORMAT_VERSION,
            channels: nch as u32,
            samples: a.frame_samples as u32,
            measurement_channel: sim.measurement as u32,
            sequence: seq,
            first_sample: seq * a.frame_samples as u64,
            sample_rate_hz: fs,
            send_time_ns: 0,
            speed_rpm: speed,
            load_nm: load,
            angle_driving_rad: block.angle[0][0],
            angle_driven_rad: block.angle[1][0],
            crack_state_id: 0,
            crack_since_sample: 0,
        };
        let s = a.frame_samples;
        publisher.publish(header, |i| block.channels[i / s][i % s] as f32)?;
        seq += 1;
        if let Pace::Factor(f) = a.pace {
            let due = start + Duration::from_secs_f64(seq as f64 * frame_s / f);
            // Sleep in short slices so a stop request is served within ~10 ms.
            while !stop.load(Ordering::Relaxed) {
                let now = Instant::now();
                if now >= due {
                    break;
                }
                std::thread::sleep((due - now).min(Duration::from_millis(10)));
            }
        }
    }
    let wall = start.elapsed().as_secs_f64();
    tracing::info!(
        frames = seq,
        simulated_s = seq as f64 * frame_s,
        pace_achieved = seq as f64 * frame_s / wall,
        "stopped"
    );
    Ok(())
}

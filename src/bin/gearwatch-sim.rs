//! gearwatch-sim: runs the geared-rotor model continuously and publishes acceleration
//! frames on `gearwatch/<machine>/accel` (iceoryx2 shared memory, zero copy).
//!
//! This binary owns arguments, pacing and signals; the model is `gearwatch::rotor::sim`
//! and the wire is `gearwatch::ipc`. Control (`gearwatch/<m>/control`): status, set crack,
//! clear crack; a new crack's stiffness table is built on a worker thread and switched in
//! at a frame boundary, and the reply says from which sample it applies. Not yet here
//! (issue 4, next): speed, load and noise changes mid-run, SIGHUP reload.

use anyhow::{Context, Result};
use clap::Parser;
use gearwatch::config::Config;
use gearwatch::gear::{CrackSpec, MeshStiffness};
use gearwatch::ipc::control::{ControlReply, ControlRequest, kind};
use gearwatch::ipc::{self, FORMAT_VERSION, FrameHeader, control_port, publish::FramePublisher};
use gearwatch::rotor::sim::{Block, SimOptions, Simulator, noise_sigma_for_snr};
use iceoryx2::active_request::ActiveRequest;
use iceoryx2::prelude::ipc as ioxipc;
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
    /// Measurement noise SNR (dB vs the healthy RMS) [default: simulation.noise_snr_db]
    #[arg(long, allow_negative_numbers = true)]
    noise_snr_db: Option<f64>,
    /// No measurement noise.
    #[arg(long, conflicts_with = "noise_snr_db")]
    no_noise: bool,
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
    let machine = cfg
        .machine_name(a.machine.as_deref())
        .map_err(anyhow::Error::msg)?;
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
    let snr = (!a.no_noise).then(|| a.noise_snr_db.unwrap_or(cfg.simulation.noise_snr_db));
    if let Some(snr) = snr {
        let sigma = noise_sigma_for_snr(&cfg, &opts, snr, 0.5)?;
        sim.set_noise(Some(&sigma), a.seed);
    }
    let nch = sim.channels();
    let publisher = FramePublisher::new(&node, &machine, nch, a.frame_samples)?;
    let fs = sim.sample_rate();
    let frame_s = a.frame_samples as f64 / fs;
    tracing::info!(
        machine = %machine, channels = nch, samples = a.frame_samples, sample_rate_hz = fs,
        plant = !a.ideal, pace = ?a.pace, "publishing on {}", ipc::accel_service(&machine)
    );
    let server = control_port::server(&node, &machine)?;
    let face = cfg
        .gear_geometry(gearwatch::config::Which::Driven)
        .face_width;
    let mut state = State {
        crack: None,
        crack_id: 0,
        since: 0,
        snr,
    };
    let (tx, rx) = std::sync::mpsc::channel::<(Option<CrackSpec>, Result<MeshStiffness, String>)>();
    type Pending = ActiveRequest<ioxipc::Service, ControlRequest, (), ControlReply, ()>;
    let mut pending: Vec<Pending> = Vec::new();
    let mut block = Block::default();
    let start = Instant::now();
    let mut seq: u64 = 0;
    while !stop.load(Ordering::Relaxed) {
        // Frame boundary: switch in a finished table, answer its requests, take new ones.
        if let Ok((crack, table)) = rx.try_recv() {
            let mut reply = ControlReply::default();
            match table {
                Ok(t) => {
                    sim.set_table(Arc::new(t));
                    state.crack = crack;
                    state.crack_id += 1;
                    state.since = seq * a.frame_samples as u64;
                    tracing::info!(crack = ?crack.map(|c| c.depth * 1e3), state_id = state.crack_id, from_sample = state.since, "crack state changed");
                    reply.ok = 1;
                }
                Err(e) => reply.set_error(&e),
            }
            fill_status(&mut reply, &state, &sim, seq, start, a.frame_samples, face);
            for p in pending.drain(..) {
                let _ = p.send_copy(reply);
            }
        }
        while let Some(req) = server
            .receive()
            .map_err(|e| anyhow::anyhow!("control receive: {e:?}"))?
        {
            let r = *req.payload();
            let mut reply = ControlReply::default();
            match r.kind {
                kind::STATUS => {
                    reply.ok = 1;
                    fill_status(&mut reply, &state, &sim, seq, start, a.frame_samples, face);
                    let _ = req.send_copy(reply);
                }
                kind::SET_CRACK | kind::CLEAR_CRACK if !pending.is_empty() => {
                    reply.set_error("busy: a crack change is still being prepared; retry");
                    fill_status(&mut reply, &state, &sim, seq, start, a.frame_samples, face);
                    let _ = req.send_copy(reply);
                }
                kind::SET_CRACK | kind::CLEAR_CRACK => {
                    let crack = (r.kind == kind::SET_CRACK).then(|| r.crack());
                    let pair = Arc::clone(sim.pair());
                    if let Some(c) = &crack
                        && let Err(e) = c.validate(&pair.gear)
                    {
                        reply.set_error(&e.to_string());
                        fill_status(&mut reply, &state, &sim, seq, start, a.frame_samples, face);
                        let _ = req.send_copy(reply);
                        continue;
                    }
                    let slices = sim.slices();
                    let tx = tx.clone();
                    std::thread::spawn(move || {
                        let t = MeshStiffness::build(&pair, crack.as_ref(), slices)
                            .map_err(|e| e.to_string());
                        let _ = tx.send((crack, t));
                    });
                    pending.push(req);
                }
                k => {
                    reply.set_error(&format!(
                        "kind = {k}: unknown request (0 status, 1 set crack, 2 clear crack)"
                    ));
                    let _ = req.send_copy(reply);
                }
            }
        }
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
            crack_state_id: state.crack_id,
            crack_since_sample: state.since,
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

/// The crack state in force.
struct State {
    crack: Option<CrackSpec>,
    crack_id: u64,
    since: u64,
    snr: Option<f64>,
}

fn fill_status(
    r: &mut ControlReply,
    s: &State,
    sim: &Simulator,
    seq: u64,
    start: Instant,
    frame: usize,
    face: f64,
) {
    r.set_crack(s.crack.as_ref(), face);
    let (speed, load) = sim.operating_at(sim.time());
    r.speed_rpm = speed;
    r.load_nm = load;
    r.noise_snr_db = s.snr.unwrap_or(f64::NAN);
    r.frames_published = seq;
    r.uptime_s = start.elapsed().as_secs_f64();
    r.pace_achieved = seq as f64 * frame as f64 / sim.sample_rate() / r.uptime_s.max(1e-9);
    r.crack_state_id = s.crack_id;
    r.applies_from_sample = s.since;
}

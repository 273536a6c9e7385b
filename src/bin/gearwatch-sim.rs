//! gearwatch-sim: runs the geared-rotor model continuously and publishes acceleration
//! frames on `gearwatch/<machine>/accel` (iceoryx2 shared memory, zero copy).
//!
//! Control (`gearwatch/<m>/control`): status, set/clear crack, set speed, set load, set
//! noise. Each change is prepared on a worker thread (stiffness table, noise σ at the new
//! operating point) and switched in at a frame boundary; the reply says from which sample
//! it applies. SIGHUP reloads the config's runtime-changeable values (operating speed and
//! load, simulation.noise_snr_db) and logs what changed.
//!
//! This binary owns arguments, pacing and signals; the model is `gearwatch::rotor::sim`
//! and the wire is `gearwatch::ipc`.

use anyhow::{Context, Result};
use clap::Parser;
use gearwatch::config::Config;
use gearwatch::gear::{CrackSpec, MeshStiffness};
use gearwatch::ipc::control::{ControlReply, ControlRequest, kind};
use gearwatch::ipc::{self, FORMAT_VERSION, FrameHeader, control_port, publish::FramePublisher};
use gearwatch::rotor::sim::{Block, SimOptions, Simulator, check_operating, noise_sigma_for_snr};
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
    gearwatch::cli::daemon_main("gearwatch-sim", || run(Args::parse()))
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
    let hup = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGHUP, Arc::clone(&hup))
        .context("installing the SIGHUP handler")?;
    let gb = cfg.gearbox();
    let mut opts = SimOptions::nominal(&gb);
    opts.plant = !a.ideal;
    opts.seed = a.seed;
    let node = ipc::node(&format!("gearwatch-sim-{machine}"))?;
    let mut sim = Simulator::new(&gb, &opts)?;
    let snr = (!a.no_noise).then(|| a.noise_snr_db.unwrap_or(cfg.simulation.noise_snr_db));
    if let Some(snr) = snr {
        let sigma = noise_sigma_for_snr(&gb, &opts, snr, 0.5)?;
        sim.set_noise(Some(&sigma), a.seed)?;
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
        speed: opts.speed_rpm,
        load: opts.load_nm,
        frame: a.frame_samples,
    };
    let (tx, rx) = std::sync::mpsc::channel::<Result<Prepared, String>>();
    type Pending = ActiveRequest<ioxipc::Service, ControlRequest, (), ControlReply, ()>;
    let mut pending: Vec<Pending> = Vec::new();
    let mut queued: Vec<Change> = Vec::new();
    let mut block = Block::default();
    let start = Instant::now();
    let mut seq: u64 = 0;
    let mut cfg = cfg;
    while !stop.load(Ordering::Relaxed) {
        // Frame boundary: switch in a prepared change, answer its requests, take new ones.
        if let Ok(prepared) = rx.try_recv() {
            let mut reply = ControlReply::default();
            let at = seq * a.frame_samples as u64;
            match prepared.and_then(|p| apply(p, &mut sim, &mut state, at, a.seed)) {
                Ok(()) => reply.ok = 1,
                Err(e) => reply.set_error(&e),
            }
            fill_status(&mut reply, &state, &sim, seq, start, face);
            if reply.ok == 1 && !pending.is_empty() {
                reply.applies_from_sample = at;
            }
            for p in pending.drain(..) {
                let _ = p.send_copy(reply);
            }
            busy_worker(false);
        }
        if !busy_worker_now()
            && let Some(c) = (!queued.is_empty()).then(|| queued.remove(0))
        {
            spawn_prepare(c, &cfg, &opts, &state, &sim, tx.clone());
        }
        if hup.swap(false, Ordering::Relaxed) {
            match Config::load(a.config.as_deref()) {
                Ok(new) => {
                    let changes = reload(&cfg, &new, &state, &a);
                    if changes.is_empty() {
                        tracing::info!("SIGHUP: no runtime-changeable value changed");
                    }
                    queued.extend(changes);
                    cfg = new;
                }
                Err(e) => tracing::error!("SIGHUP: config not reloaded, keeping the old one: {e}"),
            }
        }
        while let Some(req) = server
            .receive()
            .map_err(|e| anyhow::anyhow!("control receive: {e:?}"))?
        {
            let r = *req.payload();
            let mut reply = ControlReply::default();
            if r.kind == kind::STATUS {
                reply.ok = 1;
                fill_status(&mut reply, &state, &sim, seq, start, face);
                let _ = req.send_copy(reply);
                continue;
            }
            let change = match request_change(&r, &sim) {
                Ok(c) => c,
                Err(e) => {
                    reply.set_error(&e);
                    fill_status(&mut reply, &state, &sim, seq, start, face);
                    let _ = req.send_copy(reply);
                    continue;
                }
            };
            if !pending.is_empty() || busy_worker_now() {
                reply.set_error("busy: a change is still being prepared; retry");
                fill_status(&mut reply, &state, &sim, seq, start, face);
                let _ = req.send_copy(reply);
                continue;
            }
            spawn_prepare(change, &cfg, &opts, &state, &sim, tx.clone());
            pending.push(req);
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

/// The state in force.
struct State {
    crack: Option<CrackSpec>,
    crack_id: u64,
    since: u64,
    snr: Option<f64>,
    speed: f64,
    load: f64,
    frame: usize,
}

/// A change of the simulated machine, as requested.
#[derive(Debug, Clone)]
enum Change {
    Crack(Option<CrackSpec>),
    Operating { speed: f64, load: f64 },
    Noise(Option<f64>),
}

/// A change made ready off the publishing thread.
struct Prepared {
    change: Change,
    table: Option<MeshStiffness>,
    /// New noise σ per channel (Some(None) = noise off), when the change needs one.
    sigma: Option<Option<Vec<f64>>>,
}

static WORKER_BUSY: AtomicBool = AtomicBool::new(false);

fn busy_worker(b: bool) {
    WORKER_BUSY.store(b, Ordering::Relaxed);
}

fn busy_worker_now() -> bool {
    WORKER_BUSY.load(Ordering::Relaxed)
}

/// Checks a request and turns it into a change; the error names the field.
fn request_change(r: &ControlRequest, sim: &Simulator) -> Result<Change, String> {
    match r.kind {
        kind::SET_CRACK => {
            let c = r.crack();
            c.validate(&sim.pair().gear).map_err(|e| e.to_string())?;
            Ok(Change::Crack(Some(c)))
        }
        kind::CLEAR_CRACK => Ok(Change::Crack(None)),
        kind::SET_SPEED | kind::SET_LOAD => {
            let (speed, load) = sim.nominal_operating();
            let (speed, load) = if r.kind == kind::SET_SPEED {
                (r.value, load)
            } else {
                (speed, r.value)
            };
            check_operating(speed, load).map_err(|e| e.to_string())?;
            Ok(Change::Operating { speed, load })
        }
        kind::SET_NOISE if r.value.is_nan() => Ok(Change::Noise(None)),
        kind::SET_NOISE if r.value.is_finite() && (-40.0..=200.0).contains(&r.value) => {
            Ok(Change::Noise(Some(r.value)))
        }
        kind::SET_NOISE => Err(format!(
            "noise_snr_db = {}: must lie in -40..=200 (NaN = no noise)",
            r.value
        )),
        k => Err(format!(
            "kind = {k}: unknown request (0 status, 1 set crack, 2 clear crack, 3 set speed, 4 set load, 5 set noise)"
        )),
    }
}

/// Prepares a change on a worker thread: a stiffness table for a crack, the noise σ for
/// an SNR at the (new) operating point.
fn spawn_prepare(
    change: Change,
    cfg: &Config,
    opts: &SimOptions,
    state: &State,
    sim: &Simulator,
    tx: std::sync::mpsc::Sender<Result<Prepared, String>>,
) {
    busy_worker(true);
    let (pair, slices) = (Arc::clone(sim.pair()), sim.slices());
    let (cfg, mut o) = (cfg.clone(), opts.clone());
    (o.speed_rpm, o.load_nm) = (state.speed, state.load);
    let snr = state.snr;
    tracing::info!(change = ?change, "preparing");
    std::thread::spawn(move || {
        let sigma_at = |o: &SimOptions, snr: Option<f64>| -> Result<Option<Vec<f64>>, String> {
            snr.map(|s| noise_sigma_for_snr(&cfg.gearbox(), o, s, 0.5).map_err(|e| e.to_string()))
                .transpose()
        };
        let r = match &change {
            Change::Crack(c) => MeshStiffness::build(&pair, c.as_ref(), slices)
                .map(|t| Prepared {
                    change: change.clone(),
                    table: Some(t),
                    sigma: None,
                })
                .map_err(|e| e.to_string()),
            Change::Operating { speed, load } => {
                (o.speed_rpm, o.load_nm) = (*speed, *load);
                sigma_at(&o, snr).map(|s| Prepared {
                    change: change.clone(),
                    table: None,
                    sigma: snr.map(|_| s),
                })
            }
            Change::Noise(n) => sigma_at(&o, *n).map(|s| Prepared {
                change: change.clone(),
                table: None,
                sigma: Some(s),
            }),
        };
        let _ = tx.send(r);
    });
}

/// Switches a prepared change in (at a frame boundary, sample `at`).
fn apply(
    p: Prepared,
    sim: &mut Simulator,
    s: &mut State,
    at: u64,
    seed: u64,
) -> Result<(), String> {
    match p.change {
        Change::Crack(c) => {
            sim.set_table(Arc::new(p.table.expect("prepared table")));
            s.crack = c;
            s.crack_id += 1;
            s.since = at;
            tracing::info!(crack_depth_mm = ?c.map(|c| c.depth * 1e3), state_id = s.crack_id, from_sample = at, "crack state changed");
        }
        Change::Operating { speed, load } => {
            sim.retarget(speed, load).map_err(|e| e.to_string())?;
            tracing::info!(
                speed_rpm = speed,
                load_nm = load,
                from_sample = at,
                "operating point changed"
            );
            (s.speed, s.load) = (speed, load);
        }
        Change::Noise(n) => {
            tracing::info!(noise_snr_db = ?n, from_sample = at, "noise changed");
            s.snr = n;
        }
    }
    if let Some(sigma) = p.sigma {
        sim.set_noise(sigma.as_deref(), seed ^ at)
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// What SIGHUP changes: the runtime-changeable values (speed, load, noise) that differ
/// from the state in force. Other changed sections need a restart: logged.
fn reload(old: &Config, new: &Config, s: &State, a: &Args) -> Vec<Change> {
    let mut out = Vec::new();
    let (speed, load) = (new.operating.speed_rpm, new.operating.load_torque_nm);
    if (speed, load) != (old.operating.speed_rpm, old.operating.load_torque_nm)
        && (speed, load) != (s.speed, s.load)
    {
        tracing::info!(
            "SIGHUP: operating point {} rpm, {} N·m -> {speed} rpm, {load} N·m",
            s.speed,
            s.load
        );
        out.push(Change::Operating { speed, load });
    }
    let snr = new.simulation.noise_snr_db;
    if !a.no_noise && a.noise_snr_db.is_none() && snr != old.simulation.noise_snr_db {
        tracing::info!("SIGHUP: noise {:?} dB -> {snr} dB", s.snr);
        out.push(Change::Noise(Some(snr)));
    }
    let mut rest_old = old.clone();
    rest_old.operating = new.operating.clone();
    rest_old.simulation.noise_snr_db = snr;
    rest_old.detector = new.detector.clone();
    if rest_old != *new {
        tracing::warn!(
            "SIGHUP: other changed values (model, plant, machine) need a restart; not applied"
        );
    }
    out
}

fn fill_status(
    r: &mut ControlReply,
    s: &State,
    sim: &Simulator,
    seq: u64,
    start: Instant,
    face: f64,
) {
    r.set_crack(s.crack.as_ref(), face);
    let (speed, load) = sim.operating_at(sim.time());
    r.speed_rpm = speed;
    r.load_nm = load;
    r.noise_snr_db = s.snr.unwrap_or(f64::NAN);
    r.frames_published = seq;
    r.uptime_s = start.elapsed().as_secs_f64();
    r.pace_achieved = seq as f64 * s.frame as f64 / sim.sample_rate() / r.uptime_s.max(1e-9);
    r.crack_state_id = s.crack_id;
    r.applies_from_sample = s.since;
    r.sample_rate_hz = sim.sample_rate();
    r.samples_per_frame = s.frame as u64;
}

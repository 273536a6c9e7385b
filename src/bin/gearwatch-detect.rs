//! gearwatch-detect: the crack detector daemon. Subscribes to `gearwatch/<m>/accel` of one
//! or more machines (one thread and one [`Monitor`] each), woken by the frame event, and
//! publishes state changes on `gearwatch/<m>/alarms` after appending them to the alarm
//! log (flushed and synced to disk first). Serves status and acknowledgements on
//! `gearwatch/<m>/detector`.
//!
//! This binary owns arguments, threads, logs and signals; detection is
//! `gearwatch::detect`. Healthy references are built on worker threads, so frames keep
//! being read (and the state reads NOT_OK, re-learning) while one is prepared.

use anyhow::{Context, Result};
use clap::Parser;
use gearwatch::config::Config;
use gearwatch::detect::baseline::Baseline;
use gearwatch::detect::reference::Reference;
use gearwatch::detect::reference::reference_for;
use gearwatch::detect::{Event, Monitor};
use gearwatch::ipc::detector::{self, JsonMessage, kind};
use gearwatch::ipc::subscribe::{FrameSubscriber, Wake};
use gearwatch::ipc::{self, monotonic_ns};
use iceoryx2::port::update_connections::UpdateConnections;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

#[derive(Parser, Clone)]
#[command(name = "gearwatch-detect", version, about = "Crack detector daemon")]
struct Args {
    /// Gearbox configuration (TOML) with the [detector] section; embedded when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machines to watch (repeat the flag) [default: machine.name from the config]
    #[arg(long)]
    machine: Vec<String>,
    /// Append state changes and acknowledgements here (JSON lines).
    #[arg(long)]
    alarm_log: Option<PathBuf>,
    /// Append a periodic indicator trend record here (JSON lines).
    #[arg(long)]
    trend_log: Option<PathBuf>,
    /// Load the baseline from here if it exists (and matches), else save it once learnt.
    /// With several machines, "-<machine>" is inserted before the extension.
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// Spin on the subscriber instead of sleeping on the event (latency benchmarks).
    #[arg(long)]
    busy_poll: bool,
}

/// The two logs, reopened on SIGHUP.
struct Logs {
    alarm_path: Option<PathBuf>,
    trend_path: Option<PathBuf>,
    alarm: Option<File>,
    trend: Option<File>,
}

fn open_append(p: &Path) -> Result<File> {
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(p)
        .with_context(|| format!("cannot open {} for appending", p.display()))
}

impl Logs {
    fn open(alarm: Option<PathBuf>, trend: Option<PathBuf>) -> Result<Self> {
        let mut l = Self {
            alarm_path: alarm,
            trend_path: trend,
            alarm: None,
            trend: None,
        };
        l.reopen()?;
        Ok(l)
    }
    fn reopen(&mut self) -> Result<()> {
        self.alarm = self.alarm_path.as_deref().map(open_append).transpose()?;
        self.trend = self.trend_path.as_deref().map(open_append).transpose()?;
        Ok(())
    }
    /// One complete line, on disk before returning.
    fn alarm_line(&mut self, line: &str) -> std::io::Result<()> {
        if let Some(f) = &mut self.alarm {
            f.write_all(format!("{line}\n").as_bytes())?;
            f.flush()?;
            f.sync_data()?;
        }
        Ok(())
    }
    fn trend_line(&mut self, line: &str) -> std::io::Result<()> {
        if let Some(f) = &mut self.trend {
            f.write_all(format!("{line}\n").as_bytes())?;
            f.flush()?;
        }
        Ok(())
    }
}

fn main() -> std::process::ExitCode {
    gearwatch::cli::daemon_main("gearwatch-detect", || run(Args::parse()))
}

fn baseline_path(base: &Path, machine: &str, several: bool) -> PathBuf {
    if !several {
        return base.to_path_buf();
    }
    let stem = base
        .file_stem()
        .map_or("baseline".into(), |s| s.to_string_lossy().to_string());
    let ext = base
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    base.with_file_name(format!("{stem}-{machine}{ext}"))
}

fn run(a: Args) -> Result<()> {
    let cfg = Config::load(a.config.as_deref())?;
    let machines: Vec<String> = if a.machine.is_empty() {
        vec![cfg.machine.name.clone()]
    } else {
        a.machine
            .iter()
            .map(|m| cfg.machine_name(Some(m)).map_err(anyhow::Error::msg))
            .collect::<Result<_>>()?
    };
    let stop = Arc::new(AtomicBool::new(false));
    let hup = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("installing signal handlers")?;
    }
    signal_hook::flag::register(signal_hook::consts::SIGHUP, Arc::clone(&hup))
        .context("installing the SIGHUP handler")?;
    let logs = Arc::new(Mutex::new(Logs::open(
        a.alarm_log.clone(),
        a.trend_log.clone(),
    )?));
    let several = machines.len() > 1;
    let mut hups: Vec<mpsc::Sender<Config>> = Vec::new();
    let mut threads = Vec::new();
    let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
    for m in &machines {
        let (tx, rx) = mpsc::channel();
        hups.push(tx);
        let (cfg, stop, logs, a, m, ready) = (
            cfg.clone(),
            Arc::clone(&stop),
            Arc::clone(&logs),
            a.clone(),
            m.clone(),
            ready_tx.clone(),
        );
        let bpath = a.baseline.as_ref().map(|b| baseline_path(b, &m, several));
        threads.push(
            std::thread::Builder::new()
                .name(format!("watch-{m}"))
                .spawn(move || {
                    let r = watch(&cfg, &m, &a, bpath, &stop, &logs, &rx, &ready);
                    if let Err(e) = &r {
                        let _ = ready.send(Err(format!("{e:#}")));
                        stop.store(true, Ordering::Relaxed);
                    }
                    r
                })?,
        );
    }
    drop(ready_tx);
    for _ in &machines {
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                stop.store(true, Ordering::Relaxed);
                threads.into_iter().for_each(|t| drop(t.join()));
                anyhow::bail!(e);
            }
            Err(_) => break,
        }
    }
    tracing::info!(machines = ?machines, "watching");
    let cfg_path = a.config.clone();
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(20));
        if hup.swap(false, Ordering::Relaxed) {
            match Config::load(cfg_path.as_deref()) {
                Ok(new) => {
                    if new.detector != cfg.detector {
                        tracing::info!("SIGHUP: detector settings changed: {:?}", new.detector);
                    } else {
                        tracing::info!("SIGHUP: detector settings unchanged");
                    }
                    hups.iter().for_each(|h| drop(h.send(new.clone())));
                }
                Err(e) => tracing::error!("SIGHUP: config not reloaded, keeping the old one: {e}"),
            }
            match logs.lock().unwrap().reopen() {
                Ok(()) => tracing::info!("SIGHUP: log files reopened"),
                Err(e) => tracing::error!("SIGHUP: reopening logs: {e:#}"),
            }
        }
    }
    let mut result = Ok(());
    for t in threads {
        if let Ok(Err(e)) = t.join() {
            result = Err(e);
        }
    }
    tracing::info!("stopped");
    result
}

type Built = (f64, f64, Result<Arc<Reference>, String>);

/// One machine's loop: frames → monitor → logs and alarms; requests; reference builds.
#[allow(clippy::too_many_arguments)]
fn watch(
    cfg: &Config,
    machine: &str,
    a: &Args,
    bpath: Option<PathBuf>,
    stop: &AtomicBool,
    logs: &Mutex<Logs>,
    hup: &mpsc::Receiver<Config>,
    ready: &mpsc::Sender<Result<(), String>>,
) -> Result<()> {
    let node = ipc::node(&format!("gearwatch-detect-{machine}"))?;
    let server = detector::server(&node, machine)?;
    let alarms = detector::alarm_publisher(&node, machine)?;
    let mut sub = FrameSubscriber::new(&node, machine)?;
    let _ = ready.send(Ok(()));
    let names = cfg.channel_names();
    let mut cfg = cfg.clone();
    let mut mon = Monitor::new(machine, cfg.detector.clone());
    let loaded: Option<Baseline> = bpath.as_deref().filter(|p| p.exists()).and_then(|p| {
        match std::fs::read_to_string(p)
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
        {
            Ok(b) => Some(b),
            Err(e) => {
                tracing::warn!("baseline {} not loaded: {e}", p.display());
                None
            }
        }
    });
    let mut saved = loaded.is_some();
    let (btx, brx) = mpsc::channel::<Built>();
    let mut building: Option<(f64, f64)> = None;
    let t0 = Instant::now();
    let mut events = Vec::new();
    let mut latency = (0.0f64, 0.0f64, 0u64); // processing: last, max (µs), frames
    let mut frame_age_us = 0.0f64; // send → processed, last frame
    let mut rejected = 0u64;
    let mut channel = 0usize;
    while !stop.load(Ordering::Relaxed) {
        let deadline = if a.busy_poll {
            Duration::ZERO
        } else {
            Duration::from_millis(100)
        };
        let wake = sub.wait(deadline, |h, payload| {
            let recv = Instant::now();
            channel = if cfg.detector.channel.is_empty() {
                h.measurement_channel as usize
            } else {
                names
                    .iter()
                    .position(|n| *n == cfg.detector.channel)
                    .unwrap_or(0)
            };
            // The monitor's view of the frame: no ground-truth fields (see FrameIn).
            let frame = (h.version == ipc::FORMAT_VERSION)
                .then(|| h.frame_in(payload, channel))
                .flatten();
            let Some(f) = frame else {
                rejected += 1;
                tracing::warn!(
                    version = h.version,
                    samples = h.samples,
                    channels = h.channels,
                    payload = payload.len(),
                    "frame rejected: wrong format version or size"
                );
                return;
            };
            mon.push_frame(&f, t0.elapsed().as_secs_f64(), &mut events);
            let us = recv.elapsed().as_secs_f64() * 1e6;
            // Frame age at decision: send timestamp (CLOCK_MONOTONIC) to now.
            let age = monotonic_ns().saturating_sub(h.send_time_ns) as f64 / 1e3;
            latency = (us, latency.1.max(us), latency.2 + 1);
            frame_age_us = age;
        })?;
        if wake == Wake::Interrupted {
            continue;
        }
        mon.tick(t0.elapsed().as_secs_f64(), &mut events);
        // Reference builds.
        if let Some(p) = mon.wanted_reference()
            && building != Some(p)
        {
            building = Some(p);
            let (c, tx) = (cfg.clone(), btx.clone());
            tracing::info!(
                machine,
                speed_rpm = p.0,
                load_nm = p.1,
                "building the healthy reference"
            );
            std::thread::spawn(move || {
                let r =
                    reference_for(&c.gearbox(), &c.detector, p, channel).map_err(|e| e.to_string());
                let _ = tx.send((p.0, p.1, r));
            });
        }
        while let Ok((s, l, r)) = brx.try_recv() {
            if building == Some((s, l)) {
                building = None;
            }
            match r {
                Ok(r) => mon.set_reference(r, loaded.clone()),
                Err(e) => tracing::error!(machine, "healthy reference failed: {e}"),
            }
        }
        if !saved && let (Some(p), Some(b)) = (&bpath, mon.baseline()) {
            match serde_json::to_string(b)
                .map_err(anyhow::Error::from)
                .and_then(|t| std::fs::write(p, t).map_err(anyhow::Error::from))
            {
                Ok(()) => tracing::info!(machine, "baseline saved to {}", p.display()),
                Err(e) => tracing::error!(machine, "saving the baseline to {}: {e}", p.display()),
            }
            saved = true;
        }
        // Requests.
        while let Some(req) = server
            .receive()
            .map_err(|e| anyhow::anyhow!("detector receive: {e:?}"))?
        {
            let reply = match req.payload().kind {
                kind::STATUS => {
                    let mut j = serde_json::to_value(mon.status())?;
                    j["processing_latency_us"] =
                        serde_json::json!({"last": latency.0, "max": latency.1});
                    j["frames_lost"] = serde_json::json!(sub.lost);
                    j["frames_rejected"] = serde_json::json!(rejected);
                    j["frame_to_decision_us"] = serde_json::json!(frame_age_us);
                    JsonMessage::new(true, &j.to_string())
                }
                kind::ACK => {
                    mon.acknowledge(&mut events);
                    let j = serde_json::to_value(mon.status())?;
                    JsonMessage::new(true, &j.to_string())
                }
                k => JsonMessage::new(
                    false,
                    &format!(
                        "{{\"error\":\"kind = {k}: unknown request (0 status, 1 acknowledge)\"}}"
                    ),
                ),
            };
            let _ = req.send_copy(reply);
        }
        // Late subscribers (`gearctl alarms`) get the history when connections update.
        let _ = alarms.update_connections();
        if let Ok(new) = hup.try_recv() {
            mon.set_config(new.detector.clone());
            cfg = new;
        }
        for e in events.drain(..) {
            match e {
                Event::Change(c) => {
                    let line = serde_json::to_string(&c)?;
                    if let Err(err) = logs.lock().unwrap().alarm_line(&line) {
                        tracing::error!(machine, "alarm log write failed: {err}");
                    }
                    if let Err(err) = alarms.send_copy(JsonMessage::new(true, &line)) {
                        tracing::error!(machine, "alarm publish failed: {err:?}");
                    }
                }
                Event::Trend(t) => {
                    let line = serde_json::to_string(&t)?;
                    if let Err(err) = logs.lock().unwrap().trend_line(&line) {
                        tracing::error!(machine, "trend log write failed: {err}");
                    }
                }
            }
        }
    }
    Ok(())
}

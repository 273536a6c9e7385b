//! The detector daemon: its machines' [`Watch`]es on a few worker threads
//! ([`super::detect_worker`]: one per CPU the daemon may run on, each sleeping on all
//! its machines' frame wake-ups at once), or, with busy polling or a socket or Zenoh
//! input, one machine's loop on its own thread waiting on its source. Publishes state
//! changes on `gearwatch/<m>/alarms` after appending them to the alarm log (synced to
//! disk first); serves status and acknowledgements on `gearwatch/<m>/detector`.
//!
//! The supervising thread owns the signals: SIGHUP reloads the config (a file that does
//! not load changes nothing) and hands the new settings to every loop; SIGINT/SIGTERM
//! stop every loop after its current turn (so every alarm raised is written and
//! published). A machine that fails, or panics, after it started is reported and
//! started again after a pause (by its worker; a whole worker or a single machine's
//! thread that ends, by the supervisor); only a failure to start ends the daemon.

use super::logs::Logs;
pub use super::watch::{FrameInput, LoopOptions};
use super::watch::{Watch, baseline_path, judged_channels};
use super::worker::panic_message;
use super::{DaemonError, Signals, error_chain};
use gearwatch_config::Config;
use std::path::PathBuf;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

/// What the detector daemon is started with (the command line).
#[derive(Debug, Clone, Default)]
pub struct DetectSettings {
    /// Configuration with the `[detector]` section; the embedded one when `None`.
    pub config: Option<PathBuf>,
    /// Machines to watch (default: the config's `machine.name`).
    pub machines: Vec<String>,
    /// Append state changes and acknowledgements here (JSON lines).
    pub alarm_log: Option<PathBuf>,
    /// Append a periodic trend record here (JSON lines).
    pub trend_log: Option<PathBuf>,
    /// Load the baseline from here if it exists (and matches), else save it once learnt.
    pub baseline: Option<PathBuf>,
    /// Spin on the subscriber instead of sleeping on the event.
    pub busy_poll: bool,
    /// Where frames come from (shared memory in production).
    pub input: FrameInput,
    /// Publish per-frame timestamps on `gearwatch/<m>/stamps` (latency benchmarks).
    pub stamps: bool,
    /// Receive and stamp frames without running the monitor (transport benchmarks).
    pub transport_only: bool,
    /// Pin the daemon to this CPU.
    pub cpu: Option<usize>,
    /// Zenoh endpoints for a Zenoh input (override `fleet.connect`).
    pub connect: Vec<String>,
    /// `--iox-prefix` (see [`super::use_prefix`]).
    pub iox_prefix: Option<String>,
    /// `--method`: overrides `[detector] method` (also across SIGHUP reloads).
    pub method: Option<gearwatch_detect::Method>,
    /// `--channel`: overrides `[detector] channel` (also across SIGHUP reloads).
    pub channel: Option<String>,
}

impl DetectSettings {
    /// The command line's settings over the config's.
    fn apply(&self, cfg: &mut Config) {
        if let Some(m) = self.method {
            cfg.detector.method = m;
        }
        if let Some(c) = &self.channel {
            cfg.detector.channel = c.clone();
        }
    }
}

/// One loop's thread (a worker of several machines, or one machine's own) and the
/// channel its new settings go through.
struct Running {
    /// The machines it serves (for the log).
    machines: String,
    thread: JoinHandle<Result<(), DaemonError>>,
    reload: mpsc::Sender<Config>,
}

/// The detector daemon: the machines' loops under one supervisor.
pub struct DetectDaemon {
    settings: DetectSettings,
    cfg: Config,
    machines: Vec<String>,
    /// Which machines (indices into `machines`) each loop thread serves.
    groups: Vec<Vec<usize>>,
    /// The groups' loops share a thread through epoll ([`super::detect_worker`]);
    /// else each group is one machine waiting on its own source.
    shared: bool,
    running: Vec<Option<Running>>,
}

/// The worker threads for `machines` machines: one per CPU this process may run on
/// (its affinity, so one when pinned with `--cpu`), no more than there are machines.
fn worker_count(machines: usize) -> usize {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    cpus.clamp(1, machines.max(1))
}

impl DetectDaemon {
    /// Loads and checks the config and the machine names; starts nothing yet.
    pub fn new(settings: DetectSettings) -> Result<Self, DaemonError> {
        let mut cfg = Config::load(settings.config.as_deref())?;
        settings.apply(&mut cfg);
        judged_channels(&cfg)?;
        super::use_prefix(settings.iox_prefix.as_deref(), &cfg)?;
        if !settings.connect.is_empty() {
            cfg.fleet.connect = settings.connect.clone();
            cfg.fleet
                .validate()
                .map_err(|(k, r)| DaemonError::Invalid(format!("--connect: {k}: {r}")))?;
        }
        if let Some(cpu) = settings.cpu {
            super::pin_to_cpu(cpu)?;
        }
        #[cfg(feature = "zenoh")]
        let remote = match &settings.input {
            FrameInput::Zenoh(k) => Some(k.machine.clone()),
            _ => None,
        };
        #[cfg(not(feature = "zenoh"))]
        let remote: Option<String> = None;
        let machines = if let Some(m) = remote {
            vec![m]
        } else if settings.machines.is_empty() {
            vec![cfg.machine.name.clone()]
        } else {
            settings
                .machines
                .iter()
                .map(|m| super::machine_name(&cfg, Some(m)))
                .collect::<Result<_, _>>()?
        };
        if machines.len() > 1 {
            // One node per machine: sweeping all of them as each is dropped makes the
            // stop quadratic in the machines.
            gearwatch_ipc::set_dead_node_sweep_on_exit(false);
        }
        if machines.len() > 1 && settings.input != FrameInput::SharedMemory {
            return Err(DaemonError::Invalid(format!(
                "a Unix socket or Zenoh input serves one machine; {} were given",
                machines.len()
            )));
        }
        super::process::ensure_open_files(
            super::process::FDS_BASE + super::process::FDS_PER_MACHINE * machines.len() as u64,
            &format!("watching {} machines", machines.len()),
        )?;
        // Sleeping on shared memory's wake-ups works for many machines per thread;
        // busy polling spins per machine, and the other inputs serve one machine.
        let shared = settings.input == FrameInput::SharedMemory && !settings.busy_poll;
        let groups: Vec<Vec<usize>> = if shared {
            let w = worker_count(machines.len());
            (0..w)
                .map(|g| (g..machines.len()).step_by(w).collect())
                .collect()
        } else {
            (0..machines.len()).map(|i| vec![i]).collect()
        };
        Ok(Self {
            running: (0..groups.len()).map(|_| None).collect(),
            groups,
            shared,
            settings,
            cfg,
            machines,
        })
    }

    /// How machine `i`'s [`Watch`] is made (on the thread that runs it).
    fn maker(&self, i: usize) -> super::detect_worker::MakeWatch {
        let m = self.machines[i].clone();
        let s = &self.settings;
        let several = self.machines.len() > 1;
        let bpath = s.baseline.as_ref().map(|b| baseline_path(b, &m, several));
        let (alarm_log, trend_log) = (s.alarm_log.clone(), s.trend_log.clone());
        let opts = LoopOptions {
            busy_poll: s.busy_poll,
            input: s.input.clone(),
            stamps: s.stamps,
            transport_only: s.transport_only,
            machine_index: i,
            machines: self.machines.len(),
        };
        Box::new(move |cfg: Config| {
            let logs = Logs::open(alarm_log.clone(), trend_log.clone())?;
            Watch::new(&m, cfg, logs, bpath.clone(), opts.clone())
        })
    }

    /// The machines of group `g`, for the log.
    fn group_names(&self, g: usize) -> String {
        self.groups[g]
            .iter()
            .map(|&i| self.machines[i].as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Starts group `g`'s loop; returns once its machines' services are open (or one
    /// failed to).
    fn start(&self, g: usize, signals: &Signals) -> Result<Running, DaemonError> {
        let names = self.group_names(g);
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), DaemonError>>();
        let (reload_tx, reload_rx) = mpsc::channel::<Config>();
        let (cfg, stop) = (self.cfg.clone(), signals.clone());
        let builder = std::thread::Builder::new();
        let spawned = if self.shared {
            let machines = self.groups[g]
                .iter()
                .map(|&i| super::detect_worker::Machine {
                    name: self.machines[i].clone(),
                    make: self.maker(i),
                })
                .collect();
            builder.name(format!("watch-{g}")).spawn(move || {
                super::detect_worker::run(machines, cfg, stop, reload_rx, ready_tx);
                Ok(())
            })
        } else {
            let make = self.maker(self.groups[g][0]);
            builder.name(format!("watch-{names}")).spawn(move || {
                let mut w = match make(cfg) {
                    Ok(w) => {
                        let _ = ready_tx.send(Ok(()));
                        w
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return Ok(());
                    }
                };
                while !stop.stopping() {
                    w.turn()?;
                    if let Ok(new) = reload_rx.try_recv() {
                        w.reload(new);
                    }
                }
                Ok(())
            })
        };
        let thread =
            spawned.map_err(|e| DaemonError::io(format!("starting the loop of {names}"), e))?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Running {
                machines: names,
                thread,
                reload: reload_tx,
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => {
                let why = match thread.join() {
                    Err(p) => panic_message(p.as_ref()),
                    Ok(_) => "it ended before opening its services".into(),
                };
                Err(DaemonError::Invalid(format!(
                    "the loop of {names} did not start: {why}"
                )))
            }
        }
    }

    /// Runs until a stop is requested: starts every machine (a failure to start is
    /// fatal), then supervises.
    pub fn run(&mut self, signals: &Signals) -> Result<(), DaemonError> {
        for i in 0..self.groups.len() {
            match self.start(i, signals) {
                Ok(r) => self.running[i] = Some(r),
                Err(e) => {
                    signals.request_stop();
                    self.join_all();
                    return Err(e);
                }
            }
        }
        tracing::info!(machines = ?self.machines, threads = self.groups.len(), shared = self.shared, "watching");
        while !signals.stopping() {
            std::thread::sleep(Duration::from_millis(20));
            if signals.take_reload() {
                self.reload();
            }
            self.supervise(signals);
        }
        self.join_all();
        tracing::info!("stopped");
        Ok(())
    }

    /// SIGHUP: a config that loads and names a known channel goes to every loop.
    fn reload(&mut self) {
        let new = match Config::load(self.settings.config.as_deref()) {
            Ok(mut c) => {
                self.settings.apply(&mut c);
                c
            }
            Err(e) => {
                tracing::error!("SIGHUP: config not reloaded, keeping the old one: {e}");
                return;
            }
        };
        if let Err(e) = judged_channels(&new) {
            tracing::error!("SIGHUP: config not reloaded, keeping the old one: {e}");
            return;
        }
        if new.detector != self.cfg.detector {
            tracing::info!("SIGHUP: detector settings changed: {:?}", new.detector);
        } else {
            tracing::info!("SIGHUP: detector settings unchanged");
        }
        for r in self.running.iter().flatten() {
            let _ = r.reload.send(new.clone());
        }
        self.cfg = new;
    }

    /// Reports a loop that ended (an error or a panic) and starts it again; retries a
    /// restart that failed, once per pause.
    fn supervise(&mut self, signals: &Signals) {
        for i in 0..self.running.len() {
            if let Some(r) = self.running[i].take_if(|r| r.thread.is_finished()) {
                let m = r.machines;
                match r.thread.join() {
                    Ok(Ok(())) => tracing::warn!(machine = %m, "loop ended; starting it again"),
                    Ok(Err(e)) => tracing::error!(
                        machine = %m,
                        "loop failed: {}; starting it again",
                        error_chain(&e)
                    ),
                    Err(p) => tracing::error!(
                        machine = %m,
                        "loop panicked: {}; starting it again",
                        panic_message(p.as_ref())
                    ),
                }
            }
            if self.running[i].is_none() && !signals.stopping() {
                std::thread::sleep(super::detect_worker::RESTART_PAUSE);
                match self.start(i, signals) {
                    Ok(r) => self.running[i] = Some(r),
                    Err(e) => tracing::error!(
                        machine = %self.group_names(i),
                        "restart failed: {}",
                        error_chain(&e)
                    ),
                }
            }
        }
    }

    fn join_all(&mut self) {
        for r in self.running.iter_mut().filter_map(Option::take) {
            match r.thread.join() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => {
                    tracing::error!(machine = %r.machines, "loop failed: {}", error_chain(&e))
                }
                Err(p) => {
                    tracing::error!(machine = %r.machines, "loop panicked: {}", panic_message(p.as_ref()))
                }
            }
        }
    }
}

/// gearwatch-detect's whole run: the daemon until SIGINT/SIGTERM.
pub fn run(settings: DetectSettings, signals: &Signals) -> Result<(), DaemonError> {
    DetectDaemon::new(settings)?.run(signals)
}

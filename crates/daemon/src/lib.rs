//! The two daemons as library types, on top of every other layer: [`sim::SimDaemon`]
//! (gearwatch-sim) and [`detect::DetectDaemon`] (gearwatch-detect). Each owns its ports,
//! its workers and its state, with one method per concern; the binaries parse
//! arguments, set up logging and signals, and call [`sim::run`] or [`detect::run`].
//!
//! - [`worker`]: [`worker::Worker`], a background job polled for its end; a failure or
//!   panic is reported and the daemon stays up. [`process`]: the guard that stops a
//!   started daemon, and /proc readings (memory, CPU), for the programs that start them.
//! - [`sim`]: the simulator daemon ([`sim::SimCore`] in `core.rs` holds the machine and
//!   its control logic without ports, so it is tested in-process; `settings.rs` its
//!   command line as a type, [`sim::SimSettings`]).
//! - [`detect`], [`detect_worker`], [`watch`], [`judged`], `frame_path.rs`,
//!   `detect_ports.rs`, [`logs`], [`baseline_store`]: the detector daemon, the worker
//!   threads that serve many machines each (one epoll set over their frame wake-ups),
//!   its per-machine loop, each judged channel's monitor, references and baselines, the
//!   path each frame takes through a monitor, the loop's iceoryx2 ports
//!   (recreated when removed underneath), its alarm and trend logs, and the
//!   `--baseline` file (written durably).
//! - `bridge` (with the `zenoh` feature): the fleet bridge (gearwatch-bridge), this
//!   host's machines onto Zenoh; the same feature adds the detector's Zenoh input.

pub mod baseline_store;
#[cfg(feature = "zenoh")]
pub mod bridge;
pub mod detect;
mod detect_ports;
pub mod detect_worker;
pub mod frame_path;
pub mod judged;
pub mod logs;
pub mod process;
pub mod sim;
pub mod watch;
pub mod worker;

use gearwatch_config::ConfigError;
use gearwatch_ipc::IpcError;
use gearwatch_model::rotor::SimError;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Why a daemon could not start (or, for the supervisor, stopped).
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[cfg(feature = "zenoh")]
    #[error(transparent)]
    Fleet(#[from] gearwatch_fleet::FleetError),
    /// A command-line value or combination that cannot work, named.
    #[error("{0}")]
    Invalid(String),
    /// A file or thread operation.
    #[error("{what}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
}

impl DaemonError {
    pub(crate) fn io(what: impl Into<String>, source: std::io::Error) -> Self {
        Self::Io {
            what: what.into(),
            source,
        }
    }
}

/// The flags the daemons' signal handlers set: stop (SIGINT, SIGTERM) and reload
/// (SIGHUP). Tests build them with [`Signals::manual`] and set them by hand.
#[derive(Debug, Clone, Default)]
pub struct Signals {
    stop: Arc<AtomicBool>,
    hup: Arc<AtomicBool>,
}

impl Signals {
    /// Flags set by SIGINT/SIGTERM (stop) and SIGHUP (reload), via signal-hook.
    pub fn install() -> Result<Self, DaemonError> {
        let s = Self::manual();
        Self::stop_on_signals(&s.stop)?;
        signal_hook::flag::register(signal_hook::consts::SIGHUP, Arc::clone(&s.hup))
            .map_err(|e| DaemonError::io("installing the SIGHUP handler", e))?;
        Ok(s)
    }

    /// The stop flag alone, set by SIGINT/SIGTERM: for the operator's tools, which stop
    /// cleanly on those and leave SIGHUP its default (a closed terminal ends them).
    pub fn install_stop() -> Result<Arc<AtomicBool>, DaemonError> {
        let stop = Arc::new(AtomicBool::new(false));
        Self::stop_on_signals(&stop)?;
        Ok(stop)
    }

    /// Makes SIGINT/SIGTERM set `flag`.
    pub fn stop_on_signals(flag: &Arc<AtomicBool>) -> Result<(), DaemonError> {
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, Arc::clone(flag))
                .map_err(|e| DaemonError::io("installing the SIGINT/SIGTERM handlers", e))?;
        }
        Ok(())
    }

    /// Flags no signal touches.
    pub fn manual() -> Self {
        Self::default()
    }

    /// A stop was requested.
    pub fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Requests a stop.
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    /// Requests a reload (as SIGHUP does).
    pub fn request_reload(&self) {
        self.hup.store(true, Ordering::Relaxed);
    }

    /// Takes a pending reload request.
    pub fn take_reload(&self) -> bool {
        self.hup.swap(false, Ordering::Relaxed)
    }
}

pub use gearwatch_ipc::error_chain;

/// Sets this process's iceoryx2 prefix: `--iox-prefix` when given, else the config's
/// `ipc.prefix`, else `GEARWATCH_IOX_PREFIX` stays in force. Before any node is made.
pub fn use_prefix(flag: Option<&str>, cfg: &gearwatch_config::Config) -> Result<(), DaemonError> {
    match flag {
        Some(p) => gearwatch_ipc::set_prefix(Some(p), "--iox-prefix")?,
        None => gearwatch_ipc::set_prefix(cfg.ipc.prefix.as_deref(), "ipc.prefix")?,
    }
    Ok(())
}

/// The CPUs the process could use before [`pin_to_cpu`] narrowed them, so that
/// background jobs ([`worker::Worker`]) run beside a pinned, spinning thread instead of
/// queueing behind it on its core.
static UNPINNED: std::sync::OnceLock<libc::cpu_set_t> = std::sync::OnceLock::new();

/// Pins the calling thread (and the threads it starts afterwards, except background
/// workers) to CPU `cpu` (`sched_setaffinity`): latency benchmarks put the publisher and
/// the detector on different cores. A CPU this process may not use is an error naming
/// it.
pub fn pin_to_cpu(cpu: usize) -> Result<(), DaemonError> {
    let max = 8 * std::mem::size_of::<libc::cpu_set_t>();
    if cpu >= max {
        return Err(DaemonError::Invalid(format!(
            "--cpu {cpu}: above the largest CPU number this build can pin ({})",
            max - 1
        )));
    }
    let size = std::mem::size_of::<libc::cpu_set_t>();
    // SAFETY: sched_getaffinity writes at most `size` bytes into the set we own.
    unsafe {
        let mut before: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, size, &mut before) == 0 {
            let _ = UNPINNED.set(before);
        }
    }
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes inside it (cpu < its
    // bit count, checked above); sched_setaffinity reads the set we own.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, size, &set)
    };
    if rc != 0 {
        return Err(DaemonError::io(
            format!("--cpu {cpu}: pinning to this CPU"),
            std::io::Error::last_os_error(),
        ));
    }
    Ok(())
}

/// Gives the calling thread back the CPUs the process had before [`pin_to_cpu`] (no-op
/// when nothing was pinned). Best effort: a refusal leaves the thread where it was.
pub(crate) fn unpin_current_thread() {
    if let Some(set) = UNPINNED.get() {
        // SAFETY: sched_setaffinity reads the set, which lives in a static.
        unsafe {
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), set);
        }
    }
}

/// A machine name from the command line (checked like `machine.name`) or the config's.
pub(crate) fn machine_name(
    cfg: &gearwatch_config::Config,
    arg: Option<&str>,
) -> Result<String, DaemonError> {
    cfg.machine_name(arg).map_err(DaemonError::Invalid)
}

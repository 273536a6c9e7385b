//! gearwatch-detect: the crack detector daemon. Reads a machine's acceleration frames
//! from iceoryx2 shared memory, subtracts its own healthy-model response, and raises
//! alarms (alarm log, alarm service); serves status and acknowledgements. SIGHUP reloads
//! the settings and reopens the logs, SIGINT/SIGTERM stop. This binary parses arguments
//! and installs logging and signals; the daemon is `gearwatch::daemon::detect`.

use clap::Parser;
use gearwatch::daemon::Signals;
use gearwatch::daemon::detect::{self, DetectSettings};
use std::path::PathBuf;

#[derive(Parser)]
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

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    gearwatch::cli::daemon_main("gearwatch-detect", || -> anyhow::Result<()> {
        let settings = DetectSettings {
            config: a.config,
            machines: a.machine,
            alarm_log: a.alarm_log,
            trend_log: a.trend_log,
            baseline: a.baseline,
            busy_poll: a.busy_poll,
        };
        Ok(detect::run(settings, &Signals::install()?)?)
    })
}

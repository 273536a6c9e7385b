//! gearwatch-detect: the crack detector daemon. Reads a machine's acceleration frames
//! from iceoryx2 shared memory (or, with `--source zenoh`, another host's over Zenoh), subtracts its own healthy-model response, and raises
//! alarms (alarm log, alarm service); serves status and acknowledgements. SIGHUP reloads
//! the settings and reopens the logs, SIGINT/SIGTERM stop. This binary parses arguments
//! and installs logging and signals; the daemon is `gearwatch::daemon::detect`. Without the `fleet` feature
//! (`--no-default-features`) it links no Zenoh and `--source zenoh` is refused.

use clap::Parser;
use gearwatch::daemon::Signals;
use gearwatch::daemon::detect::{self, DetectSettings, FrameInput};
#[cfg(feature = "fleet")]
use gearwatch::fleet::MachineKey;
use std::path::PathBuf;

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Source {
    Shm,
    Zenoh,
}

#[derive(Parser)]
#[command(name = "gearwatch-detect", version, about = "Crack detector daemon")]
struct Args {
    /// Gearbox configuration (TOML) with the [detector] section; embedded when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machines to watch (repeat the flag) [default: machine.name from the config]. With
    /// `--source zenoh`: one SITE/HOST/MACHINE.
    #[arg(long)]
    machine: Vec<String>,
    /// Where frames come from: this host's shared memory, or another host's bridge
    /// over Zenoh (started there with --forward-frames MACHINE).
    #[arg(long, value_enum, default_value_t = Source::Shm)]
    source: Source,
    /// Zenoh endpoint to connect to with `--source zenoh` (repeat) [default: fleet.connect]
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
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
    /// Read frames from a Unix stream socket listening at this path instead of shared
    /// memory (the comparison transport of `gearctl bench`; one machine).
    #[arg(long, value_name = "PATH")]
    frames_from_socket: Option<PathBuf>,
    /// Publish per-frame receive and finish times on gearwatch/<machine>/stamps.
    #[arg(long)]
    stamps: bool,
    /// Receive and stamp frames without running the monitor (transport benchmarks).
    #[arg(long)]
    transport_only: bool,
    /// Pin the daemon to this CPU (sched_setaffinity).
    #[arg(long)]
    cpu: Option<usize>,
    /// The per-revolution judgement, over `[detector] method`: model (residual against
    /// the healthy model, depth estimate, DANGER); the model-free classic (TSA minus the
    /// healthy TSA), classic-raw, ar, classic-matched (ALERT only); or an ablation,
    /// model-generic-shape or model-no-template. A changed method takes effect at the
    /// next operating point.
    #[arg(long, value_parser = [
        "model", "classic", "classic-raw", "ar", "classic-matched",
        "model-generic-shape", "model-no-template",
    ])]
    method: Option<String>,
    /// The judged channel, over `[detector] channel`: a channel's name, or "all" for
    /// every channel of the gearbox, each judged on its own (its own reference,
    /// baseline and state; alarm lines and the status name the channel).
    #[arg(long, value_name = "NAME|all")]
    channel: Option<String>,
    #[command(flatten)]
    prefix: gearwatch::cli::PrefixArg,
}

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    gearwatch::cli::daemon_main("gearwatch-detect", || -> anyhow::Result<()> {
        let input = match (a.source, a.frames_from_socket) {
            (Source::Zenoh, Some(_)) => {
                anyhow::bail!("--frames-from-socket and --source zenoh exclude each other")
            }
            #[cfg(not(feature = "fleet"))]
            (Source::Zenoh, None) => {
                anyhow::bail!(
                    "--source zenoh: this gearwatch-detect was built without the fleet feature"
                )
            }
            #[cfg(feature = "fleet")]
            (Source::Zenoh, None) => match a.machine.as_slice() {
                [m] => FrameInput::Zenoh(MachineKey::parse(m).map_err(anyhow::Error::msg)?),
                _ => anyhow::bail!("--source zenoh needs one --machine SITE/HOST/MACHINE"),
            },
            (Source::Shm, Some(p)) => FrameInput::UnixSocket(p),
            (Source::Shm, None) => FrameInput::SharedMemory,
        };
        if a.source == Source::Shm && !a.connect.is_empty() {
            anyhow::bail!("--connect is for --source zenoh");
        }
        let settings = DetectSettings {
            config: a.config,
            machines: a.machine,
            alarm_log: a.alarm_log,
            trend_log: a.trend_log,
            baseline: a.baseline,
            busy_poll: a.busy_poll,
            input,
            stamps: a.stamps,
            transport_only: a.transport_only,
            cpu: a.cpu,
            connect: a.connect,
            iox_prefix: a.prefix.iox_prefix,
            method: a
                .method
                .as_deref()
                .map(str::parse)
                .transpose()
                .map_err(anyhow::Error::msg)?,
            channel: a.channel,
        };
        Ok(detect::run(settings, &Signals::install()?)?)
    })
}

//! gearwatch-bridge: this host's machines on Zenoh, for a fleet view across hosts. Finds
//! the local machines by iceoryx2 service discovery and publishes their alarms, trend
//! records and state under `gearwatch/<site>/<host>/<machine>/...`, with a liveliness
//! token per machine; answers status queries; forwards frames of the machines named with
//! `--forward-frames` (remote detectors). Read-only unless `--allow-control` (which needs
//! TLS with client certificates). This binary parses arguments and installs logging and
//! signals; the daemon is `gearwatch::daemon::bridge`.

use clap::Parser;
use gearwatch::daemon::Signals;
use gearwatch::daemon::bridge::{self, BridgeSettings};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "gearwatch-bridge",
    version,
    about = "Fleet bridge: local machines onto Zenoh"
)]
struct Args {
    /// Configuration (TOML) with the [fleet] section; embedded defaults when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Site name (first level of the keys) [default: fleet.site]
    #[arg(long)]
    site: Option<String>,
    /// This host's name in the keys [default: fleet.host, else the hostname]
    #[arg(long)]
    host: Option<String>,
    /// Listen on this endpoint, e.g. tcp/127.0.0.1:7447 (repeat) [default: fleet.listen]
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// Connect to this endpoint (repeat) [default: fleet.connect]
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// Accept crack changes and acknowledgements from remote clients (needs tls/
    /// endpoints with fleet.tls.enable_mtls = true).
    #[arg(long)]
    allow_control: bool,
    /// Also publish this machine's acceleration frames on Zenoh (repeat).
    #[arg(long, value_name = "MACHINE")]
    forward_frames: Vec<String>,
    #[command(flatten)]
    prefix: gearwatch::cli::PrefixArg,
}

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    gearwatch::cli::daemon_main("gearwatch-bridge", || -> anyhow::Result<()> {
        let settings = BridgeSettings {
            config: a.config,
            site: a.site,
            host: a.host,
            listen: a.listen,
            connect: a.connect,
            allow_control: a.allow_control,
            forward_frames: a.forward_frames,
            iox_prefix: a.prefix.iox_prefix,
        };
        Ok(bridge::run(settings, &Signals::install()?)?)
    })
}

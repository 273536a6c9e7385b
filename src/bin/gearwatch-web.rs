//! gearwatch-web: the live view in the browser. Reads this host's detectors over iceoryx2
//! (or, with `--fleet`, every host of a fleet over Zenoh) and serves an overview of every
//! machine, a live page per machine, a JSON API and Prometheus metrics, on loopback
//! unless `--listen` says otherwise. This binary parses arguments and installs logging
//! and signals; the server is `gearwatch::web`.

use anyhow::Context;
use clap::Parser;
use gearwatch::config::Config;
use gearwatch::daemon::Signals;
use gearwatch::web::{Source, Web, local::Place};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "gearwatch-web",
    version,
    about = "Live view: every machine's state, trends and alarms in the browser; /metrics for Prometheus"
)]
struct Args {
    /// Address to serve on (port 0: any free port, printed) [default: 127.0.0.1:8080]
    #[arg(long, default_value = "127.0.0.1:8080")]
    listen: String,
    /// Read a fleet over Zenoh (the [fleet] settings of --config) instead of this host's
    /// detectors over iceoryx2.
    #[arg(long)]
    fleet: bool,
    /// With --fleet: connect to this endpoint, e.g. tcp/127.0.0.1:7447 (repeat)
    /// [default: fleet.connect]
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// Configuration (TOML); embedded defaults when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Let the page acknowledge alarms (from this host only; over a fleet only with TLS
    /// client certificates).
    #[arg(long)]
    allow_ack: bool,
    #[command(flatten)]
    prefix: gearwatch::cli::PrefixArg,
}

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    gearwatch::cli::daemon_main("gearwatch-web", || -> anyhow::Result<()> {
        let cfg = Config::load(a.config.as_deref())?;
        gearwatch::daemon::use_prefix(a.prefix.iox_prefix.as_deref(), &cfg)?;
        anyhow::ensure!(
            a.fleet || a.connect.is_empty(),
            "--connect is for --fleet (this host's machines are read over iceoryx2)"
        );
        let source = if a.fleet {
            let mut f = cfg.fleet.clone();
            if !a.connect.is_empty() {
                f.connect = a.connect.clone();
            }
            f.validate()
                .map_err(|(k, r)| anyhow::anyhow!("{k}: {r}"))
                .context("the [fleet] settings")?;
            Source::Fleet(Box::new(f))
        } else {
            Source::Local(Place {
                site: cfg.fleet.site.clone(),
                host: gearwatch::fleet::host_name(&cfg.fleet.host),
            })
        };
        let addr: Option<std::net::SocketAddr> = a.listen.parse().ok();
        if addr.is_some_and(|s| !s.ip().is_loopback()) {
            tracing::warn!(listen = %a.listen, "serving beyond this host: anyone who reaches it sees every machine");
        }
        let stop = Signals::install_stop()?;
        let web = Web::start(&a.listen, source, a.allow_ack, std::sync::Arc::clone(&stop))?;
        // The one line a script reads to find the page (with --listen ...:0).
        println!("gearwatch-web: serving {}", web.url());
        tracing::info!(url = %web.url(), fleet = a.fleet, allow_ack = a.allow_ack, "live view up");
        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        web.join();
        tracing::info!("live view stopped");
        Ok(())
    })
}

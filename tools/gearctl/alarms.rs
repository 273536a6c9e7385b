//! `gearctl alarms` (print a machine's alarms as the detector raises them; with
//! `--fleet --follow`, every host's through Zenoh) and
//! `gearctl ack` (acknowledge the raised alarms of a machine).

use crate::control::machine_of;
use anyhow::{Context, Result, bail};
use gearwatch::detect::StateChange;
use gearwatch::ipc::detector::{DetectorStatus, ErrorReply};
use gearwatch::ipc::{self, detector};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

#[derive(clap::Args)]
pub struct AlarmsArgs {
    /// Gearbox configuration (for the default machine name).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine name [default: machine.name from the config]
    #[arg(long)]
    machine: Option<String>,
    /// Keep printing new alarms until interrupted.
    #[arg(long)]
    follow: bool,
    /// Print the alarm log's JSON lines instead of a summary per alarm.
    #[arg(long)]
    json: bool,
    /// Every host's alarms through their bridges over Zenoh (with --follow).
    #[arg(long)]
    fleet: bool,
    /// A bridge's endpoint for --fleet (repeat) [default: fleet.connect]
    #[arg(long, value_name = "ENDPOINT", requires = "fleet")]
    connect: Vec<String>,
}

#[derive(clap::Args)]
pub struct AckArgs {
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine name [default: machine.name from the config]
    #[arg(long, conflicts_with = "remote")]
    machine: Option<String>,
    /// A machine on another host, through its bridge over Zenoh (the bridge must run
    /// with --allow-control over TLS with client certificates).
    #[arg(long, value_name = "SITE/HOST/MACHINE")]
    remote: Option<String>,
    /// The bridge's endpoint for --remote (repeat) [default: fleet.connect]
    #[arg(long, value_name = "ENDPOINT", requires = "remote")]
    connect: Vec<String>,
    /// Seconds to wait for the detector's reply.
    #[arg(long, default_value_t = 5.0)]
    timeout_s: f64,
}

pub fn alarms(a: AlarmsArgs) -> Result<()> {
    if a.fleet {
        if !a.follow {
            bail!("--fleet follows the alarms as they are raised: add --follow");
        }
        let reach = crate::fleet::Reach {
            config: a.config,
            connect: a.connect,
        };
        return crate::fleet::follow_alarms(&reach, a.json);
    }
    let machine = machine_of(&a.config, &a.machine)?;
    let node = ipc::node(&format!("gearctl-{}", std::process::id()))?;
    let sub = detector::alarm_subscriber(&node, &machine)?;
    let stop = gearwatch::daemon::Signals::install_stop()?;
    // The history arrives on the first receives; without --follow stop when it is drained.
    std::thread::sleep(Duration::from_millis(50));
    loop {
        let mut any = false;
        while let Some(s) = sub.receive().context("receiving alarms")? {
            any = true;
            let text = s.payload().text().to_string();
            if a.json {
                println!("{text}");
            } else {
                match serde_json::from_str::<StateChange>(&text) {
                    Ok(c) => println!("{}", c.summary()),
                    Err(e) => {
                        eprintln!("gearctl: an alarm message is not an alarm line ({e}): {text}")
                    }
                }
            }
        }
        if (!a.follow && !any) || stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn ack(a: AckArgs) -> Result<()> {
    if let Some(r) = &a.remote {
        let reach = crate::fleet::Reach {
            config: a.config.clone(),
            connect: a.connect.clone(),
        };
        let body = gearwatch::fleet::control::RemoteAction::Ack;
        let v = crate::fleet::remote(&reach, r, &body, a.timeout_s)?;
        println!(
            "{r}: acknowledged; state now {} ({})",
            v["state"].as_str().unwrap_or("?"),
            v["reason"].as_str().unwrap_or("")
        );
        return Ok(());
    }
    let machine = machine_of(&a.config, &a.machine)?;
    let node = ipc::node(&format!("gearctl-{}", std::process::id()))?;
    let r = detector::request(
        &node,
        &machine,
        detector::DetectorRequest {
            kind: detector::kind::ACK,
            reserved: 0,
        },
        Duration::from_secs_f64(a.timeout_s),
    )?;
    if r.ok == 0 {
        let why = r
            .parse::<ErrorReply>()
            .map_or_else(|_| r.text().to_string(), |e| e.error);
        bail!("rejected by the detector: {why}");
    }
    let s: DetectorStatus = r.parse().context("the detector's reply")?;
    println!(
        "machine {machine}: acknowledged; state now {} ({})",
        s.monitor.state.as_str(),
        s.monitor.reason
    );
    Ok(())
}

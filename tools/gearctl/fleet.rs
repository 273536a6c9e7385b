//! `gearctl fleet`: one table of every machine on every reachable host, through the
//! hosts' bridges over Zenoh; `--follow` prints state changes, alarms and machines
//! appearing or disappearing as they happen. `gearctl alarms --fleet --follow` (in
//! alarms.rs) follows the alarms alone through [`follow_alarms`].

use anyhow::Result;
use gearwatch::config::Config;
use gearwatch::config::fleet::FleetConfig;
use gearwatch::detect::StateChange;
use gearwatch::fleet::records::FleetEntry;
use gearwatch::fleet::view::{self, Follow, Follower};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Where the fleet is reached: the config's `[fleet]` with `--connect` applied.
#[derive(clap::Args, Clone)]
pub struct Reach {
    /// Configuration with the [fleet] section (endpoints, TLS files).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A bridge's endpoint, e.g. tcp/127.0.0.1:7447 (repeat) [default: fleet.connect]
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
}

impl Reach {
    pub fn fleet(&self) -> Result<FleetConfig> {
        let mut f = Config::load(self.config.as_deref())?.fleet;
        if !self.connect.is_empty() {
            f.connect = self.connect.clone();
        }
        f.validate()
            .map_err(|(k, r)| anyhow::anyhow!("--connect: {k}: {r}"))?;
        if f.connect.is_empty() && !f.multicast_scouting {
            anyhow::bail!("no bridge to reach: give --connect ENDPOINT (or fleet.connect)");
        }
        Ok(f)
    }
}

#[derive(clap::Args)]
pub struct FleetArgs {
    #[command(flatten)]
    reach: Reach,
    /// Print `{"machines": [...]}` (with --follow: one JSON object per event).
    #[arg(long)]
    json: bool,
    /// Print changes as they happen until interrupted.
    #[arg(long)]
    follow: bool,
    /// Seconds to wait for the hosts' answers.
    #[arg(long, default_value_t = 2.0)]
    timeout_s: f64,
}

fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = gearwatch::daemon::Signals::install_stop()?;
    Ok(stop)
}

fn line(e: &FleetEntry) -> String {
    let depth = e
        .estimated_depth_mm
        .map_or("-".to_string(), |d| format!("{d:.2}"));
    let last = e.last_alarm.as_ref().map_or("-".to_string(), |a| {
        format!("{} at {}", a.state.as_str(), a.time)
    });
    format!(
        "{:<10} {:<14} {:<12} {:<7} {:<25} {:>8} {:<9} {}",
        e.site,
        e.host,
        e.machine,
        e.state.as_str(),
        e.since.as_deref().unwrap_or("-"),
        depth,
        if e.reachable { "yes" } else { "NO" },
        last
    )
}

const HEADER: &str = "site       host           machine      state   since                     depth_mm reachable last alarm";

pub fn run(a: FleetArgs) -> Result<()> {
    let f = a.reach.fleet()?;
    if a.follow {
        return follow(&f, a.json);
    }
    let machines = view::snapshot(&f, Duration::from_secs_f64(a.timeout_s))?;
    if a.json {
        println!("{}", serde_json::json!({ "machines": machines }));
        return Ok(());
    }
    if machines.is_empty() {
        println!("no machine found through {:?}", f.connect);
        return Ok(());
    }
    println!("{HEADER}");
    for e in &machines {
        println!("{}", line(e));
    }
    Ok(())
}

fn follow(f: &FleetConfig, json: bool) -> Result<()> {
    let stop = stop_flag()?;
    let mut fl = Follower::open(f, Follow::Everything)?;
    if !json {
        println!("event       {HEADER}");
    }
    while !stop.load(Ordering::Relaxed) {
        if let Some((e, _)) = fl.next(Duration::from_millis(200)) {
            if json {
                println!("{}", serde_json::to_string(&e)?);
            } else {
                println!("{:<11} {}", e.event.as_deref().unwrap_or(""), line(&e));
            }
        }
    }
    if fl.lost > 0 {
        eprintln!(
            "gearctl: {} records missing from the bridges' sequences",
            fl.lost
        );
    }
    Ok(())
}

/// `gearctl alarms --fleet --follow`: every host's alarms as they are raised (the alarm
/// line's JSON with the bridge's stamp, or a summary per alarm).
pub fn follow_alarms(reach: &Reach, json: bool) -> Result<()> {
    let f = reach.fleet()?;
    let stop = stop_flag()?;
    let mut fl = Follower::open(&f, Follow::Alarms)?;
    while !stop.load(Ordering::Relaxed) {
        let Some((e, Some(v))) = fl.next(Duration::from_millis(200)) else {
            continue;
        };
        if json {
            println!("{v}");
        } else if let Ok(c) = serde_json::from_value::<StateChange>(v) {
            println!("{}/{} {}", e.site, e.host, c.summary());
        }
    }
    Ok(())
}

/// One remote control request through the bridge watching `machine` (SITE/HOST/MACHINE).
pub fn remote(
    reach: &Reach,
    machine: &str,
    body: &gearwatch::fleet::control::RemoteAction,
    timeout_s: f64,
) -> Result<serde_json::Value> {
    let f = reach.fleet()?;
    let key = gearwatch::fleet::MachineKey::parse(machine).map_err(anyhow::Error::msg)?;
    Ok(gearwatch::fleet::control::request(
        &f,
        &key,
        body,
        Duration::from_secs_f64(timeout_s),
    )?)
}

//! `gearctl alarms` (print a machine's alarms as the detector raises them) and
//! `gearctl ack` (acknowledge the raised alarms of a machine).

use crate::control::machine_of;
use anyhow::{Result, bail};
use gearwatch::ipc::{self, detector};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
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
}

#[derive(clap::Args)]
pub struct AckArgs {
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine name [default: machine.name from the config]
    #[arg(long)]
    machine: Option<String>,
    /// Seconds to wait for the detector's reply.
    #[arg(long, default_value_t = 5.0)]
    timeout_s: f64,
}

/// One alarm line for people.
pub fn summary(j: &serde_json::Value) -> String {
    let depth = j["estimated_depth_mm"]
        .as_f64()
        .map(|q| {
            let r = &j["depth_range_mm"];
            format!(
                ", estimated depth {q:.2} mm ({:.2}..{:.2})",
                r[0].as_f64().unwrap_or(f64::NAN),
                r[1].as_f64().unwrap_or(f64::NAN)
            )
        })
        .unwrap_or_default();
    format!(
        "{} {} {} {} -> {}: {}{} (frame {}, sample {})",
        j["time"].as_str().unwrap_or(""),
        j["machine"].as_str().unwrap_or(""),
        j["event"].as_str().unwrap_or(""),
        j["previous_state"].as_str().unwrap_or(""),
        j["state"].as_str().unwrap_or(""),
        j["reason"].as_str().unwrap_or(""),
        depth,
        j["sequence"],
        j["sample_index"]
    )
}

pub fn alarms(a: AlarmsArgs) -> Result<()> {
    let machine = machine_of(&a.config, &a.machine)?;
    let node = ipc::node(&format!("gearctl-{}", std::process::id()))?;
    let sub = detector::alarm_subscriber(&node, &machine)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))?;
    }
    // The history arrives on the first receives; without --follow stop when it is drained.
    std::thread::sleep(Duration::from_millis(50));
    loop {
        let mut any = false;
        while let Some(s) = sub
            .receive()
            .map_err(|e| anyhow::anyhow!("receiving alarms: {e:?}"))?
        {
            any = true;
            let text = s.payload().text().to_string();
            if a.json {
                println!("{text}");
            } else {
                match serde_json::from_str::<serde_json::Value>(&text) {
                    Ok(j) => println!("{}", summary(&j)),
                    Err(_) => println!("{text}"),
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
        bail!("rejected by the detector: {}", r.text());
    }
    let j: serde_json::Value = serde_json::from_str(r.text()).unwrap_or_default();
    println!(
        "machine {machine}: acknowledged; state now {} ({})",
        j["state"].as_str().unwrap_or("?"),
        j["reason"].as_str().unwrap_or("")
    );
    Ok(())
}

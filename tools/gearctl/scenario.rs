//! `gearctl scenario FILE`: runs a crack-growth scenario against a running simulator,
//! timed in simulated seconds from the scenario's start; `--check` validates the file and
//! prints the plan without sending anything.

use crate::control::{machine_of, send};
use anyhow::{Context, Result, bail};
use gearwatch::ipc::control::{ControlRequest, kind};
use gearwatch::ipc::{self, control_port};
use gearwatch::scenario::Scenario;
use std::path::PathBuf;
use std::time::Duration;

#[derive(clap::Args)]
pub struct ScenarioArgs {
    /// Scenario file (TOML; see config/scenarios/).
    file: PathBuf,
    /// Gearbox configuration (for the default machine name).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine name [default: machine.name from the config]
    #[arg(long)]
    machine: Option<String>,
    /// Validate and print the plan; send nothing.
    #[arg(long)]
    check: bool,
}

pub fn run(a: ScenarioArgs) -> Result<()> {
    let name = a.file.display().to_string();
    let text = std::fs::read_to_string(&a.file).with_context(|| format!("cannot read {name}"))?;
    let sc = Scenario::parse(&text, &name)?;
    println!(
        "scenario {name}: {} ({} changes over {:.1} s simulated)",
        sc.description,
        sc.actions.len(),
        sc.duration_s()
    );
    if a.check {
        for act in &sc.actions {
            println!("  t = {:8.2} s  {}", act.at_s, act.text);
        }
        return Ok(());
    }
    let machine = machine_of(&a.config, &a.machine)?;
    let node = ipc::node(&format!("gearctl-{}", std::process::id()))?;
    let status = ControlRequest {
        kind: kind::STATUS,
        ..Default::default()
    };
    let sim_time = |node: &_| -> Result<f64> {
        let r = control_port::request(node, &machine, status, Duration::from_secs(5))?;
        Ok((r.frames_published * r.samples_per_frame) as f64 / r.sample_rate_hz.max(1.0))
    };
    let t0 = sim_time(&node)?;
    for act in &sc.actions {
        while sim_time(&node)? < t0 + act.at_s {
            std::thread::sleep(Duration::from_millis(20));
        }
        let mut from = 0;
        for req in &act.requests {
            let r = send(&node, &machine, *req, Duration::from_secs(10))?;
            if r.ok == 0 {
                bail!(
                    "t = {:.2} s ({}): rejected by the simulator: {}",
                    act.at_s,
                    act.text,
                    r.error_text()
                );
            }
            from = r.applies_from_sample;
        }
        println!(
            "  t = {:8.2} s  {}  (applies from sample {from})",
            act.at_s, act.text
        );
    }
    println!("scenario done");
    Ok(())
}

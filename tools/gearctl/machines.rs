//! `gearctl machines`: the simulators and detectors running on this host (under the
//! current GEARWATCH_IOX_PREFIX), found through iceoryx2's service discovery: the
//! `gearwatch/<m>/accel` and `gearwatch/<m>/detector` services with a live node attached.

use anyhow::Result;
use gearwatch::ipc as gw;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use std::collections::BTreeMap;

#[derive(clap::Args)]
pub struct MachinesArgs {
    /// Print one JSON array.
    #[arg(long)]
    json: bool,
}

#[derive(Default, serde::Serialize)]
struct Found {
    machine: String,
    simulator_pids: Vec<u32>,
    detector_pids: Vec<u32>,
}

pub fn run(a: MachinesArgs) -> Result<()> {
    let cfg = gw::config()?;
    let mut found: BTreeMap<String, Found> = BTreeMap::new();
    ipc::Service::list(&cfg, |svc: ServiceDetails<ipc::Service>| {
        let name = svc.static_details.name().as_str().to_string();
        let parts: Vec<&str> = name.split('/').collect();
        if let ["gearwatch", m, role @ ("accel" | "detector")] = parts.as_slice() {
            let mut pids = Vec::new();
            if let Some(d) = &svc.dynamic_details {
                for n in &d.nodes {
                    if let NodeState::Alive(v) = n
                        && let Some(det) = v.details()
                    {
                        let want = if *role == "accel" {
                            "gearwatch-sim-"
                        } else {
                            "gearwatch-detect-"
                        };
                        if det.name().as_str().starts_with(want)
                            && let Ok(pid) = v.id().pid::<ipc::Service>()
                        {
                            pids.push(pid.value() as u32);
                        }
                    }
                }
            }
            if !pids.is_empty() {
                let f = found.entry(m.to_string()).or_insert_with(|| Found {
                    machine: m.to_string(),
                    ..Default::default()
                });
                let list = if *role == "accel" {
                    &mut f.simulator_pids
                } else {
                    &mut f.detector_pids
                };
                list.extend(pids);
                list.sort_unstable();
                list.dedup();
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow::anyhow!("listing iceoryx2 services: {e:?}"))?;
    let v: Vec<&Found> = found.values().collect();
    if a.json {
        println!("{}", serde_json::to_string(&v)?);
        return Ok(());
    }
    if v.is_empty() {
        println!(
            "no gearwatch simulator or detector running (prefix {:?})",
            std::env::var(gw::PREFIX_ENV).unwrap_or_default()
        );
    }
    for f in v {
        let pids = |p: &Vec<u32>| {
            if p.is_empty() {
                "-".to_string()
            } else {
                p.iter().map(u32::to_string).collect::<Vec<_>>().join(",")
            }
        };
        println!(
            "{:<20} simulator pid {:<10} detector pid {}",
            f.machine,
            pids(&f.simulator_pids),
            pids(&f.detector_pids)
        );
    }
    Ok(())
}

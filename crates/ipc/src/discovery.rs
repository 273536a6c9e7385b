//! Which machines run on this host (under the current prefix): iceoryx2's service
//! discovery, the `gearwatch/<m>/accel` and `gearwatch/<m>/detector` services with a
//! live simulator or detector node attached. Used by `gearctl machines` and the fleet
//! bridge.

use super::IpcError;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use std::collections::BTreeMap;

/// The daemons found for one machine.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct Running {
    pub machine: String,
    pub simulator_pids: Vec<u32>,
    pub detector_pids: Vec<u32>,
}

/// Every machine with a live simulator or detector, by name.
pub fn running_machines() -> Result<BTreeMap<String, Running>, IpcError> {
    let cfg = super::config()?;
    let mut found: BTreeMap<String, Running> = BTreeMap::new();
    ipc::Service::list(&cfg, |svc: ServiceDetails<ipc::Service>| {
        let name = svc.static_details.name().as_str().to_string();
        let parts: Vec<&str> = name.split('/').collect();
        if let ["gearwatch", m, role @ ("accel" | "detector")] = parts.as_slice() {
            let want = if *role == "accel" {
                "gearwatch-sim-"
            } else {
                "gearwatch-detect-"
            };
            let mut pids = Vec::new();
            for n in svc.dynamic_details.iter().flat_map(|d| &d.nodes) {
                if let NodeState::Alive(v) = n
                    && let Some(det) = v.details()
                    && det.name().as_str().starts_with(want)
                    && let Ok(pid) = v.id().pid::<ipc::Service>()
                {
                    pids.push(pid.value() as u32);
                }
            }
            if !pids.is_empty() {
                let f = found.entry(m.to_string()).or_insert_with(|| Running {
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
    .map_err(|e| IpcError::failed("listing iceoryx2 services", e))?;
    Ok(found)
}

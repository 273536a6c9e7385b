//! `gearctl machines`: the simulators and detectors running on this host (under the
//! current GEARWATCH_IOX_PREFIX), found through iceoryx2's service discovery: the
//! `gearwatch/<m>/accel` and `gearwatch/<m>/detector` services with a live node attached.

use anyhow::Result;
use gearwatch::ipc as gw;

#[derive(clap::Args)]
pub struct MachinesArgs {
    /// Print one JSON array.
    #[arg(long)]
    json: bool,
}

pub fn run(a: MachinesArgs) -> Result<()> {
    let found = gw::discovery::running_machines()?;
    let v: Vec<&gw::discovery::Running> = found.values().collect();
    if a.json {
        println!("{}", serde_json::to_string(&v)?);
        return Ok(());
    }
    if v.is_empty() {
        println!(
            "no gearwatch simulator or detector running (prefix {:?})",
            gw::prefix().unwrap_or_else(|| "iox2_".into())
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

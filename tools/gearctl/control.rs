//! `gearctl inject` and `gearctl status`: one request to a running simulator's control
//! service, its reply printed (status adds the detector's view when one answers). Exit 0 when applied; non-zero with the error text when
//! rejected, or when no simulator answers (saying which).

use anyhow::{Result, bail};
use gearwatch::cli::CrackArgs;
use gearwatch::config::Config;
use gearwatch::fleet::control::RemoteAction;
use gearwatch::ipc::{
    self,
    control::{ControlReply, ControlRequest, kind},
    control_port,
};
use std::path::PathBuf;
use std::time::Duration;

#[derive(clap::Args)]
pub struct InjectArgs {
    /// Gearbox configuration (for the default machine name).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine name [default: machine.name from the config]
    #[arg(long, conflicts_with = "remote")]
    machine: Option<String>,
    /// A machine on another host, through its bridge over Zenoh (the bridge must run
    /// with --allow-control over TLS with client certificates). Crack changes only.
    #[arg(long, value_name = "SITE/HOST/MACHINE", conflicts_with_all = ["speed_rpm", "load_nm", "noise_snr_db", "no_noise"])]
    remote: Option<String>,
    /// The bridge's endpoint for --remote (repeat) [default: fleet.connect]
    #[arg(long, value_name = "ENDPOINT", requires = "remote")]
    connect: Vec<String>,
    #[command(flatten)]
    crack: CrackArgs,
    /// Remove the crack.
    #[arg(long, conflicts_with_all = ["depth_mm", "crack_width_mm", "end_depth_mm"])]
    clear: bool,
    /// Set the driving shaft speed (rpm).
    #[arg(long, allow_negative_numbers = true)]
    speed_rpm: Option<f64>,
    /// Set the load torque (N·m).
    #[arg(long, allow_negative_numbers = true)]
    load_nm: Option<f64>,
    /// Set the measurement noise SNR (dB vs the healthy RMS).
    #[arg(long, allow_negative_numbers = true)]
    noise_snr_db: Option<f64>,
    /// Switch the measurement noise off.
    #[arg(long, conflicts_with = "noise_snr_db")]
    no_noise: bool,
    /// Print the reply as JSON.
    #[arg(long)]
    json: bool,
    /// Seconds to wait for the reply.
    #[arg(long, default_value_t = 10.0)]
    timeout_s: f64,
}

#[derive(clap::Args)]
pub struct StatusArgs {
    /// Gearbox configuration (for the default machine name).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine name [default: machine.name from the config]
    #[arg(long)]
    machine: Option<String>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Seconds to wait for the reply.
    #[arg(long, default_value_t = 5.0)]
    timeout_s: f64,
}

pub fn machine_of(config: &Option<PathBuf>, machine: &Option<String>) -> Result<String> {
    // The config is only needed for its default name: do not load it when --machine is given.
    match machine {
        Some(m) => Config::embedded()
            .machine_name(Some(m))
            .map_err(anyhow::Error::msg),
        None => Ok(Config::load(config.as_deref())?.machine.name),
    }
}

/// The reply as the JSON object `gearctl status --json` documents.
pub fn reply_json(machine: &str, r: &ControlReply) -> serde_json::Value {
    r.to_json(machine)
}

fn print(machine: &str, r: &ControlReply, json: bool) {
    if json {
        println!("{}", reply_json(machine, r));
        return;
    }
    if r.cracked != 0 {
        println!(
            "machine {machine}: crack depth {:.3} mm, direction {} deg, position {} deg, width {} mm, end depth {:.3} mm",
            r.depth_mm, r.direction_deg, r.position_deg, r.crack_width_mm, r.end_depth_mm
        );
    } else {
        println!("machine {machine}: healthy");
    }
    println!(
        "state {} from sample {}; {:.1} rpm, {:.2} N·m; {} frames in {:.1} s (pace {:.2})",
        r.crack_state_id,
        r.applies_from_sample,
        r.speed_rpm,
        r.load_nm,
        r.frames_published,
        r.uptime_s,
        r.pace_achieved
    );
}

pub fn inject(a: InjectArgs) -> Result<()> {
    if let Some(r) = &a.remote {
        let body = if a.clear {
            RemoteAction::Clear
        } else if let Some(c) = a.crack.to_spec()? {
            RemoteAction::inject(&c)
        } else {
            bail!(
                "nothing to inject remotely: give --depth-mm (with the other crack flags) or --clear"
            );
        };
        let reach = crate::fleet::Reach {
            config: a.config.clone(),
            connect: a.connect.clone(),
        };
        let v = crate::fleet::remote(&reach, r, &body, a.timeout_s)?;
        if a.json {
            println!("{v}");
        } else {
            println!("{r}: applied: {v}");
        }
        return Ok(());
    }
    let machine = machine_of(&a.config, &a.machine)?;
    // One request per change, in this order; each reply is printed.
    let mut reqs = Vec::new();
    if a.clear {
        reqs.push(ControlRequest {
            kind: kind::CLEAR_CRACK,
            ..Default::default()
        });
    } else if let Some(c) = a.crack.to_spec()? {
        reqs.push(ControlRequest::set_crack(&c));
    }
    if let Some(v) = a.speed_rpm {
        reqs.push(ControlRequest::with_value(kind::SET_SPEED, v));
    }
    if let Some(v) = a.load_nm {
        reqs.push(ControlRequest::with_value(kind::SET_LOAD, v));
    }
    if let Some(v) = a.noise_snr_db {
        reqs.push(ControlRequest::with_value(kind::SET_NOISE, v));
    }
    if a.no_noise {
        reqs.push(ControlRequest::with_value(kind::SET_NOISE, f64::NAN));
    }
    if reqs.is_empty() {
        bail!(
            "nothing to inject: give --depth-mm (with the other crack flags), --clear, --speed-rpm, --load-nm, --noise-snr-db or --no-noise"
        );
    }
    let node = ipc::node(&format!("gearctl-{}", std::process::id()))?;
    for req in reqs {
        let r = send(&node, &machine, req, Duration::from_secs_f64(a.timeout_s))?;
        print(&machine, &r, a.json);
        if r.ok == 0 {
            bail!("rejected by the simulator: {}", r.error_text());
        }
    }
    Ok(())
}

/// One request; a "busy" reply (a change still being prepared) is retried until the
/// timeout.
pub fn send(
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    machine: &str,
    req: ControlRequest,
    timeout: Duration,
) -> Result<ControlReply> {
    let t0 = std::time::Instant::now();
    loop {
        let r = control_port::request(node, machine, req, timeout)?;
        if r.ok == 0 && r.error_text().starts_with("busy") && t0.elapsed() < timeout {
            std::thread::sleep(Duration::from_millis(50));
            continue;
        }
        return Ok(r);
    }
}

pub fn status(a: StatusArgs) -> Result<()> {
    let machine = machine_of(&a.config, &a.machine)?;
    let node = ipc::node(&format!("gearctl-{}", std::process::id()))?;
    let req = ControlRequest {
        kind: kind::STATUS,
        ..Default::default()
    };
    let r = control_port::request(&node, &machine, req, Duration::from_secs_f64(a.timeout_s))?;
    // The detector's view beside the simulator's, when a detector watches this machine.
    let det = gearwatch::ipc::detector::request_with(
        &node,
        &machine,
        gearwatch::ipc::detector::DetectorRequest::default(),
        Duration::ZERO,
        Duration::from_millis(500),
    )
    .ok()
    .and_then(
        |m| match m.parse::<gearwatch::ipc::detector::DetectorStatus>() {
            Ok(d) => Some(d),
            Err(e) => {
                eprintln!("gearctl: the detector's status does not parse: {e}");
                None
            }
        },
    );
    if a.json {
        let mut j = reply_json(&machine, &r);
        j["detector"] = serde_json::to_value(&det)?;
        println!("{j}");
        return Ok(());
    }
    print(&machine, &r, false);
    match &det {
        Some(d) => println!(
            "detector: {} ({}); baseline ready {}{}; {} frames, {} gaps",
            d.monitor.state.as_str(),
            d.monitor.reason,
            d.monitor.baseline_ready,
            d.baseline_origin
                .as_ref()
                .map(|o| format!(" ({o})"))
                .unwrap_or_default(),
            d.monitor.frames_processed,
            d.monitor.gaps_seen
        ),
        None => println!("detector: none answering for machine {machine}"),
    }
    if let Some(d) = det.as_ref().filter(|d| !d.channels.is_empty()) {
        // Every channel judged on its own: the lines above are the worst channel's.
        println!(
            "detector: {} channels judged, the lines above are {}'s (each channel set for its share of the machine's false alarms):",
            d.channels.len(),
            d.monitor.channel.as_deref().unwrap_or("?")
        );
        for c in &d.channels {
            let depth = c
                .estimated_depth_mm
                .map(|q| format!(", estimated depth {q:.2} mm"))
                .unwrap_or_default();
            println!(
                "  {:<20} {:<7} {} revolutions{depth}",
                c.channel,
                c.state.as_str(),
                c.revolutions
            );
        }
    }
    if let Some(c) = det.as_ref().and_then(|d| d.baseline_check.as_ref()) {
        println!("detector: baseline check: {c}");
    }
    if let Some(r) = det.as_ref().and_then(|d| d.monitor.false_alarm_rate) {
        let i = r.implied_false_alarms_per_year;
        println!(
            "detector: set for {} false alarms per year; its thresholds imply {:.2} (90 %: {:.2}..{:.1}); evidence {:.2} of its threshold",
            r.false_alarms_per_year,
            i.estimate,
            i.low,
            i.high,
            d_evidence(&det)
        );
    }
    if let Some(d) = &det
        && let Some(e) = &d.alarm_log_error
    {
        println!(
            "detector: {e} ({} alarm lines wait in memory)",
            d.alarm_lines_unwritten
        );
    }
    Ok(())
}

/// The detector's current evidence ratio (NaN when it reports none).
fn d_evidence(det: &Option<gearwatch::ipc::detector::DetectorStatus>) -> f64 {
    det.as_ref()
        .map_or(f64::NAN, |d| d.monitor.indicators.sequential)
}

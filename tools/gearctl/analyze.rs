//! `gearctl analyze FILE`: a recording judged offline by the detector's own monitor.
//! Prints the alarm lines the daemon would have written (JSON lines) and a summary on
//! stderr, or with `--json` one JSON object with both. The angles come from the file,
//! a tachometer channel or a nominal speed (`gearwatch::recording`).

use crate::recording_args::{Opened, RecordingArgs};
use anyhow::{Context, Result};
use gearwatch::analyze;
use gearwatch::config::Config;
use gearwatch::detect::baselines::Baselines;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct AnalyzeArgs {
    #[command(flatten)]
    input: RecordingArgs,
    /// Gearbox configuration (the model, the detector settings, the channel names).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Machine name in the alarm lines [default: machine.name from the config]
    #[arg(long)]
    machine: Option<String>,
    /// Stored baselines (a detector's --baseline file); without one the detector learns
    /// from the recording's start, as the daemon does.
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// One JSON object (summary and alarm lines) instead of lines and a summary.
    #[arg(long)]
    json: bool,
}

pub fn run(a: AnalyzeArgs) -> Result<()> {
    let mut cfg = Config::load(a.config.as_deref())?;
    cfg.machine.name = cfg
        .machine_name(a.machine.as_deref())
        .map_err(anyhow::Error::msg)?;
    let Opened {
        rec,
        track,
        channel,
        model_channel,
        load_nm,
    } = a.input.open(&cfg)?;
    let ch = &rec.channels[channel];
    let baselines = match &a.baseline {
        Some(p) => Some(
            Baselines::from_json(
                &std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?,
            )
            .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?,
        ),
        None => None,
    };
    let out = analyze::analyze(
        &cfg.offline_setup(),
        &rec,
        ch,
        &track,
        load_nm,
        model_channel,
        baselines.as_ref(),
    )?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    for c in &out.changes {
        println!("{}", serde_json::to_string(c)?);
    }
    let alarms = out
        .changes
        .iter()
        .filter(|c| {
            matches!(
                c.state,
                gearwatch::detect::State::Alert | gearwatch::detect::State::Danger
            ) && c.event == gearwatch::detect::EventKind::StateChange
        })
        .count();
    eprintln!(
        "{}: {} frames ({:.1} s, {} revolutions) of channel {}; {} alarm line(s); ends {}; baseline {}",
        a.input.file.display(),
        out.frames,
        out.seconds,
        out.revolutions,
        ch.name,
        alarms,
        out.final_state.as_str(),
        if out.from_stored_baseline {
            "stored"
        } else {
            "learnt from the recording"
        }
    );
    Ok(())
}

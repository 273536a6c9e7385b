//! `gearctl evaluate`: detection quality offline at max speed (library simulator + the
//! daemon's monitor): detection delay and depth estimate per crack depth, false alarms
//! per hour of healthy running with noise.

use anyhow::Result;
use clap::Args;
use gearwatch::cli::{DEFAULT_DIRECTION_DEG, DEFAULT_POSITION_DEG};
use gearwatch::config::Config;
use gearwatch::detect::offline::{self, Run};
use gearwatch::gear::CrackSpec;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct EvaluateArgs {
    /// Gearbox configuration (TOML); the embedded paper gearbox when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Measurement noise SNR (dB, relative to the healthy RMS).
    #[arg(long = "snr-db", default_value_t = 20.0, allow_negative_numbers = true)]
    snr_db: f64,
    /// Simulated hours of healthy running for the false-alarm rate (0 = skip).
    #[arg(long, default_value_t = 1.0)]
    hours: f64,
    /// Crack depths (mm) to evaluate [default: 10 % and Table 3's 20, 40, 60 %].
    #[arg(long = "depth-mm", value_delimiter = ',')]
    depths_mm: Option<Vec<f64>>,
    /// Revolutions each crack case runs after its onset.
    #[arg(long, default_value_t = 150)]
    revolutions: usize,
    /// Seed of the measurement noise (cases use seed + case number).
    #[arg(long, default_value_t = 11)]
    seed: u64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

pub fn run(a: EvaluateArgs) -> Result<()> {
    let cfg = Config::load(a.config.as_deref())?;
    anyhow::ensure!(
        a.hours.is_finite() && a.hours >= 0.0,
        "--hours {}: must be >= 0",
        a.hours
    );
    let depths = a.depths_mm.clone().unwrap_or(vec![0.64, 1.28, 2.57, 3.85]);
    let snr = Some(a.snr_db);
    let t0 = Instant::now();
    let baseline = offline::learn_baseline(&cfg.offline_setup(), snr, a.seed)?;
    if !a.json {
        eprintln!(
            "baseline learnt in {:.1} s wall (peak power fast {:.4} ± {:.4}, slow {:.5} ± {:.5} (m/s²)²; whitened matched filter fast {:.4} ± {:.4}, slow {:.4} ± {:.4})",
            t0.elapsed().as_secs_f64(),
            baseline.peak_fast.mean,
            baseline.peak_fast.sd,
            baseline.peak_slow.mean,
            baseline.peak_slow.sd,
            baseline.matched_fast.mean,
            baseline.matched_fast.sd,
            baseline.matched_slow.mean,
            baseline.matched_slow.sd
        );
    }
    let f2 = cfg.operating.speed_rpm / 60.0 * cfg.gears.driving.teeth as f64
        / cfg.gears.driven.teeth as f64;
    let onset = 4.0;
    let mut cases = Vec::new();
    let mut false_alarms = 0usize;
    for (i, &d) in depths.iter().enumerate() {
        let crack = CrackSpec::uniform(
            d * 1e-3,
            DEFAULT_DIRECTION_DEG.to_radians(),
            DEFAULT_POSITION_DEG.to_radians(),
        );
        let (o, _) = offline::run(
            &cfg.offline_setup(),
            &Run {
                seconds: onset + a.revolutions as f64 / f2,
                onset_s: Some(onset),
                crack: Some(crack),
                snr_db: snr,
                seed: a.seed + 1 + i as u64,
                changes: Vec::new(),
            },
            Some(&baseline),
            |_, _| {},
        )?;
        false_alarms += o.false_alarms;
        if !a.json {
            eprintln!(
                "depth {d:.2} mm: detected {} after {} revolutions, estimated {} mm (range {}), DANGER after {}",
                o.alert_delay_revolutions.is_some(),
                o.alert_delay_revolutions
                    .map_or("-".into(), |r| format!("{r:.1}")),
                o.estimated_depth_mm
                    .map_or("-".into(), |q| format!("{q:.2}")),
                o.depth_range_mm
                    .map_or("-".into(), |r| format!("{:.2}..{:.2}", r[0], r[1])),
                o.danger_delay_revolutions
                    .map_or("-".into(), |r| format!("{r:.1} revolutions")),
            );
        }
        cases.push(serde_json::json!({
            "depth_mm": d,
            "detected": o.alert_delay_revolutions.is_some(),
            "delay_revolutions": o.alert_delay_revolutions,
            "danger_delay_revolutions": o.danger_delay_revolutions,
            "estimated_depth_mm": o.estimated_depth_mm,
            "depth_range_mm": o.depth_range_mm,
            "false_alarms_before_onset": o.false_alarms,
            "peak_z": {
                "names": ["peak_power_fast", "peak_power_slow", "matched_fast", "matched_slow"],
                "before_onset": o.peak_z_before,
                "after_onset": o.peak_z_after,
            },
        }));
    }
    let mut healthy_alarms = 0;
    let mut healthy_hours = 0.0;
    let mut healthy_peak_z = [0.0; 4];
    if a.hours > 0.0 {
        let t1 = Instant::now();
        let (o, _) = offline::run(
            &cfg.offline_setup(),
            &Run {
                seconds: a.hours * 3600.0,
                onset_s: None,
                crack: None,
                snr_db: snr,
                seed: a.seed + 1000,
                changes: Vec::new(),
            },
            Some(&baseline),
            |_, _| {},
        )?;
        healthy_alarms = o.false_alarms;
        healthy_hours = o.simulated_s / 3600.0;
        healthy_peak_z = o.peak_z_before;
        if !a.json {
            eprintln!(
                "healthy: {healthy_alarms} false alarms in {healthy_hours:.3} h ({} revolutions, {:.0} s wall)",
                o.revolutions,
                t1.elapsed().as_secs_f64()
            );
        }
    }
    // A healthy gear through a speed step and a load step: re-learning, no alarm.
    let (sc, _) = offline::run(
        &cfg.offline_setup(),
        &Run {
            seconds: 140.0,
            onset_s: None,
            crack: None,
            snr_db: snr,
            seed: a.seed + 2000,
            changes: vec![
                (
                    20.0,
                    cfg.operating.speed_rpm * 1.2,
                    cfg.operating.load_torque_nm,
                ),
                (
                    80.0,
                    cfg.operating.speed_rpm * 1.2,
                    cfg.operating.load_torque_nm * 1.6,
                ),
            ],
        },
        Some(&baseline),
        |_, _| {},
    )?;
    let relearn: Vec<String> = sc
        .changes
        .iter()
        .filter(|c| c.event == gearwatch::detect::EventKind::StateChange)
        .map(|c| {
            format!(
                "{} at {:.1} s",
                c.state.as_str(),
                c.sample_index as f64 / cfg.simulation.output_rate_hz
            )
        })
        .collect();
    if !a.json {
        eprintln!(
            "healthy speed step (+20 % at 20 s) and load step (+60 % at 80 s): {} false alarms; states {}",
            sc.false_alarms,
            relearn.join(", ")
        );
    }
    let j = serde_json::json!({
        "snr_db": a.snr_db,
        "healthy_hours": healthy_hours,
        "false_alarms": healthy_alarms,
        "healthy_peak_z": healthy_peak_z,
        "false_alarms_per_hour": if healthy_hours > 0.0 { Some(healthy_alarms as f64 / healthy_hours) } else { None },
        "false_alarms_in_cases_before_onset": false_alarms,
        "speed_load_change_false_alarms": sc.false_alarms,
        "speed_load_change_states": relearn,
        "cases": cases,
    });
    if a.json {
        println!("{j}");
    }
    Ok(())
}

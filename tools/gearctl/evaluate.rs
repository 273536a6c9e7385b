//! `gearctl evaluate`: detection quality offline at max speed (the library's
//! `evaluate`: simulator + the daemon's monitor): detection delay and depth estimate per
//! crack depth, false alarms per hour of healthy running with noise; with `--matrix`, a
//! grid of conditions on all cores, printed as one table (or one JSON document).

use anyhow::{Context, Result};
use clap::Args;
use gearwatch::config::Config;
use gearwatch::detect::{ALL_METHODS, Method};
use gearwatch::evaluate::matrix::{self, Condition, Matrix};
use gearwatch::evaluate::{Settings, evaluate};
use std::path::PathBuf;

#[derive(Args)]
pub struct EvaluateArgs {
    /// Gearbox configuration (TOML); the embedded paper gearbox when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Measurement noise SNR (dB, relative to the healthy RMS).
    #[arg(long = "snr-db", allow_negative_numbers = true)]
    snr_db: Option<f64>,
    /// Simulated hours of healthy running for the false-alarm rate (0 = skip) [default: 1]
    #[arg(long, allow_negative_numbers = true)]
    hours: Option<f64>,
    /// Crack depths (mm) to evaluate [default: 10, 20, 40 and 60 % of the crack's path
    /// across the tooth, 2·q1_max: 0.64, 1.28, 2.57, 3.85 mm on the paper's gear].
    #[arg(
        long = "depth-mm",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    depths_mm: Option<Vec<f64>>,
    /// Revolutions each crack case runs after its onset [default: 150]
    #[arg(long)]
    revolutions: Option<usize>,
    /// Seed of the measurement noise (cases use seed + case number) [default: 11]
    #[arg(long)]
    seed: Option<u64>,
    /// Driving shaft speed [default: operating.speed_rpm]
    #[arg(long = "speed-rpm", allow_negative_numbers = true)]
    speed_rpm: Option<f64>,
    /// Load torque [default: operating.load_torque_nm]
    #[arg(long = "load-nm", allow_negative_numbers = true)]
    load_nm: Option<f64>,
    /// Seed of the plant deviations [default: plant.seed]
    #[arg(long = "plant-seed")]
    plant_seed: Option<u64>,
    /// Multiplies every plant deviation [default: 1]
    #[arg(long = "plant-scale", allow_negative_numbers = true)]
    plant_scale: Option<f64>,
    /// Each tooth's mesh-stiffness scatter, RMS % [default: plant.tooth_stiffness_scatter_pct]
    #[arg(long = "tooth-stiffness-scatter-pct", allow_negative_numbers = true)]
    tooth_stiffness_scatter_pct: Option<f64>,
    /// Load-dependent profile deviation per tooth at the operating load, RMS µm, both
    /// gears [default: plant.load_profile_error_um]
    #[arg(long = "load-profile-error-um", allow_negative_numbers = true)]
    load_profile_error_um: Option<f64>,
    /// Crack propagation direction ν (degrees) [default: 45]
    #[arg(long = "direction-deg", allow_negative_numbers = true)]
    direction_deg: Option<f64>,
    /// Crack initial position ψ (degrees) [default: 35]
    #[arg(long = "position-deg", allow_negative_numbers = true)]
    position_deg: Option<f64>,
    /// Crack width across the face (mm) [default: through the face]
    #[arg(long = "crack-width-mm", allow_negative_numbers = true)]
    crack_width_mm: Option<f64>,
    /// Depth at the crack's end (mm; with a width, 0 = parabolic to nothing)
    #[arg(long = "end-depth-mm", allow_negative_numbers = true)]
    end_depth_mm: Option<f64>,
    /// Also learn baselines at this multiple of the load, healthy and with each depth
    /// present from the start, and compare them as the detector does (a crack present
    /// while learning; model judge) [default: skipped]
    #[arg(long = "cross-load-factor", allow_negative_numbers = true)]
    cross_load_factor: Option<f64>,
    /// A TOML grid of conditions (`[defaults]` and `[[cell]]` tables with the keys of
    /// these flags in snake case, e.g. config/evaluate/matrix.toml); the flags above
    /// then act as defaults under the file's.
    #[arg(long)]
    matrix: Option<PathBuf>,
    /// The detector's judgement: model (residual against the healthy model), classic
    /// (model-free indicators on whole-hunting-cycle TSAs minus the healthy TSA, at the
    /// configured false-alarm rate), classic-raw (TSA of the raw signal, σ setpoints),
    /// ar (autoregressive prediction error of the TSA), classic-matched (classic plus
    /// the model's crack signature as a matched filter), the ablations
    /// model-generic-shape and model-no-template; both (model and classic) or all
    /// (every one), side by side [default: detector.method]
    #[arg(long, value_parser = [
        "model", "classic", "classic-raw", "ar", "classic-matched",
        "model-generic-shape", "model-no-template", "both", "all",
    ])]
    method: Option<String>,
    /// Only these cells of --matrix, by position from 1: `A-B` or `A` (a long grid run
    /// in parts, each part's JSON kept; `--pool` adds them up) [default: all]
    #[arg(long, requires = "matrix")]
    cells: Option<String>,
    /// Add up the JSON documents of a grid run's parts (each from `--matrix … --cells
    /// A-B --json`) instead of running anything: cells, healthy hours, false alarms,
    /// steps and the null model's probe checks.
    #[arg(long, num_args = 1.., conflicts_with = "matrix")]
    pool: Vec<PathBuf>,
    /// Threads for --matrix [default: the machine's cores]
    #[arg(long)]
    threads: Option<usize>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

impl EvaluateArgs {
    /// The flags as one condition (the matrix's lowest layer, or the only cell).
    fn condition(&self) -> Condition {
        Condition {
            name: None,
            snr_db: self.snr_db,
            hours: self.hours,
            depths_mm: self.depths_mm.clone(),
            revolutions: self.revolutions,
            seed: self.seed,
            speed_rpm: self.speed_rpm,
            load_nm: self.load_nm,
            plant_seed: self.plant_seed,
            plant_scale: self.plant_scale,
            tooth_stiffness_scatter_pct: self.tooth_stiffness_scatter_pct,
            load_profile_error_um: self.load_profile_error_um,
            direction_deg: self.direction_deg,
            position_deg: self.position_deg,
            crack_width_mm: self.crack_width_mm,
            end_depth_mm: self.end_depth_mm,
            cross_load_factor: self.cross_load_factor,
            method: self.method.as_deref().and_then(|m| m.parse().ok()),
            repeat: None,
        }
    }
}

pub fn run(a: EvaluateArgs) -> Result<()> {
    if !a.pool.is_empty() {
        return pool(&a.pool, a.json);
    }
    let cfg = Config::load(a.config.as_deref())?;
    // The flags resolve like a one-cell matrix over the embedded defaults.
    let flags = Matrix {
        defaults: Condition::default(),
        cells: vec![a.condition()],
    };
    let (fcfg, settings) = flags
        .resolve(0, &flags.cells[0], &cfg, &Settings::default())
        .map_err(|e| match e {
            matrix::MatrixError::Cell { field, msg, .. } => {
                let flag = if field == "depths_mm" {
                    "depth-mm".into()
                } else {
                    field.replace('_', "-")
                };
                anyhow::anyhow!("--{flag}: {msg}")
            }
            other => other.into(),
        })?;
    // More than one method: each runs the same condition, and the JSON holds them all
    // under "methods".
    let several: Vec<Method> = match a.method.as_deref() {
        Some("both") => vec![Method::Model, Method::Classic],
        Some("all") => ALL_METHODS.to_vec(),
        _ => Vec::new(),
    };
    let Some(path) = &a.matrix else {
        let quiet = a.json;
        if several.is_empty() {
            let e = evaluate(&fcfg, &settings, &mut |line| {
                if !quiet {
                    eprintln!("{line}");
                }
            })?;
            if a.json {
                println!("{}", serde_json::to_string(&e)?);
            }
            return Ok(());
        }
        let mut by_method = serde_json::Map::new();
        let mut all = Vec::new();
        for m in &several {
            let mut c = fcfg.clone();
            c.detector.method = *m;
            if !quiet {
                eprintln!("== {m}");
            }
            let e = evaluate(&c, &settings, &mut |line| {
                if !quiet {
                    eprintln!("{line}");
                }
            })?;
            by_method.insert(m.to_string(), serde_json::to_value(&e)?);
            all.push(e);
        }
        if a.json {
            println!("{}", serde_json::json!({ "methods": by_method }));
        } else {
            crate::evaluate_table::print_methods(&all);
        }
        return Ok(());
    };
    let mut m = Matrix::load(path, &fcfg).with_context(|| "the evaluation matrix")?;
    if let Some(range) = &a.cells {
        m = m
            .select(range)
            .map_err(|e| anyhow::anyhow!("--cells {range}: {e}"))?;
    }
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    // Progress on stderr in both modes (stdout carries only the table or the JSON).
    eprintln!("{} cells on {threads} threads", m.cells.len());
    let methods: Vec<Option<Method>> = several.iter().copied().map(Some).collect();
    let results = matrix::run(&m, &fcfg, &settings, &methods, threads, &|line| {
        eprintln!("{line}")
    });
    // One summary per method that ran, the first (the model when several ran) also
    // under "summary", the key other tools read.
    let mut ran: Vec<Method> = Vec::new();
    for r in &results {
        if !ran.contains(&r.method) {
            ran.push(r.method);
        }
    }
    let summaries: Vec<(Method, matrix::Summary)> = ran
        .iter()
        .map(|m| (*m, matrix::summarize(&results, *m)))
        .collect();
    if a.json {
        let by_method: serde_json::Map<String, serde_json::Value> = summaries
            .iter()
            .map(|(m, s)| Ok((m.to_string(), serde_json::to_value(s)?)))
            .collect::<Result<_, serde_json::Error>>()?;
        let mut j = serde_json::json!({
            "settings": {"matrix": path, "cells": a.cells, "threads": threads, "methods": ran},
            "cells": results,
            "summary": summaries.first().map(|s| &s.1),
            "summaries": by_method,
        });
        // Several methods: also each one's document as a single-method run writes it
        // ({cells, summary}), under "methods", as for a single condition.
        if ran.len() > 1 {
            let mut per = serde_json::Map::new();
            for (m, s) in &summaries {
                let cells: Vec<&matrix::CellResult> =
                    results.iter().filter(|r| r.method == *m).collect();
                per.insert(
                    m.to_string(),
                    serde_json::json!({ "cells": cells, "summary": s }),
                );
            }
            j["methods"] = serde_json::Value::Object(per);
        }
        println!("{j}");
        return Ok(());
    }
    crate::evaluate_table::print(&results, &summaries);
    Ok(())
}

/// `--pool`: the parts' documents added up, printed or as one JSON object.
fn pool(files: &[PathBuf], json: bool) -> Result<()> {
    let parts = files
        .iter()
        .map(|f| {
            std::fs::read_to_string(f)
                .map(|t| (f.display().to_string(), t))
                .with_context(|| format!("reading {}", f.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    let p = gearwatch::evaluate::pool::pool(&parts)?;
    if json {
        println!("{}", serde_json::to_string(&p)?);
        return Ok(());
    }
    println!(
        "{} parts, {} cells ({} failed): {:.2} healthy hours, {} judged revolutions",
        p.parts, p.cells, p.failed_cells, p.healthy_hours, p.healthy_revolutions
    );
    println!(
        "false alarms: {} in the healthy hours, {} before onsets, {} across {} speed and load steps ({} judged again, at most {} revolutions after the step)",
        p.false_alarms,
        p.false_alarms_before_onset,
        p.speed_load_change_false_alarms,
        p.speed_load_steps,
        p.speed_load_steps_judged,
        p.speed_load_judging_after_revolutions_max
            .map_or("-".into(), |v| format!("{v:.1}"))
    );
    println!(
        "set for {} false alarms per year; the cells' thresholds imply at most {} (90 % upper end at most {})",
        p.false_alarms_per_year
            .map_or("-".into(), |v| format!("{v}")),
        p.implied_false_alarms_per_year_max
            .map_or("-".into(), |v| format!("{v:.2}")),
        p.implied_false_alarms_per_year_high_max
            .map_or("-".into(), |v| format!("{v:.2}"))
    );
    for c in &p.probe_checks {
        println!("{}", c.summary());
    }
    println!("cells' wall time added up: {:.0} s", p.cell_wall_s);
    Ok(())
}

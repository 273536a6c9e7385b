//! Detection quality offline (what `gearctl evaluate` and the report print): the library
//! simulator with its plant deviations and noise feeding the daemon's monitor at full
//! speed. Per crack depth: detection delay and depth estimate; per hour of healthy
//! running: false alarms; and a healthy gear through a speed and a load step.
//! [`matrix`]: a grid of conditions (plants, operating points, noise, crack geometry)
//! evaluated in one run; [`severity`]: what the grid's severity ranges say against the
//! truth, per depth.

mod case;
pub mod cross_load;
pub mod matrix;
pub mod pool;
pub mod sequential;
mod settings;
pub mod severity;
pub mod tail;

pub use case::{Case, PeakZ};
pub use settings::Settings;

use gearwatch_config::Config;
use gearwatch_detect::offline::{self, Run};
use gearwatch_detect::{EventKind, Method, State};
use gearwatch_model::rotor::SimError;
use serde::Serialize;
use std::time::Instant;

/// The evaluation (its JSON keys are read by other tools: keep them).
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// The detector's judgement (`[detector] method`).
    pub method: Method,
    pub snr_db: f64,
    pub healthy_hours: f64,
    pub false_alarms: usize,
    pub healthy_peak_z: Vec<f64>,
    pub false_alarms_per_hour: Option<f64>,
    pub false_alarms_in_cases_before_onset: usize,
    pub speed_load_change_false_alarms: usize,
    pub speed_load_change_states: Vec<String>,
    /// Per step (speed +20 %, then load +60 %), the driven revolutions from the step to
    /// the first OK after it (None: not judged again within the run). The model judge
    /// judges a point no baseline serves with the template predicted there, after a few
    /// cycles' calibration (`detect::predicted`), as the daemon does; the model-free
    /// judges relearn.
    pub speed_load_change_judging_after_revolutions: Vec<Option<f64>>,
    pub cases: Vec<Case>,
    /// The healthy run's null tail per statistic (empty without healthy hours).
    pub healthy_tail: Vec<tail::TailFit>,
    /// The alarm rule's tail over the healthy run (None without healthy hours).
    pub healthy_alarm_tail: Option<tail::RuleTail>,
    /// The setpoints the healthy run's tails call for, for one alarm per year per
    /// statistic (None without healthy hours).
    pub derived_setpoints: Option<tail::DerivedSetpoints>,
    /// The check of a crack present while learning, with a second load (None unless
    /// asked for, and for the classic judge).
    pub cross_load: Option<cross_load::CrossLoadEval>,
    /// False alarms per machine-year as configured.
    pub false_alarms_per_year: f64,
    /// What the sequential decision's thresholds imply for the baseline judged with:
    /// estimate and 90 % interval (None without a sequential decision).
    pub implied_false_alarms_per_year: Option<gearwatch_detect::sequential::Interval>,
    /// The sequential decision's rates and thresholds in full.
    pub sequential: Option<gearwatch_detect::sequential::RateReport>,
    /// The baseline's null model the thresholds were solved with.
    pub null_model: Option<gearwatch_detect::sequential::NullModel>,
    /// The null model checked at lower thresholds over the healthy run (empty without
    /// healthy hours).
    pub probe_checks: Vec<sequential::ProbeCheck>,
}

/// Runs the evaluation; `log` receives one progress line per step.
pub fn evaluate(
    cfg: &Config,
    s: &Settings,
    log: &mut dyn FnMut(String),
) -> Result<Evaluation, SimError> {
    if !(s.hours.is_finite() && s.hours >= 0.0) {
        return Err(SimError::Invalid(format!(
            "hours {}: must be >= 0",
            s.hours
        )));
    }
    if let Some(d) = s.depths_mm.iter().find(|d| !(d.is_finite() && **d > 0.0)) {
        return Err(SimError::Invalid(format!("depth {d} mm: must be > 0")));
    }
    let setup = cfg.offline_setup();
    let snr = Some(s.snr_db);
    let t0 = Instant::now();
    let method = cfg.detector.method;
    let names = method.statistics();
    let take = |z: [f64; 5]| z[..names.len()].to_vec();
    // The model judge learns once and every run loads its baseline; the classic judge
    // keeps none, so each of its runs starts with the same learning time in front
    // (`lead`) and its onsets and steps move back by as much.
    let (baseline, lead) = match method {
        m if m.is_model() => {
            let b = offline::learn_baseline(&setup, snr, s.seed)?;
            log(format!(
                "baseline learnt in {:.1} s wall (peak power fast {:.4} ± {:.4}, slow {:.5} ± {:.5} (m/s²)²; whitened matched filter fast {:.4} ± {:.4}, slow {:.4} ± {:.4})",
                t0.elapsed().as_secs_f64(),
                b.peak_fast.mean,
                b.peak_fast.sd,
                b.peak_slow.mean,
                b.peak_slow.sd,
                b.matched_fast.mean,
                b.matched_fast.sd,
                b.matched_slow.mean,
                b.matched_slow.sd
            ));
            (Some(b), 0.0)
        }
        m => {
            let lead = offline::learning_seconds(&setup);
            log(format!(
                "{m} judge: each run learns its baseline first ({lead:.1} simulated s)"
            ));
            (None, lead)
        }
    };
    let baseline = baseline.as_ref();
    let f2 = cfg.operating.speed_rpm / 60.0 * cfg.gears.driving.teeth as f64
        / cfg.gears.driven.teeth as f64;
    let onset = lead + 4.0;
    let mut cases = Vec::new();
    let mut false_alarms = 0usize;
    let mut rate = None;
    for (i, &d) in s.depths_mm.iter().enumerate() {
        let crack = s.crack(d);
        let true_loss = severity::true_loss_pct(&setup.gearbox, &crack)?;
        let (o, _) = offline::run(
            &setup,
            &Run {
                seconds: onset + s.revolutions as f64 / f2,
                onset_s: Some(onset),
                crack: Some(crack),
                snr_db: snr,
                seed: s.seed + 1 + i as u64,
                ..Run::default()
            },
            baseline,
            |_, _, _, _| {},
        )?;
        false_alarms += o.false_alarms;
        rate = rate.or(o.rate);
        let over = o
            .alert_delay_revolutions
            .zip(o.bound_revolutions)
            .map(|(d, b)| d / b);
        log(format!(
            "depth {d:.2} mm: shift {} sigma per revolution, Lorden bound {} revolutions, delay/bound {}",
            o.shift_sigma.map_or("-".into(), |v| format!("{v:.2}")),
            o.bound_revolutions
                .map_or("-".into(), |v| format!("{v:.1}")),
            over.map_or("-".into(), |v| format!("{v:.2}")),
        ));
        log(format!(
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
        ));
        cases.push(Case {
            depth_mm: d,
            detected: o.alert_delay_revolutions.is_some(),
            delay_revolutions: o.alert_delay_revolutions,
            danger_delay_revolutions: o.danger_delay_revolutions,
            estimated_depth_mm: o.estimated_depth_mm,
            depth_range_mm: o.depth_range_mm,
            range_holds_truth: o.depth_range_mm.map(|r| severity::judge_range(r, d).0),
            stiffness_loss_pct: o.stiffness_loss_pct,
            stiffness_loss_range_pct: o.stiffness_loss_range_pct,
            true_stiffness_loss_pct: Some(true_loss),
            loss_range_holds_truth: o
                .stiffness_loss_range_pct
                .map(|r| severity::judge_range(r, true_loss).0),
            false_alarms_before_onset: o.false_alarms,
            peak_z: PeakZ {
                names,
                before_onset: take(o.peak_z_before),
                after_onset: take(o.peak_z_after),
            },
            shift_sigma: o.shift_sigma,
            bound_revolutions: o.bound_revolutions,
            delay_over_bound: over,
        });
    }
    if let Some(r) = &rate {
        let i = r.implied_false_alarms_per_year;
        log(format!(
            "sequential decision: set for {} false alarms per year; thresholds {:?} nats for shifts {:?} sigma imply {:.3} per year (90 %: {:.3}..{:.3}; template error's share of the interval {:.0} %)",
            r.false_alarms_per_year,
            r.thresholds_nats
                .map(|h| h.map(|h| (h * 10.0).round() / 10.0)),
            r.shifts,
            i.estimate,
            i.low,
            i.high,
            100.0 * r.template_error_share
        ));
    }
    let mut probe_checks = Vec::new();
    let (mut healthy_alarms, mut healthy_hours) = (0, 0.0);
    let mut healthy_peak_z = vec![0.0; names.len()];
    let mut healthy_tail = Vec::new();
    let mut healthy_rule_tail = None;
    if s.hours > 0.0 {
        let t1 = Instant::now();
        let (o, _) = offline::run(
            &setup,
            &Run {
                seconds: lead + s.hours * 3600.0,
                snr_db: snr,
                seed: s.seed + 1000,
                probe_arls: if method.is_model() {
                    sequential::PROBE_ARLS.to_vec()
                } else {
                    Vec::new()
                },
                ..Run::default()
            },
            baseline,
            |_, _, _, _| {},
        )?;
        healthy_alarms = o.false_alarms;
        // A healthy-only evaluation (no crack cases) reports the rate from this run.
        rate = rate.or(o.rate);
        healthy_hours = (o.simulated_s - lead) / 3600.0;
        if let Some(b) = baseline {
            probe_checks = sequential::check_probes(b, &o.probes);
            for p in &probe_checks {
                log(p.summary());
            }
        }
        healthy_peak_z = take(o.peak_z_before);
        let sigma = method.setpoints_sigma(cfg.detector.alert_sigma, cfg.detector.alert_sigma_slow);
        let rule = cfg.detector.persistence;
        healthy_tail = tail::fit(&o.healthy_z, names, sigma, rule, f2);
        healthy_rule_tail = tail::fit_rule(&o.healthy_z, names.len(), sigma, rule, f2);
        for t in &healthy_tail {
            log(format!(
                "{}: setpoint {} sigma, {} blocks of {} revolutions, {} above it; Gumbel fit predicts {} per year (z {} for one per year)",
                t.statistic,
                t.setpoint_sigma,
                t.blocks,
                t.block_revolutions,
                t.measured_block_exceedances,
                t.predicted_exceedances_per_year
                    .map_or("-".into(), |v| format!("{v:.3e}")),
                t.z_for_one_per_year
                    .map_or("-".into(), |v| format!("{v:.2}")),
            ));
            log(format!(
                "{}: under {} of {}: {} blocks above the setpoint; fit predicts {} per year (z {} for one per year)",
                t.statistic,
                rule[0],
                rule[1],
                t.persistent_measured_block_exceedances,
                t.persistent_predicted_per_year
                    .map_or("-".into(), |v| format!("{v:.3e}")),
                t.persistent_z_for_one_per_year
                    .map_or("-".into(), |v| format!("{v:.2}")),
            ));
        }
        if let Some(r) = &healthy_rule_tail {
            log(format!(
                "alarm rule (any statistic over its setpoint in {} of {}): {} blocks would have alarmed; Gumbel fit predicts {} false alarms per year, one per year with every setpoint times {}; GEV fit (k {}) {} per year, factor {}",
                rule[0],
                rule[1],
                r.measured_block_alarms,
                r.predicted_alarms_per_year
                    .map_or("-".into(), |v| format!("{v:.3e}")),
                r.setpoint_factor_for_one_per_year
                    .map_or("-".into(), |v| format!("{v:.2}")),
                r.gev.map_or("-".into(), |g| format!("{:.3}", g.k)),
                r.gev_predicted_alarms_per_year
                    .map_or("-".into(), |v| format!("{v:.3e}")),
                r.gev_setpoint_factor_for_one_per_year
                    .map_or("-".into(), |v| format!("{v:.2}")),
            ));
        }
        log(format!(
            "healthy: {healthy_alarms} false alarms in {healthy_hours:.3} h ({} revolutions, {:.0} s wall)",
            o.revolutions,
            t1.elapsed().as_secs_f64()
        ));
    }
    // A healthy gear through a speed step and a load step to points never learnt:
    // judged with the prediction there (`judge_unseen_points`) or relearnt, no alarm.
    let (speed, load) = (cfg.operating.speed_rpm, cfg.operating.load_torque_nm);
    let steps = [
        (lead + 20.0, speed * 1.2, load),
        (lead + 80.0, speed * 1.2, load * 1.6),
    ];
    let (sc, _) = offline::run(
        &setup,
        &Run {
            seconds: lead + 140.0,
            snr_db: snr,
            seed: s.seed + 2000,
            changes: steps.to_vec(),
            unseen: if cfg.detector.judge_unseen_points {
                offline::Unseen::Predict
            } else {
                offline::Unseen::Learn
            },
            ..Run::default()
        },
        baseline,
        |_, _, _, _| {},
    )?;
    let relearn: Vec<String> = sc
        .changes
        .iter()
        .filter(|c| c.event == EventKind::StateChange)
        .map(|c| {
            format!(
                "{} at {:.1} s",
                c.state.as_str(),
                c.sample_index as f64 / cfg.simulation.output_rate_hz
            )
        })
        .collect();
    let fs = cfg.simulation.output_rate_hz;
    let teeth = [cfg.gears.driving.teeth, cfg.gears.driven.teeth];
    let judging_after: Vec<Option<f64>> = steps
        .iter()
        .map(|&(at, rpm, _)| {
            sc.changes
                .iter()
                .filter(|c| c.event == EventKind::StateChange && c.state == State::Ok)
                .map(|c| c.sample_index as f64 / fs)
                // The step is seen two frames after it (`Monitor`'s off-point rule).
                .find(|&t| t > at)
                .map(|t| (t - at) * rpm / 60.0 * teeth[0] as f64 / teeth[1] as f64)
        })
        .collect();
    log(format!(
        "healthy speed step (+20 % at {:.0} s) and load step (+60 % at {:.0} s): {} false alarms; judging again after {} revolutions; states {}",
        lead + 20.0,
        lead + 80.0,
        sc.false_alarms,
        judging_after
            .iter()
            .map(|v| v.map_or("-".into(), |v| format!("{v:.1}")))
            .collect::<Vec<_>>()
            .join(" and "),
        relearn.join(", ")
    ));
    let derived = (!healthy_tail.is_empty()).then(|| tail::derive(&healthy_tail, method.slow()));
    let cross_load = match (s.cross_load_factor, baseline) {
        (Some(k), Some(b)) => Some(cross_load::evaluate(
            &setup,
            s,
            b,
            k,
            cfg.detector.danger_depth_mm,
            log,
        )?),
        _ => None,
    };
    Ok(Evaluation {
        method,
        snr_db: s.snr_db,
        healthy_hours,
        false_alarms: healthy_alarms,
        healthy_peak_z,
        false_alarms_per_hour: (healthy_hours > 0.0).then(|| healthy_alarms as f64 / healthy_hours),
        false_alarms_in_cases_before_onset: false_alarms,
        speed_load_change_false_alarms: sc.false_alarms,
        speed_load_change_states: relearn,
        speed_load_change_judging_after_revolutions: judging_after,
        cases,
        healthy_tail,
        derived_setpoints: derived,
        healthy_alarm_tail: healthy_rule_tail,
        cross_load,
        false_alarms_per_year: cfg.detector.false_alarms_per_year,
        implied_false_alarms_per_year: rate.map(|r| r.implied_false_alarms_per_year),
        sequential: rate,
        null_model: baseline.and_then(|b| b.null),
        probe_checks,
    })
}

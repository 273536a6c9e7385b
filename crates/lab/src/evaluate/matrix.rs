//! A grid of evaluation conditions (`gearctl evaluate --matrix FILE`): each cell changes
//! what a user would turn (plant seed and deviation scale, speed, load, noise, crack
//! geometry) on top of the configuration and the file's `[defaults]`, and the cells run
//! on all cores. Cell results and a summary over the grid: delays, estimates, whether the
//! ranges hold the truth, their median width, false alarms and healthy hours.

use super::cross_load::{self, NullTail};
use super::{Evaluation, Settings, evaluate};
use gearwatch_config::Config;
use gearwatch_detect::cross_load::MIN_LOAD_STEP;
use gearwatch_detect::{Method, State};
use serde::{Deserialize, Serialize};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// One cell: every field optional (unset: the `[defaults]` value, then the
/// configuration's or the evaluation's default).
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    pub name: Option<String>,
    pub snr_db: Option<f64>,
    pub hours: Option<f64>,
    pub depths_mm: Option<Vec<f64>>,
    pub revolutions: Option<usize>,
    pub seed: Option<u64>,
    pub speed_rpm: Option<f64>,
    pub load_nm: Option<f64>,
    pub plant_seed: Option<u64>,
    /// Multiplies every plant deviation (runout, pitch and profile errors, bearing
    /// scatter, speed and load fluctuation).
    pub plant_scale: Option<f64>,
    /// Teeth that differ (`[plant] tooth_stiffness_scatter_pct`, and
    /// `load_profile_error_um` for both gears), before `plant_scale`.
    pub tooth_stiffness_scatter_pct: Option<f64>,
    pub load_profile_error_um: Option<f64>,
    pub direction_deg: Option<f64>,
    pub position_deg: Option<f64>,
    pub crack_width_mm: Option<f64>,
    pub end_depth_mm: Option<f64>,
    /// Also learn at this multiple of the load, healthy and with each depth present
    /// from the start, and compare the baselines (a crack present while learning).
    pub cross_load_factor: Option<f64>,
    /// The detector's judgement (`[detector] method`); `gearctl evaluate --method both`
    /// runs every cell with each.
    pub method: Option<Method>,
    /// Run this cell this many times, each on its own plant and noise (the k-th copy,
    /// from 0, adds k to the plant seed and 10·k to the noise seed, so that the copies'
    /// case seeds never meet): many independent healthy comparisons from one line.
    /// Expanded when the file is read; only a cell can repeat.
    pub repeat: Option<usize>,
}

/// The matrix file.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Matrix {
    #[serde(default)]
    pub defaults: Condition,
    #[serde(rename = "cell")]
    pub cells: Vec<Condition>,
}

/// A matrix file that cannot be used, with what was wrong.
#[derive(Debug, thiserror::Error)]
pub enum MatrixError {
    #[error("{path}: {msg}")]
    File { path: String, msg: String },
    #[error("cell {cell}: {field}: {msg}")]
    Cell {
        cell: String,
        field: &'static str,
        msg: String,
    },
}

impl Matrix {
    /// Reads and checks a matrix file (every cell's values, before anything runs).
    pub fn load(path: &std::path::Path, cfg: &Config) -> Result<Self, MatrixError> {
        let file = |msg: String| MatrixError::File {
            path: path.display().to_string(),
            msg,
        };
        let text = std::fs::read_to_string(path).map_err(|e| file(e.to_string()))?;
        let mut m: Matrix = toml::from_str(&text).map_err(|e| file(e.to_string()))?;
        if m.cells.is_empty() {
            return Err(file("no [[cell]]".into()));
        }
        m.expand_repeats(cfg)?;
        for (i, c) in m.cells.iter().enumerate() {
            m.resolve(i, c, cfg, &Settings::default())?;
        }
        Ok(m)
    }

    /// Replaces each cell with `repeat = N` by its N copies ("name #k", plant seed + k,
    /// noise seed + 10·k, counted from the cell's seeds, else the file's defaults, else
    /// the configuration's plant seed and the evaluation's default noise seed: a
    /// repeated cell's seeds belong in the file, not on the command line).
    fn expand_repeats(&mut self, cfg: &Config) -> Result<(), MatrixError> {
        if self.defaults.repeat.is_some() {
            return Err(MatrixError::Cell {
                cell: "[defaults]".into(),
                field: "repeat",
                msg: "only a [[cell]] can repeat".into(),
            });
        }
        let mut cells = Vec::with_capacity(self.cells.len());
        for (i, c) in self.cells.iter().enumerate() {
            let Some(n) = c.repeat else {
                cells.push(c.clone());
                continue;
            };
            if !(1..=MAX_REPEAT).contains(&n) {
                return Err(MatrixError::Cell {
                    cell: self.name(i),
                    field: "repeat",
                    msg: format!("{n}: must be within 1..={MAX_REPEAT}"),
                });
            }
            let plant = c
                .plant_seed
                .or(self.defaults.plant_seed)
                .unwrap_or(cfg.plant.seed);
            let seed = c
                .seed
                .or(self.defaults.seed)
                .unwrap_or(Settings::default().seed);
            for k in 0..n as u64 {
                cells.push(Condition {
                    name: Some(format!("{} #{}", self.name(i), k + 1)),
                    plant_seed: Some(plant + k),
                    seed: Some(seed + 10 * k),
                    repeat: None,
                    ..c.clone()
                });
            }
        }
        self.cells = cells;
        Ok(())
    }

    /// The cells at positions `range` (from 1: "A-B" or "A"), each keeping its name
    /// (an unnamed cell keeps "cell N" of the whole grid).
    pub fn select(mut self, range: &str) -> Result<Self, String> {
        let n = self.cells.len();
        let pos = |t: &str| -> Result<usize, String> {
            match t.trim().parse::<usize>() {
                Ok(k) if (1..=n).contains(&k) => Ok(k),
                _ => Err(format!("{t:?} is not a cell position (1 to {n})")),
            }
        };
        let (a, b) = match range.split_once('-') {
            Some((a, b)) => (pos(a)?, pos(b)?),
            None => (pos(range)?, pos(range)?),
        };
        if a > b {
            return Err(format!("{a} comes after {b}"));
        }
        for i in 0..n {
            if self.cells[i].name.is_none() {
                self.cells[i].name = Some(self.name(i));
            }
        }
        self.cells = self.cells[a - 1..b].to_vec();
        Ok(self)
    }

    /// Cell `i`'s name: its own, else its number.
    pub fn name(&self, i: usize) -> String {
        self.cells[i]
            .name
            .clone()
            .unwrap_or_else(|| format!("cell {}", i + 1))
    }

    /// The configuration and settings of cell `i` on top of `cfg` and `base`.
    pub fn resolve(
        &self,
        i: usize,
        c: &Condition,
        cfg: &Config,
        base: &Settings,
    ) -> Result<(Config, Settings), MatrixError> {
        let d = &self.defaults;
        let bad = |field, msg: String| MatrixError::Cell {
            cell: self.name(i),
            field,
            msg,
        };
        let pick = |a: Option<f64>, b: Option<f64>| a.or(b);
        let mut cfg = cfg.clone();
        let mut s = base.clone();
        s.snr_db = pick(c.snr_db, d.snr_db).unwrap_or(s.snr_db);
        s.hours = pick(c.hours, d.hours).unwrap_or(s.hours);
        let given_depths = c.depths_mm.clone().or(d.depths_mm.clone());
        s.revolutions = c.revolutions.or(d.revolutions).unwrap_or(s.revolutions);
        s.seed = c.seed.or(d.seed).unwrap_or(s.seed);
        s.direction_deg = pick(c.direction_deg, d.direction_deg).unwrap_or(s.direction_deg);
        s.position_deg = pick(c.position_deg, d.position_deg).unwrap_or(s.position_deg);
        s.crack_width_mm = pick(c.crack_width_mm, d.crack_width_mm).or(s.crack_width_mm);
        s.end_depth_mm = pick(c.end_depth_mm, d.end_depth_mm).or(s.end_depth_mm);
        s.cross_load_factor =
            pick(c.cross_load_factor, d.cross_load_factor).or(s.cross_load_factor);
        if let Some(k) = s.cross_load_factor
            && !(k.is_finite() && k > 0.0 && (k - 1.0).abs() >= MIN_LOAD_STEP)
        {
            return Err(bad(
                "cross_load_factor",
                format!(
                    "{k}: the second load must be > 0 and differ from the first by at least {:.0} %",
                    MIN_LOAD_STEP * 100.0
                ),
            ));
        }
        if let Some(v) = pick(c.speed_rpm, d.speed_rpm) {
            let [lo, hi] = cfg.detector.speed_range_rpm;
            if !(v.is_finite() && lo <= v && v <= hi) {
                return Err(bad(
                    "speed_rpm",
                    format!("{v}: outside the detector's speed_range_rpm {lo}..{hi}"),
                ));
            }
            cfg.operating.speed_rpm = v;
        }
        if let Some(v) = pick(c.load_nm, d.load_nm) {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad("load_nm", format!("{v}: must be > 0")));
            }
            cfg.operating.load_torque_nm = v;
        }
        if let Some(v) = c.method.or(d.method) {
            cfg.detector.method = v;
        }
        if let Some(v) = c.plant_seed.or(d.plant_seed) {
            cfg.plant.seed = v;
        }
        if let Some(v) = pick(c.tooth_stiffness_scatter_pct, d.tooth_stiffness_scatter_pct) {
            if !(v.is_finite() && (0.0..=20.0).contains(&v)) {
                return Err(bad(
                    "tooth_stiffness_scatter_pct",
                    format!("{v}: must be within 0..20"),
                ));
            }
            cfg.plant.tooth_stiffness_scatter_pct = v;
        }
        if let Some(v) = pick(c.load_profile_error_um, d.load_profile_error_um) {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad("load_profile_error_um", format!("{v}: must be >= 0")));
            }
            cfg.plant.load_profile_error_um = [v; 2];
        }
        if let Some(k) = pick(c.plant_scale, d.plant_scale) {
            if !(k.is_finite() && k >= 0.0) {
                return Err(bad("plant_scale", format!("{k}: must be >= 0")));
            }
            let p = &mut cfg.plant;
            for v in [
                &mut p.runout_um,
                &mut p.pitch_error_um,
                &mut p.profile_error_um,
                &mut p.load_profile_error_um,
            ] {
                *v = v.map(|x| x * k);
            }
            p.bearing_scatter_pct *= k;
            p.tooth_stiffness_scatter_pct *= k;
            p.speed_fluctuation_pct *= k;
            p.load_fluctuation_pct *= k;
        }
        if !s.snr_db.is_finite() {
            return Err(bad("snr_db", format!("{}: must be finite", s.snr_db)));
        }
        if !(s.hours.is_finite() && s.hours >= 0.0) {
            return Err(bad("hours", format!("{}: must be >= 0", s.hours)));
        }
        // An empty list, given, is a healthy-only cell (a null run); given depths must
        // be depths.
        if let Some(q) = &given_depths
            && q.iter().any(|q| !(q.is_finite() && *q > 0.0))
        {
            return Err(bad("depths_mm", format!("{q:?}: each must be > 0")));
        }
        let tooth = gearwatch_model::gear::GearPair::new(
            &cfg.gear_geometry(gearwatch_config::Which::Driving),
            &cfg.gear_geometry(gearwatch_config::Which::Driven),
            cfg.stiffness.method,
        )
        .map_err(|e| bad("gears", e.to_string()))?;
        // Without depths given, the grid scales with the tooth: 10, 20, 40 and 60 % of
        // the crack's path across it (2·q1_max at the cases' direction and position),
        // in mm rounded down to 0.01 (0.64, 1.28, 2.57, 3.85 mm on the paper's gear).
        s.depths_mm = match given_depths {
            Some(q) => q,
            None => {
                let q1 = gearwatch_model::gear::crack::q1_max(
                    &tooth.gear,
                    s.direction_deg.to_radians(),
                    s.position_deg.to_radians(),
                );
                if q1.is_finite() {
                    DEPTH_FRACTIONS
                        .iter()
                        .map(|f| (f * 2.0 * q1 * 1e5).floor() / 100.0)
                        .collect()
                } else {
                    s.depths_mm
                }
            }
        };
        if s.depths_mm.iter().any(|q| !(q.is_finite() && *q > 0.0)) {
            return Err(bad(
                "depths_mm",
                format!("{:?}: each must be > 0", s.depths_mm),
            ));
        }
        for q in &s.depths_mm {
            s.crack(*q)
                .validate(&tooth.gear)
                .map_err(|e| bad("depths_mm", format!("{q} mm with this geometry: {e}")))?;
        }
        Ok((cfg, s))
    }
}

/// The most copies one cell may ask for (a typo's guard: 1000 copies are days of runs).
pub const MAX_REPEAT: usize = 1000;

/// The default crack depths as fractions of the crack's path across the tooth.
pub const DEPTH_FRACTIONS: [f64; 4] = [0.1, 0.2, 0.4, 0.6];

/// One cell's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct CellResult {
    pub name: String,
    /// The judgement this run used.
    pub method: Method,
    pub condition: Condition,
    pub evaluation: Option<Evaluation>,
    pub error: Option<String>,
    pub wall_s: f64,
}

/// Over the whole grid.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub cells: usize,
    pub failed_cells: usize,
    pub cracked_cases: usize,
    pub detected: usize,
    /// Cases whose range holds the true depth, of those with a range, and of all.
    pub range_holds_truth: usize,
    pub ranges_reported: usize,
    pub range_holds_truth_pct: Option<f64>,
    pub median_range_width_mm: Option<f64>,
    /// Per depth over the detected cases: the depth and stiffness-loss ranges' coverage
    /// of the truth, their median widths, and how many lie within ±30 % of it.
    pub severity_by_depth: Vec<super::severity::SeverityByDepth>,
    pub false_alarms: usize,
    pub false_alarms_before_onset: usize,
    pub speed_load_change_false_alarms: usize,
    /// The cells' steps to points never learnt: how many, how many were judged again
    /// within their run, and the largest number of revolutions that took.
    pub speed_load_steps: usize,
    pub speed_load_steps_judged: usize,
    pub speed_load_judging_after_revolutions_max: Option<f64>,
    pub healthy_hours: f64,
    /// Over every cell and statistic: the Gumbel fits' largest predicted exceedances of
    /// the setpoint per year of continuous running, and the largest z they put the
    /// setpoint at for one per year.
    pub predicted_exceedances_per_year_max: Option<f64>,
    pub z_for_one_per_year_max: Option<f64>,
    /// The same under the persistence rule, per statistic (name, largest z for one per
    /// year over the cells), and for the alarm rule as a whole: the largest predicted
    /// false alarms per year and the largest factor on the setpoints for one per year.
    pub persistent_z_for_one_per_year_max: Vec<(&'static str, f64)>,
    pub predicted_alarms_per_year_max: Option<f64>,
    pub setpoint_factor_for_one_per_year_max: Option<f64>,
    /// The setpoints for one alarm per year per statistic over every cell (the largest
    /// of the cells' [`super::tail::DerivedSetpoints`]).
    pub derived_alert_sigma: Option<f64>,
    pub derived_alert_sigma_slow: Option<f64>,
    /// The same two by the GEV fits.
    pub gev_predicted_alarms_per_year_max: Option<f64>,
    pub gev_setpoint_factor_for_one_per_year_max: Option<f64>,
    /// A crack present while learning, over the cells that checked it: the fitted null
    /// of the healthy comparisons, and the cracked comparisons' outcomes.
    pub cross_load: Option<CrossLoadSummary>,
    /// False alarms per machine-year as configured, and the largest rate (estimate, and
    /// the upper end of its 90 % interval) the cells' sequential thresholds imply.
    pub false_alarms_per_year: Option<f64>,
    pub implied_false_alarms_per_year_max: Option<f64>,
    pub implied_false_alarms_per_year_high_max: Option<f64>,
    /// The null model checked at lower thresholds, pooled over the cells' healthy runs.
    pub probe_checks: Vec<super::sequential::ProbeCheck>,
    /// Measured delay over Lorden's bound, over the detected cases.
    pub delay_over_bound: super::sequential::BoundSummary,
}

/// The grid's cross-load checks (cells with `cross_load_factor`).
#[derive(Debug, Clone, Serialize)]
pub struct CrossLoadSummary {
    pub cells: usize,
    pub healthy_suspect: usize,
    pub null: Option<NullTail>,
    pub cracked: usize,
    /// Cracked comparisons whose evidence called for NOT_OK or more, and ALERT or more.
    pub caught: usize,
    pub alerted: usize,
    /// Cracked comparisons of 2.57 mm or deeper left OK (learnt as healthy).
    pub missed_from_2_57_mm: usize,
    /// The smallest depth caught in every cell that ran it (None: none such).
    pub smallest_depth_caught_everywhere_mm: Option<f64>,
    pub range_holds_truth: usize,
    pub ranges_reported: usize,
}

/// Summarises the cross-load checks of `evs` (None when none ran).
fn summarize_cross_load(evs: &[&Evaluation]) -> Option<CrossLoadSummary> {
    let checks: Vec<_> = evs.iter().filter_map(|e| e.cross_load.as_ref()).collect();
    if checks.is_empty() {
        return None;
    }
    let healthy: Vec<f64> = checks.iter().map(|c| c.healthy.z).collect();
    let cases: Vec<_> = checks.iter().flat_map(|c| c.cases.iter()).collect();
    let caught = |c: &cross_load::Comparison| c.state != State::Ok;
    let mut depths: Vec<f64> = cases.iter().filter_map(|c| c.depth_mm).collect();
    depths.sort_by(f64::total_cmp);
    depths.dedup();
    let smallest = depths.into_iter().find(|q| {
        cases
            .iter()
            .filter(|c| c.depth_mm == Some(*q))
            .all(|c| caught(c))
    });
    Some(CrossLoadSummary {
        cells: checks.len(),
        healthy_suspect: checks
            .iter()
            .filter(|c| c.healthy.state != State::Ok)
            .count(),
        null: cross_load::null_tail(&healthy),
        cracked: cases.len(),
        caught: cases.iter().filter(|c| caught(c)).count(),
        alerted: cases
            .iter()
            .filter(|c| matches!(c.state, State::Alert | State::Danger))
            .count(),
        missed_from_2_57_mm: cases
            .iter()
            .filter(|c| c.depth_mm.is_some_and(|q| q >= 2.57) && c.state == State::Ok)
            .count(),
        smallest_depth_caught_everywhere_mm: smallest,
        range_holds_truth: cases
            .iter()
            .filter(|c| c.range_holds_truth == Some(true))
            .count(),
        ranges_reported: cases
            .iter()
            .filter(|c| c.range_holds_truth.is_some())
            .count(),
    })
}

/// Runs every cell on `threads` threads, once with each of `methods` (empty: the
/// method each cell resolves to); `log` sees one line per finished run. Results are in
/// cell order, the methods of one cell next to each other.
pub fn run(
    m: &Matrix,
    cfg: &Config,
    base: &Settings,
    methods: &[Option<Method>],
    threads: usize,
    log: &(dyn Fn(String) + Sync),
) -> Vec<CellResult> {
    let methods: &[Option<Method>] = if methods.is_empty() { &[None] } else { methods };
    let jobs = m.cells.len() * methods.len();
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<CellResult>>> = Mutex::new(vec![None; jobs]);
    std::thread::scope(|sc| {
        for _ in 0..threads.max(1) {
            sc.spawn(|| {
                loop {
                    let job = next.fetch_add(1, Ordering::Relaxed);
                    if job >= jobs {
                        break;
                    }
                    let (i, forced) = (job / methods.len(), methods[job % methods.len()]);
                    let t0 = std::time::Instant::now();
                    let mut c = m.cells[i].clone();
                    if forced.is_some() {
                        c.method = forced;
                    }
                    let resolved = m.resolve(i, &c, cfg, base).map_err(|e| e.to_string());
                    let method = resolved
                        .as_ref()
                        .map_or(Method::default(), |(cfg, _)| cfg.detector.method);
                    let r = resolved.and_then(|(cfg, s)| {
                        evaluate(&cfg, &s, &mut |_| {}).map_err(|e| e.to_string())
                    });
                    let wall_s = t0.elapsed().as_secs_f64();
                    log(format!(
                        "{} ({method}): {} in {wall_s:.0} s",
                        m.name(i),
                        if r.is_ok() { "done" } else { "failed" }
                    ));
                    let (evaluation, error) = match r {
                        Ok(e) => (Some(e), None),
                        Err(e) => (None, Some(e)),
                    };
                    let res = CellResult {
                        name: m.name(i),
                        method,
                        condition: c,
                        evaluation,
                        error,
                        wall_s,
                    };
                    if let Ok(mut o) = out.lock() {
                        o[job] = Some(res);
                    }
                }
            });
        }
    });
    out.into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect()
}

/// The largest of `f` over `items` (None when no item has a value).
fn largest<T>(items: &[T], f: impl Fn(&T) -> Option<f64>) -> Option<f64> {
    items.iter().filter_map(f).reduce(f64::max)
}

/// The grid's summary over the results of `method`.
pub fn summarize(results: &[CellResult], method: Method) -> Summary {
    let results: Vec<&CellResult> = results.iter().filter(|r| r.method == method).collect();
    let evs: Vec<&Evaluation> = results
        .iter()
        .filter_map(|r| r.evaluation.as_ref())
        .collect();
    let cases: Vec<_> = evs.iter().flat_map(|e| e.cases.iter()).collect();
    let tails: Vec<_> = evs.iter().flat_map(|e| e.healthy_tail.iter()).collect();
    let rules: Vec<_> = evs
        .iter()
        .filter_map(|e| e.healthy_alarm_tail.as_ref())
        .collect();
    let mut widths: Vec<f64> = cases
        .iter()
        .filter_map(|c| c.depth_range_mm.map(|r| r[1] - r[0]))
        .collect();
    widths.sort_by(f64::total_cmp);
    let holds = cases
        .iter()
        .filter(|c| c.range_holds_truth == Some(true))
        .count();
    let reported = cases
        .iter()
        .filter(|c| c.range_holds_truth.is_some())
        .count();
    Summary {
        cells: results.len(),
        failed_cells: results.iter().filter(|r| r.error.is_some()).count(),
        cracked_cases: cases.len(),
        detected: cases.iter().filter(|c| c.detected).count(),
        range_holds_truth: holds,
        ranges_reported: reported,
        range_holds_truth_pct: (!cases.is_empty())
            .then(|| holds as f64 / cases.len() as f64 * 100.0),
        median_range_width_mm: widths.get(widths.len() / 2).copied(),
        severity_by_depth: super::severity::by_depth(&cases),
        false_alarms: evs.iter().map(|e| e.false_alarms).sum(),
        false_alarms_before_onset: evs
            .iter()
            .map(|e| e.false_alarms_in_cases_before_onset)
            .sum(),
        speed_load_change_false_alarms: evs.iter().map(|e| e.speed_load_change_false_alarms).sum(),
        speed_load_steps: evs
            .iter()
            .map(|e| e.speed_load_change_judging_after_revolutions.len())
            .sum(),
        speed_load_steps_judged: evs
            .iter()
            .flat_map(|e| &e.speed_load_change_judging_after_revolutions)
            .filter(|v| v.is_some())
            .count(),
        speed_load_judging_after_revolutions_max: evs
            .iter()
            .flat_map(|e| {
                e.speed_load_change_judging_after_revolutions
                    .iter()
                    .flatten()
            })
            .copied()
            .reduce(f64::max),
        healthy_hours: evs.iter().map(|e| e.healthy_hours).sum(),
        predicted_exceedances_per_year_max: largest(&tails, |t| t.predicted_exceedances_per_year),
        z_for_one_per_year_max: largest(&tails, |t| t.z_for_one_per_year),
        persistent_z_for_one_per_year_max: {
            let mut v: Vec<(&'static str, f64)> = Vec::new();
            for t in &tails {
                let Some(z) = t.persistent_z_for_one_per_year else {
                    continue;
                };
                match v.iter_mut().find(|e| e.0 == t.statistic) {
                    Some(e) => e.1 = e.1.max(z),
                    None => v.push((t.statistic, z)),
                }
            }
            v
        },
        predicted_alarms_per_year_max: largest(&rules, |r| r.predicted_alarms_per_year),
        setpoint_factor_for_one_per_year_max: largest(&rules, |r| {
            r.setpoint_factor_for_one_per_year
        }),
        derived_alert_sigma: largest(&evs, |e| e.derived_setpoints.and_then(|d| d.alert_sigma)),
        derived_alert_sigma_slow: largest(&evs, |e| {
            e.derived_setpoints.and_then(|d| d.alert_sigma_slow)
        }),
        gev_predicted_alarms_per_year_max: largest(&rules, |r| r.gev_predicted_alarms_per_year),
        gev_setpoint_factor_for_one_per_year_max: largest(&rules, |r| {
            r.gev_setpoint_factor_for_one_per_year
        }),
        cross_load: summarize_cross_load(&evs),
        false_alarms_per_year: evs.first().map(|e| e.false_alarms_per_year),
        implied_false_alarms_per_year_max: largest(&evs, |e| {
            e.implied_false_alarms_per_year.map(|i| i.estimate)
        }),
        implied_false_alarms_per_year_high_max: largest(&evs, |e| {
            e.implied_false_alarms_per_year.map(|i| i.high)
        }),
        probe_checks: super::sequential::pool_probes(
            &evs.iter().map(|e| &e.probe_checks[..]).collect::<Vec<_>>(),
        ),
        delay_over_bound: super::sequential::bound_summary(
            cases.iter().filter_map(|c| c.delay_over_bound).collect(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matrix(text: &str) -> Matrix {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn cells_take_their_values_then_the_defaults_then_the_base() {
        let cfg = Config::embedded();
        let m = matrix(
            "[defaults]\nsnr_db = 30.0\nplant_scale = 2.0\n[[cell]]\nname = \"a\"\nspeed_rpm = 1500.0\n[[cell]]\nsnr_db = 10.0\n",
        );
        let (c0, s0) = m
            .resolve(0, &m.cells[0], &cfg, &Settings::default())
            .unwrap();
        assert_eq!((c0.operating.speed_rpm, s0.snr_db), (1500.0, 30.0));
        assert_eq!(c0.plant.runout_um[0], cfg.plant.runout_um[0] * 2.0);
        let (c1, s1) = m
            .resolve(1, &m.cells[1], &cfg, &Settings::default())
            .unwrap();
        assert_eq!(
            (c1.operating.speed_rpm, s1.snr_db),
            (cfg.operating.speed_rpm, 10.0)
        );
        assert_eq!(m.name(1), "cell 2");
    }

    /// An empty depth list, given, is a healthy-only cell (a null run's); without one the
    /// depths scale with the tooth.
    #[test]
    fn an_empty_depth_list_is_a_healthy_only_cell() {
        let cfg = Config::embedded();
        let m = matrix(
            "[[cell]]\nname = \"null\"\nhours = 2.0\ndepths_mm = []\n[[cell]]\nname = \"d\"\n",
        );
        let (_, s) = m
            .resolve(0, &m.cells[0], &cfg, &Settings::default())
            .unwrap();
        assert!(s.depths_mm.is_empty() && s.hours == 2.0);
        let (_, s) = m
            .resolve(1, &m.cells[1], &cfg, &Settings::default())
            .unwrap();
        assert_eq!(s.depths_mm, [0.64, 1.28, 2.57, 3.85]);
    }

    /// A repeated cell becomes its copies, each on its own plant and noise seeds; a bad
    /// count, or a repeat in the defaults, names itself.
    #[test]
    fn a_repeated_cell_becomes_copies_on_their_own_seeds() {
        let cfg = Config::embedded();
        let mut m = matrix(
            "[defaults]\nseed = 100\n[[cell]]\nname = \"n\"\nplant_seed = 7\nrepeat = 3\nspeed_rpm = 1800.0\n[[cell]]\nname = \"one\"\n",
        );
        m.expand_repeats(&cfg).unwrap();
        let seeds: Vec<_> = m.cells.iter().map(|c| (c.plant_seed, c.seed)).collect();
        assert_eq!(
            seeds,
            [
                (Some(7), Some(100)),
                (Some(8), Some(110)),
                (Some(9), Some(120)),
                (None, None)
            ]
        );
        let names: Vec<_> = (0..m.cells.len()).map(|i| m.name(i)).collect();
        assert_eq!(names, ["n #1", "n #2", "n #3", "one"]);
        assert!(
            m.cells[..3]
                .iter()
                .all(|c| c.speed_rpm == Some(1800.0) && c.repeat.is_none())
        );
        for (text, cell) in [
            ("[[cell]]\nname = \"z\"\nrepeat = 0\n", "z"),
            ("[[cell]]\nname = \"big\"\nrepeat = 5000\n", "big"),
            ("[defaults]\nrepeat = 2\n[[cell]]\n", "[defaults]"),
        ] {
            match matrix(text).expand_repeats(&cfg).unwrap_err() {
                MatrixError::Cell { cell: c, field, .. } => {
                    assert_eq!((c.as_str(), field), (cell, "repeat"), "{text}")
                }
                e => panic!("{text}: {e}"),
            }
        }
    }

    /// Parts of a grid keep their cells' names; bad ranges say what is wrong.
    #[test]
    fn a_range_of_cells_keeps_their_names() {
        let m = matrix("[[cell]]\nname = \"a\"\n[[cell]]\n[[cell]]\nname = \"c\"\n");
        let part = m.clone().select("2-3").unwrap();
        let names: Vec<_> = (0..part.cells.len()).map(|i| part.name(i)).collect();
        assert_eq!(names, ["cell 2", "c"]);
        assert_eq!(m.clone().select("1").unwrap().cells.len(), 1);
        for bad in ["0", "4", "3-2", "x", "1-"] {
            assert!(m.clone().select(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_bad_cell_names_itself_and_its_field() {
        let cfg = Config::embedded();
        for (text, field) in [
            (
                "[[cell]]\nname = \"fast\"\nspeed_rpm = 90000.0\n",
                "speed_rpm",
            ),
            (
                "[[cell]]\nname = \"x\"\nplant_scale = -1.0\n",
                "plant_scale",
            ),
            ("[[cell]]\nname = \"x\"\ndepths_mm = [0.0]\n", "depths_mm"),
            (
                "[[cell]]\nname = \"x\"\ncross_load_factor = 1.1\n",
                "cross_load_factor",
            ),
            (
                "[[cell]]\nname = \"x\"\ndepths_mm = [9.0]\ndirection_deg = 80.0\n",
                "depths_mm",
            ),
        ] {
            let m = matrix(text);
            let e = m
                .resolve(0, &m.cells[0], &cfg, &Settings::default())
                .unwrap_err();
            let msg = e.to_string();
            assert!(msg.contains(field) && msg.starts_with("cell "), "{msg}");
        }
        assert!(toml::from_str::<Matrix>("[[cell]]\nspeed = 1.0\n").is_err());
    }
}

//! Parts of a long grid run added up. A grid too long for one sitting (the 100-hour
//! null run, config/evaluate/null-100h.toml) runs in parts (`gearctl evaluate --matrix
//! … --cells A-B --json`); this reads the parts' JSON documents back and pools what
//! adds: cells, healthy hours, false alarms, the steps to points never learnt, and the
//! null model's probe checks (counts and the model's expectations add; the interval is
//! the pooled one, as within one grid).

use super::sequential::{ProbeCheck, pool_probes};
use serde::{Deserialize, Serialize};

/// Why parts could not be pooled (each names the part).
#[derive(Debug, thiserror::Error)]
pub enum PoolError {
    #[error("{part}: {msg}")]
    Part { part: String, msg: String },
    #[error("cell {cell:?} is in both {first} and {second}: a part was given twice")]
    Duplicate {
        cell: String,
        first: String,
        second: String,
    },
    #[error("no parts given")]
    Empty,
}

/// What a part's `summary` holds that pools (the keys of [`super::matrix::Summary`]).
#[derive(Debug, Deserialize)]
struct PartSummary {
    cells: usize,
    failed_cells: usize,
    healthy_hours: f64,
    false_alarms: usize,
    false_alarms_before_onset: usize,
    speed_load_change_false_alarms: usize,
    #[serde(default)]
    speed_load_steps: usize,
    #[serde(default)]
    speed_load_steps_judged: usize,
    speed_load_judging_after_revolutions_max: Option<f64>,
    implied_false_alarms_per_year_max: Option<f64>,
    implied_false_alarms_per_year_high_max: Option<f64>,
    false_alarms_per_year: Option<f64>,
    probe_checks: Vec<ProbeCheck>,
}

#[derive(Debug, Deserialize)]
struct PartCell {
    name: String,
    #[serde(default)]
    wall_s: f64,
}

#[derive(Debug, Deserialize)]
struct Part {
    cells: Vec<PartCell>,
    summary: PartSummary,
}

/// The pooled parts.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Pooled {
    pub parts: usize,
    pub cells: usize,
    pub failed_cells: usize,
    pub healthy_hours: f64,
    /// Judged healthy revolutions (the probes' count).
    pub healthy_revolutions: u64,
    pub false_alarms: usize,
    pub false_alarms_before_onset: usize,
    pub speed_load_change_false_alarms: usize,
    pub speed_load_steps: usize,
    pub speed_load_steps_judged: usize,
    pub speed_load_judging_after_revolutions_max: Option<f64>,
    /// False alarms per machine-year as configured (the parts must agree).
    pub false_alarms_per_year: Option<f64>,
    /// The largest rate (estimate, upper end of its 90 % interval) any cell's
    /// thresholds imply.
    pub implied_false_alarms_per_year_max: Option<f64>,
    pub implied_false_alarms_per_year_high_max: Option<f64>,
    pub probe_checks: Vec<ProbeCheck>,
    /// The cells' wall time added up (seconds of one thread each).
    pub cell_wall_s: f64,
}

fn larger(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(x), Some(y)) => Some(x.max(y)),
        (x, None) => x,
        (None, y) => y,
    }
}

/// Pools `parts` (name, JSON text) of one grid run.
pub fn pool(parts: &[(String, String)]) -> Result<Pooled, PoolError> {
    if parts.is_empty() {
        return Err(PoolError::Empty);
    }
    let mut seen: Vec<(String, String)> = Vec::new();
    let mut probes: Vec<Vec<ProbeCheck>> = Vec::new();
    let mut out = Pooled {
        parts: parts.len(),
        ..Pooled::default()
    };
    for (name, text) in parts {
        let bad = |msg: String| PoolError::Part {
            part: name.clone(),
            msg,
        };
        let p: Part = serde_json::from_str(text).map_err(|e| {
            bad(format!(
                "not a grid run's JSON (gearctl evaluate --matrix … --json): {e}"
            ))
        })?;
        for c in &p.cells {
            if let Some((_, first)) = seen.iter().find(|(cell, _)| *cell == c.name) {
                return Err(PoolError::Duplicate {
                    cell: c.name.clone(),
                    first: first.clone(),
                    second: name.clone(),
                });
            }
            seen.push((c.name.clone(), name.clone()));
            out.cell_wall_s += c.wall_s;
        }
        let s = p.summary;
        match (out.false_alarms_per_year, s.false_alarms_per_year) {
            (Some(a), Some(b)) if a != b => {
                return Err(bad(format!(
                    "set for {b} false alarms per year where the earlier parts were set for {a}"
                )));
            }
            (None, b) => out.false_alarms_per_year = b,
            _ => {}
        }
        out.cells += s.cells;
        out.failed_cells += s.failed_cells;
        out.healthy_hours += s.healthy_hours;
        out.healthy_revolutions += s.probe_checks.first().map_or(0, |p| p.revolutions);
        out.false_alarms += s.false_alarms;
        out.false_alarms_before_onset += s.false_alarms_before_onset;
        out.speed_load_change_false_alarms += s.speed_load_change_false_alarms;
        out.speed_load_steps += s.speed_load_steps;
        out.speed_load_steps_judged += s.speed_load_steps_judged;
        out.speed_load_judging_after_revolutions_max = larger(
            out.speed_load_judging_after_revolutions_max,
            s.speed_load_judging_after_revolutions_max,
        );
        out.implied_false_alarms_per_year_max = larger(
            out.implied_false_alarms_per_year_max,
            s.implied_false_alarms_per_year_max,
        );
        out.implied_false_alarms_per_year_high_max = larger(
            out.implied_false_alarms_per_year_high_max,
            s.implied_false_alarms_per_year_high_max,
        );
        probes.push(s.probe_checks);
    }
    out.probe_checks = pool_probes(&probes.iter().map(|p| &p[..]).collect::<Vec<_>>());
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn part(cells: &[&str], hours: f64, alarms: u64, expected: f64) -> String {
        let cells: Vec<_> = cells
            .iter()
            .map(|c| serde_json::json!({"name": c, "wall_s": 10.0}))
            .collect();
        serde_json::json!({
            "cells": cells,
            "summary": {
                "cells": cells.len(), "failed_cells": 0, "healthy_hours": hours,
                "false_alarms": 0, "false_alarms_before_onset": 0,
                "speed_load_change_false_alarms": 0, "speed_load_steps": 2 * cells.len(),
                "speed_load_steps_judged": 2 * cells.len(),
                "speed_load_judging_after_revolutions_max": 40.0 + hours,
                "implied_false_alarms_per_year_max": 1.0,
                "implied_false_alarms_per_year_high_max": 8.0 + hours,
                "false_alarms_per_year": 1.0,
                "probe_checks": [{
                    "arl_revolutions": 1000.0, "revolutions": 1000, "predicted_alarms": expected,
                    "predicted_low": 0, "predicted_high": 0, "expected_low": expected / 2.0,
                    "expected_high": expected * 2.0, "measured_alarms": alarms, "within": true
                }]
            }
        })
        .to_string()
    }

    /// Two parts add up: hours, cells, counts and expectations; the interval is the
    /// Poisson one around the pooled model ends (expected 2-8 in all: 0 to 13 at 90 %).
    #[test]
    fn parts_add_up() {
        let p = pool(&[
            ("a".into(), part(&["x", "y"], 2.0, 3, 1.0)),
            ("b".into(), part(&["z"], 1.5, 2, 3.0)),
        ])
        .unwrap();
        assert_eq!((p.parts, p.cells, p.healthy_revolutions), (2, 3, 2000));
        assert!((p.healthy_hours - 3.5).abs() < 1e-12);
        assert_eq!(p.speed_load_steps, 6);
        assert_eq!(p.speed_load_judging_after_revolutions_max, Some(42.0));
        assert_eq!(p.implied_false_alarms_per_year_high_max, Some(10.0));
        let c = p.probe_checks[0];
        assert_eq!(c.measured_alarms, 5);
        assert!((c.predicted_alarms - 4.0).abs() < 1e-12);
        assert_eq!((c.predicted_low, c.predicted_high), (0, 13));
        assert!(c.within);
        assert!((p.cell_wall_s - 30.0).abs() < 1e-12);
    }

    /// A part given twice, or a file that is not a grid run, is refused by name.
    #[test]
    fn a_part_twice_or_a_stranger_is_refused() {
        let e = pool(&[
            ("a".into(), part(&["x"], 1.0, 0, 1.0)),
            ("b".into(), part(&["x"], 1.0, 0, 1.0)),
        ])
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("\"x\"") && e.contains(" a ") && e.contains(" b:"),
            "{e}"
        );
        let e = pool(&[("c.json".into(), "{\"cells\": 3}".into())])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("c.json: not a grid run"), "{e}");
        assert!(pool(&[]).is_err());
    }
}

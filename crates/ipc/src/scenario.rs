//! Crack-growth scenarios: a TOML file of steps at simulated times and ramps, checked
//! before anything is sent (errors name the line and the key), turned into a plan of
//! timed control requests for a running simulator.
//!
//! ```toml
//! [[step]]                 # one change at a time (simulated s from the scenario start)
//! at_s = 10.0
//! depth_mm = 0.64          # a whole crack state: direction/position default as for tvms
//!
//! [[ramp]]                 # N changes spread evenly from from_s to to_s (both included)
//! from_s = 20.0
//! to_s = 140.0
//! steps = 13
//! depth_mm = [0.5, 3.5]    # ramped quantities are [start, end]
//! ```
//! Step keys: `at_s`, crack (`depth_mm`, `direction_deg`, `position_deg`,
//! `crack_width_mm`, `end_depth_mm`), `clear = true`, `speed_rpm`, `load_nm`,
//! `noise_snr_db`, `no_noise = true`. Ramp keys: `from_s`, `to_s`, `steps`, ramped
//! `depth_mm`, `crack_width_mm`, `end_depth_mm`, `speed_rpm`, `load_nm` ([start, end]),
//! and constant `direction_deg`, `position_deg`.

use crate::control::{ControlRequest, kind};
use gearwatch_model::gear::CrackSpec;
use gearwatch_model::gear::crack::{DEFAULT_DIRECTION_DEG, DEFAULT_POSITION_DEG};
use serde::Deserialize;
use toml::Spanned;

/// Why a scenario file was rejected.
#[derive(Debug, thiserror::Error)]
#[error("{file}:{line}: {key}: {reason}")]
pub struct ScenarioError {
    pub file: String,
    pub line: usize,
    pub key: String,
    pub reason: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileT {
    description: Option<String>,
    #[serde(default)]
    step: Vec<Spanned<StepT>>,
    #[serde(default)]
    ramp: Vec<Spanned<RampT>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StepT {
    at_s: Spanned<f64>,
    depth_mm: Option<f64>,
    direction_deg: Option<f64>,
    position_deg: Option<f64>,
    crack_width_mm: Option<f64>,
    end_depth_mm: Option<f64>,
    clear: Option<bool>,
    speed_rpm: Option<f64>,
    load_nm: Option<f64>,
    noise_snr_db: Option<f64>,
    no_noise: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RampT {
    from_s: Spanned<f64>,
    to_s: Option<Spanned<f64>>,
    steps: Option<Spanned<i64>>,
    depth_mm: Option<[f64; 2]>,
    crack_width_mm: Option<[f64; 2]>,
    end_depth_mm: Option<[f64; 2]>,
    speed_rpm: Option<[f64; 2]>,
    load_nm: Option<[f64; 2]>,
    direction_deg: Option<f64>,
    position_deg: Option<f64>,
}

/// One timed action: the requests to send, in order, and a line describing them.
#[derive(Debug, Clone)]
pub struct Action {
    pub at_s: f64,
    pub requests: Vec<ControlRequest>,
    pub text: String,
}

/// A checked scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub description: String,
    /// Sorted by time.
    pub actions: Vec<Action>,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

fn crack_of(
    depth: f64,
    nu: Option<f64>,
    psi: Option<f64>,
    width: Option<f64>,
    end: Option<f64>,
) -> (ControlRequest, String) {
    let c = CrackSpec {
        depth: depth * 1e-3,
        direction: nu.unwrap_or(DEFAULT_DIRECTION_DEG).to_radians(),
        position: psi.unwrap_or(DEFAULT_POSITION_DEG).to_radians(),
        width: width.map(|w| w * 1e-3),
        end_depth: end.map(|e| e * 1e-3),
    };
    let mut t = format!("crack depth {depth:.3} mm");
    if let Some(w) = width {
        t += &format!(", width {w:.2} mm");
    }
    if let Some(e) = end {
        t += &format!(", end depth {e:.3} mm");
    }
    (ControlRequest::set_crack(&c), t)
}

impl Scenario {
    /// Parses and checks `text` (`file` names it in errors). Crack values are checked
    /// against the model by the simulator when sent; here: syntax, keys, times, ramps.
    pub fn parse(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let err = |line: usize, key: &str, reason: String| ScenarioError {
            file: file.into(),
            line,
            key: key.into(),
            reason,
        };
        let f: FileT = toml::from_str(text).map_err(|e| {
            let line = e.span().map_or(0, |s| line_of(text, s.start));
            let msg = e.message().to_string();
            let key = msg
                .split('`')
                .nth(1)
                .map_or("(file)".to_string(), str::to_string);
            err(line, &key, msg)
        })?;
        let mut actions = Vec::new();
        for (i, st) in f.step.iter().enumerate() {
            let s = st.get_ref();
            let line = line_of(text, s.at_s.span().start);
            let key = |k: &str| format!("step[{i}].{k}");
            let at = *s.at_s.get_ref();
            if !(at.is_finite() && at >= 0.0) {
                return Err(err(
                    line,
                    &key("at_s"),
                    format!("{at}: must be a time >= 0 s"),
                ));
            }
            let mut reqs = Vec::new();
            let mut text_parts = Vec::new();
            let crack_keys = s.direction_deg.is_some()
                || s.position_deg.is_some()
                || s.crack_width_mm.is_some()
                || s.end_depth_mm.is_some();
            match (s.depth_mm, s.clear == Some(true)) {
                (Some(_), true) => {
                    return Err(err(
                        line,
                        &key("clear"),
                        "clear = true with depth_mm: choose one".into(),
                    ));
                }
                (Some(d), false) => {
                    let (r, t) = crack_of(
                        d,
                        s.direction_deg,
                        s.position_deg,
                        s.crack_width_mm,
                        s.end_depth_mm,
                    );
                    reqs.push(r);
                    text_parts.push(t);
                }
                (None, true) => {
                    reqs.push(ControlRequest {
                        kind: kind::CLEAR_CRACK,
                        ..Default::default()
                    });
                    text_parts.push("clear the crack".into());
                }
                (None, false) if crack_keys => {
                    return Err(err(
                        line,
                        &key("depth_mm"),
                        "crack keys without depth_mm: a step sets a whole crack state".into(),
                    ));
                }
                _ => {}
            }
            for (k, v, code, unit) in [
                ("speed_rpm", s.speed_rpm, kind::SET_SPEED, "rpm"),
                ("load_nm", s.load_nm, kind::SET_LOAD, "N·m"),
                ("noise_snr_db", s.noise_snr_db, kind::SET_NOISE, "dB SNR"),
            ] {
                if let Some(v) = v {
                    if !v.is_finite() {
                        return Err(err(line, &key(k), format!("{v}: must be finite")));
                    }
                    reqs.push(ControlRequest::with_value(code, v));
                    text_parts.push(format!("{} {v} {unit}", k.split('_').next().unwrap_or(k)));
                }
            }
            if s.no_noise == Some(true) {
                reqs.push(ControlRequest::with_value(kind::SET_NOISE, f64::NAN));
                text_parts.push("noise off".into());
            }
            if reqs.is_empty() {
                return Err(err(
                    line,
                    &format!("step[{i}]"),
                    "changes nothing: give a crack, clear, speed_rpm, load_nm or noise".into(),
                ));
            }
            actions.push(Action {
                at_s: at,
                requests: reqs,
                text: text_parts.join(", "),
            });
        }
        for (i, rp) in f.ramp.iter().enumerate() {
            let r = rp.get_ref();
            let line = line_of(text, r.from_s.span().start);
            let key = |k: &str| format!("ramp[{i}].{k}");
            let from = *r.from_s.get_ref();
            if !(from.is_finite() && from >= 0.0) {
                return Err(err(
                    line,
                    &key("from_s"),
                    format!("{from}: must be a time >= 0 s"),
                ));
            }
            let Some(to) = &r.to_s else {
                return Err(err(
                    line,
                    &key("to_s"),
                    "a ramp needs an end time (to_s)".into(),
                ));
            };
            let (to, to_line) = (*to.get_ref(), line_of(text, to.span().start));
            if !(to.is_finite() && to > from) {
                return Err(err(
                    to_line,
                    &key("to_s"),
                    format!("{to}: must be after from_s ({from})"),
                ));
            }
            let Some(steps) = &r.steps else {
                return Err(err(
                    line,
                    &key("steps"),
                    "a ramp needs the number of steps (steps >= 2)".into(),
                ));
            };
            let n = *steps.get_ref();
            if !(2..=10_000).contains(&n) {
                return Err(err(
                    line_of(text, steps.span().start),
                    &key("steps"),
                    format!("{n}: must be 2..=10000"),
                ));
            }
            let ramped = [
                r.depth_mm,
                r.crack_width_mm,
                r.end_depth_mm,
                r.speed_rpm,
                r.load_nm,
            ];
            if ramped.iter().all(Option::is_none) {
                return Err(err(line, &format!("ramp[{i}]"), "ramps nothing: give depth_mm, crack_width_mm, end_depth_mm, speed_rpm or load_nm as [start, end]".into()));
            }
            if (r.crack_width_mm.is_some() || r.end_depth_mm.is_some()) && r.depth_mm.is_none() {
                return Err(err(
                    line,
                    &key("depth_mm"),
                    "a crack ramp needs depth_mm (a whole crack state per step)".into(),
                ));
            }
            for (k, v) in [
                ("depth_mm", r.depth_mm),
                ("crack_width_mm", r.crack_width_mm),
                ("end_depth_mm", r.end_depth_mm),
                ("speed_rpm", r.speed_rpm),
                ("load_nm", r.load_nm),
            ] {
                if let Some([a, b]) = v
                    && !(a.is_finite() && b.is_finite())
                {
                    return Err(err(line, &key(k), format!("[{a}, {b}]: must be finite")));
                }
            }
            for j in 0..n {
                let u = j as f64 / (n - 1) as f64;
                let lerp = |v: Option<[f64; 2]>| v.map(|[a, b]| a + (b - a) * u);
                let mut reqs = Vec::new();
                let mut parts = Vec::new();
                if let Some(d) = lerp(r.depth_mm) {
                    let (q, t) = crack_of(
                        d,
                        r.direction_deg,
                        r.position_deg,
                        lerp(r.crack_width_mm),
                        lerp(r.end_depth_mm),
                    );
                    reqs.push(q);
                    parts.push(t);
                }
                if let Some(v) = lerp(r.speed_rpm) {
                    reqs.push(ControlRequest::with_value(kind::SET_SPEED, v));
                    parts.push(format!("speed {v:.1} rpm"));
                }
                if let Some(v) = lerp(r.load_nm) {
                    reqs.push(ControlRequest::with_value(kind::SET_LOAD, v));
                    parts.push(format!("load {v:.2} N·m"));
                }
                actions.push(Action {
                    at_s: from + (to - from) * u,
                    requests: reqs,
                    text: format!("{} (ramp {i}, step {}/{n})", parts.join(", "), j + 1),
                });
            }
        }
        actions.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        Ok(Self {
            description: f.description.unwrap_or_default(),
            actions,
        })
    }

    /// Simulated duration (s): the last action's time.
    pub fn duration_s(&self) -> f64 {
        self.actions.last().map_or(0.0, |a| a.at_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_expands_evenly() {
        let s = Scenario::parse(
            "[[step]]\nat_s = 0\nclear = true\n[[ramp]]\nfrom_s = 10\nto_s = 130\nsteps = 13\ndepth_mm = [0.5, 3.5]\n",
            "t.toml",
        )
        .unwrap();
        assert_eq!(s.actions.len(), 14);
        assert_eq!(s.actions[1].at_s, 10.0);
        assert_eq!(s.actions[13].at_s, 130.0);
        assert!((s.actions[13].requests[0].depth_mm - 3.5).abs() < 1e-12);
        assert!((s.actions[2].requests[0].depth_mm - 0.75).abs() < 1e-12);
    }

    fn bad(text: &str) -> ScenarioError {
        Scenario::parse(text, "bad.toml").unwrap_err()
    }

    #[test]
    fn bad_steps_name_line_and_key() {
        let e = bad("[[step]]\nat_s = 1\ndepth_mm = 1\n\n[[step]]\nat_s = 2\ndepht_mm = 2\n");
        assert_eq!((e.line, e.key.as_str()), (7, "depht_mm"), "{e}");
        let e = bad("[[step]]\nat_s = 1\ndepth_mm = 1\n[[step]]\nat_s = -3\ndepth_mm = 2\n");
        assert_eq!((e.line, e.key.as_str()), (5, "step[1].at_s"), "{e}");
        let e = bad("[[ramp]]\nfrom_s = 5\nsteps = 4\ndepth_mm = [1, 2]\n");
        assert_eq!((e.line, e.key.as_str()), (2, "ramp[0].to_s"), "{e}");
        assert!(
            e.to_string().starts_with("bad.toml:2: ramp[0].to_s: "),
            "{e}"
        );
    }
}

//! The detector's timeline: per revolution, the sequential decision's evidence against
//! its threshold (or, for a judge without one, the four fixed-average statistics in σ
//! against their setpoints), the state as a band (OK, ALERT, DANGER, NOT_OK), and the
//! estimated depth with its range against the true depth. Built from an offline run (the report)
//! or from a live run's trend log and baseline file (`gearctl demo`).

use super::error::ReportError;
use super::plot::{Figure, Line, PALETTE, Panel, Span};
use gearwatch_config::Config;
use gearwatch_detect::baseline::Baseline;
use gearwatch_detect::offline::{self, FRAME, Run};
use gearwatch_detect::sequential::CLEAR_FRACTION;
use gearwatch_detect::{DetectorConfig, Event, State, Trend};
use gearwatch_model::gear::CrackSpec;

/// One revolution's record.
#[derive(Debug, Clone, Copy)]
pub struct Point {
    /// Simulated time (s) of the frame that completed the revolution.
    pub t: f64,
    pub state: State,
    /// z of peak power fast, slow, matched filter fast, slow (σ).
    pub z: [f64; 4],
    /// The sequential decision's evidence ratio (ALERT at 1; NaN without one).
    pub evidence: f64,
    pub estimated_mm: Option<f64>,
    pub range_mm: Option<[f64; 2]>,
}

/// A run's timeline.
#[derive(Debug, Clone)]
pub struct Timeline {
    pub points: Vec<Point>,
    /// True depth (mm) from each time (s) on; the start is healthy.
    pub steps: Vec<(f64, f64)>,
    /// Alert setpoints of the four statistics in σ of their baselines.
    pub setpoints: [f64; 4],
    pub danger_mm: f64,
    /// Simulated length (s).
    pub end_s: f64,
}

const NAMES: [&str; 4] = [
    "peak power, fast average",
    "peak power, slow average",
    "matched filter, fast",
    "matched filter, slow",
];

/// The alert setpoints in σ of the baseline (where `(setpoint - mean) / sd` lands).
pub fn setpoints_sigma(b: &Baseline, c: &DetectorConfig) -> [f64; 4] {
    let s = |m: &gearwatch_detect::baseline::MeanSd, k: f64| {
        (m.setpoint(k, c.floor_pct) - m.mean) / m.sd
    };
    [
        s(&b.peak_fast, c.alert_sigma),
        s(&b.peak_slow, c.alert_sigma_slow),
        s(&b.matched_fast, c.alert_sigma),
        s(&b.matched_slow, c.alert_sigma_slow),
    ]
}

/// A trend record as a timeline point (`fs`: sample rate, frames of `frame` samples).
pub fn point(t: &Trend, fs: f64, frame: u64) -> Point {
    let i = &t.indicators;
    Point {
        t: ((t.sequence + 1) * frame) as f64 / fs,
        state: t.state,
        z: [i.z_fast, i.z_slow, i.z_matched_fast, i.z_matched_slow],
        evidence: i.sequential,
        estimated_mm: i.estimated_depth_mm,
        range_mm: i.depth_range_mm,
    }
}

/// The growth the report runs on the paper's gear: healthy for `healthy_s`, then the
/// demo's depths (10 % to 60 % of the tooth-root limit) every `step_s` seconds, ν 45°,
/// ψ 35°; on another gear each times its depth scale.
pub const GROWTH_MM: [f64; 6] = [0.64, 1.28, 1.92, 2.57, 3.21, 3.85];

/// Learns a baseline and runs a healthy stretch followed by crack growth (20 dB noise,
/// the default plant) through the daemon's monitor.
/// Depths are [`GROWTH_MM`] × `depth_scale` (1 on the paper's gear).
pub fn offline_growth(
    cfg: &Config,
    healthy_s: f64,
    step_s: f64,
    depth_scale: f64,
) -> Result<Timeline, ReportError> {
    let mut setup = cfg.offline_setup();
    // Every revolution on the timeline (the daemon's trend log thins them).
    setup.detector.trend_interval_revolutions = 1;
    let snr = Some(20.0);
    let baseline = offline::learn_baseline(&setup, snr, 5)?;
    let crack = |q: f64| CrackSpec::uniform(q * 1e-3, 45f64.to_radians(), 35f64.to_radians());
    let steps: Vec<(f64, f64)> = GROWTH_MM
        .iter()
        .enumerate()
        .map(|(i, q)| (healthy_s + i as f64 * step_s, q * depth_scale))
        .collect();
    let end_s = healthy_s + GROWTH_MM.len() as f64 * step_s + step_s;
    let fs = cfg.simulation.output_rate_hz;
    let mut points = Vec::new();
    offline::run(
        &setup,
        &Run {
            seconds: end_s,
            onset_s: Some(steps[0].0),
            crack: Some(crack(steps[0].1)),
            growth: steps[1..].iter().map(|&(t, q)| (t, crack(q))).collect(),
            snr_db: snr,
            seed: 6,
            ..Run::default()
        },
        Some(&baseline),
        |_, _, _, events| {
            for e in events {
                if let Event::Trend(t) = e {
                    points.push(point(t, fs, FRAME as u64));
                }
            }
        },
    )?;
    Ok(Timeline {
        points,
        steps,
        setpoints: setpoints_sigma(&baseline, &cfg.detector),
        danger_mm: cfg.detector.danger_depth_mm,
        end_s,
    })
}

fn state_colour(s: State) -> (usize, &'static str) {
    match s {
        State::Ok => (3, "OK"),
        State::Alert => (2, "ALERT"),
        State::Danger => (4, "DANGER"),
        State::NotOk => (7, "NOT_OK"),
    }
}

/// The timeline figure.
pub fn figure(
    tl: &Timeline,
    name: &str,
    title: &str,
    caption: &str,
) -> Result<Figure, ReportError> {
    if tl.points.is_empty() {
        return Err(ReportError::NoData(format!(
            "{name}: no revolution was recorded"
        )));
    }
    let colours = [PALETTE[1], PALETTE[5], PALETTE[2], PALETTE[6]];
    let mut z_lines = Vec::new();
    let sequential = tl.points.iter().any(|p| p.evidence.is_finite());
    if sequential {
        let xy = tl
            .points
            .iter()
            .filter(|p| p.state != State::NotOk && p.evidence.is_finite())
            .map(|p| (p.t, p.evidence))
            .collect();
        z_lines.push(Line::new(
            "evidence / threshold (CUSUM of the matched output, largest over lags and shifts)",
            colours[2],
            xy,
        ));
        for (at, label) in [(1.0, "ALERT threshold"), (CLEAR_FRACTION, "clear level")] {
            z_lines.push(
                Line::new(label, PALETTE[4], vec![(0.0, at), (tl.end_s, at)])
                    .dashed()
                    .thin(),
            );
        }
    }
    for k in (0..4).filter(|_| !sequential) {
        let xy = tl
            .points
            .iter()
            .filter(|p| p.state != State::NotOk)
            .map(|p| (p.t, p.z[k]))
            .filter(|q| q.1.is_finite())
            .collect();
        let label = if tl.setpoints[k].is_finite() {
            format!("{} (setpoint {:.1} σ, dashed)", NAMES[k], tl.setpoints[k])
        } else {
            NAMES[k].to_string()
        };
        z_lines.push(Line::new(label, colours[k], xy).thin());
        if tl.setpoints[k].is_finite() {
            let at = tl.setpoints[k];
            z_lines.push(
                Line::new("", colours[k], vec![(0.0, at), (tl.end_s, at)])
                    .dashed()
                    .thin()
                    .unlabelled(),
            );
        }
    }
    // States as spans, each holding from its revolution to the next.
    let mut spans = Vec::new();
    let mut start = (0.0, State::NotOk);
    for p in &tl.points {
        if p.state != start.1 {
            let (c, label) = state_colour(start.1);
            spans.push(Span {
                x0: start.0,
                x1: p.t,
                colour: PALETTE[c],
                opacity: 0.55,
                label: Some(label.into()),
                inline: true,
            });
            start = (p.t, p.state);
        }
    }
    let (c, label) = state_colour(start.1);
    spans.push(Span {
        x0: start.0,
        x1: tl.end_s,
        colour: PALETTE[c],
        opacity: 0.55,
        label: Some(label.into()),
        inline: true,
    });
    let mut truth = vec![(0.0, 0.0)];
    for &(t, q) in &tl.steps {
        let last = truth.last().map_or(0.0, |p: &(f64, f64)| p.1);
        truth.push((t, last));
        truth.push((t, q));
    }
    truth.push((tl.end_s, truth.last().map_or(0.0, |p| p.1)));
    let est = |f: &dyn Fn(&Point) -> Option<f64>| -> Vec<(f64, f64)> {
        tl.points
            .iter()
            .filter(|p| p.state != State::NotOk)
            .map(|p| (p.t, f(p).unwrap_or(f64::NAN)))
            .collect()
    };
    let top = tl.steps.iter().map(|s| s.1).fold(0.0, f64::max);
    let mut depth_lines = vec![
        Line::new("true depth", PALETTE[0], truth),
        Line::new("estimated depth", PALETTE[1], est(&|p| p.estimated_mm)),
        Line::new(
            "estimate's range",
            PALETTE[1],
            est(&|p| p.range_mm.map(|r| r[0])),
        )
        .dashed()
        .thin(),
        Line::new("", PALETTE[1], est(&|p| p.range_mm.map(|r| r[1])))
            .dashed()
            .thin()
            .unlabelled(),
    ];
    if tl.danger_mm.is_finite() {
        depth_lines.push(
            Line::new(
                format!("DANGER setpoint {:.2} mm", tl.danger_mm),
                PALETTE[4],
                vec![(0.0, tl.danger_mm), (tl.end_s, tl.danger_mm)],
            )
            .dashed()
            .thin(),
        );
    }
    let x = Some((0.0, tl.end_s));
    Ok(Figure {
        name: name.into(),
        title: title.into(),
        caption: caption.into(),
        height: 900,
        panels: vec![
            Panel {
                title: Some(if sequential {
                    "(a) the sequential decision's evidence per revolution against its threshold"
                        .into()
                } else {
                    "(a) decision statistics per revolution against their setpoints".into()
                }),
                x_label: "simulated time (s)".into(),
                y_label: if sequential {
                    "evidence / threshold (log scale)".into()
                } else {
                    "distance from the baseline (σ, log scale)".into()
                },
                x_range: x,
                lines: z_lines,
                y_symlog: true,
                legend_left: true,
                weight: 5,
                ..Default::default()
            },
            Panel {
                title: Some("(b) detector state".into()),
                x_label: "simulated time (s)".into(),
                y_label: String::new(),
                x_range: x,
                y_range: Some((0.0, 1.0)),
                spans,
                legend_left: true,
                no_y_ticks: true,
                weight: 2,
                ..Default::default()
            },
            Panel {
                title: Some("(c) estimated depth against the true depth".into()),
                x_label: "simulated time (s)".into(),
                y_label: "crack depth (mm)".into(),
                x_range: x,
                y_range: Some((0.0, top * 1.35)),
                lines: depth_lines,
                legend_left: true,
                weight: 4,
                ..Default::default()
            },
        ],
    })
}

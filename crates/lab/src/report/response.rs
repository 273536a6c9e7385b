//! The report's vibration section: the paper's base case (Figures 10 and 11: healthy
//! and cracked acceleration, a zoom on the cracked tooth's mesh with the contact zones,
//! amplitude spectra with the mesh harmonics and the f_e ± k·f2 sidebands), and per
//! sweep the waveforms and spectra of the lettered cases (Figures 14, 17, 20, 23) and
//! the statistical indicators of original and residual signals (Figures 15, 18, 21, 24).
//!
//! Paper conditions: the nominal operating point, no plant deviations, no noise, the
//! measurement channel (right journal of the driving shaft, x). The residual is the
//! cracked response minus the healthy model's response at the same start angle.

use super::error::ReportError;
use super::plot::{Figure, Line, PALETTE, Panel, Span, VLine, case_colour};
use super::sweeps::{Param, Sweep};
use gearwatch_model::gear::CrackSpec;
use gearwatch_model::rotor::Gearbox;
use gearwatch_model::rotor::sim::{Block, SimOptions, Simulator};
use gearwatch_model::signal::spectrum::Spectrum;
use gearwatch_model::signal::stats::{kurtosis, relative_change_pct, rms};

/// One simulated record of the measurement channel.
#[derive(Debug, Clone)]
pub struct Record {
    pub fs: f64,
    pub x: Vec<f64>,
    /// Pinion angle at each sample (rad): the stiffness table's angle.
    pub angle: Vec<f64>,
}

/// Frequencies and timing of the operating point.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    pub mesh_hz: f64,
    pub driven_hz: f64,
    /// Pinion angle of one mesh period and of one driven-gear revolution (rad).
    pub mesh_angle: f64,
    pub revolution_angle: f64,
    pub contact_ratio: f64,
}

/// Simulates `revolutions` driven-gear revolutions after the start-up transient.
pub fn simulate(
    gb: &Gearbox,
    crack: Option<&CrackSpec>,
    revolutions: f64,
) -> Result<(Record, Timing), ReportError> {
    let mut opts = SimOptions::nominal(gb);
    opts.crack = crack.cloned();
    let mut sim = Simulator::new(gb, &opts)?;
    let [z1, z2] = gb.teeth();
    let driven_hz = opts.speed_rpm / 60.0 * z1 as f64 / z2 as f64;
    let n = (revolutions * sim.sample_rate() / driven_hz).round() as usize;
    let mut b = Block::default();
    sim.run(n, &mut b);
    let pair = sim.pair();
    let timing = Timing {
        mesh_hz: opts.speed_rpm / 60.0 * z1 as f64,
        driven_hz,
        mesh_angle: pair.mesh_period,
        revolution_angle: pair.mesh_period * z2 as f64,
        contact_ratio: pair.contact_ratio,
    };
    let m = sim.measurement;
    Ok((
        Record {
            fs: sim.sample_rate(),
            x: std::mem::take(&mut b.channels[m]),
            angle: std::mem::take(&mut b.angle[0]),
        },
        timing,
    ))
}

/// Sample index of the cracked tooth's first entry into mesh after `from`.
fn crack_entry(r: &Record, t: &Timing, from: usize) -> usize {
    let phase = |i: usize| r.angle[i].rem_euclid(t.revolution_angle);
    (from.max(1)..r.x.len())
        .find(|&i| phase(i) < phase(i - 1))
        .unwrap_or(from)
}

/// Shaded double-contact spans (times relative to `t0`, ms) over samples `a..b`.
fn contact_spans(r: &Record, t: &Timing, a: usize, b: usize, t0: f64) -> Vec<Span> {
    let double = (t.contact_ratio - 1.0) * t.mesh_angle;
    let ms = |i: usize| i as f64 / r.fs * 1e3 - t0;
    let mut spans = Vec::new();
    let mut start: Option<usize> = None;
    for i in a..b {
        let d = r.angle[i].rem_euclid(t.mesh_angle) < double;
        match (d, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                spans.push(Span {
                    x0: ms(s),
                    x1: ms(i),
                    colour: PALETTE[7],
                    opacity: 0.18,
                    label: Some("double-tooth contact".into()),
                    inline: false,
                });
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        spans.push(Span {
            x0: ms(s),
            x1: ms(b),
            colour: PALETTE[7],
            opacity: 0.18,
            label: Some("double-tooth contact".into()),
            inline: false,
        });
    }
    spans
}

/// (time in ms relative to `t0_ms`, acceleration) over samples `a..b`.
fn trace(r: &Record, a: usize, b: usize, t0_ms: f64) -> Vec<(f64, f64)> {
    (a..b.min(r.x.len()))
        .map(|i| (i as f64 / r.fs * 1e3 - t0_ms, r.x[i]))
        .collect()
}

/// The zoom window around the cracked tooth's mesh: from one mesh period before its
/// entry to five after, where the response to it rings down (sample range and the
/// entry's time in ms).
fn zoom(r: &Record, t: &Timing) -> (usize, usize, f64) {
    let per_mesh = r.fs / t.mesh_hz;
    let entry = crack_entry(r, t, (r.fs / t.driven_hz) as usize / 2);
    let a = entry.saturating_sub(per_mesh as usize);
    let b = (entry + (5.0 * per_mesh) as usize).min(r.x.len());
    (a, b, entry as f64 / r.fs * 1e3)
}

/// The amplitude spectrum as (Hz, m/s²) up to `f_max`.
fn spectrum(r: &Record, f_max: f64) -> Vec<(f64, f64)> {
    let mut s = Spectrum::new(r.x.len());
    let mut a = Vec::new();
    s.amplitudes(&r.x, &mut a);
    let df = r.fs / r.x.len() as f64;
    a.iter()
        .enumerate()
        .map(|(k, v)| (k as f64 * df, *v))
        .take_while(|p| p.0 <= f_max)
        .collect()
}

/// Amplitudes in dB re 1 m/s² (sidebands 40 dB below the mesh line stay visible).
fn db(s: &[(f64, f64)]) -> Vec<(f64, f64)> {
    s.iter()
        .map(|&(f, a)| (f, 20.0 * a.max(1e-6).log10()))
        .collect()
}

/// Figures 10 and 11: the base case (3 mm, ν 45°, ψ 35°) against the healthy gear.
pub fn base_case(gb: &Gearbox, revolutions: f64) -> Result<[Figure; 2], ReportError> {
    let crack = CrackSpec::uniform(3e-3, 45f64.to_radians(), 35f64.to_radians());
    let (h, t) = simulate(gb, None, revolutions)?;
    let (c, _) = simulate(gb, Some(&crack), revolutions)?;
    let three = ((3.0 * c.fs / t.driven_hz) as usize).min(c.x.len());
    let panel = |title: &str, r: &Record, colour| Panel {
        title: Some(title.into()),
        x_label: "time (ms)".into(),
        y_label: "acceleration (m/s²)".into(),
        lines: vec![
            Line::new(title, colour, trace(r, 0, three, 0.0))
                .thin()
                .unlabelled(),
        ],
        ..Default::default()
    };
    let (a, b, t0) = zoom(&c, &t);
    let zoomed = Panel {
        title: Some("(c) the cracked tooth's mesh, enlarged".into()),
        x_label: "time from the cracked tooth's entry into mesh (ms)".into(),
        y_label: "acceleration (m/s²)".into(),
        lines: vec![
            Line::new("healthy", PALETTE[0], trace(&h, a, b, t0)).dashed(),
            Line::new("cracked, q = 3 mm", PALETTE[4], trace(&c, a, b, t0)),
        ],
        spans: contact_spans(&c, &t, a, b, t0),
        legend_lower: true,
        ..Default::default()
    };
    let fig10 = Figure {
        name: "fig10_acceleration".into(),
        title: "Figure 10: acceleration at the driving shaft's right journal (x), 1000 rpm".into(),
        caption: format!(
            "Acceleration of the healthy (a) and cracked (b, q = 3 mm, ν = 45°, ψ = 35°) gear over three driven-gear revolutions ({:.4} s apart), and (c) the cracked tooth's mesh enlarged with the double-tooth contact shaded.",
            1.0 / t.driven_hz
        ),
        height: 900,
        panels: vec![
            panel("(a) healthy gear", &h, PALETTE[0]),
            panel("(b) cracked gear, q = 3 mm", &c, PALETTE[4]),
            zoomed,
        ],
    };
    let f_max = 0.45 * h.fs;
    let harmonics: Vec<VLine> = (1..)
        .map(|k| k as f64 * t.mesh_hz)
        .take_while(|f| *f <= f_max)
        .map(|x| VLine {
            x,
            colour: PALETTE[2],
            dashed: false,
        })
        .collect();
    let (lo, hi) = (t.mesh_hz - 6.5 * t.driven_hz, t.mesh_hz + 6.5 * t.driven_hz);
    let sidebands: Vec<VLine> = (-6..=6)
        .filter(|k| *k != 0)
        .map(|k| VLine {
            x: t.mesh_hz + k as f64 * t.driven_hz,
            colour: PALETTE[5],
            dashed: true,
        })
        .collect();
    let sh = spectrum(&h, f_max);
    let sc = spectrum(&c, f_max);
    let band = |s: &[(f64, f64)]| -> Vec<(f64, f64)> {
        s.iter()
            .copied()
            .filter(|p| p.0 >= lo && p.0 <= hi)
            .collect()
    };
    let fig11 = Figure {
        name: "fig11_spectrum".into(),
        title: "Figure 11: amplitude spectra of the acceleration, healthy and cracked".into(),
        caption: format!(
            "Amplitude spectra (Hann window, {revolutions:.0} driven-gear revolutions) up to 0.45·fs = {f_max:.0} Hz with the mesh harmonics k·f_e marked (f_e = {:.2} Hz); below, around f_e with the sidebands f_e ± k·f2 (f2 = {:.2} Hz) dashed. The output rate of 10 kHz bounds the band: the paper's harmonics above 4.5 kHz are outside it.",
            t.mesh_hz, t.driven_hz
        ),
        height: 820,
        panels: vec![
            Panel {
                title: Some("(a) to 0.45·fs, mesh harmonics marked".into()),
                x_label: "frequency (Hz)".into(),
                y_label: "amplitude (m/s²)".into(),
                lines: vec![
                    Line::new("healthy", PALETTE[0], sh.clone()).thin(),
                    Line::new("cracked, q = 3 mm", PALETTE[4], sc.clone()).thin(),
                ],
                vlines: harmonics,
                ..Default::default()
            },
            Panel {
                title: Some("(b) around f_e: sidebands at f_e ± k·f2 dashed".into()),
                x_label: "frequency (Hz)".into(),
                y_label: "amplitude (dB re 1 m/s²)".into(),
                x_range: Some((lo, hi)),
                lines: vec![
                    Line::new("healthy", PALETTE[0], db(&band(&sh))).dashed(),
                    Line::new("cracked, q = 3 mm", PALETTE[4], db(&band(&sc))),
                ],
                vlines: sidebands,
                ..Default::default()
            },
        ],
    };
    Ok([fig10, fig11])
}

/// RMS and kurtosis of original and residual signal at one grid point.
#[derive(Debug, Clone, Copy)]
pub struct IndicatorPoint {
    pub x: f64,
    pub rms: f64,
    pub kurtosis: f64,
    pub residual_rms: f64,
    pub residual_kurtosis: f64,
}

/// The waveform/spectrum figure of a sweep's lettered cases and the indicator figure
/// over its grid, with the indicator values.
pub fn sweep(
    gb: &Gearbox,
    sw: &Sweep,
    revolutions: f64,
) -> Result<(Figure, Figure, Vec<IndicatorPoint>), ReportError> {
    let (healthy, t) = simulate(gb, None, revolutions)?;
    let (a, b, t0) = zoom(&healthy, &t);
    let (lo, hi) = (t.mesh_hz - 6.5 * t.driven_hz, t.mesh_hz + 6.5 * t.driven_hz);
    let mut waves = Vec::new();
    let mut spectra = Vec::new();
    for c in &sw.cases {
        let r = match &c.crack {
            None => healthy.clone(),
            Some(k) => simulate(gb, Some(k), revolutions)?.0,
        };
        let colour = case_colour(&c.label);
        let mut w = Line::new(c.legend.clone(), colour, trace(&r, a, b, t0)).thin();
        if c.crack.is_none() {
            w = w.dashed();
        }
        waves.push(w);
        let s: Vec<(f64, f64)> = spectrum(&r, hi).into_iter().filter(|p| p.0 >= lo).collect();
        spectra.push(
            Line::new(c.legend.clone(), colour, db(&s))
                .thin()
                .unlabelled(),
        );
    }
    let n = sw.cases.len();
    let fig = Figure {
        name: format!("fig{}_response_{}", sw.waveform_figure, sw.key),
        title: format!(
            "Figure {}: acceleration under the crack {} cases",
            sw.waveform_figure, sw.key
        ),
        caption: format!(
            "The {n} lettered {} cases of Table {}: (a) the cracked tooth's mesh enlarged, double-tooth contact shaded; (b) amplitude spectra around f_e = {:.2} Hz, sidebands f_e ± k·f2 dashed.",
            sw.key, sw.tables.0, t.mesh_hz
        ),
        height: 820,
        panels: vec![
            Panel {
                title: Some("(a) time domain, the cracked tooth's mesh".into()),
                x_label: "time from the cracked tooth's entry into mesh (ms)".into(),
                y_label: "acceleration (m/s²)".into(),
                lines: waves,
                spans: contact_spans(&healthy, &t, a, b, t0),
                legend_lower: true,
                ..Default::default()
            },
            Panel {
                title: Some("(b) amplitude spectra around f_e, sidebands f_e ± k·f2 dashed".into()),
                x_label: "frequency (Hz)".into(),
                y_label: "amplitude (dB re 1 m/s²)".into(),
                x_range: Some((lo, hi)),
                lines: spectra,
                vlines: (-6..=6)
                    .filter(|k| *k != 0)
                    .map(|k| VLine {
                        x: t.mesh_hz + k as f64 * t.driven_hz,
                        colour: PALETTE[5],
                        dashed: true,
                    })
                    .collect(),
                ..Default::default()
            },
        ],
    };
    // Indicators over the grid, whole revolutions of the same records' length.
    let mut pts = Vec::new();
    for (x, crack) in &sw.grid {
        let r = match crack {
            None => healthy.clone(),
            Some(k) => simulate(gb, Some(k), revolutions)?.0,
        };
        let res: Vec<f64> = r.x.iter().zip(&healthy.x).map(|(a, b)| a - b).collect();
        pts.push(IndicatorPoint {
            x: *x,
            rms: rms(&r.x),
            kurtosis: kurtosis(&r.x),
            residual_rms: rms(&res),
            residual_kurtosis: if crack.is_some() {
                kurtosis(&res)
            } else {
                f64::NAN
            },
        });
    }
    let ind = indicator_figure(sw, &pts, rms(&healthy.x), kurtosis(&healthy.x));
    Ok((fig, ind, pts))
}

/// Figures 15, 18, 21, 24: eq. (32) for the original signal; the residual's values
/// relative to the sweep's last case (= 100 %), as the paper normalises them.
fn indicator_figure(sw: &Sweep, pts: &[IndicatorPoint], h_rms: f64, h_kurt: f64) -> Figure {
    let last = pts.last().copied();
    let rel = |v: f64, of: f64| v / of * 100.0;
    let cracked: Vec<&IndicatorPoint> = pts
        .iter()
        .filter(|p| p.residual_kurtosis.is_finite())
        .collect();
    let ref_name = match sw.param {
        Param::Depth => "the deepest crack (60 %)",
        Param::Width => "120 % of the width",
        Param::Position => "ψ = 65°",
        Param::Direction => "ν = 90°",
    };
    let l = last.unwrap_or(IndicatorPoint {
        x: 0.0,
        rms: f64::NAN,
        kurtosis: f64::NAN,
        residual_rms: f64::NAN,
        residual_kurtosis: f64::NAN,
    });
    let xr = pts
        .first()
        .zip(pts.last())
        .map(|(a, b)| (a.x, b.x))
        .filter(|r| r.1 > r.0);
    Figure {
        name: format!("fig{}_indicators_{}", sw.indicator_figure, sw.key),
        title: format!(
            "Figure {}: RMS and kurtosis against the crack {}",
            sw.indicator_figure, sw.key
        ),
        caption: format!(
            "(a) Original signal: relative change of RMS and kurtosis against the healthy gear (eq. 32). (b) Residual signal (cracked minus the healthy model's response): RMS and kurtosis relative to {ref_name} = 100 %. {} points over the sweep.",
            pts.len()
        ),
        height: 760,
        panels: vec![
            Panel {
                title: Some("(a) original signal, change vs healthy (eq. 32)".into()),
                x_label: sw.axis.into(),
                y_label: "relative change (%)".into(),
                x_range: xr,
                lines: vec![
                    Line::new(
                        "RMS",
                        PALETTE[1],
                        pts.iter()
                            .map(|p| (p.x, relative_change_pct(p.rms, h_rms)))
                            .collect(),
                    ),
                    Line::new(
                        "kurtosis",
                        PALETTE[4],
                        pts.iter()
                            .map(|p| (p.x, relative_change_pct(p.kurtosis, h_kurt)))
                            .collect(),
                    )
                    .dashed(),
                ],
                legend_left: true,
                ..Default::default()
            },
            Panel {
                title: Some(format!("(b) residual signal, relative to {ref_name}")),
                x_label: sw.axis.into(),
                y_label: "relative value (%)".into(),
                x_range: xr,
                lines: vec![
                    Line::new(
                        "residual RMS",
                        PALETTE[1],
                        cracked
                            .iter()
                            .map(|p| (p.x, rel(p.residual_rms, l.residual_rms)))
                            .collect(),
                    ),
                    Line::new(
                        "residual kurtosis",
                        PALETTE[4],
                        cracked
                            .iter()
                            .map(|p| (p.x, rel(p.residual_kurtosis, l.residual_kurtosis)))
                            .collect(),
                    )
                    .dashed(),
                ],
                legend_left: true,
                legend_lower: sw.param != Param::Position,
                ..Default::default()
            },
        ],
    }
}

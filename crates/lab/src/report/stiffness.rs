//! The report's stiffness section: Figure 3's improved vs traditional curves on the
//! Table 1 pairs, the configured healthy pair with its contact zones, the TVMS of every
//! lettered case of the four sweeps (Figures 13, 16, 19, 22), and mean stiffness against
//! each swept parameter with the paper's IM and FEM values (Tables 3-10).

use super::error::ReportError;
use super::paper::{PaperTables, ValidationPair};
use super::plot::{Figure, Line, Marker, PALETTE, Panel, Points, Span, case_colour};
use super::sweeps::Sweep;
use gearwatch_model::gear::{CrackSpec, GearGeometry, GearPair, MeshStiffness, Method};

/// Stiffness in the figures' unit (1e8 N/m).
const UNIT: f64 = 1e-8;
/// Curve resolution: samples per mesh period.
const SAMPLES: usize = 240;

/// One row of the comparison table: a lettered case, ours beside the paper's.
#[derive(Debug, Clone)]
pub struct MeanRow {
    pub sweep: &'static str,
    pub tables: (u32, u32),
    pub case: String,
    pub legend: String,
    pub ours_mean_1e8: f64,
    pub ours_reduction_pct: f64,
    pub im_mean_1e8: Option<f64>,
    pub im_reduction_pct: Option<f64>,
    pub fem_mean_1e8: Option<f64>,
    pub fem_reduction_pct: Option<f64>,
}

/// The curve of `table` over `periods` mesh periods from the cracked tooth's entry,
/// as (pinion angle in degrees, stiffness in 1e8 N/m).
fn curve(table: &MeshStiffness, periods: usize) -> Vec<(f64, f64)> {
    let t = table.mesh_period();
    let n = SAMPLES * periods;
    (0..=n)
        .map(|i| {
            let a = t * periods as f64 * i as f64 / n as f64;
            (a.to_degrees(), table.at(a) * UNIT)
        })
        .collect()
}

fn table1_gear(p: &ValidationPair, teeth: u32) -> GearGeometry {
    GearGeometry {
        teeth,
        module: p.module_mm * 1e-3,
        pressure_angle: 20f64.to_radians(),
        addendum_coef: 1.0,
        clearance_coef: 0.25,
        face_width: p.face_width_mm * 1e-3,
        bore_radius: p.hub_bore_radius_mm * 1e-3,
        youngs_modulus: 206e9,
        poisson: 0.3,
    }
}

/// Figure 3: IM against TM for each Table 1 pair, two mesh periods.
pub fn figure3(paper: &PaperTables) -> Result<Figure, ReportError> {
    let mut panels = Vec::new();
    for p in &paper.validation_pairs {
        let g1 = table1_gear(p, p.teeth[0]);
        let g2 = table1_gear(p, p.teeth[1]);
        let mut lines = Vec::new();
        let mut means = Vec::new();
        for (m, colour) in [
            (Method::Improved, PALETTE[1]),
            (Method::Traditional, PALETTE[4]),
        ] {
            let pair = GearPair::new(&g1, &g2, m)?;
            let t = MeshStiffness::build(&pair, None, 1)?;
            means.push(t.healthy_mean());
            let name = match m {
                Method::Improved => "IM: cantilever on the root circle",
                Method::Traditional => "TM: cantilever on the base circle",
            };
            let mut l = Line::new(name, colour, curve(&t, 2));
            if m == Method::Traditional {
                l = l.dashed();
            }
            lines.push(l);
        }
        panels.push(Panel {
            title: Some(format!(
                "{} teeth, module {} mm, bore {} mm: TM mean {:+.1} % of IM",
                p.teeth[0],
                p.module_mm,
                p.hub_bore_radius_mm,
                (means[1] / means[0] - 1.0) * 100.0
            )),
            x_label: "pinion rotation (deg)".into(),
            y_label: "mesh stiffness (1e8 N/m)".into(),
            lines,
            legend_lower: true,
            ..Default::default()
        });
    }
    Ok(Figure {
        name: "fig03_tvms_table1_pairs".into(),
        title: "Figure 3: healthy TVMS, improved vs traditional model (Table 1 pairs)".into(),
        caption: "Healthy mesh stiffness of the Table 1 pairs over two mesh periods: the improved model (tooth on the root circle with the trochoidal fillet) against the traditional one (tooth on the base circle).".into(),
        height: 720,
        panels,
    })
}

/// The healthy pair over two mesh periods with the double- and single-contact
/// zones shaded.
pub fn healthy_pair(pair: &GearPair, slices: usize) -> Result<Figure, ReportError> {
    let t = MeshStiffness::build(pair, None, slices)?;
    let period = pair.mesh_period.to_degrees();
    let double = (pair.contact_ratio - 1.0) * period;
    let mut spans = Vec::new();
    for k in 0..2 {
        let a = k as f64 * period;
        spans.push(Span {
            x0: a,
            x1: a + double,
            colour: PALETTE[1],
            opacity: 0.15,
            label: Some("two pairs in contact".into()),
            inline: false,
        });
        spans.push(Span {
            x0: a + double,
            x1: a + period,
            colour: PALETTE[2],
            opacity: 0.15,
            label: Some("one pair in contact".into()),
            inline: false,
        });
    }
    let xy = curve(&t, 2);
    let lo = xy.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = xy.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    Ok(Figure {
        name: "tvms_healthy_pair".into(),
        title: format!(
            "Healthy TVMS of the {}/{} pair (contact ratio {:.3})",
            pair.pinion.geom.teeth,
            pair.gear.geom.teeth,
            pair.contact_ratio
        ),
        caption: "Healthy mesh stiffness of the configured pair over two mesh periods from a pair's entry, with the double- and single-contact zones shaded.".into(),
        height: 460,
        panels: vec![Panel {
            x_label: "pinion rotation (deg)".into(),
            y_label: "mesh stiffness (1e8 N/m)".into(),
            y_range: Some((lo - 0.35 * (hi - lo), hi + 0.35 * (hi - lo))),
            lines: vec![Line::new("improved model", PALETTE[0], xy)],
            spans,
            legend_lower: true,
            ..Default::default()
        }],
    })
}

/// The TVMS of every lettered case of a sweep over the tables' two-period window.
pub fn sweep_tvms(sweep: &Sweep, pair: &GearPair, slices: usize) -> Result<Figure, ReportError> {
    let mut lines = Vec::new();
    for c in &sweep.cases {
        let t = MeshStiffness::build(pair, c.crack.as_ref(), slices)?;
        let mut l = Line::new(c.legend.clone(), case_colour(&c.label), curve(&t, 2));
        if c.crack.is_none() {
            l = l.dashed();
        }
        lines.push(l);
    }
    Ok(Figure {
        name: format!("fig{}_tvms_{}", sweep.tvms_figure, sweep.key),
        title: format!(
            "Figure {}: TVMS under the crack {} cases of Table {}",
            sweep.tvms_figure, sweep.key, sweep.tables.0
        ),
        caption: format!(
            "Mesh stiffness over two mesh periods from the cracked tooth's entry into mesh, for the lettered {} cases of Table {} (improved model).",
            sweep.key, sweep.tables.0
        ),
        height: 480,
        panels: vec![Panel {
            x_label: "pinion rotation from the cracked tooth's entry (deg)".into(),
            y_label: "mesh stiffness (1e8 N/m)".into(),
            lines,
            legend_lower: true,
            ..Default::default()
        }],
    })
}

/// Window mean (N/m) with an optional crack.
fn mean(pair: &GearPair, crack: Option<&CrackSpec>, slices: usize) -> Result<f64, ReportError> {
    Ok(MeshStiffness::build(pair, crack, slices)?.window_mean())
}

/// Mean stiffness and its reduction against the parameter: our curve over the grid,
/// our lettered cases, and the paper's IM and FEM values; and the table rows.
pub fn sweep_means(
    sweep: &Sweep,
    paper: &PaperTables,
    pair: &GearPair,
    slices: usize,
) -> Result<(Figure, Vec<MeanRow>), ReportError> {
    let healthy = mean(pair, None, slices)?;
    let mut grid = Vec::new();
    for (x, c) in &sweep.grid {
        grid.push((*x, mean(pair, c.as_ref(), slices)?));
    }
    let red = |k: f64| (k / healthy - 1.0) * 100.0;
    let mut rows = Vec::new();
    let (mut ours, mut im, mut fem) = (Vec::new(), Vec::new(), Vec::new());
    let (mut ours_r, mut im_r, mut fem_r) = (Vec::new(), Vec::new(), Vec::new());
    for c in &sweep.cases {
        let k = mean(pair, c.crack.as_ref(), slices)?;
        let p = c.paper.as_ref();
        let fem_mean = p.and_then(|p| {
            p.fem_mean_1e8.or(p
                .fem_reduction_pct
                .map(|r| paper.healthy_fem_1e8 * (1.0 + r / 100.0)))
        });
        rows.push(MeanRow {
            sweep: sweep.key,
            tables: sweep.tables,
            case: c.label.clone(),
            legend: c.legend.clone(),
            ours_mean_1e8: k * UNIT,
            ours_reduction_pct: red(k),
            im_mean_1e8: p.and_then(|p| p.im_mean_1e8),
            im_reduction_pct: p.map(|p| p.im_reduction_pct),
            fem_mean_1e8: p.and_then(|p| p.fem_mean_1e8),
            fem_reduction_pct: p.and_then(|p| p.fem_reduction_pct),
        });
        if let Some(x) = c.x {
            ours.push((x, k * UNIT));
            ours_r.push((x, red(k)));
            if let Some(p) = p {
                im.push((x, p.im_mean_1e8.unwrap_or(f64::NAN)));
                im_r.push((x, p.im_reduction_pct));
                fem.push((x, fem_mean.unwrap_or(f64::NAN)));
                fem_r.push((
                    x,
                    p.fem_reduction_pct
                        .unwrap_or(if c.crack.is_none() { 0.0 } else { f64::NAN }),
                ));
            }
        }
    }
    let set = |label: &str, colour, marker, xy| Points {
        label: label.into(),
        colour,
        marker,
        xy,
    };
    let panel = |y: &str, line: Vec<(f64, f64)>, o, i, f| Panel {
        x_label: sweep.axis.into(),
        y_label: y.into(),
        lines: vec![Line::new("ours, improved model", PALETTE[1], line)],
        points: vec![
            set("ours at the table's cases", PALETTE[1], Marker::Circle, o),
            set("paper, IM", PALETTE[4], Marker::Triangle, i),
            set("paper, FEM", PALETTE[3], Marker::Cross, f),
        ],
        legend_lower: sweep.key != "position",
        ..Default::default()
    };
    let grid_r: Vec<(f64, f64)> = grid.iter().map(|&(x, k)| (x, red(k))).collect();
    let grid_k: Vec<(f64, f64)> = grid.iter().map(|&(x, k)| (x, k * UNIT)).collect();
    let figure = Figure {
        name: format!("mean_tvms_{}", sweep.key),
        title: format!(
            "Mean TVMS vs crack {} (Tables {} and {})",
            sweep.key, sweep.tables.0, sweep.tables.1
        ),
        caption: format!(
            "Mean stiffness over the tables' window against the crack {}: our curve and cases beside the paper's IM and FEM values{}; below, the reduction relative to the healthy pair.",
            sweep.key,
            if sweep.key == "direction" {
                " (Table 10 gives FEM reductions only: its means are the FEM healthy mean times the reduction)"
            } else {
                ""
            }
        ),
        height: 720,
        panels: vec![
            panel("mean stiffness (1e8 N/m)", grid_k, ours, im, fem),
            panel("reduction vs healthy (%)", grid_r, ours_r, im_r, fem_r),
        ],
    };
    Ok((figure, rows))
}

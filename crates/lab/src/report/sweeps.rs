//! The paper's four crack sweeps (Tables 3/4 depth, 5/6 width, 7/8 position, 9/10
//! direction) as the report runs them: the lettered cases of the tables with the paper's
//! values, and a denser grid of the same parameter for the curves of mean stiffness and
//! of the indicators. Cracks are built in SI from the tables' mm and degrees here.
//!
//! On another gear than the paper's the same sweeps run scaled to its tooth ([`Scale`]):
//! depths (and the other sweeps' 3 mm) in proportion to the crack's path across the
//! tooth (q1_max at ν 45°, ψ 35°), widths in proportion to the face; angles as they are.
//! The paper's values are then not beside them (they belong to its gear).

use super::paper::{PaperCase, PaperTables};
use gearwatch_model::gear::CrackSpec;

/// ν and ψ of the paper's base case (Section 4), degrees.
const NU_DEG: f64 = 45.0;
const PSI_DEG: f64 = 35.0;
/// Depth of the width, position and direction sweeps (mm).
const Q0_MM: f64 = 3.0;

/// How the paper's cases map onto the gear the report runs on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    /// Depths (mm) multiply by this: the gear's q1_max over the paper gear's.
    pub depth: f64,
    /// The gear's face width (mm): the width sweep's 100 %.
    pub face_mm: f64,
    /// The gear is the paper's: its rows stand beside ours.
    pub paper: bool,
}

impl Scale {
    /// The paper's gear.
    pub const PAPER: Scale = Scale {
        depth: 1.0,
        face_mm: FACE_MM,
        paper: true,
    };
}

/// Which parameter a sweep varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Param {
    Depth,
    Width,
    Position,
    Direction,
}

/// One lettered case of a table.
#[derive(Debug, Clone)]
pub struct Case {
    /// The table's letter (A = healthy).
    pub label: String,
    /// The swept parameter in the sweep's axis unit (`None`: healthy without a value).
    pub x: Option<f64>,
    /// What the case is, for legends: "B: q = 1.28 mm".
    pub legend: String,
    pub crack: Option<CrackSpec>,
    /// The paper's row (`None` for the healthy row Table 9 does not print).
    pub paper: Option<PaperCase>,
}

/// A sweep: its tables, its axis, its lettered cases and a dense grid.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub param: Param,
    /// Short name used in file names: depth, width, position, direction.
    pub key: &'static str,
    /// The paper's TVMS table and mean table, and the figure numbers.
    pub tables: (u32, u32),
    pub tvms_figure: u32,
    pub waveform_figure: u32,
    pub indicator_figure: u32,
    /// Axis label of the parameter.
    pub axis: &'static str,
    pub cases: Vec<Case>,
    /// (x, crack) for the curves, the healthy end included where it has an x.
    pub grid: Vec<(f64, Option<CrackSpec>)>,
}

/// A lettered case from the paper's row (the row kept only on the paper's gear).
fn case(p: &PaperCase, x: f64, legend: String, crack: Option<CrackSpec>, s: &Scale) -> Case {
    Case {
        label: p.case.clone(),
        x: Some(x),
        legend: format!("{}: {legend}", p.case),
        crack,
        paper: s.paper.then(|| p.clone()),
    }
}

fn uniform(q_mm: f64, nu_deg: f64, psi_deg: f64) -> Option<CrackSpec> {
    (q_mm > 0.0).then(|| CrackSpec::uniform(q_mm * 1e-3, nu_deg.to_radians(), psi_deg.to_radians()))
}

/// The Table 5 crack: depth `q0_mm` at the loaded end, falling parabolically to `end_mm`
/// at `width_mm` along the face (width 0: healthy).
fn width_crack(width_mm: f64, end_mm: f64, q0_mm: f64) -> Option<CrackSpec> {
    (width_mm > 0.0).then(|| CrackSpec {
        width: Some(width_mm * 1e-3),
        end_depth: Some(end_mm * 1e-3),
        ..CrackSpec::uniform(q0_mm * 1e-3, NU_DEG.to_radians(), PSI_DEG.to_radians())
    })
}

/// Width of the face (mm) of the paper's pair, for the width sweep's percentages.
const FACE_MM: f64 = 20.0;

/// The four sweeps on the gear `s` describes; `dense` points per grid (at least the
/// lettered cases).
pub fn sweeps(paper: &PaperTables, dense: usize, s: &Scale) -> Vec<Sweep> {
    let q0 = Q0_MM * s.depth;
    let face = s.face_mm;
    let n = dense.max(2);
    let lin = |a: f64, b: f64| -> Vec<f64> {
        (0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect()
    };
    let healthy_case = |p: Option<&PaperCase>| Case {
        label: "A".into(),
        x: None,
        legend: "A: healthy".into(),
        crack: None,
        paper: p.cloned(),
    };
    let depth = Sweep {
        param: Param::Depth,
        key: "depth",
        tables: (3, 4),
        tvms_figure: 13,
        waveform_figure: 14,
        indicator_figure: 15,
        axis: "crack depth q (mm)",
        cases: paper
            .depth
            .iter()
            .map(|c| {
                let q = c.value.unwrap_or(0.0) * s.depth;
                let legend = if q > 0.0 {
                    format!("q = {q:.2} mm")
                } else {
                    "healthy".into()
                };
                case(c, q, legend, uniform(q, NU_DEG, PSI_DEG), s)
            })
            .collect(),
        grid: lin(0.0, 3.85 * s.depth)
            .into_iter()
            .map(|q| (q, uniform(q, NU_DEG, PSI_DEG)))
            .collect(),
    };
    let width_pct = |w: f64, e: f64| {
        if e > 0.0 { 120.0 } else { w / face * 100.0 }
    };
    let mut wgrid: Vec<(f64, Option<CrackSpec>)> = lin(0.0, face)
        .into_iter()
        .map(|w| (width_pct(w, 0.0), width_crack(w, 0.0, q0)))
        .collect();
    wgrid.push((120.0, width_crack(face, q0, q0)));
    let width = Sweep {
        param: Param::Width,
        key: "width",
        tables: (5, 6),
        tvms_figure: 16,
        waveform_figure: 17,
        indicator_figure: 18,
        axis: "crack width L_c / L (%; 120 % = through the width, q_e = q_0)",
        cases: paper
            .width
            .iter()
            .map(|c| {
                // The paper's widths are of its 20 mm face.
                let w = c.value.unwrap_or(0.0) * face / FACE_MM;
                let e = c.end_depth_mm.unwrap_or(0.0) * s.depth;
                let pct = width_pct(w, e);
                let legend = if w > 0.0 {
                    format!("{pct:.0} % of the width")
                } else {
                    "healthy".into()
                };
                case(c, pct, legend, width_crack(w, e, q0), s)
            })
            .collect(),
        grid: wgrid,
    };
    let position = Sweep {
        param: Param::Position,
        key: "position",
        tables: (7, 8),
        tvms_figure: 19,
        waveform_figure: 20,
        indicator_figure: 21,
        axis: "crack initial position ψ (deg)",
        cases: paper
            .position
            .iter()
            .map(|c| match c.value {
                None => healthy_case(s.paper.then_some(c)),
                Some(psi) => case(
                    c,
                    psi,
                    format!("ψ = {psi:.0}°"),
                    uniform(q0, NU_DEG, psi),
                    s,
                ),
            })
            .collect(),
        grid: lin(25.0, 65.0)
            .into_iter()
            .map(|p| (p, uniform(q0, NU_DEG, p)))
            .collect(),
    };
    let mut dcases = vec![healthy_case(None)];
    dcases.extend(paper.direction.iter().map(|c| {
        let nu = c.value.unwrap_or(0.0);
        case(c, nu, format!("ν = {nu:.0}°"), uniform(q0, nu, PSI_DEG), s)
    }));
    let direction = Sweep {
        param: Param::Direction,
        key: "direction",
        tables: (9, 10),
        tvms_figure: 22,
        waveform_figure: 23,
        indicator_figure: 24,
        axis: "crack propagation direction ν (deg)",
        cases: dcases,
        grid: lin(0.0, 90.0)
            .into_iter()
            .map(|nu| (nu, uniform(q0, nu, PSI_DEG)))
            .collect(),
    };
    vec![depth, width, position, direction]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_table_case_is_a_case_and_grids_span_the_tables() {
        let p = PaperTables::embedded().unwrap();
        let s = sweeps(&p, 7, &Scale::PAPER);
        assert_eq!(
            s.iter().map(|s| s.cases.len()).collect::<Vec<_>>(),
            [4, 5, 4, 7]
        );
        for sw in &s {
            assert!(sw.cases[0].crack.is_none(), "{}: case A is healthy", sw.key);
            assert!(sw.cases[1..].iter().all(|c| c.crack.is_some()));
            assert!(sw.grid.len() >= 7);
        }
        assert_eq!(s[1].grid.last().unwrap().0, 120.0);
    }
}

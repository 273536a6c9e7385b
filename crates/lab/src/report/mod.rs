//! `gearctl report`: the paper reproduced in pictures, from the library's own results.
//! Computes the counterparts of the paper's figures (stiffness, responses, indicators),
//! the detector's timeline over crack growth and the detection-quality table, draws each
//! as SVG and writes `report.md` with the figures and the tables beside the paper's
//! values.
//!
//! - [`paper`]: the paper's numbers, embedded.
//! - [`sweeps`]: the four crack sweeps (cases and grids).
//! - [`plot`]: figure descriptions and their SVG drawing (the only plotters user).
//! - [`stiffness`], [`response`], [`timeline`]: the figures of each section.
//! - `markdown`: report.md.

mod contents;
mod error;
mod markdown;
pub mod paper;
pub mod plot;
pub mod response;
pub mod stiffness;
pub mod sweeps;
pub mod timeline;

use contents::Contents;
pub use contents::Effort;
pub use error::ReportError;

use crate::evaluate::evaluate;
use gearwatch_config::{Config, Which};
use gearwatch_model::gear::{GearPair, MeshStiffness};
use gearwatch_model::rotor::{RotorModel, coupled_frequencies};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What the report wrote.
#[derive(Debug, Clone)]
pub struct Written {
    pub report: PathBuf,
    pub figures: Vec<String>,
    pub seconds: f64,
}

/// How the paper's cases map onto the configured gear pair: itself on the paper's gear
/// (the embedded default's geometry), else depths in proportion to the driven tooth's
/// q1_max at the sweeps' ν 45°, ψ 35° and widths to its face.
fn scale_for(cfg: &Config) -> Result<sweeps::Scale, ReportError> {
    let paper_cfg = Config::embedded();
    let same = [Which::Driving, Which::Driven]
        .iter()
        .all(|w| cfg.gear_geometry(*w) == paper_cfg.gear_geometry(*w));
    if same {
        return Ok(sweeps::Scale::PAPER);
    }
    let q1 = |c: &Config| -> Result<f64, ReportError> {
        let pair = GearPair::new(
            &c.gear_geometry(Which::Driving),
            &c.gear_geometry(Which::Driven),
            c.stiffness.method,
        )?;
        Ok(gearwatch_model::gear::crack::q1_max(
            &pair.gear,
            45f64.to_radians(),
            35f64.to_radians(),
        ))
    };
    Ok(sweeps::Scale {
        depth: q1(cfg)? / q1(&paper_cfg)?,
        face_mm: cfg.gear_geometry(Which::Driven).face_width * 1e3,
        paper: false,
    })
}

/// Computes every figure and table and writes them under `out`. `progress(done, total,
/// what)` is called before each step.
pub fn generate(
    cfg: &Config,
    out: &Path,
    quick: bool,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<Written, ReportError> {
    let t0 = Instant::now();
    let effort = if quick {
        Effort::quick()
    } else {
        Effort::full()
    };
    std::fs::create_dir_all(out).map_err(|source| ReportError::Io {
        path: out.display().to_string(),
        source,
    })?;
    let paper = paper::PaperTables::embedded().map_err(ReportError::Paper)?;
    let scale = scale_for(cfg)?;
    let sweeps = sweeps::sweeps(&paper, effort.grid, &scale);
    let total = 6 + 2 * sweeps.len();
    let mut step = 0;
    let mut next = |what: &str| {
        progress(step, total, what);
        step += 1;
    };
    let gb = cfg.gearbox();
    let pair = GearPair::with_grid(
        &cfg.gear_geometry(Which::Driving),
        &cfg.gear_geometry(Which::Driven),
        cfg.stiffness.method,
        cfg.stiffness.contact_grid_nodes,
    )?;
    let slices = cfg.stiffness.width_slices;
    let mut figures = Vec::new();
    next("mesh stiffness: Figure 3 and the healthy pair");
    figures.push(stiffness::figure3(&paper)?);
    figures.push(stiffness::healthy_pair(&pair, slices)?);
    let mut means = Vec::new();
    for sw in &sweeps {
        next(&format!(
            "mesh stiffness: crack {} (Tables {} and {})",
            sw.key, sw.tables.0, sw.tables.1
        ));
        figures.push(stiffness::sweep_tvms(sw, &pair, slices)?);
        let (f, rows) = stiffness::sweep_means(sw, &paper, &pair, slices)?;
        figures.push(f);
        means.extend(rows);
    }
    next("natural frequencies");
    let k = MeshStiffness::build(&pair, None, 1)?.healthy_mean();
    let model = RotorModel::new(&gb, cfg.operating.load_torque_nm, None);
    let omega = cfg.operating.speed_rpm * std::f64::consts::TAU / 60.0;
    let frequencies_hz: Vec<f64> = coupled_frequencies(&model, k, omega)?
        .into_iter()
        .take(10)
        .collect();
    next("vibration: Figures 10 and 11");
    figures.extend(response::base_case(&gb, effort.revolutions.max(3.0))?);
    let mut indicators = Vec::new();
    for sw in &sweeps {
        next(&format!("vibration and indicators: crack {}", sw.key));
        let (w, i, pts) = response::sweep(&gb, sw, effort.revolutions)?;
        figures.push(w);
        figures.push(i);
        indicators.push((sw.key, sw.axis, pts));
    }
    next("detector timeline over crack growth");
    let tl = timeline::offline_growth(cfg, effort.timeline.0, effort.timeline.1, scale.depth)?;
    let growth = (
        timeline::GROWTH_MM[0] * scale.depth,
        timeline::GROWTH_MM[timeline::GROWTH_MM.len() - 1] * scale.depth,
    );
    figures.push(timeline::figure(
        &tl,
        "detector_timeline",
        &format!(
            "Detector timeline: healthy running, then crack growth {:.2} to {:.2} mm",
            growth.0, growth.1
        ),
        "The detector's sequential evidence per revolution against its threshold (a; set for one false alarm per machine-year), its state (b), and its depth estimate with the range against the true depth (c), offline on the default plant with 20 dB noise; the crack grows on the driven gear at ν = 45°, ψ = 35°.",
    )?);
    next("detection quality (gearctl evaluate)");
    let evaluation = evaluate(cfg, &effort.evaluate, &mut |_| {})?;
    next("drawing the figures and writing report.md");
    let mut files = Vec::new();
    for f in &figures {
        files.push(f.write_svg(out)?);
    }
    let contents = Contents {
        quick,
        figures,
        means,
        paper,
        frequencies_hz,
        mean_mesh_stiffness: k,
        indicators,
        timeline: tl,
        evaluation,
        contact_ratio: pair.contact_ratio,
        scale,
    };
    let text = markdown::render(&contents, &effort, t0.elapsed().as_secs_f64());
    let report = out.join("report.md");
    std::fs::write(&report, text).map_err(|source| ReportError::Io {
        path: report.display().to_string(),
        source,
    })?;
    Ok(Written {
        report,
        figures: files,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

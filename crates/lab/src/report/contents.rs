//! What the report computes and shows: the effort of a run ([`Effort`], quick or full)
//! and everything report.md shows ([`Contents`]). Its own file so that the report's
//! steps (`mod.rs`) and its Markdown (`markdown.rs`) share it without importing each other.

use super::plot::Figure;
use super::{paper, response, stiffness, timeline};
use crate::evaluate::{Evaluation, Settings};

/// How much to compute.
#[derive(Debug, Clone)]
pub struct Effort {
    /// Points per sweep grid (mean stiffness and indicator curves).
    pub grid: usize,
    /// Driven-gear revolutions simulated per case (spectra and indicators).
    pub revolutions: f64,
    /// Timeline: healthy seconds, then seconds per growth step.
    pub timeline: (f64, f64),
    pub evaluate: Settings,
}

impl Effort {
    /// The full report (minutes here; the committed copy in docs/report).
    pub fn full() -> Self {
        Effort {
            grid: 16,
            revolutions: 8.0,
            timeline: (20.0, 8.0),
            evaluate: Settings::default(),
        }
    }

    /// Shorter simulations and fewer grid points (well under two minutes here).
    pub fn quick() -> Self {
        Effort {
            grid: 5,
            revolutions: 4.0,
            timeline: (10.0, 6.0),
            evaluate: Settings {
                hours: 0.02,
                revolutions: 100,
                ..Settings::default()
            },
        }
    }
}

/// Everything report.md shows.
pub(crate) struct Contents {
    pub quick: bool,
    pub figures: Vec<Figure>,
    pub means: Vec<stiffness::MeanRow>,
    pub paper: paper::PaperTables,
    pub frequencies_hz: Vec<f64>,
    pub mean_mesh_stiffness: f64,
    pub indicators: Vec<(&'static str, &'static str, Vec<response::IndicatorPoint>)>,
    pub timeline: timeline::Timeline,
    pub evaluation: Evaluation,
    pub contact_ratio: f64,
    /// How the paper's cases map onto this pair.
    pub scale: super::sweeps::Scale,
}

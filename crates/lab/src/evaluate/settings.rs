//! What an evaluation runs: the noise, the healthy hours, the crack depths and their
//! geometry ([`Settings`]). Its own file so that the evaluation (`mod.rs`) and the
//! two-load check (`cross_load.rs`) share it without importing each other.

use gearwatch_config::cli::{DEFAULT_DIRECTION_DEG, DEFAULT_POSITION_DEG};
use gearwatch_model::gear::CrackSpec;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Measurement noise SNR (dB, relative to the healthy RMS).
    pub snr_db: f64,
    /// Simulated hours of healthy running for the false-alarm rate (0 = skip).
    pub hours: f64,
    /// Crack depths (mm), each a case with its onset after 4 s.
    pub depths_mm: Vec<f64>,
    /// Revolutions each case runs after its onset.
    pub revolutions: usize,
    /// Noise seed (case i uses seed + 1 + i).
    pub seed: u64,
    /// Crack geometry of the cases: direction ν and position ψ (degrees), and for a
    /// crack across part of the face its width and end depth (mm; Tables 5-6).
    pub direction_deg: f64,
    pub position_deg: f64,
    pub crack_width_mm: Option<f64>,
    pub end_depth_mm: Option<f64>,
    /// With a value: also learn baselines at this multiple of the load, healthy and
    /// with each depth present from the start, and compare them as the daemon does
    /// (a crack present while learning; model judge only). None: skipped.
    pub cross_load_factor: Option<f64>,
}

impl Settings {
    /// The crack of depth `q_mm` with these settings' geometry (SI).
    pub fn crack(&self, q_mm: f64) -> CrackSpec {
        CrackSpec {
            width: self.crack_width_mm.map(|w| w * 1e-3),
            end_depth: self.end_depth_mm.map(|e| e * 1e-3),
            ..CrackSpec::uniform(
                q_mm * 1e-3,
                self.direction_deg.to_radians(),
                self.position_deg.to_radians(),
            )
        }
    }
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            snr_db: 20.0,
            hours: 1.0,
            depths_mm: vec![0.64, 1.28, 2.57, 3.85],
            revolutions: 150,
            seed: 11,
            direction_deg: DEFAULT_DIRECTION_DEG,
            position_deg: DEFAULT_POSITION_DEG,
            crack_width_mm: None,
            end_depth_mm: None,
            cross_load_factor: None,
        }
    }
}

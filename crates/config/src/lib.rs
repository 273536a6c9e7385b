//! The gearbox description: TOML → typed, validated configuration, with the paper's
//! gearbox embedded as the default.
//!
//! Keys carry their units (`face_width_mm`); conversion to SI happens here, in the
//! accessor methods that build the physics types. Unknown keys and wrong types are
//! rejected by serde; value checks (positive widths, at least 12 teeth, ...) follow. Every
//! error names the file, the dotted key and the reason.

//!
//! Files: `validate.rs` (value checks), `fleet.rs` (the optional `[fleet]` section),
//! `layers.rs` (the mapping onto the rotor layer's
//! `Gearbox` and the detector's offline setup), `tests.rs`.

pub mod cli;
pub mod fleet;
mod layers;
mod validate;

use gearwatch_model::gear::{GearGeometry, Method};
pub use gearwatch_model::rotor::spec::Rotation;
use serde::Deserialize;
use std::path::Path;

/// The paper's gearbox, compiled into every binary.
pub const DEFAULT_TOML: &str = include_str!("../../../config/gearbox.toml");
/// Name used for the embedded defaults in error messages.
pub const DEFAULT_SOURCE: &str = "<embedded config/gearbox.toml>";

/// A configuration error: where, which key, why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Read { file: String, reason: String },
    /// TOML syntax error.
    #[error("{file}: invalid TOML: {reason}")]
    Syntax { file: String, reason: String },
    /// A key is unknown, missing, or of the wrong type, or a value is out of range.
    #[error("{file}: key `{key}`: {reason}")]
    Key {
        file: String,
        key: String,
        reason: String,
    },
}

/// Whole-file configuration.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub machine: MachineConfig,
    pub gears: GearsConfig,
    pub stiffness: StiffnessConfig,
    pub shafts: ShaftsConfig,
    pub bearings: BearingConfig,
    pub operating: OperatingConfig,
    pub damping: DampingConfig,
    pub simulation: SimulationConfig,
    pub plant: PlantConfig,
    pub detector: gearwatch_detect::DetectorConfig,
    /// `[fleet]` (optional): Zenoh across hosts.
    #[serde(default)]
    pub fleet: fleet::FleetConfig,
    /// `[ipc]` (optional): this installation's iceoryx2 resources.
    #[serde(default)]
    pub ipc: IpcConfig,
}

/// `[ipc]`: which iceoryx2 resources this installation uses.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IpcConfig {
    /// iceoryx2's resource prefix (`global.prefix`): two installations on one host with
    /// different prefixes do not see each other. Overrides `GEARWATCH_IOX_PREFIX`; the
    /// daemons' `--iox-prefix` overrides it.
    pub prefix: Option<String>,
}

/// Longest machine name: it goes into iceoryx2 service names (`gearwatch/<m>/accel-event`
/// and the like), which have a length limit of their own.
pub const MACHINE_NAME_MAX: usize = 64;

/// Whether `m` can name a machine: 1 to [`MACHINE_NAME_MAX`] letters, digits, '-' or '_'.
/// The reason (quoting the name, shortened) when not.
pub fn check_machine_name(m: &str) -> Result<(), String> {
    let ok = m
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if m.is_empty() || !ok {
        let shown: String = m.chars().take(80).collect();
        return Err(format!("{shown:?}: use letters, digits, '-' or '_'"));
    }
    if m.len() > MACHINE_NAME_MAX {
        return Err(format!(
            "{:?}...: {} characters, at most {MACHINE_NAME_MAX}",
            &m[..16],
            m.len()
        ));
    }
    Ok(())
}

/// Whether `p` can be an iceoryx2 resource prefix (it starts every file name the
/// installation creates in /dev/shm and /tmp/iceoryx2): 1 to 64 letters, digits, '-',
/// '_' or '.'. The reason when not.
pub fn check_iox_prefix(p: &str) -> Result<(), String> {
    let ok_char = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.');
    if p.is_empty() || p.len() > 64 || !p.chars().all(ok_char) || p.starts_with('.') {
        return Err(format!(
            "{p:?}: not a valid iceoryx2 prefix (1 to 64 letters, digits, '-', '_' or '.', not starting with '.')"
        ));
    }
    Ok(())
}

/// `[damping]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DampingConfig {
    pub mesh_damping_ratio: f64,
    pub rayleigh_alpha_per_s: f64,
    pub rayleigh_beta_s: f64,
}

/// `[simulation]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimulationConfig {
    pub time_step_s: f64,
    pub output_rate_hz: f64,
    pub mode_cutoff_hz: f64,
    pub settle_s: f64,
    pub measurement_channel: String,
    /// Measurement noise of the simulator daemon (dB SNR vs the healthy RMS).
    pub noise_snr_db: f64,
}

/// `[plant]`: deviations of the simulated gearbox from the ideal model.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    pub seed: u64,
    pub runout_um: [f64; 2],
    pub pitch_error_um: [f64; 2],
    pub profile_error_um: [f64; 2],
    pub bearing_scatter_pct: f64,
    pub speed_fluctuation_pct: f64,
    pub speed_fluctuation_hz: f64,
    pub load_fluctuation_pct: f64,
    pub load_fluctuation_hz: f64,
    /// RMS scatter of each tooth's mesh stiffness (%); absent: 0 (files written before
    /// the key existed keep their plant).
    #[serde(default)]
    pub tooth_stiffness_scatter_pct: f64,
    /// RMS per tooth of the load-dependent profile deviation at
    /// `load_profile_reference_nm` (µm), per gear, in proportion to the load; absent:
    /// none.
    #[serde(default)]
    pub load_profile_error_um: [f64; 2],
    /// The load at which `load_profile_error_um` is given (N·m); absent: 50.
    #[serde(default = "fifty")]
    pub load_profile_reference_nm: f64,
}

fn fifty() -> f64 {
    50.0
}

/// `[machine]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MachineConfig {
    pub name: String,
}

/// `[gears]`: values common to both gears, and one table per gear.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GearsConfig {
    pub module_mm: f64,
    pub pressure_angle_deg: f64,
    pub addendum_coefficient: f64,
    pub tip_clearance_coefficient: f64,
    pub face_width_mm: f64,
    pub youngs_modulus_gpa: f64,
    pub poisson_ratio: f64,
    pub driving: GearConfig,
    pub driven: GearConfig,
}

/// `[gears.driving]`, `[gears.driven]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GearConfig {
    pub teeth: u32,
    pub bore_radius_mm: f64,
    pub mass_kg: f64,
    pub inertia_xy_kg_mm2: f64,
    pub inertia_z_kg_mm2: f64,
}

/// `[stiffness]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StiffnessConfig {
    pub method: Method,
    pub width_slices: usize,
    pub contact_grid_nodes: usize,
}

/// `[shafts]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShaftsConfig {
    pub youngs_modulus_gpa: f64,
    pub poisson_ratio: f64,
    pub density_kg_m3: f64,
    pub driving: ShaftConfig,
    pub driven: ShaftConfig,
}

/// `[shafts.driving]`, `[shafts.driven]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShaftConfig {
    pub segments: Vec<SegmentConfig>,
    pub gear_node: usize,
    pub bearing_nodes: Vec<usize>,
}

/// One shaft segment of uniform diameter, split into equal elements.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SegmentConfig {
    pub diameter_mm: f64,
    pub length_mm: f64,
    pub elements: usize,
}

/// `[bearings]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BearingConfig {
    pub k_xx_mn_per_m: f64,
    pub k_yy_mn_per_m: f64,
    pub k_zz_mn_per_m: f64,
    pub k_theta_x_mn_m_per_rad: f64,
    pub k_theta_y_mn_m_per_rad: f64,
}

/// `[operating]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OperatingConfig {
    pub speed_rpm: f64,
    pub load_torque_nm: f64,
    pub rotation: Rotation,
}

/// Which gear of the pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    /// Gear 1 on shaft 1.
    Driving,
    /// Gear 2 on shaft 2 (the cracked one).
    Driven,
}

impl Config {
    /// The embedded defaults (the paper's gearbox).
    pub fn embedded() -> Self {
        // cannot fail: the embedded file is parsed and validated by the tests
        // (`embedded_defaults_are_the_paper_gearbox`).
        Self::from_toml(DEFAULT_TOML, DEFAULT_SOURCE).expect("embedded config is valid")
    }

    /// Loads `path`, or the embedded defaults when `None`.
    pub fn load(path: Option<&Path>) -> Result<Self, ConfigError> {
        match path {
            None => Self::from_toml(DEFAULT_TOML, DEFAULT_SOURCE),
            Some(p) => {
                let file = p.display().to_string();
                let text = std::fs::read_to_string(p).map_err(|e| ConfigError::Read {
                    file: file.clone(),
                    reason: e.to_string(),
                })?;
                Self::from_toml(&text, &file)
            }
        }
    }

    /// Parses and validates TOML text; `file` names the source in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, ConfigError> {
        let table: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ConfigError::Syntax {
                    file: file.into(),
                    reason: e.to_string(),
                })?;
        let cfg: Config =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let key = e.path().to_string();
                ConfigError::Key {
                    file: file.into(),
                    key: if key == "." {
                        "(top level)".into()
                    } else {
                        key
                    },
                    reason: e.into_inner().to_string(),
                }
            })?;
        cfg.validate().map_err(|(key, reason)| ConfigError::Key {
            file: file.into(),
            key,
            reason,
        })?;
        Ok(cfg)
    }

    /// The machine name to use: `arg` when given (checked like `machine.name`), else the
    /// configured one.
    pub fn machine_name(&self, arg: Option<&str>) -> Result<String, String> {
        match arg {
            None => Ok(self.machine.name.clone()),
            Some(m) => check_machine_name(m)
                .map(|()| m.into())
                .map_err(|r| format!("--machine {r}")),
        }
    }

    /// Names of the acceleration channels: x and y at every bearing node, driving shaft
    /// first (`driving_node13_x` is the right journal of the driving shaft, x).
    pub fn channel_names(&self) -> Vec<String> {
        self.gearbox().channel_names()
    }

    /// SI geometry of one gear.
    pub fn gear_geometry(&self, which: Which) -> GearGeometry {
        let g = &self.gears;
        let gear = match which {
            Which::Driving => &g.driving,
            Which::Driven => &g.driven,
        };
        GearGeometry {
            teeth: gear.teeth,
            module: g.module_mm * 1e-3,
            pressure_angle: g.pressure_angle_deg.to_radians(),
            addendum_coef: g.addendum_coefficient,
            clearance_coef: g.tip_clearance_coefficient,
            face_width: g.face_width_mm * 1e-3,
            bore_radius: gear.bore_radius_mm * 1e-3,
            youngs_modulus: g.youngs_modulus_gpa * 1e9,
            poisson: g.poisson_ratio,
        }
    }
}

#[cfg(test)]
mod tests;

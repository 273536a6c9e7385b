//! The gearbox description: TOML → typed, validated configuration, with the paper's
//! gearbox embedded as the default.
//!
//! Keys carry their units (`face_width_mm`); conversion to SI happens here, in the
//! accessor methods that build the physics types. Unknown keys and wrong types are
//! rejected by serde; value checks (positive widths, at least 12 teeth, ...) follow. Every
//! error names the file, the dotted key and the reason.

use crate::gear::{GearGeometry, Method};
use crate::rotor::Damping;
use crate::rotor::element::ShaftMaterial;
pub use crate::rotor::spec::Rotation;
use crate::rotor::spec::{
    BearingStiffness, GearBody, Gearbox, PlantSpec, ShaftLayout, ShaftSegment, SimulationSpec,
    StiffnessSpec,
};
use serde::Deserialize;
use std::path::Path;

/// The paper's gearbox, compiled into every binary.
pub const DEFAULT_TOML: &str = include_str!("../config/gearbox.toml");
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
    pub detector: crate::detect::DetectorConfig,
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
    pub anti_alias_taps: usize,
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

    /// Value checks beyond types. Returns the dotted key and the reason.
    fn validate(&self) -> Result<(), (String, String)> {
        let mut v = Checker::default();
        let g = &self.gears;
        v.positive("gears.module_mm", g.module_mm);
        v.range("gears.pressure_angle_deg", g.pressure_angle_deg, 5.0, 35.0);
        v.positive("gears.addendum_coefficient", g.addendum_coefficient);
        v.non_negative(
            "gears.tip_clearance_coefficient",
            g.tip_clearance_coefficient,
        );
        v.positive("gears.face_width_mm", g.face_width_mm);
        v.positive("gears.youngs_modulus_gpa", g.youngs_modulus_gpa);
        v.range("gears.poisson_ratio", g.poisson_ratio, 0.0, 0.499);
        for (name, gear) in [("driving", &g.driving), ("driven", &g.driven)] {
            let k = |f: &str| format!("gears.{name}.{f}");
            if gear.teeth < 12 {
                v.fail(
                    k("teeth"),
                    format!("{} teeth: at least 12 are needed", gear.teeth),
                );
            }
            v.positive(&k("bore_radius_mm"), gear.bore_radius_mm);
            let root_mm = g.module_mm
                * (gear.teeth as f64 / 2.0 - g.addendum_coefficient - g.tip_clearance_coefficient);
            if gear.bore_radius_mm >= root_mm {
                v.fail(
                    k("bore_radius_mm"),
                    format!(
                        "{} mm: must be smaller than the root radius ({root_mm:.3} mm)",
                        gear.bore_radius_mm
                    ),
                );
            }
            v.positive(&k("mass_kg"), gear.mass_kg);
            v.positive(&k("inertia_xy_kg_mm2"), gear.inertia_xy_kg_mm2);
            v.positive(&k("inertia_z_kg_mm2"), gear.inertia_z_kg_mm2);
        }
        if self.machine.name.is_empty()
            || !self
                .machine
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            v.fail(
                "machine.name".into(),
                format!("{:?}: use letters, digits, '-' or '_'", self.machine.name),
            );
        }
        let s = &self.stiffness;
        if !(1..=2000).contains(&s.width_slices) {
            v.fail(
                "stiffness.width_slices".into(),
                format!("{}: must be 1..=2000", s.width_slices),
            );
        }
        if !(16..=100_000).contains(&s.contact_grid_nodes) {
            v.fail(
                "stiffness.contact_grid_nodes".into(),
                format!("{}: must be 16..=100000", s.contact_grid_nodes),
            );
        }
        let sh = &self.shafts;
        v.positive("shafts.youngs_modulus_gpa", sh.youngs_modulus_gpa);
        v.range("shafts.poisson_ratio", sh.poisson_ratio, 0.0, 0.499);
        v.positive("shafts.density_kg_m3", sh.density_kg_m3);
        for (name, shaft) in [("driving", &sh.driving), ("driven", &sh.driven)] {
            let k = |f: &str| format!("shafts.{name}.{f}");
            if shaft.segments.is_empty() {
                v.fail(k("segments"), "at least one segment is needed".into());
            }
            for (i, seg) in shaft.segments.iter().enumerate() {
                v.positive(&k(&format!("segments[{i}].diameter_mm")), seg.diameter_mm);
                v.positive(&k(&format!("segments[{i}].length_mm")), seg.length_mm);
                if seg.elements == 0 {
                    v.fail(
                        k(&format!("segments[{i}].elements")),
                        "0: at least one element".into(),
                    );
                }
            }
            let nodes = shaft.segments.iter().map(|s| s.elements).sum::<usize>() + 1;
            if !(1..=nodes).contains(&shaft.gear_node) {
                v.fail(
                    k("gear_node"),
                    format!("{}: the shaft has nodes 1..={nodes}", shaft.gear_node),
                );
            }
            if shaft.bearing_nodes.is_empty() {
                v.fail(k("bearing_nodes"), "at least one bearing is needed".into());
            }
            for &b in &shaft.bearing_nodes {
                if !(1..=nodes).contains(&b) {
                    v.fail(
                        k("bearing_nodes"),
                        format!("{b}: the shaft has nodes 1..={nodes}"),
                    );
                }
            }
        }
        let b = &self.bearings;
        v.positive("bearings.k_xx_mn_per_m", b.k_xx_mn_per_m);
        v.positive("bearings.k_yy_mn_per_m", b.k_yy_mn_per_m);
        v.non_negative("bearings.k_zz_mn_per_m", b.k_zz_mn_per_m);
        v.non_negative("bearings.k_theta_x_mn_m_per_rad", b.k_theta_x_mn_m_per_rad);
        v.non_negative("bearings.k_theta_y_mn_m_per_rad", b.k_theta_y_mn_m_per_rad);
        v.positive("operating.speed_rpm", self.operating.speed_rpm);
        v.non_negative("operating.load_torque_nm", self.operating.load_torque_nm);
        let d = &self.damping;
        v.range("damping.mesh_damping_ratio", d.mesh_damping_ratio, 0.0, 1.0);
        v.non_negative("damping.rayleigh_alpha_per_s", d.rayleigh_alpha_per_s);
        v.non_negative("damping.rayleigh_beta_s", d.rayleigh_beta_s);
        let sim = &self.simulation;
        v.range("simulation.time_step_s", sim.time_step_s, 1e-7, 1e-3);
        v.positive("simulation.output_rate_hz", sim.output_rate_hz);
        let ratio = 1.0 / (sim.time_step_s * sim.output_rate_hz);
        if sim.output_rate_hz.is_finite() && (ratio < 1.0 || (ratio - ratio.round()).abs() > 1e-6) {
            v.fail(
                "simulation.output_rate_hz".into(),
                format!(
                    "{}: must divide the integration rate 1/time_step_s = {} Hz by a whole number",
                    sim.output_rate_hz,
                    1.0 / sim.time_step_s
                ),
            );
        }
        let names = self.channel_names();
        if !names.contains(&sim.measurement_channel) {
            v.fail(
                "simulation.measurement_channel".into(),
                format!(
                    "{:?}: not a channel; the channels are {}",
                    sim.measurement_channel,
                    names.join(", ")
                ),
            );
        }
        v.non_negative("simulation.mode_cutoff_hz", sim.mode_cutoff_hz);
        let (lo, hi) = crate::rotor::sim::SNR_RANGE_DB;
        v.range("simulation.noise_snr_db", sim.noise_snr_db, lo, hi);
        v.non_negative("simulation.settle_s", sim.settle_s);
        if sim.anti_alias_taps.is_multiple_of(2) || !(3..=4001).contains(&sim.anti_alias_taps) {
            v.fail(
                "simulation.anti_alias_taps".into(),
                format!("{}: must be odd, 3..=4001", sim.anti_alias_taps),
            );
        }
        let p = &self.plant;
        for (k, arr) in [
            ("runout_um", p.runout_um),
            ("pitch_error_um", p.pitch_error_um),
            ("profile_error_um", p.profile_error_um),
        ] {
            for x in arr {
                v.non_negative(&format!("plant.{k}"), x);
            }
        }
        v.range(
            "plant.bearing_scatter_pct",
            p.bearing_scatter_pct,
            0.0,
            30.0,
        );
        v.range(
            "plant.speed_fluctuation_pct",
            p.speed_fluctuation_pct,
            0.0,
            20.0,
        );
        v.non_negative("plant.speed_fluctuation_hz", p.speed_fluctuation_hz);
        v.range(
            "plant.load_fluctuation_pct",
            p.load_fluctuation_pct,
            0.0,
            50.0,
        );
        v.non_negative("plant.load_fluctuation_hz", p.load_fluctuation_hz);
        let dch = &self.detector.channel;
        if !dch.is_empty() && !names.contains(dch) {
            v.fail(
                "detector.channel".into(),
                format!(
                    "{dch:?}: not a channel; the channels are {} (or \"\" for the frame's measurement channel)",
                    names.join(", ")
                ),
            );
        }
        if let Err((k, r)) = self.detector.check() {
            v.fail(k, r);
        }
        v.result()
    }

    /// The machine name to use: `arg` when given (checked like `machine.name`), else the
    /// configured one.
    pub fn machine_name(&self, arg: Option<&str>) -> Result<String, String> {
        match arg {
            None => Ok(self.machine.name.clone()),
            Some(m)
                if !m.is_empty()
                    && m.chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') =>
            {
                Ok(m.into())
            }
            Some(m) => Err(format!("--machine {m:?}: use letters, digits, '-' or '_'")),
        }
    }

    /// Names of the acceleration channels: x and y at every bearing node, driving shaft
    /// first (`driving_node13_x` is the right journal of the driving shaft, x).
    pub fn channel_names(&self) -> Vec<String> {
        self.gearbox().channel_names()
    }

    /// What an offline detector run needs (`gearctl evaluate`, tests): the gearbox, the
    /// detector settings and the machine name.
    pub fn offline_setup(&self) -> crate::detect::offline::Setup {
        crate::detect::offline::Setup {
            gearbox: self.gearbox(),
            detector: self.detector.clone(),
            machine: self.machine.name.clone(),
        }
    }

    /// The gearbox in the rotor layer's SI terms (what the model and simulator take).
    pub fn gearbox(&self) -> Gearbox {
        let body = |g: &GearConfig| GearBody {
            mass: g.mass_kg,
            inertia_xy: g.inertia_xy_kg_mm2 * 1e-6,
            inertia_z: g.inertia_z_kg_mm2 * 1e-6,
        };
        let shaft = |s: &ShaftConfig| ShaftLayout {
            segments: s
                .segments
                .iter()
                .map(|g| ShaftSegment {
                    diameter: g.diameter_mm * 1e-3,
                    length: g.length_mm * 1e-3,
                    elements: g.elements,
                })
                .collect(),
            gear_node: s.gear_node,
            bearing_nodes: s.bearing_nodes.clone(),
        };
        let (b, d, sim, p) = (&self.bearings, &self.damping, &self.simulation, &self.plant);
        Gearbox {
            gears: [
                self.gear_geometry(Which::Driving),
                self.gear_geometry(Which::Driven),
            ],
            bodies: [body(&self.gears.driving), body(&self.gears.driven)],
            stiffness: StiffnessSpec {
                method: self.stiffness.method,
                width_slices: self.stiffness.width_slices,
                contact_grid_nodes: self.stiffness.contact_grid_nodes,
            },
            material: ShaftMaterial {
                youngs_modulus: self.shafts.youngs_modulus_gpa * 1e9,
                poisson: self.shafts.poisson_ratio,
                density: self.shafts.density_kg_m3,
            },
            shafts: [shaft(&self.shafts.driving), shaft(&self.shafts.driven)],
            bearings: BearingStiffness {
                k_xx: b.k_xx_mn_per_m * 1e6,
                k_yy: b.k_yy_mn_per_m * 1e6,
                k_zz: b.k_zz_mn_per_m * 1e6,
                k_theta_x: b.k_theta_x_mn_m_per_rad * 1e6,
                k_theta_y: b.k_theta_y_mn_m_per_rad * 1e6,
            },
            rotation: self.operating.rotation,
            speed_rpm: self.operating.speed_rpm,
            load_nm: self.operating.load_torque_nm,
            damping: Damping {
                mesh_ratio: d.mesh_damping_ratio,
                alpha: d.rayleigh_alpha_per_s,
                beta: d.rayleigh_beta_s,
            },
            simulation: SimulationSpec {
                time_step: sim.time_step_s,
                output_rate: sim.output_rate_hz,
                mode_cutoff: sim.mode_cutoff_hz,
                settle: sim.settle_s,
                measurement_channel: sim.measurement_channel.clone(),
                anti_alias_taps: sim.anti_alias_taps,
            },
            plant: PlantSpec {
                seed: p.seed,
                runout: p.runout_um.map(|v| v * 1e-6),
                pitch_error: p.pitch_error_um.map(|v| v * 1e-6),
                profile_error: p.profile_error_um.map(|v| v * 1e-6),
                bearing_scatter: p.bearing_scatter_pct / 100.0,
                speed_fluctuation: p.speed_fluctuation_pct / 100.0,
                speed_fluctuation_hz: p.speed_fluctuation_hz,
                load_fluctuation: p.load_fluctuation_pct / 100.0,
                load_fluctuation_hz: p.load_fluctuation_hz,
            },
        }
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

/// Collects the first failed check.
#[derive(Default)]
struct Checker {
    first: Option<(String, String)>,
}

impl Checker {
    fn fail(&mut self, key: String, reason: String) {
        self.first.get_or_insert((key, reason));
    }
    fn positive(&mut self, key: &str, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            self.fail(key.into(), format!("{v}: must be a finite number > 0"));
        }
    }
    fn non_negative(&mut self, key: &str, v: f64) {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(key.into(), format!("{v}: must be a finite number >= 0"));
        }
    }
    fn range(&mut self, key: &str, v: f64, lo: f64, hi: f64) {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            self.fail(key.into(), format!("{v}: must lie in {lo}..={hi}"));
        }
    }
    fn result(self) -> Result<(), (String, String)> {
        self.first.map_or(Ok(()), Err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(replace: &str, by: &str) -> Result<Config, ConfigError> {
        assert!(
            DEFAULT_TOML.contains(replace),
            "fixture text not found: {replace}"
        );
        Config::from_toml(&DEFAULT_TOML.replacen(replace, by, 1), "test.toml")
    }

    fn key_of(e: ConfigError) -> (String, String) {
        match e {
            ConfigError::Key { key, reason, file } => {
                assert_eq!(file, "test.toml");
                (key, reason)
            }
            other => panic!("expected a key error, got {other}"),
        }
    }

    #[test]
    fn embedded_defaults_are_the_paper_gearbox() {
        let c = Config::embedded();
        assert_eq!((c.gears.driving.teeth, c.gears.driven.teeth), (55, 75));
        let g = c.gear_geometry(Which::Driven);
        assert!((g.pitch_radius() - 0.075).abs() < 1e-12);
    }

    #[test]
    fn unknown_key_is_named() {
        let (key, reason) = key_of(
            with(
                "face_width_mm = 20.0",
                "face_width_mm = 20.0\nfacewidth = 3",
            )
            .unwrap_err(),
        );
        assert_eq!(key, "gears.facewidth");
        assert!(reason.contains("facewidth"), "{reason}");
    }

    #[test]
    fn wrong_type_is_named() {
        let (key, reason) = key_of(with("teeth = 55", "teeth = \"55\"").unwrap_err());
        assert_eq!(key, "gears.driving.teeth");
        assert!(reason.contains("invalid type"), "{reason}");
    }

    #[test]
    fn bad_values_are_named() {
        let cases = [
            (
                "face_width_mm = 20.0",
                "face_width_mm = -20.0",
                "gears.face_width_mm",
            ),
            ("teeth = 75", "teeth = 11", "gears.driven.teeth"),
            ("channel = \"\"", "channel = \"node99\"", "detector.channel"),
            (
                "noise_snr_db = 20.0",
                "noise_snr_db = -7000.0",
                "simulation.noise_snr_db",
            ),
            (
                "bore_radius_mm = 16.0",
                "bore_radius_mm = 60.0",
                "gears.driving.bore_radius_mm",
            ),
            (
                "gear_node = 8",
                "gear_node = 30",
                "shafts.driving.gear_node",
            ),
            (
                "poisson_ratio = 0.3",
                "poisson_ratio = 0.7",
                "gears.poisson_ratio",
            ),
        ];
        for (a, b, k) in cases {
            let (key, _) = key_of(with(a, b).unwrap_err());
            assert_eq!(key, k, "{b}");
        }
    }

    #[test]
    fn syntax_error_names_the_file() {
        let e = Config::from_toml("[gears\n", "broken.toml").unwrap_err();
        assert!(
            matches!(e, ConfigError::Syntax { ref file, .. } if file == "broken.toml"),
            "{e}"
        );
    }
}

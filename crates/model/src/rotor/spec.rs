//! The rotor layer's own description of a gearbox, in SI units: what the FE model, the
//! plant and the simulator are built from. `config` maps the TOML file (mm, µm, GPa,
//! MN/m keys) onto it; nothing here knows about files or flags.

use super::element::ShaftMaterial;
use crate::gear::{GearGeometry, Method};

/// Damping parameters (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Damping {
    /// Mesh damping ratio ζ_m: c_m = 2·ζ_m·sqrt(k̄·M_eq).
    pub mesh_ratio: f64,
    /// Rayleigh α (1/s).
    pub alpha: f64,
    /// Rayleigh β (s).
    pub beta: f64,
}

/// Mass properties of one gear body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GearBody {
    /// Mass (kg).
    pub mass: f64,
    /// Diametral moment of inertia (kg·m²).
    pub inertia_xy: f64,
    /// Polar moment of inertia (kg·m²).
    pub inertia_z: f64,
}

/// One shaft segment of uniform diameter, split into equal elements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaftSegment {
    /// Diameter (m).
    pub diameter: f64,
    /// Length (m).
    pub length: f64,
    /// Elements it is split into.
    pub elements: usize,
}

/// Geometry of one shaft: segments, the gear's node and the bearing nodes (1-based).
#[derive(Debug, Clone, PartialEq)]
pub struct ShaftLayout {
    pub segments: Vec<ShaftSegment>,
    pub gear_node: usize,
    pub bearing_nodes: Vec<usize>,
}

impl ShaftLayout {
    /// Number of nodes (elements + 1).
    pub fn nodes(&self) -> usize {
        self.segments.iter().map(|s| s.elements).sum::<usize>() + 1
    }
}

/// Bearing stiffness (N/m for x, y, z; N·m/rad for θx, θy), the same at every bearing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BearingStiffness {
    pub k_xx: f64,
    pub k_yy: f64,
    pub k_zz: f64,
    pub k_theta_x: f64,
    pub k_theta_y: f64,
}

/// Direction of rotation of gear 1 (eqs. 24–25).
#[derive(Debug, Clone, Copy, serde::Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Rotation {
    Counterclockwise,
    Clockwise,
}

/// How the mesh stiffness table is computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffnessSpec {
    pub method: Method,
    /// Slices across the face width (cracks along the width).
    pub width_slices: usize,
    /// Nodes of the contact grid over one mesh period.
    pub contact_grid_nodes: usize,
}

/// Time integration and output.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationSpec {
    /// Newmark step (s), snapped to divide the output period exactly; 0 = chosen from
    /// the speed ([`super::timestep`]).
    pub time_step: f64,
    /// Output sample rate (Hz).
    pub output_rate: f64,
    /// Highest retained mode (Hz); 0 = full model.
    pub mode_cutoff: f64,
    /// Time integrated before t = 0 (s).
    pub settle: f64,
    /// Name of the measurement channel.
    pub measurement_channel: String,
}

/// Deviations of the simulated gearbox from the ideal model (SI; drawn from `seed`).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantSpec {
    pub seed: u64,
    /// Once-per-revolution runout amplitude per gear (m).
    pub runout: [f64; 2],
    /// Single-pitch error σ per gear (m).
    pub pitch_error: [f64; 2],
    /// Profile form deviation σ per gear (m).
    pub profile_error: [f64; 2],
    /// Relative σ of each bearing's radial stiffness (fraction, 0.05 = 5 %).
    pub bearing_scatter: f64,
    /// Relative amplitude (fraction) and frequency (Hz) of the speed fluctuation.
    pub speed_fluctuation: f64,
    pub speed_fluctuation_hz: f64,
    /// Relative amplitude (fraction) and frequency (Hz) of the load fluctuation.
    pub load_fluctuation: f64,
    pub load_fluctuation_hz: f64,
    /// Relative σ of each tooth's mesh stiffness (fraction, 0.02 = 2 %): tooth thickness
    /// and profile variation make no two teeth equally stiff.
    pub tooth_stiffness_scatter: f64,
    /// Per gear, σ of each tooth's load-dependent profile deviation (m) at
    /// `load_profile_reference_nm`, in proportion to the load (the loaded contact's
    /// tooth-to-tooth variation): the healthy response then changes with load.
    pub load_profile_error: [f64; 2],
    pub load_profile_reference_nm: f64,
}

/// A whole gearbox: gears, shafts, bearings, damping, the nominal operating point, the
/// integration settings and the plant deviations.
#[derive(Debug, Clone, PartialEq)]
pub struct Gearbox {
    /// Driving (gear 1) and driven (gear 2, the one that may crack) gear.
    pub gears: [GearGeometry; 2],
    pub bodies: [GearBody; 2],
    pub stiffness: StiffnessSpec,
    pub material: ShaftMaterial,
    pub shafts: [ShaftLayout; 2],
    pub bearings: BearingStiffness,
    pub rotation: Rotation,
    /// Nominal driving-shaft speed (rpm) and load torque (N·m).
    pub speed_rpm: f64,
    pub load_nm: f64,
    pub damping: Damping,
    pub simulation: SimulationSpec,
    pub plant: PlantSpec,
}

impl Gearbox {
    /// Teeth of the driving and driven gear.
    pub fn teeth(&self) -> [u32; 2] {
        [self.gears[0].teeth, self.gears[1].teeth]
    }

    /// Names of the acceleration channels: x and y at every bearing node, driving shaft
    /// first (`driving_node13_x` is the right journal of the driving shaft, x).
    pub fn channel_names(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (name, shaft) in [("driving", &self.shafts[0]), ("driven", &self.shafts[1])] {
            for n in &shaft.bearing_nodes {
                for axis in ["x", "y"] {
                    out.push(format!("{name}_node{n}_{axis}"));
                }
            }
        }
        out
    }

    /// Index of the measurement channel (`None`: the name is not a channel).
    pub fn measurement_channel(&self) -> Option<usize> {
        self.channel_names()
            .iter()
            .position(|n| *n == self.simulation.measurement_channel)
    }

    /// Number of bearings on both shafts.
    pub fn bearings(&self) -> usize {
        self.shafts[0].bearing_nodes.len() + self.shafts[1].bearing_nodes.len()
    }
}

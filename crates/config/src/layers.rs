//! The configuration mapped onto each layer's own parameter types: the rotor layer's
//! [`Gearbox`] (SI units) and the detector's offline setup.

use super::{Config, GearConfig, ShaftConfig, Which};
use gearwatch_model::rotor::Damping;
use gearwatch_model::rotor::element::ShaftMaterial;
use gearwatch_model::rotor::spec::{
    BearingStiffness, GearBody, Gearbox, PlantSpec, ShaftLayout, ShaftSegment, SimulationSpec,
    StiffnessSpec,
};

impl Config {
    /// What an offline detector run needs (`gearctl evaluate`, tests): the gearbox, the
    /// detector settings and the machine name.
    pub fn offline_setup(&self) -> gearwatch_detect::offline::Setup {
        gearwatch_detect::offline::Setup {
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
                tooth_stiffness_scatter: p.tooth_stiffness_scatter_pct / 100.0,
                load_profile_error: p.load_profile_error_um.map(|v| v * 1e-6),
                load_profile_reference_nm: p.load_profile_reference_nm,
            },
        }
    }
}

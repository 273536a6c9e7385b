//! Value checks of a parsed configuration beyond its types: ranges, counts, node
//! numbers, channel names, the time step against the output rate. The first failed check
//! is reported with its dotted key.

use super::Config;
use gearwatch_model::num::show;

impl Config {
    /// Value checks beyond types. Returns the dotted key and the reason.
    pub(super) fn validate(&self) -> Result<(), (String, String)> {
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
        if let Err(r) = super::check_machine_name(&self.machine.name) {
            v.fail("machine.name".into(), r);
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
        v.positive("simulation.output_rate_hz", sim.output_rate_hz);
        // 0 = chosen from the speed (rotor::timestep); otherwise an even number of steps
        // per output sample (the two-stage decimator halves the rate last).
        let ratio = 1.0 / (sim.time_step_s * sim.output_rate_hz);
        if sim.time_step_s != 0.0 {
            v.range("simulation.time_step_s", sim.time_step_s, 1e-7, 1e-3);
        }
        if sim.time_step_s > 0.0
            && sim.output_rate_hz.is_finite()
            && (ratio < 2.0
                || (ratio - ratio.round()).abs() > 1e-6
                || !(ratio.round() as u64).is_multiple_of(2))
        {
            v.fail(
                "simulation.time_step_s".into(),
                format!(
                    "{}: must give an even number of steps per output sample \
                     (1/time_step_s = {} Hz over output_rate_hz = {} Hz gives {ratio:.3}); \
                     or 0 to choose it from the speed",
                    sim.time_step_s,
                    1.0 / sim.time_step_s,
                    sim.output_rate_hz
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
        let (lo, hi) = gearwatch_model::rotor::sim::SNR_RANGE_DB;
        v.range("simulation.noise_snr_db", sim.noise_snr_db, lo, hi);
        v.non_negative("simulation.settle_s", sim.settle_s);
        let p = &self.plant;
        for (k, arr) in [
            ("runout_um", p.runout_um),
            ("pitch_error_um", p.pitch_error_um),
            ("profile_error_um", p.profile_error_um),
            ("load_profile_error_um", p.load_profile_error_um),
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
        v.positive(
            "plant.load_profile_reference_nm",
            p.load_profile_reference_nm,
        );
        v.range(
            "plant.tooth_stiffness_scatter_pct",
            p.tooth_stiffness_scatter_pct,
            0.0,
            20.0,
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
        if !dch.is_empty()
            && dch != gearwatch_detect::settings::ALL_CHANNELS
            && !names.contains(dch)
        {
            v.fail(
                "detector.channel".into(),
                format!(
                    "{dch:?}: not a channel; the channels are {} (or \"\" for the frame's measurement channel, or \"all\")",
                    names.join(", ")
                ),
            );
        }
        if let Err((k, r)) = self.detector.check() {
            v.fail(k, r);
        }
        if let Err((k, r)) = self.fleet.validate() {
            v.fail(k, r);
        }
        if let Some(p) = &self.ipc.prefix
            && let Err(r) = super::check_iox_prefix(p)
        {
            v.fail("ipc.prefix".into(), r);
        }
        v.result()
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
            self.fail(
                key.into(),
                format!("{}: must be a finite number > 0", show(v)),
            );
        }
    }
    fn non_negative(&mut self, key: &str, v: f64) {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(
                key.into(),
                format!("{}: must be a finite number >= 0", show(v)),
            );
        }
    }
    fn range(&mut self, key: &str, v: f64, lo: f64, hi: f64) {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            self.fail(key.into(), format!("{}: must lie in {lo}..={hi}", show(v)));
        }
    }
    fn result(self) -> Result<(), (String, String)> {
        self.first.map_or(Ok(()), Err)
    }
}

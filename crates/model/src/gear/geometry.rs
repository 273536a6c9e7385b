//! Spur-gear tooth geometry: circles, the involute (eq. 1, appendix A.1) and the
//! trochoidal transition curve cut by a rack with a tip radius (eq. 2, corrected).
//!
//! Frame: the tooth frame of the paper's appendix. `y` runs along the tooth centre line
//! from the gear centre, `x` across it (the half-thickness of the tooth at height `y`).
//! All lengths in metres, angles in radians.
//!
//! The transition curve follows the correction in the project's reference sheet: eq. (2)
//! as printed reads `a1 / (sin γ + r_ρ)`; the derivative of appendix A.2 and the geometry
//! of a rack tip of radius r_ρ give `a1 / sin γ + r_ρ`, which is what is used here. With
//! it, γ = π/2 lands on the root circle and γ = α joins the involute (both unit tests).

/// One gear of a pair: the inputs of Table 1/Table 2 plus the hub bore radius, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct GearGeometry {
    /// Number of teeth N.
    pub teeth: u32,
    /// Module m (m).
    pub module: f64,
    /// Pressure angle α of the pitch circle (rad).
    pub pressure_angle: f64,
    /// Addendum coefficient h_a*.
    pub addendum_coef: f64,
    /// Tip clearance coefficient c*.
    pub clearance_coef: f64,
    /// Face width L (m).
    pub face_width: f64,
    /// Hub bore radius r_int (m), used by the fillet-foundation model.
    pub bore_radius: f64,
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson's ratio ν.
    pub poisson: f64,
}

/// A point of the tooth profile with the derivative of `y` along its parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfilePoint {
    /// Half-thickness (m).
    pub x: f64,
    /// Height along the centre line from the gear centre (m).
    pub y: f64,
    /// dy / d(parameter) (m/rad).
    pub dy: f64,
}

/// The involute function inv α = tan α − α.
pub fn inv(a: f64) -> f64 {
    a.tan() - a
}

impl GearGeometry {
    /// Pitch radius r = m·N/2.
    pub fn pitch_radius(&self) -> f64 {
        self.module * self.teeth as f64 / 2.0
    }
    /// Base radius r_b = r·cos α.
    pub fn base_radius(&self) -> f64 {
        self.pitch_radius() * self.pressure_angle.cos()
    }
    /// Addendum (tip) radius r_a = r + h_a*·m.
    pub fn addendum_radius(&self) -> f64 {
        self.pitch_radius() + self.addendum_coef * self.module
    }
    /// Root radius r_f = r − (h_a* + c*)·m.
    pub fn root_radius(&self) -> f64 {
        self.pitch_radius() - (self.addendum_coef + self.clearance_coef) * self.module
    }
    /// Rack tip radius r_ρ = c*·m / (1 − sin α).
    pub fn rack_tip_radius(&self) -> f64 {
        self.clearance_coef * self.module / (1.0 - self.pressure_angle.sin())
    }
    /// a1 = (h_a* + c*)·m − r_ρ (eq. 2).
    pub fn a1(&self) -> f64 {
        (self.addendum_coef + self.clearance_coef) * self.module - self.rack_tip_radius()
    }
    /// b1 = π·m/4 + h_a*·m·tan α + r_ρ·cos α (eq. 2).
    pub fn b1(&self) -> f64 {
        let a = self.pressure_angle;
        std::f64::consts::PI * self.module / 4.0
            + self.addendum_coef * self.module * a.tan()
            + self.rack_tip_radius() * a.cos()
    }
    /// Half tooth angle on the base circle θ_b = π/(2N) + inv α (appendix).
    pub fn base_half_angle(&self) -> f64 {
        std::f64::consts::PI / (2.0 * self.teeth as f64) + inv(self.pressure_angle)
    }
    /// Half tooth angle at the root circle, from the transition curve's own root point:
    /// θ_f = Φ(π/2) = b1 / r.
    pub fn root_half_angle(&self) -> f64 {
        self.b1() / self.pitch_radius()
    }
    /// Radius where the involute starts, r_c (section 2.1).
    pub fn involute_start_radius(&self) -> f64 {
        let rb = self.base_radius();
        let a = self.pressure_angle;
        let t = rb * a.tan() - self.addendum_coef * self.module / a.sin();
        (t * t + rb * rb).sqrt()
    }
    /// Involute parameter τ of a radius r ≥ r_b (τ = tan α_r − θ_b, the contact
    /// parameter β of the appendix when r is a contact point).
    pub fn involute_param_at_radius(&self, r: f64) -> f64 {
        let rb = self.base_radius();
        let c = (rb / r).min(1.0);
        c.acos().tan() - self.base_half_angle()
    }
    /// Involute parameter of the involute start r_c.
    pub fn tau_start(&self) -> f64 {
        self.involute_param_at_radius(self.involute_start_radius())
    }
    /// Involute parameter of the tooth tip r_a.
    pub fn tau_tip(&self) -> f64 {
        self.involute_param_at_radius(self.addendum_radius())
    }

    /// Involute point at parameter τ (appendix A.1: x2, y2; A.2: dy2/dτ).
    pub fn involute(&self, tau: f64) -> ProfilePoint {
        let rb = self.base_radius();
        let tb = self.base_half_angle();
        let (s, c) = tau.sin_cos();
        ProfilePoint {
            x: rb * ((tau + tb) * c - s),
            y: rb * ((tau + tb) * s + c),
            dy: rb * (tau + tb) * c,
        }
    }

    /// Transition-curve point at rack parameter γ (α ≤ γ ≤ π/2; eq. 2 corrected, A.2).
    pub fn fillet(&self, gamma: f64) -> ProfilePoint {
        let r = self.pitch_radius();
        let a1 = self.a1();
        let (sg, cg) = gamma.sin_cos();
        let phi = (a1 * cg / sg + self.b1()) / r;
        let big_r = a1 / sg + self.rack_tip_radius();
        let dphi = -a1 / (r * sg * sg);
        let dbig_r = -a1 * cg / (sg * sg);
        let (sp, cp) = phi.sin_cos();
        let (sgp, cgp) = (gamma - phi).sin_cos();
        ProfilePoint {
            x: r * sp - big_r * cgp,
            y: r * cp - big_r * sgp,
            dy: -r * sp * dphi - dbig_r * sgp - big_r * cgp * (1.0 - dphi),
        }
    }

    /// Angle between the x axis and the fillet normal at γ: ψ = γ − Φ(γ) (the crack's
    /// initial position angle in the reference reading).
    pub fn fillet_normal_angle(&self, gamma: f64) -> f64 {
        let phi = (self.a1() / gamma.tan() + self.b1()) / self.pitch_radius();
        gamma - phi
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The driven gear of the paper's Table 2 (75 teeth, module 2 mm).
    pub fn paper_gear(teeth: u32) -> GearGeometry {
        GearGeometry {
            teeth,
            module: 2e-3,
            pressure_angle: 20f64.to_radians(),
            addendum_coef: 1.0,
            clearance_coef: 0.25,
            face_width: 20e-3,
            bore_radius: 16e-3,
            youngs_modulus: 206e9,
            poisson: 0.3,
        }
    }

    #[test]
    fn transition_curve_starts_on_root_circle_at_root_half_angle() {
        for n in [22, 55, 62, 75] {
            let g = paper_gear(n);
            let p = g.fillet(std::f64::consts::FRAC_PI_2);
            let r = (p.x * p.x + p.y * p.y).sqrt();
            assert!((r - g.root_radius()).abs() < 1e-12, "N={n}");
            assert!(((p.x / p.y).atan() - g.root_half_angle()).abs() < 1e-12);
        }
    }

    #[test]
    fn transition_curve_joins_involute_at_its_start() {
        for n in [22, 55, 62, 75] {
            let g = paper_gear(n);
            let f = g.fillet(g.pressure_angle);
            let i = g.involute(g.tau_start());
            assert!((f.x - i.x).abs() < 1e-9, "N={n}: x {} vs {}", f.x, i.x);
            assert!((f.y - i.y).abs() < 1e-9, "N={n}: y {} vs {}", f.y, i.y);
        }
    }

    #[test]
    fn involute_matches_polar_form_of_eq_1() {
        let g = paper_gear(55);
        for k in 0..10 {
            let ri = g.involute_start_radius()
                + k as f64 / 9.0 * (g.addendum_radius() - g.involute_start_radius());
            let ai = (g.base_radius() / ri).acos();
            let phi = std::f64::consts::PI / 110.0 - (inv(ai) - inv(g.pressure_angle));
            let p = g.involute(g.involute_param_at_radius(ri));
            assert!((p.x - ri * phi.sin()).abs() < 1e-12);
            assert!((p.y - ri * phi.cos()).abs() < 1e-12);
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let g = paper_gear(75);
        let h = 1e-7;
        for k in 1..10 {
            let gam = g.pressure_angle
                + k as f64 / 10.0 * (std::f64::consts::FRAC_PI_2 - 1e-7 - g.pressure_angle);
            let fd = (g.fillet(gam + h).y - g.fillet(gam - h).y) / (2.0 * h);
            assert!((fd - g.fillet(gam).dy).abs() < 1e-6 * fd.abs().max(1e-6));
            let tau = g.tau_start() + k as f64 * 0.03;
            let fd = (g.involute(tau + h).y - g.involute(tau - h).y) / (2.0 * h);
            assert!((fd - g.involute(tau).dy).abs() < 1e-6 * fd.abs().max(1e-6));
        }
    }

    #[test]
    fn paper_reference_values() {
        let g = paper_gear(55);
        // Reference sheet: involute start 53.28 mm, θ_f = 0.05478 rad for N = 55.
        assert!((g.involute_start_radius() * 1e3 - 53.28).abs() < 0.01);
        assert!((g.root_half_angle() - 0.05478).abs() < 1e-5);
    }
}

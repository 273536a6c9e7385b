//! One tooth as a non-uniform cantilever: section moments precomputed along the
//! profile, and the tooth's compliance for a contact at any involute point.
//!
//! The bending integrand of eq. (11), `[cos β (y_β − y) − x_β sin β]² / (E·I(y))`, is a
//! quadratic in `y` whose coefficients depend only on the contact point. With
//! `K = cos β·(y_β − y0) − x_β·sin β` and `y' = y − y0` it expands to
//! `K²·B0 − 2K·cos β·B1 + cos²β·B2` with the moments `Bk = ∫ y'^k / I dy`; shear and
//! axial energy (eqs. 10, 12) need only `S0 = ∫ 1/A dy`. The moments over the
//! transition curve are fixed numbers; over the involute they are cumulative functions
//! of the contact parameter, tabulated once per gear and interpolated by cubic Hermite
//! steps (the integrand is the exact derivative), so a compliance costs one `sin_cos`
//! and a few flops. All quantities are per unit face width (A = 2x, I = 2x³/3).
//!
//! Profile parameter `s`: on [0, 1] the transition curve from the root (γ = π/2) to the
//! involute start (γ = α); on [1, 2] the involute from its start to the tip. `y(s)`
//! increases monotonically, which the crack model relies on.

use super::foundation::Foundation;
use super::geometry::{GearGeometry, ProfilePoint};
use crate::quad::{GaussLegendre, bisect, hermite};
use std::f64::consts::FRAC_PI_2;

/// Which cantilever the tooth is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The paper's improved model: cantilever on the root circle, with the true
    /// trochoidal transition curve between root and involute.
    Improved,
    /// The traditional model: cantilever on the base circle, involute only.
    Traditional,
}

impl Method {
    /// Name used in CLI and JSON output.
    pub fn name(self) -> &'static str {
        match self {
            Method::Improved => "improved",
            Method::Traditional => "traditional",
        }
    }
}

/// Compliance terms of one tooth, per unit face width (m·m/N).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ToothCompliance {
    /// Bending (eq. 11).
    pub bending: f64,
    /// Shear (eq. 12).
    pub shear: f64,
    /// Axial compression (eq. 10).
    pub axial: f64,
    /// Fillet foundation (eq. 8).
    pub foundation: f64,
}

impl ToothCompliance {
    /// Sum of the four terms.
    pub fn total(&self) -> f64 {
        self.bending + self.shear + self.axial + self.foundation
    }
}

/// The contact point and force direction for an involute parameter β.
#[derive(Debug, Clone, Copy)]
pub struct Contact {
    /// Contact parameter β (rad): the force's angle from the tooth's x axis.
    pub beta: f64,
    /// Half-thickness at the contact point x_β (m).
    pub x: f64,
    /// Height of the contact point y_β (m).
    pub y: f64,
    /// cos β.
    pub cos: f64,
    /// sin β.
    pub sin: f64,
}

/// Section moments [B0, B1, B2, S0] (see the module doc), per unit face width.
pub type Moments = [f64; 4];

/// Number of involute panels of the cumulative table.
const INVOLUTE_PANELS: usize = 384;
/// Gauss points per panel used to fill the tables.
const PANEL_ORDER: usize = 6;
/// Panels over the transition curve.
const FILLET_PANELS: usize = 48;

/// A tooth's precomputed cantilever model.
#[derive(Debug, Clone)]
pub struct ToothModel {
    /// The gear's geometry.
    pub geom: GearGeometry,
    /// Which cantilever.
    pub method: Method,
    /// Height of the cantilever's fixed end (root circle point for the improved
    /// model, base circle point for the traditional one).
    pub y0: f64,
    fillet: Moments,
    tau0: f64,
    tau_tip: f64,
    step: f64,
    cum: Vec<Moments>,
    der: Vec<Moments>,
    /// Fillet-foundation model.
    pub foundation: Foundation,
    shear_modulus: f64,
    base_radius: f64,
    base_half_angle: f64,
}

/// Integrand of the moments at a profile point, per unit of the parameter.
#[inline]
pub fn moment_integrand(p: &ProfilePoint, y0: f64) -> Moments {
    let yp = p.y - y0;
    let inv_i = 1.5 / (p.x * p.x * p.x);
    let w = p.dy;
    [
        inv_i * w,
        inv_i * yp * w,
        inv_i * yp * yp * w,
        w / (2.0 * p.x),
    ]
}

impl ToothModel {
    /// Precomputes the tables for one gear (the one-time setup per gear pair).
    pub fn new(geom: &GearGeometry, method: Method) -> Self {
        let g = geom.clone();
        let gl = GaussLegendre::new(PANEL_ORDER);
        let (y0, tau0, fillet) = match method {
            Method::Improved => {
                let root = g.fillet(FRAC_PI_2);
                let mut m = [0.0; 4];
                let gl8 = GaussLegendre::new(8);
                let (a, b) = (g.pressure_angle, FRAC_PI_2);
                let h = (b - a) / FILLET_PANELS as f64;
                for k in 0..FILLET_PANELS {
                    gl8.for_each(a + k as f64 * h, a + (k + 1) as f64 * h, |gam, w| {
                        let mut p = g.fillet(gam);
                        p.dy = -p.dy; // y grows as γ falls: integrate dy > 0
                        let f = moment_integrand(&p, root.y);
                        for i in 0..4 {
                            m[i] += w * f[i];
                        }
                    });
                }
                (root.y, g.tau_start(), m)
            }
            Method::Traditional => {
                let tb = g.base_half_angle();
                (g.involute(-tb).y, -tb, [0.0; 4])
            }
        };
        let tau_tip = g.tau_tip();
        let step = (tau_tip - tau0) / INVOLUTE_PANELS as f64;
        let mut cum = Vec::with_capacity(INVOLUTE_PANELS + 1);
        let mut der = Vec::with_capacity(INVOLUTE_PANELS + 1);
        let mut acc = [0.0; 4];
        for k in 0..=INVOLUTE_PANELS {
            let t = tau0 + k as f64 * step;
            if k > 0 {
                gl.for_each(t - step, t, |tau, w| {
                    let f = moment_integrand(&g.involute(tau), y0);
                    for i in 0..4 {
                        acc[i] += w * f[i];
                    }
                });
            }
            cum.push(acc);
            der.push(moment_integrand(&g.involute(t), y0));
        }
        let foundation = Foundation::new(&g);
        let shear_modulus = g.youngs_modulus / (2.0 * (1.0 + g.poisson));
        let (base_radius, base_half_angle) = (g.base_radius(), g.base_half_angle());
        Self {
            geom: g,
            method,
            y0,
            fillet,
            tau0,
            tau_tip,
            step,
            cum,
            der,
            foundation,
            shear_modulus,
            base_radius,
            base_half_angle,
        }
    }

    /// Contact point for an involute parameter β.
    #[inline]
    pub fn contact(&self, beta: f64) -> Contact {
        // Same as `geom.involute(beta)`, sharing the one sin_cos with the force direction.
        let (sin, cos) = beta.sin_cos();
        let rb = self.base_radius;
        let u = beta + self.base_half_angle;
        Contact {
            beta,
            x: rb * (u * cos - sin),
            y: rb * (u * sin + cos),
            cos,
            sin,
        }
    }

    /// Healthy section moments from the cantilever's root up to the involute parameter
    /// `tau` (clamped to the tabulated range).
    #[inline]
    pub fn moments_to(&self, tau: f64) -> Moments {
        let u = ((tau - self.tau0) / self.step).clamp(0.0, INVOLUTE_PANELS as f64);
        let k = (u as usize).min(INVOLUTE_PANELS - 1);
        let s = u - k as f64;
        let (c0, c1, d0, d1) = (
            &self.cum[k],
            &self.cum[k + 1],
            &self.der[k],
            &self.der[k + 1],
        );
        let mut out = self.fillet;
        for i in 0..4 {
            out[i] += hermite(c0[i], d0[i], c1[i], d1[i], self.step, s);
        }
        out
    }

    /// Bending, shear and axial compliance for moments `m` and a contact (per unit
    /// width); the foundation term is added separately because a crack leaves it alone.
    #[inline]
    pub fn beam_compliance(&self, c: &Contact, m: &Moments, axial_s0: f64) -> ToothCompliance {
        let e = self.geom.youngs_modulus;
        let k = c.cos * (c.y - self.y0) - c.x * c.sin;
        ToothCompliance {
            bending: (k * k * m[0] - 2.0 * k * c.cos * m[1] + c.cos * c.cos * m[2]) / e,
            shear: 1.2 * c.cos * c.cos * m[3] / self.shear_modulus,
            axial: c.sin * c.sin * axial_s0 / e,
            foundation: self.foundation.compliance(c.cos, c.sin, c.x, c.y),
        }
    }

    /// Healthy tooth compliance (per unit face width) for contact parameter β.
    #[inline]
    pub fn compliance(&self, beta: f64) -> ToothCompliance {
        let c = self.contact(beta);
        let m = self.moments_to(beta);
        self.beam_compliance(&c, &m, m[3])
    }

    /// Profile point at the unified parameter `s` (module doc), `dy` per unit of `s`.
    pub fn point(&self, s: f64) -> ProfilePoint {
        if s < 1.0 {
            let span = FRAC_PI_2 - self.geom.pressure_angle;
            let mut p = self.geom.fillet(FRAC_PI_2 - s * span);
            p.dy *= -span;
            p
        } else {
            let span = self.tau_tip - self.tau0;
            let mut p = self.geom.involute(self.tau0 + (s - 1.0) * span);
            p.dy *= span;
            p
        }
    }

    /// Lowest parameter of the cantilever (0 with a transition curve, 1 without).
    pub fn s_root(&self) -> f64 {
        match self.method {
            Method::Improved => 0.0,
            Method::Traditional => 1.0,
        }
    }

    /// Unified parameter of an involute parameter τ.
    pub fn s_of_tau(&self, tau: f64) -> f64 {
        1.0 + (tau - self.tau0) / (self.tau_tip - self.tau0)
    }

    /// Unified parameter of the transition-curve parameter γ.
    pub fn s_of_gamma(&self, gamma: f64) -> f64 {
        (FRAC_PI_2 - gamma) / (FRAC_PI_2 - self.geom.pressure_angle)
    }

    /// Unified parameter at height `y` (clamped to the profile).
    pub fn s_at_y(&self, y: f64) -> f64 {
        let (lo, hi) = (self.s_root(), 2.0);
        if y <= self.point(lo).y {
            return lo;
        }
        if y >= self.point(hi).y {
            return hi;
        }
        bisect(lo, hi, |s| self.point(s).y - y).unwrap_or(hi)
    }

    /// Highest parameter at which the half-thickness is still at least `x`
    /// (the profile narrows towards the tip), searching above `s_from`.
    pub fn s_where_half_thickness(&self, x: f64, s_from: f64) -> f64 {
        if self.point(2.0).x >= x {
            return 2.0;
        }
        // Scan for the last point still at least x thick, then refine.
        let n = 400;
        let mut lo = s_from;
        for k in 0..=n {
            let s = s_from + (2.0 - s_from) * k as f64 / n as f64;
            if self.point(s).x >= x {
                lo = s;
            } else {
                let hi = s;
                return bisect(lo, hi, |t| self.point(t).x - x).unwrap_or(lo);
            }
        }
        2.0
    }

    /// Shear modulus G = E / (2(1 + ν)).
    pub fn shear_modulus(&self) -> f64 {
        self.shear_modulus
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gear::geometry::tests::paper_gear;

    /// Direct integration of eqs. (10)–(12) with many Gauss points, no tables.
    fn direct(t: &ToothModel, beta: f64) -> ToothCompliance {
        let gl = GaussLegendre::new(40);
        let c = t.contact(beta);
        let mut m = [0.0; 4];
        let s_top = t.s_of_tau(beta);
        let mut add = |a: f64, b: f64| {
            for k in 0..20 {
                let (s0, s1) = (
                    a + (b - a) * k as f64 / 20.0,
                    a + (b - a) * (k + 1) as f64 / 20.0,
                );
                gl.for_each(s0, s1, |s, w| {
                    let f = moment_integrand(&t.point(s), t.y0);
                    for i in 0..4 {
                        m[i] += w * f[i];
                    }
                });
            }
        };
        if t.method == Method::Improved {
            add(0.0, 1.0);
        }
        add(1.0, s_top);
        t.beam_compliance(&c, &m, m[3])
    }

    #[test]
    /// Tolerance 1e-7 relative: the Hermite tables are O(h^4); the worst cell is the
    /// traditional model's first, where the involute leaves the base circle.
    fn tabulated_compliance_matches_direct_integration() {
        for method in [Method::Improved, Method::Traditional] {
            for n in [22, 55, 75] {
                let t = ToothModel::new(&paper_gear(n), method);
                for k in 0..7 {
                    let beta = t.tau0.max(t.geom.tau_start())
                        + (t.tau_tip - t.geom.tau_start()) * (0.05 + 0.9 * k as f64 / 6.0);
                    let a = t.compliance(beta);
                    let b = direct(&t, beta);
                    for (x, y) in [
                        (a.bending, b.bending),
                        (a.shear, b.shear),
                        (a.axial, b.axial),
                    ] {
                        assert!(
                            (x - y).abs() <= 1e-7 * y.abs(),
                            "{method:?} N={n}: {x} vs {y}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn profile_height_increases_along_parameter() {
        let t = ToothModel::new(&paper_gear(75), Method::Improved);
        let mut prev = f64::NEG_INFINITY;
        for k in 0..=2000 {
            let p = t.point(k as f64 / 1000.0);
            assert!(p.y > prev && p.dy > 0.0);
            prev = p.y;
        }
    }

    #[test]
    fn compliance_grows_towards_the_tip() {
        let t = ToothModel::new(&paper_gear(55), Method::Improved);
        let lo = t.compliance(t.geom.tau_start() + 0.01).total();
        let hi = t.compliance(t.geom.tau_tip() - 0.01).total();
        assert!(hi > 2.0 * lo, "tip {hi} root {lo}");
    }
}

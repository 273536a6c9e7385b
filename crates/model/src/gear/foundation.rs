//! Fillet-foundation compliance (eq. 8), after Sainsot, Velex & Duverger, J. Mech. Des.
//! 126(4), 2004.
//!
//! Variants used (see the README's model notes): θ_f = b1/r from the transition curve's
//! own root point, S_f = 2·r_f·θ_f (arc, not chord), and the full
//! u_f = y_c − x_c·tan β − r_f (the point where the line of the contact force crosses the
//! tooth centre line, measured from the root circle). The polynomial coefficients are the
//! table of the original paper, reproduced identically by several public codes.

use super::geometry::GearGeometry;

/// Coefficients A..F of X* = A/θ_f² + B·h_f² + C·h_f/θ_f + D/θ_f + E·h_f + F.
const COEF: [[f64; 6]; 4] = [
    // L*
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],
    // M*
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],
    // P*
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],
    // Q*
    [
        -6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904,
    ],
];

/// Ranges over which Sainsot et al. report their fit (L*, M*, P*, Q*).
const VALID: [(f64, f64); 4] = [(6.82, 6.94), (1.08, 3.29), (2.56, 13.47), (0.141, 0.62)];

/// Fillet-foundation model of one gear, coefficients evaluated once.
#[derive(Debug, Clone)]
pub struct Foundation {
    l: f64,
    m: f64,
    p: f64,
    q: f64,
    root_radius: f64,
    root_thickness: f64,
    youngs_modulus: f64,
    /// Coefficients outside the fit's reported validity range (name, value, range).
    pub warnings: Vec<String>,
}

impl Foundation {
    /// Evaluates the coefficients for a gear.
    pub fn new(g: &GearGeometry) -> Self {
        let rf = g.root_radius();
        let tf = g.root_half_angle();
        let hf = rf / g.bore_radius;
        let eval = |c: &[f64; 6]| {
            c[0] / (tf * tf) + c[1] * hf * hf + c[2] * hf / tf + c[3] / tf + c[4] * hf + c[5]
        };
        let vals = [
            eval(&COEF[0]),
            eval(&COEF[1]),
            eval(&COEF[2]),
            eval(&COEF[3]),
        ];
        let mut warnings = Vec::new();
        for ((name, v), (lo, hi)) in ["L*", "M*", "P*", "Q*"].iter().zip(vals).zip(VALID) {
            if !(lo..=hi).contains(&v) {
                warnings.push(format!(
                    "fillet-foundation coefficient {name} = {v:.4} for the {}-tooth gear is outside \
                     the fit's validity range {lo}..{hi} (h_f = r_f/r_int = {hf:.3}, θ_f = {tf:.5} rad)",
                    g.teeth
                ));
            }
        }
        Self {
            l: vals[0],
            m: vals[1],
            p: vals[2],
            q: vals[3],
            root_radius: rf,
            root_thickness: 2.0 * rf * tf,
            youngs_modulus: g.youngs_modulus,
            warnings,
        }
    }

    /// Compliance per unit face width (m·m/N) for a contact force of direction β
    /// (given as cos β, sin β; β from the tooth's x axis) applied at the profile point
    /// (x_c, y_c).
    #[inline]
    pub fn compliance(&self, cos_beta: f64, sin_beta: f64, xc: f64, yc: f64) -> f64 {
        let t = sin_beta / cos_beta;
        let c2 = cos_beta * cos_beta;
        let u = (yc - xc * t - self.root_radius) / self.root_thickness;
        c2 / self.youngs_modulus * (self.l * u * u + self.m * u + self.p * (1.0 + self.q * t * t))
    }

    /// The four coefficients (L*, M*, P*, Q*), for reports.
    pub fn coefficients(&self) -> [f64; 4] {
        [self.l, self.m, self.p, self.q]
    }
}

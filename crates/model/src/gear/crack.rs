//! Root crack in the driven gear (section 2.3) and its distribution along the face
//! width (section 2.4): parameters, validation, and the weakened sections of
//! eqs. (17)–(19) as corrections to the healthy section moments.
//!
//! Geometry conventions (the reference reading, see the README's model notes):
//! - The crack starts at Q on the transition curve where the fillet normal makes the
//!   angle ψ with the tooth's x axis: γ − Φ(γ) = ψ.
//! - Stage 1 (q ≤ q1_max = x_Q / sin ν): the tip is at (x_Q − q sin ν, y_Q − q cos ν);
//!   h_q = x_Q − q sin ν (eq. 18); sections from the tip's height (clipped to the root
//!   circle) up to y_G, where the profile's half-thickness equals h_q, have width h_q + x.
//! - Stage 2 (q > q1_max): q2 = q − q1_max mirrored back up from the centre-line
//!   crossing y_max = y_Q − q1_max cos ν; h_q = q2 sin ν; sections of eq. (19); above y_G
//!   nothing is left (eq. 19's zero branch).
//! - Depth limit: stage 2 may go on while the ligament left at the tooth tip (the first
//!   contact point of the driven tooth) keeps at least [`MIN_TIP_LIGAMENT`] of the tip's
//!   half-thickness: q2·sin ν ≤ (1 − MIN_TIP_LIGAMENT)·x_tip. Beyond it the tooth is
//!   taken as broken and the depth is refused. ν = 0 never reaches stage 2.

use super::geometry::ProfilePoint;
use super::profile::{Method, Moments, ToothModel};
use crate::num::show;
use crate::quad::bisect;
use std::f64::consts::FRAC_PI_2;

/// Fraction of the tip half-thickness that the stage-2 ligament must keep.
pub const MIN_TIP_LIGAMENT: f64 = 0.05;

/// The paper's default propagation direction ν (degrees): what a crack is assumed to
/// have when only its depth is given.
pub const DEFAULT_DIRECTION_DEG: f64 = 45.0;
/// The paper's default initial position ψ on the transition curve (degrees).
pub const DEFAULT_POSITION_DEG: f64 = 35.0;

/// How the crack's depth varies across the face width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrackSpec {
    /// Depth q (eq. 16–19), or q_0 on the crack's starting face for width cracks (m).
    pub depth: f64,
    /// Propagation direction ν (rad), 0..π/2.
    pub direction: f64,
    /// Initial position ψ (rad) on the transition curve.
    pub position: f64,
    /// Crack width L_c (m), 0 < L_c ≤ L. `None` means the whole face width.
    pub width: Option<f64>,
    /// Depth q_e on the ending face (m) for a crack through the width (eq. 23). `None`
    /// means equal to `depth` when the crack runs through the width (uniform), 0 otherwise.
    pub end_depth: Option<f64>,
}

/// A precisely named reason why a crack is refused. Values are in the units of the
/// edge (mm, degrees) so the message reads like the command that caused it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CrackError {
    /// A value was negative, NaN or infinite.
    #[error("{field} = {}: must be a finite number >= 0", show(*value))]
    NotFiniteNonNegative { field: &'static str, value: f64 },
    /// The direction is outside 0..90 degrees.
    #[error("direction_deg = {}: the propagation direction must lie in 0..=90 degrees", show(*_0))]
    Direction(f64),
    /// The position is not on the transition curve.
    #[error(
        "position_deg = {}: the crack must start on the transition curve, whose normal angle \
         spans {min:.2}..={max:.2} degrees for this gear",
        show(*value)
    )]
    Position { value: f64, min: f64, max: f64 },
    /// The crack is wider than the face.
    #[error("crack_width_mm = {}: must not exceed the face width of {face} mm", show(*value))]
    Width { value: f64, face: f64 },
    /// End depth given for a crack that does not run through the width.
    #[error(
        "end_depth_mm = {}: an end depth applies only to a crack through the whole width \
         (eq. 23); a crack narrower than the face ends at depth 0 (eq. 22)",
        show(*_0)
    )]
    EndDepthWithPartialWidth(f64),
    /// Beyond the model's depth limit.
    #[error(
        "{field} = {value:.3}: beyond the model's limit of {limit:.3} mm at direction {direction_deg} deg \
         and position {position_deg} deg (the remaining ligament at the tooth tip would fall below \
         {pct}% of its thickness: the tooth is taken as broken)",
        pct = MIN_TIP_LIGAMENT * 100.0
    )]
    TooDeep {
        field: &'static str,
        value: f64,
        limit: f64,
        direction_deg: f64,
        position_deg: f64,
    },
    /// The traditional model has no transition curve to crack.
    #[error("cracks need the improved method: the traditional model has no transition curve")]
    Method,
}

impl CrackSpec {
    /// A uniform crack of `depth` (m) at the paper's default direction and position.
    pub fn paper_default(depth: f64) -> Self {
        Self::uniform(
            depth,
            DEFAULT_DIRECTION_DEG.to_radians(),
            DEFAULT_POSITION_DEG.to_radians(),
        )
    }

    /// A crack through the whole width with uniform depth (Tables 3–4, 7–10).
    pub fn uniform(depth: f64, direction: f64, position: f64) -> Self {
        Self {
            depth,
            direction,
            position,
            width: None,
            end_depth: None,
        }
    }

    /// Resolved crack width L_c for a face width L.
    pub fn crack_width(&self, face: f64) -> f64 {
        self.width.unwrap_or(face)
    }

    /// Resolved end depth q_e for a face width L.
    pub fn resolved_end_depth(&self, face: f64) -> f64 {
        let through = self.crack_width(face) >= face;
        match self.end_depth {
            Some(q) => q,
            None if through => self.depth,
            None => 0.0,
        }
    }

    /// Depth at position z across the face (0 ≤ z ≤ L), eqs. (22)–(23).
    pub fn depth_at(&self, z: f64, face: f64) -> f64 {
        let lc = self.crack_width(face);
        if lc >= face {
            let qe = self.resolved_end_depth(face);
            ((self.depth * self.depth - qe * qe) / face * z + qe * qe)
                .max(0.0)
                .sqrt()
        } else if lc <= 0.0 || z < face - lc {
            0.0
        } else {
            self.depth * ((z + lc - face) / lc).max(0.0).sqrt()
        }
    }

    /// True when every slice has the same depth.
    pub fn is_uniform(&self, face: f64) -> bool {
        self.crack_width(face) >= face && self.resolved_end_depth(face) == self.depth
    }

    /// Checks every parameter against the tooth it will crack.
    pub fn validate(&self, tooth: &ToothModel) -> Result<(), CrackError> {
        let face = tooth.geom.face_width;
        let mm = |v: f64| v * 1e3;
        for (field, v) in [
            ("depth_mm", self.depth),
            ("direction_deg", self.direction),
            ("position_deg", self.position),
        ] {
            let shown = if field == "depth_mm" {
                mm(v)
            } else {
                v.to_degrees()
            };
            if !v.is_finite() || v < 0.0 {
                return Err(CrackError::NotFiniteNonNegative {
                    field,
                    value: shown,
                });
            }
        }
        for (field, v) in [
            ("crack_width_mm", self.width),
            ("end_depth_mm", self.end_depth),
        ] {
            if let Some(v) = v
                && (!v.is_finite() || v < 0.0)
            {
                return Err(CrackError::NotFiniteNonNegative {
                    field,
                    value: mm(v),
                });
            }
        }
        if tooth.method != Method::Improved {
            return Err(CrackError::Method);
        }
        if self.direction > FRAC_PI_2 + 1e-12 {
            return Err(CrackError::Direction(self.direction.to_degrees()));
        }
        let (min, max) = position_range(tooth);
        if self.position < min - 1e-12 || self.position > max + 1e-12 {
            return Err(CrackError::Position {
                value: self.position.to_degrees(),
                min: min.to_degrees(),
                max: max.to_degrees(),
            });
        }
        let lc = self.crack_width(face);
        if lc > face * (1.0 + 1e-12) {
            return Err(CrackError::Width {
                value: mm(lc),
                face: mm(face),
            });
        }
        if lc < face
            && let Some(qe) = self.end_depth
            && qe > 0.0
        {
            return Err(CrackError::EndDepthWithPartialWidth(mm(qe)));
        }
        let limit = depth_limit(tooth, self.direction, self.position);
        for (field, q) in [
            ("depth_mm", self.depth),
            ("end_depth_mm", self.resolved_end_depth(face)),
        ] {
            if q > limit {
                return Err(CrackError::TooDeep {
                    field,
                    value: mm(q),
                    limit: mm(limit),
                    direction_deg: self.direction.to_degrees(),
                    position_deg: self.position.to_degrees(),
                });
            }
        }
        Ok(())
    }
}

/// Range of the initial-position angle ψ over the transition curve (rad).
pub fn position_range(tooth: &ToothModel) -> (f64, f64) {
    let g = &tooth.geom;
    (
        g.fillet_normal_angle(g.pressure_angle),
        g.fillet_normal_angle(FRAC_PI_2),
    )
}

/// The crack's starting point Q for a position ψ: (γ_Q, point).
pub fn start_point(tooth: &ToothModel, position: f64) -> (f64, ProfilePoint) {
    let g = &tooth.geom;
    let gamma = bisect(g.pressure_angle, FRAC_PI_2, |gm| {
        g.fillet_normal_angle(gm) - position
    })
    .unwrap_or(if position < 1.0 {
        g.pressure_angle
    } else {
        FRAC_PI_2
    });
    (gamma, g.fillet(gamma))
}

/// q1_max = x_Q / sin ν: depth at which the crack reaches the centre line (∞ for ν = 0).
pub fn q1_max(tooth: &ToothModel, direction: f64, position: f64) -> f64 {
    let (_, q) = start_point(tooth, position);
    if direction <= 0.0 {
        f64::INFINITY
    } else {
        q.x / direction.sin()
    }
}

/// The model's depth limit (see the module doc), metres.
pub fn depth_limit(tooth: &ToothModel, direction: f64, position: f64) -> f64 {
    if direction <= 0.0 {
        return f64::INFINITY;
    }
    let x_tip = tooth.point(2.0).x;
    q1_max(tooth, direction, position) + (1.0 - MIN_TIP_LIGAMENT) * x_tip / direction.sin()
}

/// How a weakened section's effective width (per unit face width) follows from the
/// profile half-thickness `x` at height `y`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Section {
    /// Stage 1, eq. (17): width h_q + x.
    Shadow { h_q: f64 },
    /// Stage 2 between the centre-line crossing and the tip, eq. (19).
    Ramp { h_q: f64, y_max: f64, y_p: f64 },
    /// Stage 2 above the tip, eq. (19): width x − h_q.
    Ligament { h_q: f64 },
}

impl Section {
    /// Effective section width.
    #[inline]
    pub fn width(&self, x: f64, y: f64) -> f64 {
        match *self {
            Section::Shadow { h_q } => h_q + x,
            Section::Ramp { h_q, y_max, y_p } => x - (y - y_max) * h_q / (y_p - y_max),
            Section::Ligament { h_q } => x - h_q,
        }
    }
}

/// The weakened sections of one crack depth on a tooth, in the profile parameter `s`.
#[derive(Debug, Clone, PartialEq)]
pub struct CrackSections {
    /// Regions `(s_a, s_b, rule)` in ascending order, not overlapping.
    pub regions: Vec<(f64, f64, Section)>,
    /// Above this parameter the tooth is severed (eq. 19's zero branch); 2.0 or more
    /// when a ligament remains up to the tip.
    pub severed_above: f64,
    /// h_q of eq. (18) or stage 2 (m).
    pub h_q: f64,
    /// Which stage (1 or 2).
    pub stage: u8,
}

impl CrackSections {
    /// Builds the sections for depth `q` (no validation: callers validate the spec).
    pub fn new(tooth: &ToothModel, q: f64, direction: f64, position: f64) -> Self {
        let (_, pq) = start_point(tooth, position);
        let s_q = tooth.s_at_y(pq.y);
        let (sn, cn) = direction.sin_cos();
        let q1 = if sn > 0.0 { pq.x / sn } else { f64::INFINITY };
        let mut regions = Vec::new();
        if q <= 0.0 {
            return Self {
                regions,
                severed_above: f64::INFINITY,
                h_q: pq.x,
                stage: 1,
            };
        }
        if q <= q1 {
            let h_q = pq.x - q * sn;
            let s_p = tooth.s_at_y(pq.y - q * cn);
            let s_g = tooth.s_where_half_thickness(h_q, s_q);
            if s_g > s_p {
                regions.push((s_p, s_g, Section::Shadow { h_q }));
            }
            Self {
                regions,
                severed_above: f64::INFINITY,
                h_q,
                stage: 1,
            }
        } else {
            let q2 = q - q1;
            let h_q = q2 * sn;
            let y_max = pq.y - q1 * cn;
            let y_p = y_max + q2 * cn;
            let s_max = tooth.s_at_y(y_max);
            let s_p = tooth.s_at_y(y_p);
            let s_g = tooth.s_where_half_thickness(h_q, tooth.s_root());
            if s_p > s_max && y_p > y_max {
                regions.push((s_max, s_p.min(s_g), Section::Ramp { h_q, y_max, y_p }));
            }
            if s_g > s_p {
                regions.push((s_p, s_g, Section::Ligament { h_q }));
            }
            let severed = if s_g < 2.0 { s_g } else { f64::INFINITY };
            Self {
                regions,
                severed_above: severed,
                h_q,
                stage: 2,
            }
        }
    }

    /// Correction to the healthy moments from one profile node (its parameter `s`,
    /// point, and quadrature weight already including dy/ds), added into `acc`.
    #[inline]
    pub fn accumulate(&self, s: f64, p: &ProfilePoint, y0: f64, wdy: f64, acc: &mut Moments) {
        for &(a, b, rule) in &self.regions {
            if s >= a && s < b {
                let w = rule.width(p.x, p.y).max(1e-12 * p.x);
                let yp = p.y - y0;
                let d_inv_i = 12.0 / (w * w * w) - 1.5 / (p.x * p.x * p.x);
                acc[0] += wdy * d_inv_i;
                acc[1] += wdy * d_inv_i * yp;
                acc[2] += wdy * d_inv_i * yp * yp;
                acc[3] += wdy * (1.0 / w - 0.5 / p.x);
                return;
            }
        }
    }

    /// Breakpoints where the correction's integrand is not smooth.
    pub fn breakpoints(&self) -> impl Iterator<Item = f64> + '_ {
        self.regions.iter().flat_map(|&(a, b, _)| [a, b])
    }
}

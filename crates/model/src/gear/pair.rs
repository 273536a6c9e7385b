//! A meshing gear pair: mesh timing (contact ratio, start of active profile, contact
//! parameters of both teeth along the mesh), single-pair stiffness (eqs. 5, 15, 16) and
//! the contact grid on which the stiffness table of [`super::tvms`] is built.
//!
//! Timing (no profile shift, standard centre distance; reference sheet): with θ the
//! pinion rotation since a pair entered contact, tan α_p1 = tan α_s1 + θ and
//! tan α_p2 = (a sin α − r_b1 tan α_p1) / r_b2; the contact parameter of each tooth is
//! β_i = tan α_pi − θ_bi. A pair stays in contact for ε·T of pinion rotation, where
//! T = 2π/N1 is the mesh period. The pair enters contact at the driven gear's tip.

use super::crack::{CrackSections, CrackSpec};
use super::geometry::{GearGeometry, ProfilePoint};
use super::profile::{Contact, Method, Moments, ToothCompliance, ToothModel};
use crate::quad::GaussLegendre;

/// Default number of nodes of the contact grid over one pair's contact.
pub const DEFAULT_GRID_NODES: usize = 1024;

/// Gauss order on the short intervals between contact-grid nodes.
const SHORT_ORDER: usize = 4;
/// Gauss order on sub-intervals split at crack breakpoints and on the root panels.
const LONG_ORDER: usize = 6;
/// Largest panel (in the profile parameter) below the lowest contact point.
const ROOT_PANEL: f64 = 0.02;

/// A gear pair ready to evaluate mesh stiffness: the one-time setup per gear pair.
#[derive(Debug, Clone)]
pub struct GearPair {
    /// Driving gear (gear 1).
    pub pinion: ToothModel,
    /// Driven gear (gear 2): the one that may carry the crack.
    pub gear: ToothModel,
    /// Centre distance a (m).
    pub center_distance: f64,
    /// Contact ratio ε.
    pub contact_ratio: f64,
    /// Mesh period T = 2π/N1 (rad of pinion rotation).
    pub mesh_period: f64,
    /// tan α_s1 at the start of contact.
    tan_start: f64,
    /// Hertzian compliance per unit face width (eq. 7).
    hertz: f64,
    /// Cached timing constants: a·sin α, r_b1, r_b2, θ_b1, θ_b2.
    timing: [f64; 5],
    /// Contact grid and the cracked gear's quadrature cache.
    pub(crate) grid: ContactGrid,
}

/// Precomputed contact data on a uniform grid of pinion rotation over [0, ε·T].
#[derive(Debug, Clone)]
pub(crate) struct ContactGrid {
    /// Rotation since the pair entered contact (rad), ascending.
    pub theta: Vec<f64>,
    /// Hertz + pinion tooth compliance per unit width at each node.
    pub pinion_side: Vec<f64>,
    /// Driven-gear contact at each node.
    pub gear_contact: Vec<Contact>,
    /// Healthy moments of the driven tooth up to each contact.
    pub gear_moments: Vec<Moments>,
    /// Driven-gear healthy compliance at each node.
    pub gear_healthy: Vec<ToothCompliance>,
    /// Driven-gear profile parameter of each contact.
    pub gear_s: Vec<f64>,
    /// Quadrature nodes (s, point, weight·dy/ds) between successive contacts in
    /// ascending `s`: interval `i` (0 = from the root to the lowest contact) owns
    /// `nodes[offsets[i]..offsets[i + 1]]`, and bounds `(lo[i], hi[i])`.
    pub nodes: Vec<(f64, ProfilePoint, f64)>,
    pub offsets: Vec<usize>,
    pub bounds: Vec<(f64, f64)>,
}

/// Error building a gear pair.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PairError {
    /// Contact ratio outside the range the model handles (1..3).
    #[error("contact ratio {0:.4} is outside the range 1..3 that the mesh model handles")]
    ContactRatio(f64),
    /// The contact reaches below a tooth's involute start (interference).
    #[error("the contact reaches below the involute start of the {0}-tooth gear (interference)")]
    Interference(u32),
}

impl GearPair {
    /// Sets up the pair (tooth tables, timing, contact grid).
    pub fn new(
        pinion: &GearGeometry,
        gear: &GearGeometry,
        method: Method,
    ) -> Result<Self, PairError> {
        Self::with_grid(pinion, gear, method, DEFAULT_GRID_NODES)
    }

    /// As [`GearPair::new`] with a chosen contact-grid size.
    pub fn with_grid(
        pinion: &GearGeometry,
        gear: &GearGeometry,
        method: Method,
        nodes: usize,
    ) -> Result<Self, PairError> {
        let p = ToothModel::new(pinion, method);
        let g = ToothModel::new(gear, method);
        let alpha = pinion.pressure_angle;
        let a = pinion.pitch_radius() + gear.pitch_radius();
        let (ra1, rb1) = (pinion.addendum_radius(), pinion.base_radius());
        let (ra2, rb2) = (gear.addendum_radius(), gear.base_radius());
        let l1 = (ra1 * ra1 - rb1 * rb1).sqrt();
        let l2 = (ra2 * ra2 - rb2 * rb2).sqrt();
        let eps =
            (l1 + l2 - a * alpha.sin()) / (std::f64::consts::PI * pinion.module * alpha.cos());
        if !(1.0..3.0).contains(&eps) {
            return Err(PairError::ContactRatio(eps));
        }
        let tan_start = (a * alpha.sin() - l2) / rb1;
        let e = pinion.youngs_modulus;
        let hertz = 4.0 * (1.0 - pinion.poisson * pinion.poisson) / (std::f64::consts::PI * e);
        let mut pair = Self {
            pinion: p,
            gear: g,
            center_distance: a,
            contact_ratio: eps,
            mesh_period: 2.0 * std::f64::consts::PI / pinion.teeth as f64,
            tan_start,
            hertz,
            timing: [
                a * alpha.sin(),
                rb1,
                rb2,
                pinion.base_half_angle(),
                gear.base_half_angle(),
            ],
            grid: ContactGrid::empty(),
        };
        // The pinion's lowest contact is at entry, the driven gear's at exit.
        if pair.contact_params(0.0).0 < pair.pinion.geom.tau_start() - 1e-12 {
            return Err(PairError::Interference(pinion.teeth));
        }
        if pair.contact_params(pair.contact_span()).1 < pair.gear.geom.tau_start() - 1e-12 {
            return Err(PairError::Interference(gear.teeth));
        }
        pair.grid = ContactGrid::build(&pair, nodes.max(8));
        Ok(pair)
    }

    /// Pinion rotation during which one pair stays in contact, ε·T (rad).
    pub fn contact_span(&self) -> f64 {
        self.contact_ratio * self.mesh_period
    }

    /// Contact parameters (β1, β2) at pinion rotation `theta` since the pair entered
    /// contact.
    #[inline]
    pub fn contact_params(&self, theta: f64) -> (f64, f64) {
        let [a_sin, rb1, rb2, tb1, tb2] = self.timing;
        let t1 = self.tan_start + theta;
        let t2 = (a_sin - rb1 * t1) / rb2;
        (t1 - tb1, t2 - tb2)
    }

    /// Hertzian compliance per unit face width.
    pub fn hertz_compliance(&self) -> f64 {
        self.hertz
    }

    /// Face width L (m).
    pub fn face_width(&self) -> f64 {
        self.pinion.geom.face_width
    }

    /// Healthy single-pair stiffness (N/m) at rotation `theta` since entering contact.
    #[inline]
    pub fn healthy_pair_stiffness(&self, theta: f64) -> f64 {
        let (b1, b2) = self.contact_params(theta);
        let c = self.hertz + self.pinion.compliance(b1).total() + self.gear.compliance(b2).total();
        self.face_width() / c
    }

    /// Healthy total mesh stiffness (N/m, eq. 6) at pinion angle `theta` measured from
    /// the moment some pair entered contact.
    pub fn healthy_tvms(&self, theta: f64) -> f64 {
        let t = theta.rem_euclid(self.mesh_period);
        let mut k = 0.0;
        let mut local = t;
        while local < self.contact_span() {
            k += self.healthy_pair_stiffness(local);
            local += self.mesh_period;
        }
        k
    }

    /// The healthy mesh stiffness over one mesh period at `samples` equally spaced
    /// angles from the entry of a pair into contact (written into `out`).
    pub fn healthy_curve_into(&self, out: &mut [f64]) {
        let n = out.len();
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.healthy_tvms(self.mesh_period * i as f64 / n as f64);
        }
    }

    /// Cracked single-pair stiffness per unit width at every contact-grid node, summed
    /// over the face as eq. (20) for crack `spec` (validated by the caller), written into
    /// `out` (N/m). `slices` is the number of slices across the face width.
    pub fn cracked_pair_curve(&self, spec: &CrackSpec, slices: usize, out: &mut Vec<f64>) {
        let face = self.face_width();
        let n = self.grid.theta.len();
        out.clear();
        out.resize(n, 0.0);
        // Distinct slice depths with their share of the face (a uniform crack is one).
        let mut depths: Vec<(f64, f64)> = Vec::new();
        if spec.is_uniform(face) {
            depths.push((spec.depth, face));
        } else {
            let dz = face / slices.max(1) as f64;
            for i in 0..slices.max(1) {
                let q = spec.depth_at((i as f64 + 0.5) * dz, face);
                match depths.iter_mut().find(|(d, _)| *d == q) {
                    Some(e) => e.1 += dz,
                    None => depths.push((q, dz)),
                }
            }
        }
        let mut corr = vec![[0.0; 4]; n];
        for &(q, width) in &depths {
            let sections = CrackSections::new(&self.gear, q, spec.direction, spec.position);
            self.grid
                .crack_corrections(&self.gear, &sections, &mut corr);
            for j in 0..n {
                let c = &self.grid.gear_contact[j];
                if self.grid.gear_s[j] > sections.severed_above {
                    continue; // eq. (19) zero branch: this slice carries nothing
                }
                let mut m = self.grid.gear_moments[j];
                for i in 0..4 {
                    m[i] += corr[j][i];
                }
                let healthy_s0 = self.grid.gear_moments[j][3];
                let tc = self.gear.beam_compliance(c, &m, healthy_s0);
                let total = self.grid.pinion_side[j] + tc.total();
                if total.is_finite() && total > 0.0 {
                    out[j] += width / total;
                }
            }
        }
    }
}

impl ContactGrid {
    fn empty() -> Self {
        Self {
            theta: vec![],
            pinion_side: vec![],
            gear_contact: vec![],
            gear_moments: vec![],
            gear_healthy: vec![],
            gear_s: vec![],
            nodes: vec![],
            offsets: vec![0],
            bounds: vec![],
        }
    }

    fn build(pair: &GearPair, n: usize) -> Self {
        let span = pair.contact_span();
        let mut g = Self::empty();
        for j in 0..n {
            let th = span * j as f64 / (n - 1) as f64;
            let (b1, b2) = pair.contact_params(th);
            g.theta.push(th);
            g.pinion_side
                .push(pair.hertz + pair.pinion.compliance(b1).total());
            let c = pair.gear.contact(b2);
            let m = pair.gear.moments_to(b2);
            g.gear_healthy.push(pair.gear.beam_compliance(&c, &m, m[3]));
            g.gear_contact.push(c);
            g.gear_moments.push(m);
            g.gear_s.push(pair.gear.s_of_tau(b2));
        }
        // Quadrature nodes in ascending s: contacts run from the tip (j = 0) down.
        let tooth = &pair.gear;
        let short = GaussLegendre::new(SHORT_ORDER);
        let long = GaussLegendre::new(LONG_ORDER);
        let push = |gl: &GaussLegendre, a: f64, b: f64, nodes: &mut Vec<_>| {
            gl.for_each(a, b, |s, w| {
                let p = tooth.point(s);
                nodes.push((s, p, w * p.dy));
            });
        };
        let mut lo = tooth.s_root();
        for j in (0..n).rev() {
            let hi = g.gear_s[j];
            if j == n - 1 {
                // Root to the lowest contact: panels, split at the involute start.
                for (a, b) in [(lo, 1.0f64.max(lo)), (1.0f64.max(lo), hi)] {
                    let k = ((b - a) / ROOT_PANEL).ceil().max(1.0) as usize;
                    for i in 0..k {
                        let (pa, pb) = (
                            a + (b - a) * i as f64 / k as f64,
                            a + (b - a) * (i + 1) as f64 / k as f64,
                        );
                        if pb > pa {
                            push(&long, pa, pb, &mut g.nodes);
                        }
                    }
                }
            } else {
                push(&short, lo, hi, &mut g.nodes);
            }
            g.offsets.push(g.nodes.len());
            g.bounds.push((lo, hi));
            lo = hi;
        }
        g
    }

    /// Crack corrections of the section moments for every contact node (same order as
    /// `theta`), cumulative from the root.
    fn crack_corrections(&self, tooth: &ToothModel, sec: &CrackSections, out: &mut [Moments]) {
        let n = self.theta.len();
        let mut bps: Vec<f64> = sec.breakpoints().collect();
        bps.sort_by(f64::total_cmp);
        let long = GaussLegendre::new(LONG_ORDER);
        let mut acc = [0.0; 4];
        for (i, &(lo, hi)) in self.bounds.iter().enumerate() {
            let inside: Vec<f64> = bps.iter().copied().filter(|&b| b > lo && b < hi).collect();
            if inside.is_empty() {
                for &(s, ref p, w) in &self.nodes[self.offsets[i]..self.offsets[i + 1]] {
                    sec.accumulate(s, p, tooth.y0, w, &mut acc);
                }
            } else {
                let mut a = lo;
                for b in inside.into_iter().chain(std::iter::once(hi)) {
                    let k = ((b - a) / ROOT_PANEL).ceil().max(1.0) as usize;
                    for m in 0..k {
                        let (pa, pb) = (
                            a + (b - a) * m as f64 / k as f64,
                            a + (b - a) * (m + 1) as f64 / k as f64,
                        );
                        long.for_each(pa, pb, |s, w| {
                            let p = tooth.point(s);
                            sec.accumulate(s, &p, tooth.y0, w * p.dy, &mut acc);
                        });
                    }
                    a = b;
                }
            }
            // Interval i ends at the contact with index n - 1 - i.
            out[n - 1 - i] = acc;
        }
    }
}

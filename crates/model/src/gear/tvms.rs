//! Time-varying mesh stiffness over a whole revolution of the driven gear, as the rotor
//! model looks it up every time step.
//!
//! The table stores two single-pair curves on the contact grid of [`GearPair`]: the
//! healthy pair and the pair whose driven tooth carries the crack. The total stiffness at
//! a pinion angle is the sum over the pairs in contact (eq. 6), each interpolated inside
//! its own contact interval, so the steps where a pair enters or leaves contact stay
//! sharp. Lookup is O(1): two or three linear interpolations.
//!
//! Angle convention: pinion angle θ1 = 0 is the instant the cracked tooth's pair enters
//! contact (at the driven tooth's tip). Pair n (any integer) enters contact at θ1 = n·T
//! and is the cracked one when n ≡ 0 (mod N2). The pattern repeats every N2·T of
//! pinion rotation, one revolution of the driven gear.

use super::crack::{CrackError, CrackSpec};
use super::pair::GearPair;

/// Default number of slices across the face width for cracks that vary along it
/// (converged: see the slice-count test).
pub const DEFAULT_SLICES: usize = 40;

/// Mesh stiffness as a function of pinion angle over one driven-gear revolution.
#[derive(Debug, Clone)]
pub struct MeshStiffness {
    period: f64,
    span: f64,
    step: f64,
    /// 1/(N2·T), 1/T, 1/step: the lookup multiplies (a division per use was half of
    /// its time, on the stepping loop's critical path).
    inv_rev: f64,
    inv_period: f64,
    inv_step: f64,
    driven_teeth: i64,
    healthy: Vec<f64>,
    cracked: Option<Vec<f64>>,
}

impl MeshStiffness {
    /// Builds the table for a pair and an optional crack on the driven gear.
    pub fn build(
        pair: &GearPair,
        crack: Option<&CrackSpec>,
        slices: usize,
    ) -> Result<Self, CrackError> {
        let n = pair.grid.theta.len();
        let face = pair.face_width();
        let healthy: Vec<f64> = (0..n)
            .map(|j| face / (pair.grid.pinion_side[j] + pair.grid.gear_healthy[j].total()))
            .collect();
        let cracked = match crack {
            Some(spec) if spec.depth > 0.0 || spec.resolved_end_depth(face) > 0.0 => {
                spec.validate(&pair.gear)?;
                if spec.crack_width(face) <= 0.0 {
                    None
                } else {
                    let mut out = Vec::with_capacity(n);
                    pair.cracked_pair_curve(spec, slices, &mut out);
                    Some(out)
                }
            }
            Some(spec) => {
                spec.validate(&pair.gear)?;
                None
            }
            None => None,
        };
        let step = pair.contact_span() / (n - 1) as f64;
        let teeth = pair.gear.geom.teeth as i64;
        Ok(Self {
            period: pair.mesh_period,
            span: pair.contact_span(),
            step,
            inv_rev: 1.0 / (pair.mesh_period * teeth as f64),
            inv_period: 1.0 / pair.mesh_period,
            inv_step: 1.0 / step,
            driven_teeth: teeth,
            healthy,
            cracked,
        })
    }

    /// Mesh period T (rad of pinion rotation).
    pub fn mesh_period(&self) -> f64 {
        self.period
    }

    /// Pinion rotation of one driven-gear revolution, N2·T.
    pub fn revolution(&self) -> f64 {
        self.period * self.driven_teeth as f64
    }

    /// True when the table carries a crack.
    pub fn is_cracked(&self) -> bool {
        self.cracked.is_some()
    }

    #[inline]
    fn pair_curve(&self, cracked: bool, local: f64) -> f64 {
        let curve = match (&self.cracked, cracked) {
            (Some(c), true) => c,
            _ => &self.healthy,
        };
        let u = (local * self.inv_step).clamp(0.0, (curve.len() - 1) as f64);
        let k = (u as usize).min(curve.len() - 2);
        let f = u - k as f64;
        curve[k] + f * (curve[k + 1] - curve[k])
    }

    /// Total mesh stiffness (N/m) at pinion angle `theta` (rad, any real value).
    ///
    /// Right-continuous: at a pair's entry the value includes the entering pair, at its
    /// exit it excludes the leaving one (each pair counts over [entry, exit)). An angle
    /// within [`SNAP`] mesh periods of a jump counts as on it, so that an angle computed
    /// as i·T (or i·T·p/m), which rounds a hair to either side, always lands on the same
    /// side of the jump.
    #[inline]
    pub fn at(&self, theta: f64) -> f64 {
        let rev = self.revolution();
        let th = theta - floor_fast(theta * self.inv_rev) * rev;
        let n = floor_fast(th * self.inv_period + SNAP);
        let mut pair = n as i64;
        let mut local = th - n * self.period;
        let mut k = 0.0;
        let exit = self.span - SNAP * self.period;
        while local < exit {
            // pair ∈ [−3, N2] here (th ∈ [0, rev) up to rounding): no integer division.
            debug_assert!(pair > -self.driven_teeth && pair < 2 * self.driven_teeth);
            let cracked = pair == 0 || pair == self.driven_teeth;
            k += self.pair_curve(cracked, local);
            pair -= 1;
            local += self.period;
        }
        k
    }

    /// Calls `f(pair, local, k)` for every pair in contact at pinion angle `theta`:
    /// the pair's index n (it entered contact at θ = n·T, so it meshes pinion tooth
    /// n mod N1 with driven tooth n mod N2), the rotation since it entered contact, and its
    /// stiffness. The plant's transmission error weights tooth errors by these.
    ///
    /// With `half_window` w > 0 each pair's stiffness is its mean over [θ − w, θ + w]
    /// (see [`MeshStiffness::at_window`]) and `local` is the middle of the window's part
    /// inside the contact; pairs are visited in descending order of n.
    #[inline]
    pub fn for_each_pair(&self, theta: f64, half_window: f64, mut f: impl FnMut(i64, f64, f64)) {
        let rev = self.revolution();
        let turns = floor_fast(theta * self.inv_rev);
        let th = theta - turns * rev;
        let base = turns as i64 * self.driven_teeth;
        let n = floor_fast(th * self.inv_period);
        let w = half_window.max(0.0);
        // Start one pair early: the pair about to enter may already lie inside the window.
        let mut pair = n as i64 + 1;
        let mut local = th - n * self.period - self.period;
        let inv_2w = if w > 0.0 { 0.5 / w } else { 0.0 };
        while local < self.span + w {
            // pair ∈ [−3, N2 + 1] here (th ∈ [0, rev) up to rounding): no integer division.
            debug_assert!(pair > -self.driven_teeth && pair < 2 * self.driven_teeth);
            let cracked = pair == 0 || pair == self.driven_teeth;
            if w == 0.0 {
                // Right-continuous, as `at`: [entry, exit) with the same snap.
                let snap = SNAP * self.period;
                if local >= -snap && local < self.span - snap {
                    let l = local.max(0.0);
                    f(base + pair, l, self.pair_curve(cracked, l));
                }
            } else {
                let lo = (local - w).max(0.0);
                let hi = (local + w).min(self.span);
                if hi > lo {
                    let mid = 0.5 * (lo + hi);
                    f(
                        base + pair,
                        mid,
                        (hi - lo) * inv_2w * self.pair_curve(cracked, mid),
                    );
                }
            }
            pair -= 1;
            local += self.period;
        }
    }

    /// Mean total mesh stiffness (N/m) over pinion angles [θ − w, θ + w]: each pair's
    /// share of the window times its stiffness at the middle of that share (exact for a
    /// pair curve linear over the window). The time stepping uses the mean over one step
    /// (w = Ω·dt/2) instead of the value at the step's end: a pair entering or leaving
    /// contact is a jump, and a point sample places it anywhere within the step, an error
    /// of first order in dt; the window mean keeps it where it is (second order).
    #[inline]
    pub fn at_window(&self, theta: f64, half_window: f64) -> f64 {
        let mut k = 0.0;
        self.for_each_pair(theta, half_window, |_, _, kp| k += kp);
        k
    }

    /// Rotation during which one pair stays in contact, ε·T (rad).
    pub fn contact_span(&self) -> f64 {
        self.span
    }

    /// Integral of one pair's stiffness over its contact (trapezoid on the grid).
    fn pair_integral(curve: &[f64], step: f64) -> f64 {
        let n = curve.len();
        step * (curve.iter().sum::<f64>() - 0.5 * (curve[0] + curve[n - 1]))
    }

    /// Mean over whole mesh periods of the healthy gear (N/m).
    pub fn healthy_mean(&self) -> f64 {
        Self::pair_integral(&self.healthy, self.step) / self.period
    }

    /// The cracked tooth's loss of mesh stiffness: 1 − its pair's stiffness integrated
    /// over its contact / a healthy pair's (0 for a healthy table). What the vibration
    /// sees of a crack, whatever its depth, direction and width: the detector reports
    /// its severity in it.
    pub fn pair_loss(&self) -> f64 {
        match &self.cracked {
            Some(c) => {
                let h = Self::pair_integral(&self.healthy, self.step);
                1.0 - Self::pair_integral(c, self.step) / h
            }
            None => 0.0,
        }
    }

    /// Mean over the tables' averaging window: two mesh periods from the cracked
    /// tooth's entry into mesh (reference sheet). Over that window exactly one cracked
    /// contact and the equivalent of one healthy contact are seen.
    pub fn window_mean(&self) -> f64 {
        let h = Self::pair_integral(&self.healthy, self.step);
        let c = self
            .cracked
            .as_ref()
            .map_or(h, |c| Self::pair_integral(c, self.step));
        (h + c) / (2.0 * self.period)
    }
}

/// Angles within this many mesh periods of a pair's entry or exit count as on it (see
/// [`MeshStiffness::at`]): far above f64 rounding of i·T (1e-16 relative), far below any
/// physical scale (1e-9 T is 8e-11 rad at 55 teeth).
pub const SNAP: f64 = 1e-9;

/// ⌊x⌋ for |x| < 2⁶³ by truncation: `f64::floor` is a libm call on the baseline x86-64
/// target (no SSE4.1) and the stiffness lookup runs once per time step; `rem_euclid`
/// (fmod) was 4 % of the simulator's time. Out of range (never for shaft angles in
/// revolutions) it falls back to `floor`.
#[inline(always)]
fn floor_fast(x: f64) -> f64 {
    if x.abs() < 9.0e15 {
        let t = x as i64 as f64;
        if t > x { t - 1.0 } else { t }
    } else {
        x.floor()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn floor_fast_is_floor() {
        for x in [
            -3.5,
            -3.0,
            -1e-300,
            -0.0,
            0.0,
            0.3,
            1.0,
            2.999_999_999,
            1e12 + 0.5,
            -1e12 - 0.5,
            1e17,
            -1e17,
        ] {
            assert_eq!(super::floor_fast(x), x.floor(), "{x}");
        }
    }
}

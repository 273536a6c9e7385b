//! How much larger or smaller a crack shows on one tooth of the monitored (driven) gear
//! than on the model's ideal tooth, which is all the severity sweeps know.
//!
//! Why it matters: a crack takes a share of the stiffness of its tooth, and the force
//! that tooth then does not carry is that stiffness times the tooth's deflection less its
//! own error. At the paper's 50 N·m the mesh deflection is a few µm and a tooth's pitch
//! and profile errors 1-1.5 µm RMS, so the same crack shows up to half as large again,
//! or smaller, depending on the tooth it is on and on its neighbours, which share the
//! load in double contact (docs/detector.md, "Severity: coverage at geometries the sweep
//! does not hold": with the teeth's errors off the plant, the bias went away).
//!
//! What is done about it: the learnt template holds every tooth's errors, and
//! [`crate::predict::identify`] recovers them per tooth. The model says, to first order,
//! how each kind of deviation (position, profile, stiffness) on the cracked tooth and on
//! each neighbour changes the crack's amplitude on the signature: [`CrackInteraction`],
//! simulated once per reference (the crack at the signature's depth with one unit
//! deviation at a time). A tooth's gain is then 1 + Σ coefficient × its and its
//! neighbours' identified deviations; the severity reads the measured amplitude divided
//! by the gain of the tooth the matched filter's peak lag points at. The driving gear's
//! teeth change the cracked tooth's partner from one revolution to the next, so over the
//! averages they cancel to first order and are left out.

use crate::baseline::Template;
use crate::predict::{self, KINDS, Kernels, Source, UNIT};
use crate::sim_runs::SimRun;
use gearwatch_model::gear::CrackSpec;
use gearwatch_model::rotor::sim::{Block, SimError, SimOptions};
use gearwatch_model::rotor::{Gearbox, ToothDeviations};
use std::sync::Arc;

/// The driven teeth whose errors change the cracked tooth's share of the load, as
/// offsets from it: the one before, itself, the one after (below a contact ratio of 2
/// one neighbour at a time shares the load with it).
pub const OFFSETS: [i64; 3] = [-1, 0, 1];

/// Gains are held to this range. They are large: with the plant's errors a crack on one
/// tooth shows 0.16 times, on another 1.8 times, as large as on the ideal tooth
/// (`tests/tooth_gain.rs`: a tooth whose neighbours stand proud carries little of the
/// load). Below a tenth the first-order model is past its ground (the tooth leaves
/// contact), and dividing by it would only amplify the noise.
const BELIEVED: [f64; 2] = [0.1, 3.0];

/// The error a tooth's gain is taken to carry, by which the severity's range is
/// widened: the larger of 12 % of the gain and 0.2. In the model's own test
/// (`tests/tooth_gain.rs`: driven teeth with the plant's errors, no noise) the
/// first-order gain missed the simulated one by up to 0.17 on a tooth of gain 0.4 and by
/// 11 % on one of 2.8 (the readings that apply at each depth); the allowance is that
/// with some margin, the plant's noise and transfer path not counted.
pub fn gain_error(g: f64) -> f64 {
    (0.12 * g).max(0.2)
}

/// Gain `g` moved by its error towards larger (`larger`) or smaller gains, held above
/// the floor gains are held to: what the severity range's ends are read with.
pub fn widened(g: f64, larger: bool) -> f64 {
    let e = gain_error(g);
    (if larger { g + e } else { g - e }).max(BELIEVED[0])
}

/// The readings a gain is computed for: the amplitude on the reference's signature of
/// the crack at the signature's depth ([`Reading::Near`]) and of the deepest swept one
/// ([`Reading::NearDeepest`]), and that deepest crack's amplitude on the deep signature
/// ([`Reading::Deep`]). A crack's share of the load moves as it deepens (the tooth grows
/// compliant and its neighbours take more), and a deep crack's shape moves away from the
/// signature, so one gain does not serve every depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reading {
    Near = 0,
    NearDeepest = 1,
    Deep = 2,
}

/// Coefficients `[kind][offset]` of one reading: the relative change of the amplitude
/// (at the crack's lag) per SI unit of deviation of `kind` ([`predict::KINDS`]: position
/// m, profile m, relative stiffness) on the driven tooth at [`OFFSETS`]`[offset]` from
/// the cracked one.
pub type Coefficients = [[f64; OFFSETS.len()]; KINDS];

/// First-order effect of the driven teeth's deviations on a crack's amplitude, and the
/// kernels that identify those deviations from a learnt template, at one operating point.
#[derive(Debug, Clone)]
pub struct CrackInteraction {
    /// Per [`Reading`].
    pub coef: [Coefficients; 3],
    /// The depths (m) of the signature's crack and of the deepest swept one.
    pub depths: [f64; 2],
    /// One tooth's response per unit deviation at the point (the ideal model).
    pub kernels: Kernels,
}

/// One driven tooth's gains, per [`Reading`].
pub type ToothGains = [f64; 3];

/// What the reference's build hands over to [`CrackInteraction::build`]: its simulation
/// settings at the point (speed, load; the ideal model), the samples simulated per run,
/// the healthy run, the monitored channel, and how it makes a run's order-filtered
/// residual revolution against another (as its sweeps do).
pub(crate) struct Runs<'a> {
    pub gb: &'a Gearbox,
    pub opts: &'a SimOptions,
    pub samples: usize,
    pub healthy: &'a Block,
    pub channel: usize,
    pub residual: &'a dyn Fn(&Block, &Block) -> Vec<f64>,
}

/// The two cracks and two shapes a [`CrackInteraction`] is built from.
pub(crate) struct Cracks<'a> {
    /// The signature's crack and the deepest swept one.
    pub cracks: [CrackSpec; 2],
    pub signature: &'a [f64],
    pub deep_signature: &'a [f64],
}

/// ⟨x, s⟩ / ‖s‖: the matched amplitude at lag 0.
fn project(x: &[f64], s: &[f64]) -> f64 {
    let norm = s.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
    x.iter().zip(s).map(|(a, b)| a * b).sum::<f64>() / norm
}

impl CrackInteraction {
    /// Simulates both cracks alone and with one unit deviation of each kind on each
    /// tooth of [`OFFSETS`], against that deviation alone: 29 runs, plus the 7 of the
    /// kernels.
    pub(crate) fn build(runs: &Runs, c: &Cracks) -> Result<Self, SimError> {
        let teeth = runs.gb.teeth()[1] as usize;
        let mut opts = runs.opts.clone();
        // Kept for the other channels' references of this point (`sim_runs`).
        let simulate = |opts: &SimOptions| -> Result<Arc<SimRun>, SimError> {
            crate::sim_runs::run(runs.gb, opts, runs.samples)
        };
        // (crack, shape) of each reading.
        let readings = [(0, c.signature), (1, c.signature), (1, c.deep_signature)];
        opts.tooth_deviations = None;
        let mut nominal = Vec::with_capacity(2);
        for crack in c.cracks {
            opts.crack = Some(crack);
            nominal.push((runs.residual)(&simulate(&opts)?.block, runs.healthy));
        }
        let a0 = readings.map(|(k, shape)| project(&nominal[k], shape));
        if a0.iter().any(|a| a.abs() < 1e-300) {
            return Err(SimError::Invalid(
                "a crack shows nothing on its signature".into(),
            ));
        }
        let mut coef = [[[0.0; OFFSETS.len()]; KINDS]; 3];
        for kind in 0..KINDS {
            for (i, o) in OFFSETS.iter().enumerate() {
                let mut one = vec![0.0; teeth];
                one[o.rem_euclid(teeth as i64) as usize] = UNIT[kind];
                let mut d = ToothDeviations::default();
                match kind {
                    0 => d.position[1] = one,
                    1 => d.profile[1] = one,
                    _ => d.stiffness[1] = one,
                }
                opts.tooth_deviations = Some(Arc::new(d));
                opts.crack = None;
                let deviated = simulate(&opts)?;
                let mut revs = Vec::with_capacity(2);
                for crack in c.cracks {
                    opts.crack = Some(crack);
                    revs.push((runs.residual)(&simulate(&opts)?.block, &deviated.block));
                }
                for (r, (k, shape)) in readings.iter().enumerate() {
                    coef[r][kind][i] = (project(&revs[*k], shape) - a0[r]) / a0[r] / UNIT[kind];
                }
            }
        }
        let kernels = Kernels::build(
            runs.gb,
            (runs.opts.speed_rpm, runs.opts.load_nm),
            runs.channel,
            None,
            &[],
        )?;
        Ok(Self {
            coef,
            depths: c.cracks.map(|k| k.depth),
            kernels,
        })
    }

    /// Per driven tooth (the model's numbering), the factors by which its own and its
    /// neighbours' deviations, identified from a learnt `template` (`bins` per
    /// revolution, its baseline's whitening `weights` per order), multiply a crack's
    /// amplitude on it, per [`Reading`], held to [`BELIEVED`]. None when the template
    /// gives no equations (nothing learnt).
    pub fn gains(
        &self,
        template: &Template,
        bins: usize,
        weights: &[f64],
    ) -> Option<Vec<ToothGains>> {
        let g = self.first_order_gains(template, bins, weights)?;
        Some(
            g.into_iter()
                .map(|t| t.map(|g| g.clamp(BELIEVED[0], BELIEVED[1])))
                .collect(),
        )
    }

    /// [`CrackInteraction::gains`] as the first-order model gives them, unbounded (a
    /// tooth the model has pulled rather than pushed reads below 0).
    pub fn first_order_gains(
        &self,
        template: &Template,
        bins: usize,
        weights: &[f64],
    ) -> Option<Vec<ToothGains>> {
        let spectra = predict::identify(&[Source {
            template,
            bins,
            weights,
            kernels: &self.kernels,
        }])?;
        let dev: Vec<Vec<f64>> = (0..KINDS).map(|k| spectra.teeth_values(1, k)).collect();
        let n = dev[0].len() as i64;
        let gain = |j: i64, coef: &Coefficients| {
            let mut g = 1.0;
            for (k, dev) in dev.iter().enumerate() {
                for (i, o) in OFFSETS.iter().enumerate() {
                    g += coef[k][i] * dev[(j + o).rem_euclid(n) as usize];
                }
            }
            g
        };
        Some(
            (0..n)
                .map(|j| self.coef.each_ref().map(|c| gain(j, c)))
                .collect(),
        )
    }

    /// The gain on the signature for a crack of depth `q` (m): between the two depths'
    /// gains, linear in depth, held to the nearer one outside them.
    pub fn near_gain_at(&self, g: &ToothGains, q: f64) -> f64 {
        let [q0, q1] = self.depths;
        let t = if q1 > q0 {
            ((q - q0) / (q1 - q0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        g[Reading::Near as usize]
            + t * (g[Reading::NearDeepest as usize] - g[Reading::Near as usize])
    }
}

/// The driven tooth (the model's numbering) a crack found at correlation lag `lag` of
/// `bins` per revolution is on: the signature has its cracked tooth at bin 0, and tooth
/// j meshes j pitches after tooth 0.
pub fn tooth_at_lag(lag: usize, bins: usize, teeth: usize) -> usize {
    ((lag as f64 * teeth as f64 / bins as f64).round() as usize) % teeth.max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lag_names_the_tooth_it_falls_on() {
        // 75 teeth on 1024 bins: tooth 1 at 13.65, the last at 1010.3.
        assert_eq!(tooth_at_lag(0, 1024, 75), 0);
        assert_eq!(tooth_at_lag(14, 1024, 75), 1);
        assert_eq!(tooth_at_lag(1010, 1024, 75), 74);
        assert_eq!(tooth_at_lag(1020, 1024, 75), 0);
    }
}

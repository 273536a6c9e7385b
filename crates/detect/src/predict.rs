//! The healthy template at an operating point never learnt, predicted from the baselines
//! learnt elsewhere: the plant's deviations identified as per-tooth quantities, and the
//! model's response to them computed at the new point.
//!
//! Why it can be done: what a learnt template holds is the plant's response to what the
//! model lacks, and most of that is tooth by tooth: each tooth's position error
//! (pitch and runout), its profile form, its mesh stiffness. The model is linear in those
//! and periodic in the mesh, so tooth j's response is tooth 0's shifted by j pitches: in
//! the orders of that gear's revolution, the template is Σ_kind K_kind(m) · A_kind(m mod N),
//! K the model's response to one tooth's unit deviation (its *kernel*, simulated here at
//! the operating point) and A the discrete Fourier transform of the teeth's deviations,
//! periodic in the order with the number of teeth N. Every order m, m ± N, m ± 2N, ... in
//! the band sees the same A: a handful of equations per residue for three unknowns, solved
//! by least squares, weighted by the baseline's null power. At a new speed or load the
//! kernels are simulated there and the same A give the template (outside the band the
//! source saw, too); the stiffness kernel carries the load (a stiffness deviation's force
//! is proportional to the tooth's deflection).
//!
//! What it cannot know: a transfer path that differs from the model's (the plant's
//! bearings), which changes the kernels' ratio from one speed to the next near
//! resonances; a load-dependent profile, which at one load is a profile bump like any
//! other; second-order products of the teeth's errors (at the hunting orders neither gear
//! has on its own); the estimation noise of the source template. How large that error is
//! in the judge's units, and why the monitor does not judge with a predicted template
//! yet: docs/detector.md, "An operating point never learnt".

use super::baseline::Template;
use super::resample::{AngleResampler, BAND_FRACTION, bins_for};
use gearwatch_model::rotor::sim::{Block, SimError, SimOptions, Simulator};
use gearwatch_model::rotor::{Gearbox, ToothDeviations};
use rustfft::FftPlanner;
use rustfft::num_complex::Complex64;
use std::sync::Arc;

/// Kinds of tooth deviation identified: position error, profile bump, stiffness.
pub const KINDS: usize = 3;

/// The unit deviations the kernels are simulated with (small enough to stay linear:
/// about the plant's own errors). Position and profile in m, stiffness relative.
pub const UNIT: [f64; KINDS] = [1e-6, 1e-6, 0.01];

/// One tooth's response kernels at one operating point, on the monitored channel.
#[derive(Debug, Clone)]
pub struct Kernels {
    pub speed_rpm: f64,
    pub load_nm: f64,
    teeth: [u32; 2],
    /// Highest order in band, per gear (orders of that gear's revolution).
    max_order: [usize; 2],
    /// `[gear][kind][m]`: Fourier coefficient of order m of the response over one
    /// revolution of that gear to a deviation of its tooth 0, per SI unit of it (m/s²
    /// per m, or per unit relative stiffness; simulated at [`UNIT`] and scaled).
    k: [[Vec<Complex64>; KINDS]; 2],
    /// Largest relative change of a kernel between its last two simulated revolutions
    /// (how far from steady state the transient left it).
    pub settled: f64,
    /// The integrator's time step used (s): kernels compared across speeds share it.
    pub time_step: f64,
}

impl Kernels {
    /// Simulates the detector's (ideal) model at (rpm, N·m) with one tooth deviation at a
    /// time, against the model without: 7 runs of about three revolutions each.
    /// `time_step`: the integrator step to use (None: chosen from the speed).
    /// `bearings`: the bearings' stiffness multipliers the model is run with (empty:
    /// nominal).
    pub fn build(
        gb: &Gearbox,
        (speed_rpm, load_nm): (f64, f64),
        channel: usize,
        time_step: Option<f64>,
        bearings: &[[f64; 2]],
    ) -> Result<Self, SimError> {
        let teeth = gb.teeth();
        let mut opts = SimOptions::nominal(gb);
        opts.speed_rpm = speed_rpm;
        opts.load_nm = load_nm;
        opts.time_step = time_step;
        let with_bearings = |d: ToothDeviations| ToothDeviations {
            bearing_scale: bearings.to_vec(),
            ..d
        };
        opts.tooth_deviations = Some(Arc::new(with_bearings(ToothDeviations::default())));
        let mut healthy_sim = Simulator::new(gb, &opts)?;
        let fs = healthy_sim.sample_rate();
        let dt = healthy_sim.time_step();
        opts.time_step = Some(dt);
        let channel = channel.min(healthy_sim.channels() - 1);
        let f = gear_hz(speed_rpm, teeth);
        // Two driven revolutions to settle (the start's transient dies out within
        // about one), then three of the slower gear's: two whole ones after the
        // resampler's start, the last kept and compared with the one before.
        let n = (fs * (2.0 / f[1] + 3.2 / f[0].min(f[1]))).ceil() as usize;
        let mut healthy = Block::default();
        healthy_sim.run(n, &mut healthy);
        let mut k: [[Vec<Complex64>; KINDS]; 2] = Default::default();
        let mut settled: f64 = 0.0;
        let mut planner = FftPlanner::<f64>::new();
        let max_order = [0, 1].map(|g| (BAND_FRACTION * fs / f[g]).floor() as usize);
        for g in 0..2 {
            let bins = ((1.2 * fs / f[g]).ceil() as usize)
                .next_power_of_two()
                .max(64);
            let fft = planner.plan_fft_forward(bins);
            for kind in 0..KINDS {
                let mut d = ToothDeviations::default();
                let one = vec![UNIT[kind]];
                match kind {
                    0 => d.position[g] = one,
                    1 => d.profile[g] = one,
                    _ => d.stiffness[g] = one,
                }
                opts.tooth_deviations = Some(Arc::new(with_bearings(d)));
                // Kept for the other channels' kernels of this point (`sim_runs`).
                let run = crate::sim_runs::run(gb, &opts, n)?;
                let block = &run.block;
                let r: Vec<f64> = block.channels[channel]
                    .iter()
                    .zip(&healthy.channels[channel])
                    .map(|(a, b)| a - b)
                    .collect();
                let mut revs: Vec<Vec<f64>> = Vec::new();
                let mut rs = AngleResampler::new(bins, 1);
                rs.push(&block.angle[g], &[&r], |rev| {
                    revs.push(rev.signals[0].clone())
                });
                let [.., prev, last] = revs.as_slice() else {
                    return Err(SimError::Invalid(format!(
                        "kernel run at {speed_rpm} rpm too short: {} revolutions",
                        revs.len()
                    )));
                };
                let spectrum = |x: &[f64]| {
                    let mut buf: Vec<Complex64> =
                        x.iter().map(|v| Complex64::new(*v, 0.0)).collect();
                    fft.process(&mut buf);
                    buf.truncate(max_order[g] + 1);
                    let s = 1.0 / (bins as f64 * UNIT[kind]);
                    buf.iter_mut().for_each(|c| *c *= s);
                    buf
                };
                let (a, b) = (spectrum(prev), spectrum(last));
                let norm = b.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
                let diff = a
                    .iter()
                    .zip(&b)
                    .map(|(x, y)| (x - y).norm_sqr())
                    .sum::<f64>()
                    .sqrt();
                settled = settled.max(diff / norm.max(1e-300));
                k[g][kind] = b;
            }
        }
        Ok(Self {
            speed_rpm,
            load_nm,
            teeth,
            max_order,
            k,
            settled,
            time_step: dt,
        })
    }
}

/// Rotation frequencies (Hz) of the driving and the driven gear at `speed_rpm`.
fn gear_hz(speed_rpm: f64, teeth: [u32; 2]) -> [f64; 2] {
    let f1 = speed_rpm / 60.0;
    [f1, f1 * teeth[0] as f64 / teeth[1] as f64]
}

fn gcd(mut a: usize, mut b: usize) -> usize {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// The teeth's deviations in the order domain: per gear, per residue r of the order
/// modulo its number of teeth (0..=N/2; the rest are conjugates), per kind, the discrete
/// Fourier transform of the teeth's values (SI: m of position or profile, relative
/// stiffness; the kernels are per SI unit).
#[derive(Debug, Clone)]
pub struct ToothSpectra {
    teeth: [u32; 2],
    a: [Vec<[Complex64; KINDS]>; 2],
    /// Equations used and the weighted misfit over the weighted data (0: every order
    /// explained), of the least squares.
    pub equations: usize,
    pub misfit: f64,
}

/// Hunting-cycle geometry of a pair: driven revolutions per cycle and, per gear, the
/// hunting order of its order 1.
fn cycle(teeth: [u32; 2]) -> (usize, [usize; 2]) {
    let (n1, n2) = (teeth[0] as usize, teeth[1] as usize);
    let g = gcd(n1, n2);
    let h = n1 / g;
    (h, [n2 / g, h])
}

/// A template's cycle spectrum: its constant term over the `h` slots as one signal of
/// h·bins samples, transformed, scaled by 1/(h·bins).
fn cycle_spectrum(t: &Template, bins: usize) -> Vec<Complex64> {
    let mut buf: Vec<Complex64> = t
        .coef
        .iter()
        .flat_map(|c| c[0].iter().map(|v| Complex64::new(*v, 0.0)))
        .collect();
    let n = buf.len();
    FftPlanner::<f64>::new()
        .plan_fft_forward(n)
        .process(&mut buf);
    let s = 1.0 / n as f64;
    buf.iter_mut().for_each(|c| *c *= s);
    debug_assert_eq!(n, t.coef.len() * bins);
    buf
}

/// A learnt template and what it was learnt at, for [`identify`].
pub struct Source<'a> {
    pub template: &'a Template,
    pub bins: usize,
    /// The baseline's whitening weights per driven order (inverse null power; empty:
    /// every order weighs the same).
    pub weights: &'a [f64],
    pub kernels: &'a Kernels,
}

/// Identifies the teeth's deviations from one or more learnt templates by least squares
/// on the kernels at their points (each order weighted by its baseline's whitening
/// weight, a small ridge keeping a residue's kinds defined when its kernels are nearly
/// parallel).
pub fn identify(sources: &[Source]) -> Option<ToothSpectra> {
    identify_with_residual(sources).map(|(s, _)| s)
}

/// [`identify`], and the weighted residual of every equation (re, im, ...): what the
/// bearings' identification minimises.
fn identify_with_residual(sources: &[Source]) -> Option<(ToothSpectra, Vec<f64>)> {
    identify_inner(sources, None)
}

/// What a tooth's deviation of each kind is expected to be, RMS over the teeth (m, m,
/// relative): a gear of ISO 1328 grade 6-7 of this size (docs/model.md, "Plant").
pub const PRIOR_RMS: [f64; KINDS] = [3e-6, 1.5e-6, 0.03];

/// [`identify`] as a posterior mode: the kinds' kernels are nearly parallel at one
/// speed, so how the fit splits a residue between them is decided by the ridge; here
/// each unknown is held towards 0 by its prior size ([`PRIOR_RMS`]) against the noise
/// the plain fit leaves (its residual per real equation).
pub fn identify_map(sources: &[Source]) -> Option<ToothSpectra> {
    let (first, r) = identify_inner(sources, None)?;
    let unknowns = 2 * KINDS * first.a.iter().map(Vec::len).sum::<usize>();
    let dof = r.len().saturating_sub(unknowns).max(1);
    let noise = r.iter().map(|v| v * v).sum::<f64>() / dof as f64;
    identify_inner(sources, Some(noise)).map(|(s, _)| s)
}

/// The ridge on an unknown of `kind` on a gear of `teeth` teeth: relative to its own
/// diagonal `d`, or, given the noise per real equation, the noise over the prior
/// variance of one real part of A (n·σ²/2 for a transform over n teeth).
fn ridge(d: f64, noise: Option<f64>, kind: usize, teeth: u32) -> f64 {
    match noise {
        None => 1e-3 * d + 1e-300,
        Some(v) => v / (teeth as f64 * PRIOR_RMS[kind].powi(2) / 2.0) + 1e-300,
    }
}

fn identify_inner(sources: &[Source], noise: Option<f64>) -> Option<(ToothSpectra, Vec<f64>)> {
    let teeth = sources.first()?.kernels.teeth;
    let (h, step) = cycle(teeth);
    let mut normal: [Vec<(nalgebra::SMatrix<f64, 6, 6>, nalgebra::SVector<f64, 6>)>; 2] =
        [0, 1].map(|g| vec![Default::default(); teeth[g] as usize / 2 + 1]);
    let (mut data, mut equations) = (0.0, 0usize);
    let mut rows: Vec<(usize, usize, [Complex64; KINDS], Complex64, f64)> = Vec::new();
    for s in sources {
        let c = cycle_spectrum(s.template, s.bins);
        let k = s.kernels;
        let driven_max = (s.bins / 2).saturating_sub(1).min(k.max_order[1]);
        for g in 0..2 {
            let n = teeth[g] as usize;
            for m in 1..=k.max_order[g] {
                let p = m * step[g];
                if p / h > driven_max || p % step[0] == 0 && p % step[1] == 0 || m % n == 0 {
                    // beyond the band; shared by both gears; a tooth harmonic (the
                    // teeth's mean, a constant transmission error: mesh harmonics only).
                    continue;
                }
                let w = s
                    .weights
                    .get((p as f64 / h as f64).round() as usize)
                    .copied()
                    .unwrap_or(1.0)
                    .max(0.0);
                let r = m % n;
                let (r, flip) = if r <= n / 2 {
                    (r, false)
                } else {
                    (n - r, true)
                };
                let conj = |z: Complex64| if flip { z.conj() } else { z };
                let kr = [0, 1, 2].map(|t| conj(k.k[g][t][m]));
                rows.push((g, r, kr, conj(c[p]), w));
            }
        }
    }
    for &(g, r, kr, y, w) in &rows {
        let (mut re, mut im) = (
            nalgebra::SVector::<f64, 6>::zeros(),
            nalgebra::SVector::<f64, 6>::zeros(),
        );
        for t in 0..KINDS {
            re[2 * t] = kr[t].re;
            re[2 * t + 1] = -kr[t].im;
            im[2 * t] = kr[t].im;
            im[2 * t + 1] = kr[t].re;
        }
        let (a, b) = &mut normal[g][r];
        *a += w * (re * re.transpose() + im * im.transpose());
        *b += w * (re * y.re + im * y.im);
        data += w * y.norm_sqr();
        equations += 1;
    }
    // The orders both gears have (multiples of `both`): their residues are reached by
    // no other order, and both gears' teeth show there together, so they are solved
    // jointly per class c = (order / both) mod gcd, six unknowns.
    let gg = gcd(teeth[0] as usize, teeth[1] as usize);
    let both = h * step[0];
    let mut joint: Vec<(nalgebra::SMatrix<f64, 12, 12>, nalgebra::SVector<f64, 12>)> =
        vec![Default::default(); gg / 2 + 1];
    let mut shared_rows: Vec<(usize, [Complex64; 2 * KINDS], Complex64, f64)> = Vec::new();
    for s in sources {
        let c = cycle_spectrum(s.template, s.bins);
        let k = s.kernels;
        let driven_max = (s.bins / 2).saturating_sub(1).min(k.max_order[1]);
        let mut p = both;
        while p / h <= driven_max {
            let (m1, m2) = (p / step[0], p / step[1]);
            let class = (p / both) % gg;
            if class != 0 && m1 <= k.max_order[0] && m2 <= k.max_order[1] {
                let (class, flip) = if class <= gg / 2 {
                    (class, false)
                } else {
                    (gg - class, true)
                };
                let conj = |z: Complex64| if flip { z.conj() } else { z };
                let w = s.weights.get(p / h).copied().unwrap_or(1.0).max(0.0);
                let mut kr = [Complex64::new(0.0, 0.0); 2 * KINDS];
                for t in 0..KINDS {
                    kr[t] = conj(k.k[0][t][m1]);
                    kr[KINDS + t] = conj(k.k[1][t][m2]);
                }
                shared_rows.push((class, kr, conj(c[p]), w));
            }
            p += both;
        }
    }
    for &(class, kr, y, w) in &shared_rows {
        let (mut re, mut im) = (
            nalgebra::SVector::<f64, 12>::zeros(),
            nalgebra::SVector::<f64, 12>::zeros(),
        );
        for t in 0..2 * KINDS {
            re[2 * t] = kr[t].re;
            re[2 * t + 1] = -kr[t].im;
            im[2 * t] = kr[t].im;
            im[2 * t + 1] = kr[t].re;
        }
        let (a, b) = &mut joint[class];
        *a += w * (re * re.transpose() + im * im.transpose());
        *b += w * (re * y.re + im * y.im);
        data += w * y.norm_sqr();
        equations += 1;
    }
    let mut out: [Vec<[Complex64; KINDS]>; 2] = [Vec::new(), Vec::new()];
    for g in 0..2 {
        for (a, b) in &normal[g] {
            // The ridge is relative to each unknown's own diagonal: the kinds' kernels
            // are per SI unit and differ by ten orders of magnitude (per metre of
            // position, per unit of relative stiffness).
            let mut a = *a;
            for i in 0..6 {
                a[(i, i)] += ridge(a[(i, i)], noise, i / 2, teeth[g]);
            }
            let x = a.cholesky().map(|c| c.solve(b)).unwrap_or_default();
            out[g].push([0, 1, 2].map(|t| Complex64::new(x[2 * t], x[2 * t + 1])));
        }
    }
    for (class, (a, b)) in joint.iter().enumerate().skip(1) {
        let mut a = *a;
        for i in 0..12 {
            let (g, kind) = (i / (2 * KINDS), (i / 2) % KINDS);
            a[(i, i)] += ridge(a[(i, i)], noise, kind, teeth[g]);
        }
        let x = a.cholesky().map(|c| c.solve(b)).unwrap_or_default();
        let r = [
            class * teeth[0] as usize / gg,
            class * teeth[1] as usize / gg,
        ];
        for g in 0..2 {
            out[g][r[g]] = [0, 1, 2].map(|t| {
                let i = 2 * (g * KINDS + t);
                Complex64::new(x[i], x[i + 1])
            });
        }
    }
    let spectra = ToothSpectra {
        teeth,
        a: out,
        equations,
        misfit: 0.0,
    };
    let mut residual = Vec::with_capacity(2 * (rows.len() + shared_rows.len()));
    for &(g, r, kr, y, w) in &rows {
        let fit: Complex64 = (0..KINDS).map(|t| kr[t] * spectra.a[g][r][t]).sum();
        let e = (y - fit) * w.sqrt();
        residual.extend([e.re, e.im]);
    }
    for &(class, kr, y, w) in &shared_rows {
        let r = [
            class * teeth[0] as usize / gg,
            class * teeth[1] as usize / gg,
        ];
        let fit: Complex64 = (0..2 * KINDS)
            .map(|i| kr[i] * spectra.a[i / KINDS][r[i / KINDS]][i % KINDS])
            .sum();
        let e = (y - fit) * w.sqrt();
        residual.extend([e.re, e.im]);
    }
    let misfit = residual.iter().map(|v| v * v).sum::<f64>();
    Some((
        ToothSpectra {
            misfit: misfit / data.max(1e-300),
            ..spectra
        },
        residual,
    ))
}

impl ToothSpectra {
    /// Gear `g`'s teeth's deviations of `kind` (SI), tooth by tooth in the model's
    /// numbering ([`ToothDeviations`]): the inverse transform of A over the teeth. Their
    /// mean is not identified (a mean position error is no transmission error at all, a
    /// mean profile is a mesh harmonic like the model's own): the values sum to 0.
    pub fn teeth_values(&self, g: usize, kind: usize) -> Vec<f64> {
        let n = self.teeth[g] as usize;
        (0..n)
            .map(|j| {
                (1..n)
                    .map(|r| {
                        let w = std::f64::consts::TAU * (r * j % n) as f64 / n as f64;
                        (self.at(g, r, kind) * Complex64::from_polar(1.0, w)).re
                    })
                    .sum::<f64>()
                    / n as f64
            })
            .collect()
    }

    /// A's value at order m of gear g (conjugate symmetric; 0 at the tooth harmonics).
    fn at(&self, g: usize, m: usize, kind: usize) -> Complex64 {
        let n = self.teeth[g] as usize;
        let r = m % n;
        if r == 0 {
            Complex64::new(0.0, 0.0)
        } else if r <= n / 2 {
            self.a[g][r][kind]
        } else {
            self.a[g][n - r][kind].conj()
        }
    }

    /// The template's constant term over the hunting cycle at the kernels' point,
    /// `bins` per slot: `[slot][bin]`.
    fn cycle_at(&self, k: &Kernels, bins: usize) -> Vec<Vec<f64>> {
        let (h, step) = cycle(self.teeth);
        let len = h * bins;
        let mut c = vec![Complex64::new(0.0, 0.0); len];
        let driven_max = (bins / 2).saturating_sub(1).min(k.max_order[1]);
        for g in 0..2 {
            for m in 1..=k.max_order[g] {
                let p = m * step[g];
                if p / h > driven_max {
                    break;
                }
                let v: Complex64 = (0..KINDS).map(|t| k.k[g][t][m] * self.at(g, m, t)).sum();
                c[p] += v;
                c[len - p] += v.conj();
            }
        }
        FftPlanner::<f64>::new()
            .plan_fft_inverse(len)
            .process(&mut c);
        c.chunks(bins)
            .map(|s| s.iter().map(|z| z.re).collect())
            .collect()
    }

    /// The template at the point of `k[1]`, with its speed terms from the kernels at
    /// that speed × (1 − scale) (`k[0]`) and × (1 + scale) (`k[2]`): the quadratic
    /// through the three, in u = δ / scale as [`Template`] has it.
    pub fn template(&self, k: [&Kernels; 3], bins: usize, scale: f64) -> Template {
        self.template_with_step(k, bins, scale, scale)
    }

    /// [`ToothSpectra::template`] with the side kernels at the speed × (1 ± `step`)
    /// instead of ± `scale`, the quadratic rescaled to u = δ / scale. A learnt
    /// template's scale (the speed's fluctuation, about 0.2 %) is too small a step for
    /// kernels whose own revolution-to-revolution scatter is 2-3 %: the difference would
    /// be that scatter, several times the true speed term.
    pub fn template_with_step(
        &self,
        k: [&Kernels; 3],
        bins: usize,
        step: f64,
        scale: f64,
    ) -> Template {
        let (f1, f2) = (scale / step, (scale / step).powi(2));
        let [lo, mid, hi] = k.map(|k| self.cycle_at(k, bins));
        let coef = (0..mid.len())
            .map(|s| {
                let c0 = mid[s].clone();
                let c1: Vec<f64> = hi[s]
                    .iter()
                    .zip(&lo[s])
                    .map(|(a, b)| 0.5 * (a - b) * f1)
                    .collect();
                let c2: Vec<f64> = hi[s]
                    .iter()
                    .zip(&lo[s])
                    .zip(&mid[s])
                    .map(|((a, b), m)| (0.5 * (a + b) - m) * f2)
                    .collect();
                [c0, c1, c2]
            })
            .collect();
        Template { coef, scale }
    }
}

/// Everything a prediction at one point needs from the model: kernels at the speed and
/// at the speed × (1 ± `scale`), one time step for all three.
pub fn kernels_at(
    gb: &Gearbox,
    point: (f64, f64),
    channel: usize,
    scale: f64,
    bearings: &[[f64; 2]],
) -> Result<[Kernels; 3], SimError> {
    let mid = Kernels::build(gb, point, channel, None, bearings)?;
    let dt = Some(mid.time_step);
    let lo = Kernels::build(
        gb,
        (point.0 * (1.0 - scale), point.1),
        channel,
        dt,
        bearings,
    )?;
    let hi = Kernels::build(
        gb,
        (point.0 * (1.0 + scale), point.1),
        channel,
        dt,
        bearings,
    )?;
    Ok([lo, mid, hi])
}

/// Angle-domain points per revolution at `speed_rpm` (as the reference has them).
pub fn bins_at(gb: &Gearbox, speed_rpm: f64) -> usize {
    bins_for(speed_rpm, gb.teeth(), gb.simulation.output_rate)
}

/// The model's steady residual with tooth deviations `d` (the model with them minus the
/// model without, both with `d`'s bearings) per slot of the hunting cycle at `point`,
/// `bins` per slot: a template of constant terms (its reference in the tests: what a
/// gearbox with exactly these deviations would have the detector learn). Simulates a
/// hunting cycle and two revolutions, twice.
pub fn simulate_template(
    gb: &Gearbox,
    d: &ToothDeviations,
    (speed_rpm, load_nm): (f64, f64),
    channel: usize,
    bins: usize,
    time_step: Option<f64>,
) -> Result<Template, SimError> {
    let teeth = gb.teeth();
    let (h, _) = cycle(teeth);
    let mut o = SimOptions::nominal(gb);
    (o.speed_rpm, o.load_nm, o.time_step) = (speed_rpm, load_nm, time_step);
    o.tooth_deviations = Some(Arc::new(ToothDeviations {
        bearing_scale: d.bearing_scale.clone(),
        ..ToothDeviations::default()
    }));
    let mut ideal = Simulator::new(gb, &o)?;
    o.time_step = Some(ideal.time_step());
    o.tooth_deviations = Some(Arc::new(d.clone()));
    let mut dev = Simulator::new(gb, &o)?;
    let channel = channel.min(ideal.channels() - 1);
    let f2 = gear_hz(speed_rpm, teeth)[1];
    let n = (ideal.sample_rate() * (h as f64 + 2.5) / f2).ceil() as usize;
    let (mut a, mut b) = (Block::default(), Block::default());
    ideal.run(n, &mut a);
    dev.run(n, &mut b);
    let r: Vec<f64> = b.channels[channel]
        .iter()
        .zip(&a.channels[channel])
        .map(|(x, y)| x - y)
        .collect();
    let mut slots: Vec<Option<Vec<f64>>> = vec![None; h];
    let mut rs = AngleResampler::new(bins, 1);
    rs.push(&b.angle[1], &[&r], |rev| {
        // The first revolution still carries the start's transient.
        if rev.index >= 1 {
            slots[rev.index.rem_euclid(h as i64) as usize] = Some(rev.signals[0].clone());
        }
    });
    let coef = slots
        .into_iter()
        .map(|s| {
            s.map(|s| [s, vec![0.0; bins], vec![0.0; bins]])
                .ok_or_else(|| SimError::Invalid("hunting cycle not simulated whole".into()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Template { coef, scale: 1.0 })
}

/// A learnt template and the kernels at its point ([`identify_with_bearings`]).
pub struct Learnt<'a> {
    pub template: &'a Template,
    pub bins: usize,
    pub weights: &'a [f64],
    pub kernels: &'a Kernels,
}

/// What one learnt template says of the plant: its teeth and its bearings.
#[derive(Debug, Clone)]
pub struct Identified {
    pub spectra: ToothSpectra,
    /// The bearings' stiffness multipliers [x, y], driving shaft first.
    pub bearings: Vec<[f64; 2]>,
    /// The weighted misfit after each step: nominal bearings first.
    pub misfits: Vec<f64>,
}

/// Identifies the bearings' radial stiffnesses with the teeth (variable projection:
/// for given bearings the teeth are the linear least squares of [`identify`] on the
/// kernels with those bearings; the bearings, as log-multipliers, by Gauss-Newton steps
/// on the remaining misfit, the Jacobian by forward differences). The bearings are the
/// transfer path between the mesh and the sensor: a kernel computed with the nominal
/// ones is off near every resonance they move, and at a new speed that error lands on
/// other orders. Each step builds 1 + 2·bearings sets of kernels (about half a second
/// each at 1000 rpm, Intel Xeon @ 2.60 GHz).
pub fn identify_with_bearings(
    gb: &Gearbox,
    learnt: &[Learnt],
    channel: usize,
    steps: usize,
) -> Result<Identified, SimError> {
    let nb = gb.bearings();
    let np = 2 * nb;
    let eval = |beta: &[f64]| -> Result<(ToothSpectra, Vec<f64>), SimError> {
        let bearings: Vec<[f64; 2]> = (0..nb)
            .map(|b| [beta[2 * b].exp(), beta[2 * b + 1].exp()])
            .collect();
        let kernels = learnt
            .iter()
            .map(|l| {
                let k = l.kernels;
                Kernels::build(
                    gb,
                    (k.speed_rpm, k.load_nm),
                    channel,
                    Some(k.time_step),
                    &bearings,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let sources: Vec<Source> = learnt
            .iter()
            .zip(&kernels)
            .map(|(l, k)| Source {
                template: l.template,
                bins: l.bins,
                weights: l.weights,
                kernels: k,
            })
            .collect();
        identify_with_residual(&sources)
            .ok_or_else(|| SimError::Invalid("no learnt template".into()))
    };
    let mut beta = vec![0.0; np];
    let (mut best, mut r) = eval(&beta)?;
    let mut misfits = vec![best.misfit];
    let mut mu = 1e-3;
    const H: f64 = 0.01;
    for _ in 0..steps {
        let mut jac = nalgebra::DMatrix::<f64>::zeros(r.len(), np);
        for i in 0..np {
            let mut b = beta.clone();
            b[i] += H;
            let (_, ri) = eval(&b)?;
            for (row, (a, c)) in ri.iter().zip(&r).enumerate() {
                jac[(row, i)] = (a - c) / H;
            }
        }
        let jt = jac.transpose();
        let jtj = &jt * &jac;
        let jtr = &jt * nalgebra::DVector::from_column_slice(&r);
        let mut improved = false;
        for _ in 0..4 {
            let mut a = jtj.clone();
            for i in 0..np {
                a[(i, i)] += mu * jtj[(i, i)].max(1e-300);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-&jtr))) else {
                mu *= 10.0;
                continue;
            };
            // At most 20 % per step, and multipliers within 0.5-2.
            let cap = step.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let f = if cap > 0.2 { 0.2 / cap } else { 1.0 };
            let trial: Vec<f64> = beta
                .iter()
                .zip(step.iter())
                .map(|(b, s)| (b + f * s).clamp(-std::f64::consts::LN_2, std::f64::consts::LN_2))
                .collect();
            let (sp, rp) = eval(&trial)?;
            if sp.misfit < best.misfit {
                (beta, best, r) = (trial, sp, rp);
                mu = (mu / 10.0).max(1e-6);
                improved = true;
                break;
            }
            mu *= 10.0;
        }
        misfits.push(best.misfit);
        if !improved {
            break;
        }
    }
    Ok(Identified {
        spectra: best,
        bearings: (0..nb)
            .map(|b| [beta[2 * b].exp(), beta[2 * b + 1].exp()])
            .collect(),
        misfits,
    })
}

//! The Newmark step chosen from the speed and the model, so that the output RMS is
//! converged at every operating speed.
//!
//! Average-acceleration Newmark is the trapezoidal rule, i.e. the bilinear transform: the
//! discrete transfer function of the linear part at frequency ω is the continuous one at
//! ω̃ = (2/h)·tan(ωh/2) > ω. The output error is largest where mesh harmonics sit on a
//! resonance's flank, so it depends on the speed (at 12 steps per output sample: 0.1 % of
//! the RMS at 800 rpm, 3.9 % at 2400 rpm; `cargo test --release --test timestep`).
//!
//! The rule computes the periodic steady state of the healthy, ideal gearbox at the
//! speed by harmonic balance, both for the continuous system and for the Newmark step h,
//! and takes the fewest steps per output sample (even, at least [`MIN_STEPS`]) whose RMS
//! differs from the continuous one by at most [`TARGET`]. The mesh is a rank-one term,
//! so the balance reduces to the mesh deflection's harmonics p_n:
//!
//!   p_n + g(ω_n)·Σ_m S_{n−m}·p_m = a·δ_n0,   u_n = −Σ_m S_{n−m}·p_m,
//!   y_c,n = −ω_n²·h_c(ω_n)·u_n,
//!
//! with S_k the harmonics of k(θ) − k̄, g and h_c the responses of vᵀq and of channel c's
//! displacement to the mesh force (from the eigenbasis, gyroscopic terms at the speed
//! included). For the step h, every ω_n in g, h_c and ω² becomes ω̃_n and S_k carries the
//! one-step averaging of the stiffness, sinc(k·f_m·h). The output power is Σ over n ≠ 0
//! of the decimator's gain² times Σ_c |y_c,n|². The plant's deviations and a crack add
//! lines the balance does not carry; their convergence is measured in the same test.

use super::eigenbasis::Eigenbasis;
use super::linalg::EigenError;
use super::reduce::ReducedModel;
use crate::signal::decimate::cascade_gain;
use faer::prelude::*;
use faer::{Mat, c64};

/// Fewest steps per output sample. The balance leaves out effects of the discrete step
/// it does not model (the sampled stiffness's aliases, the plant's lines): measured at 12
/// steps they are up to ±0.6 % of the RMS (h², so 0.3 % at 16).
pub const MIN_STEPS: usize = 16;
/// Most steps per output sample the rule will choose.
pub const MAX_STEPS: usize = 96;
/// Steps per output sample when no eigenbasis exists to predict from.
pub const FALLBACK_STEPS: usize = 32;
/// Relative RMS error the step may leave against the continuous steady state.
pub const TARGET: f64 = 0.0035;
/// Highest frequency kept in the balance (Hz), and at most this many harmonics.
const BALANCE_HZ: f64 = 40_000.0;
const MAX_HARMONICS: usize = 160;

/// The stiffness variation's complex harmonics S_k, k = 0, 1, …, from `samples` of k(θ)
/// at equal angles over one mesh period (N/m; S_0 = 0: the mean is in the model).
pub fn stiffness_harmonics(samples: &[f64]) -> Vec<c64> {
    let m = samples.len();
    let mean = samples.iter().sum::<f64>() / m.max(1) as f64;
    let mut buf: Vec<rustfft::num_complex::Complex<f64>> = samples
        .iter()
        .map(|x| rustfft::num_complex::Complex::new(x - mean, 0.0))
        .collect();
    rustfft::FftPlanner::new()
        .plan_fft_forward(m)
        .process(&mut buf);
    buf[..=m / 2]
        .iter()
        .map(|z| c64::new(z.re, z.im) / m as f64)
        .collect()
}

/// Residues of the responses to the mesh force: row 0 is vᵀq, rows 1.. the channels'
/// displacements. H_r(s) = Σ_j c_rj/(s − μ_j) (+ the conjugate term for a pair).
struct Responses {
    mu: Vec<c64>,
    pair: Vec<bool>,
    c: Vec<Vec<c64>>,
}

impl Responses {
    fn new(basis: &Eigenbasis, red: &ReducedModel) -> Self {
        let n = basis.n;
        let rows: Vec<Vec<f64>> = std::iter::once(red.mesh.clone())
            .chain(
                (0..red.channel_rows.nrows())
                    .map(|c| (0..n).map(|i| red.channel_rows[(c, i)]).collect()),
            )
            .collect();
        let c = rows
            .iter()
            .map(|l| {
                (0..basis.len())
                    .map(|j| {
                        let (x, y) = (basis.x(j), basis.y(j));
                        let lx: c64 = (0..n).map(|i| x[i] * (l[i] / basis.scale[i])).sum();
                        let yb: c64 = (0..n).map(|i| y[n + i] * red.mesh[i]).sum();
                        lx * yb
                    })
                    .collect()
            })
            .collect();
        Self {
            mu: basis.mu.clone(),
            pair: basis.weight.iter().map(|w| *w > 1.5).collect(),
            c,
        }
    }

    /// H_r(iω).
    fn at(&self, r: usize, w: f64) -> c64 {
        let s = c64::new(0.0, w);
        let mut h = c64::new(0.0, 0.0);
        for (j, c) in self.c[r].iter().enumerate() {
            h += c / (s - self.mu[j]);
            if self.pair[j] {
                h += c.conj() / (s - self.mu[j].conj());
            }
        }
        h
    }
}

/// Output power of the periodic steady state (arbitrary scale): continuous when `h` is
/// None, else for the Newmark step h with `steps` per output sample.
fn steady_power(
    resp: &Responses,
    s: &[c64],
    f_mesh: f64,
    fs: f64,
    h: Option<(f64, usize)>,
) -> Result<f64, EigenError> {
    let nmax = ((BALANCE_HZ / f_mesh) as usize)
        .clamp(1, MAX_HARMONICS)
        .min((s.len().saturating_sub(1)) / 2);
    let dim = 2 * nmax + 1;
    let wn = |n: i64| std::f64::consts::TAU * n as f64 * f_mesh;
    let warp = |w: f64| match h {
        Some((h, _)) => 2.0 / h * (0.5 * w * h).tan(),
        None => w,
    };
    let sk = |k: i64| -> c64 {
        let v = if k >= 0 {
            s[k as usize]
        } else {
            s[(-k) as usize].conj()
        };
        match h {
            Some((h, _)) if k != 0 => {
                let x = std::f64::consts::PI * k as f64 * f_mesh * h;
                v * (x.sin() / x)
            }
            _ => v,
        }
    };
    let g: Vec<c64> = (0..dim)
        .map(|i| resp.at(0, warp(wn(i as i64 - nmax as i64))))
        .collect();
    let a = Mat::from_fn(dim, dim, |i, j| {
        let d = if i == j {
            c64::new(1.0, 0.0)
        } else {
            c64::new(0.0, 0.0)
        };
        d + g[i] * sk(i as i64 - j as i64)
    });
    let b = Mat::from_fn(dim, 1, |i, _| c64::new(f64::from(i == nmax), 0.0));
    let p = a.partial_piv_lu().solve(&b);
    let ratio = h.map_or(MAX_STEPS, |(_, r)| r);
    let mut power = 0.0;
    for i in (0..dim).filter(|&i| i != nmax) {
        let n = i as i64 - nmax as i64;
        let u: c64 = (0..dim)
            .map(|j| -sk(n - (j as i64 - nmax as i64)) * p[(j, 0)])
            .sum();
        let w = warp(wn(n));
        let gain = cascade_gain(ratio, fs, n.unsigned_abs() as f64 * f_mesh);
        for r in 1..resp.c.len() {
            power += gain * gain * (resp.at(r, w) * u * (w * w)).norm_sqr();
        }
    }
    if power.is_finite() {
        Ok(power)
    } else {
        Err(EigenError(
            "harmonic balance did not give a finite power".into(),
        ))
    }
}

/// What the rule found at one operating speed.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// Steps per output sample chosen (even).
    pub steps: usize,
    /// (steps per output sample, predicted relative RMS error) for each step tried.
    pub tried: Vec<(usize, f64)>,
}

/// The steps per output sample for the reduced model `red`, from its eigenbasis at the
/// speed (`basis`), mesh frequency `f_mesh` (Hz), output rate `fs` and stiffness
/// harmonics `s` ([`stiffness_harmonics`]).
pub fn choose(
    red: &ReducedModel,
    basis: &Eigenbasis,
    f_mesh: f64,
    fs: f64,
    s: &[c64],
) -> Result<Choice, EigenError> {
    let resp = Responses::new(basis, red);
    let exact = steady_power(&resp, s, f_mesh, fs, None)?;
    let error = |steps: usize| -> Result<f64, EigenError> {
        let h = 1.0 / (steps as f64 * fs);
        Ok((steady_power(&resp, s, f_mesh, fs, Some((h, steps)))? / exact).sqrt() - 1.0)
    };
    let e0 = error(MIN_STEPS)?;
    let mut tried = vec![(MIN_STEPS, e0)];
    if e0.abs() <= TARGET {
        return Ok(Choice {
            steps: MIN_STEPS,
            tried,
        });
    }
    // Second order: start where the h² law puts the target, then walk up.
    let guess = (MIN_STEPS as f64 * (e0.abs() / TARGET).sqrt()).ceil() as usize;
    let mut steps = (guess.div_ceil(2) * 2).clamp(MIN_STEPS + 2, MAX_STEPS);
    loop {
        let e = error(steps)?;
        tried.push((steps, e));
        if e.abs() <= TARGET || steps >= MAX_STEPS {
            return Ok(Choice { steps, tried });
        }
        steps += 2;
    }
}

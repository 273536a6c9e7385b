//! The simulated vibration response against the paper's section 4 and against itself
//! time-step convergence, the reduction against the full model, the healthy
//! and cracked spectra, the once-per-revolution impulses, and the indicator trends.
//!
//! Records are 0.9 s long where spectra are read: exactly one hunting period (11 driven
//! and 15 driving revolutions at 1000 rpm), so f1, f2 and the mesh harmonics fall on bins.

#![allow(clippy::needless_range_loop)]

mod common;
use common::crack;
use gearwatch::config::Config;
use gearwatch::gear::CrackSpec;
use gearwatch::rotor::sim::{Block, SimOptions, Simulator};
use gearwatch::signal::spectrum::Spectrum;
use gearwatch::signal::stats::{kurtosis, rms};

const F1: f64 = 1000.0 / 60.0;
const F2: f64 = F1 * 55.0 / 75.0;
const FE: f64 = F1 * 55.0;

fn record(
    cfg: &Config,
    plant: bool,
    c: Option<CrackSpec>,
    seconds: f64,
    cutoff: Option<f64>,
) -> Vec<f64> {
    let mut o = SimOptions::nominal(&cfg.gearbox());
    o.plant = plant;
    o.crack = c;
    o.mode_cutoff_hz = cutoff;
    let mut sim = Simulator::new(&cfg.gearbox(), &o).unwrap();
    let mut b = Block::default();
    sim.run((seconds * sim.sample_rate()).round() as usize, &mut b);
    b.channels[sim.measurement].clone()
}

fn spectrum(x: &[f64]) -> Vec<f64> {
    let mut s = Spectrum::new(x.len());
    let mut a = Vec::new();
    s.amplitudes(x, &mut a);
    a
}

/// Amplitude at frequency f (Hz) of a spectrum of `n` samples at 10 kHz.
fn at(a: &[f64], n: usize, f: f64) -> f64 {
    a[(f * n as f64 / 1e4).round() as usize]
}

fn residual(x: &[f64], h: &[f64]) -> Vec<f64> {
    x.iter().zip(h).map(|(a, b)| a - b).collect()
}

#[test]
fn rms_converges_when_the_time_step_is_halved() {
    let cfg = Config::embedded();
    // The step the rule chooses at the default speed, and half of it.
    let dt = Simulator::new(&cfg.gearbox(), &SimOptions::nominal(&cfg.gearbox()))
        .unwrap()
        .time_step();
    let mut cfg = cfg.clone();
    cfg.simulation.time_step_s = dt;
    let mut fine = cfg.clone();
    fine.simulation.time_step_s = dt / 2.0;
    let cracked = Some(crack(3.0, 45.0, 35.0, None, None));
    for (plant, c) in [(false, None), (false, cracked), (true, cracked)] {
        let a = rms(&record(&cfg, plant, c, 0.5, None));
        let b = rms(&record(&fine, plant, c, 0.5, None));
        println!(
            "plant {plant}, crack {:?}: rms dt {a:.5}, dt/2 {b:.5}, change {:.3} %",
            c.is_some(),
            (a / b - 1.0) * 100.0
        );
        assert!((a / b - 1.0).abs() < 0.01, "rms {a} vs {b}");
    }
}

/// RMS at `steps` integration steps per output sample (dt = 1/(steps·10 kHz)).
fn rms_at_steps(cfg: &Config, steps: usize, plant: bool, rpm: f64) -> f64 {
    let mut c = cfg.clone();
    c.simulation.time_step_s = 1.0 / (steps as f64 * c.simulation.output_rate_hz);
    c.operating.speed_rpm = rpm;
    rms(&record(
        &c,
        plant,
        Some(crack(3.0, 45.0, 35.0, None, None)),
        0.5,
        None,
    ))
}

/// The error of the RMS against a fine reference (dt = 1/1.6 MHz) falls 4× per halving
/// of dt: second order, as Newmark's average acceleration is. (A point-sampled mesh
/// stiffness and a backward-difference ė12 gave first-order parts: 3.66× then 2.87×.)
/// (The step's convergence at every speed, 300–3000 rpm, is tests/timestep.rs.)
#[test]
fn time_step_error_is_second_order() {
    let cfg = Config::embedded();
    for plant in [false, true] {
        // At 1100 rpm, where the step error is large (a mesh harmonic on a resonance's
        // flank): at 1000 rpm with the plant, errors of both signs nearly cancel and the
        // ratio says nothing.
        let reference = rms_at_steps(&cfg, 160, plant, 1100.0);
        let err: Vec<f64> = [10, 20, 40]
            .iter()
            .map(|&s| (rms_at_steps(&cfg, s, plant, 1100.0) / reference - 1.0).abs())
            .collect();
        println!(
            "plant {plant}: RMS error vs dt = 6.25e-7 s: {:.3} % (1e-5 s), {:.3} % (5e-6 s), \
             {:.3} % (2.5e-6 s)",
            err[0] * 100.0,
            err[1] * 100.0,
            err[2] * 100.0
        );
        for w in err.windows(2) {
            let ratio = w[0] / w[1];
            assert!((3.2..5.5).contains(&ratio), "plant {plant}: ratio {ratio}");
        }
    }
}

#[test]
fn reduced_model_matches_the_full_model_in_time() {
    let cfg = Config::embedded();
    for c in [None, Some(crack(3.0, 45.0, 35.0, None, None))] {
        let full = record(&cfg, false, c, 0.2, Some(0.0));
        let red = record(&cfg, false, c, 0.2, None);
        let rel = rms(&residual(&red, &full)) / rms(&full);
        println!(
            "crack {:?}: rms(reduced − full) / rms(full) = {:.3} %",
            c.is_some(),
            rel * 100.0
        );
        assert!(rel < 0.01, "{rel}");
    }
}

#[test]
fn healthy_ideal_spectrum_is_mesh_harmonics_and_plant_adds_shaft_sidebands() {
    let cfg = Config::embedded();
    let x = record(&cfg, false, None, 0.9, None);
    let n = x.len();
    let a = spectrum(&x);
    // The five largest bins are mesh harmonics.
    let mut idx: Vec<usize> = (1..a.len()).collect();
    idx.sort_by(|&i, &j| a[j].total_cmp(&a[i]));
    for &i in &idx[..5] {
        let f = i as f64 * 1e4 / n as f64;
        let h = (f / FE).round();
        assert!(
            h >= 1.0 && (f - h * FE).abs() < 1.5,
            "peak at {f:.1} Hz is not a mesh harmonic"
        );
    }
    let mesh = at(&a, n, FE);
    let ideal_sb = at(&a, n, FE + F1).max(at(&a, n, FE - F1));
    let p = spectrum(&record(&cfg, true, None, 0.9, None));
    let plant_sb = at(&p, n, FE + F1).max(at(&p, n, FE - F1));
    println!("mesh line {mesh:.3}; f_e ± f1: ideal {ideal_sb:.2e}, plant {plant_sb:.3}");
    assert!(
        ideal_sb < 1e-6 * mesh,
        "the ideal gearbox has no shaft sidebands"
    );
    assert!(
        plant_sb > 1e-2 * mesh,
        "the plant's runout shows as f_e ± f1 sidebands"
    );
}

#[test]
fn cracked_response_has_impulses_per_driven_revolution_and_f2_sidebands() {
    let cfg = Config::embedded();
    let h = record(&cfg, false, None, 0.9, None);
    let x = record(
        &cfg,
        false,
        Some(crack(3.0, 45.0, 35.0, None, None)),
        0.9,
        None,
    );
    let r = residual(&x, &h);
    // Impulses: the residual's peak in each driven revolution sits at the same place,
    // one period (1/f2 = 0.0818 s) after the previous one.
    let per = 1e4 / F2;
    let peaks: Vec<f64> = (0..11)
        .map(|k| {
            let (a, b) = (
                (k as f64 * per) as usize,
                (((k + 1) as f64 * per) as usize).min(r.len()),
            );
            let i = (a..b)
                .max_by(|&i, &j| r[i].abs().total_cmp(&r[j].abs()))
                .unwrap();
            i as f64 / 1e4
        })
        .collect();
    for w in peaks.windows(2) {
        assert!(
            (w[1] - w[0] - 1.0 / F2).abs() < 1e-3,
            "impulse spacing {} s",
            w[1] - w[0]
        );
    }
    assert!(
        kurtosis(&r) > 10.0,
        "the residual is impulsive: kurtosis {}",
        kurtosis(&r)
    );
    // Sidebands spaced by f2 around the mesh harmonics, absent from the healthy spectrum.
    let (ah, ax) = (spectrum(&h), spectrum(&x));
    let n = x.len();
    for harmonic in [1.0, 2.0] {
        for k in [-2.0, -1.0, 1.0, 2.0] {
            let f = harmonic * FE + k * F2;
            println!(
                "{f:.1} Hz: healthy {:.2e}, cracked {:.3e}",
                at(&ah, n, f),
                at(&ax, n, f)
            );
            assert!(
                at(&ax, n, f) > 1e-3 * at(&ax, n, harmonic * FE),
                "sideband at {f:.1} Hz"
            );
            assert!(
                at(&ah, n, f) < 1e-6 * at(&ah, n, harmonic * FE),
                "no sideband when healthy at {f:.1} Hz"
            );
        }
    }
}

/// Indicators over one hunting period: RMS and kurtosis of the original signal and of
/// the residual (cracked − healthy).
fn indicators(cfg: &Config, h: &[f64], c: CrackSpec) -> [f64; 4] {
    let x = record(cfg, false, Some(c), 0.9, None);
    let r = residual(&x, h);
    [rms(&x), kurtosis(&x), rms(&r), kurtosis(&r)]
}

#[test]
fn section_4_trends_over_depth_width_position_and_direction() {
    let cfg = Config::embedded();
    let h = record(&cfg, false, None, 0.9, None);
    let show = |label: &str, v: &[[f64; 4]]| {
        for (i, x) in v.iter().enumerate() {
            println!(
                "{label} {i}: rms {:.4} kurt {:.4} res_rms {:.4} res_kurt {:.2}",
                x[0], x[1], x[2], x[3]
            );
        }
    };
    let rising = |v: &[[f64; 4]], k: usize| v.windows(2).all(|w| w[1][k] > w[0][k]);
    // Depth (Table 3 subset: cases 11, 16, 21, 26, 31).
    let d: Vec<[f64; 4]> = [1.28, 1.93, 2.57, 3.21, 3.85]
        .iter()
        .map(|&q| indicators(&cfg, &h, crack(q, 45.0, 35.0, None, None)))
        .collect();
    show("depth", &d);
    for k in [0, 1, 2] {
        assert!(rising(&d, k), "indicator {k} must rise with depth");
    }
    // Width (Table 5 subset: L_c 5, 10, 15, 20 mm, then q_e = q_0).
    let w: Vec<[f64; 4]> = [
        (5.0, 0.0),
        (10.0, 0.0),
        (15.0, 0.0),
        (20.0, 0.0),
        (20.0, 3.0),
    ]
    .iter()
    .map(|&(lc, qe)| indicators(&cfg, &h, crack(3.0, 45.0, 35.0, Some(lc), Some(qe))))
    .collect();
    show("width", &w);
    for k in [1, 2] {
        assert!(rising(&w, k), "indicator {k} must rise with width");
    }
    // The original RMS, flat to 4.5 kHz, is dominated by the mesh harmonics: narrow
    // cracks move it by ~1e-4 either way. It rises over the sweep, and no step falls by
    // more than 0.05 %.
    assert!(
        w[4][0] > w[0][0],
        "original RMS must rise over the width sweep"
    );
    assert!(
        w.windows(2).all(|x| x[1][0] > x[0][0] * (1.0 - 5e-4)),
        "original RMS over width"
    );
    // Position (Table 7 subset: 25, 45, 65 degrees): indicators fall.
    let p: Vec<[f64; 4]> = [25.0, 45.0, 65.0]
        .iter()
        .map(|&psi| indicators(&cfg, &h, crack(3.0, 45.0, psi, None, None)))
        .collect();
    show("position", &p);
    for k in [0, 1, 2] {
        assert!(
            p.windows(2).all(|x| x[1][k] < x[0][k]),
            "indicator {k} must fall with position"
        );
    }
    // Direction (Table 9 subset: 30, 60, 80, 90 degrees): rise to 80, then fall.
    let n: Vec<[f64; 4]> = [30.0, 60.0, 80.0, 90.0]
        .iter()
        .map(|&nu| indicators(&cfg, &h, crack(3.0, nu, 35.0, None, None)))
        .collect();
    show("direction", &n);
    for k in [0, 2] {
        assert!(
            n[1][k] > n[0][k] && n[2][k] > n[1][k] && n[3][k] < n[2][k],
            "indicator {k} must peak near 80 deg"
        );
    }
}

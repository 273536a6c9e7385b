//! The shaft element's conventions against continuum closed forms: the element's
//! conventions checked before the independent rotordynamics comparison.
//!
//! A uniform steel shaft, short enough (L/d = 10) that shear and rotary inertia move its
//! bending frequencies by 1–10 %, so that a wrong mass, rotary-inertia or shear term
//! cannot hide; the FE frequencies must approach the closed forms as the mesh is refined
//! (at second order: the element's shear strain is constant along it, so halving the
//! elements divides the bending error by 4, as it does the rods' with linear elements):
//! - simply supported bending, both planes: the Timoshenko frequency equation;
//! - fixed-free axial and torsional rods: (2n − 1)·π/(2L)·sqrt(E/ρ) and sqrt(G/ρ);
//! - the same shaft spinning: forward and backward whirl of the spinning Timoshenko
//!   shaft (gyroscopic moment 2·ρI·Ω·ψ̇ in the rotation equation).
//!
//! These exercise every block of the element's mass, stiffness and gyroscopic matrices
//! (the static tip-deflection test exercises the stiffness only).

use faer::Mat;
use gearwatch::rotor::element::{ShaftElement, ShaftMaterial, shear_coefficient};
use gearwatch::rotor::linalg::generalized_symmetric;
use gearwatch::rotor::modes::natural_frequencies;
use std::f64::consts::PI;

const STEEL: ShaftMaterial = ShaftMaterial {
    youngs_modulus: 2.1e11,
    poisson: 0.3,
    density: 7850.0,
};
const D: f64 = 0.05;
const L: f64 = 0.5;

/// Section constants: A, I, κ, G.
fn section() -> (f64, f64, f64, f64) {
    let a = PI * D * D / 4.0;
    let i = PI * D.powi(4) / 64.0;
    let g = STEEL.youngs_modulus / (2.0 * (1.0 + STEEL.poisson));
    (a, i, shear_coefficient(STEEL.poisson), g)
}

/// M, K, G of the shaft with x, y held at both ends (simply supported) and z, θz at
/// node 0 (fixed-free rods), constrained DOFs removed.
fn shaft(elements: usize) -> (Mat<f64>, Mat<f64>, Mat<f64>) {
    let el = ShaftElement::new(&STEEL, D, L / elements as f64);
    let ndof = 6 * (elements + 1);
    let (mut m, mut k, mut g) = (
        vec![vec![0.0; ndof]; ndof],
        vec![vec![0.0; ndof]; ndof],
        vec![vec![0.0; ndof]; ndof],
    );
    for e in 0..elements {
        for r in 0..12 {
            for c in 0..12 {
                m[6 * e + r][6 * e + c] += el.mass[r][c];
                k[6 * e + r][6 * e + c] += el.stiffness[r][c];
                g[6 * e + r][6 * e + c] += el.gyroscopic[r][c];
            }
        }
    }
    let last = 6 * elements;
    let fixed = [0, 1, 2, 5, last, last + 1];
    let free: Vec<usize> = (0..ndof).filter(|d| !fixed.contains(d)).collect();
    // Jacobi scaling by 1/sqrt(m_ii) (a similarity transform: frequencies unchanged)
    // keeps the general eigen-solver's state matrix well scaled.
    let s: Vec<f64> = free.iter().map(|&d| 1.0 / m[d][d].sqrt()).collect();
    let pick = |a: &Vec<Vec<f64>>| {
        Mat::from_fn(free.len(), free.len(), |r, c| {
            s[r] * a[free[r]][free[c]] * s[c]
        })
    };
    (pick(&m), pick(&k), pick(&g))
}

/// Bending frequency (rad/s) of mode n of the simply supported Timoshenko beam spinning
/// at Ω, whirl sign `s` (±1; 0 with Ω = 0): the lowest positive root of
/// (κGA·k² − ρA·ω²)·(EI·k² + κGA − ρI·ω² + 2s·ρI·Ω·ω) − (κGA·k)² = 0, k = nπ/L.
fn timoshenko_ss(n: usize, omega: f64, s: f64) -> f64 {
    let (a, i, kappa, g) = (section().0, section().1, section().2, section().3);
    let (e, rho) = (STEEL.youngs_modulus, STEEL.density);
    let k = n as f64 * PI / L;
    let kga = kappa * g * a;
    let f = |w: f64| {
        (kga * k * k - rho * a * w * w)
            * (e * i * k * k + kga - rho * i * w * w + 2.0 * s * rho * i * omega * w)
            - (kga * k).powi(2)
    };
    // Bracket from below the Euler–Bernoulli value (the bending branch lies under it).
    let eb = k * k * (e * i / (rho * a)).sqrt();
    let (mut lo, mut hi) = (0.3 * eb, 1.2 * eb);
    assert!(f(lo) * f(hi) < 0.0, "no root bracketed for mode {n}");
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(lo) * f(mid) <= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The FE frequency nearest `target` (Hz) and its relative error.
fn nearest(fe: &[f64], target: f64) -> (f64, f64) {
    let f = fe
        .iter()
        .copied()
        .min_by(|a, b| (a - target).abs().total_cmp(&(b - target).abs()))
        .unwrap();
    (f, f / target - 1.0)
}

/// FE frequencies (Hz) of the non-rotating shaft of `elements` elements.
fn fe_frequencies(elements: usize) -> Vec<f64> {
    let (m, k, _) = shaft(elements);
    let (lambda, _) = generalized_symmetric(&k, &m).unwrap();
    lambda.iter().map(|l| l.sqrt() / (2.0 * PI)).collect()
}

#[test]
fn non_rotating_shaft_matches_timoshenko_bending_and_rod_closed_forms() {
    let (coarse, fine) = (fe_frequencies(20), fe_frequencies(40));
    let (a, i, _, g) = section();
    let (e, rho) = (STEEL.youngs_modulus, STEEL.density);
    for n in 1..=4 {
        let exact = timoshenko_ss(n, 0.0, 0.0) / (2.0 * PI);
        let euler = (n as f64 * PI / L).powi(2) * (e * i / (rho * a)).sqrt() / (2.0 * PI);
        // Both planes: two FE frequencies at the closed form.
        let close: Vec<f64> = fine
            .iter()
            .copied()
            .filter(|f| (f / exact - 1.0).abs() < 1e-3)
            .collect();
        let (fc, ec) = nearest(&coarse, exact);
        let (ff, ef) = nearest(&fine, exact);
        println!(
            "bending mode {n}: Timoshenko {exact:.3} Hz (Euler–Bernoulli {euler:.3}); \
             FE 20 elements {fc:.3} ({ec:+.1e}), 40 elements {ff:.3} ({ef:+.1e})"
        );
        assert_eq!(
            close.len(),
            2,
            "mode {n}: {exact} Hz not found twice in {fine:?}"
        );
        assert!(ef.abs() < 1e-3, "mode {n}: {ff} vs {exact}");
        // Convergence to the closed form: halving h divides the error by ~4 (measured
        // 4.0-4.1 for modes 1-4); a wrong term would leave an error that does not vanish.
        assert!(ef.abs() < ec.abs() / 3.5, "mode {n}: {ec:e} -> {ef:e}");
        // Shear and rotary inertia matter here: a model without them would fail.
        assert!(euler / exact - 1.0 > 0.01 * n as f64, "mode {n}");
    }
    for n in 1..=2 {
        let w = (2 * n - 1) as f64 * PI / (2.0 * L) / (2.0 * PI);
        for (what, exact) in [
            ("axial", w * (e / rho).sqrt()),
            ("torsion", w * (g / rho).sqrt()),
        ] {
            let (fc, ec) = nearest(&coarse, exact);
            let (ff, ef) = nearest(&fine, exact);
            println!(
                "{what} mode {n}: closed form {exact:.2} Hz; FE 20 elements {fc:.2} ({ec:+.1e}), \
                 40 elements {ff:.2} ({ef:+.1e})"
            );
            // Linear rod elements converge at second order.
            assert!(ef.abs() < 2e-3, "{what} mode {n}: {ff} vs {exact}");
            assert!(
                ef.abs() < ec.abs() / 3.0,
                "{what} mode {n}: {ec:e} -> {ef:e}"
            );
        }
    }
}

#[test]
fn spinning_shaft_splits_into_forward_and_backward_whirl_as_the_closed_form() {
    let (m, k, g) = shaft(40);
    // A fast spin, so that the split (about 1 %) is large against the tolerance.
    let spin = 5000.0;
    let fe = natural_frequencies(&m, &k, &g, spin).unwrap();
    for n in 1..=3 {
        let back = timoshenko_ss(n, spin, -1.0) / (2.0 * PI);
        let fwd = timoshenko_ss(n, spin, 1.0) / (2.0 * PI);
        let (fb, eb) = nearest(&fe, back);
        let (ff, ef) = nearest(&fe, fwd);
        println!(
            "mode {n} at {spin} rad/s: backward {back:.3} Hz (FE {fb:.3}), forward {fwd:.3} Hz (FE {ff:.3})"
        );
        assert!(
            fwd / back - 1.0 > 0.005,
            "split too small to test: {back} {fwd}"
        );
        // The same discretisation error as without spin (3.0e-4 on mode 3 at 40 elements).
        assert!(
            eb.abs() < 5e-4 && ef.abs() < 5e-4,
            "mode {n}: {eb:e} {ef:e}"
        );
        assert_ne!(fb, ff, "the two whirls are two FE modes");
    }
}

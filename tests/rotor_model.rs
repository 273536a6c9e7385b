//! Rotor FE model and Newmark integrator against closed forms and against each other
//! static mesh deflection, rigid rolling, the mesh force's direction, the
//! single-DOF Newmark response, the modal integrator against textbook physical-coordinate
//! Newmark, and the modal reduction against the full model.

#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use faer::Mat;
use gearwatch::config::Config;
use gearwatch::gear::{MeshStiffness, Method};
use gearwatch::rotor::RotorModel;
use gearwatch::rotor::coupled_frequencies;
use gearwatch::rotor::linalg::solve_complement;
use gearwatch::rotor::{Damping, ReducedModel};
use gearwatch::rotor::{Integrator, ModalNewmark, PhysicalNewmark, SpectralNewmark, StepInput};

const DAMP: Damping = Damping {
    mesh_ratio: 0.05,
    alpha: 209.4,
    beta: 1.061e-6,
};
const OMEGA: f64 = 1000.0 * std::f64::consts::PI / 30.0;

fn setup() -> (Config, RotorModel, MeshStiffness, f64) {
    let cfg = Config::embedded();
    let model = RotorModel::new(&cfg.gearbox(), cfg.operating.load_torque_nm, None);
    let table = MeshStiffness::build(&paper_pair(Method::Improved), None, 40).unwrap();
    let k = table.healthy_mean();
    (cfg, model, table, k)
}

fn static_solution(model: &RotorModel, k: f64) -> Vec<f64> {
    solve_complement(
        &model.stiffness_with_mesh(k),
        &model.mass,
        &model.rigid,
        &model.load,
    )
}

#[test]
fn static_mesh_deflection_is_load_over_mean_stiffness() {
    let (cfg, model, _, k) = setup();
    let u = static_solution(&model, k);
    let p = model.mesh_deflection(&u);
    let expect = cfg.operating.load_torque_nm / (model.base_radius[0] * k);
    assert!(
        (p / expect - 1.0).abs() < 1e-9,
        "p = {p:e}, T1/(r_b1·k) = {expect:e}"
    );
}

#[test]
fn rigid_rolling_gives_no_mesh_deflection() {
    let (_, model, _, _) = setup();
    assert_eq!(model.mesh_deflection(&model.rigid), 0.0);
    // And the load does no work on it: the torques are in balance.
    let work: f64 = model
        .rigid
        .iter()
        .zip(&model.load)
        .map(|(a, b)| a * b)
        .sum();
    assert!(work.abs() < 1e-12);
}

/// The sign no frequency test can see: under load the mesh force pushes gear 2 away
/// from gear 1 along the centre line (+x, α12 = 0) and gear 1 the other way.
#[test]
fn mesh_force_pushes_the_gears_apart() {
    let (_, model, _, k) = setup();
    let u = static_solution(&model, k);
    let (x1, x2) = (u[model.gear_dof[0]], u[model.gear_dof[1]]);
    assert!(x2 > 0.0 && x1 < 0.0, "gear 1 x = {x1:e}, gear 2 x = {x2:e}");
}

/// Single DOF, undamped: Newmark's average-acceleration rule maps ω to a phase step of
/// 2·atan(ω·h/2) per step with unit amplitude, so free vibration from q0 = 1 is exactly
/// cos(n·2·atan(ωh/2)).
#[test]
fn single_dof_newmark_free_vibration_matches_closed_form() {
    let w: f64 = 2.0 * std::f64::consts::PI * 1000.0;
    let h = 2e-5;
    let z = Mat::<f64>::zeros(1, 1);
    let red = ReducedModel::from_parts(
        vec![w * w],
        vec![0.0],
        vec![0.0],
        z.clone(),
        z.clone(),
        Mat::from_fn(1, 1, |_, _| 1.0),
        0.0,
        0.0,
    );
    for mut nm in both(&red, 0.0, h) {
        nm.set_state(&[1.0], &[0.0], StepInput::default());
        let theta = 2.0 * (w * h / 2.0).atan();
        let mut acc = [0.0];
        for n in 1..=5000 {
            nm.step(StepInput::default(), &mut acc);
            let q = nm.displacement()[0];
            assert!(
                (q - (n as f64 * theta).cos()).abs() < 1e-9,
                "{}, step {n}: {q}",
                nm.name()
            );
            assert!(
                (acc[0] + w * w * q).abs() < 1e-6 * w * w,
                "{}: acceleration = −ω²q",
                nm.name()
            );
        }
    }
}

/// The dense and the diagonal Newmark step on the same model (the diagonal one must
/// have a usable eigenbasis here).
fn both(red: &ReducedModel, omega: f64, h: f64) -> [Integrator; 2] {
    [
        Integrator::Dense(Box::new(ModalNewmark::new(red, omega, h).unwrap())),
        Integrator::Spectral(Box::new(SpectralNewmark::new(red, omega, h).unwrap())),
    ]
}

/// The modal integrator with every mode kept is Newmark in another basis: it must
/// reproduce the textbook physical-coordinate Newmark step by step, cracked TVMS included.
/// Both builds of the step (dense and diagonal) are checked.
#[test]
fn modal_newmark_reproduces_physical_newmark() {
    let (_, model, _, k) = setup();
    let table = MeshStiffness::build(
        &paper_pair(Method::Improved),
        Some(&crack(3.0, 45.0, 35.0, None, None)),
        40,
    )
    .unwrap();
    let h = 1e-5;
    let red = ReducedModel::new(&model, k, None, DAMP).unwrap();
    let input = |i: usize| {
        let t = i as f64 * h;
        StepInput {
            k: table.at(OMEGA * t),
            e: 1e-6 * (2000.0 * t).sin(),
            e_dot: 2e-3 * (2000.0 * t).cos(),
            load: 0.05 * (300.0 * t).sin(),
        }
    };
    let ch = model.channel("driving_node13_x").unwrap();
    let dof = model.channels[ch].dof;
    for mut modal in both(&red, OMEGA, h) {
        let mut phys = PhysicalNewmark::new(&model, k, DAMP, OMEGA, h);
        modal.start_static(input(0));
        phys.start_static(input(0));
        let mut acc = vec![0.0; model.channels.len()];
        let (mut err, mut rms) = (0.0f64, 0.0f64);
        let (mut perr, mut pmax) = (0.0f64, 0.0f64);
        for i in 1..=1500 {
            modal.step(input(i), &mut acc);
            let pm = modal.mesh_deflection();
            let pp = phys.step(input(i));
            err = err.max((acc[ch] - phys.acc[dof]).abs());
            rms += phys.acc[dof].powi(2);
            perr = perr.max((pm - pp).abs());
            pmax = pmax.max(pp.abs());
        }
        let rms = (rms / 1500.0).sqrt();
        println!(
            "{}: max accel difference {:.2e} of the RMS, mesh deflection {:.2e} of its max",
            modal.name(),
            err / rms,
            perr / pmax
        );
        assert!(
            err < 1e-6 * rms,
            "{}: max accel difference {err:e} vs rms {rms:e}",
            modal.name()
        );
        assert!(
            perr < 1e-9 * pmax,
            "{}: mesh deflection difference {perr:e} of {pmax:e}",
            modal.name()
        );
    }
}

/// The 20 kHz reduction against the full model: natural frequencies below 5 kHz within
/// 0.5 % at the minimum and maximum mesh stiffness, 1000 rpm.
#[test]
fn reduction_keeps_frequencies_below_5_khz_at_extreme_mesh_stiffness() {
    let (cfg, model, table, k) = setup();
    let red = ReducedModel::new(&model, k, Some(cfg.simulation.mode_cutoff_hz), DAMP).unwrap();
    let ks: Vec<f64> = (0..4000)
        .map(|i| table.at(table.mesh_period() * i as f64 / 4000.0))
        .collect();
    let (kmin, kmax) = (
        ks.iter().copied().fold(f64::INFINITY, f64::min),
        ks.iter().copied().fold(0.0, f64::max),
    );
    for kk in [kmin, kmax] {
        let full = coupled_frequencies(&model, kk, OMEGA).unwrap();
        let reduced = red.natural_frequencies(kk, OMEGA).unwrap();
        for (i, f) in full.iter().enumerate().take_while(|(_, f)| **f < 5000.0) {
            let rel = (reduced[i] / f - 1.0).abs();
            assert!(
                rel < 0.005,
                "k = {kk:e}: mode {i} full {f:.1} Hz, reduced {:.1} Hz",
                reduced[i]
            );
        }
    }
}

/// Element convergence: splitting every element in two (gear and bearings at the same
/// positions) moves the first ten coupled frequencies by less than 0.1 % (measured:
/// at most 0.006 %).
#[test]
fn frequencies_converge_under_mesh_refinement() {
    let (cfg, model, _, k) = setup();
    let mut fine = cfg.clone();
    for s in [&mut fine.shafts.driving, &mut fine.shafts.driven] {
        s.segments.iter_mut().for_each(|seg| seg.elements *= 2);
        s.gear_node = 15;
        s.bearing_nodes = vec![3, 25];
    }
    let fm = RotorModel::new(&fine.gearbox(), fine.operating.load_torque_nm, None);
    let a = coupled_frequencies(&model, k, OMEGA).unwrap();
    let b = coupled_frequencies(&fm, k, OMEGA).unwrap();
    for i in 0..10 {
        let rel = (a[i] / b[i] - 1.0).abs();
        println!(
            "mode {}: {:.2} Hz (13 elements/shaft) vs {:.2} Hz (26)",
            i + 1,
            a[i],
            b[i]
        );
        assert!(rel < 1e-3, "mode {}: {} vs {}", i + 1, a[i], b[i]);
    }
}

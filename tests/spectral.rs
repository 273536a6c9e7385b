//! The diagonal Newmark step (the simulator's) against the dense one on the same reduced
//! model, at the ends and the middle of the trusted speed range, with and without the
//! plant's bearing scatter: the same scheme in other coordinates, so the channel
//! accelerations must agree to 1e-9 of their RMS over 20 000 steps of a cracked,
//! fluctuating mesh. Prints each eigenbasis's condition number and residual.

use gearwatch::config::Config;
use gearwatch::gear::{CrackSpec, GearPair, MeshStiffness};
use gearwatch::rotor::{
    Damping, ModalNewmark, Plant, ReducedModel, RotorModel, SpectralNewmark, StepInput,
};

#[test]
fn diagonal_step_reproduces_the_dense_step() {
    let cfg = Config::embedded();
    let gb = cfg.gearbox();
    let pair = GearPair::with_grid(
        &gb.gears[0],
        &gb.gears[1],
        gb.stiffness.method,
        gb.stiffness.contact_grid_nodes,
    )
    .unwrap();
    let healthy = MeshStiffness::build(&pair, None, gb.stiffness.width_slices).unwrap();
    let k_mean = healthy.healthy_mean();
    let crack = CrackSpec::paper_default(2.0e-3);
    let table = MeshStiffness::build(&pair, Some(&crack), gb.stiffness.width_slices).unwrap();
    let damping: Damping = gb.damping;
    let h = 1.0 / 130_000.0;
    for plant in [false, true] {
        let p = plant.then(|| Plant::new(&gb.plant, gb.teeth(), gb.bearings(), gb.load_nm));
        let model = RotorModel::new(&gb, gb.load_nm, p.as_ref().map(|p| &p.bearing_scale));
        let red =
            ReducedModel::new(&model, k_mean, Some(gb.simulation.mode_cutoff), damping).unwrap();
        for rpm in [0.0, 300.0, 1000.0, 3000.0] {
            let omega = rpm * std::f64::consts::TAU / 60.0;
            let mut diag = SpectralNewmark::new(&red, omega, h).unwrap();
            let mut dense = ModalNewmark::new(&red, omega, h).unwrap();
            let input = |i: usize| StepInput {
                k: table.at(omega.max(50.0) * h * i as f64),
                e: 1e-6 * (0.01 * i as f64).sin(),
                e_dot: 1e-6 * 0.01 / h * (0.01 * i as f64).cos(),
                load: 0.05 * (0.001 * i as f64).sin(),
            };
            diag.start_static(input(0));
            dense.start_static(input(0));
            let nch = model.channels.len();
            let (mut a, mut b) = (vec![0.0; nch], vec![0.0; nch]);
            let (mut err, mut sq, mut perr, mut psq) = (0.0f64, 0.0, 0.0f64, 0.0);
            let steps = 20_000;
            for i in 1..=steps {
                diag.step(input(i), &mut a);
                dense.step(input(i), &mut b);
                for c in 0..nch {
                    err = err.max((a[c] - b[c]).abs());
                    sq += b[c] * b[c];
                }
                let pd = dense.mesh_deflection();
                perr = perr.max((diag.mesh_deflection() - pd).abs());
                psq += pd * pd;
            }
            let rms = (sq / (steps * nch) as f64).sqrt();
            let prms = (psq / steps as f64).sqrt();
            println!(
                "plant {plant}, {rpm} rpm: cond {:.1}, residual {:.1e}; max |Δacc| {:.2e} of RMS, \
                 max |Δdeflection| {:.2e} of RMS",
                diag.basis().condition,
                diag.basis().residual,
                err / rms,
                perr / prms
            );
            assert!(
                err <= 1e-9 * rms,
                "{rpm} rpm, plant {plant}: {err:e} vs {rms:e}"
            );
            assert!(
                perr <= 1e-9 * prms,
                "{rpm} rpm, plant {plant}: {perr:e} vs {prms:e}"
            );
        }
    }
}

/// The retargeted state survives the change of basis: displacement and velocity read
/// back from the diagonal step equal what was set.
#[test]
fn state_round_trips_through_the_eigenbasis() {
    let cfg = Config::embedded();
    let gb = cfg.gearbox();
    let model = RotorModel::new(&gb, gb.load_nm, None);
    let red =
        ReducedModel::new(&model, 1.0e8, Some(gb.simulation.mode_cutoff), gb.damping).unwrap();
    let mut s = SpectralNewmark::new(&red, 100.0, 1e-5).unwrap();
    let q: Vec<f64> = (0..red.n)
        .map(|i| 1e-6 * ((i as f64) * 0.7).sin())
        .collect();
    let qd: Vec<f64> = (0..red.n)
        .map(|i| 1e-3 * ((i as f64) * 1.3).cos())
        .collect();
    s.set_state(&q, &qd, StepInput::default());
    let (q2, qd2) = (s.displacement(), s.velocity());
    for i in 0..red.n {
        assert!(
            (q2[i] - q[i]).abs() <= 1e-10 * 1e-6,
            "q[{i}]: {} vs {}",
            q2[i],
            q[i]
        );
        assert!(
            (qd2[i] - qd[i]).abs() <= 1e-10 * 1e-3,
            "q̇[{i}]: {} vs {}",
            qd2[i],
            qd[i]
        );
    }
}

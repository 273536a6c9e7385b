//! Integrator cost: one Newmark step of the reduced (default) and the full
//! model, and the simulator's real-time factor (simulated seconds per wall second of
//! stepping, setup excluded) at the default settings, ideal and with plant deviations,
//! reduced and full, and with plant deviations at speeds from 300 to 3000 rpm (the step
//! rule takes 16-42 steps per output sample there). Targets (on an AVX2 core):
//! ≥ 30 at the defaults with plant deviations, ≥ 20 where the step is finer, ≥ 1.5 for
//! the full model.
//!
//! Run: `cargo bench --bench integrator`. The CPU, its vector features and the kernel
//! that runs are printed first, the real-time factors at the end. `GEARWATCH_KERNEL=avx2`
//! (or `portable`) forces a kernel, so an AVX-512 machine measures the AVX2 figures.

use criterion::{Criterion, criterion_group, criterion_main};
use gearwatch::config::{Config, Which};
use gearwatch::gear::{GearPair, MeshStiffness};
use gearwatch::rotor::RotorModel;
use gearwatch::rotor::sim::{Block, SimOptions, Simulator};
use gearwatch::rotor::{Damping, ReducedModel};
use gearwatch::rotor::{Integrator, ModalNewmark, SpectralNewmark, StepInput};
use gearwatch::simd::Kernel;
use std::hint::black_box;
use std::time::Instant;

fn integrator(c: &mut Criterion) {
    let cfg = Config::embedded();
    let pair = GearPair::new(
        &cfg.gear_geometry(Which::Driving),
        &cfg.gear_geometry(Which::Driven),
        cfg.stiffness.method,
    )
    .unwrap();
    let table = MeshStiffness::build(&pair, None, 40).unwrap();
    let k = table.healthy_mean();
    let model = RotorModel::new(&cfg.gearbox(), cfg.operating.load_torque_nm, None);
    let d = &cfg.damping;
    let damp = Damping {
        mesh_ratio: d.mesh_damping_ratio,
        alpha: d.rayleigh_alpha_per_s,
        beta: d.rayleigh_beta_s,
    };
    let omega = cfg.operating.speed_rpm * std::f64::consts::TAU / 60.0;
    // The step the simulator chooses at the default speed (the rule, rotor::timestep).
    let h = Simulator::new(&cfg.gearbox(), &SimOptions::nominal(&cfg.gearbox()))
        .unwrap()
        .time_step();
    for (name, cut) in [
        (
            "reduced (default, modes < 20 kHz)",
            Some(cfg.simulation.mode_cutoff_hz),
        ),
        ("full (all 167 modes)", None),
    ] {
        let red = ReducedModel::new(&model, k, cut, damp).unwrap();
        let steps = [
            Integrator::Spectral(Box::new(SpectralNewmark::new(&red, omega, h).unwrap())),
            Integrator::Dense(Box::new(ModalNewmark::new(&red, omega, h).unwrap())),
        ];
        for mut nm in steps {
            nm.start_static(StepInput {
                k,
                ..Default::default()
            });
            let mut acc = vec![0.0; model.channels.len()];
            let mut t = 0.0;
            c.bench_function(
                &format!(
                    "one Newmark step, {} step, {name}, {} coordinates",
                    nm.name(),
                    red.n
                ),
                |b| {
                    b.iter(|| {
                        t += h;
                        nm.step(
                            StepInput {
                                k: table.at(omega * t),
                                ..Default::default()
                            },
                            &mut acc,
                        );
                        black_box(&acc);
                    })
                },
            );
        }
    }
}

/// Real-time factor of the whole simulator (lookup, plant, integrator, decimation).
fn real_time_factors() {
    let cfg = Config::embedded();
    println!(
        "\nreal-time factor (simulated s per wall s, stepping only, 2 s simulated, best of 3):"
    );
    let nominal = cfg.operating.speed_rpm;
    let mut cases = vec![
        (
            "default: reduced, ideal gearbox".to_string(),
            false,
            None,
            nominal,
        ),
        (
            "default: reduced, plant deviations".into(),
            true,
            None,
            nominal,
        ),
        (
            "full model, ideal gearbox".into(),
            false,
            Some(0.0),
            nominal,
        ),
    ];
    // The speeds where the step rule chooses a finer step (and two coarser ones).
    for rpm in [300.0, 600.0, 1400.0, 2200.0, 3000.0] {
        cases.push((format!("plant deviations at {rpm:.0} rpm"), true, None, rpm));
    }
    for (label, plant, cut, rpm) in cases {
        let mut opts = SimOptions::nominal(&cfg.gearbox());
        opts.plant = plant;
        opts.mode_cutoff_hz = cut;
        opts.speed_rpm = rpm;
        let mut best: f64 = 0.0;
        for _ in 0..3 {
            let mut sim = Simulator::new(&cfg.gearbox(), &opts).unwrap();
            let mut b = Block::default();
            let n = (2.0 * sim.sample_rate()) as usize;
            let t0 = Instant::now();
            sim.run(n, &mut b);
            best = best.max(2.0 / t0.elapsed().as_secs_f64());
        }
        let dt = Simulator::new(&cfg.gearbox(), &opts).unwrap().time_step();
        println!(
            "  {label:<40} {best:>6.1}  (dt = {dt:.4e} s, {:.0} steps per output sample)",
            1.0 / (dt * cfg.simulation.output_rate_hz)
        );
    }
}

/// The CPU model and the vector features the kernels depend on.
fn machine() {
    println!(
        "\nCPU: {}; cores: {}; vector features: {}; kernel in use: {} (GEARWATCH_KERNEL={})\n",
        gearwatch::simd::cpu_model(),
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        gearwatch::simd::vector_features(),
        Kernel::detect().name(),
        std::env::var("GEARWATCH_KERNEL").unwrap_or_else(|_| "unset".into()),
    );
}

fn all(c: &mut Criterion) {
    machine();
    integrator(c);
    real_time_factors();
}

criterion_group!(benches, all);
criterion_main!(benches);

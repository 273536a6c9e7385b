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
//! Between them, the default step with every build the CPU supports against this core's
//! roofline measured in the same run (`gearwatch::bench::roofline`): the ratios there are
//! the targets (step ≤ 2× roofline with the calibrated build; that build within 5 % of
//! the fastest).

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

/// What both step benches start from: the default gearbox's stiffness table, rotor
/// model and damping, the default speed (rad/s) and the step the simulator chooses there.
struct Setup {
    cfg: Config,
    table: MeshStiffness,
    model: RotorModel,
    damp: Damping,
    omega: f64,
    h: f64,
}

fn setup() -> Setup {
    let cfg = Config::embedded();
    let pair = GearPair::new(
        &cfg.gear_geometry(Which::Driving),
        &cfg.gear_geometry(Which::Driven),
        cfg.stiffness.method,
    )
    .unwrap();
    let table = MeshStiffness::build(&pair, None, 40).unwrap();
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
    Setup {
        cfg,
        table,
        model,
        damp,
        omega,
        h,
    }
}

fn integrator(c: &mut Criterion) {
    let Setup {
        cfg,
        table,
        model,
        damp,
        omega,
        h,
    } = setup();
    let k = table.healthy_mean();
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

/// The CPU model, the vector features the kernels depend on, and the builds the
/// simulator runs (its calibration's pick, or `GEARWATCH_KERNEL`'s).
fn machine() {
    let cfg = Config::embedded();
    let [step, dec] = Simulator::new(&cfg.gearbox(), &SimOptions::nominal(&cfg.gearbox()))
        .unwrap()
        .kernels();
    println!(
        "\nCPU: {}; cores: {}; vector features: {}; kernels in use: step {}, decimator {} (GEARWATCH_KERNEL={})\n",
        gearwatch::simd::cpu_model(),
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        gearwatch::simd::vector_features(),
        step.name(),
        dec.name(),
        std::env::var("GEARWATCH_KERNEL").unwrap_or_else(|_| "unset".into()),
    );
}

/// The default diagonal step with every build this CPU supports, taking turns, against
/// the roofline of this core measured in the same run (the step's loads over the L1
/// load rate, its multiply-adds over the FMA rate, of the same build): the ratio to the
/// roofline and the picked build against the fastest are the figures to compare across
/// machines (target: step ≤ 2× its roofline with the build the calibration picks; the
/// pick never more than 5 % slower than another build).
fn roofline() {
    let Setup {
        cfg,
        table,
        model,
        damp,
        omega,
        h,
    } = setup();
    let k = table.healthy_mean();
    let red = ReducedModel::new(&model, k, Some(cfg.simulation.mode_cutoff_hz), damp).unwrap();
    let mut base = SpectralNewmark::new(&red, omega, h).unwrap();
    base.start_static(StepInput {
        k,
        ..Default::default()
    });
    let picked = base.kernel();
    let (bytes, fma) = base.work();
    // The stiffness along a revolution, looked up beforehand: the step alone is timed.
    let ks: Vec<f64> = (0..4096).map(|i| table.at(omega * h * i as f64)).collect();
    let kernels = Kernel::supported();
    let mut best = vec![f64::INFINITY; kernels.len()];
    const STEPS: usize = 40_000;
    let mut acc = vec![0.0; model.channels.len()];
    for _ in 0..15 {
        for (b, &kern) in best.iter_mut().zip(&kernels) {
            let mut s = base.clone();
            s.set_kernel(kern);
            let t = Instant::now();
            for i in 0..STEPS {
                s.step(
                    StepInput {
                        k: ks[i & 4095],
                        ..Default::default()
                    },
                    &mut acc,
                );
            }
            black_box(&acc);
            *b = b.min(t.elapsed().as_secs_f64() / STEPS as f64);
        }
    }
    let fastest = best.iter().copied().fold(f64::INFINITY, f64::min);
    println!(
        "\ndiagonal step against this core's roofline (same run; {bytes:.0} B loaded, {fma:.0} multiply-adds per step; best of 15 × {STEPS} steps):"
    );
    for (&kern, &t) in kernels.iter().zip(&best) {
        let r = gearwatch::bench::roofline::measure(kern, bytes as usize);
        let floor = r.floor_s(bytes, fma);
        println!(
            "  {:<8} step {:>7.1} ns  roofline {:>6.1} ns (L1 loads {:.0} GB/s, {:.1} G multiply-adds/s)  step/roofline {:>5.2}  vs fastest build {:>5.3}{}",
            kern.name(),
            t * 1e9,
            floor * 1e9,
            r.load_bytes_per_s / 1e9,
            r.fma_per_s / 1e9,
            t / floor,
            t / fastest,
            if kern == picked {
                "  <- picked by the calibration"
            } else {
                ""
            }
        );
    }
}

fn all(c: &mut Criterion) {
    machine();
    integrator(c);
    roofline();
    real_time_factors();
}

criterion_group!(benches, all);
criterion_main!(benches);

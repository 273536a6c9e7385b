//! The AVX-512, AVX2/FMA and portable builds of the Newmark step (of both forms, the
//! diagonal one the simulator uses and the dense fallback) compute the same thing:
//! each kernel this CPU runs is stepped through the same mesh-stiffness history from the
//! same static start, and its channel accelerations and mesh deflection must agree with
//! the portable build's to 1e-12 of their RMS (FMA and summation order differ, so not
//! bit for bit). Kernels this CPU cannot run are reported, not silently passed.

use gearwatch::config::Config;
use gearwatch::gear::MeshStiffness;
use gearwatch::rotor::{
    Damping, Integrator, ModalNewmark, ReducedModel, RotorModel, SpectralNewmark, StepInput,
};
use gearwatch::simd::Kernel;

fn run(kernel: Kernel, full: bool, spectral: bool) -> Option<(Vec<f64>, Vec<f64>)> {
    let cfg = Config::embedded();
    let gb = cfg.gearbox();
    let model = RotorModel::new(&gb, gb.load_nm, None);
    let pair = gearwatch::gear::GearPair::with_grid(
        &gb.gears[0],
        &gb.gears[1],
        gb.stiffness.method,
        gb.stiffness.contact_grid_nodes,
    )
    .unwrap();
    let table = MeshStiffness::build(&pair, None, gb.stiffness.width_slices).unwrap();
    let k_mean = table.healthy_mean();
    let damping: Damping = gb.damping;
    let cutoff = (!full).then_some(gb.simulation.mode_cutoff);
    let red = ReducedModel::new(&model, k_mean, cutoff, damping).unwrap();
    let omega = gb.speed_rpm * std::f64::consts::TAU / 60.0;
    let h = 1.0 / 130_000.0;
    let mut integ = if spectral {
        Integrator::Spectral(Box::new(SpectralNewmark::new(&red, omega, h).unwrap()))
    } else {
        Integrator::Dense(Box::new(ModalNewmark::new(&red, omega, h).unwrap()))
    };
    if !integ.set_kernel(kernel) {
        return None;
    }
    let input = |i: usize| StepInput {
        k: table.at(omega * h * i as f64),
        e: 1e-6 * (0.01 * i as f64).sin(),
        e_dot: 1e-6 * 0.01 / h * (0.01 * i as f64).cos(),
        load: 0.05 * (0.001 * i as f64).sin(),
    };
    integ.start_static(input(0));
    let nch = model.channels.len();
    let mut acc = vec![0.0; nch];
    let (mut out, mut defl) = (Vec::new(), Vec::new());
    for i in 1..=20_000 {
        integ.step(input(i), &mut acc);
        out.extend_from_slice(&acc);
        defl.push(integ.mesh_deflection());
    }
    Some((out, defl))
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

fn compare(full: bool, spectral: bool) {
    let (base, base_d) = run(Kernel::Portable, full, spectral).expect("portable always runs");
    let (scale, scale_d) = (rms(&base), rms(&base_d));
    assert!(scale > 0.0 && scale_d > 0.0);
    for k in [Kernel::Avx2, Kernel::Avx512] {
        let Some((out, d)) = run(k, full, spectral) else {
            eprintln!("{}: not available on this CPU, not compared", k.name());
            continue;
        };
        let err = out
            .iter()
            .zip(&base)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let err_d = d
            .iter()
            .zip(&base_d)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{} vs portable ({}, {} step): max |Δacc| / rms {:.2e}, max |Δdeflection| / rms {:.2e}",
            k.name(),
            if full { "full model" } else { "reduced model" },
            if spectral { "diagonal" } else { "dense" },
            err / scale,
            err_d / scale_d
        );
        assert!(err <= 1e-12 * scale, "{}: {err} vs rms {scale}", k.name());
        assert!(
            err_d <= 1e-12 * scale_d,
            "{}: {err_d} vs rms {scale_d}",
            k.name()
        );
    }
}

#[test]
fn kernels_agree_on_the_reduced_model() {
    compare(false, true);
    compare(false, false);
}

#[test]
fn kernels_agree_on_the_full_model() {
    compare(true, true);
    compare(true, false);
}

/// The builds a run uses, as `gearctl simulate --json` reports them, with
/// `GEARWATCH_KERNEL` set to `value` (or unset).
fn kernels_used(value: Option<&str>) -> serde_json::Value {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_gearctl"));
    c.args(["simulate", "--seconds", "0.05", "--json"]);
    match value {
        Some(v) => c.env("GEARWATCH_KERNEL", v),
        None => c.env_remove("GEARWATCH_KERNEL"),
    };
    let out = c.output().expect("gearctl simulate runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    v["kernels"].clone()
}

/// The calibration picks a build this CPU runs (for the step and the decimator), and
/// `GEARWATCH_KERNEL` still overrides it: every supported build when named, the
/// detector's vector paths off with `portable`.
#[test]
fn the_calibrated_kernel_is_supported_and_the_override_wins() {
    let names: Vec<&str> = Kernel::supported().iter().map(|k| k.name()).collect();
    let k = kernels_used(None);
    for part in ["step", "decimator"] {
        let got = k[part].as_str().expect("a kernel name");
        assert!(names.contains(&got), "{part}: {got} not among {names:?}");
    }
    for want in &names {
        let k = kernels_used(Some(want));
        assert_eq!(k["step"], *want, "{k}");
        assert_eq!(k["decimator"], *want, "{k}");
        assert_eq!(k["detector_vector_paths"], *want != "portable", "{k}");
    }
}

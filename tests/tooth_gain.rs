//! The severity's correction for the cracked tooth's own errors (`detect::tooth_gain`),
//! against the model itself: a gearbox whose driven teeth carry seeded errors of the
//! plant's size (2 µm position, 1 µm profile, 2 % stiffness RMS; the driving gear ideal,
//! so that the tooth a crack is on is all that differs between the cases), its steady
//! residual at 1000 rpm, 50 N·m identifies the teeth, and the gain predicted for a tooth
//! is compared with how much larger or smaller a crack on that tooth actually shows
//! (the crack simulated with those errors, against the same gearbox uncracked) than on
//! the ideal tooth, on the severity's own signature at the crack's lag.
//!
//! Every run is the ideal model with known deviations: no noise, nothing fitted to the
//! case. The teeth are chosen as the identification ranks them (most and least gain,
//! and the tooth nearest 1), so the test covers both directions of the correction.

use gearwatch::config::Config;
use gearwatch::detect::predict;
use gearwatch::detect::reference::Reference;
use gearwatch::detect::tooth_gain::{Reading, gain_error};
use gearwatch::gear::CrackSpec;
use gearwatch::gear::crack::{DEFAULT_DIRECTION_DEG, DEFAULT_POSITION_DEG};
use gearwatch::rotor::ToothDeviations;
use gearwatch::rotor::sim::{Block, SimOptions, Simulator};
use std::sync::Arc;

/// Seeded normals of RMS `s` for `n` teeth (splitmix64 and Box-Muller).
fn normals(n: u32, s: f64, seed: u64) -> Vec<f64> {
    let mut state = seed;
    let mut uniform = move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let (u, v) = (uniform().max(1e-300), uniform());
            s * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        })
        .collect()
}

/// The driven teeth's errors moved by `j`: tooth 0 gets tooth j's.
fn rotated(d: &ToothDeviations, j: usize) -> ToothDeviations {
    let rot = |v: &[f64]| -> Vec<f64> { (0..v.len()).map(|i| v[(i + j) % v.len()]).collect() };
    ToothDeviations {
        position: [d.position[0].clone(), rot(&d.position[1])],
        profile: [d.profile[0].clone(), rot(&d.profile[1])],
        stiffness: [d.stiffness[0].clone(), rot(&d.stiffness[1])],
        bearing_scale: Vec::new(),
    }
}

/// ⟨x, s⟩ / ‖s‖.
fn project(x: &[f64], s: &[f64]) -> f64 {
    let norm = s.iter().map(|v| v * v).sum::<f64>().sqrt();
    x.iter().zip(s).map(|(a, b)| a * b).sum::<f64>() / norm
}

#[test]
fn the_identified_teeth_say_how_large_a_crack_shows_on_each() {
    let cfg = Config::embedded();
    let gb = cfg.gearbox();
    let ch = gb.measurement_channel().unwrap();
    let point = (1000.0, 50.0);
    let depths: Vec<f64> = cfg
        .detector
        .severity_depths_mm
        .iter()
        .map(|d| d * 1e-3)
        .collect();
    let built = std::time::Instant::now();
    let reference = Reference::build(&gb, point.0, point.1, ch, &depths).unwrap();
    println!(
        "reference built in {:.2} s (the interaction's 29 runs and 7 kernel runs included)",
        built.elapsed().as_secs_f64()
    );
    let interaction = reference.interaction.as_ref().expect("an interaction");
    println!(
        "coefficients [kind][offset -1, 0, +1]: {:?}",
        interaction.coef
    );
    let n = gb.teeth()[1];
    let d = ToothDeviations {
        position: [vec![0.0; gb.teeth()[0] as usize], normals(n, 2e-6, 31)],
        profile: [vec![0.0; gb.teeth()[0] as usize], normals(n, 1e-6, 32)],
        stiffness: [vec![0.0; gb.teeth()[0] as usize], normals(n, 0.02, 33)],
        bearing_scale: Vec::new(),
    };
    let bins = reference.bins;
    let template = predict::simulate_template(&gb, &d, point, ch, bins, None).unwrap();
    let all = interaction.first_order_gains(&template, bins, &[]).unwrap();
    // The gain on the signature at the signature's depth picks the teeth.
    let gains: Vec<f64> = all.iter().map(|g| g[Reading::Near as usize]).collect();
    assert_eq!(gains.len(), n as usize);
    let spread = (gains.iter().map(|g| (g - 1.0).powi(2)).sum::<f64>() / n as f64).sqrt();
    println!("predicted gains: RMS deviation from 1 {spread:.3}");
    let by = |f: &dyn Fn(f64, f64) -> bool| {
        (0..gains.len())
            .reduce(|a, b| if f(gains[b], gains[a]) { b } else { a })
            .unwrap()
    };
    let teeth = [
        by(&|a, b| a > b),
        // The least gain of a tooth that still carries a fair share of the load: below
        // a few tenths the severity holds the gain to its floor (`tooth_gain`), and
        // the first-order model is past its ground.
        by(&|a, b| a > 0.4 && (b <= 0.4 || a < b)),
        by(&|a, b| (a - 1.0).abs() < (b - 1.0).abs()),
    ];
    let mut opts = SimOptions::nominal(&gb);
    (opts.speed_rpm, opts.load_nm) = point;
    let samples = (3.2 * gb.simulation.output_rate / (point.0 / 60.0 * 55.0 / 75.0)) as usize;
    let run = |opts: &SimOptions| {
        let mut s = Simulator::new(&gb, opts).unwrap();
        let mut b = Block::default();
        s.run(samples, &mut b);
        b
    };
    let healthy = run(&opts);
    let sig = &reference.signature;
    let mut worst_uncorrected: f64 = 0.0;
    let mut worst: f64 = 0.0;
    // Readings whose gain misses by more than the error the severity's range allows.
    let mut beyond = 0;
    for q in [1.0e-3, 2.5e-3, 3.85e-3] {
        let deep = q >= interaction.depths[1] - 0.5e-3;
        let crack = CrackSpec::uniform(
            q,
            DEFAULT_DIRECTION_DEG.to_radians(),
            DEFAULT_POSITION_DEG.to_radians(),
        );
        opts.crack = Some(crack);
        opts.tooth_deviations = None;
        let nominal_rev = reference.residual_revolution(&run(&opts), &healthy);
        let nominal = project(&nominal_rev, sig);
        let nominal_deep = project(&nominal_rev, &reference.deep_signature);
        for &j in &teeth {
            let dj = Arc::new(rotated(&d, j));
            opts.crack = None;
            opts.tooth_deviations = Some(Arc::clone(&dj));
            let uncracked = run(&opts);
            opts.crack = Some(crack);
            let cracked = run(&opts);
            let rev = reference.residual_revolution(&cracked, &uncracked);
            let actual = project(&rev, sig) / nominal;
            let predicted = interaction.near_gain_at(&all[j], q);
            println!(
                "{:.2} mm on tooth {j}: shows {actual:.3} × the ideal tooth's on the signature, predicted {predicted:.3}",
                q * 1e3,
            );
            // The signature reads the cracks short of the deepest sweep point; the
            // deepest are read on the deep signature.
            if !deep {
                worst_uncorrected = worst_uncorrected.max((actual - 1.0).abs());
                worst = worst.max((actual / predicted - 1.0).abs());
                beyond += usize::from((actual - predicted).abs() > gain_error(predicted));
            } else {
                let actual = project(&rev, &reference.deep_signature) / nominal_deep;
                let predicted = all[j][Reading::Deep as usize];
                println!("  on the deep signature: {actual:.3}, predicted {predicted:.3}");
                worst_uncorrected = worst_uncorrected.max((actual - 1.0).abs());
                worst = worst.max((actual / predicted - 1.0).abs());
                beyond += usize::from((actual - predicted).abs() > gain_error(predicted));
            }
        }
    }
    println!(
        "worst relative error of the amplitude: {:.1} % uncorrected, {:.1} % corrected",
        100.0 * worst_uncorrected,
        100.0 * worst
    );
    // The teeth's errors must matter here (or the test shows nothing), the correction
    // must take most of their effect out, and every gain must lie within the error the
    // severity's range allows it.
    assert!(
        worst_uncorrected > 0.1,
        "errors too small to test: {worst_uncorrected}"
    );
    assert!(
        worst < 0.5 * worst_uncorrected,
        "corrected {worst} against uncorrected {worst_uncorrected}"
    );
    assert_eq!(beyond, 0, "gains beyond their allowed error");
}

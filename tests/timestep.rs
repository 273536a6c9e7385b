//! The step the simulator chooses from the speed (rotor::timestep) is converged at every
//! speed of the trusted range, with the output rate fixed: halving it changes the output
//! RMS by at most 1 %, and its RMS is within 1 % of the dt → 0 limit (Richardson
//! extrapolation from dt/2 and dt/4, second order). Prints the figures per speed.

use gearwatch::config::Config;
use gearwatch::gear::CrackSpec;
use gearwatch::rotor::sim::{Block, SimOptions, Simulator};
use gearwatch::signal::stats::rms;

/// (steps per output sample chosen, RMS) at `rpm`, with the step fixed at `steps` when given.
fn run(rpm: f64, plant: bool, crack: bool, steps: Option<usize>) -> (usize, f64) {
    let cfg = Config::embedded();
    let gb = cfg.gearbox();
    let mut o = SimOptions::nominal(&gb);
    o.speed_rpm = rpm;
    o.plant = plant;
    o.crack = crack.then(|| CrackSpec::paper_default(3.0e-3));
    o.time_step = steps.map(|r| 1.0 / (r as f64 * gb.simulation.output_rate));
    let mut sim = Simulator::new(&gb, &o).unwrap();
    let r = (1.0 / (sim.time_step() * sim.sample_rate())).round() as usize;
    let mut b = Block::default();
    sim.run(4000, &mut b);
    (r, rms(&b.channels[sim.measurement]))
}

fn check(rpm: f64, plant: bool, crack: bool) -> (f64, f64) {
    let (r, a) = run(rpm, plant, crack, None);
    let (_, b) = run(rpm, plant, crack, Some(2 * r));
    let (_, c) = run(rpm, plant, crack, Some(4 * r));
    let limit = (4.0 * c - b) / 3.0;
    let (change, error) = (a / b - 1.0, a / limit - 1.0);
    println!(
        "{rpm:6.0} rpm{}{}: {r:3} steps/output (dt {:.3e} s), RMS {a:8.3} m/s²; halving changes it \
         {:+.2} %, error vs dt → 0 {:+.2} %",
        if plant { ", plant" } else { "" },
        if crack { ", 3 mm crack" } else { "" },
        1.0 / (r as f64 * 1e4),
        change * 100.0,
        error * 100.0
    );
    assert!(
        change.abs() <= 0.01,
        "{rpm} rpm: halving changes the RMS {change:e}"
    );
    assert!(
        error.abs() < 0.01,
        "{rpm} rpm: error vs the limit {error:e}"
    );
    (change, error)
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn chosen_step_is_converged_from_300_to_3000_rpm() {
    let mut worst: (f64, f64) = (0.0, 0.0);
    for rpm in (3..=30).map(|i| i as f64 * 100.0) {
        let (change, error) = check(rpm, false, false);
        worst = (worst.0.max(change.abs()), worst.1.max(error.abs()));
    }
    println!(
        "worst: halving change {:.2} %, error vs limit {:.2} %",
        worst.0 * 100.0,
        worst.1 * 100.0
    );
}

/// The rule predicts from the ideal healthy gearbox; the plant's deviations and a crack
/// add lines it does not model. Checked at the speeds where the step error is largest.
#[test]
fn chosen_step_is_converged_with_plant_and_crack() {
    for rpm in [500.0, 1000.0, 1100.0, 2200.0, 2400.0, 2800.0] {
        check(rpm, true, true);
    }
}

//! Operating-point changes mid-run (`Simulator::retarget`, used by the simulator daemon
//! for set-speed and set-load requests): the state carries over, the shaft angle stays
//! continuous, and after the transient the response is the steady state a fresh run at
//! the new point gives.

use gearwatch::config::Config;
use gearwatch::rotor::sim::{Block, SimOptions, Simulator};
use gearwatch::signal::stats::rms;

fn opts(cfg: &Config) -> SimOptions {
    SimOptions::nominal(&cfg.gearbox())
}

/// Retargeting to the same point is invisible (state carried over exactly).
#[test]
fn retarget_to_the_same_point_changes_nothing() {
    let cfg = Config::embedded();
    let o = opts(&cfg);
    let (mut a, mut b) = (
        Simulator::new(&cfg.gearbox(), &o).unwrap(),
        Simulator::new(&cfg.gearbox(), &o).unwrap(),
    );
    let (mut ba, mut bb) = (Block::default(), Block::default());
    a.run(500, &mut ba);
    b.run(500, &mut bb);
    b.retarget(o.speed_rpm, o.load_nm).unwrap();
    a.run(2000, &mut ba);
    b.run(2000, &mut bb);
    let m = a.measurement;
    let worst = ba.channels[m]
        .iter()
        .zip(&bb.channels[m])
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-9 * rms(&ba.channels[m]).max(1.0),
        "worst {worst}"
    );
    assert_eq!(ba.angle[0], bb.angle[0]);
}

/// 1000 → 1200 rpm and 50 → 80 N·m: angles continuous; 0.3 s later the response matches
/// a fresh simulator at 1200 rpm, 80 N·m within 1 % of RMS.
#[test]
fn retarget_reaches_the_new_steady_state() {
    let cfg = Config::embedded();
    let mut sim = Simulator::new(&cfg.gearbox(), &opts(&cfg)).unwrap();
    let mut b = Block::default();
    sim.run(1000, &mut b);
    let last = *b.angle[0].last().unwrap();
    sim.retarget(1200.0, 80.0).unwrap();
    sim.run(3000, &mut b);
    // Continuous: the first samples after the change were taken before it (the output
    // lags by the anti-alias filter's delay) and advance at the old speed; later ones at
    // the new speed.
    let fs = sim.sample_rate();
    let w0 = 1000.0 * std::f64::consts::TAU / 60.0;
    let w1 = 1200.0 * std::f64::consts::TAU / 60.0;
    let step = b.angle[0][0] - last;
    assert!((step - w0 / fs).abs() < 1e-9 * w0, "angle jump {step}");
    let late = b.angle[0][2999] - b.angle[0][2998];
    assert!((late - w1 / fs).abs() < 1e-9 * w1, "late step {late}");
    assert_eq!(sim.operating_at(0.0), (1200.0, 80.0));
    sim.run(3000, &mut b);
    let mut o = opts(&cfg);
    o.speed_rpm = 1200.0;
    o.load_nm = 80.0;
    let mut fresh = Simulator::new(&cfg.gearbox(), &o).unwrap();
    let mut f = Block::default();
    fresh.run(3000, &mut f);
    let m = sim.measurement;
    let (r1, r2) = (rms(&b.channels[m]), rms(&f.channels[m]));
    println!("steady RMS after retarget {r1:.4}, fresh {r2:.4} m/s²");
    assert!((r1 / r2 - 1.0).abs() < 0.01, "{r1} vs {r2}");
    assert!(sim.retarget(-5.0, 50.0).is_err());
    assert!(sim.retarget(1000.0, f64::NAN).is_err());
}

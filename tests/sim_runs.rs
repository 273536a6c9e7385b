//! The model runs kept for the references (`detect::sim_runs`): a kept run is the same
//! bits as the run made again, the same inputs find the same kept run, other inputs
//! (another length, another crack) their own.

use gearwatch::config::Config;
use gearwatch::detect::sim_runs::{fresh, kept_runs, run};
use gearwatch::gear::CrackSpec;
use gearwatch::rotor::sim::SimOptions;
use std::sync::Arc;

#[test]
fn a_kept_run_is_the_run_made_again() {
    let gb = Config::embedded().gearbox();
    let mut o = SimOptions::nominal(&gb);
    o.crack = Some(CrackSpec::uniform(
        1.0e-3,
        45f64.to_radians(),
        35f64.to_radians(),
    ));
    let a = run(&gb, &o, 600).unwrap();
    let again = fresh(&gb, &o, 600).unwrap();
    assert_eq!(a.block.channels, again.block.channels);
    assert_eq!(a.block.angle, again.block.angle);
    assert_eq!(a.pair_loss.to_bits(), again.pair_loss.to_bits());
    assert!(a.pair_loss > 0.0);
    assert!(Arc::ptr_eq(&a, &run(&gb, &o, 600).unwrap()));
    assert!(!Arc::ptr_eq(&a, &run(&gb, &o, 601).unwrap()));
    let mut healthy = o.clone();
    healthy.crack = None;
    let h = run(&gb, &healthy, 600).unwrap();
    assert!(!Arc::ptr_eq(&a, &h));
    assert_eq!(h.pair_loss, 0.0);
    assert!(kept_runs() >= 3);
}

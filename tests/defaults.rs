//! Library pieces checked at the embedded configuration (the paper's gearbox): the
//! detector's severity sweep at the configured operating point. These sit here, above the library, because
//! the signal and detector layers do not know the configuration.

use gearwatch::config::Config;
use gearwatch::detect::reference::Reference;
/// The model's matched amplitude grows with depth over the default sweep up to at least
/// 3.5 mm (the inversion needs a monotone curve; past the first depth where it stops
/// rising the reference ends its sweep), at the embedded operating point: the DANGER
/// setpoint (2.5 mm) and case C (2.57 mm) lie well inside.
#[test]
fn matched_severity_is_monotone_in_depth() {
    let cfg = Config::embedded();
    let gb = cfg.gearbox();
    let depths: Vec<f64> = cfg
        .detector
        .severity_depths_mm
        .iter()
        .map(|d| d * 1e-3)
        .collect();
    let ch = gb
        .measurement_channel()
        .expect("the configured channel exists");
    let r = Reference::build(&gb, gb.speed_rpm, gb.load_nm, ch, &depths).unwrap();
    println!(
        "matched severity sweep (depth m, amplitude): {:?}",
        r.severity_matched
    );
    for g in &r.family {
        println!("{:?}: {:?}", g.geometry, g.curve);
    }
    let top = r.severity_matched.last().map_or(0.0, |p| p.0);
    assert!(
        top >= 3.5e-3 - 1e-9,
        "identifiable only to {top} m: {:?}",
        r.severity_matched
    );
    // The kept points are the configured depths in order, none skipped: the sweep is
    // cut only at its end, so up to `top` every configured depth rose above the last.
    let kept: Vec<f64> = r.severity_matched.iter().map(|p| p.0).collect();
    assert_eq!(kept, depths[..kept.len()].to_vec());
    assert!(
        kept.len() >= depths.iter().filter(|&&d| d <= 3.5e-3 + 1e-9).count(),
        "{kept:?}"
    );
}

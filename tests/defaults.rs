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

/// The fillet-foundation fit (Sainsot et al. 2004) outside its validity range. The
/// paper's 75-tooth gear gives L* = 6.9445, just above the fit's 6.82–6.94; the model
/// extrapolates the fit there (the published polynomial evaluated as it is, not clamped
/// to the range's edge) and says so: one warning naming the coefficient, the gear and
/// the range, which `gearctl tvms` prints. The 55-tooth gear, inside, has none. Far
/// outside (a bore a third of the paper's) every coefficient out of range is named, and
/// the compliance stays finite and positive: the fit's shape carries on.
#[test]
fn the_foundation_fit_outside_its_range_is_extrapolated_and_said() {
    use gearwatch::config::Which;
    use gearwatch::gear::foundation::Foundation;
    let cfg = Config::embedded();
    let (g1, g2) = (
        cfg.gear_geometry(Which::Driving),
        cfg.gear_geometry(Which::Driven),
    );
    assert!(Foundation::new(&g1).warnings.is_empty());
    let f = Foundation::new(&g2);
    let l = f.coefficients()[0];
    assert!(
        (l - 6.9445).abs() < 1e-4 && l > 6.94,
        "L* = {l}: extrapolated, not clamped"
    );
    assert_eq!(f.warnings.len(), 1, "{:?}", f.warnings);
    let w = &f.warnings[0];
    assert!(
        w.contains("L* = 6.944") && w.contains("75-tooth") && w.contains("6.82..6.94"),
        "{w}"
    );
    let mut small = g2.clone();
    small.bore_radius /= 3.0;
    let f = Foundation::new(&small);
    assert!(f.warnings.len() >= 2, "{:?}", f.warnings);
    let c = f.compliance(0.9, 0.436, 0.0, small.root_radius() + 5e-3);
    assert!(c.is_finite() && c > 0.0, "compliance {c}");
}

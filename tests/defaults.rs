//! Library pieces checked at the embedded configuration (the paper's gearbox): the
//! decimation filter the simulator builds from `[simulation]`, and the detector's severity
//! sweep at the configured operating point. These sit here, above the library, because
//! the signal and detector layers do not know the configuration.

use gearwatch::config::Config;
use gearwatch::detect::reference::Reference;
use gearwatch::signal::decimate::{CUTOFF_FRACTION, gain, lowpass};

#[test]
fn passband_and_stopband_of_the_default_filter() {
    // The default configuration: 130 kHz in, 10 kHz out, 209 taps.
    let sim = Config::embedded().simulation;
    let fs = 1.0 / sim.time_step_s;
    let taps = lowpass(
        sim.anti_alias_taps,
        CUTOFF_FRACTION * sim.output_rate_hz / fs,
    );
    assert!(
        (gain(&taps, 916.67 / fs) - 1.0).abs() < 1e-3,
        "mesh frequency passes"
    );
    assert!(
        (gain(&taps, 1833.3 / fs) - 1.0).abs() < 1e-2,
        "second harmonic passes"
    );
    for f in [6500.0, 8000.0, 12000.0, 30000.0] {
        assert!(
            gain(&taps, f / fs) < 1e-3,
            "{f} Hz must be stopped (aliases below 3.5 kHz)"
        );
    }
}

/// The model's matched amplitude grows with depth over the default sweep (the
/// inversion needs a monotone curve), at the embedded operating point.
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
    assert_eq!(r.severity_matched.len(), depths.len());
    for w in r.severity_matched.windows(2) {
        assert!(w[1].1 > w[0].1, "{:?}", r.severity_matched);
    }
}

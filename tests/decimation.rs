//! The simulator's decimation filter against its specification, measured with tones
//! through the real decimator (not from the tap formula): flat within 0.1 dB from 0 to
//! 0.45·fs, at least 80 dB down for every tone that would alias into 0–0.45·fs (all
//! from 0.55·fs up), at every step ratio the rule may choose; and the delay is 30
//! output periods.

use gearwatch::signal::decimate::{DELAY_OUTPUTS, Decimator};

/// Output amplitude (least-squares fit at the tone's alias frequency) for a unit tone at
/// `f` Hz, `ratio` steps per output sample, output rate `fs`.
fn response(ratio: usize, fs: f64, f: f64) -> f64 {
    let mut d = Decimator::new(ratio, 8).unwrap();
    let fin = ratio as f64 * fs;
    let alias = {
        let r = f % fs;
        if r > fs / 2.0 { fs - r } else { r }
    };
    let (mut sc, mut ss, mut cc, mut sn, mut cs) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let n_out = 4000;
    let mut got = 0;
    let mut g: i64 = 0;
    while got < n_out + 100 {
        let x = (std::f64::consts::TAU * f * g as f64 / fin).sin();
        let x8 = [x; 8];
        if let Some(k) = d.push(g, &x8) {
            if k >= 100 {
                let y = d.output()[3];
                let ph = std::f64::consts::TAU * alias * k as f64 / fs;
                let (s, c) = ph.sin_cos();
                sn += s * s;
                cs += c * c;
                sc += s * c;
                ss += y * s;
                cc += y * c;
            }
            got += 1;
        }
        g += 1;
    }
    // Solve [sn sc; sc cs]·[a b] = [ss cc] for y ≈ a·sin + b·cos.
    let det = sn * cs - sc * sc;
    if det.abs() < 1e-9 * sn.max(cs) {
        // DC or Nyquist alias: plain RMS·√2.
        return (ss.powi(2) + cc.powi(2)).sqrt() / (n_out as f64);
    }
    let a = (ss * cs - cc * sc) / det;
    let b = (cc * sn - ss * sc) / det;
    (a * a + b * b).sqrt()
}

#[test]
fn passband_is_flat_to_0_45_fs() {
    let fs = 10_000.0;
    for ratio in [12, 20, 36, 96] {
        for f in [50.0, 916.7, 2000.0, 3000.0, 3667.0, 4033.0, 4300.0, 4500.0] {
            let g = response(ratio, fs, f);
            let db = 20.0 * g.log10();
            assert!(db.abs() <= 0.1, "ratio {ratio}, {f} Hz: {db:.4} dB");
        }
    }
}

#[test]
fn everything_that_would_alias_into_the_band_is_80_db_down() {
    let fs = 10_000.0;
    for ratio in [12, 20, 36, 96] {
        let fin = ratio as f64 * fs;
        let mut worst: f64 = 0.0;
        // The stop band's edge, the band 0.55–1.45·fs, then tones up to the step rate's
        // Nyquist frequency (the integrator's whole output).
        let mut tones = vec![
            5500.0, 5600.0, 6000.0, 8000.0, 9550.0, 10450.0, 14500.0, 15500.0,
        ];
        tones.extend([0.12, 0.2, 0.31, 0.4, 0.49].map(|x| x * fin));
        for f in tones {
            let g = response(ratio, fs, f);
            worst = worst.max(g);
            assert!(
                20.0 * g.log10() <= -80.0,
                "ratio {ratio}, {f} Hz: {:.1} dB",
                20.0 * g.log10()
            );
        }
        println!(
            "ratio {ratio}: worst stop-band gain {:.1} dB",
            20.0 * worst.log10()
        );
    }
}

/// A tone's output at k lines up with the input at time k/fs: the stated delay.
#[test]
fn output_k_is_the_signal_at_k_over_fs() {
    let (ratio, fs, f) = (20usize, 10_000.0, 700.0);
    let mut d = Decimator::new(ratio, 8).unwrap();
    assert_eq!(d.delay_steps(), DELAY_OUTPUTS * ratio as i64);
    let fin = ratio as f64 * fs;
    for g in 0..200_000i64 {
        let x = (std::f64::consts::TAU * f * g as f64 / fin).sin();
        if let Some(k) = d.push(g, &[x; 8])
            && k > 100
        {
            let expect = (std::f64::consts::TAU * f * k as f64 / fs).sin();
            assert!(
                (d.output()[0] - expect).abs() < 2e-4,
                "k {k}: {} vs {expect}",
                d.output()[0]
            );
            assert_eq!(g - k * ratio as i64, d.delay_steps());
        }
    }
}

/// Changing the ratio mid-signal (the simulator's step following a speed change) keeps
/// the output on the tone within 1e-3 and on the same time grid.
#[test]
fn a_retimed_decimator_continues_the_signal() {
    let (fs, f) = (10_000.0, 1234.0);
    let mut d = Decimator::new(20, 8).unwrap();
    let mut ratio = 20i64;
    let mut g = 0i64;
    let mut last_k = -DELAY_OUTPUTS - 1;
    let mut switched = false;
    while last_k < 600 {
        let fin = ratio as f64 * fs;
        let x = (std::f64::consts::TAU * f * g as f64 / fin).sin();
        if let Some(k) = d.push(g, &[x; 8]) {
            assert_eq!(k, last_k + 1, "outputs stay consecutive");
            last_k = k;
            if k > 100 {
                let expect = (std::f64::consts::TAU * f * k as f64 / fs).sin();
                assert!(
                    (d.output()[0] - expect).abs() < 1e-3,
                    "k {k}: {} vs {expect}",
                    d.output()[0]
                );
            }
            if k == 300 && !switched {
                // On the grid: renumber and continue at 32 steps per output.
                d.retime(32).unwrap();
                g = g / ratio * 32;
                ratio = 32;
                switched = true;
            }
        }
        g += 1;
    }
    assert!(switched);
}

#[test]
fn odd_ratios_are_refused() {
    assert!(Decimator::new(13, 8).is_err());
    assert!(Decimator::new(0, 8).is_err());
}

//! The healthy template at an operating point never learnt (`detect::predict`).
//!
//! 1. Against the model itself: a gearbox whose only deviations are known per-tooth
//!    errors (no bearing scatter, no noise, no fluctuation), its steady-state residual
//!    per hunting-cycle slot at 1000 rpm identifies the teeth, and the prediction at
//!    1250 rpm and at 80 N·m matches the residual simulated there.
//! 2. Against the plant (slow tier): baselines learnt offline (20 dB, the default plant
//!    with its bearing scatter, stiffness scatter and load-dependent profiles) at 1000 rpm
//!    predict the ones learnt at 1250 rpm and at 80 N·m, measured in the judge's own
//!    units (printed; docs/detector.md "An operating point never learnt" has the table).
//!    `PLANT_WITHOUT=b|l|s|f` (any combination) takes the bearing scatter, the
//!    load-dependent profiles, the tooth stiffness scatter or the slow fluctuations out
//!    of the plant, to see which deviation the prediction misses.

use gearwatch::config::Config;
use gearwatch::detect::baseline::Template;
use gearwatch::detect::predict::{self, Kernels, Source};
use gearwatch::rotor::{Gearbox, ToothDeviations};

/// Per-tooth errors of about the default plant's size, seeded.
fn teeth_errors(teeth: [u32; 2], seed: u64) -> ToothDeviations {
    // splitmix64 and Box-Muller: seeded normals without a dependency.
    let mut state = seed;
    let mut uniform = move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut draw = |n: u32, s: f64| -> Vec<f64> {
        (0..n)
            .map(|_| {
                let (u, v) = (uniform().max(1e-300), uniform());
                s * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
            })
            .collect()
    };
    ToothDeviations {
        position: [draw(teeth[0], 2e-6), draw(teeth[1], 2e-6)],
        profile: [draw(teeth[0], 1e-6), draw(teeth[1], 1e-6)],
        stiffness: [draw(teeth[0], 0.02), draw(teeth[1], 0.02)],
        bearing_scale: Vec::new(),
    }
}

/// The steady residual (deviated − ideal model) per slot of the hunting cycle at
/// `point`: what a gearbox with exactly these deviations would have the detector learn.
fn steady_template(gb: &Gearbox, d: &ToothDeviations, point: (f64, f64), ch: usize) -> Template {
    let bins = predict::bins_at(gb, point.0);
    let mut t = predict::simulate_template(gb, d, point, ch, bins, None).unwrap();
    t.scale = 0.002;
    t
}

/// RMS over slots and bins of `a − b`'s in-band orders (no mesh harmonics, no shaft
/// orders 0-1), and of `b`'s: what the order filter lets the decision see.
fn filtered_rms(
    a: &Template,
    b: &Template,
    bins: usize,
    teeth: u32,
    max_order: usize,
) -> (f64, f64) {
    let mut f = gearwatch::detect::reference::order_filter(bins, teeth, max_order);
    let (mut e, mut s, mut out) = (0.0, 0.0, Vec::new());
    for (x, y) in a.coef.iter().zip(&b.coef) {
        let d: Vec<f64> = x[0].iter().zip(&y[0]).map(|(p, q)| p - q).collect();
        f.apply(&d, &mut out);
        e += out.iter().map(|v| v * v).sum::<f64>();
        f.apply(&y[0], &mut out);
        s += out.iter().map(|v| v * v).sum::<f64>();
    }
    let n = (a.coef.len() * bins) as f64;
    ((e / n).sqrt(), (s / n).sqrt())
}

#[test]
fn the_model_predicts_its_own_teeth_at_a_new_speed_and_load() {
    let gb = Config::embedded().gearbox();
    let ch = gb.measurement_channel().unwrap();
    let d = teeth_errors(gb.teeth(), 5);
    let from = (1000.0, 50.0);
    let learnt = steady_template(&gb, &d, from, ch);
    let k0 = Kernels::build(&gb, from, ch, None, &[]).unwrap();
    assert!(k0.settled < 0.02, "kernels not settled: {}", k0.settled);
    let bins0 = predict::bins_at(&gb, from.0);
    let spectra = predict::identify(&[Source {
        template: &learnt,
        bins: bins0,
        weights: &[],
        kernels: &k0,
    }])
    .unwrap();
    println!(
        "identification: {} equations, misfit {:.2e}",
        spectra.equations, spectra.misfit
    );
    for to in [(1000.0, 50.0), (1250.0, 50.0), (1000.0, 80.0)] {
        let ks = predict::kernels_at(&gb, to, ch, 0.002, &[]).unwrap();
        let bins = predict::bins_at(&gb, to.0);
        let pred = spectra.template([&ks[0], &ks[1], &ks[2]], bins, 0.002);
        let truth = steady_template(&gb, &d, to, ch);
        let f2 = to.0 / 60.0 * 55.0 / 75.0;
        let max_order = (0.45 * 10_000.0 / f2) as usize;
        let (e, s) = filtered_rms(&pred, &truth, bins, gb.teeth()[1], max_order);
        let (e0, _) = filtered_rms(&learnt, &truth, bins, gb.teeth()[1], max_order);
        println!(
            "{to:?}: prediction error {e:.4} of {s:.4} m/s² ({:.1} %); the source template as it is: {:.1} %",
            100.0 * e / s,
            100.0 * e0 / s
        );
        // Measured 5.4-7.1 %: the rest are the products of two teeth's errors (orders
        // neither gear has alone), which the prediction leaves out.
        assert!(e < 0.1 * s, "{to:?}: prediction error {e} of {s}");
        if to.0 != from.0 {
            assert!(
                e0 > 0.5 * s && e < e0 / 5.0,
                "{to:?}: no better than the old template"
            );
        }
    }
}

/// The judge's view of a template error: per slot, the error's order-filtered,
/// whitened matched output at every lag in units of the null's per-revolution σ.
/// Returns (RMS over slots and lags, the largest |mean over the slots| over lags): the
/// per-revolution variance it adds and the bias every revolution of a cycle carries.
fn judged(
    err: &Template,
    b: &gearwatch::detect::baseline::Baseline,
    r: &gearwatch::detect::reference::Reference,
) -> (f64, f64) {
    use gearwatch::detect::indicators::MatchedFilter;
    let bins = b.bins;
    let mut f = gearwatch::detect::reference::order_filter(bins, r.teeth[1], r.max_order());
    let mut w = MatchedFilter::new(&r.signature).whitened(&b.matched_weights);
    let sigma = b.null.expect("a null model").sigma;
    let (mut sq, mut n) = (0.0, 0usize);
    let mut mean = vec![0.0; bins];
    let mut corr = Vec::new();
    for c in &err.coef {
        f.spectrum_only(&c[0]);
        w.correlate_spectrum(f.spectrum(), &mut corr);
        for (m, v) in mean.iter_mut().zip(&corr) {
            sq += (v / sigma).powi(2);
            n += 1;
            *m += v / sigma / err.coef.len() as f64;
        }
    }
    (
        (sq / n as f64).sqrt(),
        mean.iter().fold(0.0, |a, v| a.max(v.abs())),
    )
}

fn minus(a: &Template, b: &Template) -> Template {
    Template {
        coef: a
            .coef
            .iter()
            .zip(&b.coef)
            .map(|(x, y)| {
                let d = |i: usize| {
                    x[i].iter()
                        .zip(&y[i])
                        .map(|(p, q)| p - q)
                        .collect::<Vec<f64>>()
                };
                [d(0), d(1), d(2)]
            })
            .collect(),
        scale: a.scale,
    }
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn the_plant_at_a_new_speed_from_a_baseline_learnt_elsewhere() {
    use gearwatch::detect::offline;
    use gearwatch::detect::reference::reference_for;
    let mut cfg = Config::embedded();
    if let Ok(v) = std::env::var("PLANT_WITHOUT") {
        if v.contains('b') {
            cfg.plant.bearing_scatter_pct = 0.0;
        }
        if v.contains('l') {
            cfg.plant.load_profile_error_um = [0.0; 2];
        }
        if v.contains('s') {
            cfg.plant.tooth_stiffness_scatter_pct = 0.0;
        }
        if v.contains('f') {
            cfg.plant.speed_fluctuation_pct = 0.0;
            cfg.plant.load_fluctuation_pct = 0.0;
        }
    }
    let base = cfg.offline_setup();
    let ch = base.gearbox.measurement_channel().unwrap();
    let learn = |rpm: f64, load: f64, seed: u64| {
        let mut s = base.clone();
        s.gearbox.speed_rpm = rpm;
        s.gearbox.load_nm = load;
        offline::learn_baseline(&s, Some(20.0), seed).expect("baseline")
    };
    let from = learn(1000.0, 50.0, 31);
    let gb = &base.gearbox;
    let k0 = Kernels::build(gb, (from.speed_rpm, from.load_nm), ch, None, &[]).unwrap();
    let steps: usize = std::env::var("BEARING_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(8);
    let id = predict::identify_with_bearings(
        gb,
        &[predict::Learnt {
            template: &from.template,
            bins: from.bins,
            weights: &from.matched_weights,
            kernels: &k0,
        }],
        ch,
        steps,
    )
    .unwrap();
    let spectra = id.spectra;
    let truth = gearwatch::rotor::Plant::new(&gb.plant, gb.teeth(), gb.bearings(), 50.0);
    println!("the plant's bearings {:?}", truth.bearing_scale);
    println!(
        "identified from 1000 rpm: {} equations, weighted misfit {:?}, bearings {:?}",
        spectra.equations, id.misfits, id.bearings
    );
    for (to, seed) in [
        ((1000.0, 50.0), 32),
        ((1250.0, 50.0), 33),
        ((1000.0, 80.0), 34),
    ] {
        let there = learn(to.0, to.1, seed);
        let r = reference_for(gb, &base.detector, (there.speed_rpm, there.load_nm), ch).unwrap();
        let ks = predict::kernels_at(
            gb,
            (there.speed_rpm, there.load_nm),
            ch,
            there.template.scale,
            &id.bearings,
        )
        .unwrap();
        let pred = spectra.template([&ks[0], &ks[1], &ks[2]], there.bins, there.template.scale);
        {
            // The same with each kind held to its prior size (`identify_map`).
            let k0b =
                Kernels::build(gb, (from.speed_rpm, from.load_nm), ch, None, &id.bearings).unwrap();
            let map = predict::identify_map(&[Source {
                template: &from.template,
                bins: from.bins,
                weights: &from.matched_weights,
                kernels: &k0b,
            }])
            .unwrap();
            let p2 = map.template([&ks[0], &ks[1], &ks[2]], there.bins, there.template.scale);
            let (e2, eb2) = judged(&minus(&p2, &there.template), &there, &r);
            println!("{to:?}: with priors {e2:.2} σ rms (max bias {eb2:.2})");
        }
        let null = there.null.unwrap();
        let (own, own_bias) = judged(&there.template, &there, &r);
        let (e, eb) = judged(&minus(&pred, &there.template), &there, &r);
        let (e0, eb0) = judged(&minus(&from.template, &there.template), &there, &r);
        if to.0 != from.speed_rpm {
            // Measured 1.60 σ against 11.53 σ for the old template (default plant).
            assert!(
                e < e0 / 4.0,
                "{to:?}: prediction {e} σ, the old template {e0} σ"
            );
        }
        println!(
            "{to:?}: template itself {own:.2} σ rms (cycle mean max {own_bias:.2}); predicted − learnt {e:.2} σ rms (max bias {eb:.2}); \
             the 1000 rpm template as it is {e0:.2} (max bias {eb0:.2}); learnt template's own error: slot var {:.3}, bias var {:.4}",
            null.slot_var, null.bias_var
        );
    }
}

/// Two learnt speeds (1000 and 1500 rpm) identify the teeth together and predict the
/// one between (1250 rpm, learnt too, to compare), in the judge's units (printed, and
/// asserted only to beat reusing the nearer template).
#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn two_learnt_speeds_predict_one_between() {
    use gearwatch::detect::offline;
    use gearwatch::detect::reference::reference_for;
    let base = Config::embedded().offline_setup();
    let ch = base.gearbox.measurement_channel().unwrap();
    let gb = &base.gearbox;
    let learn = |rpm: f64, seed: u64| {
        let mut s = base.clone();
        s.gearbox.speed_rpm = rpm;
        offline::learn_baseline(&s, Some(20.0), seed).expect("baseline")
    };
    let (a, b, mid) = (learn(1000.0, 41), learn(1500.0, 42), learn(1250.0, 43));
    let ka = Kernels::build(gb, (a.speed_rpm, a.load_nm), ch, None, &[]).unwrap();
    let kb = Kernels::build(gb, (b.speed_rpm, b.load_nm), ch, None, &[]).unwrap();
    let sources = [(&a, &ka), (&b, &kb)].map(|(x, k)| predict::Learnt {
        template: &x.template,
        bins: x.bins,
        weights: &x.matched_weights,
        kernels: k,
    });
    let id = predict::identify_with_bearings(gb, &sources, ch, 8).unwrap();
    println!("two speeds: misfits {:?}", id.misfits);
    let r = reference_for(gb, &base.detector, (mid.speed_rpm, mid.load_nm), ch).unwrap();
    let ks = predict::kernels_at(
        gb,
        (mid.speed_rpm, mid.load_nm),
        ch,
        mid.template.scale,
        &id.bearings,
    )
    .unwrap();
    let pred = id
        .spectra
        .template([&ks[0], &ks[1], &ks[2]], mid.bins, mid.template.scale);
    let (e, eb) = judged(&minus(&pred, &mid.template), &mid, &r);
    let (e0, eb0) = judged(&minus(&a.template, &mid.template), &mid, &r);
    println!(
        "1250 rpm from 1000 and 1500 rpm: {e:.2} σ rms (max bias {eb:.2}); the 1000 rpm template {e0:.2} ({eb0:.2})"
    );
    assert!(e < e0 / 4.0, "prediction {e} σ, the old template {e0} σ");
}

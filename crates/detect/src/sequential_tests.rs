//! Closed-form checks of the sequential decision: the error function, Siegmund's run
//! lengths against simulated CUSUMs of i.i.d. Gaussian increments (null and shifted),
//! the thresholds solved back to their rate, the union over independent lags, the
//! maximum of normals, and the split-half shift estimate.

use super::*;
use crate::cusum::{Bank, Sequential};

/// Mean run length of one CUSUM `S = max(0, S + δz − δ²/2)` to `h`, z ~ N(μ, 1),
/// over `runs` seeded runs.
fn simulated_arl(delta: f64, mu: f64, h: f64, runs: usize, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = Normal::new(mu, 1.0).unwrap();
    let mut total = 0u64;
    for _ in 0..runs {
        let mut s = 0.0_f64;
        let mut t = 0u64;
        while s < h {
            s = (s + delta * n.sample(&mut rng) - 0.5 * delta * delta).max(0.0);
            t += 1;
        }
        total += t;
    }
    total as f64 / runs as f64
}

#[test]
fn erfc_matches_tabulated_values() {
    // Abramowitz & Stegun, table 7.1.
    for (x, want) in [
        (0.0, 1.0),
        (0.5, 0.479_500_122),
        (1.0, 0.157_299_207),
        (2.0, 0.004_677_735),
        (-1.0, 1.842_700_793),
    ] {
        assert!(
            (erfc(x) / want - 1.0).abs() < 2e-7,
            "erfc({x}) = {}",
            erfc(x)
        );
    }
}

/// In-control run lengths: Siegmund's approximation within 6 % of 4000 simulated runs
/// each (their own standard error is 1.6 %).
#[test]
fn siegmund_null_arl_matches_simulation() {
    for (delta, h, seed) in [(1.0, 4.0, 1), (0.5, 3.0, 2), (2.0, 6.0, 3)] {
        let want = siegmund_arl(-0.5 * delta * delta, delta, h);
        let got = simulated_arl(delta, 0.0, h, 4000, seed);
        assert!(
            (got / want - 1.0).abs() < 0.06,
            "δ {delta}, h {h}: simulated {got:.1}, Siegmund {want:.1}"
        );
    }
}

/// A step to the design shift: the mean delay from a CUSUM at 0 is Siegmund's
/// out-of-control run length, ≈ 2(h + 1.166 − 1)/δ² for δ = 1 (within 3 %; the
/// simulation's standard error is about 1 %).
#[test]
fn step_change_delay_matches_closed_form() {
    let (delta, h) = (1.0, 10.0);
    let want = siegmund_arl(0.5 * delta * delta, delta, h);
    assert!((want - 2.0 * (h + 0.166)).abs() < 0.01, "{want}");
    let got = simulated_arl(delta, delta, h, 4000, 4);
    assert!(
        (got / want - 1.0).abs() < 0.03,
        "simulated {got:.2}, closed form {want:.2}"
    );
}

/// The solved thresholds give back the rate they were solved for (1e-9 per revolution,
/// about one a year at 1000 rpm), and higher thresholds for more lags and more bias.
#[test]
fn thresholds_solve_back_to_their_rate() {
    let null = NullModel {
        sigma: 1.0,
        long_run: 1.2,
        bias_var: 0.004,
        slot_var: 0.044,
        lags: 150.0,
        revolutions: 600,
        scale_sd: 0.01,
        lag_count: 0.0,
    };
    let d = Design::for_rate(&null, 1e-9);
    let used = d.thresholds.iter().filter(|h| h.is_finite()).count();
    assert!(used >= 2, "{d:?}");
    for (&delta, &h) in SHIFTS.iter().zip(&d.thresholds) {
        if h.is_finite() {
            let r = null.rate(delta, h);
            assert!(
                (r * used as f64 / 1e-9 - 1.0).abs() < 1e-6,
                "δ {delta}: {r}"
            );
        }
    }
    let clean = NullModel {
        bias_var: 0.0,
        slot_var: 0.0,
        lags: 1.0,
        ..null
    };
    let d0 = Design::for_rate(&clean, 1e-9);
    for k in 0..SHIFTS.len() {
        assert!(d.thresholds[k] > d0.thresholds[k] || !d.thresholds[k].is_finite());
    }
    let (i, share) = implied_rate(&null, &d);
    assert!((i.estimate / 1e-9 - 1.0).abs() < 1e-6);
    assert!(i.low < i.estimate && i.estimate < i.high, "{i:?}");
    assert!((0.0..=1.0).contains(&share));
}

/// Over independent lags the bank's run length is the single lag's divided by their
/// number: ten lags of unit normals, thresholds for an ARL of 15 000 revolutions, 200
/// simulated alarms (standard error 7 %), within 25 %. (The union over the bank's
/// shifts is counted as if they were independent; they are not, which lengthens short
/// run lengths: measured 1.8x at 150, 1.5x at 1500, 1.1x at 15 000, 0.9x at 150 000
/// on one lag. At the production thresholds, 20-30 nats, the alarms of different
/// shifts are distinct events and the count is right.)
#[test]
fn independent_lags_divide_the_run_length() {
    let null = NullModel {
        sigma: 1.0,
        long_run: 1.0,
        bias_var: 0.0,
        slot_var: 0.0,
        lags: 10.0,
        revolutions: 1_000_000,
        scale_sd: 0.0,
        lag_count: 0.0,
    };
    let design = Design::for_arl(&null, 15_000.0);
    let mut bank = Bank::new(10, design);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = Normal::new(0.0, 1.0).unwrap();
    let mut z = [0.0; 10];
    let (mut alarms, mut revs) = (0u64, 0u64);
    while alarms < 200 {
        z.iter_mut().for_each(|v| *v = n.sample(&mut rng));
        revs += 1;
        if bank.update(&z, 1.0).ratio >= 1.0 {
            alarms += 1;
            bank.reset();
        }
    }
    let arl = revs as f64 / alarms as f64;
    assert!((arl / 15_000.0 - 1.0).abs() < 0.25, "ARL {arl:.1}");
}

#[test]
fn expected_maxima_of_normals() {
    assert!(expected_max_of_normals(1.0).abs() < 1e-6);
    // E[max of 2] = 1/√π.
    assert!((expected_max_of_normals(2.0) - 1.0 / std::f64::consts::PI.sqrt()).abs() < 1e-5);
    // Tabulated: the mean of the largest of 100 standard normals is 2.50759.
    assert!((expected_max_of_normals(100.0) - 2.50759).abs() < 1e-4);
    let m = effective_count(expected_max_of_normals(137.0));
    assert!((m / 137.0 - 1.0).abs() < 1e-3, "{m}");
}

/// A shift of 0.6 σ at one lag of 64: the split-half estimate reads it within 0.1 from
/// 800 revolutions (its standard error is 0.035) where the plain maximum of the lag
/// means would be biased by the choice.
#[test]
fn split_half_shift_is_unbiased() {
    let null = NullModel {
        sigma: 1.0,
        long_run: 1.0,
        bias_var: 0.0,
        slot_var: 0.0,
        lags: 64.0,
        revolutions: 1000,
        scale_sd: 0.0,
        lag_count: 0.0,
    };
    let mut s = Sequential::new(64, Design::for_rate(&null, 1e-6));
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let n = Normal::new(0.0, 1.0).unwrap();
    s.mark();
    let mut z = [0.0; 64];
    for _ in 0..800 {
        z.iter_mut().for_each(|v| *v = n.sample(&mut rng));
        z[17] += 0.6;
        s.update(&z);
    }
    let m = s.mean_shift().unwrap();
    assert!((m - 0.6).abs() < 0.1, "{m}");
}

/// A template error that repeats every hunting cycle (11 slots, variance 0.3 per slot
/// about a zero cycle mean, a new pattern every 20 000 revolutions) under unit noise,
/// which the model counts as independent noise of that variance: conservative. The
/// small shift's CUSUM accumulates over a few cycles, where the pattern partly cancels:
/// it crosses less than half as often as the model says; the largest shift crosses
/// within a revolution and sees nearly the whole variance (the model is 25 % high: 11
/// values have a lighter tail than a normal's; 229 crossings, standard error 7 %).
/// The model's rate is never below the simulated one.
#[test]
fn a_periodic_template_error_counted_as_noise_is_conservative() {
    let hunting = 11usize;
    let null = NullModel {
        sigma: 1.0,
        long_run: 1.0,
        bias_var: 0.0,
        slot_var: 0.3,
        lags: 1.0,
        revolutions: 1_000_000,
        scale_sd: 0.0,
        lag_count: 1.0,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = Normal::new(0.0, 1.0).unwrap();
    for (delta, h, patterns, least) in [(0.7, 6.0, 100, 0.3), (5.6, 9.0, 250, 0.6)] {
        let (mut crossings, mut revolutions) = (0u64, 0u64);
        for _ in 0..patterns {
            let mut e: Vec<f64> = (0..hunting).map(|_| n.sample(&mut rng)).collect();
            let mean = e.iter().sum::<f64>() / hunting as f64;
            let sd = (e.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / hunting as f64).sqrt();
            e.iter_mut()
                .for_each(|v| *v = (*v - mean) / sd * 0.3_f64.sqrt());
            let mut s = 0.0_f64;
            for t in 0..20_000 {
                s = (s + delta * (n.sample(&mut rng) + e[t % hunting]) - 0.5 * delta * delta)
                    .max(0.0);
                if s >= h {
                    crossings += 1;
                    s = 0.0;
                }
            }
            revolutions += 20_000;
        }
        let simulated = crossings as f64 / revolutions as f64;
        let model = null.rate(delta, h);
        assert!(
            model >= simulated * 0.95 && model * least < simulated,
            "δ {delta}: model {model:.3e}, simulated {simulated:.3e} ({crossings} crossings)"
        );
    }
}

/// The remembered design is the one computed afresh, for inputs seen before, for new
/// ones, and after more distinct inputs than are kept (the oldest forgotten, then
/// computed again), with a rate that differs in its last bit counted as another input.
#[test]
fn remembered_designs_equal_fresh_ones() {
    let null = NullModel {
        sigma: 1.0,
        long_run: 1.2,
        bias_var: 0.004,
        slot_var: 0.044,
        lags: 40.0,
        revolutions: 600,
        scale_sd: 0.01,
        lag_count: 0.0,
    };
    let fresh = |n: &NullModel, rate: f64| {
        let d = Design::for_rate(n, rate);
        (d, implied_rate(n, &d))
    };
    let same = |a: (Design, (Interval, f64)), b: (Design, (Interval, f64))| {
        let bits = |v: &(Design, (Interval, f64))| {
            let mut out: Vec<u64> = v.0.thresholds.iter().map(|h| h.to_bits()).collect();
            let i = v.1.0;
            out.extend([i.estimate, i.low, i.high, v.1.1].map(f64::to_bits));
            out
        };
        bits(&a) == bits(&b)
    };
    let rate = 1e-8;
    let first = design_and_implied(&null, rate);
    assert!(same(first, fresh(&null, rate)));
    assert!(same(design_and_implied(&null, rate), first));
    let next = f64::from_bits(rate.to_bits() + 1);
    assert!(same(design_and_implied(&null, next), fresh(&null, next)));
    for k in 0..DESIGNS_KEPT + 1 {
        let other = NullModel {
            sigma: 1.0 + k as f64 * 1e-3,
            ..null
        };
        design_and_implied(&other, rate);
    }
    assert!(same(design_and_implied(&null, rate), fresh(&null, rate)));
}

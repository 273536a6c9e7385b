//! Detector compute: the monitor's work per 1024-sample frame in steady state
//! (model residual, angle resampling, and per completed revolution the averages, order
//! and matched filters, indicators, alarm state), on replayed healthy frames of the
//! default gearbox (`gearwatch::bench::steady`). Then, with 256-sample frames so that
//! most frames complete no revolution, the cost of a frame without a decision and of the
//! revolution's decision on its own, and what that means in 10 kHz channels per core;
//! and the sequential decision's share of that decision (its CUSUM bank timed alone).
//!
//! Last, the frame's cost in units of one 1024-point complex FFT timed beside it (the
//! figure to compare across machines and days: target ≤ 20 FFT units, aim 10), and the
//! angle resampler's share in the same units, timed alone.
//!
//! Run: `cargo bench --bench detector`. The CPU is printed first.

use criterion::{Criterion, criterion_group, criterion_main};
use gearwatch::bench::roofline::FftUnit;
use gearwatch::bench::steady::SteadyMonitor;
use gearwatch::config::Config;
use std::time::{Duration, Instant};

fn per_frame(c: &mut Criterion) {
    let cfg = Config::embedded();
    let mut m = SteadyMonitor::new(&cfg, 1024).expect("steady state");
    c.bench_function("detector: one 1024-sample frame, steady state", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                m.prepare();
                let t = Instant::now();
                m.push();
                total += t.elapsed();
            }
            total
        })
    });
}

/// Median cost of frames that judged no revolution and of those that judged one, with
/// 256-sample frames (a revolution is about 818 samples at the defaults). Medians, not
/// means: on a shared VM a preempted frame would otherwise weigh in at milliseconds.
fn split() {
    let cfg = Config::embedded();
    let fs = cfg.simulation.output_rate_hz;
    let mut m = SteadyMonitor::new(&cfg, 256).expect("steady state");
    let (mut plain, mut dec) = (Vec::new(), Vec::new());
    for _ in 0..20_000 {
        m.prepare();
        let t = Instant::now();
        let revs = m.push();
        let e = t.elapsed().as_secs_f64();
        match revs {
            0 => plain.push(e),
            1 => dec.push(e),
            _ => {}
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let (np, nd) = (plain.len(), dec.len());
    let per_sample = median(&mut plain) / 256.0;
    let per_rev = median(&mut dec) - per_sample * 256.0;
    let cusum = sequential_update(&m);
    let rev_samples = fs * 60.0 / cfg.operating.speed_rpm * cfg.gears.driven.teeth as f64
        / cfg.gears.driving.teeth as f64;
    let per_1024 = per_sample * 1024.0 + per_rev * 1024.0 / rev_samples;
    println!(
        "\nsplit (256-sample frames, medians of {np} without a decision and {nd} with one):\n  per sample (residual, resampling): {:.4} µs\n  per revolution (decision): {:.1} µs\n  per 1024-sample frame at the defaults ({:.2} revolutions): {:.1} µs → {:.0} channels at {fs:.0} Hz per core",
        per_sample * 1e6,
        per_rev * 1e6,
        1024.0 / rev_samples,
        per_1024 * 1e6,
        1024.0 / fs / per_1024
    );
    if let Some(c) = cusum {
        println!(
            "  of which the sequential decision (CUSUM bank, {} lags, no probes): {:.2} µs = {:.1} % of the revolution's decision",
            c.1,
            c.0 * 1e6,
            100.0 * c.0 / per_rev
        );
    }
}

/// Median cost of one revolution's update of the sequential decision (the CUSUM bank at
/// every lag and design shift, thresholds as the learnt baseline's null gives them) on
/// seeded unit-normal z: the part of the decision the sequential test adds, against the
/// whole revolution's decision measured beside it (the bound: within 10 %).
fn sequential_update(m: &SteadyMonitor) -> Option<(f64, usize)> {
    use gearwatch::detect::cusum::Sequential;
    use gearwatch::detect::sequential::{Design, revolutions_per_year};
    let b = m.monitor.baseline()?;
    let null = b.null?;
    let cfg = Config::embedded();
    let teeth = [cfg.gears.driving.teeth, cfg.gears.driven.teeth];
    let per_rev =
        cfg.detector.false_alarms_per_year / revolutions_per_year(cfg.operating.speed_rpm, teeth);
    let lags = b.bins;
    let mut seq = Sequential::new(lags, Design::for_rate(&null, per_rev));
    // Fixed pseudo-random z (xorshift; uniform in ±√3, unit variance: the bank's cost
    // does not depend on the distribution).
    let mut x = 0x9e37_79b9_7f4a_7c15_u64;
    let z: Vec<Vec<f64>> = (0..64)
        .map(|_| {
            (0..lags)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 12f64.sqrt()
                })
                .collect()
        })
        .collect();
    let mut times = Vec::with_capacity(400);
    for r in 0..400 {
        let t = Instant::now();
        for k in 0..50 {
            std::hint::black_box(seq.update(&z[(r + k) % z.len()]));
        }
        times.push(t.elapsed().as_secs_f64() / 50.0);
    }
    times.sort_by(f64::total_cmp);
    Some((times[times.len() / 2], lags))
}

/// The per-frame cost in units of one 1024-point complex FFT measured on the same core in
/// the same run: 25 rounds, each 100 steady-state 1024-sample frames then 2000 FFTs, and
/// the ratio taken per round (so a slow minute of the machine slows both sides of it).
fn fft_units() {
    let cfg = Config::embedded();
    let mut m = SteadyMonitor::new(&cfg, 1024).expect("steady state");
    let mut unit = FftUnit::default();
    let (mut frame, mut fft, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..25 {
        let mut total = Duration::ZERO;
        for _ in 0..100 {
            m.prepare();
            let t = Instant::now();
            m.push();
            total += t.elapsed();
        }
        let f = total.as_secs_f64() / 100.0;
        let u = unit.time(2000);
        frame.push(f);
        fft.push(u);
        ratio.push(f / u);
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (f, u) = (med(&mut frame), med(&mut fft));
    let (lo, hi) = (
        ratio.iter().copied().fold(f64::INFINITY, f64::min),
        ratio.iter().copied().fold(0.0, f64::max),
    );
    let r = med(&mut ratio);
    println!(
        "\nin FFT units (25 paired rounds, medians): one 1024-sample frame {:.1} µs; one 1024-point complex FFT (rustfft, f64, same core, same run) {:.2} µs;\n  frame = {r:.1} FFT units (rounds {lo:.1}-{hi:.1}; target ≤ 20, aim 10)",
        f * 1e6,
        u * 1e6
    );
}

/// The angle resampler alone in the same units: two signals (the detector's vibration
/// and its residual), 1.25 bins per sample as at the default gearbox's 1000 rpm, 400
/// frames of 1024 samples per round, 15 rounds each paired with 2000 FFTs. Its share of
/// the frame, which the whole-frame figure cannot show.
fn resample_alone() {
    use gearwatch::detect::resample::AngleResampler;
    let n = 1024 * 400;
    let step = std::f64::consts::TAU / 1024.0 / 0.8;
    let ang: Vec<f64> = (0..n)
        .map(|i| step * i as f64 + 1e-4 * (i as f64 * 1e-3).sin())
        .collect();
    let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
    let y: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
    let mut unit = FftUnit::default();
    let mut ratio = Vec::new();
    for _ in 0..15 {
        let mut rs = AngleResampler::new(1024, 2);
        let mut acc = 0.0;
        let t = Instant::now();
        for c in 0..400 {
            let s = c * 1024..(c + 1) * 1024;
            rs.push(&ang[s.clone()], &[&x[s.clone()], &y[s]], |rev| {
                acc += rev.signals[0][5]
            });
        }
        let e = t.elapsed().as_secs_f64() / 400.0;
        std::hint::black_box(acc);
        ratio.push(e / unit.time(2000));
    }
    ratio.sort_by(f64::total_cmp);
    println!(
        "  of which the angle resampler alone (two signals, 1.25 bins per sample; 15 paired rounds): {:.1} FFT units (rounds {:.1}-{:.1})",
        ratio[7], ratio[0], ratio[14]
    );
}

/// The frame's cost when many monitors are judged in turn on one thread, as a
/// detector's worker thread judges its machines: 400 monitors from one learnt baseline,
/// each round every monitor given the same 10 frames in turn, then 2000 FFTs; per
/// monitor-frame in FFT units (8 rounds, medians). Beside the lone monitor's figure it
/// shows what the monitors' state costs once it no longer stays in the caches.
fn interleaved() {
    use gearwatch::bench::fleet_steady::{SteadyFleet, time_interleaved};
    let mut fleet = SteadyFleet::new(&Config::embedded(), 400).expect("steady fleet");
    let r = time_interleaved(&mut fleet, 8, 10);
    println!(
        "  {} monitors judged in turn on one thread: {:.1} µs per monitor-frame = {:.1} FFT units (rounds {:.1}-{:.1})",
        r.monitors,
        r.per_frame_s * 1e6,
        r.fft_units[0],
        r.fft_units[1],
        r.fft_units[2]
    );
}

fn all(c: &mut Criterion) {
    println!(
        "\nCPU: {}; cores: {}; vector features: {}\n",
        gearwatch::simd::cpu_model(),
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        gearwatch::simd::vector_features()
    );
    per_frame(c);
    split();
    fft_units();
    resample_alone();
    interleaved();
}

criterion_group!(benches, all);
criterion_main!(benches);

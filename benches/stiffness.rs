//! Mesh stiffness cost: one-time pair setup, one healthy TVMS curve over a mesh period
//! at 360 samples, and a whole driven-gear revolution with a 20-slice width crack
//! (targets: < 100 µs and < 5 ms on one core after setup).
//!
//! Run: `cargo bench --bench stiffness`.

use criterion::{Criterion, criterion_group, criterion_main};
use gearwatch::config::{Config, Which};
use gearwatch::gear::{CrackSpec, GearPair, MeshStiffness};
use std::hint::black_box;

fn stiffness(c: &mut Criterion) {
    let cfg = Config::embedded();
    let (g1, g2) = (
        cfg.gear_geometry(Which::Driving),
        cfg.gear_geometry(Which::Driven),
    );
    let method = cfg.stiffness.method;
    c.bench_function(
        "setup: gear pair (tooth tables, timing, contact grid)",
        |b| b.iter(|| GearPair::new(black_box(&g1), black_box(&g2), method).unwrap()),
    );
    let pair = GearPair::new(&g1, &g2, method).unwrap();
    let mut out = vec![0.0; 360];
    c.bench_function("healthy TVMS over one mesh period, 360 samples", |b| {
        b.iter(|| pair.healthy_curve_into(black_box(&mut out)))
    });
    // Through the width with a varying depth: all 20 slices differ (eq. 23).
    let through = CrackSpec {
        depth: 3e-3,
        direction: 45f64.to_radians(),
        position: 35f64.to_radians(),
        width: None,
        end_depth: Some(1e-3),
    };
    c.bench_function(
        "revolution table, 20-slice crack through the width (eq. 23)",
        |b| b.iter(|| MeshStiffness::build(&pair, Some(black_box(&through)), 20).unwrap()),
    );
    let partial = CrackSpec {
        width: Some(10e-3),
        end_depth: None,
        ..through
    };
    c.bench_function(
        "revolution table, 20-slice crack half the width (eq. 22)",
        |b| b.iter(|| MeshStiffness::build(&pair, Some(black_box(&partial)), 20).unwrap()),
    );
    let table = MeshStiffness::build(&pair, Some(&through), 20).unwrap();
    let rev = table.revolution();
    c.bench_function("table lookup (one rotor time step)", |b| {
        let mut th = 0.0;
        b.iter(|| {
            th += 1.7e-3;
            if th > rev {
                th -= rev;
            }
            black_box(table.at(black_box(th)))
        })
    });
}

criterion_group!(benches, stiffness);
criterion_main!(benches);

//! Reference tests against the paper's Tables 3–10 (config/reference/paper-tables.toml, a copy
//! of the project's reference file) with these tolerances:
//! contact ratio ± 0.002, healthy mean within 1 %, q1_max ± 0.03 mm, every cracked
//! case's reduction within ± 1.0 percentage point of the paper's IM value.

#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use gearwatch::gear::Method;
use gearwatch::gear::crack::q1_max;

#[test]
fn healthy_pair_contact_ratio_mean_and_q1_max() {
    let t = tables();
    let pair = paper_pair(Method::Improved);
    assert!(
        (pair.contact_ratio - 1.794).abs() <= 0.002,
        "contact ratio {}",
        pair.contact_ratio
    );
    let healthy = f(&cases(&t, "depth_cases")[0], "im_mean_1e8_n_per_m") * 1e8;
    let km = mean(&pair, None);
    assert!(
        (km / healthy - 1.0).abs() < 0.01,
        "healthy mean {km:e} vs paper {healthy:e}"
    );
    let q1 = q1_max(&pair.gear, 45f64.to_radians(), 35f64.to_radians()) * 1e3;
    let paper_q1 = f(t["crack_reference"].as_table().unwrap(), "q1_max_mm");
    assert!(
        (q1 - paper_q1).abs() <= 0.03,
        "q1_max {q1} mm vs {paper_q1}"
    );
}

/// Checks every case of one table, printing the comparison (visible with --nocapture).
fn check(label: &str, rows: Vec<(String, gearwatch::gear::CrackSpec, f64)>) {
    let pair = paper_pair(Method::Improved);
    let mut worst: f64 = 0.0;
    for (case, spec, paper) in rows {
        let ours = reduction(&pair, &spec);
        println!(
            "{label} case {case}: ours {ours:+.2} %, paper {paper:+.2} %, diff {:+.2} pp",
            ours - paper
        );
        assert!(
            (ours - paper).abs() <= 1.0,
            "{label} case {case}: {ours:.2} % vs paper {paper:.2} %"
        );
        worst = worst.max((ours - paper).abs());
    }
    println!("{label}: worst difference {worst:.2} pp");
}

#[test]
fn table_4_crack_depth() {
    let t = tables();
    let rows = cases(&t, "depth_cases")
        .into_iter()
        .skip(1)
        .map(|c| {
            (
                c["case"].as_str().unwrap().to_string(),
                crack(f(&c, "depth_mm"), 45.0, 35.0, None, None),
                f(&c, "im_reduction_pct"),
            )
        })
        .collect();
    check("Table 4", rows);
}

#[test]
fn table_6_crack_width() {
    let t = tables();
    let rows = cases(&t, "width_cases")
        .into_iter()
        .skip(1)
        .map(|c| {
            let spec = crack(
                3.0,
                45.0,
                35.0,
                Some(f(&c, "crack_width_mm")),
                Some(f(&c, "end_depth_mm")),
            );
            (
                c["case"].as_str().unwrap().to_string(),
                spec,
                f(&c, "im_reduction_pct"),
            )
        })
        .collect();
    check("Table 6", rows);
}

#[test]
fn table_8_crack_position() {
    let t = tables();
    let rows = cases(&t, "position_cases")
        .into_iter()
        .skip(1)
        .map(|c| {
            (
                c["case"].as_str().unwrap().to_string(),
                crack(3.0, 45.0, f(&c, "position_deg"), None, None),
                f(&c, "im_reduction_pct"),
            )
        })
        .collect();
    check("Table 8", rows);
}

#[test]
fn table_10_crack_direction() {
    let t = tables();
    let rows = cases(&t, "direction_cases")
        .into_iter()
        .map(|c| {
            (
                c["case"].as_str().unwrap().to_string(),
                crack(3.0, f(&c, "direction_deg"), 35.0, None, None),
                f(&c, "im_reduction_pct"),
            )
        })
        .collect();
    check("Table 10", rows);
}

#[test]
fn table_3_sweep_stiffness_falls_with_depth() {
    let pair = paper_pair(Method::Improved);
    // Table 3: 0..60 % of the through-tooth size in 2 % steps (0, 0.13, ... 3.85 mm).
    let mut prev = mean(&pair, None);
    for i in 1..=30 {
        let q = 3.85 * i as f64 / 30.0;
        let k = mean(&pair, Some(&crack(q, 45.0, 35.0, None, None)));
        assert!(k < prev, "depth {q:.2} mm: {k:e} not below {prev:e}");
        prev = k;
    }
}

#[test]
fn table_5_sweep_stiffness_falls_with_width() {
    let pair = paper_pair(Method::Improved);
    let mut prev = mean(&pair, None);
    for lc in 1..=20 {
        let k = mean(
            &pair,
            Some(&crack(3.0, 45.0, 35.0, Some(lc as f64), Some(0.0))),
        );
        assert!(k < prev, "width {lc} mm: {k:e} not below {prev:e}");
        prev = k;
    }
    // Case 22 ("120 %"): through the width with q_e = q_0.
    let k = mean(&pair, Some(&crack(3.0, 45.0, 35.0, Some(20.0), Some(3.0))));
    assert!(k < prev);
}

#[test]
fn table_7_sweep_stiffness_rises_with_position() {
    let pair = paper_pair(Method::Improved);
    let mut prev = 0.0;
    for psi in (15..=65).step_by(5) {
        let k = mean(&pair, Some(&crack(3.0, 45.0, psi as f64, None, None)));
        assert!(k > prev, "position {psi} deg: {k:e} not above {prev:e}");
        prev = k;
    }
}

#[test]
fn table_9_sweep_stiffness_falls_then_rises_with_direction() {
    let pair = paper_pair(Method::Improved);
    let ks: Vec<(f64, f64)> = (0..=18)
        .map(|i| {
            let nu = 5.0 * i as f64;
            (nu, mean(&pair, Some(&crack(3.0, nu, 35.0, None, None))))
        })
        .collect();
    let (nu_min, _) = ks
        .iter()
        .copied()
        .fold((0.0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
    assert!(
        (75.0..=85.0).contains(&nu_min),
        "minimum at {nu_min} deg, paper: near 80"
    );
    for w in ks.windows(2) {
        if w[1].0 <= nu_min {
            assert!(w[1].1 < w[0].1, "not falling at {} deg", w[1].0);
        } else {
            assert!(w[1].1 > w[0].1, "not rising at {} deg", w[1].0);
        }
    }
}

//! Identities and properties of the mesh stiffness model: zero-depth crack is
//! the healthy tooth, one slice is the uniform model, positivity over the whole cycle,
//! slice-count convergence, the revolution table's periodicity, and the improved vs
//! traditional comparison of Figure 3 on the Table 1 pairs.

#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use gearwatch::gear::crack::{CrackError, depth_limit};
use gearwatch::gear::{GearGeometry, GearPair, MeshStiffness, Method};

#[test]
fn zero_depth_crack_equals_healthy_tooth() {
    let pair = paper_pair(Method::Improved);
    let h = MeshStiffness::build(&pair, None, 40).unwrap();
    for spec in [
        crack(0.0, 45.0, 35.0, None, None),
        crack(0.0, 45.0, 35.0, Some(10.0), Some(0.0)),
    ] {
        let z = MeshStiffness::build(&pair, Some(&spec), 40).unwrap();
        for i in 0..2000 {
            let th = h.revolution() * i as f64 / 2000.0;
            assert_eq!(z.at(th), h.at(th));
        }
    }
    // A tiny crack is a tiny change, not a jump.
    let tiny = MeshStiffness::build(&pair, Some(&crack(1e-6, 45.0, 35.0, None, None)), 40).unwrap();
    assert!((tiny.window_mean() / h.window_mean() - 1.0).abs() < 1e-5);
}

#[test]
fn one_slice_equals_the_uniform_depth_model() {
    let pair = paper_pair(Method::Improved);
    // Eq. (23) with one slice: the slice at mid-face carries sqrt((q0² + qe²)/2).
    let (q0, qe) = (3.0f64, 1.0f64);
    let mid = ((q0 * q0 + qe * qe) / 2.0).sqrt();
    let one = MeshStiffness::build(&pair, Some(&crack(q0, 45.0, 35.0, None, Some(qe))), 1).unwrap();
    let uni = MeshStiffness::build(&pair, Some(&crack(mid, 45.0, 35.0, None, None)), 40).unwrap();
    for i in 0..500 {
        let th = pair.mesh_period * 2.0 * i as f64 / 500.0;
        assert!((one.at(th) - uni.at(th)).abs() <= 1e-9 * uni.at(th));
    }
    // Eq. (23) with q_e = q_0 is the uniform crack, whatever the slice count.
    let through = MeshStiffness::build(
        &pair,
        Some(&crack(q0, 45.0, 35.0, Some(20.0), Some(q0))),
        40,
    )
    .unwrap();
    let uniform =
        MeshStiffness::build(&pair, Some(&crack(q0, 45.0, 35.0, None, None)), 40).unwrap();
    assert_eq!(through.window_mean(), uniform.window_mean());
}

#[test]
fn slice_count_is_converged_at_the_default() {
    let pair = paper_pair(Method::Improved);
    for spec in [
        crack(3.0, 45.0, 35.0, Some(10.0), Some(0.0)),
        crack(3.0, 45.0, 35.0, None, Some(0.0)),
    ] {
        let k = |n| {
            MeshStiffness::build(&pair, Some(&spec), n)
                .unwrap()
                .window_mean()
        };
        let (k40, k400) = (k(40), k(400));
        let rel = (k40 / k400 - 1.0).abs();
        println!("slices 40 vs 400: {rel:.2e}");
        assert!(rel < 2e-4, "40 slices differ from 400 by {rel:e}");
    }
}

#[test]
fn stiffness_positive_and_finite_over_the_whole_revolution() {
    let pair = paper_pair(Method::Improved);
    let limit = |nu: f64| depth_limit(&pair.gear, nu.to_radians(), 35f64.to_radians()) * 1e3;
    let specs = [
        None,
        Some(crack(3.85, 45.0, 35.0, None, None)),
        Some(crack(3.0, 90.0, 35.0, None, None)),
        Some(crack(limit(45.0), 45.0, 35.0, None, None)),
        Some(crack(limit(90.0), 90.0, 35.0, None, None)),
        Some(crack(3.0, 0.0, 15.0, None, None)),
        Some(crack(3.0, 45.0, 35.0, Some(7.0), Some(0.0))),
    ];
    for s in specs.iter() {
        let t = MeshStiffness::build(&pair, s.as_ref(), 40).unwrap();
        for i in 0..20_000 {
            let k = t.at(t.revolution() * i as f64 / 20_000.0);
            assert!(k.is_finite() && k > 0.0, "{s:?}: k = {k} at sample {i}");
        }
    }
}

#[test]
fn depth_beyond_limit_and_bad_parameters_are_refused() {
    let pair = paper_pair(Method::Improved);
    let lim = depth_limit(&pair.gear, 45f64.to_radians(), 35f64.to_radians()) * 1e3;
    let err = |s| MeshStiffness::build(&pair, Some(&s), 40).unwrap_err();
    assert!(matches!(
        err(crack(lim + 0.01, 45.0, 35.0, None, None)),
        CrackError::TooDeep { .. }
    ));
    assert!(matches!(
        err(crack(-1.0, 45.0, 35.0, None, None)),
        CrackError::NotFiniteNonNegative {
            field: "depth_mm",
            ..
        }
    ));
    assert!(matches!(
        err(crack(f64::NAN, 45.0, 35.0, None, None)),
        CrackError::NotFiniteNonNegative { .. }
    ));
    assert!(matches!(
        err(crack(1.0, 91.0, 35.0, None, None)),
        CrackError::Direction(_)
    ));
    assert!(matches!(
        err(crack(1.0, 45.0, 5.0, None, None)),
        CrackError::Position { .. }
    ));
    assert!(matches!(
        err(crack(1.0, 45.0, 88.0, None, None)),
        CrackError::Position { .. }
    ));
    assert!(matches!(
        err(crack(1.0, 45.0, 35.0, Some(21.0), None)),
        CrackError::Width { .. }
    ));
    assert!(matches!(
        err(crack(1.0, 45.0, 35.0, Some(10.0), Some(1.0))),
        CrackError::EndDepthWithPartialWidth(_)
    ));
    // Every case of Tables 3–10 is admitted, Table 10 case G included.
    for (q, nu, psi) in [
        (3.85, 45.0, 35.0),
        (3.0, 90.0, 35.0),
        (3.0, 80.0, 35.0),
        (3.0, 45.0, 15.0),
        (3.0, 45.0, 65.0),
    ] {
        MeshStiffness::build(&pair, Some(&crack(q, nu, psi, None, None)), 40).unwrap();
    }
    // The traditional model has no transition curve to crack.
    let tm = paper_pair(Method::Traditional);
    assert_eq!(
        MeshStiffness::build(&tm, Some(&crack(1.0, 45.0, 35.0, None, None)), 40).unwrap_err(),
        CrackError::Method
    );
}

#[test]
fn revolution_table_is_periodic_and_cracked_only_where_the_tooth_meshes() {
    let pair = paper_pair(Method::Improved);
    let h = MeshStiffness::build(&pair, None, 40).unwrap();
    let c = MeshStiffness::build(&pair, Some(&crack(3.0, 45.0, 35.0, None, None)), 40).unwrap();
    let t = pair.mesh_period;
    let span = pair.contact_span();
    for i in 0..3000 {
        let th = h.revolution() * i as f64 / 3000.0 + 1e-4;
        // Table lookup against direct evaluation of the healthy model.
        let direct = pair.healthy_tvms(th);
        assert!(
            (h.at(th) - direct).abs() < 2e-6 * direct,
            "at {th}: {} vs {direct}",
            h.at(th)
        );
        // Periodic over a driven-gear revolution (up to the rounding of th + 2π·N2/N1).
        assert!((c.at(th) - c.at(th + c.revolution())).abs() < 1e-9 * c.at(th));
        assert!((c.at(th) - c.at(th - 3.0 * c.revolution())).abs() < 1e-9 * c.at(th));
        let cracked_in_contact = th < span || th > c.revolution() - 1e-9;
        if !cracked_in_contact {
            assert_eq!(
                c.at(th),
                h.at(th),
                "crack felt at {th} rad, outside its contact"
            );
        }
    }
    // Inside the cracked tooth's contact the stiffness is lower.
    assert!(c.at(0.5 * t) < h.at(0.5 * t));
    assert!(c.at(1.2 * t) < h.at(1.2 * t));
}

/// The time stepping's stiffness is the mean over one step's rotation: it must equal
/// the mean of the point lookup over the window (here by a 4000-point midpoint rule),
/// also across a pair's entry and exit, where the point value jumps; w = 0 is the point.
#[test]
fn window_mean_is_the_mean_of_the_stiffness_over_the_window() {
    let pair = paper_pair(Method::Improved);
    let c = MeshStiffness::build(&pair, Some(&crack(3.0, 45.0, 35.0, None, None)), 40).unwrap();
    let (t, span) = (pair.mesh_period, pair.contact_span());
    // Half a step at 1000 rpm and dt = 1/130 000 s, and ten times that. The window mean
    // takes each pair's curve as linear over the window; the table's grid (about 1e-3
    // rad) puts kinks inside it: 3e-5 at entry for the step's window. A point sample
    // there would be off by half a pair's stiffness (tens of percent).
    for (w, tol) in [
        (0.5 * 104.72 / 130_000.0, 1e-4),
        (5.0 * 104.72 / 130_000.0, 5e-4),
    ] {
        // Across entries (k·T), exits (span + k·T), the cracked pair's, and in between.
        for th in [
            0.0,
            1e-5,
            span,
            span - 2e-5,
            t,
            1.5 * t,
            t + span,
            17.3 * t + 1e-4,
        ] {
            let m = 4000;
            let quad: f64 = (0..m)
                .map(|i| c.at(th - w + 2.0 * w * (i as f64 + 0.5) / m as f64))
                .sum::<f64>()
                / m as f64;
            let win = c.at_window(th, w);
            assert!(
                (win - quad).abs() < tol * quad,
                "w {w:.2e} at {th}: window {win:.6e} vs quadrature {quad:.6e}"
            );
        }
    }
    for i in 0..500 {
        let th = c.revolution() * i as f64 / 500.0 + 3e-4;
        assert_eq!(c.at_window(th, 0.0), c.at(th));
    }
}

fn table1_gear(teeth: u32, bore_mm: f64) -> GearGeometry {
    GearGeometry {
        teeth,
        module: 3e-3,
        pressure_angle: 20f64.to_radians(),
        addendum_coef: 1.0,
        clearance_coef: 0.25,
        face_width: 20e-3,
        bore_radius: bore_mm * 1e-3,
        youngs_modulus: 206e9,
        poisson: 0.3,
    }
}

/// Figure 3: the traditional model (cantilever on the base circle) departs from the
/// improved one, and the sign of the error follows the side of 41 teeth on which the
/// base circle lies inside or outside the root circle. Measured means are printed.
#[test]
fn improved_vs_traditional_on_table_1_pairs() {
    let rel = |teeth: u32, bore: f64| {
        let g = table1_gear(teeth, bore);
        let im = GearPair::new(&g, &g, Method::Improved).unwrap();
        let tm = GearPair::new(&g, &g, Method::Traditional).unwrap();
        let (a, b) = (
            MeshStiffness::build(&im, None, 1).unwrap().healthy_mean(),
            MeshStiffness::build(&tm, None, 1).unwrap().healthy_mean(),
        );
        println!(
            "{teeth} teeth: IM mean {a:.4e} N/m, TM mean {b:.4e} N/m, TM/IM - 1 = {:+.1} %",
            (b / a - 1.0) * 100.0
        );
        b / a - 1.0
    };
    let r22 = rel(22, 11.7);
    let r62 = rel(62, 35.7);
    let rf41 = 3.0 * (41.0 / 2.0 - 1.25);
    let r41 = rel(41, 0.4 * rf41);
    // 22 teeth: root circle inside the base circle, TM drops the tooth below r_b: stiffer.
    assert!(r22 > 0.15, "22 teeth: TM/IM - 1 = {r22}");
    // 62 teeth: base circle inside the root circle, TM's beam is longer: softer.
    assert!(r62 < -0.10, "62 teeth: TM/IM - 1 = {r62}");
    // Near 41 teeth the circles nearly coincide and the two models are closest.
    assert!(r41.abs() < r22.abs().min(r62.abs()), "41 teeth: {r41}");
}

/// At every pair entry of a revolution, sampled the way `gearctl tvms --csv` samples
/// (angle = T·periods·i/n, which rounds a hair to either side of i·T), the value is the
/// right side's (the entering pair included), never the left side's: an interpolated
/// file then has no false once-per-revolution steps. Both sides differ by the jump.
#[test]
fn jumps_are_sampled_on_the_same_side_at_every_entry() {
    let pair = paper_pair(Method::Improved);
    let t = MeshStiffness::build(&pair, None, 40).unwrap();
    let period = t.mesh_period();
    let teeth = 75usize;
    let per = 360usize;
    let n = per * teeth;
    let (mut left_side, mut jumps) = (0, 0);
    for k in 0..teeth {
        let i = k * per;
        let angle = period * teeth as f64 * i as f64 / n as f64;
        let at = t.at(angle);
        let right = t.at(k as f64 * period + 1e-6 * period);
        let left = t.at(k as f64 * period - 1e-6 * period);
        let jump = (right - left).abs();
        assert!(
            jump > 0.05 * right,
            "period {k}: no jump at entry ({left} -> {right})"
        );
        jumps += 1;
        if (at - right).abs() > 1e-3 * jump {
            left_side += 1;
        }
        // The zero-width window agrees with the point value there.
        let w0 = t.at_window(angle, 0.0);
        assert!((w0 - at).abs() <= 1e-12 * at, "period {k}: {w0} vs {at}");
    }
    assert_eq!(jumps, teeth);
    assert_eq!(
        left_side, 0,
        "{left_side} of {teeth} entries sampled on the left side"
    );
}

/// The cracked tooth's stiffness loss (`pair_loss`, the severity the detector reports)
/// against the total mesh stiffness sampled over a driven revolution: one cracked pair
/// per revolution, so 1 − mean_cracked / mean_healthy = loss / N2 (within 0.5 % of the
/// loss, the sampling's and the trapezoid's error). 0 when healthy; rising with depth.
#[test]
fn stiffness_loss_of_the_cracked_tooth_matches_the_sampled_mesh() {
    let pair = paper_pair(Method::Improved);
    let h = MeshStiffness::build(&pair, None, 40).unwrap();
    assert_eq!(h.pair_loss(), 0.0);
    let n = 200_000;
    let mean = |t: &MeshStiffness| {
        (0..n)
            .map(|i| t.at(t.revolution() * (i as f64 + 0.5) / n as f64))
            .sum::<f64>()
            / n as f64
    };
    let mh = mean(&h);
    let teeth = (h.revolution() / h.mesh_period()).round();
    let mut last = 0.0;
    for q in [0.64, 1.28, 2.57, 3.85] {
        let c = MeshStiffness::build(&pair, Some(&crack(q, 45.0, 35.0, None, None)), 40).unwrap();
        let loss = c.pair_loss();
        let sampled = teeth * (1.0 - mean(&c) / mh);
        assert!(
            (loss - sampled).abs() < 5e-3 * loss,
            "{q} mm: {loss} vs sampled {sampled}"
        );
        assert!(loss > last && loss < 1.0, "{q} mm: {loss} after {last}");
        last = loss;
    }
}

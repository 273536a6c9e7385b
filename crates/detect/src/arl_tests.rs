//! The CUSUM run length: the Markov chain against simulated CUSUMs and against
//! Siegmund's approximation where that is exact, the chain's convergence in its
//! states, and the tabulated correction against fresh chains, on and between its nodes.

use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Mean run length of `S = max(0, S + X)`, X ~ N(m, 1), to `b`, over `runs` seeded runs.
fn simulated(m: f64, b: f64, runs: usize, seed: u64) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = Normal::new(m, 1.0).unwrap();
    let mut lengths = Vec::with_capacity(runs);
    for _ in 0..runs {
        let (mut s, mut t) = (0.0_f64, 0u64);
        while s < b {
            s = (s + n.sample(&mut rng)).max(0.0);
            t += 1;
        }
        lengths.push(t as f64);
    }
    let mean = lengths.iter().sum::<f64>() / runs as f64;
    let var = lengths.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / (runs - 1) as f64;
    (mean, (var / runs as f64).sqrt())
}

/// The chain against 3000 simulated runs each, within 3.5 standard errors (about 6 %),
/// at the drifts of the bank's two largest shifts and of a small one; Siegmund's
/// approximation is off by far more than that at the largest.
#[test]
fn the_chain_matches_simulated_run_lengths() {
    for (m, b, seed) in [
        (-2.74, 0.70, 1),
        (-1.37, 1.43, 2),
        (-0.35, 3.0, 3),
        (-2.74, 1.5, 4),
    ] {
        let chain = chain_arl(m, b, states_for(b));
        let (sim, se) = simulated(m, b, 3000, seed);
        assert!(
            (chain - sim).abs() < 3.5 * se,
            "m {m}, b {b}: chain {chain:.1}, simulated {sim:.1} ± {se:.1}"
        );
    }
    // Where the table matters: Siegmund's run length at m = −2.74, b = 0.70 is about
    // half the true one, at b = 1.5 about 1.3 times it.
    let s = siegmund_arl(-2.74, 1.0, 0.70);
    assert!(s / chain_arl(-2.74, 0.70, states_for(0.70)) < 0.7, "{s}");
}

/// Where Siegmund's approximation is exact (small drift, threshold of many σ) the
/// chain agrees with it within 1 %, at run lengths up to 10¹²: the elimination keeps
/// its relative accuracy.
#[test]
fn the_chain_agrees_with_siegmund_in_its_limit() {
    for (m, b) in [(-0.05, 10.0), (-0.1, 12.0), (-0.25, 14.0), (-0.35, 16.0)] {
        let s = siegmund_arl(m, 1.0, b);
        let c = chain_arl(m, b, states_for(b));
        assert!(
            (c / s - 1.0).abs() < 0.01,
            "m {m}, b {b}: chain {c:.4e}, Siegmund {s:.4e}"
        );
    }
    assert!(chain_arl(-0.35, 16.0, states_for(16.0)) > 1e4);
    assert!(chain_arl(-1.5, 16.0, states_for(16.0)) > 1e20);
}

/// Twice the states change the run length by less than 0.1 %.
#[test]
fn the_chain_has_converged_in_its_states() {
    for (m, b) in [(-2.8, 2.0), (-1.4, 4.0), (-0.35, 9.0), (0.5, 3.0)] {
        let a = chain_arl(m, b, states_for(b));
        let c = chain_arl(m, b, 2 * states_for(b));
        assert!((a / c - 1.0).abs() < 1e-3, "m {m}, b {b}: {a} vs {c}");
    }
}

/// Nodes of the table recomputed: the stored correction is the chain's (to the 1e-6
/// the table is written with).
#[test]
fn the_table_holds_the_chains_corrections() {
    let (ms, bs) = grid();
    for (i, j) in [
        (0, 3),
        (9, 8),
        (13, 12),
        (20, 20),
        (26, 6),
        (30, 40),
        (40, 5),
        (35, 1),
    ] {
        let (m, b) = (ms[i], bs[j]);
        let want = (chain_arl(m, b, states_for(b)) / siegmund_arl(m, 1.0, b)).ln();
        assert!(
            (CORRECTION[i][j] - want).abs() < 2e-6,
            "m {m}, b {b}: table {}, chain {want}",
            CORRECTION[i][j]
        );
    }
}

/// Between the nodes, where the design's thresholds fall (drifts of the bank's shifts,
/// thresholds of 1-20 σ, run lengths below 10¹⁶), the interpolated run length is within
/// 2 % of a fresh chain's.
#[test]
fn between_the_nodes_the_run_length_is_within_two_percent() {
    for (m, b) in [
        (-2.737, 2.05),
        (-2.737, 2.88),
        (-1.369, 4.9),
        (-1.369, 6.6),
        (-0.684, 9.71),
        (-0.342, 18.9),
        (-3.3, 1.1),
        (-0.9, 7.3),
    ] {
        let c = chain_arl(m, b, states_for(b));
        let t = arl(m, 1.0, b);
        assert!(
            (t / c - 1.0).abs() < 0.02,
            "m {m}, b {b}: table {t:.4e}, chain {c:.4e}"
        );
    }
    // Units: the same run length for a scaled increment.
    assert!((arl(-5.6, 2.0, 8.0) / arl(-2.8, 1.0, 4.0) - 1.0).abs() < 1e-12);
}

/// Writes `arl_table.rs` (with GEARWATCH_WRITE_ARL_TABLE=1; else prints its first row):
/// `cargo test --release -p gearwatch-detect arl::tests::write_the_correction_table --
/// --ignored`.
#[test]
#[ignore = "generator of arl_table.rs (about a minute in release)"]
fn write_the_correction_table() {
    const ROWS: usize = 41;
    const COLS: usize = 65;
    let (m_min, m_step, b_step) = (-4.0, 0.125, 0.25);
    let rows: Vec<Vec<f64>> = (0..ROWS)
        .map(|i| {
            let m = m_min + i as f64 * m_step;
            (0..COLS)
                .map(|j| {
                    let b = j as f64 * b_step;
                    (chain_arl(m, b, states_for(b)) / siegmund_arl(m, 1.0, b)).ln()
                })
                .collect()
        })
        .collect();
    let mut out = String::from(
        "//! ln(run length by the Markov chain / Siegmund's) of a CUSUM of i.i.d. N(m, 1)\n\
         //! increments to a threshold of b σ, started at 0 (see `arl.rs`). Rows: drift m\n\
         //! from M_MIN in steps of M_STEP; columns: b from 0 in steps of B_STEP. Written\n\
         //! by `arl::tests::write_the_correction_table`; do not edit by hand.\n\n",
    );
    out += &format!(
        "pub const M_MIN: f64 = {m_min:.1};\npub const M_STEP: f64 = {m_step};\npub const B_STEP: f64 = {b_step};\n\n"
    );
    out += &format!("#[rustfmt::skip]\npub static CORRECTION: [[f64; {COLS}]; {ROWS}] = [\n");
    for r in &rows {
        out += "    [\n";
        for chunk in r.chunks(8) {
            out += "        ";
            out += &chunk
                .iter()
                .map(|v| format!("{v:.7},"))
                .collect::<Vec<_>>()
                .join(" ");
            out += "\n";
        }
        out += "    ],\n";
    }
    out += "];\n";
    if std::env::var("GEARWATCH_WRITE_ARL_TABLE").as_deref() == Ok("1") {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/src/arl_table.rs");
        std::fs::write(path, out).unwrap();
    } else {
        println!("{:?}", rows[0]);
    }
}

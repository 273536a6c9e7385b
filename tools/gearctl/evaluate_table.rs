//! The human table of `gearctl evaluate --matrix`: one row per cell and depth, then the
//! grid's summary; with `--method both`, the two methods' delays and false alarms side
//! by side first.

use gearwatch::detect::Method;
use gearwatch::evaluate::matrix::{CellResult, CrossLoadSummary, Summary};

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.filter(|x| x.is_finite()).map_or("-".into(), f)
}

/// The table of every method that ran, then (with two) the comparison.
pub fn print(results: &[CellResult], summaries: &[(Method, Summary)]) {
    for (m, s) in summaries {
        let mine: Vec<&CellResult> = results.iter().filter(|r| r.method == *m).collect();
        println!("method: {m}");
        print_one(&mine, s);
        println!();
    }
    if summaries.len() == 2 {
        compare(results, summaries[0].0, summaries[1].0);
    }
}

/// Delay per depth and false alarms per hour of two methods, cell by cell.
fn compare(results: &[CellResult], a: Method, b: Method) {
    println!(
        "{:<22} {:>7} {:>10} {:>10} {:>10} {:>10}",
        "cell",
        "depth",
        format!("{a} rev"),
        format!("{b} rev"),
        format!("{a} f.a."),
        format!("{b} f.a.")
    );
    let (mut wins_a, mut wins_b) = (0, 0);
    for ra in results.iter().filter(|r| r.method == a) {
        let Some(rb) = results.iter().find(|r| r.method == b && r.name == ra.name) else {
            continue;
        };
        let (Some(ea), Some(eb)) = (&ra.evaluation, &rb.evaluation) else {
            println!("{:<22} a run failed", ra.name);
            continue;
        };
        for (i, (ca, cb)) in ea.cases.iter().zip(&eb.cases).enumerate() {
            let first = i == 0;
            match (ca.delay_revolutions, cb.delay_revolutions) {
                (Some(x), Some(y)) if x < y => wins_a += 1,
                (Some(x), Some(y)) if y < x => wins_b += 1,
                (Some(_), None) => wins_a += 1,
                (None, Some(_)) => wins_b += 1,
                _ => {}
            }
            let fa = |e: &gearwatch::evaluate::Evaluation| {
                format!(
                    "{}",
                    e.false_alarms
                        + e.false_alarms_in_cases_before_onset
                        + e.speed_load_change_false_alarms
                )
            };
            println!(
                "{:<22} {:>7.2} {:>10} {:>10} {:>10} {:>10}",
                if first { ra.name.as_str() } else { "" },
                ca.depth_mm,
                opt(ca.delay_revolutions, |v| format!("{v:.1}")),
                opt(cb.delay_revolutions, |v| format!("{v:.1}")),
                if first { fa(ea) } else { String::new() },
                if first { fa(eb) } else { String::new() },
            );
        }
    }
    println!();
    println!(
        "earlier detection: {a} in {wins_a} cases, {b} in {wins_b} (f.a.: false alarms in the healthy hours, before onsets and across the steps)"
    );
}

fn print_one(results: &[&CellResult], s: &Summary) {
    println!(
        "{:<22} {:>7} {:>9} {:>7} {:>7} {:>8} {:>13} {:>6} {:>8} {:>7} {:>6} {:>13}",
        "cell",
        "depth",
        "delay rev",
        "bound",
        "d/bound",
        "est mm",
        "range mm",
        "holds",
        "DANGER",
        "f.a./h",
        "h",
        "implied f.a./y"
    );
    for &r in results {
        let Some(e) = &r.evaluation else {
            println!(
                "{:<22} failed: {}",
                r.name,
                r.error.as_deref().unwrap_or("?")
            );
            continue;
        };
        for (i, c) in e.cases.iter().enumerate() {
            let first = i == 0;
            println!(
                "{:<22} {:>7.2} {:>9} {:>7} {:>7} {:>8} {:>13} {:>6} {:>8} {:>7} {:>6} {:>13}",
                if first { r.name.as_str() } else { "" },
                c.depth_mm,
                opt(c.delay_revolutions, |v| format!("{v:.1}")),
                opt(c.bound_revolutions, |v| format!("{v:.1}")),
                opt(c.delay_over_bound, |v| format!("{v:.2}")),
                opt(c.estimated_depth_mm, |v| format!("{v:.2}")),
                c.depth_range_mm
                    .map_or("-".into(), |r| format!("{:.2}..{:.2}", r[0], r[1])),
                c.range_holds_truth
                    .map_or("-", |h| if h { "yes" } else { "no" }),
                opt(c.danger_delay_revolutions, |v| format!("{v:.1}")),
                if first {
                    opt(e.false_alarms_per_hour, |v| format!("{v:.2}"))
                } else {
                    String::new()
                },
                if first {
                    format!("{:.2}", e.healthy_hours)
                } else {
                    String::new()
                },
                match (first, e.implied_false_alarms_per_year) {
                    (true, Some(i)) => format!("{:.2} ({:.2}-{:.1})", i.estimate, i.low, i.high),
                    _ => String::new(),
                },
            );
        }
    }
    println!();
    println!(
        "{} cells ({} failed), {} cracked cases: {} detected; range holds the truth in {} ({}); median range width {} mm",
        s.cells,
        s.failed_cells,
        s.cracked_cases,
        s.detected,
        s.range_holds_truth,
        opt(s.range_holds_truth_pct, |v| format!("{v:.0} %")),
        opt(s.median_range_width_mm, |v| format!("{v:.2}"))
    );
    println!(
        "false alarms: {} in {:.2} healthy hours, {} before onsets, {} across speed and load steps",
        s.false_alarms,
        s.healthy_hours,
        s.false_alarms_before_onset,
        s.speed_load_change_false_alarms
    );
    println!(
        "null tails (Gumbel fits of 100-revolution maxima): at most {} predicted exceedances of a setpoint per year; one per year at z {} at most",
        opt(s.predicted_exceedances_per_year_max, |v| format!("{v:.3e}")),
        opt(s.z_for_one_per_year_max, |v| format!("{v:.2}"))
    );
    let per: Vec<String> = s
        .persistent_z_for_one_per_year_max
        .iter()
        .map(|(n, z)| format!("{n} {z:.2}"))
        .collect();
    println!(
        "under the persistence rule: one per year at z {}; the alarm rule predicts at most {} false alarms per year (one per year with the setpoints times {})",
        if per.is_empty() {
            "-".into()
        } else {
            per.join(", ")
        },
        opt(s.predicted_alarms_per_year_max, |v| format!("{v:.3e}")),
        opt(s.setpoint_factor_for_one_per_year_max, |v| format!(
            "{v:.2}"
        ))
    );
    if let Some(f) = s.false_alarms_per_year {
        println!(
            "sequential decision set for {f} false alarms per year: the cells' thresholds imply at most {} per year (90 % upper end at most {})",
            opt(s.implied_false_alarms_per_year_max, |v| format!("{v:.2}")),
            opt(s.implied_false_alarms_per_year_high_max, |v| format!(
                "{v:.2}"
            ))
        );
    }
    for p in &s.probe_checks {
        println!("{}", p.summary());
    }
    let b = &s.delay_over_bound;
    println!(
        "delay over Lorden's bound: {} cases, median {}, largest {}, {} within 1.5",
        b.cases,
        opt(b.median_delay_over_bound, |v| format!("{v:.2}")),
        opt(b.max_delay_over_bound, |v| format!("{v:.2}")),
        b.within_1_5
    );
    if let Some(x) = &s.cross_load {
        println!();
        print_cross_load(results, x);
    }
}

/// A crack present while learning: per cell the healthy comparison's z, then per depth
/// the z, the state the evidence calls for and the depth range; then the grid's null.
fn print_cross_load(results: &[&CellResult], x: &CrossLoadSummary) {
    println!("a crack present while learning (baselines at two loads compared):");
    println!(
        "{:<22} {:>13} {:>9} {:>7} {:>7} {:>13} {:>6}",
        "cell", "loads N·m", "healthy z", "depth", "z", "range mm", "state"
    );
    for &r in results {
        let Some(c) = r.evaluation.as_ref().and_then(|e| e.cross_load.as_ref()) else {
            continue;
        };
        for (i, k) in c.cases.iter().enumerate() {
            let first = i == 0;
            println!(
                "{:<22} {:>13} {:>9} {:>7} {:>7.1} {:>13} {:>6}",
                if first { r.name.as_str() } else { "" },
                if first {
                    format!("{:.1}/{:.1}", c.loads_nm[0], c.loads_nm[1])
                } else {
                    String::new()
                },
                if first {
                    format!("{:.1}", c.healthy.z)
                } else {
                    String::new()
                },
                opt(k.depth_mm, |v| format!("{v:.2}")),
                k.z,
                k.depth_range_mm
                    .map_or("-".into(), |r| format!("{:.2}..{:.2}", r[0], r[1])),
                k.state.as_str(),
            );
        }
    }
    println!(
        "{} cells: {} healthy comparisons suspect; {} of {} cracked caught ({} at ALERT or more); {} of 2.57 mm or more left OK; smallest depth caught in every cell {}; range holds the truth in {} of {}",
        x.cells,
        x.healthy_suspect,
        x.caught,
        x.cracked,
        x.alerted,
        x.missed_from_2_57_mm,
        opt(x.smallest_depth_caught_everywhere_mm, |v| format!(
            "{v:.2} mm"
        )),
        x.range_holds_truth,
        x.ranges_reported
    );
    if let Some(n) = &x.null {
        println!(
            "healthy null: {} comparisons, largest z {:.1}; Gumbel fit (location {:.2}, scale {:.2}) puts the suspect setpoint at {:.1e} and the ALERT setpoint at {:.1e} per comparison; z {:.1} for 1e-4, {:.1} for 1e-6",
            n.comparisons,
            n.largest_z,
            n.location,
            n.scale,
            n.predicted_per_comparison[0],
            n.predicted_per_comparison[1],
            n.z_for_1e4,
            n.z_for_1e6
        );
    }
}

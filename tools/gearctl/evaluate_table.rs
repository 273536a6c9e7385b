//! The human table of `gearctl evaluate --matrix`: one row per cell and depth, then the
//! grid's summary per method; with several methods (`--method both|all`), their delays
//! and false alarms side by side.

use gearwatch::detect::Method;
use gearwatch::evaluate::Evaluation;
use gearwatch::evaluate::matrix::{CellResult, CrossLoadSummary, Summary};

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.filter(|x| x.is_finite()).map_or("-".into(), f)
}

/// The table of every method that ran, then (with more than one) the comparison.
pub fn print(results: &[CellResult], summaries: &[(Method, Summary)]) {
    for (m, s) in summaries {
        let mine: Vec<&CellResult> = results.iter().filter(|r| r.method == *m).collect();
        println!("method: {m}");
        print_one(&mine, s);
        println!();
    }
    if summaries.len() > 1 {
        let methods: Vec<Method> = summaries.iter().map(|s| s.0).collect();
        let cells: Vec<(&str, Vec<Option<&Evaluation>>)> = results
            .iter()
            .filter(|r| r.method == methods[0])
            .map(|r0| {
                let per = methods
                    .iter()
                    .map(|m| {
                        results
                            .iter()
                            .find(|r| r.method == *m && r.name == r0.name)
                            .and_then(|r| r.evaluation.as_ref())
                    })
                    .collect();
                (r0.name.as_str(), per)
            })
            .collect();
        compare(&methods, &cells);
    }
}

/// One condition run with several methods (`gearctl evaluate --method all|both`).
pub fn print_methods(all: &[Evaluation]) {
    let methods: Vec<Method> = all.iter().map(|e| e.method).collect();
    compare(&methods, &[("condition", all.iter().map(Some).collect())]);
}

/// False alarms of a run: healthy hours, before onsets and across the steps.
fn false_alarms(e: &Evaluation) -> usize {
    e.false_alarms + e.false_alarms_in_cases_before_onset + e.speed_load_change_false_alarms
}

/// Delay per depth (revolutions, "-" not detected) of each method, cell by cell, and
/// each method's false alarms; then per method the cases detected and the cases where
/// it was the earliest.
fn compare(methods: &[Method], cells: &[(&str, Vec<Option<&Evaluation>>)]) {
    let w = methods
        .iter()
        .map(|m| m.as_str().len())
        .max()
        .unwrap_or(6)
        .max(8);
    print!("{:<22} {:>7}", "cell", "depth");
    for m in methods {
        print!(" {:>w$}", m.as_str());
    }
    println!();
    let mut detected = vec![0usize; methods.len()];
    let mut earliest = vec![0usize; methods.len()];
    let mut fa = vec![0usize; methods.len()];
    for (name, per) in cells {
        let Some(first) = per.iter().flatten().next() else {
            println!("{name:<22} every run failed");
            continue;
        };
        for (m, e) in per.iter().enumerate() {
            fa[m] += e.map_or(0, false_alarms);
        }
        for (i, case) in first.cases.iter().enumerate() {
            let delays: Vec<Option<f64>> = per
                .iter()
                .map(|e| {
                    e.and_then(|e| e.cases.get(i))
                        .and_then(|c| c.delay_revolutions)
                })
                .collect();
            let best = delays
                .iter()
                .flatten()
                .copied()
                .fold(f64::INFINITY, f64::min);
            print!(
                "{:<22} {:>7.2}",
                if i == 0 { name } else { &"" },
                case.depth_mm
            );
            for (m, d) in delays.iter().enumerate() {
                if let Some(v) = d {
                    detected[m] += 1;
                    if *v <= best {
                        earliest[m] += 1;
                    }
                }
                print!(" {:>w$}", opt(*d, |v| format!("{v:.1}")));
            }
            println!();
        }
    }
    println!();
    println!(
        "{:<22} {:>9} {:>9} {:>6}",
        "method", "detected", "earliest", "f.a."
    );
    for (m, name) in methods.iter().enumerate() {
        println!(
            "{:<22} {:>9} {:>9} {:>6}",
            name.as_str(),
            detected[m],
            earliest[m],
            fa[m]
        );
    }
    println!(
        "(f.a.: false alarms in the healthy hours, before onsets and across the steps; earliest counts ties for each)"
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
    if s.severity_by_depth.iter().any(|r| r.detected > 0) {
        println!(
            "severity over the detected cases (range holds the truth / within ±30 % of it / median width):"
        );
        for r in &s.severity_by_depth {
            println!(
                "  {:.2} mm: {} detected; depth {}/{} hold, {} within, {} mm; stiffness loss (truth {} %) {}/{} hold, {} within, {} pp",
                r.depth_mm,
                r.detected,
                r.depth_range_holds,
                r.depth_ranges,
                r.depth_range_within_30pct,
                opt(r.median_depth_range_width_mm, |v| format!("{v:.2}")),
                opt(r.median_true_loss_pct, |v| format!("{v:.1}")),
                r.loss_range_holds,
                r.loss_ranges,
                r.loss_range_within_30pct,
                opt(r.median_loss_range_width_pct, |v| format!("{v:.1}")),
            );
        }
    }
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
        if c.cases.is_empty() {
            println!(
                "{:<22} {:>13} {:>9.1}",
                r.name,
                format!("{:.1}/{:.1}", c.loads_nm[0], c.loads_nm[1]),
                c.healthy.z
            );
        }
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
        for e in &n.exceedances {
            println!(
                "  z >= {:.0}: {} of {} healthy comparisons (fit predicts {:.2}; 95 % of the probability per comparison: {:.1e}-{:.1e})",
                e.z,
                e.measured,
                n.comparisons,
                e.predicted,
                e.probability_95[0],
                e.probability_95[1]
            );
        }
    }
}

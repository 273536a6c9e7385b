//! The human table of `gearctl evaluate --matrix`: one row per cell and depth, then the
//! grid's summary.

use gearwatch::evaluate::matrix::{CellResult, Summary};

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.filter(|x| x.is_finite()).map_or("-".into(), f)
}

pub fn print(results: &[CellResult], s: &Summary) {
    println!(
        "{:<22} {:>7} {:>9} {:>8} {:>13} {:>6} {:>8} {:>7} {:>6}",
        "cell", "depth", "delay rev", "est mm", "range mm", "holds", "DANGER", "f.a./h", "h"
    );
    for r in results {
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
                "{:<22} {:>7.2} {:>9} {:>8} {:>13} {:>6} {:>8} {:>7} {:>6}",
                if first { r.name.as_str() } else { "" },
                c.depth_mm,
                opt(c.delay_revolutions, |v| format!("{v:.1}")),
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
}

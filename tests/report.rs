//! `gearctl report --quick`: report.md and every figure it lists are written, each SVG
//! parses as XML and carries its title and axis labels, at least 12 distinct figures,
//! and report.md prints the paper's mean stiffness values with the paper's three
//! decimals (read from the same reference file the paper-table tests use).

mod common;
use common::*;

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn quick_report_writes_report_md_and_every_figure_it_lists() {
    let dir = std::env::temp_dir().join(format!("gearwatch-report-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = gearctl(&["report", "--quick", "--out", dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "gearctl report failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(dir.join("report.md")).expect("report.md");
    // Every image the report embeds exists and parses as SVG.
    let mut listed = Vec::new();
    for part in md.split("](").skip(1) {
        let name = part.split(')').next().unwrap();
        if name.ends_with(".svg") {
            listed.push(name.to_string());
        }
    }
    listed.sort();
    listed.dedup();
    assert!(
        listed.len() >= 12,
        "only {} figures listed: {listed:?}",
        listed.len()
    );
    for name in &listed {
        let text = std::fs::read_to_string(dir.join(name))
            .unwrap_or_else(|e| panic!("{name} listed in report.md but not readable: {e}"));
        let doc = roxmltree::Document::parse(&text)
            .unwrap_or_else(|e| panic!("{name} is not well-formed XML: {e}"));
        assert_eq!(doc.root_element().tag_name().name(), "svg", "{name}");
        let texts = doc.descendants().filter(|n| n.has_tag_name("text")).count();
        let paths = doc
            .descendants()
            .filter(|n| {
                n.has_tag_name("polyline") || n.has_tag_name("path") || n.has_tag_name("rect")
            })
            .count();
        assert!(
            texts >= 5,
            "{name}: {texts} text elements (title, axes, ticks expected)"
        );
        assert!(paths >= 5, "{name}: {paths} drawn elements");
    }
    // Every case of Tables 3-10 has its row: the paper's IM mean and reduction as the
    // paper prints them, and our own reduction within the reference tests' 1.0 pp of the
    // paper's (computed by the report's run, so a wrong figure there fails here).
    let t = tables();
    let rows: Vec<Vec<&str>> = md
        .lines()
        .filter(|l| l.starts_with("| "))
        .map(|l| l.trim_matches('|').split('|').map(str::trim).collect())
        .filter(|c: &Vec<&str>| c.len() == 9)
        .collect();
    let mut checked = 0;
    for key in [
        "depth_cases",
        "width_cases",
        "position_cases",
        "direction_cases",
    ] {
        for c in cases(&t, key)
            .into_iter()
            .filter(|c| c.contains_key("im_reduction_pct"))
        {
            let mean = format!("{:.3}", f(&c, "im_mean_1e8_n_per_m"));
            let paper = f(&c, "im_reduction_pct");
            let row = rows
                .iter()
                .find(|r| {
                    r[3] == mean
                        && r[5]
                            .parse::<f64>()
                            .is_ok_and(|p| (p.abs() - paper.abs()).abs() < 0.006)
                })
                .unwrap_or_else(|| {
                    panic!("report.md has no row with the paper's {key} values {mean}, {paper}")
                });
            let ours: f64 = row[4].parse().unwrap();
            let printed: f64 = row[5].parse().unwrap();
            assert!(
                (ours - printed).abs() <= 1.0,
                "{key} {}: ours {ours} % against the paper's {printed} %",
                row[0]
            );
            let diff: f64 = row[6].parse().unwrap();
            assert!((diff - (ours - printed)).abs() < 0.011, "{row:?}");
            checked += 1;
        }
    }
    assert!(checked >= 16, "only {checked} cases checked");
    for v in ["3.582", "2.959", "3.231", "2.820"] {
        assert!(md.contains(v), "report.md lacks {v}");
    }
    assert!(md.contains("## 4. The detector") && md.contains("| depth (mm) | detected |"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// On the second gearbox (19/48, module 3.2, 16 mm face) the report runs with the
/// paper's cases scaled to its tooth: every listed figure written, the depth cases at
/// the paper's depths times the stated scale, each cracked case softer than the healthy
/// pair, and no paper value printed beside them (they belong to the 55/75 pair).
#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn quick_report_runs_on_the_second_gearbox_with_the_cases_scaled() {
    let dir = std::env::temp_dir().join(format!("gearwatch-report-rig-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let cfg = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/gearboxes/rig-19x48.toml"
    );
    let out = gearctl(&[
        "report",
        "--quick",
        "--config",
        cfg,
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "gearctl report failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(dir.join("report.md")).expect("report.md");
    for name in md
        .lines()
        .filter_map(|l| l.split_once("](").and_then(|(_, r)| r.split_once(".svg)")))
        .map(|(n, _)| format!("{n}.svg"))
    {
        assert!(dir.join(&name).is_file(), "{name} listed but not written");
    }
    assert!(
        md.contains("Healthy TVMS of the 19/48 pair"),
        "title of the healthy pair"
    );
    let scale: f64 = md
        .split_once("depths × ")
        .and_then(|(_, r)| r.split_once(',').map(|(v, _)| v.to_string()))
        .expect("the scale is stated")
        .parse()
        .unwrap();
    assert!(
        scale > 0.1 && scale < 10.0 && (scale - 1.0).abs() > 0.01,
        "scale {scale}"
    );
    assert!(!md.contains("Largest difference from the paper's"));
    // The depth table: cases B-D at the paper's 1.28, 2.57, 3.85 mm times the scale,
    // each with a positive reduction, and no paper columns filled.
    let rows: Vec<Vec<String>> = md
        .lines()
        .skip_while(|l| !l.starts_with("### Tables 3 and 4"))
        .filter(|l| l.starts_with("| ") && l.contains("q = "))
        .take(3)
        .map(|l| l.split('|').map(|c| c.trim().to_string()).collect())
        .collect();
    assert_eq!(rows.len(), 3, "depth rows");
    for (row, q) in rows.iter().zip([1.28, 2.57, 3.85]) {
        let printed: f64 = row[2]
            .trim_start_matches("q = ")
            .trim_end_matches(" mm")
            .parse()
            .unwrap();
        assert!(
            (printed - q * scale).abs() < 0.006,
            "{row:?} for {q} × {scale}"
        );
        let reduction: f64 = row[5].parse().unwrap();
        assert!(reduction < 0.0, "{row:?}: a crack softens the pair");
        assert_eq!(row[4], "-", "{row:?}: no paper value");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

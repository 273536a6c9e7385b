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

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
    // The paper's values it compares against, with three decimals as the paper prints them.
    let t = tables();
    for key in [
        "depth_cases",
        "width_cases",
        "position_cases",
        "direction_cases",
    ] {
        for c in cases(&t, key) {
            let v = f(&c, "im_mean_1e8_n_per_m");
            let s = format!("{v:.3}");
            assert!(
                md.contains(&format!("| {s} |")),
                "report.md lacks the paper's {key} value {s}"
            );
        }
    }
    for v in ["3.582", "2.959", "3.231", "2.820"] {
        assert!(md.contains(v), "report.md lacks {v}");
    }
    assert!(md.contains("## 4. The detector") && md.contains("| depth (mm) | detected |"));
    let _ = std::fs::remove_dir_all(&dir);
}

//! `gearctl evaluate --matrix`: a short grid runs every cell, prints one JSON document
//! whose ranges are ordered and whose summary counts the cells' cases; the shipped
//! matrix (config/evaluate/matrix.toml) loads and every one of its cells resolves;
//! a bad cell is refused before anything runs, naming the cell and the field; a single
//! condition's JSON keeps its keys. Structure only: no timing assertion, and no
//! detection-quality one beyond a 3.85 mm crack being found (needed for its keys).

mod common;
use common::*;
use gearwatch::config::Config;
use gearwatch::evaluate::matrix::Matrix;

fn temp(name: &str, text: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("gw-matrix-{}-{name}.toml", std::process::id()));
    std::fs::write(&p, text).unwrap();
    p
}

/// `--method both` runs each cell with each judge: the cells come in pairs, one summary
/// per method (the model's also under "summary"), and the classic judge's cases carry no
/// depth and one decision statistic (its ratio to the setpoints); without a matrix the
/// single condition runs with each, under "methods".
#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn both_methods_run_side_by_side() {
    let p = temp(
        "both",
        "[defaults]\nhours = 0.0\nrevolutions = 20\ndepths_mm = [3.85]\n[[cell]]\nname = \"default\"\n",
    );
    let j = json(&[
        "evaluate",
        "--matrix",
        p.to_str().unwrap(),
        "--method",
        "both",
        "--json",
    ]);
    let cells = j["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 2);
    assert_eq!(
        cells
            .iter()
            .map(|c| c["method"].clone())
            .collect::<Vec<_>>(),
        ["model", "classic"]
    );
    for c in cells {
        assert!(c["error"].is_null(), "{}", c["error"]);
        assert_eq!(c["evaluation"]["method"], c["method"]);
    }
    let classic = &cells[1]["evaluation"];
    assert_eq!(
        classic["cases"][0]["peak_z"]["names"]
            .as_array()
            .unwrap()
            .len(),
        1
    );
    assert!(classic["cases"][0]["estimated_depth_mm"].is_null());
    assert!(classic["cases"][0]["depth_range_mm"].is_null());
    assert_eq!(j["summary"], j["summaries"]["model"]);
    assert_eq!(j["summaries"]["classic"]["cells"], 1);
    // Each method's own document, as a single-method grid writes it.
    assert_eq!(
        j["methods"]["classic"]["summary"],
        j["summaries"]["classic"]
    );
    assert_eq!(j["methods"]["model"]["cells"][0], cells[0]);
    assert_eq!(j["methods"]["classic"]["cells"][0], cells[1]);
    let one = json(&[
        "evaluate",
        "--method",
        "both",
        "--hours",
        "0",
        "--revolutions",
        "20",
        "--depth-mm",
        "3.85",
        "--json",
    ]);
    let methods = one["methods"].as_object().unwrap();
    let mut names: Vec<&String> = methods.keys().collect();
    names.sort();
    assert_eq!(names, ["classic", "model"]);
    for (name, e) in methods {
        assert_eq!(e["method"], name.as_str());
        assert_eq!(e["cases"].as_array().unwrap().len(), 1);
    }
    let _ = std::fs::remove_file(p);
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn a_short_matrix_runs_every_cell_and_reports_ordered_ranges() {
    // The default cell's plant has load-independent errors, the two-load check's
    // premise (with the load-dependent profile deviation it catches no 2.57 mm crack).
    let p = temp(
        "short",
        "[defaults]\nhours = 0.0\nrevolutions = 20\ndepths_mm = [2.57]\n[[cell]]\nname = \"default\"\ncross_load_factor = 1.6\nload_profile_error_um = 0.0\n[[cell]]\nname = \"fast\"\nspeed_rpm = 1800.0\nload_nm = 70.0\n[[cell]]\nname = \"geometry\"\ndirection_deg = 30.0\nposition_deg = 60.0\n",
    );
    let j = json(&["evaluate", "--matrix", p.to_str().unwrap(), "--json"]);
    let cells = j["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 3);
    let (mut cases, mut holding) = (0, 0);
    for (c, name) in cells.iter().zip(["default", "fast", "geometry"]) {
        assert_eq!(c["name"], name);
        assert!(c["error"].is_null(), "{name}: {}", c["error"]);
        for k in c["evaluation"]["cases"].as_array().unwrap() {
            cases += 1;
            assert_eq!(k["depth_mm"], 2.57);
            // 2.57 mm is found within the 20 revolutions in every cell, with a range.
            assert_eq!(k["detected"], true, "{name}: {k}");
            let r = k["depth_range_mm"]
                .as_array()
                .unwrap_or_else(|| panic!("{name}: a detected crack has a range: {k}"));
            let (lo, hi) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
            assert!(0.0 < lo && lo <= hi, "{name}: range {lo}..{hi}");
            let holds = lo <= 2.57 && 2.57 <= hi;
            holding += holds as usize;
            // At the assumed geometry and operating points the range holds the truth
            // (the off-default geometry's may not after 20 revolutions: docs/detector.md).
            if name != "geometry" {
                assert!(holds, "{name}: 2.57 mm outside {lo}..{hi}");
            }
        }
    }
    assert_eq!(j["summary"]["cells"], 3);
    assert_eq!(j["summary"]["cracked_cases"], cases);
    assert_eq!(j["summary"]["range_holds_truth"], holding);
    // The cell with a second load compared its baselines, healthy and with the crack
    // present from the start; the others did not.
    let x = &cells[0]["evaluation"]["cross_load"];
    let loads = x["loads_nm"].as_array().expect("the two loads");
    assert!(
        loads[0].as_f64().unwrap() < loads[1].as_f64().unwrap(),
        "{x}"
    );
    assert!(
        x["healthy"]["z"].as_f64().is_some_and(f64::is_finite),
        "{x}"
    );
    assert!(x["healthy"]["depth_mm"].is_null());
    let k = &x["cases"].as_array().unwrap()[0];
    assert_eq!(k["depth_mm"], 2.57);
    // A 2.57 mm crack learnt as healthy is strong evidence (z about 40 against the ALERT
    // setpoint of 16): an alarm, with a range that holds the truth.
    assert!(
        ["ALERT", "DANGER"].contains(&k["state"].as_str().unwrap_or("")),
        "{k}"
    );
    let r = k["depth_range_mm"]
        .as_array()
        .expect("the evidence's depth range");
    let (lo, hi) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
    assert!(lo <= 2.57 && 2.57 <= hi, "cross-load range {lo}..{hi}");
    assert!(cells[1]["evaluation"]["cross_load"].is_null());
    let sx = &j["summary"]["cross_load"];
    assert_eq!(sx["cells"], 1);
    assert_eq!(sx["cracked"], 1);
    // One healthy comparison is too few for a fitted null.
    assert!(sx["null"].is_null(), "{sx}");
    let _ = std::fs::remove_file(p);
}

#[test]
fn the_shipped_matrix_loads_and_every_cell_resolves() {
    let load = |name: &str| {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("config/evaluate")
            .join(name);
        Matrix::load(&path, &Config::embedded()).unwrap()
    };
    let main = load("matrix.toml");
    assert!(main.cells.len() >= 16, "{} cells", main.cells.len());
    // The methods' grid is a subset of the matrix's cells, by name and keys.
    for c in &load("methods.toml").cells {
        let m = main.cells.iter().find(|m| m.name == c.name).unwrap();
        assert_eq!(
            (m.speed_rpm, m.load_nm, m.snr_db, m.plant_seed),
            (c.speed_rpm, c.load_nm, c.snr_db, c.plant_seed),
            "{:?}",
            c.name
        );
    }
    let null = load("cross-load-null.toml");
    assert!(null.cells.len() >= 20, "{} cells", null.cells.len());
    // The two-load check's copy of the matrix has the same cells.
    assert_eq!(load("cross-load-matrix.toml").cells, main.cells);
    // The counted null: 200 comparisons, each cell on its own plant.
    let null200 = load("cross-load-null-200.toml");
    assert_eq!(null200.cells.len(), 200);
    let mut plants: Vec<_> = null200.cells.iter().map(|c| c.plant_seed).collect();
    plants.sort();
    plants.dedup();
    assert_eq!(plants.len(), 200);
    for name in ["severity-between.toml", "severity-assumed.toml"] {
        assert!(!load(name).cells.is_empty(), "{name}");
    }
    // Nothing in the matrix is tied to the paper gear's 20 mm face: it loads on the
    // 19/48 rig (16 mm) too.
    let rig = Config::load(Some(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/gearboxes/rig-19x48.toml"),
    ))
    .unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/evaluate/matrix.toml");
    Matrix::load(&path, &rig).unwrap();
}

#[test]
fn a_bad_cell_is_refused_before_anything_runs() {
    let p = temp(
        "bad",
        "[[cell]]\nname = \"ok\"\n[[cell]]\nname = \"too fast\"\nspeed_rpm = 5000.0\n",
    );
    let out = gearctl(&["evaluate", "--matrix", p.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("too fast") && err.contains("speed_rpm"),
        "{err}"
    );
    let _ = std::fs::remove_file(p);
}

/// Without `--matrix`, `gearctl evaluate --json` keeps the keys other tools read:
/// `false_alarms`, `false_alarms_in_cases_before_onset`, `healthy_hours`, and per case
/// `depth_mm`, `detected`, `delay_revolutions`, `estimated_depth_mm` and
/// `depth_range_mm` as [low, high].
#[test]
#[ignore = "slow tier: cargo test --release -- --ignored"]
fn a_single_condition_keeps_its_json_keys() {
    let j = json(&[
        "evaluate",
        "--hours",
        "0.01",
        "--depth-mm",
        "3.85",
        "--revolutions",
        "12",
        "--json",
    ]);
    assert!(j["false_alarms"].is_u64(), "{j}");
    assert!(j["false_alarms_in_cases_before_onset"].is_u64(), "{j}");
    let hours = j["healthy_hours"].as_f64().expect("healthy_hours");
    assert!(hours > 0.0 && hours <= 0.011, "healthy_hours {hours}");
    let cases = j["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 1);
    let k = &cases[0];
    assert_eq!(k["depth_mm"].as_f64(), Some(3.85));
    assert!(k["detected"].is_boolean(), "{k}");
    // The keys that carry a value only once the crack is found: 3.85 mm is found within
    // 7 revolutions at the defaults (6.2 in the matrix), so 12 leave room.
    assert_eq!(k["detected"].as_bool(), Some(true), "{k}");
    assert!(k["delay_revolutions"].as_f64().is_some(), "{k}");
    assert!(k["estimated_depth_mm"].as_f64().is_some(), "{k}");
    let r = k["depth_range_mm"].as_array().expect("depth_range_mm");
    assert_eq!(r.len(), 2);
    assert!(r[0].as_f64().unwrap() <= r[1].as_f64().unwrap(), "{r:?}");
    // The healthy speed step (+20 %) and load step (+60 %) to points never learnt:
    // judged with the template predicted there (`judge_unseen_points`, on by default),
    // judged again within 50 revolutions of each, without an alarm.
    let steps = j["speed_load_change_judging_after_revolutions"]
        .as_array()
        .expect("speed_load_change_judging_after_revolutions");
    eprintln!("steps judged again after {steps:?} revolutions");
    assert_eq!(steps.len(), 2, "{j}");
    for v in steps {
        let revs = v.as_f64().unwrap_or(f64::INFINITY);
        assert!(
            revs <= 50.0,
            "judged again {revs} revolutions after a step: {j}"
        );
    }
    assert_eq!(j["speed_load_change_false_alarms"].as_u64(), Some(0), "{j}");
}

//! `gearctl modes` and `gearctl simulate` end to end: the documented JSON fields, the
//! CSV layout, and runs with the same settings lining up sample by sample.

mod common;
use common::{gearctl, json};

#[test]
fn modes_json_lists_ascending_frequencies() {
    let v = json(&["modes", "--json", "--count", "10", "--speed-rpm", "1000"]);
    assert_eq!(v["speed_rpm"], 1000.0);
    let f: Vec<f64> = v["frequencies_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(f.len(), 10);
    assert!(f.windows(2).all(|w| w[1] >= w[0]));
    // The reference sheet expects the first bending/torsion modes around 1–1.6 kHz.
    assert!(f[0] > 800.0 && f[0] < 1600.0, "{f:?}");
}

#[test]
fn simulate_json_has_the_documented_fields() {
    let v = json(&["simulate", "--seconds", "0.2", "--depth-mm", "3", "--json"]);
    for key in [
        "sample_rate_hz",
        "samples",
        "rms",
        "kurtosis",
        "residual_rms",
        "residual_kurtosis",
        "mesh_frequency_hz",
        "real_time_factor",
    ] {
        assert!(
            v.get(key).is_some_and(|x| x.is_number()),
            "missing {key}: {v}"
        );
    }
    assert_eq!(v["samples"], 2000);
    assert!((v["mesh_frequency_hz"].as_f64().unwrap() - 916.6667).abs() < 1e-3);
    assert!(v["residual_rms"].as_f64().unwrap() > 0.0);
}

#[test]
fn simulate_csv_runs_line_up_and_all_channels_are_named() {
    let dir = std::env::temp_dir().join(format!("gearwatch-cli-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b, c) = (dir.join("a.csv"), dir.join("b.csv"), dir.join("c.csv"));
    for (p, extra) in [
        (&a, vec![]),
        (&b, vec![]),
        (&c, vec!["--depth-mm", "3", "--all-channels"]),
    ] {
        let mut args = vec![
            "simulate",
            "--seconds",
            "0.05",
            "--csv",
            p.to_str().unwrap(),
        ];
        args.extend(extra);
        assert!(gearctl(&args).status.success());
    }
    let (ta, tb, tc) = (
        std::fs::read_to_string(&a).unwrap(),
        std::fs::read_to_string(&b).unwrap(),
        std::fs::read_to_string(&c).unwrap(),
    );
    assert_eq!(ta, tb, "same settings, same samples");
    assert!(ta.starts_with("time_s,accel_m_s2\n"));
    let header = tc.lines().next().unwrap();
    assert!(
        header.starts_with("time_s,accel_m_s2,driving_node2_x_m_s2"),
        "{header}"
    );
    assert_eq!(header.split(',').count(), 2 + 8);
    // Healthy and cracked share the time column.
    let times = |t: &str| {
        t.lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap().to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(times(&ta), times(&tc));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn simulate_rejects_bad_input_by_name() {
    for (args, needle) in [
        (vec!["simulate", "--seconds", "-1"], "--seconds"),
        (vec!["simulate", "--depth-mm", "-2"], "depth_mm"),
        (vec!["simulate", "--speed-rpm", "0"], "speed_rpm"),
    ] {
        let out = gearctl(&args);
        assert!(!out.status.success(), "{args:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(needle),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

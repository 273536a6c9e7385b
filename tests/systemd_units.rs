//! The systemd units in config/systemd: each names an unprivileged user, keeps
//! `RemoveIPC=no` (iceoryx2's shared memory must survive the user's last session),
//! restarts on failure, stops with SIGTERM and reloads with SIGHUP; and
//! `systemd-analyze verify` accepts them with the built binaries in place of the
//! installed paths (where systemd-analyze exists; else the parse checks alone run, and
//! the test says so).

use std::collections::BTreeMap;

/// `[Section]` -> key -> values (a key may repeat).
fn parse(text: &str) -> BTreeMap<String, BTreeMap<String, Vec<String>>> {
    let mut out: BTreeMap<String, BTreeMap<String, Vec<String>>> = BTreeMap::new();
    let mut section = String::new();
    for line in text.lines().map(str::trim) {
        if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
            continue;
        }
        if let Some(s) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = s.to_string();
            continue;
        }
        let (k, v) = line
            .split_once('=')
            .unwrap_or_else(|| panic!("not key=value: {line}"));
        out.entry(section.clone())
            .or_default()
            .entry(k.trim().to_string())
            .or_default()
            .push(v.trim().to_string());
    }
    out
}

/// Unit, binary, and whether SIGHUP reloads it (the bridge reads its settings at start).
const UNITS: [(&str, &str, bool); 3] = [
    ("gearwatch-sim.service", "gearwatch-sim", true),
    ("gearwatch-detect.service", "gearwatch-detect", true),
    ("gearwatch-bridge.service", "gearwatch-bridge", false),
];

fn unit_text(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/config/systemd/{name}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

#[test]
fn units_keep_ipc_restart_on_failure_and_stop_and_reload_by_signal() {
    for (name, bin, reload) in UNITS {
        let u = parse(&unit_text(name));
        let s = &u["Service"];
        let one = |k: &str| s.get(k).and_then(|v| v.last()).map(String::as_str);
        assert_eq!(one("RemoveIPC"), Some("no"), "{name}");
        assert_eq!(one("Restart"), Some("on-failure"), "{name}");
        assert_eq!(one("KillSignal"), Some("SIGTERM"), "{name}");
        assert_eq!(
            one("ExecReload").is_some_and(|r| r.contains("-HUP")),
            reload,
            "{name}: ExecReload"
        );
        let user = one("User").unwrap_or("root");
        assert!(!user.is_empty() && user != "root", "{name}: runs as {user}");
        assert!(
            one("ExecStart").is_some_and(|e| e.contains(&format!("/{bin} "))),
            "{name}: ExecStart does not run {bin}"
        );
        assert!(u["Install"].contains_key("WantedBy"), "{name}");
    }
}

#[test]
fn systemd_analyze_verifies_the_units_with_the_built_binaries() {
    let Ok(probe) = std::process::Command::new("systemd-analyze")
        .arg("--version")
        .output()
    else {
        println!("systemd-analyze not installed: parse checks only");
        return;
    };
    assert!(probe.status.success());
    let dir = std::env::temp_dir().join(format!("gw-units-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bins = [
        (
            "/usr/local/bin/gearwatch-sim",
            env!("CARGO_BIN_EXE_gearwatch-sim"),
        ),
        (
            "/usr/local/bin/gearwatch-detect",
            env!("CARGO_BIN_EXE_gearwatch-detect"),
        ),
        (
            "/usr/local/bin/gearwatch-bridge",
            env!("CARGO_BIN_EXE_gearwatch-bridge"),
        ),
    ];
    let mut paths = Vec::new();
    for (name, _, _) in UNITS {
        let mut text = unit_text(name);
        for (installed, built) in bins {
            text = text.replace(installed, built);
        }
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        paths.push(p);
    }
    let out = std::process::Command::new("systemd-analyze")
        .arg("verify")
        .args(&paths)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        out.status.success() && out.stderr.is_empty(),
        "systemd-analyze verify: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

//! The Rust example (`examples/read_frames.rs`, iceoryx2 directly with the shared
//! `FrameHeader`) against a running simulator: it reads 20 frames and prints each one's
//! fields, which must be the embedded gearbox's (8 channels of 1024 samples at 10 kHz,
//! about 1000 rpm) with consecutive sequence numbers. `cargo test` builds the examples
//! beside the tests (`target/<profile>/examples`). Isolated iceoryx2 prefix; the
//! simulator is stopped when the test ends.

mod common;

use common::procs::{prefix, sim};
use std::path::PathBuf;
use std::process::Command;

/// `target/<profile>/examples/read_frames`, next to this test's `deps` directory.
fn example() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(|d| d.parent()).unwrap();
    let path = dir.join("examples").join("read_frames");
    assert!(
        path.exists(),
        "{} not built: cargo test builds the examples (or cargo build --release --examples)",
        path.display()
    );
    path
}

#[test]
fn the_rust_reader_reads_a_running_simulators_frames() {
    let px = prefix();
    let _s = sim(&px, &["--machine", "m1", "--pace", "4"]);
    let out = Command::new(example())
        .args(["--machine", "m1", "--frames", "20"])
        .env("GEARWATCH_IOX_PREFIX", &px)
        .output()
        .expect("run the example");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("frame ")).collect();
    assert_eq!(lines.len(), 20, "{text}");
    let field = |l: &str, key: &str| -> f64 {
        l.split(key)
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no {key:?} in {l}"))
    };
    for (i, l) in lines.iter().enumerate() {
        assert!(l.contains("fs 10000 Hz") && l.contains("(8 x 1024)"), "{l}");
        assert!((field(l, "speed ") - 1000.0).abs() < 10.0, "{l}");
        assert!(field(l, "rms ") > 0.0, "{l}");
        if i > 0 {
            assert_eq!(
                field(l, "frame "),
                field(lines[i - 1], "frame ") + 1.0,
                "{text}"
            );
        }
    }
}

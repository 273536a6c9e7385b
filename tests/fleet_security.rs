//! Security of the fleet, with the real binaries and certificates generated
//! here (rcgen): a certificate authority, the bridge's certificate for 127.0.0.1, a
//! client's, and a rogue authority with its own client.
//! - Over TLS with client certificates and `--allow-control`: the client with a valid
//!   certificate lists the machine and injects a crack remotely; a client without a
//!   certificate, with the rogue one, or on plain TCP lists nothing and changes nothing.
//! - A read-only bridge (plain TCP, no `--allow-control`) refuses a control query with
//!   a clear error, and the simulator's crack state stays as it was.
//! - A bridge refuses to start with `--allow-control` on a plain TCP endpoint.

mod common;

use common::procs::{Proc, bridge, free_port, gearctl_px, prefix, sim, status_json, wait_exit};
use rcgen::{BasicConstraints, CertificateParams, IsCa, Issuer, KeyPair};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A certificate authority: its PEM file and its issuer.
fn authority(dir: &Path, name: &str) -> (PathBuf, Issuer<'static, KeyPair>) {
    let mut p = CertificateParams::new(Vec::<String>::new()).unwrap();
    p.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    p.distinguished_name.push(
        rcgen::DnType::CommonName,
        format!("gearwatch test CA {name}"),
    );
    let key = KeyPair::generate().unwrap();
    let cert = p.self_signed(&key).unwrap();
    let path = dir.join(format!("{name}-ca.pem"));
    std::fs::write(&path, cert.pem()).unwrap();
    (path, Issuer::new(p, key))
}

/// A certificate for `names` signed by `ca`: (certificate, key) PEM files.
fn leaf(
    dir: &Path,
    name: &str,
    names: &[&str],
    ca: &Issuer<'static, KeyPair>,
) -> (PathBuf, PathBuf) {
    let mut p =
        CertificateParams::new(names.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap();
    p.distinguished_name.push(rcgen::DnType::CommonName, name);
    let key = KeyPair::generate().unwrap();
    let cert = p.signed_by(&key, ca).unwrap();
    let (c, k) = (
        dir.join(format!("{name}.pem")),
        dir.join(format!("{name}.key")),
    );
    std::fs::write(&c, cert.pem()).unwrap();
    std::fs::write(&k, key.serialize_pem()).unwrap();
    (c, k)
}

/// The embedded gearbox with a `[fleet]` section appended, written to `dir/name.toml`.
fn config(dir: &Path, name: &str, fleet: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!("{}\n{fleet}\n", gearwatch::config::DEFAULT_TOML),
    )
    .unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `gearctl fleet --json` with a config; the machines it lists.
fn listed(cfg: &Path, extra: &[&str]) -> Vec<serde_json::Value> {
    let mut args = vec!["fleet", "--json", "--timeout-s", "1", "--config", s(cfg)];
    args.extend(extra);
    let out = gearctl_px("unused_", &args);
    assert!(
        out.status.success(),
        "gearctl fleet exits 0 even when nothing is reachable: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["machines"].as_array().unwrap().clone()
}

fn depth_of(px: &str) -> Option<f64> {
    status_json(px, "m1")["crack"]["depth_mm"].as_f64()
}

#[test]
fn tls_with_client_certificates_gates_reading_and_control() {
    let px = prefix();
    let dir = std::env::temp_dir().join(format!("gearwatch-tls-{px}"));
    std::fs::create_dir_all(&dir).unwrap();
    let (ca, issuer) = authority(&dir, "good");
    let (rogue_ca, rogue_issuer) = authority(&dir, "rogue");
    let (srv, srv_key) = leaf(&dir, "bridge", &["127.0.0.1", "localhost"], &issuer);
    let (cli, cli_key) = leaf(&dir, "client", &["operator"], &issuer);
    let (bad, bad_key) = leaf(&dir, "intruder", &["operator"], &rogue_issuer);
    let port = free_port();
    let ep = format!("tls/127.0.0.1:{port}");
    let bridge_cfg = config(
        &dir,
        "bridge",
        &format!(
            "[fleet]\nsite = \"t\"\nhost = \"hostA\"\nlisten = [\"{ep}\"]\n[fleet.tls]\n\
             root_ca_certificate = \"{}\"\nlisten_certificate = \"{}\"\nlisten_private_key = \"{}\"\n\
             enable_mtls = true\n",
            s(&ca),
            s(&srv),
            s(&srv_key)
        ),
    );
    let client = |name: &str, ca: &Path, cert: Option<(&Path, &Path)>| {
        let mut tls = format!("root_ca_certificate = \"{}\"\n", s(ca));
        if let Some((c, k)) = cert {
            tls += &format!(
                "connect_certificate = \"{}\"\nconnect_private_key = \"{}\"\nenable_mtls = true\n",
                s(c),
                s(k)
            );
        }
        config(
            &dir,
            name,
            &format!("[fleet]\nconnect = [\"{ep}\"]\n[fleet.tls]\n{tls}"),
        )
    };
    let good = client("good", &ca, Some((&cli, &cli_key)));
    let no_cert = client("nocert", &ca, None);
    let intruder = client("intruder", &rogue_ca, Some((&bad, &bad_key)));
    let plain = config(
        &dir,
        "plain",
        &format!("[fleet]\nconnect = [\"tcp/127.0.0.1:{port}\"]\n"),
    );

    let _sim = sim(&px, &["--machine", "m1"]);
    let _b = bridge(&px, &["--config", s(&bridge_cfg), "--allow-control"]);

    let t0 = Instant::now();
    while listed(&good, &[]).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the valid client never listed m1"
        );
        std::thread::sleep(Duration::from_millis(300));
    }
    assert_eq!(listed(&good, &[])[0]["machine"], "m1");
    for (who, cfg) in [
        ("no certificate", &no_cert),
        ("rogue CA", &intruder),
        ("plain TCP", &plain),
    ] {
        assert!(listed(cfg, &[]).is_empty(), "{who} read the fleet");
        let out = gearctl_px(
            "unused_",
            &[
                "inject",
                "--remote",
                "t/hostA/m1",
                "--depth-mm",
                "2",
                "--config",
                s(cfg),
                "--timeout-s",
                "2",
            ],
        );
        assert!(!out.status.success(), "{who} changed the simulator");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("no bridge answered"), "{who}: {err}");
    }
    assert_eq!(depth_of(&px), None, "the simulator is still healthy");

    let out = gearctl_px(
        "unused_",
        &[
            "inject",
            "--remote",
            "t/hostA/m1",
            "--depth-mm",
            "1.5",
            "--config",
            s(&good),
            "--json",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reply: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(reply["crack"]["depth_mm"], 1.5, "{reply}");
    assert_eq!(depth_of(&px), Some(1.5));
    // A change the simulator rejects comes back as the simulator's error, nothing changed.
    let out = gearctl_px(
        "unused_",
        &[
            "inject",
            "--remote",
            "t/hostA/m1",
            "--depth-mm",
            "-1",
            "--config",
            s(&good),
        ],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("rejected by the simulator"), "{err}");
    assert_eq!(depth_of(&px), Some(1.5));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_read_only_bridge_refuses_control_and_allow_control_needs_tls() {
    let px = prefix();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let _sim = sim(&px, &["--machine", "m1"]);
    let _b: Proc = bridge(&px, &["--site", "t", "--host", "hostA", "--listen", &ep]);
    let t0 = Instant::now();
    loop {
        let out = gearctl_px(
            "unused_",
            &[
                "inject",
                "--remote",
                "t/hostA/m1",
                "--depth-mm",
                "2",
                "--connect",
                &ep,
                "--timeout-s",
                "2",
            ],
        );
        assert!(!out.status.success(), "a read-only bridge applied a change");
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        if err.contains("read-only") {
            assert!(err.contains("--allow-control"), "{err}");
            break;
        }
        // Not up yet: no answer at all.
        assert!(err.contains("no bridge answered"), "{err}");
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "never refused: {err}"
        );
        std::thread::sleep(Duration::from_millis(300));
    }
    assert_eq!(depth_of(&px), None);
    let out = gearctl_px(
        "unused_",
        &["ack", "--remote", "t/hostA/m1", "--connect", &ep],
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("read-only"));

    let ep2 = format!("tcp/127.0.0.1:{}", free_port());
    let mut b2 = bridge(&px, &["--listen", &ep2, "--allow-control"]);
    let st = wait_exit(&mut b2, Duration::from_secs(10)).expect("the bridge exits");
    assert!(!st.success());
    let log = b2.log();
    assert!(
        log.contains("--allow-control needs every endpoint on tls/"),
        "{log}"
    );
}

//! `gearctl web-bench`: the live view at scale. Starts the fleet's load generator
//! (`gearctl fleet-load`: many machines' detector services, trend records and alarm
//! bursts) on an isolated iceoryx2 prefix and a real `gearwatch-web` reading them (this
//! host's machines over iceoryx2, or with `--via fleet` through a `gearwatch-bridge` and
//! Zenoh on loopback), keeps one event stream open as a page would, and prints the
//! server's CPU share of one core, its memory, the time of a `/metrics` scrape and of
//! `/api/machines`, and the events the stream received.

use crate::fleet_bench::stop_generator;
use anyhow::{Context, Result, bail};
use gearwatch::daemon::process::{self, ChildGuard};
use gearwatch::ipc;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Via {
    /// This host's machines over iceoryx2.
    Local,
    /// Through a bridge and Zenoh on loopback.
    Fleet,
}

#[derive(clap::Args, Debug)]
pub struct WebBenchArgs {
    #[command(flatten)]
    spec: crate::fleet_bench::SpecArgs,
    /// How the server reads the machines.
    #[arg(long, value_enum, default_value_t = Via::Local)]
    via: Via,
    /// Seconds measured (after every machine is listed).
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// One HTTP/1.1 GET on loopback: the status and the body (the server closes after it).
fn get(addr: SocketAddr, path: &str) -> Result<(u16, Vec<u8>)> {
    let mut s = TcpStream::connect(addr).with_context(|| format!("connecting to {addr}"))?;
    s.set_read_timeout(Some(Duration::from_secs(10)))?;
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )?;
    let mut raw = Vec::new();
    s.read_to_end(&mut raw)?;
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .context("an HTTP answer without a header end")?;
    let head = String::from_utf8_lossy(&raw[..split]);
    let code = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .context("an HTTP answer without a status")?;
    let mut body = raw[split + 4..].to_vec();
    if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        body = unchunk(&body);
    }
    Ok((code, body))
}

/// A chunked body's data.
fn unchunk(b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(eol) = b[i..].windows(2).position(|w| w == b"\r\n") {
        let n =
            usize::from_str_radix(String::from_utf8_lossy(&b[i..i + eol]).trim(), 16).unwrap_or(0);
        if n == 0 {
            break;
        }
        let start = i + eol + 2;
        out.extend_from_slice(&b[start..(start + n).min(b.len())]);
        i = start + n + 2;
        if i >= b.len() {
            break;
        }
    }
    out
}

/// Milliseconds of `f`, and its result.
fn timed<T>(f: impl FnOnce() -> Result<T>) -> Result<(f64, T)> {
    let t = Instant::now();
    let v = f()?;
    Ok((t.elapsed().as_secs_f64() * 1e3, v))
}

fn median_max(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN),
        v.last().copied().unwrap_or(f64::NAN),
    )
}

pub fn run(a: WebBenchArgs) -> Result<()> {
    let spec = a.spec.spec()?;
    anyhow::ensure!(
        a.seconds.is_finite() && a.seconds > 0.0,
        "--seconds {}: above 0",
        a.seconds
    );
    let bin = std::env::current_exe()?
        .parent()
        .map(PathBuf::from)
        .unwrap_or_default();
    let prefix = format!("gwwebbench{}_", std::process::id());
    let free = || -> Result<u16> {
        Ok(std::net::TcpListener::bind("127.0.0.1:0")?
            .local_addr()?
            .port())
    };
    let port = free()?;
    let listen = format!("127.0.0.1:{port}");
    let addr: SocketAddr = listen.parse()?;
    let mut generator = a.spec.start_generator(&prefix)?;
    let mut web_args = vec!["--listen".to_string(), listen.clone()];
    let bridge = if a.via == Via::Fleet {
        let ep = format!("tcp/127.0.0.1:{}", free()?);
        web_args.extend(["--fleet".into(), "--connect".into(), ep.clone()]);
        Some(ChildGuard::with_grace(
            Command::new(bin.join("gearwatch-bridge"))
                .args(["--site", "bench", "--host", "loadhost", "--listen", &ep])
                .env(ipc::PREFIX_ENV, &prefix)
                .stderr(Stdio::null())
                .spawn()
                .context("starting gearwatch-bridge")?,
            "gearwatch-bridge",
            Duration::from_secs(3),
        ))
    } else {
        None
    };
    let web = ChildGuard::with_grace(
        Command::new(bin.join("gearwatch-web"))
            .args(&web_args)
            .env(ipc::PREFIX_ENV, &prefix)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .context("starting gearwatch-web")?,
        "gearwatch-web",
        Duration::from_secs(3),
    );
    // Every machine listed.
    let t0 = Instant::now();
    loop {
        if let Ok((200, body)) = get(addr, "/api/machines") {
            let v: serde_json::Value = serde_json::from_slice(&body).unwrap_or_default();
            let n = v.as_array().map_or(0, |a| {
                a.iter().filter(|m| m["speed_rpm"].is_number()).count()
            });
            if n >= spec.machines {
                break;
            }
        }
        if t0.elapsed() > Duration::from_secs(180) {
            bail!(
                "the server did not list {} machines with trends within 180 s",
                spec.machines
            );
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let listed_s = t0.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_secs(2));
    // One event stream, as a page holds it.
    let events = Arc::new(AtomicU64::new(0));
    let closed = Arc::new(AtomicBool::new(false));
    let stop = Arc::new(AtomicBool::new(false));
    let reader = {
        let (events, closed, stop) = (Arc::clone(&events), Arc::clone(&closed), Arc::clone(&stop));
        let mut s = TcpStream::connect(addr)?;
        s.set_read_timeout(Some(Duration::from_millis(200)))?;
        write!(s, "GET /api/events HTTP/1.1\r\nHost: {addr}\r\n\r\n")?;
        std::thread::spawn(move || {
            let mut r = BufReader::new(s);
            let mut line = String::new();
            while !stop.load(Ordering::Relaxed) {
                line.clear();
                match r.read_line(&mut line) {
                    Ok(0) => {
                        closed.store(true, Ordering::Relaxed);
                        return;
                    }
                    Ok(_) if line.starts_with("event: machine") => {
                        events.fetch_add(1, Ordering::Relaxed);
                    }
                    Ok(_) => {}
                    Err(e)
                        if matches!(
                            e.kind(),
                            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                        ) => {}
                    Err(_) => {
                        closed.store(true, Ordering::Relaxed);
                        return;
                    }
                }
            }
        })
    };
    std::thread::sleep(Duration::from_secs(1));
    let pid = web.id();
    let cpu = |pid| process::cpu_seconds(pid).unwrap_or(0.0);
    let (c0, w0, e0) = (cpu(pid), Instant::now(), events.load(Ordering::Relaxed));
    let (mut scrape, mut list) = (Vec::new(), Vec::new());
    let mut metrics_bytes = 0;
    while w0.elapsed().as_secs_f64() < a.seconds {
        let (ms, (code, body)) = timed(|| get(addr, "/metrics"))?;
        anyhow::ensure!(code == 200, "/metrics answered {code}");
        metrics_bytes = body.len();
        scrape.push(ms);
        let (ms, (code, _)) = timed(|| get(addr, "/api/machines"))?;
        anyhow::ensure!(code == 200, "/api/machines answered {code}");
        list.push(ms);
        // A scrape every 5 s: Prometheus's default is 15 s; the scrapes' own cost is in
        // the server's CPU figure.
        std::thread::sleep(Duration::from_secs(5));
    }
    let wall = w0.elapsed().as_secs_f64();
    let cpu_pct = 100.0 * (cpu(pid) - c0) / wall;
    let machine_events = events.load(Ordering::Relaxed) - e0;
    let (rss, hwm) = (
        process::rss_kib(pid).unwrap_or(0),
        process::status_kib(pid, "VmHWM").unwrap_or(0),
    );
    stop.store(true, Ordering::Relaxed);
    let _ = reader.join();
    let sent = stop_generator(&mut generator);
    drop(web);
    drop(bridge);
    let _ = ipc::remove_leftovers(&prefix);
    let (s50, smax) = median_max(scrape);
    let (l50, lmax) = median_max(list);
    // Every alarm line is a state change, so each one is a machine event on the stream.
    let offered_alarms =
        spec.alarm_machines as f64 * spec.burst_len as f64 / spec.burst_every_s * wall;
    let v = serde_json::json!({
        "machine": crate::bench_report::machine(),
        "settings": {"spec": spec, "seconds": a.seconds, "via": format!("{:?}", a.via).to_lowercase()},
        "listed_after_s": listed_s,
        "server": {"cpu_pct_of_one_core": cpu_pct, "rss_kib": rss, "peak_rss_kib": hwm},
        "metrics_scrape_ms": {"median": s50, "max": smax, "bytes": metrics_bytes},
        "api_machines_ms": {"median": l50, "max": lmax},
        "stream": {"machine_events": machine_events, "alarms_offered_in_window": offered_alarms, "closed_by_server": closed.load(Ordering::Relaxed)},
        "generator_sent": sent,
    });
    if a.json {
        println!("{v}");
        return Ok(());
    }
    let m = &v["machine"];
    println!(
        "live view at scale on {} ({} cores)",
        m["cpu"].as_str().unwrap_or("?"),
        m["cores"]
    );
    println!(
        "load: {} machines x {} Hz trend records, {} with bursts of {} alarms every {} s; read {}",
        spec.machines,
        spec.rate_hz,
        spec.alarm_machines,
        spec.burst_len,
        spec.burst_every_s,
        if a.via == Via::Local {
            "over iceoryx2 (this host)"
        } else {
            "through a bridge and Zenoh (loopback)"
        }
    );
    println!("all listed after {listed_s:.1} s; measured {wall:.1} s");
    println!(
        "server: {cpu_pct:.1} % of one core, RSS {} MiB (peak {} MiB)",
        rss / 1024,
        hwm / 1024
    );
    println!(
        "/metrics: median {s50:.1} ms, max {smax:.1} ms ({} kB)",
        metrics_bytes / 1000
    );
    println!("/api/machines: median {l50:.1} ms, max {lmax:.1} ms");
    println!(
        "event stream: {machine_events} machine events for about {offered_alarms:.0} alarm lines offered; {}",
        if closed.load(Ordering::Relaxed) {
            "closed by the server (fell behind)"
        } else {
            "never dropped"
        }
    );
    Ok(())
}

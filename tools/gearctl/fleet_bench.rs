//! `gearctl fleet-bench`: the fleet's scale figure. Starts a load generator standing in
//! for many machines (`gearctl fleet-load`, its own process) and the real
//! `gearwatch-bridge` on an isolated iceoryx2 prefix and a loopback port, subscribes to
//! every trend record and alarm through Zenoh as a fleet view would, and prints records
//! per second, loss, latency from the generator's send to the subscriber, and the
//! bridge's CPU and memory.

use anyhow::{Context, Result, bail};
use gearwatch::config::fleet::FleetConfig;
use gearwatch::daemon::process::{self, ChildGuard};
use gearwatch::fleet::load::{self, LoadSpec};
use gearwatch::ipc;
use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug, Clone)]
pub struct SpecArgs {
    /// Machines the generator stands in for.
    #[arg(long, default_value_t = 1000)]
    machines: usize,
    /// Trend records per machine per second (one per revolution).
    #[arg(long, default_value_t = 12.0)]
    rate_hz: f64,
    /// Machines that also raise alarm bursts.
    #[arg(long, default_value_t = 20)]
    alarm_machines: usize,
    /// Seconds between bursts.
    #[arg(long, default_value_t = 5.0)]
    burst_every_s: f64,
    /// Alarms per burst per machine.
    #[arg(long, default_value_t = 10)]
    burst_len: usize,
}

impl SpecArgs {
    pub(crate) fn spec(&self) -> Result<LoadSpec> {
        anyhow::ensure!(
            (1..=5000).contains(&self.machines),
            "--machines {}: 1 to 5000",
            self.machines
        );
        anyhow::ensure!(
            self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0,
            "--rate-hz {}: above 0, at most 1000",
            self.rate_hz
        );
        anyhow::ensure!(
            self.alarm_machines <= self.machines,
            "--alarm-machines {} is more than --machines {}",
            self.alarm_machines,
            self.machines
        );
        anyhow::ensure!(
            self.burst_every_s.is_finite() && self.burst_every_s > 0.0,
            "--burst-every-s {}: above 0",
            self.burst_every_s
        );
        Ok(LoadSpec {
            machines: self.machines,
            rate_hz: self.rate_hz,
            alarm_machines: self.alarm_machines,
            burst_every_s: self.burst_every_s,
            burst_len: self.burst_len,
        })
    }

    pub(crate) fn flags(&self) -> Vec<String> {
        [
            ("--machines", self.machines.to_string()),
            ("--rate-hz", self.rate_hz.to_string()),
            ("--alarm-machines", self.alarm_machines.to_string()),
            ("--burst-every-s", self.burst_every_s.to_string()),
            ("--burst-len", self.burst_len.to_string()),
        ]
        .into_iter()
        .flat_map(|(k, v)| [k.to_string(), v])
        .collect()
    }
}

impl SpecArgs {
    /// The load generator (`gearctl fleet-load` with these settings) as a child of
    /// this process under the iceoryx2 prefix `prefix`.
    pub(crate) fn start_generator(&self, prefix: &str) -> Result<ChildGuard> {
        Ok(ChildGuard::with_grace(
            Command::new(std::env::current_exe()?)
                .arg("fleet-load")
                .args(self.flags())
                .env(ipc::PREFIX_ENV, prefix)
                .stdout(Stdio::piped())
                .spawn()
                .context("starting the load generator")?,
            "gearctl fleet-load",
            Duration::from_secs(3),
        ))
    }
}

/// Stops the generator and returns what it says it sent (null if it said nothing).
pub(crate) fn stop_generator(generator: &mut ChildGuard) -> serde_json::Value {
    generator.stop();
    let mut out = String::new();
    if let Some(mut so) = generator.child.stdout.take() {
        let _ = so.read_to_string(&mut out);
    }
    serde_json::from_str(out.trim()).unwrap_or_default()
}

/// The scale figure of the fleet: one bridge carrying many machines' records.
#[derive(clap::Args, Debug)]
pub struct FleetBenchArgs {
    #[command(flatten)]
    spec: SpecArgs,
    /// Seconds measured (after every machine has been heard from).
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Write the bridge's log here (with `RUST_LOG=debug`, its poller's round times);
    /// without it the log is discarded.
    #[arg(long, value_name = "FILE")]
    bridge_log: Option<PathBuf>,
}

/// The generator process of `gearctl fleet-bench` (started by it).
#[derive(clap::Args, Debug)]
pub struct LoadArgs {
    #[command(flatten)]
    spec: SpecArgs,
}

/// `gearctl fleet-load`: generates until SIGINT/SIGTERM, then prints what it sent.
pub fn load(a: LoadArgs) -> Result<()> {
    let spec = a.spec.spec()?;
    let stop = gearwatch::daemon::Signals::install_stop()?;
    let sent = load::generate(&spec, &stop)?;
    println!("{}", serde_json::to_string(&sent)?);
    Ok(())
}

pub fn run(a: FleetBenchArgs) -> Result<()> {
    let spec = a.spec.spec()?;
    anyhow::ensure!(
        a.seconds.is_finite() && a.seconds > 0.0,
        "--seconds {}: above 0",
        a.seconds
    );
    let prefix = format!(
        "{}gwfleet{}_",
        ipc::prefix().unwrap_or_default(),
        std::process::id()
    );
    let bin = std::env::current_exe()?
        .parent()
        .map(PathBuf::from)
        .unwrap_or_default();
    if !bin.join("gearwatch-bridge").exists() {
        bail!(
            "gearwatch-bridge not found next to gearctl: build all binaries (cargo build --release)"
        );
    }
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let mut generator = a.spec.start_generator(&prefix)?;
    let log = match &a.bridge_log {
        Some(p) => Stdio::from(
            std::fs::File::create(p).with_context(|| format!("--bridge-log {}", p.display()))?,
        ),
        None => Stdio::null(),
    };
    let bridge = ChildGuard::with_grace(
        Command::new(bin.join("gearwatch-bridge"))
            .args(["--site", "bench", "--host", "loadhost", "--listen", &ep])
            .env(ipc::PREFIX_ENV, &prefix)
            .stderr(log)
            .spawn()
            .context("starting gearwatch-bridge")?,
        "gearwatch-bridge",
        Duration::from_secs(3),
    );
    let f = FleetConfig {
        connect: vec![ep.clone()],
        ..FleetConfig::default()
    };
    let sub = load::Subscriber::open(&f)?;
    let t0 = Instant::now();
    while sub.machines() < spec.machines {
        if t0.elapsed() > Duration::from_secs(180) {
            bail!(
                "only {} of {} machines heard from within 180 s",
                sub.machines(),
                spec.machines
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let warmup = t0.elapsed().as_secs_f64();
    // A few seconds more, so the bridge's first pass over new machines is behind us.
    std::thread::sleep(Duration::from_secs(3));
    let pid = bridge.id();
    let cpu_s = |pid| process::cpu_seconds(pid).unwrap_or(0.0);
    let (c0, w0) = (cpu_s(pid), Instant::now());
    sub.start_counting();
    std::thread::sleep(Duration::from_secs_f64(a.seconds));
    let seen = sub.seen();
    let wall = w0.elapsed().as_secs_f64();
    let cpu_pct = 100.0 * (cpu_s(pid) - c0) / wall;
    let (rss, hwm) = (
        process::rss_kib(pid).unwrap_or(0),
        process::status_kib(pid, "VmHWM").unwrap_or(0),
    );
    let sent = stop_generator(&mut generator);
    drop(bridge);
    // The load's own prefix: nothing of it runs once the generator and bridge are gone.
    let _ = ipc::remove_leftovers(&prefix);
    let loss = seen.revolution_gaps.max(seen.sequence_gaps);
    let v = serde_json::json!({
        "machine": crate::bench_report::machine(),
        "settings": {"spec": spec, "seconds": a.seconds, "endpoint": ep},
        "warmup_s": warmup,
        "records_per_s": (seen.trend + seen.alarm) as f64 / wall,
        "trend_per_s": seen.trend as f64 / wall,
        "alarm_per_s": seen.alarm as f64 / wall,
        "offered_trend_per_s": spec.machines as f64 * spec.rate_hz,
        "seen": seen,
        "loss": loss,
        "latency_ms": {"p50": seen.latency_ms[0], "p99": seen.latency_ms[1], "max": seen.latency_ms[2]},
        "bridge": {"cpu_pct_of_one_core": cpu_pct, "rss_kib": rss, "peak_rss_kib": hwm},
        "generator_sent": sent,
    });
    if a.json {
        println!("{v}");
        return Ok(());
    }
    let m = &v["machine"];
    println!(
        "fleet scale on {} ({} cores, kernel {})",
        m["cpu"].as_str().unwrap_or("?"),
        m["cores"],
        m["kernel"].as_str().unwrap_or("?")
    );
    println!(
        "load: {} machines x {} Hz trend records, {} machines with bursts of {} alarms every {} s; one bridge, one subscriber, loopback {ep}",
        spec.machines, spec.rate_hz, spec.alarm_machines, spec.burst_len, spec.burst_every_s
    );
    println!("measured {:.1} s after a {warmup:.1} s warm-up", wall);
    println!(
        "records/s {:.0} (trend {:.0} of {:.0} offered, alarms {:.1}); loss {loss} (revolution gaps {}, sequence gaps {})",
        v["records_per_s"].as_f64().unwrap_or(0.0),
        v["trend_per_s"].as_f64().unwrap_or(0.0),
        spec.machines as f64 * spec.rate_hz,
        v["alarm_per_s"].as_f64().unwrap_or(0.0),
        seen.revolution_gaps,
        seen.sequence_gaps
    );
    println!(
        "latency generator -> subscriber: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        seen.latency_ms[0], seen.latency_ms[1], seen.latency_ms[2]
    );
    for (what, l) in [
        ("  generator -> bridge publish", seen.to_bridge_publish_ms),
        (
            "  bridge publish -> subscriber",
            seen.bridge_to_subscriber_ms,
        ),
    ] {
        println!(
            "{what}: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            l[0], l[1], l[2]
        );
    }
    println!(
        "bridge: CPU {cpu_pct:.1} % of one core, RSS {:.1} MiB (peak {:.1} MiB)",
        rss as f64 / 1024.0,
        hwm as f64 / 1024.0
    );
    Ok(())
}

//! `gearctl bench`'s anchors: plain iceoryx2 publish-subscribe and a plain Unix socket,
//! the same bytes as the detector's frames, the same interval and pinning, run as two
//! processes (`gearctl bench-raw --role pub|sub`) beside the detector's runs, so that
//! the detector's receive latency is stated against what the transport alone costs on
//! this machine, now.

use super::bench::Env;
use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use gearwatch::bench::raw::{self, RawResult, RawSettings, RawTransport};
use gearwatch::daemon::process::ChildGuard;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

/// Unmeasured messages before the measured ones.
const WARMUP: u64 = 200;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Role {
    Pub,
    Sub,
}

/// `gearctl bench-raw`: one side of an anchor run (started by `gearctl bench`).
#[derive(Args, Debug)]
pub struct RawArgs {
    #[arg(long, value_enum)]
    role: Role,
    /// iceoryx2 service name (plain iceoryx2).
    #[arg(long, conflicts_with = "socket")]
    service: Option<String>,
    /// Unix socket path (plain socket).
    #[arg(long)]
    socket: Option<PathBuf>,
    #[arg(long)]
    bytes: usize,
    #[arg(long)]
    frames: u64,
    #[arg(long, default_value_t = WARMUP)]
    warmup: u64,
    #[arg(long)]
    interval_us: u64,
    #[arg(long)]
    cpu: Option<usize>,
}

fn settings(a: &RawArgs) -> Result<RawSettings> {
    let transport = match (&a.service, &a.socket) {
        (Some(s), None) => RawTransport::Iceoryx2(s.clone()),
        (None, Some(p)) => RawTransport::Uds(p.clone()),
        _ => bail!("bench-raw: give --service or --socket"),
    };
    Ok(RawSettings {
        transport,
        bytes: a.bytes,
        warmup: a.warmup,
        frames: a.frames,
        interval: Duration::from_micros(a.interval_us),
    })
}

/// The process side: the receiver prints "ready", then "result <json>"; the publisher
/// sends and exits.
pub fn run(a: RawArgs) -> Result<()> {
    if let Some(cpu) = a.cpu {
        gearwatch::daemon::pin_to_cpu(cpu)?;
    }
    let s = settings(&a)?;
    let stop = gearwatch::daemon::Signals::install_stop()?;
    match a.role {
        Role::Sub => {
            let within = s.interval * (s.warmup + s.frames) as u32 * 3 + Duration::from_secs(30);
            let r = raw::receive(&s, &stop, within, || println!("ready"))?;
            println!("result {}", serde_json::to_string(&r)?);
        }
        Role::Pub => raw::publish(&s, &stop, Duration::from_secs(30))?,
    }
    Ok(())
}

/// Which anchor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Anchor {
    Iceoryx2,
    Uds,
}

/// Runs one anchor: receiver on `cpus[1]`, publisher on `cpus[0]` (the detector's and
/// the publisher's CPUs in busy mode), `frames` messages of `bytes` every `interval_us`.
pub(crate) fn measure(
    env: &mut Env,
    which: Anchor,
    bytes: usize,
    frames: u64,
    interval_us: u64,
    cpus: &[usize],
) -> Result<RawResult> {
    env.runs += 1;
    let n = env.runs;
    let mut common: Vec<String> = vec![
        "--bytes".into(),
        bytes.to_string(),
        "--frames".into(),
        frames.to_string(),
        "--interval-us".into(),
        interval_us.to_string(),
    ];
    match which {
        Anchor::Iceoryx2 => {
            common.extend(["--service".into(), format!("gearwatch/bench-raw/{n}")]);
        }
        Anchor::Uds => {
            let p = env.dir.join(format!("raw-{n}.sock"));
            common.extend(["--socket".into(), p.display().to_string()]);
        }
    }
    let tag = match which {
        Anchor::Iceoryx2 => "iceoryx2",
        Anchor::Uds => "uds",
    };
    let log = |side: &str| -> Result<Stdio> {
        Ok(std::fs::File::create(env.dir.join(format!("raw-{n}-{tag}-{side}.log")))?.into())
    };
    let gearctl = env.bin.join("gearctl");
    let mut sub = ChildGuard::new(
        Command::new(&gearctl)
            .args(["bench-raw", "--role", "sub", "--cpu", &cpus[1].to_string()])
            .args(&common)
            .stdout(Stdio::piped())
            .stderr(log("sub")?)
            .spawn()
            .context("starting gearctl bench-raw (receiver)")?,
        "gearctl bench-raw (receiver)",
    );
    let rx = super::bench::lines_of(&mut sub)?;
    let sub_log = env.dir.join(format!("raw-{n}-{tag}-sub.log"));
    let who = format!("the {tag} anchor's receiver");
    let wait =
        |word: &str, within: Duration| super::bench::expect_line(&rx, word, within, &who, &sub_log);
    wait("ready", Duration::from_secs(30))?;
    let _publ = ChildGuard::new(
        Command::new(&gearctl)
            .args(["bench-raw", "--role", "pub", "--cpu", &cpus[0].to_string()])
            .args(&common)
            .stdout(Stdio::null())
            .stderr(log("pub")?)
            .spawn()
            .context("starting gearctl bench-raw (publisher)")?,
        "gearctl bench-raw (publisher)",
    );
    let within =
        Duration::from_micros(interval_us) * (frames + WARMUP) as u32 * 3 + Duration::from_secs(30);
    let line = wait("result", within)?;
    let r: RawResult = serde_json::from_str(line.trim_start_matches("result").trim())
        .context("the anchor's result line")?;
    Ok(r)
}

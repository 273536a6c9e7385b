//! `gearctl bench --machines N,N2,…`: how many channels one detector core judges. For
//! each count, one publisher process sends that many machines' frames (the replayed
//! healthy gearbox, `--channels` channels of `--frame-samples` samples each, every
//! machine at the real-time frame rate, staggered so the sends are spread evenly), into
//! one `gearwatch-detect` watching all of them, pinned to one CPU and sleeping on the
//! frame events as in production. Every machine starts from the same learnt baseline
//! (hard links of one file), so the step measures judging, not learning. A count passes
//! when no frame was lost and 99.9 % of the frames were judged within one frame period
//! of being sent; the sweep stops at the first count that fails.
//!
//! The detector judges every channel of every machine (`--channel all`: each channel
//! its own monitor, reference and baseline, one set of ports and one wake-up per
//! machine's frame), so the judged channels are the machines times the channels;
//! `--judge-one` judges the measurement channel only, the others travelling with the
//! frame.

use super::bench::{BenchArgs, Env, Run, Via, check_interrupted, machine_names, run_one};
use anyhow::{Context, Result, bail};
use gearwatch::bench::stats::{Latencies, Percentiles};
use gearwatch::config::Config;
use gearwatch::daemon::process::{self, ChildGuard};
use gearwatch::daemon::watch::{baseline_path, channel_baseline_path};
use gearwatch::ipc::stamps::{FrameStamp, stamp_subscriber};
use serde::Serialize;
use std::io::Write;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// One count's result.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct Step {
    pub machines: usize,
    pub channels_per_frame: usize,
    /// Channels the detector judged (every channel of every machine, or one per
    /// machine with `--judge-one`).
    pub judged_channels: usize,
    /// Measured frames per machine, and in all.
    pub frames_per_machine: u64,
    pub sent: u64,
    pub received: u64,
    pub lost: u64,
    /// Send → the detector's work on the frame done.
    pub decision: Percentiles,
    /// Frames judged later than one frame period after their send.
    pub late: u64,
    /// The late frames by the second of the measured span they were sent in (where in
    /// the run the lateness came: a start-up backlog, a periodic burst, or throughout).
    pub late_by_second: Vec<u64>,
    pub frame_period_ms: f64,
    /// The detector's CPU time over the measured span's wall time (1.0 = one core).
    pub detector_cpu_share: f64,
    pub detector_rss_kib: Option<u64>,
    /// SIGTERM to exit (s), and whether it exited on SIGTERM within 60 s.
    pub detector_stop_s: f64,
    pub detector_stopped_cleanly: bool,
    pub pass: bool,
}

/// Runs the sweep; the steps measured (the last one failing, unless all passed).
pub(crate) fn sweep(env: &mut Env, a: &BenchArgs, counts: &[usize]) -> Result<Vec<Step>> {
    // This process reads every machine's stamps: on the publisher's CPU, so that the
    // detector's core is the detector's alone (unpinned, it landed there at times and
    // took the scheduler's fair share from the detector's worker thread).
    gearwatch::daemon::pin_to_cpu(a.cpus[0])?;
    // This process, the publisher and the detector each hold descriptors per machine
    // (ports and their shared memory); the children inherit the limit raised here.
    {
        use gearwatch::daemon::process::{FDS_BASE, FDS_PER_MACHINE, ensure_open_files};
        let most = counts.iter().copied().max().unwrap_or(0) as u64;
        ensure_open_files(
            FDS_BASE + FDS_PER_MACHINE * most,
            "gearctl bench --machines",
        )?;
    }
    let cfg = Config::load(a.config.as_deref())?;
    let names = cfg.channel_names();
    if !a.judge_one && a.channels != names.len() {
        bail!(
            "--machines judges every channel of the gearbox ({}: {}), so --channels must be {} (or give --judge-one)",
            names.len(),
            names.join(", "),
            names.len()
        );
    }
    let period = a.frame_samples as f64 / cfg.simulation.output_rate_hz;
    let frames = ((a.step_seconds / period).ceil() as u64).max(10);
    // One short single-machine run learns the baseline all machines start from.
    if !a.json {
        eprintln!("learning the baseline the machines share…");
    }
    run_one(
        env,
        &Run {
            busy: false,
            via: Via::Shm,
            frame_samples: a.frame_samples,
            channels: a.channels,
            frames: 20,
            transport_only: false,
            judge_all: !a.judge_one,
            a,
        },
    )?;
    let mut out = Vec::new();
    for &n in counts {
        if !a.json {
            eprintln!(
                "{n} machines × {} channels, {frames} frames each ({:.1} s)…",
                a.channels,
                frames as f64 * period
            );
        }
        let s = one(env, a, n, frames, period, &names)?;
        if !a.json {
            eprintln!(
                "  lost {}, late {}, send→decision median {:.0} µs p99.9 {:.0} µs max {:.0} µs, detector {:.0} % of a core, stopped in {:.1} s: {}",
                s.lost,
                s.late,
                s.decision.median_us,
                s.decision.p999_us,
                s.decision.max_us,
                100.0 * s.detector_cpu_share,
                s.detector_stop_s,
                if s.pass { "pass" } else { "FAIL" }
            );
        }
        let pass = s.pass;
        out.push(s);
        if !pass {
            break;
        }
    }
    Ok(out)
}

/// The baseline files a machine's detector loads: the machine's, or with every channel
/// judged each channel's (`(learnt file, the machine's file)` pairs).
fn baseline_files(
    learnt: &std::path::Path,
    machine_file: &std::path::Path,
    channels: &[String],
) -> Vec<(std::path::PathBuf, std::path::PathBuf)> {
    if channels.is_empty() {
        return vec![(learnt.to_path_buf(), machine_file.to_path_buf())];
    }
    channels
        .iter()
        .map(|c| {
            (
                channel_baseline_path(learnt, c),
                channel_baseline_path(machine_file, c),
            )
        })
        .collect()
}

fn one(
    env: &mut Env,
    a: &BenchArgs,
    n: usize,
    frames: u64,
    period: f64,
    names_of_channels: &[String],
) -> Result<Step> {
    let judged_names: &[String] = if a.judge_one { &[] } else { names_of_channels };
    env.runs += 1;
    let base = format!("fleet{}", env.runs);
    let names = machine_names(&base, n.max(2));
    let names = &names[..n.max(1)];
    let several = names.len() > 1;
    let shared = env.dir.join(format!("baseline-{base}.json"));
    for m in names {
        for (from, to) in baseline_files(
            &env.baseline,
            &baseline_path(&shared, m, several),
            judged_names,
        ) {
            let _ = std::fs::remove_file(&to);
            std::fs::hard_link(&from, &to)
                .or_else(|_| std::fs::copy(&from, &to).map(|_| ()))
                .with_context(|| format!("baseline for {m}: {}", to.display()))?;
        }
    }
    let subs = names
        .iter()
        .map(|m| stamp_subscriber(&env.node, m))
        .collect::<Result<Vec<_>, _>>()?;
    let log = |what: &str| -> Result<Stdio> {
        Ok(std::fs::File::create(env.dir.join(format!("{what}-{base}.log")))?.into())
    };
    let mut det = Command::new(env.bin.join("gearwatch-detect"));
    det.arg("--stamps").arg("--baseline").arg(&shared);
    det.args(["--cpu", &a.cpus[1].to_string()]);
    for m in names {
        det.args(["--machine", m]);
    }
    if let Some(c) = &a.config {
        det.arg("--config").arg(c);
    }
    if !a.judge_one {
        det.args(["--channel", "all"]);
    }
    // Stopping many machines' loops can take a while: the stop is timed, not cut short.
    let mut det = ChildGuard::with_grace(
        det.stdout(Stdio::null())
            .stderr(log("detector")?)
            .spawn()
            .context("starting gearwatch-detect")?,
        "gearwatch-detect",
        Duration::from_secs(60),
    );
    let interval_ns = (period * 1e9 / names.len() as f64) as u64;
    let mut publ = Command::new(env.bin.join("gearctl"));
    publ.args(["bench-publisher", "--machine", &base]);
    publ.args(["--count", &names.len().to_string()]);
    publ.args(["--frame-samples", &a.frame_samples.to_string()]);
    publ.args(["--channels", &a.channels.to_string()]);
    publ.args(["--interval-us", &(interval_ns / 1000).max(1).to_string()]);
    publ.args(["--frames", &frames.to_string()]);
    publ.args(["--cpu", &a.cpus[0].to_string()]);
    if let Some(c) = &a.config {
        publ.arg("--config").arg(c);
    }
    let mut publ = ChildGuard::new(
        publ.stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(log("publisher")?)
            .spawn()
            .context("starting gearctl bench-publisher")?,
        "gearctl bench-publisher",
    );
    let lines = super::bench::lines_of(&mut publ)?;
    let mut stdin = publ.child.stdin.take().context("publisher stdin")?;
    // Steady once every machine has judged a revolution.
    let mut judged = vec![false; names.len()];
    let t0 = Instant::now();
    let mut buf: Vec<Vec<FrameStamp>> = vec![Vec::new(); names.len()];
    while judged.iter().any(|j| !j) {
        check_interrupted()?;
        if let Ok(Some(st)) = det.child.try_wait() {
            bail!("the detector exited ({st}) before every machine judged");
        }
        if t0.elapsed() > Duration::from_secs(600) {
            let left = judged.iter().filter(|j| !**j).count();
            bail!(
                "{left} of {} machines never judged a revolution within 600 s",
                names.len()
            );
        }
        for (i, s) in subs.iter().enumerate() {
            while let Some(x) = s.receive().context("reading stamps")? {
                judged[i] |= x.revolutions > 0;
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    writeln!(stdin, "go").context("telling the publisher to measure")?;
    let mut first = None;
    let mut cpu0 = None;
    let deadline = Instant::now() + Duration::from_secs_f64(frames as f64 * period * 3.0 + 60.0);
    loop {
        check_interrupted()?;
        for (i, s) in subs.iter().enumerate() {
            while let Some(x) = s.receive().context("reading stamps")? {
                buf[i].push(*x);
            }
        }
        match lines.recv_timeout(Duration::from_millis(20)) {
            Ok(l) if l.starts_with("measuring") => {
                first = l
                    .split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<u64>().ok());
                cpu0 = Some((process::cpu_seconds(det.id()), Instant::now()));
            }
            Ok(l) if l.starts_with("done") => break,
            Ok(_) | Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => bail!("the publisher ended early"),
        }
        if Instant::now() > deadline {
            bail!("the step did not finish in time");
        }
    }
    let cpu1 = (process::cpu_seconds(det.id()), Instant::now());
    // The last frames' decisions.
    let settle = Instant::now();
    while settle.elapsed() < Duration::from_secs_f64(2.0 * period + 0.5) {
        for (i, s) in subs.iter().enumerate() {
            while let Some(x) = s.receive().context("reading stamps")? {
                buf[i].push(*x);
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let rss = process::rss_kib(det.id());
    drop(stdin);
    drop(publ);
    let t_stop = Instant::now();
    let stopped = det.stop();
    let stop_s = t_stop.elapsed().as_secs_f64();
    drop(det);
    let first = first.context("the publisher never said where measuring started")?;
    let range = first..first + frames;
    let mut lat = Latencies::default();
    let (mut received, mut late) = (0u64, 0u64);
    let period_ns = (period * 1e9) as u64;
    let measured = || buf.iter().flatten().filter(|s| range.contains(&s.sequence));
    let t_first = measured().map(|s| s.send_ns).min().unwrap_or(0);
    let mut late_by_second = Vec::new();
    for s in measured() {
        received += 1;
        let d = s.done_ns.saturating_sub(s.send_ns);
        lat.record(d);
        if d > period_ns {
            late += 1;
            let k = (s.send_ns.saturating_sub(t_first) / 1_000_000_000) as usize;
            if late_by_second.len() <= k {
                late_by_second.resize(k + 1, 0);
            }
            late_by_second[k] += 1;
        }
    }
    let sent = frames * names.len() as u64;
    let share = match (cpu0, cpu1) {
        (Some((Some(c0), t0)), (Some(c1), t1)) => (c1 - c0) / (t1 - t0).as_secs_f64(),
        _ => f64::NAN,
    };
    let lost = sent.saturating_sub(received);
    for m in names {
        for (_, to) in baseline_files(
            &env.baseline,
            &baseline_path(&shared, m, several),
            judged_names,
        ) {
            let _ = std::fs::remove_file(to);
        }
    }
    let decision = lat.percentiles();
    Ok(Step {
        machines: names.len(),
        channels_per_frame: a.channels,
        judged_channels: names.len() * judged_names.len().max(1),
        frames_per_machine: frames,
        sent,
        received,
        lost,
        late,
        late_by_second,
        frame_period_ms: period * 1e3,
        detector_cpu_share: share,
        detector_rss_kib: rss,
        detector_stop_s: stop_s,
        detector_stopped_cleanly: stopped,
        pass: lost == 0 && decision.p999_us <= period * 1e6,
        decision,
    })
}

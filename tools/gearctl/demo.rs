//! `gearctl demo`: the main job. Starts a simulator and a detector as child processes
//! with their own iceoryx2 prefix, lets the detector learn the healthy plant, runs a
//! crack-growth scenario (healthy running, initiation, growth through the depth), shows a
//! live view and alarm lines, stops everything, and prints a summary table.

use anyhow::{Context, Result, bail};
use gearwatch::config::Config;
use gearwatch::daemon::process::ChildGuard;
use gearwatch::detect::score::Score;
use gearwatch::detect::{State, StateChange};
use gearwatch::ipc::control::{ControlRequest, kind};
use gearwatch::ipc::detector::DetectorStatus;
use gearwatch::ipc::{self, control_port, detector};
use gearwatch::report::timeline;
use gearwatch::scenario::Scenario;
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Gearbox configuration for both daemons [default: the embedded paper gearbox].
    #[arg(long)]
    config: Option<PathBuf>,
    /// Crack-growth scenario file [default: config/scenarios/demo.toml, embedded].
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Simulation speed as a multiple of real time.
    #[arg(long, default_value_t = 2.0)]
    pace: f64,
    /// Directory for the logs and the timeline figure [default: a new directory under
    /// the system temp dir]
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Also write the run's detector timeline figure (timeline.svg) into this directory.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Also serve the run's live view (gearwatch-web's pages) on this address and print
    /// its URL [default address: 127.0.0.1:8080; port 0 picks a free one]. From a
    /// terminal the view stays up after the summary until Ctrl-C.
    #[arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8080", value_name = "ADDR")]
    web: Option<String>,
}

/// The crack growth the demo runs (times from the moment the baseline is ready), a
/// scenario file like any other, embedded so that the demo needs no file.
const PLAN_TOML: &str = include_str!("../../config/scenarios/demo.toml");
const PLAN_FILE: &str = "config/scenarios/demo.toml";
/// How long the demo runs on after its last step (simulated seconds).
const AFTER_LAST_STEP_S: f64 = 10.0;
const FRAME: u64 = 1024;

fn bar(frac: f64) -> String {
    let n = (frac.clamp(0.0, 1.0) * 20.0).round() as usize;
    format!(
        "[{}{}] {:3.0}%",
        "#".repeat(n),
        ".".repeat(20 - n),
        frac.clamp(0.0, 1.0) * 100.0
    )
}

pub fn run(a: DemoArgs) -> Result<()> {
    anyhow::ensure!(
        a.pace.is_finite() && a.pace > 0.0,
        "--pace {}: must be > 0",
        a.pace
    );
    let prefix = format!("gwdemo{}_", std::process::id());
    // SAFETY: set before any thread of this process exists.
    unsafe { std::env::set_var(ipc::PREFIX_ENV, &prefix) };
    ipc::set_prefix(Some(&prefix), "the demo's prefix")?;
    let result = demo(a);
    // Every process and node of the demo's own prefix has stopped by now.
    let _ = ipc::remove_leftovers(&prefix);
    result
}

fn demo(a: DemoArgs) -> Result<()> {
    let (plan_text, plan_file) = match &a.scenario {
        Some(p) => (
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            p.display().to_string(),
        ),
        None => (PLAN_TOML.to_string(), PLAN_FILE.to_string()),
    };
    let plan = Scenario::parse(&plan_text, &plan_file)?;
    let end_s = plan.duration_s() + AFTER_LAST_STEP_S;
    let cfg = Config::load(a.config.as_deref())?;
    let machine = cfg.machine.name.clone();
    let fs = cfg.simulation.output_rate_hz;
    let f2 = cfg.operating.speed_rpm / 60.0 * cfg.gears.driving.teeth as f64
        / cfg.gears.driven.teeth as f64;
    let dir = a.dir.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("gearwatch-demo-{}", std::process::id()))
    });
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let alarm_log = dir.join("alarms.jsonl");
    // The baseline the detector learns in this run (its setpoints go on the figure); a
    // file from an earlier run in the same directory would skip the learning.
    let baseline_file = dir.join("baseline.json");
    if baseline_file.exists() {
        std::fs::remove_file(&baseline_file)
            .with_context(|| format!("removing {}", baseline_file.display()))?;
    }
    let bin = std::env::current_exe()?
        .parent()
        .map(PathBuf::from)
        .unwrap_or_default();
    let (sim_bin, det_bin) = (bin.join("gearwatch-sim"), bin.join("gearwatch-detect"));
    for b in [&sim_bin, &det_bin] {
        if !b.exists() {
            bail!(
                "{} not found next to gearctl: build all binaries (cargo build --release)",
                b.display()
            );
        }
    }
    let stop = gearwatch::daemon::Signals::install_stop()?;
    let log = |name: &str| -> Result<Stdio> { Ok(std::fs::File::create(dir.join(name))?.into()) };
    println!(
        "gearwatch demo: simulator + detector on machine {machine:?}, pace {}x real time",
        a.pace
    );
    println!("logs and alarm log in {}", dir.display());
    let config_args: Vec<std::ffi::OsString> = match &a.config {
        Some(p) => vec!["--config".into(), p.into()],
        None => Vec::new(),
    };
    let det = ChildGuard::new(
        Command::new(&det_bin)
            .args(&config_args)
            .arg("--alarm-log")
            .arg(&alarm_log)
            .arg("--trend-log")
            .arg(dir.join("trend.jsonl"))
            .arg("--baseline")
            .arg(&baseline_file)
            .stdout(Stdio::null())
            .stderr(log("detector.log")?)
            .spawn()
            .context("starting gearwatch-detect")?,
        "gearwatch-detect",
    );
    let sim = ChildGuard::new(
        Command::new(&sim_bin)
            .args(&config_args)
            .args([
                "--pace",
                &a.pace.to_string(),
                "--frame-samples",
                &FRAME.to_string(),
            ])
            .stdout(Stdio::null())
            .stderr(log("simulator.log")?)
            .spawn()
            .context("starting gearwatch-sim")?,
        "gearwatch-sim",
    );
    let node = ipc::node(&format!("gearctl-demo-{}", std::process::id()))?;
    let alarms = detector::alarm_subscriber(&node, &machine)?;
    let mut web = WebGuard {
        web: None,
        stop: std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    };
    web.web = match &a.web {
        Some(listen) => {
            let place = gearwatch::web::local::Place {
                site: cfg.fleet.site.clone(),
                host: gearwatch::fleet::host_name(&cfg.fleet.host),
            };
            let w = gearwatch::web::Web::start(
                listen,
                gearwatch::web::Source::Local(place),
                true,
                std::sync::Arc::clone(&web.stop),
            )
            .context("starting the live view (--web)")?;
            println!("live view: {}", w.url());
            Some(w)
        }
        None => None,
    };
    let t_wall = Instant::now();
    let mut t0: Option<f64> = None; // simulated time the baseline became ready
    let mut next = 0usize;
    let mut onset: Option<u64> = None;
    let mut true_depth = 0.0;
    let mut steps: Vec<(u64, f64)> = Vec::new();
    let mut score = Score::new(fs);
    let mut last_line = Instant::now() - Duration::from_secs(10);
    let mut last_est: Option<f64> = None;
    let mut final_state = String::new();
    let mut points: Vec<timeline::Point> = Vec::new();
    let status_req = ControlRequest {
        kind: kind::STATUS,
        ..Default::default()
    };
    // Learning: the template and statistics revolutions plus the averages' fill-up.
    let dc = &cfg.detector;
    let baseline_estimate_s = (dc.template_revolutions + dc.stats_revolutions + 70) as f64 / f2;
    println!(
        "{:>8}  {:>7}  {:<7} {:>10} {:>9} {:>10}  progress",
        "sim s", "true mm", "state", "tsa res", "kurtosis", "est mm"
    );
    loop {
        if stop.load(Ordering::Relaxed) {
            println!("interrupted: stopping the simulator and the detector");
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
        let s = control_port::request(&node, &machine, status_req, Duration::from_secs(5))?;
        let sim_t = (s.frames_published * FRAME) as f64 / fs;
        let d: Option<DetectorStatus> = detector::request(
            &node,
            &machine,
            detector::DetectorRequest::default(),
            Duration::from_secs(2),
        )
        .ok()
        .and_then(|m| match m.parse() {
            Ok(d) => Some(d),
            Err(e) => {
                // A reply that does not parse is a version mismatch or a bug: say so.
                eprintln!("gearctl: the detector's status does not parse: {e}");
                None
            }
        });
        while let Some(m) = alarms.receive().context("receiving alarms")? {
            let c: StateChange = match m.payload().parse() {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("gearctl: an alarm message is not an alarm line: {e}");
                    continue;
                }
            };
            score.observe(&c, f2);
            println!("  ALARM {}", c.summary());
        }
        let ready = d.as_ref().is_some_and(|d| d.monitor.baseline_ready);
        if t0.is_none() && ready {
            t0 = Some(sim_t);
            println!("{sim_t:8.1}  baseline learnt: running the crack-growth scenario");
        }
        if let Some(t0) = t0 {
            while next < plan.actions.len() && sim_t >= t0 + plan.actions[next].at_s {
                let action = &plan.actions[next];
                for req in &action.requests {
                    let r = control_port::request(&node, &machine, *req, Duration::from_secs(10))?;
                    if r.ok == 0 {
                        bail!(
                            "the simulator rejected {} ({plan_file}): {}",
                            action.text,
                            r.error_text()
                        );
                    }
                    if req.kind != kind::SET_CRACK {
                        continue;
                    }
                    let q = req.depth_mm;
                    if onset.is_none() {
                        onset = Some(r.applies_from_sample);
                        score.set_onset_sample(r.applies_from_sample);
                    }
                    steps.push((r.applies_from_sample, q));
                    true_depth = q;
                    println!(
                        "{sim_t:8.1}  inject: crack depth {q:.2} mm (applies from sample {})",
                        r.applies_from_sample
                    );
                }
                next += 1;
            }
        }
        if let Some(d) = &d
            && points
                .last()
                .is_none_or(|p| p.t < (d.monitor.frames_processed * FRAME) as f64 / fs)
            && d.monitor.revolutions > 0
        {
            let i = &d.monitor.indicators;
            points.push(timeline::Point {
                t: (d.monitor.frames_processed * FRAME) as f64 / fs,
                state: d.monitor.state,
                z: [i.z_fast, i.z_slow, i.z_matched_fast, i.z_matched_slow],
                evidence: i.sequential,
                estimated_mm: i.estimated_depth_mm,
                range_mm: i.depth_range_mm,
            });
        }
        let ind = d.as_ref().map(|d| &d.monitor.indicators);
        last_est = ind.and_then(|i| i.estimated_depth_mm);
        final_state = d
            .as_ref()
            .map_or("?", |d| d.monitor.state.as_str())
            .to_string();
        let total = t0.unwrap_or(baseline_estimate_s) + end_s;
        if last_line.elapsed() >= Duration::from_millis(700) {
            last_line = Instant::now();
            let est = last_est.map_or("-".into(), |q| format!("{q:.2}"));
            // While NOT_OK, say why (building the reference, learning with its progress).
            let why = d
                .as_ref()
                .filter(|d| d.monitor.state == State::NotOk)
                .map_or(String::new(), |d| format!("  ({})", d.monitor.reason));
            println!(
                "{sim_t:8.1}  {true_depth:7.2}  {:<7} {:>10.4} {:>9.2} {:>10}  {}{why}",
                final_state,
                ind.map_or(f64::NAN, |i| i.tsa_residual_rms),
                ind.map_or(f64::NAN, |i| i.tsa_residual_kurtosis),
                est,
                bar(sim_t / total)
            );
            let _ = std::io::stdout().flush();
        }
        if t0.is_some_and(|t0| sim_t >= t0 + end_s) {
            break;
        }
        if t_wall.elapsed() > Duration::from_secs(900) {
            bail!("the demo did not finish within 15 minutes of wall time");
        }
    }
    drop(sim);
    drop(det);
    // Summary.
    let rev = |s: u64| onset.map(|o| (s.saturating_sub(o)) as f64 / fs);
    println!();
    println!(
        "summary (pace {}x, wall {:.0} s, alarm log {})",
        a.pace,
        t_wall.elapsed().as_secs_f64(),
        alarm_log.display()
    );
    println!(
        "  {:<28} {}",
        "crack onset",
        onset.map_or("-".into(), |o| format!(
            "sample {o} ({:.1} s simulated), {:.2} mm",
            o as f64 / fs,
            steps.first().map_or(f64::NAN, |s| s.1)
        ))
    );
    let first = [score.first_alarm, score.first_danger].map(|f| f.map(|(s, _)| s));
    let false_alarms = score.false_alarms;
    for (i, name) in ["first ALERT", "first DANGER"].iter().enumerate() {
        let v = first[i].map_or("not raised".into(), |s| {
            let dt = rev(s).unwrap_or(0.0);
            let (from, q) = steps.iter().rev().find(|st| st.0 <= s).copied().unwrap_or((0, 0.0));
            let since = (s - from) as f64 / fs;
            format!(
                "sample {s}: {dt:.2} s = {:.1} revolutions after onset; depth then {q:.2} mm, set {:.1} revolutions before",
                dt * f2,
                since * f2
            )
        });
        println!("  {name:<28} {v}");
    }
    println!("  {:<28} {false_alarms}", "false alarms (before onset)");
    println!(
        "  {:<28} {:.2} mm true, {} estimated",
        "final depth",
        true_depth,
        last_est.map_or("-".into(), |q| format!("{q:.2} mm"))
    );
    println!("  {:<28} {final_state}", "final detector state");
    let fig_dir = a.report.clone().unwrap_or(dir.clone());
    match write_timeline(&cfg, &baseline_file, &fig_dir, points, &steps, fs) {
        Ok(path) => println!("  {:<28} {}", "timeline figure", path.display()),
        Err(e) => eprintln!("gearctl: the timeline figure was not written: {e:#}"),
    }
    if let Some(w) = &web.web {
        use std::io::IsTerminal;
        if std::io::stdin().is_terminal() && !stop.load(Ordering::Relaxed) {
            println!("the live view stays up at {} until Ctrl-C", w.url());
            while !stop.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
    Ok(())
}

/// The demo's live view, stopped (and its iceoryx2 nodes dropped) however the demo
/// ends, before the demo's prefix is cleared.
struct WebGuard {
    web: Option<gearwatch::web::Web>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl Drop for WebGuard {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(w) = self.web.take() {
            w.join();
        }
    }
}

/// The run's detector timeline (states, statistics against the setpoints of the baseline
/// the detector saved, estimated against true depth) as `timeline.svg` in `dir`.
fn write_timeline(
    cfg: &Config,
    baseline_file: &std::path::Path,
    dir: &std::path::Path,
    points: Vec<timeline::Point>,
    steps: &[(u64, f64)],
    fs: f64,
) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    // The file holds one baseline per operating point the detector learnt: the one
    // for the demo's point carries the setpoints drawn.
    let (rpm, nm) = (cfg.operating.speed_rpm, cfg.operating.load_torque_nm);
    let setpoints = match gearwatch::daemon::baseline_store::load(baseline_file).and_then(|all| {
        all.for_point(rpm, nm, None, &cfg.detector)
            .map(|(b, _)| timeline::setpoints_sigma(b, &cfg.detector))
            .ok_or_else(|| {
                format!(
                    "none of its {} baselines is for {rpm} rpm, {nm} N·m",
                    all.len()
                )
            })
    }) {
        Ok(s) => s,
        Err(e) => {
            eprintln!(
                "gearctl: no setpoints on the figure ({}: {e})",
                baseline_file.display()
            );
            [f64::NAN; 4]
        }
    };
    let end_s = points.last().map_or(0.0, |p| p.t);
    let tl = timeline::Timeline {
        points,
        steps: steps.iter().map(|&(s, q)| (s as f64 / fs, q)).collect(),
        setpoints,
        danger_mm: cfg.detector.danger_depth_mm,
        end_s,
    };
    let fig = timeline::figure(
        &tl,
        "timeline",
        "gearctl demo: detector timeline of this run",
        "The live detector's decision statistics, state and depth estimate as the demo polled them, against the depths the demo injected.",
    )?;
    Ok(dir.join(fig.write_svg(dir)?))
}

//! `gearctl bench`: detector latency over shared memory against a Unix socket. For each
//! mode (busy: both processes pinned and spinning; event: the detector sleeping on the
//! frame event as in production) and each transport it starts a publisher process
//! (`gearctl bench-publisher`) and the real detector (`gearwatch-detect --stamps`),
//! waits until the detector monitors in steady state (reference built, baseline learnt
//! once and then loaded), sends the measured frames at a fixed interval and reads the
//! detector's per-frame stamps back over shared memory. `--payload-sweep` sends 1 KiB to
//! 4 MiB frames to a detector that only receives.

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use gearwatch::bench::publisher::{self, Progress, PublisherSettings, Transport};
use gearwatch::bench::replay::Replay;
use gearwatch::bench::stats::{TransportResult, summarise};
use gearwatch::config::Config;
use gearwatch::daemon::process::{self, ChildGuard};
use gearwatch::detect::State;
use gearwatch::ipc::detector::{self, DetectorRequest, DetectorStatus, kind};
use gearwatch::ipc::stamps::{FrameStamp, stamp_subscriber};
use gearwatch::ipc::{self};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    Event,
    Busy,
    Both,
}

/// Measure the detector's latency: shared memory against a Unix socket.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Measured frames per mode and transport.
    #[arg(long, default_value_t = 5000)]
    pub frames: u64,
    /// Samples per channel per frame.
    #[arg(long, default_value_t = 1024)]
    pub frame_samples: usize,
    /// Channels per frame.
    #[arg(long, default_value_t = 4)]
    pub channels: usize,
    /// Between two frames (µs).
    #[arg(long, default_value_t = 2000)]
    pub interval_us: u64,
    /// Which modes to run.
    #[arg(long, value_enum, default_value_t = ModeArg::Both)]
    pub mode: ModeArg,
    /// Also send 1 KiB..4 MiB frames (powers of 4) through both transports, receive only.
    #[arg(long)]
    pub payload_sweep: bool,
    /// Also measure frames through gearwatch-bridge and Zenoh on loopback to a detector
    /// reading them with --source zenoh (a remote detector's path); key `zenoh` per mode.
    #[arg(long)]
    pub zenoh: bool,
    /// Measure for this long per mode and transport instead of --frames (long runs
    /// report the median of each minute).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// CPUs of the publisher and the detector in busy mode.
    #[arg(long, num_args = 1, value_delimiter = ',', default_values_t = [0, 1])]
    pub cpus: Vec<usize>,
    /// Gearbox configuration (TOML); embedded when omitted.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Keep the logs here (default: a temporary directory, removed afterwards).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Print one JSON object and nothing else on stdout.
    #[arg(long)]
    pub json: bool,
    /// Instead of the latency runs: channels per core. One detector pinned to the
    /// detector's CPU watches this many machines (a rising list, e.g. 100,200,400),
    /// every machine's frames at the real-time rate; stops at the first count that
    /// loses a frame or judges 0.1 % of frames later than one frame period.
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    pub machines: Option<Vec<usize>>,
    /// Measured seconds per count of `--machines`.
    #[arg(long, default_value_t = 15.0)]
    pub step_seconds: f64,
    /// With `--machines`: judge one channel per machine (its measurement channel)
    /// instead of every channel of its frames.
    #[arg(long)]
    pub judge_one: bool,
}

/// `gearctl bench-publisher`: the publisher process (started by `gearctl bench`).
#[derive(Args, Debug)]
pub struct PublisherArgs {
    #[arg(long)]
    machine: String,
    /// Publish this many machines' frames in turn: `<machine>-0` … (see `machine_names`).
    #[arg(long, default_value_t = 1)]
    count: usize,
    /// Unix socket to send to (shared memory when omitted).
    #[arg(long)]
    socket: Option<PathBuf>,
    #[arg(long)]
    frame_samples: usize,
    #[arg(long)]
    channels: usize,
    #[arg(long)]
    interval_us: u64,
    #[arg(long)]
    frames: u64,
    #[arg(long)]
    busy: bool,
    #[arg(long)]
    cpu: Option<usize>,
    #[arg(long)]
    config: Option<PathBuf>,
}

/// The publisher process: "ready" once its frames are built, waits for "go" on stdin
/// while sending warm-up frames, then "measuring <first>" and "done <first> <sent>".
pub fn publisher(a: PublisherArgs) -> Result<()> {
    if let Some(cpu) = a.cpu {
        gearwatch::daemon::pin_to_cpu(cpu)?;
    }
    let cfg = Config::load(a.config.as_deref())?;
    let replay = Replay::new(&cfg, a.frame_samples, a.channels)?;
    let go = Arc::new(AtomicBool::new(false));
    let stop = gearwatch::daemon::Signals::install_stop()?;
    {
        let (go, stop) = (Arc::clone(&go), Arc::clone(&stop));
        std::thread::spawn(move || {
            for line in std::io::stdin().lock().lines() {
                match line.as_deref().map(str::trim) {
                    Ok("go") => go.store(true, Ordering::Relaxed),
                    Ok(_) => {}
                    Err(_) => break,
                }
            }
            // stdin closed: the bench is gone.
            stop.store(true, Ordering::Relaxed);
        });
    }
    let s = PublisherSettings {
        machines: machine_names(&a.machine, a.count),
        transport: a
            .socket
            .map_or(Transport::SharedMemory, Transport::UnixSocket),
        interval: Duration::from_micros(a.interval_us),
        busy: a.busy,
        frames: a.frames,
    };
    println!("ready");
    publisher::run(&replay, &s, &go, &stop, |p| match p {
        Progress::Measuring { first } => println!("measuring {first}"),
        Progress::Done { first, sent } => println!("done {first} {sent}"),
    })?;
    Ok(())
}

/// The machines of a run: `base` alone, or `base-0` … `base-(n−1)`.
pub(crate) fn machine_names(base: &str, n: usize) -> Vec<String> {
    if n <= 1 {
        vec![base.to_string()]
    } else {
        (0..n).map(|i| format!("{base}-{i}")).collect()
    }
}

/// Set by SIGINT/SIGTERM while `gearctl bench` runs.
static INTERRUPTED: std::sync::LazyLock<Arc<AtomicBool>> =
    std::sync::LazyLock::new(|| Arc::new(AtomicBool::new(false)));

pub(crate) fn check_interrupted() -> Result<()> {
    if INTERRUPTED.load(Ordering::Relaxed) {
        bail!("interrupted: the publisher and the detector were stopped");
    }
    Ok(())
}

/// How frames travel from the publisher to the detector in a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Via {
    /// iceoryx2 shared memory (production).
    Shm,
    /// A Unix stream socket.
    Uds,
    /// Shared memory to `gearwatch-bridge --forward-frames`, then Zenoh over loopback
    /// TCP to a detector with `--source zenoh` (a remote detector's path).
    Zenoh,
}

impl Via {
    pub(crate) fn key(self) -> &'static str {
        match self {
            Via::Shm => "shm",
            Via::Uds => "uds",
            Via::Zenoh => "zenoh",
        }
    }
}

/// One measured run: a mode, a transport, a frame shape.
pub(crate) struct Run<'a> {
    pub busy: bool,
    pub via: Via,
    pub frame_samples: usize,
    pub channels: usize,
    pub frames: u64,
    /// The detector only receives and stamps (payload sweep).
    pub transport_only: bool,
    /// The detector judges every channel of the gearbox (`--channel all`), not the
    /// measurement channel only.
    pub judge_all: bool,
    pub a: &'a BenchArgs,
}

/// What a run measured.
pub(crate) struct Measured {
    pub result: TransportResult,
    /// The detector's resident memory when measuring started and ended (KiB).
    pub rss_kib: [Option<u64>; 2],
}

/// The processes' surroundings, shared by the runs of one bench.
pub(crate) struct Env {
    pub(crate) bin: PathBuf,
    pub(crate) dir: PathBuf,
    pub(crate) baseline: PathBuf,
    pub(crate) node: iceoryx2::node::Node<iceoryx2::prelude::ipc::Service>,
    pub(crate) runs: u32,
}

/// Starts the detector and the publisher, waits for steady state, measures, stops both.
pub(crate) fn run_one(env: &mut Env, r: &Run) -> Result<Measured> {
    env.runs += 1;
    let machine = format!("bench{}", env.runs);
    let tag = format!(
        "{}-{}-{}",
        env.runs,
        if r.busy { "busy" } else { "event" },
        r.via.key()
    );
    let socket = env.dir.join(format!("frames-{}.sock", env.runs));
    // Subscribed before the detector starts, so no stamp is missed.
    let stamps = stamp_subscriber(&env.node, &machine)?;
    let log =
        |name: String| -> Result<Stdio> { Ok(std::fs::File::create(env.dir.join(name))?.into()) };
    let mut det = Command::new(env.bin.join("gearwatch-detect"));
    det.arg("--stamps");
    if r.via != Via::Zenoh {
        det.args(["--machine", &machine]);
    }
    det.arg("--baseline").arg(&env.baseline);
    if let Some(c) = &r.a.config {
        det.arg("--config").arg(c);
    }
    if r.busy {
        det.args(["--busy-poll", "--cpu", &r.a.cpus[1].to_string()]);
    }
    // With Zenoh: a bridge forwards the publisher's shared-memory frames, the detector
    // reads them from Zenoh as on another host.
    let mut _bridge = None;
    let remote = format!("bench/benchhost/{machine}");
    match r.via {
        Via::Shm => {}
        Via::Uds => {
            det.arg("--frames-from-socket").arg(&socket);
        }
        Via::Zenoh => {
            let port = std::net::TcpListener::bind("127.0.0.1:0")?
                .local_addr()?
                .port();
            let ep = format!("tcp/127.0.0.1:{port}");
            let b = Command::new(env.bin.join("gearwatch-bridge"))
                .args(["--site", "bench", "--host", "benchhost", "--listen", &ep])
                .args(["--forward-frames", &machine])
                .stdout(Stdio::null())
                .stderr(log(format!("bridge-{tag}.log"))?)
                .spawn()
                .context("starting gearwatch-bridge")?;
            _bridge = Some(ChildGuard::new(b, "gearwatch-bridge"));
            det.args(["--source", "zenoh", "--machine", &remote, "--connect", &ep]);
        }
    }
    if r.transport_only {
        det.arg("--transport-only");
    }
    if r.judge_all {
        det.args(["--channel", "all"]);
    }
    let mut det = ChildGuard::new(
        det.stdout(Stdio::null())
            .stderr(log(format!("detector-{tag}.log"))?)
            .spawn()
            .context("starting gearwatch-detect")?,
        "gearwatch-detect",
    );
    let mut publ = Command::new(env.bin.join("gearctl"));
    publ.args(["bench-publisher", "--machine", &machine]);
    publ.args(["--frame-samples", &r.frame_samples.to_string()]);
    publ.args(["--channels", &r.channels.to_string()]);
    publ.args(["--interval-us", &r.a.interval_us.to_string()]);
    publ.args(["--frames", &r.frames.to_string()]);
    if let Some(c) = &r.a.config {
        publ.arg("--config").arg(c);
    }
    if r.busy {
        publ.args(["--busy", "--cpu", &r.a.cpus[0].to_string()]);
    }
    if r.via == Via::Uds {
        publ.arg("--socket").arg(&socket);
    }
    let mut publ = ChildGuard::new(
        publ.stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(log(format!("publisher-{tag}.log"))?)
            .spawn()
            .context("starting gearctl bench-publisher")?,
        "gearctl bench-publisher",
    );
    let lines = lines_of(&mut publ)?;
    let mut stdin = publ.child.stdin.take().context("publisher stdin")?;
    let publ_log = env.dir.join(format!("publisher-{tag}.log"));
    expect_line(
        &lines,
        "ready",
        Duration::from_secs(120),
        "the publisher",
        &publ_log,
    )?;
    if !r.transport_only {
        wait_steady(&env.node, &machine, &mut det, Duration::from_secs(300))?;
    }
    let mut all: Vec<FrameStamp> = Vec::with_capacity(r.frames as usize + 64);
    drain(&stamps, &mut Vec::new())?;
    writeln!(stdin, "go").context("telling the publisher to measure")?;
    let rss0 = process::rss_kib(det.id());
    let first = expect_line(
        &lines,
        "measuring",
        Duration::from_secs(10),
        "the publisher",
        &publ_log,
    )?
    .split_whitespace()
    .nth(1)
    .and_then(|v| v.parse::<u64>().ok())
    .context("publisher: bad 'measuring' line")?;
    let expected = Duration::from_micros(r.a.interval_us) * (r.frames as u32 + 8);
    let deadline = Instant::now() + expected * 3 + Duration::from_secs(30);
    let sent = loop {
        check_interrupted()?;
        drain(&stamps, &mut all)?;
        match lines.recv_timeout(Duration::from_millis(250)) {
            Ok(l) if l.starts_with("done") => {
                break l
                    .split_whitespace()
                    .nth(2)
                    .and_then(|v| v.parse::<u64>().ok())
                    .context("publisher: bad 'done' line")?;
            }
            Ok(_) | Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                bail!(
                    "the publisher ended early: see {}",
                    env.dir.join(format!("publisher-{tag}.log")).display()
                )
            }
        }
        if Instant::now() > deadline {
            bail!("the run did not finish within {:?}", deadline.elapsed());
        }
    };
    std::thread::sleep(Duration::from_millis(300));
    drain(&stamps, &mut all)?;
    let rss1 = process::rss_kib(det.id());
    drop(stdin);
    drop(publ);
    drop(det);
    Ok(Measured {
        result: summarise(&all, first, sent),
        rss_kib: [rss0, rss1],
    })
}

/// A child's stdout (piped) as a channel of lines.
pub(crate) fn lines_of(p: &mut ChildGuard) -> Result<mpsc::Receiver<String>> {
    let out = p.child.stdout.take().context("child stdout")?;
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    Ok(rx)
}

/// The first line of a child (`who`, logging to `log`) that starts with `word`, within
/// `within`; an interrupt or the child's end stops the wait.
pub(crate) fn expect_line(
    rx: &mpsc::Receiver<String>,
    word: &str,
    within: Duration,
    who: &str,
    log: &Path,
) -> Result<String> {
    let t = Instant::now();
    while t.elapsed() < within {
        check_interrupted()?;
        let slice = within
            .saturating_sub(t.elapsed())
            .min(Duration::from_millis(200));
        match rx.recv_timeout(slice) {
            Ok(l) if l.starts_with(word) => return Ok(l),
            Ok(_) | Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    bail!(
        "{who} did not say {word:?} within {within:?}: see {}",
        log.display()
    )
}

/// Waits until the detector has its reference and baseline and judges (state not NOT_OK).
fn wait_steady(
    node: &iceoryx2::node::Node<iceoryx2::prelude::ipc::Service>,
    machine: &str,
    det: &mut ChildGuard,
    within: Duration,
) -> Result<()> {
    let t = Instant::now();
    let req = DetectorRequest {
        kind: kind::STATUS,
        ..Default::default()
    };
    while t.elapsed() < within {
        std::thread::sleep(Duration::from_millis(200));
        check_interrupted()?;
        if let Ok(Some(status)) = det.child.try_wait() {
            bail!("the detector exited ({status}) before reaching steady state");
        }
        let Ok(m) = detector::request(node, machine, req, Duration::from_secs(5)) else {
            continue;
        };
        if let Ok(s) = m.parse::<DetectorStatus>()
            && s.monitor.baseline_ready
            && s.monitor.state != State::NotOk
        {
            return Ok(());
        }
    }
    bail!("the detector did not reach steady state within {within:?}")
}

fn drain(
    sub: &iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, FrameStamp, ()>,
    out: &mut Vec<FrameStamp>,
) -> Result<()> {
    while let Some(s) = sub.receive().context("reading stamps")? {
        out.push(*s.payload());
    }
    Ok(())
}

/// What a bench run measures in: the environment, the frames per run, and the run's
/// directory with whether it is a temporary one (removed after a successful run).
pub struct Prepared {
    pub env: Env,
    pub frames: u64,
    pub dir: PathBuf,
    pub temp: bool,
}

/// Checks the arguments and sets up the run's prefix, directory and node; starts nothing.
pub fn prepare(a: &BenchArgs) -> Result<Prepared> {
    anyhow::ensure!(a.frames > 0, "--frames must be > 0");
    anyhow::ensure!(a.interval_us > 0, "--interval-us must be > 0");
    anyhow::ensure!(
        a.cpus.len() == 2 && a.cpus[0] != a.cpus[1],
        "--cpus: two different CPUs, e.g. 0,1"
    );
    if let Some(s) = a.seconds {
        anyhow::ensure!(s.is_finite() && s > 0.0, "--seconds {s}: must be > 0");
    }
    let frames = a
        .seconds
        .map_or(a.frames, |s| (s * 1e6 / a.interval_us as f64).ceil() as u64);
    // Checked here, so a bad shape is refused before any process starts.
    Replay::new(
        &Config::load(a.config.as_deref())?,
        a.frame_samples,
        a.channels,
    )?;
    // Its own iceoryx2 resources, under the caller's prefix if one is set.
    let prefix = format!(
        "{}gwbench{}_",
        ipc::prefix().unwrap_or_default(),
        std::process::id()
    );
    // SAFETY: set before this process starts any thread.
    unsafe { std::env::set_var(ipc::PREFIX_ENV, &prefix) };
    ipc::set_prefix(Some(&prefix), "the bench's prefix")?;
    let (dir, temp) = match &a.dir {
        Some(d) => (d.clone(), false),
        None => (
            std::env::temp_dir().join(format!("gearwatch-bench-{}", std::process::id())),
            true,
        ),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    // SIGINT/SIGTERM end the runs cleanly: the children are stopped, not orphaned.
    gearwatch::daemon::Signals::stop_on_signals(&INTERRUPTED)?;
    let bin = std::env::current_exe()?
        .parent()
        .map(PathBuf::from)
        .unwrap_or_default();
    if !bin.join("gearwatch-detect").exists() {
        bail!(
            "gearwatch-detect not found next to gearctl: build all binaries (cargo build --release)"
        );
    }
    let env = Env {
        bin,
        baseline: dir.join("baseline.json"),
        node: ipc::node(&format!("gearctl-bench-{}", std::process::id()))?,
        dir: dir.clone(),
        runs: 0,
    };
    Ok(Prepared {
        env,
        frames,
        dir,
        temp,
    })
}

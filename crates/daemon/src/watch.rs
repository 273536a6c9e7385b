//! One machine's loop in the detector daemon: frames → [`Monitor`] → alarm log and alarm
//! service; status and acknowledgement requests; healthy references built on a
//! [`Worker`] while frames keep being read (the state reads NOT_OK meanwhile); the
//! baselines of the operating points learnt ([`Baselines`]), loaded from and saved to
//! `--baseline`; SIGHUP's new settings. Frames come
//! from shared memory (production) or, for `gearctl bench`'s comparison, a Unix socket;
//! with `--stamps` every frame's receive and finish instants go out on the stamps
//! service.

use super::detect_ports::{DetectPorts, Unpublished, watched_services};
use super::frame_path::FramePath;
pub use super::frame_path::channel_index;
use super::logs::Logs;
use super::worker::{Worker, take_finished};
use super::{DaemonError, error_chain};
use gearwatch_config::Config;
use gearwatch_detect::baselines::{Baselines, Origin};
use gearwatch_detect::cross_load;
use gearwatch_detect::predicted::{PredictedState, Prediction, prediction_for};
use gearwatch_detect::reference::{Reference, reference_for};
use gearwatch_detect::{Event, Monitor};
#[cfg(feature = "zenoh")]
use gearwatch_fleet::frames::ZenohFrameSource;
use gearwatch_ipc::FrameHeader;
use gearwatch_ipc::detector::{
    BaselineCheck, BaselineOrigin, DetectorStatus, ErrorReply, JsonMessage, kind,
};
use gearwatch_ipc::health::ServiceWatch;
use gearwatch_ipc::source::FrameSource;
use gearwatch_ipc::subscribe::{FrameSubscriber, Wake};
use gearwatch_ipc::trend::TrendRecord;
use gearwatch_ipc::uds::UdsFrameSource;
use gearwatch_model::rotor::SimError;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::ipc as ioxipc;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// The frame transport a detector reads.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum FrameInput {
    /// iceoryx2 shared memory, `gearwatch/<m>/accel` (production).
    #[default]
    SharedMemory,
    /// A Unix stream socket the detector listens on (the benchmark's comparison path;
    /// one machine only).
    UnixSocket(PathBuf),
    /// Zenoh: another host's machine, forwarded by its bridge (`--forward-frames`); the
    /// session from the config's `[fleet]` section. One machine only. Built with the
    /// `zenoh` feature only, so that a detector without it links no Zenoh.
    #[cfg(feature = "zenoh")]
    Zenoh(gearwatch_fleet::MachineKey),
}

/// What a machine's loop is started with besides its config.
#[derive(Debug, Clone, Default)]
pub struct LoopOptions {
    pub busy_poll: bool,
    pub input: FrameInput,
    pub stamps: bool,
    pub transport_only: bool,
    /// This loop's index among the machines its process watches, and their number (0
    /// is taken as 1): the service checks' interval and offset
    /// ([`gearwatch_ipc::health::check_every`]).
    pub machine_index: usize,
    pub machines: usize,
}

/// One machine's loop.
pub struct Watch {
    machine: String,
    cfg: Config,
    path: FramePath,
    input: FrameInput,
    /// Boxed: the monitor's loop does not know (or care) which transport it reads.
    /// `None` while shared-memory services are being recreated.
    source: Option<Box<dyn FrameSource>>,
    /// Frames lost by sources replaced since the start (the status counts them all).
    lost_before: u64,
    /// Frame sources opened so far (the first one included): tells a reopened
    /// source's wake-up descriptor from the old one ([`Watch::wake`]).
    opened: u64,
    /// `None` while the services are being recreated ([`gearwatch_ipc::health`]).
    ports: Option<DetectPorts>,
    services: ServiceWatch,
    stamps: bool,
    /// Alarm messages the alarm service could not take yet.
    unpublished: Unpublished,
    logs: Logs,
    busy_poll: bool,
    /// The reference being built, and for which operating point.
    builder: Option<Worker<Built, SimError>>,
    building: Option<(f64, f64)>,
    baseline_path: Option<PathBuf>,
    /// Every baseline this machine has: from the file, and learnt since.
    baselines: Baselines,
    /// The monitor is learning a baseline the library does not have yet.
    unsaved: bool,
    /// Where the baseline in use came from (the status's `baseline_origin`).
    baseline_origin: Option<(BaselineOrigin, String)>,
    /// When the baseline in use was learnt (the status's `baseline_learnt_unix_s`).
    baseline_learnt: Option<f64>,
    /// What the two-load check of the baselines found (the status's `baseline_check`).
    baseline_check: Option<(BaselineCheck, String)>,
    /// That check found a crack's signature (kept for the process's life).
    baseline_suspect: bool,
}

/// What the reference builder hands over: the reference, and the template predicted at
/// its point when no stored baseline serves it.
type Built = (Arc<Reference>, Option<Prediction>);

/// The frame source `input` names; shared memory through `node`.
fn open_source(
    input: &FrameInput,
    node: &iceoryx2::node::Node<ioxipc::Service>,
    machine: &str,
    cfg: &Config,
) -> Result<Box<dyn FrameSource>, DaemonError> {
    // Only the Zenoh input reads the config (its `[fleet]` section).
    #[cfg(not(feature = "zenoh"))]
    let _ = cfg;
    Ok(match input {
        FrameInput::SharedMemory => Box::new(FrameSubscriber::new(node, machine)?),
        FrameInput::UnixSocket(p) => Box::new(UdsFrameSource::bind(p)?),
        #[cfg(feature = "zenoh")]
        FrameInput::Zenoh(key) => Box::new(ZenohFrameSource::open(&cfg.fleet, key)?),
    })
}

impl Watch {
    /// Opens the machine's services (the detector's server fails if another detector
    /// serves this machine) and the logs; loads the baseline file if there is one.
    pub fn new(
        machine: &str,
        cfg: Config,
        logs: Logs,
        baseline_path: Option<PathBuf>,
        opts: LoopOptions,
    ) -> Result<Self, DaemonError> {
        let channel = channel_index(&cfg)?;
        let ports = DetectPorts::open(machine, opts.stamps)?;
        let source = open_source(&opts.input, &ports.node, machine, &cfg)?;
        let baselines = match baseline_path.as_deref().filter(|p| p.exists()) {
            None => Baselines::default(),
            Some(p) => match crate::baseline_store::load(p) {
                Ok(b) => {
                    tracing::info!(
                        machine,
                        "baselines loaded from {} for (rpm, N·m) {:?}",
                        p.display(),
                        b.points()
                    );
                    b
                }
                Err(e) => {
                    tracing::warn!(machine, "baseline file {} not loaded: {e}", p.display());
                    Baselines::default()
                }
            },
        };
        let mut path = FramePath::new(
            Monitor::new(machine, cfg.detector.clone()).with_clock(gearwatch_ipc::wall_clock),
            channel,
            [cfg.gears.driving.teeth, cfg.gears.driven.teeth],
        );
        path.transport_only = opts.transport_only;
        path.monitor.keep_summaries();
        let shm = opts.input == FrameInput::SharedMemory;
        Ok(Self {
            machine: machine.into(),
            path,
            cfg,
            source: Some(source),
            lost_before: 0,
            opened: 1,
            services: {
                let n = opts.machines.max(1);
                let every = gearwatch_ipc::health::check_every(n);
                let first = every.mul_f64((opts.machine_index % n + 1) as f64 / n as f64);
                ServiceWatch::staggered(watched_services(machine, opts.stamps, shm), every, first)
            },
            ports: Some(ports),
            stamps: opts.stamps,
            input: opts.input,
            unpublished: Unpublished::default(),
            logs,
            busy_poll: opts.busy_poll,
            builder: None,
            building: None,
            baseline_path,
            baselines,
            unsaved: false,
            baseline_origin: None,
            baseline_learnt: None,
            baseline_check: None,
            baseline_suspect: false,
        })
    }

    /// One turn of the loop: frames (or a deadline), references, baseline, requests,
    /// events. Returns an error only for a failure of the frame service itself.
    pub fn turn(&mut self) -> Result<(), DaemonError> {
        self.turn_with(false)
    }

    /// A turn that does not wait: the frames already there (after [`Watch::wake`]'s
    /// descriptor turned readable, or on a loop's periodic sweep), then the rest of a
    /// turn. For a loop that serves many machines on one thread.
    pub fn turn_ready(&mut self) -> Result<(), DaemonError> {
        self.turn_with(true)
    }

    /// The descriptor that turns readable when this machine's frames arrive, and how
    /// many times the frame source has been opened (a reopened source has a new
    /// descriptor, possibly with the old number); `None` while there is no source or
    /// the source cannot be waited on that way.
    pub fn wake(&self) -> Option<(i32, u64)> {
        let fd = self.source.as_ref()?.wake_fd()?;
        Some((fd, self.opened))
    }

    fn turn_with(&mut self, ready: bool) -> Result<(), DaemonError> {
        if self.frames(ready)? == Wake::Interrupted {
            return Ok(());
        }
        let now = self.path.now();
        self.path.monitor.tick(now, &mut self.path.events);
        self.references();
        self.save_baseline();
        if self.services.due() {
            self.check_services();
            if let Some(n) = self.logs.retry() {
                tracing::warn!(machine = %self.machine, "the alarm log can be written again: {n} kept lines written");
            }
        }
        self.serve_requests();
        // Late subscribers (`gearctl alarms`) get the history when connections update.
        if let Some(p) = &self.ports {
            let _ = p.alarms.update_connections();
        }
        self.publish_events();
        Ok(())
    }

    /// Every few seconds: are the services still there? When one was removed
    /// underneath (its files deleted from /dev/shm) or recreated by the simulator,
    /// drop every port (and a shared-memory frame source) and open them again; the
    /// state reads NOT_OK meanwhile, and alarm messages wait for the alarm service.
    fn check_services(&mut self) {
        let Self {
            machine,
            ports,
            services,
            source,
            input,
            cfg,
            stamps,
            lost_before,
            path,
            opened,
            ..
        } = self;
        // Both steps touch the frame source: a shared-memory one is dropped with the
        // ports and opened again after them.
        let source = std::cell::RefCell::new(source);
        let reopened = services.keep(
            machine,
            ports,
            |p| &p.node,
            |_| {
                if *input == FrameInput::SharedMemory
                    && let Some(s) = source.borrow_mut().take()
                {
                    *lost_before += s.lost();
                }
                path.monitor.set_services_lost(true, &mut path.events);
            },
            || {
                let p = DetectPorts::open(machine, *stamps)?;
                let mut src = source.borrow_mut();
                if src.is_none() {
                    **src = Some(open_source(input, &p.node, machine, cfg)?);
                    *opened += 1;
                }
                Ok::<_, DaemonError>(p)
            },
        );
        if reopened {
            tracing::warn!(
                machine = %self.machine, unpublished_alarms = self.unpublished.len(),
                "iceoryx2 services recreated; monitoring again"
            );
            self.path
                .monitor
                .set_services_lost(false, &mut self.path.events);
        }
    }

    /// Waits for frames (100 ms deadline; none with busy polling; not at all when
    /// `ready`) and processes them.
    fn frames(&mut self, ready: bool) -> Result<Wake, DaemonError> {
        let deadline = if self.busy_poll {
            Duration::ZERO
        } else {
            Duration::from_millis(100)
        };
        let (Some(source), Some(ports)) = (self.source.as_mut(), self.ports.as_ref()) else {
            // Services being recreated: nothing to read; wait as a deadline would
            // (a loop of many machines does not: the others' frames go on).
            if !ready {
                std::thread::sleep(deadline.max(Duration::from_millis(20)));
            }
            return Ok(Wake::Silent);
        };
        let path = &mut self.path;
        let (stamps, trend) = (&ports.stamps, &ports.trend);
        let mut handle = |h: &FrameHeader, p: &[f32], at: u64| {
            let st = path.on_frame(h, p, at);
            let (seq, op) = path.monitor.latest_frame();
            path.monitor.drain_summaries(|s| {
                // A reader that fell behind loses the oldest records (safe overflow),
                // never the detector's turn.
                let _ = trend.send_copy(TrendRecord::of(
                    s.revolution,
                    seq,
                    s.state,
                    op,
                    &s.indicators,
                ));
            });
            if let Some(p) = stamps {
                // A bench that stopped reading loses stamps, never the detector's turn.
                let _ = p.send_copy(st);
            }
        };
        Ok(if ready {
            source.take_ready(&mut handle)?
        } else {
            source.wait(deadline, &mut handle)?
        })
    }

    /// Starts the reference the monitor wants; hands a finished one over. A monitor
    /// that moved on to another operating point meanwhile ignores the old one.
    fn references(&mut self) {
        if let Some(point) = self.path.monitor.wanted_reference()
            && self.building != Some(point)
            && self.builder.is_none()
        {
            // At a stored baseline's own point if one serves (see `Baselines`); else,
            // for the model judge, the template predicted here from the nearest stored
            // one (`detect::predicted`), so that the point is judged after a few cycles
            // instead of a whole learning.
            let served = self
                .baselines
                .for_point(point.0, point.1, None, &self.cfg.detector)
                .map(|(b, _)| (b.speed_rpm, b.load_nm));
            let at = served.unwrap_or(point);
            let source = (served.is_none()
                && self.cfg.detector.judge_unseen_points
                && self.cfg.detector.method == gearwatch_detect::Method::Model)
                .then(|| self.baselines.nearest(point.0, point.1).cloned())
                .flatten();
            match &source {
                Some(b) => {
                    tracing::info!(machine = %self.machine, speed_rpm = at.0, load_nm = at.1, "building the healthy reference, and the template predicted here from the baseline at {} rpm, {} N·m", b.speed_rpm, b.load_nm)
                }
                None => {
                    tracing::info!(machine = %self.machine, speed_rpm = at.0, load_nm = at.1, "building the healthy reference")
                }
            }
            let (gb, dc, ch) = (
                self.cfg.gearbox(),
                self.cfg.detector.clone(),
                self.path.last_channel,
            );
            let build = move || {
                let r = reference_for(&gb, &dc, at, ch)?;
                let p = match &source {
                    Some(b) => prediction_for(&gb, b, at, ch, r.bins)?,
                    None => None,
                };
                Ok((r, p))
            };
            match Worker::spawn("reference", build) {
                Ok(w) => (self.builder, self.building) = (Some(w), Some(point)),
                Err(e) => {
                    tracing::error!(machine = %self.machine, "cannot start the reference builder: {e}")
                }
            }
        }
        match take_finished(&mut self.builder) {
            None => {}
            Some(Ok((r, prediction))) => {
                self.building = None;
                // Stored baselines are the model judge's; the classic one learns its own.
                let given = (self.cfg.detector.method == gearwatch_detect::Method::Model)
                    .then(|| {
                        self.baselines.for_point(
                            r.speed_rpm,
                            r.load_nm,
                            Some(r.bins),
                            &self.cfg.detector,
                        )
                    })
                    .flatten()
                    .map(|(b, o)| (b.clone(), o));
                let origin = given.as_ref().map(|g| g.1);
                let learnt = given.as_ref().and_then(|g| g.0.learnt_unix_s);
                let point = (r.speed_rpm, r.load_nm);
                match prediction.filter(|_| given.is_none()) {
                    Some(p) => {
                        let from = p.from;
                        if self.path.monitor.set_reference_predicted(r, p) {
                            self.baseline_learnt = None;
                            self.unsaved = true;
                            tracing::info!(machine = %self.machine, "no stored baseline serves {} rpm, {} N·m: judging with the template predicted from the one at {} rpm, {} N·m after a few cycles, learning this point's meanwhile", point.0, point.1, from.0, from.1);
                            self.baseline_origin = Some((
                                BaselineOrigin::Predicted,
                                format!(
                                    "predicted from the baseline at {:.0} rpm, {:.1} N·m; this point's being learnt",
                                    from.0, from.1
                                ),
                            ));
                            self.check_cross_load();
                        }
                    }
                    None => {
                        if self.path.monitor.set_reference(r, given.map(|g| g.0)) {
                            self.baseline_learnt = learnt;
                            self.note_baseline_origin(origin, point);
                            self.check_cross_load();
                        }
                    }
                }
            }
            Some(Err(e)) => {
                // Not retried at once: the same inputs would fail the same way. A new
                // operating point (or a restart) tries again.
                tracing::error!(machine = %self.machine, "healthy reference failed: {}", error_chain(&e));
            }
        }
    }

    /// After a reference is handed over: says whether a stored baseline serves (no
    /// relearning from a gear that may be cracked by now) or why none does.
    fn note_baseline_origin(&mut self, origin: Option<Origin>, (rpm, nm): (f64, f64)) {
        let file = self.baseline_path.as_ref().map(|p| p.display().to_string());
        self.unsaved = origin.is_none();
        if self.cfg.detector.method != gearwatch_detect::Method::Model {
            let m = self.cfg.detector.method;
            tracing::info!(machine = %self.machine, "{m} method: learning its own baseline at {rpm} rpm, {nm} N·m (stored baselines are the model method's)");
            self.baseline_origin = Some((
                BaselineOrigin::LearningClassic,
                format!("learning ({m} method: learns at every operating point)"),
            ));
            return;
        }
        match (origin, &file) {
            (Some(Origin::File), Some(p)) => {
                tracing::info!(machine = %self.machine, "baseline restored from {p} ({rpm} rpm, {nm} N·m): judging at once, not relearning");
                self.baseline_origin =
                    Some((BaselineOrigin::LoadedFromFile, format!("loaded from {p}")));
            }
            (Some(_), _) => {
                tracing::info!(machine = %self.machine, "baseline learnt earlier in this run restored ({rpm} rpm, {nm} N·m): judging at once, not relearning");
                let text = match &file {
                    Some(p) => format!("learnt this run, saved to {p}"),
                    None => "learnt this run".into(),
                };
                self.baseline_origin = Some((BaselineOrigin::LearntThisRun, text));
            }
            (None, _) if self.baselines.is_empty() => self.baseline_origin = None,
            (None, _) => {
                let n = self.baselines.len();
                let whose = file
                    .as_ref()
                    .map_or(String::new(), |p| format!(" (in {p})"));
                tracing::warn!(machine = %self.machine, "none of the {n} stored baselines{whose} is for {rpm} rpm, {nm} N·m; learning one");
                self.baseline_origin = Some((
                    BaselineOrigin::Learning,
                    format!(
                        "learning: none of the {n} stored baselines{whose} is for this operating point"
                    ),
                ));
            }
        }
    }

    /// Compares the stored baselines of different loads at this speed for a crack
    /// learnt as healthy (`detect::cross_load`), with the crack signature of the
    /// reference in use. Evidence found stays for the process's life (it concerns the
    /// gear, not the operating point); a restart with the same `--baseline` file finds
    /// it again once it runs at that speed.
    fn check_cross_load(&mut self) {
        let Some(r) = self.path.monitor.reference().cloned() else {
            return;
        };
        let found = (self.baselines.len() >= 2)
            .then(|| self.baselines.cross_load(&r))
            .flatten();
        let Some(e) = found else {
            if !self.baseline_suspect {
                self.baseline_check = Some((
                    BaselineCheck::NotChecked,
                    format!(
                        "not checked at {:.0} rpm: no two baselines of this speed with loads at least {:.0} % apart, so a crack present while learning cannot be excluded yet",
                        r.speed_rpm,
                        cross_load::MIN_LOAD_STEP * 100.0
                    ),
                ));
            }
            return;
        };
        tracing::info!(machine = %self.machine, loads_nm = ?e.loads_nm, z = e.z, "baselines of two loads compared");
        let [a, b] = e.loads_nm;
        if e.suspect() {
            self.baseline_suspect = true;
            self.baseline_check = Some((
                BaselineCheck::CrackSignature,
                format!(
                    "crack signature between the baselines at {a:.1} and {b:.1} N·m (z {:.1}, suspect from {})",
                    e.z,
                    cross_load::SUSPECT_Z
                ),
            ));
            self.path
                .monitor
                .set_suspect_baseline(Some(e), &mut self.path.events);
        } else if !self.baseline_suspect {
            self.baseline_check = Some((
                BaselineCheck::Agree,
                format!(
                    "the baselines at {a:.1} and {b:.1} N·m agree (z {:.1}, suspect from {})",
                    e.z,
                    cross_load::SUSPECT_Z
                ),
            ));
        }
    }

    /// Keeps a newly learnt baseline beside the others, and writes them all to
    /// `--baseline` if given.
    fn save_baseline(&mut self) {
        if !self.unsaved {
            return;
        }
        let Some(b) = self.path.monitor.baseline() else {
            return;
        };
        self.unsaved = false;
        let mut b = b.clone();
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        b.learnt_unix_s = Some(now);
        self.baseline_learnt = Some(now);
        self.baselines.insert(b, &self.cfg.detector);
        self.baseline_origin = Some((BaselineOrigin::LearntThisRun, "learnt this run".into()));
        self.check_cross_load();
        let Some(p) = &self.baseline_path else {
            return;
        };
        match crate::baseline_store::save(&self.baselines, p) {
            Ok(()) => {
                tracing::info!(machine = %self.machine, "baseline saved to {} (operating points {:?})", p.display(), self.baselines.points());
                self.baseline_origin = Some((
                    BaselineOrigin::LearntThisRun,
                    format!("learnt this run, saved to {}", p.display()),
                ));
            }
            Err(e) => {
                tracing::error!(machine = %self.machine, "saving the baseline to {}: {e}", p.display())
            }
        }
    }

    /// The daemon's status reply.
    pub fn status(&self) -> DetectorStatus {
        DetectorStatus {
            monitor: self.path.monitor.status(),
            processing_latency_us: self.path.latency,
            frames_lost: self.lost_before + self.source.as_ref().map_or(0, |s| s.lost()),
            frames_rejected: self.path.rejected,
            frame_to_decision_us: self.path.frame_to_decision_us,
            baseline_origin: self.baseline_origin.as_ref().map(|o| {
                match self.path.monitor.predicted() {
                    Some(PredictedState::Refused(why)) => format!("{}; {why}", o.1),
                    Some(PredictedState::Calibrating { seen, target }) => {
                        format!("{} (calibrating: {seen} of {target} revolutions)", o.1)
                    }
                    _ => o.1.clone(),
                }
            }),
            baseline_origin_code: self.baseline_origin.as_ref().map(|o| o.0),
            baseline_check: self.baseline_check.as_ref().map(|c| c.1.clone()),
            baseline_check_code: self.baseline_check.as_ref().map(|c| c.0),
            alarm_log_error: self.logs.alarm_trouble().0.map(str::to_string),
            alarm_lines_unwritten: self.logs.alarm_trouble().1 as u64,
            baseline_learnt_unix_s: self.baseline_learnt,
        }
    }

    /// Answers status and acknowledgement requests.
    fn serve_requests(&mut self) {
        let Some(ports) = self.ports.take() else {
            return;
        };
        self.answer(&ports);
        self.ports = Some(ports);
    }

    fn answer(&mut self, ports: &DetectPorts) {
        loop {
            let req = match ports.server.receive() {
                Ok(Some(r)) => r,
                Ok(None) => return,
                Err(e) => {
                    tracing::error!(machine = %self.machine, "detector request receive failed: {e}");
                    return;
                }
            };
            let reply = match req.payload().kind {
                kind::STATUS => JsonMessage::of(true, &self.status()),
                kind::ACK => {
                    self.path.monitor.acknowledge(&mut self.path.events);
                    JsonMessage::of(true, &self.status())
                }
                k => JsonMessage::of(
                    false,
                    &ErrorReply {
                        error: format!("kind = {k}: unknown request (0 status, 1 acknowledge)"),
                    },
                ),
            };
            let reply = reply.unwrap_or_else(|e| {
                tracing::error!(machine = %self.machine, "status reply: {e}");
                let error = format!("the status does not fit in a reply: {e}");
                // cannot fail: the error text is a few hundred bytes, far below JSON_BYTES.
                JsonMessage::of(false, &ErrorReply { error }).unwrap_or_default()
            });
            let _ = req.send_copy(reply);
        }
    }

    /// Writes the monitor's events: alarm lines to the log (synced) then the alarm
    /// service (kept in order while the service is being recreated); trend lines to
    /// the trend log.
    fn publish_events(&mut self) {
        self.write_events();
        if let Some(p) = &self.ports {
            self.unpublished.flush(&p.alarms);
        }
    }

    fn write_events(&mut self) {
        for e in self.path.events.drain(..) {
            match e {
                Event::Change(c) => {
                    let line = match serde_json::to_string(&c) {
                        Ok(l) => l,
                        Err(err) => {
                            tracing::error!(machine = %self.machine, "alarm line not serialised: {err}");
                            continue;
                        }
                    };
                    if let Some(why) = self.logs.alarm_line(&line) {
                        tracing::error!(machine = %self.machine, "{why}; keeping the alarm lines in memory (and publishing them) until it can be written");
                    }
                    match JsonMessage::new(true, &line) {
                        Ok(m) => self.unpublished.push(m),
                        Err(err) => {
                            tracing::error!(machine = %self.machine, "alarm not published: {err}")
                        }
                    }
                }
                Event::Trend(t) => match serde_json::to_string(&t) {
                    Ok(line) => {
                        if let Some(why) = self.logs.trend_line(&line) {
                            tracing::error!(machine = %self.machine, "{why}; trend lines are dropped until it can be written");
                        }
                    }
                    Err(err) => {
                        tracing::error!(machine = %self.machine, "trend line not serialised: {err}")
                    }
                },
            }
        }
    }

    /// SIGHUP: new detector settings (a bad channel name is refused, the old settings
    /// kept) and the logs reopened.
    pub fn reload(&mut self, cfg: Config) {
        match channel_index(&cfg) {
            Ok(ch) => {
                self.path.channel = ch;
                self.path.monitor.set_config(cfg.detector.clone());
                self.cfg = cfg;
            }
            Err(e) => {
                tracing::error!(machine = %self.machine, "SIGHUP: detector settings not changed: {e}")
            }
        }
        match self.logs.reopen() {
            Ok(()) => tracing::info!(machine = %self.machine, "SIGHUP: log files reopened"),
            Err(e) => {
                tracing::error!(machine = %self.machine, "SIGHUP: reopening logs: {}", error_chain(&e))
            }
        }
    }
}

/// The baseline file of one of several machines: `-<machine>` before the extension.
pub fn baseline_path(base: &std::path::Path, machine: &str, several: bool) -> PathBuf {
    if !several {
        return base.to_path_buf();
    }
    let stem = base
        .file_stem()
        .map_or("baseline".into(), |s| s.to_string_lossy().to_string());
    let ext = base
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    base.with_file_name(format!("{stem}-{machine}{ext}"))
}

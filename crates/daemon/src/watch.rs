//! One machine's loop in the detector daemon: frames → every judged channel's
//! [`Judge`] (its monitor, references, baselines) → alarm log and alarm service;
//! status and acknowledgement requests; the iceoryx2 services kept (reopened when
//! removed underneath); SIGHUP's new settings. Frames come from shared memory
//! (production) or, for `gearctl bench`'s comparison, a Unix socket; with `--stamps`
//! every frame's receive and finish instants go out on the stamps service.

use super::detect_ports::{DetectPorts, Unpublished, watched_services};
pub use super::frame_path::judged_channels;
use super::judged::Judge;
use super::logs::Logs;
use super::{DaemonError, error_chain};
use gearwatch_config::Config;
use gearwatch_detect::{Event, State};
#[cfg(feature = "zenoh")]
use gearwatch_fleet::frames::ZenohFrameSource;
use gearwatch_ipc::FrameHeader;
use gearwatch_ipc::detector::{DetectorStatus, ErrorReply, JsonMessage, kind};
use gearwatch_ipc::health::ServiceWatch;
use gearwatch_ipc::source::FrameSource;
use gearwatch_ipc::subscribe::{FrameSubscriber, Wake};
use gearwatch_ipc::trend::TrendRecord;
use gearwatch_ipc::uds::UdsFrameSource;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::ipc as ioxipc;
use std::path::PathBuf;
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
    /// One per judged channel (in the frame's channel order).
    judges: Vec<Judge>,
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
}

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
    /// serves this machine) and the logs; each judged channel loads its baseline file
    /// if there is one (`baseline_path`; with several judged channels, each channel's
    /// own, [`channel_baseline_path`]).
    pub fn new(
        machine: &str,
        cfg: Config,
        logs: Logs,
        baseline_path: Option<PathBuf>,
        opts: LoopOptions,
    ) -> Result<Self, DaemonError> {
        let channels = judged_channels(&cfg)?;
        let ports = DetectPorts::open(machine, opts.stamps)?;
        let source = open_source(&opts.input, &ports.node, machine, &cfg)?;
        let names = cfg.channel_names();
        let several = channels.len() > 1;
        let jcfg = per_channel(&cfg, channels.len());
        let judges = channels
            .iter()
            .map(|&ch| {
                let name = ch.filter(|_| several).map(|i| names[i].as_str());
                let bpath = match name {
                    Some(n) => baseline_path
                        .as_deref()
                        .map(|b| channel_baseline_path(b, n)),
                    None => baseline_path.clone(),
                };
                Judge::new(machine, jcfg.clone(), ch, name, bpath, opts.transport_only)
            })
            .collect();
        let shm = opts.input == FrameInput::SharedMemory;
        Ok(Self {
            machine: machine.into(),
            judges,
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
        for j in &mut self.judges {
            j.after_frames();
        }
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
            judges,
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
                for j in judges.iter_mut() {
                    j.path.monitor.set_services_lost(true, &mut j.path.events);
                }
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
            for j in &mut self.judges {
                j.path.monitor.set_services_lost(false, &mut j.path.events);
            }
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
        let judges = &mut self.judges;
        let (stamps, trend) = (&ports.stamps, &ports.trend);
        let mut handle = |h: &FrameHeader, p: &[f32], at: u64| {
            // Every judged channel takes the frame in turn; the frame's stamp is the
            // first one's, finished when the last is done, with every channel's
            // revolutions.
            let mut stamp = None;
            for j in judges.iter_mut() {
                let st = j.path.on_frame(h, p, at);
                let (seq, op) = j.path.monitor.latest_frame();
                let channel = j.path.last_channel as u32;
                j.path.monitor.drain_summaries(|s| {
                    // A reader that fell behind loses the oldest records (safe
                    // overflow), never the detector's turn.
                    let mut r = TrendRecord::of(s.revolution, seq, s.state, op, &s.indicators);
                    r.channel = channel;
                    let _ = trend.send_copy(r);
                });
                let all = stamp.get_or_insert(st);
                all.revolutions = all.revolutions.max(st.revolutions);
                all.rejected = all.rejected.max(st.rejected);
                all.done_ns = st.done_ns;
            }
            if let (Some(p), Some(st)) = (stamps, stamp) {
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

    /// The daemon's status reply: the judged channel's, or with several the one in
    /// the worst state's (alarms first) and every channel's line; the frame path's
    /// machine-wide counts.
    pub fn status(&self) -> DetectorStatus {
        let rank = |s: State| match s {
            State::Danger => 3,
            State::Alert => 2,
            State::NotOk => 1,
            State::Ok => 0,
        };
        // There is always at least one judge (`judged_channels` names one or more).
        let worst = self
            .judges
            .iter()
            .enumerate()
            .max_by_key(|(i, j)| (rank(j.path.monitor.state()), usize::MAX - i))
            .map_or(0, |(i, _)| i);
        let mut s = self.judges[worst].status();
        s.frames_lost = self.lost_before + self.source.as_ref().map_or(0, |s| s.lost());
        s.frames_rejected = self
            .judges
            .iter()
            .map(|j| j.path.rejected)
            .max()
            .unwrap_or(0);
        s.alarm_log_error = self.logs.alarm_trouble().0.map(str::to_string);
        s.alarm_lines_unwritten = self.logs.alarm_trouble().1 as u64;
        if self.judges.len() > 1 {
            s.channels = self.judges.iter().map(Judge::channel_status).collect();
        }
        s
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
                    for j in &mut self.judges {
                        j.path.monitor.acknowledge(&mut j.path.events);
                    }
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
        // The judges' events drained in place (disjoint fields: no copy of the events).
        let Self {
            judges,
            logs,
            unpublished,
            machine,
            ..
        } = self;
        for e in judges.iter_mut().flat_map(|j| j.path.events.drain(..)) {
            match e {
                Event::Change(c) => {
                    let line = match serde_json::to_string(&c) {
                        Ok(l) => l,
                        Err(err) => {
                            tracing::error!(machine = %machine, "alarm line not serialised: {err}");
                            continue;
                        }
                    };
                    if let Some(why) = logs.alarm_line(&line) {
                        tracing::error!(machine = %machine, "{why}; keeping the alarm lines in memory (and publishing them) until it can be written");
                    }
                    match JsonMessage::new(true, &line) {
                        Ok(m) => unpublished.push(m),
                        Err(err) => {
                            tracing::error!(machine = %machine, "alarm not published: {err}")
                        }
                    }
                }
                Event::Trend(t) => match serde_json::to_string(&t) {
                    Ok(line) => {
                        if let Some(why) = logs.trend_line(&line) {
                            tracing::error!(machine = %machine, "{why}; trend lines are dropped until it can be written");
                        }
                    }
                    Err(err) => {
                        tracing::error!(machine = %machine, "trend line not serialised: {err}")
                    }
                },
            }
        }
    }

    /// SIGHUP: new detector settings (a bad channel name, or a change in the number
    /// of judged channels, which needs a restart, is refused and the old settings
    /// kept) and the logs reopened.
    pub fn reload(&mut self, cfg: Config) {
        match judged_channels(&cfg) {
            Ok(ch) if ch.len() == self.judges.len() => {
                let jcfg = per_channel(&cfg, ch.len());
                for (j, c) in self.judges.iter_mut().zip(ch) {
                    j.reload(jcfg.clone(), c);
                }
                self.cfg = cfg;
            }
            Ok(ch) => {
                tracing::error!(machine = %self.machine, "SIGHUP: detector settings not changed: detector.channel = {:?} judges {} channels, this loop judges {}; restart the detector to change it", cfg.detector.channel, ch.len(), self.judges.len())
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

/// The settings of each of `n` judged channels: the machine's false-alarm budget
/// (`false_alarms_per_year`, per machine-year) split evenly between them, so that the
/// machine raises no more false alarms than it is set for whichever of its channels
/// raise them (a bound: the channels see the same gear, so their false alarms are not
/// independent, and together they raise fewer).
pub fn per_channel(cfg: &Config, n: usize) -> Config {
    let mut c = cfg.clone();
    c.detector.false_alarms_per_year /= n.max(1) as f64;
    c
}

/// The baseline file of one of several judged channels: `-<channel>` before the
/// extension of the machine's (see [`baseline_path`]).
pub fn channel_baseline_path(machine_file: &std::path::Path, channel: &str) -> PathBuf {
    baseline_path(machine_file, channel, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// "" judges the header's channel, a name that one, "all" every channel of the
    /// gearbox in order; an unknown name is refused naming it and the choices.
    #[test]
    fn the_judged_channels_follow_the_setting() {
        let mut cfg = Config::embedded();
        let names = cfg.channel_names();
        cfg.detector.channel = String::new();
        assert_eq!(judged_channels(&cfg).unwrap(), vec![None]);
        cfg.detector.channel = names[3].clone();
        assert_eq!(judged_channels(&cfg).unwrap(), vec![Some(3)]);
        cfg.detector.channel = "all".into();
        let all = judged_channels(&cfg).unwrap();
        assert_eq!(all, (0..names.len()).map(Some).collect::<Vec<_>>());
        assert!(all.len() > 1);
        cfg.detector.channel = "node99_z".into();
        let e = judged_channels(&cfg).unwrap_err().to_string();
        assert!(
            e.contains("node99_z") && e.contains(&names[0]) && e.contains("\"all\""),
            "{e}"
        );
    }

    /// The machine's false-alarm budget is split over its judged channels, nothing
    /// else changes; one channel keeps it whole.
    #[test]
    fn each_channel_gets_its_share_of_the_false_alarm_budget() {
        let mut cfg = Config::embedded();
        cfg.detector.false_alarms_per_year = 2.0;
        let c = per_channel(&cfg, 8);
        assert_eq!(c.detector.false_alarms_per_year, 0.25);
        let mut back = c.clone();
        back.detector.false_alarms_per_year = 2.0;
        assert_eq!(back, cfg, "only the rate changed");
        assert_eq!(per_channel(&cfg, 1).detector.false_alarms_per_year, 2.0);
    }

    /// A channel's baseline file sits beside its machine's, its name inserted.
    #[test]
    fn a_channels_baseline_file_is_named_after_it() {
        let m = baseline_path(std::path::Path::new("/var/lib/b.json"), "m1", true);
        assert_eq!(m, PathBuf::from("/var/lib/b-m1.json"));
        assert_eq!(
            channel_baseline_path(&m, "driven_node2_x"),
            PathBuf::from("/var/lib/b-m1-driven_node2_x.json")
        );
    }
}

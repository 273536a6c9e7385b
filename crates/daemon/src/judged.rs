//! One judged channel of a machine's loop: its frame path and monitor, the healthy
//! references built for it on a [`Worker`] (the state reads NOT_OK meanwhile), the
//! baselines of the operating points it has learnt ([`Baselines`]), loaded from and
//! saved to its baseline file, and where the baseline in use came from. A machine's
//! loop ([`super::watch::Watch`]) holds one per judged channel (one, or every channel
//! with `[detector] channel = "all"`); they share the machine's frame source, ports
//! and logs.

use super::error_chain;
use super::frame_path::FramePath;
use super::worker::{Worker, take_finished};
use gearwatch_config::Config;
use gearwatch_detect::Monitor;
use gearwatch_detect::baselines::{Baselines, Origin};
use gearwatch_detect::cross_load;
use gearwatch_detect::predicted::{PredictedState, Prediction, prediction_for};
use gearwatch_detect::reference::{Reference, reference_for};
use gearwatch_ipc::detector::{BaselineCheck, BaselineOrigin, ChannelStatus, DetectorStatus};
use gearwatch_model::rotor::SimError;
use std::path::PathBuf;
use std::sync::Arc;

/// One judged channel.
pub struct Judge {
    /// The machine, and the channel's name when several are judged (for the logs).
    machine: String,
    cfg: Config,
    pub(crate) path: FramePath,
    /// The reference being built, and for which operating point.
    builder: Option<Worker<Built, SimError>>,
    building: Option<(f64, f64)>,
    baseline_path: Option<PathBuf>,
    /// Every baseline this channel has: from the file, and learnt since.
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

impl Judge {
    /// The judge of `channel` (`None`: the header's measurement channel) of `machine`;
    /// `name` is the channel's name when the machine's channels are judged each on its
    /// own. Loads the baseline file if there is one (one that does not load is
    /// reported and learnt anew).
    pub fn new(
        machine: &str,
        cfg: Config,
        channel: Option<usize>,
        name: Option<&str>,
        baseline_path: Option<PathBuf>,
        transport_only: bool,
    ) -> Self {
        let who = match name {
            Some(n) => format!("{machine} [{n}]"),
            None => machine.to_string(),
        };
        let baselines = match baseline_path.as_deref().filter(|p| p.exists()) {
            None => Baselines::default(),
            Some(p) => match crate::baseline_store::load(p) {
                Ok(b) => {
                    tracing::info!(
                        machine = %who,
                        "baselines loaded from {} for (rpm, N·m) {:?}",
                        p.display(),
                        b.points()
                    );
                    b
                }
                Err(e) => {
                    tracing::warn!(machine = %who, "baseline file {} not loaded: {e}", p.display());
                    Baselines::default()
                }
            },
        };
        let mut monitor =
            Monitor::new(machine, cfg.detector.clone()).with_clock(gearwatch_ipc::wall_clock);
        if let Some(n) = name {
            monitor = monitor.with_channel(n);
        }
        let mut path = FramePath::new(
            monitor,
            channel,
            [cfg.gears.driving.teeth, cfg.gears.driven.teeth],
        );
        path.transport_only = transport_only;
        path.monitor.keep_summaries();
        Self {
            machine: who,
            cfg,
            path,
            builder: None,
            building: None,
            baseline_path,
            baselines,
            unsaved: false,
            baseline_origin: None,
            baseline_learnt: None,
            baseline_check: None,
            baseline_suspect: false,
        }
    }

    /// New settings (the channel, for a single judged channel, with them).
    pub fn reload(&mut self, cfg: Config, channel: Option<usize>) {
        self.path.channel = channel;
        self.path.monitor.set_config(cfg.detector.clone());
        self.cfg = cfg;
    }

    /// A turn's work besides the frames: the monitor's deadlines, references, the
    /// baseline kept and saved.
    pub fn after_frames(&mut self) {
        let now = self.path.now();
        self.path.monitor.tick(now, &mut self.path.events);
        self.references();
        self.save_baseline();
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

    /// This channel's part of the status reply (the machine's parts are the loop's).
    pub fn status(&self) -> DetectorStatus {
        DetectorStatus {
            monitor: self.path.monitor.status(),
            processing_latency_us: self.path.latency,
            frames_lost: 0,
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
            alarm_log_error: None,
            alarm_lines_unwritten: 0,
            baseline_learnt_unix_s: self.baseline_learnt,
            channels: Vec::new(),
        }
    }

    /// One line of a machine's channel list in the status reply.
    pub fn channel_status(&self) -> ChannelStatus {
        let m = self.path.monitor.status();
        ChannelStatus {
            channel: m.channel.unwrap_or_default(),
            state: m.state,
            reason_code: m.reason_code,
            revolutions: m.revolutions,
            estimated_depth_mm: m.indicators.estimated_depth_mm,
            stiffness_loss_pct: m.indicators.stiffness_loss_pct,
            baseline_origin_code: self.baseline_origin.as_ref().map(|o| o.0),
        }
    }
}

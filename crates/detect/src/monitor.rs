//! The monitor of one machine: frames in, state changes out.
//!
//! Data path per frame (data manipulation, ISO 13374 terms): per-sample shaft angles
//! from the header's frame-start angles (a quadratic through the previous, this and the
//! next frame's start angles: one frame of look-ahead keeps angle errors under speed
//! fluctuation near 1e-4 rad) → model residual r = x − healthy(θ1) → angle-domain
//! revolutions of the driven gear (x and r) → residual minus its learnt repeatable part,
//! d → fast and slow synchronous averages of d with shaft and mesh orders removed →
//! indicators. State detection: baseline statistics, M-of-N persistence, hysteresis,
//! latching until acknowledged; NOT_OK for missing or unusable input.
//!
//! The per-revolution work (averages, indicators, baseline, each revolution's verdict)
//! is a [`judge`](super::judge)'s (`model_judge.rs` or `classic_judge.rs`, by
//! `[detector] method`); this file owns frames, angles, the model residual and the state
//! machine across revolutions.
//!
//! The state has two parts: the input's condition ([`Feed`]: waiting, live, off the
//! modelled range, stale) and the judgement's stage (`Stage`: idle, preparing a
//! reference, running with or without a pending resynchronisation); the alarm latch is
//! [`AlarmLatch`]. The reported state and its [`Reason`] follow from those three.
//!
//! The monitor never sees the header's ground-truth crack fields: [`FrameIn`] has none.

use super::baseline::Baseline;
use super::baselines::serves;
use super::cross_load::{ALERT_Z, CrossLoad, SUSPECT_Z};
use super::frame_fault::FrameFault;
use super::hunting::{HuntingPhase, Step};
use super::judge::{Judgement, Outcome};
use super::latch::{AlarmCause, AlarmLatch, Interruption, Reason, Verdict};
use super::predicted::{PredictedState, Prediction};
use super::processing::Processing;
use super::reference::Reference;
use super::resample::Revolution;
use super::settings::DetectorConfig;
use super::state::{
    Clock, Event, EventKind, FrameIn, Indicators, State, StateChange, Status, Thresholds, Trend,
    stream_clock,
};
use std::sync::Arc;

/// An owned frame waiting for the next one's start angles.
#[derive(Clone)]
struct Held {
    sequence: u64,
    first_sample: u64,
    fs: f64,
    speed_rpm: f64,
    load_nm: f64,
    a: [f64; 2],
    x: Vec<f64>,
    /// Off the reference's operating point when it arrived.
    off: bool,
    /// Its angles tell the hunting cycle's revolution ([`FrameIn::hunting_known`]).
    hunting_known: bool,
}

/// The input's condition, from the frames and their deadline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Feed {
    /// No frame yet.
    Waiting,
    /// Frames arrive, at a speed inside the modelled range.
    Live,
    /// The latest frame's speed is outside the modelled range (such frames are not judged).
    OffRange { speed_rpm: f64 },
    /// No frame within the deadline.
    Stale,
    /// The latest frame could not be judged.
    Malformed(FrameFault),
}

/// Where the judgement stands.
enum Stage {
    /// No operating point known yet.
    Idle,
    /// A reference is wanted for this operating point (rpm, N·m); the owner builds it.
    Preparing((f64, f64)),
    /// A reference is in use. `resync`: the averages restart after this interruption
    /// and nothing has been judged since.
    Running {
        proc: Box<Processing>,
        resync: Option<Interruption>,
    },
}

/// One revolution as the monitor left it: its counter, the state after it and the
/// indicators (learning included).
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub revolution: u64,
    pub state: State,
    pub indicators: Indicators,
}

/// Summaries kept between two drains (a frame completes one or two revolutions).
const SUMMARY_CAPACITY: usize = 64;

/// The completed revolutions of a frame (`crate::shared_work`).
static REVOLUTIONS: super::shared_work::Pool<Vec<Revolution>> = super::shared_work::Pool::new();

/// The monitor of one machine.
pub struct Monitor {
    pub machine: String,
    /// The judged channel's name when the machine's channels are judged each by its own
    /// monitor ([`Monitor::with_channel`]); carried by its records and status.
    pub channel: Option<String>,
    /// Shared so that each revolution can hold it cheaply while it mutates the rest.
    cfg: Arc<DetectorConfig>,
    feed: Feed,
    stage: Stage,
    latch: AlarmLatch,
    held: Option<Held>,
    /// A frame buffer kept for reuse.
    spare: Vec<f64>,
    prev_start: Option<(u64, [f64; 2])>,
    /// Frames in a row off the reference's operating point.
    off_point: u32,
    last_frame_at: Option<f64>,
    /// The daemon's services were removed underneath it (see `set_services_lost`).
    services_lost: bool,
    /// The baselines of two loads hold a crack's signature (see `set_suspect_baseline`).
    suspect: Option<CrossLoad>,
    reported: State,
    /// When the reported state was entered (the time of its state-change record; the
    /// monitor's creation for the NOT_OK it starts in).
    since: Option<String>,
    /// Per-revolution summaries for the owner to drain (the daemon's trend service);
    /// `None` unless asked for. Bounded by its capacity, so it never allocates per frame.
    summaries: Option<Vec<Summary>>,
    last: Indicators,
    thresholds: Thresholds,
    frames: u64,
    gaps: u64,
    revolutions: u64,
    last_seq: u64,
    last_sample: u64,
    last_op: (f64, f64),
    fs: f64,
    /// Where record times come from (see [`Clock`]).
    clock: Clock,
    /// Run lengths of the probe banks every judge gets (offline null runs; empty live).
    probe_arls: Vec<f64>,
    /// Frames that came, contiguous and at the wanted point, while its reference was
    /// being prepared (each with the next frame's angles), judged once it is ready: the
    /// build takes seconds, and a judge that starts from them is that much sooner.
    pending: Vec<(Held, [f64; 2])>,
    /// Events of those frames' judgement, handed out with the next frame's.
    deferred: Vec<Event>,
    /// Which revolution of the hunting cycle the counted one is, for frames that do not
    /// say ([`FrameIn::hunting_known`] false); None while they do.
    hunting: Option<HuntingPhase>,
    misfit: Vec<f64>,
}

/// At most this many frames are kept while a reference is prepared (about 50 s at the
/// defaults); the oldest go first.
const MAX_PENDING: usize = 512;

impl Monitor {
    /// Takes its record times from `clock` from now on (the creation's NOT_OK included).
    pub fn with_clock(mut self, clock: Clock) -> Self {
        self.clock = clock;
        self.since = Some(self.now());
        self
    }

    /// Names the channel this monitor judges (one of several of its machine's).
    pub fn with_channel(mut self, channel: &str) -> Self {
        self.channel = Some(channel.into());
        self
    }

    /// The record time of the latest frame by the monitor's [`Clock`].
    fn now(&self) -> String {
        (self.clock)(self.last_sample, self.fs)
    }

    /// A monitor for `machine`, its record times by [`stream_clock`] until
    /// [`Monitor::with_clock`] gives another.
    pub fn new(machine: &str, cfg: DetectorConfig) -> Self {
        Self {
            machine: machine.into(),
            channel: None,
            cfg: Arc::new(cfg),
            feed: Feed::Waiting,
            stage: Stage::Idle,
            latch: AlarmLatch::default(),
            held: None,
            spare: Vec::new(),
            prev_start: None,
            off_point: 0,
            last_frame_at: None,
            services_lost: false,
            suspect: None,
            reported: State::NotOk,
            since: Some(stream_clock(0, 1.0)),
            summaries: None,
            last: Indicators::default(),
            thresholds: Thresholds::default(),
            frames: 0,
            gaps: 0,
            revolutions: 0,
            last_seq: 0,
            last_sample: 0,
            last_op: (0.0, 0.0),
            fs: 1.0,
            clock: stream_clock,
            probe_arls: Vec::new(),
            pending: Vec::new(),
            deferred: Vec::new(),
            hunting: None,
            misfit: Vec::new(),
        }
    }

    /// New thresholds and rules (SIGHUP). The baseline is kept; setpoints are
    /// recomputed from it at the next revolution.
    pub fn set_config(&mut self, cfg: DetectorConfig) {
        self.cfg = Arc::new(cfg);
    }

    /// The operating point a reference should be built for, if one is wanted and not
    /// yet supplied.
    pub fn wanted_reference(&self) -> Option<(f64, f64)> {
        match self.stage {
            Stage::Preparing(p) => Some(p),
            _ => None,
        }
    }

    /// The input's condition.
    pub fn feed(&self) -> Feed {
        self.feed
    }

    fn processing(&self) -> Option<&Processing> {
        match &self.stage {
            Stage::Running { proc, .. } => Some(proc),
            _ => None,
        }
    }

    fn processing_mut(&mut self) -> Option<&mut Processing> {
        match &mut self.stage {
            Stage::Running { proc, .. } => Some(proc),
            _ => None,
        }
    }

    /// The sequential decision's state (thresholds, evidence, probes, shift tracker)
    /// while one decides.
    pub fn sequential(&self) -> Option<&super::cusum::Sequential> {
        self.processing()?.sequential()
    }

    /// The sequential decision's configured and implied false-alarm rates.
    pub fn rate_report(&self) -> Option<super::sequential::RateReport> {
        self.processing()?.rate_report()
    }

    /// Starts the sequential decision's shift tracker from the next revolution (an
    /// offline evaluation does it at a crack's onset, to measure the crack's
    /// signal-to-noise ratio per revolution for Lorden's bound).
    pub fn mark_onset(&mut self) {
        if let Some(p) = self.processing_mut() {
            p.mark();
        }
    }

    /// Probe banks at these run lengths to a false alarm (revolutions), counting their
    /// own crossings beside the deciding bank: how an offline null run checks the null
    /// model at thresholds low enough to alarm. Applies to every operating point.
    pub fn set_probes(&mut self, arls: &[f64]) {
        self.probe_arls = arls.to_vec();
        let arls = self.probe_arls.clone();
        if let Some(p) = self.processing_mut() {
            p.set_probes(&arls);
        }
    }

    /// Supplies the reference for the wanted operating point (ignored if no longer
    /// wanted, e.g. the speed moved on meanwhile). A baseline saved for the same point
    /// may be given to skip learning; the reference may then be built at the
    /// baseline's own point instead of the wanted one, if the baseline serves the
    /// wanted one. True when the reference was taken.
    pub fn set_reference(&mut self, r: Arc<Reference>, baseline: Option<Baseline>) -> bool {
        self.start_reference(r, baseline, None)
    }

    /// Supplies the reference for the wanted operating point with a template predicted
    /// there (`crate::predicted`): no stored baseline serves it, and instead of NOT_OK
    /// for a whole learning the judge calibrates for a few cycles, then judges with the
    /// prediction while it learns the point's own baseline. True when taken.
    pub fn set_reference_predicted(&mut self, r: Arc<Reference>, p: Prediction) -> bool {
        self.start_reference(r, None, Some(p))
    }

    /// Where the judge started from a prediction stands (None: it did not, or the
    /// baseline learnt at this point has taken over).
    pub fn predicted(&self) -> Option<PredictedState> {
        self.processing()?.predicted()
    }

    fn start_reference(
        &mut self,
        r: Arc<Reference>,
        baseline: Option<Baseline>,
        prediction: Option<Prediction>,
    ) -> bool {
        let (bins, c) = (r.bins, &self.cfg);
        let Stage::Preparing((s, l)) = self.stage else {
            return false;
        };
        let at_wanted = s == r.speed_rpm && l == r.load_nm;
        let at_baseline = baseline.as_ref().is_some_and(|b| {
            (b.speed_rpm, b.load_nm) == (r.speed_rpm, r.load_nm) && serves(b, s, l, bins, c)
        });
        if !(at_wanted || at_baseline) {
            return false;
        }
        // A saved baseline serves if it belongs to (nearly) this operating point
        // (`baselines::serves`).
        let baseline = baseline.filter(|b| serves(b, r.speed_rpm, r.load_nm, bins, c));
        let mut proc = Box::new(Processing::new(r, baseline, prediction, c));
        if !self.probe_arls.is_empty() {
            proc.set_probes(&self.probe_arls);
        }
        self.stage = Stage::Running { proc, resync: None };
        self.latch.forget_history();
        // The frames that came while it was prepared, in order, as if they came now;
        // the next live frame follows the last of them.
        let pending = std::mem::take(&mut self.pending);
        let mut out = std::mem::take(&mut self.deferred);
        self.prev_start = None;
        for (h, next) in &pending {
            self.process(h, *next, &mut out);
        }
        // No state is emitted here beyond the judged revolutions': the frame held now
        // may still be one off the point (the step's first frames, dropped), and a
        // momentary OK before its resynchronisation would be a flap.
        self.deferred = out;
        true
    }

    /// The offset added to the counted revolutions for the hunting cycle's, once found
    /// ([`crate::hunting`]); None while the frames' angles tell it, or while it is
    /// being searched for.
    pub fn hunting_offset(&self) -> Option<i64> {
        self.hunting
            .as_ref()
            .filter(|h| !h.is_searching())
            .map(|h| h.offset)
    }

    /// The last search's choice from the template: (offset, its summed misfit over the
    /// runner-up's, revolutions scored); None if none was made.
    pub fn hunting_search(&self) -> Option<(i64, f64, usize)> {
        self.hunting.as_ref().and_then(|h| h.last)
    }

    /// The learnt baseline (to save with --baseline).
    pub fn baseline(&self) -> Option<&Baseline> {
        self.processing()?.baseline()
    }

    /// Takes one frame. `now` is a monotonic wall clock in seconds (deadlines).
    pub fn push_frame(&mut self, f: &FrameIn, now: f64, out: &mut Vec<Event>) {
        out.append(&mut self.deferred);
        if let Err(fault) = f.check() {
            self.reject_frame(fault, now, out);
            return;
        }
        self.last_frame_at = Some(now);
        if matches!(self.feed, Feed::Stale | Feed::Waiting | Feed::Malformed(_)) {
            self.feed = Feed::Live;
        }
        self.frames += 1;
        let next_a = [f.angle_driving_rad, f.angle_driven_rad];
        let off = self.check_operating_point(f.speed_rpm, f.load_nm);
        if let Some(h) = self.held.take() {
            if h.off {
                // Taken at another operating point than the reference's (a speed or load
                // change, or a glitch): not judged; the averages restart.
                self.prev_start = None;
                self.resynchronise(Interruption::OffPoint {
                    speed_rpm: h.speed_rpm,
                    load_nm: h.load_nm,
                });
            } else if f.sequence == h.sequence + 1 {
                self.process(&h, next_a, out);
            } else {
                self.gaps += 1;
                let why = if f.sequence <= h.sequence {
                    Interruption::Restarted {
                        sequence: f.sequence,
                        after: h.sequence,
                    }
                } else {
                    Interruption::Gap {
                        lost: f.sequence - h.sequence - 1,
                    }
                };
                tracing::warn!(machine = %self.machine, "{why}");
                // The held frame is dropped, not judged: its angles would have to be
                // extrapolated at the header's nominal speed, and the plant's speed
                // wanders (0.3 % here): over one frame that is a mesh-phase error of
                // radians, which the matched filter takes for a crack.
                self.resynchronise(why);
            }
            // Its sample buffer serves the next frame (no allocation per frame).
            self.spare = h.x;
        }
        let mut x = std::mem::take(&mut self.spare);
        x.clear();
        x.extend(f.samples.iter().map(|v| *v as f64));
        self.held = Some(Held {
            sequence: f.sequence,
            first_sample: f.first_sample,
            fs: f.sample_rate_hz,
            speed_rpm: f.speed_rpm,
            load_nm: f.load_nm,
            a: next_a,
            x,
            off,
            hunting_known: f.hunting_known,
        });
        self.emit_if_changed(out);
    }

    /// A frame that cannot be judged (its fault found by [`FrameIn::check`] or by the
    /// wire checks): NOT_OK with the fault as the reason; the held frame is dropped and
    /// the averages restart. Frames still arrive, so the deadline does not run.
    pub fn reject_frame(&mut self, fault: FrameFault, now: f64, out: &mut Vec<Event>) {
        self.last_frame_at = Some(now);
        if !matches!(self.feed, Feed::Malformed(_)) {
            tracing::warn!(machine = %self.machine, "malformed frame: {fault}");
        }
        self.feed = Feed::Malformed(fault);
        self.held = None;
        self.resynchronise(Interruption::Malformed);
        self.emit_if_changed(out);
    }

    /// Deadline check; call periodically.
    pub fn tick(&mut self, now: f64, out: &mut Vec<Event>) {
        out.append(&mut self.deferred);
        if let Some(t) = self.last_frame_at
            && self.feed != Feed::Stale
            && now - t > self.cfg.frame_deadline_s
        {
            self.feed = Feed::Stale;
            self.held = None;
            self.resynchronise(Interruption::NoFrames);
        }
        self.emit_if_changed(out);
    }

    /// The daemon lost its iceoryx2 services (removed underneath it) or has them back:
    /// NOT_OK while they are lost, and the averages restart, as after a stall.
    pub fn set_services_lost(&mut self, lost: bool, out: &mut Vec<Event>) {
        if self.services_lost == lost {
            return;
        }
        self.services_lost = lost;
        if lost {
            self.held = None;
            self.resynchronise(Interruption::ServicesLost);
        }
        self.emit_if_changed(out);
    }

    /// The owner of the baselines compared two loads' (`Baselines::cross_load`): with
    /// evidence of a crack learnt as healthy, a judgement of "nothing found" reads NOT_OK
    /// with the evidence instead of OK, or ALERT / DANGER when the evidence is strong
    /// ([`CrossLoad::state`]). An alarm the judge raises shows unless the evidence
    /// calls for a higher level.
    ///
    /// Weaker evidence does not replace stronger (the gear does not heal between two
    /// comparisons); `None` forgets it.
    pub fn set_suspect_baseline(&mut self, evidence: Option<CrossLoad>, out: &mut Vec<Event>) {
        let evidence = match (self.suspect, evidence) {
            (Some(old), Some(new)) if old.z >= new.z => Some(old),
            (_, new) => new.filter(CrossLoad::suspect),
        };
        if self.suspect == evidence {
            return;
        }
        if let Some(e) = &evidence {
            tracing::warn!(machine = %self.machine, loads_nm = ?e.loads_nm, z = e.z, "baselines of two loads differ by a crack's signature");
        }
        self.suspect = evidence;
        self.show_evidence_depth();
        self.emit_if_changed(out);
    }

    /// The healthy reference in use (None before the first is set).
    pub fn reference(&self) -> Option<&Arc<Reference>> {
        Some(&self.processing()?.reference)
    }

    /// Operator acknowledgement: latched alarms clear once their condition has cleared.
    pub fn acknowledge(&mut self, out: &mut Vec<Event>) {
        let state = self.effective().0;
        out.push(Event::Change(Box::new(self.record(
            EventKind::Acknowledge,
            state,
            state,
            Reason::Acknowledged,
        ))));
        self.latch.acknowledge(self.cfg.clear_revolutions);
        self.emit_if_changed(out);
    }

    fn resynchronise(&mut self, why: Interruption) {
        // A stream that lost frames or restarted may count the driven gear's turns
        // from another one now (a key phasor's count starts again with it).
        if let Some(h) = self.hunting.as_mut()
            && !matches!(why, Interruption::OffPoint { .. } | Interruption::OffRange)
        {
            h.search_again();
        }
        self.prev_start = None;
        self.pending.clear();
        if let Stage::Running { proc, resync } = &mut self.stage {
            *resync = Some(why);
            proc.restart();
        }
        self.latch.forget_history();
    }

    /// Checks a new frame's operating point; true when the frame does not belong to the
    /// reference in use (such frames are not judged against it).
    fn check_operating_point(&mut self, speed: f64, load: f64) -> bool {
        let [lo, hi] = self.cfg.speed_range_rpm;
        if !(speed.is_finite() && (lo..=hi).contains(&speed) && load.is_finite()) {
            if !matches!(self.feed, Feed::OffRange { .. }) {
                self.resynchronise(Interruption::OffRange);
            }
            self.feed = Feed::OffRange { speed_rpm: speed };
            return true;
        }
        self.feed = Feed::Live;
        let point = (speed.round(), (load * 10.0).round() / 10.0);
        let (rs, rl) = match &self.stage {
            Stage::Running { proc, .. } => (proc.reference.speed_rpm, proc.reference.load_nm),
            Stage::Preparing(w) => *w,
            Stage::Idle => {
                self.stage = Stage::Preparing(point);
                return false;
            }
        };
        let off = (speed - rs).abs() > rs * self.cfg.speed_tolerance_pct / 100.0
            || (load - rl).abs() > rl.abs().max(1.0) * self.cfg.load_tolerance_pct / 100.0;
        self.off_point = if off { self.off_point + 1 } else { 0 };
        if self.off_point >= 2 {
            tracing::info!(machine = %self.machine, speed_rpm = speed, load_nm = load, "operating point changed: preparing a new reference");
            self.off_point = 0;
            self.stage = Stage::Preparing(point);
            self.resynchronise(Interruption::OffPoint {
                speed_rpm: speed,
                load_nm: load,
            });
        }
        off
    }

    /// Per-sample angles of a held frame (interpolated between its neighbours' first
    /// angles; `next` is the following frame's), then its residual and revolutions.
    fn process(&mut self, h: &Held, next: [f64; 2], out: &mut Vec<Event>) {
        let prev = self
            .prev_start
            .filter(|(s, _)| *s + 1 == h.sequence)
            .map(|(_, a)| a);
        self.prev_start = Some((h.sequence, h.a));
        self.last_seq = h.sequence;
        self.last_op = (h.speed_rpm, h.load_nm);
        self.fs = h.fs;
        if h.hunting_known {
            self.hunting = None;
        } else if self.hunting.is_none() {
            self.hunting = Some(HuntingPhase::searching());
        }
        if matches!(self.feed, Feed::OffRange { .. }) {
            return;
        }
        let p = match &mut self.stage {
            Stage::Running { proc, .. } => proc,
            Stage::Preparing(_) => {
                if self.pending.len() >= MAX_PENDING {
                    self.pending.remove(0);
                }
                self.pending.push((h.clone(), next));
                return;
            }
            Stage::Idle => return,
        };
        let n = h.x.len();
        let t_frame = n as f64 / h.fs;
        let uses_residual = p.uses_model_residual();
        let mut lent = super::processing::FRAME_SCRATCH.take();
        let sc = &mut *lent;
        let ang = &mut sc.angles;
        let mut driving = (0.0, 0.0, 0.0);
        for g in 0..2 {
            let a0 = h.a[g];
            // θ(t) = a0 + b t + c t² over the frame.
            let n1 = next[g];
            let (b, c) = match prev {
                Some(p0) => (
                    (n1 - p0[g]) / (2.0 * t_frame),
                    (n1 - 2.0 * a0 + p0[g]) / (2.0 * t_frame * t_frame),
                ),
                None => ((n1 - a0) / t_frame, 0.0),
            };
            if g == 0 {
                driving = (a0, b, c);
                continue;
            }
            ang[g].clear();
            ang[g].extend((0..n).map(|i| {
                let t = i as f64 / h.fs;
                a0 + b * t + c * t * t
            }));
        }
        let r = &mut sc.residual;
        if uses_residual {
            let (a0, b, c) = driving;
            p.reference
                .healthy_quadratic(a0, b, c, h.fs, n, r, &mut sc.phasors);
            r.iter_mut().zip(&h.x).for_each(|(v, x)| *v = x - *v);
        } else {
            r.clear();
            r.resize(n, 0.0);
        }
        // Completed revolutions are copied into pooled buffers (the resampler lends them):
        // no allocation per revolution once the pool has one per revolution a frame
        // holds, and every machine of the process copies into the same warm ones.
        let mut revs = REVOLUTIONS.take();
        let mut used = 0;
        p.resampler.push(&ang[1], &[&h.x, r], |rev| {
            if used == revs.len() {
                revs.push(rev.clone());
            } else {
                revs[used].copy_from(rev);
            }
            used += 1;
        });
        self.last_sample = h.first_sample + n as u64;
        for rev in &mut revs[..used] {
            if self.hunting_step(rev) == Step::Scored {
                continue;
            }
            self.revolution(rev, out);
            self.summarise();
        }
    }

    /// With the hunting cycle's revolution unknown: the revolution scored for its search,
    /// or its index moved by the offset found.
    fn hunting_step(&mut self, rev: &mut Revolution) -> Step {
        let (Some(h), Stage::Running { proc, .. }) = (self.hunting.as_mut(), &mut self.stage)
        else {
            return Step::Judge;
        };
        let searching = h.is_searching();
        let fs = self.fs;
        let l = proc.hunting_revolutions();
        let step = h.step(l, |w| proc.slot_misfit(rev, fs, w), &mut self.misfit);
        if searching && !h.is_searching() {
            match h.last {
                Some((offset, ratio, revolutions)) => {
                    tracing::info!(machine = %self.machine, offset, misfit_over_runner_up = ratio, revolutions, "hunting-cycle revolution found from the template")
                }
                None => {
                    tracing::info!(machine = %self.machine, "no template yet: the hunting cycle counted from the key phasor's first turn")
                }
            }
        }
        rev.index += h.offset;
        step
    }

    fn revolution(&mut self, rev: &Revolution, out: &mut Vec<Event>) {
        self.revolutions += 1;
        let c = Arc::clone(&self.cfg);
        // Trend record: the state and the latest indicators, every N revolutions
        // (learning included).
        if (self.revolutions as usize).is_multiple_of(c.trend_interval_revolutions) {
            out.push(Event::Trend(Box::new(Trend {
                time: self.now(),
                machine: self.machine.clone(),
                channel: self.channel.clone(),
                state: self.effective().0,
                sequence: self.last_seq,
                indicators: self.last.clone(),
            })));
        }
        let Stage::Running { proc: p, resync } = &mut self.stage else {
            return;
        };
        let j = match p.revolution(rev, self.fs, &c, &self.machine) {
            Outcome::Template => return,
            Outcome::Learning(ind) => {
                self.last = ind;
                return;
            }
            Outcome::Judged(j) => j,
        };
        *resync = None;
        let Judgement {
            ind,
            thresholds,
            exceed,
            danger,
            below,
            statistics,
            persistence,
        } = j;
        let verdict = Verdict {
            exceed,
            danger,
            below,
        };
        self.latch.judge(
            verdict,
            [persistence, c.persistence],
            c.clear_revolutions,
            |l, count, of| match l {
                State::Danger => AlarmCause::Danger {
                    depth_mm: ind.depth_range_mm.map_or(f64::NAN, |r| r[0]),
                    setpoint_mm: c.danger_depth_mm,
                    count,
                    of,
                },
                _ => AlarmCause::Alert {
                    count,
                    of,
                    statistics,
                },
            },
        );
        self.thresholds = thresholds;
        self.last = ind;
        self.show_evidence_depth();
        self.emit_if_changed(out);
    }

    /// While the state stands on the baselines' evidence (the judge finds nothing in
    /// templates that hold the crack), the reports carry that evidence's depth and
    /// range: a crack indicated always comes with an estimate.
    fn show_evidence_depth(&mut self) {
        if let (Reason::SuspectBaseline { .. }, Some(e)) = (self.effective().1, &self.suspect) {
            if let Some(q) = e.depth_mm {
                self.last.estimated_depth_mm = Some(q);
            }
            if let Some(r) = e.depth_range_mm {
                self.last.depth_range_mm = Some(r);
            }
            // The judge's stiffness loss is of its own (small) amplitude; the evidence
            // between two loads gives none.
            self.last.stiffness_loss_pct = None;
            self.last.stiffness_loss_range_pct = None;
        }
    }

    /// The state now and why: the input's condition first, then the judgement's stage,
    /// then the latch.
    fn effective(&self) -> (State, Reason) {
        let c = &self.cfg;
        if self.services_lost {
            return (State::NotOk, Reason::ServicesLost);
        }
        match self.feed {
            Feed::Stale => {
                return (
                    State::NotOk,
                    Reason::NoFrames {
                        deadline_s: c.frame_deadline_s,
                    },
                );
            }
            Feed::Waiting => return (State::NotOk, Reason::WaitingForFrames),
            Feed::Malformed(fault) => return (State::NotOk, Reason::MalformedFrame(fault)),
            Feed::OffRange { speed_rpm } => {
                return (
                    State::NotOk,
                    Reason::SpeedOutOfRange {
                        speed_rpm,
                        range: c.speed_range_rpm,
                    },
                );
            }
            Feed::Live => {}
        }
        let (proc, resync) = match &self.stage {
            Stage::Running { proc, resync } => (proc, *resync),
            Stage::Idle | Stage::Preparing(_) => {
                let (speed_rpm, load_nm) = self.wanted_reference().unwrap_or(self.last_op);
                return (
                    State::NotOk,
                    Reason::PreparingReference { speed_rpm, load_nm },
                );
            }
        };
        if let Some(l) = proc.learning() {
            return (
                State::NotOk,
                Reason::Learning {
                    template_seen: l.template_seen,
                    template_target: l.template_target,
                    stats_seen: l.stats_seen,
                    stats_target: l.stats_target,
                },
            );
        }
        if let Some(why) = resync {
            return (State::NotOk, Reason::Resynchronising(why));
        }
        let latched = self.latch.latched(c.clear_revolutions);
        let suspect = self.suspect.as_ref().and_then(|e| {
            let state = e.state(c.danger_depth_mm)?;
            Some((
                state,
                Reason::SuspectBaseline {
                    loads_nm: e.loads_nm,
                    z: e.z,
                    setpoints: [SUSPECT_Z, ALERT_Z],
                    depth_range_mm: e.depth_range_mm,
                },
            ))
        });
        // The judge's latched alarm shows unless the baselines' evidence calls for a
        // higher level.
        match (latched, suspect) {
            (Some(l), Some(s)) if severity(s.0) > severity(l.0) => s,
            (Some(l), _) => l,
            (None, Some(s)) => s,
            (None, None) => (State::Ok, Reason::NoCrackIndication),
        }
    }

    fn record(&self, event: EventKind, state: State, prev: State, reason: Reason) -> StateChange {
        StateChange {
            time: self.now(),
            machine: self.machine.clone(),
            channel: self.channel.clone(),
            event,
            state,
            previous_state: prev,
            reason: reason.to_string(),
            reason_code: reason.code(),
            sequence: self.last_seq,
            sample_index: self.last_sample,
            speed_rpm: self.last_op.0,
            load_nm: self.last_op.1,
            estimated_depth_mm: self.last.estimated_depth_mm,
            depth_range_mm: self.last.depth_range_mm,
            stiffness_loss_pct: self.last.stiffness_loss_pct,
            stiffness_loss_range_pct: self.last.stiffness_loss_range_pct,
            indicators: self.last.clone(),
            thresholds: self.thresholds,
        }
    }

    fn emit_if_changed(&mut self, out: &mut Vec<Event>) {
        let (state, reason) = self.effective();
        if state != self.reported {
            let rec = self.record(EventKind::StateChange, state, self.reported, reason);
            tracing::info!(machine = %self.machine, channel = self.channel.as_deref().unwrap_or(""), state = state.as_str(), previous = self.reported.as_str(), reason = %rec.reason, "state change");
            self.reported = state;
            self.since = Some(rec.time.clone());
            out.push(Event::Change(Box::new(rec)));
        }
    }

    /// Revolutions judged so far.
    pub fn revolutions(&self) -> u64 {
        self.revolutions
    }

    /// Keep a [`Summary`] of every revolution from now on, for [`Monitor::drain_summaries`].
    pub fn keep_summaries(&mut self) {
        self.summaries
            .get_or_insert_with(|| Vec::with_capacity(SUMMARY_CAPACITY));
    }

    /// Hands the summaries kept since the last drain to `f`, oldest first, and forgets them.
    pub fn drain_summaries(&mut self, mut f: impl FnMut(&Summary)) {
        if let Some(v) = &mut self.summaries {
            v.iter().for_each(&mut f);
            v.clear();
        }
    }

    /// Records the revolution just handled, if summaries are kept and there is room (a
    /// full buffer, from an owner that does not drain, drops the newest).
    fn summarise(&mut self) {
        let state = self.effective().0;
        if let Some(v) = &mut self.summaries
            && v.len() < v.capacity()
        {
            v.push(Summary {
                revolution: self.revolutions,
                state,
                indicators: self.last.clone(),
            });
        }
    }

    /// The state now (what a status request would say), without building the status.
    pub fn state(&self) -> State {
        self.effective().0
    }

    /// The latest revolution's indicators (learning included).
    pub fn indicators(&self) -> &Indicators {
        &self.last
    }

    /// The latest frame's sequence number and operating point (rpm, N·m).
    pub fn latest_frame(&self) -> (u64, (f64, f64)) {
        (self.last_seq, self.last_op)
    }

    /// Status snapshot.
    pub fn status(&self) -> Status {
        let (state, reason) = self.effective();
        Status {
            machine: self.machine.clone(),
            channel: self.channel.clone(),
            state,
            since: self.since.clone(),
            reason: reason.to_string(),
            reason_code: reason.code(),
            baseline_ready: self.processing().is_some_and(|p| p.learning().is_none()),
            frames_processed: self.frames,
            gaps_seen: self.gaps,
            revolutions: self.revolutions,
            reference_speed_rpm: self.processing().map(|p| p.reference.speed_rpm),
            indicators: self.last.clone(),
            acknowledged: self.latch.acknowledged(),
            false_alarm_rate: self.rate_report(),
        }
    }
}

/// Rank for choosing between the judge's alarm and the baselines' evidence: NOT_OK
/// (no judgement to trust) above OK, below the alarms.
fn severity(s: State) -> u8 {
    match s {
        State::Ok => 0,
        State::NotOk => 1,
        State::Alert => 2,
        State::Danger => 3,
    }
}

#[cfg(test)]
#[path = "monitor_tests.rs"]
pub(crate) mod tests;

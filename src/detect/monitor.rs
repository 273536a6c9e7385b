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
//! is `pipeline.rs`'s; this file owns frames, angles, the model residual and the state
//! machine across revolutions.
//!
//! The monitor never sees the header's ground-truth crack fields: [`FrameIn`] has none.

use super::baseline::Baseline;
use super::pipeline::{Judgement, Outcome, Processing};
use super::reference::Reference;
use super::resample::Revolution;
use super::settings::DetectorConfig;
use super::state::{Event, Indicators, State, StateChange, Thresholds, Trend, now_rfc3339};
use std::collections::VecDeque;
use std::sync::Arc;

/// What the monitor takes from a frame: the measurement channel and the header fields a
/// real acquisition system has (no ground truth).
#[derive(Debug, Clone, Copy)]
pub struct FrameIn<'a> {
    pub sequence: u64,
    pub first_sample: u64,
    pub sample_rate_hz: f64,
    pub speed_rpm: f64,
    pub load_nm: f64,
    pub angle_driving_rad: f64,
    pub angle_driven_rad: f64,
    pub samples: &'a [f32],
}

/// An owned frame waiting for the next one's start angles.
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
}

/// Per-machine status for status queries.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Status {
    pub machine: String,
    pub state: State,
    pub reason: String,
    pub baseline_ready: bool,
    pub frames_processed: u64,
    pub gaps_seen: u64,
    pub revolutions: u64,
    pub reference_speed_rpm: Option<f64>,
    pub indicators: Indicators,
    pub acknowledged: bool,
}

/// The monitor of one machine.
pub struct Monitor {
    pub machine: String,
    /// Shared so that each revolution can hold it cheaply while it mutates the rest.
    cfg: Arc<DetectorConfig>,
    proc: Option<Processing>,
    /// Operating point a reference is wanted for (the owner builds it).
    wanted: Option<(f64, f64)>,
    held: Option<Held>,
    /// A frame buffer and a revolution list kept for reuse.
    spare: Vec<f64>,
    revs: Vec<Revolution>,
    prev_start: Option<(u64, [f64; 2])>,
    resync: bool,
    off_point: u32,
    op_fault: Option<String>,
    last_frame_at: Option<f64>,
    stale: bool,
    history: VecDeque<(bool, bool)>,
    below_clear: usize,
    latched: Option<State>,
    latched_reason: String,
    acked: bool,
    reported: State,
    last: Indicators,
    thresholds: Thresholds,
    frames: u64,
    gaps: u64,
    revolutions: u64,
    last_seq: u64,
    last_sample: u64,
    last_op: (f64, f64),
    fs: f64,
}

impl Monitor {
    pub fn new(machine: &str, cfg: DetectorConfig) -> Self {
        Self {
            machine: machine.into(),
            cfg: Arc::new(cfg),
            proc: None,
            wanted: None,
            held: None,
            spare: Vec::new(),
            revs: Vec::new(),
            prev_start: None,
            resync: false,
            off_point: 0,
            op_fault: None,
            last_frame_at: None,
            stale: false,
            history: VecDeque::new(),
            below_clear: 0,
            latched: None,
            latched_reason: String::new(),
            acked: false,
            reported: State::NotOk,
            last: Indicators::default(),
            thresholds: Thresholds::default(),
            frames: 0,
            gaps: 0,
            revolutions: 0,
            last_seq: 0,
            last_sample: 0,
            last_op: (0.0, 0.0),
            fs: 1.0,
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
        self.wanted
    }

    /// Supplies the reference for the wanted operating point (ignored if no longer
    /// wanted, e.g. the speed moved on meanwhile). A baseline saved for the same point
    /// may be given to skip learning.
    pub fn set_reference(&mut self, r: Arc<Reference>, baseline: Option<Baseline>) {
        match self.wanted {
            Some((s, l)) if s == r.speed_rpm && l == r.load_nm => {}
            _ => return,
        }
        self.wanted = None;
        let bins = r.bins;
        let c = &self.cfg;
        // A saved baseline serves if it belongs to (nearly) this operating point: within
        // a quarter of the re-learning tolerances.
        let baseline = baseline.filter(|b| {
            b.bins == bins
                && (b.speed_rpm - r.speed_rpm).abs() <= r.speed_rpm * c.speed_tolerance_pct / 400.0
                && (b.load_nm - r.load_nm).abs()
                    <= r.load_nm.abs().max(1.0) * c.load_tolerance_pct / 400.0
        });
        self.proc = Some(Processing::new(r, baseline, c));
        self.history.clear();
        self.resync = false;
    }

    /// The learnt baseline (to save with --baseline).
    pub fn baseline(&self) -> Option<&Baseline> {
        self.proc.as_ref()?.baseline()
    }

    /// Takes one frame. `now` is a monotonic wall clock in seconds (deadlines).
    pub fn push_frame(&mut self, f: &FrameIn, now: f64, out: &mut Vec<Event>) {
        self.last_frame_at = Some(now);
        self.stale = false;
        self.frames += 1;
        let next_a = [f.angle_driving_rad, f.angle_driven_rad];
        let off = self.check_operating_point(f.speed_rpm, f.load_nm);
        if let Some(h) = self.held.take() {
            if h.off {
                // Taken at another operating point than the reference's (a speed or load
                // change, or a glitch): not judged; the averages restart.
                self.prev_start = None;
                self.resynchronise();
            } else if f.sequence == h.sequence + 1 {
                self.process(&h, Some(next_a), out);
            } else {
                self.gaps += 1;
                let why = if f.sequence <= h.sequence {
                    format!(
                        "stream restarted (sequence {} after {})",
                        f.sequence, h.sequence
                    )
                } else {
                    format!("sequence gap: {} frames lost", f.sequence - h.sequence - 1)
                };
                tracing::warn!(machine = %self.machine, "{why}");
                self.process(&h, None, out);
                self.resynchronise();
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
        });
        self.emit_if_changed(out);
    }

    /// Deadline check; call periodically.
    pub fn tick(&mut self, now: f64, out: &mut Vec<Event>) {
        if let Some(t) = self.last_frame_at
            && !self.stale
            && now - t > self.cfg.frame_deadline_s
        {
            self.stale = true;
            self.held = None;
            self.resynchronise();
        }
        self.emit_if_changed(out);
    }

    /// Operator acknowledgement: latched alarms clear once their condition has cleared.
    pub fn acknowledge(&mut self, out: &mut Vec<Event>) {
        self.acked = true;
        let state = self.effective().0;
        out.push(Event::Change(Box::new(self.record(
            "acknowledge",
            state,
            state,
            "operator acknowledged".into(),
        ))));
        self.release_if_cleared();
        self.emit_if_changed(out);
    }

    fn release_if_cleared(&mut self) {
        if self.latched.is_some() && self.acked && self.below_clear >= self.cfg.clear_revolutions {
            self.latched = None;
        }
    }

    fn resynchronise(&mut self) {
        self.prev_start = None;
        self.resync = true;
        if let Some(p) = &mut self.proc {
            p.restart();
        }
        self.history.clear();
    }

    /// Checks a new frame's operating point; true when the frame does not belong to the
    /// reference in use (such frames are not judged against it).
    fn check_operating_point(&mut self, speed: f64, load: f64) -> bool {
        let [lo, hi] = self.cfg.speed_range_rpm;
        if !(speed.is_finite() && (lo..=hi).contains(&speed) && load.is_finite()) {
            if self.op_fault.is_none() {
                self.resynchronise();
            }
            self.op_fault = Some(format!(
                "speed {speed:.1} rpm outside the modelled range {lo}..{hi} rpm"
            ));
            return true;
        }
        self.op_fault = None;
        let point = (speed.round(), (load * 10.0).round() / 10.0);
        let reference = self
            .proc
            .as_ref()
            .map(|p| (p.reference.speed_rpm, p.reference.load_nm));
        let (rs, rl) = match (reference, self.wanted) {
            (Some(r), _) => r,
            (None, Some(w)) => w,
            (None, None) => {
                self.wanted = Some(point);
                return false;
            }
        };
        let off = (speed - rs).abs() > rs * self.cfg.speed_tolerance_pct / 100.0
            || (load - rl).abs() > rl.abs().max(1.0) * self.cfg.load_tolerance_pct / 100.0;
        self.off_point = if off { self.off_point + 1 } else { 0 };
        if self.off_point >= 2 {
            tracing::info!(machine = %self.machine, speed_rpm = speed, load_nm = load, "operating point changed: preparing a new reference");
            self.off_point = 0;
            self.proc = None;
            self.wanted = Some(point);
            self.resynchronise();
        }
        off
    }

    /// Per-sample angles of a held frame, then its residual and revolutions.
    fn process(&mut self, h: &Held, next: Option<[f64; 2]>, out: &mut Vec<Event>) {
        let prev = self
            .prev_start
            .filter(|(s, _)| *s + 1 == h.sequence)
            .map(|(_, a)| a);
        self.prev_start = Some((h.sequence, h.a));
        self.last_seq = h.sequence;
        self.last_op = (h.speed_rpm, h.load_nm);
        self.fs = h.fs;
        if self.op_fault.is_some() {
            return;
        }
        let Some(p) = &mut self.proc else { return };
        let n = h.x.len();
        let t_frame = n as f64 / h.fs;
        let ratio = p.reference.teeth[0] as f64 / p.reference.teeth[1] as f64;
        let sc = &mut p.scratch;
        let ang = &mut sc.angles;
        for g in 0..2 {
            let a0 = h.a[g];
            // θ(t) = a0 + b t + c t² over the frame.
            let w = h.speed_rpm * std::f64::consts::TAU / 60.0 * if g == 0 { 1.0 } else { ratio };
            let (b, c) = match (prev, next) {
                (Some(p0), Some(n1)) => (
                    (n1[g] - p0[g]) / (2.0 * t_frame),
                    (n1[g] - 2.0 * a0 + p0[g]) / (2.0 * t_frame * t_frame),
                ),
                (None, Some(n1)) => ((n1[g] - a0) / t_frame, 0.0),
                _ => (w, 0.0),
            };
            ang[g].clear();
            ang[g].extend((0..n).map(|i| {
                let t = i as f64 / h.fs;
                a0 + b * t + c * t * t
            }));
        }
        let r = &mut sc.residual;
        r.clear();
        r.extend(
            h.x.iter()
                .zip(&ang[0])
                .map(|(x, th)| x - p.reference.healthy(*th)),
        );
        let mut revs = std::mem::take(&mut self.revs);
        p.resampler.push(&ang[1], &[&h.x, r], |rev| revs.push(rev));
        self.last_sample = h.first_sample + n as u64;
        for rev in revs.drain(..) {
            self.revolution(rev, out);
        }
        self.revs = revs;
    }

    fn revolution(&mut self, rev: Revolution, out: &mut Vec<Event>) {
        self.revolutions += 1;
        let c = Arc::clone(&self.cfg);
        // Trend record: the state and the latest indicators, every N revolutions
        // (learning included).
        if (self.revolutions as usize).is_multiple_of(c.trend_interval_revolutions) {
            out.push(Event::Trend(Box::new(Trend {
                time: now_rfc3339(),
                machine: self.machine.clone(),
                state: self.effective().0,
                sequence: self.last_seq,
                indicators: self.last.clone(),
            })));
        }
        let Some(p) = &mut self.proc else { return };
        let j = match p.revolution(&rev, self.fs, &c, &self.machine) {
            Outcome::Template => return,
            Outcome::Learning(ind) => {
                self.last = *ind;
                return;
            }
            Outcome::Judged(j) => j,
        };
        self.resync = false;
        let Judgement {
            ind,
            thresholds,
            exceed,
            below,
        } = *j;
        let danger = exceed
            && ind
                .estimated_depth_mm
                .is_none_or(|q| q >= c.danger_depth_mm);
        let [m, n] = c.persistence;
        self.history.push_back((exceed, danger));
        while self.history.len() > n {
            self.history.pop_front();
        }
        let n_exceed = self.history.iter().filter(|h| h.0).count();
        let n_danger = self.history.iter().filter(|h| h.1).count();
        let level = if n_danger >= m {
            Some(State::Danger)
        } else if n_exceed >= m {
            Some(State::Alert)
        } else {
            None
        };
        self.below_clear = if below { self.below_clear + 1 } else { 0 };
        if let Some(l) = level
            && self.latched.is_none_or(|x| l > x)
        {
            self.latched = Some(l);
            self.acked = false;
            self.latched_reason = match l {
                State::Danger => format!(
                    "estimated crack depth {:.2} mm >= {} mm in {n_danger} of the last {n} revolutions",
                    ind.estimated_depth_mm.unwrap_or(f64::NAN),
                    c.danger_depth_mm
                ),
                _ => format!(
                    "residual above the setpoint in {n_exceed} of the last {n} revolutions (z of peak power fast {:.1}, slow {:.1}; of matched filter fast {:.1}, slow {:.1}; setpoints {} sigma fast, {} sigma slow)",
                    ind.z_fast,
                    ind.z_slow,
                    ind.z_matched_fast,
                    ind.z_matched_slow,
                    c.alert_sigma,
                    c.alert_sigma_slow
                ),
            };
        }
        self.thresholds = thresholds;
        self.last = ind;
        self.release_if_cleared();
        self.emit_if_changed(out);
    }

    /// The state now and why.
    fn effective(&self) -> (State, String) {
        if self.stale {
            return (
                State::NotOk,
                format!("no frame for more than {} s", self.cfg.frame_deadline_s),
            );
        }
        if self.last_frame_at.is_none() {
            return (State::NotOk, "waiting for frames".into());
        }
        if let Some(f) = &self.op_fault {
            return (State::NotOk, f.clone());
        }
        let Some(p) = &self.proc else {
            let (s, l) = self.wanted.unwrap_or(self.last_op);
            return (
                State::NotOk,
                format!("reference not ready: preparing the healthy model at {s} rpm, {l} N·m"),
            );
        };
        if let Some(l) = p.learning() {
            return (
                State::NotOk,
                format!(
                    "learning the baseline: {} of {} template revolutions, {} of {} statistics revolutions",
                    l.template_seen().min(l.template_target),
                    l.template_target,
                    l.stored.len(),
                    l.stats_target
                ),
            );
        }
        if self.resync {
            return (State::NotOk, "resynchronising after an interruption".into());
        }
        match self.latched {
            Some(l) if self.below_clear >= self.cfg.clear_revolutions => (
                l,
                format!(
                    "{} (condition cleared, awaiting acknowledgement)",
                    self.latched_reason
                ),
            ),
            Some(l) => (l, self.latched_reason.clone()),
            None => (State::Ok, "no crack indication".into()),
        }
    }

    fn record(
        &self,
        event: &'static str,
        state: State,
        prev: State,
        reason: String,
    ) -> StateChange {
        StateChange {
            time: now_rfc3339(),
            machine: self.machine.clone(),
            event,
            state,
            previous_state: prev,
            reason,
            sequence: self.last_seq,
            sample_index: self.last_sample,
            speed_rpm: self.last_op.0,
            load_nm: self.last_op.1,
            estimated_depth_mm: self.last.estimated_depth_mm,
            depth_range_mm: self.last.depth_range_mm,
            indicators: self.last.clone(),
            thresholds: self.thresholds,
        }
    }

    fn emit_if_changed(&mut self, out: &mut Vec<Event>) {
        let (state, reason) = self.effective();
        if state != self.reported {
            let rec = self.record("state_change", state, self.reported, reason);
            tracing::info!(machine = %self.machine, state = state.as_str(), previous = self.reported.as_str(), reason = %rec.reason, "state change");
            self.reported = state;
            out.push(Event::Change(Box::new(rec)));
        }
    }

    /// Status snapshot.
    pub fn status(&self) -> Status {
        let (state, reason) = self.effective();
        Status {
            machine: self.machine.clone(),
            state,
            reason,
            baseline_ready: self.baseline().is_some(),
            frames_processed: self.frames,
            gaps_seen: self.gaps,
            revolutions: self.revolutions,
            reference_speed_rpm: self.proc.as_ref().map(|p| p.reference.speed_rpm),
            indicators: self.last.clone(),
            acknowledged: self.acked,
        }
    }
}

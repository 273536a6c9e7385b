//! The alarm side of the monitor's state machine: M-of-N persistence over judged
//! revolutions, the latch that holds a raised alarm until it has cleared *and* been
//! acknowledged, and the reasons a state is in force. Reasons are small values, formatted
//! only when a state change or a status reply needs the text.

use super::reason_code::ReasonCode;
use super::state::State;
use std::collections::VecDeque;
use std::fmt;

/// Why an alarm was raised (captured when it was latched).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AlarmCause {
    /// The lower end of the depth estimate's range (`depth_mm`) passed the DANGER
    /// setpoint in `count` of `of` revolutions.
    Danger {
        depth_mm: f64,
        setpoint_mm: f64,
        count: usize,
        of: usize,
    },
    /// A decision statistic passed its ALERT setpoint in `count` of `of` revolutions.
    Alert {
        count: usize,
        of: usize,
        /// The judge's decision statistics at that revolution.
        statistics: Statistics,
    },
}

/// The decision statistics a judgement names in its ALERT reason: their names, their z
/// (baseline σ) and their setpoints (σ). Fixed size, so a judgement allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Statistics {
    /// What the statistics are of ("residual", "synchronous average").
    pub signal: &'static str,
    pub names: &'static [&'static str],
    /// The first `names.len()` places are used; the rest NaN.
    pub z: [f64; STATISTIC_SLOTS],
    pub sigma: [f64; STATISTIC_SLOTS],
}

/// Places in [`Statistics`]: the most decision statistics a judge names.
pub const STATISTIC_SLOTS: usize = 10;

/// `v` in the first places of a [`Statistics`] array, NaN after.
pub fn slots(v: &[f64]) -> [f64; STATISTIC_SLOTS] {
    std::array::from_fn(|i| v.get(i).copied().unwrap_or(f64::NAN))
}

impl fmt::Display for AlarmCause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            AlarmCause::Danger {
                depth_mm,
                setpoint_mm,
                count,
                of,
            } => write!(
                f,
                "crack depth at least {depth_mm:.2} mm (lower end of the estimate's range) >= {setpoint_mm} mm in {count} of the last {of} revolutions"
            ),
            AlarmCause::Alert {
                count,
                of,
                statistics: s,
            } => {
                write!(
                    f,
                    "{} above the setpoint in {count} of the last {of} revolutions (z of",
                    s.signal
                )?;
                for (i, name) in s.names.iter().enumerate() {
                    let sep = if i == 0 { "" } else { "," };
                    write!(f, "{sep} {name} {:.1} (setpoint {})", s.z[i], s.sigma[i])?;
                }
                write!(f, ")")
            }
        }
    }
}

/// Why the monitor is in the state it reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reason {
    /// No frame has arrived yet.
    WaitingForFrames,
    /// Frames stopped for longer than the deadline.
    NoFrames { deadline_s: f64 },
    /// The daemon's iceoryx2 services were removed underneath it and are being
    /// recreated (what it reads or reports meanwhile cannot be trusted to arrive).
    ServicesLost,
    /// The latest frame cannot be judged (what is wrong with it).
    MalformedFrame(super::frame_fault::FrameFault),
    /// The tachometer reads a speed outside the modelled range.
    SpeedOutOfRange { speed_rpm: f64, range: [f64; 2] },
    /// The healthy model for this operating point is being built.
    PreparingReference { speed_rpm: f64, load_nm: f64 },
    /// The baseline is being learnt.
    Learning {
        template_seen: usize,
        template_target: usize,
        stats_seen: usize,
        stats_target: usize,
    },
    /// The averages restart after an interruption (which one).
    Resynchronising(Interruption),
    /// Judging, nothing found, but the baselines of two loads differ by a crack's
    /// signature (`detect::cross_load`): a crack was probably present while they were
    /// learnt, so "nothing found" cannot be trusted.
    SuspectBaseline {
        loads_nm: [f64; 2],
        z: f64,
        /// z from which the evidence makes the state NOT_OK, and ALERT.
        setpoints: [f64; 2],
        depth_range_mm: Option<[f64; 2]>,
    },
    /// Judging, nothing found.
    NoCrackIndication,
    /// A latched alarm; `cleared`: its condition is gone, it awaits acknowledgement.
    Alarm { cause: AlarmCause, cleared: bool },
    /// An operator acknowledged (the alarm-log line of the acknowledgement).
    Acknowledged,
}

impl Reason {
    /// This reason's code.
    pub fn code(&self) -> ReasonCode {
        match self {
            Reason::WaitingForFrames => ReasonCode::WaitingForFrames,
            Reason::NoFrames { .. } => ReasonCode::NoFrames,
            Reason::ServicesLost => ReasonCode::ServicesLost,
            Reason::MalformedFrame(_) => ReasonCode::MalformedFrame,
            Reason::SpeedOutOfRange { .. } => ReasonCode::SpeedOutOfRange,
            Reason::PreparingReference { .. } => ReasonCode::PreparingReference,
            Reason::Learning { .. } => ReasonCode::Learning,
            Reason::Resynchronising(_) => ReasonCode::Resynchronising,
            Reason::SuspectBaseline { .. } => ReasonCode::SuspectBaseline,
            Reason::NoCrackIndication => ReasonCode::NoCrackIndication,
            Reason::Alarm { cleared: true, .. } => ReasonCode::AlarmCleared,
            Reason::Alarm {
                cause: AlarmCause::Danger { .. },
                ..
            } => ReasonCode::Danger,
            Reason::Alarm {
                cause: AlarmCause::Alert { .. },
                ..
            } => ReasonCode::Alert,
            Reason::Acknowledged => ReasonCode::Acknowledged,
        }
    }
}

/// What interrupted the stream of judged revolutions (the averages restart after it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Interruption {
    /// Frames missing from the sequence.
    Gap { lost: u64 },
    /// The sequence went back (a new publisher, or a replay).
    Restarted { sequence: u64, after: u64 },
    /// A frame whose speed or load was off the reference's operating point (a glitch,
    /// or the start of a change).
    OffPoint { speed_rpm: f64, load_nm: f64 },
    /// A speed outside the modelled range.
    OffRange,
    /// A frame that could not be judged.
    Malformed,
    /// No frame within the deadline.
    NoFrames,
    /// The daemon's iceoryx2 services were lost.
    ServicesLost,
}

impl fmt::Display for Interruption {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Interruption::Gap { lost } => write!(f, "a sequence gap ({lost} frames lost)"),
            Interruption::Restarted { sequence, after } => {
                write!(
                    f,
                    "the stream restarted (sequence {sequence} after {after})"
                )
            }
            Interruption::OffPoint { speed_rpm, load_nm } => write!(
                f,
                "a frame off the reference's operating point ({speed_rpm:.1} rpm, {load_nm:.1} N·m)"
            ),
            Interruption::OffRange => f.write_str("a speed outside the modelled range"),
            Interruption::Malformed => f.write_str("a malformed frame"),
            Interruption::NoFrames => f.write_str("a stall of the frames"),
            Interruption::ServicesLost => f.write_str("the iceoryx2 services were recreated"),
        }
    }
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Reason::WaitingForFrames => f.write_str("waiting for frames"),
            Reason::NoFrames { deadline_s } => write!(f, "no frame for more than {deadline_s} s"),
            Reason::MalformedFrame(fault) => write!(f, "malformed frame: {fault}"),
            Reason::ServicesLost => f.write_str(
                "iceoryx2 services removed underneath the detector (files deleted from /dev/shm); recreating them",
            ),
            Reason::SpeedOutOfRange {
                speed_rpm,
                range: [lo, hi],
            } => write!(
                f,
                "speed {speed_rpm:.1} rpm outside the modelled range {lo}..{hi} rpm"
            ),
            Reason::PreparingReference { speed_rpm, load_nm } => write!(
                f,
                "reference not ready: preparing the healthy model at {speed_rpm} rpm, {load_nm} N·m"
            ),
            Reason::Learning {
                template_seen,
                template_target,
                stats_seen,
                stats_target,
            } => write!(
                f,
                "learning the baseline: {template_seen} of {template_target} template revolutions, {stats_seen} of {stats_target} statistics revolutions"
            ),
            Reason::Resynchronising(why) => write!(f, "resynchronising after {why}"),
            Reason::SuspectBaseline {
                loads_nm: [a, b],
                z,
                setpoints: [suspect, alert],
                depth_range_mm,
            } => {
                write!(
                    f,
                    "baseline suspect: the templates learnt at {a:.1} and {b:.1} N·m differ by a crack's signature (z {z:.1}; suspect from {suspect}, ALERT from {alert}); a crack was probably present while learning"
                )?;
                if let Some([lo, hi]) = depth_range_mm {
                    write!(f, " ({lo:.2}-{hi:.2} mm deep)")?;
                }
                f.write_str(": inspect the gear, then relearn (remove the --baseline file)")
            }
            Reason::NoCrackIndication => f.write_str("no crack indication"),
            Reason::Alarm {
                cause,
                cleared: false,
            } => write!(f, "{cause}"),
            Reason::Alarm {
                cause,
                cleared: true,
            } => write!(f, "{cause} (condition cleared, awaiting acknowledgement)"),
            Reason::Acknowledged => f.write_str("operator acknowledged"),
        }
    }
}

/// One judged revolution's verdict, as the latch takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// Some statistic above its ALERT setpoint.
    pub exceed: bool,
    /// Above the ALERT setpoint with a depth estimate at or past the DANGER setpoint.
    pub danger: bool,
    /// Every statistic below its clear level.
    pub below: bool,
}

/// M-of-N persistence and the latched alarm.
#[derive(Debug, Clone, Default)]
pub struct AlarmLatch {
    /// (exceed, danger) of the last N judged revolutions.
    history: VecDeque<(bool, bool)>,
    /// Judged revolutions in a row with every statistic below its clear level.
    below_clear: usize,
    latched: Option<(State, AlarmCause)>,
    acked: bool,
}

impl AlarmLatch {
    /// Takes one judged revolution. `alert` and `danger` = [M, N]: a level is reached
    /// when M of the last N revolutions reach it (a sequential statistic is its own
    /// persistence: [1, 1]). `cause` describes the level for the log; it is asked for
    /// only when the latch rises. Returns true when the latch rose.
    pub fn judge(
        &mut self,
        v: Verdict,
        [alert, danger]: [[usize; 2]; 2],
        clear_revolutions: usize,
        cause: impl FnOnce(State, usize, usize) -> AlarmCause,
    ) -> bool {
        let n = alert[1].max(danger[1]);
        self.history.push_back((v.exceed, v.danger));
        while self.history.len() > n {
            self.history.pop_front();
        }
        let last = |k: usize| self.history.iter().rev().take(k);
        let n_exceed = last(alert[1]).filter(|h| h.0).count();
        let n_danger = last(danger[1]).filter(|h| h.1).count();
        let level = if n_danger >= danger[0] {
            Some((State::Danger, n_danger, danger[1]))
        } else if n_exceed >= alert[0] {
            Some((State::Alert, n_exceed, alert[1]))
        } else {
            None
        };
        self.below_clear = if v.below { self.below_clear + 1 } else { 0 };
        let mut rose = false;
        if let Some((l, count, of)) = level
            && self.latched.is_none_or(|(x, _)| l > x)
        {
            self.latched = Some((l, cause(l, count, of)));
            self.acked = false;
            rose = true;
        }
        self.release_if_cleared(clear_revolutions);
        rose
    }

    /// Operator acknowledgement: the latch opens once its condition has cleared for
    /// `clear_revolutions` (now or later).
    pub fn acknowledge(&mut self, clear_revolutions: usize) {
        self.acked = true;
        self.release_if_cleared(clear_revolutions);
    }

    fn release_if_cleared(&mut self, clear_revolutions: usize) {
        if self.latched.is_some() && self.acked && self.below_clear >= clear_revolutions {
            self.latched = None;
        }
    }

    /// Forgets the persistence history (after an interruption the averages restart;
    /// old verdicts must not combine with new ones). The latch stays.
    pub fn forget_history(&mut self) {
        self.history.clear();
    }

    /// The latched alarm, as (state, reason), or `None` when nothing is latched.
    pub fn latched(&self, clear_revolutions: usize) -> Option<(State, Reason)> {
        self.latched.map(|(s, cause)| {
            (
                s,
                Reason::Alarm {
                    cause,
                    cleared: self.below_clear >= clear_revolutions,
                },
            )
        })
    }

    /// Acknowledged since the last alarm was raised.
    pub fn acknowledged(&self) -> bool {
        self.acked
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXCEED: Verdict = Verdict {
        exceed: true,
        danger: false,
        below: false,
    };
    const DANGER: Verdict = Verdict {
        exceed: true,
        danger: true,
        below: false,
    };
    const QUIET: Verdict = Verdict {
        exceed: false,
        danger: false,
        below: true,
    };

    fn alert_cause(_: State, count: usize, of: usize) -> AlarmCause {
        AlarmCause::Alert {
            count,
            of,
            statistics: Statistics {
                signal: "residual",
                names: &["peak power fast", "peak power slow"],
                z: slots(&[1.0, 1.0]),
                sigma: slots(&[10.0, 6.0]),
            },
        }
    }

    fn state(l: &AlarmLatch) -> Option<State> {
        l.latched(3).map(|(s, _)| s)
    }

    /// Two of three revolutions raise ALERT; one alone does not.
    #[test]
    fn persistence_needs_m_of_n() {
        let mut l = AlarmLatch::default();
        assert!(!l.judge(EXCEED, [[2, 3]; 2], 3, alert_cause));
        assert_eq!(state(&l), None);
        assert!(!l.judge(QUIET, [[2, 3]; 2], 3, alert_cause));
        assert!(l.judge(EXCEED, [[2, 3]; 2], 3, alert_cause));
        assert_eq!(state(&l), Some(State::Alert));
    }

    /// ALERT and DANGER keep their own persistence: a sequential statistic raises ALERT
    /// on one revolution ([1, 1]) while DANGER still needs 3 of the last 5.
    #[test]
    fn alert_and_danger_have_their_own_persistence() {
        let mut l = AlarmLatch::default();
        let rules = [[1, 1], [3, 5]];
        assert!(l.judge(DANGER, rules, 3, alert_cause));
        assert_eq!(state(&l), Some(State::Alert));
        assert!(!l.judge(DANGER, rules, 3, alert_cause));
        assert!(l.judge(DANGER, rules, 3, alert_cause));
        assert_eq!(state(&l), Some(State::Danger));
    }

    /// A latched alarm stays through quiet revolutions until acknowledged, and an
    /// acknowledgement before the condition clears releases it only once it has.
    #[test]
    fn latch_holds_until_cleared_and_acknowledged() {
        let mut l = AlarmLatch::default();
        l.judge(EXCEED, [[1, 1]; 2], 3, alert_cause);
        for _ in 0..5 {
            l.judge(QUIET, [[1, 1]; 2], 3, alert_cause);
        }
        let (s, r) = l.latched(3).unwrap();
        assert_eq!(s, State::Alert);
        assert!(r.to_string().ends_with("awaiting acknowledgement)"), "{r}");
        l.acknowledge(3);
        assert_eq!(state(&l), None);

        l.judge(EXCEED, [[1, 1]; 2], 3, alert_cause);
        l.acknowledge(3);
        assert_eq!(state(&l), Some(State::Alert), "not cleared yet");
        assert!(l.acknowledged());
        for _ in 0..2 {
            l.judge(QUIET, [[1, 1]; 2], 3, alert_cause);
        }
        assert_eq!(
            state(&l),
            Some(State::Alert),
            "two of three clear revolutions"
        );
        l.judge(QUIET, [[1, 1]; 2], 3, alert_cause);
        assert_eq!(state(&l), None, "released once cleared");
    }

    /// DANGER outranks a latched ALERT and clears the acknowledgement; a lower level
    /// does not replace a higher one.
    #[test]
    fn higher_level_replaces_lower_and_needs_a_new_acknowledgement() {
        let mut l = AlarmLatch::default();
        l.judge(EXCEED, [[1, 1]; 2], 3, alert_cause);
        l.acknowledge(3);
        let danger = |s: State, count, of| {
            assert_eq!(s, State::Danger);
            AlarmCause::Danger {
                depth_mm: 3.1,
                setpoint_mm: 2.5,
                count,
                of,
            }
        };
        assert!(l.judge(DANGER, [[1, 1]; 2], 3, danger));
        assert!(!l.acknowledged());
        assert!(!l.judge(EXCEED, [[1, 1]; 2], 3, alert_cause));
        let (s, r) = l.latched(3).unwrap();
        assert_eq!(s, State::Danger);
        assert_eq!(
            r.to_string(),
            "crack depth at least 3.10 mm (lower end of the estimate's range) >= 2.5 mm in 1 of the last 1 revolutions"
        );
    }

    /// Forgetting the history keeps the latch but restarts persistence.
    #[test]
    fn forgetting_history_restarts_persistence_only() {
        let mut l = AlarmLatch::default();
        l.judge(EXCEED, [[2, 3]; 2], 3, alert_cause);
        l.forget_history();
        assert!(!l.judge(EXCEED, [[2, 3]; 2], 3, alert_cause));
        assert!(l.judge(EXCEED, [[2, 3]; 2], 3, alert_cause));
        l.forget_history();
        assert_eq!(state(&l), Some(State::Alert));
    }
}

//! Scoring alarm lines against a known crack onset: the first alarm (ALERT or DANGER)
//! and the first DANGER at or after the onset, as samples and as driven-gear revolutions
//! from it, and every alarm raised before it (or in a run with no crack) as a false
//! alarm. One scorer for the offline evaluation (`offline::run`) and the demo, so that
//! their delays and false alarms mean the same thing.

use super::state::{EventKind, State, StateChange};

/// The score of one run so far.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Score {
    /// Sample rate of the stream (Hz): sample indices to seconds.
    fs: f64,
    /// When the crack appeared (s of stream time); `None`: a healthy run.
    onset_s: Option<f64>,
    /// The first alarm and the first DANGER at or after the onset: (sample index,
    /// driven-gear revolutions after the onset).
    pub first_alarm: Option<(u64, f64)>,
    pub first_danger: Option<(u64, f64)>,
    /// Alarms raised before the onset, or with no crack.
    pub false_alarms: usize,
}

impl Score {
    /// A score for a stream sampled at `fs` Hz, with no onset yet.
    pub fn new(fs: f64) -> Self {
        Self {
            fs,
            ..Self::default()
        }
    }

    /// Sets (or clears) the onset, in seconds of stream time.
    pub fn set_onset_s(&mut self, onset_s: Option<f64>) {
        self.onset_s = onset_s;
    }

    /// Sets the onset at a sample index.
    pub fn set_onset_sample(&mut self, sample: u64) {
        self.onset_s = Some(sample as f64 / self.fs);
    }

    /// Takes one alarm-log line; `driven_hz` is the driven gear's rotation rate at that
    /// moment (revolutions per second). Only state changes into ALERT or DANGER count.
    pub fn observe(&mut self, c: &StateChange, driven_hz: f64) {
        if c.event != EventKind::StateChange || !matches!(c.state, State::Alert | State::Danger) {
            return;
        }
        let t = c.sample_index as f64 / self.fs;
        match self.onset_s {
            Some(on) if t >= on => {
                let at = (c.sample_index, (t - on) * driven_hz);
                self.first_alarm.get_or_insert(at);
                if c.state == State::Danger {
                    self.first_danger.get_or_insert(at);
                }
            }
            _ => self.false_alarms += 1,
        }
    }

    /// Driven-gear revolutions from the onset to the first alarm.
    pub fn alert_delay_revolutions(&self) -> Option<f64> {
        self.first_alarm.map(|a| a.1)
    }

    /// Driven-gear revolutions from the onset to the first DANGER.
    pub fn danger_delay_revolutions(&self) -> Option<f64> {
        self.first_danger.map(|a| a.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::{Indicators, Thresholds};

    fn line(state: State, sample_index: u64) -> StateChange {
        StateChange {
            time: String::new(),
            machine: "m".into(),
            channel: None,
            event: EventKind::StateChange,
            state,
            previous_state: State::Ok,
            reason: String::new(),
            reason_code: Default::default(),
            sequence: 0,
            sample_index,
            speed_rpm: 1000.0,
            load_nm: 50.0,
            estimated_depth_mm: None,
            depth_range_mm: None,
            stiffness_loss_pct: None,
            stiffness_loss_range_pct: None,
            indicators: Indicators::default(),
            thresholds: Thresholds::default(),
        }
    }

    /// At 10 kHz with the onset at 4 s and the driven gear at 10 rev/s: an ALERT 0.5 s
    /// before the onset is false, one 1.2 s after it is 12 revolutions late, a later
    /// DANGER 2 s after it 20; returns to OK and a second ALERT change nothing.
    #[test]
    fn delays_from_the_onset_and_false_alarms_before_it() {
        let mut s = Score::new(10_000.0);
        s.set_onset_s(Some(4.0));
        s.observe(&line(State::Alert, 35_000), 10.0);
        s.observe(&line(State::Ok, 38_000), 10.0);
        s.observe(&line(State::Alert, 52_000), 10.0);
        s.observe(&line(State::Danger, 60_000), 10.0);
        s.observe(&line(State::Alert, 70_000), 10.0);
        assert_eq!(s.false_alarms, 1);
        assert!((s.alert_delay_revolutions().unwrap() - 12.0).abs() < 1e-9);
        assert!((s.danger_delay_revolutions().unwrap() - 20.0).abs() < 1e-9);
        assert_eq!(s.first_alarm.unwrap().0, 52_000);
        // A healthy run: every alarm is false.
        let mut h = Score::new(10_000.0);
        h.observe(&line(State::Danger, 1), 10.0);
        assert_eq!((h.false_alarms, h.first_alarm), (1, None));
    }
}

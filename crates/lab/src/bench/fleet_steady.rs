//! Many monitors in steady state judged one after another on one thread, as a
//! detector's worker thread judges its machines: what the fleet compute bench (the
//! "interleaved" lines of `cargo bench --bench detector`) measures. Alone, a monitor's
//! state stays in the core's caches from one frame to the next; with hundreds judged in
//! turn, each frame finds its own monitor's state evicted by the others', which is what
//! a detector carrying many machines pays and what a lone monitor's figure hides.
//!
//! Every monitor starts from the one learnt by [`SteadyMonitor`] (its reference, shared,
//! and a copy of its baseline) and is fed the same replayed frames.

use super::roofline::FftUnit;
use super::steady::SteadyMonitor;
use gearwatch_config::Config;
use gearwatch_detect::{Event, FrameIn, Monitor, State};
use gearwatch_model::rotor::SimError;

/// Frames each monitor is fed after it takes the baseline, before it counts as steady:
/// enough for the slow average's window to fill, so every later revolution does the
/// full decision.
const WARM_FRAMES: u64 = 400;

/// `count` monitors past learning, and the frames that feed them all.
pub struct SteadyFleet {
    source: SteadyMonitor,
    monitors: Vec<Monitor>,
    /// Each monitor's samples are the frame's times this (1: the frame as it is).
    gains: Vec<f32>,
    scaled: Vec<f32>,
    events: Vec<Event>,
}

impl SteadyFleet {
    /// Learns one baseline, then makes `count` monitors from it and warms them.
    pub fn new(cfg: &Config, count: usize) -> Result<Self, SimError> {
        let source = SteadyMonitor::new(cfg, 1024)?;
        let reference = source
            .monitor
            .reference()
            .cloned()
            .ok_or_else(|| SimError::Invalid("the learnt monitor has no reference".into()))?;
        let baseline = source
            .monitor
            .baseline()
            .cloned()
            .ok_or_else(|| SimError::Invalid("the learnt monitor has no baseline".into()))?;
        let monitors = (0..count)
            .map(|i| Monitor::new(&format!("fleet{i}"), cfg.detector.clone()))
            .collect();
        let mut f = Self {
            source,
            monitors,
            gains: vec![1.0; count],
            scaled: Vec::new(),
            events: Vec::new(),
        };
        for _ in 0..WARM_FRAMES {
            f.source.prepare();
            f.push_all();
            // A monitor asks for its reference once it has seen a frame's operating
            // point; it gets the learnt one's, with its baseline, as a daemon would
            // give a stored baseline.
            for m in &mut f.monitors {
                if m.wanted_reference().is_some() {
                    m.set_reference(reference.clone(), Some(baseline.clone()));
                }
            }
        }
        if let Some(m) = f.monitors.iter().find(|m| m.state() == State::NotOk) {
            return Err(SimError::Invalid(format!(
                "monitor {} not judging after {WARM_FRAMES} frames: {}",
                m.machine,
                m.status().reason
            )));
        }
        Ok(f)
    }

    /// Monitors in the fleet.
    pub fn len(&self) -> usize {
        self.monitors.len()
    }

    /// True for a fleet of none.
    pub fn is_empty(&self) -> bool {
        self.monitors.is_empty()
    }

    /// Monitor `i`.
    pub fn monitor(&self, i: usize) -> &Monitor {
        &self.monitors[i]
    }

    /// From the next frame on, monitor `i` gets the frames' samples times `gain` (a
    /// machine unlike the others, for checking that monitors judged in turn do not
    /// reach one another's state).
    pub fn set_gain(&mut self, i: usize, gain: f32) {
        self.gains[i] = gain;
    }

    /// Writes the next frame's payload (outside a bench's timing).
    pub fn prepare(&mut self) {
        self.source.prepare();
    }

    /// Hands the prepared frame to every monitor in turn: one frame period of a worker
    /// thread carrying them all. Returns the revolutions judged.
    pub fn push_all(&mut self) -> u64 {
        let (h, samples) = self.source.prepared();
        let f = super::steady::frame_in(&h, samples);
        let now = h.first_sample as f64 / h.sample_rate_hz;
        let mut revs = 0;
        for (m, &g) in self.monitors.iter_mut().zip(&self.gains) {
            let before = m.revolutions();
            self.events.clear();
            if g == 1.0 {
                m.push_frame(&f, now, &mut self.events);
            } else {
                self.scaled.clear();
                self.scaled.extend(samples.iter().map(|v| v * g));
                let f = FrameIn {
                    samples: &self.scaled,
                    ..f
                };
                m.push_frame(&f, now, &mut self.events);
            }
            revs += m.revolutions() - before;
        }
        self.source.advance();
        revs
    }
}

/// Per monitor-frame cost of a fleet judged in turn, in the same run's FFT units.
#[derive(Debug, Clone, Copy)]
pub struct Interleaved {
    /// Monitors judged in turn.
    pub monitors: usize,
    /// Median seconds per monitor-frame over the rounds.
    pub per_frame_s: f64,
    /// Median, lowest and highest ratio of a round's monitor-frame to its FFT.
    pub fft_units: [f64; 3],
}

/// Times `rounds` rounds, each every monitor given `frames` frames in turn and then
/// 2000 FFTs on the same core (the ratio taken per round, as the lone monitor's bench).
pub fn time_interleaved(fleet: &mut SteadyFleet, rounds: usize, frames: usize) -> Interleaved {
    let mut unit = FftUnit::default();
    let (mut per, mut ratio) = (Vec::new(), Vec::new());
    for _ in 0..rounds.max(1) {
        let mut total = std::time::Duration::ZERO;
        for _ in 0..frames.max(1) {
            fleet.prepare();
            let t = std::time::Instant::now();
            fleet.push_all();
            total += t.elapsed();
        }
        let f = total.as_secs_f64() / (frames.max(1) * fleet.len().max(1)) as f64;
        per.push(f);
        ratio.push(f / unit.time(2000));
    }
    per.sort_by(f64::total_cmp);
    ratio.sort_by(f64::total_cmp);
    Interleaved {
        monitors: fleet.len(),
        per_frame_s: per[per.len() / 2],
        fft_units: [ratio[ratio.len() / 2], ratio[0], ratio[ratio.len() - 1]],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Monitors judged in turn on one thread share the process's plans and pooled work
    /// buffers; none may reach another's state through them. Of four monitors from one
    /// baseline fed the same frames, the second gets them 30 % stronger (so it alarms
    /// and its buffers hold other numbers): the first, third and fourth must still agree
    /// bit for bit on every indicator of every revolution, though the third always
    /// works right after the second.
    #[test]
    fn monitors_judged_in_turn_do_not_reach_one_another() {
        let mut f = SteadyFleet::new(&Config::embedded(), 4).expect("steady fleet");
        f.set_gain(1, 1.3);
        let mut differed = false;
        // Compared as printed: every value's shortest round-trip text, so equal text is
        // equal bits, and NaN (an indicator not computed) equals NaN.
        let text = |f: &SteadyFleet, i: usize| format!("{:?}", f.monitor(i).indicators());
        for _ in 0..150 {
            f.prepare();
            f.push_all();
            let a = text(&f, 0);
            assert_eq!(a, text(&f, 2), "after the stronger machine");
            assert_eq!(a, text(&f, 3));
            differed |= a != text(&f, 1);
        }
        assert!(
            differed,
            "the stronger machine's indicators were never other"
        );
    }
}

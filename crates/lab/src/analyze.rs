//! A recording judged offline by the same [`Monitor`] the detector daemon runs: the
//! recording is cut into frames as the simulator sends them (1024 samples, angles at
//! each frame's first sample, the speed a tachometer would report over the frame), and
//! the monitor is given references and stored baselines as the daemon gives them. The
//! output is the daemon's alarm lines ([`StateChange`] records) and a summary.

use crate::recording::{Channel, Recording, Track};
use gearwatch_detect::baselines::Baselines;
use gearwatch_detect::offline::{FRAME, Setup};
use gearwatch_detect::reference::{Reference, reference_for};
use gearwatch_detect::{Event, FrameIn, Monitor, State, StateChange};
use gearwatch_model::rotor::SimError;
use std::sync::Arc;

/// What a recording's judgement gave.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Analysis {
    /// Frames judged (whole frames of the angle track).
    pub frames: u64,
    /// Seconds of signal those frames span.
    pub seconds: f64,
    /// Driven-gear revolutions the monitor completed.
    pub revolutions: u64,
    /// The state at the end.
    pub final_state: State,
    /// Every state change and acknowledgement line, in order (the alarm log's lines).
    pub changes: Vec<StateChange>,
    /// Whether the judge started from a stored baseline (false: it learnt one from the
    /// recording's start).
    pub from_stored_baseline: bool,
}

/// One frame cut from a recording, as the simulator would have sent it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cut {
    /// Index of the frame's first sample in the recording's channels.
    pub start: usize,
    /// The header's `first_sample` (the recording's own count).
    pub first_sample: u64,
    /// Driving and driven angle at the first sample (rad).
    pub angles: [f64; 2],
    /// The speed a tachometer gives over the frame: the driving angle it advanced (rpm).
    pub speed_rpm: f64,
}

/// The whole frames of [`FRAME`] samples over an angle track (`analyze` judges them,
/// `gearctl replay` publishes them).
pub fn frames<'a>(rec: &'a Recording, track: &'a Track) -> impl Iterator<Item = Cut> + 'a {
    let n = track.driving.len() / FRAME;
    let fs = rec.sample_rate_hz;
    (0..n).map(move |k| {
        let i = k * FRAME;
        let end = (i + FRAME).min(track.driving.len() - 1);
        let start = track.first + i;
        Cut {
            start,
            first_sample: rec.first_sample + start as u64,
            angles: [track.driving[i], track.driven[i]],
            speed_rpm: (track.driving[end] - track.driving[i]) / ((end - i) as f64 / fs) * 60.0
                / std::f64::consts::TAU,
        }
    })
}

/// Judges channel `ch` of `rec` over `track` at load `load_nm`; `model_channel`: the
/// model's channel the recording's stands for (the healthy reference is computed
/// there). `baselines`: stored ones (the daemon's `--baseline` file), used where they
/// serve; without one the monitor learns from the recording, as the daemon would.
pub fn analyze(
    setup: &Setup,
    rec: &Recording,
    ch: &Channel,
    track: &Track,
    load_nm: f64,
    model_channel: usize,
    baselines: Option<&Baselines>,
) -> Result<Analysis, SimError> {
    let dc = &setup.detector;
    let mut mon = Monitor::new(&setup.machine, dc.clone());
    let fs = rec.sample_rate_hz;
    let mut reference: Option<Arc<Reference>> = None;
    let mut events = Vec::new();
    let mut out = Analysis {
        frames: 0,
        seconds: 0.0,
        revolutions: 0,
        final_state: State::NotOk,
        changes: Vec::new(),
        from_stored_baseline: false,
    };
    let mut x = Vec::with_capacity(FRAME);
    for (seq, c) in frames(rec, track).enumerate() {
        x.clear();
        x.extend(
            ch.values[c.start..c.start + FRAME]
                .iter()
                .map(|v| *v as f32),
        );
        let f = FrameIn {
            sequence: seq as u64,
            first_sample: c.first_sample,
            sample_rate_hz: fs,
            speed_rpm: c.speed_rpm,
            load_nm,
            angle_driving_rad: c.angles[0],
            angle_driven_rad: c.angles[1],
            hunting_known: track.hunting_known,
            samples: &x,
        };
        events.clear();
        mon.push_frame(&f, c.first_sample as f64 / fs, &mut events);
        if let Some(wanted) = mon.wanted_reference() {
            let stored = baselines
                .and_then(|b| b.for_point(wanted.0, wanted.1, None, dc))
                .map(|(b, _)| b.clone());
            let point = stored.as_ref().map_or(wanted, |b| (b.speed_rpm, b.load_nm));
            let r = match &reference {
                Some(r) if (r.speed_rpm, r.load_nm) == point => Arc::clone(r),
                _ => reference_for(&setup.gearbox, dc, point, model_channel)?,
            };
            reference = Some(Arc::clone(&r));
            let bins = r.bins;
            let stored = stored.filter(|b| b.bins == bins);
            out.from_stored_baseline |= stored.is_some();
            mon.set_reference(r, stored);
        }
        for e in &events {
            if let Event::Change(c) = e {
                out.changes.push((**c).clone());
            }
        }
        out.frames += 1;
    }
    out.seconds = out.frames as f64 * FRAME as f64 / fs;
    let st = mon.status();
    out.revolutions = st.revolutions;
    out.final_state = st.state;
    Ok(out)
}

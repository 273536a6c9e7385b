//! Shaft angles from once-per-revolution key phasors in a live frame stream: what the
//! detector does with frames that carry a key-phasor channel per shaft instead of
//! exact angles (the frame header's tach flag).
//!
//! Each shaft's pulses are found as [`super::tach::pulse_instants`] finds them (rising
//! crossings of a threshold, linearly interpolated, re-armed a tenth of the signal's
//! span below it), carried across frames, and the angle between pulses is the same cubic
//! Hermite as [`super::tach::angles`]: exact at the pulses, slopes from the neighbouring
//! intervals. A frame is handed on once the angles at its first sample are known, that is
//! once the second pulse after it has arrived (a frame or two later).
//!
//! Two key phasors for exact angles: a pulse count gives a shaft's angle up to a whole number
//! of turns since the count began. The driven gear's teeth are its angle modulo 2π, but
//! which revolution of the hunting cycle it is in (the per-revolution template's slot)
//! needs the other shaft's phase too: with θ_driving = θ_driven·z_driven/z_driving, adding
//! M turns to the driven count is consistent with a whole number of driving turns only
//! for M a multiple of L = z_driving / gcd(z_driving, z_driven). Of the L candidates
//! (2π/L of driving angle apart, 32.7° at 55/75) the one that makes both phasors agree
//! fixes the count; a disagreement of more than a quarter of that spacing is refused
//! (the key angles or the teeth are wrong), not guessed.
//!
//! With the driven shaft's phasor alone ([`KeyFrame::driven_only`]) the driving angle
//! follows from the teeth (θ_driving = θ_driven·z_driven/z_driving: the mesh phase, all
//! the healthy model needs, is right whatever the count), and the count is taken as it
//! comes: the frames say so (`hunting_known` false), and the monitor finds the hunting
//! cycle's revolution by matching revolutions to its template.

use super::state::FrameIn;
use std::collections::VecDeque;
use std::f64::consts::TAU;

/// A key phasor's settings: the level its pulse rises through and the shaft's angle
/// (rad) at that instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeySpec {
    pub threshold: f64,
    pub angle_rad: f64,
}

/// One shaft's pulse train, followed across frames.
#[derive(Debug, Clone)]
struct PulseTrack {
    spec: KeySpec,
    /// The last sample seen (global index, value), to find a crossing on a frame edge.
    prev: Option<(u64, f64)>,
    armed: bool,
    span: (f64, f64),
    /// Pulse instants (global fractional sample index), oldest first.
    pulses: VecDeque<f64>,
    /// The count of `pulses[0]` since the phasor started.
    first_count: i64,
}

impl PulseTrack {
    fn new(spec: KeySpec) -> Self {
        Self {
            spec,
            prev: None,
            armed: false,
            span: (f64::INFINITY, f64::NEG_INFINITY),
            pulses: VecDeque::new(),
            first_count: 0,
        }
    }

    /// The frame's samples from global index `first`.
    fn push(&mut self, first: u64, x: &[f32]) {
        let th = self.spec.threshold;
        for (k, v) in x.iter().enumerate() {
            let v = *v as f64;
            self.span = (self.span.0.min(v), self.span.1.max(v));
            let i = first + k as u64;
            match self.prev {
                None => self.armed = v < th,
                Some((j, p)) => {
                    let rearm = th - 0.1 * (self.span.1 - self.span.0);
                    if self.armed && j + 1 == i && p < th && v >= th {
                        self.pulses.push_back(j as f64 + (th - p) / (v - p));
                        self.armed = false;
                    } else if !self.armed && v < rearm {
                        self.armed = true;
                    }
                }
            }
            self.prev = Some((i, v));
        }
    }

    /// The angle at global sample index `t` (rad, the first pulse's turn counted 0),
    /// known once the pulses around it are: two at or before it (the slope at the last
    /// of them), and two after. [`At::Never`] for an instant before the second pulse
    /// (later pulses cannot place it).
    fn angle_at(&self, t: f64) -> At {
        let n = self.pulses.len();
        let before = self.pulses.partition_point(|p| *p <= t);
        if before < 2 {
            return if before < n { At::Never } else { At::Wait };
        }
        let k = before - 1;
        if k + 2 >= n {
            return At::Wait;
        }
        let p = |i: usize| self.pulses[i];
        let slope = |i: usize| TAU * 2.0 / (p(i + 1) - p(i - 1));
        let (t0, t1) = (p(k), p(k + 1));
        let h = t1 - t0;
        let u = (t - t0) / h;
        let (m0, m1) = (slope(k) * h, slope(k + 1) * h);
        let (u2, u3) = (u * u, u * u * u);
        let a0 = TAU * (self.first_count + k as i64) as f64;
        At::Known(
            self.spec.angle_rad
                + (2.0 * u3 - 3.0 * u2 + 1.0) * a0
                + (u3 - 2.0 * u2 + u) * m0
                + (-2.0 * u3 + 3.0 * u2) * (a0 + TAU)
                + (u3 - u2) * m1,
        )
    }

    /// Forgets pulses no longer needed for instants from `t` on.
    fn trim(&mut self, t: f64) {
        while self.pulses.len() > 3 && self.pulses[2] <= t {
            self.pulses.pop_front();
            self.first_count += 1;
        }
    }
}

/// What a phasor knows of the angle at an instant.
#[derive(Debug, Clone, Copy, PartialEq)]
enum At {
    Known(f64),
    /// Not yet: the pulses after it have not arrived.
    Wait,
    /// Never: the instant precedes the phasor's second pulse.
    Never,
}

/// Frames a key-phasor stream may hold while waiting for pulses: 6.5 s at 10 kHz, four
/// turns of the driven shaft at 100 rpm of the driving one (55/75).
pub const MAX_WAITING: usize = 64;

/// Why key-phasor frames give no angles.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum KeyFault {
    /// The two phasors' phases fit no whole number of turns of each shaft.
    #[error(
        "the key phasors disagree by {off_deg:.1}° of the driving shaft at the best of the {hunting} hunting-cycle candidates (at most {tolerance_deg:.1}° allowed): check the key angles and the teeth"
    )]
    Disagree {
        off_deg: f64,
        tolerance_deg: f64,
        hunting: u32,
    },
    /// A phasor gave too few pulses for the frames waiting on it.
    #[error(
        "the {shaft} key phasor gave {pulses} pulse(s) in the last {frames} frames: is its channel or threshold right?"
    )]
    NoPulses {
        shaft: &'static str,
        pulses: usize,
        frames: usize,
    },
}

/// A frame waiting for its angles.
#[derive(Debug, Clone, Default)]
struct Pending {
    sequence: u64,
    first_sample: u64,
    sample_rate_hz: f64,
    speed_rpm: f64,
    load_nm: f64,
    samples: Vec<f32>,
}

/// One key-phasor frame as the header gives it: the monitored channel and each shaft's
/// phasor channel (driving, driven).
#[derive(Debug, Clone, Copy)]
pub struct KeyFrame<'a> {
    pub sequence: u64,
    pub first_sample: u64,
    pub sample_rate_hz: f64,
    pub speed_rpm: f64,
    pub load_nm: f64,
    pub samples: &'a [f32],
    pub keys: [&'a [f32]; 2],
    /// Only the driven shaft's phasor (`keys[1]`, `specs[1]`); the driving ones unused.
    pub driven_only: bool,
    pub specs: [KeySpec; 2],
}

/// Key-phasor frames in, frames with angles out, in order (a frame or two late).
#[derive(Debug, Clone)]
pub struct KeyAngles {
    teeth: [u32; 2],
    phasors: Option<[PulseTrack; 2]>,
    /// Turns added to each shaft's count once both agree (driving, driven).
    lock: Option<[i64; 2]>,
    /// The frames give the driven shaft's phasor only.
    driven_only: bool,
    queue: VecDeque<Pending>,
    spare: Vec<Vec<f32>>,
    last_sequence: Option<u64>,
}

impl KeyAngles {
    /// For a gear pair of `teeth` = [driving, driven].
    pub fn new(teeth: [u32; 2]) -> Self {
        Self {
            teeth,
            phasors: None,
            lock: None,
            driven_only: false,
            queue: VecDeque::new(),
            spare: Vec::new(),
            last_sequence: None,
        }
    }

    /// Frames queued for their angles.
    pub fn waiting(&self) -> usize {
        self.queue.len()
    }

    /// Takes one frame; hands every frame whose angles are now known to `out`. A
    /// sequence gap, a restarted source or changed key settings start over (the queued
    /// frames are dropped: the monitor sees the gap in the sequence numbers).
    pub fn push(&mut self, f: &KeyFrame, mut out: impl FnMut(&FrameIn)) -> Result<(), KeyFault> {
        let restart = self.last_sequence.is_some_and(|s| f.sequence != s + 1)
            || self.driven_only != f.driven_only
            || self
                .phasors
                .as_ref()
                .is_some_and(|p| p[0].spec != f.specs[0] || p[1].spec != f.specs[1]);
        if restart || self.phasors.is_none() {
            self.phasors = Some(f.specs.map(PulseTrack::new));
            self.driven_only = f.driven_only;
            self.lock = self.driven_only.then_some([0, 0]);
            while let Some(p) = self.queue.pop_front() {
                self.spare.push(p.samples);
            }
        }
        self.last_sequence = Some(f.sequence);
        let phasors = self.phasors.as_mut().expect("set above");
        for (ph, x) in phasors.iter_mut().zip(f.keys) {
            ph.push(f.first_sample, x);
        }
        let mut samples = self.spare.pop().unwrap_or_default();
        samples.clear();
        samples.extend_from_slice(f.samples);
        self.queue.push_back(Pending {
            sequence: f.sequence,
            first_sample: f.first_sample,
            sample_rate_hz: f.sample_rate_hz,
            speed_rpm: f.speed_rpm,
            load_nm: f.load_nm,
            samples,
        });
        while let Some(front) = self.queue.front() {
            let t = front.first_sample as f64;
            let phasors = self.phasors.as_ref().expect("set above");
            let driving = match phasors[1].angle_at(t) {
                At::Known(b) if self.driven_only => {
                    At::Known(b * self.teeth[1] as f64 / self.teeth[0] as f64)
                }
                _ if self.driven_only => At::Known(0.0),
                _ => phasors[0].angle_at(t),
            };
            let (a, b) = match (driving, phasors[1].angle_at(t)) {
                (At::Known(a), At::Known(b)) => (a, b),
                (At::Never, _) | (_, At::Never) => {
                    // Before the phasors' second pulses: never placed, not judged.
                    let p = self.queue.pop_front().expect("front exists");
                    self.spare.push(p.samples);
                    continue;
                }
                _ => {
                    if self.queue.len() > MAX_WAITING {
                        let (shaft, ph) = if !self.driven_only
                            && phasors[0].pulses.len() < phasors[1].pulses.len()
                        {
                            ("driving", &phasors[0])
                        } else {
                            ("driven", &phasors[1])
                        };
                        let fault = KeyFault::NoPulses {
                            shaft,
                            pulses: ph.pulses.len(),
                            frames: self.queue.len(),
                        };
                        self.phasors = None;
                        self.last_sequence = None;
                        while let Some(p) = self.queue.pop_front() {
                            self.spare.push(p.samples);
                        }
                        return Err(fault);
                    }
                    break;
                }
            };
            let lock = match self.lock {
                Some(l) => l,
                None => {
                    let l = lock_turns(self.teeth, a, b);
                    if l.is_err() {
                        // Start over: the next frame tries again from fresh counts.
                        self.phasors = None;
                        self.last_sequence = None;
                        while let Some(p) = self.queue.pop_front() {
                            self.spare.push(p.samples);
                        }
                    }
                    let l = l?;
                    self.lock = Some(l);
                    l
                }
            };
            let p = self.queue.pop_front().expect("front exists");
            out(&FrameIn {
                sequence: p.sequence,
                first_sample: p.first_sample,
                sample_rate_hz: p.sample_rate_hz,
                speed_rpm: p.speed_rpm,
                load_nm: p.load_nm,
                angle_driving_rad: a + TAU * lock[0] as f64,
                angle_driven_rad: b + TAU * lock[1] as f64,
                hunting_known: !self.driven_only,
                samples: &p.samples,
            });
            self.spare.push(p.samples);
            let phasors = self.phasors.as_mut().expect("set above");
            phasors.iter_mut().for_each(|ph| ph.trim(t));
        }
        Ok(())
    }
}

/// The whole turns [driving, driven] to add to the phasors' counts so that the two
/// angles belong to one meshing pair: driven turns M in 0..L and the driving turns K
/// that bring θ_driving + 2πK nearest to (θ_driven + 2πM)·z_driven/z_driving.
fn lock_turns(teeth: [u32; 2], driving: f64, driven: f64) -> Result<[i64; 2], KeyFault> {
    let (z1, z2) = (teeth[0] as f64, teeth[1] as f64);
    let (mut a, mut b) = (teeth[0], teeth[1]);
    while b != 0 {
        (a, b) = (b, a % b);
    }
    let hunting = teeth[0] / a;
    let mut best = (f64::INFINITY, [0, 0]);
    for m in 0..hunting as i64 {
        let d = (driven + TAU * m as f64) * z2 / z1 - driving;
        let k = (d / TAU).round();
        let off = (d - TAU * k).abs();
        if off < best.0 {
            best = (off, [k as i64, m]);
        }
    }
    let tolerance = TAU / hunting as f64 / 4.0;
    if best.0 > tolerance {
        return Err(KeyFault::Disagree {
            off_deg: best.0.to_degrees(),
            tolerance_deg: tolerance.to_degrees(),
            hunting,
        });
    }
    Ok(best.1)
}

#[cfg(test)]
#[path = "tach_stream_tests.rs"]
mod tests;

//! Key-phasor angles in a frame stream against the exact angles they were made from.

use super::*;
use crate::tach::pulse_instants;
use gearwatch_model::signal::key_phasor::KeyPhasor;

const TEETH: [u32; 2] = [55, 75];
const FS: f64 = 10_000.0;
const N: usize = 1024;

/// The driving shaft at 1000 rpm with a ±0.3 % wander at 0.5 Hz, from `start` rad.
fn driving(i: f64, start: f64) -> f64 {
    let w = 1000.0 / 60.0 * TAU / FS;
    let (a, f) = (0.003, 0.5 / FS);
    start + w * (i + a / (TAU * f) * (1.0 - (TAU * f * i).cos()))
}

/// A key phasor whose edge starts at `key` (rad of its shaft).
fn phasor(theta: f64, key: f64) -> f32 {
    KeyPhasor::at(key).volts_at(theta) as f32
}

fn specs(keys: [f64; 2]) -> [KeySpec; 2] {
    keys.map(|k| KeySpec {
        threshold: KeyPhasor::at(k).threshold(),
        angle_rad: KeyPhasor::at(k).crossing_rad(),
    })
}

/// Frames `from..to` of a run starting at driving angle `start`: the key channels and
/// the exact angles at every frame's first sample.
struct Run {
    start: f64,
    keys: [f64; 2],
}

impl Run {
    fn angles(&self, i: f64) -> [f64; 2] {
        let a = driving(i, self.start);
        [a, a * TEETH[0] as f64 / TEETH[1] as f64]
    }
    fn channels(&self, seq: u64) -> [Vec<f32>; 2] {
        let first = seq as usize * N;
        [0, 1].map(|s| {
            (first..first + N)
                .map(|i| phasor(self.angles(i as f64)[s], self.keys[s]))
                .collect()
        })
    }
    fn frame<'a>(&self, seq: u64, x: &'a [f32], keys: &'a [Vec<f32>; 2]) -> KeyFrame<'a> {
        KeyFrame {
            sequence: seq,
            first_sample: seq * N as u64,
            sample_rate_hz: FS,
            speed_rpm: 1000.0,
            load_nm: 50.0,
            samples: x,
            keys: [&keys[0], &keys[1]],
            driven_only: false,
            specs: specs(self.keys),
        }
    }
}

/// (sequence, driving, driven) of every frame handed on.
fn feed(k: &mut KeyAngles, run: &Run, seqs: impl Iterator<Item = u64>) -> Vec<(u64, f64, f64)> {
    let x = vec![0.0f32; N];
    let mut out = Vec::new();
    for seq in seqs {
        let keys = run.channels(seq);
        k.push(&run.frame(seq, &x, &keys), |f| {
            out.push((f.sequence, f.angle_driving_rad, f.angle_driven_rad))
        })
        .unwrap();
    }
    out
}

/// The rebuilt angles at every frame's first sample equal the exact ones to a small
/// fraction of a mesh degree, modulo whole hunting cycles (what the per-revolution
/// template's slot needs): the driven angle off by a multiple of L = 11 turns, the
/// driving one by the same cycles' 15 turns. Frames come out in order, at most two
/// frames late. Whatever the driving shaft's angle when the stream is joined.
#[test]
fn key_phasor_angles_equal_the_exact_ones_modulo_hunting_cycles() {
    for start in [0.0, 3.0, 1234.5] {
        let run = Run {
            start,
            keys: [0.3, 5.1],
        };
        let mut k = KeyAngles::new(TEETH);
        let out = feed(&mut k, &run, 0..120);
        assert!(out.len() >= 115, "{} frames handed on", out.len());
        assert!(k.waiting() <= 2, "{} waiting", k.waiting());
        let mut worst = 0.0_f64;
        for (i, (seq, a, b)) in out.iter().enumerate() {
            assert!(i == 0 || *seq == out[i - 1].0 + 1, "out of order at {seq}");
            let [ta, tb] = run.angles((*seq as usize * N) as f64);
            let cycles_b = (tb - b) / (TAU * 11.0);
            let cycles_a = (ta - a) / (TAU * 15.0);
            assert!(
                (cycles_b - cycles_b.round()).abs() < 1e-3
                    && (cycles_a - cycles_a.round()).abs() < 1e-3
                    && cycles_a.round() == cycles_b.round(),
                "start {start}, frame {seq}: {cycles_a} and {cycles_b} hunting cycles off"
            );
            worst = worst.max((tb - b - TAU * 11.0 * cycles_b.round()).abs());
            worst = worst.max((ta - a - TAU * 15.0 * cycles_a.round()).abs());
        }
        // The edge is a 5-sample ramp, its crossing interpolated exactly: error from the
        // cubic between pulses under the wander, far below the 0.1° a mesh phase needs.
        assert!(worst < 2e-4, "start {start}: worst {worst:e} rad");
    }
}

/// The pulses found frame by frame are those of the whole train at once.
#[test]
fn pulses_found_across_frames_are_the_whole_trains() {
    let run = Run {
        start: 0.7,
        keys: [0.3, 5.1],
    };
    let mut ph = PulseTrack::new(specs(run.keys)[0]);
    let mut all = Vec::new();
    for seq in 0..40 {
        let c = run.channels(seq);
        ph.push(seq * N as u64, &c[0]);
        all.extend(c[0].iter().map(|v| *v as f64));
    }
    let whole = pulse_instants(&all, 2.5).unwrap();
    assert_eq!(ph.pulses.iter().copied().collect::<Vec<_>>(), whole);
}

/// Key angles that no pair of whole turns reconciles are refused, naming the
/// disagreement; a gap starts over (no frame from before it comes out after it).
#[test]
fn disagreeing_keys_are_refused_and_a_gap_starts_over() {
    let run = Run {
        start: 0.0,
        keys: [0.3, 5.1],
    };
    let x = vec![0.0f32; N];
    let mut k = KeyAngles::new(TEETH);
    let mut err = None;
    for seq in 0..10 {
        let keys = run.channels(seq);
        let mut f = run.frame(seq, &x, &keys);
        // The driven key claimed 10° off where it is.
        f.specs[1].angle_rad += 10f64.to_radians();
        if let Err(e) = k.push(&f, |_| {}) {
            err = Some(e);
            break;
        }
    }
    let e = err.expect("refused");
    assert!(e.to_string().contains("key phasors disagree"), "{e}");

    let mut k = KeyAngles::new(TEETH);
    let before = feed(&mut k, &run, 0..20);
    let after = feed(&mut k, &run, 30..50);
    assert!(before.iter().all(|f| f.0 < 20));
    assert!(after.iter().all(|f| f.0 >= 30), "{:?}", &after[..2]);
    assert!(after.len() >= 16, "{} after the gap", after.len());
}

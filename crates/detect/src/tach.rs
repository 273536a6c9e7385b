//! Shaft angles from a tachometer's pulse train, rebuilt as order-tracking tools do:
//! the pulse instants are the rising crossings of a threshold (linearly interpolated
//! between the two samples around each crossing, with hysteresis against noise on the
//! edge), the shaft is at a known angle at every pulse (`1/pulses_per_rev` of a turn
//! apart), and between pulses the angle is a cubic Hermite interpolation in time whose
//! slopes come from the neighbouring intervals: exact at the pulses, with a continuous
//! speed between them. Samples before the first pulse and after the last have no angle
//! and are not returned (no extrapolation: a wrong angle is a mesh-phase error the
//! detector would take for a fault).

use std::f64::consts::TAU;

/// How to read a pulse train.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TachSpec {
    /// Pulses per shaft revolution (1 for a once-per-revolution key).
    pub pulses_per_rev: u32,
    /// A pulse starts where the signal rises through this level.
    pub threshold: f64,
    /// Shaft angle at the first pulse (rad); pulse k is at `first_angle + k·2π/ppr`.
    pub first_angle_rad: f64,
}

/// Why a pulse train gives no angles. The messages name what was wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TachError {
    #[error("pulses per revolution must be at least 1")]
    NoPulsesPerRev,
    #[error("threshold {0} is not a finite number")]
    Threshold(f64),
    #[error(
        "{found} rising crossing(s) of the threshold {threshold}: at least 3 pulses are needed (the signal spans {min} to {max})"
    )]
    TooFewPulses {
        found: usize,
        threshold: f64,
        min: f64,
        max: f64,
    },
    #[error("the sample at index {0} is not a finite number")]
    NotFinite(usize),
}

/// Angles rebuilt from a pulse train: `angle[i]` belongs to sample `first + i`.
#[derive(Debug, Clone, PartialEq)]
pub struct TachAngles {
    pub first: usize,
    pub angle: Vec<f64>,
    /// The pulse instants found (fractional sample indices).
    pub pulses: Vec<f64>,
}

/// The lowest and highest value of a signal (the default threshold lies half-way).
pub fn span(x: &[f64]) -> (f64, f64) {
    x.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        })
}

/// Fractional sample indices of the rising threshold crossings. The detector re-arms
/// only after the signal has fallen a tenth of its span below the threshold, so that
/// noise riding on an edge does not count twice.
pub fn pulse_instants(x: &[f64], threshold: f64) -> Result<Vec<f64>, TachError> {
    if !threshold.is_finite() {
        return Err(TachError::Threshold(threshold));
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(TachError::NotFinite(i));
    }
    let (min, max) = span(x);
    let rearm = threshold - 0.1 * (max - min);
    let mut armed = x.first().is_some_and(|&v| v < threshold);
    let mut out = Vec::new();
    for i in 1..x.len() {
        if armed && x[i - 1] < threshold && x[i] >= threshold {
            let f = (threshold - x[i - 1]) / (x[i] - x[i - 1]);
            out.push((i - 1) as f64 + f);
            armed = false;
        } else if !armed && x[i] < rearm {
            armed = true;
        }
    }
    Ok(out)
}

/// The shaft angle at every sample between the first and the last pulse.
pub fn angles(x: &[f64], spec: &TachSpec) -> Result<TachAngles, TachError> {
    if spec.pulses_per_rev == 0 {
        return Err(TachError::NoPulsesPerRev);
    }
    let pulses = pulse_instants(x, spec.threshold)?;
    if pulses.len() < 3 {
        let (min, max) = span(x);
        return Err(TachError::TooFewPulses {
            found: pulses.len(),
            threshold: spec.threshold,
            min,
            max,
        });
    }
    let step = TAU / spec.pulses_per_rev as f64;
    let n = pulses.len();
    // Slope (rad per sample) at each pulse: the central difference, one-sided at the ends.
    let slope = |k: usize| -> f64 {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        step * (b - a) as f64 / (pulses[b] - pulses[a])
    };
    let first = pulses[0].ceil() as usize;
    let last = pulses[n - 1].floor() as usize;
    let mut angle = Vec::with_capacity(last + 1 - first);
    let mut k = 0;
    for i in first..=last {
        let t = i as f64;
        while k + 2 < n && pulses[k + 1] <= t {
            k += 1;
        }
        let (t0, t1) = (pulses[k], pulses[k + 1]);
        let h = t1 - t0;
        let u = (t - t0) / h;
        let (m0, m1) = (slope(k) * h, slope(k + 1) * h);
        // Cubic Hermite basis on [0, 1]: value step·k at u = 0, step·(k+1) at u = 1.
        let (u2, u3) = (u * u, u * u * u);
        let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
        let h10 = u3 - 2.0 * u2 + u;
        let h01 = -2.0 * u3 + 3.0 * u2;
        let h11 = u3 - u2;
        let a0 = step * k as f64;
        angle.push(spec.first_angle_rad + h00 * a0 + h10 * m0 + h01 * (a0 + step) + h11 * m1);
    }
    Ok(TachAngles {
        first,
        angle,
        pulses,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pulse train of a shaft at angle θ(i): high for the first half of each 1/ppr
    /// of a turn.
    fn train(theta: impl Fn(f64) -> f64, n: usize, ppr: u32) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let p = (theta(i as f64) * ppr as f64 / TAU).rem_euclid(1.0);
                if p < 0.5 { 5.0 } else { 0.0 }
            })
            .collect()
    }

    #[test]
    fn constant_speed_is_rebuilt_to_the_crossing_interpolation_error() {
        // 1000 rpm at 10 kHz: 600 samples per turn. The edge falls between samples, and
        // the linear interpolation of a step puts it half-way: within half a sample.
        let w = TAU / 600.3;
        let x = train(|i| w * i - 0.2, 20_000, 1);
        let spec = TachSpec {
            pulses_per_rev: 1,
            threshold: 2.5,
            first_angle_rad: 0.0,
        };
        let a = angles(&x, &spec).unwrap();
        // Pulses where θ = 2πk, k = 0 ..= 33 within the 20 000 samples.
        assert_eq!(a.pulses.len(), 34);
        // The rebuilt angle counts from the first pulse (true angle 0 there).
        for (j, v) in a.angle.iter().enumerate() {
            let truth = w * (a.first + j) as f64 - 0.2;
            assert!(
                (v - truth).abs() < 0.6 * w,
                "sample {j}: {v} against {truth}"
            );
        }
        assert_eq!(a.first + a.angle.len() - 1, a.pulses[33].floor() as usize);
    }

    #[test]
    fn a_wandering_speed_is_followed_between_pulses() {
        // ±0.3 % at 0.5 Hz (the simulated plant's wander), 60 pulses per turn (a gear
        // tooth probe): the cubic follows the speed to well under a mesh degree.
        let w = TAU / 600.0;
        let (a_s, f) = (0.003, 0.5 / 10_000.0);
        let theta = |i: f64| w * (i + a_s / (TAU * f) * (1.0 - (TAU * f * i).cos()));
        let ppr = 60;
        let x = train(theta, 40_000, ppr);
        let spec = TachSpec {
            pulses_per_rev: ppr,
            threshold: 2.5,
            first_angle_rad: 0.0,
        };
        let a = angles(&x, &spec).unwrap();
        // The first pulse's true angle: the multiple of 2π/ppr nearest to it.
        let step = TAU / ppr as f64;
        let offset = (theta(a.pulses[0]) / step).round() * step;
        let worst = a
            .angle
            .iter()
            .enumerate()
            .map(|(j, v)| (v + offset - theta((a.first + j) as f64)).abs())
            .fold(0.0, f64::max);
        // Pulse instants are good to half a sample (w/2 = 5e-3 rad): the error is that.
        assert!(worst < 0.6 * w, "worst {worst} rad");
    }

    #[test]
    fn a_flat_signal_is_refused_with_what_it_spans() {
        let e = angles(
            &[1.0; 100],
            &TachSpec {
                pulses_per_rev: 1,
                threshold: 2.5,
                first_angle_rad: 0.0,
            },
        )
        .unwrap_err();
        assert!(matches!(e, TachError::TooFewPulses { found: 0, .. }), "{e}");
        assert!(e.to_string().contains("spans 1 to 1"), "{e}");
        let mut x = vec![0.0; 10];
        x[4] = f64::NAN;
        assert_eq!(pulse_instants(&x, 0.5), Err(TachError::NotFinite(4)));
    }

    #[test]
    fn noise_on_an_edge_counts_once() {
        // A rising edge that wobbles back under the threshold by less than a tenth of
        // the span is one pulse.
        let x = [0.0, 0.0, 2.6, 2.4, 2.7, 5.0, 5.0, 0.0, 0.0, 5.0, 0.0];
        let p = pulse_instants(&x, 2.5).unwrap();
        assert_eq!(p.len(), 2, "{p:?}");
        assert!((p[0] - (1.0 + 2.5 / 2.6)).abs() < 1e-12);
    }
}

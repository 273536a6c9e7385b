//! A key phasor's signal: the once-per-revolution pulse a keyway probe gives, as the
//! acquisition samples it after its anti-alias filter. A step sampled as it is would put
//! the edge anywhere within a sample (0.2° of the driven shaft at the defaults, which
//! the mesh phase does not tolerate); the modelled edge is a short linear ramp, which
//! the detector's linearly interpolated threshold crossing places exactly.

use std::f64::consts::TAU;

/// One shaft's key: where its edge starts, how long it rises, to what level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyPhasor {
    /// Shaft angle where the edge starts (rad).
    pub ramp_rad: f64,
    /// Angle over which the edge rises (rad).
    pub edge_rad: f64,
    /// High level (V); high for a radian of the shaft, then 0.
    pub volts: f64,
}

impl KeyPhasor {
    /// A 5 V key whose 0.05 rad edge starts at `ramp_rad` (about 5 samples at 1000 rpm
    /// and 10 kHz).
    pub const fn at(ramp_rad: f64) -> Self {
        Self {
            ramp_rad,
            edge_rad: 0.05,
            volts: 5.0,
        }
    }

    /// The signal at shaft angle `theta` (rad).
    pub fn volts_at(&self, theta: f64) -> f64 {
        let p = (theta - self.ramp_rad).rem_euclid(TAU);
        if p < 1.0 {
            self.volts * (p / self.edge_rad).min(1.0)
        } else {
            0.0
        }
    }

    /// The threshold half-way up the edge.
    pub const fn threshold(&self) -> f64 {
        self.volts / 2.0
    }

    /// The shaft angle at which the pulse rises through [`KeyPhasor::threshold`].
    pub const fn crossing_rad(&self) -> f64 {
        self.ramp_rad + self.edge_rad / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_edge_crosses_its_threshold_at_the_stated_angle() {
        let k = KeyPhasor::at(0.3);
        let c = k.crossing_rad();
        assert!((k.volts_at(c) - k.threshold()).abs() < 1e-12);
        assert!(k.volts_at(c - 0.01) < k.threshold() && k.volts_at(c + 0.01) > k.threshold());
        assert_eq!(k.volts_at(0.3 + 0.5), 5.0);
        assert_eq!(k.volts_at(0.3 + 1.5), 0.0);
        assert_eq!(k.volts_at(0.3 + TAU + 0.5), 5.0);
    }
}

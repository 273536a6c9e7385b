//! Why a frame cannot be judged ([`FrameFault`], naming the field), and the checks of
//! a [`FrameIn`]'s values. The wire checks (format version, payload length, channel
//! index) are made where the header is read (`ipc::frame`); the value checks here. A
//! monitor given a faulty frame goes NOT_OK with the fault as its reason and restarts
//! its averages; it never judges such a frame, so it can never raise an alarm on one.

use super::state::FrameIn;
use std::fmt;

/// What is wrong with a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameFault {
    /// `version` is not the format this build reads.
    Version { found: u32, expected: u32 },
    /// `samples` is 0.
    NoSamples,
    /// The payload does not hold `channels` × `samples` values.
    PayloadLength {
        payload: usize,
        channels: u32,
        samples: u32,
    },
    /// The monitored channel is not among the frame's channels.
    Channel { channel: usize, channels: u32 },
    /// `sample_rate_hz` is not finite and positive.
    SampleRate(f64),
    /// `speed_rpm` is not finite and non-negative.
    Speed(f64),
    /// `load_nm` is not finite.
    Load(f64),
    /// A gear angle is not finite.
    Angle { driving: f64, driven: f64 },
    /// A sample of the monitored channel is NaN or infinite.
    Sample { index: usize, value: f32 },
    /// A key-phasor channel is not among the frame's channels.
    KeyChannel { channel: u32, channels: u32 },
    /// A key-phasor sample is NaN or infinite.
    KeySample {
        channel: u32,
        index: usize,
        value: f32,
    },
    /// The key phasors' threshold or angles are not finite.
    KeySettings {
        threshold: f64,
        driving: f64,
        driven: f64,
    },
    /// The key phasors give no angles (no pulses, or phases that disagree).
    KeyAngles(crate::tach_stream::KeyFault),
    /// The header's `flags` set a bit this format does not define, or the one-key-phasor
    /// bit without the key-phasor one.
    Flags(u32),
}

impl fmt::Display for FrameFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use FrameFault::*;
        match *self {
            Version { found, expected } => {
                write!(
                    f,
                    "version = {found}: this detector reads format {expected}"
                )
            }
            NoSamples => f.write_str("samples = 0"),
            PayloadLength {
                payload,
                channels,
                samples,
            } => write!(
                f,
                "payload of {payload} values, but channels × samples = {channels} × {samples}"
            ),
            Channel { channel, channels } => write!(
                f,
                "monitored channel {channel} not in the frame's {channels} channels"
            ),
            SampleRate(v) => write!(f, "sample_rate_hz = {v}: must be finite and > 0"),
            Speed(v) => write!(f, "speed_rpm = {v}: must be finite and >= 0"),
            Load(v) => write!(f, "load_nm = {v}: must be finite"),
            Angle { driving, driven } => write!(
                f,
                "angle_driving_rad = {driving}, angle_driven_rad = {driven}: must be finite"
            ),
            Sample { index, value } => write!(f, "sample {index} = {value}: must be finite"),
            KeyChannel { channel, channels } => write!(
                f,
                "key-phasor channel {channel} not in the frame's {channels} channels"
            ),
            KeySample {
                channel,
                index,
                value,
            } => write!(
                f,
                "key-phasor channel {channel} sample {index} = {value}: must be finite"
            ),
            KeySettings {
                threshold,
                driving,
                driven,
            } => write!(
                f,
                "tach_threshold = {threshold}, tach_angle_driving_rad = {driving}, tach_angle_driven_rad = {driven}: must be finite"
            ),
            KeyAngles(e) => write!(f, "{e}"),
            Flags(v) => write!(
                f,
                "flags = {v}: bit 0 (angles from key phasors) and bit 1 (one key phasor, with bit 0) are the only ones defined"
            ),
        }
    }
}

impl FrameIn<'_> {
    /// The value checks: rates, speed, load and angles finite and in range, every
    /// sample finite.
    pub fn check(&self) -> Result<(), FrameFault> {
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return Err(FrameFault::SampleRate(self.sample_rate_hz));
        }
        if !(self.speed_rpm.is_finite() && self.speed_rpm >= 0.0) {
            return Err(FrameFault::Speed(self.speed_rpm));
        }
        if !self.load_nm.is_finite() {
            return Err(FrameFault::Load(self.load_nm));
        }
        if !(self.angle_driving_rad.is_finite() && self.angle_driven_rad.is_finite()) {
            return Err(FrameFault::Angle {
                driving: self.angle_driving_rad,
                driven: self.angle_driven_rad,
            });
        }
        if let Some(index) = self.samples.iter().position(|v| !v.is_finite()) {
            return Err(FrameFault::Sample {
                index,
                value: self.samples[index],
            });
        }
        Ok(())
    }
}

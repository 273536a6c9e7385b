//! The acceleration frame's header: a wire format other programs depend on.
//!
//! `#[repr(C)]`, fixed-size fields only, version first. Angles are the unwrapped shaft
//! angles at the frame's first sample, defined after the decimation filter's delay (the
//! sample and the angle belong to the same instant); angle 0 of the driving gear is the
//! instant its tooth 0 and the driven gear's tooth 0 (the one that may be cracked) enter
//! contact, and both angles grow in each gear's own direction of rotation. f64 keeps the
//! mesh phase exact over days (f32 would lose it within an hour). `crack_state_id` and
//! `crack_since_sample` are ground truth for scoring only: a detector must not read them.

use gearwatch_detect::tach_stream::{KeyFrame, KeySpec};
use gearwatch_detect::{FrameFault, FrameIn};
use iceoryx2::prelude::*;

/// Version of [`FrameHeader`]; bump on any layout change. Version 2 added the key-phasor
/// fields (`flags` onwards).
pub const FORMAT_VERSION: u32 = 2;

/// `flags` bit: the angle fields are not measured; the shaft angles come from the two
/// key-phasor channels named in the header (`tach_channel_driving`,
/// `tach_channel_driven`), once-per-revolution pulses rising through `tach_threshold`
/// at the shaft angles `tach_angle_driving_rad` and `tach_angle_driven_rad`.
pub const FLAG_ANGLES_FROM_KEY_PHASORS: u32 = 1;

/// `flags` bit, with [`FLAG_ANGLES_FROM_KEY_PHASORS`]: only the driven shaft's key
/// phasor is there (`tach_channel_driven`, `tach_angle_driven_rad`; the driving fields
/// are not read). The driving angle follows from the teeth, and which revolution of the
/// hunting cycle the driven gear is in (what one pulse count cannot tell) the detector
/// finds by matching the first revolutions to its learnt template.
pub const FLAG_ONE_KEY_PHASOR: u32 = 2;

/// Every `flags` bit this format defines; a frame with another set is refused.
pub const KNOWN_FLAGS: u32 = FLAG_ANGLES_FROM_KEY_PHASORS | FLAG_ONE_KEY_PHASOR;

/// Header of one frame of `channels × samples` f32 accelerations (m/s²).
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("gearwatch::FrameHeader/2")]
pub struct FrameHeader {
    /// [`FORMAT_VERSION`].
    pub version: u32,
    /// Number of channels.
    pub channels: u32,
    /// Samples per channel in this frame.
    pub samples: u32,
    /// Index of the configured measurement channel.
    pub measurement_channel: u32,
    /// Frame sequence number, from 0, +1 per frame.
    pub sequence: u64,
    /// Index of the frame's first sample since the simulator started (sample 0 at t = 0).
    pub first_sample: u64,
    /// Sample rate (Hz).
    pub sample_rate_hz: f64,
    /// CLOCK_MONOTONIC at send (ns).
    pub send_time_ns: u64,
    /// Driving shaft speed over the frame, as a tachometer reports it (rpm).
    pub speed_rpm: f64,
    /// Load torque on the driving shaft, as a torque meter reports it (N·m).
    pub load_nm: f64,
    /// Driving gear angle at the first sample (rad, unwrapped).
    pub angle_driving_rad: f64,
    /// Driven gear angle at the first sample (rad, unwrapped).
    pub angle_driven_rad: f64,
    /// Ground truth, scoring only: id of the crack state in force (0 = healthy at start).
    pub crack_state_id: u64,
    /// Ground truth, scoring only: sample index from which that state applies.
    pub crack_since_sample: u64,
    /// Bit set: [`FLAG_ANGLES_FROM_KEY_PHASORS`], [`FLAG_ONE_KEY_PHASOR`]; other bits 0.
    pub flags: u32,
    /// With the flag (and without [`FLAG_ONE_KEY_PHASOR`]): the payload channel of the
    /// driving shaft's key phasor.
    pub tach_channel_driving: u32,
    /// With the flag: the payload channel of the driven shaft's key phasor.
    pub tach_channel_driven: u32,
    /// 0.
    pub reserved: u32,
    /// With the flag: the level both key phasors' pulses rise through (their units).
    pub tach_threshold: f64,
    /// With the flag: the driving shaft's angle when its pulse rises through the
    /// threshold (rad).
    pub tach_angle_driving_rad: f64,
    /// With the flag: the driven shaft's angle when its pulse rises through the
    /// threshold (rad).
    pub tach_angle_driven_rad: f64,
}

impl FrameHeader {
    /// The monitor's view of a wire frame: channel `channel` of the payload and the
    /// header fields an acquisition system has. The header's crack-state id and its
    /// sample are dropped here (a [`FrameIn`] has no field for them), so no decision can
    /// depend on them. The wire checks: the format version, samples > 0, a payload of
    /// exactly channels × samples values, the channel among them (the value checks are
    /// [`FrameIn::check`]'s).
    pub fn frame_in<'a>(
        &self,
        payload: &'a [f32],
        channel: usize,
    ) -> Result<FrameIn<'a>, FrameFault> {
        if self.version != FORMAT_VERSION {
            return Err(FrameFault::Version {
                found: self.version,
                expected: FORMAT_VERSION,
            });
        }
        if self.flags & !KNOWN_FLAGS != 0 || self.flags == FLAG_ONE_KEY_PHASOR {
            return Err(FrameFault::Flags(self.flags));
        }
        let s = self.samples as usize;
        if s == 0 {
            return Err(FrameFault::NoSamples);
        }
        if payload.len() as u64 != self.channels as u64 * self.samples as u64 {
            return Err(FrameFault::PayloadLength {
                payload: payload.len(),
                channels: self.channels,
                samples: self.samples,
            });
        }
        if channel >= self.channels as usize {
            return Err(FrameFault::Channel {
                channel,
                channels: self.channels,
            });
        }
        Ok(FrameIn {
            sequence: self.sequence,
            first_sample: self.first_sample,
            sample_rate_hz: self.sample_rate_hz,
            speed_rpm: self.speed_rpm,
            load_nm: self.load_nm,
            angle_driving_rad: self.angle_driving_rad,
            angle_driven_rad: self.angle_driven_rad,
            hunting_known: true,
            samples: &payload[channel * s..(channel + 1) * s],
        })
    }
}

impl FrameHeader {
    /// True when the angles come from the key-phasor channels.
    pub fn angles_from_key_phasors(&self) -> bool {
        self.flags & FLAG_ANGLES_FROM_KEY_PHASORS != 0
    }

    /// The key-phasor view of a frame with [`FLAG_ANGLES_FROM_KEY_PHASORS`]: the
    /// monitored channel, both key-phasor channels (the driven one only, with
    /// [`FLAG_ONE_KEY_PHASOR`]) and their settings. The wire checks of
    /// [`FrameHeader::frame_in`], plus: the key channels among the frame's, a finite
    /// threshold and key angles, finite key samples.
    pub fn key_frame<'a>(
        &self,
        payload: &'a [f32],
        channel: usize,
    ) -> Result<KeyFrame<'a>, FrameFault> {
        let f = self.frame_in(payload, channel)?;
        let s = self.samples as usize;
        let driven_only = self.flags & FLAG_ONE_KEY_PHASOR != 0;
        let mut keys: [&[f32]; 2] = [&[], &[]];
        for (k, c) in [self.tach_channel_driving, self.tach_channel_driven]
            .into_iter()
            .enumerate()
            .skip(usize::from(driven_only))
        {
            if c >= self.channels {
                return Err(FrameFault::KeyChannel {
                    channel: c,
                    channels: self.channels,
                });
            }
            let x = &payload[c as usize * s..(c as usize + 1) * s];
            if let Some(index) = x.iter().position(|v| !v.is_finite()) {
                return Err(FrameFault::KeySample {
                    channel: c,
                    index,
                    value: x[index],
                });
            }
            keys[k] = x;
        }
        let (th, a, b) = (
            self.tach_threshold,
            if driven_only {
                0.0
            } else {
                self.tach_angle_driving_rad
            },
            self.tach_angle_driven_rad,
        );
        if !(th.is_finite() && a.is_finite() && b.is_finite()) {
            return Err(FrameFault::KeySettings {
                threshold: th,
                driving: a,
                driven: b,
            });
        }
        Ok(KeyFrame {
            sequence: f.sequence,
            first_sample: f.first_sample,
            sample_rate_hz: f.sample_rate_hz,
            speed_rpm: f.speed_rpm,
            load_nm: f.load_nm,
            samples: f.samples,
            keys,
            driven_only,
            specs: [a, b].map(|angle_rad| KeySpec {
                threshold: th,
                angle_rad,
            }),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> FrameHeader {
        FrameHeader {
            version: FORMAT_VERSION,
            channels: 3,
            samples: 4,
            measurement_channel: 1,
            sequence: 17,
            first_sample: 17 * 4,
            sample_rate_hz: 10_000.0,
            send_time_ns: 123,
            speed_rpm: 1000.5,
            load_nm: 49.5,
            angle_driving_rad: 1.25,
            angle_driven_rad: 0.75,
            crack_state_id: 9,
            crack_since_sample: 40,
            ..Default::default()
        }
    }

    /// The header's layout is the one docs/interfaces.md gives other programs.
    #[test]
    fn header_layout_is_the_documented_one() {
        use std::mem::{align_of, offset_of, size_of};
        assert_eq!(
            (size_of::<FrameHeader>(), align_of::<FrameHeader>()),
            (136, 8)
        );
        assert_eq!(offset_of!(FrameHeader, crack_since_sample), 88);
        assert_eq!(offset_of!(FrameHeader, flags), 96);
        assert_eq!(offset_of!(FrameHeader, tach_channel_driving), 100);
        assert_eq!(offset_of!(FrameHeader, tach_channel_driven), 104);
        assert_eq!(offset_of!(FrameHeader, tach_threshold), 112);
        assert_eq!(offset_of!(FrameHeader, tach_angle_driving_rad), 120);
        assert_eq!(offset_of!(FrameHeader, tach_angle_driven_rad), 128);
    }

    /// A key-phasor frame gives its monitored channel and both key channels; a key
    /// channel outside the frame, a NaN key sample or a NaN setting is refused naming it.
    #[test]
    fn key_frames_give_their_channels_and_refuse_bad_keys() {
        let payload: Vec<f32> = (0..12).map(|i| i as f32).collect();
        let mut h = header();
        h.flags = FLAG_ANGLES_FROM_KEY_PHASORS;
        h.tach_channel_driving = 0;
        h.tach_channel_driven = 2;
        h.tach_threshold = 2.5;
        h.tach_angle_driving_rad = 0.3;
        h.tach_angle_driven_rad = 1.1;
        assert!(h.angles_from_key_phasors());
        let k = h.key_frame(&payload, 1).unwrap();
        assert_eq!(k.samples, &[4.0, 5.0, 6.0, 7.0]);
        assert_eq!(k.keys, [&payload[0..4], &payload[8..12]]);
        assert_eq!((k.specs[0].angle_rad, k.specs[1].angle_rad), (0.3, 1.1));
        let mut bad = h;
        bad.tach_channel_driven = 3;
        let e = bad.key_frame(&payload, 1).unwrap_err();
        assert!(e.to_string().contains("key-phasor channel 3"), "{e}");
        let mut nan = payload.clone();
        nan[9] = f32::NAN;
        let e = h.key_frame(&nan, 1).unwrap_err();
        assert!(
            e.to_string().contains("key-phasor channel 2 sample 1"),
            "{e}"
        );
        let mut bad = h;
        bad.tach_threshold = f64::NAN;
        let e = bad.key_frame(&payload, 1).unwrap_err();
        assert!(e.to_string().contains("tach_threshold = NaN"), "{e}");
        // One key phasor: the driving fields are not read (a channel outside the
        // frame, a NaN angle), the driven key is.
        let mut one = h;
        one.flags |= FLAG_ONE_KEY_PHASOR;
        one.tach_channel_driving = 99;
        one.tach_angle_driving_rad = f64::NAN;
        let k = one.key_frame(&payload, 1).unwrap();
        assert!(k.driven_only && k.keys[0].is_empty());
        assert_eq!(k.keys[1], &payload[8..12]);
        // Unknown flag bits, and the one-key bit without the key-phasor one, are
        // refused naming the field.
        for flags in [4, FLAG_ONE_KEY_PHASOR] {
            let mut bad = header();
            bad.flags = flags;
            let e = bad.frame_in(&payload, 1).unwrap_err();
            assert!(e.to_string().contains(&format!("flags = {flags}")), "{e}");
        }
    }

    /// Every acquisition field reaches the monitor's view unchanged, the samples are
    /// the requested channel's, and the ground truth has nowhere to go: two headers
    /// that differ only in it give the same view.
    #[test]
    fn frame_in_copies_the_acquisition_fields_and_drops_the_ground_truth() {
        let payload: Vec<f32> = (0..12).map(|i| i as f32).collect();
        let h = header();
        let f = h.frame_in(&payload, 2).unwrap();
        assert_eq!(f.sequence, 17);
        assert_eq!(f.first_sample, 68);
        assert_eq!(f.sample_rate_hz, 10_000.0);
        assert_eq!((f.speed_rpm, f.load_nm), (1000.5, 49.5));
        assert_eq!((f.angle_driving_rad, f.angle_driven_rad), (1.25, 0.75));
        assert_eq!(f.samples, &[8.0, 9.0, 10.0, 11.0]);
        let mut other = h;
        other.crack_state_id = 0;
        other.crack_since_sample = 0;
        let g = other.frame_in(&payload, 2).unwrap();
        assert_eq!(format!("{f:?}"), format!("{g:?}"));
    }

    /// A payload other than the header's channels × samples, a channel not among them,
    /// a frame without samples or of another version gives no view, and the fault
    /// names the field (the daemon counts such frames as rejected).
    #[test]
    fn frame_in_refuses_inconsistent_frames_naming_the_field() {
        let payload = vec![0.0f32; 12];
        assert!(header().frame_in(&payload, 2).is_ok());
        let e = header().frame_in(&payload[..11], 1).unwrap_err();
        assert!(
            matches!(e, FrameFault::PayloadLength { payload: 11, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("channels × samples = 3 × 4"), "{e}");
        let e = header().frame_in(&payload, 3).unwrap_err();
        assert_eq!(
            e,
            FrameFault::Channel {
                channel: 3,
                channels: 3
            }
        );
        let mut h = header();
        h.samples = 0;
        assert_eq!(h.frame_in(&payload, 0).unwrap_err(), FrameFault::NoSamples);
        let mut h = header();
        h.version += 1;
        assert!(
            h.frame_in(&payload, 0)
                .unwrap_err()
                .to_string()
                .starts_with("version = ")
        );
    }
}

//! The acceleration frame's header: a wire format other programs depend on.
//!
//! `#[repr(C)]`, fixed-size fields only, version first. Angles are the unwrapped shaft
//! angles at the frame's first sample, defined after the decimation filter's delay (the
//! sample and the angle belong to the same instant); angle 0 of the driving gear is the
//! instant its tooth 0 and the driven gear's tooth 0 (the one that may be cracked) enter
//! contact, and both angles grow in each gear's own direction of rotation. f64 keeps the
//! mesh phase exact over days (f32 would lose it within an hour). `crack_state_id` and
//! `crack_since_sample` are ground truth for scoring only: a detector must not read them.

use iceoryx2::prelude::*;

/// Version of [`FrameHeader`]; bump on any layout change.
pub const FORMAT_VERSION: u32 = 1;

/// Header of one frame of `channels × samples` f32 accelerations (m/s²).
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("gearwatch::FrameHeader/1")]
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
}

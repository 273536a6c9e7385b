//! The control service `gearwatch/<m>/control` (request-response): fixed-size request and
//! reply types shared by the simulator and `gearctl`.
//!
//! A request carries a whole crack state (the flags and defaults of `gearctl tvms`), so a
//! change never mixes old and new parameters. Every request gets a reply: the state in
//! force and the sample index from which it applies, or an error naming the field.

use gearwatch_model::gear::CrackSpec;
use iceoryx2::prelude::*;

/// Request kinds.
pub mod kind {
    /// Report the state, change nothing.
    pub const STATUS: u32 = 0;
    /// Set a whole crack state.
    pub const SET_CRACK: u32 = 1;
    /// Remove the crack.
    pub const CLEAR_CRACK: u32 = 2;
    /// `value` = driving shaft speed (rpm).
    pub const SET_SPEED: u32 = 3;
    /// `value` = load torque (N·m).
    pub const SET_LOAD: u32 = 4;
    /// `value` = measurement noise SNR (dB); NaN = no noise.
    pub const SET_NOISE: u32 = 5;
}

/// Bytes of error text a reply carries.
pub const ERROR_BYTES: usize = 256;

/// A control request.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("gearwatch::ControlRequest/2")]
pub struct ControlRequest {
    /// One of [`kind`].
    pub kind: u32,
    /// 1 when `crack_width_mm` is given.
    pub has_width: u32,
    /// 1 when `end_depth_mm` is given.
    pub has_end_depth: u32,
    pub reserved: u32,
    pub depth_mm: f64,
    pub direction_deg: f64,
    pub position_deg: f64,
    pub crack_width_mm: f64,
    pub end_depth_mm: f64,
    /// The value of set-speed (rpm), set-load (N·m) and set-noise (dB, NaN = off).
    pub value: f64,
}

/// A control reply.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("gearwatch::ControlReply/2")]
pub struct ControlReply {
    /// 1 when the request was applied (or was a status query), 0 when rejected.
    pub ok: u32,
    /// 1 when a crack is in force.
    pub cracked: u32,
    /// Length of `error`.
    pub error_len: u32,
    pub reserved: u32,
    pub depth_mm: f64,
    pub direction_deg: f64,
    pub position_deg: f64,
    pub crack_width_mm: f64,
    pub end_depth_mm: f64,
    pub speed_rpm: f64,
    pub load_nm: f64,
    /// Noise SNR in dB, NaN when there is no noise.
    pub noise_snr_db: f64,
    pub frames_published: u64,
    pub uptime_s: f64,
    /// Simulated seconds per wall second since start.
    pub pace_achieved: f64,
    /// Id of the crack state in force (0 = healthy at start, +1 per change).
    pub crack_state_id: u64,
    /// Sample index from which the state in force applies (for the reply to a change:
    /// the sample from which that change applies).
    pub applies_from_sample: u64,
    /// Output sample rate (Hz) and samples per frame: frame counts to simulated time.
    pub sample_rate_hz: f64,
    pub samples_per_frame: u64,
    /// UTF-8 error text (`error_len` bytes).
    pub error: [u8; ERROR_BYTES],
}

impl Default for ControlReply {
    fn default() -> Self {
        Self {
            ok: 0,
            cracked: 0,
            error_len: 0,
            reserved: 0,
            depth_mm: 0.0,
            direction_deg: 0.0,
            position_deg: 0.0,
            crack_width_mm: 0.0,
            end_depth_mm: 0.0,
            speed_rpm: 0.0,
            load_nm: 0.0,
            noise_snr_db: f64::NAN,
            frames_published: 0,
            uptime_s: 0.0,
            pace_achieved: 0.0,
            crack_state_id: 0,
            applies_from_sample: 0,
            sample_rate_hz: 0.0,
            samples_per_frame: 0,
            error: [0; ERROR_BYTES],
        }
    }
}

impl ControlRequest {
    /// A request of `kind` carrying `value` (set speed, load, noise).
    pub fn with_value(kind: u32, value: f64) -> Self {
        Self {
            kind,
            value,
            ..Default::default()
        }
    }

    /// A set-crack request from a crack state (SI inside, mm/deg on the wire).
    pub fn set_crack(c: &CrackSpec) -> Self {
        Self {
            kind: kind::SET_CRACK,
            has_width: c.width.is_some() as u32,
            has_end_depth: c.end_depth.is_some() as u32,
            reserved: 0,
            depth_mm: c.depth * 1e3,
            direction_deg: c.direction.to_degrees(),
            position_deg: c.position.to_degrees(),
            crack_width_mm: c.width.unwrap_or(0.0) * 1e3,
            end_depth_mm: c.end_depth.unwrap_or(0.0) * 1e3,
            value: 0.0,
        }
    }

    /// The crack state of a set-crack request.
    pub fn crack(&self) -> CrackSpec {
        CrackSpec {
            depth: self.depth_mm * 1e-3,
            direction: self.direction_deg.to_radians(),
            position: self.position_deg.to_radians(),
            width: (self.has_width != 0).then_some(self.crack_width_mm * 1e-3),
            end_depth: (self.has_end_depth != 0).then_some(self.end_depth_mm * 1e-3),
        }
    }
}

impl ControlReply {
    /// Sets the error text (truncated to fit, on a character boundary).
    pub fn set_error(&mut self, msg: &str) {
        let mut n = msg.len().min(ERROR_BYTES);
        while !msg.is_char_boundary(n) {
            n -= 1;
        }
        self.error[..n].copy_from_slice(&msg.as_bytes()[..n]);
        self.error_len = n as u32;
        self.ok = 0;
    }

    /// The reply as the JSON object `gearctl status --json` documents (and the fleet
    /// bridge's status answer carries).
    pub fn to_json(&self, machine: &str) -> serde_json::Value {
        let r = self;
        let crack = (r.cracked != 0).then(|| {
            serde_json::json!({
                "depth_mm": r.depth_mm, "direction_deg": r.direction_deg,
                "position_deg": r.position_deg, "crack_width_mm": r.crack_width_mm,
                "end_depth_mm": r.end_depth_mm,
            })
        });
        serde_json::json!({
            "machine": machine,
            "ok": r.ok != 0,
            "error": (r.ok == 0).then(|| r.error_text().to_string()),
            "crack": crack,
            "speed_rpm": r.speed_rpm,
            "load_nm": r.load_nm,
            "noise_snr_db": r.noise_snr_db.is_finite().then_some(r.noise_snr_db),
            "frames_published": r.frames_published,
            "uptime_s": r.uptime_s,
            "pace_achieved": r.pace_achieved,
            "crack_state_id": r.crack_state_id,
            "applies_from_sample": r.applies_from_sample,
        })
    }

    /// The error text.
    pub fn error_text(&self) -> &str {
        std::str::from_utf8(&self.error[..(self.error_len as usize).min(ERROR_BYTES)])
            .unwrap_or("(invalid UTF-8)")
    }

    /// Fills the crack fields from a state in force, resolved (width, end depth).
    pub fn set_crack(&mut self, c: Option<&CrackSpec>, face_width: f64) {
        match c {
            None => self.cracked = 0,
            Some(c) => {
                self.cracked = 1;
                self.depth_mm = c.depth * 1e3;
                self.direction_deg = c.direction.to_degrees();
                self.position_deg = c.position.to_degrees();
                self.crack_width_mm = c.crack_width(face_width) * 1e3;
                self.end_depth_mm = c.resolved_end_depth(face_width) * 1e3;
            }
        }
    }
}

/// Service name of a machine's control service.
pub fn control_service(machine: &str) -> String {
    format!("gearwatch/{machine}/control")
}

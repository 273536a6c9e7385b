//! `gearwatch/<m>/trend`: one fixed-size `#[repr(C)]` record per judged revolution,
//! published by the detector (sent by copy, so publishing allocates nothing) and read by
//! `gearwatch-bridge`, which turns it into JSON for the fleet. A short history lets a
//! bridge that starts late see the latest record at once.

use super::errors::OpenError;
use super::{IpcError, service_name};
use gearwatch_detect::{Indicators, State};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// Records a slow reader may hold before it loses the oldest: about 20 s of revolutions
/// at 3000 rpm on the driven shaft.
pub const TREND_BUFFER: usize = 1024;

/// One revolution's decision statistics and severity, as the detector judged them.
/// Missing values are NaN (never a separate flag: the JSON side writes them as null).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("gearwatch::TrendRecord/3")]
pub struct TrendRecord {
    /// Revolutions the detector has judged on this machine (its counter).
    pub revolution: u64,
    /// The latest frame's sequence number.
    pub frame_sequence: u64,
    /// Wall-clock time of the record, nanoseconds since the Unix epoch.
    pub unix_ns: u64,
    /// [`State::code`] of the detector's state after this revolution.
    pub state: u32,
    /// The judged channel's index among the frame's channels (several are judged
    /// each on its own with `[detector] channel = "all"`).
    pub channel: u32,
    pub speed_rpm: f64,
    pub load_nm: f64,
    pub rms: f64,
    pub kurtosis: f64,
    pub residual_rms: f64,
    pub residual_kurtosis: f64,
    pub z_fast: f64,
    pub z_slow: f64,
    pub z_matched_fast: f64,
    pub z_matched_slow: f64,
    pub estimated_depth_mm: f64,
    pub depth_low_mm: f64,
    pub depth_high_mm: f64,
    /// The decision relative to its ALERT threshold (ALERT at 1; `Indicators::sequential`).
    pub sequential: f64,
    /// The cracked tooth's loss of mesh stiffness (%) and its range
    /// (`Indicators::stiffness_loss_pct`, `stiffness_loss_range_pct`).
    pub stiffness_loss_pct: f64,
    pub stiffness_loss_low_pct: f64,
    pub stiffness_loss_high_pct: f64,
}

impl Default for TrendRecord {
    fn default() -> Self {
        Self::of(
            0,
            0,
            State::NotOk,
            (f64::NAN, f64::NAN),
            &Indicators::default(),
        )
    }
}

impl TrendRecord {
    /// The record of one revolution.
    pub fn of(
        revolution: u64,
        frame_sequence: u64,
        state: State,
        (speed_rpm, load_nm): (f64, f64),
        ind: &Indicators,
    ) -> Self {
        let unix_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let [lo, hi] = ind.depth_range_mm.unwrap_or([f64::NAN; 2]);
        let [l0, l1] = ind.stiffness_loss_range_pct.unwrap_or([f64::NAN; 2]);
        Self {
            revolution,
            frame_sequence,
            unix_ns,
            state: state.code(),
            channel: 0,
            speed_rpm,
            load_nm,
            rms: ind.rms,
            kurtosis: ind.kurtosis,
            residual_rms: ind.residual_rms,
            residual_kurtosis: ind.residual_kurtosis,
            z_fast: ind.z_fast,
            z_slow: ind.z_slow,
            z_matched_fast: ind.z_matched_fast,
            z_matched_slow: ind.z_matched_slow,
            estimated_depth_mm: ind.estimated_depth_mm.unwrap_or(f64::NAN),
            depth_low_mm: lo,
            depth_high_mm: hi,
            sequential: ind.sequential,
            stiffness_loss_pct: ind.stiffness_loss_pct.unwrap_or(f64::NAN),
            stiffness_loss_low_pct: l0,
            stiffness_loss_high_pct: l1,
        }
    }

    /// The detector's state, `None` for a code no gearwatch state has.
    pub fn state(&self) -> Option<State> {
        State::from_code(self.state)
    }
}

/// Service name of a machine's trend records.
pub fn trend_service(machine: &str) -> String {
    format!("gearwatch/{machine}/trend")
}

type Factory =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, TrendRecord, ()>;

fn factory(node: &Node<ipc::Service>, machine: &str) -> Result<Factory, IpcError> {
    let name = trend_service(machine);
    node.service_builder(&service_name(&name)?)
        .publish_subscribe::<TrendRecord>()
        .max_publishers(1)
        .max_subscribers(4)
        .subscriber_max_buffer_size(TREND_BUFFER)
        .history_size(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| e.into_ipc(&name))
}

/// The detector's side.
pub fn trend_publisher(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<Publisher<ipc::Service, TrendRecord, ()>, IpcError> {
    factory(node, machine)?
        .publisher_builder()
        .create()
        .map_err(|e| IpcError::failed(format!("publishing on {}", trend_service(machine)), e))
}

/// A reader's side (the bridge).
pub fn trend_subscriber(
    node: &Node<ipc::Service>,
    machine: &str,
) -> Result<Subscriber<ipc::Service, TrendRecord, ()>, IpcError> {
    factory(node, machine)?
        .subscriber_builder()
        .buffer_size(TREND_BUFFER)
        .create()
        .map_err(|e| IpcError::failed(format!("subscribing to {}", trend_service(machine)), e))
}

//! gearwatch: condition monitoring of a cracked spur-gear pair in a geared rotor system.
//!
//! This crate is the workspace's front: it re-exports the member crates under the
//! module names the binaries, tests and benches use, and owns the binaries
//! (`src/bin`, `tools/gearctl`). The layers, bottom to top, each a crate in `crates/`
//! that depends only on those below it (the compiler enforces it):
//!
//! - `gearwatch-model` ([`quad`], [`simd`], [`num`], [`gear`], [`signal`], [`rotor`]):
//!   mesh stiffness, signal processing, the rotor FE model and its integrators.
//! - `gearwatch-detect` ([`detect`]): the detector, pure (no files, no clock of its own).
//! - `gearwatch-config` ([`config`], [`cli`]): the gearbox file and the shared flags.
//! - `gearwatch-ipc` ([`ipc`], [`scenario`]): iceoryx2 wire types and ports;
//!   crack-growth scenario files.
//! - `gearwatch-fleet` ([`fleet`], feature `fleet`): Zenoh across hosts.
//! - `gearwatch-daemon` ([`daemon`]): the simulator and detector daemons (and, with the
//!   `fleet` feature, the fleet bridge).
//! - `gearwatch-lab` ([`evaluate`], [`bench`], [`report`], feature `lab`): offline
//!   evaluation, the latency benchmark, the report (plotters).
//! - `gearwatch-web` ([`web`], feature `web`): the live view in the browser and
//!   Prometheus metrics (`gearwatch-web`).
//!
//! Conventions: SI units everywhere inside the library (m, rad, N, s); millimetres and
//! degrees appear only at the edges (config keys, CLI flags, printed output), and then
//! the unit is part of the name (`depth_mm`, `position_deg`).

pub use gearwatch_config as config;
pub use gearwatch_config::cli;
pub use gearwatch_daemon as daemon;
pub use gearwatch_detect as detect;
#[cfg(feature = "fleet")]
pub use gearwatch_fleet as fleet;
pub use gearwatch_ipc as ipc;
pub use gearwatch_ipc::scenario;
#[cfg(feature = "lab")]
pub use gearwatch_lab::{analyze, bench, evaluate, recording, report};
pub use gearwatch_model::{gear, num, quad, rotor, signal, simd};
#[cfg(feature = "web")]
pub use gearwatch_web as web;

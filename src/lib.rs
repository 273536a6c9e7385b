//! gearwatch: condition monitoring of a cracked spur-gear pair in a geared rotor system.
//!
//! The physics follows "Fault Feature Analysis of a Cracked Gear Coupled Rotor System"
//! (the paper in the project's shared folder):
//! Layers, bottom to top (a file imports only its own layer and those below;
//! `tests/layering.rs` checks it):
//! - [`quad`], [`simd`]: quadrature and interpolation; cache-line-aligned buffers and the
//!   vector-kernel choice ([`simd::Kernel`]).
//! - [`gear`]: the improved time-varying mesh stiffness, healthy and cracked
//!   ([`gear::GearPair`], [`gear::CrackSpec`], [`gear::MeshStiffness`]).
//! - [`signal`]: statistics, spectra, decimation ([`signal::decimate::Decimator`]).
//! - [`rotor`]: the geared rotor from its SI description ([`rotor::Gearbox`]): FE model
//!   ([`rotor::RotorModel`]), modes, reduction, Newmark ([`rotor::ModalNewmark`]) and the
//!   stepping [`rotor::Simulator`].
//! - [`detect`]: the crack detector ([`detect::Monitor`]: healthy-model residual,
//!   indicators, alarm states with [`detect::AlarmLatch`]).
//! - [`config`], [`cli`]: the gearbox file ([`config::Config`], validated, embedded
//!   defaults) and the flags every binary shares, mapped onto the layers' own types.
//! - [`ipc`]: iceoryx2 services and wire types ([`ipc::FrameHeader`],
//!   [`ipc::publish::FramePublisher`], [`ipc::subscribe::FrameSubscriber`]).
//! - [`scenario`]: crack-growth scenario files; [`bench`]: the latency benchmark's
//!   frames, publisher loop and percentiles (`gearctl bench`); [`evaluate`]: detection
//!   quality offline (`gearctl evaluate`); [`fleet`]: Zenoh across hosts (sessions,
//!   the records that cross, one watched machine, the fleet view, remote frames).
//! - [`daemon`]: the simulator, detector and fleet-bridge daemons as types
//!   ([`daemon::sim::SimDaemon`], [`daemon::detect::DetectDaemon`],
//!   [`daemon::bridge::Bridge`]); [`report`]: the
//!   paper reproduced in figures and tables (`gearctl report`).
//!
//! Conventions: SI units everywhere inside the library (m, rad, N, s); millimetres and
//! degrees appear only at the edges (config keys, CLI flags, printed output), and then
//! the unit is part of the name (`depth_mm`, `position_deg`).

// Numerical kernels index several arrays in lock-step; iterator chains there read worse.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod cli;
pub mod config;
pub mod daemon;
pub mod detect;
pub mod evaluate;
pub mod fleet;
pub mod gear;
pub mod ipc;
pub mod num;
pub mod quad;
pub mod report;
pub mod rotor;
pub mod scenario;
pub mod signal;
pub mod simd;

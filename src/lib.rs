//! gearwatch: condition monitoring of a cracked spur-gear pair in a geared rotor system.
//!
//! The physics follows "Fault Feature Analysis of a Cracked Gear Coupled Rotor System"
//! (the paper in the project's shared folder):
//! - [`gear`]: the improved time-varying mesh stiffness (TVMS), healthy and cracked.
//! - [`cli`]: flags shared by every binary (the crack state).
//! - [`config`]: the gearbox description (TOML), validated, with embedded defaults.
//! - [`detect`]: the crack detector (healthy-model residual, indicators, alarm states).
//! - [`scenario`]: crack-growth scenario files.
//! - [`rotor`]: the geared rotor FE model, modes and time integration.
//! - [`signal`]: statistics, spectra, decimation.
//! - [`ipc`]: iceoryx2 services, node setup and the frame header wire format.
//! - [`quad`]: quadrature and interpolation helpers.
//! - [`simd`]: cache-line-aligned buffers for the vector kernels.
//!
//! Conventions: SI units everywhere inside the library (m, rad, N, s); millimetres and
//! degrees appear only at the edges (config keys, CLI flags, printed output), and then
//! the unit is part of the name (`depth_mm`, `position_deg`).

// Numerical kernels index several arrays in lock-step; iterator chains there read worse.
#![allow(clippy::needless_range_loop)]

pub mod cli;
pub mod config;
pub mod daemon;
pub mod detect;
pub mod gear;
pub mod ipc;
pub mod quad;
pub mod rotor;
pub mod scenario;
pub mod signal;
pub mod simd;

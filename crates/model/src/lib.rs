//! gearwatch-model: the physics of the cracked spur-gear pair in its geared rotor, after
//! Hui Ma et al., "Fault Feature Analysis of a Cracked Gear Coupled Rotor System" (2014).
//! SI units throughout (m, rad, N, s).
//!
//! - [`quad`], [`simd`], [`num`]: quadrature and interpolation; cache-line-aligned
//!   buffers and the vector-kernel choice ([`simd::Kernel`]); how numbers read in messages.
//! - [`gear`]: the improved time-varying mesh stiffness, healthy and cracked
//!   ([`gear::GearPair`], [`gear::CrackSpec`], [`gear::MeshStiffness`]).
//! - [`signal`]: statistics, spectra, decimation, extreme-value fits.
//! - [`rotor`]: the geared rotor from its SI description ([`rotor::Gearbox`]): FE model
//!   ([`rotor::RotorModel`]), modes, reduction, Newmark ([`rotor::ModalNewmark`]) and the
//!   stepping [`rotor::Simulator`].

pub mod gear;
pub mod num;
pub mod quad;
pub mod rotor;
pub mod signal;
pub mod simd;

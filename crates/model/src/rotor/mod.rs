//! The geared rotor (the paper's sections 3–4): finite element model, modal analysis,
//! modal reduction and the Newmark-β integrator that the simulator steps forever.
//! Built on [`crate::gear`] (mesh stiffness) and [`crate::signal`] (decimation); knows
//! nothing of files, flags or processes: [`Gearbox`] is its whole input.
//!
//! - [`spec`]: [`Gearbox`], the SI description everything here is built from.
//! - [`element`]: Timoshenko shaft element and gear disk matrices.
//! - [`model`]: [`RotorModel`], assembly of the two-shaft system, mesh coupling, loads,
//!   channels.
//! - [`limits`]: operating points and noise levels the simulator accepts.
//! - [`linalg`]: the dense helpers (products, generalized symmetric eigenproblem).
//! - [`modes`]: natural frequencies of M·ü + Ω·G·u̇ + K·u = 0.
//! - [`reduce`]: [`ReducedModel`], the modal reduction with the mesh as a rank-one
//!   term, and [`coupled_frequencies`] of the assembled rotor.
//! - [`step`]: [`StepInput`], the inputs of one time step.
//! - [`timestep`]: the Newmark step chosen from the speed.
//! - [`eigenbasis`]: the complex eigenbasis of the scaled state matrix.
//! - [`spectral`]: [`SpectralNewmark`], the production integrator: Newmark-β as a diagonal
//!   step in that eigenbasis, the mesh stiffness solved as one scalar equation.
//! - [`newmark`]: [`ModalNewmark`], the same scheme as one dense stacked sweep per step
//!   (Sherman–Morrison for the mesh): the fallback when no usable eigenbasis exists.
//! - [`integrator`]: [`Integrator`], whichever of the two applies.
//! - [`physical`]: [`PhysicalNewmark`], the textbook integrator in physical coordinates
//!   that the modal one must reproduce.
//! - [`plant`]: [`Plant`], what the simulated gearbox has and the model does not.
//! - [`sim`]: [`Simulator`], model + stiffness table + plant + decimation + noise,
//!   producing output samples forever.

pub mod eigenbasis;
pub mod element;
pub mod integrator;
pub mod limits;
pub mod linalg;
pub mod model;
pub mod modes;
pub mod newmark;
pub mod physical;
pub mod plant;
pub mod reduce;
pub mod sim;
pub mod spec;
pub mod spectral;
pub mod step;
pub mod timestep;

pub use integrator::Integrator;
pub use model::RotorModel;
pub use newmark::ModalNewmark;
pub use physical::PhysicalNewmark;
pub use plant::{Plant, ToothDeviations};
pub use reduce::{ReducedModel, coupled_frequencies};
pub use sim::{Block, SimError, SimOptions, Simulator};
pub use spec::{Damping, Gearbox};
pub use spectral::SpectralNewmark;
pub use step::StepInput;

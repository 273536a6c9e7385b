//! The geared rotor (the paper's sections 3–4): finite element model, modal analysis,
//! modal reduction and the Newmark-β integrator that the simulator steps forever.
//!
//! - [`element`]: Timoshenko shaft element and gear disk matrices.
//! - [`model`]: assembly of the two-shaft system, mesh coupling, loads, channels.

pub mod element;
pub mod linalg;
pub mod model;
pub mod modes;
pub mod newmark;
pub mod physical;
pub mod plant;
pub mod reduce;
pub mod sim;

pub use model::RotorModel;

//! The inputs of one integration step, shared by the production integrator
//! ([`super::newmark::ModalNewmark`]) and the reference one ([`super::physical::PhysicalNewmark`]).

/// Inputs of one step, all at the new time t + h.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepInput {
    /// Mesh stiffness k12 (N/m).
    pub k: f64,
    /// Static transmission error e12 (m).
    pub e: f64,
    /// Its rate de12/dt (m/s).
    pub e_dot: f64,
    /// Relative load change δ: torques are F·(1 + δ).
    pub load: f64,
}

//! The integrator the simulator steps: the diagonal step
//! ([`super::spectral::SpectralNewmark`]) when the state matrix has a usable eigenbasis,
//! otherwise the dense one ([`super::newmark::ModalNewmark`]), which needs none. Both
//! are the same Newmark-β scheme; the choice is made once per operating point.

use super::eigenbasis::Eigenbasis;
use super::linalg::EigenError;
use super::newmark::ModalNewmark;
use super::reduce::ReducedModel;
use super::spectral::SpectralNewmark;
use super::step::StepInput;
use crate::simd::Kernel;

/// One of the two equivalent Newmark steps.
#[derive(Debug, Clone)]
pub enum Integrator {
    Spectral(Box<SpectralNewmark>),
    Dense(Box<ModalNewmark>),
}

/// Forwards a call to whichever step is in use.
macro_rules! either {
    ($self:ident, $i:ident => $e:expr) => {
        match $self {
            Integrator::Spectral($i) => $e,
            Integrator::Dense($i) => $e,
        }
    };
}

impl Integrator {
    /// The diagonal step if the eigenbasis at `omega` is usable, else the dense step
    /// (logged: it is several times slower).
    pub fn new(red: &ReducedModel, omega: f64, h: f64) -> Result<Self, EigenError> {
        Self::from_basis(red, Eigenbasis::new(red, omega), omega, h)
    }

    /// The diagonal step on `basis` if there is one (computed for `red` at `omega`),
    /// else the dense step (logged, with `why`).
    pub fn from_basis(
        red: &ReducedModel,
        basis: Result<Eigenbasis, EigenError>,
        omega: f64,
        h: f64,
    ) -> Result<Self, EigenError> {
        match basis {
            Ok(b) => Ok(Self::Spectral(Box::new(SpectralNewmark::with_basis(
                red, b, h,
            )))),
            Err(e) => {
                tracing::warn!("diagonal Newmark step unavailable ({e}); using the dense step");
                Ok(Self::Dense(Box::new(ModalNewmark::new(red, omega, h)?)))
            }
        }
    }

    /// "spectral" or "dense".
    pub fn name(&self) -> &'static str {
        match self {
            Integrator::Spectral(_) => "spectral",
            Integrator::Dense(_) => "dense",
        }
    }

    /// Number of generalized coordinates.
    pub fn states(&self) -> usize {
        either!(self, i => i.states())
    }

    /// Time step (s).
    pub fn step_size(&self) -> f64 {
        either!(self, i => i.step_size())
    }

    /// Starts from the static deflection under `input`, at rest.
    pub fn start_static(&mut self, input: StepInput) {
        either!(self, i => i.start_static(input))
    }

    /// Sets displacement and velocity; the acceleration follows from `input`.
    pub fn set_state(&mut self, q: &[f64], qd: &[f64], input: StepInput) {
        either!(self, i => i.set_state(q, qd, input))
    }

    /// Advances one step, writing the channel accelerations at t + h into `acc`.
    #[inline]
    pub fn step(&mut self, input: StepInput, acc: &mut [f64]) {
        either!(self, i => i.step(input, acc))
    }

    /// Mesh deflection vᵀq (m).
    pub fn mesh_deflection(&self) -> f64 {
        either!(self, i => i.mesh_deflection())
    }

    /// Generalized displacements.
    pub fn displacement(&self) -> Vec<f64> {
        either!(self, i => i.displacement())
    }

    /// Generalized velocities.
    pub fn velocity(&self) -> Vec<f64> {
        either!(self, i => i.velocity())
    }

    /// The vector build in use.
    pub fn kernel(&self) -> Kernel {
        either!(self, i => i.kernel())
    }

    /// Forces a vector build (`false`, nothing changed, when this CPU cannot run it).
    pub fn set_kernel(&mut self, kernel: Kernel) -> bool {
        either!(self, i => i.set_kernel(kernel))
    }
}

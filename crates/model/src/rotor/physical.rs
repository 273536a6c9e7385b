//! Reference Newmark integrator in physical coordinates (dense LU, Sherman–Morrison per
//! step): slower than [`super::newmark::ModalNewmark`], and the reference the modal
//! integrator must reproduce (tests/rotor_model.rs).

use super::linalg::{dot, mat_vec, solve_complement};
use super::model::RotorModel;
use super::spec::Damping;
use super::step::StepInput;
use faer::Mat;
use faer::prelude::*;

/// Reference Newmark integrator in physical coordinates (dense; tests and the
/// full-model comparison). It solves for the new acceleration,
/// (M + h/2·C + h²/4·K)·a⁺ = F⁺ − C·v* − K·u* with the predictors u*, v*, rather than for
/// the new displacement: the displacement form multiplies solve errors by 4/h² when it
/// recovers accelerations, which was measured at 1e-3 of the signal here.
pub struct PhysicalNewmark {
    h: f64,
    mass: Mat<f64>,
    damp: Mat<f64>,
    lu: faer::linalg::solvers::PartialPivLu<f64>,
    w: Vec<f64>,
    vw: f64,
    v: Vec<f64>,
    load: Vec<f64>,
    k_mean: f64,
    c_mesh: f64,
    /// Displacement, velocity, acceleration.
    pub u: Vec<f64>,
    pub vel: Vec<f64>,
    pub acc: Vec<f64>,
    stiffness: Mat<f64>,
    rigid: Vec<f64>,
}

impl PhysicalNewmark {
    /// Factors M + h/2·(C + ΩG) + h²/4·(K0 + k̄VVᵀ).
    pub fn new(model: &RotorModel, k_mean: f64, damp: Damping, omega: f64, h: f64) -> Self {
        let nd = model.ndof;
        let c_mesh = 2.0 * damp.mesh_ratio * (k_mean * model.mesh_mass).sqrt();
        let v = model.mesh.clone();
        let c = Mat::from_fn(nd, nd, |i, j| {
            damp.alpha * model.mass[(i, j)]
                + damp.beta * model.stiffness[(i, j)]
                + c_mesh * v[i] * v[j]
                + omega * model.gyroscopic[(i, j)]
        });
        let kbar = model.stiffness_with_mesh(k_mean);
        let a = Mat::from_fn(nd, nd, |i, j| {
            model.mass[(i, j)] + 0.5 * h * c[(i, j)] + 0.25 * h * h * kbar[(i, j)]
        });
        let lu = a.partial_piv_lu();
        let vm = Mat::from_fn(nd, 1, |i, _| v[i]);
        let wm = lu.solve(&vm);
        let w: Vec<f64> = (0..nd).map(|i| wm[(i, 0)]).collect();
        let vw = dot(&v, &w);
        Self {
            h,
            mass: model.mass.clone(),
            damp: c,
            lu,
            w,
            vw,
            v,
            load: model.load.clone(),
            k_mean,
            c_mesh,
            u: vec![0.0; nd],
            vel: vec![0.0; nd],
            acc: vec![0.0; nd],
            stiffness: kbar,
            rigid: model.rigid.clone(),
        }
    }

    /// Static start: K(θ0)·u = F·(1 + δ) + V·k·e, at rest.
    pub fn start_static(&mut self, input: StepInput) {
        let nd = self.u.len();
        let mut k = self.stiffness.clone();
        for i in 0..nd {
            for j in 0..nd {
                k[(i, j)] += (input.k - self.k_mean) * self.v[i] * self.v[j];
            }
        }
        let rhs: Vec<f64> = (0..nd)
            .map(|i| self.load[i] * (1.0 + input.load) + self.v[i] * input.k * input.e)
            .collect();
        self.u = solve_complement(&k, &self.mass, &self.rigid, &rhs);
        self.vel.iter_mut().for_each(|x| *x = 0.0);
        self.acc.iter_mut().for_each(|x| *x = 0.0);
    }

    /// One step; returns the mesh deflection Vᵀu.
    pub fn step(&mut self, input: StepInput) -> f64 {
        let h = self.h;
        let nd = self.u.len();
        let up: Vec<f64> = (0..nd)
            .map(|i| self.u[i] + h * self.vel[i] + 0.25 * h * h * self.acc[i])
            .collect();
        let vp: Vec<f64> = (0..nd)
            .map(|i| self.vel[i] + 0.5 * h * self.acc[i])
            .collect();
        let ku = mat_vec(&self.stiffness, &up);
        let cv = mat_vec(&self.damp, &vp);
        let s = input.k - self.k_mean;
        let pu = dot(&self.v, &up);
        let fm = input.k * input.e + self.c_mesh * input.e_dot - s * pu;
        let rhs = Mat::from_fn(nd, 1, |i, _| {
            self.load[i] * (1.0 + input.load) + self.v[i] * fm - ku[i] - cv[i]
        });
        let y = self.lu.solve(&rhs);
        let y: Vec<f64> = (0..nd).map(|i| y[(i, 0)]).collect();
        let sh = 0.25 * h * h * s;
        let coef = sh * dot(&self.v, &y) / (1.0 + sh * self.vw);
        self.acc = (0..nd).map(|i| y[i] - coef * self.w[i]).collect();
        for i in 0..nd {
            self.u[i] = up[i] + 0.25 * h * h * self.acc[i];
            self.vel[i] = vp[i] + 0.5 * h * self.acc[i];
        }
        dot(&self.v, &self.u)
    }
}

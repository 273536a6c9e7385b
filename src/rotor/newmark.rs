//! Newmark-β time integration (average acceleration: β = 1/4, γ = 1/2) of
//! M·ü + (C + Ω·G)·u̇ + K(t)·u = F(t) with K(t) = K0 + k12(θ(t))·V·Vᵀ.
//!
//! [`ModalNewmark`] is the production integrator, on the reduced (or full) modal model:
//! mass I, mean stiffness Λ diagonal, dense damping D' = D + Ω·G_r. It uses the
//! acceleration form: with predictors q* = q + h·q̇ + h²/4·q̈ and v* = q̇ + h/2·q̈,
//! (I + h/2·D' + h²/4·(Λ + s·v·vᵀ))·q̈⁺ = f⁺ − D'·v* − (Λ + s·v·vᵀ)·q*, s = k12 − k̄.
//! The effective matrix A = I + h/2·D' + h²/4·Λ is inverted once per operating point
//! (speed); the rank-one mesh term is handled by Sherman–Morrison with w = A⁻¹·v, so a
//! step is two dense mat-vecs with precomputed A⁻¹·Λ and A⁻¹·D' plus O(n) work, no
//! allocation and no refactorisation.
//!
//! (A diagonalised form, trapezoidal rule in the complex eigenbasis of the state matrix,
//! was tried first: half the flops, but the eigenvector matrix of the full model is ill
//! conditioned where x and y modes nearly coincide, costing 1e-3 of accuracy and once a
//! non-converging eigen-solve. The dense form is robust and fast enough.)
//!
//! [`PhysicalNewmark`] is the textbook form in physical coordinates (dense LU, Sherman–
//! Morrison per step): slower, the reference the modal integrator must reproduce.

use super::linalg::{dot, mat_vec, solve_complement};
use super::model::RotorModel;
use super::reduce::{Damping, ReducedModel};
use faer::Mat;
use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;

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

/// Newmark on the modal model (see the module doc).
#[derive(Debug, Clone)]
pub struct ModalNewmark {
    h: f64,
    n: usize,
    /// Row stride of the padded matrices.
    stride: usize,
    /// A⁻¹·Λ and A⁻¹·D', column-major, columns padded to `stride` rows.
    pl: Vec<f64>,
    pd: Vec<f64>,
    /// D' itself (padded), for consistent initial accelerations.
    dp: Vec<f64>,
    /// A⁻¹·f_r, A⁻¹·v.
    af: Vec<f64>,
    w: Vec<f64>,
    vw: f64,
    lambda: Vec<f64>,
    v: Vec<f64>,
    load: Vec<f64>,
    /// Channel rows, column-major: column j holds every channel's weight of q_j.
    out: Vec<f64>,
    nch: usize,
    /// Scratch for y = A⁻¹·(…).
    ys: Vec<f64>,
    k_mean: f64,
    c_mesh: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    qs: Vec<f64>,
    vs: Vec<f64>,
}

/// Rows per register block in the effective-matrix product. The two products get
/// separate accumulators so the FMA dependency chains are n long, not 2n: the step is
/// latency-bound otherwise (measured).
const BLOCK: usize = 32;

/// Σ a·b with eight accumulators (vectorises); `FMA` selects fused multiply-adds, used
/// only where the CPU has them (see [`ModalNewmark::step`]).
#[inline(always)]
fn dotp_impl<const FMA: bool>(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 8];
    let chunks = n / 8;
    for k in 0..chunks {
        for l in 0..8 {
            let i = 8 * k + l;
            acc[l] = if FMA {
                a[i].mul_add(b[i], acc[l])
            } else {
                acc[l] + a[i] * b[i]
            };
        }
    }
    let mut s = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
    for i in 8 * chunks..n {
        s += a[i] * b[i];
    }
    s
}

impl ModalNewmark {
    /// Prepares the integrator for spin `omega` (rad/s of shaft 1) and step `h` (s).
    pub fn new(red: &ReducedModel, omega: f64, h: f64) -> Result<Self, super::linalg::EigenError> {
        let n = red.n;
        let stride = n.div_ceil(BLOCK) * BLOCK;
        let dp = Mat::from_fn(n, n, |i, j| {
            red.damping[(i, j)] + omega * red.gyroscopic[(i, j)]
        });
        let a = Mat::from_fn(n, n, |i, j| {
            f64::from(i == j) * (1.0 + 0.25 * h * h * red.lambda[i]) + 0.5 * h * dp[(i, j)]
        });
        let ainv = a.partial_piv_lu().inverse();
        let pad = |m: &Mat<f64>| {
            let mut out = vec![0.0; m.ncols() * stride];
            for j in 0..m.ncols() {
                for i in 0..m.nrows() {
                    out[j * stride + i] = m[(i, j)];
                }
            }
            out
        };
        let nch = red.channel_rows.nrows();
        let mut out = vec![0.0; n * nch];
        for j in 0..n {
            for c in 0..nch {
                out[j * nch + c] = red.channel_rows[(c, j)];
            }
        }
        let pl = Mat::from_fn(n, n, |i, j| ainv[(i, j)] * red.lambda[j]);
        let pd = &ainv * &dp;
        let padv = |mut x: Vec<f64>| {
            x.resize(stride, 0.0);
            x
        };
        let af = padv(mat_vec(&ainv, &red.load));
        let w = padv(mat_vec(&ainv, &red.mesh));
        let vw = dot(&red.mesh, &w);
        Ok(Self {
            h,
            n,
            stride,
            pl: pad(&pl),
            pd: pad(&pd),
            dp: pad(&dp),
            af,
            w,
            vw,
            lambda: red.lambda.clone(),
            v: padv(red.mesh.clone()),
            load: red.load.clone(),
            out,
            nch,
            ys: vec![0.0; stride],
            k_mean: red.k_mean,
            c_mesh: red.c_mesh,
            q: vec![0.0; stride],
            qd: vec![0.0; stride],
            qdd: vec![0.0; stride],
            qs: vec![0.0; stride],
            vs: vec![0.0; stride],
        })
    }

    /// Number of generalized coordinates integrated per step.
    pub fn states(&self) -> usize {
        self.n
    }

    /// Time step (s).
    pub fn step_size(&self) -> f64 {
        self.h
    }

    /// Starts from the static deflection under the given inputs, at rest.
    pub fn start_static(&mut self, input: StepInput) {
        let n = self.n;
        let s = input.k - self.k_mean;
        // (Λ + s·v·vᵀ)·q = f_r·(1 + δ) + v·k·e, by Sherman–Morrison on the diagonal Λ.
        let y: Vec<f64> = (0..n)
            .map(|i| {
                (self.load[i] * (1.0 + input.load) + self.v[i] * input.k * input.e) / self.lambda[i]
            })
            .collect();
        let lv: Vec<f64> = (0..n).map(|i| self.v[i] / self.lambda[i]).collect();
        let coef = s * dot(&self.v, &y) / (1.0 + s * dot(&self.v, &lv));
        for i in 0..n {
            self.q[i] = y[i] - coef * lv[i];
            self.qd[i] = 0.0;
            self.qdd[i] = 0.0;
        }
    }

    /// Sets displacement `q` and velocity `qd` (generalized coordinates); the
    /// acceleration is made consistent with the equation of motion under `input`.
    pub fn set_state(&mut self, q: &[f64], qd: &[f64], input: StepInput) {
        let n = self.n;
        self.q[..n].copy_from_slice(&q[..n]);
        self.qd[..n].copy_from_slice(&qd[..n]);
        // Consistent acceleration: q̈ = f − D'·q̇ − (Λ + s·v·vᵀ)·q (mass is I).
        let s = input.k - self.k_mean;
        let p = dot(&self.v, &self.q[..n]);
        let st = self.stride;
        for i in 0..n {
            let dq: f64 = (0..n).map(|j| self.dp[j * st + i] * self.qd[j]).sum();
            self.qdd[i] = self.load[i] * (1.0 + input.load)
                + self.v[i] * (input.k * input.e - s * p)
                - self.lambda[i] * self.q[i]
                - dq;
        }
    }

    /// Advances one step; writes the channel accelerations at t + h into `acc` (m/s²)
    /// and returns the mesh deflection Vᵀu (m). Uses an AVX2/FMA build of the same code
    /// when the CPU has it (AVX-512 preferred; detected at run time), the portable one
    /// otherwise.
    #[inline]
    pub fn step(&mut self, input: StepInput, acc: &mut [f64]) -> f64 {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the feature the function is compiled for was just detected.
                return unsafe { self.step_avx512(input, acc) };
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the features the function is compiled for were just detected.
                return unsafe { self.step_avx2(input, acc) };
            }
        }
        self.step_impl::<false>(input, acc)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    unsafe fn step_avx512(&mut self, input: StepInput, acc: &mut [f64]) -> f64 {
        self.step_impl::<true>(input, acc)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn step_avx2(&mut self, input: StepInput, acc: &mut [f64]) -> f64 {
        self.step_impl::<true>(input, acc)
    }

    #[inline(always)]
    fn step_impl<const FMA: bool>(&mut self, input: StepInput, acc: &mut [f64]) -> f64 {
        let (h, n, st) = (self.h, self.n, self.stride);
        let h2 = 0.25 * h * h;
        for i in 0..st {
            self.qs[i] = self.q[i] + h * self.qd[i] + h2 * self.qdd[i];
            self.vs[i] = self.qd[i] + 0.5 * h * self.qdd[i];
        }
        let s = input.k - self.k_mean;
        let ps = dotp_impl::<FMA>(&self.v, &self.qs);
        let fm = input.k * input.e + self.c_mesh * input.e_dot - s * ps;
        let lf = 1.0 + input.load;
        // y = A⁻¹·(f − Λq* − D'v*): column axpys over padded columns (vectorise, no
        // horizontal sums), then the Sherman–Morrison correction.
        // Rows in blocks of BLOCK held in registers across the whole column sweep.
        let ys = &mut self.ys;
        for blk in (0..st).step_by(BLOCK) {
            let mut acc = [0.0f64; BLOCK];
            let mut acd = [0.0f64; BLOCK];
            for j in 0..n {
                let (a, b) = (self.qs[j], self.vs[j]);
                let o = j * st + blk;
                let cl = &self.pl[o..o + BLOCK];
                let cd = &self.pd[o..o + BLOCK];
                for r in 0..BLOCK {
                    if FMA {
                        acc[r] = cl[r].mul_add(a, acc[r]);
                        acd[r] = cd[r].mul_add(b, acd[r]);
                    } else {
                        acc[r] += cl[r] * a;
                        acd[r] += cd[r] * b;
                    }
                }
            }
            for r in 0..BLOCK {
                ys[blk + r] = acc[r] + acd[r];
            }
        }
        // Padded to the stride (zeros beyond n), so these loops vectorise.
        for i in 0..st {
            self.qdd[i] = self.af[i] * lf + self.w[i] * fm - ys[i];
        }
        let vy = dotp_impl::<FMA>(&self.v, &self.qdd);
        let sh = h2 * s;
        let coef = sh * vy / (1.0 + sh * self.vw);
        for i in 0..st {
            self.qdd[i] -= coef * self.w[i];
            self.q[i] = self.qs[i] + h2 * self.qdd[i];
            self.qd[i] = self.vs[i] + 0.5 * h * self.qdd[i];
        }
        let p = dotp_impl::<FMA>(&self.v, &self.q);
        // Channel outputs in register blocks of 8 (the default has exactly 8 channels).
        let nch = self.nch.min(acc.len());
        for c0 in (0..nch).step_by(8) {
            let width = (nch - c0).min(8);
            // Four partial sums over j break the dependency chain.
            let mut local = [[0.0f64; 8]; 4];
            for j in 0..n {
                let base = j * self.nch + c0;
                let x = self.qdd[j];
                let part = &mut local[j % 4];
                if width == 8 {
                    let c = &self.out[base..base + 8];
                    for r in 0..8 {
                        part[r] = if FMA {
                            c[r].mul_add(x, part[r])
                        } else {
                            part[r] + c[r] * x
                        };
                    }
                } else {
                    for r in 0..width {
                        part[r] += self.out[base + r] * x;
                    }
                }
            }
            for r in 0..width {
                acc[c0 + r] = (local[0][r] + local[1][r]) + (local[2][r] + local[3][r]);
            }
        }
        p
    }

    /// Generalized displacements q.
    pub fn displacement(&self) -> Vec<f64> {
        self.q[..self.n].to_vec()
    }

    /// Generalized velocities q̇.
    pub fn velocity(&self) -> Vec<f64> {
        self.qd[..self.n].to_vec()
    }
}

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

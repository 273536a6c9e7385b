//! Newmark-β time integration (average acceleration: β = 1/4, γ = 1/2) of
//! M·ü + (C + Ω·G)·u̇ + K(t)·u = F(t) with K(t) = K0 + k12(θ(t))·V·Vᵀ.
//!
//! [`ModalNewmark`] is the production integrator, on the reduced (or full) modal model:
//! mass I, mean stiffness Λ diagonal, dense damping D' = D + Ω·G_r. It uses the
//! acceleration form: with predictors q* = q + h·q̇ + h²/4·q̈ and v* = q̇ + h/2·q̈,
//! (I + h/2·D' + h²/4·(Λ + s·v·vᵀ))·q̈⁺ = f⁺ − D'·v* − (Λ + s·v·vᵀ)·q*, s = k12 − k̄.
//! The effective matrix A = I + h/2·D' + h²/4·Λ is inverted once per operating point
//! (speed); the rank-one mesh term is handled by Sherman–Morrison with w = A⁻¹·v, so a
//! step is one dense product with the precomputed [A⁻¹·Λ | A⁻¹·D'] plus O(n) work, no
//! allocation and no refactorisation. The output channels (rows O of the modal shapes)
//! are linear in q̈⁺, so their rows O·A⁻¹·Λ and O·A⁻¹·D' are stacked under the product's:
//! the channel accelerations come out of the same sweep plus two scalar terms, instead of
//! a second, latency-bound product per step. With cache-line-aligned matrices
//! (split loads made the sweep load-bound) the step went from 490 to 280 ns
//! (`cargo bench --bench integrator`).
//!
//! (A diagonalised form, trapezoidal rule in the complex eigenbasis of the state matrix,
//! was tried first: half the flops, but the eigenvector matrix of the full model is ill
//! conditioned where x and y modes nearly coincide, costing 1e-3 of accuracy and once a
//! non-converging eigen-solve. The dense form is robust and fast enough.)
//!
//! [`super::physical::PhysicalNewmark`] is the textbook form in physical coordinates:
//! slower, the reference the modal integrator must reproduce.

use super::linalg::{dot, mat_vec};
use super::reduce::ReducedModel;
use super::step::StepInput;
use crate::simd::{Aligned, Kernel};
use faer::Mat;
use faer::linalg::solvers::DenseSolveCore;

/// Newmark on the modal model (see the module doc).
#[derive(Debug, Clone)]
pub struct ModalNewmark {
    h: f64,
    n: usize,
    /// Coordinate rows plus at least one, padded to a multiple of 8 (vectors are this
    /// long, zeros past n); row n of the stacked product is vᵀ·A⁻¹·(…).
    nq: usize,
    /// Rows of the stacked product: nq coordinate rows, then the channel rows, padded to
    /// a multiple of 8. Column stride of `pl` and `pd`.
    stride: usize,
    /// [A⁻¹·Λ; O·A⁻¹·Λ] and [A⁻¹·D'; O·A⁻¹·D'], column-major, `stride` rows, n columns.
    pl: Aligned,
    pd: Aligned,
    /// D' itself (n × n, column-major), for consistent initial accelerations.
    dp: Vec<f64>,
    /// A⁻¹·f_r, A⁻¹·v (padded to nq), and their channel images O·A⁻¹·f_r, O·A⁻¹·v.
    af: Vec<f64>,
    w: Vec<f64>,
    oaf: Vec<f64>,
    ow: Vec<f64>,
    vw: f64,
    /// vᵀ·A⁻¹·f_r.
    vaf: f64,
    lambda: Vec<f64>,
    v: Vec<f64>,
    load: Vec<f64>,
    nch: usize,
    /// Result of the stacked product.
    ys: Vec<f64>,
    k_mean: f64,
    c_mesh: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    qs: Vec<f64>,
    vs: Vec<f64>,
    /// The build of the step that runs (chosen once, at construction).
    kernel: Kernel,
}

/// Σ a·b over equal-length slices with eight accumulators (vectorises); `FMA` selects
/// fused multiply-adds, used only where the CPU has them (see [`ModalNewmark::step`]).
#[inline(always)]
fn dotp_impl<const FMA: bool>(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 8];
    let mut ca = a.chunks_exact(8);
    let mut cb = b.chunks_exact(8);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for l in 0..8 {
            acc[l] = if FMA {
                x[l].mul_add(y[l], acc[l])
            } else {
                acc[l] + x[l] * y[l]
            };
        }
    }
    let mut s = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        s += x * y;
    }
    s
}

/// Rows `row0..row0 + B` of y = PL·a + PD·b (column-major, column stride `st`, n
/// columns). The B rows of both products are held in registers across the column sweep,
/// in separate accumulators so that the FMA dependency chains are n long, not 2n (the
/// sweep is latency-bound otherwise).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rows<const B: usize, const FMA: bool>(
    pl: &[f64],
    pd: &[f64],
    a: &[f64],
    b: &[f64],
    st: usize,
    row0: usize,
    n: usize,
    y: &mut [f64],
) {
    let mut acc = [0.0f64; B];
    let mut acd = [0.0f64; B];
    for j in 0..n {
        let (x, z) = (a[j], b[j]);
        let o = j * st + row0;
        // cannot fail: each slice is exactly B long (an out-of-range o would panic on the
        // slicing, and `stride` pads the columns so that it cannot be).
        let cl: &[f64; B] = pl[o..o + B].try_into().expect("block in range");
        // cannot fail: as above.
        let cd: &[f64; B] = pd[o..o + B].try_into().expect("block in range");
        for r in 0..B {
            if FMA {
                acc[r] = cl[r].mul_add(x, acc[r]);
                acd[r] = cd[r].mul_add(z, acd[r]);
            } else {
                acc[r] += cl[r] * x;
                acd[r] += cd[r] * z;
            }
        }
    }
    for r in 0..B {
        y[row0 + r] = acc[r] + acd[r];
    }
}

impl ModalNewmark {
    /// Prepares the integrator for spin `omega` (rad/s of shaft 1) and step `h` (s).
    pub fn new(red: &ReducedModel, omega: f64, h: f64) -> Result<Self, super::linalg::EigenError> {
        let n = red.n;
        let nch = red.channel_rows.nrows();
        // At least one padding row below the coordinates: it carries vᵀ·A⁻¹·(…).
        let nq = (n + 1).div_ceil(8) * 8;
        let stride = nq + nch.div_ceil(8) * 8;
        let dp = Mat::from_fn(n, n, |i, j| {
            red.damping[(i, j)] + omega * red.gyroscopic[(i, j)]
        });
        let a = Mat::from_fn(n, n, |i, j| {
            f64::from(i == j) * (1.0 + 0.25 * h * h * red.lambda[i]) + 0.5 * h * dp[(i, j)]
        });
        let ainv = a.partial_piv_lu().inverse();
        let o = &red.channel_rows;
        // Stacks m (n × n) over O·m (nch × n), column-major with `stride` rows.
        let stack = |m: &Mat<f64>| {
            let om = o * m;
            let mut out = vec![0.0; n * stride];
            for j in 0..n {
                for i in 0..n {
                    out[j * stride + i] = m[(i, j)];
                }
                out[j * stride + n] = (0..n).map(|i| red.mesh[i] * m[(i, j)]).sum();
                for c in 0..nch {
                    out[j * stride + nq + c] = om[(c, j)];
                }
            }
            out
        };
        let pl = Mat::from_fn(n, n, |i, j| ainv[(i, j)] * red.lambda[j]);
        let pd = &ainv * &dp;
        let padv = |mut x: Vec<f64>| {
            x.resize(nq, 0.0);
            x
        };
        let af = mat_vec(&ainv, &red.load);
        let w = mat_vec(&ainv, &red.mesh);
        let vw = dot(&red.mesh, &w);
        let vaf = dot(&red.mesh, &af);
        let image = |x: &[f64]| -> Vec<f64> {
            (0..nch)
                .map(|c| (0..n).map(|j| o[(c, j)] * x[j]).sum())
                .collect()
        };
        let mut me = Self {
            h,
            n,
            nq,
            stride,
            pl: Aligned::from_vec(&stack(&pl)),
            pd: Aligned::from_vec(&stack(&pd)),
            dp: (0..n * n).map(|k| dp[(k % n, k / n)]).collect(),
            oaf: image(&af),
            ow: image(&w),
            af: padv(af),
            w: padv(w),
            vw,
            vaf,
            lambda: red.lambda.clone(),
            v: padv(red.mesh.clone()),
            load: red.load.clone(),
            nch,
            ys: vec![0.0; stride],
            k_mean: red.k_mean,
            c_mesh: red.c_mesh,
            q: vec![0.0; nq],
            qd: vec![0.0; nq],
            qdd: vec![0.0; nq],
            qs: vec![0.0; nq],
            vs: vec![0.0; nq],
            kernel: Kernel::Portable,
        };
        me.kernel = crate::simd::pick("the integrator's dense step", me.q.len(), |k| {
            me.time_steps(k)
        });
        Ok(me)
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
        let coef = s * dot(&self.v[..n], &y) / (1.0 + s * dot(&self.v[..n], &lv));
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
        let p = dot(&self.v[..n], &self.q[..n]);
        for i in 0..n {
            let dq: f64 = (0..n).map(|j| self.dp[j * n + i] * self.qd[j]).sum();
            self.qdd[i] = self.load[i] * (1.0 + input.load)
                + self.v[i] * (input.k * input.e + self.c_mesh * input.e_dot - s * p)
                - self.lambda[i] * self.q[i]
                - dq;
        }
    }

    /// Wall time of 50 steps of a copy with kernel `k` (the kernel calibration's probe:
    /// the real matrices, a steady input; the dense step costs 1-25 µs).
    fn time_steps(&self, k: Kernel) -> f64 {
        let mut probe = self.clone();
        probe.kernel = k;
        let mut acc = vec![0.0; self.nch];
        let input = StepInput {
            k: self.k_mean,
            ..Default::default()
        };
        let t = std::time::Instant::now();
        for _ in 0..50 {
            probe.step(std::hint::black_box(input), &mut acc);
        }
        std::hint::black_box(&acc);
        t.elapsed().as_secs_f64()
    }

    /// The build of the step in use.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Runs `kernel`'s build of the step from now on; refused (`false`, nothing changed)
    /// when this CPU cannot run it.
    pub fn set_kernel(&mut self, kernel: Kernel) -> bool {
        Kernel::switch(&mut self.kernel, kernel)
    }

    /// Advances one step; writes the channel accelerations at t + h into `acc` (m/s²)
    /// ([`ModalNewmark::mesh_deflection`] gives Vᵀu). Runs the AVX-512, AVX2/FMA or
    /// portable build of the same code ([`ModalNewmark::kernel`]: the one the calibration
    /// found fastest on this CPU, or the one `GEARWATCH_KERNEL` forces).
    #[inline]
    pub fn step(&mut self, input: StepInput, acc: &mut [f64]) {
        match self.kernel {
            // SAFETY: `kernel` is only ever a kernel whose features were detected
            // (`simd::pick`, `set_kernel` check `available`).
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { self.step_avx512(input, acc) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { self.step_avx2(input, acc) },
            _ => self.step_impl::<false, 16>(input, acc),
        }
    }

    // Block heights: 40 rows = 5 + 5 zmm accumulators of 32 registers; 24 rows = 6 + 6
    // ymm of 16; 16 rows = 8 + 8 xmm of 16.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    unsafe fn step_avx512(&mut self, input: StepInput, acc: &mut [f64]) {
        self.step_impl::<true, 40>(input, acc)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn step_avx2(&mut self, input: StepInput, acc: &mut [f64]) {
        self.step_impl::<true, 24>(input, acc)
    }

    #[inline(always)]
    fn step_impl<const FMA: bool, const B: usize>(&mut self, input: StepInput, acc: &mut [f64]) {
        let (h, n, nq, st) = (self.h, self.n, self.nq, self.stride);
        let h2 = 0.25 * h * h;
        let hh = 0.5 * h;
        // Equal-length slices: the loops below vectorise without bounds checks.
        let (q, qd, qdd) = (&mut self.q[..nq], &mut self.qd[..nq], &mut self.qdd[..nq]);
        let (qs, vs) = (&mut self.qs[..nq], &mut self.vs[..nq]);
        let (af, w, v) = (&self.af[..nq], &self.w[..nq], &self.v[..nq]);
        for i in 0..nq {
            qs[i] = q[i] + h * qd[i] + h2 * qdd[i];
            vs[i] = qd[i] + hh * qdd[i];
        }
        let s = input.k - self.k_mean;
        let ps = dotp_impl::<FMA>(v, qs);
        let fm = input.k * input.e + self.c_mesh * input.e_dot - s * ps;
        let lf = 1.0 + input.load;
        // Known before the sweep, so its division overlaps it.
        let sh = h2 * s;
        let inv_den = 1.0 / (1.0 + sh * self.vw);
        // ys = [A⁻¹; O·A⁻¹]·(Λq* + D'v*), in register blocks of B rows, then of 8.
        let ys = &mut self.ys[..st];
        let (pl, pd) = (self.pl.as_slice(), self.pd.as_slice());
        let mut row = 0;
        while row + B <= st {
            rows::<B, FMA>(pl, pd, qs, vs, st, row, n, ys);
            row += B;
        }
        while row < st {
            rows::<8, FMA>(pl, pd, qs, vs, st, row, n, ys);
            row += 8;
        }
        // q̈ = A⁻¹·(f − Λq* − D'v*), then the Sherman–Morrison correction, which needs
        // vᵀ·q̈ = vᵀA⁻¹f_r·(1 + δ) + vᵀw·f_m − (row n of ys): no dot product after the sweep.
        let (yq, ych) = ys.split_at(nq);
        let vy = self.vaf * lf + self.vw * fm - yq[n];
        for i in 0..nq {
            qdd[i] = af[i] * lf + w[i] * fm - yq[i];
        }
        // Row n is vᵀ·A⁻¹·(…), not a coordinate: its q, q̇, q̈ stay 0.
        qdd[n] = 0.0;
        let coef = sh * vy * inv_den;
        for i in 0..nq {
            qdd[i] -= coef * w[i];
            q[i] = qs[i] + h2 * qdd[i];
            qd[i] = vs[i] + hh * qdd[i];
        }
        // Channels: O·q̈ = O·A⁻¹f·(1 + δ) + O·w·(f_m − coef) − (rows below nq of ys).
        let nch = self.nch.min(acc.len());
        let g = fm - coef;
        for c in 0..nch {
            acc[c] = self.oaf[c] * lf + self.ow[c] * g - ych[c];
        }
    }

    /// Mesh deflection Vᵀu = vᵀq (m) at the current step.
    pub fn mesh_deflection(&self) -> f64 {
        dot(&self.v[..self.n], &self.q[..self.n])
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

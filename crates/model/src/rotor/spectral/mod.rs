//! Newmark-β (average acceleration) as a diagonal step in the eigenbasis of the state
//! matrix: the production integrator.
//!
//! Average-acceleration Newmark with consistent accelerations is the trapezoidal rule on
//! the first-order form ξ̇ = A·ξ + b_f·u_f(t) + b_v·u_m(t), where u_f = 1 + δ scales the
//! load torques and u_m = k·e + c_m·ė − (k − k̄)·vᵀq is the mesh force beyond the mean
//! stiffness (see [`super::eigenbasis`] for ξ and A). In the eigenbasis (ξ = Σ w·Re(x·z))
//! every coordinate advances on its own:
//!
//!   z⁺ = λ·z + γ_f·(u_f + u_f⁺) + γ_v·(u_m + u_m⁺),  λ = (1 + hμ/2)/(1 − hμ/2),
//!   γ = (h/2)·yᵀb / (1 − hμ/2).
//!
//! u_m⁺ depends on the new mesh deflection p⁺ = vᵀq⁺ (the stiffness is implicit, as in
//! the dense step): p⁺ is linear in u_m⁺, so it is solved as one scalar equation. Every
//! output is a fixed real functional of z⁺, hence of z before the update: one sweep of
//! 1 + channels complex dot products over the current z gives p⁺ and all channel
//! accelerations, and a second sweep updates z. Per step that is about 10·m complex
//! multiply-adds for m eigenvalues (31 for the 20 kHz reduction) where the dense step
//! ([`super::newmark::ModalNewmark`]) does a 40 × 62 real product: it is the same
//! arithmetic, in other coordinates (tests/spectral.rs compares the two, and this one
//! against [`super::physical::PhysicalNewmark`]).

use super::eigenbasis::Eigenbasis;
use super::linalg::{EigenError, dot};
use super::reduce::ReducedModel;
use super::step::StepInput;
use crate::simd::{Aligned, Kernel};
use faer::c64;
use kernels::{RB, Update};

/// Steps per timing round of the kernel calibration (about 30-300 µs of stepping).
const CALIBRATION_STEPS: usize = 300;

mod kernels;

/// The diagonal Newmark step (see the module doc).
#[derive(Debug, Clone)]
pub struct SpectralNewmark {
    h: f64,
    n: usize,
    /// Complex states, padded to a multiple of 8 (zeros past the kept eigenvalues).
    mp: usize,
    /// Rows of the sweep: the mesh deflection, then the channels, padded to RB.
    rp: usize,
    nch: usize,
    zr: Aligned,
    zi: Aligned,
    /// λ, γ_f, γ_v per state (real and imaginary parts).
    lr: Aligned,
    li: Aligned,
    gfr: Aligned,
    gfi: Aligned,
    gvr: Aligned,
    gvi: Aligned,
    /// Row r's functional of z before the update, Re(c_r·z), laid out for [`sweep`].
    coef: Aligned,
    /// Row r's coefficients of a = u_f + u_f⁺ and b = u_m + u_m⁺.
    ra: Vec<f64>,
    rb: Vec<f64>,
    /// Channel feedthrough: O·f_r and O·v (the force terms of q̈⁺).
    of: Vec<f64>,
    ov: Vec<f64>,
    /// Sweep results.
    d: Vec<f64>,
    /// u_f, u_m and vᵀq at the current time.
    uf: f64,
    um: f64,
    p: f64,
    basis: Eigenbasis,
    lambda: Vec<f64>,
    v: Vec<f64>,
    load: Vec<f64>,
    k_mean: f64,
    c_mesh: f64,
    kernel: Kernel,
}

impl SpectralNewmark {
    /// Prepares the step for spin `omega` (rad/s of shaft 1) and step `h` (s). Fails when
    /// the eigenbasis is unusable ([`Eigenbasis::new`]); the dense step then applies.
    pub fn new(red: &ReducedModel, omega: f64, h: f64) -> Result<Self, EigenError> {
        Ok(Self::with_basis(red, Eigenbasis::new(red, omega)?, h))
    }

    /// The step on an eigenbasis already computed for `red` at the speed (the step rule
    /// needs the same one).
    pub fn with_basis(red: &ReducedModel, basis: Eigenbasis, h: f64) -> Self {
        let (n, m) = (red.n, basis.len());
        let nch = red.channel_rows.nrows();
        let mp = m.div_ceil(8).max(1) * 8;
        let rp = (1 + nch).div_ceil(RB) * RB;
        let mut st = vec![vec![0.0; mp]; 6];
        let mut coef = vec![0.0; rp * mp * 2];
        // Offset of (row r, state j) in the sweep's layout: [row block][chunk of 8][row in
        // block][re 8 | im 8].
        let at = |r: usize, j: usize| ((r / RB * (mp / 8) + j / 8) * RB + r % RB) * 16 + j % 8;
        let (mut ra, mut rb) = (vec![0.0; rp], vec![0.0; rp]);
        for j in 0..m {
            let (mu, w) = (basis.mu[j], basis.weight[j]);
            let (x, y) = (basis.x(j), basis.y(j));
            let den = c64::new(1.0, 0.0) - mu * (0.5 * h);
            let lam = (c64::new(1.0, 0.0) + mu * (0.5 * h)) / den;
            let bf: c64 = (0..n).map(|i| y[n + i] * red.load[i]).sum();
            let bv: c64 = (0..n).map(|i| y[n + i] * red.mesh[i]).sum();
            let gf = bf * (0.5 * h) / den;
            let gv = bv * (0.5 * h) / den;
            for (k, val) in [lam.re, lam.im, gf.re, gf.im, gv.re, gv.im]
                .into_iter()
                .enumerate()
            {
                st[k][j] = val;
            }
            // Row 0: p = vᵀq = Σ (v_i/√λ_i)·ξ_i; rows 1..: O·q̈ = O·(lower half of A·ξ).
            let pi: c64 = (0..n)
                .map(|i| x[i] * (red.mesh[i] / basis.scale[i]))
                .sum::<c64>()
                * w;
            let mut set = |r: usize, c: c64| {
                let cl = c * lam;
                coef[at(r, j)] = cl.re;
                coef[at(r, j) + 8] = -cl.im;
                ra[r] += (c * gf).re;
                rb[r] += (c * gv).re;
            };
            set(0, pi);
            for ch in 0..nch {
                let ox: c64 = (0..n).map(|i| x[n + i] * red.channel_rows[(ch, i)]).sum();
                set(1 + ch, ox * mu * w);
            }
        }
        let of = (0..nch)
            .map(|c| (0..n).map(|i| red.channel_rows[(c, i)] * red.load[i]).sum())
            .collect();
        let ov = (0..nch)
            .map(|c| (0..n).map(|i| red.channel_rows[(c, i)] * red.mesh[i]).sum())
            .collect();
        let al = |v: &[f64]| Aligned::from_vec(v);
        let mut me = Self {
            h,
            n,
            mp,
            rp,
            nch,
            zr: Aligned::zeros(mp),
            zi: Aligned::zeros(mp),
            lr: al(&st[0]),
            li: al(&st[1]),
            gfr: al(&st[2]),
            gfi: al(&st[3]),
            gvr: al(&st[4]),
            gvi: al(&st[5]),
            coef: al(&coef),
            ra,
            rb,
            of,
            ov,
            d: vec![0.0; rp],
            uf: 1.0,
            um: 0.0,
            p: 0.0,
            basis,
            lambda: red.lambda.clone(),
            v: red.mesh.clone(),
            load: red.load.clone(),
            k_mean: red.k_mean,
            c_mesh: red.c_mesh,
            kernel: Kernel::Portable,
        };
        let k = crate::simd::pick("the integrator's diagonal step", me.mp, |k| {
            me.time_steps(k)
        });
        me.kernel = k;
        me
    }

    /// Wall time of [`CALIBRATION_STEPS`] steps of a copy with kernel `k` (the
    /// calibration's probe: the real coefficients, a steady input).
    fn time_steps(&self, k: Kernel) -> f64 {
        let mut probe = self.clone();
        probe.kernel = k;
        let mut acc = vec![0.0; self.nch];
        let input = StepInput {
            k: self.k_mean,
            ..Default::default()
        };
        let t = std::time::Instant::now();
        for _ in 0..CALIBRATION_STEPS {
            probe.step(std::hint::black_box(input), &mut acc);
        }
        std::hint::black_box(&acc);
        t.elapsed().as_secs_f64()
    }

    /// Number of generalized coordinates (the model's, not the complex states').
    pub fn states(&self) -> usize {
        self.n
    }

    /// Time step (s).
    pub fn step_size(&self) -> f64 {
        self.h
    }

    /// The eigenbasis the step runs in (its condition number and residual).
    pub fn basis(&self) -> &Eigenbasis {
        &self.basis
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
        let q: Vec<f64> = (0..n).map(|i| y[i] - coef * lv[i]).collect();
        self.project(&q, &vec![0.0; n]);
        self.uf = 1.0 + input.load;
        self.p = dot(&self.v, &q);
        // At rest q̈ = 0: the state derivative's force terms balance Λq exactly.
        self.um = input.k * input.e - s * self.p;
    }

    /// Sets displacement `q` and velocity `qd` (generalized coordinates); the
    /// acceleration follows from the equation of motion under `input`.
    pub fn set_state(&mut self, q: &[f64], qd: &[f64], input: StepInput) {
        let n = self.n;
        self.project(&q[..n], &qd[..n]);
        self.uf = 1.0 + input.load;
        self.p = dot(&self.v, &q[..n]);
        self.um = input.k * input.e + self.c_mesh * input.e_dot - (input.k - self.k_mean) * self.p;
    }

    /// z = Y·[√Λ·q; q̇].
    fn project(&mut self, q: &[f64], qd: &[f64]) {
        let n = self.n;
        let xi: Vec<f64> = (0..n)
            .map(|i| self.basis.scale[i] * q[i])
            .chain(qd.iter().copied())
            .collect();
        let (zr, zi) = (self.zr.as_mut_slice(), self.zi.as_mut_slice());
        for j in 0..self.basis.len() {
            let z: c64 = self.basis.y(j).iter().zip(&xi).map(|(y, x)| y * x).sum();
            zr[j] = z.re;
            zi[j] = z.im;
        }
    }

    /// ξ = Σ w·Re(x·z).
    fn state(&self) -> Vec<f64> {
        let (zr, zi) = (self.zr.as_slice(), self.zi.as_slice());
        let mut xi = vec![0.0; 2 * self.n];
        for j in 0..self.basis.len() {
            let z = c64::new(zr[j], zi[j]) * self.basis.weight[j];
            for (o, x) in xi.iter_mut().zip(self.basis.x(j)) {
                *o += (x * z).re;
            }
        }
        xi
    }

    /// Generalized displacements q.
    pub fn displacement(&self) -> Vec<f64> {
        let xi = self.state();
        (0..self.n).map(|i| xi[i] / self.basis.scale[i]).collect()
    }

    /// Generalized velocities q̇.
    pub fn velocity(&self) -> Vec<f64> {
        self.state()[self.n..].to_vec()
    }

    /// Mesh deflection Vᵀu = vᵀq (m) at the current step.
    pub fn mesh_deflection(&self) -> f64 {
        self.p
    }

    /// What one step must at least do: the bytes it loads (the sweep's coefficients, the
    /// update's six coefficient arrays, the states read by both) and its multiply-adds
    /// (two per complex coefficient of the sweep, eight per state in the update). The
    /// integrator bench sets its time against a roofline of these.
    pub fn work(&self) -> (f64, f64) {
        let (rp, mp) = (self.rp as f64, self.mp as f64);
        let bytes = (2.0 * rp * mp + 6.0 * mp + 4.0 * mp) * 8.0;
        let fma = 2.0 * rp * mp + 8.0 * mp;
        (bytes, fma)
    }

    /// The build of the step in use.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Runs `kernel`'s build from now on; refused (`false`, nothing changed) when this
    /// CPU cannot run it.
    pub fn set_kernel(&mut self, kernel: Kernel) -> bool {
        Kernel::switch(&mut self.kernel, kernel)
    }

    /// Advances one step; writes the channel accelerations at t + h into `acc` (m/s²).
    /// Runs the AVX-512, AVX2/FMA or portable build of the same code.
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
            _ => self.step_impl::<0>(input, acc),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    unsafe fn step_avx512(&mut self, input: StepInput, acc: &mut [f64]) {
        self.step_impl::<2>(input, acc)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn step_avx2(&mut self, input: StepInput, acc: &mut [f64]) {
        self.step_impl::<1>(input, acc)
    }

    #[inline(always)]
    fn step_impl<const K: u8>(&mut self, input: StepInput, acc: &mut [f64]) {
        let mp = self.mp;
        let uf1 = 1.0 + input.load;
        let s1 = input.k - self.k_mean;
        let g1 = input.k * input.e + self.c_mesh * input.e_dot;
        let a = self.uf + uf1;
        // Known before the sweep, so the division overlaps it.
        let inv_den = 1.0 / (1.0 + s1 * self.rb[0]);
        let d = &mut self.d[..self.rp];
        let (zr, zi) = (&self.zr.as_slice()[..mp], &self.zi.as_slice()[..mp]);
        let coef = self.coef.as_slice();
        match K {
            // SAFETY: K = 2 and 1 are only instantiated by `step_avx512` / `step_avx2`,
            // which run only where `Kernel::available` found the features.
            #[cfg(target_arch = "x86_64")]
            2 => unsafe { kernels::sweep_avx512(zr, zi, coef, d) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            1 => unsafe { kernels::sweep_avx2(zr, zi, coef, d) },
            _ => kernels::sweep_portable(zr, zi, coef, d),
        }
        // p⁺ = d0 + a·ra0 + (u_m + g⁺ − s⁺·p⁺)·rb0, solved for p⁺.
        let p1 = (d[0] + a * self.ra[0] + (self.um + g1) * self.rb[0]) * inv_den;
        let um1 = g1 - s1 * p1;
        let b = self.um + um1;
        // Channel rows: zipped slices, so the loop vectorises without bounds checks.
        let nch = self.nch.min(acc.len());
        let rows = d[1..].iter().zip(&self.ra[1..]).zip(&self.rb[1..]);
        let feed = self.of.iter().zip(&self.ov);
        for ((o, ((dr, ra), rb)), (of, ov)) in acc[..nch].iter_mut().zip(rows).zip(feed) {
            *o = dr + a * ra + b * rb + of * uf1 + ov * um1;
        }
        let u = Update {
            lr: self.lr.as_slice(),
            li: self.li.as_slice(),
            gfr: self.gfr.as_slice(),
            gfi: self.gfi.as_slice(),
            gvr: self.gvr.as_slice(),
            gvi: self.gvi.as_slice(),
        };
        let (zr, zi) = (
            &mut self.zr.as_mut_slice()[..mp],
            &mut self.zi.as_mut_slice()[..mp],
        );
        match K {
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            2 => unsafe { kernels::update_avx512(zr, zi, &u, a, b) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            1 => unsafe { kernels::update_avx2(zr, zi, &u, a, b) },
            _ => kernels::update_portable(zr, zi, &u, a, b),
        }
        self.uf = uf1;
        self.um = um1;
        self.p = p1;
    }
}

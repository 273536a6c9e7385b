//! The two sweeps of the diagonal Newmark step, written out for AVX2/FMA and AVX-512
//! with intrinsics, and portably. Left to the auto-vectoriser, the row-block loop was
//! vectorised across rows (broadcasts, shuffles, spills to the stack) and ran at a
//! fifth of the speed of these kernels.
//!
//! Layout (built by [`super::SpectralNewmark::new`]): `coef` holds, per block of
//! [`RB`] rows, per chunk of 8 states, per row of the block, 16 f64:
//! [Re c (8 states) | −Im c (8 states)], so that Re(c·z) = Σ coef·[Re z | Im z]. States
//! are padded to a multiple of 8 and rows to a multiple of RB, with zeros.

/// Output rows per block of the dot-product sweep.
pub const RB: usize = 5;

/// Per-state coefficients of the update z⁺ = λ·z + γ_f·a + γ_v·b (real and imaginary
/// parts, `mp` each).
pub struct Update<'a> {
    pub lr: &'a [f64],
    pub li: &'a [f64],
    pub gfr: &'a [f64],
    pub gfi: &'a [f64],
    pub gvr: &'a [f64],
    pub gvi: &'a [f64],
}

impl Update<'_> {
    /// Whole chunks of 8 states every array holds (also bounded by the state's length).
    fn chunks(&self, zr: &[f64], zi: &[f64]) -> usize {
        [
            self.lr, self.li, self.gfr, self.gfi, self.gvr, self.gvi, zr, zi,
        ]
        .iter()
        .map(|s| s.len())
        .min()
        .unwrap_or(0)
            / 8
    }
}

/// Row blocks and state chunks the sweep may touch given the slices' lengths.
fn sweep_bounds(zr: &[f64], zi: &[f64], coef: &[f64], d: &[f64]) -> (usize, usize) {
    let chunks = zr.len().min(zi.len()) / 8;
    let per_block = chunks * RB * 16;
    let blocks = coef
        .len()
        .checked_div(per_block)
        .map_or(0, |b| b.min(d.len() / RB));
    (blocks, chunks)
}

/// d[r] = Re Σ_j c_rj·z_j, any CPU.
pub fn sweep_portable(zr: &[f64], zi: &[f64], coef: &[f64], d: &mut [f64]) {
    let (blocks, chunks) = sweep_bounds(zr, zi, coef, d);
    let mut p = 0;
    for b in 0..blocks {
        let mut acc = [0.0f64; RB];
        for c in 0..chunks {
            for a in acc.iter_mut() {
                let line = &coef[p..p + 16];
                for l in 0..8 {
                    *a += line[l] * zr[8 * c + l] + line[8 + l] * zi[8 * c + l];
                }
                p += 16;
            }
        }
        d[b * RB..(b + 1) * RB].copy_from_slice(&acc);
    }
}

/// z ← λ·z + γ_f·a + γ_v·b, any CPU.
pub fn update_portable(zr: &mut [f64], zi: &mut [f64], u: &Update, a: f64, b: f64) {
    let n = u.chunks(zr, zi) * 8;
    for j in 0..n {
        let (x, y) = (zr[j], zi[j]);
        zr[j] = u.lr[j] * x - u.li[j] * y + u.gfr[j] * a + u.gvr[j] * b;
        zi[j] = u.lr[j] * y + u.li[j] * x + u.gfi[j] * a + u.gvi[j] * b;
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::*;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{RB, Update, sweep_bounds};
    use std::arch::x86_64::*;

    /// The sweep on AVX2/FMA: per row, two ymm accumulators (states 0–3 and 4–7 of each
    /// chunk), 10 in all, plus the chunk's 4 state registers: 14 of the 16.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn sweep_avx2(zr: &[f64], zi: &[f64], coef: &[f64], d: &mut [f64]) {
        let (blocks, chunks) = sweep_bounds(zr, zi, coef, d);
        let mut p = coef.as_ptr();
        for b in 0..blocks {
            let mut acc = [[_mm256_setzero_pd(); 2]; RB];
            for c in 0..chunks {
                // SAFETY: c < chunks ≤ len / 8, so 8c..8c+8 is inside zr and zi; p walks
                // blocks·chunks·RB lines of 16, all inside coef (`sweep_bounds`).
                unsafe {
                    let x0 = _mm256_loadu_pd(zr.as_ptr().add(8 * c));
                    let x1 = _mm256_loadu_pd(zr.as_ptr().add(8 * c + 4));
                    let y0 = _mm256_loadu_pd(zi.as_ptr().add(8 * c));
                    let y1 = _mm256_loadu_pd(zi.as_ptr().add(8 * c + 4));
                    for a in acc.iter_mut() {
                        a[0] = _mm256_fmadd_pd(_mm256_loadu_pd(p), x0, a[0]);
                        a[1] = _mm256_fmadd_pd(_mm256_loadu_pd(p.add(4)), x1, a[1]);
                        a[0] = _mm256_fmadd_pd(_mm256_loadu_pd(p.add(8)), y0, a[0]);
                        a[1] = _mm256_fmadd_pd(_mm256_loadu_pd(p.add(12)), y1, a[1]);
                        p = p.add(16);
                    }
                }
            }
            for (r, a) in acc.iter().enumerate() {
                d[b * RB + r] = hsum256(_mm256_add_pd(a[0], a[1]));
            }
        }
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn hsum256(v: __m256d) -> f64 {
        let s = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
        _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)))
    }

    /// The update on AVX2/FMA, four states per register.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn update_avx2(zr: &mut [f64], zi: &mut [f64], u: &Update, a: f64, b: f64) {
        let n = u.chunks(zr, zi) * 8;
        let (va, vb) = (_mm256_set1_pd(a), _mm256_set1_pd(b));
        for j in (0..n).step_by(4) {
            // SAFETY: j + 4 ≤ n ≤ the length of every array (`Update::chunks`).
            unsafe {
                macro_rules! ld {
                    ($s:expr) => {
                        _mm256_loadu_pd($s.as_ptr().add(j))
                    };
                }
                let (x, y) = (ld!(zr), ld!(zi));
                let (lr, li) = (ld!(u.lr), ld!(u.li));
                let fr = _mm256_fmadd_pd(ld!(u.gfr), va, _mm256_mul_pd(ld!(u.gvr), vb));
                let fi = _mm256_fmadd_pd(ld!(u.gfi), va, _mm256_mul_pd(ld!(u.gvi), vb));
                let nx = _mm256_fmadd_pd(lr, x, _mm256_fnmadd_pd(li, y, fr));
                let ny = _mm256_fmadd_pd(lr, y, _mm256_fmadd_pd(li, x, fi));
                _mm256_storeu_pd(zr.as_mut_ptr().add(j), nx);
                _mm256_storeu_pd(zi.as_mut_ptr().add(j), ny);
            }
        }
    }

    /// The sweep on AVX-512: per row, separate accumulators for the real and the
    /// imaginary products (10 zmm; dependency chains half as long).
    ///
    /// # Safety
    /// The CPU must have AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn sweep_avx512(zr: &[f64], zi: &[f64], coef: &[f64], d: &mut [f64]) {
        let (blocks, chunks) = sweep_bounds(zr, zi, coef, d);
        let mut p = coef.as_ptr();
        for b in 0..blocks {
            let mut acc = [[_mm512_setzero_pd(); 2]; RB];
            for c in 0..chunks {
                // SAFETY: as in `sweep_avx2`.
                unsafe {
                    let x = _mm512_loadu_pd(zr.as_ptr().add(8 * c));
                    let y = _mm512_loadu_pd(zi.as_ptr().add(8 * c));
                    for a in acc.iter_mut() {
                        a[0] = _mm512_fmadd_pd(_mm512_loadu_pd(p), x, a[0]);
                        a[1] = _mm512_fmadd_pd(_mm512_loadu_pd(p.add(8)), y, a[1]);
                        p = p.add(16);
                    }
                }
            }
            for (r, a) in acc.iter().enumerate() {
                d[b * RB + r] = _mm512_reduce_add_pd(_mm512_add_pd(a[0], a[1]));
            }
        }
    }

    /// The update on AVX-512, eight states per register.
    ///
    /// # Safety
    /// The CPU must have AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn update_avx512(zr: &mut [f64], zi: &mut [f64], u: &Update, a: f64, b: f64) {
        let n = u.chunks(zr, zi) * 8;
        let (va, vb) = (_mm512_set1_pd(a), _mm512_set1_pd(b));
        for j in (0..n).step_by(8) {
            // SAFETY: j + 8 ≤ n ≤ the length of every array (`Update::chunks`).
            unsafe {
                macro_rules! ld {
                    ($s:expr) => {
                        _mm512_loadu_pd($s.as_ptr().add(j))
                    };
                }
                let (x, y) = (ld!(zr), ld!(zi));
                let (lr, li) = (ld!(u.lr), ld!(u.li));
                let fr = _mm512_fmadd_pd(ld!(u.gfr), va, _mm512_mul_pd(ld!(u.gvr), vb));
                let fi = _mm512_fmadd_pd(ld!(u.gfi), va, _mm512_mul_pd(ld!(u.gvi), vb));
                let nx = _mm512_fmadd_pd(lr, x, _mm512_fnmadd_pd(li, y, fr));
                let ny = _mm512_fmadd_pd(lr, y, _mm512_fmadd_pd(li, x, fi));
                _mm512_storeu_pd(zr.as_mut_ptr().add(j), nx);
                _mm512_storeu_pd(zi.as_mut_ptr().add(j), ny);
            }
        }
    }
}

//! The roofline of this core, measured in the same run as the bench it anchors: how fast
//! it streams f64 out of L1 and how many multiply-adds it retires per second, with the
//! instruction set of a given kernel build. A step's floor is the larger of its bytes
//! over the load rate and its multiply-adds over the FMA rate; the step's measured time
//! over that floor is the figure that survives a machine whose clock wanders, since the
//! floor wanders with it. [`FftUnit`] is the detector bench's yardstick in the same
//! spirit: its per-frame cost in 1024-point FFTs.

use gearwatch_model::simd::Kernel;
use std::hint::black_box;
use std::time::Instant;

/// What the core sustains with one kernel build.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roofline {
    /// Bytes per second loaded from an L1-resident buffer.
    pub load_bytes_per_s: f64,
    /// Double-precision multiply-adds per second (vector lanes counted).
    pub fma_per_s: f64,
}

impl Roofline {
    /// Seconds a piece of work needs at least: `bytes` loaded, `fma` multiply-adds.
    pub fn floor_s(&self, bytes: f64, fma: f64) -> f64 {
        (bytes / self.load_bytes_per_s).max(fma / self.fma_per_s)
    }
}

/// Best of `rounds` timings of `f` (seconds).
fn best(rounds: usize, mut f: impl FnMut() -> f64) -> f64 {
    (0..rounds).map(|_| f()).fold(f64::INFINITY, f64::min)
}

/// Measures the roofline for `kernel` (a build this CPU runs; others fall back to the
/// portable probe) with a buffer of `bytes` (kept in L1: give the step's own size).
pub fn measure(kernel: Kernel, bytes: usize) -> Roofline {
    let n = (bytes / 8).max(64).div_ceil(64) * 64;
    let buf: Vec<f64> = (0..n).map(|i| 1.0 + (i % 7) as f64 * 1e-3).collect();
    let passes = (4_000_000 / n).max(1);
    let load = best(9, || {
        let t = Instant::now();
        for _ in 0..passes {
            black_box(sum(kernel, black_box(&buf)));
        }
        t.elapsed().as_secs_f64()
    });
    const CHAINS_ITERS: usize = 200_000;
    let (fma_t, lanes) = {
        let mut lanes = 0;
        let t = best(9, || {
            let t = Instant::now();
            lanes = black_box(fma_chains(kernel, CHAINS_ITERS)).1;
            t.elapsed().as_secs_f64()
        });
        (t, lanes)
    };
    Roofline {
        load_bytes_per_s: (passes * n * 8) as f64 / load,
        fma_per_s: (CHAINS_ITERS * lanes) as f64 / fma_t,
    }
}

/// Sum of `x` (length a multiple of 64) with eight independent accumulators, so the
/// loads, not the additions' latency, bound it.
fn sum(kernel: Kernel, x: &[f64]) -> f64 {
    match kernel {
        // SAFETY: only where the CPU has the features (checked by `available`).
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx512 if kernel.available() => unsafe { x86::sum_avx512(x) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2 if kernel.available() => unsafe { x86::sum_avx2(x) },
        _ => {
            let mut a = [0.0f64; 8];
            for c in x.chunks_exact(8) {
                for (a, v) in a.iter_mut().zip(c) {
                    *a += v;
                }
            }
            a.iter().sum()
        }
    }
}

/// `iters` rounds of ten independent multiply-add chains; the result and the number of
/// multiply-adds per round (lanes × 10).
fn fma_chains(kernel: Kernel, iters: usize) -> (f64, usize) {
    match kernel {
        // SAFETY: as in `sum`.
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx512 if kernel.available() => (unsafe { x86::fma_avx512(iters) }, 80),
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2 if kernel.available() => (unsafe { x86::fma_avx2(iters) }, 40),
        _ => {
            // Without FMA: a multiply and an add per lane, two lanes per SSE2 register.
            let mut a = [1.0f64; 20];
            let (m, c) = (black_box(0.999_999), black_box(1e-7));
            for _ in 0..iters {
                for v in a.iter_mut() {
                    *v = *v * m + c;
                }
            }
            (a.iter().sum(), 20)
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn sum_avx2(x: &[f64]) -> f64 {
        let mut a = [_mm256_setzero_pd(); 8];
        let p = x.as_ptr();
        for i in (0..x.len()).step_by(32) {
            for (k, a) in a.iter_mut().enumerate() {
                // SAFETY: i + 4k + 3 < len (len a multiple of 64, i ≤ len − 32).
                *a = _mm256_add_pd(*a, unsafe { _mm256_loadu_pd(p.add(i + 4 * k)) });
            }
        }
        let mut s = _mm256_setzero_pd();
        for v in a {
            s = _mm256_add_pd(s, v);
        }
        let mut o = [0.0; 4];
        // SAFETY: o holds four f64.
        unsafe { _mm256_storeu_pd(o.as_mut_ptr(), s) };
        o.iter().sum()
    }

    #[target_feature(enable = "avx512f,avx2,fma")]
    pub unsafe fn sum_avx512(x: &[f64]) -> f64 {
        let mut a = [_mm512_setzero_pd(); 8];
        let p = x.as_ptr();
        for i in (0..x.len()).step_by(64) {
            for (k, a) in a.iter_mut().enumerate() {
                // SAFETY: i + 8k + 7 < len (len a multiple of 64).
                *a = _mm512_add_pd(*a, unsafe { _mm512_loadu_pd(p.add(i + 8 * k)) });
            }
        }
        let mut s = _mm512_setzero_pd();
        for v in a {
            s = _mm512_add_pd(s, v);
        }
        _mm512_reduce_add_pd(s)
    }

    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn fma_avx2(iters: usize) -> f64 {
        let mut a = [_mm256_set1_pd(1.0); 10];
        let (m, c) = (
            _mm256_set1_pd(std::hint::black_box(0.999_999)),
            _mm256_set1_pd(1e-7),
        );
        for _ in 0..iters {
            for v in a.iter_mut() {
                *v = _mm256_fmadd_pd(*v, m, c);
            }
        }
        let mut s = _mm256_setzero_pd();
        for v in a {
            s = _mm256_add_pd(s, v);
        }
        let mut o = [0.0; 4];
        // SAFETY: o holds four f64.
        unsafe { _mm256_storeu_pd(o.as_mut_ptr(), s) };
        o.iter().sum()
    }

    #[target_feature(enable = "avx512f,avx2,fma")]
    pub unsafe fn fma_avx512(iters: usize) -> f64 {
        let mut a = [_mm512_set1_pd(1.0); 10];
        let (m, c) = (
            _mm512_set1_pd(std::hint::black_box(0.999_999)),
            _mm512_set1_pd(1e-7),
        );
        for _ in 0..iters {
            for v in a.iter_mut() {
                *v = _mm512_fmadd_pd(*v, m, c);
            }
        }
        let mut s = _mm512_setzero_pd();
        for v in a {
            s = _mm512_add_pd(s, v);
        }
        _mm512_reduce_add_pd(s)
    }
}

/// The detector bench's unit of cost: one 1024-point complex f64 FFT by rustfft (the
/// transform the detector itself runs, planned the same way), timed on this core in the
/// same run as the work it measures.
pub struct FftUnit {
    fft: std::sync::Arc<dyn rustfft::Fft<f64>>,
    buf: Vec<rustfft::num_complex::Complex<f64>>,
    scratch: Vec<rustfft::num_complex::Complex<f64>>,
}

impl Default for FftUnit {
    fn default() -> Self {
        let fft = rustfft::FftPlanner::new().plan_fft_forward(1024);
        let scratch = vec![Default::default(); fft.get_inplace_scratch_len()];
        let buf = (0..1024)
            .map(|i| rustfft::num_complex::Complex::new((i as f64 * 0.1).sin(), 0.0))
            .collect();
        Self { fft, buf, scratch }
    }
}

impl FftUnit {
    /// Mean seconds per transform over `n` transforms in a row (forward, in place; the
    /// data is rescaled every 16 so it stays finite).
    pub fn time(&mut self, n: usize) -> f64 {
        let t = Instant::now();
        for i in 0..n {
            self.fft
                .process_with_scratch(black_box(&mut self.buf), &mut self.scratch);
            if i % 16 == 15 {
                for v in &mut self.buf {
                    *v *= 1.0 / 1024.0;
                }
            }
        }
        black_box(&self.buf);
        t.elapsed().as_secs_f64() / n.max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_probes_compute_what_they_claim_on_every_build() {
        let x: Vec<f64> = (0..256).map(|i| i as f64).collect();
        let want = 255.0 * 256.0 / 2.0;
        for k in Kernel::supported() {
            assert_eq!(sum(k, &x), want, "{}", k.name());
            // 1 → 1·m + c, three times: the same value in every lane of every chain.
            let (v, lanes) = fma_chains(k, 3);
            let (m, c) = (0.999_999f64, 1e-7f64);
            let one = ((1.0 * m + c) * m + c) * m + c;
            assert!((v - one * lanes as f64).abs() < 1e-9, "{}", k.name());
            let r = measure(k, 8192);
            assert!(r.load_bytes_per_s > 0.0 && r.fma_per_s > 0.0);
        }
    }
}

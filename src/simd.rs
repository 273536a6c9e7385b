//! Cache-line-aligned f64 buffers for the stepping loop's vector kernels (the modal
//! integrator's stacked product, the decimator's history). The kernels themselves live
//! with their owners and are compiled for AVX-512 / AVX2 behind run-time detection.

/// Eight f64 on one 64-byte cache line. The stacked matrices are stored in these so that
/// every 8-row load of the product is one aligned line: with the allocator's 16-byte
/// alignment half the loads split across two lines, and the sweep is load-bound.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub struct Line([f64; 8]);

/// An f64 buffer starting on a cache line (length rounded up to whole lines).
#[derive(Debug, Clone, Default)]
pub struct Aligned(Vec<Line>);

impl Aligned {
    /// Copies `x` into lines (zero-padded to a whole line).
    pub fn from_vec(x: &[f64]) -> Self {
        let mut v = vec![Line::default(); x.len().div_ceil(8)];
        for (i, &a) in x.iter().enumerate() {
            v[i / 8].0[i % 8] = a;
        }
        Self(v)
    }

    /// `len` zeros (rounded up to whole lines).
    pub fn zeros(len: usize) -> Self {
        Self(vec![Line::default(); len.div_ceil(8)])
    }

    /// The buffer as mutable f64.
    #[inline(always)]
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        // SAFETY: as for `as_slice`; the borrow is unique.
        unsafe {
            std::slice::from_raw_parts_mut(self.0.as_mut_ptr().cast::<f64>(), self.0.len() * 8)
        }
    }

    /// The buffer as f64 (a multiple of 8 long).
    #[inline(always)]
    pub fn as_slice(&self) -> &[f64] {
        // SAFETY: `Line` is repr(C) of exactly [f64; 8] (64 bytes, no padding), so a run
        // of lines is a run of 8·len initialised f64 with f64's alignment (or more).
        unsafe { std::slice::from_raw_parts(self.0.as_ptr().cast::<f64>(), self.0.len() * 8) }
    }
}

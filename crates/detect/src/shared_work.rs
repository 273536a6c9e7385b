//! What every machine's judge in a process shares: the FFT plans and the work buffers.
//!
//! A detector judging many machines holds a handful of order and matched filters per
//! machine, all of the same length, and per-revolution work buffers. Each filter
//! planning its own transforms gave it its own twiddle tables (about 16 KB per
//! 1024-point plan) and its own scratch, and each machine had its own work buffers, so
//! a revolution touched a hundred-odd kilobytes that were cold whenever another
//! machine's revolution had run in between. Here one planner per process hands every
//! filter of a length the same plan (rustfft's planner keeps what it made; a plan's
//! choice depends on the length and the CPU only, so the results are the same bits), and
//! work buffers are lent from process-wide pools ([`Pool`]): a revolution takes one,
//! returns it when done, and the next machine's revolution gets the same, still-warm
//! one. A buffer's contents never carry from one use to the next (each user writes
//! what it reads).

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::sync::{Arc, Mutex, OnceLock};

fn planner() -> &'static Mutex<FftPlanner<f64>> {
    static P: OnceLock<Mutex<FftPlanner<f64>>> = OnceLock::new();
    P.get_or_init(|| Mutex::new(FftPlanner::new()))
}

/// The forward and inverse transforms of length `n`, shared across the process.
pub fn forward_and_inverse(n: usize) -> (Arc<dyn Fft<f64>>, Arc<dyn Fft<f64>>) {
    // A poisoned lock only means another thread panicked while planning: the planner's
    // cache holds finished plans only, so it is still good to use.
    let mut p = planner().lock().unwrap_or_else(|e| e.into_inner());
    (p.plan_fft_forward(n), p.plan_fft_inverse(n))
}

/// A process-wide pool of work buffers: [`Pool::take`] lends one (a new, empty one
/// when all are out), and the guard gives it back when dropped. Held only for one
/// revolution's or frame's work, so with one core there is mostly one out at a time;
/// at most [`POOL_KEEP`] are kept.
pub struct Pool<T: 'static> {
    items: Mutex<Vec<T>>,
}

/// Buffers a pool keeps (more come back only when many threads worked at once).
pub const POOL_KEEP: usize = 8;

impl<T: Default + 'static> Pool<T> {
    /// An empty pool (for a `static`).
    pub const fn new() -> Self {
        Self {
            items: Mutex::new(Vec::new()),
        }
    }

    /// Lends a buffer until the guard is dropped.
    pub fn take(&'static self) -> Lent<T> {
        let item = self
            .items
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .pop()
            .unwrap_or_default();
        Lent {
            item: Some(item),
            pool: self,
        }
    }
}

impl<T: Default + 'static> Default for Pool<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// A buffer lent by a [`Pool`]; back to the pool when dropped.
pub struct Lent<T: 'static> {
    item: Option<T>,
    pool: &'static Pool<T>,
}

impl<T> std::ops::Deref for Lent<T> {
    type Target = T;
    fn deref(&self) -> &T {
        self.item.as_ref().expect("lent until dropped")
    }
}

impl<T> std::ops::DerefMut for Lent<T> {
    fn deref_mut(&mut self) -> &mut T {
        self.item.as_mut().expect("lent until dropped")
    }
}

impl<T> Drop for Lent<T> {
    fn drop(&mut self) {
        if let Some(v) = self.item.take() {
            let mut items = self.pool.items.lock().unwrap_or_else(|e| e.into_inner());
            if items.len() < POOL_KEEP {
                items.push(v);
            }
        }
    }
}

static FFT_SCRATCH: Pool<Vec<Complex<f64>>> = Pool::new();

/// Runs `fft` in place on `buf` with a pooled scratch (grown on first need).
#[inline]
pub fn run(fft: &dyn Fft<f64>, buf: &mut [Complex<f64>]) {
    let mut s = FFT_SCRATCH.take();
    let need = fft.get_inplace_scratch_len();
    if s.len() < need {
        s.resize(need, Complex::default());
    }
    fft.process_with_scratch(buf, &mut s[..need]);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shared plans transform as a freshly planned one does, bit for bit, and the
    /// same length gets the same plan.
    #[test]
    fn shared_plans_equal_fresh_ones() {
        for n in [64usize, 1000, 1024] {
            let (f, i) = forward_and_inverse(n);
            let (f2, _) = forward_and_inverse(n);
            assert!(Arc::ptr_eq(&f, &f2), "length {n} planned twice");
            let x: Vec<Complex<f64>> = (0..n)
                .map(|k| Complex::new((k as f64 * 0.37).sin(), (k as f64 * 0.11).cos()))
                .collect();
            let mut a = x.clone();
            run(&*f, &mut a);
            let mut b = x.clone();
            FftPlanner::new().plan_fft_forward(n).process(&mut b);
            assert_eq!(a, b, "forward, length {n}");
            run(&*i, &mut a);
            let mut c = b.clone();
            FftPlanner::new().plan_fft_inverse(n).process(&mut c);
            assert_eq!(a, c, "inverse, length {n}");
        }
    }

    static TEST_POOL: Pool<Vec<u32>> = Pool::new();

    /// A returned buffer is lent again (its contents as left), a second lend while one
    /// is out gets a new one, and no more than `POOL_KEEP` are kept.
    #[test]
    fn the_pool_lends_returned_buffers_again() {
        {
            let mut a = TEST_POOL.take();
            a.push(7);
            let b = TEST_POOL.take();
            assert!(b.is_empty(), "a buffer lent twice at once");
        }
        let a = TEST_POOL.take();
        let b = TEST_POOL.take();
        assert!(a.len() + b.len() == 1, "the used buffer came back");
        drop((a, b));
        let many: Vec<_> = (0..3 * POOL_KEEP).map(|_| TEST_POOL.take()).collect();
        drop(many);
        assert_eq!(TEST_POOL.items.lock().unwrap().len(), POOL_KEEP);
    }
}

//! Cache-line-aligned f64 buffers for the stepping loop's vector kernels (the modal
//! integrator's stacked product, the decimator's history), and the choice of a kernel
//! build ([`Kernel`], [`pick`]: a short timing of each build the CPU supports, or the
//! `GEARWATCH_KERNEL` override). The kernels themselves live with their owners and are
//! compiled for AVX-512 / AVX2 behind run-time detection.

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

/// A build of a vector kernel: the same code compiled for AVX-512, for AVX2 with FMA, or
/// for the x86-64 baseline (SSE2; and every other architecture).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    Avx512,
    Avx2,
    Portable,
}

/// Environment variable that forces a kernel: `avx512`, `avx2` or `portable` (so a
/// machine with AVX-512 can measure the AVX2 figures).
pub const KERNEL_ENV: &str = "GEARWATCH_KERNEL";

impl Kernel {
    /// The kernel's name as `GEARWATCH_KERNEL` spells it.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Avx512 => "avx512",
            Kernel::Avx2 => "avx2",
            Kernel::Portable => "portable",
        }
    }

    /// From its name.
    pub fn parse(s: &str) -> Option<Self> {
        [Kernel::Avx512, Kernel::Avx2, Kernel::Portable]
            .into_iter()
            .find(|k| k.name() == s)
    }

    /// Switches `current` to `wanted` if this CPU runs it; true when `current` is then
    /// `wanted` (the integrators' `set_kernel`).
    pub fn switch(current: &mut Kernel, wanted: Kernel) -> bool {
        if wanted.available() {
            *current = wanted;
        }
        *current == wanted
    }

    /// True when this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            Kernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Every kernel this CPU runs, widest first.
    pub fn supported() -> Vec<Kernel> {
        [Kernel::Avx512, Kernel::Avx2, Kernel::Portable]
            .into_iter()
            .filter(|k| k.available())
            .collect()
    }

    /// The widest kernel this CPU runs, unless `GEARWATCH_KERNEL` names another one it
    /// runs (a name it cannot run, or an unknown name, is ignored with a warning). Where
    /// the code can time its kernels, [`pick`] chooses by measurement instead.
    pub fn detect() -> Self {
        let best = Kernel::supported()[0];
        forced(std::env::var(KERNEL_ENV).ok().as_deref(), best).unwrap_or(best)
    }
}

/// The kernel `GEARWATCH_KERNEL=want` forces, if it names one this CPU runs (a warning,
/// naming `fallback`, when it does not).
fn forced(want: Option<&str>, fallback: Kernel) -> Option<Kernel> {
    let want = want?;
    match Kernel::parse(want) {
        Some(k) if k.available() => Some(k),
        Some(k) => {
            tracing::warn!(
                "{KERNEL_ENV}={want}: this CPU cannot run {}; using {}",
                k.name(),
                fallback.name()
            );
            None
        }
        None => {
            tracing::warn!(
                "{KERNEL_ENV}={want:?}: use avx512, avx2 or portable; using {}",
                fallback.name()
            );
            None
        }
    }
}

/// Timing rounds per kernel in a calibration; each kernel's best round counts, and the
/// kernels take turns, so a slow minute of the machine weighs on all of them alike.
const ROUNDS: usize = 7;

/// Calibrations done in this process: (what, size) → kernel.
static PICKED: std::sync::Mutex<Vec<(&'static str, usize, Kernel)>> =
    std::sync::Mutex::new(Vec::new());

/// The kernel that runs `what` (of size `size`) fastest on this CPU: `GEARWATCH_KERNEL`
/// when it names a kernel the CPU runs, else a short calibration: `time(k)` runs a few
/// hundred steps of `what` with kernel `k` and returns their duration; every supported
/// kernel is timed [`ROUNDS`] times in turn and the fastest best round wins. Done once
/// per process for each `(what, size)`, logged with the times.
///
/// The widest instruction set is not always the fastest: on some CPUs AVX-512 code runs
/// at a lower clock or splits its loads, and a small kernel then loses to AVX2.
pub fn pick(what: &'static str, size: usize, time: impl FnMut(Kernel) -> f64) -> Kernel {
    pick_among(what, size, &Kernel::supported(), time)
}

/// [`pick`] among `candidates` (those the CPU runs; code with fewer builds than
/// [`Kernel`] names only the ones it has).
pub fn pick_among(
    what: &'static str,
    size: usize,
    candidates: &[Kernel],
    time: impl FnMut(Kernel) -> f64,
) -> Kernel {
    let cands: Vec<Kernel> = candidates
        .iter()
        .copied()
        .filter(|k| k.available())
        .collect();
    let widest = cands.first().copied().unwrap_or(Kernel::Portable);
    if let Some(k) = forced(std::env::var(KERNEL_ENV).ok().as_deref(), widest) {
        return k;
    }
    let mut done = PICKED.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(&(_, _, k)) = done.iter().find(|(w, n, _)| *w == what && *n == size) {
        return k;
    }
    if cands.len() < 2 {
        return widest;
    }
    let (k, times) = calibrate(&cands, time);
    let list: Vec<String> = times
        .iter()
        .map(|(k, t)| format!("{} {:.3} ms", k.name(), t * 1e3))
        .collect();
    tracing::info!(
        "kernel calibration for {what} (size {size}): {}: using {}",
        list.join(", "),
        k.name()
    );
    done.push((what, size, k));
    k
}

/// Times each of `kernels` [`ROUNDS`] times in turn; the kernel of the smallest best
/// round, and each kernel's best round (s).
fn calibrate(
    kernels: &[Kernel],
    mut time: impl FnMut(Kernel) -> f64,
) -> (Kernel, Vec<(Kernel, f64)>) {
    let mut best = vec![f64::INFINITY; kernels.len()];
    for _ in 0..ROUNDS {
        for (b, &k) in best.iter_mut().zip(kernels) {
            *b = b.min(time(k));
        }
    }
    let times: Vec<(Kernel, f64)> = kernels.iter().copied().zip(best).collect();
    let k = times
        .iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(Kernel::Portable, |t| t.0);
    (k, times)
}

/// The CPU model as `/proc/cpuinfo` names it ("unknown CPU" elsewhere): printed beside
/// every speed figure.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

/// The vector features the kernels use that this CPU has, e.g. "avx512f, avx2+fma".
pub fn vector_features() -> String {
    let f: Vec<&str> = [
        ("avx512f", Kernel::Avx512.available()),
        ("avx2+fma", Kernel::Avx2.available()),
    ]
    .into_iter()
    .filter_map(|(n, on)| on.then_some(n))
    .collect();
    if f.is_empty() {
        "none".into()
    } else {
        f.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibration_keeps_the_fastest_kernel_whatever_its_width() {
        let ks = [Kernel::Avx512, Kernel::Avx2, Kernel::Portable];
        let cost = |k: Kernel| match k {
            Kernel::Avx512 => 3.0,
            Kernel::Avx2 => 2.0,
            Kernel::Portable => 5.0,
        };
        let (k, t) = calibrate(&ks, cost);
        assert_eq!(k, Kernel::Avx2);
        assert_eq!(t.len(), 3);
        // A noisy round does not decide: each kernel keeps its best one.
        let mut n = 0;
        let (k, _) = calibrate(&ks, |k| {
            n += 1;
            if n == 2 { 0.5 } else { cost(k) + 1.0 }
        });
        assert_eq!(k, Kernel::Avx2);
    }

    #[test]
    fn the_override_names_a_kernel_or_is_ignored() {
        assert_eq!(
            forced(Some("portable"), Kernel::Avx2),
            Some(Kernel::Portable)
        );
        assert_eq!(forced(Some("sse9"), Kernel::Avx2), None);
        assert_eq!(forced(None, Kernel::Avx2), None);
        for k in Kernel::supported() {
            assert_eq!(forced(Some(k.name()), Kernel::Portable), Some(k));
        }
        // A kernel this CPU lacks is refused, never returned.
        for k in [Kernel::Avx512, Kernel::Avx2] {
            if !k.available() {
                assert_eq!(forced(Some(k.name()), Kernel::Portable), None);
            }
        }
    }

    #[test]
    fn a_calibrated_pick_is_supported_and_kept() {
        let k = pick("test workload", 1, |k| match k {
            Kernel::Portable => 1e-3,
            _ => 2e-3,
        });
        assert!(k.available());
        // Asked again, the first answer stands (no second calibration).
        let again = pick("test workload", 1, |_| panic!("calibrated twice"));
        assert_eq!(k, again);
    }
}

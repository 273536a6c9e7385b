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

    /// The fastest kernel this CPU runs, unless `GEARWATCH_KERNEL` names another one it
    /// runs (a name it cannot run, or an unknown name, is ignored with a warning).
    pub fn detect() -> Self {
        let best = [Kernel::Avx512, Kernel::Avx2]
            .into_iter()
            .find(|k| k.available())
            .unwrap_or(Kernel::Portable);
        let Ok(want) = std::env::var(KERNEL_ENV) else {
            return best;
        };
        match Kernel::parse(&want) {
            Some(k) if k.available() => k,
            Some(k) => {
                tracing::warn!(
                    "{KERNEL_ENV}={want}: this CPU cannot run {}; using {}",
                    k.name(),
                    best.name()
                );
                best
            }
            None => {
                tracing::warn!(
                    "{KERNEL_ENV}={want:?}: use avx512, avx2 or portable; using {}",
                    best.name()
                );
                best
            }
        }
    }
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

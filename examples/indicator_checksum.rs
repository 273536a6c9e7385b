//! A checksum of every indicator the detector computes over 1500 steady-state frames of
//! the default gearbox: the check that a change meant to give the same bits (a loop
//! reordered, a buffer pooled, a kernel inlined) does. Run before and after the change
//! and compare the two lines; any difference in any bit of any indicator of any
//! revolution changes it. The vector and portable builds differ in rounding, so each has
//! its own checksum, and `GEARWATCH_KERNEL` also picks the simulator's kernel that makes
//! the replayed frames; without it start-up calibrations pick both, so set it when
//! comparing.
//!
//! Run: `GEARWATCH_KERNEL=avx2 cargo run --release --example indicator_checksum` (and
//! `GEARWATCH_KERNEL=portable` for the portable build)

use gearwatch::bench::steady::SteadyMonitor;
use gearwatch::config::Config;

/// FNV-1a, 64 bits: stable across Rust versions (the standard hasher is not promised
/// to be), and enough to tell two runs apart.
fn fnv1a(h: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(h, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn main() -> anyhow::Result<()> {
    let mut m = SteadyMonitor::new(&Config::embedded(), 1024)?;
    let (mut h, mut revs) = (0xcbf2_9ce4_8422_2325_u64, 0);
    for _ in 0..1500 {
        if m.frame() > 0 {
            revs += 1;
            // Every value's shortest round-trip text: equal text is equal bits.
            h = fnv1a(h, format!("{:?}", m.monitor.indicators()).as_bytes());
        }
    }
    println!(
        "indicator checksum {h:016x} over {revs} judged frames ({} build of the detector's paths)",
        if gearwatch::detect::resample::vector_paths() {
            "AVX2/FMA"
        } else {
            "portable"
        }
    );
    Ok(())
}

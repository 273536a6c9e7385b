//! The detector's compute per frame when many monitors are judged in turn on one thread
//! (as a detector's worker thread judges its machines), against one alone, in FFT units
//! of the same run. Run: `cargo run --release --example fleet_compute -- 1 100 400`
//! (monitor counts; default 1 and 400).

use gearwatch::bench::fleet_steady::{SteadyFleet, time_interleaved};
use gearwatch::config::Config;

fn main() -> anyhow::Result<()> {
    let mut counts: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("monitor counts must be whole numbers: {e}"))?;
    if counts.is_empty() {
        counts = vec![1, 400];
    }
    println!(
        "CPU: {}; vector features: {}",
        gearwatch::simd::cpu_model(),
        gearwatch::simd::vector_features()
    );
    for n in counts {
        let mut fleet = SteadyFleet::new(&Config::embedded(), n)?;
        let r = time_interleaved(&mut fleet, 8, (4000 / n.max(1)).clamp(10, 400));
        println!(
            "{:4} monitors in turn: {:6.1} µs per monitor-frame = {:5.1} FFT units (rounds {:.1}-{:.1})",
            r.monitors,
            r.per_frame_s * 1e6,
            r.fft_units[0],
            r.fft_units[1],
            r.fft_units[2]
        );
    }
    Ok(())
}

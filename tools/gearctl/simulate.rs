//! `gearctl simulate`: the geared rotor offline, past its start-up transient.

use anyhow::{Context, Result};
use gearwatch::cli::CrackArgs;
use gearwatch::config::Config;
use gearwatch::rotor::sim::{Block, SimOptions, Simulator};
use gearwatch::signal::stats::{kurtosis, rms};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct SimulateArgs {
    /// Gearbox configuration (TOML); the embedded paper gearbox when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Simulated seconds of output (after the start-up transient).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    seconds: f64,
    /// Driving shaft speed [default: operating.speed_rpm]
    #[arg(long = "speed-rpm", allow_negative_numbers = true)]
    speed_rpm: Option<f64>,
    /// Load torque on the driving shaft [default: operating.load_torque_nm]
    #[arg(long = "load-nm", allow_negative_numbers = true)]
    load_nm: Option<f64>,
    #[command(flatten)]
    crack: CrackArgs,
    /// Add the configured plant deviations (transmission error, bearing scatter, fluctuation).
    #[arg(long)]
    plant: bool,
    /// Gaussian measurement noise at this SNR (dB, relative to the healthy RMS per channel).
    #[arg(long = "noise-snr-db", allow_negative_numbers = true)]
    noise_snr_db: Option<f64>,
    /// Seed of the measurement noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write time_s and accel_m_s2 (the measurement channel) to this CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// With --csv, add one column per channel.
    #[arg(long)]
    all_channels: bool,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(a: SimulateArgs) -> Result<()> {
    let cfg = Config::load(a.config.as_deref())?;
    anyhow::ensure!(
        a.seconds.is_finite() && a.seconds > 0.0,
        "--seconds {}: must be > 0",
        a.seconds
    );
    let mut opts = SimOptions::nominal(&cfg.gearbox());
    opts.speed_rpm = a.speed_rpm.unwrap_or(opts.speed_rpm);
    opts.load_nm = a.load_nm.unwrap_or(opts.load_nm);
    opts.plant = a.plant;
    opts.seed = a.seed;
    let crack = a.crack.to_spec()?;
    // The noise-free healthy run under the same conditions: residual reference and the
    // RMS the SNR refers to.
    let mut healthy = Simulator::new(&cfg.gearbox(), &opts)?;
    let n = (a.seconds * healthy.sample_rate()).round().max(1.0) as usize;
    let mut href = Block::default();
    let t0 = Instant::now();
    healthy.run(n, &mut href);
    let mut wall = t0.elapsed().as_secs_f64();
    let need_main = crack.is_some() || a.noise_snr_db.is_some();
    let block = if need_main {
        opts.crack = crack;
        if let Some(snr) = a.noise_snr_db {
            anyhow::ensure!(snr.is_finite(), "--noise-snr-db {snr}: must be finite");
            opts.noise_sigma = Some(
                href.channels
                    .iter()
                    .map(|c| rms(c) / 10f64.powf(snr / 20.0))
                    .collect(),
            );
        }
        let mut sim = Simulator::new(&cfg.gearbox(), &opts)?;
        let mut b = Block::default();
        let t0 = Instant::now();
        sim.run(n, &mut b);
        wall = t0.elapsed().as_secs_f64();
        b
    } else {
        href.clone()
    };
    let m = healthy.measurement;
    let x = &block.channels[m];
    let residual: Vec<f64> = x
        .iter()
        .zip(&href.channels[m])
        .map(|(a, b)| a - b)
        .collect();
    if let Some(path) = &a.csv {
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(path)
                .with_context(|| format!("cannot create {}", path.display()))?,
        );
        write!(f, "time_s,accel_m_s2")?;
        if a.all_channels {
            for name in &healthy.channel_names {
                write!(f, ",{name}_m_s2")?;
            }
        }
        writeln!(f)?;
        for i in 0..block.time.len() {
            write!(f, "{:.7},{:.6e}", block.time[i], x[i])?;
            if a.all_channels {
                for c in &block.channels {
                    write!(f, ",{:.6e}", c[i])?;
                }
            }
            writeln!(f)?;
        }
        f.flush()?;
    }
    let g = cfg.gear_geometry(gearwatch::config::Which::Driving);
    let mesh_hz = opts.speed_rpm / 60.0 * g.teeth as f64;
    let simulated = n as f64 / healthy.sample_rate();
    let summary = serde_json::json!({
        "sample_rate_hz": healthy.sample_rate(),
        "samples": n,
        "channel": healthy.channel_names[m],
        "speed_rpm": opts.speed_rpm,
        "load_nm": opts.load_nm,
        "plant": a.plant,
        "rms": rms(x),
        "kurtosis": kurtosis(x),
        "residual_rms": rms(&residual),
        "residual_kurtosis": kurtosis(&residual),
        "mesh_frequency_hz": mesh_hz,
        "real_time_factor": simulated / wall,
        "time_step_s": healthy.time_step(),
        "steps_per_output": (1.0 / (healthy.time_step() * healthy.sample_rate())).round(),
        "modal_states": healthy.states,
        "highest_mode_hz": healthy.highest_mode_hz,
        // The builds the run stepped with: calibrated, or forced by GEARWATCH_KERNEL.
        "kernels": {
            "step": healthy.kernels()[0].name(),
            "decimator": healthy.kernels()[1].name(),
            "detector_vector_paths": gearwatch::detect::resample::vector_paths(),
        },
    });
    if a.json {
        println!("{summary}");
    } else {
        println!(
            "simulated {simulated:.3} s at {} rpm, {} Hz, channel {}",
            opts.speed_rpm,
            healthy.sample_rate(),
            healthy.channel_names[m]
        );
        println!("rms {:.4} m/s², kurtosis {:.3}", rms(x), kurtosis(x));
        println!(
            "residual rms {:.4} m/s², kurtosis {:.3}",
            rms(&residual),
            kurtosis(&residual)
        );
        println!(
            "mesh frequency {mesh_hz:.2} Hz; real-time factor {:.1} (dt {:.4e} s, {:.0} steps per output sample)",
            simulated / wall,
            healthy.time_step(),
            1.0 / (healthy.time_step() * healthy.sample_rate())
        );
    }
    Ok(())
}

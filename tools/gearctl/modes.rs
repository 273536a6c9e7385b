//! `gearctl modes`: natural frequencies of the coupled geared rotor.

use anyhow::Result;
use gearwatch::config::{Config, Which};
use gearwatch::gear::{GearPair, MeshStiffness};
use gearwatch::rotor::RotorModel;
use gearwatch::rotor::coupled_frequencies;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct ModesArgs {
    /// Gearbox configuration (TOML); the embedded paper gearbox when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Driving shaft speed for the gyroscopic terms [default: operating.speed_rpm]
    #[arg(long = "speed-rpm")]
    speed_rpm: Option<f64>,
    /// Number of frequencies to print.
    #[arg(long, default_value_t = 10)]
    count: usize,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(a: ModesArgs) -> Result<()> {
    let cfg = Config::load(a.config.as_deref())?;
    let speed = a.speed_rpm.unwrap_or(cfg.operating.speed_rpm);
    anyhow::ensure!(
        speed.is_finite() && speed >= 0.0,
        "--speed-rpm {speed}: must be a finite number >= 0"
    );
    let pair = GearPair::new(
        &cfg.gear_geometry(Which::Driving),
        &cfg.gear_geometry(Which::Driven),
        cfg.stiffness.method,
    )?;
    let k = MeshStiffness::build(&pair, None, 1)?.healthy_mean();
    let model = RotorModel::new(&cfg.gearbox(), cfg.operating.load_torque_nm, None);
    let f = coupled_frequencies(&model, k, speed * std::f64::consts::TAU / 60.0)?;
    let f: Vec<f64> = f.into_iter().take(a.count).collect();
    if a.json {
        let v = serde_json::json!({ "speed_rpm": speed, "mean_mesh_stiffness_n_per_m": k, "frequencies_hz": f });
        println!("{v}");
    } else {
        println!(
            "coupled natural frequencies at {speed} rpm, mean mesh stiffness {k:.4e} N/m (rigid rolling mode excluded)"
        );
        for (i, x) in f.iter().enumerate() {
            println!("{:>3}  {x:>10.2} Hz", i + 1);
        }
    }
    Ok(())
}

//! `gearctl tvms`: the mesh stiffness curve and the tables' means.

use crate::tvms_report::{Span, summarize};
use anyhow::{Context, Result};
use gearwatch::cli::CrackArgs;
use gearwatch::config::Config;
use gearwatch::gear::Method;
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct TvmsArgs {
    /// Gearbox configuration (TOML); the embedded paper gearbox when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Tooth model: improved (root circle + transition curve) or traditional (base circle).
    #[arg(long, value_enum)]
    method: Option<MethodArg>,
    #[command(flatten)]
    crack: CrackArgs,
    /// Samples per mesh period in the printed curve.
    #[arg(long, default_value_t = 180)]
    samples: usize,
    /// Stretch of rotation the curve covers.
    #[arg(long, value_enum, default_value_t = Span::Window)]
    span: Span,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Also write angle and stiffness columns to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum MethodArg {
    Improved,
    Traditional,
}

pub fn run(a: TvmsArgs) -> Result<()> {
    let cfg = Config::load(a.config.as_deref())?;
    let method = match a.method {
        Some(MethodArg::Improved) => Method::Improved,
        Some(MethodArg::Traditional) => Method::Traditional,
        None => cfg.stiffness.method,
    };
    anyhow::ensure!(a.samples >= 1, "--samples must be at least 1");
    let spec = a.crack.to_spec()?;
    let s = summarize(
        &cfg,
        method,
        spec.as_ref(),
        a.crack.direction(),
        a.crack.position(),
        a.samples,
        a.span,
    )?;
    if let Some(path) = &a.csv {
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(path)
                .with_context(|| format!("cannot create {}", path.display()))?,
        );
        writeln!(f, "angle_deg,stiffness_n_per_m")?;
        for (x, k) in s.angle_deg.iter().zip(&s.stiffness_n_per_m) {
            writeln!(f, "{x:.6},{k:.6e}")?;
        }
        f.flush()?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&s)?);
        return Ok(());
    }
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3} mm"));
    println!("method                {}", s.method);
    println!("contact ratio         {:.4}", s.contact_ratio);
    println!(
        "mesh period           {:.4} deg of pinion rotation",
        s.mesh_period_deg
    );
    println!(
        "bore radius           {:.2} / {:.2} mm",
        s.bore_radius_mm[0], s.bore_radius_mm[1]
    );
    println!("q1_max                {}", opt(s.q1_max_mm));
    println!("depth limit           {}", opt(s.depth_limit_mm));
    println!("mean (2-period window) {:.4e} N/m", s.mean_n_per_m);
    println!("healthy mean          {:.4e} N/m", s.healthy_mean_n_per_m);
    println!("reduction             {:+.2} %", s.reduction_pct);
    println!(
        "min / max in curve    {:.4e} / {:.4e} N/m",
        s.min_n_per_m, s.max_n_per_m
    );
    for w in &s.warnings {
        println!("note: {w}");
    }
    Ok(())
}

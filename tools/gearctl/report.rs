//! `gearctl report`: the paper reproduced in figures (SVG) and tables (report.md), from
//! the library's `report` module, with progress on stderr.

use anyhow::Result;
use gearwatch::config::Config;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct ReportArgs {
    /// Gearbox configuration (TOML); the embedded paper gearbox when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Directory for report.md and the figures (created if missing).
    #[arg(long, default_value = "gearwatch-report")]
    out: PathBuf,
    /// Shorter simulations and fewer grid points (under two minutes).
    #[arg(long)]
    quick: bool,
}

pub fn run(a: ReportArgs) -> Result<()> {
    let cfg = Config::load(a.config.as_deref())?;
    let w = gearwatch::report::generate(&cfg, &a.out, a.quick, &mut |done, total, what| {
        eprintln!("[{:>2}/{total}] {what}", done + 1);
    })?;
    println!(
        "wrote {} and {} figures in {} ({:.0} s)",
        w.report.display(),
        w.figures.len(),
        a.out.display(),
        w.seconds
    );
    Ok(())
}

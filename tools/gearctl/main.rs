//! gearctl: the operator's tool. Offline model runs (mesh stiffness) now; crack
//! injection, scenarios, status and alarms join as the daemons arrive.

mod tvms;

use clap::{Parser, Subcommand};

/// gearwatch operator tool.
#[derive(Parser)]
#[command(name = "gearctl", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Time-varying mesh stiffness of the configured pair, healthy or cracked.
    Tvms(tvms::TvmsArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Tvms(a) => tvms::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gearctl: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

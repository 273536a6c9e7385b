//! gearctl: the operator's tool. Offline model runs (mesh stiffness, modes, simulation,
//! detection quality), the running daemons (inject, status, record, alarms, ack) and the
//! demo that runs them together.

mod alarms;
mod analyze;
mod bench;
mod bench_machines;
mod bench_raw;
mod bench_report;
mod control;
mod demo;
mod evaluate;
mod evaluate_table;
mod fleet;
mod fleet_bench;
mod machines;
mod modes;
mod record;
mod recording_args;
mod replay;
mod report;
mod scenario;
mod simulate;
mod tvms;
mod tvms_report;
mod web_bench;

use clap::{Parser, Subcommand};

/// gearwatch operator tool.
#[derive(Parser)]
#[command(name = "gearctl", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    prefix: gearwatch::cli::PrefixArg,
}

#[derive(Subcommand)]
enum Command {
    /// Time-varying mesh stiffness of the configured pair, healthy or cracked.
    Tvms(tvms::TvmsArgs),
    /// Natural frequencies of the coupled geared rotor.
    Modes(modes::ModesArgs),
    /// Run the geared rotor offline and report the steady-state response.
    Simulate(simulate::SimulateArgs),
    /// Record a running simulator's frames to CSV or NumPy .npy.
    Record(record::RecordArgs),
    /// Send one crack change to a running simulator.
    Inject(control::InjectArgs),
    /// Run a crack-growth scenario file against a running simulator (or --check it).
    Scenario(scenario::ScenarioArgs),
    /// The simulators and detectors running on this host (iceoryx2 service discovery).
    Machines(machines::MachinesArgs),
    /// Show a running simulator's state.
    Status(control::StatusArgs),
    /// Print a machine's alarms as the detector raises them.
    Alarms(alarms::AlarmsArgs),
    /// Every machine on every reachable host, through their bridges over Zenoh.
    Fleet(fleet::FleetArgs),
    /// The fleet's scale figure: a load generator for many machines through one bridge.
    FleetBench(fleet_bench::FleetBenchArgs),
    /// The live view at scale: a load generator for many machines read by gearwatch-web.
    WebBench(web_bench::WebBenchArgs),
    /// The load generator of `gearctl fleet-bench` (started by it).
    #[command(hide = true)]
    FleetLoad(fleet_bench::LoadArgs),
    /// Acknowledge the raised alarms of a machine.
    Ack(alarms::AckArgs),
    /// The main job: simulator + detector + crack growth, live view and summary.
    Demo(demo::DemoArgs),
    /// Judge a recording (CSV or .npy) offline with the detector's monitor: alarm lines.
    Analyze(analyze::AnalyzeArgs),
    /// Publish a recording as a machine's frames (iceoryx2), paced, for a live detector.
    Replay(replay::ReplayArgs),
    /// Detection quality offline: delay and depth estimate per crack depth, false alarms.
    Evaluate(evaluate::EvaluateArgs),
    /// The paper reproduced: figures (SVG) and tables beside the paper's values (report.md).
    Report(report::ReportArgs),
    /// Detector latency benchmark: shared memory against a Unix socket, busy and event modes.
    Bench(bench::BenchArgs),
    /// The publisher process of `gearctl bench` (started by it).
    #[command(hide = true)]
    BenchPublisher(bench::PublisherArgs),
    /// One side of `gearctl bench`'s anchors: plain iceoryx2 or a plain socket (started by it).
    #[command(hide = true)]
    BenchRaw(bench_raw::RawArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    if let Err(e) = gearwatch::ipc::set_prefix(cli.prefix.iox_prefix.as_deref(), "--iox-prefix") {
        eprintln!("gearctl: error: {e}");
        return std::process::ExitCode::FAILURE;
    }
    let result = match cli.command {
        Command::Tvms(a) => tvms::run(a),
        Command::Modes(a) => modes::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Record(a) => record::run(a),
        Command::Inject(a) => control::inject(a),
        Command::Status(a) => control::status(a),
        Command::Machines(a) => machines::run(a),
        Command::Fleet(a) => fleet::run(a),
        Command::FleetBench(a) => fleet_bench::run(a),
        Command::FleetLoad(a) => fleet_bench::load(a),
        Command::WebBench(a) => web_bench::run(a),
        Command::Scenario(a) => scenario::run(a),
        Command::Analyze(a) => analyze::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Evaluate(a) => evaluate::run(a),
        Command::Report(a) => report::run(a),
        Command::Alarms(a) => alarms::alarms(a),
        Command::Ack(a) => alarms::ack(a),
        Command::Demo(a) => demo::run(a),
        Command::Bench(a) => bench_report::run(a),
        Command::BenchPublisher(a) => bench::publisher(a),
        Command::BenchRaw(a) => bench_raw::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gearctl: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

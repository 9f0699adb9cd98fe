//! `marths`: design, run and evaluate real-time hybrid simulations with the RCHP controller.
//!
//! The command line only: each subcommand's arguments and body live in `marths::cli`.

use anyhow::Result;
use clap::{Parser, Subcommand};
use marths::cli;

#[derive(Parser)]
#[command(
    name = "marths",
    version,
    about = "RCHP actuator control for multi-axial real-time hybrid simulation",
    long_about = None
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Design the RCHP controller for the benchmark's nominal plant and print the design report
    /// (gamma, delays, settling times, extrapolation) beside the paper's numbers.
    Design(cli::design::DesignArgs),
    /// Identify a rig from test data: `excite` writes an orthogonal multisine test signal, `fit`
    /// estimates the frequency-response matrix from the recording and fits a rig file to it.
    Identify(cli::identify::IdentifyArgs),
    /// Run a virtual RTHS of the benchmark (El Centro, Kobe, Morgan Hill or your own record) and
    /// print J1-J10; writes results.csv (time + instance.variable columns) and metrics.json.
    Run(cli::run::RunArgs),
    /// Compute J1-J10 from a results CSV written by `marths run` (or any CSV with the same columns).
    Metrics(cli::metrics::MetricsArgs),
    /// Reproduce the paper: design, Table 1, nominal vRTHS (Table 2, Fig. 10-13) and the
    /// 600-trial robustness study (Fig. 14), in the lab and paper configurations; writes a
    /// Markdown report with figures and CSV tables.
    Reproduce(cli::reproduce::ReproduceArgs),
    /// Run a robustness study from a study file (TOML), whole or as shard K of N, resumable;
    /// `marths campaign merge` checks and summarises the folders of all shards.
    Campaign(cli::campaign::CampaignArgs),
    /// Search LQG weights whose Table 1 numbers come closest to the paper's LQG (the benchmark's
    /// own weights are not public): prints the best candidates.
    TuneLqg(cli::tune::TuneArgs),
    /// Measure: FMU call costs, one communication point, a full run, the controller synthesis,
    /// campaign throughput on 1 and all cores, and the same system in the peers (a plain fmpy loop,
    /// the generic Python master, libcosim, Ecos) beside the Rust master, with the ratios.
    Bench(cli::bench::BenchArgs),
    /// Run the benchmark system paced to the wall clock at 1024 Hz and report deadline misses and
    /// the step-latency distribution, optionally with SCHED_FIFO, locked memory and CPU pinning
    /// (and with --compare, with and without them in one run).
    Realtime(cli::realtime::RealtimeArgs),
    /// Serve the virtual laboratory (plant and controller FMUs) to OpenSees's genericClient
    /// element over TCP: trial displacements in, measured restoring forces out.
    Serve(cli::serve::ServeArgs),
    /// Package the three FMUs (marths_controller, marths_plant, marths_structure) into .fmu files.
    Package(cli::package::PackageArgs),
}

/// Lets a closed pipe end the process quietly, as Unix tools do (`marths run ... | head -1`):
/// Rust ignores SIGPIPE, so printing would otherwise panic with "Broken pipe".
fn default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> Result<()> {
    default_sigpipe();
    marths::engine::fmu::install_message_collector();
    match Cli::parse().command {
        Command::Design(args) => cli::design::main(args),
        Command::Identify(args) => cli::identify::main(args),
        Command::Run(args) => cli::run::main(args),
        Command::Metrics(args) => cli::metrics::main(args),
        Command::TuneLqg(args) => cli::tune::main(args),
        Command::Reproduce(args) => cli::reproduce::main(args),
        Command::Campaign(args) => cli::campaign::main(args),
        Command::Bench(args) => cli::bench::main(args),
        Command::Realtime(args) => cli::realtime::main(args),
        Command::Package(args) => cli::package::main(args),
        Command::Serve(args) => cli::serve::main(args),
    }
}

//! `marths`: design, run and evaluate real-time hybrid simulations with the RCHP controller.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use marths::design::DesignReport;
use marths_control::discretize::Method;
use marths_control::rchp::RchpSpec;
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "marths", version, about = "RCHP actuator control for multi-axial real-time hybrid simulation", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Design the RCHP controller for the benchmark's nominal plant and print the design report
    /// (gamma, delays, settling times, extrapolation) beside the paper's numbers.
    Design(DesignArgs),
    /// Package the three FMUs (marths_controller, marths_plant, marths_structure) into .fmu files.
    Package(PackageArgs),
}

#[derive(clap::Args)]
struct PackageArgs {
    /// Folder of the built shared libraries (lib<modelIdentifier>.so).
    #[arg(long, default_value = "target/release")]
    lib_dir: PathBuf,
    /// Output folder for the .fmu files.
    #[arg(long, default_value = "dist")]
    out: PathBuf,
    /// Also write the generated model descriptions into this folder (the checked-in copies).
    #[arg(long, value_name = "DIR")]
    model_descriptions: Option<PathBuf>,
}

#[derive(clap::Args)]
struct DesignArgs {
    /// Write the full design (matrices included) as JSON to this file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the design figures (PNG) into this folder.
    #[arg(long, value_name = "DIR")]
    figures: Option<PathBuf>,
    /// gamma = gamma_factor * gamma_min (must be > 1).
    #[arg(long, default_value_t = 1.1)]
    gamma_factor: f64,
    /// Controller sample time in seconds.
    #[arg(long, default_value_t = 1.0 / 1024.0)]
    dt: f64,
    /// Controller discretisation.
    #[arg(long, value_enum, default_value_t = Discretisation::Tustin)]
    method: Discretisation,
    /// Extrapolation horizons in ms for actuators 1 and 2 (default: the designed loop's own delays).
    #[arg(long, value_name = "MS", num_args = 2)]
    pe_delay_ms: Option<Vec<f64>>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Discretisation {
    Tustin,
    Zoh,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Design(args) => design(args),
        Command::Package(args) => package(args),
    }
}

fn package(args: PackageArgs) -> Result<()> {
    let repo = std::env::current_dir()?;
    for id in marths::package::FMUS {
        let path = marths::package::package_fmu(id, &args.lib_dir, &repo, &args.out)?;
        println!("{}", path.display());
    }
    if let Some(dir) = args.model_descriptions {
        for p in marths::package::write_model_descriptions(&dir)? {
            println!("{}", p.display());
        }
    }
    Ok(())
}

fn design(args: DesignArgs) -> Result<()> {
    let mut spec = RchpSpec::paper();
    spec.gamma_factor = args.gamma_factor;
    spec.dt = args.dt;
    spec.target_dt = args.dt;
    spec.method = match args.method {
        Discretisation::Tustin => Method::Tustin,
        Discretisation::Zoh => Method::Zoh,
    };
    if let Some(ms) = args.pe_delay_ms {
        spec.pe_delay = ms.iter().map(|v| Some(v * 1e-3)).collect();
    }
    let plant = marths_controller_model::design::benchmark_plant_ss();
    let report = DesignReport::new(&plant, &spec)?;
    print!("{}", report.text());
    if let Some(path) = args.json {
        let text = serde_json::to_string_pretty(&report.to_json())?;
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        println!("design written to {}", path.display());
    }
    if let Some(dir) = args.figures {
        for p in report.write_figures(&dir)? {
            println!("figure written to {}", p.display());
        }
    }
    Ok(())
}

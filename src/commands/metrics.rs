//! `marths metrics`: J1-J10 of a results CSV.

use anyhow::{Context, Result};
use std::path::PathBuf;

/// The arguments of `marths metrics`.
#[derive(clap::Args)]
pub struct MetricsArgs {
    /// Results CSV.
    csv: PathBuf,
    /// Instance names of the plant, the numerical substructure and the reference structure.
    #[arg(long, num_args = 3, default_values = ["plant", "ns", "ref"])]
    instances: Vec<String>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// `marths metrics`.
pub fn main(args: MetricsArgs) -> Result<()> {
    let cols = crate::engine::metrics::read_csv_columns(&args.csv)?;
    let s = crate::engine::metrics::signals_from_columns(
        &cols,
        &args.instances[0],
        &args.instances[1],
        &args.instances[2],
        marths_benchmark::FS_HZ,
    )
    .with_context(|| format!("{}", args.csv.display()))?;
    let m = crate::engine::metrics::Metrics::compute(&s)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&m.to_json())?);
    } else {
        print!("{}", m.table());
    }
    Ok(())
}

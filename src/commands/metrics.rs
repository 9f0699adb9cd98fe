//! `marths metrics`: J1-J10 of a results CSV, and the realizability of its commands where the
//! plant's `v_1`, `v_2` columns are there.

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
    let r = crate::engine::metrics::Realizability::of_columns(
        &cols,
        &args.instances[0],
        marths_benchmark::FS_HZ,
    );
    if args.json {
        let mut j = m.to_json();
        if let Some(r) = &r {
            j["realizability"] = r.to_json();
        }
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        print!("{}", m.table());
        if let Some(r) = &r {
            print!("\n{}", r.table());
        }
    }
    Ok(())
}

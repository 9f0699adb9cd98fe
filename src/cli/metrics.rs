//! `marths metrics`: J1-J10 of a results CSV, and the realizability of its commands where the
//! plant's `v_1`, `v_2` columns are there.

use anyhow::{Context, Result};
use std::path::PathBuf;

/// The arguments of `marths metrics`.
#[derive(clap::Args)]
#[command(after_help = COLUMN_MAP)]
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

/// Which columns each criterion reads, with units (the help's epilogue).
const COLUMN_MAP: &str = "The columns each criterion reads (instances plant, ns, ref by default; i = 1, 2 is the actuator):
  J1, J2, J3   ns.x_target_i (mm) against plant.x_meas_i (mm)
  J4           ns.x_target_i (mm) against plant.x_act_est_i (mm)
  J5, J6       plant.x_est (mm), plant.theta_est (rad) against ns.x (mm), ns.theta (rad)
  J7, J9       plant.x_est, plant.theta_est against ref.x (mm), ref.theta (rad)
  J8, J10      ns.x2, ns.x3 (m), ns.theta2, ns.theta3 (rad) against the same columns of ref
  command      plant.v_1, plant.v_2 (V): peak against 3.8 V, RMS above 100 Hz
J1 and J4 are in ms, the others in % (docs/benchmark.md \"Evaluation criteria\"); every column is
sampled at 1024 Hz. `marths run` writes each column's unit to results.units.json.";

/// `marths metrics`.
pub fn main(args: MetricsArgs) -> Result<()> {
    let cols = crate::engine::stats::read_csv_columns(&args.csv)?;
    let s = crate::benchmark::metrics::signals_from_columns(
        &cols,
        &args.instances[0],
        &args.instances[1],
        &args.instances[2],
        marths_benchmark::FS_HZ,
    )
    .with_context(|| format!("{}", args.csv.display()))?;
    let m = crate::benchmark::metrics::Metrics::compute(&s)?;
    let r = crate::benchmark::metrics::Realizability::of_columns(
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

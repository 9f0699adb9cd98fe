//! Steps the shipped benchmark system for instruction counts of one communication point:
//!
//! ```sh
//! valgrind --tool=callgrind --toggle-collect='marths::engine::cosim::System::step' \
//!     target/release/examples/point_cost [POINTS] [SUBSTEPS] [--jacobi]
//! ```
//!
//! (then divide the total by POINTS). Builds `$MARTHS_DIST/benchmark.ssp` (default `dist/`) with the CLI's default run
//! settings (RCHP, El Centro x 0.4, nominal plant, noise), runs 2048 points of warm-up, then POINTS.

use anyhow::Result;
use marths::benchmark::run::{RunSpec, apply_spec, system_options};
use marths::engine::cosim::{Algorithm, System};
use marths::engine::ssp::SystemDescription;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let points: usize = args.get(1).map_or(Ok(10_000), |s| s.parse())?;
    let substeps: u32 = args.get(2).map_or(Ok(1), |s| s.parse())?;
    let spec = RunSpec {
        substeps,
        algorithm: if args.iter().any(|a| a == "--jacobi") {
            Algorithm::Jacobi
        } else {
            Algorithm::GaussSeidel
        },
        ..RunSpec::default()
    };
    let dist = std::env::var("MARTHS_DIST").unwrap_or_else(|_| "dist".into());
    let ssp = std::path::Path::new(&dist).join("benchmark.ssp");
    let (mut desc, source) = SystemDescription::load(&ssp)?;
    apply_spec(&mut desc, &spec);
    let mut sys = System::build(&desc, &source, &system_options(&spec))?;
    for _ in 0..2048 {
        sys.step()?;
    }
    let started = std::time::Instant::now();
    for _ in 0..points {
        sys.step()?;
    }
    let s = started.elapsed().as_secs_f64();
    println!(
        "{points} points ({substeps} substeps): {:.3} us per point",
        1e6 * s / points as f64
    );
    Ok(())
}

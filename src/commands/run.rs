//! `marths run`: one virtual RTHS of the benchmark (or any system), with its J1-J10, results and figures.

use crate::engine::cosim::Algorithm;
use crate::engine::run::{ControllerMode, RunSpec};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// The arguments of `marths run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// System to run: an .ssp archive or an .ssd file (default: the shipped benchmark system, from
    /// $MARTHS_DIST, ./dist, or dist/ beside the executable or two folders up from it).
    #[arg(long, value_name = "FILE")]
    system: Option<PathBuf>,
    /// Run the tracking system of the paper's Table 1 (reference structure as the target source,
    /// controller and plant only) instead of the full benchmark.
    #[arg(long)]
    tracking: bool,
    /// Controller mode.
    #[arg(long, value_enum, default_value_t = ControllerMode::Rchp)]
    controller: ControllerMode,
    /// Ground motion: el-centro, kobe, morgan-hill, or a CSV file time_s,accel_m_per_s2.
    #[arg(long, default_value = "el-centro")]
    record: String,
    /// Intensity factor applied to the record (the benchmark's 0.4).
    #[arg(long, default_value_t = 0.4)]
    scale: f64,
    /// Simulate a sampled uncertain plant instead of the nominal one.
    #[arg(long)]
    uncertain: bool,
    /// Seed of the uncertain plant.
    #[arg(long, default_value_t = 1)]
    plant_seed: i32,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 123)]
    noise_seed: i32,
    /// Switch the sensor noise off.
    #[arg(long)]
    no_noise: bool,
    /// Controller and plant steps per 1/1024 s: 1 is the digital controller at 1024 Hz ("lab"),
    /// 16 approximates the paper's continuous-time loop ("paper").
    #[arg(long, default_value_t = 1)]
    substeps: u32,
    /// Couple with the Jacobi algorithm (every connection one step late) instead of dependency order.
    #[arg(long)]
    jacobi: bool,
    /// Stop after this many seconds (default: the whole record).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Set any FMU parameter: INSTANCE.VARIABLE=VALUE (e.g. controller.gamma_factor=1.2); repeatable.
    #[arg(long = "set", value_name = "INSTANCE.VAR=VALUE")]
    set: Vec<String>,
    /// Output folder.
    #[arg(long, default_value = "results/run")]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn parse_set(s: &str) -> Result<(String, String, String)> {
    let (lhs, value) = s
        .split_once('=')
        .with_context(|| format!("--set {s}: expected INSTANCE.VARIABLE=VALUE"))?;
    let (inst, var) = lhs.split_once('.').with_context(|| {
        format!("--set {s}: expected INSTANCE.VARIABLE=VALUE (no '.' in '{lhs}')")
    })?;
    Ok((
        inst.trim().to_string(),
        var.trim().to_string(),
        value.to_string(),
    ))
}

/// The folders a shipped system is looked for in, in order: `$MARTHS_DIST`, `dist/` in the
/// working folder, then `dist/` beside the executable and two levels up from it (the repository
/// of a `target/release/marths`).
pub fn dist_candidates() -> Vec<PathBuf> {
    let mut v = Vec::new();
    if let Some(d) = std::env::var_os("MARTHS_DIST") {
        v.push(PathBuf::from(d));
    }
    v.push(PathBuf::from("dist"));
    if let Some(exe_dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.canonicalize().ok())
        .and_then(|e| e.parent().map(PathBuf::from))
    {
        v.push(exe_dir.join("dist"));
        if let Some(repo) = exe_dir.parent().and_then(|p| p.parent()) {
            v.push(repo.join("dist"));
        }
    }
    v
}

/// The shipped system `name` (`benchmark.ssp`, `tracking.ssp`) from the first of
/// [`dist_candidates`] that holds it; the error names every place it looked.
pub fn shipped_system(name: &str) -> Result<PathBuf> {
    let tried: Vec<PathBuf> = dist_candidates().iter().map(|d| d.join(name)).collect();
    tried.iter().find(|p| p.is_file()).cloned().with_context(|| {
        format!(
            "no {name} found; looked for {} (build it with `marths package`, set MARTHS_DIST to its folder, or pass --system)",
            tried
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )
    })
}

/// `marths run`.
pub fn main(args: RunArgs) -> Result<()> {
    let spec = RunSpec {
        controller: args.controller,
        record: args.record.clone(),
        scale: args.scale,
        uncertain: args.uncertain,
        plant_seed: args.plant_seed,
        noise: !args.no_noise,
        noise_seed: args.noise_seed,
        substeps: args.substeps,
        algorithm: if args.jacobi {
            Algorithm::Jacobi
        } else {
            Algorithm::GaussSeidel
        },
        duration: args.duration,
        overrides: args
            .set
            .iter()
            .map(|s| parse_set(s))
            .collect::<Result<_>>()?,
    };
    // Fail early on an output folder we cannot write, before minutes of simulation.
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output folder {}", args.out.display()))?;
    let probe = args.out.join(".marths-write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("the output folder {} is not writable", args.out.display()))?;
    let _ = std::fs::remove_file(&probe);
    let system_path = match args.system.clone() {
        Some(p) => p,
        None => shipped_system(if args.tracking {
            "tracking.ssp"
        } else {
            "benchmark.ssp"
        })?,
    };
    let (mut desc, source) = crate::engine::ssp::SystemDescription::load(&system_path)
        .with_context(|| {
            "loading the system (build it with `marths package`, or pass --system)".to_string()
        })?;
    crate::engine::run::apply_spec(&mut desc, &spec);
    let dt = marths_benchmark::DT_S;
    let mut points = crate::engine::run::record_points(&spec.record, dt)?;
    if let Some(d) = spec.duration {
        if !(d.is_finite() && d > 0.0) {
            anyhow::bail!("--duration {d}: must be a positive number of seconds");
        }
        points = points.min((d / dt).round() as usize + 1);
    }
    if points < 3 {
        anyhow::bail!(
            "the run would have {points} points; J1-J10 need at least 3 (use a --duration of at least {} s)",
            2.0 * dt
        );
    }
    let opts = crate::engine::run::system_options(&spec);
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(points as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} {msg} [{bar:40}] {pos}/{len} points ({per_sec}, eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_message(format!(
        "{} / {} x {}",
        spec.controller.label(),
        spec.record,
        spec.scale
    ));
    let started = std::time::Instant::now();
    let rec = crate::engine::run::run_system(&desc, &source, &opts, points, |k| {
        bar.set_position(k as u64)
    })
    .with_context(|| format!("system {}", system_path.display()))?;
    bar.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f64();
    let sim_s = (points - 1) as f64 * dt;
    println!(
        "{} on {} (x {}), {} plant{}, {} point{} in {:.2} s ({:.0}x faster than real time)",
        spec.controller.label(),
        spec.record,
        spec.scale,
        if spec.uncertain {
            format!("uncertain (seed {})", spec.plant_seed)
        } else {
            "nominal".into()
        },
        if spec.noise {
            format!(", noise seed {}", spec.noise_seed)
        } else {
            ", no noise".into()
        },
        points,
        if points == 1 { "" } else { "s" },
        elapsed,
        sim_s / elapsed
    );
    // Metrics first: a run whose evaluation fails leaves no results behind.
    let metrics = if args.tracking {
        let cols = rec.columns();
        let tracking = crate::engine::metrics::tracking_metrics(
            &cols,
            "target",
            "plant",
            marths_benchmark::FS_HZ,
        )?;
        println!("{}", tracking.table());
        tracking.to_json()
    } else {
        let m = crate::engine::run::benchmark_metrics(&rec)?;
        println!("{}", m.table());
        m.to_json()
    };
    let realizability = crate::engine::metrics::Realizability::of_columns(
        &rec.columns(),
        "plant",
        marths_benchmark::FS_HZ,
    );
    if let Some(r) = &realizability {
        println!("{}", r.table());
    }
    let summary = serde_json::json!({
        "controller": spec.controller.label(),
        "record": spec.record,
        "scale": spec.scale,
        "uncertain": spec.uncertain,
        "plant_seed": spec.plant_seed,
        "noise": spec.noise,
        "noise_seed": spec.noise_seed,
        "substeps": spec.substeps,
        "algorithm": if args.jacobi { "jacobi" } else { "gauss-seidel" },
        "points": points,
        "wall_time_s": elapsed,
        "metrics": metrics,
        "realizability": realizability.map(|r| r.to_json()),
    });
    // Figures, then the results: a run that fails anywhere leaves no results.csv behind.
    let figures = crate::report::plot::write_run_figures(
        &rec,
        if args.tracking { "target" } else { "ns" },
        &args.out,
        spec.controller.label(),
    )?;
    let csv = args.out.join("results.csv");
    rec.write_csv(&csv)?;
    let json = args.out.join("metrics.json");
    crate::engine::run::write_atomic(&json, &serde_json::to_string_pretty(&summary)?)?;
    println!(
        "results: {}  metrics: {}  figures: {}",
        csv.display(),
        json.display(),
        figures
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_system_is_looked_for_in_marths_dist_first_and_the_error_lists_every_place() {
        // SAFETY: this test is the only one of this binary that touches MARTHS_DIST.
        unsafe { std::env::set_var("MARTHS_DIST", "/nonexistent/marths-dist") };
        let c = dist_candidates();
        assert_eq!(c[0], PathBuf::from("/nonexistent/marths-dist"));
        assert_eq!(c[1], PathBuf::from("dist"));
        let err = format!("{:#}", shipped_system("no-such-system.ssp").unwrap_err());
        for place in &c {
            assert!(
                err.contains(&place.join("no-such-system.ssp").display().to_string()),
                "{err}"
            );
        }
        // SAFETY: as above.
        unsafe { std::env::remove_var("MARTHS_DIST") };
    }
}

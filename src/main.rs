//! `marths`: design, run and evaluate real-time hybrid simulations with the RCHP controller.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use marths::commands::design::DesignReport;
use marths::engine::cosim::Algorithm;
use marths::engine::run::{ControllerMode, RunSpec};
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
    /// Run a virtual RTHS of the benchmark (El Centro, Kobe, Morgan Hill or your own record) and
    /// print J1-J10; writes results.csv (time + instance.variable columns) and metrics.json.
    Run(RunArgs),
    /// Compute J1-J10 from a results CSV written by `marths run` (or any CSV with the same columns).
    Metrics(MetricsArgs),
    /// Reproduce the paper: design, Table 1, nominal vRTHS (Table 2, Fig. 10-13) and the
    /// 600-trial robustness study (Fig. 14), in the lab and paper configurations; writes a
    /// Markdown report with figures and CSV tables.
    Reproduce(ReproduceArgs),
    /// Search LQG weights whose Table 1 numbers come closest to the paper's LQG (the benchmark's
    /// own weights are not public): prints the best candidates.
    TuneLqg(TuneArgs),
    /// Measure: FMU call costs, one communication point, a full run, the controller synthesis,
    /// campaign throughput on 1 and all cores, and the same FMUs driven by an fmpy loop.
    Bench(BenchArgs),
    /// Run the benchmark system paced to the wall clock at 1024 Hz and report deadline misses and
    /// the step-latency distribution.
    Realtime(RealtimeArgs),
    /// Package the three FMUs (marths_controller, marths_plant, marths_structure) into .fmu files.
    Package(PackageArgs),
}

#[derive(clap::Args)]
struct RunArgs {
    /// System to run: an .ssp archive or an .ssd file (default: the benchmark system in dist/).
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

#[derive(clap::Args)]
struct ReproduceArgs {
    /// Report folder.
    #[arg(long, default_value = "results/reproduce")]
    out: PathBuf,
    /// Folder with the packaged FMUs and systems.
    #[arg(long, default_value = "dist")]
    dist: PathBuf,
    /// Uncertain-plant trials per record and controller (the paper: 200).
    #[arg(long, default_value_t = 200)]
    trials: usize,
    /// Configurations to run.
    #[arg(long, value_delimiter = ',', default_values = ["lab", "paper"])]
    configs: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Skip the robustness study.
    #[arg(long)]
    no_campaign: bool,
    /// Give each robustness trial its own noise seed (default: one noise realisation for all).
    #[arg(long)]
    vary_noise: bool,
    /// Skip the sensitivity study (each uncertain root moved by +1 SD; lab configuration only,
    /// about 12 El Centro runs).
    #[arg(long)]
    no_sensitivity: bool,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// A short smoke-test configuration (5 s records, fewer repeats).
    #[arg(long)]
    quick: bool,
    /// Also write the report as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Skip the fmpy comparison.
    #[arg(long)]
    no_fmpy: bool,
    /// Length of the paced real-time run in seconds (0 skips it).
    #[arg(long)]
    realtime: Option<f64>,
    /// Campaign trials per thread count.
    #[arg(long)]
    trials: Option<usize>,
}

#[derive(clap::Args)]
struct RealtimeArgs {
    /// Seconds of simulated (= wall) time.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// System to run.
    #[arg(long, default_value = "dist/benchmark.ssp")]
    system: PathBuf,
}

#[derive(clap::Args)]
struct TuneArgs {
    /// Controller and plant steps per 1/1024 s (16: the paper's configuration).
    #[arg(long, default_value_t = 16)]
    substeps: u32,
    /// How many candidates to print.
    #[arg(long, default_value_t = 10)]
    top: usize,
}

#[derive(clap::Args)]
struct MetricsArgs {
    /// Results CSV.
    csv: PathBuf,
    /// Instance names of the plant, the numerical substructure and the reference structure.
    #[arg(long, num_args = 3, default_values = ["plant", "ns", "ref"])]
    instances: Vec<String>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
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
        Command::Run(args) => run(args),
        Command::Metrics(args) => metrics(args),
        Command::TuneLqg(args) => tune_lqg(args),
        Command::Reproduce(args) => reproduce(args),
        Command::Bench(args) => bench(args),
        Command::Realtime(args) => realtime(args),
        Command::Package(args) => package(args),
    }
}

fn package(args: PackageArgs) -> Result<()> {
    let repo = std::env::current_dir()?;
    for id in marths::commands::package::FMUS {
        let path = marths::commands::package::package_fmu(id, &args.lib_dir, &repo, &args.out)?;
        println!("{}", path.display());
    }
    for (name, sys) in [
        (
            "benchmark.ssp",
            marths::engine::ssp::benchmark_system("el-centro"),
        ),
        ("tracking.ssp", marths::engine::ssp::tracking_system("kobe")),
    ] {
        let p = args.out.join(name);
        marths::engine::ssp::write_ssp(&sys, &args.out, &p)?;
        println!("{}", p.display());
    }
    if let Some(dir) = args.model_descriptions {
        for p in marths::commands::package::write_model_descriptions(&dir)? {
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

fn run(args: RunArgs) -> Result<()> {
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
    let system_path = args.system.clone().unwrap_or_else(|| {
        PathBuf::from(if args.tracking {
            "dist/tracking.ssp"
        } else {
            "dist/benchmark.ssp"
        })
    });
    let (mut desc, source) = marths::engine::ssp::SystemDescription::load(&system_path)
        .with_context(|| {
            "loading the system (build it with `marths package`, or pass --system)".to_string()
        })?;
    marths::engine::run::apply_spec(&mut desc, &spec);
    let dt = marths_benchmark::DT_S;
    let mut points = marths::engine::run::record_points(&spec.record, dt)?;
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
    let opts = marths::engine::run::system_options(&spec);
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
    let rec = marths::engine::run::run_system(&desc, &source, &opts, points, |k| {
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
        let tracking = marths::engine::metrics::tracking_metrics(
            &cols,
            "target",
            "plant",
            marths_benchmark::FS_HZ,
        )?;
        println!("{}", tracking.table());
        tracking.to_json()
    } else {
        let m = marths::engine::run::benchmark_metrics(&rec)?;
        println!("{}", m.table());
        m.to_json()
    };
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
    });
    // Figures, then the results: a run that fails anywhere leaves no results.csv behind.
    let figures = marths::report::plot::write_run_figures(
        &rec,
        if args.tracking { "target" } else { "ns" },
        &args.out,
        spec.controller.label(),
    )?;
    let csv = args.out.join("results.csv");
    rec.write_csv(&csv)?;
    let json = args.out.join("metrics.json");
    marths::engine::run::write_atomic(&json, &serde_json::to_string_pretty(&summary)?)?;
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

fn metrics(args: MetricsArgs) -> Result<()> {
    let cols = marths::engine::metrics::read_csv_columns(&args.csv)?;
    let s = marths::engine::metrics::signals_from_columns(
        &cols,
        &args.instances[0],
        &args.instances[1],
        &args.instances[2],
        marths_benchmark::FS_HZ,
    )
    .with_context(|| format!("{}", args.csv.display()))?;
    let m = marths::engine::metrics::Metrics::compute(&s)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&m.to_json())?);
    } else {
        print!("{}", m.table());
    }
    Ok(())
}

fn tune_lqg(args: TuneArgs) -> Result<()> {
    let dt = marths_benchmark::DT_S;
    let target = marths::commands::tune::tracking_target("kobe", 0.4, dt)?;
    let started = std::time::Instant::now();
    let found = marths::commands::tune::search(&target, dt, args.substeps);
    println!(
        "{} candidates in {:.1} s; paper LQG: J1 {:?} ms, J2 {:?} %, J3 {:?} %",
        found.len(),
        started.elapsed().as_secs_f64(),
        marths::commands::tune::PAPER_LQG[0],
        marths::commands::tune::PAPER_LQG[1],
        marths::commands::tune::PAPER_LQG[2]
    );
    println!(
        "{:>10} {:>8} {:>5} | {:>8} {:>8} | {:>7} {:>7} | {:>7} {:>7} | {:>6}",
        "q_int", "r_u", "ff", "J1_1", "J1_2", "J2_1", "J2_2", "J3_1", "J3_2", "dist"
    );
    for c in found.iter().take(args.top) {
        let w = &c.weights;
        let m = &c.metrics;
        println!(
            "{:>10.0e} {:>8.0e} {:>5.2} | {:>8.4} {:>8.4} | {:>7.3} {:>7.3} | {:>7.3} {:>7.3} | {:>6.3}",
            w.q_integral,
            w.r_input,
            w.feedforward,
            m[0][0],
            m[0][1],
            m[1][0],
            m[1][1],
            m[2][0],
            m[2][1],
            c.distance
        );
    }
    Ok(())
}

fn reproduce(args: ReproduceArgs) -> Result<()> {
    let configs = args
        .configs
        .iter()
        .map(|c| match c.as_str() {
            "lab" => Ok(marths::commands::reproduce::LAB),
            "paper" => Ok(marths::commands::reproduce::PAPER),
            other => anyhow::bail!("unknown configuration '{other}' (lab, paper)"),
        })
        .collect::<Result<Vec<_>>>()?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .ok();
    let opts = marths::commands::reproduce::ReproduceOptions {
        out: args.out,
        dist: args.dist,
        trials: args.trials,
        configs,
        threads,
        no_campaign: args.no_campaign,
        vary_noise: args.vary_noise,
        no_sensitivity: args.no_sensitivity,
    };
    let started = std::time::Instant::now();
    let report = marths::commands::reproduce::reproduce(&opts, |m| {
        eprintln!("[{:>6.1} s] {m}", started.elapsed().as_secs_f64())
    })?;
    println!("report: {}", report.display());
    Ok(())
}

fn bench(args: BenchArgs) -> Result<()> {
    let mut opts = if args.quick {
        marths::commands::bench::BenchOptions::quick()
    } else {
        marths::commands::bench::BenchOptions::default()
    };
    if args.no_fmpy {
        opts.python = None;
    }
    if let Some(s) = args.realtime {
        opts.realtime_s = s;
    }
    if let Some(k) = args.trials {
        opts.trials = k;
    }
    let started = std::time::Instant::now();
    let report = marths::commands::bench::run_bench_with(&opts, |m| {
        eprintln!("[{:>6.1} s] {m}", started.elapsed().as_secs_f64())
    })?;
    print!("{}", report.table());
    if let Some(p) = args.json {
        marths::engine::run::write_atomic(&p, &serde_json::to_string_pretty(&report.to_json())?)?;
        println!("report: {}", p.display());
    }
    Ok(())
}

fn realtime(args: RealtimeArgs) -> Result<()> {
    let (mut desc, source) = marths::engine::ssp::SystemDescription::load(&args.system)?;
    let spec = RunSpec::default();
    marths::engine::run::apply_spec(&mut desc, &spec);
    let mut sys = marths::engine::cosim::System::build(
        &desc,
        &source,
        &marths::engine::run::system_options(&spec),
    )
    .with_context(|| format!("system {}", args.system.display()))?;
    let points = (args.duration * 1024.0).round() as usize;
    let report = marths::commands::realtime::run_realtime(
        &mut sys,
        points,
        std::time::Duration::from_nanos(976_562),
    )?;
    print!("{}", report.table());
    Ok(())
}

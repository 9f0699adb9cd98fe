//! `marths run`: one virtual RTHS of the benchmark (or any system), with its J1-J10, results and figures.

use crate::benchmark::mode::ControllerMode;
use crate::ops::run::{self, Request};
use crate::report;
use anyhow::Result;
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
    /// Controller mode [default: rchp]. With --system, given only when set (the system's own
    /// value stands otherwise); the same for the options below.
    #[arg(long, value_enum)]
    controller: Option<ControllerMode>,
    /// Ground motion: el-centro, kobe, morgan-hill, or a CSV file of lines time_s,accel_m_per_s2
    /// (seconds and m/s^2; a header line is optional; times from 0, strictly increasing, any steps,
    /// interpolated linearly to 1/1024 s). --scale applies to it too [default: el-centro; kobe
    /// with --tracking, as in tracking.ssp].
    #[arg(long)]
    record: Option<String>,
    /// What the target player of a rig's tracking system plays (DIR/tracking.ssp of `marths
    /// design --plant RIG.toml --out DIR`): kobe, el-centro or morgan-hill (the benchmark frame's
    /// actuator targets on that record), chirp (a sine sweep per actuator), or a CSV file of
    /// lines time_s,x_1,...,x_n in the rig's displacement unit.
    #[arg(long, value_name = "SIGNAL")]
    target: Option<String>,
    /// Intensity factor applied to the record (the benchmark's 0.4) [default: 0.4].
    #[arg(long)]
    scale: Option<f64>,
    /// Simulate a sampled uncertain plant instead of the nominal one.
    #[arg(long)]
    uncertain: bool,
    /// Seed of the uncertain plant [default: 1].
    #[arg(long)]
    plant_seed: Option<i32>,
    /// Seed of the sensor noise [default: 123].
    #[arg(long)]
    noise_seed: Option<i32>,
    /// Switch the sensor noise off.
    #[arg(long)]
    no_noise: bool,
    /// Controller and plant steps per 1/1024 s: 1 is the digital controller at 1024 Hz ("lab"),
    /// 16 approximates the paper's continuous-time loop ("paper") [default: 1].
    #[arg(long)]
    substeps: Option<u32>,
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

impl RunArgs {
    fn request(self) -> Request {
        Request {
            system: self.system,
            tracking: self.tracking,
            controller: self.controller,
            record: self.record,
            target: self.target,
            scale: self.scale,
            uncertain: self.uncertain,
            plant_seed: self.plant_seed,
            noise_seed: self.noise_seed,
            no_noise: self.no_noise,
            substeps: self.substeps,
            jacobi: self.jacobi,
            duration: self.duration,
            set: self.set,
            out: self.out,
        }
    }
}

/// `marths run`.
pub fn main(args: RunArgs) -> Result<()> {
    let quiet = args.quiet;
    let req = args.request();
    let loaded = run::load(&req)?;
    if let Some(r) = &loaded.record {
        let (line, warnings) = report::run::record(r);
        print!("{line}");
        warnings.iter().for_each(|w| eprintln!("{w}"));
    }
    let points = run::points(&loaded)?;
    let bar = if quiet {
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
    bar.set_message(loaded.desc.name.clone());
    let ran = run::run(&loaded, points, |k| bar.set_position(k as u64))?;
    bar.finish_and_clear();
    let (text, warnings) = report::run::what_ran(&ran);
    print!("{text}");
    warnings.iter().for_each(|w| eprintln!("{w}"));
    // Metrics first: a run whose evaluation fails leaves no results behind.
    let ev = run::evaluate(&req, &ran.rec)?;
    print!("{}", report::run::evaluation(&ev, req.tracking));
    let summary = run::summary_json(&req, &loaded, &ran, &ev);
    // Figures, then the results: a run that fails anywhere leaves no results.csv behind. The
    // figures draw the columns the criteria read: skipped with them.
    let figures = if ev.metrics.is_err() {
        println!("figures skipped: they draw the columns the criteria read");
        Vec::new()
    } else {
        let target = if req.tracking { "target" } else { "ns" };
        report::plot::write_run_figures(&ran.rec, target, &req.out, ran.label)?
    };
    let (csv, json) = run::write_results(&req.out, &ran.rec, &summary)?;
    print!("{}", report::run::written(&csv, &json, &figures));
    Ok(())
}

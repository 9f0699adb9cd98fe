//! `marths run`: one virtual RTHS of the benchmark (or any system), with its J1-J10, results and figures.

use crate::engine::cosim::Algorithm;
use crate::engine::fmu::Value;
use crate::engine::run::{ControllerMode, Given, RunSpec, apply_spec_given};
use anyhow::{Context, Result, bail};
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

/// What ran, read back from the instances after initialisation (`instance.variable`, value):
/// the label, the record and the settings the run reports.
struct WhatRan<'a> {
    parameters: &'a [(String, Value)],
}

impl WhatRan<'_> {
    fn get(&self, name: &str) -> Option<&Value> {
        self.parameters
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v)
    }

    fn integer(&self, name: &str) -> Option<i32> {
        match self.get(name)? {
            Value::Integer(v) => Some(*v),
            _ => None,
        }
    }

    /// The controller's label from its `mode` (and extrapolation), if there is a controller.
    fn controller(&self) -> Option<&'static str> {
        let mode = self.integer("controller.mode")?;
        let lagrange = self.integer("controller.pe_order") == Some(3)
            && self.integer("controller.pe_window").is_some_and(|w| w <= 4);
        Some(match mode {
            0 => ControllerMode::OpenLoop.label(),
            1 => ControllerMode::Hinf.label(),
            2 if lagrange => ControllerMode::RchpLagrange.label(),
            2 => ControllerMode::Rchp.label(),
            3 => ControllerMode::Lqg.label(),
            _ => "unknown mode",
        })
    }

    /// The first structure's record and scale (`ns`, else `target`, else `ref`).
    fn record(&self) -> Option<(String, f64)> {
        ["ns", "target", "ref"].iter().find_map(|i| {
            let r = match self.get(&format!("{i}.ground_motion"))? {
                Value::String(s) => s.clone(),
                _ => return None,
            };
            let scale = match self.get(&format!("{i}.ground_motion_scale")) {
                Some(Value::Real(x)) => *x,
                _ => f64::NAN,
            };
            Some((r, scale))
        })
    }

    fn json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        for (k, v) in self.parameters {
            m.insert(
                k.clone(),
                match v {
                    Value::Real(x) => serde_json::json!(x),
                    Value::Integer(x) => serde_json::json!(x),
                    Value::Boolean(x) => serde_json::json!(x),
                    Value::String(x) => serde_json::json!(x),
                },
            );
        }
        serde_json::Value::Object(m)
    }
}

/// Whether controller mode `mode` (0 open loop, 1 H-infinity, 2 RCHP, 3 LQG) ignores the
/// controller parameter `name`.
fn ignored_by_mode(mode: i32, name: &str) -> bool {
    let shaping = name.starts_with("w1_")
        || name.starts_with("w2_")
        || name == "gamma_factor"
        || name == "delay_band";
    let extrapolation = name.starts_with("pe_");
    let lqg = name.starts_with("lqg_");
    let design_plant = name.starts_with("plant_");
    match mode {
        0 => shaping || extrapolation || lqg || design_plant,
        1 => extrapolation || lqg,
        2 => lqg,
        3 => shaping || extrapolation,
        _ => false,
    }
}

/// The parameter `name` of the system's first structure (`ns`, `target` or `ref`, in document
/// order) that has it.
fn structure_parameter<'a>(
    desc: &'a crate::engine::ssp::SystemDescription,
    name: &str,
) -> Option<&'a Value> {
    desc.components
        .iter()
        .filter(|c| matches!(c.name.as_str(), "ns" | "target" | "ref"))
        .find_map(|c| c.parameters.iter().find(|(n, _)| n == name).map(|(_, v)| v))
}

/// Prints a record's duration, peak and the scale applied to it, and warns when it looks like the
/// wrong units (over an hour: times in ms?; a peak above 5 g: accelerations in mm/s^2 or g-scaled
/// twice?).
fn report_record(record: &str, desc: &crate::engine::ssp::SystemDescription) -> Result<()> {
    let r = marths_benchmark::Record::resolve(record)
        .with_context(|| format!("ground motion '{record}'"))?;
    let scale = match structure_parameter(desc, "ground_motion_scale") {
        Some(Value::Real(s)) => *s,
        _ => marths_benchmark::DEFAULT_INTENSITY,
    };
    let (end, pga) = (r.end_time_s(), r.pga());
    println!(
        "record {record}: {} s, peak {:.4} m/s2, scaled by {} to {:.4} m/s2",
        marths_fmi2::readable(end),
        pga,
        marths_fmi2::readable(scale),
        pga * scale
    );
    if end > 3600.0 {
        eprintln!(
            "warning: the record lasts {} s (over an hour): are its times in seconds?",
            marths_fmi2::readable(end)
        );
    }
    if pga * scale > 5.0 * 9.81 {
        eprintln!(
            "warning: the scaled peak is {} m/s2 (over 5 g): are the accelerations in m/s2, and is --scale meant?",
            marths_fmi2::readable(pga * scale)
        );
    }
    Ok(())
}

/// `marths run`.
pub fn main(args: RunArgs) -> Result<()> {
    let defaults = RunSpec::default();
    let spec = RunSpec {
        controller: args.controller.unwrap_or(defaults.controller),
        // The tracking system is the paper's Table 1 set-up, on Kobe (as tracking.ssp is).
        record: args.record.clone().unwrap_or_else(|| {
            if args.tracking {
                "kobe".into()
            } else {
                defaults.record.clone()
            }
        }),
        scale: args.scale.unwrap_or(defaults.scale),
        uncertain: args.uncertain,
        plant_seed: args.plant_seed.unwrap_or(defaults.plant_seed),
        noise: !args.no_noise,
        noise_seed: args.noise_seed.unwrap_or(defaults.noise_seed),
        substeps: args.substeps.unwrap_or(defaults.substeps),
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
    // The shipped system takes every setting; a system of the user's own only those given.
    let given = if args.system.is_some() {
        Given {
            controller: args.controller.is_some(),
            record: args.record.is_some(),
            scale: args.scale.is_some(),
            uncertain: args.uncertain,
            plant_seed: args.plant_seed.is_some(),
            noise: args.no_noise,
            noise_seed: args.noise_seed.is_some(),
            substeps: args.substeps.is_some(),
        }
    } else {
        Given::ALL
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
    apply_spec_given(&mut desc, &spec, &given);
    if args.tracking && !desc.components.iter().any(|c| c.name == "target") {
        bail!(
            "--tracking needs a system with a 'target' instance (the tracking system); {} has {}",
            system_path.display(),
            desc.components
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let dt = marths_benchmark::DT_S;
    // The record the system's structures were given decides the length of the run.
    let record = match structure_parameter(&desc, "ground_motion") {
        Some(Value::String(r)) => Some(r.clone()),
        _ => None,
    };
    if let Some(r) = &record {
        report_record(r, &desc)?;
    }
    let mut points = match (&record, desc.stop_time) {
        (Some(r), _) => crate::engine::run::record_points(r, dt)?,
        (None, Some(stop)) => ((stop - desc.start_time) / dt).round() as usize + 1,
        (None, None) if spec.duration.is_some() => usize::MAX,
        (None, None) => bail!(
            "{}: no structure with a ground_motion and no stop time: give --duration",
            system_path.display()
        ),
    };
    if let Some(d) = spec.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d}: must be a positive number of seconds");
        }
        points = points.min((d / dt).round() as usize + 1);
    }
    if points < 3 {
        bail!(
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
    bar.set_message(desc.name.clone());
    let started = std::time::Instant::now();
    let rec = crate::engine::run::run_system(&desc, &source, &opts, points, |k| {
        bar.set_position(k as u64)
    })
    .with_context(|| format!("system {}", system_path.display()))?;
    bar.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f64();
    let sim_s = (points - 1) as f64 * dt;
    let ran = WhatRan {
        parameters: &rec.parameters,
    };
    let label = ran.controller().unwrap_or("no controller");
    let (record, scale) = ran.record().unwrap_or(("no record".into(), f64::NAN));
    let flag = |name: &str| match ran.get(name) {
        Some(Value::Boolean(b)) => Some(*b),
        _ => None,
    };
    let plant = match (flag("plant.uncertain"), ran.integer("plant.plant_seed")) {
        (Some(true), Some(seed)) => format!(", uncertain plant (seed {seed})"),
        (Some(false), _) => ", nominal plant".to_string(),
        _ => String::new(),
    };
    let noise = match (flag("plant.noise"), ran.integer("plant.noise_seed")) {
        (Some(true), Some(seed)) => format!(", noise seed {seed}"),
        (Some(false), _) => ", no noise".to_string(),
        _ => String::new(),
    };
    let estimator = match ran.integer("plant.estimator") {
        Some(1) => ", Kalman estimator",
        _ => "",
    };
    let rate = match ran.get("controller.sample_time") {
        Some(Value::Real(h)) if (h - dt).abs() > 1e-15 => {
            format!(", controller at {} Hz", (1.0 / h).round())
        }
        _ => String::new(),
    };
    println!(
        "{label} on {record} (x {scale}){plant}{noise}{estimator}{rate}, {points} point{} in {:.2} s ({:.0}x faster than real time)",
        if points == 1 { "" } else { "s" },
        elapsed,
        sim_s / elapsed
    );
    if !spec.overrides.is_empty() {
        let set: Vec<String> = spec
            .overrides
            .iter()
            .map(|(i, n, _)| {
                let key = format!("{i}.{n}");
                let value = ran
                    .get(&key)
                    .map_or_else(|| "?".to_string(), |v| v.to_string());
                format!("{key} = {value}")
            })
            .collect();
        println!("set: {}", set.join(", "));
        if let Some(mode) = ran.integer("controller.mode") {
            for (i, n, _) in &spec.overrides {
                if i == "controller" && ignored_by_mode(mode, n) {
                    eprintln!(
                        "warning: --set controller.{n}: the controller's mode {mode} ({label}) does not use it"
                    );
                }
            }
        }
    }
    // Metrics first: a run whose evaluation fails leaves no results behind. A system of the
    // user's own gets the criteria its columns allow, and says which it skipped and why.
    let cols = rec.columns();
    let metrics = if args.tracking {
        crate::engine::metrics::tracking_metrics(&cols, "target", "plant", marths_benchmark::FS_HZ)
            .map(|t| (t.table(), t.to_json()))
    } else {
        crate::engine::metrics::signals_from_columns(
            &cols,
            "plant",
            "ns",
            "ref",
            marths_benchmark::FS_HZ,
        )
        .and_then(|s| crate::engine::metrics::Metrics::compute(&s))
        .map(|m| (m.table(), m.to_json()))
    };
    let metrics = match metrics {
        Ok((table, json)) => {
            println!("{table}");
            json
        }
        Err(e) if args.system.is_some() => {
            println!(
                "{} skipped: {e:#} (they read instances named plant, ns and ref{})",
                if args.tracking { "J1-J3" } else { "J1-J10" },
                if args.tracking { ", target" } else { "" }
            );
            serde_json::Value::Null
        }
        Err(e) => return Err(e),
    };
    let realizability =
        crate::engine::metrics::Realizability::of_columns(&cols, "plant", marths_benchmark::FS_HZ);
    match &realizability {
        Some(r) => println!("{}", r.table()),
        None => println!("realizability skipped: the results have no plant.v_1, plant.v_2\n"),
    }
    let summary = serde_json::json!({
        "system": system_path.display().to_string(),
        "controller": label,
        "record": record,
        "scale": scale,
        "uncertain": flag("plant.uncertain"),
        "plant_seed": ran.integer("plant.plant_seed"),
        "noise": flag("plant.noise"),
        "noise_seed": ran.integer("plant.noise_seed"),
        "substeps": spec.substeps,
        "algorithm": if args.jacobi { "jacobi" } else { "gauss-seidel" },
        "points": points,
        "wall_time_s": elapsed,
        "set": args.set,
        "metrics": metrics,
        "realizability": realizability.map(|r| r.to_json()),
        "parameters": ran.json(),
    });
    // Figures, then the results: a run that fails anywhere leaves no results.csv behind.
    // The figures draw the columns the criteria read: skipped with them, else a failure to
    // write one fails the run.
    let figures = if summary["metrics"].is_null() {
        println!("figures skipped: they draw the columns the criteria read");
        Vec::new()
    } else {
        crate::report::plot::write_run_figures(
            &rec,
            if args.tracking { "target" } else { "ns" },
            &args.out,
            label,
        )?
    };
    let csv = args.out.join("results.csv");
    rec.write_csv(&csv)?;
    crate::engine::run::write_atomic(
        &args.out.join("results.units.json"),
        &serde_json::to_string_pretty(&rec.units_json())?,
    )?;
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

//! One run of a system (`marths run`): the request resolved against the system as written, the
//! run, and what ran read back from the FMUs, J1-J10 and realizability, as data; the results
//! folder is written by [`write_results`].

use crate::benchmark::metrics::{CommandLimits, Realizability};
use crate::benchmark::mode::ControllerMode;
use crate::benchmark::run::{Given, RunSpec, apply_spec_given};
use crate::engine::cosim::Algorithm;
use crate::engine::fmu::Value;
use crate::engine::run::Recording;
use crate::engine::ssp::{FmuSource, SystemDescription};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// What `marths run` was asked for: each setting `None` (or false) when not given.
pub struct Request {
    /// The system file (`None`: the shipped benchmark or tracking system).
    pub system: Option<PathBuf>,
    /// The tracking system of Table 1 instead of the benchmark.
    pub tracking: bool,
    /// The controller mode.
    pub controller: Option<ControllerMode>,
    /// The ground motion (built-in name or CSV file).
    pub record: Option<String>,
    /// What a rig's target player plays (`kobe`, `chirp`, a CSV file of targets).
    pub target: Option<String>,
    /// The record's intensity factor.
    pub scale: Option<f64>,
    /// A sampled uncertain plant.
    pub uncertain: bool,
    /// The uncertain plant's seed.
    pub plant_seed: Option<i32>,
    /// The sensor noise's seed.
    pub noise_seed: Option<i32>,
    /// The sensor noise off.
    pub no_noise: bool,
    /// Controller and plant steps per communication step.
    pub substeps: Option<u32>,
    /// Jacobi coupling instead of dependency order.
    pub jacobi: bool,
    /// Stop after this many seconds.
    pub duration: Option<f64>,
    /// `INSTANCE.VARIABLE=VALUE` parameter settings, as given.
    pub set: Vec<String>,
    /// The output folder.
    pub out: PathBuf,
}

impl Request {
    /// The run's settings: the request's, else the benchmark's defaults.
    pub fn spec(&self) -> Result<RunSpec> {
        let defaults = RunSpec::default();
        Ok(RunSpec {
            controller: self.controller.unwrap_or(defaults.controller),
            // The tracking system is the paper's Table 1 set-up, on Kobe (as tracking.ssp is).
            record: self.record.clone().unwrap_or_else(|| {
                if self.tracking {
                    "kobe".into()
                } else {
                    defaults.record.clone()
                }
            }),
            scale: self.scale.unwrap_or(defaults.scale),
            uncertain: self.uncertain,
            plant_seed: self.plant_seed.unwrap_or(defaults.plant_seed),
            noise: !self.no_noise,
            noise_seed: self.noise_seed.unwrap_or(defaults.noise_seed),
            substeps: self.substeps.unwrap_or(defaults.substeps),
            algorithm: if self.jacobi {
                Algorithm::Jacobi
            } else {
                Algorithm::GaussSeidel
            },
            duration: self.duration,
            overrides: self
                .set
                .iter()
                .map(|s| parse_set(s))
                .collect::<Result<_>>()?,
        })
    }

    /// The settings applied: all of them to the shipped system, to a system of the user's own
    /// only those given.
    pub fn given(&self) -> Given {
        if self.system.is_some() {
            Given {
                controller: self.controller.is_some(),
                record: self.record.is_some(),
                scale: self.scale.is_some(),
                uncertain: self.uncertain,
                plant_seed: self.plant_seed.is_some(),
                noise: self.no_noise,
                noise_seed: self.noise_seed.is_some(),
                substeps: self.substeps.is_some(),
            }
        } else {
            Given::ALL
        }
    }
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
pub struct WhatRan<'a> {
    /// `(instance.variable, value)` of every parameter after initialisation.
    pub parameters: &'a [(String, Value)],
}

impl WhatRan<'_> {
    /// The value of `instance.variable`, if the run has it.
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.parameters
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v)
    }

    /// An Integer parameter's value.
    pub fn integer(&self, name: &str) -> Option<i32> {
        match self.get(name)? {
            Value::Integer(v) => Some(*v),
            _ => None,
        }
    }

    /// The controller's label from its `mode` (and extrapolation), if there is a controller.
    pub fn controller(&self) -> Option<&'static str> {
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

    /// The first structure's record and scale (`ns`, else `target`, else `ref`), or what a rig's
    /// target player plays (its `signal`, with `ground_motion_scale` for a record, else
    /// `target_scale`).
    pub fn record(&self) -> Option<(String, f64)> {
        if let Some(Value::String(signal)) = self.get("target.signal") {
            let scale_name = if marths_benchmark::Record::builtin(signal).is_some() {
                "target.ground_motion_scale"
            } else {
                "target.target_scale"
            };
            let scale = match self.get(scale_name) {
                Some(Value::Real(x)) => *x,
                _ => f64::NAN,
            };
            return Some((signal.clone(), scale));
        }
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

    /// Every parameter as a JSON object.
    pub fn json(&self) -> serde_json::Value {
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
pub fn ignored_by_mode(mode: i32, name: &str) -> bool {
    let shaping = name.starts_with("w1_")
        || name.starts_with("w2_")
        || name == "gamma_factor"
        || name == "delay_band";
    let extrapolation = name.starts_with("pe_");
    let lqg = name.starts_with("lqg_");
    let design_plant = name.starts_with("plant_");
    // The start-up fade acts on the feedback laws' reference; open loop passes the target through.
    let feedback = name == "startup_time";
    match mode {
        0 => shaping || extrapolation || lqg || design_plant || feedback,
        1 => extrapolation || lqg,
        2 => lqg,
        3 => shaping || extrapolation,
        _ => false,
    }
}

/// The parameter `name` of the system's first structure (`ns`, `target` or `ref`, in document
/// order) that has it.
pub fn structure_parameter<'a>(desc: &'a SystemDescription, name: &str) -> Option<&'a Value> {
    desc.components
        .iter()
        .filter(|c| matches!(c.name.as_str(), "ns" | "target" | "ref"))
        .find_map(|c| c.parameters.iter().find(|(n, _)| n == name).map(|(_, v)| v))
}

/// A ground motion's duration, peak and the scale applied to it.
pub struct RecordInfo {
    /// The record as named in the system.
    pub name: String,
    /// Its last time (s).
    pub end_s: f64,
    /// Its peak absolute acceleration (m/s^2).
    pub pga: f64,
    /// The scale the system applies to it.
    pub scale: f64,
}

/// The system loaded and set up as requested, before any step.
pub struct Loaded {
    /// The system file.
    pub system_path: PathBuf,
    /// The system with the request applied.
    pub desc: SystemDescription,
    /// Where its FMUs are.
    pub source: FmuSource,
    /// The settings.
    pub spec: RunSpec,
    /// The record the system's first structure was given, if any.
    pub record: Option<RecordInfo>,
}

/// Checks the output folder, loads the system and applies the request; `Err` before any step on
/// a folder that cannot be written, a system that does not load, or a tracking run without a
/// target instance.
pub fn load(req: &Request) -> Result<Loaded> {
    let spec = req.spec()?;
    // Fail early on an output folder we cannot write, before minutes of simulation.
    std::fs::create_dir_all(&req.out)
        .with_context(|| format!("cannot create the output folder {}", req.out.display()))?;
    let probe = req.out.join(".marths-write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("the output folder {} is not writable", req.out.display()))?;
    let _ = std::fs::remove_file(&probe);
    let system_path = match req.system.clone() {
        Some(p) => p,
        None => shipped_system(if req.tracking {
            "tracking.ssp"
        } else {
            "benchmark.ssp"
        })?,
    };
    let (mut desc, source) = SystemDescription::load(&system_path).with_context(|| {
        "loading the system (build it with `marths package`, or pass --system)".to_string()
    })?;
    apply_spec_given(&mut desc, &spec, &req.given());
    if let Some(signal) = &req.target {
        set_target_signal(&mut desc, signal, &system_path)?;
    }
    if req.tracking && !desc.components.iter().any(|c| c.name == "target") {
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
    let record = match structure_parameter(&desc, "ground_motion") {
        Some(Value::String(r)) => Some(record_info(r, &desc)?),
        _ => None,
    };
    Ok(Loaded {
        system_path,
        desc,
        source,
        spec,
        record,
    })
}

/// Sets what the target player of a rig's tracking system plays (its `signal` parameter), and
/// the system's stop time to that signal's end: a built-in record's, the chirp's, or a CSV
/// file's last time.
fn set_target_signal(desc: &mut SystemDescription, signal: &str, system: &Path) -> Result<()> {
    let Some(target) = desc
        .components
        .iter_mut()
        .find(|c| c.name == "target" && c.parameters.iter().any(|(n, _)| n == "signal"))
    else {
        bail!(
            "--target {signal}: {} has no rig target player (an instance 'target' with a 'signal' parameter, as `marths design --plant RIG.toml --out DIR` writes in DIR/tracking.ssp); the benchmark's tracking system takes --record",
            system.display()
        );
    };
    let (value, end) = match signal {
        "chirp" => {
            let duration = target
                .parameters
                .iter()
                .find_map(|(n, v)| match (n.as_str(), v) {
                    ("chirp_duration", Value::Real(d)) => Some(*d),
                    _ => None,
                })
                .unwrap_or(marths_structure_model::rig_target::DEFAULT_CHIRP_DURATION_S);
            (signal.to_string(), duration)
        }
        _ => match marths_benchmark::Record::builtin(signal) {
            Some(r) => (signal.to_string(), r.end_time_s()),
            None => {
                let path = Path::new(signal);
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("--target {signal}: cannot read the target file"))?;
                let end = text
                    .lines()
                    .rev()
                    .find_map(|l| l.split(',').next()?.trim().parse::<f64>().ok())
                    .with_context(|| {
                        format!("--target {signal}: no line starts with a time (time_s,x_1,...)")
                    })?;
                let absolute = path
                    .canonicalize()
                    .with_context(|| format!("--target {signal}"))?;
                (absolute.display().to_string(), end)
            }
        },
    };
    match target.parameters.iter().position(|(n, _)| n == "signal") {
        Some(i) => target.parameters[i].1 = Value::String(value),
        None => target
            .parameters
            .push(("signal".into(), Value::String(value))),
    }
    desc.stop_time = Some(desc.start_time + end);
    Ok(())
}

fn record_info(record: &str, desc: &SystemDescription) -> Result<RecordInfo> {
    let r = marths_benchmark::Record::resolve(record)
        .with_context(|| format!("ground motion '{record}'"))?;
    let scale = match structure_parameter(desc, "ground_motion_scale") {
        Some(Value::Real(s)) => *s,
        _ => marths_benchmark::DEFAULT_INTENSITY,
    };
    Ok(RecordInfo {
        name: record.to_string(),
        end_s: r.end_time_s(),
        pga: r.pga(),
        scale,
    })
}

/// The number of communication points of the run: the record's length (or the system's stop
/// time), cut to the requested duration; `Err` when that leaves fewer than the 3 J1-J10 need.
pub fn points(loaded: &Loaded) -> Result<usize> {
    let dt = loaded.desc.step_size.unwrap_or(marths_benchmark::DT_S);
    let (desc, spec) = (&loaded.desc, &loaded.spec);
    let mut points = match (&loaded.record, desc.stop_time) {
        (Some(r), _) => crate::benchmark::run::record_points(&r.name, dt)?,
        (None, Some(stop)) => ((stop - desc.start_time) / dt).round() as usize + 1,
        (None, None) if spec.duration.is_some() => usize::MAX,
        (None, None) => bail!(
            "{}: no structure with a ground_motion and no stop time: give --duration",
            loaded.system_path.display()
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
    Ok(points)
}

/// A finished run and what it reports.
pub struct Ran {
    /// Every output at every point, and the parameters after initialisation.
    pub rec: Recording,
    /// Communication points run.
    pub points: usize,
    /// Wall time of the run (s).
    pub elapsed_s: f64,
    /// The controller's label (or `"no controller"`).
    pub label: &'static str,
    /// The first structure's record and scale.
    pub record: String,
    /// The scale applied to it.
    pub scale: f64,
    /// `plant.uncertain`, `plant.noise`, if the system has a plant.
    pub uncertain: Option<bool>,
    /// `plant.noise`.
    pub noise: Option<bool>,
    /// `plant.plant_seed`.
    pub plant_seed: Option<i32>,
    /// `plant.noise_seed`.
    pub noise_seed: Option<i32>,
    /// `plant.estimator`.
    pub estimator: Option<i32>,
    /// The controller's sample time when it is not the communication step (s).
    pub controller_rate_hz: Option<f64>,
    /// `(instance.variable, value read back)` of every `--set`.
    pub set: Vec<(String, String)>,
    /// `(variable, mode)` of the `--set`s of the controller that its mode ignores.
    pub ignored: Vec<(String, i32)>,
}

/// Runs the loaded system for `points` points (`progress` gets the point reached).
pub fn run(loaded: &Loaded, points: usize, progress: impl FnMut(usize)) -> Result<Ran> {
    let dt = marths_benchmark::DT_S;
    let opts = crate::benchmark::run::system_options(&loaded.spec);
    let started = std::time::Instant::now();
    let rec = crate::engine::run::run_system(&loaded.desc, &loaded.source, &opts, points, progress)
        .with_context(|| format!("system {}", loaded.system_path.display()))?;
    let elapsed_s = started.elapsed().as_secs_f64();
    let ran = WhatRan {
        parameters: &rec.parameters,
    };
    let label = ran.controller().unwrap_or("no controller");
    let (record, scale) = ran.record().unwrap_or(("no record".into(), f64::NAN));
    let flag = |name: &str| match ran.get(name) {
        Some(Value::Boolean(b)) => Some(*b),
        _ => None,
    };
    let controller_rate_hz = match ran.get("controller.sample_time") {
        Some(Value::Real(h)) if (h - dt).abs() > 1e-15 => Some((1.0 / h).round()),
        _ => None,
    };
    let overrides = &loaded.spec.overrides;
    let set = overrides
        .iter()
        .map(|(i, n, _)| {
            let key = format!("{i}.{n}");
            let value = ran
                .get(&key)
                .map_or_else(|| "?".to_string(), |v| v.to_string());
            (key, value)
        })
        .collect();
    let ignored = match ran.integer("controller.mode") {
        Some(mode) => overrides
            .iter()
            .filter(|(i, n, _)| i == "controller" && ignored_by_mode(mode, n))
            .map(|(_, n, _)| (n.clone(), mode))
            .collect(),
        None => Vec::new(),
    };
    Ok(Ran {
        points,
        elapsed_s,
        label,
        record,
        scale,
        uncertain: flag("plant.uncertain"),
        noise: flag("plant.noise"),
        plant_seed: ran.integer("plant.plant_seed"),
        noise_seed: ran.integer("plant.noise_seed"),
        estimator: ran.integer("plant.estimator"),
        controller_rate_hz,
        set,
        ignored,
        rec,
    })
}

/// The evaluation of a run: J1-J10 (or J1-J3 for tracking) and realizability.
pub struct Evaluation {
    /// The criteria's table and JSON, or why they were skipped (a system of the user's own
    /// without the instances they read).
    pub metrics: std::result::Result<(String, serde_json::Value), String>,
    /// Realizability, if the results have the plant's voltages.
    pub realizability: Option<Realizability>,
    /// The commands against a rig's command limits, if the plant reports them.
    pub command_limits: Option<CommandLimits>,
}

/// J1-J10 (J1-J3 with `tracking`) and realizability of a run; `Err` when the criteria fail on the
/// shipped system (a system of the user's own gets the criteria its columns allow).
pub fn evaluate(req: &Request, rec: &Recording) -> Result<Evaluation> {
    let cols = rec.columns();
    let fs = sample_rate(rec);
    let metrics = if req.tracking {
        crate::benchmark::metrics::tracking_metrics(&cols, "target", "plant", fs)
            .map(|t| (t.table(), t.to_json()))
    } else {
        crate::benchmark::metrics::signals_from_columns(&cols, "plant", "ns", "ref", fs)
            .and_then(|s| crate::benchmark::metrics::Metrics::compute(&s))
            .map(|m| (m.table(), m.to_json()))
    };
    let metrics = match metrics {
        Ok(m) => Ok(m),
        Err(e) if req.system.is_some() => Err(format!("{e:#}")),
        Err(e) => return Err(e),
    };
    let reals: Vec<(String, f64)> = rec
        .parameters
        .iter()
        .filter_map(|(k, v)| match v {
            Value::Real(x) => Some((k.clone(), *x)),
            _ => None,
        })
        .collect();
    Ok(Evaluation {
        metrics,
        realizability: Realizability::of_columns(&cols, "plant", fs),
        command_limits: CommandLimits::of_run(&cols, &reals, "controller", "plant", fs),
    })
}

/// The recording's sample rate (Hz): the benchmark's 1024 Hz, or the rate of a system of another
/// step (a rig's).
fn sample_rate(rec: &Recording) -> f64 {
    let fs = marths_benchmark::FS_HZ;
    match rec.time.as_slice() {
        [t0, t1, ..] if ((t1 - t0) * fs - 1.0).abs() > 1e-9 => 1.0 / (t1 - t0),
        _ => fs,
    }
}

/// `metrics.json` of a run.
pub fn summary_json(
    req: &Request,
    loaded: &Loaded,
    ran: &Ran,
    ev: &Evaluation,
) -> serde_json::Value {
    serde_json::json!({
        "system": loaded.system_path.display().to_string(),
        "controller": ran.label,
        "record": ran.record,
        "scale": ran.scale,
        "uncertain": ran.uncertain,
        "plant_seed": ran.plant_seed,
        "noise": ran.noise,
        "noise_seed": ran.noise_seed,
        "substeps": loaded.spec.substeps,
        "algorithm": if req.jacobi { "jacobi" } else { "gauss-seidel" },
        "points": ran.points,
        "wall_time_s": ran.elapsed_s,
        "set": req.set,
        "metrics": ev.metrics.as_ref().map_or(serde_json::Value::Null, |(_, j)| j.clone()),
        "realizability": ev.realizability.as_ref().map(|r| r.to_json()),
        "command_limits": ev.command_limits.as_ref().map(|r| r.to_json()),
        "parameters": WhatRan { parameters: &ran.rec.parameters }.json(),
    })
}

/// Writes the results into `out`: `results.csv`, `results.units.json` and `metrics.json`
/// (`summary`). Returns the paths of the CSV and of `metrics.json`.
pub fn write_results(
    out: &Path,
    rec: &Recording,
    summary: &serde_json::Value,
) -> Result<(PathBuf, PathBuf)> {
    let csv = out.join("results.csv");
    rec.write_csv(&csv)?;
    crate::engine::run::write_atomic(
        &out.join("results.units.json"),
        &serde_json::to_string_pretty(&rec.units_json())?,
    )?;
    let json = out.join("metrics.json");
    crate::engine::run::write_atomic(&json, &serde_json::to_string_pretty(summary)?)?;
    Ok((csv, json))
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

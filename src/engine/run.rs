//! One virtual RTHS run of a system: build, step to the end of the record, record every output,
//! write the results (CSV, metrics JSON) atomically.

use crate::engine::cosim::{Algorithm, System, SystemOptions};
use crate::engine::metrics::{Metrics, signals_from_columns};
use crate::engine::ssp::{FmuSource, SystemDescription};
use anyhow::{Context, Result, bail};
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

/// Controller modes (the controller FMU's `mode`, see [`ControllerMode::fmi_value`]):
///
/// * `OpenLoop` (`mode` = 0): the command is the target itself, u = x_target, without feedback;
/// * `Hinf` (1): H-infinity loop shaping alone, without extrapolation;
/// * `Rchp` (2): RCHP, H-infinity loop shaping with polynomial extrapolation of the targets (the
///   controller's default: the quadratic least-squares fitted to the last 12 targets);
/// * `RchpLagrange` (2 with `pe_order` = 3, `pe_window` = 0): RCHP exactly as the paper's eq. 17,
///   the cubic Lagrange polynomial through the last 4 targets (its command is not realizable under
///   one-step coupling: docs/realizability.md);
/// * `Lqg` (3): the reconstructed LQG tracker, the benchmark's baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[expect(
    missing_docs,
    reason = "clap turns a variant's doc comment into `--help` text (and the whole `marths run \
              --help` page into its long layout); the modes are documented above instead"
)]
pub enum ControllerMode {
    OpenLoop,
    Hinf,
    Rchp,
    RchpLagrange,
    Lqg,
}

impl ControllerMode {
    /// The value of the controller FMU's Integer parameter `mode` that selects this mode.
    pub fn fmi_value(self) -> i32 {
        match self {
            ControllerMode::OpenLoop => 0,
            ControllerMode::Hinf => 1,
            ControllerMode::Rchp | ControllerMode::RchpLagrange => 2,
            ControllerMode::Lqg => 3,
        }
    }
    /// The name reports and tables give the mode (`"RCHP"`, `"H-infinity"`, ...).
    pub fn label(self) -> &'static str {
        match self {
            ControllerMode::OpenLoop => "open loop",
            ControllerMode::Hinf => "H-infinity",
            ControllerMode::Rchp => "RCHP",
            ControllerMode::RchpLagrange => "RCHP-Lagrange",
            ControllerMode::Lqg => "LQG",
        }
    }
}

/// Everything that defines one run.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The controller mode, set as the controller FMU's `mode`.
    pub controller: ControllerMode,
    /// Ground motion: "el-centro", "kobe", "morgan-hill" or a CSV path.
    pub record: String,
    /// Intensity factor applied to the ground-motion record (dimensionless; the benchmark's 0.4,
    /// not a PGA in g), set as `ground_motion_scale` of `ns`, `ref` and `target`.
    pub scale: f64,
    /// Simulate a sampled uncertain plant (the plant FMU's `uncertain`) instead of the nominal one.
    pub uncertain: bool,
    /// Seed of the sampled plant (the plant FMU's `plant_seed`).
    pub plant_seed: i32,
    /// Sensor noise on (the plant FMU's `noise`).
    pub noise: bool,
    /// Seed of the sensor noise (the plant FMU's `noise_seed`; the benchmark's nominal run uses
    /// 123).
    pub noise_seed: i32,
    /// Controller and plant steps per 1/1024 s (1: the digital controller at 1024 Hz; 16: the
    /// paper's continuous-time loop, approximated).
    pub substeps: u32,
    /// How the instances are coupled at each communication point.
    pub algorithm: Algorithm,
    /// Stop time (s); `None`: the record's end.
    pub duration: Option<f64>,
    /// Extra `instance.variable=value` settings.
    pub overrides: Vec<(String, String, String)>,
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            controller: ControllerMode::Rchp,
            record: "el-centro".into(),
            scale: 0.4,
            uncertain: false,
            plant_seed: 1,
            noise: true,
            noise_seed: 123,
            substeps: 1,
            algorithm: Algorithm::GaussSeidel,
            duration: None,
            overrides: Vec::new(),
        }
    }
}

/// The recorded outputs of a run, sampled at every macro point.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Column names, `instance.variable` for every Real output, in recording order.
    pub names: Vec<String>,
    /// The time of each recorded communication point (s), from the start time in steps of the
    /// system's step size.
    pub time: Vec<f64>,
    /// Row-major: `data[k * names.len() + j]`.
    pub data: Vec<f64>,
    /// The unit of each column of `names` (`""` where the FMU declares none).
    pub units: Vec<String>,
    /// Every instance's parameters and calculated parameters after initialisation
    /// (`instance.variable`, value): what ran, read back from the FMUs.
    pub parameters: Vec<(String, crate::engine::fmu::Value)>,
}

impl Recording {
    /// The recorded values of the column `name` (one per entry of `time`), if it was recorded.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.names.iter().position(|n| n == name)?;
        let w = self.names.len();
        Some(
            self.time
                .iter()
                .enumerate()
                .map(|(k, _)| self.data[k * w + j])
                .collect(),
        )
    }

    /// Every column by name (copies; for [`signals_from_columns`]).
    pub fn columns(&self) -> HashMap<String, Vec<f64>> {
        self.names
            .iter()
            .filter_map(|n| self.column(n).map(|c| (n.clone(), c)))
            .collect()
    }

    /// `{"time": "s", "<instance.variable>": "<unit>", ...}`: the units of [`write_csv`]'s
    /// columns, for the `results.units.json` beside it (a units row would not be readable by CSV
    /// readers such as `fmpy.util.read_csv`).
    ///
    /// [`write_csv`]: Self::write_csv
    pub fn units_json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        m.insert("time".into(), serde_json::json!("s"));
        for (n, u) in self.names.iter().zip(&self.units) {
            m.insert(n.clone(), serde_json::json!(u));
        }
        serde_json::Value::Object(m)
    }

    /// Writes `time,<names>` CSV atomically (a partial file never carries the final name, and is
    /// removed when writing fails).
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let tmp = partial_path(path);
        let r = self.write_csv_to(&tmp).and_then(|_| {
            std::fs::rename(&tmp, path)
                .with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))
        });
        if r.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        r
    }

    fn write_csv_to(&self, tmp: &Path) -> Result<()> {
        {
            let file = std::fs::File::create(tmp)
                .with_context(|| format!("cannot create {}", tmp.display()))?;
            let mut w = std::io::BufWriter::new(file);
            write!(w, "time")?;
            for n in &self.names {
                write!(w, ",{n}")?;
            }
            writeln!(w)?;
            let cols = self.names.len();
            for (k, t) in self.time.iter().enumerate() {
                write!(w, "{t:?}")?;
                for v in &self.data[k * cols..(k + 1) * cols] {
                    write!(w, ",{v:?}")?;
                }
                writeln!(w)?;
            }
            w.flush()
                .with_context(|| format!("writing {}", tmp.display()))?;
        }
        Ok(())
    }
}

fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

/// Writes text atomically (no partial file is left behind on failure).
pub fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = partial_path(path);
    let r = std::fs::write(&tmp, text)
        .with_context(|| format!("cannot write {}", tmp.display()))
        .and_then(|_| {
            std::fs::rename(&tmp, path)
                .with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))
        });
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

/// Number of macro points of a record run: 0 ..= round(t_end / dt) (the benchmark's count).
pub fn record_points(record: &str, dt: f64) -> Result<usize> {
    let r = marths_benchmark::Record::resolve(record)
        .with_context(|| format!("ground motion '{record}'"))?;
    Ok(r.n_samples(dt))
}

/// Which of a [`RunSpec`]'s settings [`apply_spec_given`] writes into a system: all of them for
/// the shipped system, only those the user gave for a system of the user's own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Given {
    /// `controller` (mode, and the extrapolation of `RchpLagrange`).
    pub controller: bool,
    /// `record`.
    pub record: bool,
    /// `scale`.
    pub scale: bool,
    /// `uncertain`.
    pub uncertain: bool,
    /// `plant_seed`.
    pub plant_seed: bool,
    /// `noise`.
    pub noise: bool,
    /// `noise_seed`.
    pub noise_seed: bool,
    /// `substeps` (the controller's sample times).
    pub substeps: bool,
}

impl Given {
    /// Every setting.
    pub const ALL: Given = Given {
        controller: true,
        record: true,
        scale: true,
        uncertain: true,
        plant_seed: true,
        noise: true,
        noise_seed: true,
        substeps: true,
    };
}

/// Applies a run's settings to a system description, by component name: structures "ns", "ref"
/// and "target" get the record and scale, "plant" the plant and noise settings, "controller" the
/// mode and (multi-rate) sample times. Components with other names are left as they are.
pub fn apply_spec(sys: &mut SystemDescription, spec: &RunSpec) {
    apply_spec_given(sys, spec, &Given::ALL);
}

/// [`apply_spec`] for the settings in `given` only: the others keep the system's own values.
pub fn apply_spec_given(sys: &mut SystemDescription, spec: &RunSpec, given: &Given) {
    use crate::engine::fmu::Value;
    for c in &mut sys.components {
        let set = |c: &mut crate::engine::ssp::Component, on: bool, name: &str, v: Value| {
            if !on {
                return;
            }
            match c.parameters.iter().position(|(n, _)| n == name) {
                Some(i) => {
                    c.parameters[i].1 = v;
                    if let Some(o) = c.parameter_origins.get_mut(i) {
                        *o = "the command line".into();
                    }
                }
                None => c.parameters.push((name.to_string(), v)),
            }
        };
        let g = given;
        match c.name.as_str() {
            "ns" | "ref" | "target" => {
                set(
                    c,
                    g.record,
                    "ground_motion",
                    Value::String(spec.record.clone()),
                );
                set(c, g.scale, "ground_motion_scale", Value::Real(spec.scale));
            }
            "plant" => {
                set(c, g.uncertain, "uncertain", Value::Boolean(spec.uncertain));
                set(
                    c,
                    g.plant_seed,
                    "plant_seed",
                    Value::Integer(spec.plant_seed),
                );
                set(c, g.noise, "noise", Value::Boolean(spec.noise));
                set(
                    c,
                    g.noise_seed,
                    "noise_seed",
                    Value::Integer(spec.noise_seed),
                );
            }
            "controller" => {
                let mode = Value::Integer(spec.controller.fmi_value());
                set(c, g.controller, "mode", mode);
                if spec.controller == ControllerMode::RchpLagrange {
                    set(c, g.controller, "pe_order", Value::Integer(3));
                    set(c, g.controller, "pe_window", Value::Integer(0));
                }
                if g.substeps && spec.substeps > 1 {
                    set(
                        c,
                        true,
                        "sample_time",
                        Value::Real(marths_benchmark::DT_S / spec.substeps as f64),
                    );
                    set(
                        c,
                        true,
                        "target_sample_time",
                        Value::Real(marths_benchmark::DT_S),
                    );
                }
            }
            _ => {}
        }
    }
}

/// The shipped benchmark (or tracking) system with a run's settings applied.
pub fn benchmark_description(spec: &RunSpec, tracking: bool) -> SystemDescription {
    let mut sys = if tracking {
        crate::engine::ssp::tracking_system(&spec.record)
    } else {
        crate::engine::ssp::benchmark_system(&spec.record)
    };
    apply_spec(&mut sys, spec);
    sys
}

/// Runs a system to `points` macro points, recording every output; `progress` is called with the
/// number of points done.
pub fn run_system(
    desc: &SystemDescription,
    source: &FmuSource,
    opts: &SystemOptions,
    points: usize,
    mut progress: impl FnMut(usize),
) -> Result<Recording> {
    let mut sys = System::build(desc, source, opts)?;
    let parameters = sys.parameters()?;
    let names = sys.output_names();
    let units = sys.output_units();
    let w = names.len();
    let mut time = Vec::with_capacity(points);
    let mut data = Vec::with_capacity(points * w);
    let mut row = Vec::with_capacity(w);
    for k in 0..points {
        if k > 0 {
            sys.step()?;
        }
        time.push(sys.time());
        sys.outputs_into(&mut row);
        if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            bail!(
                "{} became {} at t = {} s: the loop is unstable (stopped there)",
                names[j],
                row[j],
                sys.time()
            );
        }
        data.extend_from_slice(&row);
        if k % 1024 == 0 {
            progress(k);
        }
    }
    progress(points);
    sys.terminate()?;
    Ok(Recording {
        names,
        units,
        time,
        data,
        parameters,
    })
}

/// The options of a run of the benchmark system.
pub fn system_options(spec: &RunSpec) -> SystemOptions {
    let mut substeps = HashMap::new();
    if spec.substeps > 1 {
        substeps.insert("controller".to_string(), spec.substeps);
        substeps.insert("plant".to_string(), spec.substeps);
    }
    SystemOptions {
        dt: marths_benchmark::DT_S,
        algorithm: spec.algorithm,
        substeps,
        overrides: spec.overrides.clone(),
    }
}

/// J1-J10 of a benchmark recording.
pub fn benchmark_metrics(rec: &Recording) -> Result<Metrics> {
    Metrics::compute(&signals_from_columns(
        &rec.columns(),
        "plant",
        "ns",
        "ref",
        marths_benchmark::FS_HZ,
    )?)
}

/// A system split in two: the system without one instance, and that instance alone.
pub struct SplitSystem {
    /// The system without the instance, with the options that concern the remaining instances.
    pub rest: (SystemDescription, SystemOptions),
    /// The instance alone (no connections), with its own overrides and sub-steps.
    pub alone: (SystemDescription, SystemOptions),
}

/// Splits instance `name` off a system when no connection starts or ends at it (its outputs then
/// depend on its own parameters only, as the benchmark's reference structure `ref`): the rest
/// runs without it and the instance can run once for many runs of the rest. Overrides and
/// sub-steps go with their instance. `None` when the instance is absent or connected.
pub fn split_off_instance(
    desc: &SystemDescription,
    opts: &SystemOptions,
    name: &str,
) -> Option<SplitSystem> {
    let i = desc.components.iter().position(|c| c.name == name)?;
    if desc
        .connections
        .iter()
        .any(|c| c.start_element == name || c.end_element == name)
    {
        return None;
    }
    let mut rest = desc.clone();
    let component = rest.components.remove(i);
    let alone = SystemDescription {
        name: format!("{} ({name} alone)", desc.name),
        components: vec![component],
        connections: Vec::new(),
        start_time: desc.start_time,
        stop_time: desc.stop_time,
        step_size: desc.step_size,
    };
    let (mine, others): (Vec<_>, Vec<_>) =
        opts.overrides.iter().cloned().partition(|o| o.0 == name);
    let mut substeps = opts.substeps.clone();
    let own_substeps = substeps.remove(name);
    let rest_opts = SystemOptions {
        overrides: others,
        substeps,
        ..opts.clone()
    };
    let alone_opts = SystemOptions {
        overrides: mine,
        substeps: own_substeps
            .map(|n| HashMap::from([(name.to_string(), n)]))
            .unwrap_or_default(),
        ..opts.clone()
    };
    Some(SplitSystem {
        rest: (rest, rest_opts),
        alone: (alone, alone_opts),
    })
}

/// A recording shared between threads once made (or the error that stopped it).
type SharedRecording = Arc<OnceLock<Result<Arc<Recording>, String>>>;

/// Recordings of an instance run alone, computed once per distinct set-up (description, options
/// and number of points) and shared by every run that needs it, across threads.
#[derive(Default)]
pub struct RecordingCache {
    runs: Mutex<HashMap<String, SharedRecording>>,
    computed: std::sync::atomic::AtomicUsize,
}

impl RecordingCache {
    /// The recording of `desc` run for `points` points: from the cache, or run now (other threads
    /// asking for the same set-up meanwhile wait for this run).
    pub fn get(
        &self,
        desc: &SystemDescription,
        source: &FmuSource,
        opts: &SystemOptions,
        points: usize,
    ) -> Result<Arc<Recording>> {
        let key = format!(
            "{:?}|{:?}|{:?}|{:?}|{:?}|{points}",
            desc.components,
            opts.overrides,
            opts.substeps
                .iter()
                .collect::<std::collections::BTreeMap<_, _>>(),
            opts.algorithm,
            opts.dt
        );
        let slot = self
            .runs
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .entry(key)
            .or_default()
            .clone();
        slot.get_or_init(|| {
            self.computed
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            run_system(desc, source, opts, points, |_| {})
                .map(Arc::new)
                .map_err(|e| format!("{e:#}"))
        })
        .clone()
        .map_err(|e| anyhow::anyhow!("{} alone: {e}", desc.name))
    }

    /// How many runs the cache made.
    pub fn runs_made(&self) -> usize {
        self.computed.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// J1-J10 of a benchmark recording made without the reference structure, with the reference's
/// outputs from its own recording (`ref.*` columns).
pub fn benchmark_metrics_with_reference(rec: &Recording, reference: &Recording) -> Result<Metrics> {
    if rec.time.len() != reference.time.len() {
        bail!(
            "the reference recording has {} points, the run {}",
            reference.time.len(),
            rec.time.len()
        );
    }
    let mut cols = rec.columns();
    cols.extend(reference.columns());
    Metrics::compute(&signals_from_columns(
        &cols,
        "plant",
        "ns",
        "ref",
        marths_benchmark::FS_HZ,
    )?)
}

//! The benchmark's runs: the controller modes, a run's settings ([`RunSpec`]) applied to a system
//! by instance name, the number of points of a record, the options of the benchmark's systems and
//! J1-J10 of their recordings.

use crate::benchmark::metrics::{Metrics, signals_from_columns};
use crate::benchmark::mode::ControllerMode;
use crate::benchmark::systems::{benchmark_system, tracking_system};
use crate::engine::cosim::{Algorithm, SystemOptions};
use crate::engine::run::Recording;
use crate::engine::ssp::SystemDescription;
use anyhow::{Context, Result, bail};
use std::collections::HashMap;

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
            scale: marths_benchmark::DEFAULT_INTENSITY,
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
        tracking_system(&spec.record)
    } else {
        benchmark_system(&spec.record)
    };
    apply_spec(&mut sys, spec);
    sys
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

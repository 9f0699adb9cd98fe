//! The marths_rig_controller FMU: RCHP for the rig file it ships (`resources/rig.toml`,
//! docs/rig-file.md), with one target, measurement and command per actuator.
//!
//! One binary serves every rig: `fmi2Instantiate` reads the rig file from the FMU's resources and
//! builds the variable table for its n actuators ([`Model::table_for`]), so the archive that
//! `marths design --plant RIG.toml --out DIR` writes is this binary, the rig file and the model
//! description of that table. A compiled table per rig would need a Rust toolchain at the user's
//! site and a build per design. The controller is the marths_controller's ([`Controller`]), designed
//! for the rig's nominal plant; the parameters are the same, with one `w1_i_*`, `w2_i_*` and
//! `pe_delay_i` per actuator, the rig file's design choices as their start values, and no
//! `plant_*` parameters (the plant is the rig file's). Held inputs and the start-up fade are as
//! in marths_controller (`fmu.rs`).

use crate::controller::{ControllerOutputs, ControllerParams};
use crate::instance::ControllerState;
use crate::parameters::{self, Parameters};
use marths_benchmark::DEFAULT_STOP_TIME_S;
use marths_fmi2::{
    Context, DefaultExperiment, Model, SampleTime, StateReader, StateWriter, StepError, StepSizes,
    Table, TableCache, Type, Variable, model_info, static_str, store, units,
};
use marths_rig::Rig;
use std::path::Path;
use std::sync::{Arc, LazyLock};

/// The model identifier (and the name of the binary) of every rig's controller FMU.
pub const IDENTIFIER: &str = "marths_rig_controller";

/// The rig file's name in the FMU's resources.
pub const RIG_FILE: &str = marths_rig::RESOURCE_FILE;

/// The table of a rig controller.
pub type RigTable = Table<RigControllerFmu, ControllerOutputs>;

/// The tables built so far in this process, by rig-file text.
static TABLES: TableCache<RigControllerFmu, ControllerOutputs> = TableCache::new();

/// The type-level table ([`Model::table`]): the benchmark's rig ([`Rig::benchmark`]); an instance
/// always takes the rig in its resources.
static EMBEDDED: LazyLock<&'static RigTable> =
    LazyLock::new(|| Box::leak(Box::new(table(&Rig::benchmark()))));

/// The controller table for `text`, the contents of a rig file (`path` names it in errors): read
/// and validated, then built once per distinct text in this process.
pub fn table_of_rig_text(text: &str, path: &Path) -> Result<&'static RigTable, String> {
    TABLES.get_or_build(text, || {
        Ok(table(
            &Rig::from_str(text, path).map_err(|e| e.to_string())?,
        ))
    })
}

/// A Real type with the rig's `unit` where the layer knows it.
fn real_in(unit: &str, start: Option<f64>) -> Type {
    let ty = start.map_or(Type::REAL, Type::real);
    units::known(unit).map_or(ty, |u| ty.unit(u))
}

/// The HTML fragment of the FMU's documentation page: the rig it was designed for.
fn about(rig: &Rig) -> String {
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let n = rig.actuators;
    let limits = rig.command_limit.as_ref().map_or_else(
        || "none given".to_owned(),
        |l| {
            l.iter()
                .map(|v| format!("{v} {}", esc(&rig.units.command)))
                .collect::<Vec<_>>()
                .join(", ")
        },
    );
    format!(
        "<h2>What it models</h2>\n<p>The RCHP actuator controller of Xie et al. (2025), designed for the rig \
         <b>{name}</b>: {desc}. It has {n} actuator(s); its nominal plant (commands in {cu} to measured \
         displacements in {du}, {states} states) is the one in this FMU's <code>resources/{RIG_FILE}</code>, \
         which the design reads at <code>fmi2ExitInitializationMode</code>. Command limits: {limits}.</p>\n\
         <p>The parameters are those of marths_controller (mode 0 open loop, 1 H-infinity loop shaping alone, \
         2 RCHP, 3 LQG; the weights W1_i, W2_i, <code>gamma_factor</code>, the extrapolation), with one set per \
         actuator; their start values are the rig file's design choices (or the default weighting rule of \
         docs/rig-file.md).</p>\n<h2>How to connect it</h2>\n<p>Inputs <code>x_target_i</code> (the targets) \
         and <code>x_meas_i</code> (the measured displacements), outputs <code>u_i</code> (the commands), \
         i = 1..{n}. Every command depends directly on every input.</p>\n",
        name = esc(&rig.name),
        desc = esc(&rig.description),
        cu = esc(&rig.units.command),
        du = esc(&rig.units.displacement),
        states = rig.plant.nstates(),
    )
}

/// The start values of a rig controller's parameters: the rig's design choices.
pub fn rig_params(rig: &Rig) -> ControllerParams {
    let spec = &rig.spec;
    ControllerParams {
        weights: spec.weights.clone(),
        gamma_factor: spec.gamma_factor,
        pe_order: spec.pe_order,
        pe_window: spec.pe_window,
        pe_delay_s: spec.pe_delay.iter().map(|d| d.unwrap_or(0.0)).collect(),
        delay_band_rad_s: spec.delay_band,
        sample_time_s: rig.sample_time,
        target_sample_time_s: if rig.target_sample_time == rig.sample_time {
            0.0
        } else {
            rig.target_sample_time
        },
        ..ControllerParams::for_plant(Arc::new(rig.plant.clone()))
    }
}

/// The variable table of the controller for `rig`.
pub fn table(rig: &Rig) -> RigTable {
    let n = rig.actuators;
    let d = rig_params(rig);
    let du = rig.units.displacement.as_str();
    let cu = rig.units.command.as_str();
    let run = DefaultExperiment::fixed_step(DEFAULT_STOP_TIME_S, rig.sample_time);
    let info = model_info!(IDENTIFIER, StepSizes::Samples, static_str(about(rig)))
        .with_description(static_str(format!(
            "RCHP actuator controller for the rig '{}' ({n} actuators): {}",
            rig.name, rig.description
        )))
        .with_default_experiment(run);
    let mut t = RigTable::new(info);
    parameters::mode(&mut t, &d);
    for i in 0..n {
        let a = i + 1;
        let w1_names = ["b1", "b0", "a0"].map(|k| static_str(format!("w1_{a}_{k}")));
        let w1_descriptions = [
            "W1 = (b1 s + b0)/(s + a0): b1",
            "W1: b0",
            "W1: a0 (> 0: a stable near-integrator)",
        ]
        .map(|text| static_str(format!("actuator {a}: {text}")));
        parameters::w1(&mut t, &d, i, w1_names, w1_descriptions);
        let w2_names = ["c1", "d1"].map(|k| static_str(format!("w2_{a}_{k}")));
        let w2_descriptions = ["W2 = (c1 s + 1)/(d1 s + 1): c1", "W2: d1"]
            .map(|text| static_str(format!("actuator {a}: {text}")));
        parameters::w2(&mut t, &d, i, w2_names, w2_descriptions);
    }
    parameters::gamma_and_order(&mut t, &d);
    parameters::pe_delays(&mut t, &d);
    parameters::timing(&mut t, &d);
    parameters::lqg(&mut t, &d);
    let all: &'static [&'static str] = Box::leak(
        (1..=n)
            .map(|i| static_str(format!("x_target_{i}")))
            .chain((1..=n).map(|i| static_str(format!("x_meas_{i}"))))
            .collect::<Vec<_>>()
            .into_boxed_slice(),
    );
    let meas: &'static [&'static str] = &all[n..];
    let unit_note = |unit: &str| {
        if units::known(unit).is_some() {
            String::new()
        } else {
            format!(" ({unit})")
        }
    };
    for (i, &name) in all[..n].iter().enumerate() {
        t.real(
            Variable::input(name, real_in(du, Some(0.0))).description(static_str(format!(
                "actuator {} target displacement{}",
                i + 1,
                unit_note(du)
            ))),
            move |m| m.0.inputs.x_target[i],
            move |m, v| {
                m.0.inputs.x_target[i] = v;
                m.0.target_set[i] = true;
                Ok(())
            },
        );
    }
    for (i, &name) in meas.iter().enumerate() {
        t.real(
            Variable::input(name, real_in(du, Some(0.0))).description(static_str(format!(
                "actuator {} measured displacement{}",
                i + 1,
                unit_note(du)
            ))),
            move |m| m.0.inputs.x_meas[i],
            move |m, v| store(&mut m.0.inputs.x_meas[i], v),
        );
    }
    for i in 0..n {
        t.output(
            Variable::output(static_str(format!("u_{}", i + 1)), real_in(cu, None))
                .depends_on(all)
                .description(static_str(format!(
                    "actuator {} command{}",
                    i + 1,
                    unit_note(cu)
                ))),
            move |o| o.u[i],
        );
    }
    for i in 0..n {
        t.output(
            Variable::output(static_str(format!("x_hat_{}", i + 1)), real_in(du, None))
                .depends_on(meas)
                .description(static_str(format!(
                    "controller's estimate of actuator {} (Kalman for LQG, the measurement otherwise)",
                    i + 1
                ))),
            move |o| o.x_hat[i],
        );
    }
    for i in 0..n {
        t.real_computed(
            Variable::local(static_str(format!("x_ref_{}", i + 1)), real_in(du, None)).description(
                "the reference the feedback tracks at this sample: the extrapolated target (RCHP), else the target",
            ),
            move |m| Ok(m.0.evaluate()?.reference[i]),
        );
    }
    t.real_computed(
        Variable::calculated_parameter("gamma_min", Type::REAL)
            .description("sqrt(1 + rho(XZ)) of the shaped plant (0 for modes 0 and 3)"),
        |m| Ok(m.0.designed()?.summary().gamma_min),
    )
    .real_computed(
        Variable::calculated_parameter("gamma", Type::REAL)
            .description("gamma of the central controller"),
        |m| Ok(m.0.designed()?.summary().gamma),
    );
    for i in 0..n {
        t.real_computed(
            Variable::calculated_parameter(
                static_str(format!("tau_{}", i + 1)),
                Type::REAL.unit("s"),
            )
            .description(static_str(format!(
                "extrapolation horizon of actuator {}",
                i + 1
            ))),
            move |m| Ok(m.0.designed()?.summary().tau_s[i]),
        );
    }
    for i in 0..n {
        t.real_computed(
            Variable::calculated_parameter(static_str(format!("eta_{}", i + 1)), Type::REAL)
                .description(static_str(format!("tau_{} / target_sample_time", i + 1))),
            move |m| Ok(m.0.designed()?.summary().eta[i]),
        );
    }
    parameters::window_and_startup(&mut t, &d);
    t
}

/// A rig controller FMU instance.
#[derive(Clone)]
pub struct RigControllerFmu(ControllerState);

impl Parameters for RigControllerFmu {
    fn params(&self) -> &ControllerParams {
        &self.0.params
    }

    fn params_mut(&mut self) -> &mut ControllerParams {
        &mut self.0.params
    }
}

impl Model for RigControllerFmu {
    type Outputs = ControllerOutputs;

    fn table() -> &'static RigTable {
        &EMBEDDED
    }

    fn table_for(resources: Option<&Path>) -> Result<&'static RigTable, String> {
        let (text, path) = marths_rig::read_from_resources(resources, IDENTIFIER)?;
        table_of_rig_text(&text, &path)
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        let (text, path) = marths_rig::read_from_resources(ctx.resource_dir(), IDENTIFIER)?;
        let rig = Rig::from_str(&text, &path).map_err(|e| e.to_string())?;
        Ok(Self(ControllerState::new(rig_params(&rig))))
    }

    fn evaluate(&mut self) -> Result<ControllerOutputs, String> {
        self.0.evaluate()
    }

    fn parameters_changed(&mut self) {
        self.0.parameters_changed();
    }

    fn sample_time(&self) -> SampleTime {
        self.0.sample_time()
    }

    fn exit_initialization_mode(&mut self, _ctx: &Context) -> Result<(), String> {
        self.0.designed()?;
        Ok(())
    }

    fn do_step(&mut self, _t: f64, _h: f64, _ctx: &Context) -> Result<(), StepError> {
        self.0.do_step()
    }

    fn serialize(&self, w: &mut StateWriter) {
        self.0.serialize(w);
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        self.0.deserialize(r)
    }
}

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

use crate::controller::{
    Controller, ControllerInputs, ControllerOutputs, ControllerParams, MAX_ACTUATORS, Mode,
};
use marths_benchmark::DEFAULT_STOP_TIME_S;
use marths_control::lqg::LqgWeights;
use marths_fmi2::{
    Context, DefaultExperiment, Model, SampleTime, StateReader, StateWriter, StepError, StepSizes,
    Table, Type, Variable, model_info, store,
};
use marths_rig::Rig;
use std::path::Path;
use std::sync::{Arc, LazyLock, Mutex};

/// The model identifier (and the name of the binary) of every rig's controller FMU.
pub const IDENTIFIER: &str = "marths_rig_controller";

/// The rig file's name in the FMU's resources.
pub const RIG_FILE: &str = "rig.toml";

/// The rig that [`Model::table`] describes (the type-level table, for tools that ask without
/// resources): the benchmark's, `data/rigs/marths.toml`. An instance always takes the rig in its
/// resources.
const EMBEDDED_RIG: &str = include_str!("../../data/rigs/marths.toml");

/// The table of a rig controller.
pub type RigTable = Table<RigControllerFmu, ControllerOutputs>;

/// The tables built so far in this process, by rig-file text: built once, never changed.
static TABLES: Mutex<Vec<(String, &'static RigTable)>> = Mutex::new(Vec::new());

static EMBEDDED: LazyLock<&'static RigTable> = LazyLock::new(|| {
    let rig = Rig::from_str(EMBEDDED_RIG, Path::new("data/rigs/marths.toml"))
        .expect("the embedded rig file is valid");
    Box::leak(Box::new(table(&rig)))
});

/// The controller table for `text`, the contents of a rig file (`path` names it in errors): read
/// and validated, then built once per distinct text in this process.
pub fn table_of_rig_text(text: &str, path: &Path) -> Result<&'static RigTable, String> {
    let mut tables = TABLES
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some((_, t)) = tables.iter().find(|(known, _)| known == text) {
        return Ok(t);
    }
    let rig = Rig::from_str(text, path).map_err(|e| e.to_string())?;
    let t: &'static RigTable = Box::leak(Box::new(table(&rig)));
    tables.push((text.to_owned(), t));
    Ok(t)
}

/// A string that lives as long as the process (the table's names, units and descriptions are
/// `'static`; a table is built once per rig).
fn leak(s: String) -> &'static str {
    Box::leak(s.into_boxed_str())
}

/// `unit` if the FMI layer declares it (`marths_fmi2::units::UNITS`), else none (the unit is then
/// named in the description).
fn known_unit(unit: &str) -> Option<&'static str> {
    marths_fmi2::units::UNITS
        .iter()
        .find(|u| u.name == unit)
        .map(|u| u.name)
}

/// A Real type with the rig's `unit` where the layer knows it.
fn real_in(unit: &str, start: Option<f64>) -> Type {
    let ty = start.map_or(Type::REAL, Type::real);
    known_unit(unit).map_or(ty, |u| ty.unit(u))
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
    let info = model_info!(IDENTIFIER, StepSizes::Samples, leak(about(rig)))
        .with_description(leak(format!(
            "RCHP actuator controller for the rig '{}' ({n} actuators): {}",
            rig.name, rig.description
        )))
        .with_default_experiment(run);
    let mut t = RigTable::new(info);
    t.integer(
        Variable::parameter("mode", Type::integer_in(d.mode as i32, 0, 3)).description(
            "control law: 0 open loop (u = x_target), 1 H-infinity loop shaping alone, \
             2 RCHP (loop shaping + polynomial extrapolation), 3 LQG",
        ),
        |m| m.params.mode as i32,
        |m, v| {
            m.params.mode = Mode::from_i32(v).ok_or_else(|| format!("mode = {v}: must be 0..3"))?;
            Ok(())
        },
    );
    for i in 0..n {
        let w1 = d.weights.w1[i];
        for (k, (what, desc)) in [
            ("b1", "W1 = (b1 s + b0)/(s + a0): b1"),
            ("b0", "W1: b0"),
            ("a0", "W1: a0 (> 0: a stable near-integrator)"),
        ]
        .into_iter()
        .enumerate()
        {
            t.real(
                Variable::parameter(leak(format!("w1_{}_{what}", i + 1)), Type::real(w1[k]))
                    .description(leak(format!("actuator {}: {desc}", i + 1))),
                move |m| m.params.weights.w1[i][k],
                move |m, v| store(&mut m.params.weights.w1[i][k], v),
            );
        }
        let w2 = d.weights.w2[i];
        for (k, (what, desc)) in [("c1", "W2 = (c1 s + 1)/(d1 s + 1): c1"), ("d1", "W2: d1")]
            .into_iter()
            .enumerate()
        {
            t.real(
                Variable::parameter(
                    leak(format!("w2_{}_{what}", i + 1)),
                    Type::real(w2[k]).unit("s").min(0.0),
                )
                .description(leak(format!("actuator {}: {desc}", i + 1))),
                move |m| m.params.weights.w2[i][k],
                move |m, v| store(&mut m.params.weights.w2[i][k], v),
            );
        }
    }
    t.real(
        Variable::parameter("gamma_factor", Type::real(d.gamma_factor))
            .description("gamma = gamma_factor * gamma_min (> 1)"),
        |m| m.params.gamma_factor,
        |m, v| {
            if v <= 1.0 {
                let v = marths_fmi2::readable(v);
                return Err(format!(
                    "gamma_factor = {v}: must be > 1 (at gamma = gamma_min the central controller does not exist)"
                ));
            }
            store(&mut m.params.gamma_factor, v)
        },
    )
    .integer(
        Variable::parameter("pe_order", Type::integer_in(d.pe_order as i32, 0, 8))
            .description("order of the polynomial extrapolation (0: off; up to 8)"),
        |m| m.params.pe_order as i32,
        |m, v| store(&mut m.params.pe_order, v as usize),
    )
    .integer(
        Variable::parameter(
            "pe_window",
            Type::integer_in(
                d.pe_window as i32,
                0,
                marths_control::rchp::MAX_PE_WINDOW as i32,
            ),
        )
        .description(
            "target samples the extrapolating polynomial is least-squares fitted to (0 up to pe_order + 1: the Lagrange polynomial)",
        ),
        |m| m.params.pe_window as i32,
        |m, v| store(&mut m.params.pe_window, v as usize),
    );
    for i in 0..n {
        t.real(
            Variable::parameter(
                leak(format!("pe_delay_{}", i + 1)),
                Type::real(d.pe_delay_s[i]).unit("s").min(0.0),
            )
            .description(leak(format!(
                "extrapolation horizon of actuator {} (0: the designed loop's delay tau_{})",
                i + 1,
                i + 1
            ))),
            move |m| m.params.pe_delay_s[i],
            move |m, v| store(&mut m.params.pe_delay_s[i], v),
        );
    }
    t.real(
        Variable::parameter(
            "delay_band",
            Type::real(d.delay_band_rad_s).unit("rad/s").min(0.0),
        )
        .description("band over which tau_i = mean of -phase(T_ii)/w is taken"),
        |m| m.params.delay_band_rad_s,
        |m, v| store(&mut m.params.delay_band_rad_s, v),
    )
    .real(
        Variable::parameter(
            "sample_time",
            Type::real(d.sample_time_s).unit("s").min(0.0),
        )
        .description("the controller's sample time: every doStep is a whole number of samples"),
        |m| m.params.sample_time_s,
        |m, v| {
            if v <= 0.0 {
                let v = marths_fmi2::readable(v);
                return Err(format!("sample_time = {v} s must be > 0"));
            }
            store(&mut m.params.sample_time_s, v)
        },
    )
    .real(
        Variable::parameter(
            "target_sample_time",
            Type::real(d.target_sample_time_s).unit("s").min(0.0),
        )
        .description("period of the target samples the extrapolation works on (0: sample_time)"),
        |m| m.params.target_sample_time_s,
        |m, v| store(&mut m.params.target_sample_time_s, v),
    )
    .real(
        Variable::parameter(
            "startup_time",
            Type::real(d.startup_s).unit("s").min(0.0).max(60.0),
        )
        .description(
            "the feedback laws' reference fades in from zero over this time at the start (raised cosine; 0: none)",
        ),
        |m| m.params.startup_s,
        |m, v| store(&mut m.params.startup_s, v),
    );
    type Get = fn(&LqgWeights) -> f64;
    type Field = fn(&mut LqgWeights) -> &mut f64;
    let lqg: [(&str, &str, Get, Field); 6] = [
        (
            "lqg_q_integral",
            "LQG weight on the integrated tracking error",
            |w| w.q_integral,
            |w| &mut w.q_integral,
        ),
        (
            "lqg_q_output",
            "LQG weight on the measured displacement",
            |w| w.q_output,
            |w| &mut w.q_output,
        ),
        (
            "lqg_r_input",
            "LQG weight on the command",
            |w| w.r_input,
            |w| &mut w.r_input,
        ),
        (
            "lqg_w_process",
            "LQG Kalman filter: process-noise variance on the command per sample",
            |w| w.w_process,
            |w| &mut w.w_process,
        ),
        (
            "lqg_v_measurement",
            "LQG Kalman filter: measurement-noise variance",
            |w| w.v_measurement,
            |w| &mut w.v_measurement,
        ),
        (
            "lqg_feedforward",
            "LQG: fraction (0..1) of the static reference feedforward",
            |w| w.feedforward,
            |w| &mut w.feedforward,
        ),
    ];
    for (name, desc, get, field) in lqg {
        let ty = Type::real(get(&d.lqg)).min(0.0);
        let ty = if name == "lqg_feedforward" {
            ty.max(1.0)
        } else {
            ty
        };
        t.real(
            Variable::parameter(name, ty).description(desc),
            move |m| get(&m.params.lqg),
            move |m, v| store(field(&mut m.params.lqg), v),
        );
    }
    let all: &'static [&'static str] = Box::leak(
        (1..=n)
            .map(|i| leak(format!("x_target_{i}")))
            .chain((1..=n).map(|i| leak(format!("x_meas_{i}"))))
            .collect::<Vec<_>>()
            .into_boxed_slice(),
    );
    let meas: &'static [&'static str] = &all[n..];
    let unit_note = |unit: &str| {
        if known_unit(unit).is_some() {
            String::new()
        } else {
            format!(" ({unit})")
        }
    };
    for (i, &name) in all[..n].iter().enumerate() {
        t.real(
            Variable::input(name, real_in(du, Some(0.0))).description(leak(format!(
                "actuator {} target displacement{}",
                i + 1,
                unit_note(du)
            ))),
            move |m| m.inputs.x_target[i],
            move |m, v| {
                m.inputs.x_target[i] = v;
                m.target_set[i] = true;
                Ok(())
            },
        );
    }
    for (i, &name) in meas.iter().enumerate() {
        t.real(
            Variable::input(name, real_in(du, Some(0.0))).description(leak(format!(
                "actuator {} measured displacement{}",
                i + 1,
                unit_note(du)
            ))),
            move |m| m.inputs.x_meas[i],
            move |m, v| store(&mut m.inputs.x_meas[i], v),
        );
    }
    for i in 0..n {
        t.output(
            Variable::output(leak(format!("u_{}", i + 1)), real_in(cu, None))
                .depends_on(all)
                .description(leak(format!("actuator {} command{}", i + 1, unit_note(cu)))),
            move |o| o.u[i],
        );
    }
    for i in 0..n {
        t.output(
            Variable::output(leak(format!("x_hat_{}", i + 1)), real_in(du, None))
                .depends_on(meas)
                .description(leak(format!(
                    "controller's estimate of actuator {} (Kalman for LQG, the measurement otherwise)",
                    i + 1
                ))),
            move |o| o.x_hat[i],
        );
    }
    for i in 0..n {
        t.real_computed(
            Variable::local(leak(format!("x_ref_{}", i + 1)), real_in(du, None)).description(
                "the reference the feedback tracks at this sample: the extrapolated target (RCHP), else the target",
            ),
            move |m| Ok(m.evaluate()?.reference[i]),
        );
    }
    t.real_computed(
        Variable::calculated_parameter("gamma_min", Type::REAL)
            .description("sqrt(1 + rho(XZ)) of the shaped plant (0 for modes 0 and 3)"),
        |m| Ok(m.designed()?.summary().gamma_min),
    )
    .real_computed(
        Variable::calculated_parameter("gamma", Type::REAL)
            .description("gamma of the central controller"),
        |m| Ok(m.designed()?.summary().gamma),
    );
    for i in 0..n {
        t.real_computed(
            Variable::calculated_parameter(leak(format!("tau_{}", i + 1)), Type::REAL.unit("s"))
                .description(leak(format!("extrapolation horizon of actuator {}", i + 1))),
            move |m| Ok(m.designed()?.summary().tau_s[i]),
        );
    }
    for i in 0..n {
        t.real_computed(
            Variable::calculated_parameter(leak(format!("eta_{}", i + 1)), Type::REAL)
                .description(leak(format!("tau_{} / target_sample_time", i + 1))),
            move |m| Ok(m.designed()?.summary().eta[i]),
        );
    }
    t
}

/// A rig controller FMU instance.
#[derive(Clone)]
pub struct RigControllerFmu {
    params: ControllerParams,
    inputs: ControllerInputs,
    /// Whether `x_target_i` was set since the last `fmi2DoStep` (else it is held).
    target_set: [bool; MAX_ACTUATORS],
    controller: Option<Controller>,
    /// The number of actuators.
    n: usize,
}

impl RigControllerFmu {
    /// The designed controller, designing it now from the current parameters if needed.
    fn designed(&mut self) -> Result<&mut Controller, String> {
        if self.controller.is_none() {
            self.controller = Some(Controller::design(&self.params)?);
        }
        Ok(self.controller.as_mut().expect("just designed"))
    }
}

impl Model for RigControllerFmu {
    type Outputs = ControllerOutputs;

    fn table() -> &'static RigTable {
        &EMBEDDED
    }

    fn table_for(resources: Option<&Path>) -> Result<&'static RigTable, String> {
        let dir = resources.ok_or_else(|| {
            format!(
                "{IDENTIFIER} needs its resources folder (resources/{RIG_FILE}, the rig it controls); the host gave no local fmuResourceLocation"
            )
        })?;
        let path = dir.join(RIG_FILE);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("cannot read the rig file {}: {e}", path.display()))?;
        table_of_rig_text(&text, &path)
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        let path = ctx
            .resource_dir()
            .map(|d| d.join(RIG_FILE))
            .ok_or_else(|| format!("{IDENTIFIER} needs its resources folder"))?;
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("cannot read the rig file {}: {e}", path.display()))?;
        let rig = Rig::from_str(&text, &path).map_err(|e| e.to_string())?;
        Ok(Self {
            params: rig_params(&rig),
            inputs: ControllerInputs::default(),
            target_set: [false; MAX_ACTUATORS],
            controller: None,
            n: rig.actuators,
        })
    }

    fn evaluate(&mut self) -> Result<ControllerOutputs, String> {
        let inputs = self.inputs;
        let held = self.target_set.map(|set| !set);
        Ok(self.designed()?.evaluate_held(&inputs, held))
    }

    fn parameters_changed(&mut self) {
        self.controller = None;
    }

    fn sample_time(&self) -> SampleTime {
        SampleTime {
            seconds: self.params.sample_time_s,
            parameter: "sample_time",
        }
    }

    fn exit_initialization_mode(&mut self, _ctx: &Context) -> Result<(), String> {
        self.designed()?;
        Ok(())
    }

    fn do_step(&mut self, _t: f64, _h: f64, _ctx: &Context) -> Result<(), StepError> {
        let c = self
            .controller
            .as_mut()
            .ok_or_else(|| StepError::Error("not initialised".into()))?;
        c.step(&self.inputs);
        self.target_set = [false; MAX_ACTUATORS];
        if !c.state_is_finite() {
            return Err(StepError::Error(format!(
                "the controller's state became non-finite at sample {}: the loop is unstable \
                 (check the design parameters and the rig's plant)",
                c.steps()
            )));
        }
        Ok(())
    }

    fn serialize(&self, w: &mut StateWriter) {
        for set in &self.target_set[..self.n] {
            w.write_bool(*set);
        }
        w.write_bool(self.controller.is_some());
        if let Some(c) = &self.controller {
            w.write_f64s(&c.save_state());
        }
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        let mut target_set = [false; MAX_ACTUATORS];
        for set in &mut target_set[..self.n] {
            *set = r.read_bool()?;
        }
        let designed = r.read_bool()?;
        self.controller = if designed {
            let state = r.read_f64s()?;
            let mut c = match self.controller.take() {
                Some(c) if *c.params() == self.params => c,
                _ => Controller::design(&self.params)?,
            };
            c.restore_state(&state)?;
            Some(c)
        } else {
            None
        };
        self.target_set = target_set;
        Ok(())
    }
}

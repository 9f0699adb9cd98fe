//! The marths_controller FMU: variable table and [`Model`] implementation (docs/interfaces.md).
//!
//! The design runs in `fmi2ExitInitializationMode` from the parameters, so a host that changes
//! W1, W2, gamma_factor or the design plant gets a new controller; its results are the
//! calculated parameters. Every `fmi2DoStep` is a whole number of controller samples
//! (`sample_time`).
//!
//! Held inputs: the extrapolation takes a new target sample when the host sets `x_target_i` at a
//! new target sample. A host that reads `u` at a communication point before it has set that
//! point's targets (a Jacobi master) gets the command for the reference still held from the last
//! sample, and the extrapolation history advances once per sample, in `fmi2DoStep`, with the
//! targets as they are then.

use crate::controller::{ControllerOutputs, ControllerParams, DesignPlant};
use crate::instance::ControllerState;
use crate::parameters::{self, Parameters};
use marths_benchmark::plant_parameters::{PLANT_PARAMETER_NAMES, PlantParameters};
use marths_benchmark::{DEFAULT_STOP_TIME_S, DT_S};
use marths_fmi2::{
    Context, DefaultExperiment, Model, SampleTime, StateReader, StateWriter, StepError, StepSizes,
    Table, Type, Variable, model_info, store,
};
use std::sync::LazyLock;

/// The inputs that every command depends on directly.
const ALL_INPUTS: &[&str] = &["x_target_1", "x_target_2", "x_meas_1", "x_meas_2"];
/// The inputs that the estimates depend on directly.
const MEAS_INPUTS: &[&str] = &["x_meas_1", "x_meas_2"];

const W1_NAMES: [(&str, &str); 6] = [
    ("w1_1_b1", "W1_1 = (b1 s + b0)/(s + a0): b1"),
    ("w1_1_b0", "W1_1: b0"),
    ("w1_1_a0", "W1_1: a0 (> 0: a stable near-integrator)"),
    ("w1_2_b1", "W1_2 = (b1 s + b0)/(s + a0): b1"),
    ("w1_2_b0", "W1_2: b0"),
    ("w1_2_a0", "W1_2: a0 (> 0)"),
];
const W2_NAMES: [(&str, &str); 4] = [
    ("w2_1_c1", "W2_1 = (c1 s + 1)/(d1 s + 1): c1"),
    ("w2_1_d1", "W2_1: d1"),
    ("w2_2_c1", "W2_2 = (c1 s + 1)/(d1 s + 1): c1"),
    ("w2_2_d1", "W2_2: d1"),
];

/// The model's page of `documentation/index.html` (what it models, how to connect it).
const ABOUT: &str = include_str!("../doc/about.html");

static TABLE: LazyLock<Table<ControllerFmu, ControllerOutputs>> = LazyLock::new(|| {
    let run = DefaultExperiment::fixed_step(DEFAULT_STOP_TIME_S, DT_S);
    let info = model_info!("marths_controller", StepSizes::Samples, ABOUT);
    let mut t = Table::<ControllerFmu, ControllerOutputs>::new(info.with_default_experiment(run));
    let d = ControllerParams::default();
    parameters::mode(&mut t, &d);
    for i in 0..2 {
        let name = |k: usize| W1_NAMES[3 * i + k].0;
        let desc = |k: usize| W1_NAMES[3 * i + k].1;
        parameters::w1(
            &mut t,
            &d,
            i,
            [name(0), name(1), name(2)],
            [desc(0), desc(1), desc(2)],
        );
    }
    for i in 0..2 {
        let name = |k: usize| W2_NAMES[2 * i + k].0;
        let desc = |k: usize| W2_NAMES[2 * i + k].1;
        parameters::w2(&mut t, &d, i, [name(0), name(1)], [desc(0), desc(1)]);
    }
    parameters::gamma_and_order(&mut t, &d);
    parameters::pe_delays(&mut t, &d);
    parameters::timing(&mut t, &d);
    parameters::lqg(&mut t, &d);
    let nominal = PlantParameters::benchmark();
    for (i, (name, desc)) in PLANT_PARAMETER_NAMES.into_iter().enumerate() {
        let ty = Type::real(nominal.get(i).expect("index"));
        let ty = PlantParameters::unit(i).map_or(ty, |u| ty.unit(u));
        t.real(
            Variable::parameter(name, ty).description(desc),
            move |m| benchmark_plant(&m.0.params).get(i).expect("index"),
            move |m, v| {
                benchmark_plant_mut(&mut m.0.params).set(i, v);
                Ok(())
            },
        );
    }
    let targets = [
        ("x_target_1", "actuator 1 target displacement"),
        ("x_target_2", "actuator 2 target displacement"),
    ];
    for (i, (name, desc)) in targets.into_iter().enumerate() {
        t.real(
            Variable::input(name, Type::real(0.0).unit("mm")).description(desc),
            move |m| m.0.inputs.x_target[i],
            move |m, v| {
                m.0.inputs.x_target[i] = v;
                m.0.target_set[i] = true;
                Ok(())
            },
        );
    }
    let measurements = [
        ("x_meas_1", "actuator 1 measured displacement"),
        ("x_meas_2", "actuator 2 measured displacement"),
    ];
    for (i, (name, desc)) in measurements.into_iter().enumerate() {
        t.real(
            Variable::input(name, Type::real(0.0).unit("mm")).description(desc),
            move |m| m.0.inputs.x_meas[i],
            move |m, v| store(&mut m.0.inputs.x_meas[i], v),
        );
    }
    t.output(
        Variable::output("u_1", Type::REAL.unit("mm"))
            .depends_on(ALL_INPUTS)
            .description("actuator 1 command"),
        |o| o.u[0],
    )
    .output(
        Variable::output("u_2", Type::REAL.unit("mm"))
            .depends_on(ALL_INPUTS)
            .description("actuator 2 command"),
        |o| o.u[1],
    )
    .output(
        Variable::output("x_hat_1", Type::REAL.unit("mm"))
            .depends_on(MEAS_INPUTS)
            .description(
                "controller's estimate of actuator 1 (Kalman for LQG, the measurement otherwise)",
            ),
        |o| o.x_hat[0],
    )
    .output(
        Variable::output("x_hat_2", Type::REAL.unit("mm"))
            .depends_on(MEAS_INPUTS)
            .description("controller's estimate of actuator 2"),
        |o| o.x_hat[1],
    );
    for i in 0..2 {
        t.real_computed(
            Variable::local(["x_ref_1", "x_ref_2"][i], Type::REAL.unit("mm")).description(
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
    )
    .real_computed(
        Variable::calculated_parameter("tau_1", Type::REAL.unit("s"))
            .description("extrapolation horizon of actuator 1"),
        |m| Ok(m.0.designed()?.summary().tau_s[0]),
    )
    .real_computed(
        Variable::calculated_parameter("tau_2", Type::REAL.unit("s"))
            .description("extrapolation horizon of actuator 2"),
        |m| Ok(m.0.designed()?.summary().tau_s[1]),
    )
    .real_computed(
        Variable::calculated_parameter("eta_1", Type::REAL)
            .description("tau_1 / target_sample_time"),
        |m| Ok(m.0.designed()?.summary().eta[0]),
    )
    .real_computed(
        Variable::calculated_parameter("eta_2", Type::REAL)
            .description("tau_2 / target_sample_time"),
        |m| Ok(m.0.designed()?.summary().eta[1]),
    );
    parameters::window_and_startup(&mut t, &d);
    t
});

/// The design plant of a marths_controller: always the benchmark's structure (its parameters
/// are the FMU's `plant_*`), as every instance starts from [`ControllerParams::default`].
fn benchmark_plant(params: &ControllerParams) -> &PlantParameters {
    match &params.plant {
        DesignPlant::Benchmark(p) => p,
        DesignPlant::Fixed(_) => {
            unreachable!("a marths_controller designs for the benchmark's plant")
        }
    }
}

/// [`benchmark_plant`], to change.
fn benchmark_plant_mut(params: &mut ControllerParams) -> &mut PlantParameters {
    match &mut params.plant {
        DesignPlant::Benchmark(p) => p,
        DesignPlant::Fixed(_) => {
            unreachable!("a marths_controller designs for the benchmark's plant")
        }
    }
}

/// The controller FMU instance.
#[derive(Clone)]
pub struct ControllerFmu(ControllerState);

impl Parameters for ControllerFmu {
    fn params(&self) -> &ControllerParams {
        &self.0.params
    }

    fn params_mut(&mut self) -> &mut ControllerParams {
        &mut self.0.params
    }
}

impl Model for ControllerFmu {
    type Outputs = ControllerOutputs;

    fn table() -> &'static Table<Self, ControllerOutputs> {
        &TABLE
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        Ok(Self(ControllerState::new(ControllerParams::default())))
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

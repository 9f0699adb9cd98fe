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

use crate::controller::{
    Controller, ControllerInputs, ControllerOutputs, ControllerParams, DesignPlant, MAX_ACTUATORS,
    Mode,
};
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
    t.integer(
        Variable::parameter("mode", Type::integer_in(d.mode as i32, 0, 3)).description(
            "control law: 0 open loop (u = x_target), 1 H-infinity loop shaping alone, \
             2 RCHP (loop shaping + polynomial extrapolation), 3 LQG (reconstruction of the benchmark's baseline)",
        ),
        |m| m.params.mode as i32,
        |m, v| {
            m.params.mode = Mode::from_i32(v).ok_or_else(|| format!("mode = {v}: must be 0..3"))?;
            Ok(())
        },
    );
    for (i, (name, desc)) in W1_NAMES.into_iter().enumerate() {
        t.real(
            Variable::parameter(name, Type::real(d.weights.w1[i / 3][i % 3])).description(desc),
            move |m| m.params.weights.w1[i / 3][i % 3],
            move |m, v| store(&mut m.params.weights.w1[i / 3][i % 3], v),
        );
    }
    for (i, (name, desc)) in W2_NAMES.into_iter().enumerate() {
        t.real(
            Variable::parameter(
                name,
                Type::real(d.weights.w2[i / 2][i % 2]).unit("s").min(0.0),
            )
            .description(desc),
            move |m| m.params.weights.w2[i / 2][i % 2],
            move |m, v| store(&mut m.params.weights.w2[i / 2][i % 2], v),
        );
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
            .description("order of the polynomial extrapolation (0: off; up to 8, higher orders amplify noise)"),
        |m| m.params.pe_order as i32,
        |m, v| store(&mut m.params.pe_order, v as usize),
    );
    for i in 0..2 {
        t.real(
            Variable::parameter(
                ["pe_delay_1", "pe_delay_2"][i],
                Type::real(d.pe_delay_s[i]).unit("s").min(0.0),
            )
            .description(
                [
                    "extrapolation horizon of actuator 1 (0: the designed loop's delay tau_1)",
                    "extrapolation horizon of actuator 2 (0: tau_2)",
                ][i],
            ),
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
    );
    t.real(
        Variable::parameter("lqg_q_integral", Type::real(d.lqg.q_integral).min(0.0))
            .description("LQG weight on the integrated tracking error (per mm2 s2)"),
        |m| m.params.lqg.q_integral,
        |m, v| store(&mut m.params.lqg.q_integral, v),
    )
    .real(
        Variable::parameter("lqg_q_output", Type::real(d.lqg.q_output).min(0.0))
            .description("LQG weight on the measured displacement (per mm2)"),
        |m| m.params.lqg.q_output,
        |m, v| store(&mut m.params.lqg.q_output, v),
    )
    .real(
        Variable::parameter("lqg_r_input", Type::real(d.lqg.r_input).min(0.0))
            .description("LQG weight on the command (per mm2)"),
        |m| m.params.lqg.r_input,
        |m, v| store(&mut m.params.lqg.r_input, v),
    )
    .real(
        Variable::parameter(
            "lqg_w_process",
            Type::real(d.lqg.w_process).min(0.0).unit("mm2"),
        )
        .description("LQG Kalman filter: process-noise variance on the command per sample"),
        |m| m.params.lqg.w_process,
        |m, v| store(&mut m.params.lqg.w_process, v),
    )
    .real(
        Variable::parameter(
            "lqg_v_measurement",
            Type::real(d.lqg.v_measurement).min(0.0).unit("mm2"),
        )
        .description("LQG Kalman filter: measurement-noise variance"),
        |m| m.params.lqg.v_measurement,
        |m, v| store(&mut m.params.lqg.v_measurement, v),
    )
    .real(
        Variable::parameter(
            "lqg_feedforward",
            Type::real(d.lqg.feedforward).min(0.0).max(1.0),
        )
        .description("LQG: fraction (0..1) of the static reference feedforward"),
        |m| m.params.lqg.feedforward,
        |m, v| store(&mut m.params.lqg.feedforward, v),
    );
    let nominal = PlantParameters::benchmark();
    for (i, (name, desc)) in PLANT_PARAMETER_NAMES.into_iter().enumerate() {
        let ty = Type::real(nominal.get(i).expect("index"));
        let ty = PlantParameters::unit(i).map_or(ty, |u| ty.unit(u));
        t.real(
            Variable::parameter(name, ty).description(desc),
            move |m| benchmark_plant(&m.params).get(i).expect("index"),
            move |m, v| {
                benchmark_plant_mut(&mut m.params).set(i, v);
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
            move |m| m.inputs.x_target[i],
            move |m, v| {
                m.inputs.x_target[i] = v;
                m.target_set[i] = true;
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
            move |m| m.inputs.x_meas[i],
            move |m, v| store(&mut m.inputs.x_meas[i], v),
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
            move |m| Ok(m.evaluate()?.reference[i]),
        );
    }
    t.real_computed(
        Variable::calculated_parameter("gamma_min", Type::REAL).description("sqrt(1 + rho(XZ)) of the shaped plant (0 for modes 0 and 3)"),
        |m| Ok(m.designed()?.summary().gamma_min),
    )
    .real_computed(
        Variable::calculated_parameter("gamma", Type::REAL).description("gamma of the central controller"),
        |m| Ok(m.designed()?.summary().gamma),
    )
    .real_computed(
        Variable::calculated_parameter("tau_1", Type::REAL.unit("s")).description("extrapolation horizon of actuator 1"),
        |m| Ok(m.designed()?.summary().tau_s[0]),
    )
    .real_computed(
        Variable::calculated_parameter("tau_2", Type::REAL.unit("s")).description("extrapolation horizon of actuator 2"),
        |m| Ok(m.designed()?.summary().tau_s[1]),
    )
    .real_computed(
        Variable::calculated_parameter("eta_1", Type::REAL).description("tau_1 / target_sample_time"),
        |m| Ok(m.designed()?.summary().eta[0]),
    )
    .real_computed(
        Variable::calculated_parameter("eta_2", Type::REAL).description("tau_2 / target_sample_time"),
        |m| Ok(m.designed()?.summary().eta[1]),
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
            "target samples the extrapolating polynomial is least-squares fitted to (0 up to pe_order + 1: the Lagrange polynomial through pe_order + 1 samples, the paper's eq. 17)",
        ),
        |m| m.params.pe_window as i32,
        |m, v| store(&mut m.params.pe_window, v as usize),
    );
    t.real(
        Variable::parameter(
            "startup_time",
            Type::real(d.startup_s).unit("s").min(0.0).max(60.0),
        )
        .description(
            "the feedback laws' reference fades in from zero over this time at the start (raised cosine), so a target that does not start at rest is not met with a kick (0: no fade-in)",
        ),
        |m| m.params.startup_s,
        |m, v| store(&mut m.params.startup_s, v),
    );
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
pub struct ControllerFmu {
    params: ControllerParams,
    inputs: ControllerInputs,
    /// Whether `x_target_i` was set since the last `fmi2DoStep` (else it is held).
    target_set: [bool; 2],
    controller: Option<Controller>,
}

impl ControllerFmu {
    /// The designed controller, designing it now from the current parameters if needed (so that
    /// calculated parameters and outputs can be read in Initialization Mode too).
    fn designed(&mut self) -> Result<&mut Controller, String> {
        if self.controller.is_none() {
            self.controller = Some(Controller::design(&self.params)?);
        }
        Ok(self.controller.as_mut().expect("just designed"))
    }
}

impl Model for ControllerFmu {
    type Outputs = ControllerOutputs;

    fn table() -> &'static Table<Self, ControllerOutputs> {
        &TABLE
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        Ok(Self {
            params: ControllerParams::default(),
            inputs: ControllerInputs::default(),
            target_set: [false; 2],
            controller: None,
        })
    }

    fn evaluate(&mut self) -> Result<ControllerOutputs, String> {
        let inputs = self.inputs;
        let mut held = [false; MAX_ACTUATORS];
        held[0] = !self.target_set[0];
        held[1] = !self.target_set[1];
        Ok(self.designed()?.evaluate_held(&inputs, held))
    }

    fn parameters_changed(&mut self) {
        // Any design made from the old values is void.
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
        self.target_set = [false; 2];
        if !c.state_is_finite() {
            return Err(StepError::Error(format!(
                "the controller's state became non-finite at sample {}: the loop is unstable \
                 (check the design parameters and the plant)",
                c.steps()
            )));
        }
        Ok(())
    }

    fn serialize(&self, w: &mut StateWriter) {
        // The parameters and inputs are the table's: the layer saves them.
        w.write_bool(self.target_set[0]);
        w.write_bool(self.target_set[1]);
        w.write_bool(self.controller.is_some());
        if let Some(c) = &self.controller {
            w.write_f64s(&c.save_state());
        }
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        let target_set = [r.read_bool()?, r.read_bool()?];
        let designed = r.read_bool()?;
        self.controller = if designed {
            let state = r.read_f64s()?;
            // Reuse the live design when the parameters are the same (no re-synthesis).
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

//! The marths_controller FMU: variable table and [`Model`] implementation (interfaces.md).
//!
//! The design runs in `fmi2ExitInitializationMode` from the parameters, so a host that changes
//! W1, W2, gamma_factor or the design plant gets a new controller; its results are the
//! calculated parameters. Every `fmi2DoStep` must be one controller sample (`sample_time`).

use crate::controller::{Controller, ControllerInputs, ControllerOutputs, ControllerParams, Mode};
use marths_benchmark::plant_parameters::{PLANT_PARAMETER_NAMES, PlantParameters};
use marths_fmi2::{
    Context, DefaultExperiment, EnumItem, Enumeration, Model, ModelInfo, StateReader, StateWriter,
    StepError, Type, Variable,
};
use std::sync::LazyLock;

/// Value references.
pub mod vr {
    pub const MODE: u32 = 0;
    /// W1_1 b1, b0, a0, W1_2 b1, b0, a0: 1..=6
    pub const W1: u32 = 1;
    /// W2_1 c1, d1, W2_2 c1, d1: 7..=10
    pub const W2: u32 = 7;
    pub const GAMMA_FACTOR: u32 = 11;
    pub const PE_ORDER: u32 = 12;
    pub const PE_DELAY_1: u32 = 13;
    pub const PE_DELAY_2: u32 = 14;
    pub const DELAY_BAND: u32 = 15;
    pub const SAMPLE_TIME: u32 = 16;
    pub const TARGET_SAMPLE_TIME: u32 = 17;
    /// LQG q_integral, q_output, r_input, w_process, v_measurement, feedforward: 18..=23
    pub const LQG: u32 = 18;
    /// Design plant: 30..=43 in the order of `PLANT_PARAMETER_NAMES`.
    pub const PLANT: u32 = 30;
    pub const X_TARGET_1: u32 = 100;
    pub const X_TARGET_2: u32 = 101;
    pub const X_MEAS_1: u32 = 102;
    pub const X_MEAS_2: u32 = 103;
    pub const U_1: u32 = 200;
    pub const U_2: u32 = 201;
    pub const X_HAT_1: u32 = 202;
    pub const X_HAT_2: u32 = 203;
    pub const GAMMA_MIN: u32 = 300;
    pub const GAMMA: u32 = 301;
    pub const TAU_1: u32 = 302;
    pub const TAU_2: u32 = 303;
    pub const ETA_1: u32 = 304;
    pub const ETA_2: u32 = 305;
}

static MODE: Enumeration = Enumeration {
    name: "ControllerMode",
    description: "control law",
    items: &[
        EnumItem {
            name: "open_loop",
            value: 0,
            description: "u = x_target",
        },
        EnumItem {
            name: "hinf",
            value: 1,
            description: "Glover-McFarlane H-infinity loop shaping alone",
        },
        EnumItem {
            name: "rchp",
            value: 2,
            description: "loop shaping + polynomial extrapolation (RCHP)",
        },
        EnumItem {
            name: "lqg",
            value: 3,
            description: "LQG tracker (reconstruction of the benchmark's baseline)",
        },
    ],
};

const ALL_INPUTS: &[u32] = &[vr::X_TARGET_1, vr::X_TARGET_2, vr::X_MEAS_1, vr::X_MEAS_2];
const MEAS_INPUTS: &[u32] = &[vr::X_MEAS_1, vr::X_MEAS_2];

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
const LQG_NAMES: [(&str, &str, Option<&str>); 6] = [
    (
        "lqg_q_integral",
        "LQG weight on the integrated tracking error (per mm2 s2)",
        None,
    ),
    (
        "lqg_q_output",
        "LQG weight on the measured displacement (per mm2)",
        None,
    ),
    ("lqg_r_input", "LQG weight on the command (per mm2)", None),
    (
        "lqg_w_process",
        "LQG Kalman filter: process-noise variance on the command per sample",
        Some("mm2"),
    ),
    (
        "lqg_v_measurement",
        "LQG Kalman filter: measurement-noise variance",
        Some("mm2"),
    ),
    (
        "lqg_feedforward",
        "LQG: fraction (0..1) of the static reference feedforward",
        None,
    ),
];

static VARIABLES: LazyLock<Vec<Variable>> = LazyLock::new(|| {
    let d = ControllerParams::default();
    let mut v = vec![
        Variable::parameter(vr::MODE, "mode", Type::enumeration(&MODE, 2))
            .description("0 open loop, 1 H-infinity alone, 2 RCHP, 3 LQG"),
    ];
    let w1: Vec<f64> = d.weights.w1.iter().flatten().copied().collect();
    for (i, (name, desc)) in W1_NAMES.iter().enumerate() {
        v.push(Variable::parameter(vr::W1 + i as u32, name, Type::real(w1[i])).description(desc));
    }
    let w2: Vec<f64> = d.weights.w2.iter().flatten().copied().collect();
    for (i, (name, desc)) in W2_NAMES.iter().enumerate() {
        v.push(
            Variable::parameter(
                vr::W2 + i as u32,
                name,
                Type::real(w2[i]).unit("s").min(0.0),
            )
            .description(desc),
        );
    }
    v.extend([
        Variable::parameter(vr::GAMMA_FACTOR, "gamma_factor", Type::real(d.gamma_factor))
            .description("gamma = gamma_factor * gamma_min (> 1)"),
        Variable::parameter(vr::PE_ORDER, "pe_order", Type::integer(d.pe_order as i32))
            .description("order of the polynomial extrapolation (0: off)"),
        Variable::parameter(
            vr::PE_DELAY_1,
            "pe_delay_1",
            Type::real(0.0).unit("s").min(0.0),
        )
        .description("extrapolation horizon of actuator 1 (0: the designed loop's delay tau_1)"),
        Variable::parameter(
            vr::PE_DELAY_2,
            "pe_delay_2",
            Type::real(0.0).unit("s").min(0.0),
        )
        .description("extrapolation horizon of actuator 2 (0: tau_2)"),
        Variable::parameter(
            vr::DELAY_BAND,
            "delay_band",
            Type::real(d.delay_band_rad_s).unit("rad/s").min(0.0),
        )
        .description("band over which tau_i = mean of -phase(T_ii)/w is taken"),
        Variable::parameter(
            vr::SAMPLE_TIME,
            "sample_time",
            Type::real(d.sample_time_s).unit("s").min(0.0),
        )
        .description("the controller's sample time (every doStep is one sample)"),
        Variable::parameter(
            vr::TARGET_SAMPLE_TIME,
            "target_sample_time",
            Type::real(0.0).unit("s").min(0.0),
        )
        .description("period of the target samples the extrapolation works on (0: sample_time)"),
    ]);
    let lqg = [
        d.lqg.q_integral,
        d.lqg.q_output,
        d.lqg.r_input,
        d.lqg.w_process,
        d.lqg.v_measurement,
        d.lqg.feedforward,
    ];
    for (i, (name, desc, unit)) in LQG_NAMES.iter().enumerate() {
        let ty = Type::real(lqg[i]).min(0.0);
        v.push(
            Variable::parameter(vr::LQG + i as u32, name, unit.map_or(ty, |u| ty.unit(u)))
                .description(desc),
        );
    }
    for (i, (name, desc)) in PLANT_PARAMETER_NAMES.iter().enumerate() {
        let unit = if i < 4 { None } else { Some("rad/s") };
        let ty = Type::real(d.plant.get(i).expect("index"));
        let ty = match unit {
            Some(u) => ty.unit(u),
            None => ty,
        };
        v.push(Variable::parameter(vr::PLANT + i as u32, name, ty).description(desc));
    }
    v.extend([
        Variable::input(vr::X_TARGET_1, "x_target_1", Type::real(0.0).unit("mm"))
            .description("actuator 1 target displacement"),
        Variable::input(vr::X_TARGET_2, "x_target_2", Type::real(0.0).unit("mm"))
            .description("actuator 2 target displacement"),
        Variable::input(vr::X_MEAS_1, "x_meas_1", Type::real(0.0).unit("mm"))
            .description("actuator 1 measured displacement"),
        Variable::input(vr::X_MEAS_2, "x_meas_2", Type::real(0.0).unit("mm"))
            .description("actuator 2 measured displacement"),
        Variable::output(vr::U_1, "u_1", Type::REAL.unit("mm"))
            .depends_on(ALL_INPUTS)
            .description("actuator 1 command"),
        Variable::output(vr::U_2, "u_2", Type::REAL.unit("mm"))
            .depends_on(ALL_INPUTS)
            .description("actuator 2 command"),
        Variable::output(vr::X_HAT_1, "x_hat_1", Type::REAL.unit("mm"))
            .depends_on(MEAS_INPUTS)
            .description(
                "controller's estimate of actuator 1 (Kalman for LQG, the measurement otherwise)",
            ),
        Variable::output(vr::X_HAT_2, "x_hat_2", Type::REAL.unit("mm"))
            .depends_on(MEAS_INPUTS)
            .description("controller's estimate of actuator 2"),
        Variable::calculated_parameter(vr::GAMMA_MIN, "gamma_min", Type::REAL)
            .description("sqrt(1 + rho(XZ)) of the shaped plant (0 for modes 0 and 3)"),
        Variable::calculated_parameter(vr::GAMMA, "gamma", Type::REAL)
            .description("gamma of the central controller"),
        Variable::calculated_parameter(vr::TAU_1, "tau_1", Type::REAL.unit("s"))
            .description("extrapolation horizon of actuator 1"),
        Variable::calculated_parameter(vr::TAU_2, "tau_2", Type::REAL.unit("s"))
            .description("extrapolation horizon of actuator 2"),
        Variable::calculated_parameter(vr::ETA_1, "eta_1", Type::REAL)
            .description("tau_1 / target_sample_time"),
        Variable::calculated_parameter(vr::ETA_2, "eta_2", Type::REAL)
            .description("tau_2 / target_sample_time"),
    ]);
    v
});

/// The controller FMU instance.
#[derive(Clone)]
pub struct ControllerFmu {
    params: ControllerParams,
    inputs: ControllerInputs,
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

    /// The output `r` of `o` (`None`: `r` is not an output).
    fn output_value(o: &ControllerOutputs, r: u32) -> Option<f64> {
        Some(match r {
            vr::U_1 => o.u[0],
            vr::U_2 => o.u[1],
            vr::X_HAT_1 => o.x_hat[0],
            vr::X_HAT_2 => o.x_hat[1],
            _ => return None,
        })
    }

    /// The outputs for the current inputs (the controller evaluates each sample and input once).
    fn outputs(&mut self) -> Result<ControllerOutputs, String> {
        let inputs = self.inputs;
        Ok(self.designed()?.evaluate(&inputs))
    }

    fn write_params(&self, w: &mut StateWriter) {
        let p = &self.params;
        w.write_i32(p.mode as i32);
        w.write_f64s(&p.weights.w1.iter().flatten().copied().collect::<Vec<_>>());
        w.write_f64s(&p.weights.w2.iter().flatten().copied().collect::<Vec<_>>());
        w.write_f64(p.gamma_factor);
        w.write_u64(p.pe_order as u64);
        w.write_f64s(&p.pe_delay_s);
        w.write_f64(p.delay_band_rad_s);
        w.write_f64(p.sample_time_s);
        w.write_f64(p.target_sample_time_s);
        let l = &p.lqg;
        w.write_f64s(&[
            l.q_integral,
            l.q_output,
            l.r_input,
            l.w_process,
            l.v_measurement,
            l.feedforward,
        ]);
        w.write_f64s(
            &(0..PLANT_PARAMETER_NAMES.len())
                .map(|i| p.plant.get(i).expect("index"))
                .collect::<Vec<_>>(),
        );
    }

    fn read_params(r: &mut StateReader<'_>) -> Result<ControllerParams, String> {
        let mode = Mode::from_i32(r.read_i32()?).ok_or("controller state: unknown mode")?;
        let fixed = |v: Vec<f64>, n: usize, what: &str| {
            if v.len() == n {
                Ok(v)
            } else {
                Err(format!(
                    "controller state: {what} has {} numbers, expected {n}",
                    v.len()
                ))
            }
        };
        let w1 = fixed(r.read_f64s()?, 6, "W1")?;
        let w2 = fixed(r.read_f64s()?, 4, "W2")?;
        let gamma_factor = r.read_f64()?;
        let pe_order = r.read_u64()? as usize;
        let pe = fixed(r.read_f64s()?, 2, "pe_delay")?;
        let delay_band_rad_s = r.read_f64()?;
        let sample_time_s = r.read_f64()?;
        let target_sample_time_s = r.read_f64()?;
        let l = fixed(r.read_f64s()?, 6, "LQG weights")?;
        let pl = fixed(r.read_f64s()?, PLANT_PARAMETER_NAMES.len(), "plant")?;
        let mut plant = PlantParameters::benchmark();
        for (i, v) in pl.iter().enumerate() {
            plant.set(i, *v);
        }
        Ok(ControllerParams {
            mode,
            weights: marths_control::rchp::Weights {
                w1: vec![[w1[0], w1[1], w1[2]], [w1[3], w1[4], w1[5]]],
                w2: vec![[w2[0], w2[1]], [w2[2], w2[3]]],
            },
            gamma_factor,
            pe_order,
            pe_delay_s: [pe[0], pe[1]],
            delay_band_rad_s,
            sample_time_s,
            target_sample_time_s,
            lqg: marths_control::lqg::LqgWeights {
                q_integral: l[0],
                q_output: l[1],
                r_input: l[2],
                w_process: l[3],
                v_measurement: l[4],
                feedforward: l[5],
            },
            plant,
        })
    }
}

impl Model for ControllerFmu {
    const MODEL_IDENTIFIER: &'static str = "marths_controller";

    fn model_info() -> ModelInfo {
        ModelInfo {
            model_name: "marths_controller",
            description: "RCHP actuator controller (Xie et al. 2025): Glover-McFarlane H-infinity loop shaping + polynomial extrapolation, with open-loop, H-infinity-only and LQG modes",
            version: env!("CARGO_PKG_VERSION"),
            default_experiment: DefaultExperiment {
                start_time: 0.0,
                stop_time: Some(10.0),
                tolerance: None,
                step_size: Some(0.0009765625),
            },
            can_handle_variable_communication_step_size: true,
            extra_units: &[],
        }
    }

    fn variables() -> &'static [Variable] {
        &VARIABLES
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        Ok(Self {
            params: ControllerParams::default(),
            inputs: ControllerInputs::default(),
            controller: None,
        })
    }

    fn get_real(&mut self, r: u32) -> Result<f64, String> {
        if Self::output_value(&ControllerOutputs::default(), r).is_some() {
            let o = self.outputs()?;
            return Ok(Self::output_value(&o, r).expect("an output"));
        }
        if (vr::GAMMA_MIN..=vr::ETA_2).contains(&r) {
            let s = *self.designed()?.summary();
            return Ok([
                s.gamma_min,
                s.gamma,
                s.tau_s[0],
                s.tau_s[1],
                s.eta[0],
                s.eta[1],
            ][(r - vr::GAMMA_MIN) as usize]);
        }
        let p = &self.params;
        Ok(match r {
            1..=6 => p.weights.w1[(r as usize - 1) / 3][(r as usize - 1) % 3],
            7..=10 => p.weights.w2[(r as usize - 7) / 2][(r as usize - 7) % 2],
            vr::GAMMA_FACTOR => p.gamma_factor,
            vr::PE_DELAY_1 => p.pe_delay_s[0],
            vr::PE_DELAY_2 => p.pe_delay_s[1],
            vr::DELAY_BAND => p.delay_band_rad_s,
            vr::SAMPLE_TIME => p.sample_time_s,
            vr::TARGET_SAMPLE_TIME => p.target_sample_time_s,
            18 => p.lqg.q_integral,
            19 => p.lqg.q_output,
            20 => p.lqg.r_input,
            21 => p.lqg.w_process,
            22 => p.lqg.v_measurement,
            23 => p.lqg.feedforward,
            30..=43 => p.plant.get((r - vr::PLANT) as usize).expect("index"),
            vr::X_TARGET_1 => self.inputs.x_target[0],
            vr::X_TARGET_2 => self.inputs.x_target[1],
            vr::X_MEAS_1 => self.inputs.x_meas[0],
            vr::X_MEAS_2 => self.inputs.x_meas[1],
            _ => return Err(format!("no Real variable with value reference {r}")),
        })
    }

    fn get_reals(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), (usize, String)> {
        // The outputs are evaluated at most once per call.
        marths_fmi2::get_reals_evaluating_once(self, vrs, values, Self::outputs, Self::output_value)
    }

    fn set_real(&mut self, r: u32, value: f64) -> Result<(), String> {
        if r < vr::X_TARGET_1 {
            // A parameter: any design made from the old value is void.
            self.controller = None;
        }
        let p = &mut self.params;
        match r {
            1..=6 => p.weights.w1[(r as usize - 1) / 3][(r as usize - 1) % 3] = value,
            7..=10 => p.weights.w2[(r as usize - 7) / 2][(r as usize - 7) % 2] = value,
            vr::GAMMA_FACTOR => {
                if value <= 1.0 {
                    return Err(format!(
                        "gamma_factor = {value}: must be > 1 (at gamma = gamma_min the central controller does not exist)"
                    ));
                }
                p.gamma_factor = value
            }
            vr::PE_DELAY_1 => p.pe_delay_s[0] = value,
            vr::PE_DELAY_2 => p.pe_delay_s[1] = value,
            vr::DELAY_BAND => p.delay_band_rad_s = value,
            vr::SAMPLE_TIME => {
                if value <= 0.0 {
                    return Err(format!("sample_time = {value} s must be > 0"));
                }
                p.sample_time_s = value
            }
            vr::TARGET_SAMPLE_TIME => p.target_sample_time_s = value,
            18 => p.lqg.q_integral = value,
            19 => p.lqg.q_output = value,
            20 => p.lqg.r_input = value,
            21 => p.lqg.w_process = value,
            22 => p.lqg.v_measurement = value,
            23 => {
                if value > 1.0 {
                    return Err(format!("lqg_feedforward = {value}: must be in [0, 1]"));
                }
                p.lqg.feedforward = value
            }
            30..=43 => {
                p.plant.set((r - vr::PLANT) as usize, value);
            }
            vr::X_TARGET_1 => self.inputs.x_target[0] = value,
            vr::X_TARGET_2 => self.inputs.x_target[1] = value,
            vr::X_MEAS_1 => self.inputs.x_meas[0] = value,
            vr::X_MEAS_2 => self.inputs.x_meas[1] = value,
            _ => {
                return Err(format!(
                    "no settable Real variable with value reference {r}"
                ));
            }
        }
        Ok(())
    }

    fn get_integer(&mut self, r: u32) -> Result<i32, String> {
        match r {
            vr::MODE => Ok(self.params.mode as i32),
            vr::PE_ORDER => Ok(self.params.pe_order as i32),
            _ => Err(format!("no Integer variable with value reference {r}")),
        }
    }

    fn set_integer(&mut self, r: u32, value: i32) -> Result<(), String> {
        self.controller = None;
        match r {
            vr::MODE => {
                self.params.mode = Mode::from_i32(value).ok_or_else(|| {
                    format!(
                        "mode = {value}: must be 0 (open loop), 1 (H-infinity), 2 (RCHP) or 3 (LQG)"
                    )
                })?
            }
            vr::PE_ORDER => {
                if !(0..=8).contains(&value) {
                    return Err(format!(
                        "pe_order = {value}: must be 0..8 (higher orders amplify noise without bound)"
                    ));
                }
                self.params.pe_order = value as usize
            }
            _ => return Err(format!("no Integer variable with value reference {r}")),
        }
        Ok(())
    }

    fn exit_initialization_mode(&mut self, _ctx: &Context) -> Result<(), String> {
        self.designed()?;
        Ok(())
    }

    fn do_step(&mut self, _t: f64, h: f64, _ctx: &Context) -> Result<(), StepError> {
        if (h - self.params.sample_time_s).abs() > 1e-9 * self.params.sample_time_s {
            return Err(StepError::Error(format!(
                "communication step {h} s differs from sample_time = {} s: the controller is discretised for its own sample time (set sample_time, or step at that size)",
                self.params.sample_time_s
            )));
        }
        let c = self
            .controller
            .as_mut()
            .ok_or_else(|| StepError::Error("not initialised".into()))?;
        c.step(&self.inputs);
        Ok(())
    }

    fn serialize(&self, w: &mut StateWriter) {
        self.write_params(w);
        w.write_f64s(&[
            self.inputs.x_target[0],
            self.inputs.x_target[1],
            self.inputs.x_meas[0],
            self.inputs.x_meas[1],
        ]);
        w.write_bool(self.controller.is_some());
        if let Some(c) = &self.controller {
            w.write_f64s(&c.save_state());
        }
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        let params = Self::read_params(r)?;
        let inp = r.read_f64s()?;
        if inp.len() != 4 {
            return Err("controller state: inputs of wrong length".into());
        }
        let designed = r.read_bool()?;
        self.controller = if designed {
            let state = r.read_f64s()?;
            // Reuse the live design when the parameters are the same (no re-synthesis).
            let mut c = match &self.controller {
                Some(c) if *c.params() == params => c.clone(),
                _ => Controller::design(&params)?,
            };
            c.restore_state(&state)?;
            Some(c)
        } else {
            None
        };
        self.params = params;
        self.inputs = ControllerInputs {
            x_target: [inp[0], inp[1]],
            x_meas: [inp[2], inp[3]],
        };
        Ok(())
    }
}

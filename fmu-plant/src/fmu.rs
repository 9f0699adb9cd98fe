//! The marths_plant FMU: variable table and [`Model`] implementation (interfaces.md).
//!
//! The plant (nominal or a seeded sample of the benchmark's uncertainty model) is discretised
//! exactly (zero-order hold) for whatever communication step the host uses; the sensor noise is
//! sampled at its own period and held in between, as a pure function of (noise_seed, sample index).

use crate::laboratory::{Estimator, LabInputs, LabOutputs, LabParams, Laboratory};
use marths_benchmark::plant_parameters::PLANT_PARAMETER_NAMES;
use marths_fmi2::{
    Context, DefaultExperiment, EnumItem, Enumeration, Experiment, Model, ModelInfo, StateReader,
    StateWriter, StepError, Type, Variable,
};
use std::sync::LazyLock;

/// Value references.
pub mod vr {
    pub const UNCERTAIN: u32 = 0;
    pub const PLANT_SEED: u32 = 1;
    pub const NOISE: u32 = 2;
    pub const NOISE_SEED: u32 = 3;
    pub const NOISE_STD: u32 = 4;
    pub const NOISE_SAMPLE_TIME: u32 = 5;
    pub const ESTIMATOR: u32 = 6;
    pub const ESTIMATOR_Q: u32 = 7;
    pub const FORCE_SAMPLE_TIME: u32 = 8;
    /// unc_h1_zeros, unc_h1_poles, unc_h2, unc_frame: 10..=13
    pub const UNCERTAINTY: u32 = 10;
    /// Nominal plant: 30..=43 in the order of `PLANT_PARAMETER_NAMES`.
    pub const PLANT: u32 = 30;
    /// The plant actually simulated (the sample when uncertain): 50..=63, same order.
    pub const ACTUAL: u32 = 50;
    pub const U_1: u32 = 100;
    pub const U_2: u32 = 101;
    pub const X_MEAS_1: u32 = 200;
    pub const X_MEAS_2: u32 = 201;
    pub const X_ACT_EST_1: u32 = 202;
    pub const X_ACT_EST_2: u32 = 203;
    pub const X_EST: u32 = 204;
    pub const THETA_EST: u32 = 205;
    pub const F_X: u32 = 206;
    pub const M_J7: u32 = 207;
    pub const M_J6: u32 = 208;
    pub const V_1: u32 = 209;
    pub const V_2: u32 = 210;
}

static ESTIMATOR: Enumeration = Enumeration {
    name: "Estimator",
    description: "how the actuator displacements used for the interface are estimated",
    items: &[
        EnumItem {
            name: "raw",
            value: 0,
            description: "the measurement itself",
        },
        EnumItem {
            name: "kalman",
            value: 1,
            description: "steady-state Kalman estimator on the nominal plant",
        },
    ],
};

const UNC_NAMES: [(&str, &str); 4] = [
    (
        "unc_h1_zeros",
        "relative standard deviation of the H11/H21 zeros",
    ),
    (
        "unc_h1_poles",
        "relative standard deviation of the H11/H21 real poles",
    ),
    (
        "unc_h2",
        "relative standard deviation of the H12 and H22 zeros and the H12/H22 real poles",
    ),
    (
        "unc_frame",
        "relative standard deviation of the frame pole pair",
    ),
];

/// Names of the calculated parameters that report the simulated plant ("actual_" + the
/// parameter name without "plant_").
const ACTUAL_NAMES: [&str; 14] = [
    "actual_h11_gain",
    "actual_h21_gain",
    "actual_h12_gain",
    "actual_h22_gain",
    "actual_h1_zero_1",
    "actual_h1_zero_2",
    "actual_h1_pole_1",
    "actual_h1_pole_2",
    "actual_h12_zero",
    "actual_h22_zero",
    "actual_h2_pole_1",
    "actual_h2_pole_2",
    "actual_frame_pole_re",
    "actual_frame_pole_im",
];

static VARIABLES: LazyLock<Vec<Variable>> = LazyLock::new(|| {
    let d = LabParams::default();
    let mut v = vec![
        Variable::parameter(vr::UNCERTAIN, "uncertain", Type::boolean(false)).description(
            "sample a perturbed plant (benchmark uncertainty model) instead of the nominal one",
        ),
        Variable::parameter(vr::PLANT_SEED, "plant_seed", Type::integer(1))
            .description("seed of that sample (>= 0)"),
        Variable::parameter(vr::NOISE, "noise", Type::boolean(true))
            .description("add sensor noise to x_meas"),
        Variable::parameter(vr::NOISE_SEED, "noise_seed", Type::integer(123))
            .description("seed of the sensor noise (>= 0)"),
        Variable::parameter(
            vr::NOISE_STD,
            "noise_std",
            Type::real(d.noise_std_mm).unit("mm").min(0.0),
        )
        .description("noise standard deviation per sample"),
        Variable::parameter(
            vr::NOISE_SAMPLE_TIME,
            "noise_sample_time",
            Type::real(d.noise_sample_time_s).unit("s").min(0.0),
        )
        .description("period of the noise samples (held in between)"),
        Variable::parameter(vr::ESTIMATOR, "estimator", Type::enumeration(&ESTIMATOR, 0))
            .description(
                "0: x_est from the raw measurement; 1: from a steady-state Kalman estimator",
            ),
        Variable::parameter(
            vr::ESTIMATOR_Q,
            "estimator_q",
            Type::real(d.estimator_q).unit("mm2").min(0.0),
        )
        .description("the Kalman estimator's process-noise variance on the command"),
        Variable::parameter(
            vr::FORCE_SAMPLE_TIME,
            "force_sample_time",
            Type::real(d.force_sample_time_s).unit("s").min(0.0),
        )
        .description(
            "period of the specimen's backward differences (the force is held in between)",
        ),
    ];
    let unc = [
        d.uncertainty.h1_zeros,
        d.uncertainty.h1_poles,
        d.uncertainty.h2,
        d.uncertainty.frame,
    ];
    for (i, (name, desc)) in UNC_NAMES.iter().enumerate() {
        v.push(
            Variable::parameter(
                vr::UNCERTAINTY + i as u32,
                name,
                Type::real(unc[i]).min(0.0),
            )
            .description(desc),
        );
    }
    for (i, (name, desc)) in PLANT_PARAMETER_NAMES.iter().enumerate() {
        let ty = Type::real(d.nominal.get(i).expect("index"));
        v.push(
            Variable::parameter(
                vr::PLANT + i as u32,
                name,
                if i < 4 { ty } else { ty.unit("rad/s") },
            )
            .description(desc),
        );
    }
    for (i, (name, desc)) in ACTUAL_NAMES
        .iter()
        .zip(PLANT_PARAMETER_NAMES.iter().map(|(_, d)| d))
        .enumerate()
    {
        let ty = Type::REAL;
        v.push(
            Variable::calculated_parameter(
                vr::ACTUAL + i as u32,
                name,
                if i < 4 { ty } else { ty.unit("rad/s") },
            )
            .description(desc),
        );
    }
    v.extend([
        Variable::input(vr::U_1, "u_1", Type::real(0.0).unit("mm"))
            .description("actuator 1 command"),
        Variable::input(vr::U_2, "u_2", Type::real(0.0).unit("mm"))
            .description("actuator 2 command"),
        Variable::output(vr::X_MEAS_1, "x_meas_1", Type::REAL.unit("mm"))
            .depends_on(&[])
            .description("measured actuator 1 displacement"),
        Variable::output(vr::X_MEAS_2, "x_meas_2", Type::REAL.unit("mm"))
            .depends_on(&[])
            .description("measured actuator 2 displacement"),
        Variable::output(vr::X_ACT_EST_1, "x_act_est_1", Type::REAL.unit("mm"))
            .depends_on(&[])
            .description("estimated actuator 1 displacement"),
        Variable::output(vr::X_ACT_EST_2, "x_act_est_2", Type::REAL.unit("mm"))
            .depends_on(&[])
            .description("estimated actuator 2 displacement"),
        Variable::output(vr::X_EST, "x_est", Type::REAL.unit("mm"))
            .depends_on(&[])
            .description("interface displacement reconstructed from the estimate"),
        Variable::output(vr::THETA_EST, "theta_est", Type::REAL.unit("rad"))
            .depends_on(&[])
            .description("interface rotation reconstructed from the estimate"),
        Variable::output(vr::F_X, "f_x", Type::REAL.unit("N"))
            .depends_on(&[])
            .description("specimen restoring force on equation 27 (NS sign convention)"),
        Variable::output(vr::M_J7, "m_j7", Type::REAL.unit("N.m"))
            .depends_on(&[])
            .description("specimen moment on equation 21"),
        Variable::output(vr::M_J6, "m_j6", Type::REAL.unit("N.m"))
            .depends_on(&[])
            .description("specimen moment on equation 29"),
        Variable::output(vr::V_1, "v_1", Type::REAL.unit("V"))
            .depends_on(&[vr::U_1])
            .description("command voltage of actuator 1 (limit +-3.8 V)"),
        Variable::output(vr::V_2, "v_2", Type::REAL.unit("V"))
            .depends_on(&[vr::U_2])
            .description("command voltage of actuator 2 (limit +-3.8 V)"),
    ]);
    v
});

/// The plant FMU instance.
#[derive(Clone)]
pub struct PlantFmu {
    params: LabParams,
    inputs: LabInputs,
    t0: f64,
    lab: Option<Laboratory>,
}

impl PlantFmu {
    /// The laboratory, built now from the current parameters if needed (so that calculated
    /// parameters and outputs can be read in Initialization Mode too).
    /// The output `r` of `o` (`None`: `r` is not an output).
    fn output_value(o: &LabOutputs, r: u32) -> Option<f64> {
        Some(match r {
            vr::X_MEAS_1 => o.x_meas[0],
            vr::X_MEAS_2 => o.x_meas[1],
            vr::X_ACT_EST_1 => o.x_act_est[0],
            vr::X_ACT_EST_2 => o.x_act_est[1],
            vr::X_EST => o.x_est_mm,
            vr::THETA_EST => o.theta_est_rad,
            vr::F_X => o.force.f_x,
            vr::M_J7 => o.force.m_j7,
            vr::M_J6 => o.force.m_j6,
            vr::V_1 => o.v[0],
            vr::V_2 => o.v[1],
            _ => return None,
        })
    }

    fn built(&mut self) -> Result<&mut Laboratory, String> {
        if self.lab.is_none() {
            let mut lab = Laboratory::new(&self.params)?;
            lab.set_time(self.t0);
            self.lab = Some(lab);
        }
        Ok(self.lab.as_mut().expect("just built"))
    }

    /// The outputs for the current inputs (the laboratory evaluates each point and input once).
    fn outputs(&mut self) -> Result<LabOutputs, String> {
        let inputs = self.inputs;
        Ok(self.built()?.evaluate(&inputs))
    }

    fn seed(name: &str, value: i32) -> Result<u64, String> {
        u64::try_from(value).map_err(|_| format!("{name} = {value} must be >= 0"))
    }
}

impl Model for PlantFmu {
    const MODEL_IDENTIFIER: &'static str = "marths_plant";

    fn model_info() -> ModelInfo {
        ModelInfo {
            model_name: "marths_plant",
            description: "Virtual laboratory of the maRTHS benchmark: two servo-hydraulic actuators, coupler and specimen (nominal or uncertain plant), sensor noise, interface reconstruction, specimen restoring force",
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
            params: LabParams::default(),
            inputs: LabInputs::default(),
            t0: 0.0,
            lab: None,
        })
    }

    fn get_real(&mut self, r: u32) -> Result<f64, String> {
        Ok(match r {
            vr::NOISE_STD => self.params.noise_std_mm,
            vr::NOISE_SAMPLE_TIME => self.params.noise_sample_time_s,
            vr::ESTIMATOR_Q => self.params.estimator_q,
            vr::FORCE_SAMPLE_TIME => self.params.force_sample_time_s,
            10 => self.params.uncertainty.h1_zeros,
            11 => self.params.uncertainty.h1_poles,
            12 => self.params.uncertainty.h2,
            13 => self.params.uncertainty.frame,
            30..=43 => self
                .params
                .nominal
                .get((r - vr::PLANT) as usize)
                .expect("index"),
            50..=63 => self
                .built()?
                .plant_parameters()
                .get((r - vr::ACTUAL) as usize)
                .expect("index"),
            vr::U_1 => self.inputs.u[0],
            vr::U_2 => self.inputs.u[1],
            _ => {
                let o = self.outputs()?;
                Self::output_value(&o, r)
                    .ok_or_else(|| format!("no Real variable with value reference {r}"))?
            }
        })
    }

    fn get_reals(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), (usize, String)> {
        // The outputs are evaluated at most once per call.
        marths_fmi2::get_reals_evaluating_once(self, vrs, values, Self::outputs, Self::output_value)
    }

    fn set_real(&mut self, r: u32, value: f64) -> Result<(), String> {
        if r < vr::U_1 {
            self.lab = None;
        }
        let p = &mut self.params;
        let positive = |name: &str| {
            if value > 0.0 {
                Ok(value)
            } else {
                Err(format!("{name} = {value} s must be > 0"))
            }
        };
        match r {
            vr::NOISE_STD => p.noise_std_mm = value,
            vr::NOISE_SAMPLE_TIME => p.noise_sample_time_s = positive("noise_sample_time")?,
            vr::ESTIMATOR_Q => p.estimator_q = value,
            vr::FORCE_SAMPLE_TIME => p.force_sample_time_s = positive("force_sample_time")?,
            10..=13 => {
                if value >= 0.5 {
                    return Err(format!(
                        "{} = {value}: a relative standard deviation must be < 0.5",
                        UNC_NAMES[(r - 10) as usize].0
                    ));
                }
                match r {
                    10 => p.uncertainty.h1_zeros = value,
                    11 => p.uncertainty.h1_poles = value,
                    12 => p.uncertainty.h2 = value,
                    _ => p.uncertainty.frame = value,
                }
            }
            30..=43 => {
                p.nominal.set((r - vr::PLANT) as usize, value);
            }
            vr::U_1 => self.inputs.u[0] = value,
            vr::U_2 => self.inputs.u[1] = value,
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
            vr::PLANT_SEED => Ok(self.params.plant_seed as i32),
            vr::NOISE_SEED => Ok(self.params.noise_seed as i32),
            vr::ESTIMATOR => Ok(self.params.estimator as i32),
            _ => Err(format!("no Integer variable with value reference {r}")),
        }
    }

    fn set_integer(&mut self, r: u32, value: i32) -> Result<(), String> {
        self.lab = None;
        match r {
            vr::PLANT_SEED => self.params.plant_seed = Self::seed("plant_seed", value)?,
            vr::NOISE_SEED => self.params.noise_seed = Self::seed("noise_seed", value)?,
            vr::ESTIMATOR => {
                self.params.estimator = match value {
                    0 => Estimator::Raw,
                    1 => Estimator::Kalman,
                    _ => {
                        return Err(format!(
                            "estimator = {value}: must be 0 (raw) or 1 (Kalman)"
                        ));
                    }
                }
            }
            _ => return Err(format!("no Integer variable with value reference {r}")),
        }
        Ok(())
    }

    fn get_boolean(&mut self, r: u32) -> Result<bool, String> {
        match r {
            vr::UNCERTAIN => Ok(self.params.uncertain),
            vr::NOISE => Ok(self.params.noise),
            _ => Err(format!("no Boolean variable with value reference {r}")),
        }
    }

    fn set_boolean(&mut self, r: u32, value: bool) -> Result<(), String> {
        self.lab = None;
        match r {
            vr::UNCERTAIN => self.params.uncertain = value,
            vr::NOISE => self.params.noise = value,
            _ => return Err(format!("no Boolean variable with value reference {r}")),
        }
        Ok(())
    }

    fn enter_initialization_mode(
        &mut self,
        experiment: &Experiment,
        _ctx: &Context,
    ) -> Result<(), String> {
        self.t0 = experiment.start_time;
        self.lab = None;
        Ok(())
    }

    fn exit_initialization_mode(&mut self, _ctx: &Context) -> Result<(), String> {
        self.built()?;
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, _ctx: &Context) -> Result<(), StepError> {
        let lab = self
            .lab
            .as_mut()
            .ok_or_else(|| StepError::Error("not initialised".into()))?;
        lab.set_time(t);
        lab.step(&self.inputs, h).map_err(StepError::Error)?;
        lab.set_time(t + h);
        Ok(())
    }

    fn serialize(&self, w: &mut StateWriter) {
        let p = &self.params;
        w.write_bool(p.uncertain);
        w.write_u64(p.plant_seed);
        w.write_bool(p.noise);
        w.write_u64(p.noise_seed);
        w.write_f64s(&[
            p.noise_std_mm,
            p.noise_sample_time_s,
            p.estimator_q,
            p.force_sample_time_s,
        ]);
        w.write_i32(p.estimator as i32);
        w.write_f64s(&[
            p.uncertainty.h1_zeros,
            p.uncertainty.h1_poles,
            p.uncertainty.h2,
            p.uncertainty.frame,
        ]);
        w.write_f64s(
            &(0..PLANT_PARAMETER_NAMES.len())
                .map(|i| p.nominal.get(i).expect("index"))
                .collect::<Vec<_>>(),
        );
        w.write_f64s(&self.inputs.u);
        w.write_f64(self.t0);
        w.write_bool(self.lab.is_some());
        if let Some(lab) = &self.lab {
            w.write_f64s(&lab.save_state());
        }
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        let mut p = LabParams {
            uncertain: r.read_bool()?,
            plant_seed: r.read_u64()?,
            noise: r.read_bool()?,
            noise_seed: r.read_u64()?,
            ..LabParams::default()
        };
        let f = r.read_f64s()?;
        let e = r.read_i32()?;
        let unc = r.read_f64s()?;
        let nominal = r.read_f64s()?;
        let u = r.read_f64s()?;
        if f.len() != 4
            || unc.len() != 4
            || nominal.len() != PLANT_PARAMETER_NAMES.len()
            || u.len() != 2
        {
            return Err("plant state: a parameter block has the wrong length".into());
        }
        p.noise_std_mm = f[0];
        p.noise_sample_time_s = f[1];
        p.estimator_q = f[2];
        p.force_sample_time_s = f[3];
        p.estimator = if e == 1 {
            Estimator::Kalman
        } else {
            Estimator::Raw
        };
        p.uncertainty.h1_zeros = unc[0];
        p.uncertainty.h1_poles = unc[1];
        p.uncertainty.h2 = unc[2];
        p.uncertainty.frame = unc[3];
        for (i, v) in nominal.iter().enumerate() {
            p.nominal.set(i, *v);
        }
        let t0 = r.read_f64()?;
        self.lab = if r.read_bool()? {
            let state = r.read_f64s()?;
            let mut lab = match &self.lab {
                Some(l) if *l.params() == p => l.clone(),
                _ => Laboratory::new(&p)?,
            };
            lab.restore_state(&state)?;
            Some(lab)
        } else {
            None
        };
        self.params = p;
        self.inputs = LabInputs { u: [u[0], u[1]] };
        self.t0 = t0;
        Ok(())
    }
}

//! The marths_plant FMU: variable table and [`Model`] implementation (docs/interfaces.md).
//!
//! The plant (nominal or a seeded sample of the benchmark's uncertainty model) is discretised
//! exactly (zero-order hold) for whatever communication step the host uses (a step within the
//! rounding of an integer-nanosecond clock of n or 1/n noise sample times is taken as exactly
//! that); the sensor noise is sampled at its own period and held in between, as a pure function
//! of (noise_seed, sample index). Outputs that would not be finite (the estimated strokes outside
//! the coupler's kinematic range) are errors, never values.

use crate::laboratory::{Estimator, LabInputs, LabOutputs, LabParams, Laboratory};
use marths_benchmark::plant_parameters::{PLANT_PARAMETER_NAMES, PlantParameters};
use marths_benchmark::{DEFAULT_STOP_TIME_S, DT_S};
use marths_fmi2::{
    Context, DefaultExperiment, Experiment, Model, SampleTime, StateReader, StateWriter, StepError,
    StepSizes, Table, Type, Variable, model_info, store,
};
use std::sync::LazyLock;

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

/// The model's page of `documentation/index.html` (what it models, how to connect it).
const ABOUT: &str = include_str!("../doc/about.html");

static TABLE: LazyLock<Table<PlantFmu, LabOutputs>> = LazyLock::new(|| {
    let run = DefaultExperiment::fixed_step(DEFAULT_STOP_TIME_S, DT_S);
    let info = model_info!("marths_plant", StepSizes::Any, ABOUT);
    let mut t = Table::<PlantFmu, LabOutputs>::new(info.with_default_experiment(run));
    let d = LabParams::default();
    t.boolean(
        Variable::parameter("uncertain", Type::boolean(d.uncertain)).description(
            "sample a perturbed plant (benchmark uncertainty model) instead of the nominal one",
        ),
        |m| m.params.uncertain,
        |m, v| store(&mut m.params.uncertain, v),
    )
    .integer(
        Variable::parameter(
            "plant_seed",
            Type::integer_in(d.plant_seed as i32, 0, i32::MAX),
        )
        .description("seed of that sample"),
        |m| m.params.plant_seed as i32,
        |m, v| store(&mut m.params.plant_seed, v as u64),
    )
    .boolean(
        Variable::parameter("noise", Type::boolean(d.noise))
            .description("add sensor noise to x_meas"),
        |m| m.params.noise,
        |m, v| store(&mut m.params.noise, v),
    )
    .integer(
        Variable::parameter(
            "noise_seed",
            Type::integer_in(d.noise_seed as i32, 0, i32::MAX),
        )
        .description("seed of the sensor noise"),
        |m| m.params.noise_seed as i32,
        |m, v| store(&mut m.params.noise_seed, v as u64),
    )
    .real(
        Variable::parameter("noise_std", Type::real(d.noise_std_mm).unit("mm").min(0.0))
            .description("noise standard deviation per sample"),
        |m| m.params.noise_std_mm,
        |m, v| store(&mut m.params.noise_std_mm, v),
    )
    .real(
        Variable::parameter(
            "noise_sample_time",
            Type::real(d.noise_sample_time_s).unit("s").min(0.0),
        )
        .description("period of the noise samples (held in between)"),
        |m| m.params.noise_sample_time_s,
        |m, v| {
            store(
                &mut m.params.noise_sample_time_s,
                positive("noise_sample_time", v)?,
            )
        },
    )
    .integer(
        Variable::parameter("estimator", Type::integer_in(d.estimator as i32, 0, 1)).description(
            "how x_act_est is estimated: 0 the raw measurement, \
             1 a steady-state Kalman estimator on the nominal plant",
        ),
        |m| m.params.estimator as i32,
        |m, v| {
            let estimator = if v == 1 {
                Estimator::Kalman
            } else {
                Estimator::Raw
            };
            store(&mut m.params.estimator, estimator)
        },
    )
    .real(
        Variable::parameter(
            "estimator_q",
            Type::real(d.estimator_q).unit("mm2").min(0.0),
        )
        .description("the Kalman estimator's process-noise variance on the command"),
        |m| m.params.estimator_q,
        |m, v| store(&mut m.params.estimator_q, v),
    )
    .real(
        Variable::parameter(
            "force_sample_time",
            Type::real(d.force_sample_time_s).unit("s").min(0.0),
        )
        .description(
            "period of the specimen's backward differences (the force is held in between)",
        ),
        |m| m.params.force_sample_time_s,
        |m, v| {
            store(
                &mut m.params.force_sample_time_s,
                positive("force_sample_time", v)?,
            )
        },
    );
    t.real(
        Variable::parameter("unc_h1_zeros", Type::real(d.uncertainty.h1_zeros).min(0.0))
            .description("relative standard deviation of the H11/H21 zeros"),
        |m| m.params.uncertainty.h1_zeros,
        |m, v| {
            store(
                &mut m.params.uncertainty.h1_zeros,
                relative_sd("unc_h1_zeros", v)?,
            )
        },
    )
    .real(
        Variable::parameter("unc_h1_poles", Type::real(d.uncertainty.h1_poles).min(0.0))
            .description("relative standard deviation of the H11/H21 real poles"),
        |m| m.params.uncertainty.h1_poles,
        |m, v| {
            store(
                &mut m.params.uncertainty.h1_poles,
                relative_sd("unc_h1_poles", v)?,
            )
        },
    )
    .real(
        Variable::parameter("unc_h2", Type::real(d.uncertainty.h2).min(0.0)).description(
            "relative standard deviation of the H12 and H22 zeros and the H12/H22 real poles",
        ),
        |m| m.params.uncertainty.h2,
        |m, v| store(&mut m.params.uncertainty.h2, relative_sd("unc_h2", v)?),
    )
    .real(
        Variable::parameter("unc_frame", Type::real(d.uncertainty.frame).min(0.0))
            .description("relative standard deviation of the frame pole pair"),
        |m| m.params.uncertainty.frame,
        |m, v| {
            store(
                &mut m.params.uncertainty.frame,
                relative_sd("unc_frame", v)?,
            )
        },
    );
    for (i, (name, desc)) in PLANT_PARAMETER_NAMES.into_iter().enumerate() {
        let ty = Type::real(d.nominal.get(i).expect("index"));
        t.real(
            Variable::parameter(name, PlantParameters::unit(i).map_or(ty, |u| ty.unit(u)))
                .description(desc),
            move |m| m.params.nominal.get(i).expect("index"),
            move |m, v| {
                m.params.nominal.set(i, v);
                Ok(())
            },
        );
    }
    for (i, (name, (_, desc))) in ACTUAL_NAMES
        .into_iter()
        .zip(PLANT_PARAMETER_NAMES)
        .enumerate()
    {
        let ty = Type::REAL;
        t.real_computed(
            Variable::calculated_parameter(
                name,
                PlantParameters::unit(i).map_or(ty, |u| ty.unit(u)),
            )
            .description(desc),
            move |m| Ok(m.built()?.plant_parameters().get(i).expect("index")),
        );
    }
    for (i, (name, desc)) in [("u_1", "actuator 1 command"), ("u_2", "actuator 2 command")]
        .into_iter()
        .enumerate()
    {
        t.real(
            Variable::input(name, Type::real(0.0).unit("mm")).description(desc),
            move |m| m.inputs.u[i],
            move |m, v| store(&mut m.inputs.u[i], v),
        );
    }
    t.output(
        Variable::output("x_meas_1", Type::REAL.unit("mm")).depends_on(&[]).description("measured actuator 1 displacement"),
        |o| o.x_meas[0],
    )
    .output(
        Variable::output("x_meas_2", Type::REAL.unit("mm")).depends_on(&[]).description("measured actuator 2 displacement"),
        |o| o.x_meas[1],
    )
    .output(
        Variable::output("x_act_est_1", Type::REAL.unit("mm")).depends_on(&[]).description("estimated actuator 1 displacement"),
        |o| o.x_act_est[0],
    )
    .output(
        Variable::output("x_act_est_2", Type::REAL.unit("mm")).depends_on(&[]).description("estimated actuator 2 displacement"),
        |o| o.x_act_est[1],
    )
    .output(
        Variable::output("x_est", Type::REAL.unit("mm")).depends_on(&[]).description("interface displacement reconstructed from the estimate"),
        |o| o.x_est_mm,
    )
    .output(
        Variable::output("theta_est", Type::REAL.unit("rad")).depends_on(&[]).description("interface rotation reconstructed from the estimate"),
        |o| o.theta_est_rad,
    )
    .output(
        Variable::output("f_x", Type::REAL.unit("N")).depends_on(&[]).description("specimen restoring force on equation 27 (NS sign convention)"),
        |o| o.force.f_x,
    )
    .output(
        Variable::output("m_j7", Type::REAL.unit("N.m")).depends_on(&[]).description("specimen moment on equation 21"),
        |o| o.force.m_j7,
    )
    .output(
        Variable::output("m_j6", Type::REAL.unit("N.m")).depends_on(&[]).description("specimen moment on equation 29"),
        |o| o.force.m_j6,
    )
    .output(
        Variable::output("v_1", Type::REAL.unit("V"))
            .depends_on(&["u_1"])
            .description("command voltage of actuator 1 (limit +-3.8 V)"),
        |o| o.v[0],
    )
    .output(
        Variable::output("v_2", Type::REAL.unit("V"))
            .depends_on(&["u_2"])
            .description("command voltage of actuator 2 (limit +-3.8 V)"),
        |o| o.v[1],
    )
    .boolean(
        Variable::parameter("saturate_command", Type::boolean(d.saturate_command)).description(
            "drive the valves with the commands clipped at +-3.8 V, as a real rig would (v_i still shows the commanded voltage)",
        ),
        |m| m.params.saturate_command,
        |m, v| store(&mut m.params.saturate_command, v),
    );
    t
});

/// `value` if it is < 0.5 (the table has it >= 0), else a message naming the coefficient.
fn relative_sd(name: &str, value: f64) -> Result<f64, String> {
    if value < 0.5 {
        Ok(value)
    } else {
        let v = marths_fmi2::readable(value);
        Err(format!(
            "{name} = {v}: a relative standard deviation must be < 0.5"
        ))
    }
}

/// `value` if it is > 0, else a message naming the parameter.
fn positive(name: &str, value: f64) -> Result<f64, String> {
    if value > 0.0 {
        Ok(value)
    } else {
        Err(format!("{name} = {value} s must be > 0"))
    }
}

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
    fn built(&mut self) -> Result<&mut Laboratory, String> {
        if self.lab.is_none() {
            let mut lab = Laboratory::new(&self.params)?;
            lab.set_time(self.t0);
            self.lab = Some(lab);
        }
        Ok(self.lab.as_mut().expect("just built"))
    }
}

impl Model for PlantFmu {
    type Outputs = LabOutputs;

    fn table() -> &'static Table<Self, LabOutputs> {
        &TABLE
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        Ok(Self {
            params: LabParams::default(),
            inputs: LabInputs::default(),
            t0: 0.0,
            lab: None,
        })
    }

    fn evaluate(&mut self) -> Result<LabOutputs, String> {
        let inputs = self.inputs;
        let lab = self.built()?;
        let o = lab.evaluate(&inputs);
        lab.check_outputs(&o)?;
        Ok(o)
    }

    fn parameters_changed(&mut self) {
        self.lab = None;
    }

    fn sample_time(&self) -> SampleTime {
        SampleTime {
            seconds: self.params.noise_sample_time_s,
            parameter: "noise_sample_time",
        }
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
        // A step over several sensor or force samples is taken sample by sample, with the commands
        // held, so that noise and force are sampled at each of their instants.
        let periods = [
            self.params.noise_sample_time_s,
            self.params.force_sample_time_s,
        ];
        let end = t + h;
        let mut now = t;
        loop {
            let next_sample = periods
                .iter()
                .map(|&p| ((now / p + 1e-9).floor() + 1.0) * p)
                .fold(f64::INFINITY, f64::min);
            let to = if next_sample < end - 1e-9 * h {
                next_sample
            } else {
                end
            };
            lab.set_time(now);
            lab.step(&self.inputs, to - now).map_err(StepError::Error)?;
            now = to;
            if to == end {
                break;
            }
        }
        lab.set_time(end);
        if !lab.state_is_finite() {
            return Err(StepError::Error(format!(
                "the plant's state became non-finite at t = {} s (commands u_1 = {} mm, u_2 = {} mm)",
                t + h,
                self.inputs.u[0],
                self.inputs.u[1]
            )));
        }
        Ok(())
    }

    fn serialize(&self, w: &mut StateWriter) {
        // The parameters and inputs are the table's: the layer saves them.
        w.write_f64(self.t0);
        w.write_bool(self.lab.is_some());
        if let Some(lab) = &self.lab {
            w.write_f64s(&lab.save_state());
        }
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        let t0 = r.read_f64()?;
        self.lab = if r.read_bool()? {
            let state = r.read_f64s()?;
            let mut lab = match self.lab.take() {
                Some(l) if *l.params() == self.params => l,
                _ => Laboratory::new(&self.params)?,
            };
            lab.restore_state(&state)?;
            Some(lab)
        } else {
            None
        };
        self.t0 = t0;
        Ok(())
    }
}

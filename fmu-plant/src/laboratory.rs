//! The virtual laboratory: two servo-hydraulic actuators on the specimen through the coupler,
//! with displacement sensors, the interface reconstruction and the specimen's restoring force.
//!
//! At communication point t_k with committed plant state x_k:
//! `x_meas = C x_k + noise_j` (sensor sample `j` of period `noise_sample_time`, held in between),
//! `x_est_i` = the measurement or a steady-state Kalman estimate, `(x, theta)` from the coupler
//! kinematics, the specimen force from that displacement (updated every `force_sample_time`), and
//! the command voltages from the inputs `u`. `doStep(t_k, h)` advances `x_{k+1} = Ad(h) x_k + Bd(h) u_k`
//! (exact zero-order hold: the command is held over the step).

use crate::uncertainty::{NoiseSource, UncertaintyCoefficients, sample_plant};
use marths_benchmark::plant_parameters::PlantParameters;
use marths_benchmark::{COMMAND_VOLTAGE, Coupler, InterfaceForce, SensorNoise, Specimen};
use marths_control::discretize::{Method, c2d};
use marths_control::kernels::gemv_columns;
use marths_control::lqg::kalman;
use marths_control::{Mat, StateSpace};
use nalgebra::DVector;

/// How the actuator displacements used for the interface are estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Estimator {
    /// The raw measurement.
    Raw = 0,
    /// A steady-state Kalman estimator on the nominal plant.
    Kalman = 1,
}

/// The laboratory's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct LabParams {
    /// Simulate a plant sampled from the benchmark's uncertainty model (seeded by `plant_seed`)
    /// instead of the nominal one (FMU parameter `uncertain`; docs/benchmark.md "Uncertainty").
    pub uncertain: bool,
    /// Seed of the ChaCha20 generator that draws the nine standard normals of the sampled plant
    /// (FMU parameter `plant_seed`; `marths reproduce` gives trial n the seed n).
    pub plant_seed: u64,
    /// Add sensor noise to the measured displacements (FMU parameter `noise`).
    pub noise: bool,
    /// Seed of the sensor noise: sample j is a pure function of (seed, j), see
    /// [`noise_sample`](crate::uncertainty::noise_sample) (FMU parameter `noise_seed`; the
    /// benchmark's nominal run uses 123).
    pub noise_seed: u64,
    /// Standard deviation of one noise sample per actuator (mm): the benchmark's
    /// sqrt(1.5e-7 mm^2 s / dt) = 0.0123935 mm (FMU parameter `noise_std`; docs/benchmark.md
    /// "Sensor noise").
    pub noise_std_mm: f64,
    /// Period of the noise samples (s), each held until the next; the benchmark's dt = 1/1024 s
    /// (FMU parameter `noise_sample_time`). Also the step size the plant is first discretised for.
    pub noise_sample_time_s: f64,
    /// How `x_act_est` (and so the interface estimate) is formed from the measurements (FMU
    /// parameter `estimator`).
    pub estimator: Estimator,
    /// Drive the actuators with the commands clipped to the valves' +-3.8 V (FMU parameter
    /// `saturate_command`; off in the benchmark, whose realizability check only reads the
    /// voltages).
    pub saturate_command: bool,
    /// Process-noise intensity on the command for the Kalman estimator (mm^2).
    pub estimator_q: f64,
    /// Period of the specimen's backward differences (s); the force is held in between.
    pub force_sample_time_s: f64,
    /// The nominal plant's zero-pole-gain data (the FMU's `plant_*` parameters); the benchmark's
    /// identified plant by default (docs/benchmark.md "Control plant").
    pub nominal: PlantParameters,
    /// Relative standard deviations of the perturbation of zeros and poles when `uncertain` (the
    /// FMU's `unc_*` parameters).
    pub uncertainty: UncertaintyCoefficients,
}

impl Default for LabParams {
    fn default() -> Self {
        let noise = SensorNoise::benchmark();
        Self {
            uncertain: false,
            plant_seed: 1,
            noise: true,
            noise_seed: 123,
            noise_std_mm: noise.std_mm,
            noise_sample_time_s: noise.sample_time_s,
            estimator: Estimator::Raw,
            saturate_command: false,
            estimator_q: 0.1,
            force_sample_time_s: marths_benchmark::DT_S,
            nominal: PlantParameters::benchmark(),
            uncertainty: UncertaintyCoefficients::benchmark(),
        }
    }
}

/// Inputs (mm).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LabInputs {
    /// The actuator commands u_1, u_2 (mm), held over the next step.
    pub u: [f64; 2],
}

/// Outputs at one communication point.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LabOutputs {
    /// Measured actuator displacements, mm.
    pub x_meas: [f64; 2],
    /// Estimated actuator displacements, mm.
    pub x_act_est: [f64; 2],
    /// Interface displacement (mm) that the coupler kinematics rebuild from the estimate.
    pub x_est_mm: f64,
    /// Interface rotation (rad, counter-clockwise positive) rebuilt from the estimate.
    pub theta_est_rad: f64,
    /// Specimen force and moments in the NS sign convention (N, N m).
    pub force: InterfaceForce,
    /// Command voltages (V).
    pub v: [f64; 2],
}

/// A zero-order-hold discretisation kept for the last step size.
#[derive(Debug, Clone, PartialEq)]
struct Discrete {
    h: f64,
    ad: Mat,
    bd: Mat,
}

#[derive(Debug, Clone, PartialEq)]
struct KalmanEstimator {
    nominal: StateSpace,
    q: f64,
    r: f64,
    h: f64,
    ad: Mat,
    bd: Mat,
    m: Mat,
    /// Predicted state x[k|k-1].
    x_pred: DVector<f64>,
    /// Current estimate x[k|k] (from the last evaluation).
    x_curr: DVector<f64>,
    /// Work buffers: innovation and estimated output.
    innov: DVector<f64>,
    y_est: DVector<f64>,
}

impl KalmanEstimator {
    fn new(nominal: StateSpace, q: f64, r: f64, h: f64) -> Result<Self, String> {
        let n = nominal.nstates();
        let mut k = Self {
            nominal,
            q,
            r,
            h: 0.0,
            ad: Mat::zeros(0, 0),
            bd: Mat::zeros(0, 0),
            m: Mat::zeros(0, 0),
            x_pred: DVector::zeros(n),
            x_curr: DVector::zeros(n),
            innov: DVector::zeros(2),
            y_est: DVector::zeros(2),
        };
        k.redesign(h)?;
        Ok(k)
    }

    fn redesign(&mut self, h: f64) -> Result<(), String> {
        let d = c2d(&self.nominal, h, Method::Zoh).map_err(|e| e.to_string())?;
        let (m, _) = kalman(
            &d.a,
            &d.b,
            &d.c,
            &(Mat::identity(2, 2) * self.q),
            &(Mat::identity(2, 2) * self.r),
        )
        .map_err(|e| format!("Kalman estimator: {e}"))?;
        self.h = h;
        self.ad = d.a;
        self.bd = d.b;
        self.m = m;
        Ok(())
    }
}

/// The laboratory with its state.
#[derive(Debug, Clone, PartialEq)]
pub struct Laboratory {
    params: LabParams,
    /// The plant actually simulated (nominal or sampled).
    plant_params: PlantParameters,
    plant: StateSpace,
    disc: Discrete,
    x: DVector<f64>,
    x_next: DVector<f64>,
    u: DVector<f64>,
    /// Work buffer for C x.
    y: DVector<f64>,
    kalman: Option<KalmanEstimator>,
    coupler: Coupler,
    specimen: Specimen,
    /// Force-sample index of the last committed specimen update and the force held since.
    force_index: Option<u64>,
    held_force: InterfaceForce,
    time_s: f64,
    outputs: LabOutputs,
    /// The sensor-noise generator of `params.noise_seed`.
    noise_source: NoiseSource,
    /// Bits of the time that `outputs` were evaluated for (all but the voltages, which depend on
    /// the inputs alone); cleared when the state changes at the same time (a step, a restore).
    evaluated: Option<u64>,
}

impl Laboratory {
    /// Builds the laboratory at rest (plant state zero, time 0) for `params`: validates them,
    /// samples the plant when `uncertain`, realises and discretises it with a zero-order hold,
    /// designs the Kalman estimator if chosen, and evaluates the outputs for zero commands. `Err`
    /// says which parameter is out of range or why the plant is unusable.
    pub fn new(params: &LabParams) -> Result<Self, String> {
        let p = params;
        for (name, v, max) in [
            ("noise_std", p.noise_std_mm, 100.0),
            ("estimator_q", p.estimator_q, 1e6),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                let (v, max) = (marths_fmi2::readable(v), marths_fmi2::readable(max));
                return Err(format!("{name} = {v} must be within [0, {max}]"));
            }
        }
        for (name, v) in [
            ("noise_sample_time", p.noise_sample_time_s),
            ("force_sample_time", p.force_sample_time_s),
        ] {
            if !(1e-6..=1.0).contains(&v) {
                let v = marths_fmi2::readable(v);
                return Err(format!("{name} = {v} s must be within [1e-6, 1] s"));
            }
        }
        p.nominal.validate()?;
        p.uncertainty.validate()?;
        let plant_params = if p.uncertain {
            sample_plant(&p.nominal, &p.uncertainty, p.plant_seed)
        } else {
            p.nominal
        };
        let plant = plant_params
            .to_nominal()
            .state_space()
            .map_err(|e| format!("plant realisation: {e}"))?;
        if !plant.is_stable()
            || !plant
                .dc_gain()
                .is_ok_and(|g| g.iter().all(|v| v.is_finite() && v.abs() < 1e6))
        {
            return Err("the plant parameters give an unusable plant (unstable, or static gains beyond 1e6): check the plant_* values".into());
        }
        let h0 = p.noise_sample_time_s;
        let d = c2d(&plant, h0, Method::Zoh).map_err(|e| e.to_string())?;
        let kalman = match p.estimator {
            Estimator::Raw => None,
            Estimator::Kalman => {
                if p.estimator_q <= 0.0 {
                    return Err("estimator_q must be > 0 for the Kalman estimator".into());
                }
                let r = if p.noise && p.noise_std_mm > 0.0 {
                    p.noise_std_mm.powi(2)
                } else {
                    1e-12
                };
                let nominal = p
                    .nominal
                    .to_nominal()
                    .state_space()
                    .map_err(|e| e.to_string())?;
                Some(KalmanEstimator::new(nominal, p.estimator_q, r, h0)?)
            }
        };
        let n = plant.nstates();
        let mut lab = Self {
            params: p.clone(),
            plant_params,
            disc: Discrete {
                h: h0,
                ad: d.a,
                bd: d.b,
            },
            plant,
            x: DVector::zeros(n),
            x_next: DVector::zeros(n),
            u: DVector::zeros(2),
            y: DVector::zeros(2),
            kalman,
            coupler: Coupler::benchmark(),
            specimen: Specimen::new(),
            force_index: None,
            held_force: InterfaceForce::ZERO,
            time_s: 0.0,
            outputs: LabOutputs::default(),
            noise_source: NoiseSource::new(p.noise_seed),
            evaluated: None,
        };
        lab.evaluate(&LabInputs::default());
        Ok(lab)
    }

    /// The parameters the laboratory was built with.
    pub fn params(&self) -> &LabParams {
        &self.params
    }

    /// The plant that is simulated (the sample, when uncertain).
    pub fn plant_parameters(&self) -> &PlantParameters {
        &self.plant_params
    }

    /// The continuous state-space realisation of the simulated plant (commands in mm to actuator
    /// displacements in mm).
    pub fn plant(&self) -> &StateSpace {
        &self.plant
    }

    /// The time of the current communication point (s).
    pub fn time(&self) -> f64 {
        self.time_s
    }

    /// Sets the time of the first communication point (fmi2SetupExperiment's start time).
    pub fn set_start_time(&mut self, t0: f64) {
        self.time_s = t0;
    }

    fn sample_index(t: f64, period: f64) -> u64 {
        // `as` truncates toward zero and saturates (negative and NaN give 0): the floor of a
        // non-negative value without a libm call.
        (t / period + 1e-9) as u64
    }

    /// Outputs at the current time for `inputs` (no state change).
    pub fn evaluate(&mut self, inputs: &LabInputs) -> LabOutputs {
        let applied = if self.params.saturate_command {
            COMMAND_VOLTAGE.saturate(inputs.u)
        } else {
            inputs.u
        };
        self.u.copy_from_slice(&applied);
        // Repeated evaluations of the same point (a host reading outputs, then stepping, or reading
        // the voltages again after setting the commands) only redo what depends on the commands.
        if self.evaluated != Some(self.time_s.to_bits()) {
            self.evaluate_state();
        }
        self.outputs.v = COMMAND_VOLTAGE.volts(inputs.u);
        self.outputs
    }

    /// The outputs that depend on the state and the time only (all but the voltages).
    fn evaluate_state(&mut self) {
        output(&mut self.y, &self.plant.c, &self.x);
        let y = &self.y;
        let noise = if self.params.noise && self.params.noise_std_mm > 0.0 {
            // A pure function of (seed, sample index); the source draws each sample once.
            let n = self.noise_source.sample(Self::sample_index(
                self.time_s,
                self.params.noise_sample_time_s,
            ));
            [
                n[0] * self.params.noise_std_mm,
                n[1] * self.params.noise_std_mm,
            ]
        } else {
            [0.0; 2]
        };
        let x_meas = [y[0] + noise[0], y[1] + noise[1]];
        let x_act_est = match &mut self.kalman {
            None => x_meas,
            Some(k) => {
                // x[k|k] = x[k|k-1] + M (y - C x[k|k-1]), without allocating.
                let c = &k.nominal.c;
                k.innov.copy_from_slice(&x_meas);
                k.innov.gemv(-1.0, c, &k.x_pred, 1.0);
                k.x_curr.copy_from(&k.x_pred);
                k.x_curr.gemv(1.0, &k.m, &k.innov, 1.0);
                output(&mut k.y_est, c, &k.x_curr);
                [k.y_est[0], k.y_est[1]]
            }
        };
        let (x_m, theta) = self.coupler.interface_from_actuators(x_act_est);
        let fi = Self::sample_index(self.time_s, self.params.force_sample_time_s);
        let force = if self.force_index != Some(fi) {
            self.specimen
                .force(x_m, theta, self.params.force_sample_time_s)
        } else {
            self.held_force
        };
        self.outputs = LabOutputs {
            x_meas,
            x_act_est,
            x_est_mm: 1000.0 * x_m,
            theta_est_rad: theta,
            force,
            v: self.outputs.v,
        };
        self.evaluated = Some(self.time_s.to_bits());
    }

    /// The outputs of the last [`Laboratory::evaluate`] (no recomputation).
    pub fn outputs(&self) -> LabOutputs {
        self.outputs
    }

    /// `Err` naming the outputs and the reason when `outputs` (from [`Laboratory::evaluate`]) are
    /// not all finite: the only way is estimated strokes whose difference is beyond the coupler's
    /// kinematic range, where the interface displacement has no solution.
    pub fn check_outputs(&self, outputs: &LabOutputs) -> Result<(), String> {
        let o = outputs;
        let values = [
            o.x_meas[0],
            o.x_meas[1],
            o.x_act_est[0],
            o.x_act_est[1],
            o.x_est_mm,
            o.theta_est_rad,
            o.force.f_x,
            o.force.m_j7,
            o.force.m_j6,
            o.v[0],
            o.v[1],
        ];
        if values.iter().all(|v| v.is_finite()) {
            return Ok(());
        }
        let [x1, x2] = o.x_act_est;
        let limit = self.coupler.stroke_difference_limit_mm();
        if (x1 - x2).abs() >= limit {
            Err(format!(
                "x_est, theta_est, f_x, m_j7 and m_j6 have no value at t = {} s: the estimated strokes \
                 x1 = {x1} mm and x2 = {x2} mm left the coupler's kinematic range (|x1 - x2| = {} mm, \
                 the coupler allows less than {limit:.1} mm)",
                self.time_s,
                (x1 - x2).abs()
            ))
        } else {
            Err(format!(
                "the plant's outputs are not finite at t = {} s (x_meas = {:?} mm, x_est = {} mm, \
                 theta_est = {} rad, f_x = {} N)",
                self.time_s, o.x_meas, o.x_est_mm, o.theta_est_rad, o.force.f_x
            ))
        }
    }

    /// Whether the plant's (and the estimator's) state is finite.
    pub fn state_is_finite(&self) -> bool {
        self.x.iter().all(|v| v.is_finite())
            && self
                .kalman
                .as_ref()
                .is_none_or(|k| k.x_pred.iter().all(|v| v.is_finite()))
    }

    /// Commits the current point (evaluated with `inputs`) and advances by `h` seconds.
    pub fn step(&mut self, inputs: &LabInputs, h: f64) -> Result<(), String> {
        if !(h.is_finite() && h > 0.0) {
            return Err(format!("step size {h} must be finite and > 0"));
        }
        let out = self.evaluate(inputs);
        // Nothing non-finite is committed (the specimen's history would keep it for good).
        self.check_outputs(&out)?;
        self.evaluated = None; // the state changes from here
        let fi = Self::sample_index(self.time_s, self.params.force_sample_time_s);
        if self.force_index != Some(fi) {
            self.held_force = self.specimen.step(
                out.x_est_mm / 1000.0,
                out.theta_est_rad,
                self.params.force_sample_time_s,
            );
            self.force_index = Some(fi);
        }
        if (self.disc.h - h).abs() > 1e-12 * h {
            if h > 1.0 {
                return Err(format!(
                    "step size {h} s: the plant steps at most 1 s at a time"
                ));
            }
            let d = c2d(&self.plant, h, Method::Zoh).map_err(|e| e.to_string())?;
            self.disc = Discrete {
                h,
                ad: d.a,
                bd: d.b,
            };
        }
        advance(
            &mut self.x_next,
            &self.disc.ad,
            &self.disc.bd,
            &self.x,
            &self.u,
        );
        std::mem::swap(&mut self.x, &mut self.x_next);
        if let Some(k) = &mut self.kalman {
            if (k.h - h).abs() > 1e-12 * h {
                k.redesign(h)?;
            }
            advance(&mut k.x_pred, &k.ad, &k.bd, &k.x_curr, &self.u);
        }
        self.time_s += h;
        Ok(())
    }

    /// Sets the time directly (the FMI layer keeps time as t0 + n h).
    pub fn set_time(&mut self, t: f64) {
        self.time_s = t;
    }

    /// The run-time state as numbers, for FMU-state serialisation.
    pub fn save_state(&self) -> Vec<f64> {
        let mut v = vec![self.time_s, self.force_index.map_or(-1.0, |i| i as f64)];
        v.extend_from_slice(self.x.as_slice());
        v.extend_from_slice(self.u.as_slice());
        let f = self.held_force;
        v.extend_from_slice(&[f.f_x, f.m_j7, f.m_j6]);
        let s = self.specimen.state();
        v.extend_from_slice(&s.u5);
        v.extend_from_slice(&s.du5);
        if let Some(k) = &self.kalman {
            v.extend_from_slice(k.x_pred.as_slice());
            v.extend_from_slice(k.x_curr.as_slice());
        }
        v
    }

    /// Restores a state saved by [`save_state`](Self::save_state) on a laboratory built from the
    /// same parameters.
    pub fn restore_state(&mut self, v: &[f64]) -> Result<(), String> {
        self.evaluated = None;
        let n = self.x.len();
        let spec_len = 10;
        let kal = self.kalman.as_ref().map_or(0, |k| 2 * k.x_pred.len());
        let need = 2 + n + 2 + 3 + spec_len + kal;
        if v.len() != need {
            return Err(format!("plant state: {} numbers, expected {need}", v.len()));
        }
        self.time_s = v[0];
        self.force_index = if v[1] < 0.0 { None } else { Some(v[1] as u64) };
        self.x.copy_from_slice(&v[2..2 + n]);
        self.u.copy_from_slice(&v[2 + n..4 + n]);
        self.held_force = InterfaceForce {
            f_x: v[4 + n],
            m_j7: v[5 + n],
            m_j6: v[6 + n],
        };
        let mut spec = marths_benchmark::SpecimenState::default();
        spec.u5.copy_from_slice(&v[7 + n..12 + n]);
        spec.du5.copy_from_slice(&v[12 + n..17 + n]);
        self.specimen.set_state(spec);
        if let Some(k) = &mut self.kalman {
            let m = k.x_pred.len();
            let o = 7 + n + spec_len;
            k.x_pred.copy_from_slice(&v[o..o + m]);
            k.x_curr.copy_from_slice(&v[o + m..o + 2 * m]);
        }
        let u = [self.u[0], self.u[1]];
        self.evaluate(&LabInputs { u });
        Ok(())
    }
}

/// `y = Ad x + Bd u` (the plant's step and the Kalman estimator's prediction). For the
/// benchmark's plant (8 states, 2 commands) in fixed-size arrays that the compiler unrolls
/// ([`gemv_columns`]), otherwise with nalgebra; the same bits either way.
fn advance(y: &mut DVector<f64>, ad: &Mat, bd: &Mat, x: &DVector<f64>, u: &DVector<f64>) {
    if let (Ok(x8), Ok(u2), (8, 8), (8, 2)) = (
        <&[f64; 8]>::try_from(x.as_slice()),
        <&[f64; 2]>::try_from(u.as_slice()),
        ad.shape(),
        bd.shape(),
    ) && y.len() == 8
    {
        let ax = gemv_columns::<8, 8>(ad.as_slice(), x8, None);
        y.as_mut_slice()
            .copy_from_slice(&gemv_columns::<8, 2>(bd.as_slice(), u2, Some(ax)));
    } else {
        y.gemv(1.0, ad, x, 0.0);
        y.gemv(1.0, bd, u, 1.0);
    }
}

/// `y = C x` for the displacements (2 x 8 for the benchmark's plant, as [`advance`]).
fn output(y: &mut DVector<f64>, c: &Mat, x: &DVector<f64>) {
    if let (Ok(x8), (2, 8)) = (<&[f64; 8]>::try_from(x.as_slice()), c.shape())
        && y.len() == 2
    {
        y.as_mut_slice()
            .copy_from_slice(&gemv_columns::<2, 8>(c.as_slice(), x8, None));
    } else {
        y.gemv(1.0, c, x, 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fixed_size_step_gives_the_bits_of_nalgebras_two_gemv_calls() {
        let mut seed = 0x2545_F491_4F6C_DD1Du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..20 {
            let d = Discrete {
                h: 1e-3,
                ad: Mat::from_fn(8, 8, |_, _| next()),
                bd: Mat::from_fn(8, 2, |_, _| next() * 1e3),
            };
            let x = DVector::from_fn(8, |_, _| next() * 1e-3);
            let u = DVector::from_fn(2, |_, _| next());
            let mut want = DVector::zeros(8);
            want.gemv(1.0, &d.ad, &x, 0.0);
            want.gemv(1.0, &d.bd, &u, 1.0);
            let mut got = DVector::from_element(8, f64::NAN);
            advance(&mut got, &d.ad, &d.bd, &x, &u);
            let bits = |v: &DVector<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want));
            let c = Mat::from_fn(2, 8, |_, _| next());
            let mut want = DVector::zeros(2);
            want.gemv(1.0, &c, &x, 0.0);
            let mut got = DVector::from_element(2, f64::NAN);
            output(&mut got, &c, &x);
            assert_eq!(bits(&got), bits(&want));
        }
    }

    fn quiet() -> LabParams {
        LabParams {
            noise: false,
            ..Default::default()
        }
    }

    #[test]
    fn a_saturated_rig_executes_the_clipped_command_and_reports_the_commanded_voltage() {
        // 40 mm on actuator 1 is 5.07 V: with saturation the rig moves as under the command of
        // exactly 3.8 V, and v_1 still shows the 5.07 V asked for; without, as under 40 mm.
        let cv = marths_benchmark::COMMAND_VOLTAGE;
        let clipped = cv.commands([3.8, 3.8])[0];
        let run = |saturate: bool, u: [f64; 2]| {
            let mut lab = Laboratory::new(&LabParams {
                saturate_command: saturate,
                ..quiet()
            })
            .unwrap();
            for _ in 0..64 {
                lab.step(&LabInputs { u }, marths_benchmark::DT_S).unwrap();
            }
            lab.evaluate(&LabInputs { u })
        };
        let saturated = run(true, [40.0, 1.0]);
        assert_eq!(saturated.x_meas, run(false, [clipped, 1.0]).x_meas);
        assert_ne!(saturated.x_meas, run(false, [40.0, 1.0]).x_meas);
        assert!((saturated.v[0] - cv.volts([40.0, 0.0])[0]).abs() < 1e-15);
        assert!(saturated.v[0] > 5.0);
        // Within the limit, saturation changes nothing, bit for bit.
        assert_eq!(run(true, [10.0, -5.0]), run(false, [10.0, -5.0]));
    }

    #[test]
    fn steady_states_match_the_static_gains() {
        // A long constant command settles at the plant's static gains (0.864/0.140, 0.131/0.926).
        for (input, expected) in [(0usize, [0.86381, 0.13961]), (1, [0.13107, 0.92579])] {
            let mut lab = Laboratory::new(&quiet()).unwrap();
            let mut u = [0.0; 2];
            u[input] = 1.0;
            for _ in 0..4096 {
                lab.step(&LabInputs { u }, marths_benchmark::DT_S).unwrap();
            }
            let y = lab.evaluate(&LabInputs { u }).x_meas;
            for i in 0..2 {
                assert!((y[i] - expected[i]).abs() < 1e-3, "input {input}: {y:?}");
            }
        }
    }

    #[test]
    fn noise_has_the_benchmark_standard_deviation() {
        let mut lab = Laboratory::new(&LabParams::default()).unwrap();
        let n = 20_000;
        let mut s = 0.0;
        for _ in 0..n {
            let y = lab.evaluate(&LabInputs::default()).x_meas;
            s += y[0] * y[0] + y[1] * y[1];
            lab.step(&LabInputs::default(), marths_benchmark::DT_S)
                .unwrap();
        }
        let std = (s / (2.0 * n as f64)).sqrt();
        // 40,000 samples: the standard error of the std is 0.35 %; tolerance 2 %.
        assert!((std - 0.0123935).abs() < 0.02 * 0.0123935, "{std}");
    }

    #[test]
    fn noise_is_held_between_sensor_samples() {
        let mut lab = Laboratory::new(&LabParams::default()).unwrap();
        let first = lab.evaluate(&LabInputs::default()).x_meas;
        lab.step(&LabInputs::default(), 1.0 / 4096.0).unwrap();
        // No input, zero state: x_meas is pure noise, and the sensor has not sampled again.
        assert_eq!(lab.evaluate(&LabInputs::default()).x_meas, first);
        for _ in 0..3 {
            lab.step(&LabInputs::default(), 1.0 / 4096.0).unwrap();
        }
        assert_ne!(lab.evaluate(&LabInputs::default()).x_meas, first);
    }

    #[test]
    fn save_restore_continues_bit_for_bit() {
        for estimator in [Estimator::Raw, Estimator::Kalman] {
            let params = LabParams {
                uncertain: true,
                plant_seed: 5,
                estimator,
                ..Default::default()
            };
            let mut a = Laboratory::new(&params).unwrap();
            let u = |k: usize| LabInputs {
                u: [(k as f64 * 0.05).sin(), 0.3],
            };
            for k in 0..100 {
                a.step(&u(k), marths_benchmark::DT_S).unwrap();
            }
            let saved = a.save_state();
            let mut b = Laboratory::new(&params).unwrap();
            b.restore_state(&saved).unwrap();
            for k in 100..150 {
                assert_eq!(a.evaluate(&u(k)), b.evaluate(&u(k)));
                a.step(&u(k), marths_benchmark::DT_S).unwrap();
                b.step(&u(k), marths_benchmark::DT_S).unwrap();
            }
        }
    }

    #[test]
    fn kalman_estimate_is_closer_to_the_truth_than_the_measurement() {
        let params = LabParams {
            estimator: Estimator::Kalman,
            ..Default::default()
        };
        let mut lab = Laboratory::new(&params).unwrap();
        let (mut e_meas, mut e_est) = (0.0, 0.0);
        for k in 0..8192 {
            let inp = LabInputs {
                u: [2.0 * (k as f64 * 0.01).sin(), -(k as f64 * 0.013).sin()],
            };
            let out = lab.evaluate(&inp);
            let truth = &lab.plant.c * &lab.x;
            if k > 1024 {
                for i in 0..2 {
                    e_meas += (out.x_meas[i] - truth[i]).powi(2);
                    e_est += (out.x_act_est[i] - truth[i]).powi(2);
                }
            }
            lab.step(&inp, marths_benchmark::DT_S).unwrap();
        }
        assert!(
            e_est < 0.8 * e_meas,
            "estimate error {e_est}, measurement error {e_meas}"
        );
    }
}

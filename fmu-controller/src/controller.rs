//! The controller at run time: design at initialisation, then one evaluation and one commit per
//! controller sample.
//!
//! Signal flow at controller sample k (time t_k):
//! `r = PE(x_target)` (RCHP) or `x_target` (other modes), `e = r - x_meas`,
//! `u = K e` (loop shaping; K is the cascade W2 -> Ks -> W1, negated), or `u = LQG(r, x_meas)`,
//! or `u = x_target` (open loop).

use crate::design::plant_ss;
use marths_benchmark::plant_parameters::PlantParameters;
use marths_control::StateSpace;
use marths_control::discretize::{Method, c2d};
use marths_control::extrapolation::Extrapolator;
use marths_control::lqg::{LqgWeights, lqg_tracker};
use marths_control::rchp::{RchpDesign, RchpSpec, Weights};
use marths_control::runtime::StepRuntime;
use marths_fmi2::readable;
use std::sync::Arc;

/// The most actuators a controller drives (a rig file's limit, `marths_rig::MAX_ACTUATORS`).
pub const MAX_ACTUATORS: usize = 8;

/// One number per actuator: the first `n` entries of a fixed-size array (so that a sample's
/// inputs and outputs are `Copy` and allocation-free), the rest zero.
pub type PerActuator = [f64; MAX_ACTUATORS];

/// The plant the controller is designed for.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignPlant {
    /// The benchmark's plant structure with its fourteen parameters (the marths_controller FMU's
    /// `plant_*` parameters): two actuators.
    Benchmark(PlantParameters),
    /// A fixed continuous plant, commands -> measured displacements (a rig file's nominal
    /// plant): as many actuators as it has inputs.
    Fixed(Arc<StateSpace>),
}

impl DesignPlant {
    /// The number of actuators.
    pub fn actuators(&self) -> usize {
        match self {
            DesignPlant::Benchmark(_) => 2,
            DesignPlant::Fixed(g) => g.ninputs(),
        }
    }

    /// The plant as a continuous state space (validated).
    pub fn state_space(&self) -> Result<StateSpace, String> {
        match self {
            DesignPlant::Benchmark(p) => {
                p.validate()?;
                plant_ss(&p.to_nominal()).map_err(|e| format!("design plant: {e}"))
            }
            DesignPlant::Fixed(g) => Ok(StateSpace::clone(g)),
        }
    }
}

/// Controller mode (the FMU's `mode` enumeration).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// u = x_target.
    OpenLoop = 0,
    /// Glover-McFarlane loop shaping alone.
    HInfinity = 1,
    /// Loop shaping + polynomial extrapolation of the target (the paper's method).
    Rchp = 2,
    /// LQG tracker (LQR with integral action + Kalman filter), a reconstruction of the benchmark's
    /// baseline.
    Lqg = 3,
}

impl Mode {
    /// The mode of the FMU's Integer parameter `mode` (0-3), `None` for any other value.
    pub fn from_i32(v: i32) -> Option<Self> {
        Some(match v {
            0 => Self::OpenLoop,
            1 => Self::HInfinity,
            2 => Self::Rchp,
            3 => Self::Lqg,
            _ => return None,
        })
    }
}

/// The extrapolation order of the default design: a quadratic (the paper's is the cubic, eq. 17).
pub const DEFAULT_PE_ORDER: usize = 2;

/// The extrapolation window of the default design (samples): the quadratic least-squares fitted
/// to the last 12 target samples. Chosen from the outer loop's margins and noise gain
/// (docs/realizability.md): the paper's cubic through 4 samples amplifies sensor noise 60 to 80
/// times more, and a cubic over a longer window leaves the outer loop less gain margin.
pub const DEFAULT_PE_WINDOW: usize = 12;

/// How long the reference of the feedback laws fades in from zero at the start of a run, s: a
/// raised cosine over the first quarter second. A target that does not start at rest (a step, or
/// a sine at full speed) would otherwise meet the loop's high-frequency gain at once and command
/// many times its own size in the first samples; the benchmark's targets start at rest, so they
/// pass unchanged (docs/realizability.md, "Starting gently").
pub const DEFAULT_STARTUP_S: f64 = 0.25;

/// Everything the controller is built from (the FMU's parameters).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerParams {
    /// The control law.
    pub mode: Mode,
    /// The loop-shaping weights W1, W2 (the paper's by default).
    pub weights: Weights,
    /// gamma = gamma_factor x gamma_min (1.1 in the paper).
    pub gamma_factor: f64,
    /// Order of the polynomial extrapolation (RCHP; 0 switches it off).
    pub pe_order: usize,
    /// Samples the extrapolating polynomial is fitted to by least squares; at most `pe_order + 1`
    /// (0 included): the Lagrange polynomial through the last `pe_order + 1` samples, the
    /// paper's eq. 17.
    pub pe_window: usize,
    /// Extrapolation horizons (s), one per actuator; 0 = the designed loop's own delay.
    pub pe_delay_s: Vec<f64>,
    /// Band over which the closed loop's delay is averaged to give the horizons tau (rad/s).
    pub delay_band_rad_s: f64,
    /// The controller's own sample time (its doStep size), s.
    pub sample_time_s: f64,
    /// Period of the target samples the extrapolation works on, s; 0 = `sample_time_s`.
    pub target_sample_time_s: f64,
    /// Weights of the LQG tracker (mode LQG).
    pub lqg: LqgWeights,
    /// Fade-in of the feedback laws' reference at the start of a run (raised cosine), s; 0 = none.
    pub startup_s: f64,
    /// The design plant.
    pub plant: DesignPlant,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            mode: Mode::Rchp,
            weights: Weights::paper(),
            gamma_factor: 1.1,
            pe_order: DEFAULT_PE_ORDER,
            pe_window: DEFAULT_PE_WINDOW,
            pe_delay_s: vec![0.0, 0.0],
            delay_band_rad_s: 100.0,
            sample_time_s: marths_benchmark::DT_S,
            target_sample_time_s: 0.0,
            lqg: LqgWeights::default(),
            startup_s: DEFAULT_STARTUP_S,
            plant: DesignPlant::Benchmark(PlantParameters::benchmark()),
        }
    }
}

impl ControllerParams {
    /// The defaults for a fixed design plant: as [`Default`], with one extrapolation horizon per
    /// actuator.
    pub fn for_plant(plant: Arc<StateSpace>) -> Self {
        Self {
            pe_delay_s: vec![0.0; plant.ninputs()],
            plant: DesignPlant::Fixed(plant),
            ..Self::default()
        }
    }

    /// The period of the target samples, s (`target_sample_time_s`, or the controller's own).
    pub fn target_sample_time(&self) -> f64 {
        if self.target_sample_time_s > 0.0 {
            self.target_sample_time_s
        } else {
            self.sample_time_s
        }
    }
}

/// The design's results (the FMU's calculated parameters); zero where a mode has no such quantity.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DesignSummary {
    /// The smallest achievable stability margin's inverse, gamma_min.
    pub gamma_min: f64,
    /// The gamma the controller is synthesised for.
    pub gamma: f64,
    /// The closed loop's mean delay per actuator within the delay band, s.
    pub tau_s: Vec<f64>,
    /// The extrapolation horizon per actuator in target samples (tau / target sample time).
    pub eta: Vec<f64>,
}

/// The control law, its discrete system stepped in modal coordinates where it has them
/// ([`StepRuntime`]).
#[derive(Debug, Clone, PartialEq)]
enum Law {
    OpenLoop,
    /// Loop-shaping controller on e = r - y: the cascade W2 -> Ks -> W1, negated, as one system.
    LoopShaping(StepRuntime),
    /// LQG tracker on [r; y], outputs [u; y_hat].
    Lqg(StepRuntime),
}

impl Law {
    fn runtime(&self) -> Option<&StepRuntime> {
        match self {
            Law::OpenLoop => None,
            Law::LoopShaping(k) | Law::Lqg(k) => Some(k),
        }
    }

    fn runtime_mut(&mut self) -> Option<&mut StepRuntime> {
        match self {
            Law::OpenLoop => None,
            Law::LoopShaping(k) | Law::Lqg(k) => Some(k),
        }
    }
}

/// Inputs at one controller sample (mm): the first n entries, n the number of actuators.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControllerInputs {
    /// The actuators' target displacements from the numerical substructure.
    pub x_target: PerActuator,
    /// The measured actuator displacements.
    pub x_meas: PerActuator,
}

impl ControllerInputs {
    /// Inputs with these targets and measurements (at most [`MAX_ACTUATORS`] each; the rest 0).
    pub fn new(x_target: &[f64], x_meas: &[f64]) -> Self {
        let mut inputs = Self::default();
        inputs.x_target[..x_target.len()].copy_from_slice(x_target);
        inputs.x_meas[..x_meas.len()].copy_from_slice(x_meas);
        inputs
    }
}

/// Outputs at one controller sample (mm): the first n entries, n the number of actuators.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControllerOutputs {
    /// The actuator commands (mm).
    pub u: PerActuator,
    /// The controller's estimate of the actuator displacements (the LQG's Kalman estimate, the
    /// measurement otherwise).
    pub x_hat: PerActuator,
    /// The reference the feedback tracks: the extrapolated target (RCHP), else the target.
    pub reference: PerActuator,
}

/// A designed controller with its run-time state.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    params: ControllerParams,
    summary: DesignSummary,
    law: Law,
    /// The number of actuators n.
    n: usize,
    extrapolators: Vec<Extrapolator>,
    /// Index of the last target sample pushed into the extrapolators.
    last_target_index: Option<u64>,
    /// The reference used during the current target period.
    reference: PerActuator,
    /// Controller samples committed so far.
    steps: u64,
    /// Inputs and outputs of the last evaluation.
    inputs: ControllerInputs,
    outputs: ControllerOutputs,
    /// Scratch buffer for the LQG input [r; y].
    lqg_in: [f64; 2 * MAX_ACTUATORS],
    /// (steps, input bits, held targets) that `outputs` was evaluated for, while the state is
    /// unchanged.
    evaluated: Option<EvaluationKey>,
}

/// What an evaluation depends on: the sample, the inputs' bits and which targets are held.
type EvaluationKey = (u64, [u64; 2 * MAX_ACTUATORS], [bool; MAX_ACTUATORS]);

impl Controller {
    /// Validates the parameters and runs the design.
    pub fn design(params: &ControllerParams) -> Result<Self, String> {
        let p = params;
        for (name, v) in [
            ("gamma_factor", p.gamma_factor),
            ("delay_band", p.delay_band_rad_s),
            ("sample_time", p.sample_time_s),
        ] {
            if !v.is_finite() {
                return Err(format!("{name} = {} must be finite", readable(v)));
            }
        }
        if !(1e-6..=1.0).contains(&p.sample_time_s) {
            return Err(format!(
                "sample_time = {} s must be within [1e-6, 1] s",
                readable(p.sample_time_s)
            ));
        }
        if !(p.gamma_factor > 1.0 && p.gamma_factor <= 100.0) {
            return Err(format!(
                "gamma_factor = {}: must be in (1, 100]",
                readable(p.gamma_factor)
            ));
        }
        if !(p.delay_band_rad_s > 0.0 && p.delay_band_rad_s <= 1e5) {
            return Err(format!(
                "delay_band = {} rad/s: must be in (0, 1e5]",
                readable(p.delay_band_rad_s)
            ));
        }
        if !(p.target_sample_time_s.is_finite() && p.target_sample_time_s >= 0.0) {
            return Err(format!(
                "target_sample_time = {} s must be >= 0 (0: equal to sample_time)",
                readable(p.target_sample_time_s)
            ));
        }
        if !(p.startup_s.is_finite() && (0.0..=60.0).contains(&p.startup_s)) {
            return Err(format!(
                "startup_time = {} s must be within [0, 60] s (0: no fade-in)",
                readable(p.startup_s)
            ));
        }
        let target_dt = p.target_sample_time();
        if target_dt > 1.0 {
            return Err(format!(
                "target_sample_time = {target_dt} s must be at most 1 s"
            ));
        }
        if target_dt < p.sample_time_s * (1.0 - 1e-9) {
            return Err(format!(
                "target_sample_time = {target_dt} s is shorter than sample_time = {} s: the controller cannot see targets faster than it samples",
                p.sample_time_s
            ));
        }
        let n = p.plant.actuators();
        if !(1..=MAX_ACTUATORS).contains(&n) {
            return Err(format!(
                "the design plant has {n} actuators: 1 to {MAX_ACTUATORS} are supported"
            ));
        }
        if p.pe_delay_s.len() != n {
            return Err(format!(
                "{} extrapolation horizons for {n} actuators",
                p.pe_delay_s.len()
            ));
        }
        for (i, d) in p.pe_delay_s.iter().enumerate() {
            if !(d.is_finite() && (0.0..=1.0).contains(d)) {
                return Err(format!(
                    "pe_delay_{} = {} s must be within [0, 1] s (0: the designed loop's delay)",
                    i + 1,
                    readable(*d)
                ));
            }
        }
        let plant = p.plant.state_space()?;
        if plant.ninputs() != n || plant.noutputs() != n {
            return Err(format!(
                "the design plant is {} x {}: it must be square",
                plant.noutputs(),
                plant.ninputs()
            ));
        }
        let mut summary = DesignSummary {
            tau_s: vec![0.0; n],
            eta: vec![0.0; n],
            ..DesignSummary::default()
        };
        let mut pe_coefficients = vec![vec![1.0]; n];
        let law = match p.mode {
            Mode::OpenLoop => Law::OpenLoop,
            Mode::HInfinity | Mode::Rchp => {
                let spec = RchpSpec {
                    weights: p.weights.clone(),
                    gamma_factor: p.gamma_factor,
                    delay_band: p.delay_band_rad_s,
                    delay_points: 1000,
                    dt: p.sample_time_s,
                    method: Method::Tustin,
                    pe_order: if p.mode == Mode::Rchp { p.pe_order } else { 0 },
                    pe_window: if p.mode == Mode::Rchp { p.pe_window } else { 0 },
                    target_dt,
                    pe_delay: p
                        .pe_delay_s
                        .iter()
                        .map(|&d| if d > 0.0 { Some(d) } else { None })
                        .collect(),
                };
                let design = RchpDesign::new(&plant, &spec)
                    .map_err(|e| format!("loop-shaping design: {e}"))?;
                let syn = &design.loop_shaping.synthesis;
                summary = DesignSummary {
                    gamma_min: syn.gamma_min,
                    gamma: syn.gamma,
                    tau_s: design.tau.clone(),
                    eta: design.eta.clone(),
                };
                if p.mode == Mode::Rchp {
                    pe_coefficients = design.pe_coefficients.clone();
                }
                let mut cascade = design.discrete.blocks[0].clone();
                for block in &design.discrete.blocks[1..] {
                    cascade = cascade.series(block).map_err(|e| e.to_string())?;
                }
                let cascade = cascade.scale_output(design.discrete.output_sign);
                Law::LoopShaping(StepRuntime::new(&cascade).map_err(|e| e.to_string())?)
            }
            Mode::Lqg => {
                let gd = c2d(&plant, p.sample_time_s, Method::Zoh).map_err(|e| e.to_string())?;
                let k = lqg_tracker(&gd, &p.lqg).map_err(|e| format!("LQG design: {e}"))?;
                Law::Lqg(StepRuntime::new(&k).map_err(|e| e.to_string())?)
            }
        };
        if pe_coefficients.iter().flatten().any(|c| !c.is_finite())
            || !std::iter::once(&summary.gamma)
                .chain(&summary.tau_s)
                .chain(&summary.eta)
                .all(|v| v.is_finite())
        {
            return Err(
                "the design produced non-finite numbers: a parameter is out of any usable range"
                    .into(),
            );
        }
        let extrapolators = pe_coefficients
            .into_iter()
            .map(Extrapolator::with_coefficients)
            .collect();
        Ok(Self {
            params: p.clone(),
            summary,
            law,
            n,
            extrapolators,
            last_target_index: None,
            reference: [0.0; MAX_ACTUATORS],
            steps: 0,
            inputs: ControllerInputs::default(),
            outputs: ControllerOutputs::default(),
            lqg_in: [0.0; 2 * MAX_ACTUATORS],
            evaluated: None,
        })
    }

    /// The parameters the controller was designed from.
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// The design's results.
    pub fn summary(&self) -> &DesignSummary {
        &self.summary
    }

    /// The number of actuators.
    pub fn actuators(&self) -> usize {
        self.n
    }

    /// Extrapolation coefficients per channel (`[1]` when extrapolation is off).
    pub fn extrapolation_coefficients(&self) -> Vec<&[f64]> {
        self.extrapolators
            .iter()
            .map(|e| e.coefficients())
            .collect()
    }

    /// Index of the target sample that the current controller sample belongs to.
    fn target_index(&self) -> u64 {
        if self.params.target_sample_time_s == 0.0 {
            // Targets at the controller's own rate: every sample is a new target sample.
            return self.steps;
        }
        let ratio = self.params.target_sample_time() / self.params.sample_time_s;
        let whole = ratio.round();
        if whole >= 1.0 && (ratio - whole).abs() <= 1e-9 * ratio {
            // A whole number of controller samples per target sample (the paper configuration's
            // 16): the integer quotient, which the floor below equals there.
            return self.steps / whole as u64;
        }
        ((self.steps as f64) / ratio + 1e-9).floor() as u64
    }

    /// The start-up fade of the reference at the current sample: a raised cosine from 0 to 1 over
    /// `startup_s`, exactly 1 from then on.
    fn startup_scale(&self) -> f64 {
        let n = self.params.startup_s / self.params.sample_time_s;
        let k = self.steps as f64;
        if k >= n {
            1.0
        } else {
            0.5 * (1.0 - (std::f64::consts::PI * k / n).cos())
        }
    }

    fn is_new_target_sample(&self) -> bool {
        self.last_target_index != Some(self.target_index())
    }

    /// Outputs at the current sample for `inputs` (state unchanged), with `inputs.x_target` as
    /// this sample's targets.
    pub fn evaluate(&mut self, inputs: &ControllerInputs) -> ControllerOutputs {
        self.evaluate_held(inputs, [false; MAX_ACTUATORS])
    }

    /// Outputs at the current sample for `inputs` (state unchanged). `held[i]`: the host has not
    /// yet given target i for this sample (it reads the outputs before it sets the inputs, as a
    /// Jacobi master does), so `inputs.x_target[i]` is the last sample's target, which the
    /// extrapolation has already taken: the reference of channel i stays the last sample's
    /// instead of extrapolating from a history with that sample twice (a lagging filter that
    /// destabilises the loop).
    pub fn evaluate_held(
        &mut self,
        inputs: &ControllerInputs,
        held: [bool; MAX_ACTUATORS],
    ) -> ControllerOutputs {
        // Repeated evaluations of one sample (a host reading outputs, then stepping) are free.
        let n = self.n;
        let mut bits = [0u64; 2 * MAX_ACTUATORS];
        for i in 0..n {
            bits[i] = inputs.x_target[i].to_bits();
            bits[n + i] = inputs.x_meas[i].to_bits();
        }
        let key = (self.steps, bits, held);
        if self.evaluated == Some(key) {
            return self.outputs;
        }
        self.inputs = *inputs;
        let new_sample = self.is_new_target_sample();
        let mut r = self.reference;
        for (i, ri) in r.iter_mut().enumerate().take(n) {
            if new_sample && !held[i] {
                *ri = self.extrapolators[i].predict(inputs.x_target[i]);
            }
        }
        self.reference = r;
        // The feedback laws track the reference faded in over the start-up (open loop passes the
        // target through unchanged).
        let fade = self.startup_scale();
        let r = if fade == 1.0 { r } else { r.map(|x| fade * x) };
        let y = inputs.x_meas;
        self.outputs = match &mut self.law {
            Law::OpenLoop => ControllerOutputs {
                u: inputs.x_target,
                x_hat: y,
                reference: self.reference,
            },
            Law::LoopShaping(k) => {
                let mut e = [0.0; MAX_ACTUATORS];
                for i in 0..n {
                    e[i] = r[i] - y[i];
                }
                let out = k.output(&e[..n]);
                let mut u = [0.0; MAX_ACTUATORS];
                u[..n].copy_from_slice(&out[..n]);
                ControllerOutputs {
                    u,
                    x_hat: y,
                    reference: r,
                }
            }
            Law::Lqg(k) => {
                self.lqg_in[..n].copy_from_slice(&r[..n]);
                self.lqg_in[n..2 * n].copy_from_slice(&y[..n]);
                let out = k.output(&self.lqg_in[..2 * n]);
                let (mut u, mut x_hat) = ([0.0; MAX_ACTUATORS], [0.0; MAX_ACTUATORS]);
                u[..n].copy_from_slice(&out[..n]);
                x_hat[..n].copy_from_slice(&out[n..2 * n]);
                ControllerOutputs {
                    u,
                    x_hat,
                    reference: r,
                }
            }
        };
        self.evaluated = Some(key);
        self.outputs
    }

    /// The outputs of the last evaluation.
    pub fn outputs(&self) -> ControllerOutputs {
        self.outputs
    }

    /// Commits the current sample (evaluating it with `inputs` first) and advances one sample.
    pub fn step(&mut self, inputs: &ControllerInputs) {
        self.evaluate(inputs);
        self.evaluated = None;
        if self.is_new_target_sample() {
            for (ex, x) in self.extrapolators.iter_mut().zip(inputs.x_target) {
                ex.push(x);
            }
            self.last_target_index = Some(self.target_index());
        }
        match &mut self.law {
            Law::OpenLoop => {}
            Law::LoopShaping(k) => k.commit(),
            Law::Lqg(k) => k.commit(),
        }
        self.steps += 1;
    }

    /// Samples committed since the design (or the last reset).
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Whether every number of the run-time state is finite (an unstable loop overflows).
    pub fn state_is_finite(&self) -> bool {
        self.reference.iter().all(|x| x.is_finite())
            && self.law.runtime().is_none_or(StepRuntime::state_is_finite)
    }

    /// The run-time state as numbers (for FMU-state serialisation), restorable with
    /// [`restore_state`](Self::restore_state) on a controller designed from the same parameters.
    pub fn save_state(&self) -> Vec<f64> {
        let mut v = vec![
            self.steps as f64,
            self.last_target_index.map_or(-1.0, |i| i as f64),
        ];
        v.extend_from_slice(&self.reference[..self.n]);
        for ex in &self.extrapolators {
            let (h, primed) = ex.history();
            v.push(if primed { 1.0 } else { 0.0 });
            v.extend_from_slice(h);
        }
        if let Some(k) = self.law.runtime() {
            v.extend(k.saved_state());
        }
        for signal in [
            &self.inputs.x_target,
            &self.inputs.x_meas,
            &self.outputs.u,
            &self.outputs.x_hat,
        ] {
            v.extend_from_slice(&signal[..self.n]);
        }
        v
    }

    /// Restores a state saved with [`save_state`](Self::save_state).
    pub fn restore_state(&mut self, v: &[f64]) -> Result<(), String> {
        self.evaluated = None;
        let mut it = v.iter().copied();
        let mut take = |n: usize| -> Result<Vec<f64>, String> {
            let out: Vec<f64> = it.by_ref().take(n).collect();
            if out.len() == n {
                Ok(out)
            } else {
                Err("controller state: buffer too short".into())
            }
        };
        let n = self.n;
        let head = take(2 + n)?;
        let mut ex_states = Vec::new();
        for ex in &self.extrapolators {
            let n = ex.history().0.len();
            let s = take(n + 1)?;
            ex_states.push(s);
        }
        let law_state = match self.law.runtime() {
            Some(k) => take(k.saved_len())?,
            None => Vec::new(),
        };
        let tail = take(4 * n)?;
        self.steps = head[0] as u64;
        self.last_target_index = if head[1] < 0.0 {
            None
        } else {
            Some(head[1] as u64)
        };
        let per_actuator = |values: &[f64]| {
            let mut a = [0.0; MAX_ACTUATORS];
            a[..n].copy_from_slice(values);
            a
        };
        self.reference = per_actuator(&head[2..]);
        for (ex, s) in self.extrapolators.iter_mut().zip(&ex_states) {
            ex.set_history(&s[1..], s[0] != 0.0);
        }
        if let Some(k) = self.law.runtime_mut() {
            k.restore(&law_state).map_err(|e| e.to_string())?;
        }
        self.inputs = ControllerInputs {
            x_target: per_actuator(&tail[..n]),
            x_meas: per_actuator(&tail[n..2 * n]),
        };
        self.outputs = ControllerOutputs {
            u: per_actuator(&tail[2 * n..3 * n]),
            x_hat: per_actuator(&tail[3 * n..]),
            reference: self.reference,
        };
        Ok(())
    }

    /// Back to the state right after the design.
    pub fn reset(&mut self) {
        if let Some(k) = self.law.runtime_mut() {
            k.reset();
        }
        self.extrapolators.iter_mut().for_each(Extrapolator::reset);
        self.last_target_index = None;
        self.reference = [0.0; MAX_ACTUATORS];
        self.steps = 0;
        self.inputs = ControllerInputs::default();
        self.outputs = ControllerOutputs::default();
        self.evaluated = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rchp_design_at_initialisation_reproduces_the_paper() {
        let c = Controller::design(&ControllerParams::default()).unwrap();
        let s = c.summary();
        assert!((s.gamma - 2.2489).abs() < 5e-4, "{s:?}");
        assert!(
            (s.tau_s[0] - 4.4e-3).abs() < 0.03 * 4.4e-3
                && (s.tau_s[1] - 5.45e-3).abs() < 0.03 * 5.45e-3,
            "{s:?}"
        );
    }

    #[test]
    fn open_loop_passes_the_target_through() {
        let mut c = Controller::design(&ControllerParams {
            mode: Mode::OpenLoop,
            ..Default::default()
        })
        .unwrap();
        let out = c.evaluate(&ControllerInputs::new(&[1.5, -2.0], &[0.3, 0.1]));
        assert_eq!(out.u[..2], [1.5, -2.0]);
    }

    #[test]
    fn save_and_restore_continue_bit_for_bit() {
        for mode in [Mode::Rchp, Mode::Lqg, Mode::HInfinity] {
            let mut c = Controller::design(&ControllerParams {
                mode,
                ..Default::default()
            })
            .unwrap();
            let input = |k: usize| {
                ControllerInputs::new(
                    &[(k as f64 * 0.01).sin(), (k as f64 * 0.02).cos()],
                    &[0.1 * k as f64, 0.0],
                )
            };
            for k in 0..50 {
                c.step(&input(k));
            }
            let saved = c.save_state();
            let mut twin = Controller::design(&ControllerParams {
                mode,
                ..Default::default()
            })
            .unwrap();
            twin.restore_state(&saved).unwrap();
            for k in 50..80 {
                assert_eq!(c.evaluate(&input(k)), twin.evaluate(&input(k)));
                c.step(&input(k));
                twin.step(&input(k));
            }
        }
    }

    #[test]
    fn multirate_holds_the_reference_within_a_target_period() {
        // Controller at dt/4 with targets every dt: the extrapolation sees one sample per 4 steps.
        let params = ControllerParams {
            sample_time_s: 1.0 / 4096.0,
            target_sample_time_s: marths_benchmark::DT_S,
            ..Default::default()
        };
        let mut c = Controller::design(&params).unwrap();
        let mut pushed = 0;
        for k in 0..16u64 {
            let new = c.is_new_target_sample();
            if new {
                pushed += 1;
            }
            assert_eq!(new, k % 4 == 0, "step {k}");
            c.step(&ControllerInputs::new(&[(k / 4) as f64, 0.0], &[0.0; 2]));
        }
        assert_eq!(pushed, 4);
        // eta is measured in target samples.
        assert!((c.summary().eta[0] - c.summary().tau_s[0] * 1024.0).abs() < 1e-9);
    }

    /// Peak |u| over the first second of a closed loop of `params` around a discrete plant
    /// (`plant(u) -> y`, one sample) driven to `target(t)` on both actuators.
    fn startup_peak(
        params: &ControllerParams,
        mut plant: impl FnMut([f64; 2]) -> [f64; 2],
        target: impl Fn(f64) -> f64,
    ) -> f64 {
        let mut c = Controller::design(params).unwrap();
        let mut y = [0.0; 2];
        let mut peak: f64 = 0.0;
        for k in 0..1024 {
            let t = k as f64 * params.sample_time_s;
            let inputs = ControllerInputs::new(&[target(t), target(t)], &y);
            let u = c.evaluate(&inputs).u;
            let u = [u[0], u[1]];
            peak = peak.max(u[0].abs()).max(u[1].abs());
            c.step(&inputs);
            y = plant(u);
        }
        peak
    }

    /// The benchmark's nominal plant, zero-order-hold discretised.
    fn nominal_plant() -> impl FnMut([f64; 2]) -> [f64; 2] {
        let pd = c2d(
            &PlantParameters::benchmark()
                .to_nominal()
                .state_space()
                .unwrap(),
            marths_benchmark::DT_S,
            Method::Zoh,
        )
        .unwrap();
        let mut x = nalgebra::DVector::zeros(pd.nstates());
        move |u| {
            x = &pd.a * &x + &pd.b * nalgebra::DVector::from_row_slice(&u);
            let y = &pd.c * &x;
            [y[0], y[1]]
        }
    }

    #[test]
    fn a_target_that_does_not_start_at_rest_is_faded_in() {
        // A 2 mm step at t = 0 and a 2 mm, 1 Hz sine starting at full speed, on the nominal plant:
        // with the default start-up every feedback law commands at most 1.25 times the target's
        // size in the first second; without it, the step meets the loop's high-frequency gain.
        let step = |_t: f64| 2.0;
        let sine = |t: f64| 2.0 * (std::f64::consts::TAU * t).sin();
        for mode in [Mode::Rchp, Mode::HInfinity, Mode::Lqg] {
            let params = ControllerParams {
                mode,
                ..Default::default()
            };
            for (name, peak) in [
                ("step", startup_peak(&params, nominal_plant(), step)),
                ("sine", startup_peak(&params, nominal_plant(), sine)),
            ] {
                assert!(peak <= 1.25 * 2.0, "{mode:?} {name}: peak |u| = {peak} mm");
            }
            let abrupt = ControllerParams {
                startup_s: 0.0,
                ..params.clone()
            };
            let kick = startup_peak(&abrupt, nominal_plant(), step);
            assert!(kick > 10.0 * 2.0, "{mode:?} without fade-in: {kick} mm");
        }
    }
}

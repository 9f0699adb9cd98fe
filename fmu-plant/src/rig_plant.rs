//! The marths_rig_plant FMU: a virtual rig for the rig file it ships (`resources/rig.toml`,
//! docs/rig-file.md), so that a design can be tried before the laboratory.
//!
//! The rig's nominal plant (or a seeded sample of its uncertainty), commands `u_i` to measured
//! displacements `x_meas_i`, discretised exactly (zero-order hold) for the rig's sample time, with
//! the benchmark's sensor-noise model: white, Gaussian, one sample per controller sample, a pure
//! function of (`noise_seed`, sample index). As for marths_rig_controller, one binary serves every
//! rig: the table is built at `fmi2Instantiate` from the rig file ([`Model::table_for`]).
//!
//! Uncertainty (`uncertain = true`): every pole and zero p of the rig's transfer matrix becomes
//! p (1 + c n) and every gain k becomes k (1 + c n), each n an independent standard normal drawn
//! from `plant_seed`, c = `uncertainty`. A root value that several entries share (the poles of
//! one actuator's column) is one physical mode: it is drawn once and stays shared; a complex pair
//! is scaled as one. For a rig given as a state space, the poles are scaled in the real modal
//! form of A and each output's gain by (1 + c n); its zeros move with them.

use crate::uncertainty::{NoiseSource, normal_pair};
use marths_benchmark::DEFAULT_STOP_TIME_S;
use marths_benchmark::plant::SensorNoise;
use marths_control::discretize::{Method, c2d};
use marths_control::{C64, Mat, StateSpace, Zpk};
use marths_fmi2::{
    Context, DefaultExperiment, Model, SampleTime, StateReader, StateWriter, StepError, StepSizes,
    Table, TableCache, Type, Variable, model_info, static_str, store, units,
};
use marths_rig::Rig;
use nalgebra::DVector;
use rand_chacha::ChaCha20Rng;
use rand_chacha::rand_core::SeedableRng;
use std::path::Path;
use std::sync::{Arc, LazyLock};

/// The model identifier (and the name of the binary) of every rig's plant FMU.
pub const IDENTIFIER: &str = "marths_rig_plant";

/// The rig file's name in the FMU's resources.
pub const RIG_FILE: &str = marths_rig::RESOURCE_FILE;

/// The default relative standard deviation of the uncertainty (5 %, the benchmark's frame pole).
pub const DEFAULT_UNCERTAINTY: f64 = 0.05;

/// The most actuators a rig has (`marths_rig::MAX_ACTUATORS`).
const MAX: usize = marths_rig::MAX_ACTUATORS;

/// What one evaluation yields: the first n entries.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RigPlantOutputs {
    /// Measured displacements (with sensor noise).
    pub x_meas: [f64; MAX],
    /// Displacements without noise.
    pub x: [f64; MAX],
}

/// The table of a rig plant.
pub type RigPlantTable = Table<RigPlantFmu, RigPlantOutputs>;

/// The tables built so far in this process, by rig-file text: built once, never changed.
static TABLES: TableCache<RigPlantFmu, RigPlantOutputs> = TableCache::new();

/// The type-level table ([`Model::table`]): the benchmark's rig ([`Rig::benchmark`]); an instance
/// always takes the rig in its resources.
static EMBEDDED: LazyLock<&'static RigPlantTable> =
    LazyLock::new(|| Box::leak(Box::new(table(&Rig::benchmark()))));

/// The parameters of a virtual rig.
#[derive(Debug, Clone, PartialEq)]
pub struct RigPlantParams {
    /// Simulate a seeded sample of the uncertainty instead of the nominal plant.
    pub uncertain: bool,
    /// Seed of that sample.
    pub plant_seed: u64,
    /// Relative standard deviation c of every pole, zero and gain.
    pub uncertainty: f64,
    /// Add sensor noise to `x_meas`.
    pub noise: bool,
    /// Seed of the sensor noise.
    pub noise_seed: u64,
    /// Standard deviation of one noise sample, in the rig's displacement unit.
    pub noise_std: f64,
}

impl Default for RigPlantParams {
    fn default() -> Self {
        Self {
            uncertain: false,
            plant_seed: 1,
            uncertainty: DEFAULT_UNCERTAINTY,
            noise: true,
            noise_seed: 123,
            noise_std: SensorNoise::benchmark().std_mm,
        }
    }
}

/// The plant of `rig` perturbed as the module documentation says, with normals from `seed`.
pub fn sample_rig_plant(rig: &Rig, seed: u64, c: f64) -> Result<StateSpace, String> {
    let mut rng = ChaCha20Rng::seed_from_u64(seed);
    let mut spare: Option<f64> = None;
    let mut normal = move || {
        if let Some(n) = spare.take() {
            return n;
        }
        let [a, b] = normal_pair(&mut rng);
        spare = Some(b);
        a
    };
    match &rig.entries {
        Some(rows) => {
            // Each distinct root (by its bits, the pair by its upper member) draws once.
            let mut drawn: Vec<((u64, u64), f64)> = Vec::new();
            let mut factor = |r: C64, normal: &mut dyn FnMut() -> f64| -> f64 {
                let key = (r.re.to_bits(), r.im.abs().to_bits());
                if let Some((_, f)) = drawn.iter().find(|(k, _)| *k == key) {
                    return *f;
                }
                let f = 1.0 + c * normal();
                drawn.push((key, f));
                f
            };
            let mut perturbed = Vec::with_capacity(rows.len());
            for row in rows {
                let mut out = Vec::with_capacity(row.len());
                for z in row {
                    let mut roots = |rs: &[C64], normal: &mut dyn FnMut() -> f64| -> Vec<C64> {
                        rs.iter().map(|&r| r * factor(r, normal)).collect()
                    };
                    let zeros = roots(&z.zeros, &mut normal);
                    let poles = roots(&z.poles, &mut normal);
                    let gain = z.gain * (1.0 + c * normal());
                    out.push(Zpk::new(zeros, poles, gain));
                }
                perturbed.push(out);
            }
            marths_control::zpk::tf_matrix_to_ss(&perturbed).map_err(|e| e.to_string())
        }
        None => {
            let g = &rig.plant;
            let (basis, _, pair) =
                marths_control::runtime::real_modal_basis(&g.a).map_err(|e| e.to_string())?;
            let inverse = basis
                .clone()
                .try_inverse()
                .ok_or("the plant's modal basis is singular")?;
            let mut a = &inverse * &g.a * &basis;
            let b = &inverse * &g.b;
            let mut cm = &g.c * &basis;
            let nx = a.nrows();
            let mut i = 0;
            while i < nx {
                let f = 1.0 + c * normal();
                let size = if pair[i].is_some() { 2 } else { 1 };
                let mut block = a.view_mut((i, i), (size, size));
                block *= f;
                i += size;
            }
            // The modal A is block diagonal up to rounding: keep it so.
            let mut clean = Mat::zeros(nx, nx);
            let mut i = 0;
            while i < nx {
                let size = if pair[i].is_some() { 2 } else { 1 };
                clean
                    .view_mut((i, i), (size, size))
                    .copy_from(&a.view((i, i), (size, size)));
                i += size;
            }
            a = clean;
            for mut row in cm.row_iter_mut() {
                row *= 1.0 + c * normal();
            }
            StateSpace::new(a, b, cm, g.d.clone()).map_err(|e| e.to_string())
        }
    }
}

/// The HTML fragment of the FMU's documentation page: the rig it simulates.
fn about(rig: &Rig) -> String {
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    format!(
        "<h2>What it models</h2>\n<p>A virtual rig <b>{name}</b>: {desc}. Its {n} actuator(s) follow the \
         nominal plant of this FMU's <code>resources/{RIG_FILE}</code> (commands in {cu} to displacements in \
         {du}, {states} states), zero-order-hold discretised for the rig's sample time {dt} s, with white \
         Gaussian sensor noise (<code>noise</code>, <code>noise_std</code>, <code>noise_seed</code>). With \
         <code>uncertain</code> it simulates a seeded sample (<code>plant_seed</code>) in which every pole, zero \
         and gain of the rig's transfer matrix is scaled by (1 + c n), n standard normal, c = \
         <code>uncertainty</code> (a root shared by several entries stays shared).</p>\n<h2>How to connect \
         it</h2>\n<p>Inputs <code>u_i</code> (the controller's commands), outputs <code>x_meas_i</code> (for the \
         controller's <code>x_meas_i</code>), i = 1..{n}; the locals <code>x_i</code> are the displacements \
         without noise.</p>\n",
        name = esc(&rig.name),
        desc = esc(&rig.description),
        n = rig.actuators,
        cu = esc(&rig.units.command),
        du = esc(&rig.units.displacement),
        states = rig.plant.nstates(),
        dt = rig.sample_time,
    )
}

/// The variable table of the virtual rig `rig`.
pub fn table(rig: &Rig) -> RigPlantTable {
    let n = rig.actuators;
    let d = RigPlantParams::default();
    let du = rig.units.displacement.as_str();
    let run = DefaultExperiment::fixed_step(DEFAULT_STOP_TIME_S, rig.sample_time);
    let info = model_info!(IDENTIFIER, StepSizes::Samples, static_str(about(rig)))
        .with_description(static_str(format!(
            "virtual rig '{}' ({n} actuators): {}",
            rig.name, rig.description
        )))
        .with_default_experiment(run);
    let mut t = RigPlantTable::new(info);
    let real_in = |unit: &str, start: Option<f64>| {
        let ty = start.map_or(Type::REAL, Type::real);
        units::known(unit).map_or(ty, |u| ty.unit(u))
    };
    t.boolean(
        Variable::parameter("uncertain", Type::boolean(d.uncertain)).description(
            "simulate a seeded sample of the rig's uncertainty instead of its nominal plant",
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
    .real(
        Variable::parameter("uncertainty", Type::real(d.uncertainty).min(0.0).max(0.5))
            .description("relative standard deviation of every pole, zero and gain"),
        |m| m.params.uncertainty,
        |m, v| store(&mut m.params.uncertainty, v),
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
        Variable::parameter("noise_std", real_in(du, Some(d.noise_std)).min(0.0)).description(
            "noise standard deviation per sample (the benchmark's 0.0123935 mm by default)",
        ),
        |m| m.params.noise_std,
        |m, v| store(&mut m.params.noise_std, v),
    );
    let commands: &'static [&'static str] = Box::leak(
        (1..=n)
            .map(|i| static_str(format!("u_{i}")))
            .collect::<Vec<_>>()
            .into_boxed_slice(),
    );
    // A plant with feedthrough (D != 0) has outputs that depend on the commands directly.
    let feedthrough = rig.plant.d.iter().any(|&x| x != 0.0);
    let deps: &'static [&'static str] = if feedthrough { commands } else { &[] };
    let cu = rig.units.command.as_str();
    for (i, &name) in commands.iter().enumerate() {
        t.real(
            Variable::input(name, real_in(cu, Some(0.0)))
                .description(static_str(format!("actuator {} command ({cu})", i + 1))),
            move |m| m.u[i],
            move |m, v| store(&mut m.u[i], v),
        );
    }
    for i in 0..n {
        t.output(
            Variable::output(static_str(format!("x_meas_{}", i + 1)), real_in(du, None))
                .depends_on(deps)
                .description(static_str(format!(
                    "actuator {} measured displacement ({du}, with sensor noise)",
                    i + 1
                ))),
            move |o| o.x_meas[i],
        );
    }
    for i in 0..n {
        let limit = rig.command_limit.as_ref().map_or(0.0, |l| l[i]);
        t.real_computed(
            Variable::calculated_parameter(
                static_str(format!("command_limit_{}", i + 1)),
                real_in(cu, None),
            )
            .description(static_str(format!(
                "the rig file's largest |command| of actuator {} ({cu}; 0: none given), for the run's realizability report",
                i + 1
            ))),
            move |_| Ok(limit),
        );
    }
    for i in 0..n {
        t.real_computed(
            Variable::local(static_str(format!("x_{}", i + 1)), real_in(du, None)).description(
                static_str(format!(
                    "actuator {} displacement without sensor noise ({du})",
                    i + 1
                )),
            ),
            move |m| Ok(m.evaluate()?.x[i]),
        );
    }
    t
}

/// The running simulation: the discrete plant and its state.
#[derive(Debug, Clone)]
struct Sim {
    /// The simulated plant, discrete (ZOH at the rig's sample time).
    discrete: StateSpace,
    x: DVector<f64>,
    /// Samples taken.
    k: u64,
    noise: NoiseSource,
}

/// A virtual rig FMU instance.
#[derive(Debug, Clone)]
pub struct RigPlantFmu {
    params: RigPlantParams,
    rig: Arc<Rig>,
    u: [f64; MAX],
    sim: Option<Sim>,
}

impl RigPlantFmu {
    /// The simulation, set up from the parameters if needed.
    fn sim(&mut self) -> Result<&mut Sim, String> {
        if self.sim.is_none() {
            let p = &self.params;
            if !(p.noise_std.is_finite() && p.noise_std >= 0.0) {
                return Err(format!("noise_std = {} must be >= 0", p.noise_std));
            }
            let plant = if p.uncertain {
                sample_rig_plant(&self.rig, p.plant_seed, p.uncertainty)?
            } else {
                self.rig.plant.clone()
            };
            if !plant.is_stable() {
                return Err(format!(
                    "the sampled plant of plant_seed = {} is not stable (uncertainty = {}): \
                     lower the uncertainty or choose another seed",
                    p.plant_seed, p.uncertainty
                ));
            }
            let discrete =
                c2d(&plant, self.rig.sample_time, Method::Zoh).map_err(|e| e.to_string())?;
            self.sim = Some(Sim {
                x: DVector::zeros(discrete.nstates()),
                discrete,
                k: 0,
                noise: NoiseSource::new(p.noise_seed),
            });
        }
        Ok(self.sim.as_mut().expect("just set up"))
    }

    /// Sets the uncertainty parameters `uncertain`, `plant_seed` and `uncertainty` (as a host does
    /// through the table).
    pub fn set_uncertainty(&mut self, uncertain: bool, plant_seed: u64, uncertainty: f64) {
        self.params.uncertain = uncertain;
        self.params.plant_seed = plant_seed;
        self.params.uncertainty = uncertainty;
        self.sim = None;
    }

    /// Sets the commands u_1..u_n (as a host does through the table).
    pub fn set_commands(&mut self, u: &[f64]) {
        self.u[..u.len()].copy_from_slice(u);
    }

    /// The simulated plant, continuous (the nominal one or the sample).
    pub fn simulated_plant(&self) -> Result<StateSpace, String> {
        if self.params.uncertain {
            sample_rig_plant(&self.rig, self.params.plant_seed, self.params.uncertainty)
        } else {
            Ok(self.rig.plant.clone())
        }
    }
}

impl Model for RigPlantFmu {
    type Outputs = RigPlantOutputs;

    fn table() -> &'static RigPlantTable {
        &EMBEDDED
    }

    fn table_for(resources: Option<&Path>) -> Result<&'static RigPlantTable, String> {
        let (text, path) = marths_rig::read_from_resources(resources, IDENTIFIER)?;
        TABLES.get_or_build(&text, || {
            Ok(table(
                &Rig::from_str(&text, &path).map_err(|e| e.to_string())?,
            ))
        })
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        let (text, path) = marths_rig::read_from_resources(ctx.resource_dir(), IDENTIFIER)?;
        let rig = Rig::from_str(&text, &path).map_err(|e| e.to_string())?;
        Ok(Self {
            params: RigPlantParams::default(),
            rig: Arc::new(rig),
            u: [0.0; MAX],
            sim: None,
        })
    }

    fn evaluate(&mut self) -> Result<RigPlantOutputs, String> {
        let n = self.rig.actuators;
        let (noise_on, std) = (self.params.noise, self.params.noise_std);
        let u = self.u;
        let sim = self.sim()?;
        let g = &sim.discrete;
        let mut out = RigPlantOutputs::default();
        let pairs = n.div_ceil(2) as u64;
        for i in 0..n {
            let mut y = 0.0;
            for (j, x) in sim.x.iter().enumerate() {
                y += g.c[(i, j)] * x;
            }
            for (j, uj) in u.iter().enumerate().take(n) {
                y += g.d[(i, j)] * uj;
            }
            out.x[i] = y;
            let noise = if noise_on && std > 0.0 {
                // Channel i takes member i mod 2 of pair i / 2 of this sample's draws.
                let pair = sim.noise.sample(sim.k * pairs + (i / 2) as u64);
                pair[i % 2] * std
            } else {
                0.0
            };
            out.x_meas[i] = y + noise;
        }
        Ok(out)
    }

    fn parameters_changed(&mut self) {
        self.sim = None;
    }

    fn sample_time(&self) -> SampleTime {
        SampleTime {
            seconds: self.rig.sample_time,
            parameter: "the rig file's sample_time",
        }
    }

    fn exit_initialization_mode(&mut self, _ctx: &Context) -> Result<(), String> {
        self.sim()?;
        Ok(())
    }

    fn do_step(&mut self, _t: f64, _h: f64, _ctx: &Context) -> Result<(), StepError> {
        let n = self.rig.actuators;
        let u = DVector::from_row_slice(&self.u[..n]);
        let sim = self.sim().map_err(StepError::Error)?;
        let next = &sim.discrete.a * &sim.x + &sim.discrete.b * u;
        if next.iter().any(|v| !v.is_finite()) {
            return Err(StepError::Error(format!(
                "the rig's state became non-finite at sample {}",
                sim.k
            )));
        }
        sim.x = next;
        sim.k += 1;
        Ok(())
    }

    fn serialize(&self, w: &mut StateWriter) {
        w.write_bool(self.sim.is_some());
        if let Some(sim) = &self.sim {
            w.write_u64(sim.k);
            w.write_f64s(sim.x.as_slice());
        }
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        let running = r.read_bool()?;
        self.sim = None;
        if running {
            let k = r.read_u64()?;
            let x = r.read_f64s()?;
            let sim = self.sim()?;
            if x.len() != sim.x.len() {
                return Err(format!(
                    "the saved state has {} plant states, this plant {}",
                    x.len(),
                    sim.x.len()
                ));
            }
            sim.k = k;
            sim.x.copy_from_slice(&x);
        }
        Ok(())
    }
}

//! The virtual laboratory behind the element: the plant and controller FMUs of a benchmark
//! system, driven sample by sample from trial displacements of the interface joint, recording
//! every sample.
//!
//! At each sample t_k (the order `marths run` resolves a point in, docs/interfaces.md): the
//! plant's outputs at t_k (it has no direct feedthrough), then the controller on the target of
//! the trial at t_k and the measurement, then the plant's command; the step to t_k+1 follows when
//! the next trial asks for a later time.

use crate::engine::fmu::{Fmu, FmuVariable, Slave};
use crate::engine::run::Recording;
use crate::engine::ssp::{Component, FmuSource, SystemDescription};
use crate::engine::stats;
use anyhow::{Context, Result, anyhow, bail};
use marths_benchmark::{Coupler, DT_S, FS_HZ, SpecimenMatrices};
use std::rc::Rc;

/// The plant's outputs read at every sample, in recording order.
const PLANT_OUT: [&str; 9] = [
    "x_meas_1",
    "x_meas_2",
    "x_est",
    "theta_est",
    "f_x",
    "m_j7",
    "m_j6",
    "v_1",
    "v_2",
];

/// Columns of the recording besides `plant.*` and `controller.*`: what the element imposed and
/// what it was given back (m, rad, N, N*m; rotation and moment counter-clockwise).
const CLIENT_COLUMNS: [(&str, &str); 6] = [
    ("client.x", "m"),
    ("client.theta", "rad"),
    ("client.x_measured", "m"),
    ("client.theta_measured", "rad"),
    ("client.f_x", "N"),
    ("client.m", "N.m"),
];

/// The FMUs of the laboratory, loaded once and instantiated per client.
pub struct LabFmus {
    plant: (Component, Rc<Fmu>),
    controller: (Component, Rc<Fmu>),
    substeps: u32,
}

impl LabFmus {
    /// Loads the components named `plant` and `controller` of `desc` (with their parameters as
    /// the description gives them) from `source`; both step `substeps` times per sample.
    pub fn load(desc: &SystemDescription, source: &FmuSource, substeps: u32) -> Result<Self> {
        let get = |name: &str| -> Result<(Component, Rc<Fmu>)> {
            let c = desc
                .components
                .iter()
                .find(|c| c.name == name)
                .ok_or_else(|| anyhow!("the system '{}' has no component '{name}'", desc.name))?;
            let (label, bytes) = source.read(&c.source)?;
            Ok((c.clone(), Rc::new(Fmu::from_bytes(&label, bytes)?)))
        };
        if substeps == 0 {
            bail!("--substeps must be at least 1");
        }
        Ok(Self {
            plant: get("plant")?,
            controller: get("controller")?,
            substeps,
        })
    }

    /// A fresh laboratory at rest at t = 0: new instances, initialised.
    pub fn instantiate(&self) -> Result<Lab> {
        Lab::new(self)
    }
}

fn var<'a>(fmu: &'a Fmu, name: &str) -> Result<&'a FmuVariable> {
    fmu.variable(name)
        .ok_or_else(|| anyhow!("{} has no variable '{name}'", fmu.model_identifier))
}

fn vrs(fmu: &Fmu, names: &[&str]) -> Result<Vec<u32>> {
    names.iter().map(|n| var(fmu, n).map(|v| v.vr)).collect()
}

/// One client's laboratory.
pub struct Lab {
    plant: Slave,
    controller: Slave,
    plant_out_vrs: Vec<u32>,
    plant_out: Vec<f64>,
    plant_u_vrs: Vec<u32>,
    ctrl_target_vrs: Vec<u32>,
    ctrl_meas_vrs: Vec<u32>,
    ctrl_u_vrs: Vec<u32>,
    ctrl_xhat_vrs: Vec<u32>,
    coupler: Coupler,
    substeps: u32,
    /// Samples completed (the laboratory is at t_k, k = `sample`).
    sample: u64,
    /// The trial displacement of the current sample (m, rad counter-clockwise).
    trial: [f64; 2],
    /// The actuator targets and commands of the current sample (mm).
    target: [f64; 2],
    u: [f64; 2],
    x_hat: [f64; 2],
    names: Vec<String>,
    units: Vec<String>,
    data: Vec<f64>,
    /// Keeps the FMUs loaded while their instances live.
    _fmus: [Rc<Fmu>; 2],
}

impl Lab {
    fn new(f: &LabFmus) -> Result<Self> {
        let (pc, pf) = &f.plant;
        let (cc, cf) = &f.controller;
        let mut plant = pf.instantiate("plant")?;
        let mut controller = cf.instantiate("controller")?;
        let stop = None;
        for (s, c, fmu) in [(&mut plant, pc, pf), (&mut controller, cc, cf)] {
            s.setup_experiment(0.0, stop)?;
            s.set_named(fmu, &c.parameters)
                .with_context(|| format!("setting the parameters of '{}'", c.name))?;
            s.enter_initialization_mode()?;
            s.exit_initialization_mode()?;
        }
        let plant_names = &PLANT_OUT;
        let mut names: Vec<String> = vec![
            "controller.x_target_1".into(),
            "controller.x_target_2".into(),
            "controller.u_1".into(),
            "controller.u_2".into(),
            "controller.x_hat_1".into(),
            "controller.x_hat_2".into(),
        ];
        let mut units: Vec<String> = vec!["mm".into(); 6];
        for n in plant_names {
            names.push(format!("plant.{n}"));
            units.push(var(pf, n)?.unit.clone().unwrap_or_default());
        }
        for (n, u) in CLIENT_COLUMNS {
            names.push(n.into());
            units.push(u.into());
        }
        let mut lab = Self {
            plant_out_vrs: vrs(pf, plant_names)?,
            plant_out: vec![0.0; plant_names.len()],
            plant_u_vrs: vrs(pf, &["u_1", "u_2"])?,
            ctrl_target_vrs: vrs(cf, &["x_target_1", "x_target_2"])?,
            ctrl_meas_vrs: vrs(cf, &["x_meas_1", "x_meas_2"])?,
            ctrl_u_vrs: vrs(cf, &["u_1", "u_2"])?,
            ctrl_xhat_vrs: vrs(cf, &["x_hat_1", "x_hat_2"])?,
            plant,
            controller,
            coupler: Coupler::benchmark(),
            substeps: f.substeps,
            sample: 0,
            trial: [0.0; 2],
            target: [0.0; 2],
            u: [0.0; 2],
            x_hat: [0.0; 2],
            names,
            units,
            data: Vec::new(),
            _fmus: [Rc::clone(pf), Rc::clone(cf)],
        };
        lab.read_plant()?;
        lab.evaluate([0.0, 0.0])?;
        lab.record();
        Ok(lab)
    }

    /// Samples completed since the start (the laboratory is at t = `sample() / 1024` s).
    pub fn sample(&self) -> u64 {
        self.sample
    }

    fn read_plant(&mut self) -> Result<()> {
        self.plant
            .get_reals(&self.plant_out_vrs, &mut self.plant_out)?;
        if let Some(j) = self.plant_out.iter().position(|v| !v.is_finite()) {
            bail!(
                "plant.{} became {} at t = {} s",
                PLANT_OUT[j],
                self.plant_out[j],
                self.time()
            );
        }
        Ok(())
    }

    /// The controller on the measurement (and, at a sample, the new target), then the command
    /// into the plant.
    fn close_loop(&mut self, target: Option<[f64; 2]>) -> Result<()> {
        if let Some(t) = target {
            self.controller.set_reals(&self.ctrl_target_vrs, &t)?;
        }
        let meas = [self.plant_out[0], self.plant_out[1]];
        self.controller.set_reals(&self.ctrl_meas_vrs, &meas)?;
        self.controller.get_reals(&self.ctrl_u_vrs, &mut self.u)?;
        self.controller
            .get_reals(&self.ctrl_xhat_vrs, &mut self.x_hat)?;
        if let Some(j) = self.u.iter().position(|v| !v.is_finite()) {
            bail!(
                "controller.u_{} became {} at t = {} s",
                j + 1,
                self.u[j],
                self.time()
            );
        }
        self.plant.set_reals(&self.plant_u_vrs, &self.u)?;
        Ok(())
    }

    /// Sets the trial displacement of the current sample (m, rad counter-clockwise): the actuator
    /// targets through the coupler, the controller's command.
    fn evaluate(&mut self, trial: [f64; 2]) -> Result<()> {
        self.trial = trial;
        self.target = self.coupler.actuator_targets_mm(trial[0], trial[1]);
        self.close_loop(Some(self.target))
    }

    /// Steps controller and plant from t_k to t_k+1 (all sub-steps, the target held).
    fn advance(&mut self) -> Result<()> {
        let h = DT_S / self.substeps as f64;
        for s in 0..self.substeps {
            if s > 0 {
                self.read_plant()?;
                self.close_loop(None)?;
            }
            let t = (self.sample as f64 + s as f64 / self.substeps as f64) * DT_S;
            self.controller.do_step(t, h)?;
            self.plant.do_step(t, h)?;
        }
        self.sample += 1;
        self.read_plant()
    }

    /// Takes the trial displacement `disp` (m, rad counter-clockwise) at sample `k`: steps to it
    /// (the intermediate samples' targets interpolated linearly from the current one) and closes
    /// the loop on it. At the current sample it replaces the target (nothing has stepped yet);
    /// an earlier sample is refused (the specimen cannot be reverted).
    pub fn trial(&mut self, k: u64, disp: [f64; 2]) -> Result<()> {
        if k < self.sample {
            bail!(
                "the trial is for sample {k} (t = {} s) but the laboratory is at sample {}: a \
                 specimen cannot be reverted (use a non-iterative integrator)",
                k as f64 * DT_S,
                self.sample
            );
        }
        if k == self.sample {
            self.evaluate(disp)?;
            self.data.truncate(self.data.len() - self.names.len());
            self.record();
            return Ok(());
        }
        let (from, n) = (self.trial, k - self.sample);
        for i in 1..=n {
            let w = i as f64 / n as f64;
            let d = [
                from[0] + w * (disp[0] - from[0]),
                from[1] + w * (disp[1] - from[1]),
            ];
            self.advance()?;
            self.evaluate(d)?;
            self.record();
        }
        Ok(())
    }

    /// The laboratory's time, s.
    pub fn time(&self) -> f64 {
        self.sample as f64 * DT_S
    }

    /// The interface displacement rebuilt from the measured actuators (m, rad counter-clockwise)
    /// and the specimen's restoring force on it (N, N*m counter-clockwise).
    pub fn measured(&self) -> ([f64; 2], [f64; 2]) {
        let (x, theta) = self
            .coupler
            .interface_from_actuators([self.plant_out[0], self.plant_out[1]]);
        // f_x and m_j7 are along the frame's equations 27 and 21; the rotation of equation 21
        // is clockwise (docs/benchmark.md "Partition"): the counter-clockwise moment is -m_j7.
        ([x, theta], [self.plant_out[4], -self.plant_out[5]])
    }

    fn record(&mut self) {
        let (d, f) = self.measured();
        self.data.extend_from_slice(&self.target);
        self.data.extend_from_slice(&self.u);
        self.data.extend_from_slice(&self.x_hat);
        self.data.extend_from_slice(&self.plant_out);
        self.data.extend_from_slice(&self.trial);
        self.data.extend_from_slice(&d);
        self.data.extend_from_slice(&f);
    }

    /// Everything recorded so far, one row per sample from t = 0.
    pub fn recording(&self) -> Recording {
        let rows = self.data.len() / self.names.len();
        Recording {
            names: self.names.clone(),
            units: self.units.clone(),
            time: (0..rows).map(|k| k as f64 * DT_S).collect(),
            data: self.data.clone(),
            parameters: Vec::new(),
        }
    }

    /// Terminates both instances.
    pub fn terminate(&mut self) -> Result<()> {
        self.controller.terminate()?;
        self.plant.terminate()
    }
}

/// The specimen's initial stiffness at the interface DOFs (x in m, theta in rad
/// counter-clockwise): the 5-DOF model's stiffness statically condensed to its two imposed DOFs,
/// K_tt + K_to G (docs/benchmark.md "The specimen's restoring force").
pub fn initial_stiffness() -> [[f64; 2]; 2] {
    let s = SpecimenMatrices::benchmark();
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            s.k[(i, j)] + (0..3).map(|o| s.k[(i, 2 + o)] * s.g[(o, j)]).sum::<f64>()
        })
    })
}

/// J1 (ms), J2 and J3 (%) per actuator of a laboratory recording (targets against measurements),
/// named as in `marths run`'s metrics.json (`J1_1`, `J1_2`, `J2_1`, ...).
pub fn tracking_criteria(rec: &Recording) -> Option<Vec<(String, f64)>> {
    let mut out = Vec::new();
    let mut pairs = Vec::new();
    for i in 1..=2 {
        let t = rec.column(&format!("controller.x_target_{i}"))?;
        let m = rec.column(&format!("plant.x_meas_{i}"))?;
        if t.len() < 3 {
            return None;
        }
        pairs.push((t, m));
    }
    for (i, (t, m)) in pairs.iter().enumerate() {
        out.push((format!("J1_{}", i + 1), stats::delay_ms(t, m, FS_HZ)));
    }
    for (i, (t, m)) in pairs.iter().enumerate() {
        out.push((format!("J2_{}", i + 1), stats::normalised_rms_error(m, t)));
    }
    for (i, (t, m)) in pairs.iter().enumerate() {
        out.push((format!("J3_{}", i + 1), stats::normalised_peak_error(m, t)));
    }
    Some(out)
}

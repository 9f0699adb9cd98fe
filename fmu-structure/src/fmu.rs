//! The marths_structure FMU: variable table and [`Model`] implementation (interfaces.md).

use crate::{FrameKind, Outputs, Structure};
use marths_benchmark::{InterfaceForce, Record};
use marths_fmi2::{
    Context, DefaultExperiment, Model, ModelInfo, StateReader, StateWriter, StepError, Type,
    Variable,
};

/// Value references.
pub mod vr {
    pub const REFERENCE_MODEL: u32 = 0;
    pub const GROUND_MOTION: u32 = 1;
    pub const GROUND_MOTION_SCALE: u32 = 2;
    pub const INTEGRATION_STEP: u32 = 3;
    pub const AG: u32 = 100;
    pub const F_X: u32 = 101;
    pub const M_J7: u32 = 102;
    pub const M_J6: u32 = 103;
    pub const X_TARGET_1: u32 = 200;
    pub const X_TARGET_2: u32 = 201;
    pub const X: u32 = 202;
    pub const THETA: u32 = 203;
    pub const X2: u32 = 204;
    pub const THETA2: u32 = 205;
    pub const X3: u32 = 206;
    pub const THETA3: u32 = 207;
    pub const AG_APPLIED: u32 = 208;
}

const INPUTS: &[u32] = &[vr::AG, vr::F_X, vr::M_J7, vr::M_J6];

static VARIABLES: &[Variable] = &[
    Variable::parameter(vr::REFERENCE_MODEL, "reference_model", Type::boolean(false))
        .description("true: the whole reference frame (force inputs ignored); false: the numerical substructure"),
    Variable::parameter(vr::GROUND_MOTION, "ground_motion", Type::string(""))
        .description("\"el-centro\", \"kobe\", \"morgan-hill\" (shipped records), a CSV path (time_s,accel_m_per_s2), or \"\" to use the input ag"),
    Variable::parameter(vr::GROUND_MOTION_SCALE, "ground_motion_scale", Type::real(0.4).min(0.0))
        .description("intensity factor applied to the record (the benchmark's 40 %)"),
    Variable::parameter(vr::INTEGRATION_STEP, "integration_step", Type::real(0.0009765625).unit("s").min(0.0))
        .description("Newmark time step; every doStep must be of this size"),
    Variable::input(vr::AG, "ag", Type::real(0.0).unit("m/s2")).description("ground acceleration (used when ground_motion is \"\")"),
    Variable::input(vr::F_X, "f_x", Type::real(0.0).unit("N")).description("specimen restoring force on equation 27 (NS sign convention)"),
    Variable::input(vr::M_J7, "m_j7", Type::real(0.0).unit("N.m")).description("specimen moment on equation 21 (joint 7 rotation)"),
    Variable::input(vr::M_J6, "m_j6", Type::real(0.0).unit("N.m")).description("specimen moment on equation 29 (joint 6 rotation)"),
    Variable::output(vr::X_TARGET_1, "x_target_1", Type::REAL.unit("mm")).depends_on(INPUTS).description("actuator 1 target (coupler kinematics)"),
    Variable::output(vr::X_TARGET_2, "x_target_2", Type::REAL.unit("mm")).depends_on(INPUTS).description("actuator 2 target (coupler kinematics)"),
    Variable::output(vr::X, "x", Type::REAL.unit("mm")).depends_on(INPUTS).description("interface (joint 7) horizontal displacement, 1000 U27"),
    Variable::output(vr::THETA, "theta", Type::REAL.unit("rad")).depends_on(INPUTS).description("interface rotation, -U21"),
    Variable::output(vr::X2, "x2", Type::REAL.unit("m")).depends_on(INPUTS).description("storey 2 horizontal displacement, U26"),
    Variable::output(vr::THETA2, "theta2", Type::REAL.unit("rad")).depends_on(INPUTS).description("joint 12 rotation, U22"),
    Variable::output(vr::X3, "x3", Type::REAL.unit("m")).depends_on(INPUTS).description("storey 3 horizontal displacement, U13"),
    Variable::output(vr::THETA3, "theta3", Type::REAL.unit("rad")).depends_on(INPUTS).description("joint 16 rotation, U3"),
    Variable::output(vr::AG_APPLIED, "ag_applied", Type::REAL.unit("m/s2")).depends_on(INPUTS).description("ground acceleration applied at this point"),
];

/// The structure FMU instance.
#[derive(Clone)]
pub struct StructureFmu {
    reference_model: bool,
    ground_motion: String,
    scale: f64,
    dt_s: f64,
    ag_input: f64,
    force: InterfaceForce,
    /// Built at the end of initialisation.
    run: Option<Run>,
    resource_dir: Option<std::path::PathBuf>,
    /// Start time from fmi2SetupExperiment.
    pending_t0: f64,
}

#[derive(Clone)]
struct Run {
    structure: Structure,
    record: Option<Record>,
    /// Time of the first communication point.
    t0: f64,
    /// Outputs for the current inputs, when valid.
    outputs: Option<Outputs>,
    /// The record interval of the last lookup (the run moves forward: O(1) per step).
    record_hint: std::cell::Cell<usize>,
}

impl StructureFmu {
    /// A Real parameter or input, `None` for outputs (and unknown references).
    fn parameter_value(&self, r: u32) -> Option<f64> {
        Some(match r {
            vr::GROUND_MOTION_SCALE => self.scale,
            vr::INTEGRATION_STEP => self.dt_s,
            vr::AG => self.ag_input,
            vr::F_X => self.force.f_x,
            vr::M_J7 => self.force.m_j7,
            vr::M_J6 => self.force.m_j6,
            _ => return None,
        })
    }

    /// The output `r` of `o`.
    fn output_value(o: &Outputs, r: u32) -> Option<f64> {
        Some(match r {
            vr::X_TARGET_1 => o.x_target_mm[0],
            vr::X_TARGET_2 => o.x_target_mm[1],
            vr::X => o.x_mm,
            vr::THETA => o.theta_rad,
            vr::X2 => o.x2_m,
            vr::THETA2 => o.theta2_rad,
            vr::X3 => o.x3_m,
            vr::THETA3 => o.theta3_rad,
            vr::AG_APPLIED => o.ag_applied_mps2,
            _ => return None,
        })
    }

    /// The ground acceleration at the current point.
    fn ag_now(&self, run: &Run) -> f64 {
        match &run.record {
            Some(rec) => {
                let mut hint = run.record_hint.get();
                let a = rec.accel_at_hinted(
                    run.t0 + run.structure.state().steps as f64 * self.dt_s,
                    &mut hint,
                );
                run.record_hint.set(hint);
                self.scale * a
            }
            None => self.ag_input,
        }
    }

    /// The run, built now from the current parameters if needed (so that outputs can be read in
    /// Initialization Mode too).
    fn ensure_run(&mut self) -> Result<(), String> {
        if self.run.is_none() {
            if !(1e-6..=1.0).contains(&self.dt_s) {
                return Err(format!(
                    "integration_step = {} s must be within [1e-6, 1] s",
                    self.dt_s
                ));
            }
            if !(0.0..=100.0).contains(&self.scale) {
                return Err(format!(
                    "ground_motion_scale = {} must be within [0, 100]",
                    self.scale
                ));
            }
            let record = self.load_record()?;
            let kind = if self.reference_model {
                FrameKind::Reference
            } else {
                FrameKind::Substructure
            };
            self.run = Some(Run {
                structure: Structure::new(kind, self.dt_s),
                record,
                t0: self.pending_t0,
                outputs: None,
                record_hint: Default::default(),
            });
        }
        Ok(())
    }

    fn outputs(&mut self) -> Result<Outputs, String> {
        self.ensure_run()?;
        let run = self.run.as_ref().expect("ensured");
        if let Some(o) = run.outputs {
            return Ok(o);
        }
        let ag = self.ag_now(run);
        let force = self.force;
        let run = self.run.as_mut().expect("ensured");
        let o = run.structure.evaluate(ag, force);
        run.outputs = Some(o);
        Ok(o)
    }

    fn invalidate(&mut self) {
        if let Some(r) = &mut self.run {
            r.outputs = None;
        }
    }

    /// Resolves the ground-motion parameter: a shipped record (from the FMU's resources when the
    /// host gave them, else the copy built into the binary), a CSV path, or none.
    fn load_record(&self) -> Result<Option<Record>, String> {
        let spec = self.ground_motion.trim();
        if spec.is_empty() {
            return Ok(None);
        }
        if let Some(file) = marths_benchmark::ground_motion::builtin_file_name(spec)
            && let Some(dir) = &self.resource_dir
        {
            let path = dir.join("ground_motions").join(file);
            if path.exists() {
                return Record::from_csv_file(&path)
                    .map(Some)
                    .map_err(|e| e.to_string());
            }
        }
        Record::resolve(spec)
            .map(Some)
            .map_err(|e| format!("ground_motion = \"{spec}\": {e}"))
    }
}

impl Model for StructureFmu {
    const MODEL_IDENTIFIER: &'static str = "marths_structure";

    fn model_info() -> ModelInfo {
        ModelInfo {
            model_name: "marths_structure",
            description: "3-storey 3-bay steel frame of the maRTHS benchmark: numerical substructure or whole reference structure, Newmark average acceleration",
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
        VARIABLES
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        // The shipped records would silently come from the binary's copies: say so.
        if let Some(dir) = ctx.resource_dir()
            && !dir.join("ground_motions").is_dir()
        {
            ctx.log_warning(&format!(
                "the resources folder {} has no ground_motions/ folder (a wrong fmuResourceLocation?): \
                 the shipped records will be read from the copies built into this binary",
                dir.display()
            ));
        }
        Ok(Self {
            reference_model: false,
            ground_motion: String::new(),
            scale: 0.4,
            dt_s: 1.0 / 1024.0,
            ag_input: 0.0,
            force: InterfaceForce::ZERO,
            run: None,
            resource_dir: ctx.resource_dir().map(|p| p.to_path_buf()),
            pending_t0: 0.0,
        })
    }

    fn get_real(&mut self, r: u32) -> Result<f64, String> {
        if let Some(x) = self.parameter_value(r) {
            return Ok(x);
        }
        let o = self.outputs()?;
        Self::output_value(&o, r)
            .ok_or_else(|| format!("no Real variable with value reference {r}"))
    }

    fn get_reals(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), (usize, String)> {
        // The outputs are evaluated (the Newmark solve) at most once per call.
        marths_fmi2::get_reals_evaluating_once(self, vrs, values, Self::outputs, Self::output_value)
    }

    fn set_real(&mut self, r: u32, value: f64) -> Result<(), String> {
        if r < vr::AG {
            self.run = None;
        }
        match r {
            vr::GROUND_MOTION_SCALE => self.scale = value,
            vr::INTEGRATION_STEP => {
                if value <= 0.0 {
                    return Err(format!("integration_step = {value} s must be > 0"));
                }
                self.dt_s = value
            }
            vr::AG => self.ag_input = value,
            vr::F_X => self.force.f_x = value,
            vr::M_J7 => self.force.m_j7 = value,
            vr::M_J6 => self.force.m_j6 = value,
            _ => {
                return Err(format!(
                    "no settable Real variable with value reference {r}"
                ));
            }
        }
        self.invalidate();
        Ok(())
    }

    fn get_boolean(&mut self, r: u32) -> Result<bool, String> {
        match r {
            vr::REFERENCE_MODEL => Ok(self.reference_model),
            _ => Err(format!("no Boolean variable with value reference {r}")),
        }
    }

    fn set_boolean(&mut self, r: u32, value: bool) -> Result<(), String> {
        match r {
            vr::REFERENCE_MODEL => {
                self.run = None;
                self.reference_model = value;
                Ok(())
            }
            _ => Err(format!("no Boolean variable with value reference {r}")),
        }
    }

    fn get_string(&mut self, r: u32) -> Result<String, String> {
        match r {
            vr::GROUND_MOTION => Ok(self.ground_motion.clone()),
            _ => Err(format!("no String variable with value reference {r}")),
        }
    }

    fn set_string(&mut self, r: u32, value: &str) -> Result<(), String> {
        match r {
            vr::GROUND_MOTION => {
                self.run = None;
                self.ground_motion = value.to_string();
                Ok(())
            }
            _ => Err(format!("no String variable with value reference {r}")),
        }
    }

    fn enter_initialization_mode(
        &mut self,
        experiment: &marths_fmi2::Experiment,
        _ctx: &Context,
    ) -> Result<(), String> {
        // Remember t0 now; the run itself is built when the parameters are final.
        self.run = None;
        self.pending_t0 = experiment.start_time;
        Ok(())
    }

    fn exit_initialization_mode(&mut self, _ctx: &Context) -> Result<(), String> {
        self.ensure_run()
    }

    fn do_step(&mut self, _t: f64, h: f64, _ctx: &Context) -> Result<(), StepError> {
        if (h - self.dt_s).abs() > 1e-9 * self.dt_s {
            return Err(StepError::Error(format!(
                "communication step {h} s differs from integration_step = {} s (the Newmark matrices are factorised for that step)",
                self.dt_s
            )));
        }
        let force = self.force;
        let Some(ag) = self.run.as_ref().map(|run| self.ag_now(run)) else {
            return Err(StepError::Error("not initialised".into()));
        };
        let run = self.run.as_mut().expect("checked");
        run.structure.commit(ag, force);
        run.outputs = None;
        Ok(())
    }

    fn serialize(&self, w: &mut StateWriter) {
        w.write_bool(self.reference_model);
        w.write_str(&self.ground_motion);
        w.write_f64(self.scale);
        w.write_f64(self.dt_s);
        w.write_f64(self.ag_input);
        w.write_f64s(&[self.force.f_x, self.force.m_j7, self.force.m_j6]);
        w.write_f64(self.pending_t0);
        w.write_bool(self.run.is_some());
        if let Some(run) = &self.run {
            let s = run.structure.state();
            w.write_f64(run.t0);
            w.write_u64(s.steps);
            w.write_f64(s.ag_mps2);
            w.write_f64s(s.u.as_slice());
            w.write_f64s(s.v.as_slice());
            w.write_f64s(s.a.as_slice());
        }
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        self.reference_model = r.read_bool()?;
        self.ground_motion = r.read_string()?;
        self.scale = r.read_f64()?;
        self.dt_s = r.read_f64()?;
        self.ag_input = r.read_f64()?;
        let f = r.read_f64s()?;
        if f.len() != 3 {
            return Err("structure state: force vector of wrong length".into());
        }
        self.force = InterfaceForce {
            f_x: f[0],
            m_j7: f[1],
            m_j6: f[2],
        };
        self.pending_t0 = r.read_f64()?;
        self.run = None;
        if r.read_bool()? {
            let t0 = r.read_f64()?;
            let steps = r.read_u64()?;
            let ag = r.read_f64()?;
            let (u, v, a) = (r.read_f64s()?, r.read_f64s()?, r.read_f64s()?);
            let record = self.load_record()?;
            let kind = if self.reference_model {
                FrameKind::Reference
            } else {
                FrameKind::Substructure
            };
            let mut structure = Structure::new(kind, self.dt_s);
            let state = crate::State {
                u: u.into(),
                v: v.into(),
                a: a.into(),
                steps,
                ag_mps2: ag,
            };
            structure.set_state(&state).map_err(|e| e.to_string())?;
            self.run = Some(Run {
                structure,
                record,
                t0,
                outputs: None,
                record_hint: Default::default(),
            });
        }
        Ok(())
    }
}

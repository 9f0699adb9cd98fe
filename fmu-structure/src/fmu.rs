//! The marths_structure FMU: variable table and [`Model`] implementation (docs/interfaces.md).
//!
//! Every `fmi2DoStep` is a whole number of Newmark steps (`integration_step`); the outputs at a
//! communication point are the Newmark solution for the committed state and the inputs as they
//! are now (held from the last point until the host sets them).

use crate::{FrameKind, Outputs, Structure};
use marths_benchmark::{DEFAULT_STOP_TIME_S, DT_S};
use marths_benchmark::{InterfaceForce, Record};
use marths_fmi2::{
    Context, DefaultExperiment, Model, SampleTime, StateReader, StateWriter, StepError, StepSizes,
    Table, Type, Variable, model_info, store,
};
use std::sync::LazyLock;

/// The inputs every output depends on directly (implicit Newmark).
const INPUTS: &[&str] = &["ag", "f_x", "m_j7", "m_j6"];

/// The model's page of `documentation/index.html` (what it models, how to connect it).
const ABOUT: &str = include_str!("../doc/about.html");

static TABLE: LazyLock<Table<StructureFmu, Outputs>> = LazyLock::new(|| {
    let run = DefaultExperiment::fixed_step(DEFAULT_STOP_TIME_S, DT_S);
    let info = model_info!("marths_structure", StepSizes::Samples, ABOUT);
    let mut t = Table::<StructureFmu, Outputs>::new(info.with_default_experiment(run));
    t.boolean(
        Variable::parameter("reference_model", Type::boolean(false)).description(
            "true: the whole reference frame (force inputs ignored); false: the numerical substructure",
        ),
        |m| m.reference_model,
        |m, v| store(&mut m.reference_model, v),
    )
    .string(
        Variable::parameter("ground_motion", Type::string("")).description(
            "\"el-centro\", \"kobe\", \"morgan-hill\" (shipped records), \
             a CSV path (time_s,accel_m_per_s2), or \"\" to use the input ag",
        ),
        |m| m.ground_motion.clone(),
        |m, v| store(&mut m.ground_motion, v.to_string()),
    )
    .real(
        Variable::parameter(
            "ground_motion_scale",
            Type::real(marths_benchmark::DEFAULT_INTENSITY).min(0.0),
        )
        .description("intensity factor applied to the record (the benchmark's 40 %)"),
        |m| m.scale,
        |m, v| store(&mut m.scale, v),
    )
    .real(
        Variable::parameter(
            "integration_step",
            Type::real(marths_benchmark::DT_S).unit("s").min(0.0),
        )
        .description("Newmark time step: every doStep is a whole number of these steps"),
        |m| m.dt_s,
        |m, v| {
            if v <= 0.0 {
                let v = marths_fmi2::readable(v);
                return Err(format!("integration_step = {v} s must be > 0"));
            }
            store(&mut m.dt_s, v)
        },
    )
    .real(
        Variable::input("ag", Type::real(0.0).unit("m/s2"))
            .description("ground acceleration (used when ground_motion is \"\")"),
        |m| m.ag_input,
        |m, v| m.set_input(|m| m.ag_input = v),
    );
    t.real(
        Variable::input("f_x", Type::real(0.0).unit("N"))
            .description("specimen restoring force on equation 27 (NS sign convention)"),
        |m| m.force.f_x,
        |m, v| m.set_input(|m| m.force.f_x = v),
    )
    .real(
        Variable::input("m_j7", Type::real(0.0).unit("N.m"))
            .description("specimen moment on equation 21 (joint 7 rotation)"),
        |m| m.force.m_j7,
        |m, v| m.set_input(|m| m.force.m_j7 = v),
    )
    .real(
        Variable::input("m_j6", Type::real(0.0).unit("N.m"))
            .description("specimen moment on equation 29 (joint 6 rotation)"),
        |m| m.force.m_j6,
        |m, v| m.set_input(|m| m.force.m_j6 = v),
    );
    t.output(
        Variable::output("x_target_1", Type::REAL.unit("mm"))
            .depends_on(INPUTS)
            .description("actuator 1 target (coupler kinematics)"),
        |o| o.x_target_mm[0],
    )
    .output(
        Variable::output("x_target_2", Type::REAL.unit("mm"))
            .depends_on(INPUTS)
            .description("actuator 2 target (coupler kinematics)"),
        |o| o.x_target_mm[1],
    )
    .output(
        Variable::output("x", Type::REAL.unit("mm"))
            .depends_on(INPUTS)
            .description("interface (joint 7) horizontal displacement, 1000 U27"),
        |o| o.x_mm,
    )
    .output(
        Variable::output("theta", Type::REAL.unit("rad"))
            .depends_on(INPUTS)
            .description("interface rotation, -U21"),
        |o| o.theta_rad,
    )
    .output(
        Variable::output("x2", Type::REAL.unit("m"))
            .depends_on(INPUTS)
            .description("storey 2 horizontal displacement, U26"),
        |o| o.x2_m,
    )
    .output(
        Variable::output("theta2", Type::REAL.unit("rad"))
            .depends_on(INPUTS)
            .description("joint 12 rotation, U22"),
        |o| o.theta2_rad,
    )
    .output(
        Variable::output("x3", Type::REAL.unit("m"))
            .depends_on(INPUTS)
            .description("storey 3 horizontal displacement, U13"),
        |o| o.x3_m,
    )
    .output(
        Variable::output("theta3", Type::REAL.unit("rad"))
            .depends_on(INPUTS)
            .description("joint 16 rotation, U3"),
        |o| o.theta3_rad,
    )
    .output(
        Variable::output("ag_applied", Type::REAL.unit("m/s2"))
            .depends_on(INPUTS)
            .description("ground acceleration applied at this point"),
        |o| o.ag_applied_mps2,
    );
    t
});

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
    /// Sets an input and voids the outputs computed for the old inputs.
    fn set_input(&mut self, set: impl FnOnce(&mut Self)) -> Result<(), String> {
        set(self);
        self.invalidate();
        Ok(())
    }

    /// The ground acceleration at the current point.
    fn ag_now(&self, run: &Run) -> f64 {
        match &run.record {
            Some(rec) => {
                let mut hint = run.record_hint.get();
                let a = rec
                    .accel_at_hinted(run.t0 + run.structure.steps() as f64 * self.dt_s, &mut hint);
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
                    marths_fmi2::readable(self.dt_s)
                ));
            }
            if !(0.0..=100.0).contains(&self.scale) {
                return Err(format!(
                    "ground_motion_scale = {} must be within [0, 100]",
                    marths_fmi2::readable(self.scale)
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
        load_record(spec, self.resource_dir.as_deref())
            .map(Some)
            .map_err(|e| format!("ground_motion = \"{spec}\": {e}"))
    }
}

/// The ground-motion record `spec` names: a shipped record (el-centro, kobe, morgan-hill) from
/// `resource_dir/ground_motions/` when that file exists, else the copy built into the binary; any
/// other `spec` is the path of a CSV file `time_s,accel_m_per_s2`. Shared by marths_structure and
/// marths_rig_target, so both drive the frame with the same samples.
pub(crate) fn load_record(
    spec: &str,
    resource_dir: Option<&std::path::Path>,
) -> Result<Record, String> {
    if let Some(file) = marths_benchmark::ground_motion::builtin_file_name(spec)
        && let Some(dir) = resource_dir
    {
        let path = dir.join("ground_motions").join(file);
        if path.exists() {
            return Record::from_csv_file(&path).map_err(|e| e.to_string());
        }
    }
    Record::resolve(spec).map_err(|e| e.to_string())
}

impl Model for StructureFmu {
    type Outputs = Outputs;

    fn table() -> &'static Table<Self, Outputs> {
        &TABLE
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
            scale: marths_benchmark::DEFAULT_INTENSITY,
            dt_s: marths_benchmark::DT_S,
            ag_input: 0.0,
            force: InterfaceForce::ZERO,
            run: None,
            resource_dir: ctx.resource_dir().map(|p| p.to_path_buf()),
            pending_t0: 0.0,
        })
    }

    fn evaluate(&mut self) -> Result<Outputs, String> {
        self.outputs()
    }

    fn parameters_changed(&mut self) {
        self.run = None;
    }

    fn sample_time(&self) -> SampleTime {
        SampleTime {
            seconds: self.dt_s,
            parameter: "integration_step",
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

    fn exit_initialization_mode(&mut self, ctx: &Context) -> Result<(), String> {
        // A frame with no record and no ground acceleration stays at rest: say so, since a run of
        // it alone with its defaults would otherwise give all-zero outputs silently.
        // Logged as an event, not a warning: fmi2Warning from a valid call with the defaults would
        // fail hosts that require fmi2OK.
        if self.ground_motion.trim().is_empty() && self.ag_input == 0.0 {
            ctx.log_event(
                "no ground motion: ground_motion is \"\" and the input ag is 0 at the end of \
                 initialisation, so the frame stays at rest unless ag is set during the run or a \
                 specimen force moves it (set ground_motion to el-centro, kobe, morgan-hill or a CSV \
                 file, or connect ag)",
            );
        }
        self.ensure_run()
    }

    fn do_step(&mut self, _t: f64, _h: f64, _ctx: &Context) -> Result<(), StepError> {
        let force = self.force;
        let Some(ag) = self.run.as_ref().map(|run| self.ag_now(run)) else {
            return Err(StepError::Error("not initialised".into()));
        };
        let run = self.run.as_mut().expect("checked");
        run.structure.commit(ag, force);
        run.outputs = None;
        if !run.structure.state_is_finite() {
            return Err(StepError::Error(format!(
                "the frame's state became non-finite at step {} (inputs ag = {ag} m/s2, f_x = {} N, \
                 m_j7 = {} N.m, m_j6 = {} N.m)",
                run.structure.steps(),
                force.f_x,
                force.m_j7,
                force.m_j6
            )));
        }
        Ok(())
    }

    fn serialize(&self, w: &mut StateWriter) {
        // The parameters and inputs are the table's: the layer saves them.
        w.write_f64(self.pending_t0);
        w.write_bool(self.run.is_some());
        if let Some(run) = &self.run {
            let s = run.structure.state();
            w.write_f64(run.t0);
            w.write_u64(s.steps);
            w.write_f64(s.ag_mps2);
            w.write_f64s(s.q.as_slice());
            w.write_f64s(s.qd.as_slice());
            w.write_f64s(s.qdd.as_slice());
        }
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        self.pending_t0 = r.read_f64()?;
        self.run = None;
        if r.read_bool()? {
            let t0 = r.read_f64()?;
            let steps = r.read_u64()?;
            let ag = r.read_f64()?;
            let (u, v, a) = (r.read_f64s()?, r.read_f64s()?, r.read_f64s()?);
            // Checked as the run that saved the state was: a corrupt state is an error.
            self.ensure_run()?;
            let run = self.run.as_mut().expect("ensured");
            run.t0 = t0;
            let state = crate::State {
                q: u.into(),
                qd: v.into(),
                qdd: a.into(),
                steps,
                ag_mps2: ag,
            };
            run.structure.set_state(&state).map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

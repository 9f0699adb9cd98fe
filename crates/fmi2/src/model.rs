//! What a physics crate implements: [`Model`], and what it is handed: [`Context`], [`Experiment`].
//! The model-level attributes its table starts from are in [`crate::info`].

use std::path::{Path, PathBuf};

use crate::ffi::Status;
use crate::logging::Logger;
use crate::serialization::{StateReader, StateWriter};
use crate::table::Table;

/// A model's sample time ([`Model::sample_time`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleTime {
    /// The period, s.
    pub seconds: f64,
    /// The parameter that sets it, named in messages about step sizes.
    pub parameter: &'static str,
}

/// The arguments of `fmi2SetupExperiment` (or their defaults when the host did not call it:
/// start 0 s, no stop time, no tolerance).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Experiment {
    /// `startTime`, s
    pub start_time: f64,
    /// `stopTime`, s, when defined: the layer rejects steps beyond it.
    pub stop_time: Option<f64>,
    /// `tolerance`, when defined.
    pub tolerance: Option<f64>,
}

impl Default for Experiment {
    fn default() -> Self {
        Experiment {
            start_time: 0.0,
            stop_time: None,
            tolerance: None,
        }
    }
}

/// A failed `do_step`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum StepError {
    /// The model cannot go on from the current communication point (say, the end of a record):
    /// `fmi2DoStep` returns `fmi2Discard`, time stays at the current point (`fmi2LastSuccessfulTime`),
    /// `fmi2GetBooleanStatus(fmi2Terminated)` answers true, and the instance is StepFailed.
    Discard(String),
    /// The step failed: `fmi2DoStep` returns `fmi2Error` and the instance is StepFailed (outputs can
    /// still be read; terminate, reset, or restore a saved FMU state).
    Error(String),
}

/// What the layer hands the model: who it is, where its resources are, and a logger.
#[derive(Clone, Debug)]
pub struct Context {
    instance_name: String,
    resource_dir: Option<PathBuf>,
    pub(crate) logger: Logger,
}

impl Context {
    /// A context outside any C host, for a model crate's own tests: messages go to stderr.
    pub fn new(instance_name: &str, resource_dir: Option<PathBuf>) -> Context {
        Context {
            instance_name: instance_name.to_owned(),
            resource_dir,
            logger: Logger::stderr(instance_name),
        }
    }

    pub(crate) fn with_logger(
        instance_name: &str,
        resource_dir: Option<PathBuf>,
        logger: Logger,
    ) -> Context {
        Context {
            instance_name: instance_name.to_owned(),
            resource_dir,
            logger,
        }
    }

    /// `instanceName` of `fmi2Instantiate`.
    pub fn instance_name(&self) -> &str {
        &self.instance_name
    }

    /// The FMU's `resources` directory, decoded from `fmuResourceLocation`; `None` when the host
    /// passed NULL or something that is not a `file:` URI (a warning was logged then).
    pub fn resource_dir(&self) -> Option<&Path> {
        self.resource_dir.as_deref()
    }

    /// An informational message (category `logEvents`, shown only when the host enabled it).
    pub fn log_event(&self, message: &str) {
        self.logger.log(Status::Ok, message);
    }

    /// A warning (category `logStatusWarning`): the FMI call in progress returns `fmi2Warning`
    /// instead of `fmi2OK`.
    pub fn log_warning(&self, message: &str) {
        self.logger.log(Status::Warning, message);
    }
}

/// A simulation model exported as an FMI 2.0 Co-Simulation FMU by [`crate::export_fmi2!`].
///
/// The model lists its variables with their accessors in a [`Table`]; the layer does all
/// checking that the table allows before it calls an accessor: an accessor is only called for a
/// value reference of the right type that may be read or written in the current state, with a
/// finite Real within `[min, max]` or an Integer within its range or enumeration. A setter adds
/// the model's own checks (returning `Err` with a message that says what is wrong and what is
/// expected) and must leave the model unchanged when it rejects a value. A Real that a model hands
/// out (an output, a parameter) must be finite: the layer answers a non-finite one with
/// `fmi2Error` naming the variable, so no host ever receives `fmi2OK` with NaN.
///
/// Life cycle: `instantiate`, then the layer sets every parameter and input to its start value
/// from the table (so the model's own initial values for those never matter); `fmi2Reset`
/// repeats both. Then `enter_initialization_mode`, `exit_initialization_mode`, `do_step`...,
/// `terminate`. `Clone` is `fmi2GetFMUstate`.
///
/// Outputs at a communication point are a function of the committed state and of the inputs *as
/// they are now*: a master may read outputs before it sets that point's inputs (Jacobi coupling),
/// and then gets the outputs for the inputs still held from the last point. Per-sample state
/// (histories, noise, estimators) advances in `do_step` only, never in [`Model::evaluate`].
pub trait Model: Clone + Send + 'static {
    /// The Real outputs of one evaluation, from which the table's [`crate::Table::output`]
    /// accessors pick.
    type Outputs: Copy;

    /// The variable table (a `LazyLock` static), which also holds the model's
    /// [`ModelInfo`](crate::ModelInfo) (identifier, description, version, default experiment, step sizes).
    fn table() -> &'static Table<Self, Self::Outputs>;

    /// The table of an instance whose `fmuResourceLocation` is `resources` (`None`: none given,
    /// or not a local folder), read once in `fmi2Instantiate`: [`Model::table`] unless the
    /// model's variables depend on what its resources hold (a controller built for the rig file
    /// it ships has one target, measurement and command per actuator). Such a model builds the
    /// table from its resources here, keeps it for the process (one per distinct resource
    /// content, so repeated instantiation is cheap), and shares [`Model::table`]'s model
    /// identifier. `Err` makes `fmi2Instantiate` return NULL after logging the message.
    fn table_for(resources: Option<&Path>) -> Result<&'static Table<Self, Self::Outputs>, String> {
        let _ = resources;
        Ok(Self::table())
    }

    /// A new model. `Err` makes `fmi2Instantiate` return NULL after logging the message.
    fn instantiate(ctx: &Context) -> Result<Self, String>;

    /// The outputs at the current communication point for the inputs as they are now, without
    /// changing the state: called at most once per `fmi2GetReal` call that asks for outputs. `Err`
    /// (say, a displacement outside the model's kinematic range) makes that call return
    /// `fmi2Error` with the message.
    fn evaluate(&mut self) -> Result<Self::Outputs, String>;

    /// Called after an `fmi2Set*` call that set parameters (causality parameter), once per call.
    fn parameters_changed(&mut self) {}

    /// The model's sample time and the parameter that sets it (see [`StepSizes`](crate::StepSizes)); read at each
    /// `fmi2DoStep`.
    fn sample_time(&self) -> SampleTime;

    /// `fmi2EnterInitializationMode`, with the experiment of `fmi2SetupExperiment`. `Err` puts
    /// the instance in state Error (leave it by `fmi2Reset`).
    fn enter_initialization_mode(
        &mut self,
        _experiment: &Experiment,
        _ctx: &Context,
    ) -> Result<(), String> {
        Ok(())
    }

    /// `fmi2ExitInitializationMode`: the place to check parameters against each other and to
    /// compute calculated parameters. `Err` puts the instance in state Error.
    fn exit_initialization_mode(&mut self, _ctx: &Context) -> Result<(), String> {
        Ok(())
    }

    /// One step from the model's time `t` (s) over `h` (s, finite and > 0): commit the state at
    /// `t` with the inputs as they are now and advance. The layer computes `t` and `h` from the
    /// host's arguments as [`StepSizes`](crate::StepSizes) says (for [`StepSizes::Samples`](crate::StepSizes::Samples), `h` is exactly one
    /// sample). A state that becomes non-finite must be reported as [`StepError::Error`].
    fn do_step(&mut self, t: f64, h: f64, ctx: &Context) -> Result<(), StepError>;

    /// `fmi2Terminate`. `Err` puts the instance in state Error.
    fn terminate(&mut self, _ctx: &Context) -> Result<(), String> {
        Ok(())
    }

    /// Writes the model's dynamic state into an FMU state: what [`Model::deserialize`] needs
    /// beyond the table's variables that can be set (parameters and inputs), which the layer
    /// writes itself, through the table's readers, before this.
    fn serialize(&self, w: &mut StateWriter);

    /// Restores the state written by [`Model::serialize`] into `self`, a clone of a live instance
    /// of the same FMU and GUID whose parameters and inputs the layer has already set to the saved
    /// values through the table's setters (without [`Model::parameters_changed`]: rebuild here
    /// what depends on them, or reuse what the clone holds if they are the same). Fields that only
    /// depend on the instantiation need not be serialized. On `Err`, `self` is dropped.
    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String>;
}

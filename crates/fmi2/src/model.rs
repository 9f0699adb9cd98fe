//! What a physics crate implements: [`Model`], and what it is handed: [`Context`], [`Experiment`].

use std::path::{Path, PathBuf};

use crate::ffi::{Status, ValueReference};
use crate::logging::Logger;
use crate::serialization::{StateReader, StateWriter};
use crate::units::Unit;
use crate::variables::Variable;

/// `DefaultExperiment` of the model description.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DefaultExperiment {
    /// `startTime`, s
    pub start_time: f64,
    /// `stopTime`, s
    pub stop_time: Option<f64>,
    /// `tolerance` (relative)
    pub tolerance: Option<f64>,
    /// `stepSize`, s: the communication step the model is designed for
    pub step_size: Option<f64>,
}

/// Model-level attributes of the model description.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelInfo {
    /// `modelName`
    pub model_name: &'static str,
    /// `description`
    pub description: &'static str,
    /// `version` of the model
    pub version: &'static str,
    /// `DefaultExperiment`
    pub default_experiment: DefaultExperiment,
    /// `CoSimulation@canHandleVariableCommunicationStepSize`. Keep `true` unless the model truly
    /// cannot: fmpy stops early otherwise.
    pub can_handle_variable_communication_step_size: bool,
    /// Units beyond [`crate::units::UNITS`].
    pub extra_units: &'static [Unit],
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
/// The layer does all checking that the variable table allows before it calls the model: a
/// getter or setter is only called with a value reference of the right type that may be read or
/// written in the current state, with a finite Real within `[min, max]` or an Integer within its
/// range or enumeration. The model adds its own checks (returning `Err` with a message that says
/// what is wrong and what is expected) and must leave itself unchanged when it rejects a value.
///
/// Life cycle: `instantiate`, then the layer sets every parameter and input to its start value
/// from [`Model::variables`] (so the model's own initial values for those never matter); `fmi2Reset`
/// repeats both. Then `enter_initialization_mode`, `exit_initialization_mode`, `do_step`...,
/// `terminate`. `Clone` is `fmi2GetFMUstate`.
pub trait Model: Clone + Send + 'static {
    /// `modelIdentifier`: a C identifier, the name of the shared library in the FMU.
    const MODEL_IDENTIFIER: &'static str;

    /// Model name, description, version, default experiment.
    fn model_info() -> ModelInfo;

    /// The variable table (a `static`, or a `LazyLock` when start values are computed).
    fn variables() -> &'static [Variable];

    /// A new model. `Err` makes `fmi2Instantiate` return NULL after logging the message.
    fn instantiate(ctx: &Context) -> Result<Self, String>;

    /// The Real variable `vr`.
    fn get_real(&mut self, vr: ValueReference) -> Result<f64, String>;

    /// Sets the Real variable `vr`.
    fn set_real(&mut self, vr: ValueReference, value: f64) -> Result<(), String>;

    /// Several Real variables at once (one `fmi2GetReal`): `vrs` are known Real variables (the layer
    /// checked them), `values` as long. The default asks [`Model::get_real`] for each; a model whose
    /// outputs share work overrides it to do that work once per call. `Err((i, message))` names the
    /// position of the variable that failed.
    fn get_reals(
        &mut self,
        vrs: &[ValueReference],
        values: &mut [f64],
    ) -> Result<(), (usize, String)> {
        for (i, (&vr, value)) in vrs.iter().zip(values).enumerate() {
            *value = self.get_real(vr).map_err(|e| (i, e))?;
        }
        Ok(())
    }

    /// The Integer or enumeration variable `vr`.
    fn get_integer(&mut self, vr: ValueReference) -> Result<i32, String> {
        Err(format!(
            "the model does not implement get_integer (value reference {vr})"
        ))
    }

    /// Sets the Integer or enumeration variable `vr`.
    fn set_integer(&mut self, vr: ValueReference, _value: i32) -> Result<(), String> {
        Err(format!(
            "the model does not implement set_integer (value reference {vr})"
        ))
    }

    /// The Boolean variable `vr`.
    fn get_boolean(&mut self, vr: ValueReference) -> Result<bool, String> {
        Err(format!(
            "the model does not implement get_boolean (value reference {vr})"
        ))
    }

    /// Sets the Boolean variable `vr`.
    fn set_boolean(&mut self, vr: ValueReference, _value: bool) -> Result<(), String> {
        Err(format!(
            "the model does not implement set_boolean (value reference {vr})"
        ))
    }

    /// The String variable `vr`.
    fn get_string(&mut self, vr: ValueReference) -> Result<String, String> {
        Err(format!(
            "the model does not implement get_string (value reference {vr})"
        ))
    }

    /// Sets the String variable `vr`.
    fn set_string(&mut self, vr: ValueReference, _value: &str) -> Result<(), String> {
        Err(format!(
            "the model does not implement set_string (value reference {vr})"
        ))
    }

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

    /// One communication step from `current_communication_point` (s, already checked against the
    /// instance's time) over `step_size` (s, finite and > 0): commit the state at the current point
    /// with the inputs set there and advance.
    fn do_step(
        &mut self,
        current_communication_point: f64,
        step_size: f64,
        ctx: &Context,
    ) -> Result<(), StepError>;

    /// `fmi2Terminate`. `Err` puts the instance in state Error.
    fn terminate(&mut self, _ctx: &Context) -> Result<(), String> {
        Ok(())
    }

    /// Writes everything that [`Model::deserialize`] needs to restore this state.
    fn serialize(&self, w: &mut StateWriter);

    /// Restores the state written by [`Model::serialize`] into `self`, a clone of a live instance
    /// of the same FMU and GUID (fields that only depend on the instantiation need not be
    /// serialized). On `Err`, `self` is dropped.
    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String>;
}

/// [`Model::get_reals`] for a model whose outputs all come from one evaluation: `evaluate` runs at most
/// once per call, and only if an output is asked for; `output(o, vr)` picks output `vr` from the
/// evaluated outputs (`None`: `vr` is not an output, it is read with [`Model::get_real`]). Whether `vr`
/// is an output is asked of `output` on `O::default()`.
pub fn get_reals_evaluating_once<M: Model, O: Copy + Default>(
    model: &mut M,
    vrs: &[ValueReference],
    values: &mut [f64],
    evaluate: fn(&mut M) -> Result<O, String>,
    output: fn(&O, ValueReference) -> Option<f64>,
) -> Result<(), (usize, String)> {
    let mut evaluated: Option<O> = None;
    for (i, (&vr, value)) in vrs.iter().zip(values).enumerate() {
        *value = if output(&O::default(), vr).is_some() {
            let o = match evaluated {
                Some(o) => o,
                None => *evaluated.insert(evaluate(model).map_err(|e| (i, e))?),
            };
            output(&o, vr).expect("an output")
        } else {
            model.get_real(vr).map_err(|e| (i, e))?
        };
    }
    Ok(())
}

//! A model's attributes in the model description: [`ModelInfo`] (identifier, description,
//! version, [`DefaultExperiment`], [`StepSizes`], extra units, documentation), usually written
//! with [`model_info!`](crate::model_info).

use crate::units::Unit;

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

impl DefaultExperiment {
    /// No default experiment beyond a start at 0 s.
    pub const NONE: DefaultExperiment = DefaultExperiment {
        start_time: 0.0,
        stop_time: None,
        tolerance: None,
        step_size: None,
    };

    /// From 0 to `stop_time` in communication steps of `step_size` (no tolerance: co-simulation).
    pub const fn fixed_step(stop_time: f64, step_size: f64) -> Self {
        DefaultExperiment {
            stop_time: Some(stop_time),
            step_size: Some(step_size),
            ..Self::NONE
        }
    }
}

/// Model-level attributes of the model description; a model's [`Table`](crate::Table) starts from them
/// ([`Table::new`](crate::Table::new)), usually written with [`model_info!`](crate::model_info).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelInfo {
    /// `modelIdentifier` (a C identifier, the name of the shared library in the FMU), also the
    /// `modelName`.
    pub identifier: &'static str,
    /// `description`
    pub description: &'static str,
    /// `version` of the model
    pub version: &'static str,
    /// `DefaultExperiment`
    pub default_experiment: DefaultExperiment,
    /// Which communication steps the model takes; `CoSimulation@canHandleVariableCommunicationStepSize`
    /// follows from it.
    pub steps: StepSizes,
    /// Units beyond [`crate::units::UNITS`].
    pub extra_units: &'static [Unit],
    /// The model's part of `documentation/index.html` ([`crate::documentation`]), an HTML
    /// fragment: what it models and how to connect it.
    pub documentation: &'static str,
}

impl ModelInfo {
    /// The same attributes with this default experiment.
    pub const fn with_default_experiment(self, default_experiment: DefaultExperiment) -> Self {
        ModelInfo {
            default_experiment,
            ..self
        }
    }

    /// The same attributes with this description.
    pub const fn with_description(self, description: &'static str) -> Self {
        ModelInfo {
            description,
            ..self
        }
    }

    /// The same attributes with these units beyond [`crate::units::UNITS`].
    pub const fn with_units(self, extra_units: &'static [Unit]) -> Self {
        ModelInfo {
            extra_units,
            ..self
        }
    }
}

/// The [`ModelInfo`] of the calling crate's model: `model_info!(identifier, steps, documentation)`
/// takes the description and the version from the crate's manifest (`CARGO_PKG_DESCRIPTION`,
/// `CARGO_PKG_VERSION`), with no default experiment and no extra units (see
/// [`ModelInfo::with_default_experiment`], [`ModelInfo::with_units`], [`ModelInfo::with_description`]).
#[macro_export]
macro_rules! model_info {
    ($identifier:expr, $steps:expr, $documentation:expr $(,)?) => {
        $crate::ModelInfo {
            identifier: $identifier,
            description: env!("CARGO_PKG_DESCRIPTION"),
            version: env!("CARGO_PKG_VERSION"),
            default_experiment: $crate::DefaultExperiment::NONE,
            steps: $steps,
            extra_units: &[],
            documentation: $documentation,
        }
    };
}

/// Half-width of the window within which a communication step counts as a whole number of samples,
/// s: masters with an integer-nanosecond clock (libcosim) send 1/1024 s as 976562e-9 s, half a
/// nanosecond short, and their communication points drift by as much per step.
pub const STEP_TOLERANCE_S: f64 = 1e-9;

/// The communication steps a model takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepSizes {
    /// Every step is a whole number n >= 1 of [`Model::sample_time`](crate::Model::sample_time), within the rounding of an
    /// integer-nanosecond clock ([`STEP_TOLERANCE_S`]) or a relative 1e-9. The layer runs n samples
    /// of exactly that period, with the inputs held, so the model only ever sees one sample per
    /// [`Model::do_step`](crate::Model::do_step) and at exact times t0 + k T. Any other step is rejected with a message.
    /// `canHandleVariableCommunicationStepSize="false"`.
    Samples,
    /// Any step > 0 (`canHandleVariableCommunicationStepSize="true"`). A step within rounding of
    /// n T or T / n (T = [`Model::sample_time`](crate::Model::sample_time), n a whole number up to 2^16) is taken as exactly
    /// that value, so that integer-nanosecond clocks give the results of exact ones; the model's
    /// time is t0 plus the sum of its steps.
    Any,
}

impl StepSizes {
    /// `canHandleVariableCommunicationStepSize`.
    pub const fn can_handle_variable_communication_step_size(self) -> bool {
        matches!(self, StepSizes::Any)
    }
}

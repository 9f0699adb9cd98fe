//! What a controller FMU instance holds and does at run time, written once for marths_controller
//! (`fmu.rs`) and marths_rig_controller (`rig_fmu.rs`): the parameters, the inputs with which of
//! the targets were set since the last step, and the controller designed from the parameters. The
//! two FMUs wrap it (their tables reach its fields), and their [`Model`] implementations call the
//! methods here.
//!
//! [`Model`]: marths_fmi2::Model

use crate::controller::{
    Controller, ControllerInputs, ControllerOutputs, ControllerParams, MAX_ACTUATORS,
};
use crate::parameters::Parameters;
use marths_fmi2::{SampleTime, StateReader, StateWriter, StepError};

/// A controller FMU instance's state.
#[derive(Clone)]
pub(crate) struct ControllerState {
    pub(crate) params: ControllerParams,
    pub(crate) inputs: ControllerInputs,
    /// Whether `x_target_i` was set since the last `fmi2DoStep` (else it is held).
    pub(crate) target_set: [bool; MAX_ACTUATORS],
    pub(crate) controller: Option<Controller>,
    /// The number of actuators.
    n: usize,
}

impl Parameters for ControllerState {
    fn params(&self) -> &ControllerParams {
        &self.params
    }

    fn params_mut(&mut self) -> &mut ControllerParams {
        &mut self.params
    }
}

impl ControllerState {
    /// A new instance with these parameters, not designed yet.
    pub(crate) fn new(params: ControllerParams) -> Self {
        Self {
            n: params.plant.actuators(),
            params,
            inputs: ControllerInputs::default(),
            target_set: [false; MAX_ACTUATORS],
            controller: None,
        }
    }

    /// The designed controller, designing it now from the current parameters if needed (so that
    /// calculated parameters and outputs can be read in Initialization Mode too).
    pub(crate) fn designed(&mut self) -> Result<&mut Controller, String> {
        if self.controller.is_none() {
            self.controller = Some(Controller::design(&self.params)?);
        }
        Ok(self.controller.as_mut().expect("just designed"))
    }

    /// `Model::evaluate`: the outputs for the inputs as they are, targets not set since the last
    /// step held.
    pub(crate) fn evaluate(&mut self) -> Result<ControllerOutputs, String> {
        let inputs = self.inputs;
        let mut held = [false; MAX_ACTUATORS];
        for (h, set) in held.iter_mut().zip(&self.target_set).take(self.n) {
            *h = !set;
        }
        Ok(self.designed()?.evaluate_held(&inputs, held))
    }

    /// `Model::parameters_changed`: any design made from the old values is void.
    pub(crate) fn parameters_changed(&mut self) {
        self.controller = None;
    }

    /// `Model::sample_time`.
    pub(crate) fn sample_time(&self) -> SampleTime {
        SampleTime {
            seconds: self.params.sample_time_s,
            parameter: "sample_time",
        }
    }

    /// `Model::do_step`: one controller sample.
    pub(crate) fn do_step(&mut self) -> Result<(), StepError> {
        let c = self
            .controller
            .as_mut()
            .ok_or_else(|| StepError::Error("not initialised".into()))?;
        c.step(&self.inputs);
        self.target_set = [false; MAX_ACTUATORS];
        if !c.state_is_finite() {
            return Err(StepError::Error(format!(
                "the controller's state became non-finite at sample {}: the loop is unstable \
                 (check the design parameters and the plant)",
                c.steps()
            )));
        }
        Ok(())
    }

    /// `Model::serialize`: the parameters and inputs are the table's (the layer saves them); this
    /// adds which targets were set and the controller's run-time state.
    pub(crate) fn serialize(&self, w: &mut StateWriter) {
        for set in &self.target_set[..self.n] {
            w.write_bool(*set);
        }
        w.write_bool(self.controller.is_some());
        if let Some(c) = &self.controller {
            w.write_f64s(&c.save_state());
        }
    }

    /// `Model::deserialize`.
    pub(crate) fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        let mut target_set = [false; MAX_ACTUATORS];
        for set in &mut target_set[..self.n] {
            *set = r.read_bool()?;
        }
        let designed = r.read_bool()?;
        self.controller = if designed {
            let state = r.read_f64s()?;
            // Reuse the live design when the parameters are the same (no re-synthesis).
            let mut c = match self.controller.take() {
                Some(c) if *c.params() == self.params => c,
                _ => Controller::design(&self.params)?,
            };
            c.restore_state(&state)?;
            Some(c)
        } else {
            None
        };
        self.target_set = target_set;
        Ok(())
    }
}

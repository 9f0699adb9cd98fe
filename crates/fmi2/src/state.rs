//! The co-simulation state machine: the states of an instance and where each FMI function may be
//! called (FMI 2.0 section 4.2.4, see the table in the crate docs).

use std::fmt;

/// The state of one FMU instance.
///
/// `stepInProgress` and `stepCanceled` of the standard are never entered: `fmi2DoStep` runs
/// synchronously and never returns `fmi2Pending`, so `fmi2CancelStep` has nothing to cancel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum State {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// Ready for `fmi2DoStep`.
    StepComplete,
    /// The model discarded or failed the last step.
    StepFailed,
    /// After `fmi2Terminate`.
    Terminated,
    /// A model callback other than `do_step` failed; only `fmi2Reset`, `fmi2SetFMUstate` and
    /// `fmi2FreeInstance` lead out.
    Error,
    /// A call panicked; only `fmi2FreeInstance` (and `fmi2FreeFMUstate`) are accepted.
    Fatal,
}

impl State {
    /// Code in a serialized FMU state: the position in the declaration (do not reorder).
    pub(crate) const fn code(self) -> u64 {
        self as u64
    }

    /// Inverse of [`State::code`]; a Fatal state is never saved, so it is not accepted either.
    pub(crate) fn from_code(code: u64) -> Option<State> {
        let i = usize::try_from(code).ok()?;
        ALIVE.get(i).copied()
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self, f)
    }
}

use State::*;

/// Every state, in the order of their codes.
const EVERY: &[State] = &[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
    Fatal,
];
/// Every state but Fatal (the last).
const ALIVE: &[State] = EVERY.split_last().unwrap().1;
const READABLE: &[State] = &[InitializationMode, StepComplete, StepFailed, Terminated];
const WRITABLE: &[State] = &[Instantiated, InitializationMode, StepComplete];
const STEPPED: &[State] = &[StepComplete, StepFailed, Terminated];

/// An FMI function and the states it may be called in.
#[derive(Debug)]
pub(crate) struct Rule {
    pub function: &'static str,
    pub allowed: &'static [State],
    /// `allowed` as a bit set of state codes (checked on every call).
    mask: u64,
}

impl Rule {
    const fn new(function: &'static str, allowed: &'static [State]) -> Rule {
        let mut mask = 0;
        let mut i = 0;
        while i < allowed.len() {
            mask |= 1 << allowed[i].code();
            i += 1;
        }
        Rule {
            function,
            allowed,
            mask,
        }
    }

    /// `Err` with a message naming the function, the state and the allowed states.
    pub(crate) fn check(&self, state: State) -> Result<(), String> {
        if self.mask & (1 << state.code()) != 0 {
            return Ok(());
        }
        let allowed: Vec<String> = self.allowed.iter().map(State::to_string).collect();
        let hint = match state {
            Fatal => "; a previous call panicked: free the instance",
            Error => "; call fmi2Reset or fmi2SetFMUstate to leave it",
            _ => "",
        };
        Err(format!(
            "not allowed in state {state} (only in {}){hint}",
            allowed.join(", ")
        ))
    }
}

pub(crate) const SET_DEBUG_LOGGING: Rule = Rule::new("fmi2SetDebugLogging", ALIVE);
pub(crate) const SETUP_EXPERIMENT: Rule = Rule::new("fmi2SetupExperiment", &[Instantiated]);
pub(crate) const ENTER_INITIALIZATION_MODE: Rule =
    Rule::new("fmi2EnterInitializationMode", &[Instantiated]);
pub(crate) const EXIT_INITIALIZATION_MODE: Rule =
    Rule::new("fmi2ExitInitializationMode", &[InitializationMode]);
pub(crate) const TERMINATE: Rule = Rule::new("fmi2Terminate", &[StepComplete, StepFailed]);
pub(crate) const RESET: Rule = Rule::new("fmi2Reset", ALIVE);
pub(crate) const GET_REAL: Rule = Rule::new("fmi2GetReal", READABLE);
pub(crate) const GET_INTEGER: Rule = Rule::new("fmi2GetInteger", READABLE);
pub(crate) const GET_BOOLEAN: Rule = Rule::new("fmi2GetBoolean", READABLE);
pub(crate) const GET_STRING: Rule = Rule::new("fmi2GetString", READABLE);
pub(crate) const SET_REAL: Rule = Rule::new("fmi2SetReal", WRITABLE);
pub(crate) const SET_INTEGER: Rule = Rule::new("fmi2SetInteger", WRITABLE);
pub(crate) const SET_BOOLEAN: Rule = Rule::new("fmi2SetBoolean", WRITABLE);
pub(crate) const SET_STRING: Rule = Rule::new("fmi2SetString", WRITABLE);
pub(crate) const GET_FMU_STATE: Rule = Rule::new("fmi2GetFMUstate", ALIVE);
pub(crate) const SET_FMU_STATE: Rule = Rule::new("fmi2SetFMUstate", ALIVE);
pub(crate) const FREE_FMU_STATE: Rule = Rule::new("fmi2FreeFMUstate", EVERY);
pub(crate) const SERIALIZED_FMU_STATE_SIZE: Rule = Rule::new("fmi2SerializedFMUstateSize", ALIVE);
pub(crate) const SERIALIZE_FMU_STATE: Rule = Rule::new("fmi2SerializeFMUstate", ALIVE);
pub(crate) const DESERIALIZE_FMU_STATE: Rule = Rule::new("fmi2DeSerializeFMUstate", ALIVE);
pub(crate) const GET_DIRECTIONAL_DERIVATIVE: Rule =
    Rule::new("fmi2GetDirectionalDerivative", ALIVE);
pub(crate) const SET_REAL_INPUT_DERIVATIVES: Rule = Rule::new("fmi2SetRealInputDerivatives", ALIVE);
pub(crate) const GET_REAL_OUTPUT_DERIVATIVES: Rule =
    Rule::new("fmi2GetRealOutputDerivatives", ALIVE);
pub(crate) const DO_STEP: Rule = Rule::new("fmi2DoStep", &[StepComplete]);
pub(crate) const CANCEL_STEP: Rule = Rule::new("fmi2CancelStep", ALIVE);
pub(crate) const GET_STATUS: Rule = Rule::new("fmi2GetStatus", STEPPED);
pub(crate) const GET_REAL_STATUS: Rule = Rule::new("fmi2GetRealStatus", STEPPED);
pub(crate) const GET_INTEGER_STATUS: Rule = Rule::new("fmi2GetIntegerStatus", STEPPED);
pub(crate) const GET_BOOLEAN_STATUS: Rule = Rule::new("fmi2GetBooleanStatus", STEPPED);
pub(crate) const GET_STRING_STATUS: Rule = Rule::new("fmi2GetStringStatus", STEPPED);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_for_every_saved_state_and_fatal_is_never_read_back() {
        for (i, s) in EVERY.iter().enumerate() {
            assert_eq!(s.code(), i as u64);
            let back = State::from_code(s.code());
            assert_eq!(back, (*s != Fatal).then_some(*s), "{s}");
        }
        assert_eq!(State::from_code(EVERY.len() as u64), None);
        assert_eq!(State::from_code(u64::MAX), None);
    }
}

//! One FMU instance: the state machine around a [`Model`], in safe Rust. The `abi` module turns
//! C pointers into the slices and strings these methods take; every method returns the status for
//! the host or an error message that the caller logs (prefixed with the function name) before
//! returning `fmi2Error`.

use std::ffi::CString;

use crate::ffi::{Component, FmuStatePointer, Status, ValueReference};
use crate::info::{STEP_TOLERANCE_S, StepSizes};
use crate::logging::Category;
use crate::model::{Context, Experiment, Model, SampleTime, StepError};
use crate::serialization::{StateReader, StateWriter};
use crate::state::State;
use crate::table::Table;
use crate::value::{Access, Binding, StatusReport, Value, Visitor};
use crate::variables::{BaseType, Causality, Variable};

/// Relative tolerance on `currentCommunicationPoint` and on step sizes: masters that add `t += h`
/// drift by a few ulps.
const TIME_TOLERANCE: f64 = 1e-9;

/// The largest n for which a step of T / n is recognised as such (see [`StepSizes::Any`]).
const MAX_STEP_DIVISOR: f64 = 65536.0;

/// First bytes of a serialized FMU state.
const SERIALIZATION_MAGIC: &[u8] = b"marths-fmi2 FMU state";
/// Version of the layer's part of the serialized format.
const SERIALIZATION_FORMAT: u64 = 3;

/// The first field of every [`Instance`] and [`Snapshot`], so that a pointer of the wrong kind or
/// of another FMU loaded in the same process is rejected instead of misread.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Tag {
    magic: u64,
    model: u64,
}

impl Tag {
    const INSTANCE: u64 = u64::from_le_bytes(*b"mrthsIns");
    const SNAPSHOT: u64 = u64::from_le_bytes(*b"mrthsSnp");

    fn new<M: Model>(magic: u64) -> Tag {
        Tag {
            magic,
            model: M::table().identifier_hash(),
        }
    }
}

/// What the layer itself keeps of a run, saved with the model in an FMU state.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Session {
    pub(crate) state: State,
    /// The communication point the next `fmi2DoStep` must start from, s, on the host's clock.
    time: f64,
    /// The model's own time, s: t0 plus the exact steps taken (see [`StepSizes`]).
    model_time: f64,
    /// Samples taken since t0 ([`StepSizes::Samples`]): the model's time is t0 + samples T.
    samples: u64,
    /// The last (host step, sample time) and what the model made of it (the number of samples,
    /// or the snapped step): hosts keep their step, so the rule runs once.
    last_step: Option<(u64, u64, StepPlan)>,
    experiment: Experiment,
    /// The last `fmi2DoStep` returned Discard: `fmi2Terminated` is true.
    discarded: bool,
}

impl Session {
    fn new() -> Session {
        Session {
            state: State::Instantiated,
            time: 0.0,
            model_time: 0.0,
            samples: 0,
            last_step: None,
            experiment: Experiment::default(),
            discarded: false,
        }
    }

    fn start_at(&mut self, t0: f64) {
        self.time = t0;
        self.model_time = t0;
        self.samples = 0;
    }
}

/// What a host's step becomes for the model (see [`StepSizes`]).
#[derive(Clone, Copy, Debug, PartialEq)]
enum StepPlan {
    /// n samples ([`StepSizes::Samples`]); `None`: not a whole number of samples.
    Samples(Option<u64>),
    /// One step of this size ([`StepSizes::Any`]).
    Step(f64),
}

/// `h` as a whole number of samples of `period`, if it is one within the rounding of an
/// integer-nanosecond clock.
fn whole_samples(h: f64, period: f64) -> Option<u64> {
    let n = (h / period).round();
    (n >= 1.0 && (h - n * period).abs() <= STEP_TOLERANCE_S + TIME_TOLERANCE * h)
        .then_some(n as u64)
}

/// `h`, or the exact n T or T / n it rounds from (see [`StepSizes::Any`]).
fn snapped_step(h: f64, period: f64) -> f64 {
    if let Some(n) = whole_samples(h, period) {
        return n as f64 * period;
    }
    let n = (period / h).round();
    if (2.0..=MAX_STEP_DIVISOR).contains(&n)
        && (h - period / n).abs() <= STEP_TOLERANCE_S + TIME_TOLERANCE * h
    {
        return period / n;
    }
    h
}

/// An `fmi2FMUstate`: a copy of the session and the model.
#[repr(C)]
#[derive(Debug)]
pub(crate) struct Snapshot<M> {
    tag: Tag,
    session: Session,
    model: M,
}

impl<M> Snapshot<M> {
    /// Marks the snapshot as freed (see [`Instance::untag`]).
    pub(crate) fn untag(&mut self) {
        self.tag.magic = 0;
    }
}

/// A new model with the table's start values set.
fn fresh_model<M: Model>(ctx: &Context, table: &Table<M, M::Outputs>) -> Result<M, String> {
    struct Start<'a, M> {
        model: &'a mut M,
        variable: &'a Variable,
    }
    impl<M> Visitor<M> for Start<'_, M> {
        type Output = Result<(), String>;
        fn visit<T: Value>(&mut self, binding: &Binding<M, T>) -> Result<(), String> {
            match (T::start(&self.variable.ty), binding) {
                (Some(x), Binding::Stored { set, .. }) => set(self.model, x),
                // Not reached for a valid table: parameters and inputs have start values and setters.
                _ => Err("the table gives no start value or setter".into()),
            }
        }
    }
    let mut model = M::instantiate(ctx)?;
    let settable = table
        .bindings()
        .filter(|(v, _)| matches!(v.causality, Causality::Parameter | Causality::Input));
    for (variable, access) in settable {
        let mut start = Start {
            model: &mut model,
            variable,
        };
        let result = access
            .visit(&mut start)
            .unwrap_or_else(|| Err("the table gives no start value or setter".into()));
        result.map_err(|e| {
            format!(
                "the model rejected the start value of {}: {e}",
                variable.describe()
            )
        })?;
    }
    model.parameters_changed();
    Ok(model)
}

/// An FMU instance.
#[repr(C)]
#[derive(Debug)]
pub(crate) struct Instance<M: Model> {
    tag: Tag,
    guid: String,
    /// [`Model::table_for`] this instance's resources.
    table: &'static Table<M, M::Outputs>,
    pub(crate) ctx: Context,
    pub(crate) session: Session,
    model: M,
    /// The strings of the last `fmi2GetString`, valid until the next one.
    strings: Vec<CString>,
}

impl<M: Model> Instance<M> {
    /// Instantiates the model and sets the start values of `table` (the model's
    /// [`Model::table_for`] the resources of `ctx`), whose GUID is `guid`
    /// ([`guid_of`](crate::guid_of)).
    pub(crate) fn new(
        ctx: Context,
        guid: String,
        table: &'static Table<M, M::Outputs>,
    ) -> Result<Instance<M>, String> {
        let model = fresh_model::<M>(&ctx, table)?;
        let dir = ctx
            .resource_dir()
            .map_or_else(|| "none".to_owned(), |d| d.display().to_string());
        ctx.log_event(&format!(
            "fmi2Instantiate: {} {guid}, resources: {dir}",
            table.info().identifier
        ));
        Ok(Instance {
            tag: Tag::new::<M>(Tag::INSTANCE),
            guid,
            table,
            ctx,
            session: Session::new(),
            model,
            strings: Vec::new(),
        })
    }

    /// Marks the instance as freed, so that a dangling pointer to it is more likely rejected.
    pub(crate) fn untag(&mut self) {
        self.tag.magic = 0;
    }

    /// The instance's table.
    pub(crate) fn table(&self) -> &'static Table<M, M::Outputs> {
        self.table
    }

    pub(crate) fn state(&self) -> State {
        self.session.state
    }

    pub(crate) fn log(&self, status: Status, message: &str) {
        self.ctx.logger.log(status, message);
    }

    fn transition(&mut self, function: &str, to: State) {
        let from = self.session.state;
        self.session.state = to;
        self.ctx.log_event(&format!("{function}: {from} -> {to}"));
    }

    /// The result of a model callback other than `do_step`: `Err` moves to state Error.
    fn model_result(
        &mut self,
        function: &str,
        result: Result<(), String>,
        to: State,
    ) -> Result<Status, String> {
        match result {
            Ok(()) => {
                self.transition(function, to);
                Ok(Status::Ok)
            }
            Err(message) => {
                self.session.state = State::Error;
                Err(format!(
                    "{message} (the instance is now in state Error: call fmi2Reset)"
                ))
            }
        }
    }

    pub(crate) fn set_debug_logging(
        &mut self,
        on: bool,
        categories: &[&str],
    ) -> Result<Status, String> {
        if categories.is_empty() {
            self.ctx.logger.enable(None, on);
            return Ok(Status::Ok);
        }
        let parsed = categories
            .iter()
            .map(|name| {
                Category::parse(name).ok_or_else(|| {
                    format!(
                        "unknown log category '{name}' (declared: {})",
                        Category::declared_names()
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        for category in parsed {
            self.ctx.logger.enable(category, on);
        }
        Ok(Status::Ok)
    }

    pub(crate) fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<Status, String> {
        if !start_time.is_finite() {
            return Err(format!("startTime {start_time} must be finite"));
        }
        if let Some(stop) = stop_time.filter(|&stop| !(stop.is_finite() && stop >= start_time)) {
            return Err(format!(
                "stopTime {stop} must be finite and not before startTime {start_time}"
            ));
        }
        if let Some(tolerance) = tolerance.filter(|&t| !(t.is_finite() && t > 0.0)) {
            return Err(format!("tolerance {tolerance} must be finite and > 0"));
        }
        self.session.experiment = Experiment {
            start_time,
            stop_time,
            tolerance,
        };
        self.session.start_at(start_time);
        Ok(Status::Ok)
    }

    pub(crate) fn enter_initialization_mode(&mut self) -> Result<Status, String> {
        let experiment = self.session.experiment;
        self.session.start_at(experiment.start_time);
        let result = self.model.enter_initialization_mode(&experiment, &self.ctx);
        self.model_result(
            "fmi2EnterInitializationMode",
            result,
            State::InitializationMode,
        )
    }

    pub(crate) fn exit_initialization_mode(&mut self) -> Result<Status, String> {
        let result = self.model.exit_initialization_mode(&self.ctx);
        self.model_result("fmi2ExitInitializationMode", result, State::StepComplete)
    }

    pub(crate) fn terminate(&mut self) -> Result<Status, String> {
        let result = self.model.terminate(&self.ctx);
        self.model_result("fmi2Terminate", result, State::Terminated)
    }

    /// Back to the state right after `fmi2Instantiate` (debug-logging settings are kept).
    pub(crate) fn reset(&mut self) -> Result<Status, String> {
        match fresh_model::<M>(&self.ctx, self.table) {
            Ok(model) => {
                self.model = model;
                let from = self.session.state;
                self.session = Session::new();
                self.ctx
                    .log_event(&format!("fmi2Reset: {from} -> {}", State::Instantiated));
                Ok(Status::Ok)
            }
            Err(message) => {
                self.session.state = State::Error;
                Err(format!("re-instantiating the model failed: {message}"))
            }
        }
    }

    /// `fmi2Get<T>`: Real outputs come from one [`Model::evaluate`] per call; a non-finite
    /// Real is an error that names the variable; strings stay valid until the next call.
    pub(crate) fn get<T: Value>(
        &mut self,
        vrs: &[ValueReference],
        values: &mut [T::C],
    ) -> Result<Status, String> {
        if T::BASE == BaseType::String {
            self.strings.clear();
        }
        let mut outputs: Option<M::Outputs> = None;
        for (&vr, value) in vrs.iter().zip(values.iter_mut()) {
            let x = self.read_with::<T>(vr, &mut outputs)?;
            *value = x.to_out(&mut self.strings).map_err(|e| {
                let name = self.table.variables()[vr as usize].name;
                format!("'{name}': {e}")
            })?;
        }
        Ok(Status::Ok)
    }

    /// The value of the variable `vr` of type `T`, as `fmi2Get<T>` answers it.
    pub(crate) fn read<T: Value>(&mut self, vr: ValueReference) -> Result<T, String> {
        self.read_with(vr, &mut None)
    }

    /// [`Instance::read`], with the outputs of this call's evaluation (if any yet).
    fn read_with<T: Value>(
        &mut self,
        vr: ValueReference,
        outputs: &mut Option<M::Outputs>,
    ) -> Result<T, String> {
        let (v, access) = self.table.lookup(vr, T::BASE)?;
        let x = match (access, T::binding(access)) {
            (_, Some(binding)) => binding
                .get(&mut self.model)
                .map_err(|e| format!("'{}': {e}", v.name))?,
            (Access::Output(pick), None) => T::from_output(match outputs {
                Some(o) => pick(o),
                // The evaluation serves every output: its message names what failed.
                None => pick(outputs.insert(self.model.evaluate()?)),
            }),
            _ => unreachable!("lookup checked the base type"),
        };
        x.check_out().map_err(|e| {
            format!(
                "'{}' {e} at t = {} s: the model produced a non-finite value",
                v.name, self.session.time
            )
        })?;
        Ok(x)
    }

    /// `fmi2Set<T>`: checks every value first (type, state, range), then hands them to the
    /// model's setters one by one; [`Model::parameters_changed`] follows when a parameter was
    /// set. A call that sets only Real inputs to acceptable values (the common call of a
    /// co-simulation step) goes straight to the setters.
    pub(crate) fn set<T: Value>(
        &mut self,
        vrs: &[ValueReference],
        values: &[T::In<'_>],
    ) -> Result<Status, String> {
        let table = self.table;
        if let Some(xs) = T::as_reals(values)
            && table.real_inputs_accept(vrs, xs)
        {
            for (&vr, &x) in vrs.iter().zip(xs) {
                table.set_real_input(&mut self.model, vr, x)?;
            }
            return Ok(Status::Ok);
        }
        let mut parameters = false;
        for (&vr, &value) in vrs.iter().zip(values) {
            let (v, _) = table.lookup(vr, T::BASE)?;
            // Inputs are settable in every state that allows fmi2Set* at all.
            if v.causality != Causality::Input {
                v.check_settable(self.session.state)?;
                parameters |= v.causality == Causality::Parameter;
            }
            T::check(v, &T::from_in(value))?;
        }
        for (&vr, &value) in vrs.iter().zip(values) {
            let (v, access) = table.lookup(vr, T::BASE)?;
            match T::binding(access) {
                Some(Binding::Stored { set, .. }) => set(&mut self.model, T::from_in(value)),
                _ => Err("the table gives no setter".into()),
            }
            .map_err(|e| format!("'{}': {e}", v.name))?;
        }
        if parameters {
            self.model.parameters_changed();
        }
        Ok(Status::Ok)
    }

    /// `fmi2DoStep`: checks the host's time, turns its step into the model's (see [`StepSizes`])
    /// and runs it.
    pub(crate) fn do_step(&mut self, t: f64, h: f64) -> Result<Status, String> {
        if !(h.is_finite() && h > 0.0) {
            return Err(format!(
                "communicationStepSize {h} s must be finite and > 0"
            ));
        }
        let now = self.session.time;
        let tolerance = TIME_TOLERANCE * now.abs().max(h);
        if !(t - now).abs().le(&tolerance) {
            return Err(format!(
                "currentCommunicationPoint {t} s is not the instance's time {now} s (tolerance {tolerance:e} s): \
                 steps must follow each other (use fmi2SetFMUstate to go back)"
            ));
        }
        if let Some(stop) = self
            .session
            .experiment
            .stop_time
            .filter(|&stop| t + h > stop + tolerance + STEP_TOLERANCE_S)
        {
            return Err(format!(
                "a step from {t} s over {h} s passes the stopTime {stop} s of fmi2SetupExperiment"
            ));
        }
        let SampleTime {
            seconds: period,
            parameter,
        } = self.model.sample_time();
        let steps = self.table.info().steps;
        let key = (h.to_bits(), period.to_bits());
        let plan = match self.session.last_step {
            Some((kh, kp, plan)) if (kh, kp) == key => plan,
            _ => {
                let plan = match steps {
                    StepSizes::Samples => StepPlan::Samples(whole_samples(h, period)),
                    StepSizes::Any => StepPlan::Step(snapped_step(h, period)),
                };
                self.session.last_step = Some((key.0, key.1, plan));
                plan
            }
        };
        let result = match plan {
            StepPlan::Samples(n) => {
                let n = n.ok_or_else(|| {
                    format!(
                        "communicationStepSize {h} s is not a whole number of the model's sample time \
                         {parameter} = {period} s (the model is discretised for that period: step by {period} s \
                         or a multiple of it, or set {parameter})"
                    )
                })?;
                let t0 = self.session.experiment.start_time;
                let mut result = Ok(());
                for _ in 0..n {
                    let t_model = t0 + self.session.samples as f64 * period;
                    result = self.model.do_step(t_model, period, &self.ctx);
                    if result.is_err() {
                        break;
                    }
                    self.session.samples += 1;
                    self.session.model_time = t0 + self.session.samples as f64 * period;
                }
                result
            }
            StepPlan::Step(h_model) => {
                let result = self
                    .model
                    .do_step(self.session.model_time, h_model, &self.ctx);
                if result.is_ok() {
                    self.session.model_time += h_model;
                }
                result
            }
        };
        match result {
            Ok(()) => {
                self.session.time = t + h;
                self.session.discarded = false;
                Ok(Status::Ok)
            }
            Err(StepError::Discard(message)) => {
                self.session.state = State::StepFailed;
                self.session.discarded = true;
                self.log(
                    Status::Discard,
                    &format!("fmi2DoStep: {message} (the simulation ends at {t} s)"),
                );
                Ok(Status::Discard)
            }
            Err(StepError::Error(message)) => {
                self.session.state = State::StepFailed;
                self.session.discarded = false;
                Err(format!(
                    "{message} (the instance is now in state StepFailed)"
                ))
            }
        }
    }

    /// What `fmi2Get*Status` answer: `fmi2LastSuccessfulTime` and `fmi2Terminated` (the model
    /// discarded the last step).
    pub(crate) fn status_report(&self) -> StatusReport {
        StatusReport {
            last_successful_time: self.session.time,
            terminated: self.session.discarded,
        }
    }

    pub(crate) fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            tag: Tag::new::<M>(Tag::SNAPSHOT),
            session: self.session.clone(),
            model: self.model.clone(),
        }
    }

    /// Overwrites an earlier snapshot (the `*FMUstate != NULL` case of `fmi2GetFMUstate`).
    pub(crate) fn save_into(&self, snapshot: &mut Snapshot<M>) {
        snapshot.session = self.session.clone();
        snapshot.model.clone_from(&self.model);
    }

    pub(crate) fn restore(&mut self, snapshot: &Snapshot<M>) {
        self.ctx.log_event(&format!(
            "fmi2SetFMUstate: {} -> {} at {} s",
            self.session.state, snapshot.session.state, snapshot.session.time
        ));
        self.session = snapshot.session.clone();
        self.model.clone_from(&snapshot.model);
    }

    pub(crate) fn serialize(&self, snapshot: &Snapshot<M>) -> Vec<u8> {
        let mut w = StateWriter::new();
        w.write_raw(SERIALIZATION_MAGIC);
        w.write_u64(SERIALIZATION_FORMAT);
        w.write_str(self.table.info().identifier);
        w.write_str(&self.guid);
        let session = &snapshot.session;
        w.write_u64(session.state.code());
        w.write_f64(session.time);
        w.write_f64(session.model_time);
        w.write_u64(session.samples);
        w.write_f64(session.experiment.start_time);
        for value in [session.experiment.stop_time, session.experiment.tolerance] {
            w.write_bool(value.is_some());
            w.write_f64(value.unwrap_or_default());
        }
        w.write_bool(session.discarded);
        self.table.write_settable(&snapshot.model, &mut w);
        snapshot.model.serialize(&mut w);
        w.into_bytes()
    }

    pub(crate) fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot<M>, String> {
        let mut r = StateReader::new(bytes);
        if r.read_raw(SERIALIZATION_MAGIC.len(), "the header").ok() != Some(SERIALIZATION_MAGIC) {
            return Err("the bytes are not a serialized FMU state of a marths FMU".into());
        }
        let format = r.read_u64()?;
        if format != SERIALIZATION_FORMAT {
            return Err(format!(
                "serialized FMU state has layer format {format}; this FMU reads format {SERIALIZATION_FORMAT}"
            ));
        }
        let model = r.read_string()?;
        if model != self.table.info().identifier {
            return Err(format!(
                "serialized FMU state belongs to FMU '{model}', not '{}'",
                self.table.info().identifier
            ));
        }
        let guid = r.read_string()?;
        if guid != self.guid {
            return Err(format!(
                "serialized FMU state was written by {model} {guid}, another build than this one ({})",
                self.guid
            ));
        }
        let code = r.read_u64()?;
        let state = State::from_code(code)
            .ok_or_else(|| format!("serialized FMU state is corrupt: unknown state code {code}"))?;
        let time = r.read_f64()?;
        let model_time = r.read_f64()?;
        let samples = r.read_u64()?;
        let start_time = r.read_f64()?;
        let mut optional = || -> Result<Option<f64>, String> {
            let defined = r.read_bool()?;
            let value = r.read_f64()?;
            Ok(defined.then_some(value))
        };
        let stop_time = optional()?;
        let tolerance = optional()?;
        let discarded = r.read_bool()?;
        let mut model = self.model.clone();
        self.table.read_settable(&mut model, &mut r)?;
        model.deserialize(&mut r)?;
        r.finish()?;
        Ok(Snapshot {
            tag: Tag::new::<M>(Tag::SNAPSHOT),
            session: Session {
                state,
                time,
                model_time,
                samples,
                last_step: None,
                experiment: Experiment {
                    start_time,
                    stop_time,
                    tolerance,
                },
                discarded,
            },
            model,
        })
    }
}

/// Reads the [`Tag`] at `pointer` if it is non-NULL and aligned for `T`.
///
/// # Safety
/// A non-NULL, aligned `pointer` must point to at least `size_of::<Tag>()` readable bytes.
unsafe fn tag_at<T>(pointer: *mut T) -> Option<Tag> {
    // SAFETY: non-NULL and aligned (checked on this line); every pointer FMI 2.0 lets a host pass
    // as an fmi2Component or fmi2FMUstate is one this layer returned, whose first field is a Tag,
    // so the caller's contract (readable memory of at least a Tag) holds.
    (!pointer.is_null() && pointer.is_aligned()).then(|| unsafe { pointer.cast::<Tag>().read() })
}

/// The `T` behind `pointer` if it carries the tag `expected`; `None` for NULL, misaligned and
/// foreign pointers.
///
/// # Safety
/// `pointer` must be NULL or point to readable memory; if it carries `expected`, it must be a live
/// `T` (freed ones are untagged) that no other thread uses (FMI 2.0 lets a host use a component,
/// and the FMU states made from it, from one thread at a time).
unsafe fn tagged<'a, T>(pointer: *mut std::ffi::c_void, expected: Tag) -> Option<&'a mut T> {
    let pointer = pointer.cast::<T>();
    // SAFETY: `pointer` is NULL or readable memory (the caller's contract).
    let tag = unsafe { tag_at(pointer) }?;
    // SAFETY: the tag says this is a live T used by this thread alone (the caller's contract), so
    // the exclusive borrow is the only one.
    (tag == expected).then(|| unsafe { &mut *pointer })
}

/// The instance behind `component`, or `None` for NULL or a pointer that is not an instance of `M`.
///
/// # Safety
/// As for [`tagged`].
pub(crate) unsafe fn instance_from<'a, M: Model>(
    component: Component,
) -> Option<&'a mut Instance<M>> {
    // SAFETY: the caller's contract is tagged's.
    unsafe { tagged(component, Tag::new::<M>(Tag::INSTANCE)) }
}

/// The snapshot behind `state`, or `None` for NULL or a pointer that is not an FMU state of `M`.
///
/// # Safety
/// As for [`tagged`].
pub(crate) unsafe fn snapshot_from<'a, M: Model>(
    state: FmuStatePointer,
) -> Option<&'a mut Snapshot<M>> {
    // SAFETY: the caller's contract is tagged's.
    unsafe { tagged(state, Tag::new::<M>(Tag::SNAPSHOT)) }
}

#[cfg(test)]
mod tests {
    //! The layer's step-size rules and its check of the values it hands out, on two small models
    //! driven through [`Instance`] directly (the C ABI is exercised in the crate's tests/).

    use std::sync::LazyLock;

    use super::*;
    use crate::info::DefaultExperiment;
    use crate::model::SampleTime;
    use crate::serialization::{StateReader, StateWriter};
    use crate::table::{Table, store};
    use crate::variables::Type;

    /// Records every step the layer hands it; `y` = `u`, which may be set to anything finite, and
    /// `y_squared` overflows for |u| > 1.4e154.
    #[derive(Clone, Debug, Default)]
    struct Recorder {
        period_s: f64,
        u: f64,
        steps: Vec<(f64, f64)>,
    }

    #[derive(Clone, Copy)]
    struct Outputs {
        y: f64,
        y_squared: f64,
    }

    // Two models that differ only in their step sizes.
    macro_rules! recorder_model {
        ($name:ident, $steps:expr, $table:ident) => {
            #[derive(Clone, Debug, Default)]
            struct $name(Recorder);

            static $table: LazyLock<Table<$name, Outputs>> = LazyLock::new(|| {
                let info = crate::model_info!(stringify!($name), $steps, "")
                    .with_description("records its steps")
                    .with_default_experiment(DefaultExperiment {
                        step_size: Some(0.25),
                        ..DefaultExperiment::NONE
                    });
                let mut t = Table::<$name, Outputs>::new(info);
                t.real(
                    Variable::parameter("period", Type::real(0.25).unit("s")),
                    |m| m.0.period_s,
                    |m, v| store(&mut m.0.period_s, v),
                )
                .real(
                    Variable::input("u", Type::real(0.0).min(-1e300).max(1e300)),
                    |m| m.0.u,
                    |m, v| store(&mut m.0.u, v),
                )
                .output(Variable::output("y", Type::REAL).depends_on(&["u"]), |o| {
                    o.y
                })
                .output(
                    Variable::output("y_squared", Type::REAL).depends_on(&["u"]),
                    |o| o.y_squared,
                );
                t
            });

            impl Model for $name {
                type Outputs = Outputs;
                fn table() -> &'static Table<Self, Outputs> {
                    &$table
                }
                fn instantiate(_ctx: &Context) -> Result<Self, String> {
                    Ok(Self::default())
                }
                fn evaluate(&mut self) -> Result<Outputs, String> {
                    Ok(Outputs {
                        y: self.0.u,
                        y_squared: self.0.u * self.0.u,
                    })
                }
                fn sample_time(&self) -> SampleTime {
                    SampleTime {
                        seconds: self.0.period_s,
                        parameter: "period",
                    }
                }
                fn do_step(&mut self, t: f64, h: f64, _ctx: &Context) -> Result<(), StepError> {
                    self.0.steps.push((t, h));
                    Ok(())
                }
                fn serialize(&self, _w: &mut StateWriter) {}
                fn deserialize(&mut self, _r: &mut StateReader<'_>) -> Result<(), String> {
                    Ok(())
                }
            }
        };
    }

    recorder_model!(Sampled, StepSizes::Samples, SAMPLED_TABLE);
    recorder_model!(Free, StepSizes::Any, FREE_TABLE);

    fn started<M: Model>(period_s: f64) -> Instance<M> {
        let guid = crate::guid::<M>().unwrap();
        let mut i = Instance::<M>::new(Context::new("test", None), guid, M::table()).unwrap();
        i.set::<f64>(&[0], &[period_s]).unwrap();
        i.setup_experiment(None, 0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i
    }

    #[test]
    fn set_real_takes_the_fast_path_only_for_acceptable_inputs_and_words_every_rejection() {
        let mut i = started::<Sampled>(0.25);
        let table = Sampled::table();
        // vr 1 = u, an input in [-1e300, 1e300]; vr 0 = period, a parameter.
        assert!(table.real_inputs_accept(&[1, 1], &[0.5, -1e300]));
        for bad in [2e300, f64::NAN, f64::INFINITY] {
            assert!(!table.real_inputs_accept(&[1], &[bad]));
            let e = i.set::<f64>(&[1], &[bad]).unwrap_err();
            assert!(e.contains("'u'"), "{e}");
        }
        assert!(!table.real_inputs_accept(&[0], &[0.25]), "a parameter");
        assert!(!table.real_inputs_accept(&[9], &[0.0]), "no such variable");
        assert!(
            i.set::<f64>(&[9], &[0.0])
                .unwrap_err()
                .contains("unknown value reference 9")
        );
        // The general path checks every value before it sets any; so does the fast one.
        assert!(i.set::<f64>(&[1, 1], &[3.0, f64::NAN]).is_err());
        assert_eq!(i.model.0.u, 0.0);
        assert_eq!(i.set::<f64>(&[1], &[3.0]).unwrap(), Status::Ok);
        assert_eq!(i.model.0.u, 3.0);
    }

    #[test]
    fn a_whole_number_of_samples_runs_that_many_samples_at_exact_times() {
        let mut i = started::<Sampled>(0.25);
        assert_eq!(i.do_step(0.0, 1.0).unwrap(), Status::Ok);
        assert_eq!(i.do_step(1.0, 0.25).unwrap(), Status::Ok);
        assert_eq!(
            i.model.0.steps,
            [
                (0.0, 0.25),
                (0.25, 0.25),
                (0.5, 0.25),
                (0.75, 0.25),
                (1.0, 0.25)
            ]
        );
        assert_eq!(i.status_report().last_successful_time, 1.25);
    }

    #[test]
    fn an_integer_nanosecond_clock_gives_exact_samples() {
        // libcosim: t_n = n 976562 ns, h = 976562 ns, against 1/1024 s = 976562.5 ns.
        let dt = 1.0 / 1024.0;
        let mut i = started::<Sampled>(dt);
        let h = 976_562e-9;
        for n in 0..50_000u32 {
            i.do_step(f64::from(n) * h, h).unwrap();
        }
        assert_eq!(i.model.0.steps.len(), 50_000);
        for (k, &(t, step)) in i.model.0.steps.iter().enumerate() {
            assert_eq!((t, step), (k as f64 * dt, dt), "sample {k}");
        }
    }

    #[test]
    fn a_step_that_is_no_whole_number_of_samples_is_rejected_and_changes_nothing() {
        let mut i = started::<Sampled>(0.25);
        let message = i.do_step(0.0, 0.3).unwrap_err();
        assert!(
            message.contains("0.3 s") && message.contains("period = 0.25 s"),
            "{message}"
        );
        assert_eq!(i.state(), State::StepComplete);
        assert!(i.model.0.steps.is_empty());
        assert_eq!(i.do_step(0.0, 0.25).unwrap(), Status::Ok);
    }

    #[test]
    fn any_step_is_taken_and_rounded_multiples_and_fractions_are_snapped() {
        let dt = 1.0 / 1024.0;
        let mut i = started::<Free>(dt);
        let mut t = 0.0;
        // 976562 ns (dt rounded), 61035 ns (dt/16 rounded), 2 ms (no multiple of dt), 3 dt exactly.
        for h in [976_562e-9, 61_035e-9, 2e-3, 3.0 * dt] {
            i.do_step(t, h).unwrap();
            t += h;
        }
        let steps: Vec<f64> = i.model.0.steps.iter().map(|s| s.1).collect();
        assert_eq!(steps, [dt, dt / 16.0, 2e-3, 3.0 * dt]);
        let times: Vec<f64> = i.model.0.steps.iter().map(|s| s.0).collect();
        assert_eq!(times, [0.0, dt, dt + dt / 16.0, dt + dt / 16.0 + 2e-3]);
        assert!(
            Free::table()
                .info()
                .steps
                .can_handle_variable_communication_step_size()
        );
        assert!(
            !Sampled::table()
                .info()
                .steps
                .can_handle_variable_communication_step_size()
        );
    }

    #[test]
    fn a_non_finite_value_is_an_error_that_names_the_variable() {
        let mut i = started::<Free>(0.25);
        i.set::<f64>(&[1], &[1e200]).unwrap();
        let mut values = [0.0; 2];
        let message = i.get::<f64>(&[2, 3], &mut values).unwrap_err();
        assert!(message.contains("'y_squared' is inf"), "{message}");
        // The finite one alone is fine.
        i.get::<f64>(&[2], &mut values[..1]).unwrap();
        assert_eq!(values[0], 1e200);
    }
}

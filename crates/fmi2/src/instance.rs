//! One FMU instance: the state machine around a [`Model`], in safe Rust. The `abi` module turns
//! C pointers into the slices and strings these methods take; every method returns the status for
//! the host or an error message that the caller logs (prefixed with the function name) before
//! returning `fmi2Error`.

use std::collections::HashMap;
use std::ffi::CString;

use crate::ffi::{
    Boolean, Component, FALSE, FmiString, FmuStatePointer, Status, TRUE, ValueReference,
};
use crate::logging::Category;
use crate::model::{Context, Experiment, Model, StepError};
use crate::model_description::fnv1a_128;
use crate::serialization::{StateReader, StateWriter};
use crate::state::State;
use crate::variables::{BaseType, Causality, Type, Variable};

/// Relative tolerance on `currentCommunicationPoint`: masters that add `t += h` drift by a few ulps.
const TIME_TOLERANCE: f64 = 1e-9;

/// First bytes of a serialized FMU state.
const SERIALIZATION_MAGIC: &[u8] = b"marths-fmi2 FMU state";
/// Version of the layer's part of the serialized format.
const SERIALIZATION_FORMAT: u64 = 1;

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
            model: ModelHash::<M>::HASH,
        }
    }
}

/// The model identifier's hash, computed at compile time (the tag is checked on every call).
struct ModelHash<M>(std::marker::PhantomData<M>);

impl<M: Model> ModelHash<M> {
    const HASH: u64 = fnv1a_128(M::MODEL_IDENTIFIER.as_bytes()) as u64;
}

/// What the layer itself keeps of a run, saved with the model in an FMU state.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Session {
    pub(crate) state: State,
    /// The communication point the next `fmi2DoStep` must start from, s.
    time: f64,
    experiment: Experiment,
    /// The last `fmi2DoStep` returned Discard: `fmi2Terminated` is true.
    discarded: bool,
}

impl Session {
    fn new() -> Session {
        Session {
            state: State::Instantiated,
            time: 0.0,
            experiment: Experiment::default(),
            discarded: false,
        }
    }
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

/// Value references below this are looked up in a dense array, others in a hash map.
const DENSE_VR_LIMIT: usize = 1 << 16;

/// The variable table with an index by value reference (a dense array for the usual small value
/// references: the lookup runs for every value of every get/set call).
#[derive(Debug)]
struct Table {
    variables: &'static [Variable],
    dense: Vec<u32>,
    sparse: HashMap<ValueReference, usize>,
}

impl Table {
    fn new(variables: &'static [Variable]) -> Table {
        let max_dense = variables
            .iter()
            .map(|v| v.value_reference as usize)
            .filter(|&vr| vr < DENSE_VR_LIMIT)
            .max()
            .map_or(0, |m| m + 1);
        let mut dense = vec![u32::MAX; max_dense];
        let mut sparse = HashMap::new();
        for (i, v) in variables.iter().enumerate() {
            let vr = v.value_reference as usize;
            if vr < DENSE_VR_LIMIT {
                dense[vr] = i as u32;
            } else {
                sparse.insert(v.value_reference, i);
            }
        }
        Table {
            variables,
            dense,
            sparse,
        }
    }

    fn index_of(&self, vr: ValueReference) -> Option<usize> {
        match self.dense.get(vr as usize) {
            Some(&i) if i != u32::MAX => Some(i as usize),
            Some(_) => None,
            None => self.sparse.get(&vr).copied(),
        }
    }

    /// The variable `vr`, which must be read and written with `base`'s functions.
    fn lookup(&self, vr: ValueReference, base: BaseType) -> Result<&'static Variable, String> {
        let variables = self.variables;
        let v = self
            .index_of(vr)
            .map(|i| &variables[i])
            .ok_or_else(|| format!("unknown value reference {vr}"))?;
        let actual = v.ty.base_type();
        if actual != base {
            return Err(format!(
                "variable '{}' (value reference {vr}) is of type {actual}, not {base}: use fmi2Get{actual}/fmi2Set{actual}",
                v.name
            ));
        }
        Ok(v)
    }

    fn name(&self, vr: ValueReference) -> &'static str {
        let variables = self.variables;
        self.index_of(vr).map_or("?", |i| variables[i].name)
    }
}

/// A new model with the table's start values set.
fn fresh_model<M: Model>(ctx: &Context) -> Result<M, String> {
    let mut model = M::instantiate(ctx)?;
    let settable = M::variables()
        .iter()
        .filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input));
    for v in settable {
        let vr = v.value_reference;
        let result = match v.ty {
            Type::Real { start: Some(x), .. } => model.set_real(vr, x),
            Type::Integer { start: Some(x), .. } | Type::Enumeration { start: Some(x), .. } => {
                model.set_integer(vr, x)
            }
            Type::Boolean { start: Some(x) } => model.set_boolean(vr, x),
            Type::String { start: Some(x) } => model.set_string(vr, x),
            // Not reached: validation requires start values on parameters and inputs.
            _ => Ok(()),
        };
        result.map_err(|e| {
            format!(
                "the model rejected the start value of {}: {e}",
                v.describe()
            )
        })?;
    }
    Ok(model)
}

/// An FMU instance.
#[repr(C)]
#[derive(Debug)]
pub(crate) struct Instance<M: Model> {
    tag: Tag,
    guid: String,
    table: Table,
    pub(crate) ctx: Context,
    pub(crate) session: Session,
    model: M,
    /// The strings of the last `fmi2GetString`, valid until the next one.
    strings: Vec<CString>,
}

impl<M: Model> Instance<M> {
    /// Instantiates the model and sets the start values; `guid` is [`guid::<M>`](crate::guid).
    pub(crate) fn new(ctx: Context, guid: String) -> Result<Instance<M>, String> {
        let model = fresh_model::<M>(&ctx)?;
        let dir = ctx
            .resource_dir()
            .map_or_else(|| "none".to_owned(), |d| d.display().to_string());
        ctx.log_event(&format!(
            "fmi2Instantiate: {} {guid}, resources: {dir}",
            M::MODEL_IDENTIFIER
        ));
        Ok(Instance {
            tag: Tag::new::<M>(Tag::INSTANCE),
            guid,
            table: Table::new(M::variables()),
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
        self.session.time = start_time;
        Ok(Status::Ok)
    }

    pub(crate) fn enter_initialization_mode(&mut self) -> Result<Status, String> {
        let experiment = self.session.experiment;
        self.session.time = experiment.start_time;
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
        match fresh_model::<M>(&self.ctx) {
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

    pub(crate) fn get_real(
        &mut self,
        vrs: &[ValueReference],
        values: &mut [f64],
    ) -> Result<Status, String> {
        for &vr in vrs {
            self.table.lookup(vr, BaseType::Real)?;
        }
        self.model
            .get_reals(vrs, values)
            .map_err(|(i, e)| format!("'{}': {e}", self.table.name(vrs[i])))?;
        Ok(Status::Ok)
    }

    pub(crate) fn get_integer(
        &mut self,
        vrs: &[ValueReference],
        values: &mut [i32],
    ) -> Result<Status, String> {
        for (&vr, value) in vrs.iter().zip(values) {
            let v = self.table.lookup(vr, BaseType::Integer)?;
            *value = self
                .model
                .get_integer(vr)
                .map_err(|e| format!("'{}': {e}", v.name))?;
        }
        Ok(Status::Ok)
    }

    pub(crate) fn get_boolean(
        &mut self,
        vrs: &[ValueReference],
        values: &mut [Boolean],
    ) -> Result<Status, String> {
        for (&vr, value) in vrs.iter().zip(values) {
            let v = self.table.lookup(vr, BaseType::Boolean)?;
            let b = self
                .model
                .get_boolean(vr)
                .map_err(|e| format!("'{}': {e}", v.name))?;
            *value = if b { TRUE } else { FALSE };
        }
        Ok(Status::Ok)
    }

    /// Fills `values` with pointers that stay valid until the next `fmi2GetString` on this instance.
    pub(crate) fn get_string(
        &mut self,
        vrs: &[ValueReference],
        values: &mut [FmiString],
    ) -> Result<Status, String> {
        self.strings.clear();
        for &vr in vrs {
            let v = self.table.lookup(vr, BaseType::String)?;
            let s = self
                .model
                .get_string(vr)
                .map_err(|e| format!("'{}': {e}", v.name))?;
            let s = CString::new(s)
                .map_err(|_| format!("'{}': the model's value contains a NUL character", v.name))?;
            self.strings.push(s);
        }
        for (value, s) in values.iter_mut().zip(&self.strings) {
            *value = s.as_ptr();
        }
        Ok(Status::Ok)
    }

    /// Checks that `vr` is of type `base` and may be set now.
    fn settable(&self, vr: ValueReference, base: BaseType) -> Result<&'static Variable, String> {
        let v = self.table.lookup(vr, base)?;
        v.check_settable(self.session.state)?;
        Ok(v)
    }

    /// Checks every value first, then hands them to the model one by one.
    fn set<T: Copy>(
        &mut self,
        vrs: &[ValueReference],
        values: &[T],
        base: BaseType,
        check: impl Fn(&Variable, T) -> Result<(), String>,
        set: impl Fn(&mut M, ValueReference, T) -> Result<(), String>,
    ) -> Result<Status, String> {
        for (&vr, &value) in vrs.iter().zip(values) {
            check(self.settable(vr, base)?, value)?;
        }
        for (&vr, &value) in vrs.iter().zip(values) {
            set(&mut self.model, vr, value)
                .map_err(|e| format!("'{}': {e}", self.table.name(vr)))?;
        }
        Ok(Status::Ok)
    }

    pub(crate) fn set_real(
        &mut self,
        vrs: &[ValueReference],
        values: &[f64],
    ) -> Result<Status, String> {
        self.set(
            vrs,
            values,
            BaseType::Real,
            Variable::check_real,
            M::set_real,
        )
    }

    pub(crate) fn set_integer(
        &mut self,
        vrs: &[ValueReference],
        values: &[i32],
    ) -> Result<Status, String> {
        self.set(
            vrs,
            values,
            BaseType::Integer,
            Variable::check_integer,
            M::set_integer,
        )
    }

    pub(crate) fn set_boolean(
        &mut self,
        vrs: &[ValueReference],
        values: &[Boolean],
    ) -> Result<Status, String> {
        self.set(
            vrs,
            values,
            BaseType::Boolean,
            |_, _| Ok(()),
            |m, vr, b| m.set_boolean(vr, b != FALSE),
        )
    }

    pub(crate) fn set_string(
        &mut self,
        vrs: &[ValueReference],
        values: &[&str],
    ) -> Result<Status, String> {
        self.set(vrs, values, BaseType::String, |_, _| Ok(()), M::set_string)
    }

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
            .filter(|&stop| t + h > stop + tolerance)
        {
            return Err(format!(
                "a step from {t} s over {h} s passes the stopTime {stop} s of fmi2SetupExperiment"
            ));
        }
        match self.model.do_step(t, h, &self.ctx) {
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

    /// `fmi2LastSuccessfulTime`.
    pub(crate) fn last_successful_time(&self) -> f64 {
        self.session.time
    }

    /// `fmi2Terminated`: the model discarded the last step.
    pub(crate) fn terminated(&self) -> bool {
        self.session.discarded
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
        w.write_str(M::MODEL_IDENTIFIER);
        w.write_str(&self.guid);
        let session = &snapshot.session;
        w.write_u64(session.state.code());
        w.write_f64(session.time);
        w.write_f64(session.experiment.start_time);
        for value in [session.experiment.stop_time, session.experiment.tolerance] {
            w.write_bool(value.is_some());
            w.write_f64(value.unwrap_or_default());
        }
        w.write_bool(session.discarded);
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
        if model != M::MODEL_IDENTIFIER {
            return Err(format!(
                "serialized FMU state belongs to FMU '{model}', not '{}'",
                M::MODEL_IDENTIFIER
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
        model.deserialize(&mut r)?;
        r.finish()?;
        Ok(Snapshot {
            tag: Tag::new::<M>(Tag::SNAPSHOT),
            session: Session {
                state,
                time,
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
    (!pointer.is_null() && pointer.is_aligned()).then(|| unsafe { pointer.cast::<Tag>().read() })
}

/// The instance behind `component`, or `None` for NULL or a pointer that is not an instance of `M`.
///
/// # Safety
/// `component` must be NULL or point to readable memory; if it is an instance of `M`, it must be
/// alive and not in use by another thread.
pub(crate) unsafe fn instance_from<'a, M: Model>(
    component: Component,
) -> Option<&'a mut Instance<M>> {
    let pointer = component.cast::<Instance<M>>();
    let tag = unsafe { tag_at(pointer) }?;
    (tag == Tag::new::<M>(Tag::INSTANCE)).then(|| unsafe { &mut *pointer })
}

/// The snapshot behind `state`, or `None` for NULL or a pointer that is not an FMU state of `M`.
///
/// # Safety
/// As for [`instance_from`].
pub(crate) unsafe fn snapshot_from<'a, M: Model>(
    state: FmuStatePointer,
) -> Option<&'a mut Snapshot<M>> {
    let pointer = state.cast::<Snapshot<M>>();
    let tag = unsafe { tag_at(pointer) }?;
    (tag == Tag::new::<M>(Tag::SNAPSHOT)).then(|| unsafe { &mut *pointer })
}

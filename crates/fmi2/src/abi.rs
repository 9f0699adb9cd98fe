//! The FMI 2.0 functions, generic over the model. [`export_fmi2!`](crate::export_fmi2) defines
//! the 34 `extern "C"` symbols as one-line calls of these; `fmi2Get<Type>`, `fmi2Set<Type>` and
//! `fmi2Get<Type>Status` are one generic function each ([`get`], [`set`], [`get_status`]) over the
//! value type.
//!
//! Every function here turns the host's pointers into checked slices and strings (NULL with a
//! non-zero length, misaligned pointers and non-UTF-8 strings are errors with a message), checks
//! the state machine, runs the body under `catch_unwind` (a panic logs, moves the instance to
//! state Fatal and returns `fmi2Fatal`), logs every error with the function's name, and returns
//! `fmi2Warning` instead of `fmi2OK` when the model logged a warning during the call. A NULL or
//! foreign component pointer returns `fmi2Error` without logging: there is no logger to use.
//!
//! # Safety
//!
//! All functions are `unsafe`, with one contract, the FMI 2.0 calling rules (sections 2.1.2 to
//! 2.1.8), which every `// SAFETY:` comment in this module refers to as "the FMI contract":
//!
//! - a component is NULL or one that [`instantiate`] of the same `M` returned and that has not
//!   been freed, used by one thread at a time; an FMU state likewise, from [`get_fmu_state`] or
//!   [`deserialize_fmu_state`] of that component;
//! - every array pointer is NULL or valid for the stated number of elements (for reading, or for
//!   writing where the function writes), and every out-parameter is NULL or valid for one value;
//! - every string is NULL or NUL-terminated, and an `fmi2CallbackFunctions` pointer is NULL or
//!   points to one.
//!
//! Within that contract the functions check everything else before they use a pointer: NULL,
//! alignment, lengths beyond `isize::MAX` bytes, UTF-8, and the tag that marks instances and
//! states of this model (so a freed or foreign pointer is rejected, not misread).

// The value types' traits are the layer's own: `export_fmi2!` calls the generic functions with
// the four FMI value types (and `Status`), and no other crate names the traits.
#![allow(private_bounds, private_interfaces)]

use std::any::Any;
use std::borrow::Cow;
use std::ffi::{CStr, c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr::null_mut;

use crate::ffi::{
    Boolean, Byte, CO_SIMULATION, CallbackFunctions, Component, FALSE, FmiString, FmuStatePointer,
    Integer, Status, ValueReference,
};
use crate::instance::{Instance, Snapshot, instance_from, snapshot_from};
use crate::logging::Logger;
use crate::model::{Context, Model};
use crate::model_description::guid_of;
use crate::state::{self, Rule, State};
use crate::uri::resource_dir_from_uri;
use crate::value::{StatusValue, Value};

fn panic_message(payload: &(dyn Any + Send)) -> &str {
    payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("(no message)")
}

#[inline]
fn check_pointer<T>(pointer: *const T, len: usize, what: &str) -> Result<(), String> {
    if pointer.is_null() {
        let length = if len == 1 {
            String::new()
        } else {
            format!(" (length {len})")
        };
        return Err(format!("{what} is NULL{length}"));
    }
    if !pointer.is_aligned() {
        return Err(format!("{what} is not aligned for its type"));
    }
    if len
        .checked_mul(size_of::<T>())
        .is_none_or(|bytes| bytes > isize::MAX as usize)
    {
        return Err(format!("{what}: length {len} is too large"));
    }
    Ok(())
}

/// `len` values at `pointer`; an empty slice when `len` is 0, whatever the pointer.
///
/// # Safety
/// A non-NULL `pointer` must be valid for reading `len` values.
#[inline]
unsafe fn slice<'a, T>(pointer: *const T, len: usize, what: &str) -> Result<&'a [T], String> {
    if len == 0 {
        return Ok(&[]);
    }
    check_pointer(pointer, len, what)?;
    // SAFETY: check_pointer rejected NULL, misaligned pointers and byte lengths beyond isize::MAX;
    // a non-NULL pointer is valid for `len` values by the caller's contract (FMI 2.0 section 2.1.7:
    // arrays of the stated length)
    Ok(unsafe { std::slice::from_raw_parts(pointer, len) })
}

/// As [`slice`], for writing.
///
/// # Safety
/// A non-NULL `pointer` must be valid for writing `len` values.
#[inline]
unsafe fn slice_mut<'a, T>(pointer: *mut T, len: usize, what: &str) -> Result<&'a mut [T], String> {
    if len == 0 {
        return Ok(&mut []);
    }
    check_pointer(pointer, len, what)?;
    // SAFETY: as in `slice`, for writing: the host's output arrays hold `len` values (FMI 2.0
    // section 2.1.7)
    Ok(unsafe { std::slice::from_raw_parts_mut(pointer, len) })
}

/// The one value an out-parameter points to.
///
/// # Safety
/// A non-NULL `pointer` must be valid for reading and writing a `T`.
unsafe fn out<'a, T>(pointer: *mut T, what: &str) -> Result<&'a mut T, String> {
    // SAFETY: an out-parameter of one value: the caller's contract as for `slice_mut` with length 1
    Ok(&mut unsafe { slice_mut(pointer, 1, what) }?[0])
}

/// A UTF-8 C string.
///
/// # Safety
/// A non-NULL `s` must point to a NUL-terminated string.
unsafe fn c_str<'a>(s: FmiString, what: &str) -> Result<&'a str, String> {
    if s.is_null() {
        return Err(format!("{what} is NULL"));
    }
    // SAFETY: `s` is not NULL (checked above) and, by the caller's contract, a NUL-terminated
    // string (FMI 2.0 section 2.1.2: fmi2String)
    unsafe { CStr::from_ptr(s) }
        .to_str()
        .map_err(|_| format!("{what} is not valid UTF-8"))
}

/// `len` UTF-8 C strings.
///
/// # Safety
/// As [`slice`] and [`c_str`].
unsafe fn c_strs<'a>(
    pointer: *const FmiString,
    len: usize,
    what: &str,
) -> Result<Vec<&'a str>, String> {
    // SAFETY: the FMI contract: `pointer` holds `len` strings; slice and c_str check each.
    let pointers = unsafe { slice(pointer, len, what) }?;
    pointers
        .iter()
        .enumerate()
        // SAFETY: as above, for each of the strings.
        .map(|(i, &s)| unsafe { c_str(s, &format!("{what}[{i}]")) })
        .collect()
}

/// The host's array of `len` values for `fmi2Set<Type>`, checked.
trait HostValues: Value {
    /// # Safety
    /// The FMI contract for the array `pointer` of `len` values.
    unsafe fn host_values<'a>(
        pointer: *const Self::C,
        len: usize,
    ) -> Result<Cow<'a, [Self::In<'a>]>, String>;
}

macro_rules! plain_host_values {
    ($($t:ty),*) => {$(
        impl HostValues for $t {
            unsafe fn host_values<'a>(
                pointer: *const Self::C,
                len: usize,
            ) -> Result<Cow<'a, [Self::In<'a>]>, String> {
                // SAFETY: the FMI contract: `pointer` holds `len` values; slice checks it.
                unsafe { slice(pointer, len, "value") }.map(Cow::Borrowed)
            }
        }
    )*};
}
plain_host_values!(f64, i32, bool);

impl HostValues for String {
    unsafe fn host_values<'a>(
        pointer: *const FmiString,
        len: usize,
    ) -> Result<Cow<'a, [&'a str]>, String> {
        // SAFETY: the FMI contract: `pointer` holds `len` strings; c_strs checks them.
        unsafe { c_strs(pointer, len, "value") }.map(Cow::Owned)
    }
}

/// Runs `body` on the instance behind `c` if `rule` allows the call in its state; see the
/// module docs.
///
/// # Safety
/// See the module docs.
#[inline]
unsafe fn dispatch<M: Model>(
    c: Component,
    rule: &Rule,
    body: impl FnOnce(&mut Instance<M>) -> Result<Status, String>,
) -> Status {
    // SAFETY: `c` is NULL or a live component of this FMU used by one thread at a time (the FMI 2.0
    // rule of section 2.1.2 that the caller keeps); instance_from checks NULL, alignment and the
    // tag
    let Some(instance) = (unsafe { instance_from::<M>(c) }) else {
        return Status::Error;
    };
    if let Err(message) = rule.check(instance.state()) {
        instance.log(Status::Error, &format!("{}: {message}", rule.function));
        return Status::Error;
    }
    instance.ctx.logger.take_warning();
    match catch_unwind(AssertUnwindSafe(|| body(&mut *instance))) {
        Ok(Ok(Status::Ok)) if instance.ctx.logger.take_warning() => Status::Warning,
        Ok(Ok(status)) => status,
        Ok(Err(message)) => {
            instance.log(Status::Error, &format!("{}: {message}", rule.function));
            Status::Error
        }
        Err(payload) => {
            instance.session.state = State::Fatal;
            let message = panic_message(payload.as_ref());
            instance.log(
                Status::Fatal,
                &format!(
                    "{}: the model panicked: {message} (free the instance)",
                    rule.function
                ),
            );
            Status::Fatal
        }
    }
}

/// `fmi2Error` with a log message, for the capabilities the FMU does not have.
///
/// # Safety
/// The FMI contract (module docs).
unsafe fn unsupported<M: Model>(c: Component, rule: &Rule, why: &str) -> Status {
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe { dispatch::<M>(c, rule, |_| Err(format!("not supported: {why}"))) }
}

/// `fmi2GetTypesPlatform`
pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`
pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2SetDebugLogging`
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn set_debug_logging<M: Model>(
    c: Component,
    logging_on: Boolean,
    n_categories: usize,
    categories: *const FmiString,
) -> Status {
    // SAFETY: the FMI contract, which the caller keeps; dispatch and c_strs check the pointers.
    unsafe {
        dispatch::<M>(c, &state::SET_DEBUG_LOGGING, |instance| {
            let names = c_strs(categories, n_categories, "categories")?;
            instance.set_debug_logging(logging_on != FALSE, &names)
        })
    }
}

/// `fmi2Instantiate`: NULL for Model Exchange, a GUID of another build, an invalid variable table
/// or a model that fails to instantiate, after logging why through the host's logger.
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn instantiate<M: Model>(
    instance_name: FmiString,
    fmu_type: c_int,
    fmu_guid: FmiString,
    fmu_resource_location: FmiString,
    functions: *const CallbackFunctions,
    _visible: Boolean,
    logging_on: Boolean,
) -> Component {
    // Copied: the host may free its struct and strings after this call.
    let callbacks =
        // SAFETY: `functions` is not NULL and aligned (checked on this line) and, by the FMI 2.0
        // contract of fmi2Instantiate (section 2.1.5), points to an fmi2CallbackFunctions; it is
        // copied, since the host may free it after the call
        (!functions.is_null() && functions.is_aligned()).then(|| unsafe { functions.read() });
    // SAFETY: by the FMI 2.0 contract of fmi2Instantiate (section 2.1.5) instanceName is a
    // NUL-terminated string or NULL (c_str checks NULL)
    let name = unsafe { c_str(instance_name, "instanceName") };
    let logger = Logger::host(
        callbacks.and_then(|c| c.logger),
        callbacks.map_or(null_mut(), |c| c.component_environment),
        name.as_deref().unwrap_or_default(),
        logging_on != FALSE,
    );
    let result = catch_unwind(AssertUnwindSafe(|| {
        let name = name?;
        let resource_dir = if fmu_resource_location.is_null() {
            None
        } else {
            // SAFETY: fmuResourceLocation is not NULL (checked above) and a NUL-terminated string
            // (FMI 2.0 section 2.1.5)
            match unsafe { c_str(fmu_resource_location, "fmuResourceLocation") }
                .and_then(resource_dir_from_uri)
            {
                Ok(dir) => Some(dir),
                Err(message) => {
                    logger.log(
                        Status::Warning,
                        &format!("fmi2Instantiate: ignoring fmuResourceLocation: {message}"),
                    );
                    None
                }
            }
        };
        if fmu_type != CO_SIMULATION {
            return Err(format!(
                "fmuType {fmu_type} is not supported: {} is a Co-Simulation FMU (fmuType {CO_SIMULATION})",
                M::table().info().identifier
            ));
        }
        let table = M::table_for(resource_dir.as_deref())?;
        let ours = guid_of(table).map_err(|e| e.to_string())?;
        // SAFETY: fmuGUID is a NUL-terminated string or NULL (FMI 2.0 section 2.1.5; c_str checks
        // NULL)
        let theirs = unsafe { c_str(fmu_guid, "fmuGUID") }?;
        if theirs != ours {
            return Err(format!(
                "GUID mismatch: the host passed {theirs}, but this binary of {} has {ours} \
                 (modelDescription.xml and binary come from different builds)",
                table.info().identifier
            ));
        }
        Instance::<M>::new(
            Context::with_logger(name, resource_dir, logger.clone()),
            ours,
            table,
        )
    }));
    match result {
        Ok(Ok(instance)) => Box::into_raw(Box::new(instance)).cast(),
        Ok(Err(message)) => {
            logger.log(Status::Error, &format!("fmi2Instantiate: {message}"));
            null_mut()
        }
        Err(payload) => {
            logger.log(
                Status::Fatal,
                &format!(
                    "fmi2Instantiate: the model panicked: {}",
                    panic_message(payload.as_ref())
                ),
            );
            null_mut()
        }
    }
}

/// `fmi2FreeInstance` (NULL is ignored).
///
/// # Safety
/// The FMI contract (module docs); `c` is invalid afterwards.
pub unsafe fn free_instance<M: Model>(c: Component) {
    // SAFETY: the FMI contract, which the caller keeps; instance_from checks NULL, alignment and
    // the tag.
    let Some(instance) = (unsafe { instance_from::<M>(c) }) else {
        return;
    };
    instance
        .ctx
        .log_event(&format!("fmi2FreeInstance in state {}", instance.state()));
    instance.untag();
    // A panic in the model's Drop must not unwind into C; there is nobody left to tell.
    // SAFETY: `c` is a live instance of this FMU (instance_from just checked its tag) that
    // fmi2Instantiate made with Box::into_raw; the FMI contract forbids any use of it after
    // fmi2FreeInstance, so it is dropped once.
    let _ = catch_unwind(|| drop(unsafe { Box::from_raw(c.cast::<Instance<M>>()) }));
}

/// `fmi2SetupExperiment`
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn setup_experiment<M: Model>(
    c: Component,
    tolerance_defined: Boolean,
    tolerance: f64,
    start_time: f64,
    stop_time_defined: Boolean,
    stop_time: f64,
) -> Status {
    let tolerance = (tolerance_defined != FALSE).then_some(tolerance);
    let stop_time = (stop_time_defined != FALSE).then_some(stop_time);
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe {
        dispatch::<M>(c, &state::SETUP_EXPERIMENT, |i| {
            i.setup_experiment(tolerance, start_time, stop_time)
        })
    }
}

/// A function of the life cycle that takes only the component: `fmi2EnterInitializationMode`,
/// `fmi2ExitInitializationMode`, `fmi2Terminate`, `fmi2Reset`.
///
/// # Safety
/// The FMI contract (module docs).
unsafe fn life_cycle<M: Model>(
    c: Component,
    rule: &Rule,
    body: fn(&mut Instance<M>) -> Result<Status, String>,
) -> Status {
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe { dispatch::<M>(c, rule, body) }
}

/// `fmi2EnterInitializationMode`
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn enter_initialization_mode<M: Model>(c: Component) -> Status {
    let (rule, body) = (
        &state::ENTER_INITIALIZATION_MODE,
        Instance::enter_initialization_mode,
    );
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe { life_cycle::<M>(c, rule, body) }
}

/// `fmi2ExitInitializationMode`
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn exit_initialization_mode<M: Model>(c: Component) -> Status {
    let (rule, body) = (
        &state::EXIT_INITIALIZATION_MODE,
        Instance::exit_initialization_mode,
    );
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe { life_cycle::<M>(c, rule, body) }
}

/// `fmi2Terminate`
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn terminate<M: Model>(c: Component) -> Status {
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe { life_cycle::<M>(c, &state::TERMINATE, Instance::terminate) }
}

/// `fmi2Reset`
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn reset<M: Model>(c: Component) -> Status {
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe { life_cycle::<M>(c, &state::RESET, Instance::reset) }
}

/// `fmi2GetReal`, `fmi2GetInteger`, `fmi2GetBoolean`, `fmi2GetString` (`T` = `f64`, `i32`,
/// `bool`, `String`): strings stay valid until the next `fmi2GetString` on this instance.
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn get<M: Model, T: Value>(
    c: Component,
    vr: *const ValueReference,
    nvr: usize,
    value: *mut T::C,
) -> Status {
    // SAFETY: the FMI contract, which the caller keeps; dispatch, slice and slice_mut check the
    // pointers before anything is read or written.
    unsafe {
        dispatch::<M>(c, T::GET, |i| {
            i.get::<T>(slice(vr, nvr, "vr")?, slice_mut(value, nvr, "value")?)
        })
    }
}

/// `fmi2SetReal`, `fmi2SetInteger`, `fmi2SetBoolean`, `fmi2SetString` (`T` as for [`get`]).
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn set<M: Model, T: HostValues>(
    c: Component,
    vr: *const ValueReference,
    nvr: usize,
    value: *const T::C,
) -> Status {
    // SAFETY: the FMI contract, which the caller keeps; dispatch, slice and host_values check
    // the pointers before anything is read.
    unsafe {
        dispatch::<M>(c, T::SET, |i| {
            i.set::<T>(slice(vr, nvr, "vr")?, &T::host_values(value, nvr)?)
        })
    }
}

const NOT_A_STATE: &str = "the FMUstate is not one of this FMU's (or was freed)";

/// `fmi2GetFMUstate`: a new state if `*state` is NULL, else overwrites that earlier state.
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn get_fmu_state<M: Model>(c: Component, state: *mut FmuStatePointer) -> Status {
    // SAFETY: the FMI contract, which the caller keeps; dispatch, out, slice and snapshot_from
    // check the pointers and tags before anything is read.
    unsafe {
        dispatch::<M>(c, &state::GET_FMU_STATE, |instance| {
            let slot = out(state, "FMUstate")?;
            if slot.is_null() {
                *slot = Box::into_raw(Box::new(instance.snapshot())).cast();
            } else {
                instance.save_into(snapshot_from::<M>(*slot).ok_or(NOT_A_STATE)?);
            }
            Ok(Status::Ok)
        })
    }
}

/// `fmi2SetFMUstate`
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn set_fmu_state<M: Model>(c: Component, state: FmuStatePointer) -> Status {
    // SAFETY: the FMI contract, which the caller keeps; dispatch, out, slice and snapshot_from
    // check the pointers and tags before anything is read.
    unsafe {
        dispatch::<M>(c, &state::SET_FMU_STATE, |instance| {
            instance.restore(snapshot_from::<M>(state).ok_or(NOT_A_STATE)?);
            Ok(Status::Ok)
        })
    }
}

/// `fmi2FreeFMUstate`: frees `*state` (NULL is fine) and sets it to NULL.
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn free_fmu_state<M: Model>(c: Component, state: *mut FmuStatePointer) -> Status {
    // SAFETY: the FMI contract, which the caller keeps; dispatch, out, slice and snapshot_from
    // check the pointers and tags before anything is read.
    unsafe {
        dispatch::<M>(c, &state::FREE_FMU_STATE, |_| {
            let slot = out(state, "FMUstate")?;
            if !slot.is_null() {
                snapshot_from::<M>(*slot).ok_or(NOT_A_STATE)?.untag();
                drop(Box::from_raw((*slot).cast::<Snapshot<M>>()));
                *slot = null_mut();
            }
            Ok(Status::Ok)
        })
    }
}

/// `fmi2SerializedFMUstateSize`
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: Component,
    state: FmuStatePointer,
    size: *mut usize,
) -> Status {
    // SAFETY: the FMI contract, which the caller keeps; dispatch, out, slice and snapshot_from
    // check the pointers and tags before anything is read.
    unsafe {
        dispatch::<M>(c, &state::SERIALIZED_FMU_STATE_SIZE, |instance| {
            let snapshot = snapshot_from::<M>(state).ok_or(NOT_A_STATE)?;
            *out(size, "size")? = instance.serialize(snapshot).len();
            Ok(Status::Ok)
        })
    }
}

/// `fmi2SerializeFMUstate`: `size` must be at least what `fmi2SerializedFMUstateSize` said.
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn serialize_fmu_state<M: Model>(
    c: Component,
    state: FmuStatePointer,
    serialized_state: *mut Byte,
    size: usize,
) -> Status {
    // SAFETY: the FMI contract, which the caller keeps; dispatch, out, slice and snapshot_from
    // check the pointers and tags before anything is read.
    unsafe {
        dispatch::<M>(c, &state::SERIALIZE_FMU_STATE, |instance| {
            let snapshot = snapshot_from::<M>(state).ok_or(NOT_A_STATE)?;
            let bytes = instance.serialize(snapshot);
            if size < bytes.len() {
                return Err(format!(
                    "the buffer holds {size} bytes, the state needs {} (ask fmi2SerializedFMUstateSize)",
                    bytes.len()
                ));
            }
            slice_mut(
                serialized_state.cast::<u8>(),
                bytes.len(),
                "serializedState",
            )?
            .copy_from_slice(&bytes);
            Ok(Status::Ok)
        })
    }
}

/// `fmi2DeSerializeFMUstate`: a new state if `*state` is NULL, else overwrites that earlier state.
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: Component,
    serialized_state: *const Byte,
    size: usize,
    state: *mut FmuStatePointer,
) -> Status {
    // SAFETY: the FMI contract, which the caller keeps; dispatch, out, slice and snapshot_from
    // check the pointers and tags before anything is read.
    unsafe {
        dispatch::<M>(c, &state::DESERIALIZE_FMU_STATE, |instance| {
            let bytes = slice(serialized_state.cast::<u8>(), size, "serializedState")?;
            let snapshot = instance.deserialize(bytes)?;
            let slot = out(state, "FMUstate")?;
            if slot.is_null() {
                *slot = Box::into_raw(Box::new(snapshot)).cast();
            } else {
                *snapshot_from::<M>(*slot).ok_or(NOT_A_STATE)? = snapshot;
            }
            Ok(Status::Ok)
        })
    }
}

/// `fmi2GetDirectionalDerivative`: not supported.
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn get_directional_derivative<M: Model>(
    c: Component,
    _v_unknown_ref: *const ValueReference,
    _n_unknown: usize,
    _v_known_ref: *const ValueReference,
    _n_known: usize,
    _dv_known: *const f64,
    _dv_unknown: *mut f64,
) -> Status {
    let why = "the FMU does not provide directional derivatives";
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe { unsupported::<M>(c, &state::GET_DIRECTIONAL_DERIVATIVE, why) }
}

/// `fmi2SetRealInputDerivatives`: not supported.
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn set_real_input_derivatives<M: Model>(
    c: Component,
    _vr: *const ValueReference,
    _nvr: usize,
    _order: *const Integer,
    _value: *const f64,
) -> Status {
    let why = "canInterpolateInputs is false";
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe { unsupported::<M>(c, &state::SET_REAL_INPUT_DERIVATIVES, why) }
}

/// `fmi2GetRealOutputDerivatives`: not supported.
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn get_real_output_derivatives<M: Model>(
    c: Component,
    _vr: *const ValueReference,
    _nvr: usize,
    _order: *const Integer,
    _value: *mut f64,
) -> Status {
    let why = "maxOutputDerivativeOrder is 0";
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe { unsupported::<M>(c, &state::GET_REAL_OUTPUT_DERIVATIVES, why) }
}

/// `fmi2DoStep`
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn do_step<M: Model>(
    c: Component,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: Boolean,
) -> Status {
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe {
        dispatch::<M>(c, &state::DO_STEP, |i| {
            i.do_step(current_communication_point, communication_step_size)
        })
    }
}

/// `fmi2CancelStep`: not supported.
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn cancel_step<M: Model>(c: Component) -> Status {
    // SAFETY: the FMI contract, which the caller keeps.
    unsafe { unsupported::<M>(c, &state::CANCEL_STEP, crate::value::SYNCHRONOUS) }
}

/// `fmi2GetStatus`, `fmi2GetRealStatus`, `fmi2GetIntegerStatus`, `fmi2GetBooleanStatus`,
/// `fmi2GetStringStatus` (`T` = [`Status`], `f64`, `i32`, `bool`, `String`): only
/// `fmi2LastSuccessfulTime` (the time the instance has reached) and `fmi2Terminated` (true after
/// a discarded step) are answered; `fmi2GetStatus` and `fmi2PendingStatus` report on
/// asynchronous steps, which this FMU does not take, and FMI 2.0 defines no Integer status.
///
/// # Safety
/// The FMI contract (module docs).
pub unsafe fn get_status<M: Model, T: StatusValue>(
    c: Component,
    kind: c_int,
    value: *mut T::C,
) -> Status {
    // SAFETY: the FMI contract, which the caller keeps; dispatch and out check the pointers.
    unsafe {
        dispatch::<M>(c, T::STATUS, |instance| {
            let answer = T::status(instance.status_report(), kind)?;
            *out(value, "value")? = answer;
            Ok(Status::Ok)
        })
    }
}

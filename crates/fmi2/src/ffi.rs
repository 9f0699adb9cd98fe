//! The C types of the FMI 2.0 headers (`fmi2TypesPlatform.h`, `fmi2FunctionTypes.h`), with Rust names.
//!
//! Enumerations that the host passes *in* (`fmi2Type`, `fmi2StatusKind`) are taken as plain
//! [`c_int`] and checked, because a C caller can pass any integer and an out-of-range value in a
//! Rust enum is undefined behaviour. [`Status`] is only ever produced by the FMU, so it is a Rust
//! enum with the C layout.

use std::ffi::{c_char, c_int, c_uint, c_void};

/// `fmi2Component`: the instance handle returned by `fmi2Instantiate`.
pub type Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the host's pointer handed back to its callbacks.
pub type ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: a saved copy of an instance's state, owned by the FMU.
pub type FmuStatePointer = *mut c_void;
/// `fmi2ValueReference`.
pub type ValueReference = c_uint;
/// `fmi2Integer`.
pub type Integer = c_int;
/// `fmi2Boolean`: 0 is false, anything else true.
pub type Boolean = c_int;
/// `fmi2String`: a NUL-terminated UTF-8 string.
pub type FmiString = *const c_char;
/// `fmi2Byte`.
pub type Byte = c_char;

/// `fmi2True`.
pub const TRUE: Boolean = 1;
/// `fmi2False`.
pub const FALSE: Boolean = 0;

/// `fmi2Type` value of `fmi2CoSimulation` (`fmi2ModelExchange` is 0).
pub const CO_SIMULATION: c_int = 1;

/// `fmi2Status`. `fmi2Pending` is left out: this layer runs `fmi2DoStep` synchronously.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// `fmi2OK`
    Ok = 0,
    /// `fmi2Warning`
    Warning = 1,
    /// `fmi2Discard`
    Discard = 2,
    /// `fmi2Error`
    Error = 3,
    /// `fmi2Fatal`
    Fatal = 4,
}

/// `fmi2StatusKind` values, as passed to the `fmi2Get*Status` functions.
pub mod status_kind {
    use std::ffi::c_int;
    /// `fmi2DoStepStatus`
    pub const DO_STEP_STATUS: c_int = 0;
    /// `fmi2PendingStatus`
    pub const PENDING_STATUS: c_int = 1;
    /// `fmi2LastSuccessfulTime`
    pub const LAST_SUCCESSFUL_TIME: c_int = 2;
    /// `fmi2Terminated`
    pub const TERMINATED: c_int = 3;
}

/// `fmi2CallbackLogger`: `void logger(env, instanceName, status, category, message, ...)`.
///
/// It is C-variadic: the layer always calls it with the format `"%s"` and the message as the one
/// variadic argument, so that a `%` in a message is printed, not interpreted.
pub type CallbackLogger = unsafe extern "C" fn(
    component_environment: ComponentEnvironment,
    instance_name: FmiString,
    status: Status,
    category: FmiString,
    message: FmiString,
    ...
);

/// `fmi2CallbackAllocateMemory` (never called: the FMU declares `canNotUseMemoryManagementFunctions`).
pub type CallbackAllocateMemory =
    unsafe extern "C" fn(n_objects: usize, size: usize) -> *mut c_void;
/// `fmi2CallbackFreeMemory` (never called).
pub type CallbackFreeMemory = unsafe extern "C" fn(object: *mut c_void);
/// `fmi2StepFinished` (never called: steps are synchronous).
pub type StepFinished =
    unsafe extern "C" fn(component_environment: ComponentEnvironment, status: Status);

/// `fmi2CallbackFunctions`. `None` stands for a NULL function pointer.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct CallbackFunctions {
    /// `logger`
    pub logger: Option<CallbackLogger>,
    /// `allocateMemory`
    pub allocate_memory: Option<CallbackAllocateMemory>,
    /// `freeMemory`
    pub free_memory: Option<CallbackFreeMemory>,
    /// `stepFinished`
    pub step_finished: Option<StepFinished>,
    /// `componentEnvironment`
    pub component_environment: ComponentEnvironment,
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for f64 {}
    impl Sealed for i32 {}
    impl Sealed for bool {}
    impl Sealed for String {}
    impl Sealed for super::Status {}
}

/// The C type in which the FMI functions of a value type take and return values: `f64` is
/// `fmi2Real`, `i32` `fmi2Integer`, `bool` `fmi2Boolean`, `String` `fmi2String`, and [`Status`]
/// the out-parameter of `fmi2GetStatus`. Sealed: [`crate::abi`]'s generic functions serve exactly
/// these.
#[allow(unreachable_pub, private_bounds)]
pub trait CValue: sealed::Sealed {
    /// The C type.
    type C: Copy;
}

impl CValue for f64 {
    type C = f64;
}
impl CValue for i32 {
    type C = Integer;
}
impl CValue for bool {
    type C = Boolean;
}
impl CValue for String {
    type C = FmiString;
}
impl CValue for Status {
    type C = Status;
}

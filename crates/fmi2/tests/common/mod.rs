//! What the two harnesses that drive the export layer through its C ABI share (dummy_fmu.rs and
//! proptest_sequences.rs; each exports its own small model with `export_fmi2!`, and this module
//! calls the `fmi2*` functions that macro defines at the root of the harness):
//!
//! - the first-order system both models are built on ([`FirstOrder`]): y_{k+1} = a y_k + gain u_k
//!   (held while `hold`), outputs y and w = y + u, a `label` that must not be empty at the end of
//!   initialisation, and the enumeration `fault` that makes the next step discard, fail or panic;
//!   the variables `label`, `fault`, `u` and `hold` that both tables declare in that order
//!   ([`declare_label_fault_and_inputs`]); the model information and sample time of a test model;
//! - the host side: a logger that records every message ([`Log`]), the callback struct that
//!   points to it and `fmi2Instantiate` through it.
//!
//! The test logger: the FMI logger is C-variadic, and stable Rust cannot define a variadic
//! function. The layer always calls it as `logger(env, name, status, category, "%s", message)`,
//! and on x86_64 System V (and AArch64 Linux) a variadic call passes its first variadic argument
//! exactly where a non-variadic sixth pointer argument is expected, so a non-variadic
//! `extern "C" fn` with six parameters, transmuted to the variadic pointer type, receives it.
//! That is what `test_logger` is; it also records the format so the tests can check it is "%s".

use std::ffi::{CStr, CString, c_char, c_void};
use std::ptr::null;
use std::sync::{Mutex, MutexGuard};

use marths_fmi2::ffi::{CallbackFunctions, CallbackLogger, Component, FALSE, Status, TRUE};
use marths_fmi2::{
    DefaultExperiment, EnumItem, Enumeration, ModelInfo, SampleTime, StateReader, StateWriter,
    StepError, StepSizes, Table, Type, Variable, store,
};

// ---------------------------------------------------------------------------------------------
// The model

/// `value_references! { A B ... }` declares `const A: u32 = 0; const B: u32 = 1; ...`: the value
/// references of a table's variables, which are their positions in the table, in table order.
macro_rules! value_references {
    ($($name:ident)*) => {
        $crate::common::value_references!(@from 0; $($name)*);
    };
    (@from $n:expr; $name:ident $($rest:ident)*) => {
        const $name: u32 = $n;
        $crate::common::value_references!(@from $n + 1; $($rest)*);
    };
    (@from $n:expr;) => {};
}
pub(crate) use value_references;

pub(crate) const FAULT_NONE: i32 = 0;
pub(crate) const FAULT_DISCARD: i32 = 1;
pub(crate) const FAULT_ERROR: i32 = 2;
pub(crate) const FAULT_PANIC: i32 = 3;

static FAULT_TYPE: Enumeration = Enumeration {
    name: "Fault",
    description: "what the next step does",
    items: &[
        EnumItem {
            name: "none",
            value: FAULT_NONE,
            description: "step normally",
        },
        EnumItem {
            name: "discard",
            value: FAULT_DISCARD,
            description: "return Discard",
        },
        EnumItem {
            name: "error",
            value: FAULT_ERROR,
            description: "return Error",
        },
        EnumItem {
            name: "panic",
            value: FAULT_PANIC,
            description: "panic",
        },
    ],
};

/// The communication step of both test models: 0.1 s, set by no parameter.
pub(crate) const SAMPLE_TIME: SampleTime = SampleTime {
    seconds: 0.1,
    parameter: "none",
};

/// The model information of a test model: version 1.0, any communication step, the default
/// experiment from 0 to `stop_time` (s) in steps of [`SAMPLE_TIME`], no documentation.
pub(crate) fn model_info(
    identifier: &'static str,
    description: &'static str,
    stop_time: Option<f64>,
) -> ModelInfo {
    let default_experiment = DefaultExperiment {
        start_time: 0.0,
        stop_time,
        tolerance: None,
        step_size: Some(SAMPLE_TIME.seconds),
    };
    ModelInfo {
        identifier,
        description,
        version: "1.0",
        default_experiment,
        steps: StepSizes::Any,
        extra_units: &[],
        documentation: "",
    }
}

/// What one evaluation of a test model yields.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Outputs {
    /// The state.
    pub(crate) y: f64,
    /// y + u: the direct feedthrough of the input.
    pub(crate) w: f64,
}

/// The type of the input gain of a [`FirstOrder`] (Real in dummy_fmu.rs, Integer in
/// proptest_sequences.rs): how an FMU state stores it.
pub(crate) trait Gain: Copy + Into<f64> {
    fn write(self, w: &mut StateWriter);
    fn read(r: &mut StateReader<'_>) -> Result<Self, String>;
}

impl Gain for f64 {
    fn write(self, w: &mut StateWriter) {
        w.write_f64(self);
    }
    fn read(r: &mut StateReader<'_>) -> Result<Self, String> {
        r.read_f64()
    }
}

impl Gain for i32 {
    fn write(self, w: &mut StateWriter) {
        w.write_i32(self);
    }
    fn read(r: &mut StateReader<'_>) -> Result<Self, String> {
        r.read_i32()
    }
}

/// The values of the first-order system both test models are built on.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct FirstOrder<G> {
    /// The pole.
    pub(crate) a: f64,
    /// The input gain.
    pub(crate) gain: G,
    pub(crate) label: String,
    /// One of the `FAULT_*` values: what the next step does.
    pub(crate) fault: i32,
    /// The input.
    pub(crate) u: f64,
    /// While true, a step leaves y as it is.
    pub(crate) hold: bool,
    /// The state.
    pub(crate) y: f64,
    /// The steps taken.
    pub(crate) steps: i32,
}

impl<G: Gain> FirstOrder<G> {
    /// The outputs for the current values.
    pub(crate) fn outputs(&self) -> Outputs {
        Outputs {
            y: self.y,
            w: self.y + self.u,
        }
    }

    /// One step: y = a y + gain u unless held; one more step counted.
    pub(crate) fn advance(&mut self) {
        if !self.hold {
            self.y = self.a * self.y + self.gain.into() * self.u;
        }
        self.steps += 1;
    }

    /// The model's `do_step`: the fault that `fault` asks for, else [`FirstOrder::advance`].
    pub(crate) fn do_step(&mut self) -> Result<(), StepError> {
        match self.fault {
            FAULT_DISCARD => return Err(StepError::Discard("fault = discard".into())),
            FAULT_ERROR => return Err(StepError::Error("fault = error".into())),
            FAULT_PANIC => panic!("fault = panic"),
            _ => {}
        }
        self.advance();
        Ok(())
    }

    /// The model's check at the end of initialisation.
    pub(crate) fn check_label(&self) -> Result<(), String> {
        if self.label.is_empty() {
            return Err("label must not be empty".into());
        }
        Ok(())
    }

    /// Writes every value into an FMU state.
    pub(crate) fn serialize(&self, w: &mut StateWriter) {
        for x in [self.a, self.u, self.y] {
            w.write_f64(x);
        }
        self.gain.write(w);
        w.write_str(&self.label);
        w.write_i32(self.fault);
        w.write_bool(self.hold);
        w.write_i32(self.steps);
    }

    /// Reads what [`FirstOrder::serialize`] wrote.
    pub(crate) fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        self.a = r.read_f64()?;
        self.u = r.read_f64()?;
        self.y = r.read_f64()?;
        self.gain = G::read(r)?;
        self.label = r.read_string()?;
        self.fault = r.read_i32()?;
        self.hold = r.read_bool()?;
        self.steps = r.read_i32()?;
        Ok(())
    }
}

/// Appends to `t` the four variables both test models declare one after the other: the fixed
/// parameter `label` (start `label_start`), the tunable enumeration `fault` (start none), the
/// Real input `u` (start 0, in `u_unit` where given) and the Boolean input `hold` (start false),
/// stored in the model's [`FirstOrder`], which `first` and `first_mut` reach.
pub(crate) fn declare_label_fault_and_inputs<M: 'static, G: 'static>(
    t: &mut Table<M, Outputs>,
    label_start: &'static str,
    u_unit: Option<&'static str>,
    first: impl Fn(&M) -> &FirstOrder<G> + Copy + Send + Sync + 'static,
    first_mut: impl Fn(&mut M) -> &mut FirstOrder<G> + Copy + Send + Sync + 'static,
) {
    let u_type = u_unit.map_or(Type::real(0.0), |unit| Type::real(0.0).unit(unit));
    t.string(
        Variable::parameter("label", Type::string(label_start)),
        move |m| first(m).label.clone(),
        move |m, x| store(&mut first_mut(m).label, x.to_owned()),
    )
    .integer(
        Variable::parameter("fault", Type::enumeration(&FAULT_TYPE, FAULT_NONE)).tunable(),
        move |m| first(m).fault,
        move |m, x| store(&mut first_mut(m).fault, x),
    )
    .real(
        Variable::input("u", u_type),
        move |m| first(m).u,
        move |m, x| store(&mut first_mut(m).u, x),
    )
    .boolean(
        Variable::input("hold", Type::boolean(false)),
        move |m| first(m).hold,
        move |m, x| store(&mut first_mut(m).hold, x),
    );
}

// ---------------------------------------------------------------------------------------------
// The host

/// One message the logger received.
#[derive(Clone, Debug)]
pub(crate) struct Entry {
    pub(crate) instance: String,
    pub(crate) status: Status,
    #[allow(
        dead_code,
        reason = "dummy_fmu.rs checks the category, proptest_sequences.rs not"
    )]
    pub(crate) category: String,
    pub(crate) format: String,
    pub(crate) message: String,
}

/// What the logger received; the host's `componentEnvironment` points to it.
#[derive(Default)]
pub(crate) struct Log(Mutex<Vec<Entry>>);

impl Log {
    /// The messages received so far, in order (locked until the guard is dropped).
    pub(crate) fn entries(&self) -> MutexGuard<'_, Vec<Entry>> {
        self.0.lock().unwrap()
    }
}

/// A C string as text, "<NULL>" for NULL.
///
/// # Safety
/// `s` is NULL or points to a NUL-terminated string.
pub(crate) unsafe fn text(s: *const c_char) -> String {
    if s.is_null() {
        "<NULL>".into()
    } else {
        // SAFETY: not NULL, so NUL-terminated by the caller's promise.
        unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned()
    }
}

/// See the module docs for why this non-variadic function can serve as the variadic logger.
extern "C" fn test_logger(
    env: *mut c_void,
    instance: *const c_char,
    status: Status,
    category: *const c_char,
    format: *const c_char,
    message: *const c_char,
) {
    // SAFETY: `env` is the `componentEnvironment` of [`callbacks`], a `Log` that outlives the
    // instances that log to it.
    let log = unsafe { &*env.cast::<Log>() };
    // SAFETY: the layer passes NUL-terminated strings (or NULL).
    let entry = unsafe {
        Entry {
            instance: text(instance),
            status,
            category: text(category),
            format: text(format),
            message: text(message),
        }
    };
    log.entries().push(entry);
}

type SixArgumentLogger =
    extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, *const c_char);

/// The callbacks of a host whose logger records into `log`, with the layer's own memory
/// management and no step-finished callback.
pub(crate) fn callbacks(log: &Log) -> CallbackFunctions {
    // SAFETY: see the module docs: the layer calls the logger as logger(env, name, status,
    // category, "%s", message), and on x86_64 System V / AArch64 Linux the first variadic pointer
    // argument arrives where this function's sixth parameter is expected.
    let logger = unsafe { std::mem::transmute::<SixArgumentLogger, CallbackLogger>(test_logger) };
    CallbackFunctions {
        logger: Some(logger),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: (log as *const Log).cast_mut().cast(),
    }
}

/// `fmi2Instantiate` of the harness's model with [`callbacks`] into `log`, through a callback
/// struct and strings that are freed right after the call, as importers may do; NULL where the
/// layer refuses.
pub(crate) fn instantiate(
    log: &Log,
    name: &str,
    fmu_type: i32,
    guid: &str,
    resources: Option<&str>,
    logging_on: bool,
) -> Component {
    let callbacks = Box::new(callbacks(log));
    let name = CString::new(name).unwrap();
    let guid = CString::new(guid).unwrap();
    let resources = resources.map(|r| CString::new(r).unwrap());
    // SAFETY: NUL-terminated strings (or NULL resources) and a callback struct, all alive
    // during the call, which is all fmi2Instantiate needs of them.
    let c = unsafe {
        crate::fmi2Instantiate(
            name.as_ptr(),
            fmu_type,
            guid.as_ptr(),
            resources.as_ref().map_or(null(), |r| r.as_ptr()),
            &*callbacks,
            FALSE,
            if logging_on { TRUE } else { FALSE },
        )
    };
    drop((callbacks, name, guid, resources));
    c
}

//! The export layer driven through its C ABI, as a C host would: a small dummy model is exported
//! with `export_fmi2!` in this test binary, and the tests call the `fmi2*` functions directly.
//!
//! The model (common/mod.rs's first-order system with a Real input gain b): y_{k+1} = a y_k + b u_k
//! (held when `hold` is true), y_0 = `y_start`, outputs y, w = y + u (direct feedthrough of u), the
//! number of steps and a summary string; dc_gain = b / (1 - a) is a calculated parameter; the
//! enumeration `fault` makes the next step discard, fail or panic.
//!
//! The test logger (a non-variadic 6-argument function as the variadic FMI logger, which also
//! records the format so the tests can check it is "%s") is explained in common/mod.rs.

// This harness is an FMU importer: it calls the exported C functions directly, each with a
// component it instantiated and buffers of the stated lengths, as the FMI 2.0 standard requires.
// A `// SAFETY:` line on each of those calls would repeat this sentence.
#![allow(clippy::undocumented_unsafe_blocks)]

mod common;

use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::LazyLock;

use common::{
    Entry, FAULT_DISCARD, FAULT_ERROR, FAULT_NONE, FAULT_PANIC, FirstOrder, Log, Outputs, text,
};
use marths_fmi2::ffi::{
    CallbackFunctions, Component, FALSE, FmiString, FmuStatePointer, Status, TRUE, status_kind,
};
use marths_fmi2::{
    Context, Model, ModelInfo, SampleTime, StateReader, StateWriter, StepError, Table, Type,
    Variable, store,
};

// ---------------------------------------------------------------------------------------------
// The dummy model

common::value_references! {
    A B Y_START LABEL FAULT U HOLD Y W STEPS SUMMARY DC_GAIN RESOURCE_DIR
}

/// The dummy's model information under this identifier.
fn dummy_info(identifier: &'static str) -> ModelInfo {
    common::model_info(
        identifier,
        "discrete first-order system for testing the FMI layer",
        Some(10.0),
    )
}

/// The dummy's table for any model `M` that holds a [`Dummy`] (reached through `inner`), so that
/// [`Extended`] can reuse it.
fn dummy_table<M: 'static>(
    inner: fn(&M) -> &Dummy,
    inner_mut: fn(&mut M) -> &mut Dummy,
    b_read: fn(f64) -> f64,
) -> Table<M, Outputs> {
    let mut t = Table::<M, Outputs>::new(dummy_info("dummy"));
    t.real(
        Variable::parameter("a", Type::real(0.5).min(-0.99).max(0.99))
            .tunable()
            .description("pole"),
        move |m| inner(m).first.a,
        move |m, x| store(&mut inner_mut(m).first.a, x),
    )
    .real(
        Variable::parameter("b", Type::real(2.0)).description("input gain"),
        move |m| b_read(inner(m).first.gain),
        move |m, x| {
            if x == 0.0 {
                return Err("b = 0 disconnects the input; use b != 0".into());
            }
            store(&mut inner_mut(m).first.gain, x)
        },
    )
    .real(
        Variable::parameter("y_start", Type::real(1.0).unit("mm")),
        move |m| inner(m).y_start,
        move |m, x| {
            let d = inner_mut(m);
            d.y_start = x;
            d.first.y = x;
            Ok(())
        },
    );
    common::declare_label_fault_and_inputs(
        &mut t,
        "dummy",
        Some("mm"),
        move |m| &inner(m).first,
        move |m| &mut inner_mut(m).first,
    );
    t.output(
        Variable::output("y", Type::REAL.unit("mm")).description("state"),
        |o| o.y,
    )
    .output(
        Variable::output("w", Type::REAL.unit("mm"))
            .description("y + u")
            .depends_on(&["u"]),
        |o| o.w,
    )
    .integer_computed(Variable::output("steps", Type::INTEGER), move |m| {
        Ok(inner(m).first.steps)
    })
    .string_computed(Variable::output("summary", Type::STRING), move |m| {
        let d = &inner(m).first;
        Ok(format!("{}: {} steps", d.label, d.steps))
    })
    .real_computed(
        Variable::calculated_parameter("dc_gain", Type::REAL).tunable(),
        move |m| {
            let d = &inner(m).first;
            Ok(d.gain / (1.0 - d.a))
        },
    )
    .string_computed(
        Variable::local("resource_dir", Type::STRING).variability(marths_fmi2::Variability::Fixed),
        move |m| Ok(inner(m).resource_dir.clone()),
    );
    t
}

static TABLE: LazyLock<Table<Dummy, Outputs>> = LazyLock::new(|| dummy_table(|d| d, |d| d, |b| b));

#[derive(Clone, Debug, PartialEq)]
struct Dummy {
    /// a, the input gain b, label, fault, u, hold, y and the steps.
    first: FirstOrder<f64>,
    y_start: f64,
    resource_dir: String,
}

impl Model for Dummy {
    type Outputs = Outputs;

    fn table() -> &'static Table<Self, Outputs> {
        &TABLE
    }

    fn instantiate(ctx: &Context) -> Result<Self, String> {
        let resource_dir = ctx
            .resource_dir()
            .map(|d| d.display().to_string())
            .unwrap_or_default();
        // Deliberately not the table's start values: the layer sets those.
        let first = FirstOrder {
            a: 0.0,
            gain: 0.0,
            label: String::new(),
            fault: -1,
            u: 0.0,
            hold: true,
            y: 0.0,
            steps: 0,
        };
        Ok(Dummy {
            first,
            y_start: 0.0,
            resource_dir,
        })
    }

    fn evaluate(&mut self) -> Result<Outputs, String> {
        Ok(self.first.outputs())
    }

    fn sample_time(&self) -> SampleTime {
        common::SAMPLE_TIME
    }

    fn exit_initialization_mode(&mut self, ctx: &Context) -> Result<(), String> {
        self.first.check_label()?;
        let b = self.first.gain;
        if b.abs() > 100.0 {
            ctx.log_warning(&format!("b = {b} is unusually large (100% sure?)"));
        }
        self.first.y = self.y_start;
        Ok(())
    }

    fn do_step(&mut self, _t: f64, _h: f64, _ctx: &Context) -> Result<(), StepError> {
        self.first.do_step()
    }

    fn serialize(&self, w: &mut StateWriter) {
        self.first.serialize(w);
        w.write_f64(self.y_start);
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        self.first.deserialize(r)?;
        self.y_start = r.read_f64()?;
        Ok(())
    }
}

marths_fmi2::export_fmi2!(Dummy);

// ---------------------------------------------------------------------------------------------
// A C-like host

struct Host {
    log: Box<Log>,
}

impl Host {
    fn new() -> Host {
        Host {
            log: Box::default(),
        }
    }

    fn callbacks(&self) -> CallbackFunctions {
        common::callbacks(&self.log)
    }

    /// Instantiates with a callback struct and strings that are freed right after the call, as
    /// importers may do.
    fn instantiate_with(
        &self,
        name: &str,
        fmu_type: i32,
        guid: &str,
        resources: Option<&str>,
        logging_on: bool,
    ) -> Option<Fmu> {
        let c = common::instantiate(&self.log, name, fmu_type, guid, resources, logging_on);
        (!c.is_null()).then_some(Fmu { c })
    }

    fn instantiate(&self, name: &str) -> Fmu {
        self.instantiate_with(
            name,
            1,
            &guid(),
            Some("file:///tmp/dummy%20fmu/resources/"),
            true,
        )
        .expect("instantiated")
    }

    /// An instance in StepComplete with the default experiment.
    fn initialized(&self, name: &str) -> Fmu {
        let fmu = self.instantiate(name);
        fmu.initialize();
        fmu
    }

    fn take(&self) -> Vec<Entry> {
        std::mem::take(&mut *self.log.entries())
    }

    /// Asserts that a message with `status` containing every one of `words` was logged since the
    /// last take, and clears the log.
    fn assert_logged(&self, status: Status, words: &[&str]) {
        let entries = self.take();
        assert!(
            entries
                .iter()
                .any(|e| e.status == status && words.iter().all(|w| e.message.contains(w))),
            "no {status:?} message with {words:?} in {entries:#?}"
        );
    }

    /// Asserts that `status` is Error and that an Error message containing every one of `words`
    /// was logged since the last take, and clears the log.
    fn assert_error(&self, status: Status, words: &[&str]) {
        assert_eq!(status, Status::Error, "{words:?}");
        self.assert_logged(Status::Error, words);
    }

    /// Asserts that nothing with status Warning or worse was logged, and clears the log.
    fn assert_no_problem(&self) {
        let entries = self.take();
        let problems: Vec<&Entry> = entries.iter().filter(|e| e.status != Status::Ok).collect();
        assert!(problems.is_empty(), "{problems:#?}");
    }
}

fn guid() -> String {
    marths_fmi2::guid::<Dummy>().unwrap()
}

/// One of the fmi2Get* functions, for values of C type `T`.
type Getter<T> = unsafe extern "C" fn(Component, *const u32, usize, *mut T) -> Status;

/// An instance; freed on drop.
struct Fmu {
    c: Component,
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) }
    }
}

impl Fmu {
    fn setup(&self, start: f64, stop: Option<f64>) -> Status {
        unsafe {
            fmi2SetupExperiment(
                self.c,
                FALSE,
                0.0,
                start,
                stop.is_some() as i32,
                stop.unwrap_or(0.0),
            )
        }
    }
    fn enter(&self) -> Status {
        unsafe { fmi2EnterInitializationMode(self.c) }
    }
    fn exit(&self) -> Status {
        unsafe { fmi2ExitInitializationMode(self.c) }
    }
    fn step(&self, t: f64, h: f64) -> Status {
        unsafe { fmi2DoStep(self.c, t, h, FALSE) }
    }
    fn terminate(&self) -> Status {
        unsafe { fmi2Terminate(self.c) }
    }
    fn reset(&self) -> Status {
        unsafe { fmi2Reset(self.c) }
    }
    fn set_real(&self, vr: u32, value: f64) -> Status {
        unsafe { fmi2SetReal(self.c, &vr, 1, &value) }
    }
    /// The value of `vr` through `get`, one of the fmi2Get* functions, with the status it returned;
    /// `value` where it wrote nothing.
    fn get<T>(&self, get: Getter<T>, vr: u32, mut value: T) -> (Status, T) {
        let status = unsafe { get(self.c, &vr, 1, &mut value) };
        (status, value)
    }
    /// The value of `vr` through `get` (named `name`), which must succeed.
    fn value<T>(&self, get: Getter<T>, name: &str, vr: u32, unwritten: T) -> T {
        let (status, value) = self.get(get, vr, unwritten);
        assert_eq!(status, Status::Ok, "{name}({vr})");
        value
    }
    fn get_real(&self, vr: u32) -> (Status, f64) {
        self.get(fmi2GetReal, vr, f64::NAN)
    }
    fn real(&self, vr: u32) -> f64 {
        self.value(fmi2GetReal, "fmi2GetReal", vr, f64::NAN)
    }
    fn set_integer(&self, vr: u32, value: i32) -> Status {
        unsafe { fmi2SetInteger(self.c, &vr, 1, &value) }
    }
    fn integer(&self, vr: u32) -> i32 {
        self.value(fmi2GetInteger, "fmi2GetInteger", vr, -99)
    }
    fn set_boolean(&self, vr: u32, value: bool) -> Status {
        let value = if value { TRUE } else { FALSE };
        unsafe { fmi2SetBoolean(self.c, &vr, 1, &value) }
    }
    fn boolean(&self, vr: u32) -> bool {
        let value = self.value(fmi2GetBoolean, "fmi2GetBoolean", vr, -1);
        assert!(value == TRUE || value == FALSE);
        value == TRUE
    }
    fn set_string(&self, vr: u32, value: &str) -> Status {
        let value = CString::new(value).unwrap();
        let pointer = value.as_ptr();
        unsafe { fmi2SetString(self.c, &vr, 1, &pointer) }
    }
    fn string(&self, vr: u32) -> String {
        let value = self.value(fmi2GetString, "fmi2GetString", vr, null());
        unsafe { text(value) }
    }
    fn get_state(&self) -> FmuStatePointer {
        let mut state: FmuStatePointer = null_mut();
        assert_eq!(unsafe { fmi2GetFMUstate(self.c, &mut state) }, Status::Ok);
        assert!(!state.is_null());
        state
    }
    fn free_state(&self, mut state: FmuStatePointer) {
        assert_eq!(unsafe { fmi2FreeFMUstate(self.c, &mut state) }, Status::Ok);
        assert!(state.is_null());
    }
    fn serialize(&self, state: FmuStatePointer) -> Vec<u8> {
        let mut size = 0;
        assert_eq!(
            unsafe { fmi2SerializedFMUstateSize(self.c, state, &mut size) },
            Status::Ok
        );
        let mut bytes = vec![0u8; size];
        assert_eq!(
            unsafe { fmi2SerializeFMUstate(self.c, state, bytes.as_mut_ptr().cast(), size) },
            Status::Ok
        );
        bytes
    }
    fn deserialize(&self, bytes: &[u8]) -> (Status, FmuStatePointer) {
        let mut state: FmuStatePointer = null_mut();
        let status = unsafe {
            fmi2DeSerializeFMUstate(self.c, bytes.as_ptr().cast(), bytes.len(), &mut state)
        };
        (status, state)
    }
    /// Instantiated -> StepComplete with the default experiment.
    fn initialize(&self) {
        assert_eq!(self.setup(0.0, None), Status::Ok);
        assert_eq!(self.enter(), Status::Ok);
        assert_eq!(self.exit(), Status::Ok);
    }
    /// `n` steps of `h` from `t0` with input `u`, returning y after each.
    fn run(&self, t0: f64, h: f64, n: usize, u: impl Fn(usize) -> f64) -> Vec<f64> {
        (0..n)
            .map(|k| {
                assert_eq!(self.set_real(U, u(k)), Status::Ok);
                assert_eq!(self.step(t0 + k as f64 * h, h), Status::Ok, "step {k}");
                self.real(Y)
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Tests

#[test]
fn happy_path_matches_the_analytic_solution() {
    let host = Host::new();
    let fmu = host.instantiate("happy");
    assert_eq!(fmu.setup(0.0, Some(1.0)), Status::Ok);
    assert_eq!(fmu.set_real(A, 0.25), Status::Ok);
    assert_eq!(fmu.set_real(B, 3.0), Status::Ok);
    assert_eq!(fmu.set_string(LABEL, "first order"), Status::Ok);
    assert_eq!(fmu.enter(), Status::Ok);
    assert_eq!(fmu.set_real(Y_START, 2.0), Status::Ok);
    assert_eq!(fmu.exit(), Status::Ok);
    assert_eq!(fmu.real(DC_GAIN), 3.0 / 0.75);
    assert_eq!(fmu.real(Y), 2.0);
    assert!(!fmu.boolean(HOLD));

    // y_k = a^k y0 + b u (1 - a^k) / (1 - a), with u = 1.5.
    let (a, b, y0, u, h) = (0.25f64, 3.0, 2.0, 1.5, 0.1);
    let ys = fmu.run(0.0, h, 10, |_| u);
    for (k, y) in ys.iter().enumerate() {
        let n = k as i32 + 1;
        let expected = a.powi(n) * y0 + b * u * (1.0 - a.powi(n)) / (1.0 - a);
        assert!(
            (y - expected).abs() < 1e-12,
            "y_{n} = {y}, expected {expected}"
        );
    }
    assert_eq!(fmu.real(W), ys[9] + u);
    assert_eq!(fmu.integer(STEPS), 10);
    assert_eq!(fmu.string(SUMMARY), "first order: 10 steps");
    let mut t = 0.0;
    assert_eq!(
        unsafe { fmi2GetRealStatus(fmu.c, status_kind::LAST_SUCCESSFUL_TIME, &mut t) },
        Status::Ok
    );
    assert!((t - 1.0).abs() < 1e-15, "{t}");
    assert_eq!(fmu.terminate(), Status::Ok);
    assert_eq!(fmu.real(Y), ys[9]);
    host.assert_no_problem();
}

#[test]
fn start_values_come_from_the_table_and_reset_restores_them() {
    let host = Host::new();
    let fmu = host.instantiate("reset");
    let check_start_values = || {
        assert_eq!(fmu.enter(), Status::Ok);
        assert_eq!(
            (fmu.real(A), fmu.real(B), fmu.real(Y_START), fmu.real(U)),
            (0.5, 2.0, 1.0, 0.0)
        );
        assert_eq!(fmu.string(LABEL), "dummy");
        assert_eq!(fmu.integer(FAULT), FAULT_NONE);
        assert!(!fmu.boolean(HOLD));
    };
    check_start_values();
    assert_eq!(fmu.exit(), Status::Ok);
    // y_k = 4 - 3 * 0.5^k with the start values and u = 1, exact in binary.
    assert_eq!(fmu.run(0.0, 0.5, 3, |_| 1.0), vec![2.5, 3.25, 3.625]);
    assert_eq!(fmu.set_real(A, 0.1), Status::Ok);
    assert_eq!(fmu.set_boolean(HOLD, true), Status::Ok);

    assert_eq!(fmu.reset(), Status::Ok);
    // Back in Instantiated: reading is not allowed, time is 0 again.
    host.assert_error(fmu.get_real(A).0, &["fmi2GetReal", "Instantiated"]);
    check_start_values();
    assert_eq!(fmu.exit(), Status::Ok);
    assert_eq!(fmu.integer(STEPS), 0);
    assert_eq!(fmu.run(0.0, 0.5, 3, |_| 1.0), vec![2.5, 3.25, 3.625]);
    host.assert_no_problem();
}

#[test]
fn calls_in_the_wrong_state_are_errors_that_name_function_and_state() {
    let host = Host::new();
    let fmu = host.instantiate("states");
    let mut state: FmuStatePointer = null_mut();
    let mut terminated = FALSE;
    // fmi2<function>, with fmi2DoStep at the communication point `now`.
    let call = |function: &str, now: f64| match function {
        "GetReal" => fmu.get_real(A).0,
        "SetReal" => fmu.set_real(U, 1.0),
        "SetupExperiment" => fmu.setup(0.0, None),
        "EnterInitializationMode" => fmu.enter(),
        "ExitInitializationMode" => fmu.exit(),
        "DoStep" => fmu.step(now, 0.1),
        "Terminate" => fmu.terminate(),
        "GetRealStatus" => {
            let mut t = 0.0;
            unsafe { fmi2GetRealStatus(fmu.c, status_kind::LAST_SUCCESSFUL_TIME, &mut t) }
        }
        _ => unreachable!("{function}"),
    };
    // Each of `functions` (separated by spaces) is an error in `state` that names the function
    // and the state.
    let refused_in = |state: &str, now: f64, functions: &str| {
        for function in functions.split_whitespace() {
            let words = [format!("fmi2{function}"), format!("state {state}")];
            host.assert_error(call(function, now), &words.each_ref().map(String::as_str));
        }
    };

    refused_in(
        "Instantiated",
        0.0,
        "GetReal ExitInitializationMode DoStep Terminate GetRealStatus",
    );
    // Outputs and calculated parameters are never settable, whatever the state.
    host.assert_error(fmu.set_real(Y, 1.0), &["fmi2SetReal", "'y'", "output"]);
    host.assert_error(fmu.set_real(DC_GAIN, 1.0), &["'dc_gain'", "calculated"]);
    // The instance is still usable.
    assert_eq!(fmu.setup(0.0, None), Status::Ok);
    assert_eq!(fmu.enter(), Status::Ok);

    refused_in(
        "InitializationMode",
        0.0,
        "SetupExperiment EnterInitializationMode DoStep Terminate",
    );
    assert_eq!(fmu.set_real(B, 4.0), Status::Ok);
    assert_eq!(fmu.exit(), Status::Ok);

    // StepComplete: fixed parameters are frozen, tunable ones and inputs are not.
    refused_in(
        "StepComplete",
        0.0,
        "SetupExperiment EnterInitializationMode ExitInitializationMode",
    );
    host.assert_error(
        fmu.set_real(B, 5.0),
        &["fmi2SetReal", "'b'", "StepComplete", "tunable"],
    );
    host.assert_error(fmu.set_string(LABEL, "late"), &["fmi2SetString", "'label'"]);
    assert_eq!(fmu.set_real(A, 0.75), Status::Ok);
    assert_eq!(fmu.set_integer(FAULT, FAULT_NONE), Status::Ok);
    assert_eq!(fmu.real(B), 4.0);
    assert_eq!(fmu.step(0.0, 0.1), Status::Ok);
    assert_eq!(fmu.real(Y), 0.75 * 1.0 + 4.0 * 0.0);

    // Terminated
    assert_eq!(fmu.terminate(), Status::Ok);
    refused_in(
        "Terminated",
        0.1,
        "DoStep SetReal Terminate ExitInitializationMode",
    );
    assert_eq!(
        unsafe { fmi2GetBooleanStatus(fmu.c, status_kind::TERMINATED, &mut terminated) },
        Status::Ok
    );
    assert_eq!(terminated, FALSE);
    // Still readable, and FMU states still work after termination.
    assert_eq!(fmu.real(A), 0.75);
    assert_eq!(unsafe { fmi2GetFMUstate(fmu.c, &mut state) }, Status::Ok);
    fmu.free_state(state);
    host.take();
}

#[test]
fn bad_value_references_types_and_values_are_errors_with_names() {
    let host = Host::new();
    let fmu = host.instantiate("values");
    host.assert_error(
        fmu.set_real(999, 1.0),
        &["fmi2SetReal", "unknown value reference 999"],
    );
    host.assert_error(
        fmu.set_real(FAULT, 1.0),
        &["'fault'", "Integer", "not Real"],
    );
    for bad in [f64::NAN, f64::INFINITY] {
        host.assert_error(fmu.set_real(U, bad), &["'u'", "finite"]);
    }
    host.assert_error(fmu.set_real(A, 1.5), &["'a'", "1.5", "maximum 0.99"]);
    host.assert_error(
        fmu.set_integer(FAULT, 7),
        &[
            "'fault'",
            "7",
            "not an item of enumeration Fault",
            "3 panic",
        ],
    );
    // The model's own check, with its own message.
    host.assert_error(
        fmu.set_real(B, 0.0),
        &["'b'", "b = 0 disconnects the input"],
    );
    // Nothing of a rejected multi-value call is applied when the layer finds the problem.
    let vrs = [U, A];
    let values = [3.0, 2.0];
    assert_eq!(
        unsafe { fmi2SetReal(fmu.c, vrs.as_ptr(), 2, values.as_ptr()) },
        Status::Error
    );
    host.take();

    fmu.initialize();
    assert_eq!(fmu.real(U), 0.0);
    host.assert_error(fmu.get_real(12345).0, &["fmi2GetReal", "12345"]);
    let mut value = 0;
    host.assert_error(
        unsafe { fmi2GetInteger(fmu.c, &Y, 1, &mut value) },
        &["fmi2GetInteger", "'y'", "Real"],
    );
    // Several values in one call, strings included.
    let vrs = [LABEL, SUMMARY, RESOURCE_DIR];
    let mut strings = [null(); 3];
    assert_eq!(
        unsafe { fmi2GetString(fmu.c, vrs.as_ptr(), 3, strings.as_mut_ptr()) },
        Status::Ok
    );
    let strings: Vec<String> = strings.iter().map(|&s| unsafe { text(s) }).collect();
    assert_eq!(
        strings,
        ["dummy", "dummy: 0 steps", "/tmp/dummy fmu/resources"]
    );
    host.assert_no_problem();
}

#[test]
fn null_pointers_and_zero_lengths_never_crash() {
    let host = Host::new();
    let null_c: Component = null_mut();
    let vr = A;
    let mut value = 0.0;
    unsafe {
        assert_eq!(fmi2DoStep(null_c, 0.0, 0.1, FALSE), Status::Error);
        assert_eq!(fmi2GetReal(null_c, &vr, 1, &mut value), Status::Error);
        assert_eq!(
            fmi2SetupExperiment(null_c, FALSE, 0.0, 0.0, FALSE, 0.0),
            Status::Error
        );
        assert_eq!(fmi2Reset(null_c), Status::Error);
        assert_eq!(fmi2GetFMUstate(null_c, null_mut()), Status::Error);
        fmi2FreeInstance(null_c);
    }
    // A pointer that is not an instance is rejected, not misread.
    let mut not_an_instance = [0u64; 16];
    assert_eq!(
        unsafe { fmi2Reset(not_an_instance.as_mut_ptr().cast()) },
        Status::Error
    );

    let fmu = host.initialized("nulls");
    unsafe {
        host.assert_error(
            fmi2GetReal(fmu.c, null(), 1, &mut value),
            &["fmi2GetReal", "vr is NULL"],
        );
        host.assert_error(fmi2GetReal(fmu.c, &vr, 1, null_mut()), &["value is NULL"]);
        assert_eq!(fmi2SetReal(fmu.c, &vr, 1, null()), Status::Error);
        assert_eq!(fmi2GetReal(fmu.c, null(), 0, null_mut()), Status::Ok);
        assert_eq!(fmi2SetString(fmu.c, null(), 0, null()), Status::Ok);
        let null_string: FmiString = null();
        assert_eq!(fmi2SetString(fmu.c, &LABEL, 1, &null_string), Status::Error);
        assert_eq!(fmi2GetFMUstate(fmu.c, null_mut()), Status::Error);
        assert_eq!(fmi2SetFMUstate(fmu.c, null_mut()), Status::Error);
        let mut null_state: FmuStatePointer = null_mut();
        assert_eq!(fmi2FreeFMUstate(fmu.c, &mut null_state), Status::Ok);
        assert_eq!(
            fmi2SerializedFMUstateSize(fmu.c, null_mut(), null_mut()),
            Status::Error
        );
        assert_eq!(
            fmi2DeSerializeFMUstate(fmu.c, null(), 10, &mut null_state),
            Status::Error
        );
        assert_eq!(fmi2SetDebugLogging(fmu.c, TRUE, 2, null()), Status::Error);
        assert_eq!(
            fmi2GetRealStatus(fmu.c, status_kind::LAST_SUCCESSFUL_TIME, null_mut()),
            Status::Error
        );
        // A misaligned value array.
        let mut bytes = [0u8; 16];
        host.assert_error(
            fmi2GetReal(fmu.c, &vr, 1, bytes.as_mut_ptr().add(1).cast()),
            &["not aligned"],
        );
    }
    // Still alive and well.
    assert_eq!(fmu.run(0.0, 0.1, 1, |_| 1.0), vec![2.5]);

    // NULL callbacks, NULL logger, NULL resource location: fine.
    let name = c"quiet";
    let guid = CString::new(guid()).unwrap();
    let c =
        unsafe { fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), null(), null(), FALSE, TRUE) };
    assert!(!c.is_null());
    assert_eq!(unsafe { fmi2DoStep(c, 0.0, 1.0, FALSE) }, Status::Error);
    unsafe { fmi2FreeInstance(c) };
    let mut callbacks = host.callbacks();
    callbacks.logger = None;
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            1,
            guid.as_ptr(),
            null(),
            &callbacks,
            FALSE,
            TRUE,
        )
    };
    assert!(!c.is_null());
    assert_eq!(unsafe { fmi2DoStep(c, 0.0, 1.0, FALSE) }, Status::Error);
    unsafe { fmi2FreeInstance(c) };
    // NULL instance name or GUID: refused.
    assert!(
        unsafe {
            fmi2Instantiate(
                null(),
                1,
                guid.as_ptr(),
                null(),
                &host.callbacks(),
                FALSE,
                TRUE,
            )
        }
        .is_null()
    );
    host.assert_logged(Status::Error, &["instanceName is NULL"]);
    assert!(
        unsafe {
            fmi2Instantiate(
                name.as_ptr(),
                1,
                null(),
                null(),
                &host.callbacks(),
                FALSE,
                TRUE,
            )
        }
        .is_null()
    );
    host.assert_logged(Status::Error, &["fmuGUID is NULL"]);
}

#[test]
fn instantiate_refuses_a_foreign_guid_and_model_exchange() {
    let host = Host::new();
    assert!(
        host.instantiate_with(
            "wrong",
            1,
            "{00000000-0000-0000-0000-000000000000}",
            None,
            false
        )
        .is_none()
    );
    host.assert_logged(
        Status::Error,
        &["fmi2Instantiate", "GUID mismatch", &guid()],
    );
    assert!(
        host.instantiate_with("me", 0, &guid(), None, false)
            .is_none()
    );
    host.assert_logged(
        Status::Error,
        &["fmi2Instantiate", "fmuType 0", "Co-Simulation"],
    );
    // A resource location that is not a file: URI is ignored with a warning (shown when logging).
    let fmu = host
        .instantiate_with(
            "http",
            1,
            &guid(),
            Some("http://example.org/resources"),
            true,
        )
        .unwrap();
    host.assert_logged(Status::Warning, &["fmuResourceLocation", "not a file: URI"]);
    fmu.initialize();
    assert_eq!(fmu.string(RESOURCE_DIR), "");
}

#[test]
fn logger_gets_instance_name_category_and_percent_s() {
    let host = Host::new();
    let fmu = host.initialized("my instance");
    let entries = host.take();
    assert!(
        entries.iter().any(|e| e.category == "logEvents"
            && e.message.contains("InitializationMode -> StepComplete"))
    );

    // A '%' in a message reaches the host verbatim, as the argument of "%s".
    let unknown = [c"100%s %n".as_ptr()];
    assert_eq!(
        unsafe { fmi2SetDebugLogging(fmu.c, TRUE, 1, unknown.as_ptr()) },
        Status::Error
    );
    let entries = host.take();
    let error = entries.iter().find(|e| e.status == Status::Error).unwrap();
    assert_eq!(
        (
            error.instance.as_str(),
            error.category.as_str(),
            error.format.as_str()
        ),
        ("my instance", "logStatusError", "%s")
    );
    assert!(
        error.message.contains("unknown log category '100%s %n'")
            && error.message.contains("logAll"),
        "{error:?}"
    );
    assert!(
        entries
            .iter()
            .all(|e| e.format == "%s" && e.instance == "my instance")
    );

    // All categories off: only errors get through. Then events only.
    assert_eq!(
        unsafe { fmi2SetDebugLogging(fmu.c, FALSE, 0, null()) },
        Status::Ok
    );
    assert_eq!(fmu.terminate(), Status::Ok);
    assert!(host.take().is_empty());
    host.assert_error(fmu.terminate(), &["fmi2Terminate"]);
    let categories = [c"logEvents".as_ptr()];
    assert_eq!(
        unsafe { fmi2SetDebugLogging(fmu.c, TRUE, 1, categories.as_ptr()) },
        Status::Ok
    );
    assert_eq!(fmu.reset(), Status::Ok);
    assert!(
        host.take()
            .iter()
            .any(|e| e.category == "logEvents" && e.message.contains("fmi2Reset"))
    );
    // logAll switches every category.
    let all = [c"logAll".as_ptr()];
    assert_eq!(
        unsafe { fmi2SetDebugLogging(fmu.c, FALSE, 1, all.as_ptr()) },
        Status::Ok
    );
    fmu.initialize();
    assert!(host.take().is_empty());
}

#[test]
fn a_warning_from_the_model_makes_the_call_return_warning() {
    let host = Host::new();
    let fmu = host.instantiate("warning");
    assert_eq!(fmu.set_real(B, 500.0), Status::Ok);
    assert_eq!(fmu.enter(), Status::Ok);
    assert_eq!(fmu.exit(), Status::Warning);
    host.assert_logged(
        Status::Warning,
        &["b = 500 is unusually large (100% sure?)"],
    );
    assert_eq!(fmu.step(0.0, 0.1), Status::Ok);
}

#[test]
fn communication_points_are_compared_with_a_relative_tolerance() {
    let host = Host::new();
    let fmu = host.instantiate("time");
    assert_eq!(fmu.setup(0.0, Some(2.0)), Status::Ok);
    assert_eq!(fmu.enter(), Status::Ok);
    assert_eq!(fmu.exit(), Status::Ok);
    // A master that adds 0.1 ten times sends 0.9999999999999999 where the instance is at 1.
    let t = (0..10).fold(0.0, |t, _| t + 0.1);
    assert_eq!(t, 0.9999999999999999);
    assert_eq!(fmu.step(0.0, 0.5), Status::Ok);
    assert_eq!(fmu.step(0.5, 0.5), Status::Ok);
    assert_eq!(fmu.step(t, 0.1), Status::Ok);
    // The master's point is the new base: 0.9999999999999999 + 0.1 = 1.0999999999999999, and 1.1 is fine too.
    assert_eq!(fmu.step(1.1, 0.1), Status::Ok);
    // A clearly wrong point, and bad step sizes, are rejected and change nothing.
    host.assert_error(
        fmu.step(1.5, 0.1),
        &["fmi2DoStep", "currentCommunicationPoint 1.5", "1.2"],
    );
    assert_eq!(fmu.step(1.2 + 1e-6, 0.1), Status::Error);
    assert_eq!(fmu.step(1.2 - 1e-6, 0.1), Status::Error);
    for h in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert_eq!(fmu.step(1.2, h), Status::Error, "h = {h}");
        host.assert_logged(Status::Error, &["communicationStepSize"]);
    }
    assert_eq!(fmu.step(f64::NAN, 0.1), Status::Error);
    // Beyond the stop time.
    host.assert_error(fmu.step(1.2, 1.0), &["stopTime 2"]);
    assert_eq!(fmu.integer(STEPS), 4);
    assert_eq!(fmu.step(1.2, 0.8), Status::Ok);
    let mut last = 0.0;
    assert_eq!(
        unsafe { fmi2GetRealStatus(fmu.c, status_kind::LAST_SUCCESSFUL_TIME, &mut last) },
        Status::Ok
    );
    assert!((last - 2.0).abs() < 1e-12);
}

#[test]
fn fmu_state_round_trip_reproduces_the_trajectory_bit_for_bit() {
    let host = Host::new();
    let fmu = host.instantiate("state");
    assert_eq!(fmu.set_real(A, 0.3), Status::Ok);
    fmu.initialize();
    let u = |k: usize| (k as f64 * 0.7).sin();
    fmu.run(0.0, 0.1, 3, u);
    let state = fmu.get_state();
    let original = fmu.run(0.3, 0.1, 5, |k| u(k + 3));
    assert_eq!(fmu.terminate(), Status::Ok);

    assert_eq!(unsafe { fmi2SetFMUstate(fmu.c, state) }, Status::Ok);
    assert_eq!(fmu.integer(STEPS), 3);
    let again = fmu.run(0.3, 0.1, 5, |k| u(k + 3));
    assert_eq!(
        original.iter().map(|y| y.to_bits()).collect::<Vec<_>>(),
        again.iter().map(|y| y.to_bits()).collect::<Vec<_>>()
    );

    // GetFMUstate with a non-NULL pointer overwrites that state in place.
    let mut reused = state;
    assert_eq!(unsafe { fmi2GetFMUstate(fmu.c, &mut reused) }, Status::Ok);
    assert_eq!(reused, state);
    assert_eq!(fmu.step(0.8, 0.1), Status::Ok);
    assert_eq!(unsafe { fmi2SetFMUstate(fmu.c, state) }, Status::Ok);
    assert_eq!(fmu.integer(STEPS), 8);

    // A restored state includes the layer's state machine: back to Terminated and out again.
    assert_eq!(fmu.terminate(), Status::Ok);
    let terminated = fmu.get_state();
    assert_eq!(fmu.reset(), Status::Ok);
    assert_eq!(unsafe { fmi2SetFMUstate(fmu.c, terminated) }, Status::Ok);
    host.assert_error(fmu.step(0.8, 0.1), &["fmi2DoStep", "state Terminated"]);
    assert_eq!(unsafe { fmi2SetFMUstate(fmu.c, state) }, Status::Ok);
    assert_eq!(fmu.step(0.8, 0.1), Status::Ok);
    fmu.free_state(state);
    fmu.free_state(terminated);
    // Something that is not an FMU state is rejected.
    let mut not_a_state = [0u64; 8];
    host.assert_error(
        unsafe { fmi2SetFMUstate(fmu.c, not_a_state.as_mut_ptr().cast()) },
        &["fmi2SetFMUstate", "not one of this FMU's"],
    );
}

#[test]
fn serialized_state_restores_another_instance_and_bad_buffers_are_rejected() {
    let host = Host::new();
    let first = host.instantiate("first");
    assert_eq!(first.set_real(A, -0.4), Status::Ok);
    assert_eq!(first.set_string(LABEL, "serialized"), Status::Ok);
    first.initialize();
    first.run(0.0, 0.25, 4, |k| k as f64);
    let state = first.get_state();
    let bytes = first.serialize(state);
    let original = first.run(1.0, 0.25, 4, |k| 1.0 / (k as f64 + 1.0));

    let second = host.instantiate("second");
    let (status, restored) = second.deserialize(&bytes);
    assert_eq!(status, Status::Ok);
    assert_eq!(unsafe { fmi2SetFMUstate(second.c, restored) }, Status::Ok);
    assert_eq!(second.string(LABEL), "serialized");
    assert_eq!(second.real(A), -0.4);
    let again = second.run(1.0, 0.25, 4, |k| 1.0 / (k as f64 + 1.0));
    assert_eq!(
        original.iter().map(|y| y.to_bits()).collect::<Vec<_>>(),
        again.iter().map(|y| y.to_bits()).collect::<Vec<_>>()
    );
    // Serializing the deserialized state gives the same bytes.
    assert_eq!(second.serialize(restored), bytes);
    host.assert_no_problem();

    // Truncated at every length, foreign bytes, another model, trailing garbage, corrupt fields.
    for cut in [0, 1, 10, bytes.len() / 2, bytes.len() - 1] {
        let (status, state) = second.deserialize(&bytes[..cut]);
        assert_eq!((status, state), (Status::Error, null_mut()), "cut at {cut}");
    }
    host.assert_logged(Status::Error, &["fmi2DeSerializeFMUstate", "truncated"]);
    host.assert_error(
        second
            .deserialize(b"<xml>not a state at all, but long enough</xml>")
            .0,
        &["not a serialized FMU state"],
    );
    let mut foreign = bytes.clone();
    let id_at = bytes.windows(5).position(|w| w == b"dummy").unwrap();
    foreign[id_at..id_at + 5].copy_from_slice(b"other");
    host.assert_error(second.deserialize(&foreign).0, &["belongs to FMU 'other'"]);
    let mut longer = bytes.clone();
    longer.push(0);
    host.assert_error(second.deserialize(&longer).0, &["1 bytes left over"]);
    let mut other_guid = bytes.clone();
    let guid_at = bytes
        .windows(guid().len())
        .position(|w| w == guid().as_bytes())
        .unwrap();
    other_guid[guid_at + 1] ^= 1;
    host.assert_error(second.deserialize(&other_guid).0, &["another build"]);

    // A buffer that is too small.
    let mut small = vec![0u8; bytes.len() - 1];
    host.assert_error(
        unsafe { fmi2SerializeFMUstate(first.c, state, small.as_mut_ptr().cast(), small.len()) },
        &["fmi2SerializeFMUstate", "fmi2SerializedFMUstateSize"],
    );
    first.free_state(state);
    second.free_state(restored);
}

#[test]
fn two_instances_are_independent() {
    let host = Host::new();
    let one = host.instantiate("one");
    let two = host.instantiate("two");
    assert_eq!(one.set_real(A, 0.5), Status::Ok);
    assert_eq!(two.set_real(A, -0.5), Status::Ok);
    one.initialize();
    two.initialize();
    let mut ys = (vec![], vec![]);
    for k in 0..4 {
        assert_eq!(one.set_real(U, 1.0), Status::Ok);
        assert_eq!(two.set_real(U, -1.0), Status::Ok);
        assert_eq!(two.step(k as f64, 1.0), Status::Ok);
        assert_eq!(one.step(k as f64, 1.0), Status::Ok);
        ys.0.push(one.real(Y));
        ys.1.push(two.real(Y));
    }
    // one: y = 0.5 y + 2;  two: y = -0.5 y - 2 (both from y0 = 1).
    assert_eq!(ys.0, vec![2.5, 3.25, 3.625, 3.8125]);
    assert_eq!(ys.1, vec![-2.5, -0.75, -1.625, -1.1875]);
    let entries = host.take();
    assert!(
        entries.iter().any(|e| e.instance == "one") && entries.iter().any(|e| e.instance == "two")
    );
}

#[test]
fn instances_run_concurrently_on_different_threads() {
    struct SendPointer(Component);
    // SAFETY: each instance is used by one thread at a time, as FMI allows.
    unsafe impl Send for SendPointer {}
    let host = Host::new();
    let fmus: Vec<Fmu> = (0..4)
        .map(|i| host.instantiate(&format!("thread {i}")))
        .collect();
    let results: Vec<Vec<f64>> = std::thread::scope(|scope| {
        let handles: Vec<_> = fmus
            .iter()
            .enumerate()
            .map(|(i, fmu)| {
                let c = SendPointer(fmu.c);
                scope.spawn(move || {
                    let c = c; // the whole wrapper, not just its (non-Send) field
                    let fmu = Fmu { c: c.0 };
                    fmu.initialize();
                    let ys = fmu.run(0.0, 0.01, 200, |k| (i * k) as f64 * 1e-3);
                    std::mem::forget(fmu); // freed by the owner
                    ys
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (i, ys) in results.iter().enumerate() {
        let mut y = 1.0;
        let expected: Vec<f64> = (0..200)
            .map(|k| {
                y = 0.5 * y + 2.0 * ((i * k) as f64 * 1e-3);
                y
            })
            .collect();
        assert_eq!(ys, &expected, "instance {i}");
    }
}

#[test]
fn a_discarded_step_ends_the_run_and_a_failed_step_goes_to_step_failed() {
    let host = Host::new();
    let fmu = host.initialized("faults");
    assert_eq!(fmu.run(0.0, 0.5, 2, |_| 1.0), vec![2.5, 3.25]);
    let before = fmu.get_state();
    assert_eq!(fmu.set_integer(FAULT, FAULT_DISCARD), Status::Ok);
    assert_eq!(fmu.step(1.0, 0.5), Status::Discard);
    host.assert_logged(Status::Discard, &["fmi2DoStep", "fault = discard"]);
    let (mut terminated, mut last) = (FALSE, 0.0);
    assert_eq!(
        unsafe { fmi2GetBooleanStatus(fmu.c, status_kind::TERMINATED, &mut terminated) },
        Status::Ok
    );
    assert_eq!(
        unsafe { fmi2GetRealStatus(fmu.c, status_kind::LAST_SUCCESSFUL_TIME, &mut last) },
        Status::Ok
    );
    assert_eq!((terminated, last), (TRUE, 1.0));
    assert_eq!(fmu.real(Y), 3.25);
    host.assert_error(fmu.step(1.0, 0.5), &["fmi2DoStep", "state StepFailed"]);
    // Other status kinds are errors, not answers.
    let mut status = Status::Ok;
    host.assert_error(
        unsafe { fmi2GetStatus(fmu.c, status_kind::DO_STEP_STATUS, &mut status) },
        &["fmi2GetStatus", "fmi2DoStepStatus"],
    );
    host.assert_error(
        unsafe { fmi2GetRealStatus(fmu.c, status_kind::TERMINATED, &mut last) },
        &["fmi2Terminated is not a Real status"],
    );

    // Go back and fail for real this time.
    assert_eq!(unsafe { fmi2SetFMUstate(fmu.c, before) }, Status::Ok);
    assert_eq!(fmu.set_integer(FAULT, FAULT_ERROR), Status::Ok);
    host.assert_error(
        fmu.step(1.0, 0.5),
        &["fmi2DoStep", "fault = error", "StepFailed"],
    );
    assert_eq!(
        unsafe { fmi2GetBooleanStatus(fmu.c, status_kind::TERMINATED, &mut terminated) },
        Status::Ok
    );
    assert_eq!(terminated, FALSE);
    assert_eq!(fmu.set_real(U, 0.0), Status::Error);
    assert_eq!(fmu.terminate(), Status::Ok);
    fmu.free_state(before);
}

#[test]
fn a_failing_exit_initialization_leaves_an_instance_that_can_be_reset() {
    let host = Host::new();
    let fmu = host.instantiate("exit");
    assert_eq!(fmu.set_string(LABEL, ""), Status::Ok);
    assert_eq!(fmu.enter(), Status::Ok);
    host.assert_error(
        fmu.exit(),
        &[
            "fmi2ExitInitializationMode",
            "label must not be empty",
            "fmi2Reset",
        ],
    );
    host.assert_error(fmu.get_real(Y).0, &["fmi2GetReal", "state Error"]);
    assert_eq!(fmu.step(0.0, 0.1), Status::Error);
    assert_eq!(fmu.reset(), Status::Ok);
    fmu.initialize();
    assert_eq!(fmu.string(LABEL), "dummy");
    assert_eq!(fmu.run(0.0, 0.1, 1, |_| 1.0), vec![2.5]);
}

#[test]
fn a_panicking_model_returns_fatal_and_stays_fatal() {
    let host = Host::new();
    let fmu = host.initialized("panic");
    assert_eq!(fmu.set_integer(FAULT, FAULT_PANIC), Status::Ok);
    assert_eq!(fmu.step(0.0, 0.1), Status::Fatal);
    host.assert_logged(Status::Fatal, &["fmi2DoStep", "panicked", "fault = panic"]);
    let expect_error = |function: &str, status: Status| {
        host.assert_error(status, &[function, "state Fatal", "free the instance"]);
    };
    expect_error("fmi2GetReal", fmu.get_real(Y).0);
    expect_error("fmi2Reset", fmu.reset());
    expect_error("fmi2Terminate", fmu.terminate());
    expect_error("fmi2GetFMUstate", unsafe {
        fmi2GetFMUstate(fmu.c, &mut null_mut())
    });
    // The other instances of the process are unaffected.
    let other = host.initialized("after panic");
    assert_eq!(other.run(0.0, 0.1, 1, |_| 1.0), vec![2.5]);
}

#[test]
fn unsupported_capabilities_log_and_return_error() {
    let host = Host::new();
    let fmu = host.initialized("unsupported");
    let (vr, order, mut value) = (Y, 1, 0.0);
    unsafe {
        host.assert_error(
            fmi2GetDirectionalDerivative(fmu.c, &vr, 1, &U, 1, &1.0, &mut value),
            &["fmi2GetDirectionalDerivative", "not supported"],
        );
        host.assert_error(
            fmi2SetRealInputDerivatives(fmu.c, &U, 1, &order, &1.0),
            &["fmi2SetRealInputDerivatives", "not supported"],
        );
        host.assert_error(
            fmi2GetRealOutputDerivatives(fmu.c, &vr, 1, &order, &mut value),
            &["fmi2GetRealOutputDerivatives", "not supported"],
        );
        host.assert_error(fmi2CancelStep(fmu.c), &["fmi2CancelStep", "synchronously"]);
        let mut integer = 0;
        assert_eq!(
            fmi2GetIntegerStatus(fmu.c, status_kind::DO_STEP_STATUS, &mut integer),
            Status::Error
        );
        let mut string: FmiString = null();
        host.assert_error(
            fmi2GetStringStatus(fmu.c, status_kind::PENDING_STATUS, &mut string),
            &["fmi2GetStringStatus", "fmi2PendingStatus"],
        );
        assert_eq!(CStr::from_ptr(fmi2GetVersion()), c"2.0");
        assert_eq!(CStr::from_ptr(fmi2GetTypesPlatform()), c"default");
    }
    // Still usable.
    assert_eq!(fmu.run(0.0, 0.1, 1, |_| 1.0), vec![2.5]);
}

// ---------------------------------------------------------------------------------------------
// The model description

type Attributes = Vec<(String, String)>;

/// Parsed essentials of a modelDescription.xml.
#[derive(Debug, Default)]
struct Parsed {
    root: Attributes,
    /// Direct children of fmiModelDescription, in order.
    sections: Vec<String>,
    /// (attributes of ScalarVariable, name of its typed child, that child's attributes)
    variables: Vec<(Attributes, String, Attributes)>,
    outputs: Vec<Attributes>,
    initial_unknowns: Vec<String>,
    units: Vec<String>,
    log_categories: Vec<String>,
}

fn attribute<'a>(attributes: &'a [(String, String)], key: &str) -> Option<&'a str> {
    attributes
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

fn parse(xml: &str) -> Parsed {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut path: Vec<String> = Vec::new();
    let mut parsed = Parsed::default();
    loop {
        let event = reader.read_event().expect("well-formed XML");
        let (start, empty) = match &event {
            Event::Start(e) => (Some(e.clone()), false),
            Event::Empty(e) => (Some(e.clone()), true),
            Event::End(_) => {
                path.pop();
                (None, false)
            }
            Event::Eof => break,
            _ => (None, false),
        };
        let Some(e) = start else { continue };
        let name = e.name().as_ref().to_owned();
        let attributes: Vec<(String, String)> = e
            .attributes()
            .map(|a| {
                let a = a.unwrap();
                (
                    a.key.as_ref().to_owned(),
                    a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                        .unwrap()
                        .into_owned(),
                )
            })
            .collect();
        let parent = path.last().map(String::as_str);
        match (parent, name.as_str()) {
            (None, "fmiModelDescription") => parsed.root = attributes.clone(),
            (Some("fmiModelDescription"), section) => parsed.sections.push(section.to_owned()),
            (Some("ModelVariables"), "ScalarVariable") => {
                parsed
                    .variables
                    .push((attributes.clone(), String::new(), vec![]))
            }
            (Some("ScalarVariable"), typed) => {
                let last = parsed.variables.last_mut().unwrap();
                last.1 = typed.to_owned();
                last.2 = attributes.clone();
            }
            (Some("Outputs"), "Unknown") => parsed.outputs.push(attributes.clone()),
            (Some("InitialUnknowns"), "Unknown") => parsed
                .initial_unknowns
                .push(attribute(&attributes, "index").unwrap().to_owned()),
            (Some("UnitDefinitions"), "Unit") => parsed
                .units
                .push(attribute(&attributes, "name").unwrap().to_owned()),
            (Some("LogCategories"), "Category") => parsed
                .log_categories
                .push(attribute(&attributes, "name").unwrap().to_owned()),
            _ => {}
        }
        if !empty {
            path.push(name);
        }
    }
    parsed
}

#[test]
fn model_description_is_well_formed_and_numbered_from_the_table() {
    let xml = marths_fmi2::model_description::<Dummy>().unwrap();
    let md = parse(&xml);
    assert_eq!(attribute(&md.root, "fmiVersion"), Some("2.0"));
    assert_eq!(attribute(&md.root, "guid"), Some(guid().as_str()));
    assert_eq!(attribute(&md.root, "numberOfEventIndicators"), Some("0"));
    assert_eq!(
        md.sections,
        [
            "CoSimulation",
            "UnitDefinitions",
            "TypeDefinitions",
            "LogCategories",
            "DefaultExperiment",
            "ModelVariables",
            "ModelStructure"
        ]
    );
    assert!(
        xml.contains(r#"modelIdentifier="dummy""#)
            && xml.contains(r#"canGetAndSetFMUstate="true""#)
    );
    assert_eq!(md.units, ["mm"]);
    assert!(xml.contains(r#"<BaseUnit m="1" factor="0.001"/>"#), "{xml}");
    assert!(
        md.log_categories.contains(&"logStatusError".to_owned())
            && md.log_categories.contains(&"logAll".to_owned())
    );

    // ModelVariables in table order, so index i + 1 is VARIABLES[i].
    let variables = Dummy::table().variables();
    assert_eq!(md.variables.len(), variables.len());
    for ((attributes, typed, typed_attributes), v) in md.variables.iter().zip(variables) {
        assert_eq!(attribute(attributes, "name"), Some(v.name));
        assert_eq!(
            attribute(attributes, "valueReference"),
            Some(v.value_reference.to_string().as_str())
        );
        let start = attribute(typed_attributes, "start");
        match v.causality {
            marths_fmi2::Causality::Input => {
                assert_eq!(attribute(attributes, "initial"), None, "{}", v.name);
                assert!(start.is_some(), "{}", v.name);
            }
            marths_fmi2::Causality::Parameter => {
                assert_eq!(attribute(attributes, "initial"), Some("exact"));
                assert!(start.is_some(), "{}", v.name);
            }
            _ => {
                assert_eq!(
                    attribute(attributes, "initial"),
                    Some("calculated"),
                    "{}",
                    v.name
                );
                assert_eq!(start, None, "{}", v.name);
            }
        }
        if v.name == "fault" {
            assert_eq!(
                (typed.as_str(), attribute(typed_attributes, "declaredType")),
                ("Enumeration", Some("Fault"))
            );
        }
    }
    let (a, _, a_real) = &md.variables[0];
    assert_eq!(
        (
            attribute(a, "variability"),
            attribute(a_real, "start"),
            attribute(a_real, "min"),
            attribute(a_real, "max")
        ),
        (Some("tunable"), Some("0.5"), Some("-0.99"), Some("0.99"))
    );

    // Outputs y (8), w (9, depends on u = 6), steps (10), summary (11).
    let outputs: Vec<(Option<&str>, Option<&str>, Option<&str>)> = md
        .outputs
        .iter()
        .map(|o| {
            (
                attribute(o, "index"),
                attribute(o, "dependencies"),
                attribute(o, "dependenciesKind"),
            )
        })
        .collect();
    assert_eq!(
        outputs,
        [
            (Some("8"), Some(""), None),
            (Some("9"), Some("6"), Some("dependent")),
            (Some("10"), Some(""), None),
            (Some("11"), Some(""), None)
        ]
    );
    // Outputs with initial calculated, and the calculated parameter dc_gain (12).
    assert_eq!(md.initial_unknowns, ["8", "9", "10", "11", "12"]);
    assert!(xml.contains(r#"<Item name="panic" value="3" description="panic"/>"#));
    assert_eq!(
        marths_fmi2::model_description::<Dummy>().unwrap(),
        xml,
        "deterministic"
    );
}

/// The dummy model with one more variable: another table, so another GUID. Its code has two
/// bugs for `self_test` to find: it cannot compute the new variable, and it reads b back doubled
/// (neither its start value nor any other value it is set to).
#[derive(Clone)]
struct Extended(Dummy);

static EXTENDED_TABLE: LazyLock<Table<Extended, Outputs>> = LazyLock::new(|| {
    let mut t = dummy_table::<Extended>(|e| &e.0, |e| &mut e.0, |b| 2.0 * b);
    t.real_computed(
        Variable::output("y_mm2", Type::REAL.unit("mm2")).description("y squared"),
        |_| Err("no Real 13".into()),
    );
    t
});

impl Model for Extended {
    type Outputs = Outputs;
    fn table() -> &'static Table<Self, Outputs> {
        &EXTENDED_TABLE
    }
    fn instantiate(ctx: &Context) -> Result<Self, String> {
        Dummy::instantiate(ctx).map(Extended)
    }
    fn evaluate(&mut self) -> Result<Outputs, String> {
        self.0.evaluate()
    }
    fn sample_time(&self) -> SampleTime {
        self.0.sample_time()
    }
    fn exit_initialization_mode(&mut self, ctx: &Context) -> Result<(), String> {
        self.0.exit_initialization_mode(ctx)
    }
    fn do_step(&mut self, t: f64, h: f64, ctx: &Context) -> Result<(), StepError> {
        self.0.do_step(t, h, ctx)
    }
    fn serialize(&self, w: &mut StateWriter) {
        self.0.serialize(w)
    }
    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        self.0.deserialize(r)
    }
}

#[test]
fn the_guid_follows_the_table() {
    let dummy = guid();
    let extended = marths_fmi2::guid::<Extended>().unwrap();
    assert_ne!(dummy, extended);
    for g in [&dummy, &extended] {
        assert_eq!(g.len(), 38);
        assert!(g.starts_with('{') && g.ends_with('}'));
        assert_eq!(&g[15..16], "8", "UUID version 8: {g}");
    }
    let xml = marths_fmi2::model_description::<Extended>().unwrap();
    assert!(
        xml.contains(r#"<Unit name="mm2">"#) && xml.contains(r#"<BaseUnit m="2" factor="1e-6"/>"#),
        "{xml}"
    );
}

#[test]
fn self_test_passes_for_a_consistent_model_and_finds_the_bugs_of_another() {
    marths_fmi2::self_test::<Dummy>(Context::new("self-test", None)).unwrap();
    let problems = marths_fmi2::self_test::<Extended>(Context::new("self-test", None)).unwrap_err();
    let unreadable = problems
        .iter()
        .filter(|p| p.contains("reading 'y_mm2' (output, continuous) failed: 'y_mm2': no Real 13"))
        .count();
    assert_eq!(unreadable, 3, "{problems:#?}");
    assert!(
        problems
            .iter()
            .any(|p| p.contains("'b' (parameter, fixed) does not read back its start value")),
        "{problems:#?}"
    );
    assert!(
        problems.iter().any(
            |p| p.contains("'b' (parameter, fixed) does not read back the value it was set to")
        ),
        "{problems:#?}"
    );
    assert_eq!(problems.len(), 5, "{problems:#?}");
}

#[test]
fn invalid_tables_are_reported_with_every_problem() {
    let numbered = |vr: u32, v: Variable| Variable {
        value_reference: vr,
        ..v
    };
    let bad = [
        numbered(0, Variable::parameter("p", Type::REAL)), // no start
        numbered(1, Variable::output("o", Type::real(1.0))), // start on calculated
        numbered(
            2,
            Variable::input("i", Type::integer(0))
                .variability(marths_fmi2::Variability::Continuous),
        ),
        // name twice, bad unit, bad dependencies
        numbered(
            3,
            Variable::output("o", Type::REAL.unit("furlong")).depends_on(&["p", "nine"]),
        ),
        // value reference twice, start out of range
        numbered(
            3,
            Variable::parameter("q", Type::real(5.0).min(0.0).max(1.0)),
        ),
        numbered(
            4,
            Variable::input("j", Type::real(0.0)).initial(marths_fmi2::Initial::Exact),
        ),
    ];
    let error = marths_fmi2::validate_table(&dummy_info("bad-id"), &bad).unwrap_err();
    let expected = [
        "not a C identifier",
        "'p' (parameter, fixed) needs a start value",
        "'o' (output, continuous) has initial calculated and must not have a start value",
        "only Real variables can be continuous",
        "variable name 'o' is used twice",
        "unit 'furlong'",
        "depends on 'p' (parameter, fixed), which is not an input",
        "depends on 'nine', which is not a variable",
        "value reference 3 of 'q' is used twice",
        "start 5 is outside [min, max]",
        "'j' (input, continuous): initial exact is not allowed",
    ];
    for text in expected {
        assert!(
            error.problems.iter().any(|p| p.contains(text)),
            "{text:?} not in {:#?}",
            error.problems
        );
    }
    assert_eq!(
        error.problems.len(),
        expected.len(),
        "{:#?}",
        error.problems
    );
}

/// fmpy's XSD and model-structure validation, when the workspace's Python environment exists
/// (scripts/setup.sh makes it; in CI it must exist).
#[test]
fn fmpy_accepts_the_model_description() {
    let python = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    if !python.exists() {
        assert!(
            std::env::var_os("CI").is_none(),
            "{} is missing in CI",
            python.display()
        );
        eprintln!(
            "skipped: {} is missing (run scripts/setup.sh)",
            python.display()
        );
        return;
    }
    let dir = std::env::temp_dir().join(format!("marths-fmi2-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, xml) in [
        ("dummy", marths_fmi2::model_description::<Dummy>()),
        ("extended", marths_fmi2::model_description::<Extended>()),
    ] {
        let path = dir.join(format!("{name}.xml"));
        std::fs::write(&path, xml.unwrap()).unwrap();
        let output = std::process::Command::new(&python)
            .args([
                "-c",
                "import sys; from fmpy.model_description import read_model_description as r; \
                 md = r(sys.argv[1], validate=True, validate_variable_names=True, validate_model_structure=True); \
                 print(md.coSimulation.modelIdentifier, len(md.modelVariables), len(md.outputs))",
            ])
            .arg(&path)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(
            output.status.success(),
            "{name}: {stdout}{}",
            String::from_utf8_lossy(&output.stderr)
        );
        let expected = if name == "dummy" {
            "dummy 13 4"
        } else {
            "dummy 14 5"
        };
        assert_eq!(stdout.trim(), expected);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

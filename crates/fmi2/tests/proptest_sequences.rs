//! Property-based fuzzing of the export layer through its C ABI: proptest generates random call
//! sequences (setup, enter/exit initialisation, set/get of every type with known, unknown and
//! wrong-type value references and any values incl. NaN and infinities, NULL arrays, doStep with
//! random communication points and step sizes, reset, terminate, get/set/free/serialize/deserialize
//! FMU states incl. corrupted bytes, status queries, debug logging, unsupported functions, free and
//! re-instantiate) against a small model exported with `export_fmi2!` in this test binary.
//!
//! Properties, checked after every call:
//! - nothing panics through the C boundary and nothing aborts (the test process survives);
//! - every status is one of the FMI codes, and it is exactly the one that a reference state machine
//!   written here from the FMI 2.0 rules predicts (so a valid call in the right state succeeds, e.g.
//!   a doStep at the instance's time after a successful exitInitializationMode, and a call in the
//!   wrong state or with a bad argument is an error that changes nothing);
//! - values read back are the ones the reference model predicts, bit for bit;
//! - every fmi2Error, fmi2Discard or fmi2Fatal comes with a message through the logger, with the
//!   format "%s" and the instance's name;
//!
//! and after every sequence: fmi2Reset (or a new instance after fmi2Fatal) and a valid run give the
//! same numbers as a fresh instance, bit for bit: an error never corrupts a later valid sequence.
//!
//! `PROPTEST_CASES` sets the number of sequences (default 256, a few seconds); see
//! docs/reliability.md for the long run. The logger trick (a non-variadic 6-argument function as
//! the variadic logger) is explained in common/mod.rs.

// This harness is an FMU importer: it calls the exported C functions directly, each with a
// component it instantiated and buffers of the stated lengths, as the FMI 2.0 standard requires.
// A `// SAFETY:` line on each of those calls would repeat this sentence.
#![allow(clippy::undocumented_unsafe_blocks)]

mod common;

use std::ffi::{CString, c_void};
use std::ptr::{null, null_mut};
use std::sync::{LazyLock, Mutex, Once};

use common::{FAULT_DISCARD, FAULT_ERROR, FAULT_NONE, FAULT_PANIC, FirstOrder, Log, Outputs, text};
use marths_fmi2::ffi::{Component, FALSE, FmiString, FmuStatePointer, Status, TRUE};
use marths_fmi2::{
    Context, Model, SampleTime, StateReader, StateWriter, StepError, Table, Type, Variable, store,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

// ---------------------------------------------------------------------------------------------
// The model: common/mod.rs's first-order system with an Integer input gain, y_0 = 1:
// y_{k+1} = a y_k + gain u_k (held while `hold`); `fault` makes the next step discard, fail or
// panic; exitInitializationMode fails for an empty label.

common::value_references! { A LABEL FAULT U HOLD Y STEPS GAIN W }
const VRS: [u32; 9] = [A, LABEL, FAULT, U, HOLD, Y, STEPS, GAIN, W];
const UNKNOWN_VRS: [u32; 3] = [9, 4711, u32::MAX];

const A_MIN: f64 = -0.9;
const A_MAX: f64 = 0.9;
const GAIN_MIN: i32 = -5;
const GAIN_MAX: i32 = 5;
const START_A: f64 = 0.5;
const START_LABEL: &str = "fuzz";
const START_GAIN: i32 = 1;
const Y0: f64 = 1.0;

static TABLE: LazyLock<Table<Fuzz, Outputs>> = LazyLock::new(|| {
    let info = common::model_info("fuzz", "first-order system for fuzzing the FMI layer", None);
    let mut t = Table::<Fuzz, Outputs>::new(info);
    t.real(
        Variable::parameter("a", Type::real(START_A).min(A_MIN).max(A_MAX)).tunable(),
        |m| m.a,
        |m, x| store(&mut m.a, x),
    );
    common::declare_label_fault_and_inputs(&mut t, START_LABEL, None, |m| m, |m| m);
    t.output(Variable::output("y", Type::REAL).depends_on(&[]), |o| o.y)
        .integer_computed(
            Variable::output("steps", Type::INTEGER).depends_on(&[]),
            |m| Ok(m.steps),
        )
        .integer(
            Variable::parameter(
                "gain",
                Type::Integer {
                    start: Some(START_GAIN),
                    min: Some(GAIN_MIN),
                    max: Some(GAIN_MAX),
                },
            ),
            |m| m.gain,
            |m, x| store(&mut m.gain, x),
        )
        .output(Variable::output("w", Type::REAL).depends_on(&["u"]), |o| {
            o.w
        });
    t
});

/// The values of the model; also the reference model's copy of them.
type Fuzz = FirstOrder<i32>;

impl Fuzz {
    /// The values after instantiation (start values set by the layer).
    fn start() -> Fuzz {
        Fuzz {
            a: START_A,
            gain: START_GAIN,
            label: START_LABEL.into(),
            fault: FAULT_NONE,
            u: 0.0,
            hold: false,
            y: Y0,
            steps: 0,
        }
    }
}

impl Model for Fuzz {
    type Outputs = Outputs;

    fn table() -> &'static Table<Self, Outputs> {
        &TABLE
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        // Not the start values: the layer sets those.
        Ok(Fuzz {
            a: f64::NAN,
            gain: 99,
            label: String::new(),
            fault: -1,
            u: f64::NAN,
            hold: true,
            y: Y0,
            steps: 0,
        })
    }

    fn evaluate(&mut self) -> Result<Outputs, String> {
        Ok(self.outputs())
    }

    fn sample_time(&self) -> SampleTime {
        common::SAMPLE_TIME
    }

    fn exit_initialization_mode(&mut self, _ctx: &Context) -> Result<(), String> {
        self.check_label()
    }

    fn do_step(&mut self, _t: f64, _h: f64, _ctx: &Context) -> Result<(), StepError> {
        FirstOrder::do_step(self)
    }

    fn serialize(&self, w: &mut StateWriter) {
        FirstOrder::serialize(self, w)
    }

    fn deserialize(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        FirstOrder::deserialize(self, r)
    }
}

marths_fmi2::export_fmi2!(Fuzz);

// ---------------------------------------------------------------------------------------------
// The host: instances logging into common/mod.rs's logger

fn instantiate(log: &Log, name: &str) -> Component {
    let guid = marths_fmi2::guid::<Fuzz>().unwrap();
    let c = common::instantiate(log, name, 1, &guid, None, false);
    assert!(!c.is_null(), "fmi2Instantiate failed");
    c
}

/// Panics of the model (fault = panic) are expected: keep them out of the test output.
fn quiet_model_panics() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let expected = info
                .payload()
                .downcast_ref::<&str>()
                .is_some_and(|m| m.contains("fault = panic"));
            if !expected {
                default(info);
            }
        }));
    });
}

// ---------------------------------------------------------------------------------------------
// The reference state machine (FMI 2.0 section 4.2.4, as the crate docs of marths-fmi2 specify it)

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum St {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
    Fatal,
}
use St::*;

const TIME_TOLERANCE: f64 = 1e-9;

#[derive(Clone, Debug, PartialEq)]
struct Shadow {
    state: St,
    time: f64,
    start: f64,
    stop: Option<f64>,
    discarded: bool,
    m: Fuzz,
    /// False after a corrupted FMU state was accepted: statuses and values are then not predicted
    /// (only that they are FMI codes and that nothing crashes) until the next reset.
    known: bool,
}

impl Shadow {
    fn fresh() -> Shadow {
        Shadow {
            state: Instantiated,
            time: 0.0,
            start: 0.0,
            stop: None,
            discarded: false,
            m: Fuzz::start(),
            known: true,
        }
    }
    fn alive(&self) -> bool {
        self.state != Fatal
    }
    fn readable(&self) -> bool {
        matches!(
            self.state,
            InitializationMode | StepComplete | StepFailed | Terminated
        )
    }
    fn writable(&self) -> bool {
        matches!(self.state, Instantiated | InitializationMode | StepComplete)
    }
    fn stepped(&self) -> bool {
        matches!(self.state, StepComplete | StepFailed | Terminated)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Real,
    Integer,
    Boolean,
    String,
}

fn kind_of(vr: u32) -> Option<Kind> {
    match vr {
        A | U | Y | W => Some(Kind::Real),
        FAULT | STEPS | GAIN => Some(Kind::Integer),
        HOLD => Some(Kind::Boolean),
        LABEL => Some(Kind::String),
        _ => None,
    }
}

/// Whether `vr` (of `kind`) may be set in `state` (check_settable of the layer).
fn settable(vr: u32, kind: Kind, state: St) -> bool {
    if kind_of(vr) != Some(kind) {
        return false;
    }
    match vr {
        U | HOLD => true,
        Y | W | STEPS => false,
        // tunable parameters
        A | FAULT => true,
        // fixed parameters: before the end of initialisation only
        LABEL | GAIN => matches!(state, Instantiated | InitializationMode),
        _ => false,
    }
}

/// A value an fmi2Set* call passes, as the reference model takes it.
#[derive(Clone, Debug)]
enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl Value {
    fn kind(&self) -> Kind {
        match self {
            Value::Real(_) => Kind::Real,
            Value::Integer(_) => Kind::Integer,
            Value::Boolean(_) => Kind::Boolean,
            Value::String(_) => Kind::String,
        }
    }
}

impl Fuzz {
    /// Sets `vr` to `value` if the variable takes that value (its type, and its range: a Real must
    /// be finite), the state aside; says whether it did.
    fn set(&mut self, vr: u32, value: Value) -> bool {
        match (vr, value) {
            (A, Value::Real(x)) if (A_MIN..=A_MAX).contains(&x) => self.a = x,
            (U, Value::Real(x)) if x.is_finite() => self.u = x,
            (FAULT, Value::Integer(x)) if (FAULT_NONE..=FAULT_PANIC).contains(&x) => self.fault = x,
            (GAIN, Value::Integer(x)) if (GAIN_MIN..=GAIN_MAX).contains(&x) => self.gain = x,
            (HOLD, Value::Boolean(b)) => self.hold = b,
            (LABEL, Value::String(text)) => self.label = text,
            _ => return false,
        }
        true
    }
}

/// One of the fmi2Set* functions, for values of C type `C`.
type Setter<C> = unsafe extern "C" fn(Component, *const u32, usize, *const C) -> Status;

/// `set` of `pairs` (value reference, value) on `c`, each value passed as `to_c` makes it.
///
/// # Safety
/// As for `set` itself: `c` is NULL or an instance of this binary's model (or a pointer the layer
/// must reject).
unsafe fn call_set<T, C>(
    set: Setter<C>,
    c: Component,
    pairs: &[(u32, T)],
    to_c: impl Fn(&T) -> C,
) -> Status {
    let (vrs, values): (Vec<u32>, Vec<C>) = pairs.iter().map(|(vr, x)| (*vr, to_c(x))).unzip();
    unsafe { set(c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
}

// ---------------------------------------------------------------------------------------------
// Operations

#[derive(Clone, Debug)]
enum TimeSel {
    Now,
    NowUlps(i32),
    Abs(f64),
}

#[derive(Clone, Debug)]
enum NullKind {
    /// nvr = 0, both arrays NULL.
    Empty,
    /// nvr = 2, vr NULL.
    NullVr,
    /// nvr = 2, value NULL.
    NullValue,
}

#[derive(Clone, Debug)]
enum Op {
    Setup {
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    },
    Enter,
    Exit,
    Terminate,
    Reset,
    SetReal(Vec<(u32, f64)>),
    SetInteger(Vec<(u32, i32)>),
    SetBoolean(Vec<(u32, bool)>),
    SetString(Vec<(u32, String)>),
    GetReal(Vec<u32>),
    GetInteger(Vec<u32>),
    GetBoolean(Vec<u32>),
    GetString(Vec<u32>),
    Null {
        kind: Kind,
        set: bool,
        how: NullKind,
    },
    DoStep {
        t: TimeSel,
        h: f64,
    },
    GetState,
    SetState(usize),
    FreeState(usize),
    Serialize(usize),
    Deserialize {
        index: usize,
        corrupt: Option<(usize, u8)>,
        truncate: Option<usize>,
        extra: bool,
    },
    RealStatus(i32),
    BooleanStatus(i32),
    DebugLogging(bool, Vec<&'static str>),
    Unsupported(u8),
    Reinstantiate,
    /// Setup (start 0), enter and exit, each checked as above: gets sequences past initialisation.
    Init,
    /// `n` steps of 0.1 s at the instance's time.
    Steps(usize),
}

fn vr_strategy() -> impl Strategy<Value = u32> {
    prop_oneof![
        8 => proptest::sample::select(VRS.to_vec()),
        1 => proptest::sample::select(UNKNOWN_VRS.to_vec()),
    ]
}

fn real_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -1.0..1.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => proptest::sample::select(vec![A_MIN, A_MAX, 0.9000000000000001, -2.0, 5e-324, 1e308, -0.0]),
        1 => any::<f64>(),
    ]
}

fn int_value() -> impl Strategy<Value = i32> {
    prop_oneof![4 => -6..7i32, 1 => any::<i32>()]
}

fn string_value() -> impl Strategy<Value = String> {
    proptest::sample::select(vec!["", "fuzz", "%s%n%x", "h\u{e9}llo", "a b c", "logAll"])
        .prop_map(str::to_owned)
}

fn step_size() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => proptest::sample::select(vec![0.1, 0.25, 0.5, 1e-3]),
        2 => 1e-6..2.0f64,
        1 => proptest::sample::select(vec![0.0, -0.1, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, 5e-324]),
    ]
}

fn time_sel() -> impl Strategy<Value = TimeSel> {
    prop_oneof![
        6 => Just(TimeSel::Now),
        2 => (-3..4i32).prop_map(TimeSel::NowUlps),
        1 => prop_oneof![-1.0..20.0f64, Just(f64::NAN), Just(f64::INFINITY), any::<f64>()].prop_map(TimeSel::Abs),
    ]
}

fn kind_strategy() -> impl Strategy<Value = Kind> {
    proptest::sample::select(vec![Kind::Real, Kind::Integer, Kind::Boolean, Kind::String])
}

fn pairs<S: Strategy>(s: S) -> impl Strategy<Value = Vec<S::Value>> {
    proptest::collection::vec(s, 0..4)
}

fn op() -> impl Strategy<Value = Op> {
    let start = prop_oneof![4 => Just(0.0), 2 => -5.0..5.0f64, 1 => Just(f64::NAN), 1 => Just(f64::INFINITY)];
    let stop = proptest::option::weighted(
        0.3,
        prop_oneof![0.0..10.0f64, Just(-1.0), Just(f64::NAN), Just(1.0)],
    );
    let tolerance = proptest::option::weighted(
        0.2,
        prop_oneof![Just(1e-6), Just(0.0), Just(-1.0), Just(f64::NAN)],
    );
    prop_oneof![
        2 => (start, stop, tolerance).prop_map(|(start, stop, tolerance)| Op::Setup { start, stop, tolerance }),
        3 => Just(Op::Enter),
        3 => Just(Op::Exit),
        1 => Just(Op::Terminate),
        1 => Just(Op::Reset),
        4 => pairs((vr_strategy(), real_value())).prop_map(Op::SetReal),
        2 => pairs((vr_strategy(), int_value())).prop_map(Op::SetInteger),
        1 => pairs((vr_strategy(), any::<bool>())).prop_map(Op::SetBoolean),
        1 => pairs((vr_strategy(), string_value())).prop_map(Op::SetString),
        2 => proptest::collection::vec(vr_strategy(), 0..4).prop_map(Op::GetReal),
        1 => proptest::collection::vec(vr_strategy(), 0..4).prop_map(Op::GetInteger),
        1 => proptest::collection::vec(vr_strategy(), 0..3).prop_map(Op::GetBoolean),
        1 => proptest::collection::vec(vr_strategy(), 0..3).prop_map(Op::GetString),
        1 => (kind_strategy(), any::<bool>(), proptest::sample::select(vec![0u8, 1, 2])).prop_map(|(kind, set, how)| {
            let how = match how { 0 => NullKind::Empty, 1 => NullKind::NullVr, _ => NullKind::NullValue };
            Op::Null { kind, set, how }
        }),
        8 => (time_sel(), step_size()).prop_map(|(t, h)| Op::DoStep { t, h }),
        2 => Just(Op::GetState),
        1 => (0..4usize).prop_map(Op::SetState),
        1 => (0..4usize).prop_map(Op::FreeState),
        2 => (0..4usize).prop_map(Op::Serialize),
        2 => (
            0..4usize,
            proptest::option::weighted(0.4, (any::<usize>(), any::<u8>())),
            proptest::option::weighted(0.2, any::<usize>()),
            proptest::bool::weighted(0.1),
        )
            .prop_map(|(index, corrupt, truncate, extra)| Op::Deserialize { index, corrupt, truncate, extra }),
        1 => proptest::sample::select(vec![0, 1, 2, 3, 99, -1]).prop_map(Op::RealStatus),
        1 => proptest::sample::select(vec![0, 1, 2, 3, 99, -1]).prop_map(Op::BooleanStatus),
        1 => (any::<bool>(), proptest::collection::vec(
            proptest::sample::select(vec!["logEvents", "logStatusError", "logAll", "logNothing", "%n"]), 0..3))
            .prop_map(|(on, cats)| Op::DebugLogging(on, cats)),
        1 => (0..7u8).prop_map(Op::Unsupported),
        1 => Just(Op::Reinstantiate),
        3 => Just(Op::Init),
        2 => proptest::sample::select(vec![0, 0, 1, 2, 3, 7]).prop_map(|v| Op::SetInteger(vec![(FAULT, v)])),
        2 => real_value().prop_map(|x| Op::SetReal(vec![(U, x)])),
        1 => Just(Op::SetString(vec![(LABEL, String::new())])),
        3 => (1..4usize).prop_map(Op::Steps),
    ]
}

// ---------------------------------------------------------------------------------------------
// The driver

struct Driver {
    log: Box<Log>,
    name: String,
    c: Component,
    shadow: Shadow,
    /// Live FMU states with the reference state they saved.
    states: Vec<(FmuStatePointer, Shadow)>,
    /// Serialized states with the reference state they hold.
    blobs: Vec<(Vec<u8>, Shadow)>,
    serial: usize,
    last_status: std::cell::Cell<Option<Status>>,
}

/// How often each (operation, reference state, status) occurred, over all sequences.
static COVERAGE: Mutex<std::collections::BTreeMap<String, usize>> =
    Mutex::new(std::collections::BTreeMap::new());

/// What an FMI call returned, as [`Driver::check`] checks it.
struct Returned {
    /// The function called and the operation, for messages.
    what: String,
    status: Status,
    /// Where the call's messages begin in the log.
    log_from: usize,
}

/// The prediction of a call that succeeds exactly when `cond` holds (and else is an error).
fn ok_if(cond: bool) -> Option<Status> {
    Some(if cond { Status::Ok } else { Status::Error })
}

/// A Real compared bit for bit (NaN equals NaN, 0.0 is not -0.0).
#[derive(Debug)]
struct Bits(f64);

impl PartialEq for Bits {
    fn eq(&self, other: &Bits) -> bool {
        self.0.to_bits() == other.0.to_bits()
    }
}

fn status_code(s: Status) -> i32 {
    s as i32
}

impl Driver {
    fn new() -> Driver {
        let log = Box::<Log>::default();
        let name = "fuzz-0".to_owned();
        let c = instantiate(&log, &name);
        Driver {
            log,
            name,
            c,
            shadow: Shadow::fresh(),
            states: Vec::new(),
            blobs: Vec::new(),
            serial: 0,
            last_status: std::cell::Cell::new(None),
        }
    }

    fn free_states(&mut self) {
        for (mut s, _) in self.states.drain(..) {
            let status = unsafe { fmi2FreeFMUstate(self.c, &mut s) };
            assert_eq!(status, Status::Ok, "fmi2FreeFMUstate");
            assert!(s.is_null());
        }
    }

    fn reinstantiate(&mut self) {
        self.free_states();
        unsafe { fmi2FreeInstance(self.c) };
        self.serial += 1;
        self.name = format!("fuzz-{}", self.serial);
        self.c = instantiate(&self.log, &self.name);
        self.shadow = Shadow::fresh();
    }

    /// Checks a returned status against the prediction and the log.
    fn check(&self, call: &Returned, expected: Option<Status>) -> Result<(), TestCaseError> {
        let Returned {
            what,
            status,
            log_from,
        } = call;
        let (status, log_from) = (*status, *log_from);
        self.last_status.set(Some(status));
        let code = status_code(status);
        prop_assert!(
            (0..=4).contains(&code),
            "{what}: status {code} is not an fmi2Status"
        );
        if self.shadow.known
            && let Some(e) = expected
        {
            prop_assert_eq!(
                status,
                e,
                "{}: expected {:?} (reference state before the call {:?})",
                what,
                e,
                self.shadow.state
            );
        }
        let entries = self.log.entries();
        let new = &entries[log_from..];
        for e in new {
            prop_assert_eq!(&e.format, "%s", "{}: logger format", what);
            prop_assert_eq!(
                &e.instance,
                &self.name,
                "{}: instance name in the log",
                what
            );
        }
        if matches!(status, Status::Discard | Status::Error | Status::Fatal) {
            prop_assert!(
                new.iter().any(|e| matches!(
                    e.status,
                    Status::Discard | Status::Error | Status::Fatal
                ) && !e.message.is_empty()),
                "{}: returned {:?} without a message through the logger",
                what,
                status
            );
        }
        Ok(())
    }

    /// Records which operation ran in which reference state and with which status.
    fn count(&self, op: &Op, before: &Shadow) {
        let name = format!("{op:?}");
        let name = name
            .split(['(', ' ', '{'])
            .next()
            .unwrap_or_default()
            .to_owned();
        let status = self.last_status.get();
        let key = format!("{name} in {:?} -> {status:?}", before.state);
        *COVERAGE.lock().unwrap().entry(key).or_default() += 1;
    }

    fn log_len(&self) -> usize {
        self.log.entries().len()
    }

    /// Checks an fmi2Set* call of `pairs` (value reference, value) that returned `status`: it
    /// succeeds exactly when the instance is writable and every value reference is settable in
    /// the current state and takes its value (see [`Fuzz::set`], which gets each value as `value`
    /// makes it); then the reference model takes the values.
    fn set_values<T: Clone>(
        &mut self,
        call: Returned,
        pairs: &[(u32, T)],
        value: fn(T) -> Value,
    ) -> Result<(), TestCaseError> {
        let state = self.shadow.state;
        let mut m = self.shadow.m.clone();
        let ok = self.shadow.writable()
            && pairs.iter().all(|(vr, x)| {
                let v = value(x.clone());
                settable(*vr, v.kind(), state) && m.set(*vr, v)
            });
        self.check(&call, ok_if(ok))?;
        if ok {
            self.shadow.m = m;
        }
        Ok(())
    }

    /// Checks an fmi2Get* call of `vrs` that returned `status` and the values `read`: it succeeds
    /// exactly when the instance is readable, every value reference is one of `kind` and each
    /// value the reference model predicts (`expected`) is `valid`; then it reads those values.
    fn get_values<T: PartialEq + std::fmt::Debug>(
        &self,
        call: Returned,
        kind: Kind,
        vrs: &[u32],
        read: Vec<T>,
        expected: impl Fn(&Fuzz, u32) -> T,
        valid: impl Fn(&T) -> bool,
    ) -> Result<(), TestCaseError> {
        let sh = &self.shadow;
        let ok = sh.readable() && vrs.iter().all(|&vr| kind_of(vr) == Some(kind));
        let predicted = ok_if(ok && vrs.iter().all(|&vr| valid(&expected(&sh.m, vr))));
        self.check(&call, predicted)?;
        if ok && call.status == Status::Ok && sh.known {
            for (&vr, x) in vrs.iter().zip(&read) {
                prop_assert_eq!(x, &expected(&sh.m, vr), "{} of {}", call.what, vr);
            }
        }
        Ok(())
    }

    fn apply(&mut self, op: &Op) -> Result<(), TestCaseError> {
        self.last_status.set(None);
        let n0 = self.log_len();
        let c = self.c;
        let sh = self.shadow.clone();
        let alive = sh.alive();
        // What `$status` of the function named `$what` is, for the checks.
        macro_rules! returned {
            ($what:expr, $status:expr) => {
                Returned {
                    what: format!("{} ({op:?})", $what),
                    status: $status,
                    log_from: n0,
                }
            };
        }
        macro_rules! finish {
            ($what:expr, $status:expr, $expected:expr) => {{
                let status = $status;
                self.check(&returned!($what, status), $expected)?;
                status
            }};
        }
        match op {
            Op::Setup {
                start,
                stop,
                tolerance,
            } => {
                let s = unsafe {
                    fmi2SetupExperiment(
                        c,
                        tolerance.is_some() as i32,
                        tolerance.unwrap_or(0.0),
                        *start,
                        stop.is_some() as i32,
                        stop.unwrap_or(0.0),
                    )
                };
                let valid = start.is_finite()
                    && stop.is_none_or(|st| st.is_finite() && st >= *start)
                    && tolerance.is_none_or(|t| t.is_finite() && t > 0.0);
                let expect_ok = sh.state == Instantiated && valid;
                finish!("fmi2SetupExperiment", s, ok_if(expect_ok));
                if expect_ok {
                    self.shadow.start = *start;
                    self.shadow.stop = *stop;
                    self.shadow.time = *start;
                }
            }
            Op::Enter => {
                let s = unsafe { fmi2EnterInitializationMode(c) };
                let ok = sh.state == Instantiated;
                finish!("fmi2EnterInitializationMode", s, ok_if(ok));
                if ok {
                    self.shadow.state = InitializationMode;
                    self.shadow.time = sh.start;
                }
            }
            Op::Exit => {
                let s = unsafe { fmi2ExitInitializationMode(c) };
                let allowed = sh.state == InitializationMode;
                let ok = allowed && !sh.m.label.is_empty();
                finish!("fmi2ExitInitializationMode", s, ok_if(ok));
                if ok {
                    self.shadow.state = StepComplete;
                } else if allowed {
                    self.shadow.state = Error;
                }
            }
            Op::Terminate => {
                let s = unsafe { fmi2Terminate(c) };
                let ok = matches!(sh.state, StepComplete | StepFailed);
                finish!("fmi2Terminate", s, ok_if(ok));
                if ok {
                    self.shadow.state = Terminated;
                }
            }
            Op::Reset => {
                let s = unsafe { fmi2Reset(c) };
                finish!("fmi2Reset", s, ok_if(alive));
                if alive {
                    self.shadow = Shadow::fresh();
                }
            }
            Op::SetReal(pairs) => {
                let s = unsafe { call_set(fmi2SetReal, c, pairs, |&x| x) };
                self.set_values(returned!("fmi2SetReal", s), pairs, Value::Real)?;
            }
            Op::SetInteger(pairs) => {
                let s = unsafe { call_set(fmi2SetInteger, c, pairs, |&x| x) };
                self.set_values(returned!("fmi2SetInteger", s), pairs, Value::Integer)?;
            }
            Op::SetBoolean(pairs) => {
                // any non-zero fmi2Boolean is true
                let to_c = |&b: &bool| if b { TRUE + 6 } else { FALSE };
                let s = unsafe { call_set(fmi2SetBoolean, c, pairs, to_c) };
                self.set_values(returned!("fmi2SetBoolean", s), pairs, Value::Boolean)?;
            }
            Op::SetString(pairs) => {
                let owned: Vec<(u32, CString)> = pairs
                    .iter()
                    .map(|(vr, x)| (*vr, CString::new(x.as_str()).unwrap()))
                    .collect();
                let s = unsafe { call_set(fmi2SetString, c, &owned, |x| x.as_ptr()) };
                self.set_values(returned!("fmi2SetString", s), pairs, Value::String)?;
            }
            Op::GetReal(vrs) => {
                let mut values = vec![f64::NAN; vrs.len()];
                let s = unsafe { fmi2GetReal(c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
                let expected = |m: &Fuzz, vr| {
                    Bits(match vr {
                        A => m.a,
                        U => m.u,
                        Y => m.y,
                        _ => m.y + m.u,
                    })
                };
                // A non-finite value (y overflows for huge inputs) is an error, never fmi2OK.
                let read = values.into_iter().map(Bits).collect();
                self.get_values(
                    returned!("fmi2GetReal", s),
                    Kind::Real,
                    vrs,
                    read,
                    expected,
                    |x| x.0.is_finite(),
                )?;
            }
            Op::GetInteger(vrs) => {
                let mut values = vec![-99; vrs.len()];
                let s = unsafe { fmi2GetInteger(c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
                let expected = |m: &Fuzz, vr| match vr {
                    FAULT => m.fault,
                    STEPS => m.steps,
                    _ => m.gain,
                };
                self.get_values(
                    returned!("fmi2GetInteger", s),
                    Kind::Integer,
                    vrs,
                    values,
                    expected,
                    |_| true,
                )?;
            }
            Op::GetBoolean(vrs) => {
                let mut values = vec![-1; vrs.len()];
                let s = unsafe { fmi2GetBoolean(c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
                let expected = |m: &Fuzz, _| if m.hold { TRUE } else { FALSE };
                self.get_values(
                    returned!("fmi2GetBoolean", s),
                    Kind::Boolean,
                    vrs,
                    values,
                    expected,
                    |_| true,
                )?;
            }
            Op::GetString(vrs) => {
                let mut values: Vec<FmiString> = vec![null(); vrs.len()];
                let s = unsafe { fmi2GetString(c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
                // None: fmi2GetString gave NULL
                let read = values
                    .iter()
                    .map(|&p| (!p.is_null()).then(|| unsafe { text(p) }))
                    .collect();
                let expected = |m: &Fuzz, _| Some(m.label.clone());
                self.get_values(
                    returned!("fmi2GetString", s),
                    Kind::String,
                    vrs,
                    read,
                    expected,
                    |_| true,
                )?;
            }
            Op::Null { kind, set, how } => {
                let (n, vr_null, val_null) = match how {
                    NullKind::Empty => (0usize, true, true),
                    NullKind::NullVr => (2, true, false),
                    NullKind::NullValue => (2, false, true),
                };
                let vrs = [Y, Y];
                let vr_ptr = if vr_null { null() } else { vrs.as_ptr() };
                let mut reals = [0.0f64; 2];
                let mut ints = [0i32; 2];
                let mut strs: [FmiString; 2] = [null(); 2];
                // fmi2Get$get or fmi2Set$set (as `set` says) of `vr_ptr` and `$values` (or NULL)
                macro_rules! get_or_set {
                    ($get:ident, $set:ident, $values:ident) => {
                        if *set {
                            let values = if val_null { null() } else { $values.as_ptr() };
                            $set(c, vr_ptr, n, values)
                        } else {
                            let values = if val_null {
                                null_mut()
                            } else {
                                $values.as_mut_ptr()
                            };
                            $get(c, vr_ptr, n, values)
                        }
                    };
                }
                let s = unsafe {
                    match kind {
                        Kind::Real => get_or_set!(fmi2GetReal, fmi2SetReal, reals),
                        Kind::Integer => get_or_set!(fmi2GetInteger, fmi2SetInteger, ints),
                        Kind::Boolean => get_or_set!(fmi2GetBoolean, fmi2SetBoolean, ints),
                        Kind::String => get_or_set!(fmi2GetString, fmi2SetString, strs),
                    }
                };
                let state_ok = if *set { sh.writable() } else { sh.readable() };
                finish!("NULL arrays", s, ok_if(state_ok && n == 0));
            }
            Op::DoStep { t, h } => {
                let now = sh.time;
                let t = match t {
                    TimeSel::Now => now,
                    TimeSel::NowUlps(k) => {
                        let mut x = now;
                        for _ in 0..k.unsigned_abs() {
                            x = if *k > 0 { x.next_up() } else { x.next_down() };
                        }
                        x
                    }
                    TimeSel::Abs(x) => *x,
                };
                let s = unsafe { fmi2DoStep(c, t, *h, TRUE) };
                let tolerance = TIME_TOLERANCE * now.abs().max(*h);
                let valid = h.is_finite()
                    && *h > 0.0
                    && (t - now).abs().le(&tolerance)
                    && sh.stop.is_none_or(|stop| t + h <= stop + tolerance);
                let allowed = sh.state == StepComplete && valid;
                let expected = if !allowed {
                    Status::Error
                } else {
                    match sh.m.fault {
                        FAULT_DISCARD => Status::Discard,
                        FAULT_ERROR => Status::Error,
                        FAULT_PANIC => Status::Fatal,
                        _ => Status::Ok,
                    }
                };
                finish!("fmi2DoStep", s, Some(expected));
                if allowed {
                    match sh.m.fault {
                        FAULT_DISCARD => {
                            self.shadow.state = StepFailed;
                            self.shadow.discarded = true;
                        }
                        FAULT_ERROR => {
                            self.shadow.state = StepFailed;
                            self.shadow.discarded = false;
                        }
                        FAULT_PANIC => self.shadow.state = Fatal,
                        _ => {
                            self.shadow.m.advance();
                            self.shadow.time = t + h;
                            self.shadow.discarded = false;
                        }
                    }
                }
            }
            Op::GetState => {
                let mut p: FmuStatePointer = null_mut();
                let s = unsafe { fmi2GetFMUstate(c, &mut p) };
                finish!("fmi2GetFMUstate", s, ok_if(alive));
                if s == Status::Ok {
                    prop_assert!(!p.is_null());
                    self.states.push((p, sh.clone()));
                }
            }
            Op::SetState(i) => {
                if let Some((p, saved)) = self.states.get(*i % self.states.len().max(1)).cloned() {
                    let s = unsafe { fmi2SetFMUstate(c, p) };
                    finish!("fmi2SetFMUstate", s, ok_if(alive));
                    if s == Status::Ok {
                        self.shadow = saved;
                    }
                } else {
                    let s = unsafe { fmi2SetFMUstate(c, null_mut()) };
                    finish!("fmi2SetFMUstate(NULL)", s, Some(Status::Error));
                }
            }
            Op::FreeState(i) => {
                if self.states.is_empty() {
                    let mut p: FmuStatePointer = null_mut();
                    let s = unsafe { fmi2FreeFMUstate(c, &mut p) };
                    finish!("fmi2FreeFMUstate(&NULL)", s, Some(Status::Ok));
                } else {
                    let (mut p, _) = self.states.remove(*i % self.states.len());
                    let s = unsafe { fmi2FreeFMUstate(c, &mut p) };
                    finish!("fmi2FreeFMUstate", s, Some(Status::Ok));
                    prop_assert!(p.is_null(), "fmi2FreeFMUstate must set the pointer to NULL");
                }
            }
            Op::Serialize(i) => {
                if let Some((p, saved)) = self.states.get(*i % self.states.len().max(1)).cloned() {
                    let mut size = 0usize;
                    let s = unsafe { fmi2SerializedFMUstateSize(c, p, &mut size) };
                    let s = finish!("fmi2SerializedFMUstateSize", s, ok_if(alive));
                    if s == Status::Ok {
                        let mut bytes = vec![0u8; size];
                        let s =
                            unsafe { fmi2SerializeFMUstate(c, p, bytes.as_mut_ptr().cast(), size) };
                        finish!("fmi2SerializeFMUstate", s, Some(Status::Ok));
                        if size > 0 {
                            let s = unsafe {
                                fmi2SerializeFMUstate(c, p, bytes.as_mut_ptr().cast(), size - 1)
                            };
                            finish!(
                                "fmi2SerializeFMUstate(short buffer)",
                                s,
                                Some(Status::Error)
                            );
                        }
                        self.blobs.push((bytes, saved));
                    }
                }
            }
            Op::Deserialize {
                index,
                corrupt,
                truncate,
                extra,
            } => {
                if self.blobs.is_empty() && alive {
                    // something to deserialize: the current state
                    self.apply(&Op::GetState)?;
                    self.apply(&Op::Serialize(self.states.len() - 1))?;
                    self.last_status.set(None);
                }
                if let Some((bytes, saved)) =
                    self.blobs.get(*index % self.blobs.len().max(1)).cloned()
                {
                    let original = bytes.clone();
                    let mut bytes = bytes;
                    let mut corrupted = false;
                    if let Some((pos, value)) = corrupt {
                        let pos = pos % bytes.len();
                        corrupted = bytes[pos] != *value;
                        bytes[pos] = *value;
                    }
                    if let Some(cut) = truncate {
                        bytes.truncate(cut % bytes.len());
                    }
                    if *extra {
                        bytes.push(0);
                    }
                    // With the length fields intact, a buffer of another length never parses
                    // (too short, or bytes left over); the same length with other bytes may.
                    let must_fail = !corrupted && bytes.len() != original.len();
                    let changed = bytes != original;
                    let mut p: FmuStatePointer = null_mut();
                    let s = unsafe {
                        fmi2DeSerializeFMUstate(c, bytes.as_ptr().cast(), bytes.len(), &mut p)
                    };
                    let expected = if !alive || must_fail {
                        Some(Status::Error)
                    } else if changed {
                        None // a corrupted byte may or may not be detected
                    } else {
                        Some(Status::Ok)
                    };
                    finish!("fmi2DeSerializeFMUstate", s, expected);
                    if s == Status::Ok {
                        prop_assert!(!p.is_null());
                        let mut saved = saved;
                        saved.known &= !changed;
                        self.states.push((p, saved));
                    }
                }
            }
            Op::RealStatus(kind) => {
                let mut x = f64::NAN;
                let s = unsafe { fmi2GetRealStatus(c, *kind, &mut x) };
                let ok = sh.stepped() && *kind == 2;
                let s = finish!("fmi2GetRealStatus", s, ok_if(ok));
                if ok && s == Status::Ok && sh.known {
                    prop_assert_eq!(
                        x.to_bits(),
                        sh.time.to_bits(),
                        "fmi2LastSuccessfulTime {} vs {}",
                        x,
                        sh.time
                    );
                }
            }
            Op::BooleanStatus(kind) => {
                let mut b = -1;
                let s = unsafe { fmi2GetBooleanStatus(c, *kind, &mut b) };
                let ok = sh.stepped() && *kind == 3;
                let s = finish!("fmi2GetBooleanStatus", s, ok_if(ok));
                if ok && s == Status::Ok && sh.known {
                    prop_assert_eq!(b, if sh.discarded { TRUE } else { FALSE }, "fmi2Terminated");
                }
            }
            Op::DebugLogging(on, cats) => {
                let owned: Vec<CString> = cats.iter().map(|s| CString::new(*s).unwrap()).collect();
                let ptrs: Vec<FmiString> = owned.iter().map(|s| s.as_ptr()).collect();
                let s = unsafe { fmi2SetDebugLogging(c, *on as i32, ptrs.len(), ptrs.as_ptr()) };
                let valid = cats.iter().all(|c| !matches!(*c, "logNothing" | "%n"));
                finish!("fmi2SetDebugLogging", s, ok_if(alive && valid));
            }
            Op::Unsupported(which) => {
                let mut x = [0.0f64; 2];
                let mut i = [0i32; 2];
                let mut st = Status::Ok;
                let mut p: FmiString = null();
                let vr = [Y];
                let s = unsafe {
                    match which {
                        0 => fmi2GetDirectionalDerivative(
                            c,
                            vr.as_ptr(),
                            1,
                            vr.as_ptr(),
                            1,
                            x.as_ptr(),
                            x.as_mut_ptr(),
                        ),
                        1 => fmi2SetRealInputDerivatives(c, vr.as_ptr(), 1, i.as_ptr(), x.as_ptr()),
                        2 => fmi2GetRealOutputDerivatives(
                            c,
                            vr.as_ptr(),
                            1,
                            i.as_ptr(),
                            x.as_mut_ptr(),
                        ),
                        3 => fmi2CancelStep(c),
                        4 => fmi2GetStatus(c, 0, &mut st),
                        5 => fmi2GetIntegerStatus(c, 0, i.as_mut_ptr()),
                        _ => fmi2GetStringStatus(c, 1, &mut p),
                    }
                };
                finish!("unsupported function", s, Some(Status::Error));
            }
            Op::Reinstantiate => self.reinstantiate(),
            Op::Init => {
                for op in [
                    Op::Setup {
                        start: 0.0,
                        stop: None,
                        tolerance: None,
                    },
                    Op::Enter,
                    Op::Exit,
                ] {
                    self.apply(&op)?;
                }
                return Ok(());
            }
            Op::Steps(n) => {
                for _ in 0..*n {
                    self.apply(&Op::DoStep {
                        t: TimeSel::Now,
                        h: 0.1,
                    })?;
                }
                return Ok(());
            }
        }
        self.count(op, &sh);
        Ok(())
    }

    /// Reset (or a new instance after fmi2Fatal), then a valid run: y after each of 6 steps.
    fn valid_run(&mut self) -> Result<Vec<f64>, TestCaseError> {
        self.free_states();
        if !self.shadow.known && unsafe { fmi2Reset(self.c) } != Status::Ok {
            self.reinstantiate(); // an unpredicted state that turned out to be Fatal
        } else if self.shadow.state == Fatal {
            self.reinstantiate();
        } else {
            let n0 = self.log_len();
            let s = unsafe { fmi2Reset(self.c) };
            let reset = Returned {
                what: "fmi2Reset after the sequence".into(),
                status: s,
                log_from: n0,
            };
            self.check(&reset, Some(Status::Ok))?;
            prop_assert_eq!(s, Status::Ok, "fmi2Reset after the sequence");
            self.shadow = Shadow::fresh();
        }
        let c = self.c;
        let mut ys = Vec::new();
        unsafe {
            prop_assert_eq!(
                fmi2SetupExperiment(c, FALSE, 0.0, 0.0, FALSE, 0.0),
                Status::Ok
            );
            prop_assert_eq!(fmi2EnterInitializationMode(c), Status::Ok);
            prop_assert_eq!(fmi2ExitInitializationMode(c), Status::Ok);
            for k in 0..6 {
                let u = k as f64 * 0.25 - 0.5;
                prop_assert_eq!(fmi2SetReal(c, &U, 1, &u), Status::Ok);
                prop_assert_eq!(
                    fmi2DoStep(c, k as f64 * 0.1, 0.1, TRUE),
                    Status::Ok,
                    "valid step {}",
                    k
                );
                let mut y = f64::NAN;
                prop_assert_eq!(fmi2GetReal(c, &Y, 1, &mut y), Status::Ok);
                ys.push(y);
            }
            prop_assert_eq!(fmi2Terminate(c), Status::Ok);
        }
        Ok(ys)
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        for (mut s, _) in self.states.drain(..) {
            unsafe { fmi2FreeFMUstate(self.c, &mut s) };
        }
        unsafe { fmi2FreeInstance(self.c) };
    }
}

fn reference_run() -> Vec<f64> {
    let mut m = Fuzz::start();
    (0..6)
        .map(|k| {
            m.u = k as f64 * 0.25 - 0.5;
            m.advance();
            m.y
        })
        .collect()
}

/// `FUZZ_SEED`: a number, or "random" for a new seed each run; default a fixed seed, so that a CI
/// run is reproducible and the coverage guard below is stable.
fn seed() -> Option<u64> {
    match std::env::var("FUZZ_SEED") {
        Ok(s) if s == "random" => None,
        Ok(s) => Some(s.parse().expect("FUZZ_SEED: a number or 'random'")),
        Err(_) => Some(0x6d61_7274_6873_0001),
    }
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(256)
}

fn run_sequence(ops: &[Op]) -> Result<(), TestCaseError> {
    let mut d = Driver::new();
    for op in ops {
        d.apply(op)?;
    }
    // An error never corrupts a later valid sequence: the same numbers as a fresh instance.
    let ys = d.valid_run()?;
    let expected = reference_run();
    prop_assert_eq!(
        ys.iter().map(|y| y.to_bits()).collect::<Vec<_>>(),
        expected.iter().map(|y| y.to_bits()).collect::<Vec<_>>(),
        "after the sequence: {:?}, fresh: {:?}",
        ys,
        expected
    );
    let mut fresh = Driver::new();
    let ys_fresh = fresh.valid_run()?;
    prop_assert_eq!(ys_fresh, expected);
    Ok(())
}

#[test]
fn random_call_sequences_follow_the_state_machine() {
    quiet_model_panics();
    let config = Config {
        cases: cases(),
        failure_persistence: None,
        max_shrink_iters: 4096,
        ..Config::default()
    };
    let mut runner = match seed() {
        Some(seed) => {
            let mut bytes = [0u8; 32];
            bytes[..8].copy_from_slice(&seed.to_le_bytes());
            let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &bytes);
            TestRunner::new_with_rng(config, rng)
        }
        None => TestRunner::new(config),
    };
    let result = runner.run(&proptest::collection::vec(op(), 1..60), |ops| {
        run_sequence(&ops)
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    // The sequences must have reached the interesting corners (a guard against a generator that
    // never gets past initialisation).
    let coverage = COVERAGE.lock().unwrap();
    let seen = |prefix: &str| {
        coverage
            .iter()
            .filter(|(k, _)| k.starts_with(prefix))
            .map(|(_, n)| *n)
            .sum::<usize>()
    };
    let total: usize = coverage.values().sum();
    eprintln!(
        "{total} calls in {} sequences (seed {:?}); {} distinct (operation, state, status)",
        cases(),
        seed(),
        coverage.len()
    );
    if std::env::var_os("FUZZ_COVERAGE").is_some() {
        for (k, n) in coverage.iter() {
            eprintln!("{n:8} {k}");
        }
    }
    if cases() >= 256 {
        for needed in [
            "DoStep in StepComplete -> Some(Ok)",
            "DoStep in StepComplete -> Some(Discard)",
            "DoStep in StepComplete -> Some(Error)",
            "DoStep in StepComplete -> Some(Fatal)",
            "DoStep in StepFailed -> Some(Error)",
            "Exit in InitializationMode -> Some(Error)",
            "Terminate in StepFailed -> Some(Ok)",
            "Reset in Error -> Some(Ok)",
            "Reset in Fatal -> Some(Error)",
            "SetReal in StepComplete -> Some(Ok)",
            "SetReal in StepComplete -> Some(Error)",
            "GetReal in StepComplete -> Some(Ok)",
            "SetState in",
            "Deserialize in StepComplete -> Some(Ok)",
            "Deserialize in StepComplete -> Some(Error)",
        ] {
            assert!(
                seen(needed) > 0,
                "no sequence reached '{needed}' (FUZZ_COVERAGE=1 lists what was reached)"
            );
        }
    }
}

#[test]
fn null_and_foreign_components_are_rejected_without_a_crash() {
    let zeros = [0u64; 64];
    let foreign = zeros.as_ptr().cast_mut().cast::<c_void>();
    for c in [null_mut(), foreign] {
        unsafe {
            fmi2FreeInstance(c);
            assert_eq!(fmi2Reset(c), Status::Error);
            assert_eq!(fmi2DoStep(c, 0.0, 0.1, TRUE), Status::Error);
            assert_eq!(fmi2SetReal(c, &U, 1, &1.0), Status::Error);
            let mut p: FmuStatePointer = null_mut();
            assert_eq!(fmi2GetFMUstate(c, &mut p), Status::Error);
            assert_eq!(fmi2FreeFMUstate(c, &mut p), Status::Error);
        }
    }
}

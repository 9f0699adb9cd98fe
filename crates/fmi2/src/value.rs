//! [`Value`]: the four FMI 2.0 value types (Real, Integer, Boolean, String) as one sealed trait,
//! so that `fmi2Get*`, `fmi2Set*`, the status queries, the start values, the range checks and the
//! FMU state are each written once, generically, for all four.

use std::ffi::CString;

use crate::ffi::{Boolean, CValue, FALSE, FmiString, Integer, Status, TRUE};
use crate::serialization::{StateReader, StateWriter};
use crate::state::{self, Rule};
use crate::variables::{BaseType, Type, Variable};

type Get<M, T> = Box<dyn Fn(&M) -> T + Send + Sync>;
type Set<M, T> = Box<dyn Fn(&mut M, T) -> Result<(), String> + Send + Sync>;
type Compute<M, T> = Box<dyn Fn(&mut M) -> Result<T, String> + Send + Sync>;
/// Picks one Real output from the model's evaluated outputs `O`.
pub(crate) type Pick<O> = Box<dyn Fn(&O) -> f64 + Send + Sync>;

/// How the layer reads and writes one variable of type `T` of a model `M`.
pub(crate) enum Binding<M, T> {
    /// A value the model stores (a parameter, an input): read by `get`, written by `set`, which
    /// may reject a value with a message. Every variable that can be set is one, and the layer
    /// saves it in FMU states through these accessors.
    Stored { get: Get<M, T>, set: Set<M, T> },
    /// A value the model computes and that cannot be set (a calculated parameter, a local, an
    /// Integer or String output): the reader may do work (say, run a design) and fail.
    Computed(Compute<M, T>),
}

impl<M, T> Binding<M, T> {
    /// The value for `model`.
    #[inline]
    pub(crate) fn get(&self, model: &mut M) -> Result<T, String> {
        match self {
            Binding::Stored { get, .. } => Ok(get(model)),
            Binding::Computed(compute) => compute(model),
        }
    }
}

/// How the layer reads and writes one variable of a model `M` whose evaluated outputs are `O`.
pub(crate) enum Access<M, O> {
    /// A Real.
    Real(Binding<M, f64>),
    /// A Real output picked from one evaluation of the model (`Model::evaluate`): all outputs
    /// of one `fmi2GetReal` come from one evaluation.
    Output(Pick<O>),
    /// An Integer (or enumeration).
    Integer(Binding<M, i32>),
    /// A Boolean.
    Boolean(Binding<M, bool>),
    /// A String.
    String(Binding<M, String>),
}

impl<M, O> Access<M, O> {
    pub(crate) fn base_type(&self) -> BaseType {
        match self {
            Access::Real(_) | Access::Output(_) => BaseType::Real,
            Access::Integer(_) => BaseType::Integer,
            Access::Boolean(_) => BaseType::Boolean,
            Access::String(_) => BaseType::String,
        }
    }

    /// Whether the variable can be set (a [`Binding::Stored`]).
    pub(crate) fn settable(&self) -> bool {
        matches!(
            self,
            Access::Real(Binding::Stored { .. })
                | Access::Integer(Binding::Stored { .. })
                | Access::Boolean(Binding::Stored { .. })
                | Access::String(Binding::Stored { .. })
        )
    }

    /// `visitor` applied to the accessor with its value type; `None` for a Real output.
    pub(crate) fn visit<V: Visitor<M>>(&self, visitor: &mut V) -> Option<V::Output> {
        match self {
            Access::Real(b) => Some(visitor.visit(b)),
            Access::Integer(b) => Some(visitor.visit(b)),
            Access::Boolean(b) => Some(visitor.visit(b)),
            Access::String(b) => Some(visitor.visit(b)),
            Access::Output(_) => None,
        }
    }
}

/// Generic code over a variable's accessor, whatever its value type ([`Access::visit`]).
pub(crate) trait Visitor<M> {
    /// What the visit yields.
    type Output;
    /// Visits the accessor of a variable of type `T`.
    fn visit<T: Value>(&mut self, binding: &Binding<M, T>) -> Self::Output;
}

/// What the status queries answer from (`fmi2Get*Status`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct StatusReport {
    /// `fmi2LastSuccessfulTime`, s.
    pub(crate) last_successful_time: f64,
    /// `fmi2Terminated`: the model discarded the last step.
    pub(crate) terminated: bool,
}

/// Why `fmi2GetStatus` and `fmi2GetStringStatus` have nothing to report.
pub(crate) const SYNCHRONOUS: &str = "fmi2DoStep runs synchronously and never returns fmi2Pending";

/// The name of a status kind, for messages.
pub(crate) fn kind_name(kind: std::ffi::c_int) -> String {
    use crate::ffi::status_kind;
    match kind {
        status_kind::DO_STEP_STATUS => "fmi2DoStepStatus".into(),
        status_kind::PENDING_STATUS => "fmi2PendingStatus".into(),
        status_kind::LAST_SUCCESSFUL_TIME => "fmi2LastSuccessfulTime".into(),
        status_kind::TERMINATED => "fmi2Terminated".into(),
        other => format!("unknown status kind {other}"),
    }
}

/// The type of one `fmi2Get*Status` function: its state-machine rule and its answer (the out-parameter
/// is of the C type [`CValue::C`]) (the four value types, and [`Status`] for `fmi2GetStatus`).
pub(crate) trait StatusValue: CValue {
    /// Where `fmi2Get<Type>Status` may be called.
    const STATUS: &'static Rule;
    /// The answer for `kind`, or why there is none.
    fn status(report: StatusReport, kind: std::ffi::c_int) -> Result<Self::C, String>;
}

impl StatusValue for Status {
    const STATUS: &'static Rule = &state::GET_STATUS;
    fn status(_: StatusReport, kind: std::ffi::c_int) -> Result<Status, String> {
        Err(format!("not supported: {}: {SYNCHRONOUS}", kind_name(kind)))
    }
}

/// An FMI value type: how the layer hands it to and takes it from the host, checks it, starts it
/// and writes it into an FMU state.
pub(crate) trait Value: StatusValue + Sized + 'static {
    /// The type of the variables it serves.
    const BASE: BaseType;
    /// Where `fmi2Get<Type>` and `fmi2Set<Type>` may be called.
    const GET: &'static Rule;
    /// See [`Value::GET`].
    const SET: &'static Rule;
    /// What the layer's `fmi2Set<Type>` takes from the host, checked (a C string is a `&str`).
    type In<'a>: Copy;

    /// The value of `x`.
    fn from_in(x: Self::In<'_>) -> Self;
    /// `self` as the host would pass it to `fmi2Set<Type>`.
    fn as_in(&self) -> Self::In<'_>;
    /// `values` as Reals, if this is Real (`fmi2SetReal`'s fast path).
    fn as_reals<'a>(_values: &'a [Self::In<'_>]) -> Option<&'a [f64]> {
        None
    }
    /// The C value for the host; a string is kept in `strings` until the next `fmi2GetString`.
    fn to_out(self, strings: &mut Vec<CString>) -> Result<Self::C, String>;
    /// The start value the table gives `ty`, if any.
    fn start(ty: &Type) -> Option<Self>;
    /// The check of the table before a setter is called: a finite Real within `[min, max]`, an
    /// Integer within its range or enumeration.
    fn check(_variable: &Variable, _x: &Self) -> Result<(), String> {
        Ok(())
    }
    /// `Err` for a value the layer never hands out (a non-finite Real).
    fn check_out(&self) -> Result<(), String> {
        Ok(())
    }
    /// The value of a Real output (only Reals are outputs).
    fn from_output(x: f64) -> Self;
    /// A value other than `x` that `variable` accepts, for the self test.
    fn other_than(variable: &Variable, x: &Self) -> Self;
    /// Writes `self` into an FMU state.
    fn write(&self, w: &mut StateWriter);
    /// Reads what [`Value::write`] wrote.
    fn read(r: &mut StateReader<'_>) -> Result<Self, String>;
    /// The accessor of a variable of this type.
    fn binding<M, O>(access: &Access<M, O>) -> Option<&Binding<M, Self>>;
    /// The accessor of a variable of this type, as the table keeps it.
    fn access<M, O>(binding: Binding<M, Self>) -> Access<M, O>;
}

/// The parts of a [`Value`] impl that differ only in names: the [`Access`] variant that holds the
/// type's accessors and the [`StateWriter`]/[`StateReader`] methods that save it.
macro_rules! value_plumbing {
    ($t:ty, $variant:ident, |$w:ident, $x:ident| $write:expr, $read:ident) => {
        fn write(&self, $w: &mut StateWriter) {
            let $x = self;
            $write
        }
        fn read(r: &mut StateReader<'_>) -> Result<$t, String> {
            r.$read()
        }
        fn binding<M, O>(access: &Access<M, O>) -> Option<&Binding<M, $t>> {
            match access {
                Access::$variant(b) => Some(b),
                _ => None,
            }
        }
        fn access<M, O>(binding: Binding<M, $t>) -> Access<M, O> {
            Access::$variant(binding)
        }
    };
}

impl StatusValue for f64 {
    const STATUS: &'static Rule = &state::GET_REAL_STATUS;
    fn status(report: StatusReport, kind: std::ffi::c_int) -> Result<f64, String> {
        match kind {
            crate::ffi::status_kind::LAST_SUCCESSFUL_TIME => Ok(report.last_successful_time),
            other => Err(format!(
                "{} is not a Real status (only fmi2LastSuccessfulTime is)",
                kind_name(other)
            )),
        }
    }
}

impl Value for f64 {
    const BASE: BaseType = BaseType::Real;
    const GET: &'static Rule = &state::GET_REAL;
    const SET: &'static Rule = &state::SET_REAL;
    type In<'a> = f64;
    fn from_in(x: f64) -> f64 {
        x
    }
    fn as_in(&self) -> Self::In<'_> {
        *self
    }
    fn as_reals(values: &[f64]) -> Option<&[f64]> {
        Some(values)
    }
    fn to_out(self, _: &mut Vec<CString>) -> Result<f64, String> {
        Ok(self)
    }
    fn start(ty: &Type) -> Option<f64> {
        match *ty {
            Type::Real { start, .. } => start,
            _ => None,
        }
    }
    fn check(variable: &Variable, x: &f64) -> Result<(), String> {
        variable.check_real(*x)
    }
    fn check_out(&self) -> Result<(), String> {
        if self.is_finite() {
            Ok(())
        } else {
            Err(format!("is {self}"))
        }
    }
    fn from_output(x: f64) -> f64 {
        x
    }
    fn other_than(variable: &Variable, x: &f64) -> f64 {
        let up = f64::from_bits(if *x >= 0.0 {
            x.to_bits() + 1
        } else {
            x.to_bits() - 1
        });
        let down = f64::from_bits(if *x > 0.0 {
            x.to_bits() - 1
        } else {
            ((-*x).to_bits() + 1) | (1 << 63)
        });
        if variable.check_real(up).is_ok() {
            up
        } else {
            down
        }
    }
    value_plumbing!(f64, Real, |w, x| w.write_f64(*x), read_f64);
}

impl StatusValue for i32 {
    const STATUS: &'static Rule = &state::GET_INTEGER_STATUS;
    fn status(_: StatusReport, kind: std::ffi::c_int) -> Result<Integer, String> {
        Err(format!(
            "not supported: {}: FMI 2.0 defines no Integer status",
            kind_name(kind)
        ))
    }
}

impl Value for i32 {
    const BASE: BaseType = BaseType::Integer;
    const GET: &'static Rule = &state::GET_INTEGER;
    const SET: &'static Rule = &state::SET_INTEGER;
    type In<'a> = Integer;
    fn as_in(&self) -> Self::In<'_> {
        *self
    }
    fn from_in(x: Integer) -> i32 {
        x
    }
    fn to_out(self, _: &mut Vec<CString>) -> Result<Integer, String> {
        Ok(self)
    }
    fn start(ty: &Type) -> Option<i32> {
        match *ty {
            Type::Integer { start, .. } | Type::Enumeration { start, .. } => start,
            _ => None,
        }
    }
    fn check(variable: &Variable, x: &i32) -> Result<(), String> {
        variable.check_integer(*x)
    }
    fn from_output(_: f64) -> i32 {
        unreachable!("only Reals are outputs")
    }
    fn other_than(variable: &Variable, x: &i32) -> i32 {
        let up = x.saturating_add(1);
        if up != *x && variable.check_integer(up).is_ok() {
            up
        } else {
            x.saturating_sub(1)
        }
    }
    value_plumbing!(i32, Integer, |w, x| w.write_i32(*x), read_i32);
}

impl StatusValue for bool {
    const STATUS: &'static Rule = &state::GET_BOOLEAN_STATUS;
    fn status(report: StatusReport, kind: std::ffi::c_int) -> Result<Boolean, String> {
        match kind {
            crate::ffi::status_kind::TERMINATED => Ok(if report.terminated { TRUE } else { FALSE }),
            other => Err(format!(
                "{} is not a Boolean status (only fmi2Terminated is)",
                kind_name(other)
            )),
        }
    }
}

impl Value for bool {
    const BASE: BaseType = BaseType::Boolean;
    const GET: &'static Rule = &state::GET_BOOLEAN;
    const SET: &'static Rule = &state::SET_BOOLEAN;
    type In<'a> = Boolean;
    fn as_in(&self) -> Self::In<'_> {
        if *self { TRUE } else { FALSE }
    }
    fn from_in(x: Boolean) -> bool {
        x != FALSE
    }
    fn to_out(self, _: &mut Vec<CString>) -> Result<Boolean, String> {
        Ok(if self { TRUE } else { FALSE })
    }
    fn start(ty: &Type) -> Option<bool> {
        match *ty {
            Type::Boolean { start } => start,
            _ => None,
        }
    }
    fn from_output(_: f64) -> bool {
        unreachable!("only Reals are outputs")
    }
    fn other_than(_: &Variable, x: &bool) -> bool {
        !x
    }
    value_plumbing!(bool, Boolean, |w, x| w.write_bool(*x), read_bool);
}

impl StatusValue for String {
    const STATUS: &'static Rule = &state::GET_STRING_STATUS;
    fn status(_: StatusReport, kind: std::ffi::c_int) -> Result<FmiString, String> {
        Err(format!("not supported: {}: {SYNCHRONOUS}", kind_name(kind)))
    }
}

impl Value for String {
    const BASE: BaseType = BaseType::String;
    const GET: &'static Rule = &state::GET_STRING;
    const SET: &'static Rule = &state::SET_STRING;
    type In<'a> = &'a str;
    fn as_in(&self) -> Self::In<'_> {
        self
    }
    fn from_in(x: &str) -> String {
        x.to_owned()
    }
    fn to_out(self, strings: &mut Vec<CString>) -> Result<FmiString, String> {
        let s = CString::new(self).map_err(|_| "the model's value contains a NUL character")?;
        // The pointer is to the string's heap buffer, which does not move with the CString.
        let pointer = s.as_ptr();
        strings.push(s);
        Ok(pointer)
    }
    fn start(ty: &Type) -> Option<String> {
        match *ty {
            Type::String { start } => start.map(str::to_owned),
            _ => None,
        }
    }
    fn from_output(_: f64) -> String {
        unreachable!("only Reals are outputs")
    }
    fn other_than(_: &Variable, x: &String) -> String {
        format!("{x} ")
    }
    value_plumbing!(String, String, |w, x| w.write_str(x), read_string);
}

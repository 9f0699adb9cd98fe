//! The variable table: one [`Variable`] per FMI scalar variable, the single source for the
//! runtime checks of `fmi2Get*`/`fmi2Set*` and for `modelDescription.xml`.
//!
//! A model crate writes its table as a `static` (every constructor and modifier is a `const fn`):
//!
//! ```
//! use marths_fmi2::{Enumeration, EnumItem, Type, Variable};
//!
//! static MODE: Enumeration = Enumeration {
//!     name: "Mode",
//!     description: "control law",
//!     items: &[
//!         EnumItem { name: "open_loop", value: 0, description: "u = target" },
//!         EnumItem { name: "rchp", value: 1, description: "robust compensation" },
//!     ],
//! };
//!
//! static VARIABLES: &[Variable] = &[
//!     Variable::parameter(0, "mode", Type::enumeration(&MODE, 1)),
//!     Variable::parameter(1, "gain", Type::real(2.0).min(0.0)).tunable().description("loop gain"),
//!     Variable::input(2, "x_target", Type::real(0.0).unit("mm")),
//!     Variable::output(3, "u", Type::REAL.unit("mm")).depends_on(&[2]),
//!     Variable::calculated_parameter(4, "gamma", Type::REAL),
//! ];
//! # assert_eq!(VARIABLES.len(), 5);
//! ```
//!
//! Value references must be unique across the whole table (no aliases), so that a message can name
//! the variable behind any value reference.
//!
//! # Causality, variability and initial (FMI 2.0, table in section 2.2.7)
//!
//! | causality           | variability          | initial (default first)           | start          |
//! |---------------------|----------------------|-----------------------------------|----------------|
//! | parameter           | fixed, tunable       | exact                             | required       |
//! | calculatedParameter | fixed, tunable       | calculated, approx                | approx only    |
//! | input               | discrete, continuous | (no initial attribute)            | required       |
//! | output              | constant             | exact                             | required       |
//! | output              | discrete, continuous | calculated, exact, approx         | exact/approx   |
//! | local               | constant             | exact                             | required       |
//! | local               | fixed, tunable       | calculated, approx                | approx only    |
//! | local               | discrete, continuous | calculated, exact, approx         | exact/approx   |
//!
//! Only Real variables may be continuous. [`validate_table`] checks all of this.

use std::collections::HashSet;
use std::fmt;

use crate::ffi::ValueReference;
use crate::model::ModelInfo;
use crate::state::State;
use crate::units;

/// `causality` of a scalar variable. (`independent` is deliberately missing: FMI Library based
/// tools complain about an independent time variable in co-simulation FMUs.)
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// Set by the user before or during initialisation (or at any time when tunable).
    Parameter,
    /// Computed by the FMU from parameters during initialisation.
    CalculatedParameter,
    /// Set by the master at every communication point.
    Input,
    /// Read by the master.
    Output,
    /// Internal, readable for inspection.
    Local,
}

/// `variability` of a scalar variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    /// Never changes.
    Constant,
    /// Fixed after initialisation.
    Fixed,
    /// May be changed between steps (parameters only).
    Tunable,
    /// Changes only at communication points or events.
    Discrete,
    /// May change continuously (Real only).
    Continuous,
}

/// `initial`: how the start value is to be understood.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Initial {
    /// The start value is the value.
    Exact,
    /// The start value is a guess the FMU may change during initialisation.
    Approx,
    /// The FMU computes the value; no start value.
    Calculated,
}

impl Causality {
    /// The XML attribute value.
    pub const fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

impl Variability {
    /// The XML attribute value.
    pub const fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

impl Initial {
    /// The XML attribute value.
    pub const fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

/// One item of an [`Enumeration`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnumItem {
    /// Item name, e.g. `"rchp"`.
    pub name: &'static str,
    /// The integer that `fmi2GetInteger`/`fmi2SetInteger` exchange.
    pub value: i32,
    /// Human-readable meaning (may be empty).
    pub description: &'static str,
}

/// An enumeration type, written to `TypeDefinitions` as a `SimpleType`. Variables of this type
/// are read and written with `fmi2GetInteger`/`fmi2SetInteger`; the layer rejects values that are
/// not an item.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Enumeration {
    /// Type name (unique in the FMU).
    pub name: &'static str,
    /// Human-readable meaning (may be empty).
    pub description: &'static str,
    /// The items, at least one.
    pub items: &'static [EnumItem],
}

impl Enumeration {
    /// The item with this value.
    pub fn item(&self, value: i32) -> Option<&EnumItem> {
        self.items.iter().find(|item| item.value == value)
    }

    fn items_text(&self) -> String {
        let items: Vec<String> = self
            .items
            .iter()
            .map(|i| format!("{} {}", i.value, i.name))
            .collect();
        items.join(", ")
    }
}

/// The FMI base type of a variable, i.e. which `fmi2Get*`/`fmi2Set*` family reads and writes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaseType {
    /// `fmi2Real`
    Real,
    /// `fmi2Integer` (also enumerations)
    Integer,
    /// `fmi2Boolean`
    Boolean,
    /// `fmi2String`
    String,
}

impl fmt::Display for BaseType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
            BaseType::Boolean => "Boolean",
            BaseType::String => "String",
        })
    }
}

/// The type of a variable with its start value and attributes. `start: None` means "no start
/// value", as required for `initial = calculated`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Type {
    /// `<Real>`
    Real {
        /// `start`
        start: Option<f64>,
        /// `unit`, a name from the unit table ([`units::UNITS`] or [`ModelInfo::extra_units`]).
        unit: Option<&'static str>,
        /// `min`: smaller values are rejected by `fmi2SetReal`.
        min: Option<f64>,
        /// `max`: larger values are rejected by `fmi2SetReal`.
        max: Option<f64>,
    },
    /// `<Integer>`
    Integer {
        /// `start`
        start: Option<i32>,
        /// `min`
        min: Option<i32>,
        /// `max`
        max: Option<i32>,
    },
    /// `<Boolean>`
    Boolean {
        /// `start`
        start: Option<bool>,
    },
    /// `<String>`
    String {
        /// `start`
        start: Option<&'static str>,
    },
    /// `<Enumeration declaredType=...>`
    Enumeration {
        /// `start`: one of the items' values.
        start: Option<i32>,
        /// The declared type.
        enumeration: &'static Enumeration,
    },
}

impl Type {
    /// A Real without start value (for `initial = calculated`).
    pub const REAL: Type = Type::Real {
        start: None,
        unit: None,
        min: None,
        max: None,
    };
    /// An Integer without start value.
    pub const INTEGER: Type = Type::Integer {
        start: None,
        min: None,
        max: None,
    };
    /// A Boolean without start value.
    pub const BOOLEAN: Type = Type::Boolean { start: None };
    /// A String without start value.
    pub const STRING: Type = Type::String { start: None };

    /// A Real with this start value.
    pub const fn real(start: f64) -> Type {
        Type::Real {
            start: Some(start),
            unit: None,
            min: None,
            max: None,
        }
    }

    /// An Integer with this start value.
    pub const fn integer(start: i32) -> Type {
        Type::Integer {
            start: Some(start),
            min: None,
            max: None,
        }
    }

    /// A Boolean with this start value.
    pub const fn boolean(start: bool) -> Type {
        Type::Boolean { start: Some(start) }
    }

    /// A String with this start value.
    pub const fn string(start: &'static str) -> Type {
        Type::String { start: Some(start) }
    }

    /// An enumeration value with this start value.
    pub const fn enumeration(enumeration: &'static Enumeration, start: i32) -> Type {
        Type::Enumeration {
            start: Some(start),
            enumeration,
        }
    }

    /// Sets the unit of a Real (panics, at compile time in a `static`, on other types).
    pub const fn unit(self, unit: &'static str) -> Type {
        match self {
            Type::Real {
                start, min, max, ..
            } => Type::Real {
                start,
                unit: Some(unit),
                min,
                max,
            },
            _ => panic!("Type::unit applies to Real only"),
        }
    }

    /// Sets the minimum of a Real (panics on other types).
    pub const fn min(self, min: f64) -> Type {
        match self {
            Type::Real {
                start, unit, max, ..
            } => Type::Real {
                start,
                unit,
                min: Some(min),
                max,
            },
            _ => panic!("Type::min applies to Real only"),
        }
    }

    /// Sets the maximum of a Real (panics on other types).
    pub const fn max(self, max: f64) -> Type {
        match self {
            Type::Real {
                start, unit, min, ..
            } => Type::Real {
                start,
                unit,
                min,
                max: Some(max),
            },
            _ => panic!("Type::max applies to Real only"),
        }
    }

    /// Which `fmi2Get*`/`fmi2Set*` family this type belongs to.
    pub const fn base_type(&self) -> BaseType {
        match self {
            Type::Real { .. } => BaseType::Real,
            Type::Integer { .. } | Type::Enumeration { .. } => BaseType::Integer,
            Type::Boolean { .. } => BaseType::Boolean,
            Type::String { .. } => BaseType::String,
        }
    }

    /// Whether a start value is given.
    pub const fn has_start(&self) -> bool {
        match self {
            Type::Real { start, .. } => start.is_some(),
            Type::Integer { start, .. } | Type::Enumeration { start, .. } => start.is_some(),
            Type::Boolean { start } => start.is_some(),
            Type::String { start } => start.is_some(),
        }
    }

    /// The unit of a Real, if any.
    pub const fn unit_name(&self) -> Option<&'static str> {
        match self {
            Type::Real { unit, .. } => *unit,
            _ => None,
        }
    }
}

/// One scalar variable of the FMU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variable {
    /// Unique name (`variableNamingConvention="flat"`).
    pub name: &'static str,
    /// Unique value reference.
    pub value_reference: ValueReference,
    /// Human-readable meaning, with the unit where it helps (may be empty).
    pub description: &'static str,
    /// `causality`
    pub causality: Causality,
    /// `variability`
    pub variability: Variability,
    /// `initial`; `None` means the FMI default for the causality and variability.
    pub initial: Option<Initial>,
    /// Type, start value and attributes.
    pub ty: Type,
    /// Outputs only: value references of the inputs this output depends on *directly* within one
    /// communication point (direct feedthrough). Empty: none. Written to
    /// `ModelStructure/Outputs/Unknown@dependencies`.
    pub depends_on: &'static [ValueReference],
}

impl Variable {
    const fn new(
        value_reference: ValueReference,
        name: &'static str,
        causality: Causality,
        variability: Variability,
        ty: Type,
    ) -> Variable {
        Variable {
            name,
            value_reference,
            description: "",
            causality,
            variability,
            initial: None,
            ty,
            depends_on: &[],
        }
    }

    /// Discrete for non-Real types, which cannot be continuous.
    const fn time_varying(ty: &Type) -> Variability {
        match ty {
            Type::Real { .. } => Variability::Continuous,
            _ => Variability::Discrete,
        }
    }

    /// A fixed parameter (make it tunable with [`Variable::tunable`]).
    pub const fn parameter(
        value_reference: ValueReference,
        name: &'static str,
        ty: Type,
    ) -> Variable {
        Variable::new(
            value_reference,
            name,
            Causality::Parameter,
            Variability::Fixed,
            ty,
        )
    }

    /// A fixed calculated parameter, computed by the FMU during initialisation.
    pub const fn calculated_parameter(
        value_reference: ValueReference,
        name: &'static str,
        ty: Type,
    ) -> Variable {
        Variable::new(
            value_reference,
            name,
            Causality::CalculatedParameter,
            Variability::Fixed,
            ty,
        )
    }

    /// An input: continuous if Real, discrete otherwise.
    pub const fn input(value_reference: ValueReference, name: &'static str, ty: Type) -> Variable {
        Variable::new(
            value_reference,
            name,
            Causality::Input,
            Variable::time_varying(&ty),
            ty,
        )
    }

    /// An output: continuous if Real, discrete otherwise; `initial = calculated` by default.
    pub const fn output(value_reference: ValueReference, name: &'static str, ty: Type) -> Variable {
        Variable::new(
            value_reference,
            name,
            Causality::Output,
            Variable::time_varying(&ty),
            ty,
        )
    }

    /// A local variable: continuous if Real, discrete otherwise.
    pub const fn local(value_reference: ValueReference, name: &'static str, ty: Type) -> Variable {
        Variable::new(
            value_reference,
            name,
            Causality::Local,
            Variable::time_varying(&ty),
            ty,
        )
    }

    /// Makes the variable tunable.
    pub const fn tunable(self) -> Variable {
        self.variability(Variability::Tunable)
    }

    /// Sets the variability.
    pub const fn variability(mut self, variability: Variability) -> Variable {
        self.variability = variability;
        self
    }

    /// Sets `initial` explicitly.
    pub const fn initial(mut self, initial: Initial) -> Variable {
        self.initial = Some(initial);
        self
    }

    /// Sets the description.
    pub const fn description(mut self, description: &'static str) -> Variable {
        self.description = description;
        self
    }

    /// Declares the inputs (by value reference) this output depends on directly.
    pub const fn depends_on(mut self, inputs: &'static [ValueReference]) -> Variable {
        self.depends_on = inputs;
        self
    }

    /// `initial` as given, or the FMI 2.0 default for the causality and variability. `None` for
    /// inputs, which have no `initial` attribute.
    pub const fn effective_initial(&self) -> Option<Initial> {
        if self.initial.is_some() {
            return self.initial;
        }
        match (self.causality, self.variability) {
            (Causality::Input, _) => None,
            (Causality::Parameter, _) | (_, Variability::Constant) => Some(Initial::Exact),
            _ => Some(Initial::Calculated),
        }
    }

    /// "'name' (causality, variability)", for messages.
    pub(crate) fn describe(&self) -> String {
        format!(
            "'{}' ({}, {})",
            self.name,
            self.causality.as_str(),
            self.variability.as_str()
        )
    }

    /// Whether `fmi2Set*` may write this variable in `state` (FMI 2.0 CS state machine footnotes:
    /// before initialisation variables with initial exact/approx, during it those with initial
    /// exact, after it only tunable parameters; inputs always). Outputs, calculated parameters and
    /// constants are never settable.
    pub(crate) fn check_settable(&self, state: State) -> Result<(), String> {
        let never = match (self.causality, self.variability) {
            (Causality::Output, _) => Some("outputs are computed by the FMU"),
            (Causality::CalculatedParameter, _) => {
                Some("calculated parameters are computed by the FMU")
            }
            (_, Variability::Constant) => Some("constants never change"),
            _ => None,
        };
        if let Some(reason) = never {
            return Err(format!("{} cannot be set: {reason}", self.describe()));
        }
        if self.causality == Causality::Input {
            return Ok(());
        }
        let initial = self.effective_initial();
        let (allowed, rule) = match state {
            State::Instantiated => (
                matches!(initial, Some(Initial::Exact | Initial::Approx)),
                "before initialization only inputs and variables with initial exact or approx can be set",
            ),
            State::InitializationMode => (
                initial == Some(Initial::Exact),
                "in initialization mode only inputs and variables with initial exact can be set",
            ),
            _ => (
                self.causality == Causality::Parameter && self.variability == Variability::Tunable,
                "after initialization only inputs and tunable parameters can be set",
            ),
        };
        if allowed {
            Ok(())
        } else {
            Err(format!(
                "cannot set {} in state {state}: {rule}",
                self.describe()
            ))
        }
    }

    /// Rejects NaN, infinities and values outside `[min, max]`.
    pub(crate) fn check_real(&self, value: f64) -> Result<(), String> {
        if !value.is_finite() {
            return Err(format!(
                "{} = {value}: the value must be finite",
                self.describe()
            ));
        }
        if let Type::Real { min, max, unit, .. } = self.ty {
            // Formatted only on the error paths: setting a value must not allocate.
            let unit = || unit.map(|u| format!(" {u}")).unwrap_or_default();
            if let Some(min) = min.filter(|&min| value < min) {
                let unit = unit();
                return Err(format!(
                    "{} = {value}{unit} is below its minimum {min}{unit}",
                    self.describe()
                ));
            }
            if let Some(max) = max.filter(|&max| value > max) {
                let unit = unit();
                return Err(format!(
                    "{} = {value}{unit} is above its maximum {max}{unit}",
                    self.describe()
                ));
            }
        }
        Ok(())
    }

    /// Rejects values outside `[min, max]` and values that are not an enumeration item.
    pub(crate) fn check_integer(&self, value: i32) -> Result<(), String> {
        match self.ty {
            Type::Integer { min: Some(min), .. } if value < min => Err(format!(
                "{} = {value} is below its minimum {min}",
                self.describe()
            )),
            Type::Integer { max: Some(max), .. } if value > max => Err(format!(
                "{} = {value} is above its maximum {max}",
                self.describe()
            )),
            Type::Enumeration { enumeration, .. } if enumeration.item(value).is_none() => {
                Err(format!(
                    "{} = {value} is not an item of enumeration {} ({})",
                    self.describe(),
                    enumeration.name,
                    enumeration.items_text()
                ))
            }
            _ => Ok(()),
        }
    }
}

/// A variable table that breaks the FMI 2.0 rules, with every problem found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid FMI variable table or model info of '{model_identifier}':\n  - {}", .problems.join("\n  - "))]
pub struct TableError {
    /// `Model::MODEL_IDENTIFIER`
    pub model_identifier: &'static str,
    /// One sentence per problem.
    pub problems: Vec<String>,
}

/// Checks a model's table and info against the FMI 2.0 rules (see the module docs) and this
/// layer's own (unique value references, declared units, outputs depending on inputs only, C
/// identifier as model identifier, text without control characters).
pub fn validate_table(
    model_identifier: &'static str,
    info: &ModelInfo,
    variables: &[Variable],
) -> Result<(), TableError> {
    let mut problems = Vec::new();
    check_info(model_identifier, info, &mut problems);
    let mut names = HashSet::new();
    let mut references = HashSet::new();
    for v in variables {
        if !names.insert(v.name) {
            problems.push(format!("variable name '{}' is used twice", v.name));
        }
        if !references.insert(v.value_reference) {
            problems.push(format!(
                "value reference {} of '{}' is used twice",
                v.value_reference, v.name
            ));
        }
        check_variable(v, info, &mut problems);
        check_dependencies(v, variables, &mut problems);
    }
    check_enumerations(variables, &mut problems);
    if problems.is_empty() {
        Ok(())
    } else {
        Err(TableError {
            model_identifier,
            problems,
        })
    }
}

fn check_text(what: &str, text: &str, problems: &mut Vec<String>) {
    if text.chars().any(char::is_control) {
        problems.push(format!("{what} {text:?} contains a control character"));
    }
}

fn check_info(model_identifier: &str, info: &ModelInfo, problems: &mut Vec<String>) {
    let mut chars = model_identifier.chars();
    let is_c_identifier = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !is_c_identifier {
        problems.push(format!(
            "model identifier {model_identifier:?} is not a C identifier"
        ));
    }
    check_text("model name", info.model_name, problems);
    check_text("model description", info.description, problems);
    check_text("model version", info.version, problems);
    let experiment = &info.default_experiment;
    if !experiment.start_time.is_finite() {
        problems.push("default experiment start time must be finite".into());
    }
    if let Some(stop) = experiment
        .stop_time
        .filter(|&stop| !(stop.is_finite() && stop > experiment.start_time))
    {
        problems.push(format!(
            "default experiment stop time {stop} must be finite and after the start time"
        ));
    }
    for (what, value) in [
        ("tolerance", experiment.tolerance),
        ("step size", experiment.step_size),
    ] {
        if let Some(value) = value.filter(|&v| !(v.is_finite() && v > 0.0)) {
            problems.push(format!(
                "default experiment {what} {value} must be finite and > 0"
            ));
        }
    }
    for unit in info.extra_units {
        check_text("unit name", unit.name, problems);
        if units::UNITS.iter().any(|u| u.name == unit.name) {
            problems.push(format!(
                "extra unit '{}' is already in the layer's unit table",
                unit.name
            ));
        }
    }
}

fn check_variable(v: &Variable, info: &ModelInfo, problems: &mut Vec<String>) {
    let name = v.name;
    if name.is_empty() {
        problems.push(format!(
            "value reference {} has an empty name",
            v.value_reference
        ));
    }
    check_text("variable name", name, problems);
    check_text("description", v.description, problems);

    use Causality as C;
    use Variability as V;
    let variability_ok = match v.causality {
        C::Parameter | C::CalculatedParameter => matches!(v.variability, V::Fixed | V::Tunable),
        C::Input => matches!(v.variability, V::Discrete | V::Continuous),
        C::Output => !matches!(v.variability, V::Fixed | V::Tunable),
        C::Local => true,
    };
    if !variability_ok {
        problems.push(format!(
            "{}: this combination of causality and variability is not allowed",
            v.describe()
        ));
    }
    if v.variability == V::Continuous && v.ty.base_type() != BaseType::Real {
        problems.push(format!(
            "{}: only Real variables can be continuous",
            v.describe()
        ));
    }

    let initial = v.effective_initial();
    let initial_ok = match (v.causality, v.variability, initial) {
        (C::Input, _, initial) => initial.is_none(),
        (C::Parameter, _, initial) | (_, V::Constant, initial) => initial == Some(Initial::Exact),
        (C::CalculatedParameter, _, initial) | (C::Local, V::Fixed | V::Tunable, initial) => {
            matches!(initial, Some(Initial::Calculated | Initial::Approx))
        }
        _ => true,
    };
    if !initial_ok {
        let given = v.initial.map_or("none", Initial::as_str);
        problems.push(format!(
            "{}: initial {given} is not allowed for this causality and variability",
            v.describe()
        ));
    }

    let needs_start =
        v.causality == C::Input || matches!(initial, Some(Initial::Exact | Initial::Approx));
    if needs_start && !v.ty.has_start() {
        problems.push(format!("{} needs a start value", v.describe()));
    }
    if !needs_start && v.ty.has_start() {
        problems.push(format!(
            "{} has initial calculated and must not have a start value",
            v.describe()
        ));
    }
    check_type(v, info, problems);
}

/// `min <= start <= max` where given.
fn check_range<T: PartialOrd + fmt::Display + Copy>(
    d: &str,
    start: Option<T>,
    min: Option<T>,
    max: Option<T>,
    problems: &mut Vec<String>,
) {
    if let (Some(min), Some(max)) = (min, max)
        && min > max
    {
        problems.push(format!("{d}: min {min} > max {max}"));
    }
    if let Some(start) = start
        && (min.is_some_and(|min| start < min) || max.is_some_and(|max| start > max))
    {
        problems.push(format!("{d}: start {start} is outside [min, max]"));
    }
}

fn check_type(v: &Variable, info: &ModelInfo, problems: &mut Vec<String>) {
    let d = v.describe();
    match v.ty {
        Type::Real {
            start,
            unit,
            min,
            max,
        } => {
            for (what, value) in [("start", start), ("min", min), ("max", max)] {
                if let Some(value) = value.filter(|x| !x.is_finite()) {
                    problems.push(format!("{d}: {what} = {value} is not finite"));
                }
            }
            check_range(&d, start, min, max, problems);
            if let Some(unit) = unit
                && units::find(unit, info.extra_units).is_none()
            {
                problems.push(format!("{d}: unit '{unit}' is neither in the layer's unit table nor in ModelInfo::extra_units"));
            }
        }
        Type::Integer { start, min, max } => check_range(&d, start, min, max, problems),
        Type::Enumeration {
            start: Some(start),
            enumeration,
        } if enumeration.item(start).is_none() => {
            problems.push(format!(
                "{d}: start {start} is not an item of enumeration {}",
                enumeration.name
            ));
        }
        Type::String { start: Some(start) } if start.contains('\0') => {
            problems.push(format!("{d}: start value contains a NUL character"));
        }
        _ => {}
    }
}

fn check_dependencies(v: &Variable, variables: &[Variable], problems: &mut Vec<String>) {
    if v.causality != Causality::Output && !v.depends_on.is_empty() {
        problems.push(format!(
            "{}: only outputs declare dependencies",
            v.describe()
        ));
    }
    let mut seen = HashSet::new();
    for &vr in v.depends_on {
        if !seen.insert(vr) {
            problems.push(format!(
                "{}: depends on value reference {vr} twice",
                v.describe()
            ));
        }
        match variables.iter().find(|d| d.value_reference == vr) {
            Some(d) if d.causality == Causality::Input => {}
            Some(d) => problems.push(format!(
                "{}: depends on {}, which is not an input",
                v.describe(),
                d.describe()
            )),
            None => problems.push(format!(
                "{}: depends on unknown value reference {vr}",
                v.describe()
            )),
        }
    }
}

fn check_enumerations(variables: &[Variable], problems: &mut Vec<String>) {
    let mut checked: Vec<&Enumeration> = Vec::new();
    for v in variables {
        let Type::Enumeration { enumeration, .. } = v.ty else {
            continue;
        };
        if let Some(other) = checked.iter().find(|e| e.name == enumeration.name) {
            if *other != enumeration {
                problems.push(format!(
                    "two different enumerations are named '{}'",
                    enumeration.name
                ));
            }
            continue;
        }
        checked.push(enumeration);
        check_text("enumeration name", enumeration.name, problems);
        if enumeration.name.is_empty() {
            problems.push(format!("the enumeration of '{}' has an empty name", v.name));
        }
        if enumeration.items.is_empty() {
            problems.push(format!("enumeration '{}' has no items", enumeration.name));
        }
        let mut names = HashSet::new();
        let mut values = HashSet::new();
        for item in enumeration.items {
            check_text("enumeration item", item.name, problems);
            if item.name.is_empty() || !names.insert(item.name) || !values.insert(item.value) {
                problems.push(format!(
                    "enumeration '{}': item '{}' = {} is empty or not unique",
                    enumeration.name, item.name, item.value
                ));
            }
        }
    }
}

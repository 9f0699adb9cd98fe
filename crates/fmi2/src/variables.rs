//! The description of one FMI scalar variable ([`Variable`]: name, causality, variability,
//! initial, type with start value and attributes, direct dependencies) and the runtime checks that
//! follow from it. A model lists its variables, each with the code that reads and writes it, in a
//! [`crate::Table`]; the table assigns the value references (the position in the table) and is the
//! single source for `fmi2Get*`/`fmi2Set*` and for `modelDescription.xml`.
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

use std::fmt;

use crate::ffi::ValueReference;
use crate::state::State;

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
        /// `unit`, a name from the unit table ([`crate::units::UNITS`] or
        /// [`ModelInfo::extra_units`](crate::ModelInfo::extra_units))..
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

    /// An Integer with this start value and range `[min, max]` (the layer rejects values outside).
    /// A setting with a few meanings is best an Integer with a range and its meanings in the
    /// description: masters such as libcosim and Ecos ignore Enumeration variables.
    pub const fn integer_in(start: i32, min: i32, max: i32) -> Type {
        Type::Integer {
            start: Some(start),
            min: Some(min),
            max: Some(max),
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
    /// Value reference: the variable's position in its [`crate::Table`], assigned by the table
    /// (0 until then).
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
    /// Outputs only: names of the inputs this output depends on *directly* within one
    /// communication point (direct feedthrough). Empty: none. Written to
    /// `ModelStructure/Outputs/Unknown@dependencies`.
    pub depends_on: &'static [&'static str],
}

impl Variable {
    const fn new(
        name: &'static str,
        causality: Causality,
        variability: Variability,
        ty: Type,
    ) -> Variable {
        Variable {
            name,
            value_reference: 0,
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
    pub const fn parameter(name: &'static str, ty: Type) -> Variable {
        Variable::new(name, Causality::Parameter, Variability::Fixed, ty)
    }

    /// A fixed calculated parameter, computed by the FMU during initialisation.
    pub const fn calculated_parameter(name: &'static str, ty: Type) -> Variable {
        Variable::new(name, Causality::CalculatedParameter, Variability::Fixed, ty)
    }

    /// An input: continuous if Real, discrete otherwise.
    pub const fn input(name: &'static str, ty: Type) -> Variable {
        Variable::new(name, Causality::Input, Variable::time_varying(&ty), ty)
    }

    /// An output: continuous if Real, discrete otherwise; `initial = calculated` by default.
    pub const fn output(name: &'static str, ty: Type) -> Variable {
        Variable::new(name, Causality::Output, Variable::time_varying(&ty), ty)
    }

    /// A local variable: continuous if Real, discrete otherwise.
    pub const fn local(name: &'static str, ty: Type) -> Variable {
        Variable::new(name, Causality::Local, Variable::time_varying(&ty), ty)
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

    /// Declares the inputs (by name) this output depends on directly.
    pub const fn depends_on(mut self, inputs: &'static [&'static str]) -> Variable {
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
    #[inline]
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
            let r = crate::readable;
            if let Some(min) = min.filter(|&min| value < min) {
                let unit = unit();
                return Err(format!(
                    "{} = {}{unit} is below its minimum {}{unit}",
                    self.describe(),
                    r(value),
                    r(min)
                ));
            }
            if let Some(max) = max.filter(|&max| value > max) {
                let unit = unit();
                return Err(format!(
                    "{} = {}{unit} is above its maximum {}{unit}",
                    self.describe(),
                    r(value),
                    r(max)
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

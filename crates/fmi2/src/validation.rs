//! [`validate_table`]: the FMI 2.0 rules for a variable table and its model info (see the table in
//! [`crate::variables`]), and this layer's own.

use std::collections::HashSet;
use std::fmt;

use crate::info::ModelInfo;
use crate::units;
use crate::variables::{BaseType, Causality, Enumeration, Initial, Type, Variability, Variable};

/// A variable table that breaks the FMI 2.0 rules, with every problem found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid FMI variable table or model info of '{model_identifier}':\n  - {}", .problems.join("\n  - "))]
pub struct TableError {
    /// `ModelInfo::identifier`
    pub model_identifier: &'static str,
    /// One sentence per problem.
    pub problems: Vec<String>,
}

/// Checks a model's table and info against the FMI 2.0 rules (see the module docs) and this
/// layer's own (unique value references, declared units, outputs depending on inputs only, C
/// identifier as model identifier, text without control characters).
pub fn validate_table(info: &ModelInfo, variables: &[Variable]) -> Result<(), TableError> {
    let mut problems = Vec::new();
    check_info(info, &mut problems);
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
            model_identifier: info.identifier,
            problems,
        })
    }
}

fn check_text(what: &str, text: &str, problems: &mut Vec<String>) {
    if text.chars().any(char::is_control) {
        problems.push(format!("{what} {text:?} contains a control character"));
    }
}

fn check_info(info: &ModelInfo, problems: &mut Vec<String>) {
    let model_identifier = info.identifier;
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
    for &name in v.depends_on {
        if !seen.insert(name) {
            problems.push(format!("{}: depends on '{name}' twice", v.describe()));
        }
        match variables.iter().find(|d| d.name == name) {
            Some(d) if d.causality == Causality::Input => {}
            Some(d) => problems.push(format!(
                "{}: depends on {}, which is not an input",
                v.describe(),
                d.describe()
            )),
            None => problems.push(format!(
                "{}: depends on '{name}', which is not a variable",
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

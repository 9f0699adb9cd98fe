//! `modelDescription.xml` for FMI 2.0 Co-Simulation, generated from [`Model::model_info`] and
//! [`Model::table`], and the GUID derived from it.
//!
//! Element order follows the FMI 2.0 XSD (which fmpy enforces): CoSimulation, UnitDefinitions,
//! TypeDefinitions, LogCategories, DefaultExperiment, ModelVariables, ModelStructure. Elements with
//! nothing to list are left out (the XSD requires at least one child where they appear).
//! `<Unknown index>` is the 1-based position in ModelVariables; Outputs lists every output with
//! the indices of the inputs it depends on directly; InitialUnknowns lists the outputs with
//! initial approx or calculated and the calculated parameters.

use std::borrow::Cow;
use std::io;

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, Event};

use crate::hash::fnv1a_128;
use crate::logging::{Category, LOG_ALL, LOG_ALL_DESCRIPTION};
use crate::model::Model;
use crate::table::Table;
use crate::units;
use crate::validation::{TableError, validate_table};
use crate::variables::{Causality, Enumeration, Initial, Type, Variable};

/// Checks `M`'s table and model info: [`validate_table`] and the table's own [`crate::Table::problems`].
pub fn validate<M: Model>() -> Result<(), TableError> {
    validate_of(M::table())
}

/// [`validate`] for one table of `M` (a model whose table depends on its resources has several).
pub fn validate_of<M: Model>(table: &Table<M, M::Outputs>) -> Result<(), TableError> {
    let mut problems = match validate_table(table.info(), table.variables()) {
        Ok(()) => Vec::new(),
        Err(e) => e.problems,
    };
    problems.extend(table.problems());
    if problems.is_empty() {
        Ok(())
    } else {
        Err(TableError {
            model_identifier: table.info().identifier,
            problems,
        })
    }
}

/// The complete `modelDescription.xml` of `M`, GUID included.
pub fn model_description<M: Model>() -> Result<String, TableError> {
    model_description_of(M::table())
}

/// [`model_description`] for one table of `M` (see [`Model::table_for`]).
pub fn model_description_of<M: Model>(table: &Table<M, M::Outputs>) -> Result<String, TableError> {
    let guid = guid_of(table)?;
    Ok(write_xml(table, &guid))
}

/// The GUID of `M`: an FNV-1a 128-bit hash of its model description written without GUID,
/// formatted as an RFC 9562 version-8 UUID in braces. Any change to the table or the model info
/// changes it; `fmi2Instantiate` rejects a host that passes another.
pub fn guid<M: Model>() -> Result<String, TableError> {
    guid_of(M::table())
}

/// [`guid`] for one table of `M` (see [`Model::table_for`]).
pub fn guid_of<M: Model>(table: &Table<M, M::Outputs>) -> Result<String, TableError> {
    validate_of(table)?;
    let hash = fnv1a_128(write_xml(table, "").as_bytes());
    // Version 8 (custom) and the RFC variant bits.
    let hash = (hash & !(0xf << 76) & !(0b11 << 62)) | (0x8 << 76) | (0b10 << 62);
    let hex = format!("{hash:032x}");
    Ok(format!(
        "{{{}-{}-{}-{}-{}}}",
        &hex[..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..]
    ))
}

/// `{:?}` of an f64 is the shortest string that reads back to the same bits ("0.5", "1e-7"), and
/// an xs:double.
fn real(x: f64) -> String {
    format!("{x:?}")
}

type Attributes<'a> = Vec<(&'static str, Cow<'a, str>)>;

fn element<W: io::Write>(
    w: &mut Writer<W>,
    name: &str,
    attributes: &Attributes<'_>,
) -> io::Result<()> {
    w.create_element(name)
        .with_attributes(attributes.iter().map(|(k, v)| (*k, v.as_ref())))
        .write_empty()?;
    Ok(())
}

fn element_with<W: io::Write>(
    w: &mut Writer<W>,
    name: &str,
    attributes: &Attributes<'_>,
    content: impl FnOnce(&mut Writer<W>) -> io::Result<()>,
) -> io::Result<()> {
    w.create_element(name)
        .with_attributes(attributes.iter().map(|(k, v)| (*k, v.as_ref())))
        .write_inner_content(content)?;
    Ok(())
}

fn push_if(attributes: &mut Attributes<'_>, key: &'static str, value: Option<String>) {
    if let Some(value) = value {
        attributes.push((key, value.into()));
    }
}

fn write_xml<M: Model>(table: &Table<M, M::Outputs>, guid: &str) -> String {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    write_document(table, &mut w, guid).expect("writing XML to a Vec cannot fail");
    String::from_utf8(w.into_inner()).expect("quick-xml writes UTF-8")
}

fn write_document<M: Model, W: io::Write>(
    table: &Table<M, M::Outputs>,
    w: &mut Writer<W>,
    guid: &str,
) -> io::Result<()> {
    let info = table.info();
    let variables = table.variables();
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    let mut root: Attributes = vec![
        ("fmiVersion", "2.0".into()),
        ("modelName", info.identifier.into()),
        ("guid", guid.into()),
    ];
    if !info.description.is_empty() {
        root.push(("description", info.description.into()));
    }
    root.extend([
        ("version", info.version.into()),
        ("generationTool", "marths".into()),
        ("variableNamingConvention", "flat".into()),
        ("numberOfEventIndicators", "0".into()),
    ]);
    element_with(w, "fmiModelDescription", &root, |w| {
        let bool_str = |b: bool| Cow::Borrowed(if b { "true" } else { "false" });
        element(
            w,
            "CoSimulation",
            &vec![
                ("modelIdentifier", info.identifier.into()),
                ("needsExecutionTool", "false".into()),
                (
                    "canHandleVariableCommunicationStepSize",
                    bool_str(info.steps.can_handle_variable_communication_step_size()),
                ),
                ("canInterpolateInputs", "false".into()),
                ("canBeInstantiatedOnlyOncePerProcess", "false".into()),
                ("canNotUseMemoryManagementFunctions", "true".into()),
                ("canGetAndSetFMUstate", "true".into()),
                ("canSerializeFMUstate", "true".into()),
            ],
        )?;
        write_units(w, variables, info.extra_units)?;
        write_types(w, variables)?;
        element_with(w, "LogCategories", &vec![], |w| {
            let categories = Category::ALL
                .iter()
                .map(|c| (c.name().to_str().unwrap_or_default(), c.description()));
            for (name, description) in categories.chain([(LOG_ALL, LOG_ALL_DESCRIPTION)]) {
                element(
                    w,
                    "Category",
                    &vec![("name", name.into()), ("description", description.into())],
                )?;
            }
            Ok(())
        })?;
        let experiment = info.default_experiment;
        let mut attributes = vec![("startTime", real(experiment.start_time).into())];
        push_if(&mut attributes, "stopTime", experiment.stop_time.map(real));
        push_if(&mut attributes, "tolerance", experiment.tolerance.map(real));
        push_if(&mut attributes, "stepSize", experiment.step_size.map(real));
        element(w, "DefaultExperiment", &attributes)?;
        element_with(w, "ModelVariables", &vec![], |w| {
            variables.iter().try_for_each(|v| write_variable(w, v))
        })?;
        write_structure(w, variables)
    })
}

fn write_units<W: io::Write>(
    w: &mut Writer<W>,
    variables: &[Variable],
    extra: &[units::Unit],
) -> io::Result<()> {
    let mut used: Vec<&units::Unit> = Vec::new();
    for unit in variables.iter().filter_map(|v| v.ty.unit_name()) {
        let unit = units::find(unit, extra).expect("validated: every unit is defined");
        if !used.contains(&unit) {
            used.push(unit);
        }
    }
    if used.is_empty() {
        return Ok(());
    }
    element_with(w, "UnitDefinitions", &vec![], |w| {
        for unit in used {
            element_with(w, "Unit", &vec![("name", unit.name.into())], |w| {
                let base = unit.base;
                let mut attributes: Attributes = base
                    .exponents()
                    .into_iter()
                    .filter(|&(_, e)| e != 0)
                    .map(|(k, e)| (k, e.to_string().into()))
                    .collect();
                push_if(
                    &mut attributes,
                    "factor",
                    (base.factor != 1.0).then(|| real(base.factor)),
                );
                push_if(
                    &mut attributes,
                    "offset",
                    (base.offset != 0.0).then(|| real(base.offset)),
                );
                element(w, "BaseUnit", &attributes)
            })?;
        }
        Ok(())
    })
}

fn write_types<W: io::Write>(w: &mut Writer<W>, variables: &[Variable]) -> io::Result<()> {
    let mut enumerations: Vec<&Enumeration> = Vec::new();
    for v in variables {
        if let Type::Enumeration { enumeration, .. } = &v.ty
            && !enumerations.iter().any(|e| e.name == enumeration.name)
        {
            enumerations.push(enumeration);
        }
    }
    if enumerations.is_empty() {
        return Ok(());
    }
    element_with(w, "TypeDefinitions", &vec![], |w| {
        for e in enumerations {
            let mut attributes = vec![("name", e.name.into())];
            if !e.description.is_empty() {
                attributes.push(("description", e.description.into()));
            }
            element_with(w, "SimpleType", &attributes, |w| {
                element_with(w, "Enumeration", &vec![], |w| {
                    for item in e.items {
                        let mut attributes = vec![
                            ("name", item.name.into()),
                            ("value", item.value.to_string().into()),
                        ];
                        if !item.description.is_empty() {
                            attributes.push(("description", item.description.into()));
                        }
                        element(w, "Item", &attributes)?;
                    }
                    Ok(())
                })
            })?;
        }
        Ok(())
    })
}

fn write_variable<W: io::Write>(w: &mut Writer<W>, v: &Variable) -> io::Result<()> {
    let mut attributes: Attributes = vec![
        ("name", v.name.into()),
        ("valueReference", v.value_reference.to_string().into()),
    ];
    if !v.description.is_empty() {
        attributes.push(("description", v.description.into()));
    }
    attributes.push(("causality", v.causality.as_str().into()));
    attributes.push(("variability", v.variability.as_str().into()));
    let initial = v.effective_initial();
    push_if(
        &mut attributes,
        "initial",
        initial.map(|i| i.as_str().to_owned()),
    );
    // Validated: start values are given exactly where they are allowed.
    let with_start = initial != Some(Initial::Calculated);
    let start = |s: Option<String>| s.filter(|_| with_start);
    element_with(w, "ScalarVariable", &attributes, |w| {
        let mut typed: Attributes = Vec::new();
        let name = match v.ty {
            Type::Real {
                start: s,
                unit,
                min,
                max,
            } => {
                push_if(&mut typed, "unit", unit.map(str::to_owned));
                push_if(&mut typed, "min", min.map(real));
                push_if(&mut typed, "max", max.map(real));
                push_if(&mut typed, "start", start(s.map(real)));
                "Real"
            }
            Type::Integer { start: s, min, max } => {
                push_if(&mut typed, "min", min.map(|x| x.to_string()));
                push_if(&mut typed, "max", max.map(|x| x.to_string()));
                push_if(&mut typed, "start", start(s.map(|x| x.to_string())));
                "Integer"
            }
            Type::Boolean { start: s } => {
                push_if(&mut typed, "start", start(s.map(|b| b.to_string())));
                "Boolean"
            }
            Type::String { start: s } => {
                push_if(&mut typed, "start", start(s.map(str::to_owned)));
                "String"
            }
            Type::Enumeration {
                start: s,
                enumeration,
            } => {
                typed.push(("declaredType", enumeration.name.into()));
                push_if(&mut typed, "start", start(s.map(|x| x.to_string())));
                "Enumeration"
            }
        };
        element(w, name, &typed)
    })
}

fn write_structure<W: io::Write>(w: &mut Writer<W>, variables: &[Variable]) -> io::Result<()> {
    let index_of = |name: &str| {
        variables
            .iter()
            .position(|v| v.name == name)
            .expect("validated: dependencies exist")
            + 1
    };
    let indexed = || variables.iter().enumerate().map(|(i, v)| (i + 1, v));
    let outputs: Vec<(usize, &Variable)> = indexed()
        .filter(|(_, v)| v.causality == Causality::Output)
        .collect();
    let initial_unknowns: Vec<usize> = indexed()
        .filter(|(_, v)| match v.causality {
            Causality::Output => matches!(
                v.effective_initial(),
                Some(Initial::Approx | Initial::Calculated)
            ),
            Causality::CalculatedParameter => true,
            _ => false,
        })
        .map(|(i, _)| i)
        .collect();
    element_with(w, "ModelStructure", &vec![], |w| {
        if !outputs.is_empty() {
            element_with(w, "Outputs", &vec![], |w| {
                for (index, output) in outputs {
                    let mut dependencies: Vec<usize> = output
                        .depends_on
                        .iter()
                        .map(|&name| index_of(name))
                        .collect();
                    dependencies.sort_unstable();
                    let list: Vec<String> = dependencies.iter().map(usize::to_string).collect();
                    let mut attributes = vec![
                        ("index", index.to_string().into()),
                        ("dependencies", list.join(" ").into()),
                    ];
                    if !list.is_empty() {
                        attributes.push((
                            "dependenciesKind",
                            vec!["dependent"; list.len()].join(" ").into(),
                        ));
                    }
                    element(w, "Unknown", &attributes)?;
                }
                Ok(())
            })?;
        }
        if !initial_unknowns.is_empty() {
            element_with(w, "InitialUnknowns", &vec![], |w| {
                initial_unknowns
                    .iter()
                    .try_for_each(|i| element(w, "Unknown", &vec![("index", i.to_string().into())]))
            })?;
        }
        Ok(())
    })
}

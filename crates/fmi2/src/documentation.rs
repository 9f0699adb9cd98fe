//! [`documentation`]: the FMU's `documentation/index.html`, written from the same table and model
//! info as the model description, around the model's own page fragment
//! ([`crate::ModelInfo::documentation`]: what it models, how to connect it).

use crate::model::Model;
use crate::variables::{Type, Variable};

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Type, start value, unit and range of `v`, as table cells.
fn type_cells(v: &Variable) -> [String; 4] {
    let range = |min: Option<String>, max: Option<String>| match (min, max) {
        (None, None) => String::new(),
        (min, max) => format!(
            "[{}, {}]",
            min.unwrap_or_else(|| "-inf".into()),
            max.unwrap_or_else(|| "inf".into())
        ),
    };
    match v.ty {
        Type::Real {
            start,
            unit,
            min,
            max,
        } => [
            "Real".into(),
            start.map_or_else(String::new, |s| format!("{s:?}")),
            unit.unwrap_or("").into(),
            range(min.map(|m| format!("{m:?}")), max.map(|m| format!("{m:?}"))),
        ],
        Type::Integer { start, min, max } => [
            "Integer".into(),
            start.map_or_else(String::new, |s| s.to_string()),
            String::new(),
            range(min.map(|m| m.to_string()), max.map(|m| m.to_string())),
        ],
        Type::Boolean { start } => [
            "Boolean".into(),
            start.map_or_else(String::new, |s| s.to_string()),
            String::new(),
            String::new(),
        ],
        Type::String { start } => [
            "String".into(),
            start.map_or_else(String::new, |s| format!("\"{s}\"")),
            String::new(),
            String::new(),
        ],
        Type::Enumeration { start, enumeration } => [
            format!("Enumeration {}", enumeration.name),
            start.map_or_else(String::new, |s| {
                format!("{s} ({})", enumeration.item(s).map_or("", |i| i.name))
            }),
            String::new(),
            enumeration
                .items
                .iter()
                .map(|i| format!("{} {}", i.value, i.name))
                .collect::<Vec<_>>()
                .join(", "),
        ],
    }
}

/// `documentation/index.html` of `M`: the model's name, description and version, its page
/// fragment, the FMI facts a tool's user needs (co-simulation, step sizes, default experiment, the
/// `platforms` whose binaries the archive carries) and every variable with causality, type, start
/// value, unit, range, meaning and direct dependencies.
pub fn documentation<M: Model>(platforms: &[&str]) -> String {
    let info = M::table().info();
    let mut rows = String::new();
    for v in M::table().variables() {
        let [ty, start, unit, range] = type_cells(v);
        let cells = [
            format!("<code>{}</code>", escape(v.name)),
            v.causality.as_str().into(),
            v.variability.as_str().into(),
            escape(&ty),
            escape(&start),
            escape(&unit),
            escape(&range),
            escape(v.description),
            escape(&v.depends_on.join(", ")),
        ];
        rows += &format!("<tr><td>{}</td></tr>\n", cells.join("</td><td>"));
    }
    let e = &info.default_experiment;
    let steps = if info.steps.can_handle_variable_communication_step_size() {
        "any communication step size (canHandleVariableCommunicationStepSize = true)"
    } else {
        "communication steps that are a whole number of the sample time \
         (canHandleVariableCommunicationStepSize = false)"
    };
    let optional = |x: Option<f64>| x.map_or_else(|| "none".to_string(), |v| format!("{v} s"));
    let head = [
        "<!DOCTYPE html>".to_string(),
        "<html><head><meta charset=\"utf-8\">".into(),
        format!("<title>{}</title>", escape(info.identifier)),
        "<style>body{font-family:sans-serif;max-width:75em} td,th{vertical-align:top}</style>"
            .into(),
        "</head><body>".into(),
        format!(
            "<h1>{} {}</h1>",
            escape(info.identifier),
            escape(info.version)
        ),
        format!("<p>{}</p>", escape(info.description)),
        format!(
            "<p>FMI 2.0 Co-Simulation, model identifier <code>{}</code>; {steps}. Default experiment: \
             start {} s, stop {}, step {}; binaries for {}.</p>",
            M::table().info().identifier,
            e.start_time,
            optional(e.stop_time),
            optional(e.step_size),
            platforms.join(", ")
        ),
    ];
    let table_head = "<tr><th>name</th><th>causality</th><th>variability</th><th>type</th>\
                      <th>start</th><th>unit</th><th>range</th><th>meaning</th>\
                      <th>depends directly on</th></tr>";
    format!(
        "{}\n{}\n<h2>Variables</h2>\n<table border=\"1\" cellpadding=\"3\">\n{table_head}\n{rows}</table>\n</body></html>\n",
        head.join("\n"),
        info.documentation
    )
}

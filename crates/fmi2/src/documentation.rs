//! [`documentation`]: the FMU's `documentation/index.html`, written from the same table and model
//! info as the model description, around the model's own page fragment
//! ([`crate::ModelInfo::documentation`]: what it models, how to connect it).

use crate::model::Model;
use crate::table::Table;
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

/// The page's stylesheet: readable in a browser and in the narrow panes of tools that show FMU
/// documentation.
const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;\
line-height:1.45;color:#222;max-width:78em;margin:0 auto;padding:0 1.2em 2em}\
h1{font-size:1.6em;margin:.8em 0 .2em}h2{font-size:1.25em;margin-top:1.6em;border-bottom:1px solid #ddd}\
h3{font-size:1.05em;margin:1.2em 0 .4em}code{font-family:ui-monospace,Menlo,Consolas,monospace;\
font-size:.92em}nav{background:#f6f8fa;border:1px solid #e1e4e8;padding:.4em 1em;margin:1em 0}\
nav ul{margin:.2em 0;padding-left:1.2em}table{border-collapse:collapse;margin:.4em 0 1em;\
font-size:.92em}th,td{border:1px solid #d0d7de;padding:.25em .5em;text-align:left;\
vertical-align:top}th{background:#f6f8fa}tbody tr:nth-child(even){background:#fbfbfb}";

/// `text` as an HTML id: lower case, runs of other characters as one `-`.
fn slug(text: &str) -> String {
    let mut s = String::new();
    for c in text.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('-') {
            s.push('-');
        }
    }
    s.trim_matches('-').to_string()
}

/// The model's page fragment with an id on each `<h2>`, and the (id, title) of each.
fn with_section_ids(fragment: &str) -> (String, Vec<(String, String)>) {
    let mut out = String::new();
    let mut sections = Vec::new();
    let mut rest = fragment;
    while let Some(i) = rest.find("<h2>") {
        let Some(j) = rest[i..].find("</h2>") else {
            break;
        };
        let title = &rest[i + 4..i + j];
        let id = slug(title);
        out += &rest[..i];
        out += &format!("<h2 id=\"{id}\">{title}</h2>");
        sections.push((id, title.to_string()));
        rest = &rest[i + j + 5..];
    }
    out += rest;
    (out, sections)
}

/// The causalities in the order the variables tables list them, with their headings.
const GROUPS: [(&str, &str); 5] = [
    ("parameter", "Parameters"),
    ("calculatedParameter", "Calculated parameters"),
    ("input", "Inputs"),
    ("output", "Outputs"),
    ("local", "Local variables"),
];

/// `documentation/index.html` of `M`: the model's name, description and version, a contents list,
/// its page fragment, the FMI facts a tool's user needs (co-simulation, step sizes, default
/// experiment, the `platforms` whose binaries the archive carries) and every variable, grouped by
/// causality, with causality, variability, type, start value, unit, range, meaning and direct
/// dependencies. An HTML5 document with an embedded stylesheet.
pub fn documentation<M: Model>(platforms: &[&str]) -> String {
    documentation_of(M::table(), platforms)
}

/// [`documentation`] for one table of `M` (see [`Model::table_for`]).
pub fn documentation_of<M: Model>(table: &Table<M, M::Outputs>, platforms: &[&str]) -> String {
    let info = table.info();
    let table_head = "<thead><tr><th>name</th><th>causality</th><th>variability</th><th>type</th>\
                      <th>start</th><th>unit</th><th>range</th><th>meaning</th>\
                      <th>depends directly on</th></tr></thead>";
    let mut tables = String::new();
    let mut contents = Vec::new();
    for (causality, heading) in GROUPS {
        let mut rows = String::new();
        let mut n = 0;
        for v in table
            .variables()
            .iter()
            .filter(|v| v.causality.as_str() == causality)
        {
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
            n += 1;
        }
        if n == 0 {
            continue;
        }
        let id = slug(heading);
        contents.push(format!("<li><a href=\"#{id}\">{heading}</a> ({n})</li>"));
        tables += &format!(
            "<h3 id=\"{id}\">{heading}</h3>\n<table>\n{table_head}\n<tbody>\n{rows}</tbody>\n</table>\n"
        );
    }
    let e = &info.default_experiment;
    let steps = if info.steps.can_handle_variable_communication_step_size() {
        "any communication step size (canHandleVariableCommunicationStepSize = true)"
    } else {
        "communication steps that are a whole number of the sample time \
         (canHandleVariableCommunicationStepSize = false)"
    };
    let optional = |x: Option<f64>| x.map_or_else(|| "none".to_string(), |v| format!("{v} s"));
    let (fragment, sections) = with_section_ids(info.documentation);
    let nav: Vec<String> = sections
        .iter()
        .map(|(id, title)| format!("<li><a href=\"#{id}\">{title}</a></li>"))
        .chain(std::iter::once(format!(
            "<li><a href=\"#variables\">Variables</a><ul>{}</ul></li>",
            contents.join("")
        )))
        .collect();
    let head = [
        "<!DOCTYPE html>".to_string(),
        "<html lang=\"en\"><head><meta charset=\"utf-8\">".into(),
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">".into(),
        format!("<title>{}</title>", escape(info.identifier)),
        format!("<style>{STYLE}</style>"),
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
            info.identifier,
            e.start_time,
            optional(e.stop_time),
            optional(e.step_size),
            platforms.join(", ")
        ),
        format!(
            "<nav><strong>Contents</strong><ul>{}</ul></nav>",
            nav.join("")
        ),
    ];
    format!(
        "{}\n<main>\n{fragment}\n<h2 id=\"variables\">Variables</h2>\n{tables}</main>\n</body></html>\n",
        head.join("\n"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_get_ids_for_the_contents() {
        let (html, s) =
            with_section_ids("<p>a</p><h2>What it models</h2><p>b</p><h2>How to connect it</h2>");
        assert_eq!(
            html,
            "<p>a</p><h2 id=\"what-it-models\">What it models</h2><p>b</p><h2 id=\"how-to-connect-it\">How to connect it</h2>"
        );
        assert_eq!(s.len(), 2);
        assert_eq!(slug("Calculated parameters"), "calculated-parameters");
    }
}

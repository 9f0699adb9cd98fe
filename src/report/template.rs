//! A small template renderer for the reports: a subset of Mustache, without HTML escaping (the
//! reports are Markdown).
//!
//! * `{{name}}` is replaced by the text value `name`;
//! * `{{#name}} ... {{/name}}` renders its body once per item of the list `name` (each item's
//!   values are looked up first, then the enclosing ones), or once when `name` is the flag `true`;
//! * `{{^name}} ... {{/name}}` renders its body when `name` is `false` or an empty list;
//! * `{{! ... }}` is a comment.
//!
//! A line that holds nothing but one section, end or comment tag (and blanks) disappears with its
//! line break, so that sections can wrap whole Markdown lines. A name without a value is an error
//! that names the template and the line, never an empty string.
//!
//! Templates live in `src/report/templates/` and are compiled in with `include_str!`; the code
//! that computes hands over a [`Context`] of already formatted text.

use anyhow::{Result, anyhow, bail};
use std::collections::BTreeMap;

/// A value in a [`Context`].
#[derive(Debug, Clone)]
pub enum Value {
    /// Text for `{{name}}`, inserted as it is.
    Text(String),
    /// A flag: `{{#name}}` renders its body when true, `{{^name}}` when false.
    Flag(bool),
    /// A list: `{{#name}}` renders its body once per item, `{{^name}}` when it is empty.
    List(Vec<Context>),
}

/// Named values for a template.
#[derive(Debug, Clone, Default)]
pub struct Context {
    values: BTreeMap<String, Value>,
}

impl Context {
    /// An empty context.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets the text `name` (anything that implements `Display`).
    pub fn text(mut self, name: &str, value: impl std::fmt::Display) -> Self {
        self.values
            .insert(name.to_string(), Value::Text(value.to_string()));
        self
    }

    /// Sets the flag `name` (for `{{#name}}` and `{{^name}}`).
    pub fn flag(mut self, name: &str, value: bool) -> Self {
        self.values.insert(name.to_string(), Value::Flag(value));
        self
    }

    /// Sets the list `name` (for `{{#name}}`).
    pub fn list(mut self, name: &str, items: Vec<Context>) -> Self {
        self.values.insert(name.to_string(), Value::List(items));
        self
    }

    /// Sets `name` to `Some` context as a one-item list, `None` as an empty one: `{{#name}}`
    /// renders with its values, `{{^name}}` when there is none.
    pub fn optional(self, name: &str, item: Option<Context>) -> Self {
        self.list(name, item.into_iter().collect())
    }

    fn get(&self, name: &str) -> Option<&Value> {
        self.values.get(name)
    }
}

#[derive(Debug)]
enum Node {
    Literal(String),
    Variable {
        name: String,
        line: usize,
    },
    Section {
        name: String,
        inverted: bool,
        line: usize,
        body: Vec<Node>,
    },
}

/// A parsed template.
#[derive(Debug)]
pub struct Template {
    name: String,
    nodes: Vec<Node>,
}

enum Tag<'a> {
    Variable(&'a str),
    Open(&'a str, bool),
    Close(&'a str),
    Comment,
}

impl Template {
    /// Parses `text`; `name` labels errors (usually the template's file name).
    pub fn parse(name: &str, text: &str) -> Result<Self> {
        // Pieces: literal text and tags, with the line each tag is on.
        let mut pieces: Vec<(Option<Tag>, &str, usize)> = Vec::new();
        let mut rest = text;
        let mut line = 1;
        while let Some(start) = rest.find("{{") {
            let (lit, after) = rest.split_at(start);
            let end = after
                .find("}}")
                .ok_or_else(|| anyhow!("template {name}, line {}: '{{{{' is not closed", line))?;
            pieces.push((None, lit, line));
            line += lit.matches('\n').count();
            let inner = after[2..end].trim();
            let tag = if let Some(n) = inner.strip_prefix('#') {
                Tag::Open(n.trim(), false)
            } else if let Some(n) = inner.strip_prefix('^') {
                Tag::Open(n.trim(), true)
            } else if let Some(n) = inner.strip_prefix('/') {
                Tag::Close(n.trim())
            } else if inner.starts_with('!') {
                Tag::Comment
            } else {
                Tag::Variable(inner)
            };
            if let Tag::Variable(n) | Tag::Open(n, _) | Tag::Close(n) = tag
                && (n.is_empty() || !n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
            {
                bail!("template {name}, line {line}: '{{{{{inner}}}}}' is not a valid tag");
            }
            pieces.push((Some(tag), &after[..end + 2], line));
            line += after[..end + 2].matches('\n').count();
            rest = &after[end + 2..];
        }
        pieces.push((None, rest, line));
        // Standalone tags: a tag alone on its line takes the line with it (the blanks before it
        // and the line break after it). Decided on the original text, then cut.
        let original: Vec<&str> = pieces.iter().map(|(_, s, _)| *s).collect();
        let last = original.len() - 1;
        let mut keep: Vec<(usize, usize)> = original.iter().map(|s| (0, s.len())).collect();
        let blank = |s: &str| s.chars().all(|c| c == ' ' || c == '\t' || c == '\r');
        for i in 0..pieces.len() {
            match &pieces[i].0 {
                None | Some(Tag::Variable(_)) => continue,
                Some(_) => {}
            }
            let (before, after) = (original[i - 1], original[i + 1]);
            let line_start = before.rfind('\n').map_or(0, |p| p + 1);
            let starts_line = before.contains('\n') || i - 1 == 0;
            let line_end = after.find('\n');
            let ends_line = line_end.is_some() || i + 1 == last;
            let cut_to = line_end.map_or(after.len(), |p| p + 1);
            if starts_line
                && ends_line
                && blank(&before[line_start..])
                && blank(after[..cut_to.min(after.len())].trim_end_matches('\n'))
            {
                keep[i - 1].1 = keep[i - 1].1.min(line_start);
                keep[i + 1].0 = keep[i + 1].0.max(cut_to);
            }
        }
        let literals: Vec<String> = original
            .iter()
            .zip(&keep)
            .map(|(s, &(a, b))| {
                if a < b {
                    s[a..b].to_string()
                } else {
                    String::new()
                }
            })
            .collect();
        // Tree.
        let mut stack: Vec<(String, bool, usize, Vec<Node>)> = Vec::new();
        let mut top: Vec<Node> = Vec::new();
        for ((tag, _, line), lit) in pieces.into_iter().zip(literals) {
            let nodes = stack.last_mut().map_or(&mut top, |s| &mut s.3);
            match tag {
                None => {
                    if !lit.is_empty() {
                        nodes.push(Node::Literal(lit));
                    }
                }
                Some(Tag::Comment) => {}
                Some(Tag::Variable(n)) => nodes.push(Node::Variable {
                    name: n.to_string(),
                    line,
                }),
                Some(Tag::Open(n, inverted)) => stack.push((n.to_string(), inverted, line, vec![])),
                Some(Tag::Close(n)) => {
                    let (open, inverted, open_line, body) = stack.pop().ok_or_else(|| {
                        anyhow!("template {name}, line {line}: {{{{/{n}}}}} closes no section")
                    })?;
                    if open != n {
                        bail!(
                            "template {name}, line {line}: {{{{/{n}}}}} closes the section '{open}' opened on line {open_line}"
                        );
                    }
                    let nodes = stack.last_mut().map_or(&mut top, |s| &mut s.3);
                    nodes.push(Node::Section {
                        name: open,
                        inverted,
                        line: open_line,
                        body,
                    });
                }
            }
        }
        if let Some((open, _, open_line, _)) = stack.pop() {
            bail!("template {name}, line {open_line}: the section '{open}' is never closed");
        }
        Ok(Self {
            name: name.to_string(),
            nodes: top,
        })
    }

    /// Renders the template with `context`.
    pub fn render(&self, context: &Context) -> Result<String> {
        let mut out = String::new();
        self.render_nodes(&self.nodes, &mut vec![context], &mut out)?;
        Ok(out)
    }

    fn render_nodes<'a>(
        &self,
        nodes: &'a [Node],
        stack: &mut Vec<&'a Context>,
        out: &mut String,
    ) -> Result<()>
    where
        Self: 'a,
    {
        for node in nodes {
            match node {
                Node::Literal(s) => out.push_str(s),
                Node::Variable { name, line } => match lookup(stack, name) {
                    Some(Value::Text(t)) => out.push_str(t),
                    Some(_) => bail!(
                        "template {}, line {line}: '{name}' is a list or flag, not text",
                        self.name
                    ),
                    None => bail!("template {}, line {line}: no value for '{name}'", self.name),
                },
                Node::Section {
                    name,
                    inverted,
                    line,
                    body,
                } => {
                    let value = lookup(stack, name).ok_or_else(|| {
                        anyhow!(
                            "template {}, line {line}: no value for the section '{name}'",
                            self.name
                        )
                    })?;
                    match (value, inverted) {
                        (Value::Flag(f), _) => {
                            if f != inverted {
                                self.render_nodes(body, stack, out)?;
                            }
                        }
                        (Value::List(items), false) => {
                            for item in items {
                                stack.push(item);
                                let r = self.render_nodes(body, stack, out);
                                stack.pop();
                                r?;
                            }
                        }
                        (Value::List(items), true) => {
                            if items.is_empty() {
                                self.render_nodes(body, stack, out)?;
                            }
                        }
                        (Value::Text(_), _) => bail!(
                            "template {}, line {line}: the section '{name}' needs a list or a flag, not text",
                            self.name
                        ),
                    }
                }
            }
        }
        Ok(())
    }
}

fn lookup<'a>(stack: &[&'a Context], name: &str) -> Option<&'a Value> {
    stack.iter().rev().find_map(|c| c.get(name))
}

/// Renders `text` (parsed on every call; templates are small) with `context`.
pub fn render(name: &str, text: &str, context: &Context) -> Result<String> {
    Template::parse(name, text)?.render(context)
}

/// A Markdown table: a header row, the separator and one row per item.
pub fn markdown_table(header: &[String], rows: &[Vec<String>]) -> String {
    let mut s = format!(
        "| {} |\n|{}\n",
        header.join(" | "),
        "---|".repeat(header.len())
    );
    for r in rows {
        s.push_str(&format!("| {} |\n", r.join(" | ")));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variables_sections_and_inverted_sections() {
        let t = "# {{title}}\n\n{{#rows}}\n- {{name}}: {{value}} {{unit}}\n{{/rows}}\n{{^rows}}\nnothing\n{{/rows}}\nend\n";
        let rows = vec![
            Context::new().text("name", "a").text("value", 1.5),
            Context::new().text("name", "b").text("value", 2),
        ];
        let c = Context::new()
            .text("title", "T")
            .text("unit", "s")
            .list("rows", rows);
        assert_eq!(
            render("t", t, &c).unwrap(),
            "# T\n\n- a: 1.5 s\n- b: 2 s\nend\n"
        );
        let empty = Context::new()
            .text("title", "T")
            .text("unit", "s")
            .list("rows", vec![]);
        assert_eq!(render("t", t, &empty).unwrap(), "# T\n\nnothing\nend\n");
    }

    #[test]
    fn flags_inline_sections_and_comments() {
        let t = "a{{#f}} b{{/f}}{{^f}} c{{/f}} d{{! note }}\n";
        let on = Context::new().flag("f", true);
        let off = Context::new().flag("f", false);
        assert_eq!(render("t", t, &on).unwrap(), "a b d\n");
        assert_eq!(render("t", t, &off).unwrap(), "a c d\n");
        let opt = "{{#o}}x = {{x}}{{/o}}{{^o}}none{{/o}}";
        let some = Context::new().optional("o", Some(Context::new().text("x", 3)));
        assert_eq!(render("t", opt, &some).unwrap(), "x = 3");
        assert_eq!(
            render("t", opt, &Context::new().optional("o", None)).unwrap(),
            "none"
        );
    }

    #[test]
    fn missing_values_and_bad_structure_are_errors_with_the_line() {
        let e = render("t.md", "x\n{{a}}\n", &Context::new()).unwrap_err();
        assert_eq!(e.to_string(), "template t.md, line 2: no value for 'a'");
        let e = Template::parse("t.md", "{{#a}}\n{{/b}}\n").unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = Template::parse("t.md", "\n\n{{#a}}\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "template t.md, line 3: the section 'a' is never closed"
        );
        assert!(Template::parse("t.md", "{{a").is_err());
        assert!(Template::parse("t.md", "{{a b}}").is_err());
        let e = render("t", "{{#a}}x{{/a}}", &Context::new().text("a", "1")).unwrap_err();
        assert!(e.to_string().contains("needs a list or a flag"), "{e}");
    }

    #[test]
    fn a_table_has_header_separator_and_rows() {
        let t = markdown_table(
            &["a".into(), "b".into()],
            &[vec!["1".into(), "2".into()], vec!["3".into(), "4".into()]],
        );
        assert_eq!(t, "| a | b |\n|---|---|\n| 1 | 2 |\n| 3 | 4 |\n");
    }
}

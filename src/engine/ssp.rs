//! System descriptions in SSP 1.0 (System Structure and Parameterization): an `.ssd` file,
//! alone or inside an `.ssp` archive with the FMUs under `resources/`. Read and written with
//! quick-xml; only what a flat system of FMUs needs (components, connectors, inline parameter
//! values, connections, default experiment).

use crate::engine::fmu::Value;
use anyhow::{Context, Result, anyhow, bail};
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::{Reader, Writer};
use std::io::{Cursor, Read};
use std::path::{Path, PathBuf};

/// One FMU instance of the system.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    pub name: String,
    /// `source`: path of the FMU relative to the .ssd (or inside the .ssp).
    pub source: String,
    /// Declared connectors: (name, kind "input"/"output"/"parameter", type).
    pub connectors: Vec<(String, String, String)>,
    /// Inline parameter values.
    pub parameters: Vec<(String, Value)>,
}

/// `startElement.startConnector -> endElement.endConnector`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Connection {
    pub start_element: String,
    pub start_connector: String,
    pub end_element: String,
    pub end_connector: String,
}

/// A flat system of FMUs.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemDescription {
    pub name: String,
    pub components: Vec<Component>,
    pub connections: Vec<Connection>,
    pub start_time: f64,
    pub stop_time: Option<f64>,
}

/// Where the FMUs of a system come from.
#[derive(Debug, Clone)]
pub enum FmuSource {
    /// The folder of an `.ssd` file.
    Folder(PathBuf),
    /// An `.ssp` archive's bytes.
    Archive { label: String, bytes: Vec<u8> },
}

impl FmuSource {
    /// The bytes of the FMU at `source`, with a label for messages.
    pub fn read(&self, source: &str) -> Result<(String, Vec<u8>)> {
        match self {
            FmuSource::Folder(dir) => {
                let p = dir.join(source);
                let bytes = std::fs::read(&p)
                    .with_context(|| format!("component source {} cannot be read", p.display()))?;
                Ok((p.display().to_string(), bytes))
            }
            FmuSource::Archive { label, bytes } => {
                let mut zip = zip::ZipArchive::new(Cursor::new(bytes))
                    .map_err(|e| anyhow!("{label}: not a zip archive ({e})"))?;
                let mut f = zip.by_name(source).map_err(|_| {
                    anyhow!("{label}: has no entry '{source}' (a component's source)")
                })?;
                let mut out = Vec::new();
                f.read_to_end(&mut out)?;
                Ok((format!("{label}!{source}"), out))
            }
        }
    }
}

fn attr(e: &BytesStart, key: &str, label: &str, pos: u64) -> Result<Option<String>> {
    let bad = |m: String| {
        anyhow!(
            "{label}: byte {pos}: malformed attribute of <{}>: {m}",
            e.local_name().as_ref()
        )
    };
    for a in e.attributes() {
        let a = a.map_err(|x| bad(x.to_string()))?;
        if a.key.local_name().as_ref() == key {
            return Ok(Some(
                a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                    .map_err(|x| bad(x.to_string()))?
                    .into_owned(),
            ));
        }
    }
    Ok(None)
}

fn required(e: &BytesStart, key: &str, label: &str, pos: u64) -> Result<String> {
    attr(e, key, label, pos)?.ok_or_else(|| {
        anyhow!(
            "{label}: byte {pos}: <{}> lacks the attribute '{key}'",
            e.local_name().as_ref()
        )
    })
}

impl SystemDescription {
    /// Reads an `.ssd` file or an `.ssp` archive.
    pub fn load(path: &Path) -> Result<(Self, FmuSource)> {
        let label = path.display().to_string();
        let bytes = std::fs::read(path)
            .with_context(|| format!("cannot read system description {label}"))?;
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("ssp"))
        {
            let mut zip = zip::ZipArchive::new(Cursor::new(&bytes))
                .map_err(|e| anyhow!("{label}: not an SSP archive ({e})"))?;
            let mut xml = String::new();
            zip.by_name("SystemStructure.ssd")
                .map_err(|_| {
                    anyhow!("{label}: an SSP archive must contain SystemStructure.ssd at its top")
                })?
                .read_to_string(&mut xml)?;
            drop(zip);
            let sys = Self::parse(&xml, &format!("{label}!SystemStructure.ssd"))?;
            Ok((sys, FmuSource::Archive { label, bytes }))
        } else {
            let xml = String::from_utf8(bytes).map_err(|_| anyhow!("{label}: not UTF-8 text"))?;
            let sys = Self::parse(&xml, &label)?;
            let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
            Ok((sys, FmuSource::Folder(dir)))
        }
    }

    /// Parses SSD text; `label` names it in messages.
    pub fn parse(xml: &str, label: &str) -> Result<Self> {
        let mut reader = Reader::from_str(xml);
        reader.config_mut().trim_text(true);
        let mut sys = SystemDescription {
            name: String::new(),
            components: Vec::new(),
            connections: Vec::new(),
            start_time: 0.0,
            stop_time: None,
        };
        let mut saw_root = false;
        let mut current: Option<Component> = None;
        let mut param_name: Option<String> = None;
        // Open elements: a document that ends with any still open is truncated.
        let mut depth = 0usize;
        loop {
            let pos = reader.buffer_position();
            let ev = reader
                .read_event()
                .map_err(|e| anyhow!("{label}: malformed XML at byte {pos}: {e}"))?;
            match ev {
                Event::Start(ref e) | Event::Empty(ref e) => {
                    let is_empty = matches!(ev, Event::Empty(_));
                    if !is_empty {
                        depth += 1;
                    }
                    match e.local_name().as_ref() {
                        "SystemStructureDescription" => {
                            saw_root = true;
                            sys.name = attr(e, "name", label, pos)?.unwrap_or_default();
                        }
                        "Component" => {
                            if current.is_some() {
                                bail!("{label}: byte {pos}: nested <Component>");
                            }
                            let c = Component {
                                name: required(e, "name", label, pos)?,
                                source: required(e, "source", label, pos)?,
                                connectors: Vec::new(),
                                parameters: Vec::new(),
                            };
                            if is_empty {
                                sys.components.push(c);
                            } else {
                                current = Some(c);
                            }
                        }
                        "Connector" => {
                            if let Some(c) = current.as_mut() {
                                c.connectors.push((
                                    required(e, "name", label, pos)?,
                                    attr(e, "kind", label, pos)?.unwrap_or_default(),
                                    String::new(),
                                ));
                            }
                        }
                        "Real" | "Integer" | "Boolean" | "String" | "Enumeration"
                            if param_name.is_some() =>
                        {
                            let name = param_name.clone().expect("checked");
                            let v = required(e, "value", label, pos)?;
                            let ty = match e.local_name().as_ref() {
                                "Real" => crate::engine::fmu::VarType::Real,
                                "Integer" | "Enumeration" => crate::engine::fmu::VarType::Integer,
                                "Boolean" => crate::engine::fmu::VarType::Boolean,
                                _ => crate::engine::fmu::VarType::String,
                            };
                            let value = Value::parse(ty, &v).map_err(|m| {
                                anyhow!("{label}: byte {pos}: parameter '{name}': {m}")
                            })?;
                            let c = current.as_mut().ok_or_else(|| {
                                anyhow!(
                                    "{label}: byte {pos}: parameter '{name}' outside a <Component>"
                                )
                            })?;
                            c.parameters.push((name, value));
                        }
                        "Real" | "Integer" | "Boolean" | "String" | "Enumeration" => {
                            if let Some(c) = current.as_mut()
                                && let Some(last) = c.connectors.last_mut()
                                && last.2.is_empty()
                            {
                                last.2 = e.local_name().as_ref().to_string();
                            }
                        }
                        "Parameter" => param_name = Some(required(e, "name", label, pos)?),
                        "Connection" => sys.connections.push(Connection {
                            start_element: required(e, "startElement", label, pos)?,
                            start_connector: required(e, "startConnector", label, pos)?,
                            end_element: required(e, "endElement", label, pos)?,
                            end_connector: required(e, "endConnector", label, pos)?,
                        }),
                        "DefaultExperiment" => {
                            let num = |k: &str| -> Result<Option<f64>> {
                                attr(e, k, label, pos)?.map(|s| s.trim().parse::<f64>().map_err(|_| anyhow!("{label}: byte {pos}: DefaultExperiment@{k} = '{s}' is not a number"))).transpose()
                            };
                            sys.start_time = num("startTime")?.unwrap_or(0.0);
                            sys.stop_time = num("stopTime")?;
                        }
                        _ => {}
                    }
                }
                Event::End(ref e) => {
                    depth = depth.saturating_sub(1);
                    match e.local_name().as_ref() {
                        "Component" => sys.components.push(
                            current
                                .take()
                                .ok_or_else(|| anyhow!("{label}: unbalanced </Component>"))?,
                        ),
                        "Parameter" => param_name = None,
                        _ => {}
                    }
                }
                Event::Eof => {
                    if depth > 0 {
                        bail!(
                            "{label}: the document is truncated ({depth} element(s) still open at its end)"
                        );
                    }
                    break;
                }
                _ => {}
            }
        }
        if !saw_root {
            bail!(
                "{label}: not an SSP system structure description (no <ssd:SystemStructureDescription> root)"
            );
        }
        if sys.components.is_empty() {
            bail!("{label}: the system has no components");
        }
        let mut names: Vec<&str> = sys.components.iter().map(|c| c.name.as_str()).collect();
        names.sort();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            bail!("{label}: two components are named '{}'", w[0]);
        }
        for c in &sys.connections {
            for el in [&c.start_element, &c.end_element] {
                if !sys.components.iter().any(|k| &k.name == el) {
                    bail!(
                        "{label}: connection {}.{} -> {}.{} names the unknown component '{el}'",
                        c.start_element,
                        c.start_connector,
                        c.end_element,
                        c.end_connector
                    );
                }
            }
        }
        Ok(sys)
    }

    /// Writes SSD 1.0 XML.
    pub fn to_xml(&self) -> Result<String> {
        let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
        w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
        let mut root = BytesStart::new("ssd:SystemStructureDescription");
        root.push_attribute((
            "xmlns:ssd",
            "http://ssp-standard.org/SSP1/SystemStructureDescription",
        ));
        root.push_attribute((
            "xmlns:ssc",
            "http://ssp-standard.org/SSP1/SystemStructureCommon",
        ));
        root.push_attribute((
            "xmlns:ssv",
            "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
        ));
        root.push_attribute(("version", "1.0"));
        root.push_attribute(("name", self.name.as_str()));
        w.write_event(Event::Start(root))?;
        let mut system = BytesStart::new("ssd:System");
        system.push_attribute(("name", self.name.as_str()));
        w.write_event(Event::Start(system))?;
        w.write_event(Event::Start(BytesStart::new("ssd:Elements")))?;
        for c in &self.components {
            let mut e = BytesStart::new("ssd:Component");
            e.push_attribute(("name", c.name.as_str()));
            e.push_attribute(("type", "application/x-fmu-sharedlibrary"));
            e.push_attribute(("source", c.source.as_str()));
            w.write_event(Event::Start(e))?;
            if !c.connectors.is_empty() {
                w.write_event(Event::Start(BytesStart::new("ssd:Connectors")))?;
                for (name, kind, ty) in &c.connectors {
                    let mut k = BytesStart::new("ssd:Connector");
                    k.push_attribute(("name", name.as_str()));
                    k.push_attribute(("kind", kind.as_str()));
                    w.write_event(Event::Start(k))?;
                    w.write_event(Event::Empty(BytesStart::new(format!("ssc:{ty}"))))?;
                    w.write_event(Event::End(BytesEnd::new("ssd:Connector")))?;
                }
                w.write_event(Event::End(BytesEnd::new("ssd:Connectors")))?;
            }
            if !c.parameters.is_empty() {
                for tag in [
                    "ssd:ParameterBindings",
                    "ssd:ParameterBinding",
                    "ssd:ParameterValues",
                ] {
                    w.write_event(Event::Start(BytesStart::new(tag)))?;
                }
                let mut set = BytesStart::new("ssv:ParameterSet");
                set.push_attribute(("version", "1.0"));
                set.push_attribute(("name", c.name.as_str()));
                w.write_event(Event::Start(set))?;
                w.write_event(Event::Start(BytesStart::new("ssv:Parameters")))?;
                for (name, value) in &c.parameters {
                    let mut p = BytesStart::new("ssv:Parameter");
                    p.push_attribute(("name", name.as_str()));
                    w.write_event(Event::Start(p))?;
                    let (tag, text) = match value {
                        Value::Real(v) => ("ssv:Real", format!("{v:?}")),
                        Value::Integer(v) => ("ssv:Integer", v.to_string()),
                        Value::Boolean(v) => ("ssv:Boolean", v.to_string()),
                        Value::String(s) => ("ssv:String", s.clone()),
                    };
                    let mut v = BytesStart::new(tag);
                    v.push_attribute(("value", text.as_str()));
                    w.write_event(Event::Empty(v))?;
                    w.write_event(Event::End(BytesEnd::new("ssv:Parameter")))?;
                }
                w.write_event(Event::End(BytesEnd::new("ssv:Parameters")))?;
                w.write_event(Event::End(BytesEnd::new("ssv:ParameterSet")))?;
                for tag in [
                    "ssd:ParameterValues",
                    "ssd:ParameterBinding",
                    "ssd:ParameterBindings",
                ] {
                    w.write_event(Event::End(BytesEnd::new(tag)))?;
                }
            }
            w.write_event(Event::End(BytesEnd::new("ssd:Component")))?;
        }
        w.write_event(Event::End(BytesEnd::new("ssd:Elements")))?;
        w.write_event(Event::Start(BytesStart::new("ssd:Connections")))?;
        for c in &self.connections {
            let mut e = BytesStart::new("ssd:Connection");
            e.push_attribute(("startElement", c.start_element.as_str()));
            e.push_attribute(("startConnector", c.start_connector.as_str()));
            e.push_attribute(("endElement", c.end_element.as_str()));
            e.push_attribute(("endConnector", c.end_connector.as_str()));
            w.write_event(Event::Empty(e))?;
        }
        w.write_event(Event::End(BytesEnd::new("ssd:Connections")))?;
        w.write_event(Event::End(BytesEnd::new("ssd:System")))?;
        let mut de = BytesStart::new("ssd:DefaultExperiment");
        de.push_attribute(("startTime", format!("{:?}", self.start_time).as_str()));
        if let Some(s) = self.stop_time {
            de.push_attribute(("stopTime", format!("{s:?}").as_str()));
        }
        w.write_event(Event::Empty(de))?;
        w.write_event(Event::End(BytesEnd::new("ssd:SystemStructureDescription")))?;
        Ok(String::from_utf8(w.into_inner())?)
    }
}

fn conn(a: &str, o: &str, b: &str, i: &str) -> Connection {
    Connection {
        start_element: a.into(),
        start_connector: o.into(),
        end_element: b.into(),
        end_connector: i.into(),
    }
}

/// A structure instance driven by `record` at the benchmark's 40 % intensity.
fn structure(name: &str, reference: bool, record: &str) -> Component {
    Component {
        name: name.into(),
        source: "resources/marths_structure.fmu".into(),
        connectors: Vec::new(),
        parameters: vec![
            ("reference_model".into(), Value::Boolean(reference)),
            ("ground_motion".into(), Value::String(record.into())),
            ("ground_motion_scale".into(), Value::Real(0.4)),
        ],
    }
}

fn plant() -> Component {
    Component {
        name: "plant".into(),
        source: "resources/marths_plant.fmu".into(),
        connectors: Vec::new(),
        parameters: Vec::new(),
    }
}

/// The controller in RCHP mode.
fn controller() -> Component {
    Component {
        name: "controller".into(),
        source: "resources/marths_controller.fmu".into(),
        connectors: Vec::new(),
        parameters: vec![("mode".into(), Value::Integer(2))],
    }
}

/// The loop shared by both systems: `target` provides x_target_1/2; measurement and command
/// close the loop between plant and controller.
fn control_loop(target: &str) -> Vec<Connection> {
    vec![
        conn(target, "x_target_1", "controller", "x_target_1"),
        conn(target, "x_target_2", "controller", "x_target_2"),
        conn("plant", "x_meas_1", "controller", "x_meas_1"),
        conn("plant", "x_meas_2", "controller", "x_meas_2"),
        conn("controller", "u_1", "plant", "u_1"),
        conn("controller", "u_2", "plant", "u_2"),
    ]
}

fn system(
    name: &str,
    components: Vec<Component>,
    connections: Vec<Connection>,
) -> SystemDescription {
    let mut sys = SystemDescription {
        name: name.into(),
        components,
        connections,
        start_time: 0.0,
        stop_time: None,
    };
    add_connectors(&mut sys);
    sys
}

/// The benchmark system (paper section 5): structure "ns", plant, controller, and structure "ref"
/// as ground truth, coupled as in the benchmark's Simulink model.
pub fn benchmark_system(record: &str) -> SystemDescription {
    let mut connections = vec![
        conn("plant", "f_x", "ns", "f_x"),
        conn("plant", "m_j7", "ns", "m_j7"),
        conn("plant", "m_j6", "ns", "m_j6"),
    ];
    connections.extend(control_loop("ns"));
    system(
        "marths-benchmark",
        vec![
            structure("ns", false, record),
            plant(),
            controller(),
            structure("ref", true, record),
        ],
        connections,
    )
}

/// The tracking system of the paper's Table 1: the reference structure driven by a record provides
/// the prescribed target; controller and plant track it (no force feedback).
pub fn tracking_system(record: &str) -> SystemDescription {
    system(
        "marths-tracking",
        vec![structure("target", true, record), plant(), controller()],
        control_loop("target"),
    )
}

/// Declares on each component the connectors its connections use (SSP tools expect them).
fn add_connectors(sys: &mut SystemDescription) {
    for c in &sys.connections {
        for (el, name, kind) in [
            (&c.start_element, &c.start_connector, "output"),
            (&c.end_element, &c.end_connector, "input"),
        ] {
            let comp = sys
                .components
                .iter_mut()
                .find(|k| &k.name == el)
                .expect("known component");
            if !comp.connectors.iter().any(|(n, _, _)| n == name) {
                comp.connectors
                    .push((name.clone(), kind.into(), "Real".into()));
            }
        }
    }
}

/// Writes an `.ssp` archive: `SystemStructure.ssd` and the FMUs it names (from `fmu_dir`) under
/// `resources/`.
pub fn write_ssp(sys: &SystemDescription, fmu_dir: &Path, out: &Path) -> Result<()> {
    use std::io::Write;
    let tmp = out.with_extension("ssp.partial");
    {
        let file =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut zip = zip::ZipWriter::new(file);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        zip.start_file("SystemStructure.ssd", opts)?;
        zip.write_all(sys.to_xml()?.as_bytes())?;
        let mut sources: Vec<&str> = sys.components.iter().map(|c| c.source.as_str()).collect();
        sources.sort();
        sources.dedup();
        for s in sources {
            let file = Path::new(s)
                .file_name()
                .ok_or_else(|| anyhow!("component source '{s}' has no file name"))?;
            let p = fmu_dir.join(file);
            let bytes = std::fs::read(&p).with_context(|| format!("reading {}", p.display()))?;
            zip.start_file(s, opts)?;
            zip.write_all(&bytes)?;
        }
        zip.finish()?;
    }
    std::fs::rename(&tmp, out).with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let sys = benchmark_system("el-centro");
        let xml = sys.to_xml().unwrap();
        let back = SystemDescription::parse(&xml, "test").unwrap();
        assert_eq!(back, sys);
    }

    #[test]
    fn errors_name_the_problem() {
        let xml = benchmark_system("kobe").to_xml().unwrap();
        let bad = xml.replace("endElement=\"plant\"", "endElement=\"plnat\"");
        let e = SystemDescription::parse(&bad, "sys.ssd")
            .unwrap_err()
            .to_string();
        assert!(e.contains("plnat") && e.contains("sys.ssd"), "{e}");
        let e = SystemDescription::parse("<a><b></a>", "x.ssd")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.ssd") && e.contains("malformed"), "{e}");
        let e = SystemDescription::parse(
            &xml.replace("<ssv:Real value=\"0.4\"/>", "<ssv:Real value=\"zero\"/>"),
            "y.ssd",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("ground_motion_scale") && e.contains("zero"),
            "{e}"
        );
    }
}

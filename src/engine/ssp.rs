//! System descriptions in SSP 1.0 (System Structure and Parameterization): an `.ssd` file,
//! alone or inside an `.ssp` archive with the FMUs under `resources/`. Read and written with
//! quick-xml; only what a flat system of FMUs needs (components, connectors, inline parameter
//! values, connections, default experiment).
//!
//! What is written is what third-party SSP importers apply (see docs/third-party.md):
//! - every component's inline parameter set carries the one name [`PARAMETER_SET`], which Ecos
//!   selects with `--parameterSet default` (libcosim applies each component's first set);
//! - the default experiment has both `startTime` and `stopTime` (pyssp-standard reads both) and the
//!   communication step as the Open Simulation Platform annotation
//!   `osp:FixedStepAlgorithm@baseStepSize` that libcosim's SSP loader reads (without a step
//!   libcosim has no algorithm);
//! - the prefixes are `ssd:`, `ssc:`, `ssv:` and `osp:` exactly: libcosim and Ecos match element
//!   names with their prefix, not by namespace.
//!
//! No connection ends at a system connector: libcosim and Ecos reject a connection without
//! `startElement` or `endElement`. The outputs are exposed for FMU containers by the toolbox's own
//! description ([`container_json`]) instead.

use crate::engine::fmu::Value;
use anyhow::{Context, Result, anyhow, bail};
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::{Reader, Writer};
use std::io::{Cursor, Read};
use std::path::{Path, PathBuf};

/// One FMU instance of the system (two are equal when they describe the same instance, wherever
/// their parameters were written).
#[derive(Debug, Clone)]
pub struct Component {
    /// The component's `name`, also the FMU instance name (e.g. `plant`, `ns`, `ref`).
    pub name: String,
    /// `source`: path of the FMU relative to the .ssd (or inside the .ssp).
    pub source: String,
    /// Declared connectors: (name, kind "input"/"output"/"parameter", type).
    pub connectors: Vec<(String, String, String)>,
    /// Inline parameter values.
    pub parameters: Vec<(String, Value)>,
    /// Where each of `parameters` was written, for messages: `"<SSD>: byte N"` of its value
    /// element (empty for a system built in code).
    pub parameter_origins: Vec<String>,
}

impl PartialEq for Component {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
            && self.source == other.source
            && self.connectors == other.connectors
            && self.parameters == other.parameters
    }
}

/// `startElement.startConnector -> endElement.endConnector`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Connection {
    /// The component whose output the connection reads.
    pub start_element: String,
    /// That component's output variable.
    pub start_connector: String,
    /// The component whose input the connection sets.
    pub end_element: String,
    /// That component's input variable.
    pub end_connector: String,
}

/// A flat system of FMUs.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemDescription {
    /// The `name` of the `ssd:System` (written on the root element too), shown in messages and
    /// reports.
    pub name: String,
    /// Its FMU instances, in document order.
    pub components: Vec<Component>,
    /// Its connections from outputs to inputs, in document order.
    pub connections: Vec<Connection>,
    /// `DefaultExperiment@startTime`, s.
    pub start_time: f64,
    /// `DefaultExperiment@stopTime`, s.
    pub stop_time: Option<f64>,
    /// The fixed communication step, s: `osp:FixedStepAlgorithm@baseStepSize` in the default
    /// experiment's `com.opensimulationplatform` annotation.
    pub step_size: Option<f64>,
}

/// The name of every parameter set written (one per component): Ecos applies the sets of one name,
/// chosen with `ecos simulate --parameterSet default`.
pub const PARAMETER_SET: &str = "default";

/// The annotation type of the Open Simulation Platform (libcosim), and its namespace.
const OSP_ANNOTATION: &str = "com.opensimulationplatform";
const OSP_NAMESPACE: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";

/// Where the FMUs of a system come from.
#[derive(Debug, Clone)]
pub enum FmuSource {
    /// The folder of an `.ssd` file.
    Folder(PathBuf),
    /// An `.ssp` archive's bytes.
    Archive {
        /// How messages name the archive (its path).
        label: String,
        /// The whole archive, read into memory; the FMUs are entries under `resources/`.
        bytes: Vec<u8>,
    },
}

impl FmuSource {
    /// What identifies the FMU at `source` without reading it whole: the archive entry's CRC-32
    /// and size (from the zip directory), or the file's path, size and modification time. Two
    /// sources with the same identity hold the same FMU, so a loaded one can serve both.
    pub fn identity(&self, source: &str) -> Result<String> {
        match self {
            FmuSource::Folder(dir) => {
                let p = dir.join(source);
                let meta = std::fs::metadata(&p)
                    .with_context(|| format!("component source {} cannot be read", p.display()))?;
                let modified = meta
                    .modified()
                    .ok()
                    .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                    .map_or(0, |d| d.as_nanos());
                Ok(format!("{}|{}|{modified}", p.display(), meta.len()))
            }
            FmuSource::Archive { label, bytes } => {
                let mut zip = zip::ZipArchive::new(Cursor::new(bytes))
                    .map_err(|e| anyhow!("{label}: not a zip archive ({e})"))?;
                let f = zip.by_name(source).map_err(|_| {
                    anyhow!("{label}: has no entry '{source}' (a component's source)")
                })?;
                Ok(format!("{source}|{:08x}|{}", f.crc32(), f.size()))
            }
        }
    }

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
            step_size: None,
        };
        let mut saw_root = false;
        // Inside `<ssc:Annotation type="com.opensimulationplatform">` of the default experiment.
        let mut in_default_experiment = false;
        let mut in_osp_annotation = false;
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
                                parameter_origins: Vec::new(),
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
                            let c = current.as_mut().ok_or_else(|| {
                                anyhow!(
                                    "{label}: byte {pos}: parameter '{name}' outside a <Component>"
                                )
                            })?;
                            let at =
                                format!("{label}: byte {pos}, <Component name=\"{}\">", c.name);
                            let value = Value::parse(ty, &v)
                                .map_err(|m| anyhow!("{at}, parameter '{name}': {m}"))?;
                            if let Value::Real(x) = value
                                && !x.is_finite()
                            {
                                bail!("{at}, parameter '{name}': {v} is not a finite number");
                            }
                            c.parameters.push((name, value));
                            c.parameter_origins.push(at);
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
                                let not_a_number = |s: &str| {
                                    anyhow!(
                                        "{label}: byte {pos}: DefaultExperiment@{k} = '{s}' \
                                         is not a number"
                                    )
                                };
                                attr(e, k, label, pos)?
                                    .map(|s| s.trim().parse::<f64>().map_err(|_| not_a_number(&s)))
                                    .transpose()
                            };
                            sys.start_time = num("startTime")?.unwrap_or(0.0);
                            sys.stop_time = num("stopTime")?;
                            in_default_experiment = !is_empty;
                        }
                        "Annotation" if in_default_experiment => {
                            in_osp_annotation = !is_empty
                                && attr(e, "type", label, pos)?.as_deref() == Some(OSP_ANNOTATION);
                        }
                        "FixedStepAlgorithm" if in_osp_annotation => {
                            let text = required(e, "baseStepSize", label, pos)?;
                            let step = text.trim().parse::<f64>().ok().filter(|h| h.is_finite() && *h > 0.0).ok_or_else(|| {
                                anyhow!("{label}: byte {pos}: FixedStepAlgorithm@baseStepSize = '{text}' is not a positive number of seconds")
                            })?;
                            sys.step_size = Some(step);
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
                        "DefaultExperiment" => in_default_experiment = false,
                        "Annotation" => in_osp_annotation = false,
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
        if self.step_size.is_some() {
            root.push_attribute(("xmlns:osp", OSP_NAMESPACE));
        }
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
                set.push_attribute(("name", PARAMETER_SET));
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
        match self.step_size {
            None => w.write_event(Event::Empty(de))?,
            Some(h) => {
                w.write_event(Event::Start(de))?;
                w.write_event(Event::Start(BytesStart::new("ssd:Annotations")))?;
                let mut a = BytesStart::new("ssc:Annotation");
                a.push_attribute(("type", OSP_ANNOTATION));
                w.write_event(Event::Start(a))?;
                // No attribute on osp:Algorithm: libcosim takes each of its children for an algorithm.
                w.write_event(Event::Start(BytesStart::new("osp:Algorithm")))?;
                let mut f = BytesStart::new("osp:FixedStepAlgorithm");
                f.push_attribute(("baseStepSize", format!("{h:?}").as_str()));
                w.write_event(Event::Empty(f))?;
                for tag in [
                    "osp:Algorithm",
                    "ssc:Annotation",
                    "ssd:Annotations",
                    "ssd:DefaultExperiment",
                ] {
                    w.write_event(Event::End(BytesEnd::new(tag)))?;
                }
            }
        }
        w.write_event(Event::End(BytesEnd::new("ssd:SystemStructureDescription")))?;
        Ok(String::from_utf8(w.into_inner())?)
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

/// What [`container_json`] needs to know of an FMU: its Real outputs, each with the inputs it
/// depends on directly (`ModelStructure/Outputs`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FmuPorts {
    /// Each Real output's name with the names of the inputs it depends on directly.
    pub real_outputs: Vec<(String, Vec<String>)>,
}

/// The system as an fmu-manipulation-toolbox container description (its JSON format, for
/// `fmucontainer -container <file>.json -fmu-directory <folder of the FMUs>`): one embedded FMU
/// per component (`<component>.fmu`, an instance of the component's source), the connections as
/// links, the parameter values as start values (what a container built from the `.ssp` would
/// not apply), the parameters exposed, every unconnected Real output exposed as
/// `<component>.<output>` (the container names a connected output so itself, as a local
/// variable), and the communication step. The FMUs are listed in dependency order (the order of
/// the direct feedthrough through the connections), so that the container's initialisation, which
/// propagates the links in the listed order and cuts a loop at its first FMU, starts the first step
/// from consistent values. `ports` gives the outputs of a source (file name, e.g.
/// `marths_plant.fmu`).
pub fn container_json(
    sys: &SystemDescription,
    container_file: &str,
    ports: &dyn Fn(&str) -> Result<FmuPorts>,
) -> Result<String> {
    use serde_json::{Value as Json, json};
    let file_of = |c: &Component| -> Result<String> {
        Path::new(&c.source)
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .ok_or_else(|| {
                anyhow!(
                    "component '{}': source '{}' has no file name",
                    c.name,
                    c.source
                )
            })
    };
    let mut component_ports = Vec::new();
    for c in &sys.components {
        let file = file_of(c)?;
        component_ports.push(ports(&file).with_context(|| format!("component '{}'", c.name))?);
    }
    let index = |name: &str| sys.components.iter().position(|c| c.name == name);
    let linked = |comp: usize, output: &str| {
        sys.connections
            .iter()
            .any(|k| index(&k.start_element) == Some(comp) && k.start_connector == output)
    };
    // Instance-level edges: a connection whose input reaches a connected output of its instance.
    let n = sys.components.len();
    let mut indegree = vec![0usize; n];
    let mut successors = vec![Vec::new(); n];
    for k in &sys.connections {
        let (Some(a), Some(b)) = (index(&k.start_element), index(&k.end_element)) else {
            bail!(
                "connection {}.{} -> {}.{}: unknown component",
                k.start_element,
                k.start_connector,
                k.end_element,
                k.end_connector
            );
        };
        let feeds = component_ports[b]
            .real_outputs
            .iter()
            .any(|(o, deps)| deps.contains(&k.end_connector) && linked(b, o));
        if feeds && a != b && !successors[a].contains(&b) {
            successors[a].push(b);
            indegree[b] += 1;
        }
    }
    // Kahn's algorithm, ties (and loops, cut at their first component) by declaration order.
    let mut order = Vec::with_capacity(n);
    let mut done = vec![false; n];
    while order.len() < n {
        let next = (0..n)
            .find(|&i| !done[i] && indegree[i] == 0)
            .or_else(|| (0..n).find(|&i| !done[i]))
            .expect("a component is left");
        done[next] = true;
        order.push(next);
        for &j in &successors[next] {
            indegree[j] = indegree[j].saturating_sub(1);
        }
    }
    let embedded = |i: usize| format!("{}.fmu", sys.components[i].name);
    let mut paths = serde_json::Map::new();
    for (i, c) in sys.components.iter().enumerate() {
        paths.insert(embedded(i), Json::String(file_of(c)?));
    }
    let links: Vec<Json> = sys
        .connections
        .iter()
        .map(|k| {
            json!([
                format!("{}.fmu", k.start_element),
                k.start_connector,
                format!("{}.fmu", k.end_element),
                k.end_connector
            ])
        })
        .collect();
    let mut outputs = Vec::new();
    let mut starts = Vec::new();
    for &i in &order {
        let c = &sys.components[i];
        for (o, _) in &component_ports[i].real_outputs {
            if !linked(i, o) {
                outputs.push(json!([embedded(i), o, format!("{}.{o}", c.name)]));
            }
        }
        for (name, value) in &c.parameters {
            let text = match value {
                Value::Real(v) => format!("{v:?}"),
                Value::Integer(v) => v.to_string(),
                Value::Boolean(v) => v.to_string(),
                Value::String(s) => s.clone(),
            };
            starts.push(json!([embedded(i), name, text]));
        }
    }
    let mut doc = json!({
        "name": container_file,
        "auto_link": false,
        "auto_input": false,
        "auto_output": false,
        "auto_parameter": true,
        "fmu": order.iter().map(|&i| embedded(i)).collect::<Vec<_>>(),
        "path": paths,
        "link": links,
        "output": outputs,
        "start": starts,
    });
    if let Some(h) = sys.step_size {
        doc["step_size"] = json!(h);
    }
    Ok(serde_json::to_string_pretty(&doc)? + "\n")
}

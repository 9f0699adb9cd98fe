//! Loading FMI 2.0 Co-Simulation FMUs (with the `fmi` crate) and driving their instances, with
//! errors that name the file, the instance and the variable.

use anyhow::{Context, Result, anyhow, bail};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::fmi2::schema::{Causality, ScalarVariableElement};
use fmi::traits::FmiImport;
use std::collections::HashMap;
use std::io::{Cursor, Read};
use std::sync::{Mutex, OnceLock};

/// The value type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    /// `fmi2Real`, a 64-bit float.
    Real,
    /// `fmi2Integer`, a 32-bit signed integer.
    Integer,
    /// `fmi2Boolean`.
    Boolean,
    /// `fmi2String`, a NUL-terminated UTF-8 string.
    String,
    /// An enumeration, read and written as `fmi2Integer` (the item's value).
    Enumeration,
}

impl VarType {
    /// The type's element name in modelDescription.xml (`"Real"`, `"Integer"`, ...), for messages.
    pub fn as_str(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
            VarType::Enumeration => "Enumeration",
        }
    }
}

/// What the master needs to know of one scalar variable.
#[derive(Debug, Clone, PartialEq)]
pub struct FmuVariable {
    /// The variable's name in modelDescription.xml (e.g. `x_meas_1`).
    pub name: String,
    /// Its value reference, the number that the FMI get and set functions take.
    pub vr: u32,
    /// Its value type.
    pub ty: VarType,
    /// Its causality (parameter, input, output, local, ...), which decides what the master may set.
    pub causality: Causality,
    /// Output only: indices (into `variables`) of the inputs it depends on directly.
    pub depends_on: Vec<usize>,
    /// The `unit` of a Real variable, where modelDescription.xml gives one.
    pub unit: Option<String>,
}

/// The `unit` attribute of each `<ScalarVariable name="..."><Real unit="..."/>` of a model
/// description, by variable name (the `fmi` crate's schema does not keep it).
fn real_units(xml: &str) -> HashMap<String, String> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut units = HashMap::new();
    let mut current: Option<String> = None;
    let attr = |e: &quick_xml::events::BytesStart, key: &str| {
        e.attributes()
            .flatten()
            .find(|a| a.key.local_name().as_ref() == key)
            .and_then(|a| {
                a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                    .ok()
                    .map(|v| v.into_owned())
            })
    };
    while let Ok(ev) = reader.read_event() {
        match ev {
            Event::Start(ref e) | Event::Empty(ref e) => match e.local_name().as_ref() {
                "ScalarVariable" => current = attr(e, "name"),
                "Real" => {
                    if let (Some(n), Some(u)) = (current.as_ref(), attr(e, "unit")) {
                        units.insert(n.clone(), u);
                    }
                }
                _ => {}
            },
            Event::Eof => break,
            _ => {}
        }
    }
    units
}

/// A loaded FMU: its import (the unpacked archive and the library) and its variables.
pub struct Fmu {
    /// How messages name the FMU: the archive's path, or the label given to [`Fmu::from_bytes`].
    pub label: String,
    /// The co-simulation model identifier, also the binary's file name
    /// (`binaries/linux64/<model_identifier>.so`).
    pub model_identifier: String,
    /// The GUID of modelDescription.xml, which the binary checks at instantiation.
    pub guid: String,
    /// Every scalar variable, in the order of modelDescription.xml (index i here is the FMI
    /// index i + 1).
    pub variables: Vec<FmuVariable>,
    by_name: HashMap<String, usize>,
    import: Fmi2Import,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("label", &self.label)
            .field("model_identifier", &self.model_identifier)
            .finish()
    }
}

/// Messages the FMUs sent to the logger callback, by instance name (most recent last, bounded).
static MESSAGES: Mutex<Vec<(String, log::Level, String)>> = Mutex::new(Vec::new());
const MAX_MESSAGES: usize = 256;

struct Collector;

impl log::Log for Collector {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.level() <= log::Level::Warn
    }
    fn log(&self, record: &log::Record) {
        // The fmi crate forwards FMU log messages with module path "logger" and the instance name as target.
        if record.module_path() == Some("logger") && self.enabled(record.metadata()) {
            let mut m = MESSAGES.lock().unwrap_or_else(|e| e.into_inner());
            if m.len() >= MAX_MESSAGES {
                m.remove(0);
            }
            m.push((
                record.target().to_string(),
                record.level(),
                record.args().to_string(),
            ));
        }
    }
    fn flush(&self) {}
}

/// Installs the `log` logger that collects the FMUs' messages for [`take_messages`] (the `fmi`
/// crate forwards the FMUs' logger callbacks to `log`). A program calls it once at start-up; a
/// program that installs a logger of its own gets the messages there instead, and errors then
/// carry no FMU messages.
pub fn install_message_collector() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        if log::set_logger(&Collector).is_ok() {
            log::set_max_level(log::LevelFilter::Warn);
        }
    });
}

/// Takes the messages logged by instance `name` since the last call.
pub fn take_messages(name: &str) -> Vec<String> {
    let mut m = MESSAGES.lock().unwrap_or_else(|e| e.into_inner());
    let (mine, rest): (Vec<_>, Vec<_>) = m.drain(..).partition(|(n, _, _)| n == name);
    *m = rest;
    mine.into_iter().map(|(_, _, msg)| msg).collect()
}

fn with_messages(name: &str, what: String) -> anyhow::Error {
    let msgs = take_messages(name);
    if msgs.is_empty() {
        anyhow!("{what}")
    } else {
        anyhow!("{what}: {}", msgs.join("; "))
    }
}

impl Fmu {
    /// Loads an FMU from a file.
    pub fn load(path: &std::path::Path) -> Result<Self> {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read FMU {}", path.display()))?;
        Self::from_bytes(&path.display().to_string(), bytes)
    }

    /// Loads an FMU from its archive bytes; `label` names it in messages.
    pub fn from_bytes(label: &str, bytes: Vec<u8>) -> Result<Self> {
        // Check the archive ourselves first, for messages that say what is wrong.
        let mut zip = zip::ZipArchive::new(Cursor::new(&bytes))
            .map_err(|e| anyhow!("{label} is not an FMU: not a readable zip archive ({e})"))?;
        let mut xml = String::new();
        zip.by_name("modelDescription.xml")
            .map_err(|_| anyhow!("{label} is not an FMU: it has no modelDescription.xml at the top of the archive"))?
            .read_to_string(&mut xml)
            .map_err(|e| anyhow!("{label}: modelDescription.xml cannot be read ({e})"))?;
        let md: fmi::fmi2::schema::Fmi2ModelDescription = fmi::schema::deserialize(&xml)
            .map_err(|e| anyhow!("{label}: malformed modelDescription.xml: {e}"))?;
        let cs = md
            .co_simulation
            .as_ref()
            .ok_or_else(|| anyhow!("{label}: the FMU does not support Co-Simulation"))?;
        let id = cs.model_identifier.clone();
        let binary = format!("binaries/linux64/{id}.so");
        if zip.by_name(&binary).is_err() {
            let platforms: Vec<String> = (0..zip.len())
                .filter_map(|i| {
                    zip.name_for_index(i)
                        .and_then(|r| r.ok())
                        .map(|n| n.to_string())
                })
                .filter(|n| n.starts_with("binaries/"))
                .collect();
            bail!(
                "{label}: no binary for this platform ({binary} is missing; the archive has {platforms:?})"
            );
        }
        drop(zip);
        let import: Fmi2Import = fmi::import::new(Cursor::new(bytes))
            .map_err(|e| anyhow!("{label}: cannot import the FMU: {e}"))?;
        let md = import.model_description();
        let units = real_units(&xml);
        let mut variables: Vec<FmuVariable> = md
            .model_variables
            .variables
            .iter()
            .map(|v| FmuVariable {
                name: v.name.clone(),
                vr: v.value_reference,
                ty: match v.elem {
                    ScalarVariableElement::Real(_) => VarType::Real,
                    ScalarVariableElement::Integer(_) => VarType::Integer,
                    ScalarVariableElement::Boolean(_) => VarType::Boolean,
                    ScalarVariableElement::String => VarType::String,
                    ScalarVariableElement::Enumeration => VarType::Enumeration,
                },
                causality: v.causality.clone(),
                depends_on: Vec::new(),
                unit: units.get(&v.name).cloned(),
            })
            .collect();
        for u in &md.model_structure.outputs.unknowns {
            let idx = (u.index as usize)
                .checked_sub(1)
                .filter(|i| *i < variables.len())
                .ok_or_else(|| {
                    anyhow!(
                        "{label}: ModelStructure/Outputs index {} out of range",
                        u.index
                    )
                })?;
            let mut deps = Vec::new();
            for d in &u.dependencies {
                let di = (*d as usize)
                    .checked_sub(1)
                    .filter(|i| *i < variables.len())
                    .ok_or_else(|| {
                        anyhow!(
                            "{label}: dependency index {d} of output {} out of range",
                            variables[idx].name
                        )
                    })?;
                deps.push(di);
            }
            variables[idx].depends_on = deps;
        }
        let by_name = variables
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        Ok(Self {
            label: label.to_string(),
            model_identifier: id,
            guid: md.guid.clone(),
            variables,
            by_name,
            import,
        })
    }

    /// The variable named `name`, if the FMU has one.
    pub fn variable(&self, name: &str) -> Option<&FmuVariable> {
        self.by_name.get(name).map(|&i| &self.variables[i])
    }

    /// The index into [`Fmu::variables`] of the variable named `name`, if the FMU has one.
    pub fn variable_index(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }

    /// Instantiates a co-simulation slave named `name`.
    pub fn instantiate(&self, name: &str) -> Result<Slave> {
        let instance = self
            .import
            .instantiate_cs(name, false, false)
            .map_err(|e| {
                with_messages(
                    name,
                    format!(
                        "instantiating '{name}' from {} failed ({e}; a GUID mismatch between \
                     modelDescription.xml and the binary is reported this way)",
                        self.label
                    ),
                )
            })?;
        Ok(Slave {
            name: name.to_string(),
            instance,
        })
    }
}

/// A parameter value to set.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A Real.
    Real(f64),
    /// An Integer, or an Enumeration's item value.
    Integer(i32),
    /// A Boolean.
    Boolean(bool),
    /// A String.
    String(String),
}

impl std::fmt::Display for Value {
    /// The value as a user writes it (`0.4`, `2`, `true`, `kobe`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Real(x) => write!(f, "{}", marths_fmi2::readable(*x)),
            Value::Integer(x) => write!(f, "{x}"),
            Value::Boolean(x) => write!(f, "{x}"),
            Value::String(x) => write!(f, "{x}"),
        }
    }
}

impl Value {
    /// Parses `text` as a value of type `ty`.
    pub fn parse(ty: VarType, text: &str) -> Result<Self, String> {
        let t = text.trim();
        match ty {
            VarType::Real => t
                .parse()
                .map(Value::Real)
                .map_err(|_| format!("'{t}' is not a Real")),
            VarType::Integer | VarType::Enumeration => t
                .parse()
                .map(Value::Integer)
                .map_err(|_| format!("'{t}' is not an Integer")),
            VarType::Boolean => match t {
                "true" | "1" => Ok(Value::Boolean(true)),
                "false" | "0" => Ok(Value::Boolean(false)),
                _ => Err(format!("'{t}' is not a Boolean (true/false)")),
            },
            VarType::String => Ok(Value::String(text.to_string())),
        }
    }

    /// This value as the variable type `ty` expects it: an Integer given for a Real becomes a Real
    /// (SSP parameter sets write whole numbers without a decimal point); an Integer given for an
    /// Enumeration stays an Integer (FMI 2.0 sets both with `fmi2SetInteger`). Anything else is
    /// passed on unchanged, for [`Slave::set`] to check against the type.
    pub fn coerced_to(&self, ty: VarType) -> Value {
        match (ty, self) {
            (VarType::Real, Value::Integer(i)) => Value::Real(f64::from(*i)),
            (_, v) => v.clone(),
        }
    }

    /// The FMI type this value carries (`"Real"`, `"Integer"`, `"Boolean"`, `"String"`), for
    /// messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::Real(_) => "Real",
            Value::Integer(_) => "Integer",
            Value::Boolean(_) => "Boolean",
            Value::String(_) => "String",
        }
    }
}

/// One co-simulation instance.
pub struct Slave {
    /// The instance name given to `fmi2Instantiate` (the SSP component name, e.g. `plant`); errors
    /// and the FMU's log messages are reported under it.
    pub name: String,
    instance: InstanceCS,
}

impl Slave {
    fn check<T>(&self, r: std::result::Result<T, fmi::fmi2::Fmi2Error>, what: &str) -> Result<T> {
        r.map_err(|e| with_messages(&self.name, format!("{}: {what} returned {e}", self.name)))
    }

    /// `fmi2SetupExperiment` without a tolerance, with start time `start` (s) and, if given, stop
    /// time `stop` (s).
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<()> {
        let r = self.instance.setup_experiment(None, start, stop);
        self.check(r, "fmi2SetupExperiment").map(|_| ())
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Result<()> {
        let r = self.instance.enter_initialization_mode();
        self.check(r, "fmi2EnterInitializationMode").map(|_| ())
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        let r = self.instance.exit_initialization_mode();
        self.check(r, "fmi2ExitInitializationMode").map(|_| ())
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> Result<()> {
        let r = self.instance.terminate();
        self.check(r, "fmi2Terminate").map(|_| ())
    }

    /// `fmi2Reset`: back to the state after instantiation (parameters at their start values).
    pub fn reset(&mut self) -> Result<()> {
        let r = self.instance.reset();
        self.check(r, "fmi2Reset").map(|_| ())
    }

    /// Sets each `(name, value)` of `values` (an SSP component's parameters), coerced to the
    /// variable's type; `Err` names the instance, the FMU and a name it does not have.
    pub fn set_named(&mut self, fmu: &Fmu, values: &[(String, Value)]) -> Result<()> {
        for (name, value) in values {
            let var = fmu.variable(name).ok_or_else(|| {
                anyhow!(
                    "system parameter {}.{name}: {} has no variable '{name}'",
                    self.name,
                    fmu.model_identifier
                )
            })?;
            self.set(var, &value.coerced_to(var.ty))?;
        }
        Ok(())
    }

    /// Sets one variable (of the matching type).
    pub fn set(&mut self, var: &FmuVariable, value: &Value) -> Result<()> {
        let vr = [var.vr];
        let what = format!("setting {} = {value}", var.name);
        match (var.ty, value) {
            (VarType::Real, Value::Real(v)) => {
                let r = self.instance.set_real(&vr, &[*v]);
                self.check(r, &what)?;
            }
            (VarType::Integer | VarType::Enumeration, Value::Integer(v)) => {
                let r = self.instance.set_integer(&vr, &[*v]);
                self.check(r, &what)?;
            }
            (VarType::Boolean, Value::Boolean(v)) => {
                let r = self.instance.set_boolean(&vr, &[*v as i32]);
                self.check(r, &what)?;
            }
            (VarType::String, Value::String(s)) => {
                let c = std::ffi::CString::new(s.as_str()).map_err(|_| {
                    anyhow!("{}: {what}: the string contains a NUL byte", self.name)
                })?;
                let r = self.instance.set_string(&vr, &[c]);
                self.check(r, &what)?;
            }
            _ => bail!(
                "{}: {} is a {} variable, the value given is a {}",
                self.name,
                var.name,
                var.ty.as_str(),
                value.type_name()
            ),
        }
        Ok(())
    }

    /// Reads one variable (of any type) as a [`Value`].
    pub fn get(&mut self, var: &FmuVariable) -> Result<Value> {
        let vr = [var.vr];
        let what = format!("reading {}", var.name);
        Ok(match var.ty {
            VarType::Real => {
                let mut v = [0.0];
                let r = self.instance.get_real(&vr, &mut v);
                self.check(r, &what)?;
                Value::Real(v[0])
            }
            VarType::Integer | VarType::Enumeration => {
                let mut v = [0];
                let r = self.instance.get_integer(&vr, &mut v);
                self.check(r, &what)?;
                Value::Integer(v[0])
            }
            VarType::Boolean => {
                let mut v = [0];
                let r = self.instance.get_boolean(&vr, &mut v);
                self.check(r, &what)?;
                Value::Boolean(v[0] != 0)
            }
            VarType::String => {
                let mut v = [std::ffi::CString::default()];
                self.instance
                    .get_string(&vr, &mut v)
                    .map_err(|e| anyhow!("{}: {what}: {e}", self.name))?;
                Value::String(v[0].to_string_lossy().into_owned())
            }
        })
    }

    /// Reads Real variables by value reference into `out` (no allocation).
    pub fn get_reals(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        let r = self.instance.get_real(vrs, out);
        self.check(r, "fmi2GetReal").map(|_| ())
    }

    /// Sets Real variables by value reference (no allocation).
    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        let r = self.instance.set_real(vrs, values);
        self.check(r, "fmi2SetReal").map(|_| ())
    }

    /// One communication step; Discard and Error become errors naming the time (the message is
    /// only formatted on failure: a step allocates nothing).
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        match self.instance.do_step(t, h, true) {
            Ok(_) => Ok(()),
            Err(e) => Err(with_messages(
                &self.name,
                format!(
                    "{}: fmi2DoStep(t = {t} s, h = {h} s) returned {e}",
                    self.name
                ),
            )),
        }
    }
}

//! The study file (TOML) and the trials it defines.
//!
//! A study is the cartesian product configurations x records x controllers x grid points x
//! plants, enumerated in that order (the plant varies fastest). A trial's ID is its position in
//! this enumeration, so the trial with a given ID is the same simulation on any machine, shard or
//! rerun of the same study. The study's hash covers everything that defines the trials (not its
//! name or description): two folders can only be merged when their hashes agree. The format is
//! documented in `docs/campaign.md`.

use crate::benchmark::mode::ControllerMode;
use crate::benchmark::run::RunSpec;
use crate::engine::cosim::Algorithm;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use sha2::Digest;
use std::path::{Path, PathBuf};

/// The largest number of trials a study may define.
pub const MAX_TRIALS: usize = 10_000_000;

/// Parameters the study sets itself (through its own fields): a grid may not set them.
const RESERVED: [&str; 11] = [
    "ns.ground_motion",
    "ns.ground_motion_scale",
    "ref.ground_motion",
    "ref.ground_motion_scale",
    "plant.uncertain",
    "plant.plant_seed",
    "plant.noise",
    "plant.noise_seed",
    "controller.mode",
    "controller.sample_time",
    "controller.target_sample_time",
];

/// The instances of the benchmark system a grid can address.
const INSTANCES: [&str; 4] = ["ns", "plant", "controller", "ref"];

// ---- the file as written ----

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    name: String,
    #[serde(default)]
    description: String,
    records: Vec<String>,
    #[serde(default = "default_scale")]
    scale: f64,
    duration_s: Option<f64>,
    controllers: Vec<String>,
    configs: Vec<ConfigFile>,
    plants: Plants,
    #[serde(default)]
    noise: Noise,
    #[serde(default)]
    grid: Vec<GridFile>,
}

fn default_scale() -> f64 {
    marths_benchmark::DEFAULT_INTENSITY
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    name: String,
    #[serde(default = "one")]
    substeps: u32,
    #[serde(default)]
    algorithm: AlgorithmName,
}

fn one() -> u32 {
    1
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GridFile {
    set: String,
    values: Vec<toml::Value>,
}

// ---- the study as the trials see it ----

/// The coupling algorithm, as the study file names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlgorithmName {
    /// `gauss-seidel`: outputs propagated in dependency order at each point (the default).
    #[default]
    GaussSeidel,
    /// `jacobi`: every instance steps on the previous point's values.
    Jacobi,
}

impl AlgorithmName {
    fn algorithm(self) -> Algorithm {
        match self {
            AlgorithmName::GaussSeidel => Algorithm::GaussSeidel,
            AlgorithmName::Jacobi => Algorithm::Jacobi,
        }
    }
    /// The name in the study file.
    pub fn name(self) -> &'static str {
        match self {
            AlgorithmName::GaussSeidel => "gauss-seidel",
            AlgorithmName::Jacobi => "jacobi",
        }
    }
}

/// A configuration of the loop.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// Label (letters, digits, `-`, `_`), part of every trial's key.
    pub name: String,
    /// Controller and plant steps per 1/1024 s.
    pub substeps: u32,
    /// The coupling algorithm.
    pub algorithm: AlgorithmName,
}

/// The plants: `count` of them, seeds `first_seed ..`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plants {
    /// Sample the benchmark's uncertainty model (`false`: the nominal plant in every trial).
    #[serde(default = "yes")]
    pub uncertain: bool,
    /// Plants per group (at least 1): the seeds `first_seed .. first_seed + count`.
    pub count: u32,
    /// The first plant seed (the plant FMU's `plant_seed`; default 0).
    #[serde(default)]
    pub first_seed: i32,
}

fn yes() -> bool {
    true
}

/// How the sensor noise is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Realisation {
    /// One realisation (noise seed `seed`) for every trial, as the benchmark's fixed-seed block.
    #[default]
    Shared,
    /// Noise seed `seed + plant seed`: a realisation per plant.
    PerTrial,
}

/// The sensor noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Noise {
    /// Sensor noise on (default).
    #[serde(default = "yes")]
    pub enabled: bool,
    /// One realisation for every trial, or one per plant.
    #[serde(default)]
    pub realisation: Realisation,
    /// The noise seed (the plant FMU's `noise_seed`; default 123, the benchmark's), to which
    /// [`Realisation::PerTrial`] adds the plant seed.
    #[serde(default = "default_noise_seed")]
    pub seed: i32,
}

fn default_noise_seed() -> i32 {
    RunSpec::default().noise_seed
}

impl Default for Noise {
    fn default() -> Self {
        Self {
            enabled: true,
            realisation: Realisation::Shared,
            seed: default_noise_seed(),
        }
    }
}

/// One axis of the parameter grid: an FMU parameter and the values it takes (as `--set` text).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridAxis {
    /// `INSTANCE.VARIABLE`.
    pub set: String,
    /// The values it takes, as `--set` text, in the file's order.
    pub values: Vec<String>,
}

/// A ground motion of the study.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyRecord {
    /// As written in the study file: a benchmark record's name or a CSV path.
    pub name: String,
    /// SHA-256 of a CSV file's bytes (`None` for the benchmark's records).
    pub sha256: Option<String>,
}

/// A JSON number (or `null`, read as `None`) parsed by Rust's correctly rounded parser: the
/// shortest representation that serde_json writes comes back with the same bits.
pub fn exact_f64(text: &str) -> Result<Option<f64>, String> {
    let t = text.trim();
    if t == "null" {
        return Ok(None);
    }
    t.parse::<f64>()
        .map(Some)
        .map_err(|_| format!("{t} is not a number"))
}

fn exact_number<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let raw: Box<serde_json::value::RawValue> = Deserialize::deserialize(d)?;
    exact_f64(raw.get())
        .and_then(|x| x.ok_or_else(|| "null is not a number".to_string()))
        .map_err(serde::de::Error::custom)
}

fn exact_optional_number<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    let raw: Box<serde_json::value::RawValue> = Deserialize::deserialize(d)?;
    exact_f64(raw.get()).map_err(serde::de::Error::custom)
}

/// Everything that defines the trials; the study hash is taken over its JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Definition {
    /// The ground motions, in the file's order.
    pub records: Vec<StudyRecord>,
    /// Intensity factor applied to every record (dimensionless; default 0.4, the benchmark's).
    #[serde(deserialize_with = "exact_number")]
    pub scale: f64,
    /// Stop time of every trial (s; `None`: each record's end).
    #[serde(deserialize_with = "exact_optional_number")]
    pub duration_s: Option<f64>,
    /// Controller names as in the study file (`rchp`, `lqg`, `hinf`, `open-loop`).
    pub controllers: Vec<String>,
    /// The loop configurations, in the file's order.
    pub configs: Vec<StudyConfig>,
    /// The plants of each group.
    pub plants: Plants,
    /// The sensor noise.
    pub noise: Noise,
    /// The parameter grid, one axis per swept parameter (empty: one grid point).
    pub grid: Vec<GridAxis>,
}

/// A study, checked, with its hash.
#[derive(Debug, Clone)]
pub struct Study {
    /// The study's `name` (in reports and `study.json`; not part of the hash).
    pub name: String,
    /// The study's `description` (not part of the hash; may be empty).
    pub description: String,
    /// What defines the trials.
    pub definition: Definition,
    /// The first 16 hexadecimal digits of the SHA-256 of the definition's JSON.
    pub hash: String,
    /// What each record's trials pass to the structures' `ground_motion` (absolute CSV paths);
    /// empty for a study read back from a campaign folder (it can be merged, not run).
    record_sources: Vec<String>,
    /// Macro points of each record's trials (empty as `record_sources`).
    record_points: Vec<usize>,
    controllers: Vec<ControllerMode>,
}

/// The folder copy of a study (`study.json`), from which `merge` knows the trials.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyJson {
    format: u32,
    name: String,
    description: String,
    hash: String,
    definition: Definition,
}

/// One trial of a study.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Trial {
    /// The trial's ID: its position in the study's enumeration.
    pub id: usize,
    /// Index into [`Definition::configs`].
    pub config: usize,
    /// Index into [`Definition::records`].
    pub record: usize,
    /// Index into [`Definition::controllers`].
    pub controller: usize,
    /// Index of the value of each grid axis.
    pub grid: Vec<usize>,
    /// The plant FMU's `plant_seed` for this trial.
    pub plant_seed: i32,
    /// The plant FMU's `noise_seed` for this trial.
    pub noise_seed: i32,
}

fn controller_mode(name: &str) -> Option<ControllerMode> {
    Some(match name {
        "rchp" => ControllerMode::Rchp,
        "rchp-lagrange" => ControllerMode::RchpLagrange,
        "lqg" => ControllerMode::Lqg,
        "hinf" => ControllerMode::Hinf,
        "open-loop" => ControllerMode::OpenLoop,
        _ => return None,
    })
}

fn grid_text(v: &toml::Value) -> Option<String> {
    Some(match v {
        toml::Value::Float(x) => format!("{x:?}"),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::String(s) => s.clone(),
        _ => return None,
    })
}

fn sha256_hex(bytes: &[u8]) -> String {
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl Study {
    /// `Err` unless `there`, the study of the campaign folder `dir`, is this one; the message ends
    /// with `hint`.
    pub fn check_same(&self, there: &Study, dir: &Path, hint: &str) -> Result<()> {
        if there.hash != self.hash {
            bail!(
                "{} holds study '{}' (hash {}), not '{}' (hash {}){hint}",
                dir.display(),
                there.name,
                there.hash,
                self.name,
                self.hash
            );
        }
        Ok(())
    }

    /// Reads and checks a study file; CSV records are resolved against the file's folder.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the study file {}", path.display()))?;
        let folder = path.parent().unwrap_or(Path::new("."));
        Self::parse(&text, &path.display().to_string(), folder)
    }

    /// Parses and checks study text; `label` names it in errors, `folder` anchors CSV paths.
    pub fn parse(text: &str, label: &str, folder: &Path) -> Result<Self> {
        let file: StudyFile =
            toml::from_str(text).map_err(|e| anyhow::anyhow!("study file {label}: {e}"))?;
        let err = |what: String| anyhow::anyhow!("study file {label}: {what}");
        if file.name.trim().is_empty() {
            return Err(err("`name` is empty".into()));
        }
        if file.records.is_empty() {
            return Err(err(
                "`records` is empty: name at least one ground motion".into()
            ));
        }
        let mut records = Vec::new();
        let mut record_sources = Vec::new();
        let mut record_points = Vec::new();
        for name in &file.records {
            if records.iter().any(|r: &StudyRecord| &r.name == name) {
                return Err(err(format!("records: '{name}' is listed twice")));
            }
            let (source, sha256) = if marths_benchmark::Record::builtin(name).is_some() {
                (name.clone(), None)
            } else {
                let p = folder.join(name);
                let bytes = std::fs::read(&p).map_err(|e| {
                    err(format!(
                        "records: '{name}' is neither a benchmark record ({}) nor a readable CSV file ({}: {e})",
                        marths_benchmark::ground_motion::BUILTIN_RECORDS.join(", "),
                        p.display()
                    ))
                })?;
                let abs = std::fs::canonicalize(&p).unwrap_or(p);
                (abs.display().to_string(), Some(sha256_hex(&bytes)))
            };
            let rec = marths_benchmark::Record::resolve(&source)
                .map_err(|e| err(format!("records: '{name}': {e}")))?;
            let mut points = rec.n_samples(marths_benchmark::DT_S);
            if let Some(d) = file.duration_s {
                if !(d.is_finite() && d > 0.0) {
                    return Err(err(format!(
                        "duration_s = {d}: must be a positive number of seconds"
                    )));
                }
                points = points.min((d / marths_benchmark::DT_S).round() as usize + 1);
            }
            if points < 3 {
                return Err(err(format!(
                    "record '{name}': the trials would have {points} points; J1-J10 need at least 3"
                )));
            }
            records.push(StudyRecord {
                name: name.clone(),
                sha256,
            });
            record_sources.push(source);
            record_points.push(points);
        }
        if !(file.scale.is_finite() && file.scale > 0.0) {
            return Err(err(format!(
                "scale = {}: must be a positive number",
                file.scale
            )));
        }
        if file.controllers.is_empty() {
            return Err(err("`controllers` is empty".into()));
        }
        let mut controllers = Vec::new();
        for (i, c) in file.controllers.iter().enumerate() {
            let mode = controller_mode(c).ok_or_else(|| {
                err(format!(
                    "controllers: unknown controller '{c}' (rchp, rchp-lagrange, lqg, hinf, open-loop)"
                ))
            })?;
            if file.controllers[..i].contains(c) {
                return Err(err(format!("controllers: '{c}' is listed twice")));
            }
            controllers.push(mode);
        }
        if file.configs.is_empty() {
            return Err(err(
                "no [[configs]]: give at least one (name, substeps, algorithm)".into(),
            ));
        }
        let mut configs: Vec<StudyConfig> = Vec::new();
        for c in &file.configs {
            let ok_name = !c.name.is_empty()
                && c.name
                    .chars()
                    .all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_');
            if !ok_name {
                return Err(err(format!(
                    "configs: name '{}' must be letters, digits, '-' or '_'",
                    c.name
                )));
            }
            if configs.iter().any(|k| k.name == c.name) {
                return Err(err(format!("configs: '{}' is defined twice", c.name)));
            }
            if !(1..=1024).contains(&c.substeps) {
                return Err(err(format!(
                    "configs '{}': substeps = {} must be 1..1024",
                    c.name, c.substeps
                )));
            }
            configs.push(StudyConfig {
                name: c.name.clone(),
                substeps: c.substeps,
                algorithm: c.algorithm,
            });
        }
        let p = &file.plants;
        if p.count == 0 {
            return Err(err("plants.count = 0: give at least one plant".into()));
        }
        let last_seed = i64::from(p.first_seed) + i64::from(p.count) - 1;
        let noise_top = match file.noise.realisation {
            Realisation::Shared => i64::from(file.noise.seed),
            Realisation::PerTrial => i64::from(file.noise.seed) + last_seed,
        };
        if last_seed > i64::from(i32::MAX) || noise_top > i64::from(i32::MAX) {
            return Err(err(
                "plants: the plant (or per-trial noise) seeds would pass 2^31 - 1".into(),
            ));
        }
        let mut grid: Vec<GridAxis> = Vec::new();
        for g in &file.grid {
            let Some((inst, var)) = g.set.split_once('.') else {
                return Err(err(format!(
                    "grid: set = '{}': expected INSTANCE.VARIABLE",
                    g.set
                )));
            };
            if !INSTANCES.contains(&inst) || var.is_empty() {
                return Err(err(format!(
                    "grid: set = '{}': the instance must be one of {}",
                    g.set,
                    INSTANCES.join(", ")
                )));
            }
            if RESERVED.contains(&g.set.as_str()) {
                return Err(err(format!(
                    "grid: '{}' is set by the study itself (records, scale, plants, noise, controllers, configs)",
                    g.set
                )));
            }
            if grid.iter().any(|a| a.set == g.set) {
                return Err(err(format!("grid: '{}' appears twice", g.set)));
            }
            if g.values.is_empty() {
                return Err(err(format!("grid: '{}' has no values", g.set)));
            }
            let mut values: Vec<String> = Vec::new();
            for v in &g.values {
                let t = grid_text(v).ok_or_else(|| {
                    err(format!(
                        "grid: '{}': {} is not a number, boolean or string",
                        g.set,
                        v.type_str()
                    ))
                })?;
                if values.contains(&t) {
                    return Err(err(format!(
                        "grid: '{}': the value {t} appears twice",
                        g.set
                    )));
                }
                values.push(t);
            }
            grid.push(GridAxis {
                set: g.set.clone(),
                values,
            });
        }
        let definition = Definition {
            records,
            scale: file.scale,
            duration_s: file.duration_s,
            controllers: file.controllers.clone(),
            configs,
            plants: file.plants.clone(),
            noise: file.noise,
            grid,
        };
        let mut study = Self::from_definition(file.name, file.description, definition)?;
        study.record_sources = record_sources;
        study.record_points = record_points;
        Ok(study)
    }

    fn from_definition(name: String, description: String, definition: Definition) -> Result<Self> {
        let controllers = definition
            .controllers
            .iter()
            .map(|c| controller_mode(c).with_context(|| format!("unknown controller '{c}'")))
            .collect::<Result<Vec<_>>>()?;
        let json = serde_json::to_string(&definition)?;
        let hash = sha256_hex(json.as_bytes())[..16].to_string();
        let study = Self {
            name,
            description,
            definition,
            hash,
            record_sources: Vec::new(),
            record_points: Vec::new(),
            controllers,
        };
        let mut n: usize = 1;
        for f in study.radices() {
            n = n
                .checked_mul(f)
                .filter(|n| *n <= MAX_TRIALS)
                .with_context(|| {
                    format!("the study defines more than {MAX_TRIALS} trials; split it")
                })?;
        }
        Ok(study)
    }

    /// This study with its definition changed by `change` (the records stay): a new hash.
    pub fn modified(&self, change: impl FnOnce(&mut Definition)) -> Result<Self> {
        let mut d = self.definition.clone();
        change(&mut d);
        if d.records != self.definition.records || d.duration_s != self.definition.duration_s {
            bail!(
                "study '{}': a modified study keeps its records and duration",
                self.name
            );
        }
        if d.configs.is_empty() || d.plants.count == 0 {
            bail!(
                "study '{}': a study needs at least one configuration and one plant",
                self.name
            );
        }
        let mut s = Self::from_definition(self.name.clone(), self.description.clone(), d)?;
        s.record_sources = self.record_sources.clone();
        s.record_points = self.record_points.clone();
        Ok(s)
    }

    /// The study as `study.json` in a campaign folder.
    pub fn to_json(&self) -> Result<String> {
        let j = StudyJson {
            format: 1,
            name: self.name.clone(),
            description: self.description.clone(),
            hash: self.hash.clone(),
            definition: self.definition.clone(),
        };
        Ok(serde_json::to_string_pretty(&j)? + "\n")
    }

    /// Reads a `study.json` back (a study that can be merged, not run); `label` names it in errors.
    pub fn from_json(text: &str, label: &str) -> Result<Self> {
        let j: StudyJson =
            serde_json::from_str(text).with_context(|| format!("{label}: not a study file"))?;
        if j.format != 1 {
            bail!(
                "{label}: study format {} (this marths reads format 1)",
                j.format
            );
        }
        let s = Self::from_definition(j.name, j.description, j.definition)
            .with_context(|| label.to_string())?;
        if s.hash != j.hash {
            bail!(
                "{label}: the recorded hash {} does not match its definition ({}); the file was edited",
                j.hash,
                s.hash
            );
        }
        Ok(s)
    }

    /// Sizes of the enumeration's axes, slowest first: configs, records, controllers, each grid
    /// axis, plants.
    fn radices(&self) -> Vec<usize> {
        let d = &self.definition;
        let mut r = vec![d.configs.len(), d.records.len(), d.controllers.len()];
        r.extend(d.grid.iter().map(|g| g.values.len()));
        r.push(d.plants.count as usize);
        r
    }

    /// The number of trials.
    pub fn len(&self) -> usize {
        self.radices().iter().product()
    }

    /// Whether the study has no trials (never: every axis has at least one entry).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The trial with ID `id` (`id < len()`).
    pub fn trial(&self, id: usize) -> Trial {
        assert!(id < self.len(), "trial {id} of a study of {}", self.len());
        let radices = self.radices();
        let mut digits = vec![0; radices.len()];
        let mut rest = id;
        for (d, r) in digits.iter_mut().zip(&radices).rev() {
            *d = rest % r;
            rest /= r;
        }
        let d = &self.definition;
        let plant_seed = d.plants.first_seed + digits[radices.len() - 1] as i32;
        Trial {
            id,
            config: digits[0],
            record: digits[1],
            controller: digits[2],
            grid: digits[3..radices.len() - 1].to_vec(),
            plant_seed,
            noise_seed: match d.noise.realisation {
                Realisation::Shared => d.noise.seed,
                Realisation::PerTrial => d.noise.seed + plant_seed,
            },
        }
    }

    /// The controller of a trial.
    pub fn controller(&self, t: &Trial) -> ControllerMode {
        self.controllers[t.controller]
    }

    /// The grid settings of a trial: `(INSTANCE.VARIABLE, value)`.
    pub fn grid_values<'a>(&'a self, t: &Trial) -> Vec<(&'a str, &'a str)> {
        self.definition
            .grid
            .iter()
            .zip(&t.grid)
            .map(|(a, &i)| (a.set.as_str(), a.values[i].as_str()))
            .collect()
    }

    /// The readable key of a trial: `config/record/controller[/set=value...]/plant seed`.
    pub fn key(&self, t: &Trial) -> String {
        let mut parts = vec![
            self.definition.configs[t.config].name.clone(),
            self.definition.records[t.record].name.clone(),
            self.controller(t).label().to_string(),
        ];
        parts.extend(self.grid_values(t).iter().map(|(s, v)| format!("{s}={v}")));
        parts.push(t.plant_seed.to_string());
        parts.join("/")
    }

    /// A trial's parameters, for its JSON line.
    pub fn params_json(&self, t: &Trial) -> serde_json::Value {
        let set: serde_json::Map<String, serde_json::Value> = self
            .grid_values(t)
            .into_iter()
            .map(|(s, v)| (s.to_string(), serde_json::Value::String(v.to_string())))
            .collect();
        let d = &self.definition;
        serde_json::json!({
            "config": d.configs[t.config].name,
            "record": d.records[t.record].name,
            "controller": self.controller(t).label(),
            "plant_seed": t.plant_seed,
            "noise_seed": t.noise_seed,
            "set": set,
        })
    }

    /// Whether the study can be run (it was read from a study file, not from a folder).
    pub fn runnable(&self) -> bool {
        self.record_sources.len() == self.definition.records.len()
    }

    /// The run of a trial and its number of macro points.
    pub fn run_spec(&self, t: &Trial) -> (RunSpec, usize) {
        assert!(
            self.runnable(),
            "a study read from study.json cannot be run"
        );
        let d = &self.definition;
        let c = &d.configs[t.config];
        let spec = RunSpec {
            controller: self.controller(t),
            record: self.record_sources[t.record].clone(),
            scale: d.scale,
            uncertain: d.plants.uncertain,
            plant_seed: t.plant_seed,
            noise: d.noise.enabled,
            noise_seed: t.noise_seed,
            substeps: c.substeps,
            algorithm: c.algorithm.algorithm(),
            duration: d.duration_s,
            overrides: self
                .grid_values(t)
                .into_iter()
                .map(|(s, v)| {
                    let (i, n) = s.split_once('.').expect("checked INSTANCE.VARIABLE");
                    (i.to_string(), n.to_string(), v.to_string())
                })
                .collect(),
        };
        (spec, self.record_points[t.record])
    }

    /// The summary group of a trial (all but the plant): trials `g * plants .. (g + 1) * plants`.
    pub fn group_of(&self, id: usize) -> usize {
        id / self.definition.plants.count as usize
    }

    /// The number of summary groups.
    pub fn groups(&self) -> usize {
        self.len() / self.definition.plants.count as usize
    }
}

/// `K/N` (0-based shard K of N).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K: this shard's number, 0 ..= N - 1.
    pub index: usize,
    /// N: the number of shards (at least 1).
    pub count: usize,
}

impl Shard {
    /// The whole study as one shard, `0/1`.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Whether trial `id` belongs to this shard (IDs dealt round-robin).
    pub fn contains(&self, id: usize) -> bool {
        id % self.count == self.index
    }

    /// The shard's file in a campaign folder.
    pub fn file_name(&self) -> String {
        if self.count == 1 {
            "trials.jsonl".into()
        } else {
            format!("trials.{}-of-{}.jsonl", self.index, self.count)
        }
    }

    /// The shard's file in `dir`.
    pub fn path(&self, dir: &Path) -> PathBuf {
        dir.join(self.file_name())
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard {s}: expected K/N with 0 <= K < N (e.g. 0/4)");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = r#"
name = "t"
records = ["el-centro", "kobe"]
controllers = ["rchp", "lqg"]
duration_s = 1.0
[[configs]]
name = "lab"
[[configs]]
name = "fast"
substeps = 4
algorithm = "jacobi"
[plants]
count = 3
first_seed = 10
[noise]
realisation = "per-trial"
seed = 1000
[[grid]]
set = "controller.gamma_factor"
values = [1.1, 1.5]
"#;

    fn small() -> Study {
        Study::parse(SMALL, "t.toml", Path::new(".")).unwrap()
    }

    #[test]
    fn trials_are_enumerated_with_the_plant_fastest() {
        let s = small();
        assert_eq!(s.len(), 2 * 2 * 2 * 2 * 3);
        let t = s.trial(0);
        assert_eq!(
            s.key(&t),
            "lab/el-centro/RCHP/controller.gamma_factor=1.1/10"
        );
        assert_eq!((t.plant_seed, t.noise_seed), (10, 1010));
        let t = s.trial(4);
        assert_eq!(
            s.key(&t),
            "lab/el-centro/RCHP/controller.gamma_factor=1.5/11"
        );
        let t = s.trial(47);
        assert_eq!(s.key(&t), "fast/kobe/LQG/controller.gamma_factor=1.5/12");
        let (spec, points) = s.run_spec(&t);
        assert_eq!(points, 1025);
        assert_eq!((spec.substeps, spec.algorithm), (4, Algorithm::Jacobi));
        assert_eq!(
            spec.overrides,
            vec![("controller".into(), "gamma_factor".into(), "1.5".into())]
        );
        // Every key is distinct, and the groups hold consecutive IDs.
        let keys: std::collections::BTreeSet<String> =
            (0..s.len()).map(|i| s.key(&s.trial(i))).collect();
        assert_eq!(keys.len(), s.len());
        assert_eq!((s.groups(), s.group_of(5), s.group_of(6)), (16, 1, 2));
    }

    #[test]
    fn the_hash_covers_the_trials_not_the_labels_and_survives_study_json() {
        let s = small();
        let relabelled = SMALL.replace("name = \"t\"", "name = \"u\"\ndescription = \"x\"");
        let r = Study::parse(&relabelled, "u.toml", Path::new(".")).unwrap();
        assert_eq!(s.hash, r.hash);
        let more = SMALL.replace("count = 3", "count = 4");
        assert_ne!(
            s.hash,
            Study::parse(&more, "t.toml", Path::new(".")).unwrap().hash
        );
        let back = Study::from_json(&s.to_json().unwrap(), "study.json").unwrap();
        assert_eq!((back.hash.clone(), back.len()), (s.hash.clone(), s.len()));
        assert!(!back.runnable());
        let odd = SMALL.replace(
            "duration_s = 1.0",
            "duration_s = 1.2345678901234567\nscale = 0.123456789012345678",
        );
        let o = Study::parse(&odd, "t.toml", Path::new(".")).unwrap();
        let back = Study::from_json(&o.to_json().unwrap(), "study.json").unwrap();
        assert_eq!(back.definition, o.definition);
        let edited = s.to_json().unwrap().replace("\"count\": 3", "\"count\": 5");
        let e = Study::from_json(&edited, "study.json").unwrap_err();
        assert!(format!("{e:#}").contains("does not match"), "{e:#}");
    }

    #[test]
    fn bad_studies_say_what_is_wrong() {
        let cases = [
            (SMALL.replace("\"kobe\"", "\"nowhere.csv\""), "nowhere.csv"),
            (
                SMALL.replace("\"lqg\"", "\"pid\""),
                "unknown controller 'pid'",
            ),
            (
                SMALL.replace("substeps = 4", "substeps = 0"),
                "substeps = 0",
            ),
            (
                SMALL.replace("controller.gamma_factor", "plant.plant_seed"),
                "set by the study itself",
            ),
            (
                SMALL.replace("controller.gamma_factor", "gamma_factor"),
                "INSTANCE.VARIABLE",
            ),
            (SMALL.replace("count = 3", "count = 0"), "plants.count = 0"),
            (
                SMALL.replace("duration_s = 1.0", "duration_s = 0.001"),
                "at least 3",
            ),
            (SMALL.replace("[plants]", "[plant]"), "plant"),
            (
                SMALL.replace("values = [1.1, 1.5]", "values = [1.1, 1.1]"),
                "twice",
            ),
            (
                SMALL.replace("name = \"fast\"", "name = \"lab\""),
                "defined twice",
            ),
        ];
        for (text, needle) in cases {
            let e = Study::parse(&text, "t.toml", Path::new(".")).unwrap_err();
            let msg = format!("{e:#}");
            assert!(msg.contains(needle), "{needle}: {msg}");
            assert!(msg.starts_with("study file t.toml"), "{msg}");
        }
    }

    #[test]
    fn shards_partition_the_ids() {
        let s: Shard = "1/3".parse().unwrap();
        assert_eq!(
            (0..9).filter(|i| s.contains(*i)).collect::<Vec<_>>(),
            vec![1, 4, 7]
        );
        assert_eq!(s.file_name(), "trials.1-of-3.jsonl");
        assert_eq!(Shard::WHOLE.file_name(), "trials.jsonl");
        for bad in ["3/3", "1", "a/2", "0/0", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}

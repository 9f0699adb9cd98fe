//! One run of a system: build, step for a number of points, record every output; the results
//! written atomically; an unconnected instance split off and its recording shared between runs.

use crate::engine::cosim::{System, SystemOptions};
use crate::engine::ssp::{FmuSource, SystemDescription};
use anyhow::{Context, Result, bail};
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

/// The recorded outputs of a run, sampled at every macro point.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Column names, `instance.variable` for every Real output, in recording order.
    pub names: Vec<String>,
    /// The time of each recorded communication point (s), from the start time in steps of the
    /// system's step size.
    pub time: Vec<f64>,
    /// Row-major: `data[k * names.len() + j]`.
    pub data: Vec<f64>,
    /// The unit of each column of `names` (`""` where the FMU declares none).
    pub units: Vec<String>,
    /// Every instance's parameters and calculated parameters after initialisation
    /// (`instance.variable`, value): what ran, read back from the FMUs.
    pub parameters: Vec<(String, crate::engine::fmu::Value)>,
}

impl Recording {
    /// The recorded values of the column `name` (one per entry of `time`), if it was recorded.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.names.iter().position(|n| n == name)?;
        let w = self.names.len();
        Some(
            self.time
                .iter()
                .enumerate()
                .map(|(k, _)| self.data[k * w + j])
                .collect(),
        )
    }

    /// Every column by name (copies; for [`signals_from_columns`]).
    pub fn columns(&self) -> HashMap<String, Vec<f64>> {
        self.names
            .iter()
            .filter_map(|n| self.column(n).map(|c| (n.clone(), c)))
            .collect()
    }

    /// `{"time": "s", "<instance.variable>": "<unit>", ...}`: the units of [`write_csv`]'s
    /// columns, for the `results.units.json` beside it (a units row would not be readable by CSV
    /// readers such as `fmpy.util.read_csv`).
    ///
    /// [`write_csv`]: Self::write_csv
    pub fn units_json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        m.insert("time".into(), serde_json::json!("s"));
        for (n, u) in self.names.iter().zip(&self.units) {
            m.insert(n.clone(), serde_json::json!(u));
        }
        serde_json::Value::Object(m)
    }

    /// Writes `time,<names>` CSV atomically (a partial file never carries the final name, and is
    /// removed when writing fails).
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let tmp = partial_path(path);
        let r = self.write_csv_to(&tmp).and_then(|_| {
            std::fs::rename(&tmp, path)
                .with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))
        });
        if r.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        r
    }

    fn write_csv_to(&self, tmp: &Path) -> Result<()> {
        {
            let file = std::fs::File::create(tmp)
                .with_context(|| format!("cannot create {}", tmp.display()))?;
            let mut w = std::io::BufWriter::new(file);
            write!(w, "time")?;
            for n in &self.names {
                write!(w, ",{n}")?;
            }
            writeln!(w)?;
            let cols = self.names.len();
            for (k, t) in self.time.iter().enumerate() {
                write!(w, "{t:?}")?;
                for v in &self.data[k * cols..(k + 1) * cols] {
                    write!(w, ",{v:?}")?;
                }
                writeln!(w)?;
            }
            w.flush()
                .with_context(|| format!("writing {}", tmp.display()))?;
        }
        Ok(())
    }
}

fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

/// Writes text atomically (no partial file is left behind on failure).
pub fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = partial_path(path);
    let r = std::fs::write(&tmp, text)
        .with_context(|| format!("cannot write {}", tmp.display()))
        .and_then(|_| {
            std::fs::rename(&tmp, path)
                .with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))
        });
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

/// Runs a system to `points` macro points, recording every output; `progress` is called with the
/// number of points done.
pub fn run_system(
    desc: &SystemDescription,
    source: &FmuSource,
    opts: &SystemOptions,
    points: usize,
    mut progress: impl FnMut(usize),
) -> Result<Recording> {
    let mut sys = System::build(desc, source, opts)?;
    let parameters = sys.parameters()?;
    let names = sys.output_names();
    let units = sys.output_units();
    let w = names.len();
    let mut time = Vec::with_capacity(points);
    let mut data = Vec::with_capacity(points * w);
    let mut row = Vec::with_capacity(w);
    for k in 0..points {
        if k > 0 {
            sys.step()?;
        }
        time.push(sys.time());
        sys.outputs_into(&mut row);
        if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            bail!(
                "{} became {} at t = {} s: the loop is unstable (stopped there)",
                names[j],
                row[j],
                sys.time()
            );
        }
        data.extend_from_slice(&row);
        if k % 1024 == 0 {
            progress(k);
        }
    }
    progress(points);
    sys.terminate()?;
    Ok(Recording {
        names,
        units,
        time,
        data,
        parameters,
    })
}

/// A system split in two: the system without one instance, and that instance alone.
pub struct SplitSystem {
    /// The system without the instance, with the options that concern the remaining instances.
    pub rest: (SystemDescription, SystemOptions),
    /// The instance alone (no connections), with its own overrides and sub-steps.
    pub alone: (SystemDescription, SystemOptions),
}

/// Splits instance `name` off a system when no connection starts or ends at it (its outputs then
/// depend on its own parameters only, as the benchmark's reference structure `ref`): the rest
/// runs without it and the instance can run once for many runs of the rest. Overrides and
/// sub-steps go with their instance. `None` when the instance is absent or connected.
pub fn split_off_instance(
    desc: &SystemDescription,
    opts: &SystemOptions,
    name: &str,
) -> Option<SplitSystem> {
    let i = desc.components.iter().position(|c| c.name == name)?;
    if desc
        .connections
        .iter()
        .any(|c| c.start_element == name || c.end_element == name)
    {
        return None;
    }
    let mut rest = desc.clone();
    let component = rest.components.remove(i);
    let alone = SystemDescription {
        name: format!("{} ({name} alone)", desc.name),
        components: vec![component],
        connections: Vec::new(),
        start_time: desc.start_time,
        stop_time: desc.stop_time,
        step_size: desc.step_size,
    };
    let (mine, others): (Vec<_>, Vec<_>) =
        opts.overrides.iter().cloned().partition(|o| o.0 == name);
    let mut substeps = opts.substeps.clone();
    let own_substeps = substeps.remove(name);
    let rest_opts = SystemOptions {
        overrides: others,
        substeps,
        ..opts.clone()
    };
    let alone_opts = SystemOptions {
        overrides: mine,
        substeps: own_substeps
            .map(|n| HashMap::from([(name.to_string(), n)]))
            .unwrap_or_default(),
        ..opts.clone()
    };
    Some(SplitSystem {
        rest: (rest, rest_opts),
        alone: (alone, alone_opts),
    })
}

/// A recording shared between threads once made (or the error that stopped it).
type SharedRecording = Arc<OnceLock<Result<Arc<Recording>, String>>>;

/// Recordings of an instance run alone, computed once per distinct set-up (description, options
/// and number of points) and shared by every run that needs it, across threads.
#[derive(Default)]
pub struct RecordingCache {
    runs: Mutex<HashMap<String, SharedRecording>>,
    computed: std::sync::atomic::AtomicUsize,
}

impl RecordingCache {
    /// The recording of `desc` run for `points` points: from the cache, or run now (other threads
    /// asking for the same set-up meanwhile wait for this run).
    pub fn get(
        &self,
        desc: &SystemDescription,
        source: &FmuSource,
        opts: &SystemOptions,
        points: usize,
    ) -> Result<Arc<Recording>> {
        let key = format!(
            "{:?}|{:?}|{:?}|{:?}|{:?}|{points}",
            desc.components,
            opts.overrides,
            opts.substeps
                .iter()
                .collect::<std::collections::BTreeMap<_, _>>(),
            opts.algorithm,
            opts.dt
        );
        let slot = self
            .runs
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .entry(key)
            .or_default()
            .clone();
        slot.get_or_init(|| {
            self.computed
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            run_system(desc, source, opts, points, |_| {})
                .map(Arc::new)
                .map_err(|e| format!("{e:#}"))
        })
        .clone()
        .map_err(|e| anyhow::anyhow!("{} alone: {e}", desc.name))
    }

    /// How many runs the cache made.
    pub fn runs_made(&self) -> usize {
        self.computed.load(std::sync::atomic::Ordering::Relaxed)
    }
}

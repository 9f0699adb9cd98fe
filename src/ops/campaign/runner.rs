//! Running a study, or one shard of it, into a campaign folder.

use crate::benchmark::metrics::{Metrics, Realizability};
use crate::benchmark::run::{
    apply_spec, benchmark_metrics, benchmark_metrics_with_reference, system_options,
};
use crate::engine::fmu::Fmu;
use crate::engine::run::{Recording, RecordingCache, run_system, split_off_instance};
use crate::engine::ssp::{FmuSource, SystemDescription};
use crate::ops::campaign::shard::{ShardFile, Status, TrialLine};
use crate::ops::campaign::study::{Shard, Study, Trial};
use anyhow::{Context, Result, anyhow, bail};
use fmi::fmi2::schema::Causality;
use rayon::prelude::*;
use std::collections::{BTreeMap, HashSet};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// The instance whose outputs depend on the record and scale only (the benchmark's reference
/// structure): run once per record for all trials of a shard.
pub const REFERENCE_INSTANCE: &str = "ref";

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The campaign folder.
    pub dir: PathBuf,
    /// The shard to run (`Shard::WHOLE` for the whole study).
    pub shard: Shard,
    /// Worker threads.
    pub threads: usize,
    /// No progress bar or progress lines.
    pub quiet: bool,
    /// Folder with `benchmark.ssp` and the FMUs.
    pub dist: PathBuf,
    /// Run the reference structure once per record and shard (`false`: in every trial).
    pub reference_cache: bool,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// The shard's file.
    pub file: PathBuf,
    /// Trials of the shard.
    pub shard_trials: usize,
    /// Trials already in the shard's file before this run (skipped).
    pub already_done: usize,
    /// Trials run now.
    pub ran: usize,
    /// How many of those failed.
    pub failed: usize,
    /// Bytes of a torn last line dropped from the file.
    pub torn_bytes: usize,
    /// Reference runs made (once per record and set-up with the cache).
    pub reference_runs: usize,
    /// Wall time of this run (s).
    pub wall_s: f64,
    /// Worker threads used.
    pub threads: usize,
}

impl RunSummary {
    /// One line for the console.
    pub fn line(&self) -> String {
        let rate = if self.wall_s > 0.0 && self.ran > 0 {
            format!(
                ", {:.2} trials/s on {} threads",
                self.ran as f64 / self.wall_s,
                self.threads
            )
        } else {
            String::new()
        };
        let reference = match self.reference_runs {
            0 => String::new(),
            1 => ", 1 reference run".to_string(),
            n => format!(", {n} reference runs"),
        };
        format!(
            "{}: {} trials in the shard, {} already done, {} run now ({} failed) in {:.1} s{rate}{reference}",
            self.file.display(),
            self.shard_trials,
            self.already_done,
            self.ran,
            self.failed,
            self.wall_s
        )
    }
}

/// Writes `study.json` into the folder, or checks that the one there is this study's. `shard`
/// keeps the temporary files of shards that start at once apart.
pub fn prepare_folder(study: &Study, dir: &Path, shard: Shard) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join("study.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let there = Study::from_json(&text, &path.display().to_string())?;
            let hint = ": a campaign folder holds one study; use another --out";
            study.check_same(&there, dir, hint)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // Shards may start at once, on several machines: each writes its own temporary file
            // and renames it (the content is the same).
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.subsec_nanos());
            let tmp = dir.join(format!(
                ".study.json.{}-of-{}.{}.{nanos}.partial",
                shard.index,
                shard.count,
                std::process::id()
            ));
            std::fs::write(&tmp, study.to_json()?)
                .and_then(|_| std::fs::rename(&tmp, &path))
                .with_context(|| format!("writing {}", path.display()))
        }
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

/// Checks the grid's `INSTANCE.VARIABLE` names against the system's FMUs before any trial runs
/// (a bad value still fails only its trials).
fn check_grid(study: &Study, desc: &SystemDescription, source: &FmuSource) -> Result<()> {
    let mut fmus: BTreeMap<String, Fmu> = BTreeMap::new();
    for axis in &study.definition.grid {
        let (inst, var) = axis.set.split_once('.').expect("checked by the study");
        let c = desc
            .components
            .iter()
            .find(|c| c.name == inst)
            .ok_or_else(|| anyhow!("grid: the system has no instance '{inst}'"))?;
        if !fmus.contains_key(&c.source) {
            let (label, bytes) = source.read(&c.source)?;
            fmus.insert(c.source.clone(), Fmu::from_bytes(&label, bytes)?);
        }
        let fmu = &fmus[&c.source];
        let ok = fmu
            .variable(var)
            .is_some_and(|v| matches!(v.causality, Causality::Parameter | Causality::Input));
        if !ok {
            let names: Vec<&str> = fmu
                .variables
                .iter()
                .filter(|v| v.causality == Causality::Parameter)
                .map(|v| v.name.as_str())
                .collect();
            bail!(
                "grid: '{}': {} has no parameter '{var}' (its parameters: {})",
                axis.set,
                fmu.model_identifier,
                names.join(", ")
            );
        }
    }
    Ok(())
}

/// Loads the benchmark system from `dist/benchmark.ssp`.
pub fn load_benchmark(dist: &Path) -> Result<(SystemDescription, FmuSource)> {
    let path = dist.join("benchmark.ssp");
    SystemDescription::load(&path).with_context(|| {
        format!(
            "loading {} (build it with `marths package`)",
            path.display()
        )
    })
}

/// What a trial measured: J1-J10 and, where the system has the benchmark's plant, the
/// realizability of its commands.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    /// J1-J10.
    pub metrics: Metrics,
    /// Peak command voltages and high-frequency command content.
    pub realizability: Option<Realizability>,
}

/// The names of [`TrialResult::named`]'s realizability entries, in its order.
pub const REALIZABILITY_KEYS: [&str; 4] = ["peak_V_1", "peak_V_2", "hf_rms_mm_1", "hf_rms_mm_2"];

impl TrialResult {
    fn of(rec: &Recording, metrics: Metrics) -> Self {
        // The two voltage columns only (not a copy of every column).
        let v = rec.column("plant.v_1").zip(rec.column("plant.v_2"));
        Self {
            metrics,
            realizability: v
                .map(|(v1, v2)| Realizability::of_voltages([&v1, &v2], marths_benchmark::FS_HZ)),
        }
    }

    /// J1_1 ... J10_theta3, then [`REALIZABILITY_KEYS`] when there are such values.
    pub fn named(&self) -> Vec<(String, f64)> {
        let mut v = self.metrics.named();
        if let Some(r) = &self.realizability {
            let values = [r.peak_v[0], r.peak_v[1], r.hf_rms_mm[0], r.hf_rms_mm[1]];
            v.extend(REALIZABILITY_KEYS.iter().map(|k| k.to_string()).zip(values));
        }
        v
    }
}

/// Runs one trial: J1-J10 and the commands' realizability, or the error that stopped it.
pub fn run_trial(
    study: &Study,
    trial: &Trial,
    desc: &SystemDescription,
    source: &FmuSource,
    reference: Option<&RecordingCache>,
) -> Result<TrialResult> {
    let (spec, points) = study.run_spec(trial);
    let mut d = desc.clone();
    apply_spec(&mut d, &spec);
    let opts = system_options(&spec);
    let split =
        reference.and_then(|c| split_off_instance(&d, &opts, REFERENCE_INSTANCE).map(|s| (c, s)));
    match split {
        Some((cache, s)) => {
            let rec = run_system(&s.rest.0, source, &s.rest.1, points, |_| {})?;
            let reference = cache.get(&s.alone.0, source, &s.alone.1, points)?;
            let m = benchmark_metrics_with_reference(&rec, &reference)?;
            Ok(TrialResult::of(&rec, m))
        }
        None => {
            let rec = run_system(&d, source, &opts, points, |_| {})?;
            let m = benchmark_metrics(&rec)?;
            Ok(TrialResult::of(&rec, m))
        }
    }
}

/// The line of a finished trial.
pub fn trial_line(
    study: &Study,
    trial: &Trial,
    outcome: &Result<TrialResult>,
    wall_s: f64,
) -> TrialLine {
    let (status, metrics, error) = match outcome {
        Ok(m) => (
            Status::Ok,
            Some(
                m.named()
                    .into_iter()
                    .map(|(k, v)| (k, v.is_finite().then_some(v)))
                    .collect(),
            ),
            None,
        ),
        Err(e) => (Status::Failed, None, Some(format!("{e:#}"))),
    };
    TrialLine {
        id: trial.id,
        key: study.key(trial),
        study: study.name.clone(),
        study_hash: study.hash.clone(),
        params: study.params_json(trial),
        status,
        metrics,
        error,
        wall_s,
    }
}

/// Progress of a run: a bar on a terminal, a line every 10 % elsewhere (batch logs), nothing
/// when quiet.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    lines: bool,
    total: usize,
    done: AtomicUsize,
    failed: AtomicUsize,
    started: Instant,
    label: String,
}

impl Progress {
    fn new(total: usize, quiet: bool, label: String) -> Self {
        let tty = std::io::stderr().is_terminal();
        let bar = (!quiet && tty).then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg} [{bar:40}] {pos}/{len} trials ({per_sec}, {eta} left)",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b.set_message(label.clone());
            b
        });
        Self {
            bar,
            lines: !quiet && !tty,
            total,
            done: AtomicUsize::new(0),
            failed: AtomicUsize::new(0),
            started: Instant::now(),
            label,
        }
    }

    fn finished(&self, failed: bool) {
        let k = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if failed {
            self.failed.fetch_add(1, Ordering::Relaxed);
        }
        if let Some(b) = &self.bar {
            b.inc(1);
        }
        let step = self.total.div_ceil(10).max(1);
        if self.lines && (k.is_multiple_of(step) || k == self.total) {
            let s = self.started.elapsed().as_secs_f64();
            let rate = k as f64 / s.max(1e-9);
            eprintln!(
                "{}: {k}/{} trials ({} failed), {rate:.2} trials/s, {:.0} s left",
                self.label,
                self.total,
                self.failed.load(Ordering::Relaxed),
                (self.total - k) as f64 / rate
            );
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Runs the trials of `opts.shard` that its file does not hold yet, appending each as it
/// finishes. A failed trial is recorded with its error and the run goes on.
pub fn run(study: &Study, opts: &RunOptions) -> Result<RunSummary> {
    if !study.runnable() {
        bail!(
            "study '{}' was read from a folder; run it from its study file",
            study.name
        );
    }
    let started = Instant::now();
    let (desc, source) = load_benchmark(&opts.dist)?;
    check_grid(study, &desc, &source)?;
    prepare_folder(study, &opts.dir, opts.shard)?;
    let (file, opened) = ShardFile::open(&opts.dir, study, opts.shard)?;
    if opened.torn_bytes > 0 {
        eprintln!(
            "{}: dropped a torn last line ({} bytes): the trial that was being written when an earlier run stopped; it runs again",
            file.path.display(),
            opened.torn_bytes
        );
    }
    let done: HashSet<usize> = opened.lines.iter().map(|t| t.id).collect();
    let shard_ids: Vec<usize> = (opts.shard.index..study.len())
        .step_by(opts.shard.count)
        .collect();
    let todo: Vec<usize> = shard_ids
        .iter()
        .copied()
        .filter(|id| !done.contains(id))
        .collect();
    let mut summary = RunSummary {
        file: file.path.clone(),
        shard_trials: shard_ids.len(),
        already_done: shard_ids.len() - todo.len(),
        ran: 0,
        failed: 0,
        torn_bytes: opened.torn_bytes,
        reference_runs: 0,
        wall_s: 0.0,
        threads: opts.threads,
    };
    if todo.is_empty() {
        summary.wall_s = started.elapsed().as_secs_f64();
        return Ok(summary);
    }
    let cache = RecordingCache::default();
    let progress = Progress::new(
        todo.len(),
        opts.quiet,
        format!("{} shard {}", study.name, opts.shard),
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.max(1))
        .build()
        .map_err(|e| anyhow!("thread pool: {e}"))?;
    let result: Result<()> = pool.install(|| {
        todo.par_iter().try_for_each(|&id| {
            let trial = study.trial(id);
            let t0 = Instant::now();
            let outcome = run_trial(
                study,
                &trial,
                &desc,
                &source,
                opts.reference_cache.then_some(&cache),
            );
            let line = trial_line(study, &trial, &outcome, t0.elapsed().as_secs_f64());
            file.append(&line)?;
            progress.finished(outcome.is_err());
            Ok(())
        })
    });
    progress.finish();
    result?;
    summary.ran = todo.len();
    summary.failed = progress.failed.load(Ordering::Relaxed);
    summary.reference_runs = cache.runs_made();
    summary.wall_s = started.elapsed().as_secs_f64();
    Ok(summary)
}

//! `marths campaign merge`: every trial of a study exactly once, from any number of campaign
//! folders and shard files, summarised per group. Nothing that depends on how the study was
//! sharded or how long it took goes into the output, so any sharding gives the same bytes.

use crate::benchmark::metrics::Metrics;
use crate::ops::campaign::runner::REALIZABILITY_KEYS;
use crate::ops::campaign::shard::{Status, TrialLine, parse_lines};
use crate::ops::campaign::study::Study;
use anyhow::{Context, Result, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The trials of one study, one per ID, in ID order.
#[derive(Debug)]
pub struct Collected {
    /// The study the folders hold (from their `study.json`).
    pub study: Study,
    /// Every trial's line, exactly one per ID: `trials[id]`.
    pub trials: Vec<TrialLine>,
}

/// `3-5, 17, 20-29` (at most `max` ranges, then how many IDs are left).
pub fn id_ranges(ids: &[usize], max: usize) -> String {
    let mut ranges: Vec<(usize, usize)> = Vec::new();
    for &id in ids {
        match ranges.last_mut() {
            Some((_, hi)) if *hi + 1 == id => *hi = id,
            _ => ranges.push((id, id)),
        }
    }
    let mut parts: Vec<String> = ranges
        .iter()
        .take(max)
        .map(|&(a, b)| {
            if a == b {
                a.to_string()
            } else {
                format!("{a}-{b}")
            }
        })
        .collect();
    if ranges.len() > max {
        let left: usize = ranges[max..].iter().map(|(a, b)| b - a + 1).sum();
        parts.push(format!("and {left} more"));
    }
    parts.join(", ")
}

/// The trial files of a campaign folder (`trials.jsonl`, `trials.K-of-N.jsonl`), sorted by name.
fn trial_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read the campaign folder {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("trials") && n.ends_with(".jsonl"))
        })
        .collect();
    files.sort();
    Ok(files)
}

/// Reads every trial file of `dirs`; refuses a mix of studies and missing or duplicate trials
/// (listing their IDs).
pub fn collect(dirs: &[PathBuf]) -> Result<Collected> {
    if dirs.is_empty() {
        bail!("no campaign folder given");
    }
    let mut study: Option<(Study, PathBuf)> = None;
    let mut found: Vec<Vec<(TrialLine, String)>> = Vec::new();
    for dir in dirs {
        let path = dir.join("study.json");
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "{} is not a campaign folder (no study.json; `marths campaign STUDY.toml --out {}` makes one)",
                dir.display(),
                dir.display()
            )
        })?;
        let s = Study::from_json(&text, &path.display().to_string())?;
        match &study {
            Some((first, first_dir)) if first.hash != s.hash => bail!(
                "refusing to merge different studies: {} holds '{}' (hash {}), {} holds '{}' (hash {})",
                first_dir.display(),
                first.name,
                first.hash,
                dir.display(),
                s.name,
                s.hash
            ),
            Some(_) => {}
            None => {
                found = vec![Vec::new(); s.len()];
                study = Some((s, dir.clone()));
            }
        }
        let s = &study.as_ref().expect("set above").0;
        let files = trial_files(dir)?;
        if files.is_empty() {
            eprintln!("warning: {} holds no trial file yet", dir.display());
        }
        for f in files {
            let label = f.display().to_string();
            let text =
                std::fs::read_to_string(&f).with_context(|| format!("cannot read {label}"))?;
            let (lines, torn) = parse_lines(&text, &label, s, None)?;
            if torn > 0 {
                eprintln!(
                    "warning: {label}: its last line is torn ({torn} bytes, a run was stopped while writing it) and is not read"
                );
            }
            for t in lines {
                let id = t.id;
                found[id].push((t, label.clone()));
            }
        }
    }
    let (study, _) = study.expect("at least one folder");
    let missing: Vec<usize> = (0..found.len()).filter(|&i| found[i].is_empty()).collect();
    let duplicates: Vec<usize> = (0..found.len()).filter(|&i| found[i].len() > 1).collect();
    if !missing.is_empty() || !duplicates.is_empty() {
        let mut msg = format!(
            "study '{}' (hash {}) has {} trials; ",
            study.name,
            study.hash,
            study.len()
        );
        if !missing.is_empty() {
            let first = study.key(&study.trial(missing[0]));
            write!(
                msg,
                "{} are missing (IDs {}; the first is {first}); run their shards (again)",
                missing.len(),
                id_ranges(&missing, 20)
            )?;
        }
        if !duplicates.is_empty() {
            if !missing.is_empty() {
                msg.push_str("; ");
            }
            let d = duplicates[0];
            let files: Vec<&str> = found[d].iter().map(|(_, f)| f.as_str()).collect();
            write!(
                msg,
                "{} appear more than once (IDs {}; trial {d} is in {}); give each shard once",
                duplicates.len(),
                id_ranges(&duplicates, 20),
                files.join(" and ")
            )?;
        }
        bail!(msg);
    }
    let trials = found
        .into_iter()
        .map(|mut v| v.pop().expect("one each").0)
        .collect();
    Ok(Collected { study, trials })
}

/// The trials of `study` in one campaign folder, one per ID (the first when a trial appears
/// twice), in ID order; unlike [`collect`], missing trials are no error. The folder must hold
/// this study.
pub fn read_trials(dir: &Path, study: &Study) -> Result<Vec<TrialLine>> {
    let path = dir.join("study.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{} is not a campaign folder", dir.display()))?;
    let there = Study::from_json(&text, &path.display().to_string())?;
    study.check_same(&there, dir, "")?;
    let mut by_id: Vec<Option<TrialLine>> = vec![None; study.len()];
    for f in trial_files(dir)? {
        let label = f.display().to_string();
        let text = std::fs::read_to_string(&f).with_context(|| format!("cannot read {label}"))?;
        for t in parse_lines(&text, &label, study, None)?.0 {
            let id = t.id;
            by_id[id].get_or_insert(t);
        }
    }
    Ok(by_id.into_iter().flatten().collect())
}

/// Statistics of one criterion over a group's trials (those that ran).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricStats {
    /// Number of values (the trials that ran).
    pub n: usize,
    /// Their mean (ms for J1/J4, % for the others; NaN without values).
    pub mean: f64,
    /// Sample standard deviation (N - 1); NaN for fewer than two values.
    pub sd: f64,
    /// `sd / mean`.
    pub cv: f64,
    /// The smallest value (NaN without values).
    pub min: f64,
    /// The largest value (NaN without values).
    pub max: f64,
}

impl MetricStats {
    /// The statistics of `values`, summed in their order (the IDs'), so the same trials give the
    /// same bits however they were run.
    pub fn of(values: &[f64]) -> Self {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let sd = if values.len() > 1 {
            (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            f64::NAN
        };
        let (min, max) = if values.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            values
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(*x), b.max(*x))
                })
        };
        Self {
            n: values.len(),
            mean,
            sd,
            cv: sd / mean,
            min,
            max,
        }
    }
}

/// One summary group: the trials that differ only in their plant.
#[derive(Debug, Clone)]
pub struct Group {
    /// The configuration's name.
    pub config: String,
    /// The record's name as in the study file.
    pub record: String,
    /// The controller's label (`RCHP`, `LQG`, `H-infinity`, `open loop`).
    pub controller: String,
    /// `(INSTANCE.VARIABLE, value)` of the grid.
    pub grid: Vec<(String, String)>,
    /// IDs of its trials.
    pub ids: Vec<usize>,
    /// How many of its trials failed (they are left out of the statistics).
    pub failed: usize,
    /// How many of its finished trials sent a command voltage beyond the valves' limit.
    pub not_realizable: usize,
    /// Every criterion, in the benchmark's order (J1_1 ... J10_theta3).
    pub metrics: Vec<(String, MetricStats)>,
}

impl Group {
    /// The statistics of criterion `name`.
    pub fn stats(&self, name: &str) -> Option<&MetricStats> {
        self.metrics.iter().find(|(k, _)| k == name).map(|(_, s)| s)
    }
}

/// The groups of a collected study, in ID order.
pub fn groups(c: &Collected) -> Vec<Group> {
    let names: Vec<String> = Metrics::named_keys()
        .into_iter()
        .map(|(k, _)| k)
        .chain(REALIZABILITY_KEYS.iter().map(|k| k.to_string()))
        .collect();
    let limit = marths_benchmark::COMMAND_VOLTAGE.limit_v;
    let per = c.study.definition.plants.count as usize;
    (0..c.study.groups())
        .map(|g| {
            let ids: Vec<usize> = (g * per..(g + 1) * per).collect();
            let trial = c.study.trial(ids[0]);
            let ok: Vec<&TrialLine> = ids
                .iter()
                .map(|&i| &c.trials[i])
                .filter(|t| t.status == Status::Ok)
                .collect();
            let d = &c.study.definition;
            Group {
                config: d.configs[trial.config].name.clone(),
                record: d.records[trial.record].name.clone(),
                controller: c.study.controller(&trial).label().to_string(),
                grid: c
                    .study
                    .grid_values(&trial)
                    .into_iter()
                    .map(|(a, b)| (a.to_string(), b.to_string()))
                    .collect(),
                failed: ids.len() - ok.len(),
                not_realizable: ok
                    .iter()
                    .filter(|t| t.metric("peak_V_1") > limit || t.metric("peak_V_2") > limit)
                    .count(),
                ids,
                metrics: names
                    .iter()
                    .map(|k| {
                        let v: Vec<f64> = ok.iter().map(|t| t.metric(k)).collect();
                        (k.clone(), MetricStats::of(&v))
                    })
                    .collect(),
            }
        })
        .collect()
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `summary.csv`: one row per group and criterion.
pub fn summary_csv(study: &Study, groups: &[Group]) -> String {
    let mut s = String::from("config,record,controller");
    for a in &study.definition.grid {
        s.push(',');
        s.push_str(&csv_field(&a.set));
    }
    s.push_str(",metric,n,mean,sd,cv,min,max\n");
    for g in groups {
        let mut head = format!(
            "{},{},{}",
            csv_field(&g.config),
            csv_field(&g.record),
            csv_field(&g.controller)
        );
        for (_, v) in &g.grid {
            head.push(',');
            head.push_str(&csv_field(v));
        }
        for (k, m) in &g.metrics {
            let _ = writeln!(
                s,
                "{head},{k},{},{},{},{},{},{}",
                m.n, m.mean, m.sd, m.cv, m.min, m.max
            );
        }
    }
    s
}

/// `trials.csv`: every trial in ID order, without wall times.
pub fn trials_csv(c: &Collected) -> String {
    let names: Vec<String> = Metrics::named_keys()
        .into_iter()
        .map(|(k, _)| k)
        .chain(REALIZABILITY_KEYS.iter().map(|k| k.to_string()))
        .collect();
    let mut s = String::from("id,key,config,record,controller");
    for a in &c.study.definition.grid {
        s.push(',');
        s.push_str(&csv_field(&a.set));
    }
    s.push_str(",plant_seed,noise_seed,status");
    for k in &names {
        s.push(',');
        s.push_str(k);
    }
    s.push_str(",error\n");
    let d = &c.study.definition;
    for t in &c.trials {
        let trial = c.study.trial(t.id);
        let _ = write!(
            s,
            "{},{},{},{},{}",
            t.id,
            csv_field(&t.key),
            csv_field(&d.configs[trial.config].name),
            csv_field(&d.records[trial.record].name),
            csv_field(c.study.controller(&trial).label())
        );
        for (_, v) in c.study.grid_values(&trial) {
            s.push(',');
            s.push_str(&csv_field(v));
        }
        let status = match t.status {
            Status::Ok => "ok",
            Status::Failed => "failed",
        };
        let _ = write!(s, ",{},{},{status}", trial.plant_seed, trial.noise_seed);
        for k in &names {
            match t.status {
                Status::Ok => {
                    let _ = write!(s, ",{}", t.metric(k));
                }
                Status::Failed => s.push(','),
            }
        }
        let _ = writeln!(s, ",{}", csv_field(t.error.as_deref().unwrap_or("")));
    }
    s
}

/// Writes the merged tables into `out`: `summary.csv` and `trials.csv`. Returns the groups and
/// the files written (the figures and `report.md` are the report layer's,
/// `crate::report::campaign::write_merged`).
pub fn write_tables(c: &Collected, out: &Path) -> Result<(Vec<Group>, Vec<PathBuf>)> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let groups = groups(c);
    let mut written = Vec::new();
    for (name, text) in [
        ("summary.csv", summary_csv(&c.study, &groups)),
        ("trials.csv", trials_csv(c)),
    ] {
        let p = out.join(name);
        crate::engine::run::write_atomic(&p, &text)?;
        written.push(p);
    }
    Ok((groups, written))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn id_ranges_are_compact() {
        assert_eq!(id_ranges(&[3, 4, 5, 17, 20, 21], 10), "3-5, 17, 20-21");
        assert_eq!(id_ranges(&[1, 3, 5, 6, 7], 2), "1, 3, and 3 more");
        assert_eq!(id_ranges(&[], 5), "");
    }

    #[test]
    fn statistics_by_hand() {
        let s = MetricStats::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((s.n, s.mean, s.min, s.max), (4, 2.5, 1.0, 4.0));
        assert!((s.sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert!((s.cv - (5.0f64 / 3.0).sqrt() / 2.5).abs() < 1e-15);
        assert!(MetricStats::of(&[2.0]).sd.is_nan());
        let none = MetricStats::of(&[]);
        assert!(none.n == 0 && none.mean.is_nan() && none.min.is_nan() && none.max.is_nan());
    }

    #[test]
    fn csv_fields_are_quoted_when_needed() {
        assert_eq!(csv_field("a"), "a");
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
    }
}

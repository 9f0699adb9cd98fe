//! A shard's trial file: one JSON line per finished trial, appended, flushed and synced line by
//! line, so that a killed run loses at most the trials in flight. A torn last line (a line
//! without its line break, written when the run was killed) is dropped on resume.

use crate::ops::campaign::study::{Shard, Study};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// It ran to the end; its line has the metrics (`"ok"`).
    Ok,
    /// It stopped with an error (an FMU refused a value, the loop became unstable...); its line has
    /// the error (`"failed"`).
    Failed,
}

/// One line of a trial file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialLine {
    /// The trial's ID: its position in the study's enumeration.
    pub id: usize,
    /// Its readable key (`config/record/controller[/grid]/plant seed`).
    pub key: String,
    /// The study's name.
    pub study: String,
    /// The study's hash: a line of another study is refused.
    pub study_hash: String,
    /// Its parameters (config, record, controller, plant and noise seeds, grid settings).
    pub params: serde_json::Value,
    /// How it ended.
    pub status: Status,
    /// J1-J10 by name (`null` for a value that is not a number), for a trial that ran; read back
    /// bit for bit.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "exact_metrics"
    )]
    pub metrics: Option<BTreeMap<String, Option<f64>>>,
    /// Why the trial failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Wall time of the trial (s), including the reference run when this trial made it.
    pub wall_s: f64,
}

/// Reads metrics with Rust's correctly rounded float parser, so that every value comes back with
/// the bits it was written with (serde_json's own parser may be one unit in the last place off,
/// and its exact mode would change how the whole workspace reads its JSON data).
fn exact_metrics<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<Option<BTreeMap<String, Option<f64>>>, D::Error> {
    let raw: Option<BTreeMap<String, Box<serde_json::value::RawValue>>> = Option::deserialize(d)?;
    raw.map(|m| {
        m.into_iter()
            .map(|(k, v)| crate::ops::campaign::study::exact_f64(v.get()).map(|x| (k, x)))
            .collect::<Result<BTreeMap<_, _>, String>>()
            .map_err(serde::de::Error::custom)
    })
    .transpose()
}

impl TrialLine {
    /// The value of metric `name` (NaN when missing or not a number).
    pub fn metric(&self, name: &str) -> f64 {
        self.metrics
            .as_ref()
            .and_then(|m| m.get(name).copied().flatten())
            .unwrap_or(f64::NAN)
    }
}

/// What opening a trial file found.
#[derive(Debug, Default)]
pub struct Opened {
    /// The finished trials found, in file order.
    pub lines: Vec<TrialLine>,
    /// Bytes of a torn last line that was dropped.
    pub torn_bytes: usize,
}

/// Parses the complete lines of a trial file's text and checks each against the study (and, when
/// given, the shard); `label` names the file in errors. Returns the lines and the length of a
/// torn last line (text after the last line break), which is not parsed.
pub fn parse_lines(
    text: &str,
    label: &str,
    study: &Study,
    shard: Option<Shard>,
) -> Result<(Vec<TrialLine>, usize)> {
    let complete = text.rfind('\n').map_or(0, |p| p + 1);
    let mut lines = Vec::new();
    for (i, line) in text[..complete].lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let at = format!("{label}:{}", i + 1);
        let t: TrialLine = serde_json::from_str(line)
            .with_context(|| format!("{at}: not a trial line of marths campaign"))?;
        if t.study_hash != study.hash {
            bail!(
                "{at}: a trial of study '{}' (hash {}), not of '{}' (hash {}): a campaign folder holds one study",
                t.study,
                t.study_hash,
                study.name,
                study.hash
            );
        }
        if t.id >= study.len() {
            bail!(
                "{at}: trial ID {} is outside the study's {} trials",
                t.id,
                study.len()
            );
        }
        let key = study.key(&study.trial(t.id));
        if t.key != key {
            bail!(
                "{at}: trial {} is '{}' here but '{key}' in the study",
                t.id,
                t.key
            );
        }
        if let Some(s) = shard
            && !s.contains(t.id)
        {
            bail!("{at}: trial {} does not belong to shard {s}", t.id);
        }
        if (t.status == Status::Ok) != t.metrics.is_some() {
            bail!(
                "{at}: trial {}: an 'ok' trial has metrics, a failed one an error",
                t.id
            );
        }
        lines.push(t);
    }
    Ok((lines, text.len() - complete))
}

/// The trial file of one shard, open for appending.
pub struct ShardFile {
    /// The file: `trials.jsonl`, or `trials.K-of-N.jsonl` for shard K of N.
    pub path: PathBuf,
    file: Mutex<std::fs::File>,
}

impl ShardFile {
    /// Opens (or creates) the shard's file in `dir`, locks it against a second writer, reads the
    /// finished trials and truncates a torn last line.
    pub fn open(dir: &Path, study: &Study, shard: Shard) -> Result<(Self, Opened)> {
        let path = shard.path(dir);
        let label = path.display().to_string();
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("cannot open {label}"))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => bail!(
                "{label} is being written by another marths campaign (shard {shard}); wait for it or stop it"
            ),
            // A file system without locks (some network mounts): go on without.
            Err(std::fs::TryLockError::Error(e)) => {
                eprintln!(
                    "warning: cannot lock {label} ({e}); do not run shard {shard} twice at once"
                )
            }
        }
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes)
            .with_context(|| format!("reading {label}"))?;
        let complete = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |p| p + 1);
        let text = std::str::from_utf8(&bytes[..complete])
            .with_context(|| format!("{label} is not UTF-8 text"))?;
        let (lines, _) = parse_lines(text, &label, study, Some(shard))?;
        let mut seen = std::collections::HashMap::new();
        for (i, t) in lines.iter().enumerate() {
            if let Some(j) = seen.insert(t.id, i) {
                bail!(
                    "{label}: trial {} appears twice (lines {} and {}): was the shard run twice at once?",
                    t.id,
                    j + 1,
                    i + 1
                );
            }
        }
        let torn_bytes = bytes.len() - complete;
        if torn_bytes > 0 {
            file.set_len(complete as u64)
                .with_context(|| format!("truncating the torn last line of {label}"))?;
            file.sync_data()?;
        }
        file.seek(std::io::SeekFrom::End(0))?;
        Ok((
            Self {
                path,
                file: Mutex::new(file),
            },
            Opened { lines, torn_bytes },
        ))
    }

    /// Appends one trial: the whole line in one write, then flushed to the disk.
    pub fn append(&self, line: &TrialLine) -> Result<()> {
        let mut text = serde_json::to_string(line)?;
        text.push('\n');
        let mut f = self.file.lock().unwrap_or_else(|e| e.into_inner());
        f.write_all(text.as_bytes())
            .and_then(|_| f.sync_data())
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

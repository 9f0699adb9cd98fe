//! Ground-motion records: the benchmark's three (embedded) and users' own CSV files.
//!
//! Conventions (docs/benchmark.md "Time base"; the package's `S1_Input_Data.m` and Simulink model):
//! - a run lasts from t = 0 to the record's last time stamp `t_end`, sampled at k * dt for
//!   k = 0 ..= round(t_end / dt), i.e. [`Record::n_samples`] = round(t_end / dt) + 1 samples. This is the
//!   count that Simulink's fixed-step solver produces with `StopTime = tend`: El Centro 42,169, Kobe 52,164,
//!   Morgan Hill 40,930 samples at dt = 1/1024 s. The last sample may lie up to dt/2 beyond `t_end`;
//! - the record is linearly interpolated at k * dt and multiplied by the intensity factor
//!   ([`crate::DEFAULT_INTENSITY`] = 0.4 in the benchmark). Outside the record's time span the first or the
//!   last value is held (the benchmark's records start and end with 5 s of zeros).

use std::fmt;
use std::path::Path;

use thiserror::Error;

/// The names of the records shipped with the benchmark, as the `ground_motion` parameter spells them.
pub const BUILTIN_RECORDS: [&str; 3] = ["el-centro", "kobe", "morgan-hill"];

/// `data/ground_motions/ElCentroAccelNoScaling.csv`: El Centro 1940, dt 0.02 s, unscaled.
const EL_CENTRO_CSV: &str = include_str!("../../../data/ground_motions/ElCentroAccelNoScaling.csv");
/// `data/ground_motions/KobeAccelNoScaling.csv`: Kobe 1995, dt 0.01 s, unscaled.
const KOBE_CSV: &str = include_str!("../../../data/ground_motions/KobeAccelNoScaling.csv");
/// `data/ground_motions/MorganAccelNoScaling.csv`: Morgan Hill 1984, dt 0.005 s, unscaled.
const MORGAN_HILL_CSV: &str = include_str!("../../../data/ground_motions/MorganAccelNoScaling.csv");

/// The file name of a builtin record (as shipped in `data/ground_motions/` and in the structure
/// FMU's `resources/ground_motions/`), `None` for any other name.
pub fn builtin_file_name(name: &str) -> Option<&'static str> {
    Some(match name {
        "el-centro" => "ElCentroAccelNoScaling.csv",
        "kobe" => "KobeAccelNoScaling.csv",
        "morgan-hill" => "MorganAccelNoScaling.csv",
        _ => return None,
    })
}

/// A ground-acceleration record: strictly increasing time stamps (s, all >= 0) and acceleration (m/s^2).
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// The record's name: a builtin name or the file it was read from.
    pub name: String,
    /// Time stamps, s: at least one, all >= 0, strictly increasing.
    pub time_s: Vec<f64>,
    /// Ground acceleration at `time_s`, m/s^2, unscaled.
    pub accel: Vec<f64>,
}

/// What is wrong with one line of a record file.
#[derive(Debug, Clone, PartialEq)]
pub enum LineProblem {
    /// The line does not hold exactly two comma-separated fields.
    ColumnCount {
        /// Number of fields found.
        found: usize,
    },
    /// A field is not a finite number.
    NotANumber {
        /// `time_s` or `accel_m_per_s2`.
        column: &'static str,
        /// The offending text.
        text: String,
    },
    /// A time stamp is negative.
    NegativeTime {
        /// The time stamp, s.
        time_s: f64,
    },
    /// A time stamp is not larger than the one before it.
    NonIncreasingTime {
        /// The previous time stamp, s.
        previous_s: f64,
        /// This line's time stamp, s.
        time_s: f64,
    },
}

impl fmt::Display for LineProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ColumnCount { found } => {
                write!(
                    f,
                    "expected 2 comma-separated columns `time_s,accel_m_per_s2`, found {found}"
                )
            }
            Self::NotANumber { column, text } => {
                write!(f, "column {column}: `{text}` is not a finite number")
            }
            Self::NegativeTime { time_s } => {
                write!(f, "time {time_s} s is negative; a record starts at t >= 0")
            }
            Self::NonIncreasingTime { previous_s, time_s } => write!(
                f,
                "time {time_s} s does not increase (previous line: {previous_s} s); time stamps must be strictly increasing"
            ),
        }
    }
}

/// Why a record could not be loaded.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The file could not be read (or the name is neither a builtin record nor a file).
    #[error(
        "{file}: cannot read ({source}); a ground motion is one of el-centro, kobe, morgan-hill or a path to a CSV file `time_s,accel_m_per_s2`"
    )]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A line is malformed.
    #[error("{file}:{line}: {problem}")]
    Line {
        /// The file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        problem: LineProblem,
    },
    /// The file holds no data line.
    #[error(
        "{file}: no data; expected lines `time_s,accel_m_per_s2` (an optional header line first)"
    )]
    Empty {
        /// The file.
        file: String,
    },
}

impl Record {
    /// One of the benchmark's records by its [`BUILTIN_RECORDS`] name, `None` for any other name.
    pub fn builtin(name: &str) -> Option<Record> {
        let text = match name {
            "el-centro" => EL_CENTRO_CSV,
            "kobe" => KOBE_CSV,
            "morgan-hill" => MORGAN_HILL_CSV,
            _ => return None,
        };
        Some(Self::parse_csv(name, text).expect("the embedded records are well formed"))
    }

    /// A builtin record if `spec` is one of [`BUILTIN_RECORDS`], otherwise the CSV file at path `spec`
    /// (the `ground_motion` parameter of marths_structure, interfaces.md).
    pub fn resolve(spec: &str) -> Result<Record, RecordError> {
        match Self::builtin(spec) {
            Some(record) => Ok(record),
            None => Self::from_csv_file(Path::new(spec)),
        }
    }

    /// Reads a CSV file `time_s,accel_m_per_s2` (see [`Record::parse_csv`]).
    pub fn from_csv_file(path: &Path) -> Result<Record, RecordError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| RecordError::Io {
            file: file.clone(),
            source,
        })?;
        Self::parse_csv(&file, &text)
    }

    /// Parses CSV text: lines `time_s,accel_m_per_s2` (s, m/s^2), blank lines ignored, the first line
    /// taken as a header when none of its fields is a number. Time stamps must be >= 0 and strictly
    /// increasing. `name` names the record and, in errors, the file.
    pub fn parse_csv(name: &str, text: &str) -> Result<Record, RecordError> {
        let line_error = |line: usize, problem| RecordError::Line {
            file: name.to_owned(),
            line,
            problem,
        };
        let mut time_s = Vec::new();
        let mut accel = Vec::new();
        for (index, raw) in text.lines().enumerate() {
            let line = index + 1;
            let content = raw.trim();
            if content.is_empty() {
                continue;
            }
            let fields: Vec<&str> = content.split(',').map(str::trim).collect();
            if line == 1 && fields.iter().all(|f| f.parse::<f64>().is_err()) {
                continue; // header
            }
            if fields.len() != 2 {
                return Err(line_error(
                    line,
                    LineProblem::ColumnCount {
                        found: fields.len(),
                    },
                ));
            }
            let parse = |column, text: &str| match text.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(line_error(
                    line,
                    LineProblem::NotANumber {
                        column,
                        text: text.to_owned(),
                    },
                )),
            };
            let t = parse("time_s", fields[0])?;
            let a = parse("accel_m_per_s2", fields[1])?;
            if t < 0.0 {
                return Err(line_error(line, LineProblem::NegativeTime { time_s: t }));
            }
            if let Some(&previous_s) = time_s.last()
                && t <= previous_s
            {
                return Err(line_error(
                    line,
                    LineProblem::NonIncreasingTime {
                        previous_s,
                        time_s: t,
                    },
                ));
            }
            time_s.push(t);
            accel.push(a);
        }
        if time_s.is_empty() {
            return Err(RecordError::Empty {
                file: name.to_owned(),
            });
        }
        Ok(Record {
            name: name.to_owned(),
            time_s,
            accel,
        })
    }

    /// The last time stamp, s: the end of a run.
    pub fn end_time_s(&self) -> f64 {
        *self
            .time_s
            .last()
            .expect("a record has at least one sample")
    }

    /// Peak ground acceleration of the unscaled record, m/s^2.
    pub fn pga(&self) -> f64 {
        self.accel.iter().fold(0.0, |m, a| m.max(a.abs()))
    }

    /// Number of samples of a run at step `dt_s`: round(t_end / dt) + 1 (samples k = 0 ..= round(t_end/dt)).
    pub fn n_samples(&self, dt_s: f64) -> usize {
        (self.end_time_s() / dt_s).round() as usize + 1
    }

    /// The unscaled acceleration at time `t_s`, m/s^2: linear interpolation, first / last value held outside
    /// the record. No allocation (binary search).
    pub fn accel_at(&self, t_s: f64) -> f64 {
        let n = self.time_s.len();
        if t_s <= self.time_s[0] {
            return self.accel[0];
        }
        if t_s >= self.time_s[n - 1] {
            return self.accel[n - 1];
        }
        // First index with time > t_s; 1 <= hi <= n - 1 here.
        let hi = self.time_s.partition_point(|&t| t <= t_s);
        let (t0, t1) = (self.time_s[hi - 1], self.time_s[hi]);
        let (a0, a1) = (self.accel[hi - 1], self.accel[hi]);
        a0 + (a1 - a0) * (t_s - t0) / (t1 - t0)
    }

    /// [`Record::accel_at`] for times that mostly move forward: `hint` (any value; updated) is the interval
    /// of the last call, checked and advanced by one before falling back to the binary search. Same result,
    /// bit for bit, at O(1) per sample along a run.
    pub fn accel_at_hinted(&self, t_s: f64, hint: &mut usize) -> f64 {
        let n = self.time_s.len();
        if t_s <= self.time_s[0] || t_s >= self.time_s[n - 1] {
            return self.accel_at(t_s);
        }
        // hi: first index with time > t_s (1 <= hi <= n - 1).
        let inside =
            |hi: usize| hi >= 1 && hi < n && self.time_s[hi - 1] <= t_s && t_s < self.time_s[hi];
        let hi = if inside(*hint) {
            *hint
        } else if inside(*hint + 1) {
            *hint + 1
        } else {
            self.time_s.partition_point(|&t| t <= t_s)
        };
        *hint = hi;
        let (t0, t1) = (self.time_s[hi - 1], self.time_s[hi]);
        let (a0, a1) = (self.accel[hi - 1], self.accel[hi]);
        a0 + (a1 - a0) * (t_s - t0) / (t1 - t0)
    }

    /// The applied ground acceleration of sample `k`: `scale` * record(k * dt), m/s^2.
    pub fn sample(&self, k: usize, dt_s: f64, scale: f64) -> f64 {
        scale * self.accel_at(k as f64 * dt_s)
    }

    /// All [`Record::n_samples`] samples of a run, m/s^2.
    pub fn sampled(&self, dt_s: f64, scale: f64) -> Vec<f64> {
        (0..self.n_samples(dt_s))
            .map(|k| self.sample(k, dt_s, scale))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DEFAULT_INTENSITY, DT_S};

    #[test]
    fn builtin_records_have_the_documented_span_pga_and_sample_counts() {
        // docs/benchmark.md "Files" (span, PGA) and "Time base" (sample counts at dt = 1/1024 s).
        let expected = [
            ("el-centro", 0.02, 41.18, 3.13493, 42_169),
            ("kobe", 0.01, 50.94, 6.32985, 52_164),
            ("morgan-hill", 0.005, 39.97, 2.38917, 40_930),
        ];
        for (name, step_s, end_s, pga, n) in expected {
            let r = Record::builtin(name).unwrap();
            assert_eq!(r.time_s[0], 0.0, "{name}");
            assert!(
                (r.end_time_s() - end_s).abs() < 1e-9,
                "{name}: end {}",
                r.end_time_s()
            );
            assert!((r.time_s[1] - step_s).abs() < 1e-9, "{name}");
            assert!((r.pga() - pga).abs() < 1e-5, "{name}: pga {}", r.pga());
            assert_eq!(r.n_samples(DT_S), n, "{name}");
            assert_eq!(r.sampled(DT_S, DEFAULT_INTENSITY).len(), n, "{name}");
        }
        assert!(Record::builtin("elcentro").is_none());
    }

    #[test]
    fn interpolation_is_linear_scaled_and_held_outside() {
        let r = Record::parse_csv("t.csv", "time_s,accel_m_per_s2\n0,0\n0.5,1\n1.0,-1\n").unwrap();
        assert_eq!(r.accel_at(0.25), 0.5);
        assert_eq!(r.accel_at(0.5), 1.0);
        assert_eq!(r.accel_at(0.75), 0.0);
        assert_eq!(r.accel_at(2.0), -1.0);
        assert_eq!(r.sample(3, 0.25, 0.4), 0.4 * 0.0);
        assert_eq!(r.sample(1, 0.25, 0.4), 0.4 * 0.5);
        // Kobe: the last sample (k = 52,163, t = 50.9404 s) lies beyond t_end = 50.94 s and holds the last 0.
        let kobe = Record::builtin("kobe").unwrap();
        assert_eq!(
            kobe.sample(kobe.n_samples(DT_S) - 1, DT_S, DEFAULT_INTENSITY),
            0.0
        );
    }

    fn line_error(text: &str) -> (usize, LineProblem, String) {
        match Record::parse_csv("user.csv", text) {
            Err(e @ RecordError::Line { .. }) => {
                let message = e.to_string();
                let RecordError::Line { line, problem, .. } = e else {
                    unreachable!()
                };
                (line, problem, message)
            }
            other => panic!("expected a line error, got {other:?}"),
        }
    }

    #[test]
    fn malformed_files_are_reported_with_file_line_and_problem() {
        let (line, problem, message) = line_error("time_s,accel_m_per_s2\n0,0\n0.1,abc\n");
        assert_eq!(line, 3);
        assert_eq!(
            problem,
            LineProblem::NotANumber {
                column: "accel_m_per_s2",
                text: "abc".into()
            }
        );
        assert!(
            message.starts_with("user.csv:3: column accel_m_per_s2: `abc`"),
            "{message}"
        );

        let (line, problem, _) = line_error("0,0\n0.1,1\n0.1,2\n");
        assert_eq!(
            (line, problem),
            (
                3,
                LineProblem::NonIncreasingTime {
                    previous_s: 0.1,
                    time_s: 0.1
                }
            )
        );

        let (line, problem, _) = line_error("0,0\n\n0.1,1,7\n");
        assert_eq!((line, problem), (3, LineProblem::ColumnCount { found: 3 }));

        let (line, problem, _) = line_error("0,0\nNaN,1\n");
        assert_eq!(
            (line, problem),
            (
                2,
                LineProblem::NotANumber {
                    column: "time_s",
                    text: "NaN".into()
                }
            )
        );

        let (line, problem, _) = line_error("-0.1,0\n");
        assert_eq!(
            (line, problem),
            (1, LineProblem::NegativeTime { time_s: -0.1 })
        );

        for empty in ["", "time_s,accel_m_per_s2\n", "\n\n"] {
            let e = Record::parse_csv("user.csv", empty).unwrap_err();
            assert!(matches!(e, RecordError::Empty { .. }), "{e}");
            assert!(e.to_string().starts_with("user.csv: no data"), "{e}");
        }
    }

    #[test]
    fn resolve_reads_builtins_and_files_and_names_missing_files() {
        assert_eq!(Record::resolve("kobe").unwrap().name, "kobe");
        let dir =
            std::env::temp_dir().join(format!("marths-benchmark-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("record.csv");
        std::fs::write(&path, "time_s,accel_m_per_s2\n0.0,0.0\n0.01,0.5\n").unwrap();
        let r = Record::resolve(path.to_str().unwrap()).unwrap();
        assert_eq!(
            (r.time_s.clone(), r.accel.clone()),
            (vec![0.0, 0.01], vec![0.0, 0.5])
        );
        std::fs::remove_dir_all(&dir).unwrap();

        let e = Record::resolve("/nonexistent/elcentro.csv").unwrap_err();
        assert!(matches!(e, RecordError::Io { .. }));
        assert!(
            e.to_string()
                .starts_with("/nonexistent/elcentro.csv: cannot read"),
            "{e}"
        );
    }

    #[test]
    fn hinted_lookup_equals_the_binary_search_bit_for_bit() {
        for name in ["el-centro", "kobe", "morgan-hill"] {
            let r = Record::builtin(name).expect("builtin record");
            let mut hint = 0;
            let dt = crate::DT_S;
            // Forward along the run, then jumps back and beyond both ends.
            let times = (0..r.n_samples(dt) + 10)
                .map(|k| k as f64 * dt)
                .chain([3.3, 0.0, -1.0, 1e9, 12.345, 12.346]);
            for t in times {
                assert_eq!(
                    r.accel_at_hinted(t, &mut hint).to_bits(),
                    r.accel_at(t).to_bits(),
                    "{name} at {t} s"
                );
            }
        }
    }
}

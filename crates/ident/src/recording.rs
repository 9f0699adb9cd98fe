//! A recorded test: a CSV file with a header row (`time` and the signal columns), one row per
//! sample, every value a finite number, the time column evenly spaced. Every error names the
//! file, the column or row (1-based, the header being row 1) and the reason.

use crate::{Result, ident_err};
use std::path::Path;

/// A parsed recording.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The file's name, for messages.
    pub file: String,
    /// Column names (header), in file order.
    pub columns: Vec<String>,
    /// `data[c][t]`: column c, sample t.
    pub data: Vec<Vec<f64>>,
}

impl Recording {
    /// Parses `text` (named `file` in messages).
    pub fn parse(text: &str, file: &Path) -> Result<Self> {
        let name = file.display().to_string();
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines
            .next()
            .ok_or_else(|| ident_err!("{name}: empty file (no header row)"))?;
        let columns: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
        for (i, c) in columns.iter().enumerate() {
            if c.is_empty() {
                return Err(ident_err!("{name}: header column {} has no name", i + 1));
            }
            if columns[..i].contains(c) {
                return Err(ident_err!(
                    "{name}: column {c:?} appears twice in the header"
                ));
            }
        }
        let mut data = vec![Vec::new(); columns.len()];
        for (line_no, line) in lines {
            let row = line_no + 1;
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != columns.len() {
                return Err(ident_err!(
                    "{name}: row {row} has {} values, the header has {} columns (a missing sample?)",
                    fields.len(),
                    columns.len()
                ));
            }
            for (c, f) in fields.iter().enumerate() {
                let f = f.trim();
                let v: f64 = f.parse().map_err(|_| {
                    if f.is_empty() {
                        ident_err!("{name}: row {row}, column {:?}: missing value", columns[c])
                    } else {
                        ident_err!(
                            "{name}: row {row}, column {:?}: {f:?} is not a number",
                            columns[c]
                        )
                    }
                })?;
                if !v.is_finite() {
                    return Err(ident_err!(
                        "{name}: row {row}, column {:?}: {f} is not a finite number (NaN or infinite sample)",
                        columns[c]
                    ));
                }
                data[c].push(v);
            }
        }
        if data[0].is_empty() {
            return Err(ident_err!("{name}: no data rows after the header"));
        }
        Ok(Self {
            file: name,
            columns,
            data,
        })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.data[0].len()
    }

    /// Whether the recording has no samples (never, once parsed).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The column named `name`; `Err` lists the columns there are.
    pub fn column(&self, name: &str) -> Result<&[f64]> {
        self.columns
            .iter()
            .position(|c| c == name)
            .map(|i| self.data[i].as_slice())
            .ok_or_else(|| {
                ident_err!(
                    "{}: no column {name:?} (the columns are {})",
                    self.file,
                    self.columns.join(", ")
                )
            })
    }

    /// The sample time from the `time` column: its median step, after checking that every step
    /// is within 1e-6 relative of it (`Err` names the first row that is not). `None` when there
    /// is no `time` column.
    pub fn sample_time(&self) -> Result<Option<f64>> {
        let Ok(t) = self.column("time") else {
            return Ok(None);
        };
        if t.len() < 2 {
            return Err(ident_err!(
                "{}: a single row gives no sample time",
                self.file
            ));
        }
        let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_by(f64::total_cmp);
        let dt = steps[steps.len() / 2];
        if dt.is_nan() || dt <= 0.0 {
            return Err(ident_err!(
                "{}: column \"time\" does not increase ({} to {})",
                self.file,
                t[0],
                t[t.len() - 1]
            ));
        }
        for k in 1..t.len() {
            let step = t[k] - t[k - 1];
            if (step - dt).abs() > 1e-6 * dt + 1e-9 {
                return Err(ident_err!(
                    "{}: row {}, column \"time\": step {step} s from the row before, the recording's median step is {dt} s (missing or repeated samples?)",
                    self.file,
                    k + 2
                ));
            }
        }
        Ok(Some(dt))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Recording> {
        Recording::parse(text, Path::new("t.csv"))
    }

    #[test]
    fn reads_columns_and_sample_time() {
        let r = parse("time,u_1,x_1\n0,1,2\n0.5,3,4\n1.0,5,6\n").unwrap();
        assert_eq!(r.column("x_1").unwrap(), &[2.0, 4.0, 6.0]);
        assert_eq!(r.sample_time().unwrap(), Some(0.5));
    }

    #[test]
    fn errors_name_row_and_column() {
        let e = parse("time,u_1\n0,1\n0.5,NaN\n").unwrap_err().0;
        assert!(e.contains("row 3") && e.contains("u_1"), "{e}");
        let e = parse("time,u_1\n0,1\n0.5\n").unwrap_err().0;
        assert!(e.contains("row 3"), "{e}");
        let e = parse("time,u_1\n0,1\n0.5,\n").unwrap_err().0;
        assert!(e.contains("missing value"), "{e}");
        let r = parse("time,u_1\n0,1\n0.5,2\n1.0,2\n2.0,3\n2.5,3\n").unwrap();
        let e = r.sample_time().unwrap_err().0;
        assert!(e.contains("row 5"), "{e}");
        let e = r.column("y").unwrap_err().0;
        assert!(e.contains("\"y\"") && e.contains("time, u_1"), "{e}");
    }
}

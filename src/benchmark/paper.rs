//! The paper's published values that the reproduction report compares with (Xie et al. 2025,
//! Tables 1 and 2), kept as data in `data/paper/` (sources in `data/SOURCES.md`) and compiled in.

use std::sync::LazyLock;

use crate::benchmark::metrics::GLOBAL_KEYS;

/// One parsed row: the leading text cells, then the numbers.
type Row = (Vec<&'static str>, Vec<f64>);

/// The rows of `text` (the CSV file `file`: a header, then one row a line) with `labels` text
/// cells before the numbers, whose header names must be `numbers`. The files are compiled in, so
/// a malformed one is a defect of this build: it panics, naming the file, line and cell.
fn parse(file: &str, text: &'static str, labels: usize, numbers: &[&str]) -> Vec<Row> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().unwrap_or_else(|| panic!("{file}: empty"));
    let names: Vec<&str> = header.split(',').skip(labels).collect();
    assert_eq!(names, numbers, "{file}:1: header");
    lines
        .map(|(i, line)| {
            let cells: Vec<&'static str> = line.split(',').collect();
            let expected = labels + numbers.len();
            assert_eq!(cells.len(), expected, "{file}:{}: number of cells", i + 1);
            let values = cells[labels..]
                .iter()
                .map(|c| {
                    c.parse::<f64>()
                        .unwrap_or_else(|e| panic!("{file}:{}: '{c}': {e}", i + 1))
                })
                .collect();
            (cells[..labels].to_vec(), values)
        })
        .collect()
}

/// The columns of Table 1 after the controller: J1 (ms), J2 (%), J3 (%), actuators 1 and 2.
const TABLE1_KEYS: [&str; 6] = ["J1_1_ms", "J1_2_ms", "J2_1", "J2_2", "J3_1", "J3_2"];

static TABLE1: LazyLock<Vec<Row>> = LazyLock::new(|| {
    let text = include_str!("../../data/paper/table1.csv");
    parse("data/paper/table1.csv", text, 1, &TABLE1_KEYS)
});

static TABLE2_NOMINAL: LazyLock<Vec<Row>> = LazyLock::new(|| {
    let text = include_str!("../../data/paper/table2_nominal.csv");
    parse("data/paper/table2_nominal.csv", text, 2, &GLOBAL_KEYS)
});

static TABLE2_RCHP_SD: LazyLock<Vec<Row>> = LazyLock::new(|| {
    let text = include_str!("../../data/paper/table2_rchp_sd.csv");
    parse("data/paper/table2_rchp_sd.csv", text, 1, &GLOBAL_KEYS)
});

fn find(rows: &[Row], labels: &[&str]) -> Option<[f64; 12]> {
    let (_, values) = rows.iter().find(|(l, _)| l.as_slice() == labels)?;
    values.as_slice().try_into().ok()
}

/// Table 1 (tracking the paper's specified input, docs/benchmark.md "Table 1") for `controller`
/// (`LQG`, `H-infinity`, `RCHP`): `[J1 (ms), J2 (%), J3 (%)]`, each for actuators 1 and 2.
pub fn table1(controller: &str) -> Option<[[f64; 2]; 3]> {
    let (_, v) = TABLE1.iter().find(|(l, _)| l[0] == controller)?;
    Some([[v[0], v[1]], [v[2], v[3]], [v[4], v[5]]])
}

/// The nominal rows of Table 2 for `record` and `controller` (`LQG`, `RCHP`): J7-J10 (%) in the
/// order of [`GLOBAL_KEYS`].
pub fn table2_nominal(record: &str, controller: &str) -> Option<[f64; 12]> {
    find(&TABLE2_NOMINAL, &[record, controller])
}

/// The standard deviations of J7-J10 (%) for RCHP over the robustness study (Table 2, "SD" rows)
/// for `record`, in the order of [`GLOBAL_KEYS`].
pub fn table2_rchp_sd(record: &str) -> Option<[f64; 12]> {
    find(&TABLE2_RCHP_SD, &[record])
}

/// RCHP's actuator 2 J2 and J3 (%) without noise, the paper's "as low as" values (its conclusions).
pub const NOISE_FREE_RCHP_A2: (f64, f64) = (0.0949, 0.1438);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_table_parses_with_a_row_per_controller_and_record() {
        for c in ["LQG", "H-infinity", "RCHP"] {
            assert!(table1(c).is_some(), "{c}");
        }
        for r in crate::benchmark::RECORDS {
            for c in ["LQG", "RCHP"] {
                assert!(table2_nominal(r, c).is_some(), "{r} {c}");
            }
            assert!(table2_rchp_sd(r).is_some(), "{r}");
        }
        assert_eq!(TABLE1.len(), 3);
        assert_eq!(TABLE2_NOMINAL.len(), 6);
        assert_eq!(TABLE2_RCHP_SD.len(), 3);
        assert_eq!(table1("PID"), None);
        assert_eq!(table2_nominal("kobe", "H-infinity"), None);
    }

    #[test]
    fn a_malformed_table_names_its_file_and_line() {
        let bad = "controller,J1_1_ms\nLQG,abc\n";
        let e = std::panic::catch_unwind(|| parse("t.csv", bad, 1, &["J1_1_ms"])).unwrap_err();
        let msg = e.downcast_ref::<String>().unwrap();
        assert!(msg.starts_with("t.csv:2: 'abc'"), "{msg}");
    }
}

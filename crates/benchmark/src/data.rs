//! The embedded data files (`data/` at the workspace root, see `data/SOURCES.md`) and the helpers that
//! read them. The files are fixed at compile time, so a malformed file is a build defect: the readers
//! panic with the file and the field, and the unit tests of every accessor exercise them.

use std::sync::OnceLock;

use nalgebra::{DMatrix, SMatrix};
use serde_json::Value;

/// `data/benchmark_constants.json`: plant, coupler, Rayleigh, ideal PS, 5-DOF specimen, noise.
const CONSTANTS_JSON: &str = include_str!("../../../data/benchmark_constants.json");
/// `data/frame/REF_K_matrix_29dof.csv`: reference stiffness, N/m, N, N*m (SAP2000 export).
pub(crate) const REF_K_CSV: &str = include_str!("../../../data/frame/REF_K_matrix_29dof.csv");
/// `data/frame/REF_M_matrix_29dof.csv`: reference lumped mass, kg (zero on rotational DOFs).
pub(crate) const REF_M_CSV: &str = include_str!("../../../data/frame/REF_M_matrix_29dof.csv");

/// The parsed `benchmark_constants.json`, parsed once.
pub(crate) fn constants() -> &'static Value {
    static PARSED: OnceLock<Value> = OnceLock::new();
    PARSED.get_or_init(|| {
        serde_json::from_str(CONSTANTS_JSON).expect("data/benchmark_constants.json is valid JSON")
    })
}

/// The value at a `/`-separated JSON pointer of `benchmark_constants.json`.
pub(crate) fn value(pointer: &str) -> &'static Value {
    constants()
        .pointer(pointer)
        .unwrap_or_else(|| panic!("benchmark_constants.json has no field {pointer}"))
}

/// A number of `benchmark_constants.json`.
pub(crate) fn number(pointer: &str) -> f64 {
    as_number(value(pointer), pointer)
}

fn as_number(v: &Value, what: &str) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("benchmark_constants.json: {what} is not a number: {v}"))
}

/// An array of numbers of `benchmark_constants.json`.
pub(crate) fn numbers(pointer: &str) -> Vec<f64> {
    value(pointer)
        .as_array()
        .unwrap_or_else(|| panic!("benchmark_constants.json: {pointer} is not an array"))
        .iter()
        .map(|v| as_number(v, pointer))
        .collect()
}

/// A fixed-size matrix (array of rows) of `benchmark_constants.json`.
pub(crate) fn matrix<const R: usize, const C: usize>(pointer: &str) -> SMatrix<f64, R, C> {
    let rows = value(pointer)
        .as_array()
        .unwrap_or_else(|| panic!("benchmark_constants.json: {pointer} is not an array of rows"));
    assert_eq!(
        rows.len(),
        R,
        "benchmark_constants.json: {pointer} must have {R} rows"
    );
    SMatrix::from_fn(|i, j| {
        let row = rows[i]
            .as_array()
            .unwrap_or_else(|| panic!("benchmark_constants.json: {pointer}[{i}] is not an array"));
        assert_eq!(
            row.len(),
            C,
            "benchmark_constants.json: {pointer}[{i}] must have {C} columns"
        );
        as_number(&row[j], pointer)
    })
}

/// A square matrix from a comma-separated file without header (the SAP2000 exports).
pub(crate) fn csv_matrix(file: &str, text: &str, n: usize) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = text
        .lines()
        .filter(|line| !line.trim().is_empty())
        .enumerate()
        .map(|(i, line)| {
            line.split(',')
                .map(|field| {
                    field.trim().parse::<f64>().unwrap_or_else(|e| {
                        panic!("{file}:{}: `{}` is not a number: {e}", i + 1, field.trim())
                    })
                })
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), n, "{file} must have {n} rows");
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), n, "{file}:{}: must have {n} columns", i + 1);
    }
    DMatrix::from_fn(n, n, |i, j| rows[i][j])
}

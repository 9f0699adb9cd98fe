//! Reconstruction of the benchmark's LQG baseline: its weights are not public, so they are chosen
//! by a grid search that brings this LQG tracker's Table 1 numbers (Kobe-driven target, nominal
//! plant, paper configuration) closest to the paper's LQG row. The search drives the controller
//! and plant models in-process (the same code the FMUs run) for speed; the reported numbers are
//! then recomputed through the FMUs by `marths reproduce`.

use crate::engine::stats::{delay_ms, normalised_peak_error, normalised_rms_error};
use anyhow::Result;
use marths_benchmark::Record;
use marths_control::lqg::LqgWeights;
use marths_controller_model::controller::{Controller, ControllerInputs, ControllerParams, Mode};
use marths_plant_model::laboratory::{LabInputs, LabParams, Laboratory};
use marths_structure_model::{FrameKind, Structure};
use rayon::prelude::*;

/// The paper's Table 1 LQG row: J1 (ms), J2 (%), J3 (%) for actuators 1 and 2.
pub const PAPER_LQG: [[f64; 2]; 3] = [[1.9531, 2.9297], [4.0809, 8.7873], [3.7761, 8.9177]];

/// Actuator targets (mm) from the reference structure driven by `record` (scaled), at `dt`.
pub fn tracking_target(record: &str, scale: f64, dt: f64) -> Result<[Vec<f64>; 2]> {
    let rec = Record::resolve(record)?;
    let n = rec.n_samples(dt);
    let mut s = Structure::new(FrameKind::Reference, dt);
    let mut out = [Vec::with_capacity(n), Vec::with_capacity(n)];
    for k in 0..n {
        let o = s.step(
            rec.sample(k, dt, scale),
            marths_benchmark::InterfaceForce::ZERO,
        );
        out[0].push(o.x_target_mm[0]);
        out[1].push(o.x_target_mm[1]);
    }
    Ok(out)
}

/// J1-J3 of one tracking simulation: `substeps` controller and plant steps per target sample.
pub fn simulate_tracking(
    params: &ControllerParams,
    lab: &LabParams,
    target: &[Vec<f64>; 2],
    dt: f64,
    substeps: u32,
) -> Result<[[f64; 2]; 3]> {
    let mut p = params.clone();
    p.sample_time_s = dt / substeps as f64;
    p.target_sample_time_s = dt;
    let mut ctrl = Controller::design(&p).map_err(anyhow::Error::msg)?;
    let mut plant = Laboratory::new(lab).map_err(anyhow::Error::msg)?;
    let h = dt / substeps as f64;
    let n = target[0].len();
    let mut meas = [Vec::with_capacity(n), Vec::with_capacity(n)];
    for (&target_1, &target_2) in target[0].iter().zip(&target[1]) {
        for j in 0..substeps {
            let y = plant.evaluate(&LabInputs::default()).x_meas;
            if j == 0 {
                meas[0].push(y[0]);
                meas[1].push(y[1]);
            }
            let inputs = ControllerInputs::new(&[target_1, target_2], &y);
            let u = ctrl.evaluate(&inputs).u;
            if !(u[0].is_finite() && u[1].is_finite()) {
                anyhow::bail!("unstable");
            }
            ctrl.step(&inputs);
            plant
                .step(&LabInputs { u: [u[0], u[1]] }, h)
                .map_err(anyhow::Error::msg)?;
        }
    }
    let fs = 1.0 / dt;
    Ok([
        [
            delay_ms(&target[0], &meas[0], fs),
            delay_ms(&target[1], &meas[1], fs),
        ],
        [
            normalised_rms_error(&meas[0], &target[0]),
            normalised_rms_error(&meas[1], &target[1]),
        ],
        [
            normalised_peak_error(&meas[0], &target[0]),
            normalised_peak_error(&meas[1], &target[1]),
        ],
    ])
}

/// Distance to the paper's LQG row: J2, J3 relative, J1 in samples.
pub fn distance(j: &[[f64; 2]; 3], dt: f64) -> f64 {
    let mut d = 0.0;
    for a in 0..2 {
        d += ((j[0][a] - PAPER_LQG[0][a]) / (1000.0 * dt)).powi(2);
        for m in 1..3 {
            d += ((j[m][a] - PAPER_LQG[m][a]) / PAPER_LQG[m][a]).powi(2);
        }
    }
    d.sqrt()
}

/// One candidate of the search with its Table 1 numbers.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// The LQG weights of this candidate (the grid's integral weight, command weight and
    /// feedforward fraction; the others as in `LqgWeights::default`).
    pub weights: LqgWeights,
    /// Its Table 1 numbers: `[J1 (ms), J2 (%), J3 (%)]`, each for actuators 1 and 2 (the layout of
    /// [`PAPER_LQG`]).
    pub metrics: [[f64; 2]; 3],
    /// Its [`distance`] to the paper's LQG row (dimensionless; smaller is closer).
    pub distance: f64,
}

/// Grid search over the integral weight, the command weight and the feedforward fraction, in
/// parallel; candidates sorted by distance to the paper's row.
pub fn search(target: &[Vec<f64>; 2], dt: f64, substeps: u32) -> Vec<Candidate> {
    let mut grid = Vec::new();
    for &q_integral in &[1e3, 1e4, 1e5, 1e6, 1e7] {
        for &r_input in &[0.01, 0.1, 1.0, 10.0] {
            for &feedforward in &[0.0, 0.5, 0.8, 0.9, 1.0] {
                grid.push(LqgWeights {
                    q_integral,
                    r_input,
                    feedforward,
                    ..LqgWeights::default()
                });
            }
        }
    }
    let lab = LabParams::default();
    let mut out: Vec<Candidate> = grid
        .par_iter()
        .filter_map(|w| {
            let params = ControllerParams {
                mode: Mode::Lqg,
                lqg: *w,
                ..ControllerParams::default()
            };
            let metrics = simulate_tracking(&params, &lab, target, dt, substeps).ok()?;
            Some(Candidate {
                weights: *w,
                distance: distance(&metrics, dt),
                metrics,
            })
        })
        .collect();
    out.sort_by(|a, b| a.distance.total_cmp(&b.distance));
    out
}

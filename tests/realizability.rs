//! RCHP's command is realizable in both couplings (docs/realizability.md): on the three records,
//! the nominal plant and 20 uncertain plants each, under Jacobi coupling the command voltages stay
//! within the valves' +-3.8 V, the command's content above 100 Hz stays within 2x of the
//! dependency-ordered run's, J8/J10 within 0.1 point of it and J1 within one sample; in both
//! couplings and in the paper configuration RCHP's high-frequency command stays within 2x of
//! H-infinity alone's. The paper's Lagrange extrapolation, kept as `rchp-lagrange`, is shown not
//! to be realizable under Jacobi (the check can fail). Runs on the packaged FMUs (`dist/`).

mod common;

use common::run_benchmark;
use marths::benchmark::metrics::{Metrics, Realizability};
use marths::benchmark::mode::ControllerMode;
use marths::benchmark::run::{RunSpec, benchmark_metrics, record_points};
use marths::engine::cosim::Algorithm;
use rayon::prelude::*;

const ONE_SAMPLE_MS: f64 = 1000.0 / 1024.0;

fn run(spec: &RunSpec) -> (Metrics, Realizability) {
    let points = record_points(&spec.record, marths_benchmark::DT_S).unwrap();
    let rec = run_benchmark(spec, points);
    let r = Realizability::of_columns(&rec.columns(), "plant", marths_benchmark::FS_HZ)
        .expect("the benchmark records the plant's v_1, v_2");
    (benchmark_metrics(&rec).unwrap(), r)
}

fn spec(record: &str, plant: Option<i32>, algorithm: Algorithm) -> RunSpec {
    RunSpec {
        record: record.into(),
        uncertain: plant.is_some(),
        plant_seed: plant.unwrap_or(1),
        algorithm,
        ..RunSpec::default()
    }
}

#[test]
fn rchp_is_realizable_under_jacobi_on_three_records_and_21_plants_each() {
    let cases: Vec<(&str, Option<i32>)> = ["el-centro", "kobe", "morgan-hill"]
        .iter()
        .flat_map(|&r| std::iter::once((r, None)).chain((1..=20).map(move |s| (r, Some(s)))))
        .collect();
    let problems: Vec<String> = cases
        .par_iter()
        .flat_map(|&(record, plant)| {
            let (mo, ro) = run(&spec(record, plant, Algorithm::GaussSeidel));
            let (mj, rj) = run(&spec(record, plant, Algorithm::Jacobi));
            let case = format!("{record}, plant {plant:?}");
            let mut p = Vec::new();
            for i in 0..2 {
                if rj.peak_v[i] > rj.limit_v {
                    p.push(format!(
                        "{case}: Jacobi peak |V_{}| = {:.3} V",
                        i + 1,
                        rj.peak_v[i]
                    ));
                }
                if rj.hf_rms_mm[i] > 2.0 * ro.hf_rms_mm[i] {
                    p.push(format!(
                        "{case}: Jacobi u_{} above 100 Hz {:.4} mm vs ordered {:.4} mm",
                        i + 1,
                        rj.hf_rms_mm[i],
                        ro.hf_rms_mm[i]
                    ));
                }
                if (mj.j1_ms[i] - mo.j1_ms[i]).abs() > ONE_SAMPLE_MS + 1e-9 {
                    p.push(format!(
                        "{case}: J1_{} {} ms (Jacobi) vs {} ms",
                        i + 1,
                        mj.j1_ms[i],
                        mo.j1_ms[i]
                    ));
                }
            }
            for k in 0..4 {
                for (name, a, b) in [("J8", mj.j8[k], mo.j8[k]), ("J10", mj.j10[k], mo.j10[k])] {
                    if (a - b).abs() > 0.1 {
                        p.push(format!("{case}: {name}[{k}] {a:.4} (Jacobi) vs {b:.4}"));
                    }
                }
            }
            p
        })
        .collect();
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn rchp_high_frequency_command_stays_near_h_infinity_alone_and_lagrange_does_not() {
    let configs: [(&str, Algorithm, u32); 3] = [
        ("dependency order", Algorithm::GaussSeidel, 1),
        ("Jacobi", Algorithm::Jacobi, 1),
        ("paper configuration", Algorithm::GaussSeidel, 16),
    ];
    let results: Vec<(String, Realizability, Realizability, Realizability)> = configs
        .par_iter()
        .map(|&(name, algorithm, substeps)| {
            let with = |controller| RunSpec {
                controller,
                algorithm,
                substeps,
                ..RunSpec::default()
            };
            (
                name.to_string(),
                run(&with(ControllerMode::Rchp)).1,
                run(&with(ControllerMode::Hinf)).1,
                run(&with(ControllerMode::RchpLagrange)).1,
            )
        })
        .collect();
    for (name, rchp, hinf, lagrange) in &results {
        for i in 0..2 {
            assert!(
                rchp.hf_rms_mm[i] <= 2.0 * hinf.hf_rms_mm[i],
                "{name}: RCHP u_{} above 100 Hz {:.4} mm vs H-infinity {:.4} mm",
                i + 1,
                rchp.hf_rms_mm[i],
                hinf.hf_rms_mm[i]
            );
        }
        assert!(rchp.realizable() && hinf.realizable(), "{name}");
        // The paper's extrapolation amplifies the sensor noise (at least 4x H-infinity's here).
        assert!(
            lagrange.hf_rms_mm[0] > 4.0 * hinf.hf_rms_mm[0],
            "{name}: Lagrange {:.4} mm vs H-infinity {:.4} mm",
            lagrange.hf_rms_mm[0],
            hinf.hf_rms_mm[0]
        );
    }
    let jacobi = &results[1].3;
    assert!(
        !jacobi.realizable() && jacobi.peak_v[0] > 2.0 * jacobi.limit_v,
        "the paper's Lagrange extrapolation under Jacobi: peak {:?} V",
        jacobi.peak_v
    );
}

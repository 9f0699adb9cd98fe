//! The virtual rig of a rig file: its table for every example rig agrees with the model (the
//! layer's self test); the benchmark's rig measures what marths_plant measures for the same
//! commands (same plant, same noise); the uncertainty scales each distinct root and gain as stated.

use marths_fmi2::{Context, Model};
use marths_plant_model::laboratory::{LabInputs, LabParams, Laboratory};
use marths_plant_model::rig_plant::{RIG_FILE, RigPlantFmu, sample_rig_plant};
use marths_rig::Rig;
use std::path::{Path, PathBuf};

fn rig_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../data/rigs/{name}.toml"))
}

fn rig(name: &str) -> Rig {
    Rig::from_file(&rig_path(name)).unwrap()
}

/// A resources folder holding `name`'s rig file.
fn resources(name: &str, tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "marths-rig-plant-{name}-{tag}-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(rig_path(name), dir.join(RIG_FILE)).unwrap();
    dir
}

#[test]
fn every_example_rig_gets_a_table_that_agrees_with_the_model() {
    for (name, n) in [
        ("marths", 2),
        ("single", 1),
        ("three", 3),
        ("identified", 2),
    ] {
        let dir = resources(name, "table");
        let t = RigPlantFmu::table_for(Some(&dir)).unwrap();
        for i in 1..=n {
            assert!(t.value_reference(&format!("u_{i}")).is_some());
            assert!(t.value_reference(&format!("x_meas_{i}")).is_some());
        }
        assert!(t.value_reference(&format!("u_{}", n + 1)).is_none());
        marths_fmi2::self_test::<RigPlantFmu>(Context::new("self-test", Some(dir.clone())))
            .unwrap_or_else(|p| panic!("{name}: {p:#?}"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn the_benchmark_rig_measures_what_marths_plant_measures() {
    // marths_plant's x_meas is its actuators' plant (the same realisation) plus the same noise
    // samples; the arithmetic differs in order only, so agreement to 1e-12 of the signal.
    let mut lab = Laboratory::new(&LabParams::default()).unwrap();
    let dir = resources("marths", "lab");
    let ctx = Context::new("test", Some(dir.clone()));
    let mut fmu = RigPlantFmu::instantiate(&ctx).unwrap();
    fmu.exit_initialization_mode(&ctx).unwrap();
    let h = marths_benchmark::DT_S;
    let mut worst: f64 = 0.0;
    for k in 0..2048 {
        let t = k as f64 * h;
        let u = [
            2.0 * (std::f64::consts::TAU * 1.1 * t).sin(),
            -1.5 * (std::f64::consts::TAU * 2.3 * t).sin(),
        ];
        let want = lab.evaluate(&LabInputs { u }).x_meas;
        fmu.set_commands(&u);
        let got = fmu.evaluate().unwrap().x_meas;
        for i in 0..2 {
            worst = worst.max((got[i] - want[i]).abs() / (1.0 + want[i].abs()));
        }
        lab.step(&LabInputs { u }, h).unwrap();
        fmu.do_step(t, h, &ctx).unwrap();
    }
    assert!(worst < 1e-12, "largest relative difference {worst:e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_uncertainty_scales_each_distinct_root_and_gain() {
    let three = rig("three");
    let c = 0.05;
    let slowest = |g: &marths_control::StateSpace| {
        g.poles()
            .iter()
            .map(|p| p.norm())
            .fold(f64::INFINITY, f64::min)
    };
    let nominal = slowest(&three.plant);
    let mut ratios = Vec::new();
    for seed in 1..=200u64 {
        let g = sample_rig_plant(&three, seed, c).unwrap();
        // Same number of states: the poles each column's entries share stayed shared.
        assert_eq!(g.nstates(), three.plant.nstates(), "seed {seed}");
        ratios.push(slowest(&g) / nominal - 1.0);
    }
    // The slowest pole (-6 Hz, shared by column 1) is min over the three columns' lags, each
    // scaled by (1 + c n): its relative change has a spread of the order of c, and is never 0.
    let mean = ratios.iter().sum::<f64>() / 200.0;
    let sd = (ratios.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 199.0).sqrt();
    assert!(sd > 0.3 * c && sd < 1.5 * c, "sd {sd}");
    assert!(ratios.iter().all(|r| *r != 0.0));
    // A single actuator: its one real pole is scaled by exactly (1 + c n), n standard normal.
    let single = rig("single");
    let real_pole = |g: &marths_control::StateSpace| {
        g.poles()
            .iter()
            .filter(|p| p.im == 0.0)
            .map(|p| p.re)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let p0 = real_pole(&single.plant);
    let draws: Vec<f64> = (1..=400u64)
        .map(|s| (real_pole(&sample_rig_plant(&single, s, c).unwrap()) / p0 - 1.0) / c)
        .collect();
    let m = draws.iter().sum::<f64>() / 400.0;
    let s = (draws.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 399.0).sqrt();
    // 400 standard normals: mean within 3/sqrt(400), SD within 12 % (both > 99.7 %).
    assert!(m.abs() < 0.15 && (s - 1.0).abs() < 0.12, "mean {m}, sd {s}");
    // A state-space rig: poles scaled in the modal form, deterministic for a seed.
    let ss = rig("identified");
    let g = sample_rig_plant(&ss, 7, c).unwrap();
    assert_eq!(g.nstates(), ss.plant.nstates());
    assert!(g.is_stable());
    assert_ne!(g.poles(), ss.plant.poles());
    assert_eq!(g.a, sample_rig_plant(&ss, 7, c).unwrap().a);
}

#[test]
fn a_sampled_plant_that_is_not_stable_is_refused_at_initialisation() {
    // Seed 7 of data/rigs/three.toml at uncertainty 0.5 moves a pole into the right half plane (the
    // conformance suite, tests/python/conformance_lib.py, reaches the Error state through it).
    let three = rig("three");
    assert!(!sample_rig_plant(&three, 7, 0.5).unwrap().is_stable());
    let dir = resources("three", "unstable");
    let ctx = Context::new("test", Some(dir.clone()));
    let t = RigPlantFmu::table_for(Some(&dir)).unwrap();
    let mut fmu = RigPlantFmu::instantiate(&ctx).unwrap();
    fmu.set_uncertainty(true, 7, 0.5);
    let e = fmu.exit_initialization_mode(&ctx).unwrap_err();
    assert!(
        e.contains("plant_seed = 7") && e.contains("not stable"),
        "{e}"
    );
    assert!(t.value_reference("uncertainty").is_some());
    std::fs::remove_dir_all(&dir).unwrap();
}

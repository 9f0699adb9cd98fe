//! The controller designed from a rig file: the benchmark's rig (data/rigs/marths.toml) gives
//! marths_controller's design and commands bit for bit, in every feedback mode; the other example
//! rigs give a table of their size that agrees with the model (the layer's self test).

use marths_controller_model::controller::{Controller, ControllerInputs, ControllerParams, Mode};
use marths_controller_model::rig_fmu::{RIG_FILE, RigControllerFmu, rig_params, table};
use marths_rig::Rig;
use std::path::{Path, PathBuf};

fn rig(name: &str) -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../data/rigs/{name}.toml"));
    Rig::from_file(&path).unwrap()
}

#[test]
fn the_benchmark_rig_realises_the_benchmark_plant_bit_for_bit() {
    let from_rig = rig("marths").plant;
    let benchmark = marths_controller_model::design::benchmark_plant_ss();
    assert_eq!(from_rig.a, benchmark.a);
    assert_eq!(from_rig.b, benchmark.b);
    assert_eq!(from_rig.c, benchmark.c);
    assert_eq!(from_rig.d, benchmark.d);
}

/// A deterministic closed-loop-like input sequence: two sines as targets and a lagged, noisy copy
/// as measurements.
fn inputs(k: usize) -> ControllerInputs {
    let t = k as f64 / 1024.0;
    let x1 = 3.0 * (std::f64::consts::TAU * 1.3 * t).sin();
    let x2 = -2.0 * (std::f64::consts::TAU * 0.7 * t).sin();
    let noise = |s: f64| 0.01 * ((k as f64) * s).sin();
    let lag = (k as f64 - 4.0).max(0.0) / 1024.0;
    let y1 = 3.0 * (std::f64::consts::TAU * 1.3 * lag).sin() + noise(12.9898);
    let y2 = -2.0 * (std::f64::consts::TAU * 0.7 * lag).sin() + noise(78.233);
    ControllerInputs::new(&[x1, x2], &[y1, y2])
}

#[test]
fn the_benchmark_rig_commands_what_marths_controller_commands_bit_for_bit() {
    let rig = rig("marths");
    for mode in [Mode::Rchp, Mode::HInfinity, Mode::Lqg, Mode::OpenLoop] {
        let mut ours = Controller::design(&ControllerParams {
            mode,
            ..rig_params(&rig)
        })
        .unwrap();
        let mut benchmark = Controller::design(&ControllerParams {
            mode,
            ..ControllerParams::default()
        })
        .unwrap();
        assert_eq!(ours.summary(), benchmark.summary(), "{mode:?}");
        for k in 0..3000 {
            let x = inputs(k);
            let (a, b) = (ours.evaluate(&x), benchmark.evaluate(&x));
            assert_eq!(
                a.u.map(f64::to_bits),
                b.u.map(f64::to_bits),
                "{mode:?} at {k}"
            );
            assert_eq!(a.x_hat.map(f64::to_bits), b.x_hat.map(f64::to_bits));
            ours.step(&x);
            benchmark.step(&x);
        }
    }
}

/// A resources folder holding `name`'s rig file.
fn resources(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "marths-rig-controller-{name}-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../data/rigs/{name}.toml")),
    )
    .unwrap();
    std::fs::write(dir.join(RIG_FILE), text).unwrap();
    dir
}

#[test]
fn every_example_rig_gets_a_table_of_its_size_that_agrees_with_the_model() {
    for (name, n) in [
        ("marths", 2),
        ("single", 1),
        ("three", 3),
        ("identified", 2),
    ] {
        let t = table(&rig(name));
        for i in 1..=n {
            for v in [
                format!("x_target_{i}"),
                format!("x_meas_{i}"),
                format!("u_{i}"),
                format!("tau_{i}"),
                format!("w1_{i}_b1"),
            ] {
                assert!(t.value_reference(&v).is_some(), "{name}: no {v}");
            }
        }
        assert!(t.value_reference(&format!("u_{}", n + 1)).is_none());
        let dir = resources(name);
        let ctx = marths_fmi2::Context::new("self-test", Some(dir.clone()));
        marths_fmi2::self_test::<RigControllerFmu>(ctx)
            .unwrap_or_else(|p| panic!("{name}: {p:#?}"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn an_instance_without_its_rig_file_is_refused_with_the_reason() {
    use marths_fmi2::Model;
    let e = RigControllerFmu::table_for(None).unwrap_err();
    assert!(e.contains("resources"), "{e}");
    let empty = std::env::temp_dir().join(format!("marths-rig-empty-{}", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    let e = RigControllerFmu::table_for(Some(&empty)).unwrap_err();
    assert!(e.contains("rig.toml"), "{e}");
    std::fs::write(empty.join(RIG_FILE), "name = \"x\"\nactuators = 9\n").unwrap();
    let e = RigControllerFmu::table_for(Some(&empty)).unwrap_err();
    assert!(e.contains("rig.toml"), "{e}");
    std::fs::remove_dir_all(&empty).unwrap();
}

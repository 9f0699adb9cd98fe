//! End-to-end tests of the master on the packaged FMUs (`dist/`, built by
//! `cargo build --release --workspace && target/release/marths package`; `MARTHS_DIST` overrides).

mod common;

use common::{Scratch, dist, rewrite_zip, run_benchmark, source};
use marths::benchmark::mode::ControllerMode;
use marths::benchmark::run::RunSpec;
use marths::benchmark::systems::benchmark_system;
use marths::engine::cosim::{System, SystemOptions};
use marths::engine::fmu::{Fmu, Value};
use marths::engine::ssp::{Connection, FmuSource, SystemDescription};

fn err_of(desc: &SystemDescription, source: &FmuSource) -> String {
    match System::build(desc, source, &SystemOptions::default()) {
        Ok(_) => panic!("the system was accepted"),
        Err(e) => format!("{e:#}"),
    }
}

/// Adds the connection of `start` to `end` (each `instance.variable`) to `sys`.
fn connect(sys: &mut SystemDescription, start: &str, end: &str) {
    let (start_element, start_connector) = start.split_once('.').unwrap();
    let (end_element, end_connector) = end.split_once('.').unwrap();
    sys.connections.push(Connection {
        start_element: start_element.into(),
        start_connector: start_connector.into(),
        end_element: end_element.into(),
        end_connector: end_connector.into(),
    });
}

#[test]
fn algebraic_loop_is_reported_with_its_cycle() {
    // controller.u_1 -> plant.u_1 -> (feedthrough) plant.v_1 -> controller.x_meas_1 -> (feedthrough) controller.u_1
    let mut sys = benchmark_system("el-centro");
    sys.connections
        .retain(|c| !(c.end_element == "controller" && c.end_connector == "x_meas_1"));
    connect(&mut sys, "plant.v_1", "controller.x_meas_1");
    let e = err_of(&sys, &source());
    assert!(
        e.contains("algebraic loop") && e.contains("plant.v_1") && e.contains("controller.u_1"),
        "{e}"
    );
}

#[test]
fn unknown_variable_names_instance_and_variable() {
    let mut sys = benchmark_system("el-centro");
    sys.connections[0].end_connector = "fx".into();
    let e = err_of(&sys, &source());
    assert!(e.contains("'ns'") && e.contains("'fx'"), "{e}");
}

#[test]
fn type_mismatch_names_the_parameter() {
    let mut sys = benchmark_system("el-centro");
    let ctrl = sys
        .components
        .iter_mut()
        .find(|c| c.name == "controller")
        .unwrap();
    ctrl.parameters
        .push(("gamma_factor".into(), Value::String("large".into())));
    let e = err_of(&sys, &source());
    assert!(
        e.contains("gamma_factor") && e.contains("Real") && e.contains("String"),
        "{e}"
    );
    // An output connected to a parameter is not a connection.
    let mut sys = benchmark_system("el-centro");
    connect(&mut sys, "plant.x_meas_1", "controller.gamma_factor");
    let e = err_of(&sys, &source());
    assert!(e.contains("controller.gamma_factor is not an input"), "{e}");
}

#[test]
fn missing_corrupt_and_foreign_fmus_are_named() {
    let dir = Scratch::new("bad-fmus");
    let res = dir.join("resources");
    std::fs::create_dir_all(&res).unwrap();
    for f in ["marths_structure.fmu", "marths_controller.fmu"] {
        std::fs::copy(dist().join(f), res.join(f)).unwrap();
    }
    let good = std::fs::read(dist().join("marths_plant.fmu")).unwrap();
    let without = |entry: &str| rewrite_zip(&good, entry, |_| None);
    let guid_changed = |x: Vec<u8>| {
        let s = String::from_utf8(x).unwrap();
        let i = s.find("guid=\"{").unwrap() + 7;
        let mut s = s.into_bytes();
        s[i] = if s[i] == b'0' { b'1' } else { b'0' };
        Some(s)
    };
    // (the plant's FMU in resources/ (None: absent), what the error names besides its file)
    let cases = [
        ("absent", None, &["plant"][..]),
        // A truncated archive.
        (
            "truncated",
            Some(good[..good.len() / 2].to_vec()),
            &["not an FMU"],
        ),
        // A zip that is not an FMU.
        (
            "foreign",
            Some(without("modelDescription.xml")),
            &["modelDescription.xml"],
        ),
        // No binary for this platform.
        (
            "nobinary",
            Some(without("binaries/linux64/marths_plant.so")),
            &["binaries/linux64/marths_plant.so"],
        ),
        // A malformed model description.
        (
            "badxml",
            Some(rewrite_zip(&good, "modelDescription.xml", |x| {
                Some(x[..x.len() / 3].to_vec())
            })),
            &["malformed modelDescription.xml"],
        ),
        // A GUID mismatch between the model description and the binary (the file's name holds
        // "guid" too: the message must say "GUID").
        (
            "guid",
            Some(rewrite_zip(&good, "modelDescription.xml", guid_changed)),
            &["'plant'", "GUID"],
        ),
    ];
    let mut sys = benchmark_system("el-centro");
    let src = FmuSource::Folder(dir.to_path_buf());
    for (name, fmu, words) in cases {
        let file = format!("{name}.fmu");
        if let Some(bytes) = fmu {
            std::fs::write(res.join(&file), bytes).unwrap();
        }
        let plant = sys.components.iter_mut().find(|c| c.name == "plant");
        plant.unwrap().source = format!("resources/{file}");
        let e = err_of(&sys, &src);
        assert!(
            e.contains(&file) && words.iter().all(|w| e.contains(w)),
            "{name}: {e}"
        );
    }
}

#[test]
fn loaded_fmu_declares_the_contracts_feedthrough() {
    let plant = Fmu::load(&dist().join("marths_plant.fmu")).unwrap();
    let x_meas = plant.variable("x_meas_1").unwrap();
    assert!(
        x_meas.depends_on.is_empty(),
        "the plant has no feedthrough from u to x_meas"
    );
    let ctrl = Fmu::load(&dist().join("marths_controller.fmu")).unwrap();
    let u = ctrl.variable("u_1").unwrap();
    assert_eq!(u.depends_on.len(), 4);
}

#[test]
fn el_centro_rchp_beats_open_loop_and_removes_the_delay() {
    // The acceptance numbers: RCHP J1 within one sample of zero; J2 more than 10 times
    // below the open-loop run's J2 (both actuators).
    let one_sample_ms = 1000.0 / 1024.0;
    let run = |mode| {
        let spec = RunSpec {
            controller: mode,
            ..RunSpec::default()
        };
        let points =
            marths::benchmark::run::record_points(&spec.record, marths_benchmark::DT_S).unwrap();
        let rec = run_benchmark(&spec, points);
        marths::benchmark::run::benchmark_metrics(&rec).unwrap()
    };
    let rchp = run(ControllerMode::Rchp);
    let open = run(ControllerMode::OpenLoop);
    for i in 0..2 {
        assert!(
            rchp.j1_ms[i].abs() <= one_sample_ms + 1e-9,
            "J1_{} = {} ms",
            i + 1,
            rchp.j1_ms[i]
        );
        assert!(
            rchp.j2[i] * 10.0 < open.j2[i],
            "J2_{}: RCHP {} vs open loop {}",
            i + 1,
            rchp.j2[i],
            open.j2[i]
        );
    }
}

#[test]
fn same_seeds_same_numbers_bit_for_bit() {
    let spec = RunSpec {
        uncertain: true,
        plant_seed: 3,
        duration: Some(1.0),
        ..RunSpec::default()
    };
    let run = || run_benchmark(&spec, 1025);
    let (a, b) = (run(), run());
    assert_eq!(a.data.len(), b.data.len());
    assert!(
        a.data
            .iter()
            .zip(&b.data)
            .all(|(x, y)| x.to_bits() == y.to_bits())
    );
}

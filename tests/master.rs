//! End-to-end tests of the master on the packaged FMUs (`dist/`, built by
//! `cargo build --release --workspace && target/release/marths package`; `MARTHS_DIST` overrides).

use marths::engine::cosim::{System, SystemOptions};
use marths::engine::fmu::{Fmu, Value};
use marths::engine::run::{ControllerMode, RunSpec};
use marths::engine::ssp::{Connection, FmuSource, SystemDescription, benchmark_system};
use std::io::{Read, Write};
use std::path::PathBuf;

fn dist() -> PathBuf {
    let d = std::env::var_os("MARTHS_DIST")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("dist"));
    assert!(
        d.join("marths_plant.fmu").exists(),
        "{} has no FMUs: run `cargo build --release --workspace && target/release/marths package` first",
        d.display()
    );
    d
}

fn err_of(desc: &SystemDescription, source: &FmuSource) -> String {
    match System::build(desc, source, &SystemOptions::default()) {
        Ok(_) => panic!("the system was accepted"),
        Err(e) => format!("{e:#}"),
    }
}

/// Rewrites one entry of a zip archive (or drops it when `replace` returns None).
fn rewrite_zip(bytes: &[u8], entry: &str, replace: impl Fn(Vec<u8>) -> Option<Vec<u8>>) -> Vec<u8> {
    let mut zin = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
    let mut out = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    for i in 0..zin.len() {
        let mut f = zin.by_index(i).unwrap();
        let name = f.name().unwrap().to_string();
        let mut data = Vec::new();
        f.read_to_end(&mut data).unwrap();
        let data = if name == entry {
            replace(data)
        } else {
            Some(data)
        };
        if let Some(d) = data {
            out.start_file(name, zip::write::SimpleFileOptions::default())
                .unwrap();
            out.write_all(&d).unwrap();
        }
    }
    out.finish().unwrap().into_inner()
}

#[test]
fn algebraic_loop_is_reported_with_its_cycle() {
    // controller.u_1 -> plant.u_1 -> (feedthrough) plant.v_1 -> controller.x_meas_1 -> (feedthrough) controller.u_1
    let mut sys = benchmark_system("el-centro");
    sys.connections
        .retain(|c| !(c.end_element == "controller" && c.end_connector == "x_meas_1"));
    sys.connections.push(Connection {
        start_element: "plant".into(),
        start_connector: "v_1".into(),
        end_element: "controller".into(),
        end_connector: "x_meas_1".into(),
    });
    let e = err_of(&sys, &source());
    assert!(
        e.contains("algebraic loop") && e.contains("plant.v_1") && e.contains("controller.u_1"),
        "{e}"
    );
}

/// The shipped systems name their FMUs `resources/<id>.fmu`: serve them from `dist/` through a
/// folder whose `resources` is a link to it.
fn source() -> FmuSource {
    let dir = std::env::temp_dir().join(format!("marths-test-src-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let link = dir.join("resources");
    if !link.exists() {
        let _ = std::os::unix::fs::symlink(dist(), &link);
    }
    FmuSource::Folder(dir)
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
    sys.connections.push(Connection {
        start_element: "plant".into(),
        start_connector: "x_meas_1".into(),
        end_element: "controller".into(),
        end_connector: "gamma_factor".into(),
    });
    let e = err_of(&sys, &source());
    assert!(e.contains("controller.gamma_factor is not an input"), "{e}");
}

#[test]
fn missing_corrupt_and_foreign_fmus_are_named() {
    let dir = std::env::temp_dir().join(format!("marths-test-bad-{}", std::process::id()));
    let res = dir.join("resources");
    std::fs::create_dir_all(&res).unwrap();
    let good = std::fs::read(dist().join("marths_plant.fmu")).unwrap();
    let mut sys = benchmark_system("el-centro");
    let plant = |sys: &mut SystemDescription, src: &str| {
        sys.components
            .iter_mut()
            .find(|c| c.name == "plant")
            .unwrap()
            .source = src.into()
    };
    for f in ["marths_structure.fmu", "marths_controller.fmu"] {
        std::fs::copy(dist().join(f), res.join(f)).unwrap();
    }
    let src = FmuSource::Folder(dir.clone());
    // Missing.
    plant(&mut sys, "resources/absent.fmu");
    let e = err_of(&sys, &src);
    assert!(e.contains("absent.fmu") && e.contains("plant"), "{e}");
    // Truncated archive.
    std::fs::write(res.join("truncated.fmu"), &good[..good.len() / 2]).unwrap();
    plant(&mut sys, "resources/truncated.fmu");
    let e = err_of(&sys, &src);
    assert!(
        e.contains("truncated.fmu") && e.contains("not an FMU"),
        "{e}"
    );
    // A zip that is not an FMU.
    std::fs::write(
        res.join("foreign.fmu"),
        rewrite_zip(&good, "modelDescription.xml", |_| None),
    )
    .unwrap();
    plant(&mut sys, "resources/foreign.fmu");
    let e = err_of(&sys, &src);
    assert!(
        e.contains("foreign.fmu") && e.contains("modelDescription.xml"),
        "{e}"
    );
    // No binary for this platform.
    std::fs::write(
        res.join("nobinary.fmu"),
        rewrite_zip(&good, "binaries/linux64/marths_plant.so", |_| None),
    )
    .unwrap();
    plant(&mut sys, "resources/nobinary.fmu");
    let e = err_of(&sys, &src);
    assert!(
        e.contains("nobinary.fmu") && e.contains("binaries/linux64/marths_plant.so"),
        "{e}"
    );
    // Malformed model description.
    std::fs::write(
        res.join("badxml.fmu"),
        rewrite_zip(&good, "modelDescription.xml", |x| {
            Some(x[..x.len() / 3].to_vec())
        }),
    )
    .unwrap();
    plant(&mut sys, "resources/badxml.fmu");
    let e = err_of(&sys, &src);
    assert!(
        e.contains("badxml.fmu") && e.contains("malformed modelDescription.xml"),
        "{e}"
    );
    // GUID mismatch between the model description and the binary.
    let guid_changed = rewrite_zip(&good, "modelDescription.xml", |x| {
        let s = String::from_utf8(x).unwrap();
        let i = s.find("guid=\"{").unwrap() + 7;
        let mut s = s.into_bytes();
        s[i] = if s[i] == b'0' { b'1' } else { b'0' };
        Some(s)
    });
    std::fs::write(res.join("guid.fmu"), guid_changed).unwrap();
    plant(&mut sys, "resources/guid.fmu");
    let e = err_of(&sys, &src);
    assert!(
        e.contains("'plant'") && e.contains("guid.fmu") && e.to_lowercase().contains("guid"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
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
        let desc = marths::engine::run::benchmark_description(&spec, false);
        let points =
            marths::engine::run::record_points(&spec.record, marths_benchmark::DT_S).unwrap();
        let rec = marths::engine::run::run_system(
            &desc,
            &source(),
            &marths::engine::run::system_options(&spec),
            points,
            |_| {},
        )
        .unwrap();
        marths::engine::run::benchmark_metrics(&rec).unwrap()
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
    let desc = marths::engine::run::benchmark_description(&spec, false);
    let run = || {
        marths::engine::run::run_system(
            &desc,
            &source(),
            &marths::engine::run::system_options(&spec),
            1025,
            |_| {},
        )
        .unwrap()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.data.len(), b.data.len());
    assert!(
        a.data
            .iter()
            .zip(&b.data)
            .all(|(x, y)| x.to_bits() == y.to_bits())
    );
}

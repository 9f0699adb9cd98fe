//! Reliability of the master (issue "Reliability"): concurrency of FMU instances, and the handling
//! of bad input at the system level (.ssp/.ssd archives and XML, ground-motion CSV files given with
//! `--record`, `--set` overrides, the output folder), through the `marths` library API and the CLI.
//! Every error must name the file (or instance/variable) and the problem, and a failed run must not
//! leave a results.csv or a partial file behind.
//!
//! What tests/master.rs (FMU-level archive problems, unknown variables, type mismatches) and
//! tests/python/test_master.py (garbage/truncated --system, unknown --set parameter, non-Real value,
//! missing and non-monotonic --record, unwritable output folders, failing runs leave no results)
//! already cover is not repeated here.
//!
//! Needs the packaged FMUs in dist/ (`cargo build --release --workspace && target/release/marths
//! package`; `MARTHS_DIST` overrides).

mod common;

use common::{Scratch, dist, read_zip, rewrite_zip, write_zip};
use marths::benchmark::run::RunSpec;
use marths::engine::cosim::{System, SystemOptions};
use marths::engine::fmu::{Fmu, Value};
use marths::engine::ssp::SystemDescription;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn benchmark_ssp() -> Vec<u8> {
    std::fs::read(dist().join("benchmark.ssp")).unwrap()
}

fn ssd_of(ssp: &[u8]) -> String {
    let entries = read_zip(ssp);
    String::from_utf8(
        entries
            .into_iter()
            .find(|(n, _)| n == "SystemStructure.ssd")
            .unwrap()
            .1,
    )
    .unwrap()
}

/// Writes the benchmark's .ssp with `ssd` as its SystemStructure.ssd to `path`.
fn write_ssp_with_ssd(path: &Path, ssd: &str) {
    let ssp = rewrite_zip(&benchmark_ssp(), "SystemStructure.ssd", |_| {
        Some(ssd.as_bytes().to_vec())
    });
    std::fs::write(path, ssp).unwrap();
}

/// Writes the benchmark's .ssp to `path` with the first `from` in its SystemStructure.ssd replaced
/// by `to`.
fn write_ssp_with_edited_ssd(path: &Path, from: &str, to: &str) {
    let ssd = ssd_of(&benchmark_ssp());
    let edited = ssd.replacen(from, to, 1);
    assert_ne!(edited, ssd, "the SSD has no {from:?}");
    write_ssp_with_ssd(path, &edited);
}

/// The error of loading and building the system in `path`, with its causes.
fn system_error(path: &Path) -> String {
    let (desc, source) = match SystemDescription::load(path) {
        Ok(x) => x,
        Err(e) => return format!("{e:#}"),
    };
    match System::build(&desc, &source, &SystemOptions::default()) {
        Ok(_) => panic!("{} was accepted", path.display()),
        Err(e) => format!("{e:#}"),
    }
}

fn assert_mentions(message: &str, words: &[&str]) {
    for w in words {
        assert!(
            message.contains(w),
            "the message does not mention {w:?}:\n{message}"
        );
    }
    assert!(!message.contains("panicked"), "{message}");
}

/// Loading and building the system in `path` fails with a message that names `label` (the file,
/// or the place in it) and every one of `words`.
fn assert_system_error(path: &Path, label: &str, words: &[&str]) {
    let e = system_error(path);
    assert_mentions(&e, &[label]);
    assert_mentions(&e, words);
}

// ---------------------------------------------------------------------------------------------
// The CLI

struct Run {
    code: Option<i32>,
    text: String,
    timed_out: bool,
}

/// `marths run --quiet --system <dist>/benchmark.ssp --out <out> <args>`, killed after `timeout`.
fn marths_run(out: &Path, args: &[&str], timeout: Duration) -> Run {
    let ssp = dist().join("benchmark.ssp");
    let mut all: Vec<String> = vec!["run".into(), "--quiet".into()];
    if !args.contains(&"--system") {
        all.extend(["--system".into(), ssp.display().to_string()]);
    }
    all.extend(["--out".into(), out.display().to_string()]);
    all.extend(args.iter().map(|s| s.to_string()));
    let log = out.with_extension("log");
    let file = std::fs::File::create(&log).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_marths"))
        .args(&all)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .stdout(file.try_clone().unwrap())
        .stderr(file)
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let mut timed_out = false;
    let code = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status.code();
        }
        if t0.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            timed_out = true;
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    Run {
        code,
        text: format!("`marths {}`:\n{text}", all.join(" ")),
        timed_out,
    }
}

const CLI_TIMEOUT: Duration = Duration::from_secs(120);

/// The run failed with a message that names every one of `words`, and left no results behind.
fn assert_fails(run: &Run, out: &Path, words: &[&str]) {
    assert!(
        !run.timed_out,
        "did not finish within {CLI_TIMEOUT:?}: {}",
        run.text
    );
    assert!(
        run.code.is_some_and(|c| c != 0),
        "exit {:?}: {}",
        run.code,
        run.text
    );
    assert_mentions(&run.text, words);
    assert_no_results(out, &run.text);
}

fn assert_no_results(out: &Path, context: &str) {
    let left: Vec<String> = std::fs::read_dir(out)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    let bad: Vec<&String> = left
        .iter()
        .filter(|n| n.starts_with("results") || n.starts_with("metrics") || n.ends_with(".partial"))
        .collect();
    assert!(
        bad.is_empty(),
        "a failed run left {bad:?} in {}\n{context}",
        out.display()
    );
}

// ---------------------------------------------------------------------------------------------
// 1. Concurrency: instances stepped on different threads give the numbers of a sequential run.

fn spec(seed: i32) -> RunSpec {
    RunSpec {
        uncertain: true,
        plant_seed: seed,
        noise_seed: 100 + seed,
        duration: Some(0.5),
        ..RunSpec::default()
    }
}

fn run_benchmark(seed: i32, points: usize) -> Vec<u64> {
    let rec = common::run_benchmark(&spec(seed), points);
    rec.data.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn systems_on_different_threads_match_sequential_runs_bit_for_bit() {
    let seeds = [1, 2, 3];
    let points = 513;
    let sequential: Vec<Vec<u64>> = seeds.iter().map(|&s| run_benchmark(s, points)).collect();
    // each thread builds its own System (imports, instances), and all run at once
    let concurrent: Vec<Vec<u64>> = std::thread::scope(|scope| {
        let handles: Vec<_> = seeds
            .iter()
            .map(|&s| scope.spawn(move || run_benchmark(s, points)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("thread"))
            .collect()
    });
    for (i, (a, b)) in sequential.iter().zip(&concurrent).enumerate() {
        assert_eq!(a.len(), b.len());
        let first = a.iter().zip(b).position(|(x, y)| x != y);
        assert!(
            first.is_none(),
            "seed {}: value {} differs between the sequential and the threaded run",
            seeds[i],
            first.unwrap()
        );
    }
    // and the seeds did make different runs
    assert_ne!(sequential[0], sequential[1]);
}

/// One import of each FMU (one loaded library image) shared by threads that each create and step
/// their own instances: no global mutable state in the FMUs.
#[test]
fn instances_of_one_loaded_library_on_different_threads_match_sequential_runs() {
    let plant = Fmu::load(&dist().join("marths_plant.fmu")).unwrap();
    let controller = Fmu::load(&dist().join("marths_controller.fmu")).unwrap();
    let v = |fmu: &Fmu, name: &str| {
        fmu.variable(name)
            .unwrap_or_else(|| panic!("{name}"))
            .clone()
    };
    let p_vars = [
        "uncertain",
        "plant_seed",
        "noise_seed",
        "u_1",
        "u_2",
        "x_meas_1",
        "x_meas_2",
        "f_x",
    ]
    .map(|n| v(&plant, n));
    let c_vars = [
        "mode",
        "x_target_1",
        "x_target_2",
        "x_meas_1",
        "x_meas_2",
        "u_1",
        "u_2",
    ]
    .map(|n| v(&controller, n));
    let dt = marths_benchmark::DT_S;
    // plant and controller in a loop: controller(target, x_meas) -> u -> plant -> x_meas
    let run = |seed: i32| -> Vec<u64> {
        let mut p = plant.instantiate(&format!("plant-{seed}")).unwrap();
        let mut c = controller
            .instantiate(&format!("controller-{seed}"))
            .unwrap();
        p.setup_experiment(0.0, None).unwrap();
        c.setup_experiment(0.0, None).unwrap();
        p.set(&p_vars[0], &Value::Boolean(true)).unwrap();
        p.set(&p_vars[1], &Value::Integer(seed)).unwrap();
        p.set(&p_vars[2], &Value::Integer(7 + seed)).unwrap();
        c.set(
            &c_vars[0],
            &Value::Integer(if seed % 2 == 0 { 2 } else { 3 }),
        )
        .unwrap();
        for s in [&mut p, &mut c] {
            s.enter_initialization_mode().unwrap();
            s.exit_initialization_mode().unwrap();
        }
        let mut out = Vec::new();
        let (mut y, mut u) = ([0.0; 3], [0.0; 2]);
        for k in 0..600 {
            let t = k as f64 * dt;
            p.get_reals(&[p_vars[5].vr, p_vars[6].vr, p_vars[7].vr], &mut y)
                .unwrap();
            let target = [3.0 * (7.0 * t).sin(), 2.0 * (5.0 * t).sin()];
            c.set_reals(
                &[c_vars[1].vr, c_vars[2].vr, c_vars[3].vr, c_vars[4].vr],
                &[target[0], target[1], y[0], y[1]],
            )
            .unwrap();
            c.get_reals(&[c_vars[5].vr, c_vars[6].vr], &mut u).unwrap();
            p.set_reals(&[p_vars[3].vr, p_vars[4].vr], &u).unwrap();
            out.extend(y.iter().chain(&u).map(|x| x.to_bits()));
            p.do_step(t, dt).unwrap();
            c.do_step(t, dt).unwrap();
        }
        p.terminate().unwrap();
        c.terminate().unwrap();
        out
    };
    let seeds = [1, 2, 3, 4];
    let sequential: Vec<Vec<u64>> = seeds.iter().map(|&s| run(s)).collect();
    let run = &run;
    let concurrent: Vec<Vec<u64>> = std::thread::scope(|scope| {
        let handles: Vec<_> = seeds.iter().map(|&s| scope.spawn(move || run(s))).collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("thread"))
            .collect()
    });
    for (i, (a, b)) in sequential.iter().zip(&concurrent).enumerate() {
        assert!(
            a == b,
            "seed {}: the threaded run differs from the sequential one",
            seeds[i]
        );
    }
    assert_ne!(sequential[0], sequential[1]);
}

// ---------------------------------------------------------------------------------------------
// 2. The .ssp / .ssd level

#[test]
fn malformed_ssd_xml_inside_an_ssp_is_named() {
    let dir = Scratch::new("badxml");
    let ssp = dir.join("badxml.ssp");
    for (what, edit) in [
        (
            "mismatched end tag",
            ("</ssd:Connectors>", "</ssd:Connector>"),
        ),
        (
            "unclosed comment",
            ("<ssd:Elements>", "<ssd:Elements><!-- "),
        ),
    ] {
        write_ssp_with_edited_ssd(&ssp, edit.0, edit.1);
        let e = system_error(&ssp);
        assert!(e.contains("malformed XML"), "{what}: {e}");
        assert_mentions(&e, &["badxml.ssp!SystemStructure.ssd", "byte"]);
    }
}

/// BUG-7 (docs/reliability.md): quick-xml's attribute errors are passed on without the file (or
/// "malformed XML" and the byte position): "position 19: attribute value must be enclosed in ...".
#[test]
fn attribute_errors_in_the_ssd_name_the_file() {
    let dir = Scratch::new("badattr");
    let ssp = dir.join("badattr.ssp");
    write_ssp_with_edited_ssd(&ssp, "name=\"plant\" type", "name=plant type");
    assert_system_error(&ssp, "badattr.ssp!SystemStructure.ssd", &[]);
}

/// BUG-4 (docs/reliability.md): a truncated SystemStructure.ssd is accepted: the components whose
/// element was cut off and all connections are silently dropped, and the partial system runs.
#[test]
fn a_truncated_ssd_is_an_error() {
    let dir = Scratch::new("truncated-ssd");
    let ssp = dir.join("cut.ssp");
    for fraction in [2, 3] {
        let bytes = rewrite_zip(&benchmark_ssp(), "SystemStructure.ssd", |x| {
            Some(x[..x.len() * (fraction - 1) / fraction].to_vec())
        });
        std::fs::write(&ssp, bytes).unwrap();
        assert_system_error(&ssp, "cut.ssp!SystemStructure.ssd", &[]);
    }
}

#[test]
fn ssd_connection_to_an_unknown_component_and_duplicate_names_are_named() {
    let dir = Scratch::new("ssd-structure");
    let ssd = ssd_of(&benchmark_ssp());
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "unknown-component",
            ssd.replacen("startElement=\"plant\"", "startElement=\"plant2\"", 1),
            vec!["unknown component 'plant2'", "->"],
        ),
        (
            "duplicate-names",
            ssd.replacen("name=\"controller\" type=", "name=\"plant\" type=", 1),
            vec!["two components are named 'plant'"],
        ),
        (
            "no-root",
            ssd.replace("ssd:SystemStructureDescription", "ssd:Something"),
            vec!["not an SSP system structure description"],
        ),
        (
            "no-source",
            ssd.replacen(" source=\"resources/marths_plant.fmu\"", "", 1),
            vec!["lacks the attribute 'source'", "byte"],
        ),
        (
            "bad-parameter",
            ssd.replacen(
                "<ssv:Real value=\"0.4\"/>",
                "<ssv:Real value=\"forty\"/>",
                1,
            ),
            vec!["parameter 'ground_motion_scale'", "'forty' is not a Real"],
        ),
        (
            "bad-boolean",
            ssd.replacen(
                "<ssv:Boolean value=\"false\"/>",
                "<ssv:Boolean value=\"maybe\"/>",
                1,
            ),
            vec!["parameter 'reference_model'", "'maybe'"],
        ),
    ];
    for (name, text, words) in cases {
        assert_ne!(text, ssd, "{name}: the mutation did not apply");
        let ssp = dir.join(format!("{name}.ssp"));
        write_ssp_with_ssd(&ssp, &text);
        assert_system_error(&ssp, &format!("{name}.ssp"), &words);
    }
}

/// Errors found while building the system name the connection, the instance and the variable (but
/// not the system file: see docs/reliability.md, "Findings").
#[test]
fn a_connection_to_a_missing_variable_names_the_connection() {
    let dir = Scratch::new("missing-connector");
    let ssp = dir.join("connector.ssp");
    write_ssp_with_edited_ssd(&ssp, "endConnector=\"u_1\"", "endConnector=\"u_9\"");
    assert_system_error(&ssp, "controller.u_1 -> plant.u_9", &["'plant'", "'u_9'"]);
}

#[test]
fn a_component_source_missing_from_the_ssp_is_named() {
    let dir = Scratch::new("missing-source");
    let ssp = dir.join("nofmu.ssp");
    std::fs::write(
        &ssp,
        rewrite_zip(&benchmark_ssp(), "resources/marths_plant.fmu", |_| None),
    )
    .unwrap();
    assert_system_error(
        &ssp,
        "nofmu.ssp",
        &["resources/marths_plant.fmu", "'plant'"],
    );
    // the same for a source that points elsewhere
    let ssp2 = dir.join("elsewhere.ssp");
    let elsewhere = "resources/../../etc/passwd";
    write_ssp_with_edited_ssd(&ssp2, "resources/marths_controller.fmu", elsewhere);
    assert_system_error(&ssp2, "elsewhere.ssp", &[elsewhere, "'controller'"]);
    // and for a standalone .ssd whose FMU is not beside it
    let ssd_path = dir.join("alone.ssd");
    std::fs::write(&ssd_path, ssd_of(&benchmark_ssp())).unwrap();
    assert_system_error(
        &ssd_path,
        "resources/marths_structure.fmu",
        &["cannot be read", "'ns'"],
    );
}

#[test]
fn a_foreign_zip_or_an_fmu_given_as_the_system_is_named() {
    let dir = Scratch::new("foreign");
    // a zip that is not an SSP
    let ssp = dir.join("foreign.ssp");
    std::fs::write(&ssp, write_zip(&[("readme.txt".into(), b"hello".to_vec())])).unwrap();
    assert_system_error(&ssp, "foreign.ssp", &["SystemStructure.ssd"]);
    // an FMU renamed to .ssp
    let fmu_as_ssp = dir.join("plant.ssp");
    std::fs::copy(dist().join("marths_plant.fmu"), &fmu_as_ssp).unwrap();
    assert_system_error(&fmu_as_ssp, "plant.ssp", &["SystemStructure.ssd"]);
    // an FMU given as an .ssd (binary, not XML)
    let e = system_error(&dist().join("marths_plant.fmu"));
    assert_mentions(&e, &["marths_plant.fmu"]);
    assert!(
        e.contains("UTF-8") || e.contains("malformed") || e.contains("not an SSP"),
        "{e}"
    );
    // an empty file
    let empty = dir.join("empty.ssp");
    std::fs::write(&empty, b"").unwrap();
    assert_system_error(&empty, "empty.ssp", &[]);
}

#[test]
fn broken_fmus_inside_an_ssp_are_named_with_the_archive_and_the_entry() {
    let dir = Scratch::new("broken-inside");
    let plant = std::fs::read(dist().join("marths_plant.fmu")).unwrap();
    let cases: Vec<(&str, Vec<u8>, Vec<&str>)> = vec![
        (
            "nobinary",
            rewrite_zip(&plant, "binaries/linux64/marths_plant.so", |_| None),
            vec![
                "no binary for this platform",
                "binaries/linux64/marths_plant.so",
            ],
        ),
        (
            "badmd",
            rewrite_zip(&plant, "modelDescription.xml", |x| {
                Some(x[..x.len() / 3].to_vec())
            }),
            vec!["malformed modelDescription.xml"],
        ),
        (
            "truncated",
            plant[..plant.len() / 2].to_vec(),
            vec!["not an FMU"],
        ),
        (
            "notzip",
            b"this is not a zip archive".to_vec(),
            vec!["not an FMU"],
        ),
    ];
    for (name, fmu, words) in cases {
        let ssp = dir.join(format!("{name}.ssp"));
        std::fs::write(
            &ssp,
            rewrite_zip(&benchmark_ssp(), "resources/marths_plant.fmu", |_| {
                Some(fmu.clone())
            }),
        )
        .unwrap();
        let label = format!("{name}.ssp!resources/marths_plant.fmu");
        assert_system_error(&ssp, &label, &words);
    }
}

#[test]
fn cli_bad_system_files_fail_before_writing_anything() {
    let dir = Scratch::new("cli-system");
    let ssp = dir.join("dup.ssp");
    write_ssp_with_edited_ssd(&ssp, "name=\"controller\" type=", "name=\"plant\" type=");
    let out = dir.join("out");
    let missing = dir.join("absent.ssp");
    for (system, words) in [
        (&ssp, &["dup.ssp", "two components are named 'plant'"][..]),
        (&missing, &["absent.ssp"]),
    ] {
        let args = ["--system", system.to_str().unwrap(), "--duration", "0.1"];
        assert_fails(&marths_run(&out, &args, CLI_TIMEOUT), &out, words);
    }
}

// ---------------------------------------------------------------------------------------------
// 3. Ground-motion CSV files (--record), beyond the missing and non-monotonic files of test_master.py

#[test]
fn bad_record_csv_files_name_the_file_the_line_and_the_problem() {
    let dir = Scratch::new("records");
    let cases: &[(&str, &[u8], &[&str])] = &[
        (
            "text",
            b"time_s,accel_m_per_s2\n0.0,0.0\n0.01,abc\n0.02,0.1\n",
            &[":3", "abc"],
        ),
        (
            "nan",
            b"time_s,accel_m_per_s2\n0.0,0.0\n0.01,NaN\n",
            &[":3", "NaN"],
        ),
        (
            "inf-time",
            b"time_s,accel_m_per_s2\n0.0,0.0\ninf,0.1\n",
            &[":3", "inf"],
        ),
        (
            "columns",
            b"time_s,accel_m_per_s2\n0.0,0.0,1.0\n",
            &[":2", "3"],
        ),
        (
            "negative",
            b"time_s,accel_m_per_s2\n-0.5,0.0\n0.0,0.1\n",
            &[":2", "-0.5"],
        ),
        (
            "duplicate-time",
            b"time_s,accel_m_per_s2\n0.0,0.0\n0.01,0.1\n0.01,0.2\n",
            &[":4"],
        ),
        ("empty", b"", &[]),
        ("header-only", b"time_s,accel_m_per_s2\n", &[]),
        ("one-row", b"time_s,accel_m_per_s2\n0.0,0.1\n", &[]),
        ("binary", b"\x00\x01\x02PK\x03\x04", &[]),
        // not UTF-8
        ("latin1", b"time_s,accel\n0.0,0.0\n0.01,\xe9\n", &[]),
    ];
    for (name, text, words) in cases {
        let rec = dir.join(format!("{name}.csv"));
        std::fs::write(&rec, text).unwrap();
        let out = dir.join(format!("out-{name}"));
        let run = marths_run(
            &out,
            &["--record", rec.to_str().unwrap(), "--duration", "0.1"],
            CLI_TIMEOUT,
        );
        let path = rec.display().to_string();
        let mut all: Vec<&str> = vec![&path];
        all.extend_from_slice(words);
        assert_fails(&run, &out, &all);
    }
}

// ---------------------------------------------------------------------------------------------
// 4. --set overrides, beyond the unknown parameter and the non-Real value of test_master.py

#[test]
fn bad_overrides_name_the_instance_the_variable_and_the_problem() {
    let dir = Scratch::new("overrides");
    let cases: &[(&str, &[&str])] = &[
        ("nosuch.gamma_factor=1.2", &["nosuch"]),
        (
            "controller.gamma_factor",
            &["controller.gamma_factor", "INSTANCE.VARIABLE=VALUE"],
        ),
        (
            "gamma_factor=1.2",
            &["gamma_factor=1.2", "INSTANCE.VARIABLE=VALUE"],
        ),
        ("plant.x_meas_1=1.0", &["x_meas_1"]),
        ("controller.gamma=2.0", &["gamma"]),
        (
            "controller.gamma_factor=0.5",
            &["gamma_factor", "must be > 1"],
        ),
        ("controller.pe_order=9", &["pe_order", "maximum 8"]),
        ("controller.mode=7", &["mode", "7"]),
        ("plant.noise=maybe", &["noise", "maybe"]),
        ("plant.noise_std=-1", &["noise_std", "minimum"]),
        ("ns.ground_motion=no-such-record", &["no-such-record"]),
        ("controller.w1_1_a0=-0.01", &["W1_1", "stable"]),
        ("plant.plant_h1_pole_1=5", &["plant_h1_pole_1", "negative"]),
    ];
    for (i, (set, words)) in cases.iter().enumerate() {
        let out = dir.join(format!("out-{i}"));
        let run = marths_run(&out, &["--set", set, "--duration", "0.1"], CLI_TIMEOUT);
        assert_fails(&run, &out, words);
    }
}

/// BUG-1 (docs/reliability.md): a huge finite design-plant parameter makes the FMU's
/// fmi2ExitInitializationMode loop forever (nalgebra's Schur decomposition of a matrix with
/// non-finite entries never converges), so `marths run` hangs instead of failing.
#[test]
fn huge_parameter_values_fail_instead_of_hanging() {
    let dir = Scratch::new("huge");
    for set in [
        "plant.plant_h11_gain=1e308",
        "controller.plant_h1_zero_1=1e308",
        "controller.gamma_factor=1e308",
    ] {
        let out = dir.join("out");
        let run = marths_run(
            &out,
            &["--set", set, "--duration", "0.1"],
            Duration::from_secs(20),
        );
        assert_fails(
            &run,
            &out,
            &[set.split('=').next().unwrap().split('.').nth(1).unwrap()],
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 5. Results are written atomically

/// `marths run` of 0.05 s into `out`, where a folder named `blocked` stands where the run writes
/// a file of that name: the run must fail and say so.
fn run_blocked_by_a_folder(out: &Path, blocked: &str) -> Run {
    std::fs::create_dir_all(out.join(blocked)).unwrap();
    let run = marths_run(out, &["--duration", "0.05"], CLI_TIMEOUT);
    assert!(run.code.is_some_and(|c| c != 0), "{}", run.text);
    assert_mentions(&run.text, &[blocked]);
    run
}

/// BUG-5 (docs/reliability.md): `Recording::write_csv` leaves results.csv.partial behind when the
/// final rename fails.
#[test]
fn results_csv_blocked_by_a_folder_fails_and_leaves_no_partial_file() {
    let dir = Scratch::new("blocked-csv");
    let out = dir.join("out");
    let run = run_blocked_by_a_folder(&out, "results.csv");
    let partial = out.join("results.csv.partial");
    assert!(
        !partial.exists(),
        "a failed run left {} behind\n{}",
        partial.display(),
        run.text
    );
    assert!(!out.join("metrics.json").exists(), "{}", run.text);
}

/// BUG-6 (docs/reliability.md): `marths run` writes results.csv before the figures and
/// metrics.json, so a run that fails while writing a figure leaves a results.csv behind.
#[test]
fn a_run_that_fails_after_simulating_leaves_no_results_csv() {
    // The figures are written after results.csv: block one of them with a folder.
    let dir = Scratch::new("blocked-figure");
    let out = dir.join("out");
    let run = run_blocked_by_a_folder(&out, "actuator_tracking.png");
    assert_no_results(&out, &run.text);
}

#[test]
fn a_failed_rename_reports_the_file() {
    // what works today of BUG-5's case: the run fails, and says which file
    let dir = Scratch::new("blocked-csv-message");
    let out = dir.join("out");
    let run = run_blocked_by_a_folder(&out, "results.csv");
    assert_mentions(&run.text, &["results.csv", "Is a directory"]);
    assert!(!out.join("metrics.json").exists(), "{}", run.text);
}

#[test]
fn a_failed_run_keeps_the_results_of_the_previous_run_intact() {
    let dir = Scratch::new("previous");
    let out = dir.join("out");
    let ok = marths_run(&out, &["--duration", "0.05"], CLI_TIMEOUT);
    assert_eq!(ok.code, Some(0), "{}", ok.text);
    let before = std::fs::read(out.join("results.csv")).unwrap();
    let bad = marths_run(
        &out,
        &["--duration", "0.05", "--set", "controller.gamma_factor=0.5"],
        CLI_TIMEOUT,
    );
    assert!(bad.code.is_some_and(|c| c != 0), "{}", bad.text);
    assert_eq!(
        std::fs::read(out.join("results.csv")).unwrap(),
        before,
        "the previous results.csv was changed"
    );
    assert!(!out.join("results.csv.partial").exists());
}

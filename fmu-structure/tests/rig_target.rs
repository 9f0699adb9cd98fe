//! The target FMU of a rig (marths_rig_target): its table agrees with its code for every example
//! rig (the layer's self test); a record gives marths_structure's reference-mode actuator targets
//! bit for bit; the sine sweep is the documented formula; a CSV file is interpolated linearly and
//! held after its end; a bad signal fails the end of initialisation with a message naming the
//! file, the line and the reason.

use marths_benchmark::{DEFAULT_INTENSITY, DT_S, InterfaceForce, Record};
use marths_fmi2::{Context, Experiment, Model};
use marths_rig::Rig;
use marths_structure_model::rig_target::{
    IDENTIFIER, RIG_FILE, RigTargetFmu, TargetParams, Targets, table,
};
use marths_structure_model::{FrameKind, Structure};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn rig_text(name: &str) -> String {
    std::fs::read_to_string(repo().join(format!("data/rigs/{name}.toml"))).unwrap()
}

/// A resources folder `tag` holding the rig file `text` and the shipped ground motions, as the
/// packed FMU has them.
fn resources(tag: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("marths-rig-target-{tag}-{}", std::process::id()));
    let motions = dir.join("ground_motions");
    std::fs::create_dir_all(&motions).unwrap();
    std::fs::write(dir.join(RIG_FILE), text).unwrap();
    for name in marths_benchmark::BUILTIN_RECORDS {
        let file = marths_benchmark::ground_motion::builtin_file_name(name).unwrap();
        std::fs::copy(
            repo().join("data/ground_motions").join(file),
            motions.join(file),
        )
        .unwrap();
    }
    dir
}

/// An instance in `dir` with `params`, through initialisation (`Err`: the message of
/// `fmi2ExitInitializationMode`).
fn initialised(dir: &Path, params: TargetParams) -> Result<(RigTargetFmu, Context), String> {
    let ctx = Context::new("test", Some(dir.to_path_buf()));
    let mut m = RigTargetFmu::instantiate(&ctx)?;
    *m.params_mut() = params;
    m.parameters_changed();
    m.enter_initialization_mode(&Experiment::default(), &ctx)?;
    m.exit_initialization_mode(&ctx)?;
    Ok((m, ctx))
}

/// The outputs at the first `samples` target samples of a run of step `h`.
fn run(m: &mut RigTargetFmu, ctx: &Context, h: f64, samples: usize) -> Vec<Targets> {
    (0..samples)
        .map(|k| {
            let out = m.evaluate().unwrap();
            m.do_step(k as f64 * h, h, ctx).unwrap();
            out
        })
        .collect()
}

fn params(signal: &str) -> TargetParams {
    TargetParams {
        signal: signal.to_owned(),
        ..TargetParams::default()
    }
}

#[test]
fn every_example_rig_gets_a_table_of_its_size_that_agrees_with_the_model() {
    for (name, n) in [
        ("marths", 2),
        ("single", 1),
        ("three", 3),
        ("identified", 2),
    ] {
        let text = rig_text(name);
        let rig = Rig::from_str(&text, Path::new("rig.toml")).unwrap();
        let t = table(&rig);
        assert_eq!(t.info().identifier, IDENTIFIER);
        for i in 1..=n {
            assert!(
                t.value_reference(&format!("x_target_{i}")).is_some(),
                "{name}: x_target_{i}"
            );
        }
        assert!(t.value_reference(&format!("x_target_{}", n + 1)).is_none());
        for p in [
            "signal",
            "ground_motion_scale",
            "target_scale",
            "chirp_amplitude",
            "chirp_f0",
            "chirp_f1",
            "chirp_duration",
        ] {
            assert!(t.value_reference(p).is_some(), "{name}: no {p}");
        }
        // What the packer writes: the model description and the documentation page.
        let xml = marths_fmi2::model_description_of(&t).unwrap();
        for part in [
            r#"modelIdentifier="marths_rig_target""#.to_owned(),
            r#"canHandleVariableCommunicationStepSize="false""#.to_owned(),
            format!(r#"name="x_target_{n}""#),
            r#"name="signal""#.to_owned(),
            r#"start="kobe""#.to_owned(),
            format!(r#"stepSize="{}""#, rig.target_sample_time),
        ] {
            assert!(
                xml.contains(&part),
                "{name}: the model description has no {part}"
            );
        }
        let doc = marths_fmi2::documentation_of(&t, &["linux64"]);
        for part in [
            rig.name.as_str(),
            "kobe",
            "el-centro",
            "morgan-hill",
            "chirp",
            "CSV",
        ] {
            assert!(
                doc.contains(part),
                "{name}: the documentation does not name {part}"
            );
        }
        let dir = resources(&format!("self-{name}"), &text);
        let ctx = Context::new("self-test", Some(dir.clone()));
        marths_fmi2::self_test::<RigTargetFmu>(ctx).unwrap_or_else(|p| panic!("{name}: {p:#?}"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// marths_structure's reference frame as its FMU runs it with `reference_model = true`,
/// `ground_motion = name` at the default scale from t0 = 0: x_target_1, x_target_2 of each step.
fn reference_targets(name: &str, steps: usize) -> Vec<[f64; 2]> {
    let record = Record::builtin(name).unwrap();
    let mut frame = Structure::new(FrameKind::Reference, DT_S);
    (0..steps)
        .map(|j| {
            let ag = DEFAULT_INTENSITY * record.accel_at(0.0 + j as f64 * DT_S);
            frame.step(ag, InterfaceForce::ZERO).x_target_mm
        })
        .collect()
}

#[test]
fn a_record_gives_the_structures_reference_targets_bit_for_bit() {
    // 12 s: the first 2000 samples, and beyond the records' 5 s of leading zeros.
    let samples = 12 * 1024;
    for (rig, record) in [
        ("marths", "kobe"),
        ("three", "el-centro"),
        ("single", "morgan-hill"),
    ] {
        let dir = resources(&format!("record-{rig}"), &rig_text(rig));
        let (mut m, ctx) = initialised(&dir, params(record)).unwrap();
        let n = m.actuators();
        let ours = run(&mut m, &ctx, DT_S, samples);
        let theirs = reference_targets(record, samples);
        for (k, (a, b)) in ours.iter().zip(&theirs).enumerate() {
            for i in 0..n {
                assert_eq!(
                    a[i].to_bits(),
                    b[i % 2].to_bits(),
                    "{rig}/{record}: actuator {} at sample {k}: {} vs {}",
                    i + 1,
                    a[i],
                    b[i % 2]
                );
            }
        }
        let peak = theirs.iter().fold(0.0f64, |p, x| p.max(x[0].abs()));
        assert!(
            peak > 1.0,
            "{record}: the compared span moves the frame ({peak} mm)"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn a_target_sample_time_off_the_frames_grid_interpolates_the_frame() {
    // Targets every 2/1024 s: every other frame step, bit for bit. Every 1 ms (1.024 frame steps):
    // the two neighbouring frame steps, interpolated.
    let text = rig_text("marths");
    let theirs = reference_targets("kobe", 8 * 1024);
    for (tag, sample_time, target_sample_time) in [
        ("grid", "0.0009765625", "0.001953125"),
        ("off", "0.0005", "0.001"),
    ] {
        let text = text
            .replace(
                "sample_time = 0.0009765625",
                &format!("sample_time = {sample_time}"),
            )
            .replace(
                "\n[units]",
                &format!("target_sample_time = {target_sample_time}\n\n[units]"),
            );
        let dir = resources(&format!("interp-{tag}"), &text);
        let (mut m, ctx) = initialised(&dir, params("kobe")).unwrap();
        let h: f64 = target_sample_time.parse().unwrap();
        // The FMU steps at the controller's sample time and holds each target sample.
        let hc: f64 = sample_time.parse().unwrap();
        let per = (h / hc).round() as usize;
        let all = run(&mut m, &ctx, hc, (7.0 / h) as usize * per);
        for (j, a) in all.iter().enumerate() {
            assert_eq!(
                a,
                &all[j - j % per],
                "{tag}: controller sample {j} holds its target sample"
            );
        }
        let ours: Vec<_> = all.iter().step_by(per).collect();
        for (k, a) in ours.iter().enumerate() {
            let s = k as f64 * h / DT_S;
            let j = s.floor() as usize;
            let w = s - s.floor();
            for c in 0..2 {
                let expected = if w < 1e-9 {
                    theirs[s.round() as usize][c]
                } else {
                    theirs[j][c] + (theirs[j + 1][c] - theirs[j][c]) * w
                };
                if tag == "grid" {
                    assert_eq!(a[c].to_bits(), expected.to_bits(), "{tag}: sample {k}");
                } else {
                    assert!(
                        (a[c] - expected).abs() <= 1e-12 * (1.0 + expected.abs()),
                        "{tag}: sample {k}: {} vs {expected}",
                        a[c]
                    );
                }
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn the_chirp_is_the_documented_sweep() {
    let dir = resources("chirp", &rig_text("three"));
    let (amplitude, f0, f1, duration, scale) = (2.5, 0.3, 8.0, 12.0, -1.5);
    let p = TargetParams {
        signal: "chirp".into(),
        chirp_amplitude: amplitude,
        chirp_f0_hz: f0,
        chirp_f1_hz: f1,
        chirp_duration_s: duration,
        target_scale: scale,
        ..TargetParams::default()
    };
    let (mut m, ctx) = initialised(&dir, p).unwrap();
    let samples = 13 * 1024;
    let ours = run(&mut m, &ctx, DT_S, samples);
    for (k, x) in ours.iter().enumerate() {
        let t = k as f64 * DT_S;
        let fade = if t < 1.0 {
            0.5 * (1.0 - (PI * t).cos())
        } else if t > duration - 1.0 {
            0.5 * (1.0 - (PI * (duration - t)).cos())
        } else {
            1.0
        };
        for (i, &xi) in x[..3].iter().enumerate() {
            let phase =
                2.0 * PI * (f0 * t + (f1 - f0) * t * t / (2.0 * duration)) + i as f64 * PI / 2.0;
            let expected = if t <= duration {
                scale * amplitude * fade * phase.sin()
            } else {
                0.0
            };
            assert!(
                (xi - expected).abs() <= 1e-12,
                "actuator {} at {t} s: {xi} vs {expected}",
                i + 1
            );
        }
    }
    // Faded in from zero; the channels differ by a quarter period; zero after the sweep.
    assert_eq!(ours[0][..3], [0.0; 3]);
    let mid = ours[6 * 1024];
    assert!(mid[0] != mid[1] && mid[1] != mid[2]);
    assert_eq!(ours[samples - 1][..3], [0.0; 3]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_csv_file_is_interpolated_and_held_after_its_end() {
    let dir = resources("csv", &rig_text("marths"));
    let csv = "time_s,x_1,x_2\n0,0,1\n\n0.5,1,-1\n1.0,-1,3\n";
    std::fs::write(dir.join("targets.csv"), csv).unwrap();
    let absolute = dir.join("targets.csv").display().to_string();
    for (signal, scale) in [("targets.csv", 1.0), (absolute.as_str(), 2.0)] {
        let p = TargetParams {
            target_scale: scale,
            ..params(signal)
        };
        let (mut m, ctx) = initialised(&dir, p).unwrap();
        let x = run(&mut m, &ctx, DT_S, 2049);
        // By hand: x_1 rises 2 per s to 1 at 0.5 s, falls 4 per s to -1 at 1 s; x_2 falls 4 per s
        // to -1, rises 8 per s to 3.
        let expected: [(usize, [f64; 2]); 7] = [
            (0, [0.0, 1.0]),
            (1, [2.0 / 1024.0, 1.0 - 4.0 / 1024.0]),
            (256, [0.5, 0.0]),
            (512, [1.0, -1.0]),
            (768, [0.0, 1.0]),
            (1024, [-1.0, 3.0]),
            (2048, [-1.0, 3.0]),
        ];
        for (k, e) in expected {
            for c in 0..2 {
                assert!(
                    (x[k][c] - scale * e[c]).abs() <= 1e-15,
                    "{signal}: sample {k}, x_{}: {} vs {}",
                    c + 1,
                    x[k][c],
                    scale * e[c]
                );
            }
        }
    }
    // Before the first time stamp: its row, held.
    std::fs::write(dir.join("late.csv"), "1,5,6\n2,7,8\n").unwrap();
    let (mut m, ctx) = initialised(&dir, params("late.csv")).unwrap();
    let x = run(&mut m, &ctx, DT_S, 1537);
    assert_eq!(x[0][..2], [5.0, 6.0]);
    assert_eq!(x[1536][..2], [6.0, 7.0]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_signal_fails_initialisation_naming_file_line_and_reason() {
    let dir = resources("bad", &rig_text("marths"));
    let file = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path.display().to_string()
    };
    let columns = file("columns.csv", "time_s,x_1,x_2\n0,0,1\n0.1,1\n");
    let nan = file("nan.csv", "0,0,0\n0.1,NaN,1\n");
    let text = file("text.csv", "0,0,0\n0.1,1,abc\n");
    let order = file("order.csv", "0,0,0\n0.1,1,1\n0.1,2,2\n");
    let negative = file("negative.csv", "-0.5,0,0\n0.1,1,1\n");
    let empty = file("empty.csv", "time_s,x_1,x_2\n\n");
    let missing = dir.join("kobee").display().to_string();
    let cases: Vec<(TargetParams, Vec<String>)> = vec![
        (
            params("kobee"),
            vec![
                "signal = \"kobee\"".into(),
                format!("{missing}: cannot read"),
                "kobe, el-centro, morgan-hill, chirp".into(),
            ],
        ),
        (
            params(""),
            vec![
                "signal = \"\"".into(),
                "kobe, el-centro, morgan-hill, chirp".into(),
            ],
        ),
        (
            params("columns.csv"),
            vec![format!(
                "{columns}:3: expected 3 comma-separated columns `time_s,x_1,...,x_2` (the rig has 2 actuator(s)), found 2"
            )],
        ),
        (
            params("nan.csv"),
            vec![format!("{nan}:2: column x_1: `NaN` is not a finite number")],
        ),
        (
            params("text.csv"),
            vec![format!(
                "{text}:2: column x_2: `abc` is not a finite number"
            )],
        ),
        (
            params("order.csv"),
            vec![format!(
                "{order}:3: time 0.1 s does not increase (previous line: 0.1 s)"
            )],
        ),
        (
            params("negative.csv"),
            vec![format!("{negative}:1: time -0.5 s is negative")],
        ),
        (params("empty.csv"), vec![format!("{empty}: no data")]),
        (
            TargetParams {
                chirp_duration_s: 0.0,
                ..params("chirp")
            },
            vec!["chirp_duration = 0 s: must be > 0".into()],
        ),
    ];
    for (p, expected) in cases {
        let signal = p.signal.clone();
        let e = initialised(&dir, p)
            .err()
            .unwrap_or_else(|| panic!("{signal}: accepted"));
        for part in expected {
            assert!(e.contains(&part), "{signal}: `{e}` does not say `{part}`");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_instance_without_its_rig_file_is_refused_with_the_reason() {
    let e = RigTargetFmu::table_for(None).unwrap_err();
    assert!(e.contains("resources"), "{e}");
    let empty =
        std::env::temp_dir().join(format!("marths-rig-target-empty-{}", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    let e = RigTargetFmu::table_for(Some(&empty)).unwrap_err();
    assert!(e.contains("rig.toml"), "{e}");
    std::fs::remove_dir_all(&empty).unwrap();
}

/// An instance of `M` driven through the layer's C functions, as a host drives the FMU's binary.
mod host {
    // The C ABI is called function by function, as a host would; each call keeps the FMI
    // contract (valid instance, arrays of the stated length, NUL-terminated strings), so the
    // blocks are not commented one by one.
    #![allow(clippy::undocumented_unsafe_blocks)]

    use marths_fmi2::abi;
    use marths_fmi2::ffi::{
        CO_SIMULATION, CallbackFunctions, Component, FALSE, FmuStatePointer, Status, TRUE,
    };
    use marths_fmi2::{Model, guid_of};
    use std::ffi::CString;
    use std::path::Path;
    use std::ptr::null_mut;

    /// An instance of `M` (freed on drop).
    pub(crate) struct Instance<M: Model> {
        c: Component,
        table: &'static marths_fmi2::Table<M, M::Outputs>,
    }

    impl<M: Model> Instance<M> {
        /// `fmi2Instantiate` with the resources folder `resources` (no logger).
        pub(crate) fn new(resources: &Path) -> Self {
            let table = M::table_for(Some(resources)).unwrap();
            let guid = CString::new(guid_of(table).unwrap()).unwrap();
            let uri = CString::new(format!("file://{}", resources.display())).unwrap();
            let name = CString::new("host").unwrap();
            let callbacks = CallbackFunctions {
                logger: None,
                allocate_memory: None,
                free_memory: None,
                step_finished: None,
                component_environment: null_mut(),
            };
            let c = unsafe {
                abi::instantiate::<M>(
                    name.as_ptr(),
                    CO_SIMULATION,
                    guid.as_ptr(),
                    uri.as_ptr(),
                    &callbacks,
                    FALSE,
                    FALSE,
                )
            };
            assert!(!c.is_null(), "fmi2Instantiate returned NULL");
            Self { c, table }
        }

        fn vr(&self, name: &str) -> u32 {
            self.table
                .value_reference(name)
                .unwrap_or_else(|| panic!("no variable {name}"))
        }

        /// `fmi2SetString` of one variable.
        pub(crate) fn set_string(&mut self, name: &str, value: &str) -> Status {
            let vr = [self.vr(name)];
            let value = CString::new(value).unwrap();
            let values = [value.as_ptr()];
            unsafe { abi::set::<M, String>(self.c, vr.as_ptr(), 1, values.as_ptr()) }
        }

        /// `fmi2SetBoolean` of one variable.
        pub(crate) fn set_bool(&mut self, name: &str, value: bool) -> Status {
            let vr = [self.vr(name)];
            let values = [if value { TRUE } else { FALSE }];
            unsafe { abi::set::<M, bool>(self.c, vr.as_ptr(), 1, values.as_ptr()) }
        }

        /// `fmi2GetReal` of these variables.
        pub(crate) fn reals(&mut self, names: &[&str]) -> Vec<f64> {
            let vrs: Vec<u32> = names.iter().map(|n| self.vr(n)).collect();
            let mut values = vec![0.0; names.len()];
            let status =
                unsafe { abi::get::<M, f64>(self.c, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) };
            assert_eq!(status, Status::Ok, "fmi2GetReal");
            values
        }

        /// `fmi2SetupExperiment` (t0 = 0), `fmi2EnterInitializationMode`,
        /// `fmi2ExitInitializationMode`: the status of the last.
        pub(crate) fn initialise(&mut self) -> Status {
            let status = unsafe { abi::setup_experiment::<M>(self.c, FALSE, 0.0, 0.0, FALSE, 0.0) };
            assert_eq!(status, Status::Ok, "fmi2SetupExperiment");
            let status = unsafe { abi::enter_initialization_mode::<M>(self.c) };
            assert_eq!(status, Status::Ok, "fmi2EnterInitializationMode");
            unsafe { abi::exit_initialization_mode::<M>(self.c) }
        }

        /// The instance's FMU state, serialized (`fmi2GetFMUstate`, `fmi2SerializeFMUstate`).
        pub(crate) fn serialized_state(&mut self) -> Vec<u8> {
            let mut state: FmuStatePointer = null_mut();
            let status = unsafe { abi::get_fmu_state::<M>(self.c, &mut state) };
            assert_eq!(status, Status::Ok, "fmi2GetFMUstate");
            let mut size = 0;
            let status = unsafe { abi::serialized_fmu_state_size::<M>(self.c, state, &mut size) };
            assert_eq!(status, Status::Ok, "fmi2SerializedFMUstateSize");
            let mut bytes = vec![0u8; size];
            let status = unsafe {
                abi::serialize_fmu_state::<M>(self.c, state, bytes.as_mut_ptr().cast(), size)
            };
            assert_eq!(status, Status::Ok, "fmi2SerializeFMUstate");
            let status = unsafe { abi::free_fmu_state::<M>(self.c, &mut state) };
            assert_eq!(status, Status::Ok, "fmi2FreeFMUstate");
            bytes
        }

        /// Restores a serialized FMU state (`fmi2DeSerializeFMUstate`, `fmi2SetFMUstate`).
        pub(crate) fn restore(&mut self, bytes: &[u8]) {
            let mut state: FmuStatePointer = null_mut();
            let status = unsafe {
                abi::deserialize_fmu_state::<M>(
                    self.c,
                    bytes.as_ptr().cast(),
                    bytes.len(),
                    &mut state,
                )
            };
            assert_eq!(status, Status::Ok, "fmi2DeSerializeFMUstate");
            let status = unsafe { abi::set_fmu_state::<M>(self.c, state) };
            assert_eq!(status, Status::Ok, "fmi2SetFMUstate");
            let status = unsafe { abi::free_fmu_state::<M>(self.c, &mut state) };
            assert_eq!(status, Status::Ok, "fmi2FreeFMUstate");
        }

        /// `fmi2DoStep`.
        pub(crate) fn step(&mut self, t: f64, h: f64) -> Status {
            unsafe { abi::do_step::<M>(self.c, t, h, TRUE) }
        }
    }

    impl<M: Model> Drop for Instance<M> {
        fn drop(&mut self) {
            unsafe { abi::free_instance::<M>(self.c) };
        }
    }
}

#[test]
fn through_the_fmi_functions_kobe_is_marths_structures_reference_targets_bit_for_bit() {
    use marths_fmi2::ffi::Status;
    use marths_structure_model::fmu::StructureFmu;
    let dir = resources("host", &rig_text("marths"));
    let mut target = host::Instance::<RigTargetFmu>::new(&dir);
    let mut structure = host::Instance::<StructureFmu>::new(&dir);
    assert_eq!(structure.set_bool("reference_model", true), Status::Ok);
    assert_eq!(structure.set_string("ground_motion", "kobe"), Status::Ok);
    assert_eq!(target.initialise(), Status::Ok);
    assert_eq!(structure.initialise(), Status::Ok);
    let names = ["x_target_1", "x_target_2"];
    let mut peak = 0.0f64;
    for k in 0..12 * 1024 {
        let (a, b) = (target.reals(&names), structure.reals(&names));
        for c in 0..2 {
            assert_eq!(
                a[c].to_bits(),
                b[c].to_bits(),
                "x_target_{} at sample {k}",
                c + 1
            );
        }
        peak = peak.max(a[0].abs());
        let t = k as f64 * DT_S;
        assert_eq!(target.step(t, DT_S), Status::Ok);
        assert_eq!(structure.step(t, DT_S), Status::Ok);
    }
    assert!(peak > 1.0, "{peak} mm");

    // A bad signal: fmi2ExitInitializationMode returns fmi2Error (the message goes to the host's
    // logger), not fmi2Fatal: nothing panicked.
    let mut bad = host::Instance::<RigTargetFmu>::new(&dir);
    assert_eq!(bad.set_string("signal", "no-such-file.csv"), Status::Ok);
    assert_eq!(bad.initialise(), Status::Error);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_restored_from_its_serialized_state_in_another_instance_goes_on_bit_for_bit() {
    use marths_fmi2::ffi::Status;
    // A record off the frame's grid (the frame's state and the interpolation), a sweep and a file.
    let text = rig_text("three")
        .replace("sample_time = 0.0009765625", "sample_time = 0.0005")
        .replace("\n[units]", "target_sample_time = 0.001\n\n[units]");
    let dir = resources("state", &text);
    std::fs::write(dir.join("ramp.csv"), "0,0,0,0\n10,10,-10,5\n").unwrap();
    let names = ["x_target_1", "x_target_2", "x_target_3"];
    let h = 0.001;
    for signal in ["kobe", "chirp", "ramp.csv"] {
        let mut a = host::Instance::<RigTargetFmu>::new(&dir);
        assert_eq!(a.set_string("signal", signal), Status::Ok);
        assert_eq!(a.initialise(), Status::Ok);
        for k in 0..6000 {
            assert_eq!(a.step(k as f64 * h, h), Status::Ok);
        }
        let saved = a.serialized_state();
        let mut b = host::Instance::<RigTargetFmu>::new(&dir);
        b.restore(&saved);
        for k in 6000..7000 {
            let (x, y) = (a.reals(&names), b.reals(&names));
            assert_eq!(
                x.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                "{signal}: sample {k}"
            );
            assert!(x.iter().any(|v| *v != 0.0), "{signal}: sample {k} moves");
            let t = k as f64 * h;
            assert_eq!(a.step(t, h), Status::Ok);
            assert_eq!(b.step(t, h), Status::Ok);
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

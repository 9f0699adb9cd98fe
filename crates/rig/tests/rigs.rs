//! The shipped example rigs design, and bad rig files are refused with the key and the reason.

use std::path::{Path, PathBuf};

use marths_rig::Rig;

fn rig_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/rigs")
        .join(format!("{name}.toml"))
}

#[test]
fn the_benchmark_rig_gives_the_papers_design() {
    let rig = Rig::from_file(&rig_path("marths")).unwrap();
    let d = rig.design().unwrap();
    // The paper: gamma_min 2.0445, gamma 2.2489, delays 4.4 / 5.45 ms (section 4).
    assert!((d.gamma_min - 2.0445).abs() < 1e-4, "{}", d.gamma_min);
    assert!((d.gamma - 2.2489).abs() < 1e-4, "{}", d.gamma);
    assert!((d.delay[0] - 4.4e-3).abs() < 0.02 * 4.4e-3, "{:?}", d.delay);
    assert!(
        (d.delay[1] - 5.45e-3).abs() < 0.02 * 5.45e-3,
        "{:?}",
        d.delay
    );
}

#[test]
fn every_example_rig_designs_a_stable_loop() {
    for (name, n) in [
        ("marths", 2),
        ("single", 1),
        ("three", 3),
        ("identified", 2),
    ] {
        let rig = Rig::from_file(&rig_path(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(rig.actuators, n, "{name}");
        let d = rig.design().unwrap_or_else(|e| panic!("{e}"));
        assert!(
            d.closed_loop_abscissa < 0.0,
            "{name}: {}",
            d.closed_loop_abscissa
        );
        assert!(
            d.gamma_min > 1.0 && d.gamma_min < 10.0,
            "{name}: {}",
            d.gamma_min
        );
        if rig.crossover_multiple.is_some() {
            assert!(
                d.gamma_min <= marths_rig::DEFAULT_GAMMA_MIN_TARGET,
                "{name}: default weights give gamma_min {}",
                d.gamma_min
            );
        }
        assert_eq!(d.delay.len(), n, "{name}");
        assert!(
            d.delay.iter().all(|t| *t > 0.0 && *t < 0.05),
            "{name}: {:?}",
            d.delay
        );
        assert!(
            d.settling.iter().all(Option::is_some),
            "{name}: {:?}",
            d.settling
        );
    }
}

#[test]
fn the_identified_state_space_designs_as_the_benchmark() {
    // A 1e-3 perturbation of the benchmark's balanced realisation moves gamma_min little.
    let exact = Rig::from_file(&rig_path("marths"))
        .unwrap()
        .design()
        .unwrap();
    let identified = Rig::from_file(&rig_path("identified"))
        .unwrap()
        .design()
        .unwrap();
    assert!(
        (identified.gamma_min - exact.gamma_min).abs() < 0.02 * exact.gamma_min,
        "{} against {}",
        identified.gamma_min,
        exact.gamma_min
    );
}

/// The single-actuator rig's text with `from` replaced by `to`.
fn single_with(from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(rig_path("single")).unwrap();
    assert!(text.contains(from), "{from}");
    text.replacen(from, to, 1)
}

#[test]
fn bad_rig_files_name_the_key_and_the_reason() {
    let cases: Vec<(String, &str, &str)> = vec![
        (
            single_with("actuators = 1", "actuators = 9"),
            "actuators",
            "1 to 8",
        ),
        (
            single_with("actuators = 1", "actuators = 2").replacen("command_limit = [50.0]", "", 1),
            "plant.entry",
            "H12",
        ),
        (
            single_with("gain = 2165.2", "gain = nan"),
            "plant.entry[1].gain",
            "not finite",
        ),
        (
            single_with(
                "zeros = [-753.9822368615503, -565.4866776461628]",
                "zeros = [-1.0, -2.0, -3.0, -4.0, -5.0]",
            ),
            "plant.entry[1]",
            "not proper",
        ),
        (
            single_with("-16.6504410640259", "16.6504410640259"),
            "plant",
            "not stable",
        ),
        (
            single_with("sample_time = 0.0009765625", "sample_tme = 0.0009765625"),
            "line",
            "unknown field",
        ),
        (
            single_with("form = \"transfer-matrix\"", "form = \"bode\""),
            "plant.form",
            "transfer-matrix",
        ),
        (
            single_with("command_limit = [50.0]", "command_limit = [50.0, 1.0]"),
            "command_limit",
            "2 values for 1 actuators",
        ),
        (
            single_with("gain = 2165.2", "gain = 0.0"),
            "plant",
            "rank 0",
        ),
        (
            format!(
                "{}\n[design]\ngamma_factor = 1.0\n",
                std::fs::read_to_string(rig_path("single")).unwrap()
            ),
            "design.gamma_factor",
            "(1, 100]",
        ),
    ];
    for (text, key, reason) in cases {
        let err = Rig::from_str(&text, Path::new("rig.toml"))
            .expect_err(&format!("accepted a file with {key} wrong"));
        let msg = err.to_string();
        assert!(
            msg.starts_with("rig.toml: ") && err.key.starts_with(key) && msg.contains(reason),
            "{key} / {reason}: {msg}"
        );
    }
}

#[test]
fn a_non_minimal_state_space_is_reduced_and_said_so() {
    // One actuator, a first-order lag with an extra uncontrollable state.
    let text = r#"
name = "lag"
actuators = 1
sample_time = 0.0009765625
[units]
command = "mm"
displacement = "mm"
[plant]
form = "state-space"
a = [[-60.0, 0.0], [0.0, -5.0]]
b = [[60.0], [0.0]]
c = [[1.0, 1.0]]
"#;
    let rig = Rig::from_str(text, Path::new("lag.toml")).unwrap();
    assert_eq!(rig.plant.nstates(), 1);
    assert!(
        rig.notes.iter().any(|n| n.contains("2 states")),
        "{:?}",
        rig.notes
    );
    assert!(rig.design().unwrap().closed_loop_abscissa < 0.0);
}

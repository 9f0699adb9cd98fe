//! The command line as a user meets it: a reader that goes away, and a run started outside the
//! repository.

mod common;

use common::Scratch;
use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_marths");

#[test]
fn a_closed_pipe_ends_every_printing_command_quietly() {
    let out = Scratch::new("pipe");
    let run_out = out.join("run");
    let design_json = out.join("design.json");
    let cases: [Vec<&str>; 3] = [
        vec![
            "run",
            "--quiet",
            "--duration",
            "1",
            "--out",
            run_out.to_str().unwrap(),
        ],
        vec!["design", "--json", design_json.to_str().unwrap()],
        vec!["--help"],
    ];
    for args in cases {
        let mut child = Command::new(BIN)
            .args(&args)
            .env("MARTHS_DIST", common::dist())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The reader goes away before the command prints (as `| head -1` does after its line).
        drop(child.stdout.take());
        let result = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(
            !stderr.contains("panicked") && !stderr.contains("Broken pipe"),
            "{args:?}: {stderr}"
        );
        assert_ne!(result.status.code(), Some(101), "{args:?}: {stderr}");
    }
}

#[test]
fn a_run_outside_the_repository_finds_the_shipped_system() {
    let elsewhere = Scratch::new("elsewhere");
    let out = Command::new(BIN)
        .args(["run", "--quiet", "--duration", "0.5", "--out", "r"])
        .current_dir(&*elsewhere)
        .env_remove("MARTHS_DIST")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("J10"), "{stdout}");
    assert!(elsewhere.join("r/metrics.json").is_file());
    // An empty MARTHS_DIST comes first, and the error names every place looked in.
    let empty = elsewhere.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = Command::new(BIN)
        .args([
            "run",
            "--quiet",
            "--tracking",
            "--duration",
            "0.5",
            "--out",
            "r2",
        ])
        .current_dir(&*elsewhere)
        .env("MARTHS_DIST", &empty)
        .output()
        .unwrap();
    // The repository's dist/ (two folders above target/release) still has the system.
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_misspelt_parameter_gets_did_you_mean() {
    let out = Scratch::new("misspelt");
    let o = Command::new(BIN)
        .args(["run", "--quiet", "--duration", "0.1", "--out"])
        .arg(&*out)
        .args(["--set", "controller.gama_factor=1.3"])
        .env("MARTHS_DIST", common::dist())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("did you mean 'gamma_factor'?"), "{err}");
}

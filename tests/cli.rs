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

#[test]
fn an_own_record_is_summarised_and_implausible_units_are_warned_about() {
    let dir = Scratch::new("own-record");
    // Times in ms and accelerations far beyond 5 g: both warnings; a plausible record: none.
    for (name, text, warnings) in [
        ("ms.csv", "time_s,accel\n0,0\n1000,1\n5000,60\n", 2),
        ("ok.csv", "0,0\n1,0.5\n2,-0.5\n", 0),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let o = Command::new(BIN)
            .args([
                "run",
                "--quiet",
                "--duration",
                "0.5",
                "--scale",
                "1",
                "--record",
            ])
            .arg(&path)
            .arg("--out")
            .arg(dir.join("out"))
            .env("MARTHS_DIST", common::dist())
            .output()
            .unwrap();
        let (out, err) = (
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr),
        );
        assert!(o.status.success(), "{out}{err}");
        assert!(out.contains("scaled by 1 to"), "{out}");
        assert_eq!(err.matches("warning:").count(), warnings, "{name}: {err}");
    }
}

#[test]
fn a_parameter_the_mode_ignores_gets_a_warning() {
    let dir = Scratch::new("ignored");
    let run = |mode: &str| {
        Command::new(BIN)
            .args(["run", "--quiet", "--duration", "0.2", "--controller", mode])
            .args(["--set", "controller.gamma_factor=1.2", "--out"])
            .arg(dir.join(mode))
            .env("MARTHS_DIST", common::dist())
            .output()
            .unwrap()
    };
    let lqg = run("lqg");
    let err = String::from_utf8_lossy(&lqg.stderr);
    assert!(lqg.status.success(), "{err}");
    assert!(
        err.contains(
            "warning: --set controller.gamma_factor: the controller's mode 3 (LQG) does not use it"
        ),
        "{err}"
    );
    let rchp = run("rchp");
    assert!(!String::from_utf8_lossy(&rchp.stderr).contains("warning"));
}

#[test]
fn the_tracking_run_and_tracking_ssp_agree_on_kobe() {
    let dir = Scratch::new("tracking-default");
    let ssp = common::dist().join("tracking.ssp");
    let outs = [dir.join("flag"), dir.join("ssp")];
    for (out, system) in outs.iter().zip([None, Some(&ssp)]) {
        let mut c = Command::new(BIN);
        c.args(["run", "--quiet", "--tracking", "--duration", "0.3", "--out"])
            .arg(out)
            .env("MARTHS_DIST", common::dist());
        if let Some(s) = system {
            c.arg("--system").arg(s);
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stdout).contains(" on kobe "));
    }
    assert_eq!(
        std::fs::read(outs[0].join("results.csv")).unwrap(),
        std::fs::read(outs[1].join("results.csv")).unwrap()
    );
}

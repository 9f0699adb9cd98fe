//! `marths run --system FILE` runs the system as written: the SSD's parameter values stand unless
//! a flag is given, what ran is read back from the FMUs, bad SSD values are refused with where they
//! are, and a system of the user's own runs with the criteria it allows.

mod common;

use common::{Scratch, dist, rewrite_zip};
use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_marths");

fn marths(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .env("MARTHS_DIST", dist())
        .output()
        .unwrap()
}

/// `marths run --quiet --system SSP --out OUT EXTRA...`.
fn run_system(ssp: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "run",
        "--quiet",
        "--system",
        ssp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    marths(&args)
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `ssp` from dist/ with its SystemStructure.ssd edited by `edit`, written to `out`.
fn edited(ssp: &str, out: &Path, edit: impl Fn(String) -> String) {
    let bytes = std::fs::read(dist().join(ssp)).unwrap();
    let new = rewrite_zip(&bytes, "SystemStructure.ssd", |d| {
        Some(edit(String::from_utf8(d).unwrap()).into_bytes())
    });
    std::fs::write(out, new).unwrap();
}

fn metrics_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap()
}

#[test]
fn the_ssds_values_stand_and_a_given_flag_overrides_them() {
    let s = Scratch::new("as-written");
    let ssp = s.join("hinf-kobe.ssp");
    // The controller as H-infinity, both structures on Kobe, in the SSD only.
    edited("benchmark.ssp", &ssp, |t| {
        let t = t.replace(
            "<ssv:Parameter name=\"mode\">\n                    <ssv:Integer value=\"2\"/>",
            "<ssv:Parameter name=\"mode\">\n                    <ssv:Integer value=\"1\"/>",
        );
        assert!(
            t.contains("<ssv:Integer value=\"1\"/>"),
            "the mode was not edited"
        );
        t.replace(
            "<ssv:String value=\"el-centro\"/>",
            "<ssv:String value=\"kobe\"/>",
        )
    });
    let (a, b, c) = (s.join("a"), s.join("b"), s.join("c"));
    let dur = ["--quiet", "--duration", "6"];
    let ssp_s = ssp.to_str().unwrap();
    let run = |args: &[&str], out: &Path| {
        let mut v: Vec<&str> = vec!["run"];
        v.extend_from_slice(args);
        v.extend_from_slice(&dur);
        v.extend_from_slice(&["--out", out.to_str().unwrap()]);
        let o = marths(&v);
        assert!(o.status.success(), "{args:?}: {}", text(&o));
        o
    };
    let o = run(&["--system", ssp_s], &a);
    // The header line after the record's summary.
    let header = |o: &Output| {
        text(o)
            .lines()
            .find(|l| l.contains(" on "))
            .unwrap_or("")
            .to_string()
    };
    assert!(text(&o).starts_with("record kobe: 50.94 s"), "{}", text(&o));
    assert!(
        header(&o).starts_with("H-infinity on kobe (x 0.4)"),
        "{}",
        text(&o)
    );
    run(&["--controller", "hinf", "--record", "kobe"], &b);
    assert_eq!(
        std::fs::read(a.join("results.csv")).unwrap(),
        std::fs::read(b.join("results.csv")).unwrap(),
        "the edited SSD must run exactly as --controller hinf --record kobe"
    );
    let m = metrics_json(&a);
    assert_eq!(m["controller"], "H-infinity");
    assert_eq!(m["record"], "kobe");
    assert_eq!(m["parameters"]["controller.mode"], 1);
    assert_eq!(m["parameters"]["ref.ground_motion"], "kobe");
    // A flag the user gives overrides the SSD.
    let o = run(&["--system", ssp_s, "--controller", "rchp"], &c);
    assert!(header(&o).starts_with("RCHP on kobe"), "{}", text(&o));
    assert_eq!(metrics_json(&c)["parameters"]["controller.mode"], 2);
}

#[test]
fn a_bad_ssd_value_is_refused_with_file_element_offset_and_parameter() {
    let s = Scratch::new("bad-ssd");
    for (bad, what) in [
        ("nan", "is not a finite number"),
        ("-3", "ground_motion_scale"),
        ("abc", "abc"),
    ] {
        let ssp = s.join("bad.ssp");
        edited("benchmark.ssp", &ssp, |t| {
            t.replacen(
                "<ssv:Real value=\"0.4\"/>",
                &format!("<ssv:Real value=\"{bad}\"/>"),
                1,
            )
        });
        let out = s.join("out");
        let o = run_system(&ssp, &out, &[]);
        let msg = text(&o);
        assert!(!o.status.success(), "{bad}: {msg}");
        for part in [
            "SystemStructure.ssd",
            "byte ",
            "<Component name=\"ns\">",
            "parameter 'ground_motion_scale'",
            what,
        ] {
            assert!(msg.contains(part), "{bad}: '{part}' not in: {msg}");
        }
        assert!(
            !out.join("results.csv").exists(),
            "{bad}: a refused run wrote results"
        );
    }
}

#[test]
fn a_system_of_ones_own_runs_and_says_which_criteria_it_skipped() {
    let s = Scratch::new("own-system");
    let ssp = s.join("renamed.ssp");
    // The tracking system with its instances renamed: no instance the criteria read.
    edited("tracking.ssp", &ssp, |t| {
        t.replace("\"target\"", "\"source\"")
            .replace("\"plant\"", "\"rig\"")
            .replace("\"controller\"", "\"ctl\"")
    });
    let out = s.join("out");
    let o = run_system(&ssp, &out, &["--duration", "3"]);
    let msg = text(&o);
    assert!(o.status.success(), "{msg}");
    assert!(msg.contains("J1-J10 skipped"), "{msg}");
    assert!(msg.contains("realizability skipped"), "{msg}");
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in ["rig.x_meas_1", "ctl.u_1", "source.x_target_1"] {
        assert!(header.split(',').any(|h| h == col), "{col} not in {header}");
    }
    assert_eq!(csv.lines().count(), 1 + 3073);
    let m = metrics_json(&out);
    assert!(m["metrics"].is_null());
    // It ran the SSD's own record and the controller it names.
    assert_eq!(m["parameters"]["ctl.mode"], 2);
}

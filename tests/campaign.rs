//! `marths campaign` end to end on `studies/smoke.toml` (48 short trials, half of which fail on
//! an out-of-range grid value): the whole study, two local shards and a killed-and-resumed run
//! merge to the same bytes; a rerun adds nothing; merge refuses other studies, missing and
//! duplicate trials; the reference structure run once per record gives the same bits as in every
//! trial. Needs the packaged FMUs (`dist/`, `MARTHS_DIST` overrides).

mod common;

use common::{dist, repo, scratch};
use marths::engine::run::RecordingCache;
use marths::ops::campaign::runner::{load_benchmark, run_trial};
use marths::ops::campaign::shard::{Status, TrialLine};
use marths::ops::campaign::study::Study;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_marths");

fn smoke() -> PathBuf {
    repo().join("studies/smoke.toml")
}

fn marths(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("marths runs")
}

fn ok(args: &[&str]) -> Output {
    let out = marths(args);
    assert!(
        out.status.success(),
        "marths {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn failing(args: &[&str]) -> String {
    let out = marths(args);
    assert!(!out.status.success(), "marths {args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn run(study: &Path, dir: &Path, extra: &[&str]) -> Output {
    let (s, d, dist) = (study.to_str().unwrap(), dir.to_str().unwrap(), dist());
    let mut args = vec![
        "campaign",
        s,
        "--out",
        d,
        "--quiet",
        "--dist",
        dist.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

fn merge(dirs: &[&Path], out: &Path) {
    let mut args = vec!["campaign", "merge"];
    args.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    args.extend(["--out", out.to_str().unwrap()]);
    ok(&args);
}

/// Every file under `dir` (relative name -> bytes).
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            out.insert(
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            );
        }
    }
    out
}

fn assert_same_folders(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    assert_eq!(
        fa.keys().collect::<Vec<_>>(),
        fb.keys().collect::<Vec<_>>(),
        "{} and {} hold different files",
        a.display(),
        b.display()
    );
    for (name, bytes) in &fa {
        assert!(
            bytes == &fb[name],
            "{name} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

fn lines(path: &Path) -> Vec<TrialLine> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The whole smoke study, run once for all tests: (campaign folder, merged folder).
fn whole() -> &'static (PathBuf, PathBuf) {
    static WHOLE: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    WHOLE.get_or_init(|| {
        let root = scratch("whole");
        let (dir, merged) = (root.join("run"), root.join("merged"));
        run(&smoke(), &dir, &["--threads", "2"]);
        merge(&[&dir], &merged);
        (dir, merged)
    })
}

#[test]
fn whole_and_two_local_shards_merge_to_the_same_bytes_and_a_rerun_adds_nothing() {
    let (dir, merged) = whole();
    // The whole run: 48 trials, the 24 with gamma_factor = 0.95 failed with the FMU's reason.
    let t = lines(&dir.join("trials.jsonl"));
    assert_eq!(t.len(), 48);
    let failed: Vec<&TrialLine> = t.iter().filter(|t| t.status == Status::Failed).collect();
    assert_eq!(failed.len(), 24);
    for f in &failed {
        assert!(f.key.contains("gamma_factor=0.95"), "{}", f.key);
        assert!(f.error.as_deref().unwrap().contains("must be > 1"), "{f:?}");
        assert!(f.metrics.is_none());
    }
    assert!(t.iter().all(|t| t.wall_s > 0.0 && t.study == "smoke"));
    // Two shards, run at the same time into one folder.
    let root = scratch("two-shards");
    let shards = root.join("run");
    let (s, d, dist) = (smoke(), shards.clone(), dist());
    let spawn = |k: &str| {
        Command::new(BIN)
            .args([
                "campaign",
                s.to_str().unwrap(),
                "--out",
                d.to_str().unwrap(),
            ])
            .args(["--shard", k, "--threads", "1", "--quiet", "--dist"])
            .arg(&dist)
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    let (mut a, mut b) = (spawn("0/2"), spawn("1/2"));
    assert!(a.wait().unwrap().success() && b.wait().unwrap().success());
    assert_eq!(lines(&shards.join("trials.0-of-2.jsonl")).len(), 24);
    merge(&[&shards], &root.join("merged"));
    assert_same_folders(merged, &root.join("merged"));
    // A rerun into the finished folder runs nothing and leaves the file as it was.
    let before = std::fs::read(dir.join("trials.jsonl")).unwrap();
    let out = run(&smoke(), dir, &[]);
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(msg.contains("48 already done, 0 run now"), "{msg}");
    assert_eq!(std::fs::read(dir.join("trials.jsonl")).unwrap(), before);
}

#[test]
fn the_merged_summary_is_the_statistics_of_the_trials() {
    let (_, merged) = whole();
    // Recompute one group's mean and SD from trials.csv, independently of the merge code.
    let trials = std::fs::read_to_string(merged.join("trials.csv")).unwrap();
    let mut rows = trials.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (j8, key) = (col("J8_x2"), col("key"));
    let v: Vec<f64> = rows
        .filter(|r| {
            r.split(',')
                .nth(key)
                .unwrap()
                .starts_with("lab/kobe/LQG/controller.gamma_factor=1.1/")
        })
        .map(|r| r.split(',').nth(j8).unwrap().parse().unwrap())
        .collect();
    assert_eq!(v.len(), 3);
    let mean = v.iter().sum::<f64>() / 3.0;
    let sd = (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / 2.0).sqrt();
    let summary = std::fs::read_to_string(merged.join("summary.csv")).unwrap();
    // 16 groups x (24 criteria + the 4 realizability figures: peak V, command RMS above 100 Hz)
    assert_eq!(summary.lines().count(), 1 + 16 * (24 + 4));
    let row: Vec<&str> = summary
        .lines()
        .find(|l| l.starts_with("lab,kobe,LQG,1.1,J8_x2,"))
        .unwrap()
        .split(',')
        .collect();
    let (n, m, s): (usize, f64, f64) = (
        row[5].parse().unwrap(),
        row[6].parse().unwrap(),
        row[7].parse().unwrap(),
    );
    assert_eq!(n, 3);
    assert!((m - mean).abs() < 1e-12 * mean, "{m} vs {mean}");
    assert!((s - sd).abs() < 1e-9 * sd, "{s} vs {sd}");
    // A group whose trials all failed has n = 0 and no statistics.
    assert!(summary.contains("lab,kobe,LQG,0.95,J8_x2,0,NaN,NaN,NaN,NaN,NaN"));
    let report = std::fs::read_to_string(merged.join("report.md")).unwrap();
    assert!(report.contains("24 trials ran, 24 failed."), "{report}");
    for f in files(merged).keys().filter(|f| f.ends_with(".png")) {
        assert!(
            report.contains(&format!("({f})")),
            "{f} is not in the report"
        );
    }
    assert_eq!(
        files(merged).keys().filter(|f| f.ends_with(".png")).count(),
        8
    );
}

#[test]
fn a_killed_run_resumes_from_its_file_and_merges_to_the_same_bytes() {
    let (_, merged) = whole();
    let root = scratch("killed");
    let dir = root.join("run");
    let file = dir.join("trials.jsonl");
    let mut child = Command::new(BIN)
        .args(["campaign", smoke().to_str().unwrap(), "--out"])
        .arg(&dir)
        .args(["--threads", "1", "--quiet", "--dist"])
        .arg(dist())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    loop {
        let n = std::fs::read_to_string(&file).map_or(0, |t| t.lines().count());
        if n >= 6 {
            break;
        }
        assert!(started.elapsed() < Duration::from_secs(120), "no progress");
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it was killed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let kept = lines(&file).len();
    assert!((6..48).contains(&kept), "{kept} trials");
    // As if it had been killed in the middle of a line: half of a line, no line break.
    let text = std::fs::read_to_string(&file).unwrap();
    let first = text.lines().next().unwrap();
    std::fs::write(&file, format!("{text}{}", &first[..first.len() / 2])).unwrap();
    let out = run(&smoke(), &dir, &["--threads", "2"]);
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(msg.contains("dropped a torn last line"), "{msg}");
    assert!(msg.contains(&format!("{kept} already done")), "{msg}");
    let all = lines(&file);
    assert_eq!(all.len(), 48);
    let mut ids: Vec<usize> = all.iter().map(|t| t.id).collect();
    ids.sort();
    assert_eq!(ids, (0..48).collect::<Vec<_>>());
    merge(&[&dir], &root.join("merged"));
    assert_same_folders(merged, &root.join("merged"));
}

#[test]
fn merge_refuses_other_studies_missing_and_duplicate_trials() {
    let (dir, _) = whole();
    let root = scratch("refusals");
    let out = root.join("merged");
    let (d, o) = (dir.to_str().unwrap(), out.to_str().unwrap());
    // The same folder twice: every trial twice.
    let e = failing(&["campaign", "merge", d, d, "--out", o]);
    assert!(e.contains("48 appear more than once (IDs 0-47"), "{e}");
    // One shard of two: the other's IDs are missing.
    let half = root.join("half");
    run(&smoke(), &half, &["--shard", "1/2", "--threads", "2"]);
    let e = failing(&["campaign", "merge", half.to_str().unwrap(), "--out", o]);
    assert!(
        e.contains("24 are missing (IDs 0, 2, 4,") && e.contains("the first is lab/el-centro/RCHP"),
        "{e}"
    );
    // Another study (one more plant): its own hash, refused in merge and in a shared folder.
    let other = root.join("other.toml");
    let text = std::fs::read_to_string(smoke())
        .unwrap()
        .replace("count = 3", "count = 4");
    std::fs::write(&other, text).unwrap();
    let other_dir = root.join("other");
    run(&other, &other_dir, &["--shard", "0/64"]);
    let e = failing(&[
        "campaign",
        "merge",
        d,
        other_dir.to_str().unwrap(),
        "--out",
        o,
    ]);
    assert!(e.contains("refusing to merge different studies"), "{e}");
    let e = failing(&[
        "campaign",
        other.to_str().unwrap(),
        "--out",
        d,
        "--dist",
        dist().to_str().unwrap(),
    ]);
    assert!(e.contains("a campaign folder holds one study"), "{e}");
    assert!(!out.exists());
}

#[test]
fn bad_study_files_and_arguments_fail_with_what_and_where() {
    let root = scratch("bad");
    let bad = root.join("bad.toml");
    let text = std::fs::read_to_string(smoke()).unwrap();
    let o = root.join("out");
    let o = o.to_str().unwrap();
    let dist = dist();
    let dist = dist.to_str().unwrap();
    for (from, to, needle) in [
        ("\"kobe\"", "\"kobe-1995\"", "records: 'kobe-1995'"),
        ("scale = 0.4", "scale = -1", "scale = -1"),
        (
            "controller.gamma_factor",
            "controller.gama",
            "has no parameter 'gama'",
        ),
        ("[plants]", "[plans]", "unknown field `plans`"),
    ] {
        std::fs::write(&bad, text.replace(from, to)).unwrap();
        let e = failing(&[
            "campaign",
            bad.to_str().unwrap(),
            "--out",
            o,
            "--dist",
            dist,
        ]);
        assert!(e.contains(needle), "{needle}: {e}");
    }
    let e = failing(&[
        "campaign",
        smoke().to_str().unwrap(),
        "--out",
        o,
        "--shard",
        "4/4",
    ]);
    assert!(e.contains("expected K/N with 0 <= K < N"), "{e}");
    let e = failing(&["campaign", "merge", root.to_str().unwrap(), "--out", o]);
    assert!(e.contains("is not a campaign folder"), "{e}");
}

#[test]
fn the_reference_run_once_per_record_changes_no_bit() {
    let (dir, _) = whole();
    let study = Study::load(&smoke()).unwrap();
    let (desc, source) = load_benchmark(&dist()).unwrap();
    let cache = RecordingCache::default();
    let written: BTreeMap<usize, TrialLine> = lines(&dir.join("trials.jsonl"))
        .into_iter()
        .map(|t| (t.id, t))
        .collect();
    // Lab and 4-substep Jacobi trials, both records and controllers.
    for id in [0, 7, 12, 18, 25, 31, 37, 44] {
        let trial = study.trial(id);
        let once = run_trial(&study, &trial, &desc, &source, Some(&cache)).unwrap();
        let every = run_trial(&study, &trial, &desc, &source, None).unwrap();
        let read_back = &written[&id];
        for ((k, a), (_, b)) in once.named().iter().zip(every.named()) {
            assert_eq!(a.to_bits(), b.to_bits(), "trial {id} {k}: {a} vs {b}");
            assert_eq!(
                read_back.metric(k).to_bits(),
                a.to_bits(),
                "trial {id} {k}: the line holds {} for {a}",
                read_back.metric(k)
            );
        }
    }
    // One reference run per record and coupling algorithm (the grid, the sub-steps of controller
    // and plant, and the plants do not change it): 2 records x Gauss-Seidel and Jacobi.
    assert_eq!(cache.runs_made(), 4);
}

#[test]
fn the_reference_cache_also_holds_in_the_paper_configuration() {
    // 16 controller and plant steps per macro step, the structures at 1024 Hz: a 10 s slice.
    let text = r#"
name = "paper-slice"
records = ["morgan-hill"]
duration_s = 10.0
controllers = ["rchp"]
[[configs]]
name = "paper"
substeps = 16
[plants]
count = 1
first_seed = 3
"#;
    let study = Study::parse(text, "paper-slice", Path::new(".")).unwrap();
    let (desc, source) = load_benchmark(&dist()).unwrap();
    let cache = RecordingCache::default();
    let trial = study.trial(0);
    let once = run_trial(&study, &trial, &desc, &source, Some(&cache)).unwrap();
    let every = run_trial(&study, &trial, &desc, &source, None).unwrap();
    assert_eq!(
        format!("{:?}", once.named()),
        format!("{:?}", every.named())
    );
    assert!(once.named().iter().all(|(_, v)| v.is_finite()));
}

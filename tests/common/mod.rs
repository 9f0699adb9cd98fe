//! What the integration tests of the `marths` package (tests/*.rs) share: the packaged FMUs in
//! `dist/`, a scratch folder per test, the benchmark's FMUs served from `dist/` as the resources
//! of the shipped systems, the benchmark run through the library, and the rewriting of zip
//! archives (FMUs, SSPs) for the tests of broken input.

// Each test binary (tests/*.rs) compiles this module and uses a part of it.
#![allow(dead_code)]

use std::io::{Read, Write};
use std::ops::Deref;
use std::path::{Path, PathBuf};

use marths::benchmark::run::{RunSpec, benchmark_description, system_options};
use marths::engine::run::{Recording, run_system};
use marths::engine::ssp::FmuSource;

/// The repository (the package's folder).
pub(crate) fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The packaged FMUs and systems: `dist/` of the repository, or `MARTHS_DIST`.
pub(crate) fn dist() -> PathBuf {
    let d = std::env::var_os("MARTHS_DIST")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("dist"));
    let expected = [
        "marths_plant.fmu",
        "marths_controller.fmu",
        "marths_structure.fmu",
        "benchmark.ssp",
    ];
    let missing: Vec<&str> = expected
        .into_iter()
        .filter(|f| !d.join(f).exists())
        .collect();
    assert!(
        missing.is_empty(),
        "{} has no {missing:?}: run `cargo build --release --workspace && target/release/marths package` first",
        d.display()
    );
    d
}

/// A fresh (emptied) folder `<test binary>-<name>` for one test, in the target's folder for
/// test files.
pub(crate) fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("{}-{name}", env!("CARGO_CRATE_NAME")));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A [`scratch`] folder that is removed when the test that made it passes (and kept, to be looked
/// at, when it fails).
pub(crate) struct Scratch(PathBuf);

impl Scratch {
    pub(crate) fn new(name: &str) -> Scratch {
        Scratch(scratch(name))
    }
}

impl Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// The shipped systems name their FMUs `resources/<id>.fmu`: serve them from `dist/` through a
/// folder (one per test process) whose `resources` is a link to it.
pub(crate) fn source() -> FmuSource {
    let dir = std::env::temp_dir().join(format!("marths-test-src-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let link = dir.join("resources");
    if !link.exists() {
        let _ = std::os::unix::fs::symlink(dist(), &link);
    }
    FmuSource::Folder(dir)
}

/// `points` communication points of the benchmark system that `spec` describes, from the FMUs in
/// `dist/`.
pub(crate) fn run_benchmark(spec: &RunSpec, points: usize) -> Recording {
    let desc = benchmark_description(spec, false);
    run_system(&desc, &source(), &system_options(spec), points, |_| {}).expect("the run")
}

/// The entries of a zip archive: (name, bytes), in order.
pub(crate) fn read_zip(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut z = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
    (0..z.len())
        .map(|i| {
            let mut f = z.by_index(i).unwrap();
            let mut data = Vec::new();
            f.read_to_end(&mut data).unwrap();
            (f.name().unwrap().to_string(), data)
        })
        .collect()
}

/// A zip archive of `entries` (name, bytes).
pub(crate) fn write_zip(entries: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut out = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    for (name, data) in entries {
        out.start_file(name.as_str(), zip::write::SimpleFileOptions::default())
            .unwrap();
        out.write_all(data).unwrap();
    }
    out.finish().unwrap().into_inner()
}

/// Rewrites one entry of a zip archive (drops it when `replace` returns None).
pub(crate) fn rewrite_zip(
    bytes: &[u8],
    entry: &str,
    replace: impl Fn(Vec<u8>) -> Option<Vec<u8>>,
) -> Vec<u8> {
    let entries: Vec<(String, Vec<u8>)> = read_zip(bytes)
        .into_iter()
        .filter_map(|(n, d)| {
            if n == entry {
                replace(d).map(|d| (n, d))
            } else {
                Some((n, d))
            }
        })
        .collect();
    write_zip(&entries)
}

//! Packaging of the three FMUs (`marths package`): model description generated from each model's
//! variable table, every binary there is of the model (`binaries/linux64/<modelIdentifier>.so`,
//! and `binaries/win64/<modelIdentifier>.dll` when scripts/win64/build.sh has built it), resources
//! and a documentation page; then the two systems as SSP archives and as fmu-manipulation-toolbox
//! container descriptions (`<system>-container.json`).

use anyhow::{Context, Result, bail};
use marths_fmi2::{Causality, Model, Type, Variable};
use std::io::Write;
use std::path::{Path, PathBuf};
use zip::write::SimpleFileOptions;

/// The project's three FMUs.
pub const FMUS: [&str; 3] = ["marths_controller", "marths_plant", "marths_structure"];

/// The generated model description of one of [`FMUS`].
pub fn model_description(model_identifier: &str) -> Result<String> {
    Ok(match model_identifier {
        "marths_controller" => {
            marths_fmi2::model_description::<marths_controller_model::fmu::ControllerFmu>()?
        }
        "marths_plant" => marths_fmi2::model_description::<marths_plant_model::fmu::PlantFmu>()?,
        "marths_structure" => {
            marths_fmi2::model_description::<marths_structure_model::fmu::StructureFmu>()?
        }
        other => bail!("unknown FMU '{other}' (known: {FMUS:?})"),
    })
}

/// The variables of one of [`FMUS`].
fn variables(model_identifier: &str) -> &'static [Variable] {
    match model_identifier {
        "marths_controller" => marths_controller_model::fmu::ControllerFmu::table().variables(),
        "marths_plant" => marths_plant_model::fmu::PlantFmu::table().variables(),
        _ => marths_structure_model::fmu::StructureFmu::table().variables(),
    }
}

/// `documentation/index.html` of one of [`FMUS`]; `platforms` are those of its `binaries/`.
fn documentation(model_identifier: &str, platforms: &[&str]) -> String {
    match model_identifier {
        "marths_controller" => {
            marths_fmi2::documentation::<marths_controller_model::fmu::ControllerFmu>(platforms)
        }
        "marths_plant" => {
            marths_fmi2::documentation::<marths_plant_model::fmu::PlantFmu>(platforms)
        }
        _ => marths_fmi2::documentation::<marths_structure_model::fmu::StructureFmu>(platforms),
    }
}

/// Resources shipped in an FMU: (path inside `resources/`, contents).
pub(crate) fn resources(model_identifier: &str, repo: &Path) -> Result<Vec<(String, Vec<u8>)>> {
    let mut out = Vec::new();
    if model_identifier == "marths_structure" {
        for name in marths_benchmark::BUILTIN_RECORDS {
            let file = marths_benchmark::ground_motion::builtin_file_name(name).expect("builtin");
            let path = repo.join("data/ground_motions").join(file);
            out.push((
                format!("ground_motions/{file}"),
                std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?,
            ));
        }
        let src = repo.join("data/SOURCES.md");
        out.push((
            "SOURCES.md".into(),
            std::fs::read(&src).with_context(|| format!("reading {}", src.display()))?,
        ));
    }
    Ok(out)
}

/// Where the FMU binaries are: the linux64 shared libraries (`lib<id>.so`, required) and the
/// win64 DLLs (`<id>.dll`; `None` packages linux64 only).
#[derive(Debug, Clone)]
pub struct BinaryDirs {
    /// Folder of the linux64 shared libraries `lib<id>.so` (cargo's `target/release`).
    pub linux64: PathBuf,
    /// Folder of the win64 DLLs `<id>.dll`: all three must be there, none older than its linux64
    /// library, or none at all (then linux64 only); `None` packages linux64 only.
    pub win64: Option<PathBuf>,
}

/// One binary of an FMU: its platform (an FMI 2.0 `binaries/` folder name) and its bytes.
pub(crate) struct Binary {
    pub(crate) platform: &'static str,
    /// `binaries/<platform>/<id>.<so|dll>` in the FMU.
    entry: String,
    bytes: Vec<u8>,
}

/// Reads every binary of `model_identifier` that `dirs` has. linux64 must be there. win64 is
/// optional as a whole: a folder with the DLLs of some FMUs but not all, or with a DLL older
/// than the linux64 library of the same FMU (built from an older source), is an error, so that
/// an FMU never ships binaries of two different sources.
fn binaries(model_identifier: &str, dirs: &BinaryDirs) -> Result<Vec<Binary>> {
    binaries_of_set(model_identifier, &FMUS, dirs)
}

/// [`binaries`] of one FMU of `set`, the FMUs whose win64 DLLs are built together.
pub(crate) fn binaries_of_set(
    model_identifier: &str,
    set: &[&str],
    dirs: &BinaryDirs,
) -> Result<Vec<Binary>> {
    let so = dirs.linux64.join(format!("lib{model_identifier}.so"));
    let linux64 = std::fs::read(&so).with_context(|| {
        format!(
            "reading {} (build it first: cargo build --release --workspace)",
            so.display()
        )
    })?;
    let mut out = vec![Binary {
        platform: "linux64",
        entry: format!("binaries/linux64/{model_identifier}.so"),
        bytes: linux64,
    }];
    let Some(win64_dir) = &dirs.win64 else {
        return Ok(out);
    };
    let dll_of = |id: &str| win64_dir.join(format!("{id}.dll"));
    let (present, missing): (Vec<PathBuf>, Vec<PathBuf>) =
        set.iter().map(|id| dll_of(id)).partition(|p| p.exists());
    if present.is_empty() {
        return Ok(out);
    }
    if !missing.is_empty() {
        let list = |ps: &[PathBuf]| {
            ps.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        bail!(
            "{} exist(s) but {} not: build all the win64 DLLs with `bash scripts/win64/build.sh` (or pass --no-win64)",
            list(&present),
            list(&missing)
        );
    }
    let dll = dll_of(model_identifier);
    let modified = |p: &Path| {
        std::fs::metadata(p)
            .and_then(|m| m.modified())
            .with_context(|| format!("reading the modification time of {}", p.display()))
    };
    if modified(&dll)? < modified(&so)? {
        bail!(
            "{} is older than {}: it was built from an older source. Rebuild the win64 DLLs \
             with `bash scripts/win64/build.sh`, or pass --no-win64 to package linux64 only",
            dll.display(),
            so.display()
        );
    }
    out.push(Binary {
        platform: "win64",
        entry: format!("binaries/win64/{model_identifier}.dll"),
        bytes: std::fs::read(&dll).with_context(|| format!("reading {}", dll.display()))?,
    });
    Ok(out)
}

/// Writes `<out>/<id>.fmu` with every binary of the model that `dirs` has; returns its path and
/// the platforms it has binaries for.
pub fn package_fmu(
    model_identifier: &str,
    dirs: &BinaryDirs,
    repo: &Path,
    out: &Path,
) -> Result<(PathBuf, Vec<&'static str>)> {
    let binaries = binaries(model_identifier, dirs)?;
    let platforms: Vec<&'static str> = binaries.iter().map(|b| b.platform).collect();
    let path = out.join(format!("{model_identifier}.fmu"));
    let contents = FmuContents {
        model_description: model_description(model_identifier)?,
        documentation: documentation(model_identifier, &platforms),
        resources: resources(model_identifier, repo)?,
    };
    write_fmu(&path, &contents, &binaries, repo)?;
    Ok((path, platforms))
}

/// What an FMU archive holds besides its binaries.
pub(crate) struct FmuContents {
    /// `modelDescription.xml`.
    pub model_description: String,
    /// `documentation/index.html`.
    pub documentation: String,
    /// Files under `resources/`: (path inside it, contents).
    pub resources: Vec<(String, Vec<u8>)>,
}

/// Writes the FMU archive `path` (through a temporary file beside it, renamed at the end): the
/// model description, the binaries, the documentation with the benchmark data's licence, and the
/// resources.
pub(crate) fn write_fmu(
    path: &Path,
    contents: &FmuContents,
    binaries: &[Binary],
    repo: &Path,
) -> Result<()> {
    let out = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let tmp = out.join(format!(".{name}.partial"));
    {
        let file =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut zip = zip::ZipWriter::new(file);
        let opts = SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .unix_permissions(0o644);
        let mut add = |name: &str, bytes: &[u8], mode: u32| -> Result<()> {
            zip.start_file(name, opts.unix_permissions(mode))?;
            zip.write_all(bytes)?;
            Ok(())
        };
        add(
            "modelDescription.xml",
            contents.model_description.as_bytes(),
            0o644,
        )?;
        for binary in binaries {
            add(&binary.entry, &binary.bytes, 0o755)?;
        }
        add(
            "documentation/index.html",
            contents.documentation.as_bytes(),
            0o644,
        )?;
        // Every FMU embeds data derived from the benchmark's MIT-licensed files (data/LICENSE).
        let licence = repo.join("data/LICENSE");
        let licence =
            std::fs::read(&licence).with_context(|| format!("reading {}", licence.display()))?;
        add("documentation/licenses/benchmark-data.txt", &licence, 0o644)?;
        for (name, bytes) in &contents.resources {
            add(&format!("resources/{name}"), bytes, 0o644)?;
        }
        zip.finish()?;
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// Writes the generated model descriptions into `dir` (the checked-in `modelDescription/`).
pub fn write_model_descriptions(dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    FMUS.iter()
        .map(|id| {
            let p = dir.join(format!("{id}.xml"));
            std::fs::write(&p, model_description(id)?)
                .with_context(|| format!("writing {}", p.display()))?;
            Ok(p)
        })
        .collect()
}

/// The Real outputs of one of [`FMUS`] by its file name (`marths_plant.fmu`), with the inputs each
/// depends on directly.
/// Writes the benchmark and tracking systems into `out`, each as an `.ssp` archive (with the FMUs
/// of `out`) and as an fmu-manipulation-toolbox container description (docs/third-party.md).
/// Returns the files written, in order.
pub fn write_systems(out: &Path) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for (name, sys) in [
        (
            "benchmark",
            crate::benchmark::systems::benchmark_system("el-centro"),
        ),
        (
            "tracking",
            crate::benchmark::systems::tracking_system("kobe"),
        ),
    ] {
        let p = out.join(format!("{name}.ssp"));
        crate::engine::ssp::write_ssp(&sys, out, &p)?;
        written.push(p);
        let container = format!("{name}-container");
        let p = out.join(format!("{container}.json"));
        let json =
            crate::engine::ssp::container_json(&sys, &format!("{container}.fmu"), &fmu_ports)?;
        std::fs::write(&p, json).with_context(|| format!("writing {}", p.display()))?;
        written.push(p);
    }
    Ok(written)
}

fn fmu_ports(file: &str) -> Result<crate::engine::ssp::FmuPorts> {
    let Some(id) = file.strip_suffix(".fmu").filter(|id| FMUS.contains(id)) else {
        bail!("'{file}' is not one of this project's FMUs ({FMUS:?})");
    };
    let real_outputs = variables(id)
        .iter()
        .filter(|v| v.causality == Causality::Output && matches!(v.ty, Type::Real { .. }))
        .map(|v| {
            let deps = v.depends_on.iter().map(|d| d.to_string()).collect();
            (v.name.to_string(), deps)
        })
        .collect();
    Ok(crate::engine::ssp::FmuPorts { real_outputs })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, SystemTime};

    /// A fresh folder with `lib<id>.so` for every FMU, written at `t0`.
    fn libs(name: &str, t0: SystemTime) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("marths-package-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("win64")).unwrap();
        for id in FMUS {
            write(&dir.join(format!("lib{id}.so")), b"so", t0);
        }
        dir
    }

    fn write(path: &Path, bytes: &[u8], modified: SystemTime) {
        std::fs::write(path, bytes).unwrap();
        std::fs::File::options()
            .write(true)
            .open(path)
            .unwrap()
            .set_modified(modified)
            .unwrap();
    }

    fn platforms(dir: &Path, win64: Option<PathBuf>) -> Result<Vec<&'static str>> {
        let dirs = BinaryDirs {
            linux64: dir.to_path_buf(),
            win64,
        };
        Ok(binaries("marths_plant", &dirs)?
            .iter()
            .map(|b| b.platform)
            .collect())
    }

    #[test]
    fn every_platform_present_is_packaged() {
        let t0 = SystemTime::now() - Duration::from_secs(100);
        let dir = libs("all", t0);
        let win64 = dir.join("win64");
        assert_eq!(platforms(&dir, Some(win64.clone())).unwrap(), ["linux64"]);
        for id in FMUS {
            write(
                &win64.join(format!("{id}.dll")),
                b"MZ",
                t0 + Duration::from_secs(10),
            );
        }
        assert_eq!(
            platforms(&dir, Some(win64.clone())).unwrap(),
            ["linux64", "win64"]
        );
        let dirs = BinaryDirs {
            linux64: dir.clone(),
            win64: Some(win64),
        };
        let dll = binaries("marths_plant", &dirs).unwrap().remove(1);
        assert_eq!(
            (dll.entry.as_str(), dll.bytes.as_slice()),
            ("binaries/win64/marths_plant.dll", &b"MZ"[..])
        );
        assert_eq!(platforms(&dir, None).unwrap(), ["linux64"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_partial_or_stale_set_of_dlls_is_refused() {
        let t0 = SystemTime::now() - Duration::from_secs(100);
        let dir = libs("partial", t0);
        let win64 = dir.join("win64");
        write(&win64.join("marths_controller.dll"), b"MZ", t0);
        let e = platforms(&dir, Some(win64.clone()))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("marths_controller.dll exist(s)") && e.contains("marths_structure.dll"),
            "{e}"
        );
        for id in FMUS {
            write(
                &win64.join(format!("{id}.dll")),
                b"MZ",
                t0 - Duration::from_secs(1),
            );
        }
        let e = platforms(&dir, Some(win64)).unwrap_err().to_string();
        assert!(e.contains("marths_plant.dll is older than"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

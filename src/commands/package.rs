//! Packaging of the three FMUs (`marths package`): model description generated from each model's
//! variable table, the cdylib as `binaries/linux64/<modelIdentifier>.so`, resources and a
//! documentation page; then the two systems as SSP archives and as fmu-manipulation-toolbox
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

/// `documentation/index.html` of one of [`FMUS`].
fn documentation(model_identifier: &str) -> String {
    match model_identifier {
        "marths_controller" => {
            marths_fmi2::documentation::<marths_controller_model::fmu::ControllerFmu>()
        }
        "marths_plant" => marths_fmi2::documentation::<marths_plant_model::fmu::PlantFmu>(),
        _ => marths_fmi2::documentation::<marths_structure_model::fmu::StructureFmu>(),
    }
}

/// Resources shipped in an FMU: (path inside `resources/`, contents).
fn resources(model_identifier: &str, repo: &Path) -> Result<Vec<(String, Vec<u8>)>> {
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

/// Writes `<out>/<id>.fmu` from the shared library `<lib_dir>/lib<id>.so`.
pub fn package_fmu(
    model_identifier: &str,
    lib_dir: &Path,
    repo: &Path,
    out: &Path,
) -> Result<PathBuf> {
    let so = lib_dir.join(format!("lib{model_identifier}.so"));
    let binary = std::fs::read(&so).with_context(|| {
        format!(
            "reading {} (build it first: cargo build --release --workspace)",
            so.display()
        )
    })?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let path = out.join(format!("{model_identifier}.fmu"));
    let tmp = out.join(format!(".{model_identifier}.fmu.partial"));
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
            model_description(model_identifier)?.as_bytes(),
            0o644,
        )?;
        add(
            &format!("binaries/linux64/{model_identifier}.so"),
            &binary,
            0o755,
        )?;
        add(
            "documentation/index.html",
            documentation(model_identifier).as_bytes(),
            0o644,
        )?;
        for (name, bytes) in resources(model_identifier, repo)? {
            add(&format!("resources/{name}"), &bytes, 0o644)?;
        }
        zip.finish()?;
    }
    std::fs::rename(&tmp, &path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(path)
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

// ---- the command ----

#[derive(clap::Args)]
pub struct PackageArgs {
    /// Folder of the built shared libraries (lib<modelIdentifier>.so).
    #[arg(long, default_value = "target/release")]
    lib_dir: PathBuf,
    /// Output folder for the .fmu files.
    #[arg(long, default_value = "dist")]
    out: PathBuf,
    /// Also write the generated model descriptions into this folder (the checked-in copies).
    #[arg(long, value_name = "DIR")]
    model_descriptions: Option<PathBuf>,
}

/// `marths package`.
pub fn main(args: PackageArgs) -> Result<()> {
    let repo = std::env::current_dir()?;
    for id in crate::commands::package::FMUS {
        let path = crate::commands::package::package_fmu(id, &args.lib_dir, &repo, &args.out)?;
        println!("{}", path.display());
    }
    for (name, sys) in [
        (
            "benchmark",
            crate::engine::ssp::benchmark_system("el-centro"),
        ),
        ("tracking", crate::engine::ssp::tracking_system("kobe")),
    ] {
        let p = args.out.join(format!("{name}.ssp"));
        crate::engine::ssp::write_ssp(&sys, &args.out, &p)?;
        println!("{}", p.display());
        // The same system for the fmu-manipulation-toolbox (docs/third-party.md).
        let container = format!("{name}-container");
        let p = args.out.join(format!("{container}.json"));
        let json =
            crate::engine::ssp::container_json(&sys, &format!("{container}.fmu"), &fmu_ports)?;
        std::fs::write(&p, json).with_context(|| format!("writing {}", p.display()))?;
        println!("{}", p.display());
    }
    if let Some(dir) = args.model_descriptions {
        for p in crate::commands::package::write_model_descriptions(&dir)? {
            println!("{}", p.display());
        }
    }
    Ok(())
}

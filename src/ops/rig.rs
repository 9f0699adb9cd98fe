//! RCHP for a rig of the user's own (`marths design --plant RIG.toml --out DIR`): the rig's
//! design, and its files: the controller, the virtual rig and the target player as FMUs (one
//! generic binary each, whose variable table is built from the rig file in its resources), the
//! tracking system that couples them, and the design as JSON. The report layer adds `report.md`
//! and the figures. Nothing is written unless every part succeeds.

use crate::engine::fmu::Value;
use crate::engine::ssp::{Component, Connection, SystemDescription};
use crate::ops::package::{BinaryDirs, FmuContents, binaries_of_set, write_fmu};
use anyhow::{Context, Result};
use marths_rig::{Rig, RigDesign};
use std::path::{Path, PathBuf};

/// The generic FMUs a rig's files are made of, whose win64 DLLs are built together.
pub const RIG_FMUS: [&str; 3] = [
    marths_controller_model::rig_fmu::IDENTIFIER,
    marths_plant_model::rig_plant::IDENTIFIER,
    marths_structure_model::rig_target::IDENTIFIER,
];

/// The record the tracking system's target plays when nothing else is asked for (the paper's
/// Table 1 is on Kobe).
pub const DEFAULT_SIGNAL: &str = "kobe";

/// A rig file read and designed for.
pub struct RigDesigned {
    /// The rig.
    pub rig: Rig,
    /// The rig file's text as shipped in the FMUs' resources: as given, with the weights the
    /// default rule chose written out ([`Rig::resolved_text`]).
    pub text: String,
    /// Its RCHP design.
    pub design: RigDesign,
}

/// Reads `path` and designs RCHP for it; `Err` names the file, the key and the reason.
pub fn design(path: &Path) -> Result<RigDesigned> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the rig file", path.display()))?;
    let rig = Rig::from_str(&text, path)?;
    let design = rig.design()?;
    // The FMUs ship the file with the default rule's weights written out, which must read back
    // as the very weights designed with.
    let text = rig.resolved_text(&text);
    let again = Rig::from_str(&text, path)?;
    anyhow::ensure!(
        again.spec == rig.spec,
        "{}: the design choices written out do not read back as designed",
        path.display()
    );
    Ok(RigDesigned { rig, text, design })
}

/// The files of a rig written into the output folder.
pub struct RigFiles {
    /// The FMUs, with the platforms each has binaries for.
    pub fmus: Vec<(PathBuf, Vec<&'static str>)>,
    /// The tracking system (`tracking.ssp`).
    pub system: PathBuf,
    /// The design as JSON (`design.json`).
    pub design_json: PathBuf,
}

/// The file names of the rig's FMUs: `<name>_controller.fmu`, `<name>_plant.fmu`,
/// `<name>_target.fmu`.
pub fn fmu_file_names(rig: &Rig) -> [String; 3] {
    ["controller", "plant", "target"].map(|k| format!("{}_{k}.fmu", rig.name))
}

/// The tracking system of `rig` (as the benchmark's `tracking.ssp`): the target player drives
/// the controller's targets, the controller commands the virtual rig, which measures back; at the
/// rig's (controller) sample time, from 0 to the end of [`DEFAULT_SIGNAL`].
pub fn tracking_system(rig: &Rig) -> SystemDescription {
    let [controller, plant, target] = fmu_file_names(rig);
    let component = |name: &str, file: &str, parameters: Vec<(String, Value)>| Component {
        name: name.into(),
        source: format!("resources/{file}"),
        connectors: Vec::new(),
        parameters,
        parameter_origins: Vec::new(),
    };
    let conn = |a: &str, o: String, b: &str, i: String| Connection {
        start_element: a.into(),
        start_connector: o,
        end_element: b.into(),
        end_connector: i,
    };
    let mut connections = Vec::new();
    for i in 1..=rig.actuators {
        connections.push(conn(
            "target",
            format!("x_target_{i}"),
            "controller",
            format!("x_target_{i}"),
        ));
        connections.push(conn(
            "plant",
            format!("x_meas_{i}"),
            "controller",
            format!("x_meas_{i}"),
        ));
        connections.push(conn(
            "controller",
            format!("u_{i}"),
            "plant",
            format!("u_{i}"),
        ));
    }
    let mode = crate::benchmark::systems::CONTROLLER_MODE.fmi_value();
    let mut sys = SystemDescription {
        name: format!("{}-tracking", rig.name),
        components: vec![
            component(
                "target",
                &target,
                vec![("signal".into(), Value::String(DEFAULT_SIGNAL.into()))],
            ),
            component(
                "controller",
                &controller,
                vec![("mode".into(), Value::Integer(mode))],
            ),
            component("plant", &plant, Vec::new()),
        ],
        connections,
        start_time: 0.0,
        stop_time: marths_benchmark::Record::builtin(DEFAULT_SIGNAL).map(|r| r.end_time_s()),
        step_size: Some(rig.sample_time),
    };
    crate::benchmark::systems::add_connectors(&mut sys);
    sys
}

/// Writes the rig's three FMUs (binaries from `dirs`), `tracking.ssp` and `design.json` into
/// `out`: first into a staging folder inside it, moved into place only when all are written, so
/// that a failure leaves `out` as it was.
pub fn write_files(
    d: &RigDesigned,
    dirs: &BinaryDirs,
    repo: &Path,
    out: &Path,
) -> Result<RigFiles> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let staging = out.join(".marths-design.partial");
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).with_context(|| format!("creating {}", staging.display()))?;
    let result = write_staged(d, dirs, repo, &staging);
    let staged = match result {
        Ok(staged) => staged,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    let moved = |p: &Path| -> Result<PathBuf> {
        let to = out.join(p.file_name().expect("a file name"));
        std::fs::rename(p, &to)
            .with_context(|| format!("moving {} to {}", p.display(), to.display()))?;
        Ok(to)
    };
    let mut fmus = Vec::new();
    for (p, platforms) in &staged.fmus {
        fmus.push((moved(p)?, platforms.clone()));
    }
    let files = RigFiles {
        fmus,
        system: moved(&staged.system)?,
        design_json: moved(&staged.design_json)?,
    };
    let _ = std::fs::remove_dir_all(&staging);
    Ok(files)
}

fn write_staged(d: &RigDesigned, dirs: &BinaryDirs, repo: &Path, dir: &Path) -> Result<RigFiles> {
    let rig = &d.rig;
    let names = fmu_file_names(rig);
    let rig_resource = (
        marths_controller_model::rig_fmu::RIG_FILE.to_string(),
        d.text.as_bytes().to_vec(),
    );
    let mut fmus = Vec::new();
    for (k, id) in RIG_FMUS.iter().enumerate() {
        let binaries = binaries_of_set(id, &RIG_FMUS, dirs)?;
        let platforms: Vec<&'static str> = binaries.iter().map(|b| b.platform).collect();
        let mut resources = vec![rig_resource.clone()];
        let (model_description, documentation) = match k {
            0 => {
                let t = marths_controller_model::rig_fmu::table(rig);
                (
                    marths_fmi2::model_description_of(&t)?,
                    marths_fmi2::documentation_of(&t, &platforms),
                )
            }
            1 => {
                let t = marths_plant_model::rig_plant::table(rig);
                (
                    marths_fmi2::model_description_of(&t)?,
                    marths_fmi2::documentation_of(&t, &platforms),
                )
            }
            _ => {
                let t = marths_structure_model::rig_target::table(rig);
                // The records the target plays, as the structure FMU ships them.
                resources.extend(crate::ops::package::resources("marths_structure", repo)?);
                (
                    marths_fmi2::model_description_of(&t)?,
                    marths_fmi2::documentation_of(&t, &platforms),
                )
            }
        };
        let path = dir.join(&names[k]);
        write_fmu(
            &path,
            &FmuContents {
                model_description,
                documentation,
                resources,
            },
            &binaries,
            repo,
        )?;
        fmus.push((path, platforms));
    }
    let system = dir.join("tracking.ssp");
    crate::engine::ssp::write_ssp(&tracking_system(rig), dir, &system)?;
    let design_json = dir.join("design.json");
    std::fs::write(
        &design_json,
        serde_json::to_string_pretty(&d.design.to_json(rig))?,
    )
    .with_context(|| format!("writing {}", design_json.display()))?;
    Ok(RigFiles {
        fmus,
        system,
        design_json,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example(name: &str) -> RigDesigned {
        design(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("data/rigs/{name}.toml")))
            .unwrap()
    }

    #[test]
    fn the_tracking_system_connects_every_actuator() {
        let d = example("three");
        let sys = tracking_system(&d.rig);
        assert_eq!(sys.connections.len(), 9);
        assert_eq!(sys.step_size, Some(d.rig.sample_time));
        for i in 1..=3 {
            for (from, out, to, input) in [
                (
                    "target",
                    format!("x_target_{i}"),
                    "controller",
                    format!("x_target_{i}"),
                ),
                (
                    "plant",
                    format!("x_meas_{i}"),
                    "controller",
                    format!("x_meas_{i}"),
                ),
                ("controller", format!("u_{i}"), "plant", format!("u_{i}")),
            ] {
                assert!(
                    sys.connections.iter().any(|c| c.start_element == from
                        && c.start_connector == out
                        && c.end_element == to
                        && c.end_connector == input),
                    "{from}.{out} -> {to}.{input}"
                );
            }
        }
        let back = SystemDescription::parse(&sys.to_xml().unwrap(), "test").unwrap();
        assert_eq!(back, sys);
    }

    #[test]
    fn without_the_binaries_nothing_is_written() {
        let d = example("single");
        let tmp = std::env::temp_dir().join(format!("marths-rig-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        let dirs = BinaryDirs {
            linux64: tmp.join("no-such-lib-dir"),
            win64: None,
        };
        let out = tmp.join("out");
        let e = write_files(&d, &dirs, Path::new(env!("CARGO_MANIFEST_DIR")), &out)
            .err()
            .expect("no binaries");
        assert!(
            format!("{e:#}").contains("libmarths_rig_controller.so"),
            "{e:#}"
        );
        assert_eq!(
            std::fs::read_dir(&out).unwrap().count(),
            0,
            "out stays empty"
        );
        std::fs::remove_dir_all(&tmp).unwrap();
    }
}

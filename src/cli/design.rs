//! `marths design`: the RCHP design report for the benchmark's nominal plant (paper section 4),
//! or for a rig file's plant (`--plant`).

use crate::ops::design::{DesignReport, outer_loop_table};
use crate::report;
use anyhow::{Context, Result};
use marths_control::discretize::Method;
use marths_control::rchp::RchpSpec;
use std::path::PathBuf;

/// The arguments of `marths design`.
#[derive(clap::Args)]
pub struct DesignArgs {
    /// Design for the rig this file describes (rig.toml: its actuators' plant, units, sample
    /// times and design choices; docs/rig-file.md) instead of the benchmark's plant.
    #[arg(long, value_name = "RIG.toml", conflicts_with_all = ["figures", "gamma_factor", "dt", "method", "pe_delay_ms", "pe_order", "pe_window"])]
    plant: Option<PathBuf>,
    /// With --plant: write the rig's controller, virtual rig and target FMUs, tracking.ssp,
    /// design.json, report.md and figures/ into this folder.
    #[arg(long, value_name = "DIR", requires = "plant")]
    out: Option<PathBuf>,
    /// With --out: the folder of the FMU binaries (lib<modelIdentifier>.so) [default: the folder
    /// of this executable].
    #[arg(long, value_name = "DIR", requires = "out")]
    lib_dir: Option<PathBuf>,
    /// With --out: the folder of the win64 DLLs [default: x86_64-pc-windows-gnu/release beside
    /// the --lib-dir's parent]; when it has none, the FMUs are linux64 only.
    #[arg(long, value_name = "DIR", requires = "out")]
    win64_dir: Option<PathBuf>,
    /// With --out: package the linux64 binaries only.
    #[arg(long, requires = "out")]
    no_win64: bool,
    /// Write the full design (matrices included) as JSON to this file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the design figures (PNG) into this folder.
    #[arg(long, value_name = "DIR")]
    figures: Option<PathBuf>,
    /// gamma = gamma_factor * gamma_min (must be > 1).
    #[arg(long, default_value_t = 1.1)]
    gamma_factor: f64,
    /// Controller sample time in seconds.
    #[arg(long, default_value_t = marths_benchmark::DT_S)]
    dt: f64,
    /// Controller discretisation.
    #[arg(long, value_enum, default_value_t = Discretisation::Tustin)]
    method: Discretisation,
    /// Extrapolation horizons in ms for actuators 1 and 2 (default: the designed loop's own delays).
    #[arg(long, value_name = "MS", num_args = 2)]
    pe_delay_ms: Option<Vec<f64>>,
    /// Order of the extrapolating polynomial (the controller FMU's pe_order; 0: no extrapolation).
    #[arg(long, value_name = "P", default_value_t = marths_controller_model::controller::DEFAULT_PE_ORDER)]
    pe_order: usize,
    /// Target samples the extrapolating polynomial is least-squares fitted to (the controller FMU's
    /// pe_window); up to pe_order + 1 (0 included): the paper's Lagrange polynomial (eq. 17 for the cubic).
    #[arg(long, value_name = "N", default_value_t = marths_controller_model::controller::DEFAULT_PE_WINDOW)]
    pe_window: usize,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Discretisation {
    Tustin,
    Zoh,
}

/// `marths design`.
pub fn main(args: DesignArgs) -> Result<()> {
    if let Some(path) = &args.plant {
        return rig(path, &args);
    }
    let mut spec = RchpSpec::paper(args.dt);
    spec.gamma_factor = args.gamma_factor;
    spec.method = match args.method {
        Discretisation::Tustin => Method::Tustin,
        Discretisation::Zoh => Method::Zoh,
    };
    if let Some(ms) = &args.pe_delay_ms {
        spec.pe_delay = ms.iter().map(|v| Some(v * 1e-3)).collect();
    }
    spec.pe_window = args.pe_window;
    spec.pe_order = args.pe_order;
    let plant = marths_controller_model::design::benchmark_plant_ss();
    let mut design = DesignReport::new(&plant, &spec)?;
    print!("{}", report::design::text(&design)?);
    if (args.dt - marths_benchmark::DT_S).abs() < 1e-15 {
        let controller = marths_controller_model::controller::ControllerParams {
            gamma_factor: args.gamma_factor,
            pe_window: args.pe_window,
            pe_order: args.pe_order,
            pe_delay_s: args
                .pe_delay_ms
                .as_ref()
                .map_or(vec![0.0; 2], |ms| vec![ms[0] * 1e-3, ms[1] * 1e-3]),
            ..Default::default()
        };
        design.outer_loop = outer_loop_table(&controller)?;
    }
    print!("{}", report::design::outer_loop_text(&design)?);
    if let Some(path) = args.json {
        let text = serde_json::to_string_pretty(&design.to_json())?;
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        println!("design written to {}", path.display());
    }
    if let Some(dir) = args.figures {
        for p in report::design::write_figures(&design, &dir)? {
            println!("figure written to {}", p.display());
        }
    }
    Ok(())
}

/// `marths design --plant RIG.toml [--json FILE] [--out DIR]`.
fn rig(path: &std::path::Path, args: &DesignArgs) -> Result<()> {
    let d = crate::ops::rig::design(path)?;
    print!("{}", report::rig::text(&d.rig, &d.design)?);
    if let Some(out) = &args.json {
        let text = serde_json::to_string_pretty(&d.design.to_json(&d.rig))?;
        std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))?;
        println!("design written to {}", out.display());
    }
    let Some(out) = &args.out else {
        return Ok(());
    };
    let lib_dir = match &args.lib_dir {
        Some(d) => d.clone(),
        None => std::env::current_exe()?
            .parent()
            .map(PathBuf::from)
            .context("the folder of this executable")?,
    };
    let win64 = (!args.no_win64).then(|| {
        args.win64_dir.clone().unwrap_or_else(|| {
            lib_dir
                .parent()
                .unwrap_or(&lib_dir)
                .join("x86_64-pc-windows-gnu/release")
        })
    });
    let dirs = crate::ops::package::BinaryDirs {
        linux64: lib_dir,
        win64,
    };
    // The figures first (into a folder of their own, moved beside the files at the end), so that
    // a failure anywhere leaves `out` without a partial set.
    let staging = out.join(".marths-figures.partial");
    let _ = std::fs::remove_dir_all(&staging);
    let figures = report::rig::write_figures(&d.design, &staging);
    let figures = match figures {
        Ok(f) => f,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    let repo = std::env::current_dir()?;
    let files = match crate::ops::rig::write_files(&d, &dirs, &repo, out) {
        Ok(f) => f,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    let figures_dir = out.join("figures");
    let _ = std::fs::remove_dir_all(&figures_dir);
    std::fs::rename(&staging, &figures_dir)
        .with_context(|| format!("moving the figures to {}", figures_dir.display()))?;
    let figures: Vec<PathBuf> = figures
        .iter()
        .filter_map(|p| p.file_name().map(|n| figures_dir.join(n)))
        .collect();
    let mut written: Vec<PathBuf> = files.fmus.iter().map(|(p, _)| p.clone()).collect();
    written.push(files.system.clone());
    written.push(files.design_json.clone());
    let report_md = out.join("report.md");
    std::fs::write(
        &report_md,
        report::rig::markdown(&d.rig, &d.design, &written, &figures)?,
    )
    .with_context(|| format!("writing {}", report_md.display()))?;
    for (p, platforms) in &files.fmus {
        println!("{} ({})", p.display(), platforms.join(", "));
    }
    for p in written.iter().skip(files.fmus.len()).chain([&report_md]) {
        println!("{}", p.display());
    }
    for p in &figures {
        println!("figure written to {}", p.display());
    }
    Ok(())
}

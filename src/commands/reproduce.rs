//! `marths reproduce`: the paper's tables, figures and robustness study, run through the FMUs,
//! with this project's numbers beside the paper's. Two configurations: "lab" (digital controller
//! and plant at 1024 Hz) and "paper" (controller and plant at 16 x 1024 Hz, approximating the
//! paper's continuous-time Simulink loop; the target stays at 1024 Hz).

use crate::commands::design::DesignReport;
use crate::engine::metrics::{Metrics, TrackingMetrics, tracking_metrics};
use crate::engine::run::{
    ControllerMode, Recording, RunSpec, apply_spec, record_points, run_system, system_options,
};
use crate::engine::ssp::{FmuSource, SystemDescription};
use crate::report::plot::{BLUE, GREEN, GREY, ORANGE, Panel, RED, Series, write_png};
use anyhow::{Context, Result};
use marths_benchmark::plant_parameters::{PLANT_PARAMETER_NAMES, PlantParameters};
use marths_plant_model::uncertainty::UncertaintyCoefficients;
use rayon::prelude::*;
use std::collections::{BTreeMap, HashSet};
use std::fmt::Write as _;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

pub const RECORDS: [&str; 3] = ["el-centro", "kobe", "morgan-hill"];

/// A configuration of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Config {
    pub name: &'static str,
    pub substeps: u32,
}

pub const LAB: Config = Config {
    name: "lab",
    substeps: 1,
};
pub const PAPER: Config = Config {
    name: "paper",
    substeps: 16,
};

/// The paper's Table 1 (J1 ms, J2 %, J3 %; actuator 1, 2) for LQG, H-infinity, RCHP.
pub const PAPER_TABLE1: [(&str, [[f64; 2]; 3]); 3] = [
    (
        "LQG",
        [[1.9531, 2.9297], [4.0809, 8.7873], [3.7761, 8.9177]],
    ),
    (
        "H-infinity",
        [[3.9063, 5.8594], [5.7006, 7.3539], [6.5798, 8.0318]],
    ),
    ("RCHP", [[-0.9766, 0.0], [2.9809, 1.5226], [2.0221, 0.9317]]),
];

/// The paper's Table 2 nominal values: J7 [x, theta], J8 [x2, theta2, x3, theta3], J9, J10.
/// One row of the paper's Table 2: J7 (x, theta), J8 (x2, theta2, x3, theta3), J9 (x, theta), J10 (same as J8).
pub type PaperTable2Row = ([f64; 2], [f64; 4], [f64; 2], [f64; 4]);

pub fn paper_table2(record: &str, controller: &str) -> Option<PaperTable2Row> {
    Some(match (record, controller) {
        ("el-centro", "LQG") => (
            [10.33, 16.69],
            [1.67, 3.26, 1.92, 2.83],
            [11.25, 17.61],
            [1.70, 2.56, 1.64, 2.28],
        ),
        ("el-centro", "RCHP") => (
            [9.65, 6.48],
            [7.09, 6.66, 6.82, 6.66],
            [7.91, 5.56],
            [5.39, 5.35, 5.26, 5.29],
        ),
        ("kobe", "LQG") => (
            [10.62, 17.05],
            [1.63, 2.84, 1.65, 2.43],
            [10.99, 17.57],
            [1.40, 2.43, 1.33, 2.23],
        ),
        ("kobe", "RCHP") => (
            [9.13, 6.09],
            [6.24, 5.62, 5.89, 5.64],
            [8.99, 6.19],
            [5.34, 4.37, 4.48, 4.39],
        ),
        ("morgan-hill", "LQG") => (
            [10.36, 16.79],
            [1.69, 3.50, 2.08, 3.04],
            [10.86, 17.69],
            [1.10, 2.60, 1.39, 2.08],
        ),
        ("morgan-hill", "RCHP") => (
            [9.91, 6.75],
            [7.55, 7.22, 7.33, 7.21],
            [8.61, 4.96],
            [5.32, 4.78, 4.95, 4.79],
        ),
        _ => return None,
    })
}

/// The paper's robustness-study standard deviations of J7-J10 for RCHP (Table 2, "SD" rows), in
/// the order J7 x, theta, J8 x2, theta2, x3, theta3, J9 x, theta, J10 x2, theta2, x3, theta3.
pub fn paper_rchp_sd(record: &str) -> Option<[f64; 12]> {
    Some(match record {
        "el-centro" => [
            0.005, 0.013, 0.017, 0.019, 0.018, 0.019, 0.038, 0.044, 0.015, 0.015, 0.015, 0.014,
        ],
        "kobe" => [
            0.005, 0.013, 0.014, 0.017, 0.015, 0.017, 0.032, 0.047, 0.01, 0.013, 0.01, 0.013,
        ],
        "morgan-hill" => [
            0.005, 0.013, 0.018, 0.022, 0.020, 0.021, 0.042, 0.074, 0.01, 0.015, 0.013, 0.015,
        ],
        _ => return None,
    })
}

/// Options of `marths reproduce`.
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    pub out: PathBuf,
    pub dist: PathBuf,
    pub trials: usize,
    pub configs: Vec<Config>,
    pub threads: usize,
    /// Skip the robustness study.
    pub no_campaign: bool,
    /// Give every robustness trial its own noise seed (1000 + trial) instead of the benchmark's
    /// one noise realisation (seed 123) for all trials.
    pub vary_noise: bool,
    /// Skip the sensitivity study (one-SD perturbations of each uncertain root, lab configuration).
    pub no_sensitivity: bool,
}

fn load(dist: &Path, name: &str) -> Result<(SystemDescription, FmuSource)> {
    SystemDescription::load(&dist.join(name)).with_context(|| {
        format!(
            "loading {} (build it with `marths package`)",
            dist.join(name).display()
        )
    })
}

fn run_one(desc: &SystemDescription, source: &FmuSource, spec: &RunSpec) -> Result<Recording> {
    let mut d = desc.clone();
    apply_spec(&mut d, spec);
    let points = record_points(&spec.record, marths_benchmark::DT_S)?;
    run_system(&d, source, &system_options(spec), points, |_| {}).with_context(|| {
        format!(
            "{} on {} (uncertain {}, seed {})",
            spec.controller.label(),
            spec.record,
            spec.uncertain,
            spec.plant_seed
        )
    })
}

fn fmt_diff(ours: f64, paper: f64) -> String {
    if paper.is_finite() {
        format!("{ours:.4} | {paper:.4} | {:+.4}", ours - paper)
    } else {
        format!("{ours:.4} | - | -")
    }
}

/// One finished robustness trial.
#[derive(Debug, Clone)]
struct Trial {
    key: String,
    config: String,
    record: String,
    controller: String,
    seed: i32,
    metrics: Vec<(String, f64)>,
}

impl Trial {
    fn to_line(&self) -> String {
        let m: serde_json::Map<String, serde_json::Value> = self
            .metrics
            .iter()
            .map(|(k, v)| (k.clone(), serde_json::json!(v)))
            .collect();
        serde_json::json!({"key": self.key, "config": self.config, "record": self.record, "controller": self.controller, "seed": self.seed, "metrics": m}).to_string()
    }

    fn from_line(line: &str) -> Option<Self> {
        let v: serde_json::Value = serde_json::from_str(line).ok()?;
        let metrics = v["metrics"]
            .as_object()?
            .iter()
            .map(|(k, x)| (k.clone(), x.as_f64().unwrap_or(f64::NAN)))
            .collect();
        Some(Trial {
            key: v["key"].as_str()?.into(),
            config: v["config"].as_str()?.into(),
            record: v["record"].as_str()?.into(),
            controller: v["controller"].as_str()?.into(),
            seed: v["seed"].as_i64()? as i32,
            metrics,
        })
    }
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        f64::NAN
    };
    (m, sd)
}

/// Runs the whole study and writes `out/report.md` with its figures and CSV tables.
pub fn reproduce(opts: &ReproduceOptions, mut log: impl FnMut(&str)) -> Result<PathBuf> {
    let started = std::time::Instant::now();
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    let mut md = String::new();
    writeln!(
        md,
        "# marths: reproduction of Xie et al. (2025), RCHP on the maRTHS benchmark\n"
    )?;
    writeln!(
        md,
        "Generated by `marths reproduce`. Every number below was computed by this run through the three FMUs (dist/), except the paper's, quoted from its Tables 1-2 and section 4. Configurations: **lab** = controller and plant at 1024 Hz (a digital controller as in a laboratory); **paper** = controller and plant at 16 x 1024 Hz with the target at 1024 Hz (approximates the paper's continuous-time Simulink loop).\n"
    )?;

    // Design (section 4).
    log("design");
    let plant = marths_controller_model::design::benchmark_plant_ss();
    let design = DesignReport::new(&plant, &marths_control::rchp::RchpSpec::paper())?;
    let figs = design.write_figures(&opts.out.join("design"))?;
    writeln!(
        md,
        "## 1. Design (paper section 4)\n\n```\n{}```\n",
        design.text()
    )?;
    for f in figs {
        writeln!(
            md,
            "![{}](design/{})\n",
            f.file_stem().unwrap().to_string_lossy(),
            f.file_name().unwrap().to_string_lossy()
        )?;
    }
    crate::engine::run::write_atomic(
        &opts.out.join("design/design.json"),
        &serde_json::to_string_pretty(&design.to_json())?,
    )?;

    let (tracking_desc, tracking_src) = load(&opts.dist, "tracking.ssp")?;
    let (bench_desc, bench_src) = load(&opts.dist, "benchmark.ssp")?;
    let modes = [
        ("LQG", ControllerMode::Lqg),
        ("H-infinity", ControllerMode::Hinf),
        ("RCHP", ControllerMode::Rchp),
    ];

    // Table 1.
    writeln!(
        md,
        "## 2. Table 1: tracking the Kobe-driven target (nominal plant)\n"
    )?;
    writeln!(
        md,
        "The target is the reference structure's actuator targets under Kobe x 0.4; controller and plant track it without force feedback. Columns: this project | paper | difference. J1 has the benchmark's one-sample resolution (0.9766 ms).\n"
    )?;
    let mut table1_csv = String::from("config,controller,noise,J1_1,J1_2,J2_1,J2_2,J3_1,J3_2\n");
    for cfg in &opts.configs {
        log(&format!("table 1, {}", cfg.name));
        writeln!(md, "### {} configuration\n", cfg.name)?;
        writeln!(
            md,
            "| controller | J1 a1 (ms) | J1 a2 (ms) | J2 a1 (%) | J2 a2 (%) | J3 a1 (%) | J3 a2 (%) |\n|---|---|---|---|---|---|---|"
        )?;
        let mut fig_series: Vec<(String, Recording)> = Vec::new();
        let runs: Vec<(String, bool, ControllerMode)> = modes
            .iter()
            .map(|(l, m)| (l.to_string(), true, *m))
            .chain(std::iter::once((
                "RCHP".to_string(),
                false,
                ControllerMode::Rchp,
            )))
            .collect();
        let results: Vec<Result<(String, bool, TrackingMetrics, Recording)>> = runs
            .par_iter()
            .map(|(label, noise, mode)| {
                let spec = RunSpec {
                    controller: *mode,
                    record: "kobe".into(),
                    noise: *noise,
                    substeps: cfg.substeps,
                    ..RunSpec::default()
                };
                let rec = run_one(&tracking_desc, &tracking_src, &spec)?;
                let m =
                    tracking_metrics(&rec.columns(), "target", "plant", marths_benchmark::FS_HZ)?;
                Ok((label.clone(), *noise, m, rec))
            })
            .collect();
        for r in results {
            let (label, noise, m, rec) = r?;
            let paper = PAPER_TABLE1
                .iter()
                .find(|(l, _)| *l == label)
                .map(|(_, v)| *v);
            let cell = |k: usize, a: usize| {
                let ours = [m.j1_ms, m.j2, m.j3][k][a];
                match (noise, paper) {
                    (true, Some(p)) => fmt_diff(ours, p[k][a]).replace(" | ", " / "),
                    _ => format!("{ours:.4}"),
                }
            };
            let name = if noise {
                label.clone()
            } else {
                format!("{label} (no noise)")
            };
            writeln!(
                md,
                "| {name} | {} | {} | {} | {} | {} | {} |",
                cell(0, 0),
                cell(0, 1),
                cell(1, 0),
                cell(1, 1),
                cell(2, 0),
                cell(2, 1)
            )?;
            writeln!(
                table1_csv,
                "{},{label},{noise},{},{},{},{},{},{}",
                cfg.name, m.j1_ms[0], m.j1_ms[1], m.j2[0], m.j2[1], m.j3[0], m.j3[1]
            )?;
            if noise {
                fig_series.push((label, rec));
            }
        }
        writeln!(
            md,
            "\nCells: this project / paper / difference. Without noise the paper quotes RCHP actuator 2 J2 = 0.0949 % and J3 = 0.1438 % (\"as low as\").\n"
        )?;
        // Fig. 10: tracking time histories near the peak.
        let mut panels = Vec::new();
        for a in 1..=2 {
            let (_, first) = &fig_series[0];
            let xt = first
                .column(&format!("target.x_target_{a}"))
                .context("target column")?;
            let pk = xt
                .iter()
                .enumerate()
                .max_by(|x, y| x.1.abs().total_cmp(&y.1.abs()))
                .map(|(i, _)| i)
                .unwrap_or(0);
            let (lo, hi) = (pk.saturating_sub(100), (pk + 100).min(xt.len()));
            let t = &first.time;
            let mut series = vec![Series::new(
                "target",
                t[lo..hi]
                    .iter()
                    .copied()
                    .zip(xt[lo..hi].iter().copied())
                    .collect(),
                GREY,
            )];
            for ((label, rec), color) in fig_series.iter().zip([ORANGE, GREEN, BLUE]) {
                let xm = rec
                    .column(&format!("plant.x_meas_{a}"))
                    .context("measured column")?;
                series.push(Series::new(
                    label.clone(),
                    t[lo..hi]
                        .iter()
                        .copied()
                        .zip(xm[lo..hi].iter().copied())
                        .collect(),
                    color,
                ));
            }
            panels.push(Panel {
                title: format!("Fig. 10 ({}): actuator {a} near its peak", cfg.name),
                x_label: "time (s)".into(),
                y_label: "displacement (mm)".into(),
                log_x: false,
                series,
            });
        }
        let f = format!("fig10_tracking_{}.png", cfg.name);
        write_png(&opts.out.join(&f), 1200, 460, 1, 2, &panels)?;
        writeln!(md, "![Fig. 10 {}]({f})\n", cfg.name)?;
    }
    crate::engine::run::write_atomic(&opts.out.join("table1.csv"), &table1_csv)?;
    // The noise-free RCHP numbers converge to the paper's as the loop approaches continuous time.
    log("table 1, convergence of the noise-free RCHP loop");
    writeln!(
        md,
        "### Noise-free RCHP against the loop's sample rate
"
    )?;
    writeln!(
        md,
        "The paper quotes RCHP actuator 2 without noise as J2 = 0.0949 %, J3 = 0.1438 %. These small residuals are sensitive to how closely the simulated loop approaches the paper's continuous-time one; with controller and plant stepped `substeps` times per 1/1024 s (target still at 1024 Hz):\n"
    )?;
    writeln!(
        md,
        "| substeps | J2 a1 (%) | J2 a2 (%) | J3 a1 (%) | J3 a2 (%) | J2 a2 vs paper | J3 a2 vs paper |\n|---|---|---|---|---|---|---|"
    )?;
    let levels = [1u32, 4, 16, 32, 64];
    let rows: Vec<Result<(u32, TrackingMetrics)>> = levels
        .par_iter()
        .map(|&n| {
            let spec = RunSpec {
                record: "kobe".into(),
                noise: false,
                substeps: n,
                ..RunSpec::default()
            };
            let rec = run_one(&tracking_desc, &tracking_src, &spec)?;
            Ok((
                n,
                tracking_metrics(&rec.columns(), "target", "plant", marths_benchmark::FS_HZ)?,
            ))
        })
        .collect();
    for r in rows {
        let (n, m) = r?;
        writeln!(
            md,
            "| {n} | {:.4} | {:.4} | {:.4} | {:.4} | {:+.1} % | {:+.1} % |",
            m.j2[0],
            m.j2[1],
            m.j3[0],
            m.j3[1],
            100.0 * (m.j2[1] / 0.0949 - 1.0),
            100.0 * (m.j3[1] / 0.1438 - 1.0)
        )?;
    }
    writeln!(
        md,
        "\nThe paper's values are the continuous-time limit: the 16-substep \"paper\" configuration is not yet converged for these small residuals (the noisy Table 1 numbers above are).\n"
    )?;

    // Nominal virtual RTHS (Fig. 11-13, Table 2 nominal rows).
    writeln!(
        md,
        "## 3. Nominal virtual RTHS (Table 2 nominal rows, Fig. 11-13)\n"
    )?;
    let mut nominal_csv = String::from("config,record,controller");
    for (k, _) in Metrics::named_keys() {
        write!(nominal_csv, ",{k}")?;
    }
    nominal_csv.push('\n');
    let mut nominal: BTreeMap<(String, String, String), Metrics> = BTreeMap::new();
    for cfg in &opts.configs {
        log(&format!("nominal vRTHS, {}", cfg.name));
        let jobs: Vec<(&str, &str, ControllerMode)> = RECORDS
            .iter()
            .flat_map(|r| {
                [
                    (*r, "RCHP", ControllerMode::Rchp),
                    (*r, "LQG", ControllerMode::Lqg),
                ]
            })
            .collect();
        let results: Vec<Result<(String, String, Metrics, Recording)>> = jobs
            .par_iter()
            .map(|(record, label, mode)| {
                let spec = RunSpec {
                    controller: *mode,
                    record: record.to_string(),
                    substeps: cfg.substeps,
                    ..RunSpec::default()
                };
                let rec = run_one(&bench_desc, &bench_src, &spec)?;
                let m = crate::engine::run::benchmark_metrics(&rec)?;
                Ok((record.to_string(), label.to_string(), m, rec))
            })
            .collect();
        let mut recs: Vec<(String, String, Recording)> = Vec::new();
        for r in results {
            let (record, label, m, rec) = r?;
            write!(nominal_csv, "{},{record},{label}", cfg.name)?;
            for (_, v) in m.named() {
                write!(nominal_csv, ",{v}")?;
            }
            nominal_csv.push('\n');
            nominal.insert((cfg.name.to_string(), record.clone(), label.clone()), m);
            recs.push((record, label, rec));
        }
        writeln!(
            md,
            "### {} configuration: J7-J10 against the paper's Table 2 (this project / paper / difference, %)\n",
            cfg.name
        )?;
        writeln!(
            md,
            "| record | controller | J7 x | J7 theta | J8 x2 | J8 theta2 | J8 x3 | J8 theta3 | J9 x | J9 theta | J10 x2 | J10 theta2 | J10 x3 | J10 theta3 |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        )?;
        for record in RECORDS {
            for label in ["RCHP", "LQG"] {
                let m = nominal[&(cfg.name.to_string(), record.to_string(), label.to_string())];
                let (p7, p8, p9, p10) = paper_table2(record, label).expect("paper values");
                let ours: Vec<f64> =
                    m.j7.iter()
                        .chain(&m.j8)
                        .chain(&m.j9)
                        .chain(&m.j10)
                        .copied()
                        .collect();
                let paper: Vec<f64> = p7
                    .iter()
                    .chain(&p8)
                    .chain(&p9)
                    .chain(&p10)
                    .copied()
                    .collect();
                let cells: Vec<String> = ours
                    .iter()
                    .zip(&paper)
                    .map(|(o, p)| format!("{o:.2} / {p:.2} / {:+.2}", o - p))
                    .collect();
                writeln!(md, "| {record} | {label} | {} |", cells.join(" | "))?;
            }
        }
        writeln!(
            md,
            "\n| record | controller | J1 a1 | J1 a2 | J2 a1 | J2 a2 | J3 a1 | J3 a2 | J4 a1 | J4 a2 | J5 x | J5 theta | J6 x | J6 theta |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        )?;
        for record in RECORDS {
            for label in ["RCHP", "LQG"] {
                let m = nominal[&(cfg.name.to_string(), record.to_string(), label.to_string())];
                let v: Vec<String> = m
                    .j1_ms
                    .iter()
                    .chain(&m.j2)
                    .chain(&m.j3)
                    .chain(&m.j4_ms)
                    .chain(&m.j5)
                    .chain(&m.j6)
                    .map(|x| format!("{x:.3}"))
                    .collect();
                writeln!(md, "| {record} | {label} | {} |", v.join(" | "))?;
            }
        }
        writeln!(md)?;
        // Fig. 11: El Centro actuator histories, LQG and RCHP.
        for label in ["LQG", "RCHP"] {
            let (_, _, rec) = recs
                .iter()
                .find(|(r, l, _)| r == "el-centro" && l == label)
                .expect("el-centro run");
            let dir = opts
                .out
                .join(format!("fig11_{}_{}", cfg.name, label.to_lowercase()));
            let figs = crate::report::plot::write_run_figures(
                rec,
                "ns",
                &dir,
                &format!("{label}, El Centro ({})", cfg.name),
            )?;
            for f in figs {
                writeln!(
                    md,
                    "![{label} {}]({}/{})\n",
                    cfg.name,
                    dir.file_name().unwrap().to_string_lossy(),
                    f.file_name().unwrap().to_string_lossy()
                )?;
            }
        }
        // Fig. 12: synchronisation subspace plots, all records, actuator 1 and 2.
        let mut panels = Vec::new();
        for record in RECORDS {
            for a in 1..=2 {
                let mut series = Vec::new();
                let mut peak: f64 = 0.0;
                for (label, color) in [("LQG", ORANGE), ("RCHP", BLUE)] {
                    let (_, _, rec) = recs
                        .iter()
                        .find(|(r, l, _)| r == record && l == label)
                        .expect("run");
                    let xt = rec.column(&format!("ns.x_target_{a}")).context("target")?;
                    let xm = rec
                        .column(&format!("plant.x_meas_{a}"))
                        .context("measured")?;
                    peak = peak.max(xt.iter().fold(0.0, |m, v| m.max(v.abs())));
                    series.push(Series::new(label, xt.into_iter().zip(xm).collect(), color));
                }
                series.push(
                    Series::new("45 degrees", vec![(-peak, -peak), (peak, peak)], RED).dashed(),
                );
                panels.push(Panel {
                    title: format!("{record}, actuator {a}"),
                    x_label: "target (mm)".into(),
                    y_label: "measured (mm)".into(),
                    log_x: false,
                    series,
                });
            }
        }
        let f = format!("fig12_synchronisation_{}.png", cfg.name);
        write_png(&opts.out.join(&f), 1100, 1350, 3, 2, &panels)?;
        writeln!(md, "![Fig. 12 {}]({f})\n", cfg.name)?;
        // Fig. 13: the 24 metrics, LQG and RCHP, per record (lines with the metric index on x).
        let mut panels = Vec::new();
        for record in RECORDS {
            let mut series = Vec::new();
            for (label, color) in [("LQG", ORANGE), ("RCHP", BLUE)] {
                let m = nominal[&(cfg.name.to_string(), record.to_string(), label.to_string())];
                let pts: Vec<(f64, f64)> = m
                    .named()
                    .iter()
                    .enumerate()
                    .filter(|(_, (k, _))| !k.starts_with("J1_") && !k.starts_with("J4_"))
                    .map(|(i, (_, v))| (i as f64, *v))
                    .collect();
                series.push(Series::new(
                    format!("{label} (J2, J3, J5-J10; %)"),
                    pts,
                    color,
                ));
            }
            panels.push(Panel {
                title: format!("Fig. 13 ({}): {record}", cfg.name),
                x_label: "criterion index (J2_1 ... J10_theta3)".into(),
                y_label: "value (%)".into(),
                log_x: false,
                series,
            });
        }
        let f = format!("fig13_metrics_{}.png", cfg.name);
        write_png(&opts.out.join(&f), 1200, 1100, 3, 1, &panels)?;
        writeln!(md, "![Fig. 13 {}]({f})\n", cfg.name)?;
    }
    crate::engine::run::write_atomic(&opts.out.join("nominal.csv"), &nominal_csv)?;

    // The rotation's J7/J9: investigation.
    writeln!(md, "## 4. Why J7 and J9 for theta differ from the paper\n")?;
    log("theta investigation");
    let mut inv = String::new();
    writeln!(
        inv,
        "| configuration | run | J7 x | J7 theta | J9 x | J9 theta |\n|---|---|---|---|---|---|"
    )?;
    for cfg in &opts.configs {
        let variants: Vec<(&str, RunSpec)> = vec![
            (
                "RCHP, noise (nominal run)",
                RunSpec {
                    substeps: cfg.substeps,
                    ..RunSpec::default()
                },
            ),
            (
                "RCHP, no sensor noise",
                RunSpec {
                    substeps: cfg.substeps,
                    noise: false,
                    ..RunSpec::default()
                },
            ),
            (
                "RCHP, Kalman estimator for the interface",
                RunSpec {
                    substeps: cfg.substeps,
                    overrides: vec![("plant".into(), "estimator".into(), "1".into())],
                    ..RunSpec::default()
                },
            ),
        ];
        let rows: Vec<Result<(String, Metrics)>> = variants
            .par_iter()
            .map(|(label, spec)| {
                let rec = run_one(&bench_desc, &bench_src, spec)?;
                Ok((
                    label.to_string(),
                    crate::engine::run::benchmark_metrics(&rec)?,
                ))
            })
            .collect();
        for r in rows {
            let (label, m) = r?;
            writeln!(
                inv,
                "| {} | {label} | {:.2} | {:.2} | {:.2} | {:.2} |",
                cfg.name, m.j7[0], m.j7[1], m.j9[0], m.j9[1]
            )?;
        }
    }
    writeln!(
        md,
        "El Centro. The paper's RCHP values: J7 = 9.65 / 6.48, J9 = 7.91 / 5.56.\n\n{inv}"
    )?;
    writeln!(
        md,
        "The interface rotation is rebuilt from the difference of the two measured actuator displacements, theta = asin((x1 - x2) / (2 dv sin alpha2)), with 2 dv sin alpha2 = 0.254 m: each actuator's 0.0124 mm of sensor noise becomes sqrt(2) x 0.0124 / 254 = 6.9e-5 rad of rotation noise, about 0.7 % of El Centro's peak interface rotation (1.0e-2 rad), while x takes the mean-like combination and sees far less. The rows above separate the contributions: without noise J7 theta falls to the floor set by the specimen mismatch (the 5-DOF specimen differs from the ideal PS removed from the reference); with the plant's steady-state Kalman estimator the noise contribution shrinks. The paper does not say which estimate of the interface its J7/J9 use; the benchmark's Simulink model reconstructs it from the (Kalman-)estimated actuator displacements.\n"
    )?;

    // Robustness study.
    let mut lab_trials: Option<Vec<Trial>> = None;
    if !opts.no_campaign {
        for cfg in &opts.configs {
            let trials = campaign(
                opts,
                cfg,
                &bench_desc,
                &bench_src,
                &nominal,
                &mut md,
                &mut log,
            )?;
            if *cfg == LAB {
                lab_trials = Some(trials);
            }
        }
    }
    // Sensitivity to each uncertain root (lab configuration). It follows the lab campaign so that
    // its SD can be compared; without a campaign in this run, an earlier run's trials are used.
    if !opts.no_sensitivity && opts.configs.contains(&LAB) {
        let trials = match lab_trials {
            Some(t) => t,
            None => load_trials(&campaign_dir(opts, &LAB).join("trials.jsonl"))?,
        };
        sensitivity(
            opts,
            &bench_desc,
            &bench_src,
            &design.design.tau,
            &trials,
            &mut md,
            &mut log,
        )?;
    }
    let elapsed = started.elapsed().as_secs_f64();
    writeln!(
        md,
        "---\nThe whole study took {elapsed:.0} s of wall time on {} threads.\n",
        opts.threads
    )?;
    let report = opts.out.join("report.md");
    crate::engine::run::write_atomic(&report, &md)?;
    Ok(report)
}

/// The folder of a configuration's robustness study.
fn campaign_dir(opts: &ReproduceOptions, cfg: &Config) -> PathBuf {
    opts.out.join(if opts.vary_noise {
        format!("campaign_{}_varied_noise", cfg.name)
    } else {
        format!("campaign_{}", cfg.name)
    })
}

/// The finished trials in a `trials.jsonl` (none when the file does not exist).
fn load_trials(path: &Path) -> Result<Vec<Trial>> {
    let mut done = Vec::new();
    if let Ok(f) = std::fs::File::open(path) {
        for line in std::io::BufReader::new(f).lines() {
            if let Some(t) =
                Trial::from_line(&line.with_context(|| format!("reading {}", path.display()))?)
            {
                done.push(t);
            }
        }
    }
    Ok(done)
}

/// The robustness study of one configuration (section 5); returns every finished trial.
fn campaign(
    opts: &ReproduceOptions,
    cfg: &Config,
    desc: &SystemDescription,
    src: &FmuSource,
    nominal: &BTreeMap<(String, String, String), Metrics>,
    md: &mut String,
    log: &mut impl FnMut(&str),
) -> Result<Vec<Trial>> {
    let dir = campaign_dir(opts, cfg);
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("trials.jsonl");
    // Resume: keep every finished trial.
    let mut done = load_trials(&path)?;
    let have: HashSet<String> = done.iter().map(|t| t.key.clone()).collect();
    let mut todo = Vec::new();
    for record in RECORDS {
        for (label, mode) in [("RCHP", ControllerMode::Rchp), ("LQG", ControllerMode::Lqg)] {
            for seed in 0..opts.trials as i32 {
                let key = format!("{}/{record}/{label}/{seed}", cfg.name);
                if !have.contains(&key) {
                    todo.push((key, record, label, mode, seed));
                }
            }
        }
    }
    log(&format!(
        "robustness study, {}: {} trials done, {} to run",
        cfg.name,
        done.len(),
        todo.len()
    ));
    let file = Mutex::new(
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?,
    );
    let finished = std::sync::atomic::AtomicUsize::new(0);
    let total = todo.len();
    let started = std::time::Instant::now();
    let new: Vec<Result<Trial>> = todo
        .par_iter()
        .map(|(key, record, label, mode, seed)| {
            let noise_seed = if opts.vary_noise {
                1000 + *seed
            } else {
                RunSpec::default().noise_seed
            };
            let spec = RunSpec {
                controller: *mode,
                record: record.to_string(),
                uncertain: true,
                plant_seed: *seed,
                noise_seed,
                substeps: cfg.substeps,
                ..RunSpec::default()
            };
            let rec = run_one(desc, src, &spec)?;
            let m = crate::engine::run::benchmark_metrics(&rec)?;
            let t = Trial {
                key: key.clone(),
                config: cfg.name.into(),
                record: record.to_string(),
                controller: label.to_string(),
                seed: *seed,
                metrics: m.named(),
            };
            let mut f = file.lock().unwrap_or_else(|e| e.into_inner());
            writeln!(f, "{}", t.to_line())?;
            f.flush()?;
            let k = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if k.is_multiple_of(50) || k == total {
                eprintln!(
                    "  {} trials of {total} ({:.0} s)",
                    k,
                    started.elapsed().as_secs_f64()
                );
            }
            Ok(t)
        })
        .collect();
    for t in new {
        done.push(t?);
    }
    let campaign_s = started.elapsed().as_secs_f64();
    // Table 2: nominal / mean / SD.
    writeln!(
        md,
        "## 5. Robustness study, {} configuration: {} uncertain-plant trials per record and controller\n",
        cfg.name, opts.trials
    )?;
    let noise = if opts.vary_noise {
        "its own sensor noise (noise seed = 1000 + trial number)"
    } else {
        "the same sensor-noise realisation (seed 123) as the nominal run, as the benchmark's fixed-seed noise block"
    };
    writeln!(
        md,
        "Each trial samples the benchmark's uncertainty model (plant seed = trial number) with {noise}. {} new trials ran in {campaign_s:.0} s (finished trials are kept in `{}/trials.jsonl`; an interrupted study resumes).\n",
        total,
        dir.file_name().unwrap_or_default().to_string_lossy()
    )?;
    let keys = [
        "J7_x",
        "J7_theta",
        "J8_x2",
        "J8_theta2",
        "J8_x3",
        "J8_theta3",
        "J9_x",
        "J9_theta",
        "J10_x2",
        "J10_theta2",
        "J10_x3",
        "J10_theta3",
    ];
    let mut csv = String::from("config,record,controller,metric,nominal,mean,sd,cv,min,max,n\n");
    // RCHP J7, J8, J10 entries (J9 left out) beside the paper's SD column: (our SD, our SD/mean, paper).
    let mut vs_paper: Vec<(f64, f64, f64)> = Vec::new();
    // The largest RCHP SD: (SD, metric, record).
    let mut largest_sd: Option<(f64, &str, &str)> = None;
    writeln!(
        md,
        "| record | controller | row | {} |\n|---|---|---|{}",
        keys.join(" | "),
        "---|".repeat(keys.len())
    )?;
    for record in RECORDS {
        for label in ["RCHP", "LQG"] {
            let trials: Vec<&Trial> = done
                .iter()
                .filter(|t| t.record == record && t.controller == label && t.config == cfg.name)
                .collect();
            let nom = nominal.get(&(cfg.name.to_string(), record.to_string(), label.to_string()));
            let paper_sd = if label == "RCHP" {
                paper_rchp_sd(record)
            } else {
                None
            };
            let mut rows = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
            for (i, &key) in keys.iter().enumerate() {
                let v: Vec<f64> = trials
                    .iter()
                    .filter_map(|t| t.metrics.iter().find(|(k, _)| k == key).map(|(_, x)| *x))
                    .collect();
                let (m, sd) = mean_sd(&v);
                let cv = sd / m;
                let n = nom
                    .map(|m| {
                        m.named()
                            .into_iter()
                            .find(|(k, _)| k == key)
                            .map(|(_, x)| x)
                            .unwrap_or(f64::NAN)
                    })
                    .unwrap_or(f64::NAN);
                let (lo, hi) = v
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                        (a.min(*x), b.max(*x))
                    });
                writeln!(
                    csv,
                    "{},{record},{label},{key},{n},{m},{sd},{cv},{lo},{hi},{}",
                    cfg.name,
                    v.len()
                )?;
                rows[0].push(format!("{n:.2}"));
                rows[1].push(format!("{m:.2}"));
                rows[2].push(format!("{sd:.3}"));
                rows[3].push(format!("{cv:.3}"));
                if label == "RCHP" && sd.is_finite() {
                    if largest_sd.is_none_or(|(s, _, _)| sd > s) {
                        largest_sd = Some((sd, key, record));
                    }
                    if let Some(p) = paper_sd
                        && !key.starts_with("J9")
                        && cv.is_finite()
                    {
                        vs_paper.push((sd, cv, p[i]));
                    }
                }
            }
            for (row, name) in rows.iter().zip(["nominal", "mean", "SD", "SD/mean"]) {
                writeln!(md, "| {record} | {label} | {name} | {} |", row.join(" | "))?;
            }
            if label == "RCHP"
                && let Some(p) = paper_rchp_sd(record)
            {
                writeln!(
                    md,
                    "| {record} | {label} | paper SD | {} |",
                    p.iter()
                        .map(|v| format!("{v:.3}"))
                        .collect::<Vec<_>>()
                        .join(" | ")
                )?;
            }
        }
    }
    writeln!(
        md,
        "\nThe paper's RCHP standard deviations are at most 0.074 (LQG up to 1.344).\n"
    )?;
    writeln!(md, "{}\n", sd_definition_paragraph(largest_sd, &vs_paper))?;
    // Tracking metrics: J2, J3 distributions vs the paper's bounds; Fig. 14.
    writeln!(
        md,
        "| record | controller | max J2 a1 | max J2 a2 | max J3 a1 | max J3 a2 | max J5 x | max J5 theta | max J6 x | max J6 theta |\n|---|---|---|---|---|---|---|---|---|---|"
    )?;
    let mut panels = Vec::new();
    for key in ["J2_1", "J2_2", "J3_1", "J3_2"] {
        let mut series = Vec::new();
        for (record, color) in RECORDS.iter().zip([BLUE, ORANGE, GREEN]) {
            let mut v: Vec<f64> = done
                .iter()
                .filter(|t| t.record == *record && t.controller == "RCHP" && t.config == cfg.name)
                .filter_map(|t| t.metrics.iter().find(|(k, _)| k == key).map(|(_, x)| *x))
                .collect();
            v.sort_by(f64::total_cmp);
            let n = v.len() as f64;
            series.push(Series::new(
                format!("{record} CDF"),
                v.iter()
                    .enumerate()
                    .map(|(i, x)| (*x, (i + 1) as f64 / n))
                    .collect(),
                color,
            ));
        }
        let bound = if key.ends_with("_1") { 6.5 } else { 2.5 };
        series.push(
            Series::new(
                format!("paper's bound {bound} %"),
                vec![(bound, 0.0), (bound, 1.0)],
                RED,
            )
            .dashed(),
        );
        panels.push(Panel {
            title: format!("Fig. 14 ({}): RCHP {key}", cfg.name),
            x_label: format!("{key} (%)"),
            y_label: "cumulative fraction".into(),
            log_x: false,
            series,
        });
    }
    for record in RECORDS {
        for label in ["RCHP", "LQG"] {
            let max = |key: &str| {
                done.iter()
                    .filter(|t| t.record == record && t.controller == label && t.config == cfg.name)
                    .filter_map(|t| t.metrics.iter().find(|(k, _)| k == key).map(|(_, x)| *x))
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            let cells: Vec<String> = [
                "J2_1", "J2_2", "J3_1", "J3_2", "J5_x", "J5_theta", "J6_x", "J6_theta",
            ]
            .iter()
            .map(|k| format!("{:.3}", max(k)))
            .collect();
            writeln!(md, "| {record} | {label} | {} |", cells.join(" | "))?;
        }
    }
    writeln!(
        md,
        "\nThe paper: RCHP J2, J3 < 6.5 % (actuator 1) and < 2.5 % (actuator 2); J5, J6 < 0.65 % (x) and < 3.1 % (theta).\n"
    )?;
    let f = format!("fig14_cdf_{}.png", cfg.name);
    write_png(&opts.out.join(&f), 1100, 800, 2, 2, &panels)?;
    writeln!(md, "![Fig. 14 {}]({f})\n", cfg.name)?;
    crate::engine::run::write_atomic(&dir.join("table2.csv"), &csv)?;
    Ok(done)
}

/// The paragraph after Table 2: our RCHP standard deviations against the paper's SD column, read
/// as absolute standard deviations and as coefficients of variation (J7, J8, J10; J9 left out).
fn sd_definition_paragraph(
    largest_sd: Option<(f64, &str, &str)>,
    vs_paper: &[(f64, f64, f64)],
) -> String {
    let fold = |v: &mut dyn Iterator<Item = f64>| {
        v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        })
    };
    let (ratio_lo, ratio_hi) = fold(
        &mut vs_paper
            .iter()
            .filter(|(_, _, p)| *p > 0.0)
            .map(|(sd, _, p)| sd / p),
    );
    let (_, sd_diff) = fold(&mut vs_paper.iter().map(|(sd, _, p)| (sd - p).abs()));
    let (_, cv_diff) = fold(&mut vs_paper.iter().map(|(_, cv, p)| (cv - p).abs()));
    let Some((sd_max, key, record)) =
        largest_sd.filter(|_| ratio_lo.is_finite() && cv_diff.is_finite())
    else {
        return "With fewer than two trials per record and controller there are no standard deviations to set beside the paper's.".into();
    };
    format!(
        "The largest RCHP SD is {sd_max:.3} ({key}, {record}). Read as absolute standard deviations, ours are {ratio_lo:.1}-{ratio_hi:.1} times the paper's (J7, J8 and J10; differences up to {sd_diff:.3}); our coefficients of variation (SD/mean) agree with the paper's SD column for J7, J8 and J10 to within {cv_diff:.3}. The paper's LQG column (SD 1.096 for J7 x at a mean of 10.44) cannot be a coefficient of variation, so the paper's definition stays open."
    )
}

/// The global metrics of the sensitivity study.
const SENSITIVITY_KEYS: [&str; 9] = [
    "J2_1",
    "J2_2",
    "J7_x",
    "J7_theta",
    "J8_x2",
    "J8_theta2",
    "J8_x3",
    "J8_theta3",
    "J10_x2",
];

/// The change of the extrapolation horizons in the sensitivity study (s).
const HORIZON_STEP_S: f64 = 1e-4;

/// About 7 significant digits, without trailing zeros.
fn fmt_g(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let e = v.abs().log10().floor() as i32;
    if !(-3..8).contains(&e) {
        return format!("{v:.6e}");
    }
    let s = format!("{v:.*}", (6 - e).max(0) as usize);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Rescales the numerator gains of `p` so that its four static gains are those of `nominal` (the
/// benchmark's uncertainty model keeps the static gains).
pub fn with_nominal_static_gains(
    nominal: &PlantParameters,
    mut p: PlantParameters,
) -> PlantParameters {
    let (d0, d) = (nominal.to_nominal().dc_gain, p.to_nominal().dc_gain);
    // `gains` is [H11, H21, H12, H22]; `dc_gain[i][j]` is H(i+1)(j+1).
    for (g, (i, j)) in p.gains.iter_mut().zip([(0, 0), (1, 0), (0, 1), (1, 1)]) {
        *g *= d0[i][j] / d[i][j];
    }
    p
}

/// One uncertain root moved by +1 standard deviation.
#[derive(Debug, Clone)]
pub struct RootPerturbation {
    /// Parameter name without the `plant_` prefix.
    pub name: String,
    /// Relative standard deviation `c` (the root `p` becomes `p (1 + c)`).
    pub c: f64,
    /// The root's nominal and perturbed values (`[re, im]` for the frame pole pair).
    pub nominal: Vec<f64>,
    pub perturbed: Vec<f64>,
    /// The perturbed plant, static gains nominal.
    pub plant: PlantParameters,
}

/// Every uncertain root of the benchmark's uncertainty model moved by +1 SD, one at a time.
pub fn one_sd_root_perturbations(
    nominal: &PlantParameters,
    c: &UncertaintyCoefficients,
) -> Vec<RootPerturbation> {
    let mut out = Vec::new();
    for (i, rel) in [
        (4, c.h1_zeros),
        (5, c.h1_zeros),
        (6, c.h1_poles),
        (7, c.h1_poles),
        (8, c.h2),
        (9, c.h2),
        (10, c.h2),
        (11, c.h2),
    ] {
        let v = nominal.get(i).expect("parameter index");
        let mut p = *nominal;
        p.set(i, v * (1.0 + rel));
        let name = PLANT_PARAMETER_NAMES[i]
            .0
            .trim_start_matches("plant_")
            .to_string();
        out.push(RootPerturbation {
            name,
            c: rel,
            nominal: vec![v],
            perturbed: vec![v * (1.0 + rel)],
            plant: with_nominal_static_gains(nominal, p),
        });
    }
    let mut p = *nominal;
    p.frame_pole = nominal.frame_pole.map(|v| v * (1.0 + c.frame));
    out.push(RootPerturbation {
        name: "frame_pole re and im".into(),
        c: c.frame,
        nominal: nominal.frame_pole.to_vec(),
        perturbed: p.frame_pole.to_vec(),
        plant: with_nominal_static_gains(nominal, p),
    });
    out
}

/// One run of the sensitivity study.
struct SensitivityCase {
    label: String,
    /// The changed parameter's nominal and perturbed values (empty for the base run).
    nominal: Vec<f64>,
    perturbed: Vec<f64>,
    overrides: Vec<(String, String, String)>,
}

/// Overrides setting all of instance `plant`'s plant parameters.
fn plant_overrides(p: &PlantParameters) -> Vec<(String, String, String)> {
    PLANT_PARAMETER_NAMES
        .iter()
        .enumerate()
        .map(|(i, (name, _))| {
            (
                "plant".to_string(),
                name.to_string(),
                format!("{:?}", p.get(i).expect("parameter index")),
            )
        })
        .collect()
}

/// A root's or horizon's value for the report (`re ± im j` for a complex pair).
fn fmt_root(v: &[f64]) -> String {
    match v {
        [re, im] => format!("{} ± {}j", fmt_g(*re), fmt_g(*im)),
        _ => v.iter().map(|x| fmt_g(*x)).collect::<Vec<_>>().join(", "),
    }
}

/// Section 6: the change of the global metrics when each uncertain root moves by +1 SD (lab
/// configuration, El Centro, RCHP, no noise), their first-order RSS against the lab campaign's
/// SD, and the effect of a 0.1 ms longer extrapolation horizon; writes `sensitivity.csv`.
fn sensitivity(
    opts: &ReproduceOptions,
    desc: &SystemDescription,
    src: &FmuSource,
    tau: &[f64],
    trials: &[Trial],
    md: &mut String,
    log: &mut impl FnMut(&str),
) -> Result<()> {
    log("sensitivity to the uncertain roots, lab");
    let started = std::time::Instant::now();
    let nominal = PlantParameters::benchmark();
    let roots = one_sd_root_perturbations(&nominal, &UncertaintyCoefficients::benchmark());
    let base_overrides = plant_overrides(&nominal);
    // The base run, the roots, the two horizons.
    let mut cases = vec![SensitivityCase {
        label: "base run".into(),
        nominal: vec![],
        perturbed: vec![],
        overrides: base_overrides.clone(),
    }];
    for r in &roots {
        cases.push(SensitivityCase {
            label: format!("{} (c = {} %)", r.name, 100.0 * r.c),
            nominal: r.nominal.clone(),
            perturbed: r.perturbed.clone(),
            overrides: plant_overrides(&r.plant),
        });
    }
    for (i, t) in tau.iter().take(2).enumerate() {
        let mut o = base_overrides.clone();
        o.push((
            "controller".into(),
            format!("pe_delay_{}", i + 1),
            format!("{:?}", t + HORIZON_STEP_S),
        ));
        cases.push(SensitivityCase {
            label: format!("pe_delay_{} (s), +{} ms", i + 1, HORIZON_STEP_S * 1e3),
            nominal: vec![*t],
            perturbed: vec![t + HORIZON_STEP_S],
            overrides: o,
        });
    }
    let results: Vec<Result<Vec<f64>>> = cases
        .par_iter()
        .map(|case| {
            let spec = RunSpec {
                controller: ControllerMode::Rchp,
                record: "el-centro".into(),
                scale: marths_benchmark::DEFAULT_INTENSITY,
                uncertain: false,
                noise: false,
                substeps: LAB.substeps,
                overrides: case.overrides.clone(),
                ..RunSpec::default()
            };
            let m = crate::engine::run::benchmark_metrics(&run_one(desc, src, &spec)?)?.named();
            Ok(SENSITIVITY_KEYS
                .iter()
                .map(|k| m.iter().find(|(n, _)| n == k).map_or(f64::NAN, |(_, v)| *v))
                .collect())
        })
        .collect();
    let values: Vec<Vec<f64>> = results.into_iter().collect::<Result<_>>()?;
    let base = &values[0];
    let delta = |row: &Vec<f64>| -> Vec<f64> { row.iter().zip(base).map(|(v, b)| v - b).collect() };
    let root_d: Vec<Vec<f64>> = values[1..=roots.len()].iter().map(delta).collect();
    let horizon_d: Vec<Vec<f64>> = values[roots.len() + 1..].iter().map(delta).collect();
    let k = SENSITIVITY_KEYS.len();
    let rss: Vec<f64> = (0..k)
        .map(|j| root_d.iter().map(|d| d[j] * d[j]).sum::<f64>().sqrt())
        .collect();
    let camp: Vec<&Trial> = trials
        .iter()
        .filter(|t| t.config == LAB.name && t.record == "el-centro" && t.controller == "RCHP")
        .collect();
    let campaign_sd: Option<Vec<f64>> = (camp.len() > 1).then(|| {
        SENSITIVITY_KEYS
            .iter()
            .map(|key| {
                mean_sd(
                    &camp
                        .iter()
                        .filter_map(|t| t.metrics.iter().find(|(n, _)| n == key).map(|(_, x)| *x))
                        .collect::<Vec<_>>(),
                )
                .1
            })
            .collect()
    });
    let elapsed = started.elapsed().as_secs_f64();

    // Report.
    writeln!(
        md,
        "## 6. Sensitivity of the global metrics to each uncertain root\n"
    )?;
    writeln!(
        md,
        "Lab configuration, El Centro x {}, RCHP, no sensor noise, nominal plant set through the plant FMU's parameters. One run per uncertain root of the benchmark's uncertainty model, moved by +1 standard deviation (p -> p (1 + c)), with the numerator gains rescaled so that the four static gains stay nominal, as the uncertainty model does (the frame pole pair: real and imaginary parts both scaled). The first row is the base run; the others give the change from it (percentage points). The RSS of the root rows is the first-order prediction of the campaign's SD; the last rows lengthen each extrapolation horizon by {} ms from the designed delay. {} runs, {elapsed:.0} s; written to `sensitivity.csv`.\n",
        marths_benchmark::DEFAULT_INTENSITY,
        HORIZON_STEP_S * 1e3,
        cases.len()
    )?;
    let mut csv = format!(
        "kind,parameter,nominal,perturbed,{}\n",
        SENSITIVITY_KEYS.join(",")
    );
    let csv_vals = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(";")
    };
    let csv_row =
        |csv: &mut String, kind: &str, label: &str, nom: &[f64], pert: &[f64], row: &[f64]| {
            let cells: Vec<String> = row.iter().map(|x| format!("{x:?}")).collect();
            let _ = writeln!(
                csv,
                "{kind},{label},{},{},{}",
                csv_vals(nom),
                csv_vals(pert),
                cells.join(",")
            );
        };
    writeln!(
        md,
        "| parameter | nominal | +1 SD | {} |\n|---|---|---|{}",
        SENSITIVITY_KEYS.map(|k| format!("Δ{k}")).join(" | "),
        "---|".repeat(k)
    )?;
    let signed = |row: &[f64]| {
        row.iter()
            .map(|x| format!("{x:+.4}"))
            .collect::<Vec<_>>()
            .join(" | ")
    };
    let plain = |row: &[f64]| {
        row.iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
            .join(" | ")
    };
    writeln!(
        md,
        "| base run (values, not changes) | - | - | {} |",
        plain(base)
    )?;
    csv_row(&mut csv, "base", "base run", &[], &[], base);
    for (case, d) in cases[1..=roots.len()].iter().zip(&root_d) {
        writeln!(
            md,
            "| {} | {} | {} | {} |",
            case.label,
            fmt_root(&case.nominal),
            fmt_root(&case.perturbed),
            signed(d)
        )?;
        csv_row(
            &mut csv,
            "root",
            &case.label,
            &case.nominal,
            &case.perturbed,
            d,
        );
    }
    writeln!(
        md,
        "| RSS (first-order SD prediction) | | | {} |",
        plain(&rss)
    )?;
    csv_row(
        &mut csv,
        "rss",
        "RSS (first-order SD prediction)",
        &[],
        &[],
        &rss,
    );
    if let Some(sd) = &campaign_sd {
        writeln!(
            md,
            "| campaign SD ({} lab trials) | | | {} |",
            camp.len(),
            plain(sd)
        )?;
        csv_row(
            &mut csv,
            "campaign_sd",
            &format!("campaign SD ({} lab trials)", camp.len()),
            &[],
            &[],
            sd,
        );
    }
    for (case, d) in cases[roots.len() + 1..].iter().zip(&horizon_d) {
        writeln!(
            md,
            "| {} | {} | {} | {} |",
            case.label,
            fmt_root(&case.nominal),
            fmt_root(&case.perturbed),
            signed(d)
        )?;
        csv_row(
            &mut csv,
            "horizon",
            &case.label,
            &case.nominal,
            &case.perturbed,
            d,
        );
    }
    crate::engine::run::write_atomic(&opts.out.join("sensitivity.csv"), &csv)?;

    // What the numbers say, for J8_x2.
    let j = SENSITIVITY_KEYS
        .iter()
        .position(|k| *k == "J8_x2")
        .expect("J8_x2");
    let mut order: Vec<usize> = (0..roots.len()).collect();
    order.sort_by(|a, b| root_d[*b][j].abs().total_cmp(&root_d[*a][j].abs()));
    let top = &order[..3.min(order.len())];
    let share = 100.0 * top.iter().map(|i| root_d[*i][j].powi(2)).sum::<f64>() / rss[j].powi(2);
    let names: Vec<String> = top
        .iter()
        .map(|i| format!("{} ({:+.4})", roots[*i].name, root_d[*i][j]))
        .collect();
    write!(
        md,
        "\nJ8_x2 is dominated by {}: together they carry {share:.0} % of the sum of squares behind its RSS of {:.4}. ",
        names.join(", "),
        rss[j]
    )?;
    match &campaign_sd {
        Some(sd) => {
            let ratios: Vec<f64> = rss
                .iter()
                .zip(sd)
                .map(|(r, s)| r / s)
                .filter(|x| x.is_finite())
                .collect();
            let (lo, hi) = ratios
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(*x), b.max(*x))
                });
            let noise = if opts.vary_noise {
                "each trial has its own noise realisation"
            } else {
                "the trials share one noise realisation"
            };
            write!(
                md,
                "The first-order prediction is {:.2} times the lab campaign's SD of J8_x2 ({:.4}, {} trials; {noise}, while these runs are noise-free); over the nine columns RSS / campaign SD lies between {lo:.2} and {hi:.2}. ",
                rss[j] / sd[j],
                sd[j],
                camp.len()
            )?;
        }
        None => write!(
            md,
            "No lab campaign trials for El Centro / RCHP were available (two or more are needed), so the RSS is not set beside a campaign SD. "
        )?,
    }
    // The horizons: their own actuator's J2 against J8.
    let largest_root = root_d.iter().map(|d| d[j].abs()).fold(0.0, f64::max);
    let largest_horizon = horizon_d.iter().map(|d| d[j].abs()).fold(0.0, f64::max);
    let j8: Vec<usize> = (0..k)
        .filter(|i| SENSITIVITY_KEYS[*i].starts_with("J8"))
        .collect();
    let j8_max = |rows: &[Vec<f64>]| {
        rows.iter()
            .flat_map(|d| j8.iter().map(|i| d[*i].abs()))
            .fold(0.0, f64::max)
    };
    let own_j2: Vec<String> = horizon_d
        .iter()
        .enumerate()
        .map(|(i, d)| format!("{:+.4} (pe_delay_{})", d[i], i + 1))
        .collect();
    let on_j8: Vec<String> = horizon_d.iter().map(|d| format!("{:+.4}", d[j])).collect();
    write!(
        md,
        "Lengthening an extrapolation horizon by {} ms moves its own actuator's J2 by {}, but J8_x2 only by {} ({:.0} % of the largest single-root change; at most {:.4} over the four J8 columns, against {:.4} for the roots)",
        HORIZON_STEP_S * 1e3,
        own_j2.join(" and "),
        on_j8.join(" and "),
        100.0 * largest_horizon / largest_root,
        j8_max(&horizon_d),
        j8_max(&root_d)
    )?;
    if let Some((_, p8, _, _)) = paper_table2("el-centro", "RCHP")
        && largest_horizon > 0.0
    {
        let needed = (base[j] - p8[0]).abs() / largest_horizon * HORIZON_STEP_S * 1e3;
        write!(
            md,
            "; at this rate, closing the base run's gap to the paper's nominal J8_x2 ({:.4} against {:.2}) through a horizon alone would take about {needed:.1} ms",
            base[j], p8[0]
        )?;
    }
    if largest_horizon < 0.25 * largest_root {
        write!(md, ". The residual delay is not what drives J8")?;
    }
    writeln!(md, ".\n")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_sd_perturbations_keep_static_gains_as_the_uncertainty_model() {
        let nominal = PlantParameters::benchmark();
        let c = UncertaintyCoefficients::benchmark();
        let roots = one_sd_root_perturbations(&nominal, &c);
        assert_eq!(roots.len(), 9);
        let g = nominal.gains;
        let close =
            |a: [f64; 4], b: [f64; 4]| a.iter().zip(&b).all(|(x, y)| ((x - y) / y).abs() < 1e-12);
        let (z1, p1, h2, f) = (
            1.0 + c.h1_zeros,
            1.0 + c.h1_poles,
            1.0 + c.h2,
            1.0 + c.frame,
        );
        let expected = [
            [g[0] / z1, g[1] / z1, g[2], g[3]],
            [g[0] / z1, g[1] / z1, g[2], g[3]],
            [g[0] * p1, g[1] * p1, g[2], g[3]],
            [g[0] * p1, g[1] * p1, g[2], g[3]],
            [g[0], g[1], g[2] / h2, g[3]],
            [g[0], g[1], g[2], g[3] / h2],
            [g[0], g[1], g[2] * h2, g[3] * h2],
            [g[0], g[1], g[2] * h2, g[3] * h2],
            [g[0] * f * f, g[1] * f * f, g[2] * f * f, g[3] * f * f],
        ];
        for (r, e) in roots.iter().zip(expected) {
            assert!(
                close(r.plant.gains, e),
                "{}: {:?} vs {e:?}",
                r.name,
                r.plant.gains
            );
            let (d0, d) = (nominal.to_nominal().dc_gain, r.plant.to_nominal().dc_gain);
            for i in 0..2 {
                for j in 0..2 {
                    assert!(((d[i][j] - d0[i][j]) / d0[i][j]).abs() < 1e-12);
                }
            }
        }
        assert_eq!(
            roots[8].perturbed,
            vec![nominal.frame_pole[0] * f, nominal.frame_pole[1] * f]
        );
    }

    #[test]
    fn fmt_g_keeps_seven_digits() {
        assert_eq!(fmt_g(2165.2), "2165.2");
        assert_eq!(fmt_g(-753.9822368615503), "-753.9822");
        assert_eq!(fmt_g(19238000.0), "19238000");
        assert_eq!(fmt_g(0.0044497), "0.0044497");
        assert_eq!(fmt_g(1.0e9), "1.000000e9");
    }
}

// ---- the command ----

#[derive(clap::Args)]
pub struct ReproduceArgs {
    /// Report folder.
    #[arg(long, default_value = "results/reproduce")]
    out: PathBuf,
    /// Folder with the packaged FMUs and systems.
    #[arg(long, default_value = "dist")]
    dist: PathBuf,
    /// Uncertain-plant trials per record and controller (the paper: 200).
    #[arg(long, default_value_t = 200)]
    trials: usize,
    /// Configurations to run.
    #[arg(long, value_delimiter = ',', default_values = ["lab", "paper"])]
    configs: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Skip the robustness study.
    #[arg(long)]
    no_campaign: bool,
    /// Give each robustness trial its own noise seed (default: one noise realisation for all).
    #[arg(long)]
    vary_noise: bool,
    /// Skip the sensitivity study (each uncertain root moved by +1 SD; lab configuration only,
    /// about 12 El Centro runs).
    #[arg(long)]
    no_sensitivity: bool,
}

/// `marths reproduce`.
pub fn main(args: ReproduceArgs) -> Result<()> {
    let configs = args
        .configs
        .iter()
        .map(|c| match c.as_str() {
            "lab" => Ok(crate::commands::reproduce::LAB),
            "paper" => Ok(crate::commands::reproduce::PAPER),
            other => anyhow::bail!("unknown configuration '{other}' (lab, paper)"),
        })
        .collect::<Result<Vec<_>>>()?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .ok();
    let opts = crate::commands::reproduce::ReproduceOptions {
        out: args.out,
        dist: args.dist,
        trials: args.trials,
        configs,
        threads,
        no_campaign: args.no_campaign,
        vary_noise: args.vary_noise,
        no_sensitivity: args.no_sensitivity,
    };
    let started = std::time::Instant::now();
    let report = crate::commands::reproduce::reproduce(&opts, |m| {
        eprintln!("[{:>6.1} s] {m}", started.elapsed().as_secs_f64())
    })?;
    println!("report: {}", report.display());
    Ok(())
}

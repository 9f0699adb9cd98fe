//! `marths reproduce`: the paper's tables, figures and robustness study, run through the FMUs,
//! with this project's numbers beside the paper's. Two configurations: "lab" (digital controller
//! and plant at 1024 Hz) and "paper" (controller and plant at 16 x 1024 Hz, approximating the
//! paper's continuous-time Simulink loop; the target stays at 1024 Hz).
//!
//! Each section computes and returns its results as data (and writes its CSV tables); the
//! robustness study is `studies/paper.toml` run by the campaign engine ([`crate::ops::campaign`]).
//! The figures, the merged campaign folder and the report are written through a [`Writer`],
//! which the report layer implements (`crate::report::reproduce::ReportWriter`).

use crate::benchmark::metrics::{
    GLOBAL_KEYS, Metrics, TRACKING_KEYS, TrackingMetrics, tracking_metrics,
};
use crate::benchmark::mode::ControllerMode;
use crate::benchmark::paper;
use crate::benchmark::run::{
    RunSpec, apply_spec, benchmark_metrics, record_points, system_options,
};
use crate::engine::run::{Recording, run_system, write_atomic};
use crate::engine::ssp::{FmuSource, SystemDescription};
use crate::ops::campaign::merge::Collected;
use crate::ops::campaign::merge::{self, Group, MetricStats};
use crate::ops::campaign::runner::{self, RunOptions};
use crate::ops::campaign::shard::{Status, TrialLine};
use crate::ops::campaign::study::{Realisation, Shard, Study};
use crate::ops::design::DesignReport;
use anyhow::{Context, Result, bail};
use marths_benchmark::plant_parameters::{PLANT_PARAMETER_NAMES, PlantParameters};
use marths_plant_model::uncertainty::UncertaintyCoefficients;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use crate::benchmark::RECORDS;

/// The robustness study of the paper (`studies/paper.toml`), which `reproduce` runs (with its
/// options applied).
pub const PAPER_STUDY: &str = include_str!("../../studies/paper.toml");

/// A configuration of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Config {
    /// The name that labels it in tables, file names and `--configs` (`lab`, `paper`).
    pub name: &'static str,
    /// Controller and plant steps per 1/1024 s (the structures and the target stay at 1024 Hz).
    pub substeps: u32,
}

impl Config {
    /// A run of `record` with `controller` in this configuration (everything else the default).
    pub fn spec(&self, record: &str, controller: ControllerMode) -> RunSpec {
        RunSpec {
            controller,
            record: record.into(),
            substeps: self.substeps,
            ..RunSpec::default()
        }
    }
}

/// "lab": the digital controller and the plant at 1024 Hz, as in a laboratory.
pub const LAB: Config = Config {
    name: "lab",
    substeps: 1,
};
/// "paper": controller and plant at 16 x 1024 Hz, which approaches the paper's continuous loop
/// (docs/benchmark.md "How the loop is simulated").
pub const PAPER: Config = Config {
    name: "paper",
    substeps: 16,
};

/// The J7-J10 columns of the robustness study's Table 2.
pub const TABLE2_KEYS: [&str; 12] = GLOBAL_KEYS;

/// The local criteria whose maxima the robustness study reports.
pub const MAX_KEYS: [&str; 8] = [
    "J2_1", "J2_2", "J3_1", "J3_2", "J5_x", "J5_theta", "J6_x", "J6_theta",
];

/// The tracking criteria of Fig. 14.
pub const FIG14_KEYS: [&str; 4] = TRACKING_KEYS;

/// The controllers of the nominal runs and the robustness study, in the report's order, with the
/// labels the report gives them: RCHP is the paper's method exactly (eq. 17, Lagrange
/// extrapolation), not the controller's default least-squares window.
const STUDY_CONTROLLERS: [(&str, ControllerMode); 2] = [
    ("RCHP", ControllerMode::RchpLagrange),
    ("LQG", ControllerMode::Lqg),
];

/// Options of `marths reproduce`.
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    /// The report folder: report.md, its figures and CSV tables, the campaign folder.
    pub out: PathBuf,
    /// The folder with the packaged FMUs and the systems `benchmark.ssp` and `tracking.ssp`.
    pub dist: PathBuf,
    /// Uncertain plants per record and controller (at least 1).
    pub trials: usize,
    /// The configurations to run, in order ([`LAB`], [`PAPER`] or both).
    pub configs: Vec<Config>,
    /// Worker threads for the parallel runs and the robustness study.
    pub threads: usize,
    /// Skip the robustness study.
    pub no_campaign: bool,
    /// Give every robustness trial its own noise seed (1000 + trial) instead of the benchmark's
    /// one noise realisation (seed 123) for all trials.
    pub vary_noise: bool,
    /// Skip the sensitivity study (one-SD perturbations of each uncertain root, lab configuration).
    pub no_sensitivity: bool,
}

// ---- what the sections compute ----

/// Section 1: the design.
pub struct DesignSection {
    /// The design report's text.
    pub text: String,
    /// Its figures, as file names under `design/`.
    pub figures: Vec<String>,
    /// The designed extrapolation horizons (s), actuator 1 and 2.
    pub tau: Vec<f64>,
}

/// One run of Table 1.
pub struct Table1Row {
    /// The controller's label (`LQG`, `H-infinity`, `RCHP`).
    pub controller: String,
    /// Whether the sensor noise was on (Table 1's rows have it; the extra RCHP row is without).
    pub noise: bool,
    /// J1-J3 of the run.
    pub metrics: TrackingMetrics,
}

/// Table 1 in one configuration.
pub struct Table1 {
    /// The configuration.
    pub config: Config,
    /// LQG, H-infinity and RCHP with noise, then RCHP without noise.
    pub rows: Vec<Table1Row>,
    /// Fig. 10's file name.
    pub figure: String,
}

/// The nominal runs of one configuration (Table 2's nominal rows, Fig. 11-13).
pub struct Nominal {
    /// The configuration.
    pub config: Config,
    /// `(record, controller, J1-J10)` in the order of [`RECORDS`] x RCHP, LQG.
    pub runs: Vec<(String, String, Metrics)>,
    /// Fig. 11's files: `(alt text, path relative to the report)`.
    pub fig11: Vec<(String, String)>,
    /// Fig. 12's file name (synchronisation subspace plots), relative to the report.
    pub fig12: String,
    /// Fig. 13's file name (J1-J10 of the nominal runs), relative to the report.
    pub fig13: String,
}

impl Nominal {
    /// J1-J10 of a record and controller.
    pub fn metrics(&self, record: &str, controller: &str) -> Option<&Metrics> {
        self.runs
            .iter()
            .find(|(r, c, _)| r == record && c == controller)
            .map(|(_, _, m)| m)
    }
}

/// One run of the theta investigation (section 4).
pub struct ThetaRun {
    /// The configuration.
    pub config: Config,
    /// What was varied, e.g. `"RCHP, no sensor noise"`.
    pub run: String,
    /// J1-J10 of the run.
    pub metrics: Metrics,
}

/// A record and controller of the robustness study.
pub struct CampaignGroup {
    /// The record's built-in name.
    pub record: String,
    /// The controller's label (`RCHP`, `LQG`).
    pub controller: String,
    /// The nominal run's J1-J10 (when the nominal runs of this configuration exist).
    pub nominal: Option<Metrics>,
    /// Statistics of every criterion over the group's trials.
    pub stats: Group,
}

/// Our RCHP standard deviations against the paper's SD column (J7, J8, J10).
pub struct SdComparison {
    /// The largest RCHP SD: value, criterion, record.
    pub sd_max: (f64, String, String),
    /// Range of our SD / the paper's SD.
    pub ratio: (f64, f64),
    /// Largest |our SD - paper's SD|, reading the paper's SD column as absolute standard
    /// deviations (percentage points).
    pub sd_diff: f64,
    /// Largest |our SD/mean - paper's SD|, reading the paper's SD column as coefficients of
    /// variation.
    pub cv_diff: f64,
}

/// The robustness study in one configuration (section 5).
pub struct CampaignSection {
    /// The configuration.
    pub config: Config,
    /// Uncertain plants per record and controller (`--trials`).
    pub trials_per_group: usize,
    /// The groups in the order of [`RECORDS`] x RCHP, LQG.
    pub groups: Vec<CampaignGroup>,
    /// Keys of this configuration's failed trials.
    pub failed: Vec<String>,
    /// The comparison of RCHP's standard deviations with the paper's (`None` when there is
    /// nothing to compare, e.g. with fewer than two trials per group).
    pub sd: Option<SdComparison>,
    /// Fig. 14's file name.
    pub figure: String,
}

/// The run of the whole robustness study.
pub struct CampaignRun {
    /// The study's name (from `studies/paper.toml`).
    pub study: String,
    /// The study's hash (first 16 hexadecimal digits of the SHA-256 of its definition), which names
    /// the trials a campaign folder belongs to.
    pub hash: String,
    /// The campaign folder, relative to the report.
    pub folder: String,
    /// Trials run by this invocation (a rerun skips those already in the folder).
    pub ran: usize,
    /// Wall time of this invocation's trials (s).
    pub wall_s: f64,
    /// Whether every trial had its own noise seed (`--vary-noise`).
    pub vary_noise: bool,
    /// One section per configuration, in the order of the options.
    pub sections: Vec<CampaignSection>,
}

/// One row of the sensitivity table.
pub struct SensitivityRow {
    /// What the row is: `base`, `root`, `rss`, `campaign_sd` or `horizon`.
    pub kind: &'static str,
    /// The row's label in the table, e.g. `"h1_zero_1 (c = 5.5 %)"`.
    pub label: String,
    /// The changed parameter's nominal value (rad/s for a root, `[re, im]` for the frame pole
    /// pair, s for a horizon; empty for the rows that change nothing).
    pub nominal: Vec<f64>,
    /// The changed parameter's perturbed value (as `nominal`).
    pub perturbed: Vec<f64>,
    /// Values (base run, RSS, campaign SD) or changes from the base run (roots, horizons).
    pub values: Vec<f64>,
}

/// What the sensitivity numbers say about J8_x2.
pub struct SensitivityFindings {
    /// The three roots that move J8_x2 most: name and change.
    pub dominant: Vec<(String, f64)>,
    /// Their share of the sum of squares (%).
    pub share_pct: f64,
    /// The first-order prediction of J8_x2's standard deviation: the root sum of squares of its
    /// changes over the nine roots (percentage points).
    pub rss: f64,
    /// `(RSS / SD, SD, trials, RSS / SD range over the columns)` against the lab campaign.
    pub campaign: Option<(f64, f64, usize, (f64, f64))>,
    /// Per horizon (actuator 1, 2): the change of its own actuator's J2 (percentage points).
    pub own_j2: Vec<f64>,
    /// Per horizon: the change of J8_x2 (percentage points).
    pub on_j8: Vec<f64>,
    /// The largest horizon change of J8_x2 against the largest root change (%).
    pub horizon_share_pct: f64,
    /// The largest change of the four J8 columns that a horizon makes (percentage points).
    pub horizon_j8_max: f64,
    /// The largest change of the four J8 columns that a root makes (percentage points).
    pub root_j8_max: f64,
    /// `(base J8_x2, paper's, horizon change needed (ms))` to close the gap through a horizon.
    pub gap: Option<(f64, f64, f64)>,
    /// Whether the horizons move J8 far less (< 25 %) than the roots.
    pub delay_not_the_cause: bool,
}

/// Section 6: the sensitivity to each uncertain root.
pub struct Sensitivity {
    /// The criteria of the table's columns (J2_1, J2_2, J7_x, J7_theta, the four J8, J10_x2).
    pub keys: Vec<&'static str>,
    /// The table: base run, one row per root, RSS, campaign SD (if there are trials), the horizons.
    pub rows: Vec<SensitivityRow>,
    /// Runs simulated (base, roots, horizons).
    pub runs: usize,
    /// Wall time of those runs (s).
    pub wall_s: f64,
    /// The change of the extrapolation horizons (ms; 0.1).
    pub step_ms: f64,
    /// Whether the campaign it is compared with gave each trial its own noise seed.
    pub vary_noise: bool,
    /// What the numbers say about J8_x2.
    pub findings: SensitivityFindings,
}

/// Everything the report shows.
pub struct Reproduction {
    /// Section 1: the design.
    pub design: DesignSection,
    /// Section 2: Table 1, one per configuration.
    pub table1: Vec<Table1>,
    /// `(substeps, J1-J3)` of the noise-free RCHP tracking run.
    pub convergence: Vec<(u32, TrackingMetrics)>,
    /// Section 3: the nominal runs, one per configuration.
    pub nominal: Vec<Nominal>,
    /// Section 4: the theta investigation, three runs per configuration.
    pub theta: Vec<ThetaRun>,
    /// Section 5: the robustness study (`None` with `--no-campaign`).
    pub campaign: Option<CampaignRun>,
    /// Section 6: the sensitivity study (`None` with `--no-sensitivity` or without the lab
    /// configuration).
    pub sensitivity: Option<Sensitivity>,
    /// Wall time of the whole reproduction (s).
    pub elapsed_s: f64,
    /// Worker threads used.
    pub threads: usize,
}

/// What the reproduction writes besides its CSV tables and JSON: the figures, the merged
/// campaign folder and the report, each handed the data it shows.
pub trait Writer {
    /// The design's text, and its figures written into `dir` (the files written).
    fn design(&self, dir: &Path, design: &DesignReport) -> Result<(String, Vec<PathBuf>)>;
    /// Fig. 10: the tracking runs of one configuration (controller label, recording).
    fn fig10(&self, path: &Path, config: &str, runs: &[(String, Recording)]) -> Result<()>;
    /// Fig. 11: the El Centro actuator histories; `(alt text, file)` relative to `out`.
    fn fig11(
        &self,
        out: &Path,
        config: &str,
        runs: &[(String, String, Recording)],
    ) -> Result<Vec<(String, String)>>;
    /// Fig. 12: synchronisation (record, controller label, recording).
    fn fig12(&self, path: &Path, runs: &[(String, String, Recording)]) -> Result<()>;
    /// Fig. 13: the nominal metrics (record, controller label, J1-J10).
    fn fig13(&self, path: &Path, config: &str, runs: &[(String, String, Metrics)]) -> Result<()>;
    /// Fig. 14: the CDFs of the RCHP trials per record (the values of each of [`FIG14_KEYS`]).
    fn fig14(&self, path: &Path, config: &str, rchp: &[(String, Vec<Vec<f64>>)]) -> Result<()>;
    /// The merged folder of a campaign (tables, figures, report) in `out`; the files written.
    fn merged(&self, collected: &Collected, out: &Path) -> Result<Vec<PathBuf>>;
    /// The report (`report.md`) of the whole reproduction.
    fn report(&self, data: &Reproduction) -> Result<String>;
}

// ---- running ----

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

fn kobe_tracking(
    desc: &SystemDescription,
    src: &FmuSource,
    spec: &RunSpec,
) -> Result<(TrackingMetrics, Recording)> {
    let rec = run_one(desc, src, spec)?;
    let m = tracking_metrics(&rec.columns(), "target", "plant", marths_benchmark::FS_HZ)?;
    Ok((m, rec))
}

/// Runs the whole study and writes `out/report.md` with its figures and CSV tables.
pub fn reproduce(
    opts: &ReproduceOptions,
    writer: &impl Writer,
    mut log: impl FnMut(&str),
) -> Result<PathBuf> {
    let started = Instant::now();
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("creating {}", opts.out.display()))?;
    log("design");
    let design = design(opts, writer)?;
    let tracking = load(&opts.dist, "tracking.ssp")?;
    let bench = load(&opts.dist, "benchmark.ssp")?;
    let table1 = table1(opts, writer, &tracking, &mut log)?;
    log("table 1, convergence of the noise-free RCHP loop");
    let convergence = convergence(&tracking)?;
    let nominal = nominal(opts, writer, &bench, &mut log)?;
    log("theta investigation");
    let theta = theta(opts, &bench)?;
    let campaign = if opts.no_campaign {
        None
    } else {
        Some(campaign(opts, writer, &nominal, &mut log)?)
    };
    let sensitivity = if !opts.no_sensitivity && opts.configs.contains(&LAB) {
        log("sensitivity to the uncertain roots, lab");
        let trials = lab_el_centro_rchp_trials(opts)?;
        Some(sensitivity(opts, &bench, &design.tau, &trials)?)
    } else {
        None
    };
    let data = Reproduction {
        design,
        table1,
        convergence,
        nominal,
        theta,
        campaign,
        sensitivity,
        elapsed_s: started.elapsed().as_secs_f64(),
        threads: opts.threads,
    };
    let path = opts.out.join("report.md");
    write_atomic(&path, &writer.report(&data)?)?;
    Ok(path)
}

/// Section 1: the RCHP design, its figures and `design/design.json`.
fn design(opts: &ReproduceOptions, writer: &impl Writer) -> Result<DesignSection> {
    let plant = marths_controller_model::design::benchmark_plant_ss();
    let design = DesignReport::new(
        &plant,
        &marths_control::rchp::RchpSpec::paper(marths_benchmark::DT_S),
    )?;
    let dir = opts.out.join("design");
    let (text, figures) = writer.design(&dir, &design)?;
    write_atomic(
        &dir.join("design.json"),
        &serde_json::to_string_pretty(&design.to_json())?,
    )?;
    Ok(DesignSection {
        text,
        figures: figures
            .iter()
            .map(|f| f.file_name().unwrap_or_default().to_string_lossy().into())
            .collect(),
        tau: design.design.tau.clone(),
    })
}

/// Section 2: Table 1 (Kobe-driven target, nominal plant) per configuration, Fig. 10 and
/// `table1.csv`.
fn table1(
    opts: &ReproduceOptions,
    writer: &impl Writer,
    (desc, src): &(SystemDescription, FmuSource),
    log: &mut impl FnMut(&str),
) -> Result<Vec<Table1>> {
    let runs: Vec<(&str, bool, ControllerMode)> = vec![
        ("LQG", true, ControllerMode::Lqg),
        ("H-infinity", true, ControllerMode::Hinf),
        ("RCHP", true, ControllerMode::RchpLagrange),
        ("RCHP", false, ControllerMode::RchpLagrange),
    ];
    let mut tables = Vec::new();
    let mut csv = String::from("config,controller,noise,J1_1,J1_2,J2_1,J2_2,J3_1,J3_2\n");
    for cfg in &opts.configs {
        log(&format!("table 1, {}", cfg.name));
        let results: Vec<Result<(TrackingMetrics, Recording)>> = runs
            .par_iter()
            .map(|(_, noise, mode)| {
                let spec = RunSpec {
                    noise: *noise,
                    ..cfg.spec("kobe", *mode)
                };
                kobe_tracking(desc, src, &spec)
            })
            .collect();
        let mut rows = Vec::new();
        let mut noisy: Vec<(String, Recording)> = Vec::new();
        for ((label, noise, _), r) in runs.iter().zip(results) {
            let (m, rec) = r?;
            writeln!(
                csv,
                "{},{label},{noise},{},{},{},{},{},{}",
                cfg.name, m.j1_ms[0], m.j1_ms[1], m.j2[0], m.j2[1], m.j3[0], m.j3[1]
            )?;
            rows.push(Table1Row {
                controller: label.to_string(),
                noise: *noise,
                metrics: m,
            });
            if *noise {
                noisy.push((label.to_string(), rec));
            }
        }
        let figure = format!("fig10_tracking_{}.png", cfg.name);
        writer.fig10(&opts.out.join(&figure), cfg.name, &noisy)?;
        tables.push(Table1 {
            config: *cfg,
            rows,
            figure,
        });
    }
    write_atomic(&opts.out.join("table1.csv"), &csv)?;
    Ok(tables)
}

/// The noise-free RCHP tracking run at 1, 4, 16, 32 and 64 substeps.
fn convergence(
    (desc, src): &(SystemDescription, FmuSource),
) -> Result<Vec<(u32, TrackingMetrics)>> {
    [1u32, 4, 16, 32, 64]
        .par_iter()
        .map(|&n| {
            let spec = RunSpec {
                controller: ControllerMode::RchpLagrange,
                record: "kobe".into(),
                noise: false,
                substeps: n,
                ..RunSpec::default()
            };
            Ok((n, kobe_tracking(desc, src, &spec)?.0))
        })
        .collect()
}

/// Section 3: the nominal virtual RTHS per configuration, Fig. 11-13 and `nominal.csv`.
fn nominal(
    opts: &ReproduceOptions,
    writer: &impl Writer,
    (desc, src): &(SystemDescription, FmuSource),
    log: &mut impl FnMut(&str),
) -> Result<Vec<Nominal>> {
    let mut csv = String::from("config,record,controller");
    for (k, _) in Metrics::named_keys() {
        write!(csv, ",{k}")?;
    }
    csv.push('\n');
    let jobs: Vec<(&str, &str, ControllerMode)> = RECORDS
        .iter()
        .flat_map(|r| STUDY_CONTROLLERS.map(|(label, mode)| (*r, label, mode)))
        .collect();
    let mut sections = Vec::new();
    for cfg in &opts.configs {
        log(&format!("nominal vRTHS, {}", cfg.name));
        let results: Vec<Result<(Metrics, Recording)>> = jobs
            .par_iter()
            .map(|(record, _, mode)| {
                let rec = run_one(desc, src, &cfg.spec(record, *mode))?;
                Ok((benchmark_metrics(&rec)?, rec))
            })
            .collect();
        let mut runs = Vec::new();
        let mut recs: Vec<(String, String, Recording)> = Vec::new();
        for ((record, label, _), r) in jobs.iter().zip(results) {
            let (m, rec) = r?;
            write!(csv, "{},{record},{label}", cfg.name)?;
            for (_, v) in m.named() {
                write!(csv, ",{v}")?;
            }
            csv.push('\n');
            runs.push((record.to_string(), label.to_string(), m));
            recs.push((record.to_string(), label.to_string(), rec));
        }
        let fig11 = writer.fig11(&opts.out, cfg.name, &recs)?;
        let fig12 = format!("fig12_synchronisation_{}.png", cfg.name);
        writer.fig12(&opts.out.join(&fig12), &recs)?;
        let fig13 = format!("fig13_metrics_{}.png", cfg.name);
        writer.fig13(&opts.out.join(&fig13), cfg.name, &runs)?;
        sections.push(Nominal {
            config: *cfg,
            runs,
            fig11,
            fig12,
            fig13,
        });
    }
    write_atomic(&opts.out.join("nominal.csv"), &csv)?;
    Ok(sections)
}

/// Section 4: El Centro RCHP with noise, without noise, and with the Kalman estimator.
fn theta(
    opts: &ReproduceOptions,
    (desc, src): &(SystemDescription, FmuSource),
) -> Result<Vec<ThetaRun>> {
    let mut out = Vec::new();
    for cfg in &opts.configs {
        let base = cfg.spec("el-centro", ControllerMode::RchpLagrange);
        let variants: Vec<(&str, RunSpec)> = vec![
            ("RCHP, noise (nominal run)", base.clone()),
            (
                "RCHP, no sensor noise",
                RunSpec {
                    noise: false,
                    ..base.clone()
                },
            ),
            (
                "RCHP, Kalman estimator for the interface",
                RunSpec {
                    overrides: vec![("plant".into(), "estimator".into(), "1".into())],
                    ..base.clone()
                },
            ),
        ];
        let runs: Vec<Result<Metrics>> = variants
            .par_iter()
            .map(|(_, spec)| benchmark_metrics(&run_one(desc, src, spec)?))
            .collect();
        for ((label, _), m) in variants.iter().zip(runs) {
            out.push(ThetaRun {
                config: *cfg,
                run: label.to_string(),
                metrics: m?,
            });
        }
    }
    Ok(out)
}

/// The robustness study `reproduce` runs: `studies/paper.toml` with the options applied.
pub fn robustness_study(opts: &ReproduceOptions) -> Result<Study> {
    if opts.trials == 0 {
        bail!("--trials 0: give at least one trial (or --no-campaign to skip the study)");
    }
    let study = Study::parse(PAPER_STUDY, "studies/paper.toml", Path::new("."))?;
    study.modified(|d| {
        d.plants.count = opts.trials as u32;
        d.configs
            .retain(|c| opts.configs.iter().any(|k| k.name == c.name));
        if opts.vary_noise {
            d.noise.realisation = Realisation::PerTrial;
            d.noise.seed = 1000;
        }
    })
}

/// The campaign folder of the robustness study.
fn campaign_folder(opts: &ReproduceOptions) -> &'static str {
    if opts.vary_noise {
        "campaign_varied_noise"
    } else {
        "campaign"
    }
}

/// The folder of a configuration's `table2.csv`.
fn table2_dir(opts: &ReproduceOptions, cfg: &Config) -> PathBuf {
    opts.out.join(if opts.vary_noise {
        format!("campaign_{}_varied_noise", cfg.name)
    } else {
        format!("campaign_{}", cfg.name)
    })
}

/// Section 5: the robustness study through the campaign engine (whole, resumable, merged into
/// `campaign/summary/`), Table 2's statistics and Fig. 14 per configuration, `table2.csv`.
fn campaign(
    opts: &ReproduceOptions,
    writer: &impl Writer,
    nominal: &[Nominal],
    log: &mut impl FnMut(&str),
) -> Result<CampaignRun> {
    let study = robustness_study(opts)?;
    let folder = campaign_folder(opts);
    let dir = opts.out.join(folder);
    log(&format!(
        "robustness study '{}' ({} trials) in {}",
        study.name,
        study.len(),
        dir.display()
    ));
    let summary = runner::run(
        &study,
        &RunOptions {
            dir: dir.clone(),
            shard: Shard::WHOLE,
            threads: opts.threads,
            quiet: false,
            dist: opts.dist.clone(),
            reference_cache: true,
        },
    )?;
    log(&summary.line());
    let collected = merge::collect(std::slice::from_ref(&dir))?;
    writer.merged(&collected, &dir.join("summary"))?;
    let groups = merge::groups(&collected);
    let mut sections = Vec::new();
    for cfg in &opts.configs {
        sections.push(campaign_section(
            opts,
            writer,
            cfg,
            &collected.trials,
            &groups,
            nominal,
        )?);
    }
    Ok(CampaignRun {
        study: study.name.clone(),
        hash: study.hash.clone(),
        folder: folder.into(),
        ran: summary.ran,
        wall_s: summary.wall_s,
        vary_noise: opts.vary_noise,
        sections,
    })
}

fn campaign_section(
    opts: &ReproduceOptions,
    writer: &impl Writer,
    cfg: &Config,
    trials: &[TrialLine],
    groups: &[Group],
    nominal: &[Nominal],
) -> Result<CampaignSection> {
    let nominal = nominal.iter().find(|n| n.config == *cfg);
    let mut out = Vec::new();
    for record in RECORDS {
        for (label, mode) in STUDY_CONTROLLERS {
            let g = groups
                .iter()
                .find(|g| {
                    g.config == cfg.name && g.record == record && g.controller == mode.label()
                })
                .with_context(|| format!("the study has no group {}/{record}/{label}", cfg.name))?;
            out.push(CampaignGroup {
                record: record.into(),
                controller: label.into(),
                nominal: nominal.and_then(|n| n.metrics(record, label)).copied(),
                stats: g.clone(),
            });
        }
    }
    let mut csv = String::from("config,record,controller,metric,nominal,mean,sd,cv,min,max,n\n");
    for g in &out {
        for key in TABLE2_KEYS {
            let s = g.stats.stats(key).expect("every criterion");
            let n = nominal_value(g.nominal.as_ref(), key);
            writeln!(
                csv,
                "{},{},{},{key},{n},{},{},{},{},{},{}",
                cfg.name, g.record, g.controller, s.mean, s.sd, s.cv, s.min, s.max, s.n
            )?;
        }
    }
    let dir = table2_dir(opts, cfg);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    write_atomic(&dir.join("table2.csv"), &csv)?;
    let failed = out
        .iter()
        .flat_map(|g| g.stats.ids.iter())
        .filter(|&&i| trials[i].status == Status::Failed)
        .map(|&i| trials[i].key.clone())
        .collect();
    let sd = sd_comparison(&out);
    let figure = format!("fig14_cdf_{}.png", cfg.name);
    let rchp: Vec<(String, Vec<Vec<f64>>)> = out
        .iter()
        .filter(|g| g.controller == "RCHP")
        .map(|g| {
            let values = FIG14_KEYS
                .iter()
                .map(|k| {
                    g.stats
                        .ids
                        .iter()
                        .map(|&i| &trials[i])
                        .filter(|t| t.status == Status::Ok)
                        .map(|t| t.metric(k))
                        .collect()
                })
                .collect();
            (g.record.clone(), values)
        })
        .collect();
    writer.fig14(&opts.out.join(&figure), cfg.name, &rchp)?;
    Ok(CampaignSection {
        config: *cfg,
        trials_per_group: opts.trials,
        groups: out,
        failed,
        sd,
        figure,
    })
}

/// A criterion of a nominal run (NaN without one).
pub fn nominal_value(m: Option<&Metrics>, key: &str) -> f64 {
    m.and_then(|m| m.named().into_iter().find(|(k, _)| k == key))
        .map_or(f64::NAN, |(_, v)| v)
}

/// Our RCHP standard deviations against the paper's SD column, read as absolute standard
/// deviations and as coefficients of variation (J7, J8, J10; J9 left out). `None` with fewer
/// than two trials per group.
fn sd_comparison(groups: &[CampaignGroup]) -> Option<SdComparison> {
    let mut largest: Option<(f64, String, String)> = None;
    let mut vs_paper: Vec<(f64, f64, f64)> = Vec::new();
    for g in groups.iter().filter(|g| g.controller == "RCHP") {
        let paper = paper::table2_rchp_sd(&g.record);
        for (i, key) in TABLE2_KEYS.iter().enumerate() {
            let s: &MetricStats = g.stats.stats(key).expect("every criterion");
            if !s.sd.is_finite() {
                continue;
            }
            if largest.as_ref().is_none_or(|(v, _, _)| s.sd > *v) {
                largest = Some((s.sd, key.to_string(), g.record.clone()));
            }
            if let Some(p) = paper
                && !key.starts_with("J9")
                && s.cv.is_finite()
            {
                vs_paper.push((s.sd, s.cv, p[i]));
            }
        }
    }
    let range = |v: &mut dyn Iterator<Item = f64>| {
        v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        })
    };
    let ratio = range(
        &mut vs_paper
            .iter()
            .filter(|(_, _, p)| *p > 0.0)
            .map(|(sd, _, p)| sd / p),
    );
    let (_, sd_diff) = range(&mut vs_paper.iter().map(|(sd, _, p)| (sd - p).abs()));
    let (_, cv_diff) = range(&mut vs_paper.iter().map(|(_, cv, p)| (cv - p).abs()));
    let sd_max = largest.filter(|_| ratio.0.is_finite() && cv_diff.is_finite())?;
    Some(SdComparison {
        sd_max,
        ratio,
        sd_diff,
        cv_diff,
    })
}

/// The lab campaign's El Centro RCHP trials that ran, in ID order, from this run's campaign
/// folder (none when it holds another study or nothing).
fn lab_el_centro_rchp_trials(opts: &ReproduceOptions) -> Result<Vec<TrialLine>> {
    let Ok(study) = robustness_study(opts) else {
        return Ok(Vec::new());
    };
    let dir = opts.out.join(campaign_folder(opts));
    let trials = match merge::read_trials(&dir, &study) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("sensitivity: no campaign trials to compare with ({e:#})");
            return Ok(Vec::new());
        }
    };
    Ok(trials
        .into_iter()
        .filter(|t| {
            let trial = study.trial(t.id);
            let d = &study.definition;
            t.status == Status::Ok
                && d.configs[trial.config].name == LAB.name
                && d.records[trial.record].name == "el-centro"
                && study.controller(&trial) == ControllerMode::RchpLagrange
        })
        .collect())
}

// ---- section 6: sensitivity ----

/// The metrics of the sensitivity study: each actuator's J2, J7 and J8 of the interface and the
/// substructure, and J10 of x2.
const SENSITIVITY_KEYS: [&str; 9] = {
    let (t, g) = (TRACKING_KEYS, GLOBAL_KEYS);
    [t[0], t[1], g[0], g[1], g[2], g[3], g[4], g[5], g[8]]
};

/// The change of the extrapolation horizons in the sensitivity study (s).
const HORIZON_STEP_S: f64 = 1e-4;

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
    /// The root's nominal value (rad/s; `[re, im]` for the frame pole pair).
    pub nominal: Vec<f64>,
    /// The root's perturbed value `nominal (1 + c)` (as `nominal`).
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

/// One run of the sensitivity study.
struct SensitivityCase {
    label: String,
    nominal: Vec<f64>,
    perturbed: Vec<f64>,
    overrides: Vec<(String, String, String)>,
}

fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.map(f64::abs).fold(0.0, f64::max)
}

/// Section 6: the change of the global metrics when each uncertain root moves by +1 SD (lab
/// configuration, El Centro, RCHP, no noise), their first-order RSS against the lab campaign's
/// SD, and the effect of a 0.1 ms longer extrapolation horizon; writes `sensitivity.csv`.
fn sensitivity(
    opts: &ReproduceOptions,
    (desc, src): &(SystemDescription, FmuSource),
    tau: &[f64],
    lab_trials: &[TrialLine],
) -> Result<Sensitivity> {
    let started = Instant::now();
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
                controller: ControllerMode::RchpLagrange,
                record: "el-centro".into(),
                scale: marths_benchmark::DEFAULT_INTENSITY,
                uncertain: false,
                noise: false,
                substeps: LAB.substeps,
                overrides: case.overrides.clone(),
                ..RunSpec::default()
            };
            let m = benchmark_metrics(&run_one(desc, src, &spec)?)?.named();
            Ok(SENSITIVITY_KEYS
                .iter()
                .map(|k| m.iter().find(|(n, _)| n == k).map_or(f64::NAN, |(_, v)| *v))
                .collect())
        })
        .collect();
    let values: Vec<Vec<f64>> = results.into_iter().collect::<Result<_>>()?;
    let base = values[0].clone();
    let delta =
        |row: &Vec<f64>| -> Vec<f64> { row.iter().zip(&base).map(|(v, b)| v - b).collect() };
    let root_d: Vec<Vec<f64>> = values[1..=roots.len()].iter().map(delta).collect();
    let horizon_d: Vec<Vec<f64>> = values[roots.len() + 1..].iter().map(delta).collect();
    let k = SENSITIVITY_KEYS.len();
    let rss: Vec<f64> = (0..k)
        .map(|j| root_d.iter().map(|d| d[j] * d[j]).sum::<f64>().sqrt())
        .collect();
    let campaign_sd: Option<Vec<f64>> = (lab_trials.len() > 1).then(|| {
        SENSITIVITY_KEYS
            .iter()
            .map(|key| {
                let v: Vec<f64> = lab_trials.iter().map(|t| t.metric(key)).collect();
                MetricStats::of(&v).sd
            })
            .collect()
    });
    let wall_s = started.elapsed().as_secs_f64();

    // The table (and sensitivity.csv), row by row.
    let mut rows = vec![SensitivityRow {
        kind: "base",
        label: "base run".into(),
        nominal: vec![],
        perturbed: vec![],
        values: base.clone(),
    }];
    for (case, d) in cases[1..=roots.len()].iter().zip(&root_d) {
        rows.push(SensitivityRow {
            kind: "root",
            label: case.label.clone(),
            nominal: case.nominal.clone(),
            perturbed: case.perturbed.clone(),
            values: d.clone(),
        });
    }
    rows.push(SensitivityRow {
        kind: "rss",
        label: "RSS (first-order SD prediction)".into(),
        nominal: vec![],
        perturbed: vec![],
        values: rss.clone(),
    });
    if let Some(sd) = &campaign_sd {
        rows.push(SensitivityRow {
            kind: "campaign_sd",
            label: format!("campaign SD ({} lab trials)", lab_trials.len()),
            nominal: vec![],
            perturbed: vec![],
            values: sd.clone(),
        });
    }
    for (case, d) in cases[roots.len() + 1..].iter().zip(&horizon_d) {
        rows.push(SensitivityRow {
            kind: "horizon",
            label: case.label.clone(),
            nominal: case.nominal.clone(),
            perturbed: case.perturbed.clone(),
            values: d.clone(),
        });
    }
    write_atomic(&opts.out.join("sensitivity.csv"), &sensitivity_csv(&rows))?;

    // What the numbers say, for J8_x2.
    let j = SENSITIVITY_KEYS
        .iter()
        .position(|k| *k == "J8_x2")
        .expect("J8_x2");
    let mut order: Vec<usize> = (0..roots.len()).collect();
    order.sort_by(|a, b| root_d[*b][j].abs().total_cmp(&root_d[*a][j].abs()));
    let top = &order[..3.min(order.len())];
    let share_pct = 100.0 * top.iter().map(|i| root_d[*i][j].powi(2)).sum::<f64>() / rss[j].powi(2);
    let campaign = campaign_sd.as_ref().map(|sd| {
        let ratios: Vec<f64> = rss
            .iter()
            .zip(sd)
            .map(|(r, s)| r / s)
            .filter(|x| x.is_finite())
            .collect();
        let range = ratios
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(*x), b.max(*x))
            });
        (rss[j] / sd[j], sd[j], lab_trials.len(), range)
    });
    let largest_root = max_abs(root_d.iter().map(|d| d[j]));
    let largest_horizon = max_abs(horizon_d.iter().map(|d| d[j]));
    let j8: Vec<usize> = (0..k)
        .filter(|i| SENSITIVITY_KEYS[*i].starts_with("J8"))
        .collect();
    let j8_max = |rows: &[Vec<f64>]| max_abs(rows.iter().flat_map(|d| j8.iter().map(|i| d[*i])));
    // The paper's J8 x2 (index 2 of its Table 2 columns).
    let gap = paper::table2_nominal("el-centro", "RCHP")
        .filter(|_| largest_horizon > 0.0)
        .map(|p| {
            let needed = (base[j] - p[2]).abs() / largest_horizon * HORIZON_STEP_S * 1e3;
            (base[j], p[2], needed)
        });
    let findings = SensitivityFindings {
        dominant: top
            .iter()
            .map(|i| (roots[*i].name.clone(), root_d[*i][j]))
            .collect(),
        share_pct,
        rss: rss[j],
        campaign,
        own_j2: horizon_d.iter().enumerate().map(|(i, d)| d[i]).collect(),
        on_j8: horizon_d.iter().map(|d| d[j]).collect(),
        horizon_share_pct: 100.0 * largest_horizon / largest_root,
        horizon_j8_max: j8_max(&horizon_d),
        root_j8_max: j8_max(&root_d),
        gap,
        delay_not_the_cause: largest_horizon < 0.25 * largest_root,
    };
    Ok(Sensitivity {
        keys: SENSITIVITY_KEYS.to_vec(),
        rows,
        runs: cases.len(),
        wall_s,
        step_ms: HORIZON_STEP_S * 1e3,
        vary_noise: opts.vary_noise,
        findings,
    })
}

/// `sensitivity.csv`: kind, parameter, nominal and perturbed values (`;`-separated), the values.
fn sensitivity_csv(rows: &[SensitivityRow]) -> String {
    let mut csv = format!(
        "kind,parameter,nominal,perturbed,{}\n",
        SENSITIVITY_KEYS.join(",")
    );
    let join = |v: &[f64], sep: &str| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(sep)
    };
    for r in rows {
        let _ = writeln!(
            csv,
            "{},\"{}\",{},{},{}",
            r.kind,
            r.label.replace('"', "\"\""),
            join(&r.nominal, ";"),
            join(&r.perturbed, ";"),
            join(&r.values, ",")
        );
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sensitivity_label_with_commas_and_quotes_stays_one_field() {
        let row = SensitivityRow {
            kind: "horizon",
            label: "pe_delay_1 (s), +0.1 ms \"x\"".into(),
            nominal: vec![0.004, 0.005],
            perturbed: vec![0.0041, 0.0051],
            values: vec![0.5; SENSITIVITY_KEYS.len()],
        };
        let csv = sensitivity_csv(&[row]);
        let line = csv.lines().nth(1).unwrap();
        assert!(
            line.starts_with("horizon,\"pe_delay_1 (s), +0.1 ms \"\"x\"\"\",0.004;0.005,"),
            "{line}"
        );
        // Outside the quoted label, the row has as many commas as the header.
        let (_, rest) = line.rsplit_once('"').unwrap();
        let header = csv.lines().next().unwrap();
        assert_eq!(rest.matches(',').count() + 1, header.matches(',').count());
    }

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
    fn the_paper_study_is_what_the_old_campaign_ran() {
        let opts = ReproduceOptions {
            out: "unused".into(),
            dist: "unused".into(),
            trials: 200,
            configs: vec![LAB, PAPER],
            threads: 1,
            no_campaign: false,
            vary_noise: false,
            no_sensitivity: false,
        };
        let s = robustness_study(&opts).unwrap();
        assert_eq!(s.len(), 2400);
        let d = &s.definition;
        let configs: Vec<(&str, u32)> = d
            .configs
            .iter()
            .map(|c| (c.name.as_str(), c.substeps))
            .collect();
        assert_eq!(configs, vec![(LAB.name, 1), (PAPER.name, PAPER.substeps)]);
        // The keys: config/record/controller/seed, seeds 0.. (RCHP as the paper writes it)
        assert_eq!(s.key(&s.trial(0)), "lab/el-centro/RCHP-Lagrange/0");
        assert_eq!(s.key(&s.trial(399)), "lab/el-centro/LQG/199");
        assert_eq!(s.key(&s.trial(2399)), "paper/morgan-hill/LQG/199");
        let t = s.trial(1834);
        let (spec, points) = s.run_spec(&t);
        let old = RunSpec {
            controller: ControllerMode::Lqg,
            record: "kobe".into(),
            uncertain: true,
            plant_seed: 34,
            substeps: PAPER.substeps,
            ..RunSpec::default()
        };
        assert_eq!(s.key(&t), "paper/kobe/LQG/34");
        assert_eq!(format!("{spec:?}"), format!("{old:?}"));
        assert_eq!(
            points,
            record_points("kobe", marths_benchmark::DT_S).unwrap()
        );
        // --configs paper --trials 20 --vary-noise
        let varied = robustness_study(&ReproduceOptions {
            trials: 20,
            configs: vec![PAPER],
            vary_noise: true,
            ..opts
        })
        .unwrap();
        let t = varied.trial(7);
        assert_eq!(varied.key(&t), "paper/el-centro/RCHP-Lagrange/7");
        assert_eq!((t.plant_seed, t.noise_seed), (7, 1007));
        assert_ne!(varied.hash, s.hash);
    }
}

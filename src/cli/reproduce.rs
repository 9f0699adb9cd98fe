//! `marths reproduce`: the paper's tables, figures and robustness study, run through the FMUs,
//! into a Markdown report with this project's numbers beside the paper's.

use crate::ops::reproduce::{LAB, PAPER, ReproduceOptions, reproduce, robustness_study};
use crate::report::reproduce::ReportWriter;
use anyhow::{Result, bail};
use std::path::PathBuf;
use std::time::Instant;

/// The arguments of `marths reproduce`.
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
            "lab" => Ok(LAB),
            "paper" => Ok(PAPER),
            other => bail!("unknown configuration '{other}' (lab, paper)"),
        })
        .collect::<Result<Vec<_>>>()?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .ok();
    let opts = ReproduceOptions {
        out: args.out,
        dist: args.dist,
        trials: args.trials,
        configs,
        threads,
        no_campaign: args.no_campaign,
        vary_noise: args.vary_noise,
        no_sensitivity: args.no_sensitivity,
    };
    if !opts.no_campaign {
        // Check the options before the first run, not after minutes of them.
        robustness_study(&opts)?;
    }
    let started = Instant::now();
    let report = reproduce(&opts, &ReportWriter, |m| {
        eprintln!("[{:>6.1} s] {m}", started.elapsed().as_secs_f64())
    })?;
    println!("report: {}", report.display());
    Ok(())
}

//! `marths campaign`: a robustness study from a study file, whole or as one shard of N, into a
//! campaign folder that survives being killed; `marths campaign merge` checks and summarises the
//! folders of all shards. See `docs/campaign.md`.

use crate::ops::campaign::study::{Shard, Study};
use crate::ops::campaign::{merge, runner, shard};
use crate::report;
use anyhow::Result;
use clap::{Args, Subcommand};
use std::path::PathBuf;

/// The arguments of `marths campaign`: a run of a study, or `merge`.
#[derive(Args)]
#[command(
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    after_help = include_str!("help/campaign.txt").trim_end()
)]
pub struct CampaignArgs {
    #[command(subcommand)]
    command: Option<CampaignCommand>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand)]
enum CampaignCommand {
    /// Check that the folders hold every trial of one study exactly once and write summary.csv,
    /// trials.csv, CDF figures and report.md, the same bytes for any sharding.
    Merge(MergeArgs),
}

#[derive(Args)]
struct RunArgs {
    /// The study file (TOML; see studies/ and docs/campaign.md).
    #[arg(value_name = "STUDY.toml", required = true)]
    study: Option<PathBuf>,
    /// The campaign folder: study.json and one trial file per shard (JSON lines).
    #[arg(long, value_name = "DIR", required = true)]
    out: Option<PathBuf>,
    /// Run only shard K of N (0-based): the trials whose ID leaves remainder K when divided by N.
    #[arg(long, value_name = "K/N", default_value = "0/1")]
    shard: Shard,
    /// Worker threads, one trial each (default: all cores).
    #[arg(long, value_name = "T")]
    threads: Option<usize>,
    /// No progress bar (or, when stderr is not a terminal, no progress lines).
    #[arg(long)]
    quiet: bool,
    /// Folder with the packaged FMUs and benchmark.ssp.
    #[arg(long, default_value = "dist")]
    dist: PathBuf,
    /// Run the reference structure inside every trial instead of once per record and shard
    /// (the same numbers, slower; for checking).
    #[arg(long)]
    no_reference_cache: bool,
}

#[derive(Args)]
struct MergeArgs {
    /// Campaign folders (of the whole study or of its shards, in any order).
    #[arg(value_name = "DIR", required = true)]
    dirs: Vec<PathBuf>,
    /// Output folder (may be one of the campaign folders).
    #[arg(long, value_name = "OUT")]
    out: PathBuf,
}

/// `marths campaign`.
pub fn main(args: CampaignArgs) -> Result<()> {
    match args.command {
        Some(CampaignCommand::Merge(m)) => {
            let collected = merge::collect(&m.dirs)?;
            let files = report::campaign::write_merged(&collected, &m.out)?;
            let failed = collected
                .trials
                .iter()
                .filter(|t| t.status == shard::Status::Failed)
                .count();
            println!(
                "merged {} trials of study '{}' ({failed} failed) into {}: {} files",
                collected.trials.len(),
                collected.study.name,
                m.out.display(),
                files.len()
            );
            Ok(())
        }
        None => {
            let r = args.run;
            let study_path = r.study.expect("required by clap");
            let study = Study::load(&study_path)?;
            let threads = r
                .threads
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            if threads == 0 {
                anyhow::bail!("--threads 0: give at least one thread");
            }
            let opts = runner::RunOptions {
                dir: r.out.expect("required by clap"),
                shard: r.shard,
                threads,
                quiet: r.quiet,
                dist: r.dist,
                reference_cache: !r.no_reference_cache,
            };
            let summary = runner::run(&study, &opts)?;
            eprintln!("{}", summary.line());
            if summary.failed > 0 {
                eprintln!(
                    "{} trials failed; their errors are in {} (the study went on)",
                    summary.failed,
                    summary.file.display()
                );
            }
            Ok(())
        }
    }
}

//! `marths bench`: the FMUs, the master and the whole bench measured against the real-time budget
//! and against the peers.

use crate::engine::run::write_atomic;
use crate::ops::bench::{BenchOptions, run_bench_with};
use crate::report;
use anyhow::Result;
use std::path::PathBuf;
use std::time::Instant;

/// The arguments of `marths bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// A short smoke-test configuration (5 s records, fewer repeats, one 4 s round of peers).
    #[arg(long)]
    quick: bool,
    /// Also write the report as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// The benchmark system; (a) loads its FMUs from the same folder.
    #[arg(long, default_value = "dist/benchmark.ssp", value_name = "FILE")]
    system: PathBuf,
    /// Skip the peers (the Python loops, libcosim and Ecos, and the Rust master beside them).
    #[arg(long)]
    no_peers: bool,
    /// Rounds of peers (each peer once per round).
    #[arg(long, value_name = "N")]
    peer_rounds: Option<usize>,
    /// Python interpreter for the peers (default: .venv/bin/python, set up by scripts/setup.sh).
    #[arg(long, value_name = "FILE")]
    python: Option<PathBuf>,
    /// Length of the paced real-time run in seconds (0 skips it).
    #[arg(long, value_name = "S")]
    realtime: Option<f64>,
    /// Campaign trials per thread count.
    #[arg(long, value_name = "K")]
    trials: Option<usize>,
}

/// `marths bench`.
pub fn main(args: BenchArgs) -> Result<()> {
    let mut opts = if args.quick {
        BenchOptions::quick()
    } else {
        BenchOptions::default()
    };
    opts.fmu_dir = match args.system.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    opts.system = args.system;
    if args.no_peers {
        opts.peers = None;
    }
    if let Some(p) = &mut opts.peers {
        if let Some(n) = args.peer_rounds {
            p.rounds = n;
        }
        if let Some(py) = args.python {
            p.python = Some(py);
        }
    }
    if let Some(s) = args.realtime {
        opts.realtime_s = s;
    }
    if let Some(k) = args.trials {
        opts.trials = k;
    }
    let started = Instant::now();
    let report = run_bench_with(&opts, |m| {
        eprintln!("[{:>6.1} s] {m}", started.elapsed().as_secs_f64())
    })?;
    print!("{}", report::bench::bench_text(&report)?);
    if let Some(p) = args.json {
        write_atomic(&p, &serde_json::to_string_pretty(&report.to_json())?)?;
        println!("report: {}", p.display());
    }
    Ok(())
}

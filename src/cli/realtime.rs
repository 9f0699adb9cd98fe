//! `marths realtime`: the benchmark system paced to the wall clock, with its deadline misses and
//! step latencies.

use crate::benchmark::run::RunSpec;
use crate::engine::pacing::DEFAULT_SPIN;
use crate::engine::run::write_atomic;
use crate::ops::realtime::{DEFAULT_SEGMENT_S, RealtimeSpec, RtOptions, run_session};
use crate::report;
use anyhow::{Result, bail};
use std::path::PathBuf;
use std::time::Duration;

/// The arguments of `marths realtime`.
#[derive(clap::Args)]
pub struct RealtimeArgs {
    /// Seconds of paced steps (per mode with --compare). Past the record's end the structures
    /// hold its last acceleration.
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    duration: f64,
    /// System to run.
    #[arg(long, default_value = "dist/benchmark.ssp", value_name = "FILE")]
    system: PathBuf,
    /// Run the pacing thread in the SCHED_FIFO class at this priority (1-99; needs CAP_SYS_NICE or
    /// an RLIMIT_RTPRIO of at least PRIORITY).
    #[arg(long, value_name = "PRIORITY")]
    fifo: Option<i32>,
    /// Lock all memory of the process (mlockall MCL_CURRENT | MCL_FUTURE; needs CAP_IPC_LOCK or a
    /// large enough RLIMIT_MEMLOCK).
    #[arg(long)]
    lock_memory: bool,
    /// Pin the pacing thread to this CPU.
    #[arg(long, value_name = "N")]
    cpu: Option<usize>,
    /// Run even if an option is refused (with a warning; the report says what was in effect).
    /// Without it a refused option is an error.
    #[arg(long)]
    best_effort: bool,
    /// Alternate segments without and with the options and report both.
    #[arg(long)]
    compare: bool,
    /// Length of each --compare segment (at most the record's length).
    #[arg(long, default_value_t = DEFAULT_SEGMENT_S, value_name = "S")]
    segment: f64,
    /// Busy-wait window before each release, microseconds.
    #[arg(long, default_value_t = DEFAULT_SPIN.as_micros() as u64, value_name = "US")]
    spin_us: u64,
    /// Also write the session as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

fn points_of(what: &str, s: f64) -> Result<usize> {
    if !(s.is_finite() && s > 0.0) {
        bail!("{what} {s}: must be a positive number of seconds");
    }
    Ok(((s / marths_benchmark::DT_S).round() as usize).max(1))
}

/// `marths realtime`.
pub fn main(args: RealtimeArgs) -> Result<()> {
    let spec = RealtimeSpec {
        system: args.system,
        run: RunSpec::default(),
        points: points_of("--duration", args.duration)?,
        spin: Duration::from_micros(args.spin_us),
        options: RtOptions {
            fifo_priority: args.fifo,
            lock_memory: args.lock_memory,
            cpu: args.cpu,
        },
        compare: args.compare,
        segment_points: points_of("--segment", args.segment)?,
        best_effort: args.best_effort,
    };
    let session = run_session(&spec, |w| eprintln!("warning: {w}; running without it"))?;
    print!("{}", report::bench::realtime_text(&session)?);
    if let Some(p) = args.json {
        write_atomic(&p, &serde_json::to_string_pretty(&session.to_json())?)?;
        println!("session: {}", p.display());
    }
    Ok(())
}

//! Real-time mode: steps a [`System`] paced to the wall clock (1024 Hz for the benchmark), as a
//! real-time hybrid simulation must, and measures how well it keeps up.
//!
//! Step `k` (k = 0, 1, ...) is *released* at the absolute instant `t0 + k * period` and its
//! *deadline* is the next release, `t0 + (k + 1) * period`: the command computed in the step must
//! be ready before the next sample. Releases are computed from `t0` every time (never "now +
//! period"), so lateness in one step never shifts the schedule: no drift accumulates. A step
//! that is released late (its predecessor overran) starts at once, nothing is skipped, and the
//! following steps catch up on the same absolute schedule.
//!
//! Waiting: `std::thread::sleep` until `spin` before the release (default 100 us; sleeping on a
//! busy VM can overshoot by tens of microseconds), then a busy-wait (`spin_loop`) to the release.
//!
//! Measured per step (nanoseconds, into buffers allocated before the loop, so the pacing loop
//! itself allocates nothing): the *start lateness* (step start - release: wake-up jitter) and
//! the *latency* (step completion - release). A *deadline miss* is a step completed after its
//! deadline (latency > period).
//!
//! Not done here (needs privileges or OS set-up, see docs/performance.md): SCHED_FIFO priority,
//! CPU isolation/pinning, locked memory.

use crate::engine::cosim::System;
use crate::engine::run::{RunSpec, apply_spec, record_points, system_options};
use crate::engine::ssp::SystemDescription;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Default busy-wait window before each release.
pub const DEFAULT_SPIN: Duration = Duration::from_micros(100);

/// Order statistics of a set of durations (seconds). Percentiles are nearest-rank.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    pub n: usize,
    pub min_s: f64,
    pub mean_s: f64,
    pub median_s: f64,
    pub p99_s: f64,
    pub p999_s: f64,
    pub max_s: f64,
}

impl Stats {
    /// Statistics of durations in nanoseconds; sorts `ns` in place (no allocation).
    pub fn from_ns(ns: &mut [u64]) -> Self {
        if ns.is_empty() {
            return Self::default();
        }
        ns.sort_unstable();
        let n = ns.len();
        let at = |q: f64| -> f64 {
            let rank = (q * n as f64).ceil() as usize;
            ns[rank.clamp(1, n) - 1] as f64 * 1e-9
        };
        let sum: u128 = ns.iter().map(|&v| v as u128).sum();
        Self {
            n,
            min_s: ns[0] as f64 * 1e-9,
            mean_s: sum as f64 / n as f64 * 1e-9,
            median_s: at(0.5),
            p99_s: at(0.99),
            p999_s: at(0.999),
            max_s: ns[n - 1] as f64 * 1e-9,
        }
    }

    /// Statistics of durations in seconds (sorts a copy).
    pub fn from_secs(values: &[f64]) -> Self {
        let mut ns: Vec<u64> = values
            .iter()
            .map(|&s| (s * 1e9).round().max(0.0) as u64)
            .collect();
        Self::from_ns(&mut ns)
    }

    pub fn to_json(self) -> serde_json::Value {
        serde_json::json!({
            "n": self.n,
            "min_s": self.min_s,
            "mean_s": self.mean_s,
            "median_s": self.median_s,
            "p99_s": self.p99_s,
            "p999_s": self.p999_s,
            "max_s": self.max_s,
        })
    }
}

/// The outcome of a paced run.
#[derive(Debug, Clone, PartialEq)]
pub struct RealtimeReport {
    /// Steps taken.
    pub points: usize,
    pub period_s: f64,
    /// Busy-wait window before each release.
    pub spin_s: f64,
    /// Steps completed after their deadline (latency > period).
    pub misses: usize,
    /// Longest run of consecutive misses.
    pub max_consecutive_misses: usize,
    /// Step completion - release.
    pub latency: Stats,
    /// Step start - release (wake-up jitter plus any backlog).
    pub start_lateness: Stats,
    /// Wall time from the first release to the last completion.
    pub wall_s: f64,
    /// Last step's completion - its deadline (negative: finished early); near -period + latency
    /// when the schedule did not drift.
    pub final_lag_s: f64,
}

impl RealtimeReport {
    pub fn miss_ratio(&self) -> f64 {
        if self.points == 0 {
            0.0
        } else {
            self.misses as f64 / self.points as f64
        }
    }

    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "points": self.points,
            "period_s": self.period_s,
            "spin_s": self.spin_s,
            "misses": self.misses,
            "miss_ratio": self.miss_ratio(),
            "max_consecutive_misses": self.max_consecutive_misses,
            "latency": self.latency.to_json(),
            "start_lateness": self.start_lateness.to_json(),
            "wall_s": self.wall_s,
            "final_lag_s": self.final_lag_s,
        })
    }

    /// Human-readable summary.
    pub fn table(&self) -> String {
        let us = |s: f64| s * 1e6;
        format!(
            "real time: {} steps at {:.1} Hz ({:.2} s wall), spin window {:.0} us\n\
             deadline misses: {} ({:.4} %), longest run {}\n\
             latency (release -> step done): median {:.2} us, p99 {:.2} us, p99.9 {:.2} us, max {:.2} us\n\
             start lateness (release -> step start): median {:.2} us, p99 {:.2} us, p99.9 {:.2} us, max {:.2} us\n",
            self.points,
            1.0 / self.period_s,
            self.wall_s,
            us(self.spin_s),
            self.misses,
            100.0 * self.miss_ratio(),
            self.max_consecutive_misses,
            us(self.latency.median_s),
            us(self.latency.p99_s),
            us(self.latency.p999_s),
            us(self.latency.max_s),
            us(self.start_lateness.median_s),
            us(self.start_lateness.p99_s),
            us(self.start_lateness.p999_s),
            us(self.start_lateness.max_s),
        )
    }
}

/// Takes `points` steps of `sys`, step k released at `t0 + k * period` (t0: one period after the
/// call), and reports deadline misses and the latency distribution.
pub fn run_realtime(sys: &mut System, points: usize, period: Duration) -> Result<RealtimeReport> {
    run_realtime_with(sys, points, period, DEFAULT_SPIN, |_, _| Ok(()))
}

/// [`run_realtime`] with a chosen busy-wait window and a callback run after each step (with the
/// step index and the system, e.g. to copy outputs into a preallocated buffer). The callback runs
/// after the completion time is taken: its cost counts only if it delays a later step.
pub fn run_realtime_with(
    sys: &mut System,
    points: usize,
    period: Duration,
    spin: Duration,
    mut after_step: impl FnMut(usize, &System) -> Result<()>,
) -> Result<RealtimeReport> {
    if period.is_zero() {
        bail!("real-time period must be > 0");
    }
    if u32::try_from(points).is_err() {
        bail!("{points} real-time steps: at most {} per run", u32::MAX);
    }
    let period_ns = period.as_nanos() as u64;
    // Preallocated: pushing within capacity never allocates.
    let mut latency: Vec<u64> = Vec::with_capacity(points);
    let mut lateness: Vec<u64> = Vec::with_capacity(points);
    let mut misses = 0usize;
    let mut run = 0usize;
    let mut max_run = 0usize;
    let t0 = Instant::now() + period;
    let mut last_done = t0;
    for k in 0..points {
        // Absolute schedule (exact integer multiple of the period).
        let release = t0 + period * k as u32;
        let deadline = release + period;
        loop {
            let now = Instant::now();
            if now >= release {
                break;
            }
            let left = release - now;
            if left > spin {
                std::thread::sleep(left - spin);
            } else {
                std::hint::spin_loop();
            }
        }
        let start = Instant::now();
        sys.step()?;
        let done = Instant::now();
        latency.push(done.saturating_duration_since(release).as_nanos() as u64);
        lateness.push(start.saturating_duration_since(release).as_nanos() as u64);
        if done > deadline {
            misses += 1;
            run += 1;
            max_run = max_run.max(run);
        } else {
            run = 0;
        }
        last_done = done;
        after_step(k, sys)?;
    }
    let end_deadline = t0 + period * points as u32;
    let final_lag_s = if last_done >= end_deadline {
        (last_done - end_deadline).as_secs_f64()
    } else {
        -(end_deadline - last_done).as_secs_f64()
    };
    Ok(RealtimeReport {
        points,
        period_s: period_ns as f64 * 1e-9,
        spin_s: spin.as_secs_f64(),
        misses,
        max_consecutive_misses: max_run,
        latency: Stats::from_ns(&mut latency),
        start_lateness: Stats::from_ns(&mut lateness),
        wall_s: last_done.saturating_duration_since(t0).as_secs_f64(),
        final_lag_s,
    })
}

/// `marths realtime`: loads `system` (an .ssp or .ssd), applies `spec` (as `marths run` does),
/// builds it and runs it paced at the benchmark's 1024 Hz, for the whole record or
/// `spec.duration` seconds.
pub fn run_system_realtime(
    system: &Path,
    spec: &RunSpec,
    spin: Duration,
) -> Result<RealtimeReport> {
    let (mut desc, source) = SystemDescription::load(system).with_context(|| {
        "loading the system (build it with `marths package`, or pass --system)".to_string()
    })?;
    apply_spec(&mut desc, spec);
    let dt = marths_benchmark::DT_S;
    let mut points = record_points(&spec.record, dt)?;
    if let Some(d) = spec.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("duration {d}: must be a positive number of seconds");
        }
        points = points.min((d / dt).round() as usize + 1);
    }
    let mut sys = System::build(&desc, &source, &system_options(spec))?;
    let report = run_realtime_with(
        &mut sys,
        points.saturating_sub(1),
        Duration::from_secs_f64(dt),
        spin,
        |_, _| Ok(()),
    )?;
    sys.terminate()?;
    Ok(report)
}

// ---- the command ----

#[derive(clap::Args)]
pub struct RealtimeArgs {
    /// Seconds of simulated (= wall) time.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// System to run.
    #[arg(long, default_value = "dist/benchmark.ssp")]
    system: PathBuf,
}

/// `marths realtime`.
pub fn main(args: RealtimeArgs) -> Result<()> {
    let (mut desc, source) = crate::engine::ssp::SystemDescription::load(&args.system)?;
    let spec = RunSpec::default();
    crate::engine::run::apply_spec(&mut desc, &spec);
    let mut sys = crate::engine::cosim::System::build(
        &desc,
        &source,
        &crate::engine::run::system_options(&spec),
    )
    .with_context(|| format!("system {}", args.system.display()))?;
    let points = (args.duration * 1024.0).round() as usize;
    let report = crate::commands::realtime::run_realtime(
        &mut sys,
        points,
        std::time::Duration::from_nanos(976_562),
    )?;
    print!("{}", report.table());
    Ok(())
}

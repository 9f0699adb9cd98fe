//! Pacing: steps a [`System`] paced to the wall clock (1024 Hz for the benchmark), as a real-time
//! hybrid simulation must, and measures how well it keeps up.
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

use crate::engine::cosim::System;
use anyhow::{Result, bail};
use std::time::{Duration, Instant};

/// Default busy-wait window before each release.
pub const DEFAULT_SPIN: Duration = Duration::from_micros(100);

/// Order statistics of a set of durations (seconds). Percentiles are nearest-rank.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// Number of durations.
    pub n: usize,
    /// Shortest duration (s).
    pub min_s: f64,
    /// Mean duration (s).
    pub mean_s: f64,
    /// Median, the nearest-rank 50th percentile (s).
    pub median_s: f64,
    /// Nearest-rank 99th percentile (s).
    pub p99_s: f64,
    /// Nearest-rank 99.9th percentile (s).
    pub p999_s: f64,
    /// Longest duration (s).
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

    /// The statistics as a JSON object (seconds).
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

/// The 1-minute load average (`/proc/loadavg`; NaN where unreadable): other users' work shows here.
pub fn load_average_1m() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(f64::NAN)
}

/// CPU time the hypervisor gave to other guests while this machine's CPUs wanted to run ("steal",
/// /proc/stat, all CPUs together), ms since boot; `None` where not reported.
pub fn steal_ms() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    // cpu user nice system idle iowait irq softirq steal ...
    let ticks: u64 = line.split_whitespace().nth(8)?.parse().ok()?;
    // SAFETY: sysconf only reads its argument.
    let per_s = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    (per_s > 0).then(|| ticks as f64 * 1000.0 / per_s as f64)
}

/// The samples of one paced run, before statistics (so that segments can be pooled).
#[derive(Debug, Clone, PartialEq)]
pub struct PacedRun {
    /// The release period (ns): 976,563 ns for the benchmark's 1/1024 s, rounded to whole ns.
    pub period_ns: u64,
    /// Busy-wait window before each release (s): the thread sleeps until this long before the
    /// release, then spins.
    pub spin_s: f64,
    /// Step completion - release, per step.
    pub latency_ns: Vec<u64>,
    /// Step start - release, per step.
    pub start_lateness_ns: Vec<u64>,
    /// Steps completed after their deadline (release + period).
    pub misses: usize,
    /// Longest run of consecutive misses.
    pub max_consecutive_misses: usize,
    /// Wall time from the first release to the last completion.
    pub wall_s: f64,
    /// Last step's completion - its deadline (negative: finished early).
    pub final_lag_s: f64,
}

/// The outcome of a paced run (or of pooled segments).
#[derive(Debug, Clone, PartialEq)]
pub struct RealtimeReport {
    /// Steps taken.
    pub points: usize,
    /// The release period (s).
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
    /// Wall time from the first release to the last completion (summed over segments).
    pub wall_s: f64,
    /// Last step's completion - its deadline (negative: finished early); near -period + latency
    /// when the schedule did not drift. The largest over segments.
    pub final_lag_s: f64,
}

impl RealtimeReport {
    /// Misses / steps.
    pub fn miss_ratio(&self) -> f64 {
        if self.points == 0 {
            0.0
        } else {
            self.misses as f64 / self.points as f64
        }
    }

    /// Pools the samples of one or more runs of the same period and spin window.
    pub fn from_runs(runs: &[PacedRun]) -> Self {
        let mut latency: Vec<u64> = runs.iter().flat_map(|r| r.latency_ns.clone()).collect();
        let mut lateness: Vec<u64> = runs
            .iter()
            .flat_map(|r| r.start_lateness_ns.clone())
            .collect();
        let first = runs.first();
        Self {
            points: latency.len(),
            period_s: first.map_or(0.0, |r| r.period_ns as f64 * 1e-9),
            spin_s: first.map_or(0.0, |r| r.spin_s),
            misses: runs.iter().map(|r| r.misses).sum(),
            max_consecutive_misses: runs
                .iter()
                .map(|r| r.max_consecutive_misses)
                .max()
                .unwrap_or(0),
            latency: Stats::from_ns(&mut latency),
            start_lateness: Stats::from_ns(&mut lateness),
            wall_s: runs.iter().map(|r| r.wall_s).sum(),
            final_lag_s: runs
                .iter()
                .map(|r| r.final_lag_s)
                .fold(f64::NEG_INFINITY, f64::max),
        }
    }

    /// The report as a JSON object (seconds).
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
    after_step: impl FnMut(usize, &System) -> Result<()>,
) -> Result<RealtimeReport> {
    let run = run_paced(sys, points, period, spin, after_step)?;
    Ok(RealtimeReport::from_runs(std::slice::from_ref(&run)))
}

/// The pacing loop of [`run_realtime_with`], returning the samples.
pub fn run_paced(
    sys: &mut System,
    points: usize,
    period: Duration,
    spin: Duration,
    mut after_step: impl FnMut(usize, &System) -> Result<()>,
) -> Result<PacedRun> {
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
    Ok(PacedRun {
        period_ns,
        spin_s: spin.as_secs_f64(),
        latency_ns: latency,
        start_lateness_ns: lateness,
        misses,
        max_consecutive_misses: max_run,
        wall_s: last_done.saturating_duration_since(t0).as_secs_f64(),
        final_lag_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(latency_us: &[u64], misses: usize, longest: usize, lag_s: f64) -> PacedRun {
        PacedRun {
            period_ns: 976_562,
            spin_s: 1e-4,
            latency_ns: latency_us.iter().map(|u| u * 1000).collect(),
            start_lateness_ns: latency_us.iter().map(|u| u * 100).collect(),
            misses,
            max_consecutive_misses: longest,
            wall_s: latency_us.len() as f64 * 976_562e-9,
            final_lag_s: lag_s,
        }
    }

    #[test]
    fn segments_pool_into_one_report() {
        let a = run(&[10, 20, 30], 0, 0, -0.0009);
        let b = run(&[40, 2000], 1, 1, 0.001);
        let r = RealtimeReport::from_runs(&[a, b]);
        assert_eq!((r.points, r.misses, r.max_consecutive_misses), (5, 1, 1));
        // Nearest rank over the pooled 10, 20, 30, 40, 2000 us.
        assert_eq!(r.latency.median_s, 30e-6);
        assert_eq!(r.latency.max_s, 2000e-6);
        assert_eq!(r.start_lateness.median_s, 3e-6);
        assert_eq!(r.final_lag_s, 0.001);
        assert!((r.miss_ratio() - 0.2).abs() < 1e-15);
        assert!((r.period_s - 976_562e-9).abs() < 1e-18);
    }
}

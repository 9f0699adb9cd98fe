//! `marths bench`: performance of the FMUs, the master and the whole bench, against the budget of
//! a real-time hybrid simulation at 1024 Hz.
//!
//! Measured in one run (each with warm-up and repeats, order statistics where there are enough
//! samples):
//! * (a) per instance of the benchmark system, loaded alone from `dist/*.fmu` and parameterised
//!   as in the system: `fmi2DoStep`, `fmi2GetReal` of all Real outputs, `fmi2SetReal` of all Real
//!   inputs (each call timed with `Instant`, plus a batched mean of `fmi2DoStep`);
//! * (b) one communication point of the four-instance system (`System::step`: inputs, steps and
//!   output propagation), every step of full record runs timed, against the budget: median
//!   <= 1/100 and p99.9 <= 1/20 of 1/1024 s;
//! * (c) a full record run end to end (load the .ssp, build, run, record, J1-J10);
//! * (d) the controller synthesis run at FMU initialisation (`Controller::design`, default
//!   parameters), target < 20 ms;
//! * (e) campaign throughput: K uncertain-plant trials (build + run + J1-J10 each) on 1 thread and
//!   on all cores (each `System` built inside its worker: the FMI instances are not `Send`);
//! * (f) the same system driven by a Python loop over fmpy (`scripts/bench_fmpy_loop.py`, a
//!   subprocess) and the ratio of the per-step medians (target: Rust >= 30x faster);
//! * (g) optionally, a paced real-time run ([`crate::commands::realtime`]).
//!
//! On a shared machine (other builds running) the absolute numbers move; ratios are taken from
//! measurements made in the same run, and campaign repeats alternate serial and parallel.

use crate::commands::realtime::{RealtimeReport, Stats};
use crate::engine::cosim::{System, SystemOptions};
use crate::engine::fmu::{Fmu, VarType};
use crate::engine::run::{
    RunSpec, apply_spec, benchmark_metrics, record_points, run_system, system_options,
};
use crate::engine::ssp::{FmuSource, SystemDescription};
use anyhow::{Context, Result, anyhow, bail};
use fmi::fmi2::schema::Causality;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The benchmark's communication step (s).
pub const COMM_STEP_S: f64 = marths_benchmark::DT_S;
/// Budget of one communication point at the median: 1/100 of the step.
pub const BUDGET_MEDIAN_S: f64 = COMM_STEP_S / 100.0;
/// Budget of one communication point at p99.9: 1/20 of the step.
pub const BUDGET_P999_S: f64 = COMM_STEP_S / 20.0;
/// Target of the controller synthesis at initialisation.
pub const DESIGN_TARGET_S: f64 = 0.020;
/// Target of the campaign speed-up on 2 cores.
pub const SPEEDUP_TARGET: f64 = 1.8;
/// Target of the Rust master's advantage over the fmpy loop (per-step median ratio).
pub const FMPY_RATIO_TARGET: f64 = 30.0;

/// What to measure and how often.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// The benchmark system (an .ssp archive or .ssd file).
    pub system: PathBuf,
    /// Folder of the .fmu files measured alone in (a) (the system's component sources are looked
    /// up there by file name).
    pub fmu_dir: PathBuf,
    /// Ground motion of every run.
    pub record: String,
    /// Warm-up calls (a) and warm-up steps (b) before timing.
    pub warmup: usize,
    /// Timed calls per FMU function in (a).
    pub fmu_calls: usize,
    /// Full record runs timed step by step in (b).
    pub step_runs: usize,
    /// End-to-end runs in (c).
    pub end_to_end_runs: usize,
    /// Controller syntheses in (d).
    pub design_runs: usize,
    /// Trials per campaign in (e).
    pub trials: usize,
    /// Length of each campaign trial (s); `None`: the whole record.
    pub trial_duration_s: Option<f64>,
    /// Campaigns timed per thread count in (e) (alternating 1 thread / all threads).
    pub campaign_repeats: usize,
    /// Threads of the parallel campaign; 0: `available_parallelism`.
    pub threads: usize,
    /// Python interpreter with fmpy for (f); `None`: skip (f).
    pub python: Option<PathBuf>,
    /// The fmpy loop script.
    pub fmpy_script: PathBuf,
    /// Length of the fmpy run (s); `None`: the whole record.
    pub fmpy_duration_s: Option<f64>,
    /// Length of the paced real-time run (g), s; 0: skip.
    pub realtime_s: f64,
}

impl Default for BenchOptions {
    fn default() -> Self {
        let venv = PathBuf::from(".venv/bin/python");
        Self {
            system: PathBuf::from("dist/benchmark.ssp"),
            fmu_dir: PathBuf::from("dist"),
            record: "el-centro".into(),
            warmup: 1000,
            fmu_calls: 20_000,
            step_runs: 3,
            end_to_end_runs: 5,
            design_runs: 50,
            trials: 8,
            trial_duration_s: None,
            campaign_repeats: 3,
            threads: 0,
            python: Some(if venv.exists() {
                venv
            } else {
                PathBuf::from("python3")
            }),
            fmpy_script: PathBuf::from("scripts/bench_fmpy_loop.py"),
            fmpy_duration_s: None,
            realtime_s: 10.0,
        }
    }
}

impl BenchOptions {
    /// A short configuration (for a smoke test): fewer calls, runs and trials, 5 s records.
    pub fn quick() -> Self {
        Self {
            fmu_calls: 5000,
            step_runs: 1,
            end_to_end_runs: 2,
            design_runs: 10,
            trials: 4,
            trial_duration_s: Some(5.0),
            campaign_repeats: 1,
            fmpy_duration_s: Some(5.0),
            realtime_s: 2.0,
            ..Self::default()
        }
    }
}

/// The machine and its state when the bench ran.
#[derive(Debug, Clone)]
pub struct Machine {
    pub cpu_model: String,
    pub logical_cpus: usize,
    pub kernel: String,
    pub clocksource: String,
    /// 1-minute load average at the start (other users' builds show here).
    pub load_average_1m: f64,
    /// 1-minute load average at the end of the bench.
    pub load_average_1m_end: f64,
    /// Median cost of one `Instant::now()` (included in every per-call sample).
    pub timer_overhead_s: f64,
}

/// (a) One instance alone.
#[derive(Debug, Clone)]
pub struct FmuCost {
    pub instance: String,
    pub model_identifier: String,
    pub n_outputs: usize,
    pub n_inputs: usize,
    pub do_step: Stats,
    /// Median over blocks of 100 back-to-back `fmi2DoStep` calls of the block mean (no timer
    /// overhead per call).
    pub do_step_batched_mean_s: f64,
    pub get_outputs: Stats,
    /// The same `fmi2GetReal` again right after (outputs already evaluated): the per-call and
    /// per-variable cost of the FMI layer alone.
    pub get_outputs_again: Stats,
    /// `None`: the instance has no Real inputs.
    pub set_inputs: Option<Stats>,
}

/// (b) One communication point of the system.
#[derive(Debug, Clone)]
pub struct StepBench {
    /// Steps per run (record points - 1).
    pub steps_per_run: usize,
    pub runs: usize,
    /// Pooled over all runs.
    pub step: Stats,
    /// Median of each run.
    pub run_medians_s: Vec<f64>,
    pub median_ok: bool,
    pub p999_ok: bool,
}

/// (c) Whole runs.
#[derive(Debug, Clone)]
pub struct EndToEnd {
    pub points: usize,
    /// `System::build` alone (load FMUs, instantiate, initialise incl. the controller design).
    pub build: Stats,
    /// Load the .ssp + build + run + record + J1-J10.
    pub total: Stats,
    /// Simulated seconds per wall second at the median.
    pub realtime_factor: f64,
}

/// (d) Controller synthesis.
#[derive(Debug, Clone)]
pub struct DesignBench {
    pub design: Stats,
    pub ok: bool,
}

/// (e) Campaign throughput.
#[derive(Debug, Clone)]
pub struct CampaignBench {
    pub trials: usize,
    pub points_per_trial: usize,
    pub threads: usize,
    /// Wall time of each campaign on 1 thread, and on `threads` threads.
    pub serial_s: Vec<f64>,
    pub parallel_s: Vec<f64>,
    pub serial_trials_per_s: f64,
    pub parallel_trials_per_s: f64,
    /// median serial time / median parallel time.
    pub speedup: f64,
    pub ok: bool,
    /// CPU time (user + system, all threads of the process) of each campaign: equal CPU time on 1
    /// and N threads with a speed-up below N means the cores were not ours (a shared machine),
    /// more CPU time on N threads means contention in the work itself.
    pub serial_cpu_s: Vec<f64>,
    pub parallel_cpu_s: Vec<f64>,
    /// Both thread counts gave identical J1-J10 for every trial.
    pub deterministic: bool,
}

/// (f) The fmpy loop.
#[derive(Debug, Clone)]
pub struct FmpyBench {
    pub steps: usize,
    pub python_version: String,
    pub fmpy_version: String,
    pub fmpy_step: Stats,
    /// The Rust master over the same steps: all runs of (b) when the fmpy loop ran the whole
    /// record, else the first steps of the first run of (b).
    pub rust_step: Stats,
    /// fmpy median / Rust median.
    pub ratio: f64,
    pub ok: bool,
    /// FMI calls per point of the fmpy loop (getReal + setReal + doStep), counted on one step.
    pub calls_per_step: usize,
    /// fmpy's `getReal` of the controller's 4 evaluated outputs, median per call.
    pub fmpy_get_call_s: f64,
}

/// Everything measured.
#[derive(Debug, Clone)]
pub struct BenchReport {
    pub machine: Machine,
    pub record: String,
    pub fmus: Vec<FmuCost>,
    pub step: StepBench,
    pub end_to_end: EndToEnd,
    pub design: DesignBench,
    pub campaign: CampaignBench,
    /// `Err`: why (f) was not measured.
    pub fmpy: std::result::Result<FmpyBench, String>,
    pub realtime: Option<RealtimeReport>,
    pub wall_s: f64,
}

fn us(s: f64) -> f64 {
    s * 1e6
}

fn stats_json(s: &Stats) -> serde_json::Value {
    s.to_json()
}

impl BenchReport {
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::json;
        let m = &self.machine;
        json!({
            "machine": {
                "cpu_model": m.cpu_model,
                "logical_cpus": m.logical_cpus,
                "kernel": m.kernel,
                "clocksource": m.clocksource,
                "load_average_1m": m.load_average_1m,
                "load_average_1m_end": m.load_average_1m_end,
                "timer_overhead_s": m.timer_overhead_s,
            },
            "record": self.record,
            "budget": {"comm_step_s": COMM_STEP_S, "median_s": BUDGET_MEDIAN_S, "p999_s": BUDGET_P999_S},
            "fmus": self.fmus.iter().map(|f| json!({
                "instance": f.instance,
                "model_identifier": f.model_identifier,
                "n_outputs": f.n_outputs,
                "n_inputs": f.n_inputs,
                "do_step": stats_json(&f.do_step),
                "do_step_batched_mean_s": f.do_step_batched_mean_s,
                "get_outputs": stats_json(&f.get_outputs),
                "get_outputs_again": stats_json(&f.get_outputs_again),
                "set_inputs": f.set_inputs.as_ref().map(stats_json),
            })).collect::<Vec<_>>(),
            "step": {
                "steps_per_run": self.step.steps_per_run,
                "runs": self.step.runs,
                "stats": stats_json(&self.step.step),
                "run_medians_s": self.step.run_medians_s,
                "median_ok": self.step.median_ok,
                "p999_ok": self.step.p999_ok,
            },
            "end_to_end": {
                "points": self.end_to_end.points,
                "build": stats_json(&self.end_to_end.build),
                "total": stats_json(&self.end_to_end.total),
                "realtime_factor": self.end_to_end.realtime_factor,
            },
            "design": {"stats": stats_json(&self.design.design), "target_s": DESIGN_TARGET_S, "ok": self.design.ok},
            "campaign": {
                "trials": self.campaign.trials,
                "points_per_trial": self.campaign.points_per_trial,
                "threads": self.campaign.threads,
                "serial_s": self.campaign.serial_s,
                "parallel_s": self.campaign.parallel_s,
                "serial_trials_per_s": self.campaign.serial_trials_per_s,
                "parallel_trials_per_s": self.campaign.parallel_trials_per_s,
                "speedup": self.campaign.speedup,
                "serial_cpu_s": self.campaign.serial_cpu_s,
                "parallel_cpu_s": self.campaign.parallel_cpu_s,
                "target": SPEEDUP_TARGET,
                "ok": self.campaign.ok,
                "deterministic": self.campaign.deterministic,
            },
            "fmpy": match &self.fmpy {
                Ok(f) => json!({
                    "steps": f.steps,
                    "python_version": f.python_version,
                    "fmpy_version": f.fmpy_version,
                    "fmpy_step": stats_json(&f.fmpy_step),
                    "rust_step": stats_json(&f.rust_step),
                    "ratio": f.ratio,
                    "calls_per_step": f.calls_per_step,
                    "fmpy_get_call_s": f.fmpy_get_call_s,
                    "target": FMPY_RATIO_TARGET,
                    "ok": f.ok,
                }),
                Err(why) => json!({"skipped": why}),
            },
            "realtime": self.realtime.as_ref().map(|r| r.to_json()),
            "wall_s": self.wall_s,
        })
    }

    /// Human-readable tables.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let ok = |b: bool| if b { "ok" } else { "MISSED" };
        let m = &self.machine;
        let _ = writeln!(
            s,
            "machine: {} ({} logical CPUs), kernel {}, clocksource {}, load average {:.2} at start / {:.2} at end, Instant::now {:.0} ns",
            m.cpu_model,
            m.logical_cpus,
            m.kernel,
            m.clocksource,
            m.load_average_1m,
            m.load_average_1m_end,
            m.timer_overhead_s * 1e9
        );
        let _ = writeln!(
            s,
            "record: {}; communication step {:.2} us; budget per point: median {:.2} us, p99.9 {:.2} us",
            self.record,
            us(COMM_STEP_S),
            us(BUDGET_MEDIAN_S),
            us(BUDGET_P999_S)
        );
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "(a) FMU calls, each instance alone (us per call; {} timed calls each)",
            self.fmus.first().map(|f| f.do_step.n).unwrap_or(0)
        );
        let _ = writeln!(
            s,
            "{:<11} {:<19} {:>5} {:>8} {:>8} {:>8} {:>8}",
            "instance", "call", "vars", "median", "p99", "p99.9", "max"
        );
        for f in &self.fmus {
            let row = |s: &mut String, call: &str, vars: usize, st: &Stats| {
                let _ = writeln!(
                    s,
                    "{:<11} {:<19} {:>5} {:>8.3} {:>8.3} {:>8.3} {:>8.2}",
                    f.instance,
                    call,
                    vars,
                    us(st.median_s),
                    us(st.p99_s),
                    us(st.p999_s),
                    us(st.max_s)
                );
            };
            row(&mut s, "fmi2DoStep", 0, &f.do_step);
            let _ = writeln!(
                s,
                "{:<11} {:<19} {:>5} {:>8.3}   (median of 100-call block means)",
                f.instance,
                "fmi2DoStep",
                "",
                us(f.do_step_batched_mean_s)
            );
            row(&mut s, "fmi2GetReal (outs)", f.n_outputs, &f.get_outputs);
            row(&mut s, "  same, again", f.n_outputs, &f.get_outputs_again);
            if let Some(st) = &f.set_inputs {
                row(&mut s, "fmi2SetReal (ins)", f.n_inputs, st);
            }
        }
        let st = &self.step;
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "(b) one communication point (System::step, 4 instances), {} runs x {} steps: median {:.3} us [{}], p99 {:.3} us, p99.9 {:.3} us [{}], max {:.1} us, mean {:.3} us; run medians {:?} us",
            st.runs,
            st.steps_per_run,
            us(st.step.median_s),
            ok(st.median_ok),
            us(st.step.p99_s),
            us(st.step.p999_s),
            ok(st.p999_ok),
            us(st.step.max_s),
            us(st.step.mean_s),
            st.run_medians_s
                .iter()
                .map(|v| (us(*v) * 1000.0).round() / 1000.0)
                .collect::<Vec<_>>()
        );
        let _ = writeln!(
            s,
            "    = {:.2} % of the step at the median (budget 1 %), {:.2} % at p99.9 (budget 5 %)",
            100.0 * st.step.median_s / COMM_STEP_S,
            100.0 * st.step.p999_s / COMM_STEP_S
        );
        let e = &self.end_to_end;
        let _ = writeln!(
            s,
            "(c) full run end to end ({} points, {} runs): total median {:.1} ms (min {:.1}, max {:.1}) = {:.0}x real time; System::build median {:.1} ms (min {:.1}, max {:.1})",
            e.points,
            e.total.n,
            e.total.median_s * 1e3,
            e.total.min_s * 1e3,
            e.total.max_s * 1e3,
            e.realtime_factor,
            e.build.median_s * 1e3,
            e.build.min_s * 1e3,
            e.build.max_s * 1e3
        );
        let d = &self.design.design;
        let _ = writeln!(
            s,
            "(d) controller synthesis (Controller::design, default params, {} runs): median {:.2} ms [{}; target < {:.0} ms], p99 {:.2} ms, max {:.2} ms",
            d.n,
            d.median_s * 1e3,
            ok(self.design.ok),
            DESIGN_TARGET_S * 1e3,
            d.p99_s * 1e3,
            d.max_s * 1e3
        );
        let c = &self.campaign;
        let _ = writeln!(
            s,
            "(e) campaign: {} uncertain-plant trials x {} points ({:.1} s of record): 1 thread {:.2} trials/s, {} threads {:.2} trials/s, speed-up {:.2} [{}; target >= {:.1}]{}",
            c.trials,
            c.points_per_trial,
            (c.points_per_trial.saturating_sub(1)) as f64 * COMM_STEP_S,
            c.serial_trials_per_s,
            c.threads,
            c.parallel_trials_per_s,
            c.speedup,
            ok(c.ok),
            SPEEDUP_TARGET,
            if c.deterministic {
                "; identical J1-J10 on 1 and N threads"
            } else {
                "; J1-J10 DIFFER between 1 and N threads"
            }
        );
        let _ = writeln!(
            s,
            "    campaign wall times: 1 thread {:?} s, {} threads {:?} s",
            round3(&c.serial_s),
            c.threads,
            round3(&c.parallel_s)
        );
        let _ = writeln!(
            s,
            "    campaign CPU times (process user+sys): 1 thread {:?} s, {} threads {:?} s",
            round3(&c.serial_cpu_s),
            c.threads,
            round3(&c.parallel_cpu_s)
        );
        match &self.fmpy {
            Ok(f) => {
                let _ = writeln!(
                    s,
                    "(f) fmpy loop (Python {}, fmpy {}), {} steps: median {:.1} us, p99 {:.1} us, p99.9 {:.1} us; Rust master same steps: median {:.3} us; Rust is {:.0}x faster [{}; target >= {:.0}x]",
                    f.python_version,
                    f.fmpy_version,
                    f.steps,
                    us(f.fmpy_step.median_s),
                    us(f.fmpy_step.p99_s),
                    us(f.fmpy_step.p999_s),
                    us(f.rust_step.median_s),
                    f.ratio,
                    ok(f.ok),
                    FMPY_RATIO_TARGET
                );
                // What bounds the ratio: the importer's cost per call, paid on every call of a point.
                if let Some(c) = self.fmus.iter().find(|c| c.instance == "controller") {
                    let rust_call =
                        (c.get_outputs_again.median_s - self.machine.timer_overhead_s).max(1e-9);
                    let n = f.calls_per_step as f64;
                    let fmu_work = (f.rust_step.median_s - n * rust_call).max(0.0);
                    let _ = writeln!(
                        s,
                        "    per FMI call (controller getReal of 4 evaluated outputs, median): fmpy {:.2} us, Rust {:.3} us (net of the timer), {:.0}x; {} calls per point. Rust's point = {:.2} us of calls + {:.2} us of FMU work and coupling; the same work under fmpy's calls predicts {:.0}x, and FMUs doing no work at all about {:.0}x",
                        us(f.fmpy_get_call_s),
                        us(rust_call),
                        f.fmpy_get_call_s / rust_call,
                        f.calls_per_step,
                        us(n * rust_call),
                        us(fmu_work),
                        (n * f.fmpy_get_call_s + fmu_work) / f.rust_step.median_s,
                        f.fmpy_get_call_s / rust_call
                    );
                }
            }
            Err(why) => {
                let _ = writeln!(s, "(f) fmpy loop: skipped ({why})");
            }
        }
        if let Some(r) = &self.realtime {
            let _ = write!(s, "(g) {}", r.table());
        }
        let _ = writeln!(s, "bench wall time {:.1} s", self.wall_s);
        s
    }
}

fn round3(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| (x * 1000.0).round() / 1000.0).collect()
}

fn read_trim(path: &str) -> String {
    std::fs::read_to_string(path)
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

/// User + system CPU time of this process (all threads), s; from /proc/self/stat (clock ticks
/// of 10 ms).
fn process_cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| {
        f.get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (tick(11) + tick(12)) / 100.0
}

fn load_average() -> f64 {
    read_trim("/proc/loadavg")
        .split_whitespace()
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap_or(f64::NAN)
}

fn timer_overhead() -> f64 {
    let mut ns: Vec<u64> = (0..10_001)
        .map(|_| {
            let a = Instant::now();
            let b = Instant::now();
            (b - a).as_nanos() as u64
        })
        .collect();
    Stats::from_ns(&mut ns).median_s
}

/// The machine the bench runs on.
pub fn machine() -> Machine {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let cpu_model = cpuinfo
        .lines()
        .find_map(|l| {
            l.strip_prefix("model name")
                .and_then(|r| r.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let load_average_1m = load_average();
    Machine {
        cpu_model,
        logical_cpus: std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        kernel: read_trim("/proc/sys/kernel/osrelease"),
        clocksource: read_trim("/sys/devices/system/clocksource/clocksource0/current_clocksource"),
        load_average_1m,
        load_average_1m_end: f64::NAN,
        timer_overhead_s: timer_overhead(),
    }
}

fn elapsed_ns(t: Instant) -> u64 {
    t.elapsed().as_nanos() as u64
}

/// (a) Each component of `desc` instantiated alone from `fmu_dir`.
fn fmu_costs(desc: &SystemDescription, opts: &BenchOptions) -> Result<Vec<FmuCost>> {
    let mut loaded: Vec<(String, Fmu)> = Vec::new();
    let mut out = Vec::new();
    let calls = opts.fmu_calls.max(1);
    for c in &desc.components {
        let file = Path::new(&c.source)
            .file_name()
            .map(|f| opts.fmu_dir.join(f))
            .ok_or_else(|| {
                anyhow!(
                    "component '{}': source '{}' has no file name",
                    c.name,
                    c.source
                )
            })?;
        let fi = match loaded.iter().position(|(s, _)| s == &c.source) {
            Some(i) => i,
            None => {
                let fmu = Fmu::load(&file).with_context(|| {
                    "the FMUs are built by `marths package --out dist`".to_string()
                })?;
                loaded.push((c.source.clone(), fmu));
                loaded.len() - 1
            }
        };
        let fmu = &loaded[fi].1;
        let mut slave = fmu.instantiate(&c.name)?;
        slave.setup_experiment(0.0, None)?;
        for (name, value) in &c.parameters {
            let var = fmu.variable(name).ok_or_else(|| {
                anyhow!(
                    "{}: {} has no variable '{name}'",
                    c.name,
                    fmu.model_identifier
                )
            })?;
            slave.set(var, &value.coerced_to(var.ty))?;
        }
        slave.enter_initialization_mode()?;
        slave.exit_initialization_mode()?;
        let real = |causality: Causality| -> Vec<u32> {
            fmu.variables
                .iter()
                .filter(|v| v.causality == causality && v.ty == VarType::Real)
                .map(|v| v.vr)
                .collect()
        };
        let out_vrs = real(Causality::Output);
        let in_vrs = real(Causality::Input);
        let mut outs = vec![0.0; out_vrs.len()];
        let ins = vec![0.0; in_vrs.len()];
        let h = COMM_STEP_S;
        let mut k = 0u64;
        for _ in 0..opts.warmup {
            slave.set_reals(&in_vrs, &ins)?;
            slave.do_step(k as f64 * h, h)?;
            slave.get_reals(&out_vrs, &mut outs)?;
            k += 1;
        }
        let mut t_step = Vec::with_capacity(calls);
        let mut t_get = Vec::with_capacity(calls);
        let mut t_get2 = Vec::with_capacity(calls);
        let mut t_set = Vec::with_capacity(calls);
        for _ in 0..calls {
            if !in_vrs.is_empty() {
                let t = Instant::now();
                slave.set_reals(&in_vrs, &ins)?;
                t_set.push(elapsed_ns(t));
            }
            let t = Instant::now();
            slave.do_step(k as f64 * h, h)?;
            t_step.push(elapsed_ns(t));
            k += 1;
            let t = Instant::now();
            slave.get_reals(&out_vrs, &mut outs)?;
            t_get.push(elapsed_ns(t));
            let t = Instant::now();
            slave.get_reals(&out_vrs, &mut outs)?;
            t_get2.push(elapsed_ns(t));
        }
        // Blocks of BLOCK back-to-back calls; the median block mean is robust to preemption.
        const BLOCK: usize = 100;
        let mut blocks: Vec<u64> = Vec::with_capacity(calls / BLOCK + 1);
        for _ in 0..calls.div_ceil(BLOCK) {
            let t = Instant::now();
            for _ in 0..BLOCK {
                slave.do_step(k as f64 * h, h)?;
                k += 1;
            }
            blocks.push(elapsed_ns(t));
        }
        let batched = Stats::from_ns(&mut blocks).median_s / BLOCK as f64;
        slave.terminate()?;
        out.push(FmuCost {
            instance: c.name.clone(),
            model_identifier: fmu.model_identifier.clone(),
            n_outputs: out_vrs.len(),
            n_inputs: in_vrs.len(),
            do_step: Stats::from_ns(&mut t_step),
            do_step_batched_mean_s: batched,
            get_outputs: Stats::from_ns(&mut t_get),
            get_outputs_again: Stats::from_ns(&mut t_get2),
            set_inputs: if in_vrs.is_empty() {
                None
            } else {
                Some(Stats::from_ns(&mut t_set))
            },
        });
    }
    Ok(out)
}

/// (b) Every `System::step` of `runs` full runs; also returns the first run's samples in step order.
fn step_distribution(
    desc: &SystemDescription,
    source: &FmuSource,
    sys_opts: &SystemOptions,
    points: usize,
    opts: &BenchOptions,
) -> Result<(StepBench, Vec<u64>)> {
    let steps = points.saturating_sub(1);
    if steps == 0 {
        bail!("the record has no steps");
    }
    // Warm-up on a system of its own (page cache, branch predictors, CPU frequency).
    {
        let mut sys = System::build(desc, source, sys_opts)?;
        for _ in 0..opts.warmup.min(steps) {
            sys.step()?;
        }
        sys.terminate()?;
    }
    let runs = opts.step_runs.max(1);
    let mut pooled: Vec<u64> = Vec::with_capacity(runs * steps);
    let mut first: Vec<u64> = Vec::new();
    let mut run_medians_s = Vec::with_capacity(runs);
    let mut row = Vec::new();
    for r in 0..runs {
        let mut sys = System::build(desc, source, sys_opts)?;
        sys.outputs_into(&mut row);
        let mut ns: Vec<u64> = Vec::with_capacity(steps);
        for _ in 0..steps {
            let t = Instant::now();
            sys.step()?;
            ns.push(elapsed_ns(t));
            sys.outputs_into(&mut row);
        }
        sys.terminate()?;
        pooled.extend_from_slice(&ns);
        if r == 0 {
            first = ns.clone();
        }
        run_medians_s.push(Stats::from_ns(&mut ns).median_s);
    }
    let step = Stats::from_ns(&mut pooled);
    Ok((
        StepBench {
            steps_per_run: steps,
            runs,
            step,
            run_medians_s,
            median_ok: step.median_s <= BUDGET_MEDIAN_S,
            p999_ok: step.p999_s <= BUDGET_P999_S,
        },
        first,
    ))
}

/// (c) Whole runs, as `marths run` does them (without writing files).
fn end_to_end(opts: &BenchOptions, spec: &RunSpec, points: usize) -> Result<EndToEnd> {
    let runs = opts.end_to_end_runs.max(1);
    let sys_opts = system_options(spec);
    let mut build = Vec::with_capacity(runs);
    let mut total = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        let (mut desc, source) = SystemDescription::load(&opts.system)?;
        apply_spec(&mut desc, spec);
        let rec = run_system(&desc, &source, &sys_opts, points, |_| {})?;
        let m = benchmark_metrics(&rec)?;
        std::hint::black_box(&m);
        total.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let mut sys = System::build(&desc, &source, &sys_opts)?;
        build.push(t.elapsed().as_secs_f64());
        sys.terminate()?;
    }
    let total = Stats::from_secs(&total);
    Ok(EndToEnd {
        points,
        build: Stats::from_secs(&build),
        total,
        realtime_factor: (points - 1) as f64 * COMM_STEP_S / total.median_s,
    })
}

/// (d) The controller synthesis.
fn design_bench(opts: &BenchOptions) -> Result<DesignBench> {
    use marths_controller_model::controller::{Controller, ControllerParams};
    let params = ControllerParams::default();
    for _ in 0..2 {
        std::hint::black_box(
            Controller::design(&params).map_err(|e| anyhow!("controller design: {e}"))?,
        );
    }
    let mut ns = Vec::with_capacity(opts.design_runs.max(1));
    for _ in 0..opts.design_runs.max(1) {
        let t = Instant::now();
        let c = Controller::design(std::hint::black_box(&params))
            .map_err(|e| anyhow!("controller design: {e}"))?;
        ns.push(elapsed_ns(t));
        std::hint::black_box(c);
    }
    let design = Stats::from_ns(&mut ns);
    Ok(DesignBench {
        design,
        ok: design.median_s < DESIGN_TARGET_S,
    })
}

/// One campaign trial: uncertain plant `i`, build + run + J1-J10; returns the metrics as JSON.
fn trial(
    desc: &SystemDescription,
    source: &FmuSource,
    record: &str,
    i: usize,
    duration: Option<f64>,
    points: usize,
) -> Result<serde_json::Value> {
    let spec = RunSpec {
        record: record.into(),
        uncertain: true,
        plant_seed: 1 + i as i32,
        noise_seed: 123 + i as i32,
        duration,
        ..RunSpec::default()
    };
    let mut d = desc.clone();
    apply_spec(&mut d, &spec);
    let rec = run_system(&d, source, &system_options(&spec), points, |_| {})
        .with_context(|| format!("trial {i} (plant seed {})", spec.plant_seed))?;
    Ok(benchmark_metrics(&rec)?.to_json())
}

fn campaign(
    desc: &SystemDescription,
    source: &FmuSource,
    opts: &BenchOptions,
    points: usize,
    record_points: usize,
) -> Result<CampaignBench> {
    let trials = opts.trials.max(1);
    let threads = if opts.threads > 0 {
        opts.threads
    } else {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    };
    let pool = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| anyhow!("thread pool: {e}"))
    };
    let (p1, pn) = (pool(1)?, pool(threads)?);
    let duration = if points < record_points {
        Some((points - 1) as f64 * COMM_STEP_S)
    } else {
        None
    };
    let run = |p: &rayon::ThreadPool| -> Result<(f64, f64, Vec<serde_json::Value>)> {
        let cpu = process_cpu_s();
        let t = Instant::now();
        // Each System is built inside its worker (fmi instances are !Send).
        let r: Result<Vec<_>> = p.install(|| {
            (0..trials)
                .into_par_iter()
                .map(|i| trial(desc, source, &opts.record, i, duration, points))
                .collect()
        });
        Ok((t.elapsed().as_secs_f64(), process_cpu_s() - cpu, r?))
    };
    let mut serial_s = Vec::new();
    let mut parallel_s = Vec::new();
    let mut serial_cpu_s = Vec::new();
    let mut parallel_cpu_s = Vec::new();
    let mut deterministic = true;
    // Warm-up (page cache, temp folders): one trial per worker.
    pn.install(|| {
        (0..threads)
            .into_par_iter()
            .map(|i| trial(desc, source, &opts.record, i, duration, points.min(2048)))
            .collect::<Result<Vec<_>>>()
    })?;
    for _ in 0..opts.campaign_repeats.max(1) {
        let (ts, cs, ms) = run(&p1)?;
        let (tp, cp, mp) = run(&pn)?;
        deterministic &= ms == mp;
        serial_s.push(ts);
        parallel_s.push(tp);
        serial_cpu_s.push(cs);
        parallel_cpu_s.push(cp);
    }
    let ms = Stats::from_secs(&serial_s).median_s;
    let mp = Stats::from_secs(&parallel_s).median_s;
    let speedup = ms / mp;
    Ok(CampaignBench {
        trials,
        points_per_trial: points,
        threads,
        serial_s,
        parallel_s,
        serial_trials_per_s: trials as f64 / ms,
        parallel_trials_per_s: trials as f64 / mp,
        speedup,
        ok: speedup >= SPEEDUP_TARGET,
        serial_cpu_s,
        parallel_cpu_s,
        deterministic,
    })
}

/// (f) Runs the fmpy loop script; `rust_first_run` are the Rust step times of a full run in order,
/// `pooled` the statistics of all of (b).
fn fmpy_bench(
    opts: &BenchOptions,
    python: &Path,
    steps: usize,
    rust_first_run: &[u64],
    pooled: Option<Stats>,
) -> std::result::Result<FmpyBench, String> {
    let steps = steps.min(rust_first_run.len());
    let out = std::process::Command::new(python)
        .arg(&opts.fmpy_script)
        .arg("--ssp")
        .arg(&opts.system)
        .arg("--record")
        .arg(&opts.record)
        .arg("--steps")
        .arg(steps.to_string())
        .stdin(std::process::Stdio::null())
        .output()
        .map_err(|e| {
            format!(
                "cannot run {} {}: {e}",
                python.display(),
                opts.fmpy_script.display()
            )
        })?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = err.lines().rev().take(5).collect();
        return Err(format!(
            "{} exited with {}: {}",
            opts.fmpy_script.display(),
            out.status,
            tail.into_iter().rev().collect::<Vec<_>>().join(" | ")
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(text.trim()).map_err(|e| {
        format!(
            "{} printed no JSON ({e}): {}",
            opts.fmpy_script.display(),
            text.trim()
        )
    })?;
    let num = |k: &str| {
        v.get(k)
            .and_then(|x| x.as_f64())
            .ok_or_else(|| format!("fmpy JSON lacks '{k}'"))
    };
    let fmpy_step = Stats {
        n: v.get("steps").and_then(|x| x.as_u64()).unwrap_or(0) as usize,
        min_s: num("min_s")?,
        mean_s: num("mean_s")?,
        median_s: num("median_s")?,
        p99_s: num("p99_s")?,
        p999_s: num("p999_s")?,
        max_s: num("max_s")?,
    };
    if fmpy_step.n != steps {
        return Err(format!(
            "fmpy loop timed {} steps, asked for {steps}",
            fmpy_step.n
        ));
    }
    // The same steps of the Rust master: all of (b) when the fmpy run covers whole runs, else the
    // first `steps` of its first run.
    let rust_step = match pooled {
        Some(p) if steps == rust_first_run.len() => p,
        _ => Stats::from_ns(&mut rust_first_run[..steps].to_vec()),
    };
    let ratio = fmpy_step.median_s / rust_step.median_s;
    let calls_per_step = v
        .get("calls_per_step")
        .and_then(|c| c.as_object())
        .map(|c| c.values().filter_map(|x| x.as_u64()).sum::<u64>() as usize)
        .ok_or("fmpy JSON lacks 'calls_per_step'")?;
    let fmpy_get_call_s = num("getreal_call_median_s")?;
    Ok(FmpyBench {
        calls_per_step,
        fmpy_get_call_s,
        steps,
        python_version: v
            .get("python")
            .and_then(|x| x.as_str())
            .unwrap_or("?")
            .to_string(),
        fmpy_version: v
            .get("fmpy")
            .and_then(|x| x.as_str())
            .unwrap_or("?")
            .to_string(),
        fmpy_step,
        rust_step,
        ratio,
        ok: ratio >= FMPY_RATIO_TARGET,
    })
}

/// Runs every measurement; `progress` gets a line before each part.
pub fn run_bench_with(opts: &BenchOptions, mut progress: impl FnMut(&str)) -> Result<BenchReport> {
    let started = Instant::now();
    let machine = machine();
    let spec = RunSpec {
        record: opts.record.clone(),
        ..RunSpec::default()
    };
    let (mut desc, source) = SystemDescription::load(&opts.system).with_context(|| {
        "loading the benchmark system (build it with `marths package --out dist`)".to_string()
    })?;
    apply_spec(&mut desc, &spec);
    let sys_opts = system_options(&spec);
    let points = record_points(&opts.record, COMM_STEP_S)?;
    let limit = |d: Option<f64>| -> Result<usize> {
        match d {
            None => Ok(points),
            Some(d) if d.is_finite() && d > 0.0 => {
                Ok(points.min((d / COMM_STEP_S).round() as usize + 1).max(3))
            }
            Some(d) => bail!("duration {d} s must be a positive number"),
        }
    };

    progress("(a) FMU calls");
    let fmus = fmu_costs(&desc, opts)?;
    progress("(b) communication points");
    let (step, first_run) = step_distribution(&desc, &source, &sys_opts, points, opts)?;
    progress("(c) end-to-end runs");
    let end_to_end = end_to_end(opts, &spec, points)?;
    progress("(d) controller synthesis");
    let design = design_bench(opts)?;
    progress("(e) campaign");
    let campaign = campaign(&desc, &source, opts, limit(opts.trial_duration_s)?, points)?;
    let fmpy = match &opts.python {
        Some(py) => {
            progress("(f) fmpy loop");
            fmpy_bench(
                opts,
                py,
                limit(opts.fmpy_duration_s)? - 1,
                &first_run,
                Some(step.step),
            )
        }
        None => Err("no Python given".into()),
    };
    let realtime = if opts.realtime_s > 0.0 {
        progress("(g) paced real-time run");
        let mut sys = System::build(&desc, &source, &sys_opts)?;
        let n = limit(Some(opts.realtime_s))? - 1;
        let r = crate::commands::realtime::run_realtime(
            &mut sys,
            n,
            Duration::from_secs_f64(COMM_STEP_S),
        )?;
        sys.terminate()?;
        Some(r)
    } else {
        None
    };
    let mut machine = machine;
    machine.load_average_1m_end = load_average();
    Ok(BenchReport {
        machine,
        record: opts.record.clone(),
        fmus,
        step,
        end_to_end,
        design,
        campaign,
        fmpy,
        realtime,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// Runs every measurement (quietly).
pub fn run_bench(opts: &BenchOptions) -> Result<BenchReport> {
    run_bench_with(opts, |_| {})
}

// ---- the command ----

#[derive(clap::Args)]
pub struct BenchArgs {
    /// A short smoke-test configuration (5 s records, fewer repeats).
    #[arg(long)]
    quick: bool,
    /// Also write the report as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Skip the fmpy comparison.
    #[arg(long)]
    no_fmpy: bool,
    /// Length of the paced real-time run in seconds (0 skips it).
    #[arg(long)]
    realtime: Option<f64>,
    /// Campaign trials per thread count.
    #[arg(long)]
    trials: Option<usize>,
}

/// `marths bench`.
pub fn main(args: BenchArgs) -> Result<()> {
    let mut opts = if args.quick {
        crate::commands::bench::BenchOptions::quick()
    } else {
        crate::commands::bench::BenchOptions::default()
    };
    if args.no_fmpy {
        opts.python = None;
    }
    if let Some(s) = args.realtime {
        opts.realtime_s = s;
    }
    if let Some(k) = args.trials {
        opts.trials = k;
    }
    let started = std::time::Instant::now();
    let report = crate::commands::bench::run_bench_with(&opts, |m| {
        eprintln!("[{:>6.1} s] {m}", started.elapsed().as_secs_f64())
    })?;
    print!("{}", report.table());
    if let Some(p) = args.json {
        crate::engine::run::write_atomic(&p, &serde_json::to_string_pretty(&report.to_json())?)?;
        println!("report: {}", p.display());
    }
    Ok(())
}

//! `marths bench`: performance of the FMUs, the master and the whole bench, against the budget of
//! a real-time hybrid simulation at 1024 Hz and against the tools people use instead.
//!
//! Measured in one run (each with warm-up and repeats, order statistics where there are enough
//! samples):
//! * (a) per instance of the benchmark system, loaded alone from `dist/*.fmu` and parameterised
//!   as in the system: `fmi2DoStep`, `fmi2GetReal` of all Real outputs, `fmi2SetReal` of all Real
//!   inputs (each call timed with `Instant`, plus a batched mean of `fmi2DoStep`);
//! * (b) one communication point of the four-instance system (`System::step`: inputs, steps and
//!   output propagation), every step of full record runs timed, against the budget (median
//!   <= 1/100 and p99.9 <= 1/20 of 1/1024 s) and the lab-point target (median <= 1.5 us);
//! * (c) a full record run end to end (load the .ssp, build, run, record, J1-J10);
//! * (d) the controller synthesis run at FMU initialisation (`Controller::design`, default
//!   parameters), target < 20 ms;
//! * (e) campaign throughput: K uncertain-plant trials (build + run + J1-J10 each) on 1 thread and
//!   on all cores (each `System` built inside its worker: the FMI instances are not `Send`);
//! * (f) the peers ([`peers`]): the shipped system in the Rust master (dependency order and
//!   Jacobi), a plain fmpy loop, the generic SSP-driven Python master, libcosim (with and without
//!   an observer) and Ecos (with and without its CSV), side by side in rounds, with the ratios
//!   and the targets (>= 15x the plain fmpy loop, >= 10x libcosim);
//! * (g) optionally, a paced real-time run ([`crate::ops::realtime`]).
//!
//! The computation returns data ([`BenchReport`]); `crate::report::bench` renders it. On a shared
//! machine (other builds running) the absolute numbers move; ratios are taken from measurements
//! made in the same run, the peers run in interleaved rounds, and campaign repeats alternate serial
//! and parallel.

mod parts;
pub mod peers;

pub use parts::{CampaignBench, DesignBench, EndToEnd, FmuCost, Machine, StepBench, machine};
pub use peers::{PeerId, PeerOptions, PeersReport};

use crate::benchmark::run::{RunSpec, apply_spec, record_points, system_options};
use crate::engine::cosim::System;
use crate::engine::pacing::{RealtimeReport, Stats, load_average_1m};
use crate::engine::ssp::SystemDescription;
use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The benchmark's communication step (s).
pub const COMM_STEP_S: f64 = marths_benchmark::DT_S;
/// Budget of one communication point at the median: 1/100 of the step.
pub const BUDGET_MEDIAN_S: f64 = COMM_STEP_S / 100.0;
/// Budget of one communication point at p99.9: 1/20 of the step.
pub const BUDGET_P999_S: f64 = COMM_STEP_S / 20.0;
/// Target of a lab communication point of the four-instance system, at the median of (b).
pub const LAB_POINT_TARGET_S: f64 = 1.5e-6;
/// Target of the controller synthesis at initialisation.
pub const DESIGN_TARGET_S: f64 = 0.020;
/// Target of the campaign speed-up on 2 cores.
pub const SPEEDUP_TARGET: f64 = 1.8;
/// Target of the plain fmpy loop's cost over the Rust master's (dependency order, same run).
pub const PLAIN_FMPY_RATIO_TARGET: f64 = 15.0;
/// Target of libcosim's cost over the Rust master's (same run).
pub const LIBCOSIM_RATIO_TARGET: f64 = 10.0;

/// What to measure and how often.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// The benchmark system (an .ssp archive or .ssd file).
    pub system: PathBuf,
    /// Folder of the .fmu files measured alone in (a) (the system's component sources are looked
    /// up there by file name).
    pub fmu_dir: PathBuf,
    /// Ground motion of the runs of (b)-(e) and (g) (the peers run the system as shipped).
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
    /// The peers of (f); `None`: skip (f).
    pub peers: Option<PeerOptions>,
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
            peers: Some(PeerOptions {
                rounds: 3,
                // 16 + 40 x 1024 points: nearly all of El Centro (42 168 steps).
                blocks: 40,
                block_points: 1024,
                warmup: 16,
                python: Some(if venv.exists() {
                    venv
                } else {
                    PathBuf::from("python3")
                }),
                scripts: PathBuf::from("scripts"),
            }),
            realtime_s: 10.0,
        }
    }
}

impl BenchOptions {
    /// A short configuration (for a smoke test): fewer calls, runs and trials, 5 s records, one
    /// round of 4 s per peer.
    pub fn quick() -> Self {
        let d = Self::default();
        Self {
            fmu_calls: 5000,
            step_runs: 1,
            end_to_end_runs: 2,
            design_runs: 10,
            trials: 4,
            trial_duration_s: Some(5.0),
            campaign_repeats: 1,
            peers: d.peers.clone().map(|p| PeerOptions {
                rounds: 1,
                blocks: 4,
                ..p
            }),
            realtime_s: 2.0,
            ..d
        }
    }
}

/// A target of issue 14 and where the run stands.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Which target.
    pub kind: TargetKind,
    /// What was measured (seconds for the lab point, a ratio otherwise); `Err`: why not.
    pub measured: std::result::Result<f64, String>,
    /// The bound: at most this (lab point), at least this (ratios).
    pub bound: f64,
}

/// Which target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TargetKind {
    /// (b)'s median point <= [`LAB_POINT_TARGET_S`].
    LabPoint,
    /// Plain fmpy loop / Rust master (dependency order), median block means, >= 15.
    PlainFmpy,
    /// libcosim (no observer) / Rust master (Jacobi), median block means, >= 10.
    Libcosim,
}

impl Target {
    /// Met (`None`: not measured).
    pub fn met(&self) -> Option<bool> {
        let v = *self.measured.as_ref().ok()?;
        Some(match self.kind {
            TargetKind::LabPoint => v <= self.bound,
            TargetKind::PlainFmpy | TargetKind::Libcosim => v >= self.bound,
        })
    }
}

/// What the plain fmpy loop's point is made of: its FMI calls at fmpy's cost per call against the
/// Rust master's (from (a)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CallCost {
    /// FMI calls per point of the plain loop (counted by the script).
    pub calls: usize,
    /// fmpy `getReal` of the controller's evaluated outputs, median per call.
    pub fmpy_call_s: f64,
    /// The same call in the Rust master ((a) "same, again", net of the timer).
    pub rust_call_s: f64,
}

/// Everything measured.
#[derive(Debug, Clone)]
pub struct BenchReport {
    /// The machine the numbers were taken on (CPU, cores, kernel, clock source, load, timer cost).
    pub machine: Machine,
    /// The ground motion of (b)-(e) and (g).
    pub record: String,
    /// (a): the FMI call costs of each instance alone.
    pub fmus: Vec<FmuCost>,
    /// (b): one communication point of the whole system, against the budget.
    pub step: StepBench,
    /// (c): full record runs end to end.
    pub end_to_end: EndToEnd,
    /// (d): the controller synthesis at initialisation.
    pub design: DesignBench,
    /// (e): campaign throughput on 1 thread and on all cores.
    pub campaign: CampaignBench,
    /// `Err`: why (f) was not measured.
    pub peers: std::result::Result<PeersReport, String>,
    /// The targets (lab point, plain fmpy ratio, libcosim ratio) and where the run stands.
    pub targets: Vec<Target>,
    /// The plain fmpy loop's FMI calls at fmpy's and the Rust master's cost per call (`None` when
    /// (f) did not measure them).
    pub call_cost: Option<CallCost>,
    /// (g): the paced real-time run (`None`: skipped).
    pub realtime: Option<RealtimeReport>,
    /// Wall time of the whole bench (s).
    pub wall_s: f64,
}

fn stats_json(s: &Stats) -> serde_json::Value {
    s.to_json()
}

impl BenchReport {
    /// The report as a JSON object (seconds).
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
            "budget": {
                "comm_step_s": COMM_STEP_S,
                "median_s": BUDGET_MEDIAN_S,
                "p999_s": BUDGET_P999_S,
                "lab_point_median_s": LAB_POINT_TARGET_S,
            },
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
                "lab_point_ok": self.step.lab_point_ok,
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
            "peers": match &self.peers {
                Ok(p) => p.to_json(),
                Err(why) => json!({"skipped": why}),
            },
            "targets": self.targets.iter().map(|t| json!({
                "target": match t.kind {
                    TargetKind::LabPoint => "lab_point_median_s",
                    TargetKind::PlainFmpy => "plain_fmpy_over_rust_gauss_seidel",
                    TargetKind::Libcosim => "libcosim_over_rust_jacobi",
                },
                "measured": t.measured.as_ref().ok(),
                "not_measured": t.measured.as_ref().err(),
                "bound": t.bound,
                "met": t.met(),
            })).collect::<Vec<_>>(),
            "call_cost": self.call_cost.map(|c| json!({
                "calls": c.calls,
                "fmpy_call_s": c.fmpy_call_s,
                "rust_call_s": c.rust_call_s,
            })),
            "realtime": self.realtime.as_ref().map(|r| r.to_json()),
            "wall_s": self.wall_s,
        })
    }
}

fn targets(step: &StepBench, peers: &std::result::Result<PeersReport, String>) -> Vec<Target> {
    let ratio = |peer: PeerId, rust: PeerId| -> std::result::Result<f64, String> {
        let p = peers.as_ref().map_err(|why| why.clone())?;
        if let Some(r) = p.ratio(peer, rust) {
            return Ok(r.block);
        }
        let why = [peer, rust].iter().find_map(|id| {
            p.peers
                .iter()
                .find(|x| x.id == *id)
                .and_then(|x| x.outcome.as_ref().err())
                .map(|e| format!("{}: {e}", id.key()))
        });
        Err(why.unwrap_or_else(|| "not measured".into()))
    };
    vec![
        Target {
            kind: TargetKind::LabPoint,
            measured: Ok(step.step.median_s),
            bound: LAB_POINT_TARGET_S,
        },
        Target {
            kind: TargetKind::PlainFmpy,
            measured: ratio(PeerId::PlainFmpy, PeerId::RustGaussSeidel),
            bound: PLAIN_FMPY_RATIO_TARGET,
        },
        Target {
            kind: TargetKind::Libcosim,
            measured: ratio(PeerId::Libcosim, PeerId::RustJacobi),
            bound: LIBCOSIM_RATIO_TARGET,
        },
    ]
}

fn call_cost(
    fmus: &[FmuCost],
    machine: &Machine,
    peers: &std::result::Result<PeersReport, String>,
) -> Option<CallCost> {
    let plain = peers.as_ref().ok()?.measure(PeerId::PlainFmpy)?;
    let controller = fmus.iter().find(|c| c.instance == "controller")?;
    Some(CallCost {
        calls: plain.calls_per_point.iter().map(|(_, n)| n).sum(),
        fmpy_call_s: plain.getreal_call_s?,
        rust_call_s: (controller.get_outputs_again.median_s - machine.timer_overhead_s).max(1e-9),
    })
}

/// Runs every measurement; `progress` gets a line before each part.
pub fn run_bench_with(opts: &BenchOptions, mut progress: impl FnMut(&str)) -> Result<BenchReport> {
    let started = Instant::now();
    let mut machine = machine();
    let spec = RunSpec {
        record: opts.record.clone(),
        ..RunSpec::default()
    };
    let load = || {
        SystemDescription::load(&opts.system).with_context(|| {
            "loading the benchmark system (build it with `marths package --out dist`)".to_string()
        })
    };
    let (shipped, source) = load()?;
    let mut desc = shipped.clone();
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
    let fmus = parts::fmu_costs(&desc, opts)?;
    progress("(b) communication points");
    let step = parts::step_distribution(&desc, &source, &sys_opts, points, opts)?;
    progress("(c) end-to-end runs");
    let end_to_end = parts::end_to_end(opts, &spec, points)?;
    progress("(d) controller synthesis");
    let design = parts::design_bench(opts)?;
    progress("(e) campaign");
    let campaign = parts::campaign(&desc, &source, opts, limit(opts.trial_duration_s)?, points)?;
    let peers = match &opts.peers {
        Some(p) => {
            progress("(f) peers");
            peers::run_peers(&opts.system, &shipped, &source, p, &mut progress)
                .map_err(|e| format!("{e:#}"))
        }
        None => Err("not run (--no-peers)".into()),
    };
    let realtime = if opts.realtime_s > 0.0 {
        progress("(g) paced real-time run");
        let mut sys = System::build(&desc, &source, &sys_opts)?;
        let n = limit(Some(opts.realtime_s))? - 1;
        let r =
            crate::engine::pacing::run_realtime(&mut sys, n, Duration::from_secs_f64(COMM_STEP_S))?;
        sys.terminate()?;
        Some(r)
    } else {
        None
    };
    machine.load_average_1m_end = load_average_1m();
    Ok(BenchReport {
        targets: targets(&step, &peers),
        call_cost: call_cost(&fmus, &machine, &peers),
        machine,
        record: opts.record.clone(),
        fmus,
        step,
        end_to_end,
        design,
        campaign,
        peers,
        realtime,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// Runs every measurement (quietly).
pub fn run_bench(opts: &BenchOptions) -> Result<BenchReport> {
    run_bench_with(opts, |_| {})
}

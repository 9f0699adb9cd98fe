//! Parts (a)-(e) of `marths bench`: the machine, each FMU alone, one communication point, whole
//! runs, the controller synthesis and campaign throughput (see [`super`] for what each measures).

use super::{
    BUDGET_MEDIAN_S, BUDGET_P999_S, BenchOptions, COMM_STEP_S, DESIGN_TARGET_S, LAB_POINT_TARGET_S,
    SPEEDUP_TARGET,
};
use crate::benchmark::run::{RunSpec, apply_spec, benchmark_metrics, system_options};
use crate::engine::cosim::{System, SystemOptions};
use crate::engine::fmu::{Fmu, VarType};
use crate::engine::pacing::{Stats, load_average_1m};
use crate::engine::run::run_system;
use crate::engine::ssp::{FmuSource, SystemDescription};
use anyhow::{Context, Result, anyhow, bail};
use fmi::fmi2::schema::Causality;
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// The machine and its state when the bench ran.
#[derive(Debug, Clone)]
pub struct Machine {
    /// The CPU's `model name` in /proc/cpuinfo (`unknown` where absent).
    pub cpu_model: String,
    /// Logical CPUs this process may use (`available_parallelism`).
    pub logical_cpus: usize,
    /// The kernel release (/proc/sys/kernel/osrelease).
    pub kernel: String,
    /// The kernel's current clock source (`tsc`, `kvm-clock`, ...), which sets the cost of reading
    /// the time.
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
    /// The instance's name in the system (`controller`, `plant`, `ns`, `ref`).
    pub instance: String,
    /// Its FMU's model identifier.
    pub model_identifier: String,
    /// Real outputs read by each `fmi2GetReal`.
    pub n_outputs: usize,
    /// Real inputs set by each `fmi2SetReal`.
    pub n_inputs: usize,
    /// One `fmi2DoStep` of 1/1024 s, each call timed.
    pub do_step: Stats,
    /// Median over blocks of 100 back-to-back `fmi2DoStep` calls of the block mean (no timer
    /// overhead per call).
    pub do_step_batched_mean_s: f64,
    /// One `fmi2GetReal` of all Real outputs right after the step (the outputs evaluated then).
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
    /// Full record runs timed.
    pub runs: usize,
    /// Pooled over all runs.
    pub step: Stats,
    /// Median of each run.
    pub run_medians_s: Vec<f64>,
    /// The median is within [`BUDGET_MEDIAN_S`] (1/100 of the step).
    pub median_ok: bool,
    /// The 99.9th percentile is within [`BUDGET_P999_S`] (1/20 of the step).
    pub p999_ok: bool,
    /// The median is at most [`LAB_POINT_TARGET_S`].
    pub lab_point_ok: bool,
}

/// (c) Whole runs.
#[derive(Debug, Clone)]
pub struct EndToEnd {
    /// Communication points recorded per run (t = 0 included).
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
    /// One controller synthesis with the default parameters.
    pub design: Stats,
    /// The median is below [`DESIGN_TARGET_S`].
    pub ok: bool,
}

/// (e) Campaign throughput.
#[derive(Debug, Clone)]
pub struct CampaignBench {
    /// Trials per campaign.
    pub trials: usize,
    /// Communication points of each trial.
    pub points_per_trial: usize,
    /// Threads of the parallel campaigns.
    pub threads: usize,
    /// Wall time of each campaign on 1 thread (s).
    pub serial_s: Vec<f64>,
    /// Wall time of each campaign on `threads` threads (s).
    pub parallel_s: Vec<f64>,
    /// Trials per second on 1 thread, at the median.
    pub serial_trials_per_s: f64,
    /// Trials per second on `threads` threads, at the median.
    pub parallel_trials_per_s: f64,
    /// median serial time / median parallel time.
    pub speedup: f64,
    /// The speed-up reaches [`SPEEDUP_TARGET`].
    pub ok: bool,
    /// CPU time (user + system, all threads of the process) of each campaign on 1 thread (s):
    /// equal CPU time on 1 and N threads with a speed-up below N means the cores were not ours (a
    /// shared machine), more CPU time on N threads means contention in the work itself.
    pub serial_cpu_s: Vec<f64>,
    /// CPU time of each campaign on `threads` threads (s), as `serial_cpu_s`.
    pub parallel_cpu_s: Vec<f64>,
    /// Both thread counts gave identical J1-J10 for every trial.
    pub deterministic: bool,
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
    let load_average_1m = load_average_1m();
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
pub(super) fn fmu_costs(desc: &SystemDescription, opts: &BenchOptions) -> Result<Vec<FmuCost>> {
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
        slave.set_named(fmu, &c.parameters)?;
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

/// (b) Every `System::step` of `runs` full runs.
pub(super) fn step_distribution(
    desc: &SystemDescription,
    source: &FmuSource,
    sys_opts: &SystemOptions,
    points: usize,
    opts: &BenchOptions,
) -> Result<StepBench> {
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
    let mut run_medians_s = Vec::with_capacity(runs);
    let mut row = Vec::new();
    for _ in 0..runs {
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
        run_medians_s.push(Stats::from_ns(&mut ns).median_s);
    }
    let step = Stats::from_ns(&mut pooled);
    Ok(StepBench {
        steps_per_run: steps,
        runs,
        step,
        run_medians_s,
        median_ok: step.median_s <= BUDGET_MEDIAN_S,
        p999_ok: step.p999_s <= BUDGET_P999_S,
        lab_point_ok: step.median_s <= LAB_POINT_TARGET_S,
    })
}

/// (c) Whole runs, as `marths run` does them (without writing files).
pub(super) fn end_to_end(opts: &BenchOptions, spec: &RunSpec, points: usize) -> Result<EndToEnd> {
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
pub(super) fn design_bench(opts: &BenchOptions) -> Result<DesignBench> {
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

pub(super) fn campaign(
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

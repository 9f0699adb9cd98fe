//! The peers of `marths bench`: the same four FMU instances of the shipped `dist/benchmark.ssp`
//! (El Centro x 0.4, RCHP, nominal plant, noise on) coupled by the Rust master in both coupling
//! modes and by the tools people use instead, measured side by side in one run.
//!
//! Each peer runs as docs/performance.md ("Peers") describes: set-up untimed, `warmup` untimed
//! points, then timed blocks of `block_points` points. Every peer gives the wall time of each
//! block; the Rust master and the Python loops also give each point's (chained: one clock read per
//! point, so a block's points add up to the block). The statistic every peer shares is the median
//! over blocks of the block's mean per point; ratios are taken between medians of the same
//! statistic. The peers run in `rounds` rounds, each round every peer once in a fixed order, so a
//! change of machine load falls on all of them.
//!
//! After its last point each peer hands over its outputs, compared with the Rust master's after
//! as many points (the Gauss-Seidel run for the dependency-ordered Python loops, the Jacobi run
//! for libcosim and Ecos): a peer that computed something else is flagged, not ranked.
//!
//! The Python peers are the scripts `scripts/bench_*.py`, each run in its own process (a crash of
//! a native library then costs one row, not the bench); where one cannot run, its row carries the
//! reason instead of numbers.

use crate::engine::cosim::{Algorithm, System, SystemOptions};
use crate::engine::fmu::Value;
use crate::engine::pacing::Stats;
use crate::engine::ssp::{FmuSource, SystemDescription};
use anyhow::{Result, bail};
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A peer script that runs longer than this is stopped (its row says so).
pub const PEER_TIMEOUT: Duration = Duration::from_secs(900);

/// Relative tolerance of the final outputs of a peer that computes in binary64 (the Python loops,
/// libcosim): the third-party tests find them equal bit for bit; libcosim's integer-nanosecond
/// clock is the only difference allowed for.
pub const FINAL_RTOL: f64 = 1e-9;

/// One contender.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum PeerId {
    /// The Rust master in dependency order (Gauss-Seidel), as `marths run`.
    RustGaussSeidel,
    /// The Rust master with every connection one step late (Jacobi), as `marths run --jacobi`.
    RustJacobi,
    /// The loop a user writes by hand for this system with fmpy (`scripts/bench_plain_fmpy.py`).
    PlainFmpy,
    /// The generic SSP-driven Python master of the tests on fmpy (`scripts/bench_fmpy_loop.py`).
    GenericPyMaster,
    /// libcosim through libcosimpy, recording nothing (`scripts/bench_libcosim.py`).
    Libcosim,
    /// libcosim with a time-series observer of every Real output (`bench_libcosim.py --observer`).
    LibcosimObserver,
    /// Ecos (ecospy's `ecos simulate`) without its CSV (`scripts/bench_ecos.py --no-csv`).
    Ecos,
    /// Ecos writing every variable at every point to its CSV (`scripts/bench_ecos.py`).
    EcosCsv,
}

/// How a peer couples the instances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coupling {
    /// Dependency order plant -> ns -> controller, then the plant's `u` (`marths run`).
    DependencyOrder,
    /// Every connection one step late (libcosim's fixed-step algorithm, `marths run --jacobi`).
    Jacobi,
    /// Jacobi in Ecos' call order (outputs read again after a point's inputs are set).
    JacobiEcosOrder,
}

impl PeerId {
    /// Every peer, in the order each round runs them.
    pub const ALL: [PeerId; 8] = [
        PeerId::RustGaussSeidel,
        PeerId::RustJacobi,
        PeerId::PlainFmpy,
        PeerId::GenericPyMaster,
        PeerId::Libcosim,
        PeerId::LibcosimObserver,
        PeerId::Ecos,
        PeerId::EcosCsv,
    ];

    /// The key in JSON and in the scripts' output.
    pub fn key(self) -> &'static str {
        match self {
            PeerId::RustGaussSeidel => "rust-gauss-seidel",
            PeerId::RustJacobi => "rust-jacobi",
            PeerId::PlainFmpy => "plain-fmpy",
            PeerId::GenericPyMaster => "generic-pymaster",
            PeerId::Libcosim => "libcosim",
            PeerId::LibcosimObserver => "libcosim-observer",
            PeerId::Ecos => "ecos",
            PeerId::EcosCsv => "ecos-csv",
        }
    }

    /// How it couples.
    pub fn coupling(self) -> Coupling {
        match self {
            PeerId::RustGaussSeidel | PeerId::PlainFmpy | PeerId::GenericPyMaster => {
                Coupling::DependencyOrder
            }
            PeerId::RustJacobi | PeerId::Libcosim | PeerId::LibcosimObserver => Coupling::Jacobi,
            PeerId::Ecos | PeerId::EcosCsv => Coupling::JacobiEcosOrder,
        }
    }

    /// The Rust master's mode of the same coupling (whose outputs it is checked against, and
    /// against which its ratio is like for like).
    pub fn rust_counterpart(self) -> PeerId {
        match self.coupling() {
            Coupling::DependencyOrder => PeerId::RustGaussSeidel,
            Coupling::Jacobi | Coupling::JacobiEcosOrder => PeerId::RustJacobi,
        }
    }

    /// The Rust master itself.
    pub fn is_rust(self) -> bool {
        matches!(self, PeerId::RustGaussSeidel | PeerId::RustJacobi)
    }

    /// The script (in the scripts folder) and its extra arguments; `None` for the Rust master.
    fn script(self) -> Option<(&'static str, &'static [&'static str])> {
        match self {
            PeerId::RustGaussSeidel | PeerId::RustJacobi => None,
            PeerId::PlainFmpy => Some(("bench_plain_fmpy.py", &[])),
            PeerId::GenericPyMaster => Some(("bench_fmpy_loop.py", &[])),
            PeerId::Libcosim => Some(("bench_libcosim.py", &[])),
            PeerId::LibcosimObserver => Some(("bench_libcosim.py", &["--observer"])),
            PeerId::Ecos => Some(("bench_ecos.py", &["--no-csv"])),
            PeerId::EcosCsv => Some(("bench_ecos.py", &[])),
        }
    }

    fn algorithm(self) -> Algorithm {
        match self.rust_counterpart() {
            PeerId::RustGaussSeidel => Algorithm::GaussSeidel,
            _ => Algorithm::Jacobi,
        }
    }
}

/// How the peers are run.
#[derive(Debug, Clone)]
pub struct PeerOptions {
    /// Rounds (each peer once per round).
    pub rounds: usize,
    /// Timed blocks per peer and round.
    pub blocks: usize,
    /// Points per timed block.
    pub block_points: usize,
    /// Untimed points before the first block.
    pub warmup: usize,
    /// Python interpreter with fmpy, libcosimpy and ecospy (`scripts/setup.sh`'s .venv); `None`:
    /// only the Rust master.
    pub python: Option<PathBuf>,
    /// Folder of the `bench_*.py` scripts.
    pub scripts: PathBuf,
}

/// One run of one peer.
#[derive(Debug, Clone, PartialEq)]
pub struct PeerRound {
    /// Points of each timed block, in run order (Ecos' blocks are its own 10 % intervals).
    pub block_points: Vec<usize>,
    /// Wall time of each timed block (ns).
    pub block_ns: Vec<u64>,
    /// Each timed point (chained), where the loop is ours.
    pub point_ns: Option<Vec<u64>>,
    /// Wall time of all timed blocks (s).
    pub timed_wall_s: f64,
    /// Process CPU time over the timed points (all threads), where measured.
    pub timed_cpu_s: Option<f64>,
    /// Points from the initial one after which `final_values` were read.
    pub final_points: usize,
    /// The outputs after the last point, `(instance.variable, value)`.
    pub final_values: Vec<(String, f64)>,
    /// Outputs the peer hands over but that are not comparable, with the reason.
    pub not_compared: Vec<(String, String)>,
    /// Decimals the peer prints its values with (Ecos' CSV: 6); `None`: binary64.
    pub final_decimals: Option<u32>,
    /// The tool and its version.
    pub tool: String,
    /// FMI calls per point, by function, where counted.
    pub calls_per_point: Vec<(String, usize)>,
    /// fmpy's `getReal` of the controller's outputs, median per call (the plain loop).
    pub getreal_call_s: Option<f64>,
}

/// The comparison of a peer's final outputs with the Rust master's.
#[derive(Debug, Clone, PartialEq)]
pub struct FinalCheck {
    /// The Rust master's mode compared with.
    pub against: PeerId,
    /// Points after which each round's outputs were compared.
    pub final_points: Vec<usize>,
    /// Outputs compared per round.
    pub compared: usize,
    /// Outputs the peer hands over that are not comparable, with the reason.
    pub not_compared: Vec<(String, String)>,
    /// The largest absolute deviation over all rounds and outputs.
    pub max_abs_dev: f64,
    /// The largest deviation over all rounds and outputs relative to the larger magnitude of the
    /// two values.
    pub max_rel_dev: f64,
    /// The output of `max_rel_dev` (empty: every output equal).
    pub worst: String,
    /// The tolerance: relative `FINAL_RTOL`, or half a unit of the printed last decimal.
    pub decimals: Option<u32>,
    /// Outputs out of tolerance (all rounds), up to 5 with the values.
    pub failures: Vec<String>,
}

impl FinalCheck {
    /// Every compared output within tolerance.
    pub fn ok(&self) -> bool {
        self.failures.is_empty()
    }
}

/// A peer's measurements over all rounds.
#[derive(Debug, Clone, PartialEq)]
pub struct PeerMeasure {
    /// The tool and its version.
    pub tool: String,
    /// Rounds it ran.
    pub rounds: usize,
    /// Timed points per round.
    pub points_per_round: usize,
    /// One sample per block of every round: the block's mean per point.
    pub block_mean: Stats,
    /// Each round's median block mean.
    pub round_medians_s: Vec<f64>,
    /// Every timed point of every round, where the loop is ours.
    pub point: Option<Stats>,
    /// Process CPU time / wall time over the timed points, where measured.
    pub cpu_per_wall: Option<f64>,
    /// `Err`: why the outputs were not compared.
    pub check: std::result::Result<FinalCheck, String>,
    /// FMI calls per point, by function, where the script counts them.
    pub calls_per_point: Vec<(String, usize)>,
    /// fmpy's `getReal` of the controller's outputs, median per call (s; the plain loop only).
    pub getreal_call_s: Option<f64>,
}

/// A peer's row: numbers, or why there are none.
#[derive(Debug, Clone, PartialEq)]
pub struct PeerResult {
    /// The peer.
    pub id: PeerId,
    /// Its measurements, or why there are none (the peer could not start, failed or timed out).
    pub outcome: std::result::Result<PeerMeasure, String>,
}

/// A peer's cost over a Rust master mode's (same statistic, same run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ratio {
    /// The peer whose cost is the numerator.
    pub peer: PeerId,
    /// The Rust master mode of the same coupling, the denominator.
    pub rust: PeerId,
    /// Median block mean over median block mean.
    pub block: f64,
    /// Median point over median point, where both timed each point.
    pub point: Option<f64>,
}

/// Everything the peers part measured.
#[derive(Debug, Clone, PartialEq)]
pub struct PeersReport {
    /// Rounds run (each peer once per round).
    pub rounds: usize,
    /// Timed blocks per peer and round.
    pub blocks: usize,
    /// Points per timed block.
    pub block_points: usize,
    /// Untimed points before the first block.
    pub warmup: usize,
    /// The shipped system's settings the peers ran with (`instance.parameter`, value).
    pub settings: Vec<(String, String)>,
    /// Every peer's row, in the order of [`PeerId::ALL`].
    pub peers: Vec<PeerResult>,
    /// Each peer's cost over its Rust counterpart's.
    pub ratios: Vec<Ratio>,
}

impl PeersReport {
    /// A peer's measurements, if it ran.
    pub fn measure(&self, id: PeerId) -> Option<&PeerMeasure> {
        self.peers
            .iter()
            .find(|p| p.id == id)
            .and_then(|p| p.outcome.as_ref().ok())
    }

    /// The ratio of `peer` over `rust`, if both ran.
    pub fn ratio(&self, peer: PeerId, rust: PeerId) -> Option<&Ratio> {
        self.ratios
            .iter()
            .find(|r| r.peer == peer && r.rust == rust)
    }
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Real(x) => format!("{x}"),
        Value::Integer(i) => i.to_string(),
        Value::Boolean(b) => b.to_string(),
        Value::String(s) => s.clone(),
    }
}

/// The settings of the shipped system that say what the peers ran.
fn settings(desc: &SystemDescription) -> Vec<(String, String)> {
    let wanted = [
        ("ns", "ground_motion"),
        ("ns", "ground_motion_scale"),
        ("controller", "mode"),
    ];
    wanted
        .iter()
        .filter_map(|(inst, name)| {
            let c = desc.components.iter().find(|c| c.name == *inst)?;
            let (_, v) = c.parameters.iter().find(|(n, _)| n == name)?;
            Some((format!("{inst}.{name}"), value_text(v)))
        })
        .collect()
}

fn cpu_time_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec.
    if unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) } != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn system_options(algorithm: Algorithm) -> SystemOptions {
    SystemOptions {
        dt: marths_benchmark::DT_S,
        algorithm,
        ..SystemOptions::default()
    }
}

/// One round of the Rust master: build (untimed), `warmup` points, `blocks` x `block_points`
/// timed `System::step` calls.
fn rust_round(
    desc: &SystemDescription,
    source: &FmuSource,
    id: PeerId,
    opts: &PeerOptions,
) -> Result<PeerRound> {
    let mut sys = System::build(desc, source, &system_options(id.algorithm()))?;
    for _ in 0..opts.warmup {
        sys.step()?;
    }
    let n = opts.blocks * opts.block_points;
    let mut point_ns: Vec<u64> = Vec::with_capacity(n);
    let mut block_ns = Vec::with_capacity(opts.blocks);
    let cpu0 = cpu_time_s();
    let wall0 = Instant::now();
    let mut t_prev = Instant::now();
    for _ in 0..opts.blocks {
        let t_block = t_prev;
        for _ in 0..opts.block_points {
            sys.step()?;
            let now = Instant::now();
            point_ns.push((now - t_prev).as_nanos() as u64);
            t_prev = now;
        }
        block_ns.push((t_prev - t_block).as_nanos() as u64);
    }
    let timed_wall_s = wall0.elapsed().as_secs_f64();
    let timed_cpu_s = cpu_time_s() - cpu0;
    let mut row = Vec::new();
    sys.outputs_into(&mut row);
    let final_values = sys.output_names().into_iter().zip(row).collect();
    sys.terminate()?;
    Ok(PeerRound {
        block_points: vec![opts.block_points; opts.blocks],
        block_ns,
        point_ns: Some(point_ns),
        timed_wall_s,
        timed_cpu_s: Some(timed_cpu_s),
        final_points: opts.warmup + n,
        final_values,
        not_compared: Vec::new(),
        final_decimals: None,
        tool: format!("marths {} (this binary)", env!("CARGO_PKG_VERSION")),
        calls_per_point: Vec::new(),
        getreal_call_s: None,
    })
}

/// Runs `cmd`, stopping it after `timeout`; returns stdout, or why it gave none.
fn output_with_timeout(mut cmd: Command, timeout: Duration) -> std::result::Result<String, String> {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", cmd.get_program().to_string_lossy()))?;
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = r.read_to_string(&mut s);
            s
        })
    };
    let out = drain(Box::new(child.stdout.take().expect("piped stdout")));
    let err = drain(Box::new(child.stderr.take().expect("piped stderr")));
    let started = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if started.elapsed() > timeout => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!("stopped after {} s", timeout.as_secs()));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => return Err(format!("waiting for it: {e}")),
        }
    };
    let stdout = out.join().unwrap_or_default();
    let stderr = err.join().unwrap_or_default();
    if !status.success() {
        // The whole error goes to the JSON; tables show its first and last lines.
        return Err(format!(
            "exited with {status}; stderr:\n{}",
            stderr.trim_end()
        ));
    }
    Ok(stdout)
}

fn json_u64s(v: &serde_json::Value, key: &str) -> std::result::Result<Vec<u64>, String> {
    v.get(key)
        .and_then(|x| x.as_array())
        .ok_or_else(|| format!("no '{key}' list"))?
        .iter()
        .map(|x| {
            x.as_u64()
                .ok_or_else(|| format!("'{key}': {x} is not a count"))
        })
        .collect()
}

fn json_pairs<T>(
    v: &serde_json::Value,
    key: &str,
    f: impl Fn(&serde_json::Value) -> Option<T>,
) -> std::result::Result<Vec<(String, T)>, String> {
    let Some(obj) = v.get(key).and_then(|x| x.as_object()) else {
        return Err(format!("no '{key}' object"));
    };
    obj.iter()
        .map(|(k, x)| {
            f(x).map(|t| (k.clone(), t))
                .ok_or_else(|| format!("'{key}.{k}': unexpected {x}"))
        })
        .collect()
}

/// A peer script's JSON (`scripts/marths_peers/common.py`) as a round.
fn parse_round(id: PeerId, text: &str) -> std::result::Result<PeerRound, String> {
    let v: serde_json::Value =
        serde_json::from_str(text.trim()).map_err(|e| format!("printed no JSON ({e})"))?;
    if v.get("peer").and_then(|p| p.as_str()) != Some(id.key()) {
        return Err(format!(
            "printed the JSON of another peer: {:?}",
            v.get("peer")
        ));
    }
    let f64_of = |k: &str| v.get(k).and_then(|x| x.as_f64());
    let extra = v.get("extra").cloned().unwrap_or(serde_json::Value::Null);
    let block_points: Vec<usize> = json_u64s(&v, "block_points")?
        .into_iter()
        .map(|n| n as usize)
        .collect();
    let block_ns = json_u64s(&v, "block_ns")?;
    let point_ns = match v.get("point_ns") {
        Some(serde_json::Value::Null) | None => None,
        Some(_) => Some(json_u64s(&v, "point_ns")?),
    };
    if block_points.len() != block_ns.len() || block_ns.is_empty() {
        return Err(format!(
            "{} block times for {} blocks",
            block_ns.len(),
            block_points.len()
        ));
    }
    let calls_per_point = match extra.get("calls_per_point") {
        Some(_) => json_pairs(&extra, "calls_per_point", |x| {
            x.as_u64().map(|n| n as usize)
        })?,
        None => Vec::new(),
    };
    Ok(PeerRound {
        block_points,
        block_ns,
        point_ns,
        timed_wall_s: f64_of("timed_wall_s").ok_or("no 'timed_wall_s'")?,
        timed_cpu_s: f64_of("timed_cpu_s"),
        final_points: v
            .get("final_points")
            .and_then(|x| x.as_u64())
            .ok_or("no 'final_points'")? as usize,
        // Bit patterns: exact, whatever the JSON reader's float parsing.
        final_values: json_pairs(&v, "final_bits", |x| x.as_u64().map(f64::from_bits))?,
        not_compared: json_pairs(&v, "not_compared", |x| x.as_str().map(String::from))?,
        final_decimals: extra
            .get("final_decimals")
            .and_then(|x| x.as_u64())
            .map(|d| d as u32),
        tool: v
            .get("tool")
            .and_then(|x| x.as_str())
            .unwrap_or("?")
            .to_string(),
        calls_per_point,
        getreal_call_s: extra.get("getreal_call_median_s").and_then(|x| x.as_f64()),
    })
}

fn script_round(
    id: PeerId,
    opts: &PeerOptions,
    system: &Path,
) -> std::result::Result<PeerRound, String> {
    let Some(python) = &opts.python else {
        return Err("not run: no Python given".into());
    };
    let (script, extra) = id.script().expect("a script peer");
    let path = opts.scripts.join(script);
    if !path.exists() {
        return Err(format!("{} does not exist", path.display()));
    }
    let mut cmd = Command::new(python);
    cmd.arg(&path)
        .arg("--ssp")
        .arg(system)
        .args(["--blocks", &opts.blocks.to_string()])
        .args(["--block-points", &opts.block_points.to_string()])
        .args(["--warmup", &opts.warmup.to_string()])
        .args(extra);
    let out = output_with_timeout(cmd, PEER_TIMEOUT).map_err(|e| format!("{script}: {e}"))?;
    parse_round(id, &out).map_err(|e| format!("{script}: {e}"))
}

/// The Rust master's outputs after each of `counts` points, by name.
fn reference_rows(
    desc: &SystemDescription,
    source: &FmuSource,
    algorithm: Algorithm,
    counts: &[usize],
) -> Result<BTreeMap<usize, BTreeMap<String, f64>>> {
    let mut sys = System::build(desc, source, &system_options(algorithm))?;
    let names = sys.output_names();
    let mut rows = BTreeMap::new();
    let mut row = Vec::new();
    let last = counts.iter().copied().max().unwrap_or(0);
    for k in 0..=last {
        if k > 0 {
            sys.step()?;
        }
        if counts.contains(&k) {
            sys.outputs_into(&mut row);
            rows.insert(k, names.iter().cloned().zip(row.iter().copied()).collect());
        }
    }
    sys.terminate()?;
    Ok(rows)
}

fn check_finals(
    id: PeerId,
    rounds: &[PeerRound],
    reference: &BTreeMap<usize, BTreeMap<String, f64>>,
) -> std::result::Result<FinalCheck, String> {
    let first = &rounds[0];
    if first.final_values.is_empty() {
        let why = match id {
            PeerId::Ecos => {
                "Ecos with --noCsv gives no values (the same command with CSV is checked)"
            }
            _ => "the peer handed over no outputs",
        };
        return Err(why.into());
    }
    let mut check = FinalCheck {
        against: id.rust_counterpart(),
        final_points: rounds.iter().map(|r| r.final_points).collect(),
        compared: first.final_values.len(),
        not_compared: first.not_compared.clone(),
        max_abs_dev: 0.0,
        max_rel_dev: 0.0,
        worst: String::new(),
        decimals: first.final_decimals,
        failures: Vec::new(),
    };
    for r in rounds {
        let rust = reference
            .get(&r.final_points)
            .ok_or_else(|| format!("no Rust reference at {} points", r.final_points))?;
        for (name, theirs) in &r.final_values {
            let theirs = *theirs;
            let Some(&ours) = rust.get(name) else {
                check
                    .failures
                    .push(format!("{name}: not an output of the Rust master"));
                continue;
            };
            let abs = (theirs - ours).abs();
            let scale = theirs.abs().max(ours.abs());
            let rel = if abs == 0.0 { 0.0 } else { abs / scale };
            let within = match r.final_decimals {
                // Half a unit of the last printed decimal (and the decimal parse's rounding).
                Some(d) => abs <= 0.5 * 10f64.powi(-(d as i32)) * (1.0 + 1e-9),
                None => abs <= FINAL_RTOL * scale,
            };
            if !within && check.failures.len() < 5 {
                check.failures.push(format!(
                    "{name}: {theirs:e} against {ours:e} after {} points",
                    r.final_points
                ));
            }
            if rel > check.max_rel_dev {
                check.max_rel_dev = rel;
                check.worst = name.clone();
            }
            check.max_abs_dev = check.max_abs_dev.max(abs);
        }
    }
    Ok(check)
}

fn measure(rounds: Vec<PeerRound>, check: std::result::Result<FinalCheck, String>) -> PeerMeasure {
    let per_point = |r: &PeerRound| -> Vec<f64> {
        r.block_ns
            .iter()
            .zip(&r.block_points)
            .map(|(&ns, &n)| ns as f64 * 1e-9 / n.max(1) as f64)
            .collect()
    };
    let all_blocks: Vec<f64> = rounds.iter().flat_map(per_point).collect();
    let round_medians_s = rounds
        .iter()
        .map(|r| Stats::from_secs(&per_point(r)).median_s)
        .collect();
    let point = if rounds.iter().all(|r| r.point_ns.is_some()) {
        let mut all: Vec<u64> = rounds
            .iter()
            .flat_map(|r| r.point_ns.clone().unwrap_or_default())
            .collect();
        Some(Stats::from_ns(&mut all))
    } else {
        None
    };
    let cpu: Option<f64> = rounds.iter().map(|r| r.timed_cpu_s).sum();
    let wall: f64 = rounds.iter().map(|r| r.timed_wall_s).sum();
    let first = &rounds[0];
    PeerMeasure {
        tool: first.tool.clone(),
        rounds: rounds.len(),
        points_per_round: first.block_points.iter().sum(),
        block_mean: Stats::from_secs(&all_blocks),
        round_medians_s,
        point,
        cpu_per_wall: cpu.map(|c| c / wall),
        check,
        calls_per_point: first.calls_per_point.clone(),
        getreal_call_s: first.getreal_call_s,
    }
}

/// Runs every peer `opts.rounds` times on `system` (loaded as `desc`, `source`, as shipped);
/// `progress` gets a line before each round.
pub fn run_peers(
    system: &Path,
    desc: &SystemDescription,
    source: &FmuSource,
    opts: &PeerOptions,
    mut progress: impl FnMut(&str),
) -> Result<PeersReport> {
    if opts.rounds == 0 || opts.blocks == 0 || opts.block_points == 0 {
        bail!("peers: rounds, blocks and block points must be at least 1");
    }
    let mut rounds: BTreeMap<PeerId, std::result::Result<Vec<PeerRound>, String>> =
        PeerId::ALL.iter().map(|&id| (id, Ok(Vec::new()))).collect();
    for r in 0..opts.rounds {
        progress(&format!("peers, round {} of {}", r + 1, opts.rounds));
        for id in PeerId::ALL {
            let slot = rounds.get_mut(&id).expect("every peer has a slot");
            let Ok(done) = slot else {
                continue; // failed in an earlier round: its reason stands
            };
            let round = if id.is_rust() {
                rust_round(desc, source, id, opts).map_err(|e| format!("{e:#}"))
            } else {
                script_round(id, opts, system)
            };
            match round {
                Ok(round) => done.push(round),
                Err(why) => *slot = Err(why),
            }
        }
    }
    // The Rust master's outputs at every point count a peer stopped at.
    let mut counts: BTreeMap<PeerId, Vec<usize>> = BTreeMap::new();
    for (id, r) in &rounds {
        if let Ok(r) = r {
            counts
                .entry(id.rust_counterpart())
                .or_default()
                .extend(r.iter().map(|x| x.final_points));
        }
    }
    let mut reference = BTreeMap::new();
    for (rust, c) in &counts {
        reference.insert(*rust, reference_rows(desc, source, rust.algorithm(), c)?);
    }
    let peers: Vec<PeerResult> = rounds
        .into_iter()
        .map(|(id, r)| PeerResult {
            id,
            outcome: r.map(|rounds| {
                let check = check_finals(id, &rounds, &reference[&id.rust_counterpart()]);
                measure(rounds, check)
            }),
        })
        .collect();
    let mut report = PeersReport {
        rounds: opts.rounds,
        blocks: opts.blocks,
        block_points: opts.block_points,
        warmup: opts.warmup,
        settings: settings(desc),
        peers,
        ratios: Vec::new(),
    };
    for id in PeerId::ALL.iter().filter(|p| !p.is_rust()) {
        for rust in [PeerId::RustGaussSeidel, PeerId::RustJacobi] {
            if let (Some(p), Some(r)) = (report.measure(*id), report.measure(rust)) {
                let point = match (&p.point, &r.point) {
                    (Some(a), Some(b)) => Some(a.median_s / b.median_s),
                    _ => None,
                };
                let ratio = Ratio {
                    peer: *id,
                    rust,
                    block: p.block_mean.median_s / r.block_mean.median_s,
                    point,
                };
                report.ratios.push(ratio);
            }
        }
    }
    Ok(report)
}

impl PeersReport {
    /// The peers as a JSON object.
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::json;
        let pairs = |v: &[(String, String)]| -> serde_json::Value {
            v.iter()
                .map(|(k, x)| (k.clone(), json!(x)))
                .collect::<serde_json::Map<_, _>>()
                .into()
        };
        json!({
            "rounds": self.rounds,
            "blocks": self.blocks,
            "block_points": self.block_points,
            "warmup": self.warmup,
            "settings": pairs(&self.settings),
            "peers": self.peers.iter().map(|p| match &p.outcome {
                Err(why) => json!({"peer": p.id.key(), "not_measured": why}),
                Ok(m) => json!({
                    "peer": p.id.key(),
                    "tool": m.tool,
                    "rounds": m.rounds,
                    "points_per_round": m.points_per_round,
                    "block_mean": m.block_mean.to_json(),
                    "round_medians_s": m.round_medians_s,
                    "point": m.point.map(|s| s.to_json()),
                    "cpu_per_wall": m.cpu_per_wall,
                    "calls_per_point": m.calls_per_point.iter()
                        .map(|(k, n)| (k.clone(), json!(n))).collect::<serde_json::Map<_, _>>(),
                    "getreal_call_s": m.getreal_call_s,
                    "check": match &m.check {
                        Err(why) => json!({"not_checked": why}),
                        Ok(c) => json!({
                            "against": c.against.key(),
                            "final_points": c.final_points,
                            "compared": c.compared,
                            "not_compared": pairs(&c.not_compared),
                            "max_abs_dev": c.max_abs_dev,
                            "max_rel_dev": c.max_rel_dev,
                            "worst": c.worst,
                            "decimals": c.decimals,
                            "rtol": if c.decimals.is_none() { Some(FINAL_RTOL) } else { None },
                            "failures": c.failures,
                            "ok": c.ok(),
                        }),
                    },
                }),
            }).collect::<Vec<_>>(),
            "ratios": self.ratios.iter().map(|r| json!({
                "peer": r.peer.key(),
                "rust": r.rust.key(),
                "block": r.block,
                "point": r.point,
            })).collect::<Vec<_>>(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round(final_points: usize, values: &[(&str, f64)], decimals: Option<u32>) -> PeerRound {
        PeerRound {
            block_points: vec![4, 4],
            block_ns: vec![400, 800],
            point_ns: Some(vec![100, 100, 100, 100, 100, 200, 300, 200]),
            timed_wall_s: 1.2e-6,
            timed_cpu_s: Some(1.2e-6),
            final_points,
            final_values: values.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            not_compared: Vec::new(),
            final_decimals: decimals,
            tool: "test".into(),
            calls_per_point: Vec::new(),
            getreal_call_s: None,
        }
    }

    fn reference(at: usize, values: &[(&str, f64)]) -> BTreeMap<usize, BTreeMap<String, f64>> {
        let row = values.iter().map(|(k, v)| (k.to_string(), *v)).collect();
        [(at, row)].into_iter().collect()
    }

    #[test]
    fn finals_within_tolerance_pass_and_outside_fail_with_the_name() {
        let rust = reference(10, &[("a.x", 1.0), ("a.y", -2.0)]);
        let same = check_finals(
            PeerId::PlainFmpy,
            &[round(10, &[("a.x", 1.0), ("a.y", -2.0)], None)],
            &rust,
        )
        .unwrap();
        assert!(
            same.ok() && same.max_abs_dev == 0.0 && same.compared == 2,
            "{same:?}"
        );
        let near = 1.0 + 0.5e-9;
        let ok = check_finals(
            PeerId::Libcosim,
            &[round(10, &[("a.x", near)], None)],
            &rust,
        )
        .unwrap();
        assert!(ok.ok(), "{ok:?}");
        let far = 1.0 + 2e-9;
        let bad =
            check_finals(PeerId::Libcosim, &[round(10, &[("a.x", far)], None)], &rust).unwrap();
        assert!(!bad.ok() && bad.failures[0].starts_with("a.x:"), "{bad:?}");
        assert_eq!(bad.against, PeerId::RustJacobi);
        // Six printed decimals: 0.4e-6 off passes, 0.6e-6 fails.
        let printed = check_finals(
            PeerId::EcosCsv,
            &[round(10, &[("a.y", -2.0000004)], Some(6))],
            &rust,
        );
        assert!(printed.unwrap().ok());
        let printed = check_finals(
            PeerId::EcosCsv,
            &[round(10, &[("a.y", -2.0000006)], Some(6))],
            &rust,
        );
        assert!(!printed.unwrap().ok());
        let unknown = check_finals(
            PeerId::PlainFmpy,
            &[round(10, &[("b.z", 0.0)], None)],
            &rust,
        )
        .unwrap();
        assert!(
            !unknown.ok(),
            "an output the master does not have must not pass"
        );
        let nothing = check_finals(PeerId::Ecos, &[round(10, &[], None)], &rust);
        assert!(nothing.is_err());
    }

    #[test]
    fn measure_takes_block_means_and_pools_points() {
        let m = measure(
            vec![round(10, &[], None), round(10, &[], None)],
            Err("n/a".into()),
        );
        // Blocks: 400 ns / 4 = 100 ns and 800 ns / 4 = 200 ns per point, in each round.
        assert_eq!(m.block_mean.n, 4);
        assert!(
            (m.block_mean.median_s - 100e-9).abs() < 1e-15,
            "{:?}",
            m.block_mean
        );
        assert!((m.block_mean.max_s - 200e-9).abs() < 1e-15);
        let p = m.point.unwrap();
        assert_eq!(p.n, 16);
        assert!((p.median_s - 100e-9).abs() < 1e-15, "{p:?}");
        assert_eq!(m.points_per_round, 8);
        assert_eq!(m.round_medians_s.len(), 2);
    }

    #[test]
    fn a_script_json_parses_and_a_wrong_one_says_why() {
        let text = serde_json::json!({
            "peer": "libcosim", "tool": "libcosimpy 0.0.6", "warmup_points": 16,
            "block_points": [1024, 1024], "block_ns": [12000000, 11000000], "point_ns": null,
            "final_points": 2065, "timed_wall_s": 0.023, "timed_cpu_s": 0.023,
            "final_bits": {"ns.x": 0.5f64.to_bits()}, "not_compared": {}, "extra": {"step_ns": 976562},
        })
        .to_string();
        let text = text.as_str();
        let r = parse_round(PeerId::Libcosim, text).unwrap();
        assert_eq!(r.block_ns, vec![12_000_000, 11_000_000]);
        assert_eq!((r.final_points, r.point_ns.is_none()), (2065, true));
        assert_eq!(r.final_values, vec![("ns.x".to_string(), 0.5)]);
        let e = parse_round(PeerId::Ecos, text).unwrap_err();
        assert!(e.contains("another peer"), "{e}");
        let e = parse_round(PeerId::Libcosim, "Traceback ...").unwrap_err();
        assert!(e.contains("no JSON"), "{e}");
        let short = text.replace("[12000000,11000000]", "[12000000]");
        assert!(
            parse_round(PeerId::Libcosim, &short)
                .unwrap_err()
                .contains("block times")
        );
    }
}

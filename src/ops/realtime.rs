//! Real-time mode of the benchmark: its system paced to the wall clock by
//! [`crate::engine::pacing`], with the operating system's real-time facilities.
//!
//! The operating system's real-time facilities, each off by default ([`RtOptions`]): the
//! `SCHED_FIFO` scheduling class for the pacing thread (`sched_setscheduler`), all memory locked
//! (`mlockall(MCL_CURRENT | MCL_FUTURE)`) and the pacing thread pinned to one CPU
//! (`sched_setaffinity`). Each needs a privilege or a limit the system may not grant;
//! [`apply_rt_options`] says for each what it got and, where refused, why and how to grant it.
//! The command refuses to run without what was asked for unless told `--best-effort` (then it
//! warns and its report says what was in effect): latency numbers measured without the asked-for
//! guarantees must not pass for numbers measured with them.
//!
//! `--compare` alternates segments without and with the options on freshly built systems (the
//! same first seconds of the record each time, so both modes do the same work under the same
//! machine load) and reports both: the effect of the options, measured in one run.

use crate::benchmark::run::{RunSpec, apply_spec, record_points, system_options};
use crate::engine::cosim::System;
use crate::engine::pacing::{PacedRun, RealtimeReport, load_average_1m, run_paced, steal_ms};
use crate::engine::ssp::SystemDescription;
use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use std::time::Duration;

/// Default length of one segment of a `--compare` run, s.
pub const DEFAULT_SEGMENT_S: f64 = 10.0;

// ---- the operating system's real-time facilities ----

/// What to ask of the operating system for the pacing thread (all off by default).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RtOptions {
    /// `SCHED_FIFO` at this priority (1-99 on Linux).
    pub fifo_priority: Option<i32>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub lock_memory: bool,
    /// Pin the pacing thread to this CPU.
    pub cpu: Option<usize>,
}

impl RtOptions {
    /// Whether any facility is asked for.
    pub fn any(&self) -> bool {
        self.fifo_priority.is_some() || self.lock_memory || self.cpu.is_some()
    }
}

/// What one facility came to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RtOutcome {
    /// Not asked for.
    NotRequested,
    /// In effect; what the system says (e.g. the policy read back).
    Applied(String),
    /// Asked for and refused: the system's error and how to grant it.
    Refused(String),
}

impl RtOutcome {
    /// Asked for and refused.
    pub fn refused(&self) -> bool {
        matches!(self, RtOutcome::Refused(_))
    }
}

/// The outcome of [`apply_rt_options`] for each facility, and what to restore.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtSetup {
    /// What became of `SCHED_FIFO`.
    pub fifo: RtOutcome,
    /// What became of `mlockall`.
    pub lock_memory: RtOutcome,
    /// What became of the CPU pinning.
    pub cpu: RtOutcome,
    /// The thread's CPUs before pinning (restored by [`restore_rt_options`]).
    previous_cpus: Vec<usize>,
}

impl RtSetup {
    /// The refusals, one line each (`facility: reason`).
    pub fn refusals(&self) -> Vec<String> {
        [
            ("--fifo", &self.fifo),
            ("--lock-memory", &self.lock_memory),
            ("--cpu", &self.cpu),
        ]
        .iter()
        .filter_map(|(name, o)| match o {
            RtOutcome::Refused(why) => Some(format!("{name}: {why}")),
            _ => None,
        })
        .collect()
    }
}

fn os_error() -> std::io::Error {
    std::io::Error::last_os_error()
}

/// The CPUs the calling thread may run on.
pub fn thread_cpus() -> Result<Vec<usize>> {
    // SAFETY: cpu_set_t is a plain bit array; all-zero is the valid empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: `set` is a valid, writable cpu_set_t of the size passed; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_getaffinity(0, std::mem::size_of_val(&set), &mut set) };
    if rc != 0 {
        bail!("sched_getaffinity: {}", os_error());
    }
    let max = libc::CPU_SETSIZE as usize;
    // SAFETY: CPU_ISSET reads bit `cpu` of `set` for cpu < CPU_SETSIZE.
    Ok((0..max)
        .filter(|&cpu| unsafe { libc::CPU_ISSET(cpu, &set) })
        .collect())
}

fn set_thread_cpus(cpus: &[usize]) -> std::io::Result<()> {
    // SAFETY: as in `thread_cpus`.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &cpu in cpus {
        // SAFETY: callers pass cpu < CPU_SETSIZE (checked in `apply_rt_options`, or read back by
        // `thread_cpus`), so CPU_SET writes inside `set`.
        unsafe { libc::CPU_SET(cpu, &mut set) };
    }
    // SAFETY: `set` is a valid cpu_set_t of the size passed; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of_val(&set), &set) };
    if rc != 0 { Err(os_error()) } else { Ok(()) }
}

fn ranges(cpus: &[usize]) -> String {
    cpus.iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

fn memlock_limit() -> String {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `lim` is a valid, writable rlimit.
    if unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut lim) } != 0 {
        return "unknown".into();
    }
    if lim.rlim_cur == libc::RLIM_INFINITY {
        "unlimited".into()
    } else {
        format!("{} KiB", lim.rlim_cur / 1024)
    }
}

/// `VmLck` of /proc/self/status: the memory this process has locked.
fn locked_memory() -> String {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmLck:").map(|v| v.trim().to_string()))
        })
        .unwrap_or_else(|| "unknown".into())
}

fn apply_fifo(priority: i32) -> RtOutcome {
    // SAFETY: both calls only read their integer argument.
    let (min, max) = unsafe {
        (
            libc::sched_get_priority_min(libc::SCHED_FIFO),
            libc::sched_get_priority_max(libc::SCHED_FIFO),
        )
    };
    if priority < min || priority > max {
        return RtOutcome::Refused(format!(
            "priority {priority} is outside SCHED_FIFO's range {min}-{max}"
        ));
    }
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        let e = os_error();
        let hint = if e.raw_os_error() == Some(libc::EPERM) {
            "needs CAP_SYS_NICE, or an RLIMIT_RTPRIO (ulimit -r) of at least the priority; \
             in a container the runtime must grant it (e.g. --cap-add=SYS_NICE)"
        } else {
            "see sched_setscheduler(2)"
        };
        return RtOutcome::Refused(format!(
            "sched_setscheduler(SCHED_FIFO, {priority}): {e}; {hint}"
        ));
    }
    // SAFETY: reads the calling thread's policy.
    let policy = unsafe { libc::sched_getscheduler(0) };
    if policy != libc::SCHED_FIFO {
        return RtOutcome::Refused(format!(
            "sched_setscheduler returned success but the policy reads back as {policy}"
        ));
    }
    let rt_runtime = std::fs::read_to_string("/proc/sys/kernel/sched_rt_runtime_us")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into());
    RtOutcome::Applied(format!(
        "SCHED_FIFO priority {priority} (read back); kernel RT throttling: {rt_runtime} us per 1 s"
    ))
}

fn apply_lock_memory() -> RtOutcome {
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        let e = os_error();
        return RtOutcome::Refused(format!(
            "mlockall(MCL_CURRENT | MCL_FUTURE): {e}; RLIMIT_MEMLOCK (ulimit -l) is {}, \
             raise it above the process size or grant CAP_IPC_LOCK",
            memlock_limit()
        ));
    }
    RtOutcome::Applied(format!(
        "mlockall(MCL_CURRENT | MCL_FUTURE); locked now: {} (RLIMIT_MEMLOCK {})",
        locked_memory(),
        memlock_limit()
    ))
}

fn apply_cpu(cpu: usize, allowed: &[usize]) -> RtOutcome {
    if !allowed.contains(&cpu) {
        return RtOutcome::Refused(format!(
            "CPU {cpu} is not among the CPUs this thread may use ({})",
            ranges(allowed)
        ));
    }
    if let Err(e) = set_thread_cpus(&[cpu]) {
        return RtOutcome::Refused(format!("sched_setaffinity(CPU {cpu}): {e}"));
    }
    match thread_cpus() {
        Ok(now) if now == [cpu] => RtOutcome::Applied(format!(
            "pinned to CPU {cpu} (of {}; read back)",
            ranges(allowed)
        )),
        Ok(now) => RtOutcome::Refused(format!(
            "sched_setaffinity(CPU {cpu}) returned success but the thread may run on {}",
            ranges(&now)
        )),
        Err(e) => RtOutcome::Refused(format!("{e:#}")),
    }
}

/// Asks for each facility of `opts` for the calling thread (memory: the whole process). Never
/// fails: a refused facility is [`RtOutcome::Refused`] with the system's reason.
pub fn apply_rt_options(opts: &RtOptions) -> RtSetup {
    let previous_cpus = thread_cpus().unwrap_or_default();
    let fifo = opts
        .fifo_priority
        .map_or(RtOutcome::NotRequested, apply_fifo);
    let lock_memory = if opts.lock_memory {
        apply_lock_memory()
    } else {
        RtOutcome::NotRequested
    };
    let cpu = opts.cpu.map_or(RtOutcome::NotRequested, |c| {
        if c >= libc::CPU_SETSIZE as usize {
            RtOutcome::Refused(format!("CPU {c}: at most {}", libc::CPU_SETSIZE - 1))
        } else {
            apply_cpu(c, &previous_cpus)
        }
    });
    RtSetup {
        fifo,
        lock_memory,
        cpu,
        previous_cpus,
    }
}

/// Undoes what [`apply_rt_options`] applied: back to `SCHED_OTHER`, memory unlocked, the previous
/// CPUs.
pub fn restore_rt_options(setup: &RtSetup) -> Result<()> {
    if matches!(setup.fifo, RtOutcome::Applied(_)) {
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) } != 0 {
            bail!("back to SCHED_OTHER: {}", os_error());
        }
    }
    if matches!(setup.lock_memory, RtOutcome::Applied(_)) {
        // SAFETY: munlockall takes no arguments.
        if unsafe { libc::munlockall() } != 0 {
            bail!("munlockall: {}", os_error());
        }
    }
    if matches!(setup.cpu, RtOutcome::Applied(_)) && !setup.previous_cpus.is_empty() {
        set_thread_cpus(&setup.previous_cpus)
            .with_context(|| format!("back to CPUs {}", ranges(&setup.previous_cpus)))?;
    }
    Ok(())
}

// ---- a session: one paced run, or alternating segments without and with the options ----

/// What to run.
#[derive(Debug, Clone)]
pub struct RealtimeSpec {
    /// The system to run: an `.ssp` archive or an `.ssd` file.
    pub system: PathBuf,
    /// The run's settings (record, controller, seeds, sub-steps...), applied to the system as
    /// `marths run` applies them.
    pub run: RunSpec,
    /// Paced steps per mode.
    pub points: usize,
    /// Busy-wait window before each release (the thread sleeps until then).
    pub spin: Duration,
    /// The operating system's real-time facilities to ask for.
    pub options: RtOptions,
    /// Run without the options too, alternating segments of `segment_points`.
    pub compare: bool,
    /// Paced steps per segment of a `--compare` run (clamped to the record's length); unused
    /// without `compare`.
    pub segment_points: usize,
    /// Go on (and say so) when an option is refused.
    pub best_effort: bool,
}

/// One mode of a session.
#[derive(Debug, Clone)]
pub struct ModeResult {
    /// With the real-time options (as far as they were granted) or without.
    pub with_options: bool,
    /// What the options came to in the first segment of this mode (`None`: without options).
    pub setup: Option<RtSetup>,
    /// The steps of this mode's segments pooled: misses and the latency distributions.
    pub report: RealtimeReport,
    /// Deadline misses per segment, in run order.
    pub segment_misses: Vec<usize>,
    /// CPU time stolen by the hypervisor (all CPUs) during this mode's segments, ms.
    pub steal_ms: Option<f64>,
}

/// A `marths realtime` session.
#[derive(Debug, Clone)]
pub struct RealtimeSession {
    /// The system's path as given.
    pub system: String,
    /// The ground-motion record (a built-in name or a CSV path).
    pub record: String,
    /// The real-time facilities asked for.
    pub options: RtOptions,
    /// Whether the session alternated segments without and with the options.
    pub compare: bool,
    /// Paced steps per segment as run: with `compare`, the spec's clamped to the record's length;
    /// without, all steps in one segment.
    pub segment_points: usize,
    /// The 1-minute load average before the first segment (`/proc/loadavg`; NaN where unreadable).
    pub load_average_1m_start: f64,
    /// The 1-minute load average after the last segment.
    pub load_average_1m_end: f64,
    /// The CPUs the calling thread could run on at the start (empty where they cannot be read).
    pub cpus: Vec<usize>,
    /// One result per mode: without the options, then with them (one of the two without
    /// `--compare`).
    pub modes: Vec<ModeResult>,
}

impl RealtimeSession {
    /// The session as a JSON object.
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::json;
        let outcome = |o: &RtOutcome| match o {
            RtOutcome::NotRequested => json!({"requested": false}),
            RtOutcome::Applied(d) => json!({"requested": true, "applied": true, "detail": d}),
            RtOutcome::Refused(d) => json!({"requested": true, "applied": false, "reason": d}),
        };
        json!({
            "system": self.system,
            "record": self.record,
            "options": {
                "fifo_priority": self.options.fifo_priority,
                "lock_memory": self.options.lock_memory,
                "cpu": self.options.cpu,
            },
            "compare": self.compare,
            "segment_points": self.segment_points,
            "load_average_1m_start": self.load_average_1m_start,
            "load_average_1m_end": self.load_average_1m_end,
            "cpus": self.cpus,
            "modes": self.modes.iter().map(|m| json!({
                "with_options": m.with_options,
                "setup": m.setup.as_ref().map(|s| json!({
                    "fifo": outcome(&s.fifo),
                    "lock_memory": outcome(&s.lock_memory),
                    "cpu": outcome(&s.cpu),
                })),
                "report": m.report.to_json(),
                "segment_misses": m.segment_misses,
                "steal_ms": m.steal_ms,
            })).collect::<Vec<_>>(),
        })
    }
}

/// Runs a session: checks that the options are granted (an error naming each refusal unless
/// `best_effort`), then the paced segments. `warn` gets each refusal that `best_effort` let pass.
pub fn run_session(spec: &RealtimeSpec, mut warn: impl FnMut(&str)) -> Result<RealtimeSession> {
    if spec.points == 0 {
        bail!("a real-time run needs at least one step");
    }
    if spec.compare && !spec.options.any() {
        bail!("--compare compares with the real-time options: give --fifo, --lock-memory or --cpu");
    }
    let (mut desc, source) = SystemDescription::load(&spec.system).with_context(|| {
        format!(
            "loading {} (build it with `marths package --out dist`, or pass --system)",
            spec.system.display()
        )
    })?;
    apply_spec(&mut desc, &spec.run);
    let sys_opts = system_options(&spec.run);
    let period = Duration::from_nanos((marths_benchmark::DT_S * 1e9).round() as u64);
    let load_start = load_average_1m();
    let cpus = thread_cpus().unwrap_or_default();
    // A probe: what the options come to, before anything is paced.
    if spec.options.any() {
        let probe = apply_rt_options(&spec.options);
        restore_rt_options(&probe)?;
        let refused = probe.refusals();
        if !refused.is_empty() {
            if !spec.best_effort {
                bail!(
                    "real-time options refused (add --best-effort to run without them):\n  {}",
                    refused.join("\n  ")
                );
            }
            for r in &refused {
                warn(r);
            }
        }
    }
    // Segments: one per mode without --compare; else alternating, each at most the record's
    // length (a fresh system each, so both modes step the same points).
    let record_len = record_points(&spec.run.record, marths_benchmark::DT_S)?.saturating_sub(1);
    let segment = if spec.compare {
        spec.segment_points.clamp(1, record_len.max(1))
    } else {
        spec.points
    };
    let modes: Vec<bool> = if spec.compare {
        vec![false, true]
    } else {
        vec![spec.options.any()]
    };
    let mut runs: Vec<Vec<PacedRun>> = vec![Vec::new(); modes.len()];
    let mut setups: Vec<Option<RtSetup>> = vec![None; modes.len()];
    let mut steal: Vec<Option<f64>> = vec![Some(0.0); modes.len()];
    let mut done = 0usize;
    while done < spec.points {
        let n = segment.min(spec.points - done);
        for (m, &with_options) in modes.iter().enumerate() {
            let mut sys = System::build(&desc, &source, &sys_opts)
                .with_context(|| format!("system {}", spec.system.display()))?;
            let setup = with_options.then(|| apply_rt_options(&spec.options));
            let steal_before = steal_ms();
            let run = run_paced(&mut sys, n, period, spec.spin, |_, _| Ok(()));
            steal[m] = match (steal[m], steal_before, steal_ms()) {
                (Some(sum), Some(a), Some(b)) => Some(sum + (b - a)),
                _ => None,
            };
            if let Some(s) = &setup {
                restore_rt_options(s)?;
            }
            sys.terminate()?;
            runs[m].push(run?);
            if setups[m].is_none() {
                setups[m] = setup;
            }
        }
        done += n;
    }
    let modes = modes
        .iter()
        .zip(runs)
        .zip(setups)
        .zip(steal)
        .map(|(((&with_options, r), setup), steal_ms)| ModeResult {
            with_options,
            setup,
            report: RealtimeReport::from_runs(&r),
            segment_misses: r.iter().map(|s| s.misses).collect(),
            steal_ms,
        })
        .collect();
    Ok(RealtimeSession {
        system: spec.system.display().to_string(),
        record: spec.run.record.clone(),
        options: spec.options,
        compare: spec.compare,
        segment_points: segment,
        load_average_1m_start: load_start,
        load_average_1m_end: load_average_1m(),
        cpus,
        modes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn impossible_requests_are_refused_with_the_reason() {
        // Outside SCHED_FIFO's range: refused before any system call changes anything.
        match apply_fifo(0) {
            RtOutcome::Refused(why) => assert!(why.contains("outside SCHED_FIFO's range"), "{why}"),
            other => panic!("priority 0 was not refused: {other:?}"),
        }
        let allowed = thread_cpus().unwrap();
        assert!(!allowed.is_empty());
        let absent = (0..libc::CPU_SETSIZE as usize)
            .find(|c| !allowed.contains(c))
            .unwrap();
        match apply_cpu(absent, &allowed) {
            RtOutcome::Refused(why) => assert!(why.contains("not among the CPUs"), "{why}"),
            other => panic!("CPU {absent} was not refused: {other:?}"),
        }
        let setup = apply_rt_options(&RtOptions {
            fifo_priority: Some(0),
            lock_memory: false,
            cpu: Some(usize::MAX),
        });
        assert_eq!(setup.lock_memory, RtOutcome::NotRequested);
        let refused = setup.refusals();
        assert_eq!(refused.len(), 2, "{refused:?}");
        assert!(refused[0].starts_with("--fifo:") && refused[1].starts_with("--cpu:"));
        restore_rt_options(&setup).unwrap();
        assert_eq!(
            thread_cpus().unwrap(),
            allowed,
            "nothing to restore, nothing changed"
        );
    }
}

//! The text of `marths bench` and `marths realtime`, rendered from their data
//! ([`crate::ops::bench::BenchReport`], [`crate::ops::realtime::RealtimeSession`]) with
//! the templates in `src/report/bench/templates/` (compiled in with `include_str!`). The words
//! live in the templates and in `peer_labels.txt`; here numbers are formatted and tables filled,
//! with the renderer the reports share ([`crate::report::template`]).

use crate::engine::pacing::{RealtimeReport, Stats};
use crate::ops::bench::peers::{Coupling, PeerId, PeerMeasure, PeersReport};
use crate::ops::bench::{
    BUDGET_MEDIAN_S, BUDGET_P999_S, BenchReport, COMM_STEP_S, CallCost, DESIGN_TARGET_S,
    SPEEDUP_TARGET, Target, TargetKind,
};
use crate::ops::realtime::{RealtimeSession, RtOutcome, RtSetup};
use crate::report::template::{Context, render};
use anyhow::{Result, anyhow};

const BENCH: &str = include_str!("templates/bench.md");
const PEERS: &str = include_str!("templates/peers.md");
const PEER_LABELS: &str = include_str!("templates/peer_labels.txt");
const REALTIME: &str = include_str!("templates/realtime.md");
const REALTIME_TABLE: &str = include_str!("templates/realtime_table.md");

/// Microseconds with three significant digits or more.
fn us(s: f64) -> String {
    let v = s * 1e6;
    if !v.is_finite() {
        format!("{v}")
    } else if v.abs() < 10.0 {
        format!("{v:.3}")
    } else if v.abs() < 1000.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.0}")
    }
}

fn ms(s: f64) -> String {
    format!("{:.2}", s * 1e3)
}

fn ratio(r: f64) -> String {
    format!("{r:.1}x")
}

fn list(values: impl IntoIterator<Item = String>) -> String {
    values.into_iter().collect::<Vec<_>>().join(", ")
}

fn verdict(ok: bool) -> &'static str {
    if ok { "ok" } else { "MISSED" }
}

/// `key | label | includes` of a peer, from `peer_labels.txt`.
fn peer_label(id: PeerId) -> Result<(&'static str, &'static str)> {
    PEER_LABELS
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .find_map(|l| {
            let mut f = l.splitn(3, " | ");
            (f.next()? == id.key()).then_some(())?;
            Some((f.next()?.trim(), f.next()?.trim()))
        })
        .ok_or_else(|| anyhow!("peer_labels.txt has no line for '{}'", id.key()))
}

fn coupling_text(c: Coupling) -> &'static str {
    match c {
        Coupling::DependencyOrder => "dependency order",
        Coupling::Jacobi => "Jacobi",
        Coupling::JacobiEcosOrder => "Jacobi (Ecos' order)",
    }
}

fn target_row(t: &Target) -> Context {
    let (what, measured, bound) = match t.kind {
        TargetKind::LabPoint => (
            "lab point of the four-instance system, median of (b)",
            t.measured.as_ref().map(|v| format!("{} us", us(*v))),
            format!("<= {} us", us(t.bound)),
        ),
        TargetKind::PlainFmpy => (
            "plain fmpy loop / Rust master (dependency order), block means, same run",
            t.measured.as_ref().map(|v| ratio(*v)),
            format!(">= {}", ratio(t.bound)),
        ),
        TargetKind::Libcosim => (
            "libcosim (no observer) / Rust master (Jacobi), block means, same run",
            t.measured.as_ref().map(|v| ratio(*v)),
            format!(">= {}", ratio(t.bound)),
        ),
    };
    let verdict = match t.met() {
        Some(ok) => verdict(ok).to_string(),
        None => "not measured".into(),
    };
    Context::new()
        .text("what", what)
        .text(
            "measured",
            measured.unwrap_or_else(|why| format!("({})", table_reason(why))),
        )
        .text("bound", bound)
        .text("verdict", verdict)
}

fn stats_row(instance: &str, call: &str, vars: String, s: &Stats) -> Context {
    Context::new()
        .text("instance", instance)
        .text("call", call)
        .text("vars", vars)
        .text("median", us(s.median_s))
        .text("p99", us(s.p99_s))
        .text("p999", us(s.p999_s))
        .text("max", us(s.max_s))
}

fn fmu_rows(r: &BenchReport) -> Vec<Context> {
    let mut rows = Vec::new();
    for f in &r.fmus {
        let name = format!("{} ({})", f.instance, f.model_identifier);
        rows.push(stats_row(&name, "`fmi2DoStep`", String::new(), &f.do_step));
        rows.push(
            Context::new()
                .text("instance", &name)
                .text("call", "`fmi2DoStep`, mean of 100-call blocks (median)")
                .text("vars", "")
                .text("median", us(f.do_step_batched_mean_s))
                .text("p99", "")
                .text("p999", "")
                .text("max", ""),
        );
        let outs = f.n_outputs.to_string();
        rows.push(stats_row(
            &name,
            "`fmi2GetReal` outputs",
            outs.clone(),
            &f.get_outputs,
        ));
        rows.push(stats_row(
            &name,
            "the same again",
            outs,
            &f.get_outputs_again,
        ));
        if let Some(s) = &f.set_inputs {
            let ins = f.n_inputs.to_string();
            rows.push(stats_row(&name, "`fmi2SetReal` inputs", ins, s));
        }
    }
    rows
}

/// The longest reason a table cell shows (the whole one is in the JSON).
const REASON_CHARS: usize = 120;

/// `why` as one Markdown table cell: its first line, and the last non-empty line of the rest (a
/// traceback's exception) after a colon; pipes escaped, cut at [`REASON_CHARS`] characters.
pub fn table_reason(why: &str) -> String {
    let mut lines = why.lines().map(str::trim).filter(|l| !l.is_empty());
    let first = lines.next().unwrap_or("").trim_end_matches(':');
    let text = match lines.next_back() {
        Some(last) => format!("{first}: {last}"),
        None => first.to_string(),
    };
    let mut cut: String = text.chars().take(REASON_CHARS).collect();
    if cut.len() < text.len() {
        cut.push_str("...");
    }
    cut.replace('|', "\\|")
}

fn check_text(m: &PeerMeasure) -> String {
    match &m.check {
        Err(why) => format!("not compared: {}", table_reason(why)),
        Ok(c) if c.ok() => {
            let tol = match c.decimals {
                Some(d) => format!("to its {d} printed decimals"),
                None if c.max_rel_dev == 0.0 => "bit for bit".into(),
                None => format!("to {:.1e} (rel.)", c.max_rel_dev),
            };
            format!("{} equal {tol}", c.compared)
        }
        Ok(c) => format!("DIFFER: {}", c.failures.join("; ")),
    }
}

fn peer_rows(p: &PeersReport) -> Result<Vec<Context>> {
    let mut rows = Vec::new();
    for peer in &p.peers {
        let (label, includes) = peer_label(peer.id)?;
        let coupling = coupling_text(peer.id.coupling());
        let row = Context::new()
            .text("label", label)
            .text("coupling", coupling)
            .text("includes", includes);
        let row = match &peer.outcome {
            Err(why) => row
                .text("tool", "did not run")
                .text("block", format!("not measured: {}", table_reason(why)))
                .text("point", "")
                .text("cpu", "")
                .text("vs_gs", "")
                .text("vs_jacobi", "")
                .text("check", ""),
            Ok(m) => {
                let vs = |rust: PeerId| -> String {
                    if peer.id.is_rust() {
                        return String::new();
                    }
                    match p.ratio(peer.id, rust) {
                        Some(r) if rust == peer.id.rust_counterpart() => {
                            format!("**{}**", ratio(r.block))
                        }
                        Some(r) => ratio(r.block),
                        None => "n/a".into(),
                    }
                };
                let block = format!(
                    "{} [{}]",
                    us(m.block_mean.median_s),
                    list(m.round_medians_s.iter().map(|v| us(*v)))
                );
                let point = m
                    .point
                    .map(|s| format!("{} / {}", us(s.median_s), us(s.p99_s)))
                    .unwrap_or_else(|| "not timed per point".into());
                row.text("tool", &m.tool)
                    .text("block", block)
                    .text("point", point)
                    .text(
                        "cpu",
                        m.cpu_per_wall
                            .map(|c| format!("{c:.2}"))
                            .unwrap_or_else(|| "n/a".into()),
                    )
                    .text("vs_gs", vs(PeerId::RustGaussSeidel))
                    .text("vs_jacobi", vs(PeerId::RustJacobi))
                    .text("check", check_text(m))
            }
        };
        rows.push(row);
    }
    Ok(rows)
}

fn peers_text(p: &PeersReport, call_cost: Option<&CallCost>) -> Result<String> {
    let settings = list(p.settings.iter().map(|(k, v)| format!("{k} = {v}")));
    let not_compared: Vec<Context> = p
        .peers
        .iter()
        .filter_map(|peer| {
            let c = peer.outcome.as_ref().ok()?.check.as_ref().ok()?;
            (!c.not_compared.is_empty()).then(|| {
                let names = list(c.not_compared.iter().map(|(n, _)| format!("`{n}`")));
                let why = format!(
                    "{}: {}",
                    peer_label(peer.id).map_or("?", |l| l.0),
                    c.not_compared[0].1
                );
                Context::new().text("names", names).text("why", why)
            })
        })
        .collect();
    let call = call_cost.and_then(|c| {
        let plain = p.measure(PeerId::PlainFmpy)?.point?;
        let rust = p.measure(PeerId::RustGaussSeidel)?.point?;
        Some(
            Context::new()
                .text("calls", c.calls)
                .text("fmpy_call_us", us(c.fmpy_call_s))
                .text("rust_call_us", us(c.rust_call_s))
                .text(
                    "call_ratio",
                    format!("{:.0}", c.fmpy_call_s / c.rust_call_s),
                )
                .text("fmpy_calls_us", us(c.calls as f64 * c.fmpy_call_s))
                .text("plain_point_us", us(plain.median_s))
                .text("rust_point_us", us(rust.median_s)),
        )
    });
    let ctx = Context::new()
        .text("settings", settings)
        .text("rounds", p.rounds)
        .text("warmup", p.warmup)
        .text("blocks", p.blocks)
        .text("block_points", p.block_points)
        .list("rows", peer_rows(p)?)
        .list("not_compared", not_compared)
        .optional("call_cost", call);
    render("peers.md", PEERS, &ctx)
}

/// One row of a paced-run table.
fn realtime_row(
    mode: &str,
    r: &RealtimeReport,
    segments: Option<&[usize]>,
    steal_ms: Option<f64>,
) -> Context {
    let l = &r.latency;
    let s = &r.start_lateness;
    Context::new()
        .text("mode", mode)
        .text("points", r.points)
        .text("wall_s", format!("{:.1}", r.wall_s))
        .text("misses", r.misses)
        .text("miss_pct", format!("{:.3}", 100.0 * r.miss_ratio()))
        .text("longest", r.max_consecutive_misses)
        .text(
            "latency",
            list([l.median_s, l.p99_s, l.p999_s, l.max_s].map(us)),
        )
        .text("lateness", list([s.median_s, s.p99_s, s.max_s].map(us)))
        .text(
            "segments",
            segments.map_or_else(|| "-".into(), |v| list(v.iter().map(|m| m.to_string()))),
        )
        .text(
            "steal",
            steal_ms.map_or_else(|| "-".into(), |v| format!("{v:.0}")),
        )
}

fn realtime_table(rows: Vec<Context>) -> Result<String> {
    render(
        "realtime_table.md",
        REALTIME_TABLE,
        &Context::new().list("modes", rows),
    )
}

/// The text `marths bench` prints.
pub fn bench_text(r: &BenchReport) -> Result<String> {
    let m = &r.machine;
    let st = &r.step;
    let e = &r.end_to_end;
    let d = &r.design.design;
    let c = &r.campaign;
    let median = |v: &[f64]| Stats::from_secs(v).median_s;
    let secs = |v: &[f64]| list(v.iter().map(|x| format!("{x:.3}")));
    let peers_text = match &r.peers {
        Ok(p) => Some(peers_text(p, r.call_cost.as_ref())?),
        Err(_) => None,
    };
    let realtime = match &r.realtime {
        Some(rt) => Some(Context::new().text(
            "realtime_table",
            realtime_table(vec![realtime_row("default scheduling", rt, None, None)])?,
        )),
        None => None,
    };
    let ctx = Context::new()
        .text("cpu_model", &m.cpu_model)
        .text("logical_cpus", m.logical_cpus)
        .text("kernel", &m.kernel)
        .text("clocksource", &m.clocksource)
        .text("load_start", format!("{:.2}", m.load_average_1m))
        .text("load_end", format!("{:.2}", m.load_average_1m_end))
        .text("timer_ns", format!("{:.0}", m.timer_overhead_s * 1e9))
        .text("record", &r.record)
        .text("budget_median_us", us(BUDGET_MEDIAN_S))
        .text("budget_p999_us", us(BUDGET_P999_S))
        .list("targets", r.targets.iter().map(target_row).collect())
        .list("fmu_rows", fmu_rows(r))
        .text("runs", st.runs)
        .text("steps", st.steps_per_run)
        .text("median_us", us(st.step.median_s))
        .text("median_verdict", verdict(st.median_ok))
        .text("p99_us", us(st.step.p99_s))
        .text("p999_us", us(st.step.p999_s))
        .text("p999_verdict", verdict(st.p999_ok))
        .text("max_us", us(st.step.max_s))
        .text("mean_us", us(st.step.mean_s))
        .text(
            "run_medians_us",
            list(st.run_medians_s.iter().map(|v| us(*v))),
        )
        .text(
            "median_pct",
            format!("{:.2}", 100.0 * st.step.median_s / COMM_STEP_S),
        )
        .text(
            "p999_pct",
            format!("{:.2}", 100.0 * st.step.p999_s / COMM_STEP_S),
        )
        .text("points", e.points)
        .text("e2e_runs", e.total.n)
        .text("total_ms", ms(e.total.median_s))
        .text("total_min_ms", ms(e.total.min_s))
        .text("total_max_ms", ms(e.total.max_s))
        .text("realtime_factor", format!("{:.0}", e.realtime_factor))
        .text("build_ms", ms(e.build.median_s))
        .text("build_min_ms", ms(e.build.min_s))
        .text("build_max_ms", ms(e.build.max_s))
        .text("design_runs", d.n)
        .text("design_ms", ms(d.median_s))
        .text("design_verdict", verdict(r.design.ok))
        .text("design_target_ms", format!("{:.0}", DESIGN_TARGET_S * 1e3))
        .text("design_p99_ms", ms(d.p99_s))
        .text("design_max_ms", ms(d.max_s))
        .text("trials", c.trials)
        .text("trial_points", c.points_per_trial)
        .text(
            "trial_s",
            format!(
                "{:.1}",
                c.points_per_trial.saturating_sub(1) as f64 * COMM_STEP_S
            ),
        )
        .text("threads", c.threads)
        .text(
            "serial_rate",
            format!("{:.2}", c.trials as f64 / median(&c.serial_s)),
        )
        .text(
            "parallel_rate",
            format!("{:.2}", c.trials as f64 / median(&c.parallel_s)),
        )
        .text("serial_walls", secs(&c.serial_s))
        .text("parallel_walls", secs(&c.parallel_s))
        .text("serial_cpus", secs(&c.serial_cpu_s))
        .text("parallel_cpus", secs(&c.parallel_cpu_s))
        .text("speedup", format!("{:.2}", c.speedup))
        .text("speedup_verdict", verdict(c.ok))
        .text("speedup_target", format!("{SPEEDUP_TARGET:.1}"))
        .text(
            "determinism",
            if c.deterministic {
                "identical"
            } else {
                "DIFFER"
            },
        )
        .flag("peers_ok", peers_text.is_some())
        .text("peers_text", peers_text.unwrap_or_default())
        .text(
            "peers_skipped",
            r.peers.as_ref().err().cloned().unwrap_or_default(),
        )
        .optional("realtime", realtime)
        .text("wall_s", format!("{:.1}", r.wall_s));
    render("bench.md", BENCH, &ctx)
}

fn setup_items(setup: &RtSetup) -> Vec<Context> {
    [
        ("--fifo", &setup.fifo),
        ("--lock-memory", &setup.lock_memory),
        ("--cpu", &setup.cpu),
    ]
    .iter()
    .map(|(option, o)| {
        let (asked, effect) = match o {
            RtOutcome::NotRequested => ("no", "-".to_string()),
            RtOutcome::Applied(d) => ("yes", d.clone()),
            RtOutcome::Refused(why) => ("yes", format!("NOT IN EFFECT: {why}")),
        };
        Context::new()
            .text("option", option)
            .text("asked", asked)
            .text("effect", effect)
    })
    .collect()
}

/// The text `marths realtime` prints.
pub fn realtime_text(s: &RealtimeSession) -> Result<String> {
    let first = s
        .modes
        .first()
        .ok_or_else(|| anyhow!("a real-time session without runs"))?;
    let label = |with: bool| {
        if with {
            "with the real-time options"
        } else {
            "without real-time options"
        }
    };
    let rows = s
        .modes
        .iter()
        .map(|m| {
            let segments = s.compare.then_some(m.segment_misses.as_slice());
            realtime_row(label(m.with_options), &m.report, segments, m.steal_ms)
        })
        .collect();
    let setups = s
        .modes
        .iter()
        .filter_map(|m| {
            let setup = m.setup.as_ref()?;
            Some(
                Context::new()
                    .text("mode", label(m.with_options))
                    .list("items", setup_items(setup)),
            )
        })
        .collect();
    let ctx = Context::new()
        .text("system", &s.system)
        .text("record", &s.record)
        .text("rate_hz", format!("{:.1}", 1.0 / first.report.period_s))
        .text("period_us", format!("{:.3}", first.report.period_s * 1e6))
        .text("spin_us", format!("{:.0}", first.report.spin_s * 1e6))
        .flag("compare", s.compare)
        .text(
            "segment_s",
            format!("{:.1}", s.segment_points as f64 * COMM_STEP_S),
        )
        .text("load_start", format!("{:.2}", s.load_average_1m_start))
        .text("load_end", format!("{:.2}", s.load_average_1m_end))
        .text("cpus", list(s.cpus.iter().map(|c| c.to_string())))
        .list("setups", setups)
        .text("table", realtime_table(rows)?);
    render("realtime.md", REALTIME, &ctx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ops::bench::peers::PeerId;

    #[test]
    fn every_peer_has_a_label_and_what_it_includes() {
        for id in PeerId::ALL {
            let (label, includes) = peer_label(id).unwrap();
            assert!(!label.is_empty() && includes.len() > 20, "{id:?}");
        }
    }

    #[test]
    fn the_templates_parse() {
        for (name, text) in [
            ("bench.md", BENCH),
            ("peers.md", PEERS),
            ("realtime.md", REALTIME),
            ("realtime_table.md", REALTIME_TABLE),
        ] {
            crate::report::template::Template::parse(name, text).unwrap();
        }
    }

    #[test]
    fn a_peer_that_failed_leaves_a_well_formed_table_with_one_short_reason() {
        let traceback = "exited with exit status: 1; stderr:\nTraceback (most recent call last):\n  File \"peer.py\", line 3, in <module>\n    import fmpy | x\nModuleNotFoundError: No module named 'fmpy'\n";
        let p = PeersReport {
            rounds: 1,
            blocks: 1,
            block_points: 10,
            warmup: 1,
            settings: Vec::new(),
            peers: PeerId::ALL
                .iter()
                .map(|&id| crate::ops::bench::peers::PeerResult {
                    id,
                    outcome: Err(traceback.to_string()),
                })
                .collect(),
            ratios: Vec::new(),
        };
        let text = peers_text(&p, None).unwrap();
        let table: Vec<&str> = text.lines().filter(|l| l.starts_with('|')).collect();
        assert_eq!(table.len(), 2 + PeerId::ALL.len(), "{text}");
        let cells = |l: &str| l.replace("\\|", "").matches('|').count();
        for row in &table {
            assert_eq!(cells(row), cells(table[0]), "{row}");
        }
        assert!(
            table[2].contains(
                "not measured: exited with exit status: 1; stderr: ModuleNotFoundError: No module named 'fmpy'"
            ),
            "{}",
            table[2]
        );
        assert!(!text.contains("Traceback"));
        assert_eq!(table_reason("a | b"), "a \\| b");
        assert!(table_reason(&"x".repeat(500)).chars().count() <= REASON_CHARS + 3);
    }

    #[test]
    fn a_paced_run_renders_its_numbers() {
        let r = RealtimeReport::from_runs(&[crate::engine::pacing::PacedRun {
            period_ns: 976_562,
            spin_s: 1e-4,
            latency_ns: vec![10_000, 20_000, 2_000_000],
            start_lateness_ns: vec![100, 200, 1_990_000],
            misses: 1,
            max_consecutive_misses: 1,
            wall_s: 0.003,
            final_lag_s: 0.001,
        }]);
        let t = realtime_table(vec![realtime_row("m", &r, Some(&[1]), Some(12.0))]).unwrap();
        let row = t.lines().nth(2).unwrap();
        assert_eq!(
            row,
            "| m | 3 | 0.0 | 1 (33.333 %) | 1 | 20.0, 2000, 2000, 2000 | 0.200, 1990, 1990 | 1 | 12 |"
        );
    }
}

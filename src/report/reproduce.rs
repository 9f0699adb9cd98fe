//! The report of `marths reproduce` (`report.md`, from `templates/reproduce.md`) and its figures
//! (Fig. 10-14), rendered from the data of [`crate::ops::reproduce`].

use crate::benchmark::metrics::Metrics;
use crate::benchmark::paper;
use crate::engine::run::Recording;
use crate::ops::campaign::merge::Collected;
use crate::ops::design::DesignReport;
use crate::ops::reproduce::{
    CampaignRun, CampaignSection, FIG14_KEYS, MAX_KEYS, Nominal, RECORDS, Reproduction,
    Sensitivity, TABLE2_KEYS, Writer, nominal_value,
};
use crate::report::plot::{
    BLUE, GREEN, GREY, ORANGE, Panel, PeakWindow, RED, Series, cdf_points, write_png,
    write_run_figures,
};
use crate::report::template::{Context, render as render_template};
use anyhow::{Context as _, Result};
use std::path::{Path, PathBuf};

const TEMPLATE: &str = include_str!("templates/reproduce.md");

/// The most failed trials named in a robustness section (all are in the campaign folder).
const MAX_FAILURES_NAMED: usize = 20;

/// About 7 significant digits, without trailing zeros.
pub fn fmt_g(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let e = v.abs().log10().floor() as i32;
    if !(-3..8).contains(&e) {
        return format!("{v:.6e}");
    }
    let s = format!("{v:.*}", (6 - e).max(0) as usize);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A root's or horizon's value (`re ± im j` for a complex pair).
fn fmt_root(v: &[f64]) -> String {
    match v {
        [re, im] => format!("{} ± {}j", fmt_g(*re), fmt_g(*im)),
        _ => v.iter().map(|x| fmt_g(*x)).collect::<Vec<_>>().join(", "),
    }
}

fn join(v: impl IntoIterator<Item = String>, sep: &str) -> String {
    v.into_iter().collect::<Vec<_>>().join(sep)
}

/// Fig. 10: the tracking runs (target and each controller's measurement) near the target's peak.
pub fn write_fig10(path: &Path, config: &str, runs: &[(String, Recording)]) -> Result<()> {
    let mut panels = Vec::new();
    for a in 1..=2 {
        let (_, first) = runs.first().context("no tracking run")?;
        let xt = first
            .column(&format!("target.x_target_{a}"))
            .context("target column")?;
        let peak = PeakWindow::new(&xt, 100);
        let window = |v: &[f64]| peak.points(&first.time, v);
        let mut series = vec![Series::new("target", window(&xt), GREY)];
        for ((label, rec), color) in runs.iter().zip([ORANGE, GREEN, BLUE]) {
            let xm = rec
                .column(&format!("plant.x_meas_{a}"))
                .context("measured column")?;
            series.push(Series::new(label.clone(), window(&xm), color));
        }
        panels.push(Panel::new(
            format!("Fig. 10 ({config}): actuator {a} near its peak"),
            "time (s)",
            "displacement (mm)",
            series,
        ));
    }
    write_png(path, 1200, 460, 1, 2, &panels)
}

/// Fig. 11: El Centro actuator histories of LQG and RCHP; returns `(alt text, file)` relative to
/// `out`.
pub fn write_fig11(
    out: &Path,
    config: &str,
    runs: &[(String, String, Recording)],
) -> Result<Vec<(String, String)>> {
    let mut files = Vec::new();
    for label in ["LQG", "RCHP"] {
        let (_, _, rec) = runs
            .iter()
            .find(|(r, l, _)| r == "el-centro" && l == label)
            .context("the El Centro run")?;
        let folder = format!("fig11_{config}_{}", label.to_lowercase());
        let title = format!("{label}, El Centro ({config})");
        for f in write_run_figures(rec, "ns", &out.join(&folder), &title)? {
            let name = f.file_name().unwrap_or_default().to_string_lossy();
            files.push((format!("{label} {config}"), format!("{folder}/{name}")));
        }
    }
    Ok(files)
}

/// The result of the run of `record` with controller `label` among `runs` (record, label, result).
fn run_of<'a, T>(runs: &'a [(String, String, T)], record: &str, label: &str) -> Result<&'a T> {
    runs.iter()
        .find(|(r, l, _)| r == record && l == label)
        .map(|(_, _, t)| t)
        .with_context(|| format!("no {label} run of {record}"))
}

/// Fig. 12: synchronisation subspace plots of LQG and RCHP, every record and actuator.
pub fn write_fig12(path: &Path, runs: &[(String, String, Recording)]) -> Result<()> {
    let mut panels = Vec::new();
    for record in RECORDS {
        for a in 1..=2 {
            let mut series = Vec::new();
            let mut peak: f64 = 0.0;
            for (label, color) in [("LQG", ORANGE), ("RCHP", BLUE)] {
                let rec = run_of(runs, record, label)?;
                let xt = rec.column(&format!("ns.x_target_{a}")).context("target")?;
                let xm = rec
                    .column(&format!("plant.x_meas_{a}"))
                    .context("measured")?;
                peak = peak.max(xt.iter().fold(0.0, |m, v| m.max(v.abs())));
                series.push(Series::new(label, xt.into_iter().zip(xm).collect(), color));
            }
            series
                .push(Series::new("45 degrees", vec![(-peak, -peak), (peak, peak)], RED).dashed());
            panels.push(Panel::new(
                format!("{record}, actuator {a}"),
                "target (mm)",
                "measured (mm)",
                series,
            ));
        }
    }
    write_png(path, 1100, 1350, 3, 2, &panels)
}

/// Fig. 13: the criteria (J2, J3, J5-J10) of LQG and RCHP per record, against their index.
pub fn write_fig13(path: &Path, config: &str, runs: &[(String, String, Metrics)]) -> Result<()> {
    let mut panels = Vec::new();
    for record in RECORDS {
        let mut series = Vec::new();
        for (label, color) in [("LQG", ORANGE), ("RCHP", BLUE)] {
            let m = run_of(runs, record, label)?;
            let pts: Vec<(f64, f64)> = m
                .named()
                .iter()
                .enumerate()
                .filter(|(_, (k, _))| !k.starts_with("J1_") && !k.starts_with("J4_"))
                .map(|(i, (_, v))| (i as f64, *v))
                .collect();
            series.push(Series::new(
                format!("{label} (J2, J3, J5-J10; %)"),
                pts,
                color,
            ));
        }
        panels.push(Panel::new(
            format!("Fig. 13 ({config}): {record}"),
            "criterion index (J2_1 ... J10_theta3)",
            "value (%)",
            series,
        ));
    }
    write_png(path, 1200, 1100, 3, 1, &panels)
}

/// Fig. 14: CDFs of RCHP's J2 and J3 over the plants, one curve per record, against the paper's
/// bounds. `rchp`: per record, the values of each of [`FIG14_KEYS`].
pub fn write_fig14(path: &Path, config: &str, rchp: &[(String, Vec<Vec<f64>>)]) -> Result<()> {
    let mut panels = Vec::new();
    for (k, key) in FIG14_KEYS.iter().enumerate() {
        let mut series: Vec<Series> = rchp
            .iter()
            .zip([BLUE, ORANGE, GREEN])
            .map(|((record, values), color)| {
                Series::new(format!("{record} CDF"), cdf_points(&values[k]), color)
            })
            .collect();
        let bound = if key.ends_with("_1") { 6.5 } else { 2.5 };
        series.push(
            Series::new(
                format!("paper's bound {bound} %"),
                vec![(bound, 0.0), (bound, 1.0)],
                RED,
            )
            .dashed(),
        );
        panels.push(Panel::new(
            format!("Fig. 14 ({config}): RCHP {key}"),
            format!("{key} (%)"),
            "cumulative fraction",
            series,
        ));
    }
    write_png(path, 1100, 800, 2, 2, &panels)
}

fn table1_context(r: &Reproduction) -> Vec<Context> {
    r.table1
        .iter()
        .map(|t| {
            let rows = t
                .rows
                .iter()
                .map(|row| {
                    let paper = paper::table1(&row.controller);
                    let m = &row.metrics;
                    let ours = [&m.j1_ms, &m.j2, &m.j3];
                    let cells = (0..3)
                        .flat_map(|k| (0..2).map(move |a| (k, a)))
                        .map(|(k, a)| {
                            let o = ours[k][a];
                            match (row.noise, paper) {
                                (true, Some(p)) => {
                                    format!("{o:.4} / {:.4} / {:+.4}", p[k][a], o - p[k][a])
                                }
                                _ => format!("{o:.4}"),
                            }
                        });
                    let name = if row.noise {
                        row.controller.clone()
                    } else {
                        format!("{} (no noise)", row.controller)
                    };
                    Context::new()
                        .text("name", name)
                        .text("cells", join(cells, " | "))
                })
                .collect();
            Context::new()
                .text("config", t.config.name)
                .list("rows", rows)
                .text("figure", &t.figure)
        })
        .collect()
}

fn nominal_context(n: &Nominal) -> Context {
    let mut global_rows = Vec::new();
    let mut local_rows = Vec::new();
    for record in RECORDS {
        for label in ["RCHP", "LQG"] {
            let Some(m) = n.metrics(record, label) else {
                continue;
            };
            let paper = paper::table2_nominal(record, label).expect("paper values");
            let ours = m.global();
            let cells = ours
                .iter()
                .zip(&paper)
                .map(|(o, p)| format!("{o:.2} / {p:.2} / {:+.2}", o - p));
            global_rows.push(
                Context::new()
                    .text("record", record)
                    .text("controller", label)
                    .text("cells", join(cells, " | ")),
            );
            let local = m.local().map(|x| format!("{x:.3}"));
            local_rows.push(
                Context::new()
                    .text("record", record)
                    .text("controller", label)
                    .text("cells", join(local, " | ")),
            );
        }
    }
    Context::new()
        .text("config", n.config.name)
        .list("global_rows", global_rows)
        .list("local_rows", local_rows)
        .list(
            "fig11",
            n.fig11
                .iter()
                .map(|(alt, file)| Context::new().text("alt", alt).text("file", file))
                .collect(),
        )
        .text("fig12", &n.fig12)
        .text("fig13", &n.fig13)
}

fn campaign_context(run: &CampaignRun, s: &CampaignSection) -> Context {
    let mut rows = Vec::new();
    let mut max_rows = Vec::new();
    for g in &s.groups {
        let stat = |key: &str| *g.stats.stats(key).expect("every criterion");
        let line = |name: &str, cells: Vec<String>| {
            Context::new()
                .text("record", &g.record)
                .text("controller", &g.controller)
                .text("row", name)
                .text("cells", cells.join(" | "))
        };
        let column = |f: &dyn Fn(&str) -> String| TABLE2_KEYS.iter().map(|k| f(k)).collect();
        rows.push(line(
            "nominal",
            column(&|k| format!("{:.2}", nominal_value(g.nominal.as_ref(), k))),
        ));
        rows.push(line("mean", column(&|k| format!("{:.2}", stat(k).mean))));
        rows.push(line("SD", column(&|k| format!("{:.3}", stat(k).sd))));
        rows.push(line("SD/mean", column(&|k| format!("{:.3}", stat(k).cv))));
        if g.controller == "RCHP"
            && let Some(p) = paper::table2_rchp_sd(&g.record)
        {
            rows.push(line(
                "paper SD",
                p.iter().map(|v| format!("{v:.3}")).collect(),
            ));
        }
        max_rows.push(
            Context::new()
                .text("record", &g.record)
                .text("controller", &g.controller)
                .text(
                    "cells",
                    join(
                        MAX_KEYS.iter().map(|k| format!("{:.3}", stat(k).max)),
                        " | ",
                    ),
                ),
        );
    }
    let failures = (!s.failed.is_empty()).then(|| {
        let mut names: Vec<String> = s.failed.iter().take(MAX_FAILURES_NAMED).cloned().collect();
        if s.failed.len() > MAX_FAILURES_NAMED {
            names.push(format!("and {} more", s.failed.len() - MAX_FAILURES_NAMED));
        }
        Context::new()
            .text("count", s.failed.len())
            .text("list", names.join(", "))
    });
    let sd = s.sd.as_ref().map(|c| {
        Context::new()
            .text("sd_max", format!("{:.3}", c.sd_max.0))
            .text("sd_key", &c.sd_max.1)
            .text("sd_record", &c.sd_max.2)
            .text("ratio_lo", format!("{:.1}", c.ratio.0))
            .text("ratio_hi", format!("{:.1}", c.ratio.1))
            .text("sd_diff", format!("{:.3}", c.sd_diff))
            .text("cv_diff", format!("{:.3}", c.cv_diff))
    });
    Context::new()
        .text("config", s.config.name)
        .text("trials", s.trials_per_group)
        .flag("vary_noise", run.vary_noise)
        .text("study", &run.study)
        .text("hash", &run.hash)
        .text("ran", run.ran)
        .text("wall_s", format!("{:.0}", run.wall_s))
        .text("folder", &run.folder)
        .optional("failures", failures)
        .list("rows", rows)
        .optional("sd_compared", sd)
        .list("max_rows", max_rows)
        .text("figure", &s.figure)
}

fn sensitivity_context(s: &Sensitivity) -> Context {
    let plain = |v: &[f64]| join(v.iter().map(|x| format!("{x:.4}")), " | ");
    let signed = |v: &[f64]| join(v.iter().map(|x| format!("{x:+.4}")), " | ");
    let rows = s
        .rows
        .iter()
        .map(|r| {
            let (parameter, cells) = match r.kind {
                "base" => (
                    "base run (values, not changes)".to_string(),
                    format!("- | - | {}", plain(&r.values)),
                ),
                "rss" | "campaign_sd" => (r.label.clone(), format!("| | {}", plain(&r.values))),
                _ => (
                    r.label.clone(),
                    format!(
                        "{} | {} | {}",
                        fmt_root(&r.nominal),
                        fmt_root(&r.perturbed),
                        signed(&r.values)
                    ),
                ),
            };
            Context::new()
                .text("parameter", parameter)
                .text("cells", cells)
        })
        .collect();
    let f = &s.findings;
    let campaign = f.campaign.map(|(ratio, sd, n, (lo, hi))| {
        Context::new()
            .text("ratio", format!("{ratio:.2}"))
            .text("sd", format!("{sd:.4}"))
            .text("n", n)
            .text("lo", format!("{lo:.2}"))
            .text("hi", format!("{hi:.2}"))
    });
    let gap = f.gap.map(|(base, paper, needed)| {
        Context::new()
            .text("base", format!("{base:.4}"))
            .text("paper", format!("{paper:.2}"))
            .text("needed_ms", format!("{needed:.1}"))
    });
    Context::new()
        .text("scale", marths_benchmark::DEFAULT_INTENSITY)
        .text("step_ms", s.step_ms)
        .text("runs", s.runs)
        .text("wall_s", format!("{:.0}", s.wall_s))
        .text(
            "deltas",
            join(s.keys.iter().map(|k| format!("Δ{k}")), " | "),
        )
        .text("separators", "---|".repeat(s.keys.len()))
        .list("rows", rows)
        .text(
            "dominant",
            join(
                f.dominant.iter().map(|(n, d)| format!("{n} ({d:+.4})")),
                ", ",
            ),
        )
        .text("share", format!("{:.0}", f.share_pct))
        .text("rss", format!("{:.4}", f.rss))
        .optional("campaign", campaign)
        .flag("vary_noise", s.vary_noise)
        .text(
            "own_j2",
            join(
                f.own_j2
                    .iter()
                    .enumerate()
                    .map(|(i, d)| format!("{d:+.4} (pe_delay_{})", i + 1)),
                " and ",
            ),
        )
        .text(
            "on_j8",
            join(f.on_j8.iter().map(|d| format!("{d:+.4}")), " and "),
        )
        .text("horizon_share", format!("{:.0}", f.horizon_share_pct))
        .text("horizon_j8_max", format!("{:.4}", f.horizon_j8_max))
        .text("root_j8_max", format!("{:.4}", f.root_j8_max))
        .optional("gap", gap)
        .flag("not_delay", f.delay_not_the_cause)
}

/// The report layer's [`Writer`] for `marths reproduce`: the figures and texts of this module,
/// of [`crate::report::design`] and of [`crate::report::campaign`].
pub struct ReportWriter;

impl Writer for ReportWriter {
    fn design(&self, dir: &Path, design: &DesignReport) -> Result<(String, Vec<PathBuf>)> {
        let figures = crate::report::design::write_figures(design, dir)?;
        Ok((crate::report::design::text(design)?, figures))
    }
    fn fig10(&self, path: &Path, config: &str, runs: &[(String, Recording)]) -> Result<()> {
        write_fig10(path, config, runs)
    }
    fn fig11(
        &self,
        out: &Path,
        config: &str,
        runs: &[(String, String, Recording)],
    ) -> Result<Vec<(String, String)>> {
        write_fig11(out, config, runs)
    }
    fn fig12(&self, path: &Path, runs: &[(String, String, Recording)]) -> Result<()> {
        write_fig12(path, runs)
    }
    fn fig13(&self, path: &Path, config: &str, runs: &[(String, String, Metrics)]) -> Result<()> {
        write_fig13(path, config, runs)
    }
    fn fig14(&self, path: &Path, config: &str, rchp: &[(String, Vec<Vec<f64>>)]) -> Result<()> {
        write_fig14(path, config, rchp)
    }
    fn merged(&self, collected: &Collected, out: &Path) -> Result<Vec<PathBuf>> {
        crate::report::campaign::write_merged(collected, out)
    }
    fn report(&self, data: &Reproduction) -> Result<String> {
        render(data)
    }
}

/// The report (`report.md`) of a reproduction.
pub fn render(r: &Reproduction) -> Result<String> {
    let (a2_j2, a2_j3) = paper::NOISE_FREE_RCHP_A2;
    let convergence = r
        .convergence
        .iter()
        .map(|(n, m)| {
            let cells = [
                format!("{:.4}", m.j2[0]),
                format!("{:.4}", m.j2[1]),
                format!("{:.4}", m.j3[0]),
                format!("{:.4}", m.j3[1]),
                format!("{:+.1} %", 100.0 * (m.j2[1] / a2_j2 - 1.0)),
                format!("{:+.1} %", 100.0 * (m.j3[1] / a2_j3 - 1.0)),
            ];
            Context::new()
                .text("substeps", n)
                .text("cells", cells.join(" | "))
        })
        .collect();
    let theta = r
        .theta
        .iter()
        .map(|t| {
            let m = &t.metrics;
            Context::new()
                .text("config", t.config.name)
                .text("run", &t.run)
                .text(
                    "cells",
                    format!(
                        "{:.2} | {:.2} | {:.2} | {:.2}",
                        m.j7[0], m.j7[1], m.j9[0], m.j9[1]
                    ),
                )
        })
        .collect();
    let campaigns = r
        .campaign
        .iter()
        .flat_map(|run| run.sections.iter().map(move |s| campaign_context(run, s)))
        .collect();
    let design_figures = r
        .design
        .figures
        .iter()
        .map(|f| {
            let stem = f.rsplit_once('.').map_or(f.as_str(), |(s, _)| s);
            Context::new().text("stem", stem).text("file", f)
        })
        .collect();
    let context = Context::new()
        .text("design_text", &r.design.text)
        .list("design_figures", design_figures)
        .list("table1", table1_context(r))
        .list("convergence", convergence)
        .list("nominal", r.nominal.iter().map(nominal_context).collect())
        .list("theta", theta)
        .list("campaigns", campaigns)
        .optional(
            "sensitivity",
            r.sensitivity.as_ref().map(sensitivity_context),
        )
        .text("elapsed_s", format!("{:.0}", r.elapsed_s))
        .text("threads", r.threads);
    render_template("reproduce.md", TEMPLATE, &context)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fmt_g_keeps_seven_digits() {
        assert_eq!(fmt_g(2165.2), "2165.2");
        assert_eq!(fmt_g(-753.9822368615503), "-753.9822");
        assert_eq!(fmt_g(19238000.0), "19238000");
        assert_eq!(fmt_g(0.0044497), "0.0044497");
        assert_eq!(fmt_g(1.0e9), "1.000000e9");
    }

    #[test]
    fn the_templates_parse() {
        crate::report::template::Template::parse("reproduce.md", TEMPLATE).unwrap();
        crate::report::template::Template::parse("campaign.md", super::super::campaign::TEMPLATE)
            .unwrap();
    }
}

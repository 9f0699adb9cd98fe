//! The merged campaign's report (`report.md`, from `templates/campaign.md`) and its figures: CDFs
//! of J2/J3 and of J7-J10 over the plants, one curve per record, for every configuration,
//! controller and grid point. Only what is the same for any sharding goes in.

use crate::ops::campaign::merge::{self, Collected, Group};
use crate::ops::campaign::shard::Status;
use crate::ops::campaign::study::Realisation;
use crate::report::plot::{PALETTE, Panel, Series, cdf_points, write_png_titled};
use crate::report::template::{Context, markdown_table, render as render_template};
use anyhow::Result;
use std::path::{Path, PathBuf};

pub(crate) const TEMPLATE: &str = include_str!("templates/campaign.md");

/// The tracking criteria of the first figure.
pub const TRACKING: [&str; 4] = crate::benchmark::metrics::TRACKING_KEYS;
/// The global criteria of the second figure.
pub const GLOBAL: [&str; 12] = crate::benchmark::metrics::GLOBAL_KEYS;

/// The most failed trials listed in the report (all are in `trials.csv`).
const MAX_FAILURES_LISTED: usize = 50;

/// A figure written next to the report.
#[derive(Debug, Clone)]
pub struct Figure {
    /// The caption above the figure, also its entry in the report (configuration, controller, grid
    /// point and which criteria).
    pub title: String,
    /// File name in the output folder.
    pub file: String,
}

/// The groups of one figure: the same configuration, controller and grid point, one per record.
struct FigureSet<'a> {
    members: Vec<&'a Group>,
}

fn grid_label(g: &Group) -> String {
    g.grid.iter().map(|(s, v)| format!(", {s} = {v}")).collect()
}

fn slug(parts: &[&str]) -> String {
    parts
        .iter()
        .map(|p| {
            p.chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                        c.to_ascii_lowercase()
                    } else {
                        '-'
                    }
                })
                .collect::<String>()
        })
        .collect::<Vec<_>>()
        .join("_")
}

/// Writes the CDF figures into `out`; groups without a trial that ran are not plotted.
pub fn write_figures(c: &Collected, groups: &[Group], out: &Path) -> Result<Vec<Figure>> {
    // Figures: one per configuration, controller and grid point, the records as curves.
    let mut sets: Vec<FigureSet> = Vec::new();
    for g in groups {
        match sets.iter_mut().find(|s| {
            s.members[0].config == g.config
                && s.members[0].controller == g.controller
                && s.members[0].grid == g.grid
        }) {
            Some(s) => s.members.push(g),
            None => sets.push(FigureSet { members: vec![g] }),
        }
    }
    let mut figures = Vec::new();
    for set in &sets {
        let members = &set.members;
        let (config, controller, grid) =
            (&members[0].config, &members[0].controller, &members[0].grid);
        let values = |g: &Group, key: &str| -> Vec<f64> {
            g.ids
                .iter()
                .map(|&i| &c.trials[i])
                .filter(|t| t.status == Status::Ok)
                .map(|t| t.metric(key))
                .collect()
        };
        let panels_for = |keys: &[&str]| -> Option<Vec<Panel>> {
            let mut panels = Vec::new();
            for key in keys {
                let series: Vec<Series> = members
                    .iter()
                    .zip(PALETTE.iter().cycle())
                    .map(|(g, colour)| {
                        Series::new(g.record.clone(), cdf_points(&values(g, key)), *colour)
                    })
                    .filter(|s| !s.points.is_empty())
                    .collect();
                if series.is_empty() {
                    return None;
                }
                panels.push(Panel::new(
                    key.to_string(),
                    format!("{key} (%)"),
                    "cumulative fraction",
                    series,
                ));
            }
            Some(panels)
        };
        let mut name_parts = vec![config.as_str(), controller.as_str()];
        let grid_parts: Vec<String> = grid.iter().map(|(s, v)| format!("{s}-{v}")).collect();
        name_parts.extend(grid_parts.iter().map(|s| s.as_str()));
        let base = slug(&name_parts);
        let grid_text = grid_label(members[0]);
        for (kind, keys, size, layout) in [
            ("tracking", &TRACKING[..], (1100, 800), (2, 2)),
            ("global", &GLOBAL[..], (1600, 1100), (3, 4)),
        ] {
            let Some(panels) = panels_for(keys) else {
                continue;
            };
            let mut file = format!("cdf_{kind}_{base}.png");
            if figures.iter().any(|f: &Figure| f.file == file) {
                file = format!("cdf_{kind}_{base}_{}.png", figures.len());
            }
            let what = if kind == "tracking" {
                "J2, J3"
            } else {
                "J7-J10"
            };
            let title =
                format!("{config}, {controller}{grid_text}: CDFs of {what} over the plants");
            write_png_titled(
                &out.join(&file),
                size.0,
                size.1,
                layout.0,
                layout.1,
                Some(&title),
                &panels,
            )?;
            figures.push(Figure { title, file });
        }
    }
    Ok(figures)
}

fn cell_mean_max(g: &Group, key: &str) -> String {
    match g.stats(key) {
        Some(s) if s.n > 0 => format!("{:.3} ({:.3})", s.mean, s.max),
        _ => "-".into(),
    }
}

fn cell_mean_sd(g: &Group, key: &str) -> String {
    match g.stats(key) {
        Some(s) if s.n > 1 => format!("{:.3} ± {:.3}", s.mean, s.sd),
        Some(s) if s.n == 1 => format!("{:.3}", s.mean),
        _ => "-".into(),
    }
}

fn group_table(
    c: &Collected,
    groups: &[Group],
    keys: &[&str],
    cell: fn(&Group, &str) -> String,
) -> String {
    let mut header: Vec<String> = ["config", "record", "controller"]
        .map(String::from)
        .to_vec();
    header.extend(
        c.study
            .definition
            .grid
            .iter()
            .map(|a| format!("`{}`", a.set)),
    );
    header.push("n".into());
    header.push("not realizable".into());
    header.extend(keys.iter().map(|k| k.to_string()));
    let rows: Vec<Vec<String>> = groups
        .iter()
        .map(|g| {
            let mut r = vec![g.config.clone(), g.record.clone(), g.controller.clone()];
            r.extend(g.grid.iter().map(|(_, v)| v.clone()));
            r.push((g.ids.len() - g.failed).to_string());
            r.push(g.not_realizable.to_string());
            r.extend(keys.iter().map(|k| cell(g, k)));
            r
        })
        .collect();
    markdown_table(&header, &rows)
}

fn markdown_cell(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// Writes the merged output of a campaign into `out`: `summary.csv` and `trials.csv`
/// ([`merge::write_tables`]), the CDF figures and `report.md`. Returns the files written.
pub fn write_merged(c: &Collected, out: &Path) -> Result<Vec<PathBuf>> {
    let (groups, mut written) = merge::write_tables(c, out)?;
    let figures = write_figures(c, &groups, out)?;
    let report = render(c, &groups, &figures)?;
    let p = out.join("report.md");
    crate::engine::run::write_atomic(&p, &report)?;
    written.push(p);
    written.extend(figures.iter().map(|f| out.join(&f.file)));
    Ok(written)
}

/// `report.md` of a merged campaign.
pub fn render(c: &Collected, groups: &[Group], figures: &[Figure]) -> Result<String> {
    let s = &c.study;
    let d = &s.definition;
    let mut shape = vec![
        format!("{} configurations", d.configs.len()),
        format!("{} records", d.records.len()),
        format!("{} controllers", d.controllers.len()),
    ];
    let grid_points: usize = d.grid.iter().map(|a| a.values.len()).product();
    if !d.grid.is_empty() {
        shape.push(format!("{grid_points} grid points"));
    }
    shape.push(format!("{} plants", d.plants.count));
    let configs: Vec<String> = d
        .configs
        .iter()
        .map(|k| {
            format!(
                "{} ({} substep{} per 1/1024 s, {})",
                k.name,
                k.substeps,
                if k.substeps == 1 { "" } else { "s" },
                k.algorithm.name()
            )
        })
        .collect();
    let controllers: Vec<String> = (0..d.controllers.len())
        .map(|i| {
            let t = s.trial(i * grid_points * d.plants.count as usize);
            s.controller(&t).label().to_string()
        })
        .collect();
    let last_seed = d.plants.first_seed + d.plants.count as i32 - 1;
    let plants = if d.plants.uncertain {
        format!(
            "{} uncertain plants from the benchmark's uncertainty model, seeds {}-{last_seed}",
            d.plants.count, d.plants.first_seed
        )
    } else {
        format!("the nominal plant, {} trials per group", d.plants.count)
    };
    let noise = match (d.noise.enabled, d.noise.realisation) {
        (false, _) => "off".to_string(),
        (true, Realisation::Shared) => {
            format!("one realisation for all trials (seed {})", d.noise.seed)
        }
        (true, Realisation::PerTrial) => {
            format!(
                "one realisation per plant (seed {} + plant seed)",
                d.noise.seed
            )
        }
    };
    let failed: Vec<_> = c
        .trials
        .iter()
        .filter(|t| t.status == Status::Failed)
        .collect();
    let rows: Vec<Context> = failed
        .iter()
        .take(MAX_FAILURES_LISTED)
        .map(|t| {
            Context::new()
                .text("id", t.id)
                .text("key", markdown_cell(&t.key))
                .text("error", markdown_cell(t.error.as_deref().unwrap_or("")))
        })
        .collect();
    let more = (failed.len() > MAX_FAILURES_LISTED)
        .then(|| Context::new().text("count", failed.len() - MAX_FAILURES_LISTED));
    let failures =
        (!failed.is_empty()).then(|| Context::new().list("rows", rows).optional("more", more));
    let context = Context::new()
        .text("name", &s.name)
        .optional(
            "described",
            (!s.description.trim().is_empty())
                .then(|| Context::new().text("description", s.description.trim())),
        )
        .text("hash", &s.hash)
        .text("trials", s.len())
        .text("shape", shape.join(" x "))
        .text("configs", configs.join(", "))
        .text(
            "records",
            d.records
                .iter()
                .map(|r| r.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        )
        .text("scale", d.scale)
        .text(
            "duration",
            d.duration_s.map_or("the whole record".to_string(), |x| {
                format!("{x} s (or the record, if shorter)")
            }),
        )
        .text("controllers", controllers.join(", "))
        .text("plants", plants)
        .text("noise", noise)
        .list(
            "grid",
            d.grid
                .iter()
                .map(|a| {
                    Context::new()
                        .text("set", &a.set)
                        .text("values", a.values.join(", "))
                })
                .collect(),
        )
        .text("ok", c.trials.len() - failed.len())
        .text("failed", failed.len())
        .optional("failures", failures)
        .text(
            "tracking_table",
            group_table(c, groups, &TRACKING, cell_mean_max),
        )
        .text(
            "global_table",
            group_table(c, groups, &GLOBAL, cell_mean_sd),
        )
        .flag("no_figures", figures.is_empty())
        .list(
            "figures",
            figures
                .iter()
                .map(|f| Context::new().text("title", &f.title).text("file", &f.file))
                .collect(),
        );
    render_template("campaign.md", TEMPLATE, &context)
}
